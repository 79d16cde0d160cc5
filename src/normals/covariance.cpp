// `covariance`: integral-invariant normal (DGtal's II covariance estimator): the eigenvector of the
// smallest eigenvalue of the covariance of B_r(c) ∩ solid, oriented toward the outside.
// The ball's solid cells come a row at a time from the occupancy bits: per 8 cells of a row one
// table gives their count, Σ dx and Σ dx² (integers, so the sums are exact whatever the order).
#include <optional>

#include "estimators.hpp"
#include "occupancy_bits.hpp"

namespace voxnorm::detail {
namespace {

class CovarianceEstimator : public Estimator {
 public:
  CovarianceEstimator(const Surface& surface, double radius, unsigned threads)
      : surface_(surface), ball_(ball_offsets(radius)), bits_(surface, threads) {
    reach_ = static_cast<int>(std::floor(radius));
    if (reach_ > max_reach) return;  // beyond one window: the cell by cell sums
    outside_.emplace(bits_, surface, radius);
    for (int dz = -reach_; dz <= reach_; ++dz)
      for (int dy = -reach_; dy <= reach_; ++dy) {
        const double rest = radius * radius - dy * dy - dz * dz;
        if (rest < 0) continue;
        const int half = std::min(reach_, static_cast<int>(std::floor(std::sqrt(rest))));
        // Bits reach − half .. reach + half of the window starting at x − reach; not the voxel itself.
        std::uint64_t mask = ((std::uint64_t{1} << (2 * half + 1)) - 1) << (reach_ - half);
        if (dy == 0 && dz == 0) mask &= ~(std::uint64_t{1} << reach_);
        rows_.push_back({dy, dz, mask});
      }
    tables_ = static_cast<std::size_t>((2 * reach_ + 1 + 7) / 8);
    table_.assign(tables_ * 256, {});
    for (std::size_t c = 0; c < tables_; ++c)
      for (int bits_set = 0; bits_set < 256; ++bits_set) {
        auto& e = table_[c * 256 + static_cast<std::size_t>(bits_set)];
        for (int i = 0; i < 8; ++i) {
          if (!(bits_set >> i & 1)) continue;
          const double dx = static_cast<int>(8 * c) + i - reach_;
          e[0] += 1, e[1] += dx, e[2] += dx * dx;
        }
      }
  }

  Vec3 normal_at(int x, int y, int z, Scratch& scratch) const override {
    OffsetMoments m;
    m.add(0, 0, 0);  // the voxel itself
    if (!outside_) {
      for (const BallOffset& o : ball_)
        if (inside_cell(surface_, x + o.dx, y + o.dy, z + o.dz)) m.add(o.dx, o.dy, o.dz);
      return orient_to_outside(surface_, ball_, x, y, z, smallest_eigenvector(m.covariance()),
                               scratch.outside);
    }
    for (const Row& row : rows_) {
      const int py = y + row.dy, pz = z + row.dz;
      if (py < 0 || pz < 0 || py >= surface_.ny() || pz >= surface_.nz()) continue;
      const std::uint64_t cells = bits_.window(x - reach_, py, pz) & row.mask;
      if (!cells) continue;
      double s0 = 0, s1 = 0, s2 = 0;  // count, Σ dx, Σ dx² of the row's solid cells
      for (std::size_t c = 0; c < tables_; ++c) {
        const auto& e = table_[c * 256 + ((cells >> (8 * c)) & 0xFF)];
        s0 += e[0], s1 += e[1], s2 += e[2];
      }
      const double dy = row.dy, dz = row.dz;
      m.count += s0;
      m.first[0] += s1, m.first[1] += dy * s0, m.first[2] += dz * s0;
      m.second[0] += s2, m.second[4] += dy * dy * s0, m.second[8] += dz * dz * s0;
      m.second[1] += dy * s1, m.second[2] += dz * s1, m.second[5] += dy * dz * s0;
    }
    m.second[3] = m.second[1], m.second[6] = m.second[2], m.second[7] = m.second[5];
    outside_->gather(x, y, z, scratch.outside);
    return orient_by_outside(scratch.outside, smallest_eigenvector(m.covariance()));
  }

 private:
  static constexpr int max_reach = (OccupancyBits::window_cells - 1) / 2;
  struct Row {
    int dy, dz;
    std::uint64_t mask;  // the ball's cells of the row in a window starting at x − reach
  };
  const Surface& surface_;
  std::vector<BallOffset> ball_;
  const OccupancyBits bits_;
  int reach_ = 0;
  std::optional<BallOutside> outside_;  // the ball's outside cells (empty beyond max_reach)
  std::vector<Row> rows_;
  std::size_t tables_ = 0;
  std::vector<std::array<double, 3>> table_;  // per 8 cells and byte: count, Σ dx, Σ dx²
};

}  // namespace

std::unique_ptr<Estimator> make_covariance(const Surface& surface, double radius, unsigned threads) {
  return std::make_unique<CovarianceEstimator>(surface, radius, threads);
}

}  // namespace voxnorm::detail
