// `covariance`: integral-invariant normal (DGtal's II covariance estimator): the eigenvector of the
// smallest eigenvalue of the covariance of B_r(c) ∩ solid, oriented toward the outside.
// The ball's solid cells come a row at a time from the occupancy bits (BallRows).
#include <optional>

#include "ball_rows.hpp"
#include "estimators.hpp"
#include "occupancy_bits.hpp"

namespace voxnorm::detail {
namespace {

class CovarianceEstimator : public Estimator {
 public:
  CovarianceEstimator(const Surface& surface, double radius, unsigned threads)
      : surface_(surface), ball_(ball_offsets(radius)), bits_(surface, threads), rows_(radius, false) {
    if (rows_.usable()) outside_.emplace(bits_, surface, std::max(radius, min_orientation_radius));
  }

  Vec3 normal_at(int x, int y, int z, Scratch& scratch) const override {
    OffsetMoments m;
    m.add(0, 0, 0);   // the voxel itself
    if (!outside_) {  // a ball beyond one window: cell by cell
      for (const BallOffset& o : ball_)
        if (inside_cell(surface_, x + o.dx, y + o.dy, z + o.dz)) m.add(o.dx, o.dy, o.dz);
      return orient_to_outside(surface_, ball_, x, y, z, smallest_eigenvector(m.covariance()),
                               scratch.outside);
    }
    rows_.add(
        x, y, z, surface_.ny(), surface_.nz(),
        [&](int x0, int py, int pz) { return bits_.window(x0, py, pz); }, m);
    outside_->gather_neighbours(x, y, z, scratch.outside);
    return outside_->orient(x, y, z, smallest_eigenvector(m.covariance()), scratch.outside);
  }

 private:
  const Surface& surface_;
  std::vector<BallOffset> ball_;
  const OccupancyBits bits_;
  const BallRows rows_;                 // the ball's solid cells, from bits_
  std::optional<BallOutside> outside_;  // the ball's outside cells (empty when rows_ is not usable)
};

}  // namespace

std::unique_ptr<Estimator> make_covariance(const Surface& surface, double radius, unsigned threads) {
  return std::make_unique<CovarianceEstimator>(surface, radius, threads);
}

}  // namespace voxnorm::detail
