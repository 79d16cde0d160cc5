// `covariance`: integral-invariant normal (DGtal's II covariance estimator): the eigenvector of the
// smallest eigenvalue of the covariance of B_r(c) ∩ solid, oriented toward the outside.
#include "estimators.hpp"

namespace voxnorm::detail {
namespace {

class CovarianceEstimator : public Estimator {
 public:
  CovarianceEstimator(const Surface& surface, double radius) : surface_(surface), ball_(ball_offsets(radius)) {}
  Vec3 normal_at(int x, int y, int z, Scratch& scratch) const override {
    OffsetMoments m;
    m.add(0, 0, 0);  // the voxel itself
    for (const BallOffset& o : ball_)
      if (inside_cell(surface_, x + o.dx, y + o.dy, z + o.dz)) m.add(o.dx, o.dy, o.dz);
    return orient_to_outside(surface_, ball_, x, y, z, smallest_eigenvector(m.covariance()), scratch.outside);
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
