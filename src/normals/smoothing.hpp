// Neighbour lookups among the shell voxels, and the feature-preserving smoothing of normals that
// `default` applies after its moment estimates (smoothing.cpp).
#pragma once

#include <array>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <utility>
#include <vector>

#include "bit_rows.hpp"
#include "common/memory.hpp"
#include "estimators.hpp"
#include "voxnorm/model.hpp"
#include "voxnorm/normal_table.hpp"
#include "voxnorm/surface.hpp"

namespace voxnorm::detail {

// The surface's shell list seen by grid row (y, z): memory proportional to the shell and the
// rows, not to the grid. Each row also holds its shell cells as bits, so that the shell voxels
// of a short run of a row come out of one load, and their indices from a population count.
class ShellRows {
 public:
  // Cells a window() holds for certain, and the zero padding before and after every row: a
  // window may start up to `padding` cells left of the grid.
  static constexpr int window_cells = BitRows::window_cells;
  static constexpr int padding = BitRows::padding;

  explicit ShellRows(const Surface& surface);
  // Index of (x, y, z) in surface.shell(), or −1.
  std::ptrdiff_t find(int x, int y, int z) const;
  std::pair<std::size_t, std::size_t> row_range(int y, int z) const {
    return {begin_[row(y, z)], begin_[row(y, z) + 1]};
  }
  // Bit i is whether (x0 + i, y, z) is a shell voxel, for i < window_cells (cells beyond the grid
  // are not). Needs −padding ≤ x0 ≤ nx and y, z inside the grid.
  std::uint64_t window(int x0, int y, int z) const { return window_in(row(y, z), x0); }
  // Index in surface.shell() of the first shell voxel of row (y, z) at or after x0 (same bounds).
  std::size_t first_at(int x0, int y, int z) const { return first_in(row(y, z), x0); }
  // The same by row index (y + ny·z; rows of one z are consecutive).
  std::size_t row(int y, int z) const {
    return static_cast<std::size_t>(y) +
           static_cast<std::size_t>(surface_.ny()) * static_cast<std::size_t>(z);
  }
  std::uint64_t window_in(std::size_t r, int x0) const { return bits_.window(r, x0); }
  // With Popcount, counted by __builtin_popcountll: for callers built for the POPCNT
  // instruction (see FeatureSmoothing::smooth).
  template <bool Popcount = false>
  std::size_t first_in(std::size_t r, int x0) const {
    const std::size_t bit = static_cast<std::size_t>(x0 + padding);
    const std::uint64_t below = (std::uint64_t{1} << (bit & 63)) - 1;
    const std::uint64_t word = bits_.word(r, bit >> 6) & below;
    return begin_[r] + word_rank_[r * bits_.words() + (bit >> 6)] +
           (Popcount ? static_cast<std::size_t>(__builtin_popcountll(word)) : bit_count(word));
  }
  // The set bits of a word: a few shifts and adds, where std::popcount would call libgcc on a
  // baseline x86-64 build (no POPCNT instruction).
  static std::size_t bit_count(std::uint64_t v) {
    v -= (v >> 1) & 0x5555555555555555u;
    v = (v & 0x3333333333333333u) + ((v >> 2) & 0x3333333333333333u);
    v = (v + (v >> 4)) & 0x0f0f0f0f0f0f0f0fu;
    return static_cast<std::size_t>((v * 0x0101010101010101u) >> 56);
  }
  const std::vector<std::array<int, 3>>& shell() const { return shell_; }
  int nx() const { return surface_.nx(); }
  int ny() const { return surface_.ny(); }
  int nz() const { return surface_.nz(); }
  const Surface& surface() const { return surface_; }

 private:
  const Surface& surface_;
  const std::vector<std::array<int, 3>>& shell_;
  HugeVector<std::size_t> begin_;        // per row: index of its first shell voxel; one past the end last
  BitRows bits_;                         // per row: its shell cells
  HugeVector<std::uint32_t> word_rank_;  // per row and word: the shell bits of the row before it
};

// The angle (σ of its Gaussian weight) over which two neighbours' normals stop mixing.
inline constexpr double feature_angle_deg = 20;
// The ball the smoothing averages over (voxels), and the lean fit with it, whatever the moments'
// radius: the noise it evens out is the voxels' own, set by the grid and not by r (until session
// 8 it was min(r, 4), so 3.54 at the default radius and 1.7 at the TS preset). Measured with
// `voxnorm eval` on the shapes, the shared meshes and 29 held-out ones (scripts/heldout-meshes.sh),
// with the lean taken off: 3.54 leaves more of the lean fit's noise (spheres 1.09°, against 0.97°
// at 4); 4.5 takes about 20 % more time for much the same accuracy (spheres 0.86°, the held-out
// meshes within 0.04°, but cow 10.00° against `cubed`'s 9.97°, 9.90° at 4); at r = 1.7 a ball of
// 4 lowers every family and mesh (spheres 3.29° → 1.87°).
inline constexpr double smoothing_radius = 4.0;

class FeatureSmoothing {
 public:
  // The most smooth() may use of what the processor has beyond the baseline (the tests cover
  // every way): nothing, POPCNT, or AVX (with POPCNT).
  enum class Extensions { none, popcount, avx };
  FeatureSmoothing(double radius, double angle_sigma_deg, Extensions extensions = Extensions::avx);
  // FaceSums is written per voxel on the caller's stack: on cache lines of its own, so that the
  // writes do not evict what other threads read (false sharing).
  // The shell voxels of the voxel's own face around it (see refit_to_face), gathered by smooth()
  // on the way: centres relative to the voxel, weighted by distance as the smoothing is.
  struct alignas(64) FaceSums {
    double total = 0, mean[3] = {0, 0, 0}, second[6] = {0, 0, 0, 0, 0, 0};
    int count = 0;
    // The smallest cosine between the voxel's normal and a neighbour's in the ball, leaving out
    // the other side of a thin part (cosine ≤ −0.5); 1 when the neighbours are not visited
    // (share 0).
    double smallest_dot = 1;
    // total, mean and second from the sums of the ten tabulated terms (terms_' order), and
    // the count of the cells they came from.
    void set_terms(const double* sums, int cells) {
      total = sums[0];
      for (int a = 0; a < 3; ++a) mean[a] = sums[1 + a];
      for (int k = 0; k < 6; ++k) second[k] = sums[4 + k];
      count = cells;
    }
  };
  // What smooth() keeps of one voxel's ball for the next voxel of the same grid row: each ball
  // row's window of shell bits and the index of its first shell voxel. A voxel further along x
  // shifts them (and counts the bits shifted out) instead of loading each window and counting its
  // rank anew: the same numbers, about half the gathering's work (most shell voxels follow
  // another in their row: 78 % on ta_omcv). One per thread, for consecutive calls.
  struct RowCache {
    static constexpr std::size_t capacity = 256;  // ball rows (a ball of 4 has 49)
    int x = 0, y = -1, z = -1;
    int shifted = 0;  // cells shifted since the windows were loaded
    std::uint64_t window[capacity];
    std::uint32_t first[capacity];
  };
  // The smoothed normal of shell voxel i, from the normals of every shell voxel; `disagreement`
  // (1 − cos) is between its estimates at the chosen and the finest scale. With `face`, also
  // the sums refit_to_face needs.
  // The face sums are gathered only where near_edge() holds (elsewhere total and count are 0).
  // `cache`, if given, carries the gathering from the previous call (see RowCache).
  Vec3 smooth(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i, double disagreement,
              FaceSums* face = nullptr, RowCache* cache = nullptr) const;
  // The same by walking the ball row by row and voxel by voxel, face sums always gathered: what
  // smooth() does for balls wider than its buffers, and its reference in the tests.
  Vec3 smooth_walk(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i, double disagreement,
                   FaceSums* face = nullptr) const;
  // Whether smooth() found an edge next to the voxel (its FaceSums are then gathered).
  bool near_edge(const FaceSums& face) const;

  // With `estimates` (each shell voxel's, FirstEstimate), smooth() also takes off each normal's
  // lean toward where the surface curves more. A moment of the occupancy weighted by a Gaussian
  // of σ leans, to first order, by σ²·∇H: H the mean curvature, ∇H its gradient along the
  // surface (measured on a digitized ellipsoid with exact sub-voxel occupancy, so without the
  // voxel noise: 2.9° at σ = 1.77, 1.2° at σ = 1). ∇H is the slope of a plane fitted by weighted
  // least squares to the curvatures of the ball's shell voxels whose normals are within
  // feature_edge_deg of the voxel's (the same piece of surface), weighted by distance as the
  // smoothing is, in the tangent plane; it is shrunk toward 0 by its own noise (from the fit's
  // residual: g·max(0, 1 − var(g)/|g|²)), so that where the curvature is constant up to noise
  // (spheres, cylinders, planes) nothing moves. The smoothed normal turns by FirstEstimate::lean
  // × share() × the shrunk gradient, at most max_lean_turn. Voxels whose lean is 0 are neither
  // corrected nor used.
  void correct_leans(std::span<const FirstEstimate> estimates) { estimates_ = estimates; }
  static constexpr double max_lean_turn = 0.2;  // radians
  // The curvature that the lean fit takes the gradient of, from the normals: the mean curvature
  // H at shell voxel i from the normals of the shell voxels in its ball (the first estimates),
  // weighted by distance as the smoothing is. Their components along the tangent plane (e1, e2)
  // fitted linearly against the position in it (u, v) give the shape operator, H = (∂(n·e1)/∂u +
  // ∂(n·e2)/∂v) / 2 (> 0 where convex; exact on a sphere, where n·e1 = u/R). NaN where the ball
  // leaves the voxel's face (a neighbour's normal beyond feature_face_deg of its own, other than
  // the other side of a thin part: a cosine ≤ −0.5) or the fit is singular.
  //
  // The occupancy's own curvature (the moments' Hessian, FirstEstimate::curvature) is noisier:
  // it comes from one voxel's moments at the chosen scale, this one from the normals of the ~60
  // voxels of the ball. estimate.cpp puts this one in its place where it is defined, read off the
  // smoothed normals since session 19 (off the first estimates before, as measured here). Measured in
  // session 16 (`voxnorm eval`, standard placement): spheres 0.97° → 0.91°, tori 1.34° → 1.30°,
  // ellipsoids 1.30° → 1.24°, capsules 1.44° → 1.39°, superellipsoids 1.67° → 1.57° (RA2
  // excess 0.33 → 0.31), bowls 1.59° → 1.57°; every family alike on seeds 1–7. The meshes'
  // RA2 excess 5.289 → 5.286 (the held-out ones 7.306 → 7.316, 6.236 → 6.238), flips the same.
  // Without the face test (the normals' curvature also next to edges and across creases) the
  // shared meshes measured about 5.41 and the held-out ones 7.50 and 6.40 (an early version).
  double normals_curvature(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i,
                           RowCache* cache = nullptr) const;
  double normals_curvature_walk(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i) const;

  // The lean that smooth() takes off with correct_leans, taken off `smoothed` instead: shell
  // voxel i's normal as smooth() returned it before correct_leans was given. The same neighbours,
  // the same fit and the same numbers as smooth()'s (test
  // FeatureSmoothing.TakingOffTheLeanAfterwardsIsTheSame), so that the curvatures whose gradient
  // it fits can be read off the smoothed normals (estimate.cpp). `normals` and `disagreement` as
  // smooth()'s.
  Vec3 take_off_lean(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i, double disagreement,
                     const Vec3& smoothed, RowCache* cache = nullptr) const;

  // `smoothed` turned against `gradient` (WideCurvatureFit's) by shell voxel i's lean, as
  // take_off_lean turns it: FirstEstimate::lean × share(disagreement), at most max_lean_turn.
  Vec3 take_off_lean_along(std::size_t i, double disagreement, const Vec3& smoothed,
                           const Vec3& gradient) const;

 private:
  double angular(double one_minus_cos) const;
  // The neighbours' say: where every scale gave the same normal (a flat face, away from its
  // edges) there is nothing to average out and they get none; it grows with the disagreement
  // (FirstEstimate::disagreement: between the chosen scale and the finest one, or where the
  // finest is kept, between it and the next), in full from 1°.
  double share(double disagreement) const { return std::min(1.0, disagreement / full_share_disagreement_); }
  static constexpr int angular_steps = 64, angular_range = 20;
  template <typename Visit>
  void for_neighbours(const ShellRows& rows, const std::array<int, 3>& p, Visit visit) const;
  // The shell voxels of the ball around p as (index, cell) pairs in for_neighbours' order,
  // without a branch per row or per voxel (rows of at most 8 cells, or 16 with Wide); their
  // count. Needs room for ball_cells_ + 16 entries. With `cache` (ball_rows_ within its
  // capacity), from the previous voxel's windows when p follows it in its grid row.
  // Inlined into their callers, so that smooth_popcount's instantiations use its instruction set.
  template <bool Wide, bool Popcount>
  [[gnu::always_inline]] inline std::size_t gather_neighbours(const ShellRows& rows,
                                                              const std::array<int, 3>& p,
                                                              std::uint32_t* index, std::uint32_t* cell,
                                                              RowCache* cache) const;
  // gather_neighbours for the ball's width around shell voxel i, and up to three entries past
  // the last that are the voxel itself in cell 0 (for the loops that read four at a time).
  template <bool Popcount>
  [[gnu::always_inline]] inline std::size_t gather_ball(const ShellRows& rows, std::size_t i,
                                                        std::uint32_t* index, std::uint32_t* cell,
                                                        RowCache* cache) const;
  template <bool Face, bool Popcount>
  [[gnu::always_inline]] inline Vec3 smooth_gathered(const ShellRows& rows, std::span<const Vec3> normals,
                                                     std::size_t i, double share, FaceSums* face,
                                                     RowCache* cache) const;
  // smooth_gathered on processors with POPCNT (x86-64: not in the baseline; elsewhere always).
  Vec3 smooth_popcount(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i, double share,
                       FaceSums* face, RowCache* cache) const;
  Vec3 smooth_baseline(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i, double share,
                       FaceSums* face, RowCache* cache) const;
  // The same with four neighbours at a time in AVX vectors (smoothing_avx.cpp).
#if defined(__x86_64__) || defined(__i386__)
#define VOXNORM_SMOOTHING_AVX_TARGET __attribute__((target("avx,popcnt")))
#else
#define VOXNORM_SMOOTHING_AVX_TARGET
#endif
  VOXNORM_SMOOTHING_AVX_TARGET Vec3 smooth_avx(const ShellRows& rows, std::span<const Vec3> normals,
                                               std::size_t i, double share, FaceSums* face,
                                               RowCache* cache) const;
  static constexpr std::size_t terms_per_cell = 10;  // per cell of the ball: see terms_
  // normals_curvature's sums over the face (see there) and H from them.
  struct CurvatureSums {
    double t[terms_per_cell] = {};  // Σ take·terms_ (v, v·d, v·dᵢdⱼ)
    double m[3][4] = {};            // per component a of the normals: Σ (take·m_a)·(v, v·d)
    bool leaves_face = false;
    // Adds a neighbour whose normal o agrees with the voxel's by `agreement` (its cosine) and
    // whose cell's terms are `terms` (take: o is on the face, a select and not a branch).
    void add(const Vec3& o, double agreement, const double* terms, double cos_face) {
      const bool on_face = agreement >= cos_face;
      leaves_face |= !on_face & (agreement > -0.5);
      const double take = on_face ? 1.0 : 0.0;
      for (std::size_t k = 0; k < terms_per_cell; ++k) t[k] += take * terms[k];
      for (int a = 0; a < 3; ++a) {
        const double weighted = take * o[a];
        for (int k = 0; k < 4; ++k) m[a][k] += weighted * terms[k];
      }
    }
    double curvature(const Vec3& n) const;
  };
  template <bool Popcount>
  [[gnu::always_inline]] inline double curvature_gathered(const ShellRows& rows,
                                                          std::span<const Vec3> normals, std::size_t i,
                                                          RowCache* cache) const;
  double curvature_popcount(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i,
                            RowCache* cache) const;
  VOXNORM_SMOOTHING_AVX_TARGET double curvature_avx(const ShellRows& rows, std::span<const Vec3> normals,
                                                    std::size_t i, RowCache* cache) const;
  // take_off_lean's ways, as smooth()'s: gathered (with or without POPCNT), in AVX, walked.
  template <bool Popcount>
  [[gnu::always_inline]] inline Vec3 lean_gathered(const ShellRows& rows, std::span<const Vec3> normals,
                                                   std::size_t i, double lean, const Vec3& smoothed,
                                                   RowCache* cache) const;
  Vec3 lean_popcount(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i, double lean,
                     const Vec3& smoothed, RowCache* cache) const;
  VOXNORM_SMOOTHING_AVX_TARGET Vec3 lean_avx(const ShellRows& rows, std::span<const Vec3> normals,
                                             std::size_t i, double lean, const Vec3& smoothed,
                                             RowCache* cache) const;
  Vec3 lean_walk(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i, double lean,
                 const Vec3& smoothed) const;
  // The lean fit's sums over the neighbours that take part: Σ v·(1, d, d dᵀ), Σ v·h·(1, d), Σ v·h²
  // and Σ v² (v the cell's spatial weight, h the neighbour's curvature), and adding one
  // neighbour (the same operations in every way of smoothing: the same numbers).
  // In one array: [0, 10) Σ take·terms_ (v, v·d, v·dᵢdⱼ), [10, 14) Σ (take·(v, v·d))·h,
  // 14 Σ ((take·v)·h)·h, 15 Σ (take·v)·v, with take 1 for the neighbours that take part, else 0.
  struct LeanSums {
    alignas(32) double s[16] = {};
  };
  void add_lean(LeanSums& sums, std::size_t j, std::size_t cell, double agreement) const;
  // The lean of shell voxel i to take off (0: none).
  double lean_of(std::size_t i, double share) const;
  // `smoothed` without the lean that the fit of `sums` around a voxel of normal `own` gives.
  Vec3 lean_off(const Vec3& smoothed, const Vec3& own, const LeanSums& sums, double lean) const;
  std::span<const FirstEstimate> estimates_;  // empty: no leans taken off
  double radius_, angular_inverse_, full_share_disagreement_, cos_face_, cos_edge_;
  bool popcount_, avx_;  // POPCNT and AVX are there and may be used
  // The row offsets that meet the ball, in order (dz, then dy): for gather_neighbours.
  struct BallRow {
    int dy, dz, half;
    std::uint32_t first;  // row_first_
    std::uint64_t mask;   // row_mask_
  };
  std::vector<BallRow> ball_rows_;
  int widest_run_ = 0;  // cells in the widest row of the ball
  std::size_t ball_cells_ = 0;
  // gather_neighbours' buffers: balls of up to 512 cells (radius up to about 4.9; wider ones walk).
  static constexpr std::size_t gather_capacity = 512;
  std::vector<int> half_width_;          // by row offset (dz, dy)
  std::vector<std::uint64_t> row_mask_;  // by row offset: the 2·half + 1 bits of the row's run
  // Per cell of the ball, row by row (row_first_: a row offset's first cell, dx = −half), the
  // spatial weight v and what a face neighbour there adds to FaceSums: v, v·d, v·dᵢ·dⱼ.
  std::vector<std::size_t> row_first_;
  std::vector<double> terms_;          // and two zeros after the last cell (12 from any cell can be read)
  std::size_t centre_ = 0;             // the cell d = 0
  std::vector<double> angular_table_;  // exp(−k / angular_steps)
};

// Next to a sharp edge the moments, which integrate the solid around the voxel, lean toward the
// edge by a few degrees for several cells: the ball sees the other face's solid. The shell voxel
// centres of the voxel's own face are not pulled that way: they lie in the face's digital plane.
// refit_to_face replaces the normal of a voxel that has an edge nearby (a neighbour in the
// smoothing ball whose normal is more than feature_edge_deg away, other than the opposite side
// of a thin part) by the plane through the shell voxels of its own face: the neighbours in the
// ball whose normals are within feature_face_deg of its own, weighted as the smoothing weighs
// distance. Both use the normals before smoothing; smooth() gathers them (FaceSums). The plane is used only
// where those centres are planar (smallest eigenvalue of their covariance at most feature_planarity of the
// middle one, and not all on one line), at least feature_min_voxels of them, and it turns the normal by at
// most feature_max_turn_deg; elsewhere (curved parts, corners) the smoothed normal stays, but for the
// line below.
inline constexpr double feature_edge_deg = 50;
inline constexpr double feature_face_deg = 25;
inline constexpr double feature_planarity = 0.1;
inline constexpr double feature_max_turn_deg = 20;
inline constexpr int feature_min_voxels = 8;
// Where they are no plane but lie along a line (middle eigenvalue at most feature_planarity of the
// largest), at least feature_min_line_voxels of them (four cells of a line, half the smoothing
// ball's width), the normal loses its component along the line (at most feature_max_turn_deg):
// on a straight edge the normal is perpendicular to the edge. This is what an edge voxel next to
// a cube's corner meets: its face cluster is the edge, and its moments lean 5.4° toward the
// corner's third face (exact since session 11; test FeatureRefit.EdgeVoxelsNextToACubeCorner...).
inline constexpr int feature_min_line_voxels = 5;

// The smoothed normal from the weighted sum of the neighbours' normals (`own` where the sum
// vanishes).
inline Vec3 unit_sum_or(const Vec3& sum, const Vec3& own) {
  const double length = std::sqrt(sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]);
  return length > 1e-12 ? Vec3{sum[0] / length, sum[1] / length, sum[2] / length} : own;
}

// Unit vectors e1, e2 with (e1, e2, n) a right-handed frame of the plane normal to unit n (the
// lean fit's, and the plane refit's).
inline void tangent_frame(const Vec3& n, Vec3& e1, Vec3& e2) {
  const Vec3 helper = std::abs(n[0]) < 0.6 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  e1 = unit_sum_or(cross(helper, n), Vec3{0, 0, 1});
  e2 = cross(n, e1);
}

inline double determinant3(const std::array<std::array<double, 3>, 3>& g) {
  return g[0][0] * (g[1][1] * g[2][2] - g[1][2] * g[2][1]) -
         g[0][1] * (g[1][0] * g[2][2] - g[1][2] * g[2][0]) +
         g[0][2] * (g[1][0] * g[2][1] - g[1][1] * g[2][0]);
}

// The slopes (coefficients of u and v) of the least-squares fit c0 + c1·u + c2·v to a value
// whose sums against (1, u, v) are `rhs`, G the sums of (1, u, v)(1, u, v)ᵀ and det its
// determinant; false when G is singular (the points on one line).
inline bool fit_slopes(const std::array<std::array<double, 3>, 3>& g, const std::array<double, 3>& rhs,
                       double det, double out[2]) {
  if (!(std::abs(det) > 1e-9 * std::max(1.0, g[1][1] * g[2][2]))) return false;
  for (int column = 1; column < 3; ++column) {
    auto m = g;
    for (int row = 0; row < 3; ++row) m[row][column] = rhs[row];
    out[column - 1] = determinant3(m) / det;
  }
  return true;
}

// A voxel's normal refitted to its face's plane (or `smoothed` where the plane is not used).
Vec3 refit_to_face(const FeatureSmoothing::FaceSums& face, const Vec3& smoothed);
// The same in two steps: what the face sums give (a plane, a line or nothing), which does not
// depend on the normal, and that applied to a normal (refit_to_face(face, n) is
// refit_to_face(fit_face(face), n)). estimate.cpp fits before the lean is taken off and applies
// after.
struct FaceFit {
  enum Kind : int { none, plane, line } kind = none;
  Vec3 direction{0, 0, 0};  // the plane's normal (either sign), or the line's direction
};
FaceFit fit_face(const FeatureSmoothing::FaceSums& face);
Vec3 refit_to_face(const FaceFit& fit, const Vec3& smoothed);

// The gradient of the mean curvature along the surface at a shell voxel, for the lean that
// FeatureSmoothing::take_off_lean_along takes off, fitted over a wide ball (estimate.cpp: of 8, else 6)
// in one step: the height field over the voxel's tangent plane as a cubic (h = a·t + tᵀBt + the
// four cubic terms, t = (u, v)), whose slopes are matched to the neighbours' normals by least
// squares, weighted by distance as the smoothing is (σ = radius/2); ∇H is then −(3c₃₀ + c₁₂,
// c₂₁ + 3c₀₃), the slope of −Δh/2 at the voxel. The lean fit of correct_leans takes the slope
// of a plane through curvatures that are themselves read over a ball of 4, blurred (on the
// superellipsoids' rolls, where that ball leaves the face and the moments' curvature is taken,
// by 0.02–0.05 at H 0.03–0.25) and noisy alike between neighbours; this sees farther and reads
// the third derivative off the normals directly. The fit reads only the ball's voxels whose x,
// y and z are all even (an eighth of them). Measured in session 20 (`voxnorm eval`), it is
// within 0.006° of the fit from all of them on each smooth family, and all of them took the
// 10⁶-voxel sphere from 1.8 to 4.2 s (measured with an earlier version of the walk).
class WideCurvatureFit {
 public:
  explicit WideCurvatureFit(double radius);
  // Whether the ball is one face: every normal in it within feature_edge_deg of the voxel's, the
  // other side of a thin part included (told at the first one that is not).
  bool one_face(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i) const;
  // The gradient at shell voxel i from `normals` (the smoothed ones, each shell voxel's). False,
  // and nothing to use, where the ball's even voxels are not one face, are fewer than min_voxels, or where
  // the gradient is within its own noise (|g|² ≤ var(g), from the fit's residual, as in the lean fit); else
  // the gradient, shrunk as the lean fit shrinks its own: g·(1 − var(g)/|g|²).
  bool gradient(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i, Vec3& gradient) const;
  static constexpr std::size_t min_voxels = 12;

 private:
  // visit(j, dx, dy, dz) for the ball's shell voxels (with Lattice, those with x, y and z even),
  // row by row, until a visit returns false (then false).
  template <bool Lattice, typename Visit>
  bool for_ball(const ShellRows& rows, const std::array<int, 3>& p, Visit visit) const;
  int reach_;
  double cos_edge_;
  std::vector<int> half_width_;  // by row offset (dz, dy), −1 where the row misses the ball
  std::vector<double> weight_;   // by squared distance
};
// The balls of WideCurvatureFit in estimate.cpp, the wider tried first.
inline constexpr double wide_lean_radii[2] = {8, 6};

inline double FeatureSmoothing::angular(double one_minus_cos) const {
  // exp(−t) for t = (1 − cos θ)/(1 − cos σ), from a table with linear interpolation (relative
  // error below 1e−5); beyond t = 20 the weight is below 2e−9 and taken as 0.
  const double t = std::max(0.0, one_minus_cos * angular_inverse_) * angular_steps;
  if (t >= angular_steps * angular_range) return 0;
  const auto k = static_cast<int>(t);  // t < 1280: int converts in one instruction (size_t needs a test)
  const double f = t - double(k);
  return angular_table_[k] + f * (angular_table_[k + 1] - angular_table_[k]);
}

}  // namespace voxnorm::detail
