// `cubed`: Voxel Section Editor III's "Cubed" normalizer (normal-estimation.md §1.4): the kernel
// (c−p)/|c−p|³ summed over the solid cells of the ball, each component divided by the sum of its
// magnitudes. The sign is intrinsic: the vector points out of the mass.
#include "estimators.hpp"

namespace voxnorm::detail {
namespace {

class CubedEstimator : public Estimator {
 public:
  CubedEstimator(const Surface& surface, double radius) : surface_(surface), ball_(ball_offsets(radius)) {}
  Vec3 normal_at(int x, int y, int z, Scratch&) const override {
    Vec3 sum{0, 0, 0}, magnitude{0, 0, 0};
    for (const BallOffset& o : ball_) {
      if (!inside_cell(surface_, x + o.dx, y + o.dy, z + o.dz)) continue;
      const double w = 1.0 / (o.length * o.length * o.length);
      const Vec3 k{-o.dx * w, -o.dy * w, -o.dz * w};
      for (int a = 0; a < 3; ++a) sum[a] += k[a], magnitude[a] += std::abs(k[a]);
    }
    for (int a = 0; a < 3; ++a) sum[a] = magnitude[a] > 0 ? sum[a] / magnitude[a] : 0;  // VXLSE per-axis step
    const Vec3 n = normalized_or_zero(sum);
    return n == Vec3{0, 0, 0} ? local_mass_fallback(surface_, x, y, z) : n;
  }

 private:
  const Surface& surface_;
  std::vector<BallOffset> ball_;
};

}  // namespace

std::unique_ptr<Estimator> make_cubed(const Surface& surface, double radius) {
  return std::make_unique<CubedEstimator>(surface, radius);
}

}  // namespace voxnorm::detail
