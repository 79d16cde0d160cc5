// Internal interface of the estimators: one class per method (one file each), sharing the ball
// of neighbour offsets and the sign rules.
#pragma once

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <thread>
#include <vector>

#include "common/memory.hpp"
#include "common/parallel.hpp"
#include "voxnorm/normals.hpp"

namespace voxnorm::detail {

// The outside cells of an orientation ball around a voxel, summed (gather_outside): Σ w_i and
// Σ |w_i| of their offsets d_i weighted by 1/|d_i|⁴, and which of the 26 neighbours are outside
// (bit (dx + 1) + 3·(dy + 1) + 9·(dz + 1)).
struct OutsideCells {
  Vec3 sum{0, 0, 0};
  double magnitude = 0;
  std::uint32_t neighbours = 0;
  bool summed = true;  // false while only the neighbours are gathered (BallOutside::gather_neighbours)
  static constexpr std::uint32_t neighbour_bit(int dx, int dy, int dz) {
    return std::uint32_t{1} << ((dx + 1) + 3 * (dy + 1) + 9 * (dz + 1));
  }
};

// Per-thread working memory, so that no estimator allocates per voxel.
struct Scratch {
  std::vector<int> indices;
  OutsideCells outside;  // see gather_outside
};

// What `default`'s second stage (estimate.cpp) reads of a voxel's first estimate besides its
// normal.
struct FirstEstimate {
  // 1 − cos between the normal and the estimate at the finest scale or, where the finest
  // scale's normal is the one kept (`finest`: a larger scale disagrees with it; see
  // MultiScaleEstimator::finish), between that and the next scale's (0 for one-scale methods).
  double disagreement = 0;
  // The surface's mean curvature (1/voxels, > 0 where convex) from the smoothed occupancy around
  // the voxel, and how far the normal leans per unit of that curvature's gradient along the
  // surface (σ² where the normal is a Gaussian first moment's alone; 0: no lean to take off, and
  // the curvature not to be used). See FeatureSmoothing::correct_leans.
  double curvature = 0, lean = 0;
  bool finest = false;
};

class Estimator {
 public:
  virtual ~Estimator() = default;
  // A unit outward normal for the solid voxel (x, y, z) of the surface's section.
  virtual Vec3 normal_at(int x, int y, int z, Scratch& scratch) const = 0;
  // The normal and what else the estimator knows of it (FirstEstimate: all 0 by default).
  virtual Vec3 first_estimate(int x, int y, int z, Scratch& scratch, FirstEstimate* estimate) const {
    *estimate = FirstEstimate{};
    return normal_at(x, y, z, scratch);
  }
  // The normals (and, with `estimates`, the rest of first_estimate) of all `voxels` on
  // `threads`: first_estimate for each, or whatever gives the same numbers faster.
  virtual void estimate_all(std::span<const std::array<int, 3>> voxels, Vec3* normals,
                            FirstEstimate* estimates, unsigned threads) const;
};

// `voxels`: the voxels that will be asked for (lets an estimator choose how to sum, and prepare).
std::unique_ptr<Estimator> make_estimator(const Surface& surface, const NormalOptions& options,
                                          std::span<const std::array<int, 3>> voxels);

// Offsets d with 0 < |d| ≤ radius, nearest first, with |d|.
struct BallOffset {
  int dx, dy, dz;
  double length;
  double orientation_weight;  // 1/length⁴: an outside cell's weight in gather_outside
};
std::vector<BallOffset> ball_offsets(double radius);
// The same without the offsets beyond `limit` on some axis (|d_a| ≤ limit_a), in the same order:
// for a grid of limit_a + 1 cells a side, the offsets that can meet a cell.
std::vector<BallOffset> ball_offsets(double radius, std::array<int, 3> limit);
// How many offsets that is, without listing them.
std::size_t ball_offset_count(double radius, std::array<int, 3> limit);
// Rows (dy, dz) of the ball of `radius`: the ones BallRows and BallOutside visit.
std::size_t ball_row_count(double radius);

inline bool in_grid(const Surface& s, int x, int y, int z) {
  return x >= 0 && y >= 0 && z >= 0 && x < s.nx() && y < s.ny() && z < s.nz();
}
// Solid or enclosed cavity; cells beyond the grid are outside.
inline bool inside_cell(const Surface& s, int x, int y, int z) {
  return in_grid(s, x, y, z) && s.inside(x, y, z);
}

inline Vec3 normalized_or_zero(const Vec3& v) {
  const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (!(n > 1e-12)) return {0, 0, 0};
  return {v[0] / n, v[1] / n, v[2] / n};
}
inline double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

// The tangent method's sums at one voxel: the per-axis variation Σ|k_a| over the shell cells of
// the ball, and for one normal axis the quarter sums of k, split on the two locked axes a0 < a1:
// SW (d[a0] ≤ 0, d[a1] ≤ 0), NW (≤ 0, ≥ 0), SE (≥ 0, ≤ 0), NE (≥ 0, ≥ 0). The normal depends
// only on the quarters' differences: the FFT path computes just those of the first cross product,
// NE − SE and SW − SE, stored as NE and SW (SE and NW are 0).
struct TangentSums {
  Vec3 variation{0, 0, 0};
  std::array<Vec3, 4> quarters{};  // SW, NW, SE, NE
};

// The normal axis: the axis of least variation, the first of equal ones.
int tangent_normal_axis(const Vec3& variation);

// The paper's tangent-plane method (tangent.cpp).
class TangentPlaneEstimator : public Estimator {
 public:
  // Sums directly per voxel.
  TangentPlaneEstimator(const Surface& surface, double radius);
  // `summation`: direct, or fft (the whole grid at once by FFT convolutions, cost independent of
  // the radius; needs FFTW), automatic (and any other value) picks the cheaper by a cost model.
  // `voxels`: those that will be asked for; the FFT path sums them all here, on `threads`.
  TangentPlaneEstimator(const Surface& surface, double radius, Summation summation,
                        std::span<const std::array<int, 3>> voxels, unsigned threads);
  Vec3 normal_at(int x, int y, int z, Scratch& scratch) const override;
  // The kernel cache (built when direct summation first needs it).
  std::size_t cache_cells() const {
    ensure_cache();
    return kernel_.size();
  }
  std::size_t ball_cells() const {
    ensure_cache();
    return ball_cells_;
  }
  Summation strategy() const { return strategy_; }  // direct or fft
  // Voxels the FFT path summed directly after all: one of the method's decisions (normal axis,
  // zero cross product, a ray's cell) lay within the FFT's rounding bound of its threshold, or the
  // voxel was not among `voxels`. With them the two paths give the same normals.
  std::size_t direct_fallbacks() const { return fallbacks_.load(); }

  // One voxel's sums, directly; quarters for `axis`, or for the voxel's own normal axis when
  // axis < 0. False when no shell cell is in the ball (the sums are then 0).
  bool direct_sums(int x, int y, int z, int axis, TangentSums& sums, Scratch& scratch) const;
  // The same sums for many voxels by FFT (FFTW builds only; empty otherwise), as NE − SE and
  // SW − SE only (see TangentSums). `axes`: the normal axis per voxel, or empty for each voxel's own.
  HugeVector<TangentSums> fft_sums(std::span<const std::array<int, 3>> voxels, std::span<const int> axes,
                                   unsigned threads) const;
  // A bound on |FFT sum − direct sum| for every component of every sum (the FFT's rounding).
  double fft_noise() const;

 private:
  void ensure_cache() const;
  std::optional<Vec3> finish(int x, int y, int z, const TangentSums& sums, bool empty, double noise) const;
  std::size_t cell(int x, int y, int z) const {
    return static_cast<std::size_t>(x) +
           static_cast<std::size_t>(surface_.nx()) * (y + static_cast<std::size_t>(surface_.ny()) * z);
  }

  const Surface& surface_;
  double radius_;
  std::array<int, 3> reach_;  // ⌊r⌋ clipped to the grid: the cache spans (2·reach_a+1) cells per axis
  mutable std::once_flag cache_built_;
  mutable std::vector<Vec3> kernel_;  // (c−p)/|c−p|³ for offsets d = p − c with 0 < |d| ≤ r, else 0
  mutable std::size_t ball_cells_ = 0;    // offsets with a non-zero kernel
  double kernel_l1_ = 0, kernel_l2_ = 0;  // Σ|k(d)| and (Σ|k(d)|²)^½ over the ball clipped to the grid
  Summation strategy_ = Summation::direct;
  HugeVector<int> slot_;  // FFT path: per cell, its index in sums_, or −1
  HugeVector<TangentSums> sums_;
  double noise_ = 0;
  mutable std::atomic<std::size_t> fallbacks_{0};
};

// Whether this build has the FFT path (FFTW).
bool fft_available();

// Points away from the solid mass of the 26 neighbours, else along the open faces, else +z:
// the fallback for voxels whose neighbourhood gives no direction (isolated voxels, needles).
Vec3 local_mass_fallback(const Surface& surface, int x, int y, int z);

// Chooses the sign of an unsigned direction by casting rays both ways from the voxel centre and
// counting solid cells (paper §2.4): the side with fewer solids is outside.
Vec3 orient_by_ray_count(const Surface& surface, int x, int y, int z, Vec3 n);
// Its choice from the solid counts along n (`front`) and against it.
Vec3 orient_by_counts(Vec3 n, int front, int back);

// The deterministic choice between n and −n when nothing tells them apart: +z, then +y, then +x.
Vec3 prefer_sky(Vec3 n);

// The smallest ball orient_to_outside may look in: radius 2 holds the 26 neighbours, among which
// every shell voxel has an outside cell (a ball of 1.7, the TS preset, misses the corners, and a
// voxel exposed only there would get an arbitrary sign).
inline constexpr double min_orientation_radius = 2.0;
// The largest: the side of a surface is a local matter, and a larger ball reaches across thin
// walls to air that belongs to the other side (and, summed for every voxel, would cost as much
// as the normals themselves at large radii). Every method that orients by the outside looks in
// orientation_radius(r), which is r itself at the default radius 3.54.
inline constexpr double max_orientation_radius = 4.0;
inline double orientation_radius(double radius) {
  return std::clamp(radius, min_orientation_radius, max_orientation_radius);
}

// Orients an unsigned direction toward the outside found by the flood fill. When the outside
// cells among the 26 neighbours (the air the voxel touches) lie on one side of the plane through
// the voxel, that side; else the side that holds more of the ball's outside cells, weighed by
// distance (a thin wall, open on both sides alike, falls back to prefer_sky). `buffer`: working
// memory (gather_outside).
Vec3 orient_to_outside(const Surface& surface, const std::vector<BallOffset>& ball, int x, int y, int z,
                       Vec3 n, OutsideCells& buffer);

// The outside cells of `ball` around (x, y, z) (the flood fill's, plus everything beyond the
// grid), each as its offset d weighted by 1/|d|⁴, summed: what orient_to_outside weighs,
// gathered once so that several directions can be oriented against them.
void gather_outside(const Surface& surface, const std::vector<BallOffset>& ball, int x, int y, int z,
                    OutsideCells& cells);
// orient_to_outside from gathered cells.
Vec3 orient_by_outside(const OutsideCells& cells, Vec3 n);
// orient_to_outside's two steps. The first: +1 or −1 when the outside neighbours (bits as
// OutsideCells::neighbours) decide the side of n, 0 when they do not; the second, for that case,
// from the ball's sums (cells.sum and cells.magnitude).
int side_of_neighbours(std::uint32_t neighbours, const Vec3& n);
Vec3 orient_by_sums(const OutsideCells& cells, Vec3 n);

// For tests: the moments of one `default` scale of standard deviation σ at the voxels (mass,
// first moment, second moments xx yy zz xy xz yz), summed the given way.
std::vector<std::array<double, 10>> default_scale_moments(const Surface& surface,
                                                          std::span<const std::array<int, 3>> voxels,
                                                          double sigma, Summation summation,
                                                          unsigned threads);

// Mass, first and second moments of a set of offsets, and their covariance.
struct OffsetMoments {
  double count = 0;
  Vec3 first{0, 0, 0};
  std::array<double, 9> second{};
  void add(int dx, int dy, int dz) {
    const double d[3] = {double(dx), double(dy), double(dz)};
    count += 1;
    for (int a = 0; a < 3; ++a) {
      first[a] += d[a];
      for (int b = 0; b < 3; ++b) second[3 * a + b] += d[a] * d[b];
    }
  }
  std::array<double, 9> covariance() const {
    std::array<double, 9> c{};
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        c[3 * a + b] = second[3 * a + b] / count - first[a] * first[b] / (count * count);
    return c;
  }
};

// Unit eigenvector of the smallest eigenvalue of a symmetric 3×3 matrix (row-major).
Vec3 smallest_eigenvector(const std::array<double, 9>& m, double* smallest = nullptr,
                          double* middle = nullptr);

}  // namespace voxnorm::detail
