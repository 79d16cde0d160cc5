// `covariance`'s and `pca`'s sums for all voxels at once by FFT (KernelSums), for radii whose
// balls make the per-voxel sums costly: the ball's moments of a field's cells (count, Σd, Σd⊗d:
// integers, so the FFT's sums rounded are exactly the direct ones). The orientation's ball is
// small at every radius (orientation_radius), so the estimators sum it directly.
#pragma once

#include <cmath>
#include <optional>
#include <span>
#include <vector>

#include "estimators.hpp"
#include "kernel_sums.hpp"

namespace voxnorm::detail {

class BallMomentSums {
 public:
  // Moments of `field` (one value per cell, 0 or 1) over the ball of `radius` around each voxel
  // (its centre included), for `voxels`, on `threads`.
  BallMomentSums(const Surface& surface, double radius, std::span<const double> field,
                 std::span<const std::array<int, 3>> voxels, unsigned threads) {
    // Moments: 1, |d_a| (odd on a), d_a² and |d_a·d_b| (odd on a and b). When every ball holds
    // the whole grid they are the field's global moments about the voxel: three sums for all.
    const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
    if (covers_grid(surface, radius)) {
      for (int z = 0; z < surface.nz(); ++z)
        for (int y = 0; y < surface.ny(); ++y)
          for (int x = 0; x < surface.nx(); ++x) {
            if (field[static_cast<std::size_t>(x) + static_cast<std::size_t>(surface.nx()) *
                                                        (y + static_cast<std::size_t>(surface.ny()) * z)] ==
                0)
              continue;
            const double p[3] = {double(x), double(y), double(z)};
            global_.count += 1;
            for (std::size_t a = 0; a < 3; ++a) {
              global_.first[a] += p[a];
              for (std::size_t b = 0; b < 3; ++b) global_.second[3 * a + b] += p[a] * p[b];
            }
          }
      global_moments_ = true;
    } else {
      const auto reach = KernelSums::clipped_reach(surface, radius);
      std::vector<SymmetricKernel> moments(10);
      for (SymmetricKernel& k : moments) k.octant.assign(octant_cells(reach), 0.0);
      for (std::size_t a = 0; a < 3; ++a) {
        moments[1 + a].odd[a] = true;
        moments[7 + a].odd[static_cast<std::size_t>(pairs[a][0])] = true;
        moments[7 + a].odd[static_cast<std::size_t>(pairs[a][1])] = true;
      }
      for_octant(reach, radius, [&](std::size_t i, const double d[3], int) {
        moments[0].octant[i] = 1;
        for (std::size_t a = 0; a < 3; ++a) {
          moments[1 + a].octant[i] = d[a];
          moments[4 + a].octant[i] = d[a] * d[a];
          moments[7 + a].octant[i] = d[pairs[a][0]] * d[pairs[a][1]];
        }
      });
      moment_sums_.emplace(surface, field, reach, moments, voxels, threads);
    }
  }

  // The voxel's moments, as OffsetMoments would add them cell by cell; false when the voxel was
  // not among `voxels`, or the FFT's rounding could reach half an integer.
  bool moments(int x, int y, int z, OffsetMoments& m) const {
    if (global_moments_) {  // Σ (p − c)(p − c)ᵀ = Σ p pᵀ − c (Σ p)ᵀ − (Σ p) cᵀ + n c cᵀ, in integers
      const double c[3] = {double(x), double(y), double(z)};
      const OffsetMoments& g = global_;
      m.count = g.count;
      for (std::size_t a = 0; a < 3; ++a) {
        m.first[a] = g.first[a] - g.count * c[a];
        for (std::size_t b = 0; b < 3; ++b)
          m.second[3 * a + b] =
              g.second[3 * a + b] - c[a] * g.first[b] - c[b] * g.first[a] + g.count * c[a] * c[b];
      }
      return true;
    }
    const int slot = moment_sums_->slot(x, y, z);
    if (slot < 0 || !(moment_sums_->noise() < 0.25)) return false;
    auto sum = [&](std::size_t k) { return std::round(moment_sums_->sum(slot, k)); };
    m.count = sum(0);
    const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
    for (std::size_t a = 0; a < 3; ++a) {
      m.first[a] = sum(1 + a);
      m.second[4 * a] = sum(4 + a);
      const std::size_t p = static_cast<std::size_t>(pairs[a][0]), q = static_cast<std::size_t>(pairs[a][1]);
      m.second[3 * p + q] = m.second[3 * q + p] = sum(7 + a);
    }
    return true;
  }

  // Whether `covariance` and `pca` should sum this way: asked to (`fft`, in a build with FFTW), or,
  // with `automatic`, when every ball holds the grid (the global moments: no FFT), or when the FFT
  // is cheaper than their direct sums for `voxels` voxels (a row of the ball at about 17 ns with
  // the bit rows, measured on ta_omcv; beyond them a cell at about 3 ns).
  static bool wanted(const Surface& surface, double radius, Summation summation, bool rows_usable,
                     std::size_t voxels) {
    if (voxels == 0) return false;
    if (summation != Summation::automatic) return summation == Summation::fft && KernelSums::available();
    if (covers_grid(surface, radius)) return true;
    if (!KernelSums::available()) return false;
    const int limit = std::max({surface.nx(), surface.ny(), surface.nz()}) - 1;
    const double per_voxel = rows_usable ? double(ball_row_count(radius)) * 17
                                         : double(ball_offset_count(radius, {limit, limit, limit})) * 3;
    const std::array<int, 3> n{surface.nx(), surface.ny(), surface.nz()};
    return double(voxels) * per_voxel >
           KernelSums::cost_ns(n, KernelSums::clipped_reach(surface, radius), 10);
  }

 private:
  // Whether the ball of `radius` around any cell holds every cell of the grid.
  static bool covers_grid(const Surface& surface, double radius) {
    const double dx = surface.nx() - 1, dy = surface.ny() - 1, dz = surface.nz() - 1;
    return dx * dx + dy * dy + dz * dz <= radius * radius;
  }
  static std::size_t octant_cells(const std::array<int, 3>& reach) {
    return static_cast<std::size_t>(reach[0] + 1) * (reach[1] + 1) * (reach[2] + 1);
  }
  // f(index, d, |d|²) for the octant's offsets d ≥ 0 within the ball.
  template <typename F>
  static void for_octant(const std::array<int, 3>& reach, double radius, F f) {
    const int ox = reach[0] + 1, oy = reach[1] + 1;
    for (int dz = 0; dz <= reach[2]; ++dz)
      for (int dy = 0; dy <= reach[1]; ++dy)
        for (int dx = 0; dx <= reach[0]; ++dx) {
          const int d2 = dx * dx + dy * dy + dz * dz;
          if (d2 > radius * radius) continue;
          const double d[3] = {double(dx), double(dy), double(dz)};
          f(static_cast<std::size_t>(dx + ox * (dy + oy * dz)), d, d2);
        }
  }

  std::optional<KernelSums> moment_sums_;
  bool global_moments_ = false;  // every ball holds the grid: the moments from global_
  OffsetMoments global_;         // the field's count, Σ p and Σ p pᵀ over the grid
};

}  // namespace voxnorm::detail
