// The inside/outside occupancy of a section, one bit per cell, row by row: what the direct
// moment sums read. A window of 56 cells of a row comes out of one unaligned 8-byte load, so a
// neighbourhood row costs a load and a shift instead of one branch per cell.
#pragma once

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "common/parallel.hpp"
#include "estimators.hpp"
#include "voxnorm/surface.hpp"

namespace voxnorm::detail {

class OccupancyBits {
 public:
  // Cells a window() holds for certain.
  static constexpr int window_cells = 56;
  // Cells of zero padding before and after every row: windows may start up to this far left of
  // the grid (and reach as far right of it).
  static constexpr int padding = 64;

  OccupancyBits(const Surface& surface, unsigned threads)
      : nx_(surface.nx()),
        ny_(surface.ny()),
        nz_(surface.nz()),
        row_bytes_(static_cast<std::size_t>((2 * padding + nx_ + 7) / 8 + 8)),
        bytes_(row_bytes_ * static_cast<std::size_t>(ny_) * static_cast<std::size_t>(nz_), 0) {
    parallel_for(static_cast<std::size_t>(ny_) * nz_, threads, 256, [&](std::size_t begin, std::size_t end) {
      for (std::size_t r = begin; r < end; ++r) {
        const int y = static_cast<int>(r % ny_), z = static_cast<int>(r / ny_);
        const std::uint8_t* labels = surface.label_row(y, z);
        std::uint8_t* row = bytes_.data() + r * row_bytes_;
        for (int x = 0; x < nx_; ++x)
          if ((labels[x] & 3) != Surface::outside)
            row[(x + padding) >> 3] |= static_cast<std::uint8_t>(1u << ((x + padding) & 7));
      }
    });
  }

  // Bit i is inside(x0 + i, y, z) for i < window_cells (cells beyond the grid read as outside).
  // Needs −padding ≤ x0 and x0 + window_cells ≤ nx + padding; y and z inside the grid.
  std::uint64_t window(int x0, int y, int z) const {
    const int bit = x0 + padding;
    const std::uint8_t* p = bytes_.data() + (static_cast<std::size_t>(z) * ny_ + y) * row_bytes_ + (bit >> 3);
    std::uint64_t w;
    std::memcpy(&w, p, sizeof w);
    if constexpr (std::endian::native == std::endian::big) w = __builtin_bswap64(w);
    return w >> (bit & 7);
  }

 private:
  int nx_, ny_, nz_;
  std::size_t row_bytes_;
  std::vector<std::uint8_t> bytes_;
};

// gather_outside from the occupancy bits: the outside cells of a ball around a voxel (every
// cell not inside, within the grid or beyond it) weighted by 1/|d|⁴, summed a ball row at a
// time from one window of bits per row instead of a branch per cell.
class BallOutside {
 public:
  // The ball of ball_offsets(radius); radius ≤ (window_cells − 1) / 2.
  BallOutside(const OccupancyBits& bits, const Surface& surface, double radius)
      : bits_(bits), nx_(surface.nx()), ny_(surface.ny()), nz_(surface.nz()) {
    const int reach = static_cast<int>(std::floor(std::min(radius, (OccupancyBits::window_cells - 1) / 2.0)));
    for (int dz = -reach; dz <= reach; ++dz)
      for (int dy = -reach; dy <= reach; ++dy) {
        const double rest = radius * radius - dy * dy - dz * dz;
        if (rest < 0) continue;
        const int half = std::min(reach, static_cast<int>(std::floor(std::sqrt(rest))));
        rows_.push_back({dy, dz, half, weight_.size()});
        for (int dx = -half; dx <= half; ++dx) {
          const double d2 = double(dx) * dx + dy * dy + dz * dz;
          const double w = d2 > 0 && d2 <= radius * radius ? 1.0 / (d2 * d2) : 0.0;
          weight_.push_back(w);
          length_weight_.push_back(std::sqrt(d2) * w);
        }
      }
  }

  void gather(int x, int y, int z, OutsideCells& cells) const {
    cells = OutsideCells{};
    for (const Row& row : rows_) {
      const int py = y + row.dy, pz = z + row.dz;
      const std::uint64_t mask = (std::uint64_t{1} << (2 * row.half + 1)) - 1;
      std::uint64_t outside = mask;  // rows beyond the grid: all outside
      if (py >= 0 && pz >= 0 && py < ny_ && pz < nz_) outside &= ~bits_.window(x - row.half, py, pz);
      const double* w = weight_.data() + row.first;
      const double* lw = length_weight_.data() + row.first;
      for (; outside; outside &= outside - 1) {
        const int b = std::countr_zero(outside);
        const double wb = w[b];
        cells.sum[0] += (b - row.half) * wb, cells.sum[1] += row.dy * wb, cells.sum[2] += row.dz * wb;
        cells.magnitude += lw[b];
      }
    }
  }

 private:
  struct Row {
    int dy, dz, half;
    std::size_t first;  // index of the row's dx = −half in weight_
  };
  const OccupancyBits& bits_;
  int nx_, ny_, nz_;
  std::vector<Row> rows_;
  std::vector<double> weight_,
      length_weight_;  // per row, dx = −half .. half: 1/|d|⁴ and |d|/|d|⁴ (0 at d = 0)
};

}  // namespace voxnorm::detail
