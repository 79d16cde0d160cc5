// FeatureSmoothing::gather_neighbours, for smoothing.cpp and smoothing_avx.cpp (which builds it
// for AVX processors).
#pragma once

#include <array>
#include <cstdint>
#include <cstring>

#include "smoothing.hpp"

namespace voxnorm::detail {

// For each byte: the positions of its set bits from the lowest (the rest 0), and their count.
struct ByteBits {
  std::array<std::uint32_t, 8> positions;
  std::uint32_t count;
};
inline constexpr std::array<ByteBits, 256> byte_bits = [] {
  std::array<ByteBits, 256> table{};
  for (unsigned v = 0; v < 256; ++v)
    for (unsigned b = 0; b < 8; ++b)
      if (v >> b & 1) table[v].positions[table[v].count++] = b;
  return table;
}();

template <bool Wide, bool Popcount>
inline std::size_t FeatureSmoothing::gather_neighbours(const ShellRows& rows, const std::array<int, 3>& p,
                                                       std::uint32_t* index, std::uint32_t* cell,
                                                       RowCache* cache) const {
  // A row's shell voxels within ±half of p.x are one window's bits, and their indices are
  // consecutive from first_in(); each byte of bits becomes up to 8 entries written at once, of
  // which the count of its set bits are kept (the next row's overwrite the rest).
  std::size_t n = 0;
  const unsigned ny = static_cast<unsigned>(rows.ny()), nz = static_cast<unsigned>(rows.nz());
  if (cache && ball_rows_.size() > RowCache::capacity) cache = nullptr;
  // Further along the cached voxel's grid row, by `step` cells, while the windows loaded for it
  // still hold the widest run (window_cells − the cells shifted out).
  const int step = cache && p[1] == cache->y && p[2] == cache->z ? p[0] - cache->x : 0;
  const bool shift = step > 0 && cache->shifted + step <= ShellRows::window_cells - widest_run_;
  if (cache) {
    cache->shifted = shift ? cache->shifted + step : 0;
    cache->x = p[0], cache->y = p[1], cache->z = p[2];
  }
  const std::uint64_t below_step = shift ? (std::uint64_t{2} << (step - 1)) - 1 : 0;  // step < 56
  for (std::size_t k = 0; k < ball_rows_.size(); ++k) {
    const BallRow& b = ball_rows_[k];
    std::uint64_t window;
    std::uint32_t j0;
    if (shift) {
      // The cells shifted out are the shell voxels before the new window's first cell.
      const std::uint64_t old = cache->window[k];
      const std::uint64_t out = old & below_step;
      j0 = cache->first[k] +
           static_cast<std::uint32_t>(Popcount ? __builtin_popcountll(out) : ShellRows::bit_count(out));
      window = old >> step;
    } else {
      const int y = p[1] + b.dy, z = p[2] + b.dz;
      if (static_cast<unsigned>(y) >= ny || static_cast<unsigned>(z) >= nz) {
        if (cache) cache->window[k] = 0, cache->first[k] = 0;  // no cells: none to shift in
        continue;
      }
      const std::size_t r = rows.row(y, z);
      const int x0 = p[0] - b.half;
      window = rows.window_in(r, x0);
      j0 = static_cast<std::uint32_t>(rows.first_in<Popcount>(r, x0));
    }
    if (cache) cache->window[k] = window, cache->first[k] = j0;
    const std::uint64_t run = window & b.mask;
    auto expand = [&](unsigned byte, std::uint32_t j, std::uint32_t c) {
      // Four lanes a vector (GCC/Clang vector extensions): 8 entries in four adds and stores.
      typedef std::uint32_t U32x4 __attribute__((vector_size(16)));
      const ByteBits& bits = byte_bits[byte];
      U32x4 low, high;
      std::memcpy(&low, bits.positions.data(), sizeof low);
      std::memcpy(&high, bits.positions.data() + 4, sizeof high);
      const U32x4 base = {c, c, c, c}, first = {j, j + 1, j + 2, j + 3}, next = first + 4;
      low += base, high += base;
      std::memcpy(cell + n, &low, sizeof low);
      std::memcpy(cell + n + 4, &high, sizeof high);
      std::memcpy(index + n, &first, sizeof first);
      std::memcpy(index + n + 4, &next, sizeof next);
      n += bits.count;
      return bits.count;
    };
    const std::uint32_t low = expand(static_cast<unsigned>(run & 0xff), j0, b.first);
    // Only the ball's middle rows are wider than 8 cells (with a ball of 4, one row of 49): a
    // branch taken the same way for every voxel.
    if constexpr (Wide)
      if (b.half >= 4) expand(static_cast<unsigned>(run >> 8 & 0xff), j0 + low, b.first + 8);
  }
  return n;
}

template <bool Popcount>
inline std::size_t FeatureSmoothing::gather_ball(const ShellRows& rows, std::size_t i, std::uint32_t* index,
                                                 std::uint32_t* cell, RowCache* cache) const {
  const auto& p = rows.shell()[i];
  const std::size_t n = widest_run_ > 8 ? gather_neighbours<true, Popcount>(rows, p, index, cell, cache)
                                        : gather_neighbours<false, Popcount>(rows, p, index, cell, cache);
  for (std::size_t e = n; e < n + 3; ++e) index[e] = static_cast<std::uint32_t>(i), cell[e] = 0;
  return n;
}

}  // namespace voxnorm::detail
