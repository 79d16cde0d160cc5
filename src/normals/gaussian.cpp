// `gaussian`: minus the gradient of the occupancy smoothed by a Gaussian, evaluated at the voxel
// centre: −Σ_solid ∇G(c − p) ∝ −Σ d·exp(−|d|²/2σ²). σ = r / 2.36 (r = 3.54 gives σ = 1.5, the
// sweet spot measured in normal-estimation.md §4.3), truncated at 3σ.
#include "estimators.hpp"

namespace voxnorm::detail {
namespace {

class GaussianEstimator : public Estimator {
 public:
  GaussianEstimator(const Surface& surface, double radius) : surface_(surface) {
    const double sigma = radius / 2.36;
    ball_ = ball_offsets(3 * sigma);
    for (const BallOffset& o : ball_) weight_.push_back(std::exp(-o.length * o.length / (2 * sigma * sigma)));
  }
  Vec3 normal_at(int x, int y, int z, Scratch&) const override {
    Vec3 sum{0, 0, 0};
    for (std::size_t i = 0; i < ball_.size(); ++i) {
      const BallOffset& o = ball_[i];
      if (!inside_cell(surface_, x + o.dx, y + o.dy, z + o.dz)) continue;
      sum[0] -= o.dx * weight_[i], sum[1] -= o.dy * weight_[i], sum[2] -= o.dz * weight_[i];
    }
    const Vec3 n = normalized_or_zero(sum);
    return n == Vec3{0, 0, 0} ? local_mass_fallback(surface_, x, y, z) : n;
  }

 private:
  const Surface& surface_;
  std::vector<BallOffset> ball_;
  std::vector<double> weight_;
};

}  // namespace

std::unique_ptr<Estimator> make_gaussian(const Surface& surface, double radius) {
  return std::make_unique<GaussianEstimator>(surface, radius);
}

}  // namespace voxnorm::detail
