// The inside/outside occupancy of a section, one bit per cell, row by row: what the direct
// moment sums read. A window of 56 cells of a row comes out of one unaligned 8-byte load, so a
// neighbourhood row costs a load and a shift instead of one branch per cell.
#pragma once

#include <bit>
#include <cstdint>
#include <cstring>
#include <vector>

#include "common/parallel.hpp"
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

}  // namespace voxnorm::detail
