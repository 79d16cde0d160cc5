// `pca`: the plane fitted to the centres of the nearby surface voxels (as point-cloud tools do:
// smallest eigenvector of their covariance), oriented toward the outside. Uses the voxels with an
// outside face, so the fitted points lie on one sheet. Those voxels are kept as bit rows, and the
// ball's come a row at a time (BallRows); for balls whose rows cost more, the moments of all
// voxels come at once by FFT (BallMomentSums, the same integer moments), whichever a cost model
// finds cheaper. The sign: the outside in orientation_radius(r).
#include <mutex>
#include <optional>

#include "ball_moment_sums.hpp"
#include "ball_rows.hpp"
#include "bit_rows.hpp"
#include "estimators.hpp"
#include "occupancy_bits.hpp"

namespace voxnorm::detail {
namespace {

class PcaEstimator : public Estimator {
 public:
  PcaEstimator(const Surface& surface, double radius, Summation summation,
               std::span<const std::array<int, 3>> voxels, unsigned threads)
      : surface_(surface),
        radius_(radius),
        rows_(radius, true),
        occupancy_(surface, threads),
        outside_(occupancy_, surface, orientation_radius(radius)) {
    if (BallMomentSums::wanted(surface, radius, summation, rows_.usable(), voxels.size())) {
      const auto exposed = cell_field(surface, [&](int x, int y, int z) { return face_exposed(x, y, z); });
      fft_.emplace(surface, radius, exposed, voxels, threads);
    }
    if (!rows_.usable()) return;  // a ball beyond one window: cell by cell
    // The face-exposed voxels are shell voxels (an outside face neighbour is one of the 26), so
    // only the shell is tested (until session 18 every cell of the grid: on the 10⁶-voxel sphere
    // 15.6 million cells, 220 ms, and slower on two threads than on one). Each row's voxels are
    // set by one thread (a byte holds eight cells of a row): a chunk leaves the row it starts in
    // to the chunk before, and finishes the row it ends in.
    exposed_ = BitRows(surface.nx(), static_cast<std::size_t>(surface.ny()) * surface.nz());
    const auto& shell = surface.shell();
    auto same_row = [&](std::size_t a, std::size_t b) {
      return shell[a][1] == shell[b][1] && shell[a][2] == shell[b][2];
    };
    parallel_for(shell.size(), threads, 4096, [&](std::size_t begin, std::size_t end) {
      while (begin > 0 && begin < end && same_row(begin - 1, begin)) ++begin;
      while (end > begin && end < shell.size() && same_row(end - 1, end)) ++end;
      for (std::size_t i = begin; i < end; ++i) {
        const auto& p = shell[i];
        if (face_exposed(p[0], p[1], p[2]))
          exposed_.set(static_cast<std::size_t>(p[1]) + static_cast<std::size_t>(surface.ny()) * p[2], p[0]);
      }
    });
  }

  Vec3 normal_at(int x, int y, int z, Scratch& scratch) const override {
    OffsetMoments m;
    if (!fft_ || !fft_->moments(x, y, z, m)) {  // else the same integers as summed here
      m = OffsetMoments{};
      if (rows_.usable()) {
        const std::size_t ny = static_cast<std::size_t>(surface_.ny());
        rows_.add(
            x, y, z, surface_.ny(), surface_.nz(),
            [&](int x0, int py, int pz) {
              return exposed_.window(static_cast<std::size_t>(py) + ny * static_cast<std::size_t>(pz), x0);
            },
            m);
      } else {  // a ball beyond one window: cell by cell
        std::call_once(ball_listed_, [this] { ball_ = ball_offsets(radius_); });
        if (face_exposed(x, y, z)) m.add(0, 0, 0);
        for (const BallOffset& o : ball_)
          if (in_grid(surface_, x + o.dx, y + o.dy, z + o.dz) && face_exposed(x + o.dx, y + o.dy, z + o.dz))
            m.add(o.dx, o.dy, o.dz);
      }
    }
    if (m.count < 3) return local_mass_fallback(surface_, x, y, z);
    outside_.gather_neighbours(x, y, z, scratch.outside);
    return outside_.orient(x, y, z, smallest_eigenvector(m.covariance()), scratch.outside);
  }

 private:
  bool face_exposed(int x, int y, int z) const {
    if (!surface_.inside(x, y, z)) return false;
    const int d[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    for (const auto& o : d)
      if (!inside_cell(surface_, x + o[0], y + o[1], z + o[2]) &&
          (!in_grid(surface_, x + o[0], y + o[1], z + o[2]) ||
           surface_.outside_cell(x + o[0], y + o[1], z + o[2])))
        return true;
    return false;
  }
  const Surface& surface_;
  double radius_;
  mutable std::once_flag ball_listed_;
  mutable std::vector<BallOffset> ball_;  // the cell-by-cell path's ball, listed when first needed
  const BallRows rows_;                   // the ball's cells (the voxel's own included), from exposed_
  const OccupancyBits occupancy_;
  const BallOutside outside_;          // the orientation ball's outside cells
  BitRows exposed_;                    // the face-exposed voxels (when rows_ is usable)
  std::optional<BallMomentSums> fft_;  // the FFT path's sums (when it is the cheaper)
};

}  // namespace

std::unique_ptr<Estimator> make_pca(const Surface& surface, double radius, Summation summation,
                                    std::span<const std::array<int, 3>> voxels, unsigned threads) {
  return std::make_unique<PcaEstimator>(surface, radius, summation, voxels, threads);
}

}  // namespace voxnorm::detail
