// Rows of bits, one per cell, with zero padding on both sides of every row: a window of 56 cells
// of a row comes out of one unaligned 8-byte load, so reading a short run of a row costs a load
// and a shift instead of a branch per cell. The occupancy (OccupancyBits) and the shell
// (ShellRows) are kept this way.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "common/memory.hpp"

namespace voxnorm::detail {

class BitRows {
 public:
  // Cells a window() holds for certain.
  static constexpr int window_cells = 56;
  // Cells of zero padding before and after every row: windows may start up to this far left of
  // the row (and reach as far right of it).
  static constexpr int padding = 64;  // a multiple of 8: cell 0 starts a byte

  BitRows() = default;
  // `rows` rows of `cells` cells, all 0.
  BitRows(int cells, std::size_t rows)
      : words_(static_cast<std::size_t>((cells + 2 * padding + 63) / 64)),
        row_bytes_(8 * words_ + 8),
        bytes_(rows * row_bytes_, 0) {}

  // Sets cell x of a row. Rows are apart in memory: threads may set bits of different rows.
  void set(std::size_t row, int x) {
    const std::size_t bit = static_cast<std::size_t>(x + padding);
    bytes_[row * row_bytes_ + (bit >> 3)] |= static_cast<std::uint8_t>(1u << (bit & 7));
  }

  // Ors `bits` into cells x .. x + 7 of a row (bit i: cell x + i); x a multiple of 8.
  void set_eight(std::size_t row, int x, std::uint8_t bits) {
    bytes_[row * row_bytes_ + static_cast<std::size_t>(x + padding) / 8] |= bits;
  }

  // Bit i is cell x0 + i of the row for i < window_cells (cells beyond the row read as 0).
  // Needs −padding ≤ x0 and x0 + window_cells ≤ cells + padding.
  std::uint64_t window(std::size_t row, int x0) const {
    const std::size_t bit = static_cast<std::size_t>(x0 + padding);
    return load(bytes_.data() + row * row_bytes_ + (bit >> 3)) >> (bit & 7);
  }

  // The row's 64-bit word w: cells 64·w − padding onward.
  std::uint64_t word(std::size_t row, std::size_t w) const {
    return load(bytes_.data() + row * row_bytes_ + 8 * w);
  }
  std::size_t words() const { return words_; }  // per row, padding included

 private:
  static std::uint64_t load(const std::uint8_t* p) {
    std::uint64_t w;
    std::memcpy(&w, p, sizeof w);
    if constexpr (std::endian::native == std::endian::big) w = __builtin_bswap64(w);
    return w;
  }

  std::size_t words_ = 0;
  std::size_t row_bytes_ = 0;       // 8·words_ and one more word, for windows near the end
  HugeVector<std::uint8_t> bytes_;  // per row: its bits, little-endian, from cell −padding
};

}  // namespace voxnorm::detail
