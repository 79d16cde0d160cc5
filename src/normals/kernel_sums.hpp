// Sums of a field of the section's grid over every asked voxel's neighbourhood, weighed by
// kernels of one parity on every axis, all at once by FFT correlation (FieldCorrelator): how
// `cubed`, `gaussian`, `covariance` and `pca` (BallMomentSums) sum at large radii, in a time set
// by the grid and not by the radius.
// Without FFTW (VOXNORM_WITH_FFTW=OFF) there is no such path: available() is false.
#pragma once

#include <array>
#include <span>
#include <vector>

#include "common/memory.hpp"
#include "voxnorm/surface.hpp"

namespace voxnorm::detail {

// k(d) = m(|d_x|, |d_y|, |d_z|) · Π sgn(d_a) over the odd axes, for |d_a| ≤ reach_a.
struct SymmetricKernel {
  std::array<bool, 3> odd{};
  HugeVector<double> octant;  // m for d ≥ 0: (reach_x + 1)·(reach_y + 1)·(reach_z + 1), x fastest
};

// A field for KernelSums: 1 at the cells where cell(x, y, z) holds, else 0.
template <typename Predicate>
HugeVector<double> cell_field(const Surface& surface, Predicate cell) {
  const std::size_t nx = static_cast<std::size_t>(surface.nx()), ny = static_cast<std::size_t>(surface.ny());
  HugeVector<double> field(nx * ny * static_cast<std::size_t>(surface.nz()), 0.0);
  for (int z = 0; z < surface.nz(); ++z)
    for (int y = 0; y < surface.ny(); ++y)
      for (int x = 0; x < surface.nx(); ++x)
        if (cell(x, y, z))
          field[static_cast<std::size_t>(x) + nx * (static_cast<std::size_t>(y) + ny * z)] = 1;
  return field;
}

class KernelSums {
 public:
  static bool available();

  // Σ_p field(p)·k(p − c) for every kernel and every voxel c of `voxels`, on `threads`. `field`:
  // one value per cell of the grid (x fastest); `reach`: the kernels' half-widths, at most the
  // grid's size − 1 on each axis.
  KernelSums(const Surface& surface, std::span<const double> field, std::array<int, 3> reach,
             const std::vector<SymmetricKernel>& kernels, std::span<const std::array<int, 3>> voxels,
             unsigned threads);

  // The voxel's index in `voxels`, or −1.
  int slot(int x, int y, int z) const { return slot_[cell(x, y, z)]; }
  // Kernel k's sum at the voxel of index `slot`.
  double sum(int slot, std::size_t k) const { return sums_[static_cast<std::size_t>(slot) * kernels_ + k]; }
  // A bound on |FFT sum − direct sum| for every sum: 2ε·log2(N)·(2‖f‖₂‖k‖₁ + ‖f‖₁‖k‖₂), N the
  // padded grid's cells, the largest over the kernels (twice the usual constant, as `tangent`'s).
  double noise() const { return noise_; }

  // Estimated cost on one core, in nanoseconds, of summing `kernels` kernels over a grid of `n`
  // cells a side with half-widths `reach` (the padded grid's transforms, whatever the radius;
  // infinite without FFTW or beyond the memory limit of FieldCorrelator::cost_ns). Not a
  // function of the thread count (see there).
  static double cost_ns(std::array<int, 3> n, std::array<int, 3> reach, std::size_t kernels);

  // ⌊radius⌋ on each axis, at most the grid's size − 1 there (offsets beyond never meet a cell).
  static std::array<int, 3> clipped_reach(const Surface& surface, double radius);

 private:
  std::size_t cell(int x, int y, int z) const {
    return static_cast<std::size_t>(x) +
           static_cast<std::size_t>(nx_) * (y + static_cast<std::size_t>(ny_) * z);
  }
  int nx_, ny_;
  std::size_t kernels_;
  HugeVector<int> slot_;
  HugeVector<double> sums_;
  double noise_ = 0;
};

}  // namespace voxnorm::detail
