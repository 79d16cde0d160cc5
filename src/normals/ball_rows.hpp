// The cells of a ball around a voxel, a row at a time from windows of bit rows (OccupancyBits,
// BitRows): per 8 cells of a row one table gives the count, Σ dx and Σ dx² of the set ones. The
// sums are integers, so they are exact whatever the order: the same moments as adding the cells
// one by one. What `covariance` and `pca` sum.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "bit_rows.hpp"
#include "estimators.hpp"

namespace voxnorm::detail {

class BallRows {
 public:
  // The ball of ball_offsets(radius), and the centre too when `with_centre`.
  BallRows(double radius, bool with_centre) : reach_(static_cast<int>(std::floor(radius))) {
    if (!usable()) return;
    for (int dz = -reach_; dz <= reach_; ++dz)
      for (int dy = -reach_; dy <= reach_; ++dy) {
        const double rest = radius * radius - dy * dy - dz * dz;
        if (rest < 0) continue;
        const int half = std::min(reach_, static_cast<int>(std::floor(std::sqrt(rest))));
        // Bits reach − half .. reach + half of a window starting at x − reach.
        std::uint64_t mask = ((std::uint64_t{1} << (2 * half + 1)) - 1) << (reach_ - half);
        if (dy == 0 && dz == 0 && !with_centre) mask &= ~(std::uint64_t{1} << reach_);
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

  // False when a row of the ball does not fit one window (the caller then adds cell by cell).
  bool usable() const { return reach_ <= (BitRows::window_cells - 1) / 2; }

  // Adds to m the offsets of the ball's cells around (x, y, z) whose bit is set, for a grid of
  // ny × nz rows; window(x0, y, z) reads a row's bits from cell x0 (as OccupancyBits::window).
  template <typename Window>
  void add(int x, int y, int z, int ny, int nz, Window window, OffsetMoments& m) const {
    for (const Row& row : rows_) {
      const int py = y + row.dy, pz = z + row.dz;
      if (py < 0 || pz < 0 || py >= ny || pz >= nz) continue;
      const std::uint64_t cells = window(x - reach_, py, pz) & row.mask;
      if (!cells) continue;
      double s0 = 0, s1 = 0, s2 = 0;  // count, Σ dx, Σ dx² of the row's set cells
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
  }

 private:
  struct Row {
    int dy, dz;
    std::uint64_t mask;  // the ball's cells of the row in a window starting at x − reach
  };
  int reach_;
  std::vector<Row> rows_;
  std::size_t tables_ = 0;
  std::vector<std::array<double, 3>> table_;  // per 8 cells and byte: count, Σ dx, Σ dx²
};

}  // namespace voxnorm::detail
