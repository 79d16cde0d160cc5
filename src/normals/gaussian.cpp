// `gaussian`: minus the gradient of the occupancy smoothed by a Gaussian, evaluated at the voxel
// centre: −Σ_solid ∇G(c − p) ∝ −Σ d·exp(−|d|²/2σ²). σ = r / 2.36 (r = 3.54 gives σ = 1.5, the
// sweet spot measured in normal-estimation.md §4.3), truncated at ⌊3σ⌋ cells on each axis (the
// Gaussian is separable, so its sums come from rows of the occupancy bits: DirectSums).
#include <optional>

#include "direct_sums.hpp"
#include "estimators.hpp"

namespace voxnorm::detail {
namespace {

class GaussianEstimator : public Estimator {
 public:
  GaussianEstimator(const Surface& surface, double radius, unsigned threads)
      : surface_(surface), bits_(surface, threads) {
    const double sigma = radius / 2.36;
    reach_ = static_cast<int>(std::floor(3 * sigma));
    for (int d = -reach_; d <= reach_; ++d) weights_.push_back(std::exp(-d * d / (2 * sigma * sigma)));
    const DirectSums::Scale scale[] = {{reach_, &weights_}};
    sums_.emplace(bits_, surface, scale);
  }

  Vec3 normal_at(int x, int y, int z, Scratch&) const override {
    Vec3 sum{0, 0, 0};
    if (sums_->usable()) {
      const LocalMoments m = sums_->first_one(x, y, z);
      sum = {-m.first[0], -m.first[1], -m.first[2]};
    } else {  // a radius beyond the tables' reach: the same sum cell by cell
      for (int dz = std::max(-reach_, -z); dz <= std::min(reach_, surface_.nz() - 1 - z); ++dz)
        for (int dy = std::max(-reach_, -y); dy <= std::min(reach_, surface_.ny() - 1 - y); ++dy)
          for (int dx = std::max(-reach_, -x); dx <= std::min(reach_, surface_.nx() - 1 - x); ++dx) {
            if (!surface_.inside(x + dx, y + dy, z + dz)) continue;
            const double w = weight(dx) * weight(dy) * weight(dz);
            sum[0] -= dx * w, sum[1] -= dy * w, sum[2] -= dz * w;
          }
    }
    const Vec3 n = normalized_or_zero(sum);
    return n == Vec3{0, 0, 0} ? local_mass_fallback(surface_, x, y, z) : n;
  }

 private:
  double weight(int d) const { return weights_[static_cast<std::size_t>(d + reach_)]; }

  const Surface& surface_;
  const OccupancyBits bits_;
  int reach_ = 0;
  std::vector<double> weights_;  // exp(−d²/2σ²) for d in [−reach, reach]
  std::optional<DirectSums> sums_;
};

}  // namespace

std::unique_ptr<Estimator> make_gaussian(const Surface& surface, double radius, unsigned threads) {
  return std::make_unique<GaussianEstimator>(surface, radius, threads);
}

}  // namespace voxnorm::detail
