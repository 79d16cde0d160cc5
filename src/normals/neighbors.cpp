// `neighbors`: the sum of the offsets to the empty cells among the 26 neighbours (what vengi does;
// a baseline). Equivalent to minus the sum of the offsets to solid neighbours.
#include "estimators.hpp"

namespace voxnorm::detail {
namespace {

class NeighborsEstimator : public Estimator {
 public:
  explicit NeighborsEstimator(const Surface& surface) : surface_(surface) {}
  Vec3 normal_at(int x, int y, int z, Scratch&) const override {
    Vec3 sum{0, 0, 0};
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx)
          if (inside_cell(surface_, x + dx, y + dy, z + dz)) sum[0] -= dx, sum[1] -= dy, sum[2] -= dz;
    const Vec3 n = normalized_or_zero(sum);
    return n == Vec3{0, 0, 0} ? local_mass_fallback(surface_, x, y, z) : n;
  }

 private:
  const Surface& surface_;
};

}  // namespace

std::unique_ptr<Estimator> make_neighbors(const Surface& surface) { return std::make_unique<NeighborsEstimator>(surface); }

}  // namespace voxnorm::detail
