// `covariance`: integral-invariant normal (DGtal's II covariance estimator): the eigenvector of the
// smallest eigenvalue of the covariance of B_r(c) ∩ solid, oriented toward the outside.
#include "estimators.hpp"

namespace voxnorm::detail {
namespace {

class CovarianceEstimator : public Estimator {
 public:
  CovarianceEstimator(const Surface& surface, double radius) : surface_(surface), ball_(ball_offsets(radius)) {}
  Vec3 normal_at(int x, int y, int z, Scratch&) const override {
    double count = 1;  // the voxel itself (offset 0)
    Vec3 first{0, 0, 0};
    std::array<double, 9> second{};
    for (const BallOffset& o : ball_) {
      if (!inside_cell(surface_, x + o.dx, y + o.dy, z + o.dz)) continue;
      const double d[3] = {double(o.dx), double(o.dy), double(o.dz)};
      count += 1;
      for (int a = 0; a < 3; ++a) {
        first[a] += d[a];
        for (int b = 0; b < 3; ++b) second[3 * a + b] += d[a] * d[b];
      }
    }
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) second[3 * a + b] = second[3 * a + b] / count - first[a] * first[b] / (count * count);
    return orient_to_outside(surface_, ball_, x, y, z, smallest_eigenvector(second));
  }

 private:
  const Surface& surface_;
  std::vector<BallOffset> ball_;
};

}  // namespace

std::unique_ptr<Estimator> make_covariance(const Surface& surface, double radius) {
  return std::make_unique<CovarianceEstimator>(surface, radius);
}

}  // namespace voxnorm::detail
