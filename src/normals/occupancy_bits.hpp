// The inside/outside occupancy of a section, one bit per cell, row by row (BitRows): what the
// direct moment sums and BallOutside read.
#pragma once

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "bit_rows.hpp"
#include "common/parallel.hpp"
#include "estimators.hpp"
#include "voxnorm/surface.hpp"

namespace voxnorm::detail {

class OccupancyBits {
 public:
  static constexpr int window_cells = BitRows::window_cells;
  static constexpr int padding = BitRows::padding;

  OccupancyBits(const Surface& surface, unsigned threads)
      : ny_(surface.ny()), bits_(surface.nx(), static_cast<std::size_t>(surface.ny()) * surface.nz()) {
    // Eight cells a step (ta_omcv on one thread: 17 µs, against 77 µs a cell at a time). On a
    // Kirov-size grid this is the pool's first region in a new process, where its helper threads
    // start: that is where they should start (see ThreadPool::try_run), so it stays parallel.
    const int nx = surface.nx();
    parallel_for(static_cast<std::size_t>(ny_) * surface.nz(), threads, 256,
                 [&](std::size_t begin, std::size_t end) {
                   for (std::size_t r = begin; r < end; ++r) {
                     const std::uint8_t* labels =
                         surface.label_row(static_cast<int>(r % ny_), static_cast<int>(r / ny_));
                     int x = 0;
                     if constexpr (std::endian::native == std::endian::little) {
                       for (; x + 8 <= nx; x += 8) {
                         static_assert(Surface::outside == 0);
                         // Bit 0 of each byte: its label is not outside (outside is 0, the
                         // labels' low two bits); gathered into one byte by a multiplication
                         // whose partial products never overlap.
                         std::uint64_t w;
                         std::memcpy(&w, labels + x, sizeof w);
                         w &= 0x0303030303030303u;
                         w = (w | w >> 1) & 0x0101010101010101u;
                         const auto eight = static_cast<std::uint8_t>((w * 0x0102040810204080u) >> 56);
                         if (eight) bits_.set_eight(r, x, eight);
                       }
                     }
                     for (; x < nx; ++x)
                       if ((labels[x] & 3) != Surface::outside) bits_.set(r, x);
                   }
                 });
  }

  // Bit i is inside(x0 + i, y, z) for i < window_cells (cells beyond the grid read as outside).
  // Needs −padding ≤ x0 and x0 + window_cells ≤ nx + padding; y and z inside the grid.
  std::uint64_t window(int x0, int y, int z) const {
    return bits_.window(
        static_cast<std::size_t>(z) * static_cast<std::size_t>(ny_) + static_cast<std::size_t>(y), x0);
  }

 private:
  int ny_;
  BitRows bits_;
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
        rows_.push_back({dy, dz, half, weight_.size(), 0});
        for (int dx = -half; dx <= half; ++dx) {
          if (std::abs(dx) <= 1 && std::abs(dy) <= 1 && std::abs(dz) <= 1)
            ball_neighbours_ |= OutsideCells::neighbour_bit(dx, dy, dz);
          const double d2 = double(dx) * dx + dy * dy + dz * dz;
          const double w = d2 > 0 && d2 <= radius * radius ? 1.0 / (d2 * d2) : 0.0;
          weight_.push_back(w);
          length_weight_.push_back(std::sqrt(d2) * w);
        }
      }
    // Rows of up to max_tabled_cells: their sums for every pattern of outside cells, one table
    // per distance dy² + dz² from the axis (the rows' weights depend on nothing else).
    tabled_ = 2 * reach + 1 <= max_tabled_cells;
    if (!tabled_) return;
    const std::size_t stride = std::size_t{1} << (2 * reach + 1);
    std::vector<int> classes(static_cast<std::size_t>(2 * reach * reach + 1), -1);
    for (Row& row : rows_) {
      int& c = classes[static_cast<std::size_t>(row.dy * row.dy + row.dz * row.dz)];
      if (c < 0) {
        c = static_cast<int>(table_.size() / stride);
        const int cells = 2 * row.half + 1;
        table_.resize(table_.size() + stride, RowSums{});
        RowSums* t = table_.data() + static_cast<std::size_t>(c) * stride;
        for (unsigned pattern = 0; pattern < (1u << cells); ++pattern)
          for (int b = 0; b < cells; ++b) {  // in bit order, as the loop over bits adds them
            if (!(pattern >> b & 1)) continue;
            const double wb = weight_[row.first + static_cast<std::size_t>(b)];
            t[pattern].dx_weight += (b - row.half) * wb;
            t[pattern].weight += wb;
            t[pattern].length_weight += length_weight_[row.first + static_cast<std::size_t>(b)];
          }
      }
      row.table = static_cast<std::size_t>(c) * stride;
    }
  }

  // All of the ball's outside cells around (x, y, z): gather_outside's sums and neighbours.
  void gather(int x, int y, int z, OutsideCells& cells) const {
    gather_neighbours(x, y, z, cells);
    gather_sums(x, y, z, cells);
  }

  // Starts `cells` for (x, y, z) with just its outside neighbours (sums not yet gathered).
  void gather_neighbours(int x, int y, int z, OutsideCells& cells) const {
    cells = OutsideCells{};
    cells.summed = false;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy) {
        const int py = y + dy, pz = z + dz;
        std::uint32_t outside = 7;  // rows beyond the grid: all outside
        if (py >= 0 && pz >= 0 && py < ny_ && pz < nz_)
          outside &= ~static_cast<std::uint32_t>(bits_.window(x - 1, py, pz));
        cells.neighbours |= outside << (3 * (dy + 1) + 9 * (dz + 1));
      }
    cells.neighbours &= ball_neighbours_;
  }

  // Adds the whole ball's sums to cells started by gather_neighbours.
  void gather_sums(int x, int y, int z, OutsideCells& cells) const {
    cells.summed = true;
    for (const Row& row : rows_) {
      const int py = y + row.dy, pz = z + row.dz;
      const std::uint64_t mask = (std::uint64_t{1} << (2 * row.half + 1)) - 1;
      std::uint64_t outside = mask;  // rows beyond the grid: all outside
      if (py >= 0 && pz >= 0 && py < ny_ && pz < nz_) outside &= ~bits_.window(x - row.half, py, pz);
      if (tabled_) {
        const RowSums& t = table_[row.table + outside];
        cells.sum[0] += t.dx_weight, cells.sum[1] += row.dy * t.weight, cells.sum[2] += row.dz * t.weight;
        cells.magnitude += t.length_weight;
      } else {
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
  }

  // orient_by_outside(gather's cells, n) from cells started by gather_neighbours at (x, y, z):
  // the ball is summed only when the neighbours do not decide, and then kept in cells.
  Vec3 orient(int x, int y, int z, const Vec3& n, OutsideCells& cells) const {
    if (const int side = side_of_neighbours(cells.neighbours, n))
      return side > 0 ? n : Vec3{-n[0], -n[1], -n[2]};
    if (!cells.summed) gather_sums(x, y, z, cells);
    return orient_by_sums(cells, n);
  }

 private:
  struct Row {
    int dy, dz, half;
    std::size_t first;  // index of the row's dx = −half in weight_
    std::size_t table;  // where its class's sums start in table_ (tabled_ only)
  };
  // Per pattern of a row's outside cells (bit b: dx = b − half): Σ dx·w, Σ w and Σ |d|·w.
  struct RowSums {
    double dx_weight = 0, weight = 0, length_weight = 0;
  };
  // Radius below 5: at most 512 patterns a class (128 at the default radius: 8 classes, 24 KB).
  static constexpr int max_tabled_cells = 9;
  const OccupancyBits& bits_;
  int nx_, ny_, nz_;
  std::vector<Row> rows_;
  std::uint32_t ball_neighbours_ = 0;  // the neighbours within the ball (bits as OutsideCells')
  bool tabled_ = false;
  std::vector<RowSums> table_;
  std::vector<double> weight_,
      length_weight_;  // per row, dx = −half .. half: 1/|d|⁴ and |d|/|d|⁴ (0 at d = 0)
};

}  // namespace voxnorm::detail
