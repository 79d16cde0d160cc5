// The first moment Σ_solid d·w(d) of a separable weight w(d) = g(dx)·g(dy)·g(dz) (truncated at
// ±reach on every axis) around every asked voxel, for the whole grid at once in three passes
// of one-dimensional sums, one axis each (`gaussian`'s "grid" path):
//   along z, every cell of the planes that hold a voxel: Z0 = Σ g(dz)·solid, Z1 = Σ dz·g(dz)·solid;
//   along y, the rows that hold a voxel: Y00 = Σ g(dy)·Z0, Y01 = Σ dy·g(dy)·Z0, Y10 = Σ g(dy)·Z1;
//   along x, at the voxels only: M1 = (Σ dx·g(dx)·Y00, Σ g(dx)·Y01, Σ g(dx)·Y10).
// The cost is set by the grid (each pass at most as many taps as the grid is wide), not by r:
// the same sums as the direct ones in another order, so they differ by rounding only (noise()).
#pragma once

#include <array>
#include <span>
#include <vector>

#include "common/memory.hpp"
#include "voxnorm/surface.hpp"

namespace voxnorm::detail {

class SeparableFirstMoments {
 public:
  // `weights`: g(d) for d in [−reach, reach].
  SeparableFirstMoments(const Surface& surface, const std::vector<double>& weights, int reach,
                        std::span<const std::array<int, 3>> voxels, unsigned threads);

  // The voxel's index in `voxels`, or −1.
  int slot(int x, int y, int z) const;
  // Component a of the first moment at the voxel of index `slot`.
  double first(int slot, std::size_t a) const { return first_[static_cast<std::size_t>(slot) * 3 + a]; }
  // A bound on |these sums − the direct sums| (rounding of sums of products of the weights).
  double noise() const { return noise_; }

  // Estimated cost in nanoseconds on one core of the passes for `voxels` voxels (as many planes
  // and rows as they could hold): 0.25 ns a tap over the planes and rows (vector loops), 0.8 ns
  // a tap at the voxels, and 0.2 ms to set up (ta_omcv, one thread: 1.3 ms at r = 3.54, 5.3 ms
  // at r = 100, one run each). Not a function of the thread count, like the costs it is
  // compared with: the way of summing must not change with the threads (it changes rounding).
  static double cost_ns(const Surface& surface, int reach, std::size_t voxels);

 private:
  int nx_, ny_, nz_;
  HugeVector<int> slot_;      // per cell: the voxel's index, or −1
  HugeVector<double> first_;  // 3 per voxel
  double noise_ = 0;
};

}  // namespace voxnorm::detail
