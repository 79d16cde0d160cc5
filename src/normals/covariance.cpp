// `covariance`: integral-invariant normal (DGtal's II covariance estimator): the eigenvector of the
// smallest eigenvalue of the covariance of B_r(c) ∩ solid, oriented toward the outside.
// The ball's solid cells come a row at a time from the occupancy bits (BallRows); for balls whose
// rows cost more, the moments of all voxels come at once by FFT (BallMomentSums, the same integer
// moments), whichever a cost model finds cheaper. The sign: the outside in orientation_radius(r).
#include <mutex>
#include <optional>

#include "ball_moment_sums.hpp"
#include "ball_rows.hpp"
#include "estimators.hpp"
#include "occupancy_bits.hpp"

namespace voxnorm::detail {
namespace {

class CovarianceEstimator : public Estimator {
 public:
  CovarianceEstimator(const Surface& surface, double radius, Summation summation,
                      std::span<const std::array<int, 3>> voxels, unsigned threads)
      : surface_(surface),
        radius_(radius),
        bits_(surface, threads),
        rows_(radius, false),
        outside_(bits_, surface, orientation_radius(radius)) {
    if (BallMomentSums::wanted(surface, radius, summation, rows_.usable(), voxels.size())) {
      const auto inside = cell_field(surface, [&](int x, int y, int z) { return surface.inside(x, y, z); });
      fft_.emplace(surface, radius, inside, voxels, threads);
    }
  }

  Vec3 normal_at(int x, int y, int z, Scratch& scratch) const override {
    OffsetMoments m;
    if (!fft_ || !fft_->moments(x, y, z, m)) {  // else the same integers as summed here
      m = OffsetMoments{};
      m.add(0, 0, 0);  // the voxel itself
      if (rows_.usable()) {
        rows_.add(
            x, y, z, surface_.ny(), surface_.nz(),
            [&](int x0, int py, int pz) { return bits_.window(x0, py, pz); }, m);
      } else {  // a ball beyond one window: cell by cell
        std::call_once(ball_listed_, [this] { ball_ = ball_offsets(radius_); });
        for (const BallOffset& o : ball_)
          if (inside_cell(surface_, x + o.dx, y + o.dy, z + o.dz)) m.add(o.dx, o.dy, o.dz);
      }
    }
    outside_.gather_neighbours(x, y, z, scratch.outside);
    return outside_.orient(x, y, z, smallest_eigenvector(m.covariance()), scratch.outside);
  }

 private:
  const Surface& surface_;
  double radius_;
  mutable std::once_flag ball_listed_;
  mutable std::vector<BallOffset> ball_;  // the cell-by-cell path's ball, listed when first needed
  const OccupancyBits bits_;
  const BallRows rows_;                // the ball's solid cells, from bits_
  const BallOutside outside_;          // the orientation ball's outside cells
  std::optional<BallMomentSums> fft_;  // the FFT path's sums (when it is the cheaper)
};

}  // namespace

std::unique_ptr<Estimator> make_covariance(const Surface& surface, double radius, Summation summation,
                                           std::span<const std::array<int, 3>> voxels, unsigned threads) {
  return std::make_unique<CovarianceEstimator>(surface, radius, summation, voxels, threads);
}

}  // namespace voxnorm::detail
