// Feature-preserving smoothing of the `default` normals: each shell voxel's normal becomes the
// weighted mean of the normals of the shell voxels around it, where the weight falls with the
// distance (a Gaussian of σ = ρ/2 inside a ball of radius ρ = 4, whatever r) and with the angle
// between the two normals (a Gaussian of that angle, σ = 20°). On a smooth surface the
// neighbours agree and the mean averages out the voxel noise; across a sharp edge or between the
// two sides of a thin part they disagree and do not mix, so edges stay sharp and thin parts keep
// their sides. From the same neighbours the lean of the moments toward where the surface curves
// more is taken off (correct_leans, lean_off).
#include "smoothing.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <type_traits>

#include "common/cpu.hpp"
#include "common/parallel.hpp"
#include "estimators.hpp"
#include "smoothing_gather.hpp"

namespace voxnorm::detail {

ShellRows::ShellRows(const Surface& surface) : surface_(surface), shell_(surface.shell()) {
  // The shell is ordered x fastest, then y, then z: each grid row is one contiguous run.
  const std::size_t rows = static_cast<std::size_t>(surface.ny()) * static_cast<std::size_t>(surface.nz());
  begin_.assign(rows + 1, 0);
  for (const auto& p : shell_) ++begin_[row(p[1], p[2]) + 1];
  for (std::size_t r = 0; r < rows; ++r) begin_[r + 1] += begin_[r];
  bits_ = BitRows(surface.nx(), rows);
  for (const auto& p : shell_) bits_.set(row(p[1], p[2]), p[0]);
  word_rank_.assign(rows * bits_.words(), 0);
  for (std::size_t r = 0; r < rows; ++r) {
    std::uint32_t before = 0;
    for (std::size_t w = 0; w < bits_.words(); ++w) {
      word_rank_[r * bits_.words() + w] = before;
      before += static_cast<std::uint32_t>(bit_count(bits_.word(r, w)));
    }
  }
}

std::ptrdiff_t ShellRows::find(int x, int y, int z) const {
  if (x < 0 || y < 0 || z < 0 || x >= surface_.nx() || y >= surface_.ny() || z >= surface_.nz()) return -1;
  return window(x, y, z) & 1 ? static_cast<std::ptrdiff_t>(first_at(x, y, z)) : -1;
}

FeatureSmoothing::FeatureSmoothing(double radius, double angle_sigma_deg, Extensions extensions)
    : radius_(std::min(radius, (ShellRows::window_cells - 1) / 2.0)) {  // a row's run fits one window
  popcount_ = extensions != Extensions::none && cpu_features().popcount;
  avx_ = extensions == Extensions::avx && cpu_features().avx && cpu_features().popcount;
  radius = radius_;
  const double sigma = radius / 2;
  const double spatial_inverse = 1 / (2 * sigma * sigma);
  const double angle = angle_sigma_deg * M_PI / 180;
  // 1 − cos θ ≈ θ²/2, so exp(−(1 − cos θ)/(1 − cos σ)) ≈ exp(−θ²/(2σ²)) for small angles.
  angular_inverse_ = 1 / (1 - std::cos(angle));
  full_share_disagreement_ = 1 - std::cos(M_PI / 180);
  cos_face_ = std::cos(feature_face_deg * M_PI / 180);
  cos_edge_ = std::cos(feature_edge_deg * M_PI / 180);
  const int reach = static_cast<int>(std::floor(radius));
  std::vector<double> spatial;  // by squared distance
  for (int d2 = 0; d2 <= 3 * reach * reach; ++d2) spatial.push_back(std::exp(-d2 * spatial_inverse));
  // Per row offset (dy, dz): the largest |dx| inside the ball, or −1 when the row misses it.
  for (int dz = -reach; dz <= reach; ++dz)
    for (int dy = -reach; dy <= reach; ++dy) {
      const double rest = radius * radius - dy * dy - dz * dz;
      const int half = rest < 0 ? -1 : static_cast<int>(std::floor(std::sqrt(rest)));
      half_width_.push_back(half);
      row_mask_.push_back(rest < 0 ? 0 : (std::uint64_t{1} << (2 * half + 1)) - 1);
      row_first_.push_back(terms_.size() / terms_per_cell);
      for (int dx = -half; dx <= half; ++dx) {
        if (dx == 0 && dy == 0 && dz == 0) centre_ = terms_.size() / terms_per_cell;
        const double v = spatial[static_cast<std::size_t>(dx * dx + dy * dy + dz * dz)];
        for (double t : {v, v * dx, v * dy, v * dz, v * dx * dx, v * dy * dy, v * dz * dz, v * dx * dy,
                         v * dx * dz, v * dy * dz})
          terms_.push_back(t);
      }
    }
  for (int dz = -reach, offset = 0; dz <= reach; ++dz)
    for (int dy = -reach; dy <= reach; ++dy, ++offset) {
      const std::size_t o = static_cast<std::size_t>(offset);
      if (half_width_[o] < 0) continue;
      ball_rows_.push_back({dy, dz, half_width_[o], static_cast<std::uint32_t>(row_first_[o]), row_mask_[o]});
      widest_run_ = std::max(widest_run_, 2 * half_width_[o] + 1);
    }
  ball_cells_ = terms_.size() / terms_per_cell;
  terms_.insert(terms_.end(), 2, 0.0);
  for (int k = 0; k <= angular_steps * angular_range + 1; ++k)
    angular_table_.push_back(std::exp(-double(k) / angular_steps));
}

template <typename Visit>
void FeatureSmoothing::for_neighbours(const ShellRows& rows, const std::array<int, 3>& p, Visit visit) const {
  const int reach = static_cast<int>(std::floor(radius_));
  const int side = 2 * reach + 1;
  const int dy0 = std::max(-reach, -p[1]), dy1 = std::min(reach, rows.ny() - 1 - p[1]);
  for (int dz = std::max(-reach, -p[2]); dz <= std::min(reach, rows.nz() - 1 - p[2]); ++dz) {
    std::size_t r = rows.row(p[1] + dy0, p[2] + dz);  // consecutive in dy
    std::size_t offset = static_cast<std::size_t>((dz + reach) * side + dy0 + reach);
    for (int dy = dy0; dy <= dy1; ++dy, ++r, ++offset) {
      // The row's shell voxels within ±half of p.x: bits of one window, in shell order.
      const int half = half_width_[offset];
      if (half < 0) continue;
      std::uint64_t run = rows.window_in(r, p[0] - half) & row_mask_[offset];
      if (!run) continue;
      const std::size_t first = row_first_[offset];
      for (std::size_t j = rows.first_in(r, p[0] - half); run; run &= run - 1, ++j)
        visit(j, first + static_cast<std::size_t>(std::countr_zero(run)));
    }
  }
}

template <bool Face, bool Popcount>
Vec3 FeatureSmoothing::smooth_gathered(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i,
                                       double share, FaceSums* face, RowCache* cache) const {
  std::uint32_t index[gather_capacity + 16], cell[gather_capacity + 16];
  double agreements[gather_capacity + 16];
  const std::size_t n = gather_ball<Popcount>(rows, i, index, cell, cache);
  const Vec3& own = normals[i];
  // Every voxel of the ball (itself included) weighted as if it were a neighbour; the voxel's
  // own weight is 1 and the others' `share`, which is applied at the end. The conditions are
  // selects, so the loop has no branch that depends on the data.
  Vec3 sum{0, 0, 0};
  double smallest_dot = 1;
  for (std::size_t e = 0; e < n; ++e) {
    const Vec3& other = normals[index[e]];
    const double agreement = own[0] * other[0] + own[1] * other[1] + own[2] * other[2];
    agreements[e] = agreement;
    smallest_dot = std::min(smallest_dot, agreement > -0.5 ? agreement : 1.0);
    const double w = terms_[std::size_t{cell[e]} * terms_per_cell] * angular(1 - agreement);
    sum[0] += w * other[0], sum[1] += w * other[1], sum[2] += w * other[2];
  }
  const double self =
      terms_[centre_ * terms_per_cell] * angular(1 - (own[0] * own[0] + own[1] * own[1] + own[2] * own[2]));
  for (int a = 0; a < 3; ++a) sum[a] = share * sum[a] + (1 - share) * self * own[a];
  if constexpr (Face) {
    // The face sums only where refit_to_face will use them (near an edge), from the same cells:
    // the neighbours within feature_face_deg.
    FaceSums f;
    f.smallest_dot = smallest_dot;
    if (near_edge(f)) {
      typedef double Double2 __attribute__((vector_size(16)));
      static_assert(terms_per_cell % 2 == 0);
      Double2 face_sums[terms_per_cell / 2] = {};  // total, mean, second as in FaceSums
      int face_count = 0;
      for (std::size_t e = 0; e < n; ++e) {
        const double* terms = terms_.data() + std::size_t{cell[e]} * terms_per_cell;
        const bool same_face = agreements[e] >= cos_face_;
        const Double2 take = {same_face ? 1.0 : 0.0, same_face ? 1.0 : 0.0};
        for (std::size_t t = 0; t < terms_per_cell / 2; ++t) {
          Double2 v;
          std::memcpy(&v, terms + 2 * t, sizeof v);
          face_sums[t] += take * v;  // adding ±0 leaves a sum as it is
        }
        face_count += same_face;
      }
      double sums[terms_per_cell];
      std::memcpy(sums, face_sums, sizeof sums);
      f.set_terms(sums, face_count);
    }
    *face = f;
  }
  const Vec3 smoothed = unit_sum_or(sum, own);
  const double lean = lean_of(i, share);
  if (lean == 0) return smoothed;
  LeanSums lean_sums;
  for (std::size_t e = 0; e < n; ++e) add_lean(lean_sums, index[e], cell[e], agreements[e]);
  return lean_off(smoothed, own, lean_sums, lean);
}

#if defined(__x86_64__) || defined(__i386__)
#define VOXNORM_POPCOUNT_TARGET __attribute__((target("popcnt")))
#else
#define VOXNORM_POPCOUNT_TARGET
#endif

// The same code twice: counting bits (first_in, about 45 times a voxel) is one instruction with
// POPCNT and about 12 without (measured: smoothing of ta_omcv 8 % faster with it).
VOXNORM_POPCOUNT_TARGET Vec3 FeatureSmoothing::smooth_popcount(const ShellRows& rows,
                                                               std::span<const Vec3> normals, std::size_t i,
                                                               double share, FaceSums* face,
                                                               RowCache* cache) const {
  return face ? smooth_gathered<true, true>(rows, normals, i, share, face, cache)
              : smooth_gathered<false, true>(rows, normals, i, share, nullptr, cache);
}

Vec3 FeatureSmoothing::smooth_baseline(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i,
                                       double share, FaceSums* face, RowCache* cache) const {
  return face ? smooth_gathered<true, false>(rows, normals, i, share, face, cache)
              : smooth_gathered<false, false>(rows, normals, i, share, nullptr, cache);
}

VOXNORM_POPCOUNT_TARGET double FeatureSmoothing::curvature_popcount(const ShellRows& rows,
                                                                    std::span<const Vec3> normals,
                                                                    std::size_t i, RowCache* cache) const {
  return curvature_gathered<true>(rows, normals, i, cache);
}

double FeatureSmoothing::normals_curvature(const ShellRows& rows, std::span<const Vec3> normals,
                                           std::size_t i, RowCache* cache) const {
  if (widest_run_ <= 16 && ball_cells_ <= gather_capacity) {
    if (avx_) return curvature_avx(rows, normals, i, cache);
    return popcount_ ? curvature_popcount(rows, normals, i, cache)
                     : curvature_gathered<false>(rows, normals, i, cache);
  }
  return normals_curvature_walk(rows, normals, i);
}

template <bool Popcount>
Vec3 FeatureSmoothing::lean_gathered(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i,
                                     double lean, const Vec3& smoothed, RowCache* cache) const {
  std::uint32_t index[gather_capacity + 16], cell[gather_capacity + 16];
  const std::size_t n = gather_ball<Popcount>(rows, i, index, cell, cache);
  const Vec3& own = normals[i];
  LeanSums sums;
  for (std::size_t e = 0; e < n; ++e) {  // smooth_gathered's agreements and sums
    const Vec3& other = normals[index[e]];
    add_lean(sums, index[e], cell[e], own[0] * other[0] + own[1] * other[1] + own[2] * other[2]);
  }
  return lean_off(smoothed, own, sums, lean);
}

VOXNORM_POPCOUNT_TARGET Vec3 FeatureSmoothing::lean_popcount(const ShellRows& rows,
                                                             std::span<const Vec3> normals, std::size_t i,
                                                             double lean, const Vec3& smoothed,
                                                             RowCache* cache) const {
  return lean_gathered<true>(rows, normals, i, lean, smoothed, cache);
}

Vec3 FeatureSmoothing::lean_walk(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i,
                                 double lean, const Vec3& smoothed) const {
  const Vec3& own = normals[i];
  LeanSums sums;
  for_neighbours(rows, rows.shell()[i], [&](std::size_t j, std::size_t cell) {  // smooth_walk's
    const Vec3& other = normals[j];
    add_lean(sums, j, cell, own[0] * other[0] + own[1] * other[1] + own[2] * other[2]);
  });
  return lean_off(smoothed, own, sums, lean);
}

Vec3 FeatureSmoothing::take_off_lean(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i,
                                     double disagreement, const Vec3& smoothed, RowCache* cache) const {
  const double share = this->share(disagreement);
  const double lean = share == 0 ? 0.0 : lean_of(i, share);  // smooth() leaves a share of 0 alone
  if (lean == 0) return smoothed;
  if (widest_run_ <= 16 && ball_cells_ <= gather_capacity) {
    if (avx_) return lean_avx(rows, normals, i, lean, smoothed, cache);
    return popcount_ ? lean_popcount(rows, normals, i, lean, smoothed, cache)
                     : lean_gathered<false>(rows, normals, i, lean, smoothed, cache);
  }
  return lean_walk(rows, normals, i, lean, smoothed);
}

WideCurvatureFit::WideCurvatureFit(double radius)
    : reach_(static_cast<int>(std::floor(std::min(radius, (ShellRows::window_cells - 1) / 2.0)))),
      cos_edge_(std::cos(feature_edge_deg * M_PI / 180)) {
  const double r = std::min(radius, (ShellRows::window_cells - 1) / 2.0), sigma = r / 2;
  for (int dz = -reach_; dz <= reach_; ++dz)
    for (int dy = -reach_; dy <= reach_; ++dy) {
      const double rest = r * r - dy * dy - dz * dz;
      half_width_.push_back(rest < 0 ? -1 : static_cast<int>(std::floor(std::sqrt(rest))));
    }
  for (int d2 = 0; d2 <= 3 * reach_ * reach_; ++d2) weight_.push_back(std::exp(-d2 / (2 * sigma * sigma)));
}

template <bool Lattice, typename Visit>
bool WideCurvatureFit::for_ball(const ShellRows& rows, const std::array<int, 3>& p, Visit visit) const {
  const int side = 2 * reach_ + 1;
  for (int dz = std::max(-reach_, -p[2]); dz <= std::min(reach_, rows.nz() - 1 - p[2]); ++dz) {
    if (Lattice && ((p[2] + dz) & 1)) continue;
    for (int dy = std::max(-reach_, -p[1]); dy <= std::min(reach_, rows.ny() - 1 - p[1]); ++dy) {
      if (Lattice && ((p[1] + dy) & 1)) continue;
      const int half = half_width_[static_cast<std::size_t>((dz + reach_) * side + dy + reach_)];
      if (half < 0) continue;
      const std::size_t r = rows.row(p[1] + dy, p[2] + dz);
      std::uint64_t run = rows.window_in(r, p[0] - half) & ((std::uint64_t{1} << (2 * half + 1)) - 1);
      for (std::size_t j = rows.first_in(r, p[0] - half); run; run &= run - 1, ++j) {
        const int dx = std::countr_zero(run) - half;
        if (Lattice && ((p[0] + dx) & 1)) continue;
        if (!visit(j, dx, dy, dz)) return false;
      }
    }
  }
  return true;
}

bool WideCurvatureFit::one_face(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i) const {
  const Vec3& n = normals[i];
  return for_ball<false>(rows, rows.shell()[i],
                         [&](std::size_t j, int, int, int) { return dot(normals[j], n) >= cos_edge_; });
}

bool WideCurvatureFit::gradient(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i,
                                Vec3& gradient) const {
  const Vec3& n = normals[i];
  Vec3 e1, e2;
  tangent_frame(n, e1, e2);
  // Σ w·uᵃvᵇ (a + b ≤ 4), Σ w·h_u·uᵃvᵇ and Σ w·h_v·uᵃvᵇ (a + b ≤ 2), Σ w·(h_u² + h_v²), Σ w, Σ w².
  double s[5][5] = {}, pu[3][3] = {}, pv[3][3] = {}, slopes = 0, total = 0, squares = 0;
  std::size_t count = 0;
  const bool one_face = for_ball<true>(rows, rows.shell()[i], [&](std::size_t j, int dx, int dy, int dz) {
    const Vec3& m = normals[j];
    const double along = dot(m, n);
    if (!(along >= cos_edge_)) return false;  // not one face: the walk stops
    const double w = weight_[static_cast<std::size_t>(dx * dx + dy * dy + dz * dz)];
    const double u = dx * e1[0] + dy * e1[1] + dz * e1[2], v = dx * e2[0] + dy * e2[1] + dz * e2[2];
    const double inverse = -1 / along;
    const double hu = dot(m, e1) * inverse, hv = dot(m, e2) * inverse;  // the height's slopes
    const double wu = w * u, wv = w * v, wuu = wu * u, wuv = wu * v, wvv = wv * v;
    const double wuuu = wuu * u, wuuv = wuu * v, wuvv = wuv * v, wvvv = wvv * v;
    s[0][0] += w, s[1][0] += wu, s[0][1] += wv, s[2][0] += wuu, s[1][1] += wuv, s[0][2] += wvv;
    s[3][0] += wuuu, s[2][1] += wuuv, s[1][2] += wuvv, s[0][3] += wvvv;
    s[4][0] += wuuu * u, s[3][1] += wuuu * v, s[2][2] += wuuv * v, s[1][3] += wuvv * v, s[0][4] += wvvv * v;
    pu[0][0] += w * hu, pu[1][0] += wu * hu, pu[0][1] += wv * hu;
    pu[2][0] += wuu * hu, pu[1][1] += wuv * hu, pu[0][2] += wvv * hu;
    pv[0][0] += w * hv, pv[1][0] += wu * hv, pv[0][1] += wv * hv;
    pv[2][0] += wuu * hv, pv[1][1] += wuv * hv, pv[0][2] += wvv * hv;
    slopes += w * (hu * hu + hv * hv), total += w, squares += w * w;
    ++count;
    return true;
  });
  if (!one_face || count < min_voxels) return false;
  // The parameters (a₁, a₂, b₂₀, b₁₁, b₀₂, c₃₀, c₂₁, c₁₂, c₀₃) of h = a₁u + a₂v + b₂₀u² + b₁₁uv +
  // b₀₂v² + c₃₀u³ + c₂₁u²v + c₁₂uv² + c₀₃v³; each slope is a sum of monomials k·uᵃvᵇ in them.
  struct Term {
    double k;
    int a, b;
  };
  static constexpr Term none{0, 0, 0};
  static constexpr Term along_u[9] = {{1, 0, 0}, none,      {2, 1, 0}, {1, 0, 1}, none,
                                      {3, 2, 0}, {2, 1, 1}, {1, 0, 2}, none};  // h_u
  static constexpr Term along_v[9] = {none, {1, 0, 0}, none,      {1, 1, 0}, {2, 0, 1},
                                      none, {1, 2, 0}, {2, 1, 1}, {3, 0, 2}};  // h_v
  Eigen::Matrix<double, 9, 9> normal;
  Eigen::Matrix<double, 9, 1> right;
  for (int p = 0; p < 9; ++p) {
    for (int q = 0; q < 9; ++q) {
      const Term &up = along_u[p], &uq = along_u[q], &vp = along_v[p], &vq = along_v[q];
      normal(p, q) = up.k * uq.k * s[up.a + uq.a][up.b + uq.b] + vp.k * vq.k * s[vp.a + vq.a][vp.b + vq.b];
    }
    right(p) = along_u[p].k * pu[along_u[p].a][along_u[p].b] + along_v[p].k * pv[along_v[p].a][along_v[p].b];
  }
  const Eigen::LDLT<Eigen::Matrix<double, 9, 9>> solver(normal);
  if (solver.info() != Eigen::Success || !solver.isPositive()) return false;
  const Eigen::Matrix<double, 9, 1> x = solver.solve(right);
  // g = J x; its variance: the residual per weight and per slope × J (normal)⁻¹ Jᵀ × Σw²/Σw.
  Eigen::Matrix<double, 9, 2> jt = Eigen::Matrix<double, 9, 2>::Zero();
  jt(5, 0) = -3, jt(7, 0) = -1, jt(6, 1) = -1, jt(8, 1) = -3;
  const Eigen::Matrix<double, 2, 1> g = jt.transpose() * x;
  const double residual = std::max(0.0, slopes - x.dot(right));
  const double spread = (jt.transpose() * solver.solve(jt)).trace();
  const double variance = residual / (2 * total) * spread * squares / total;
  const double gg = g.squaredNorm();
  if (!x.allFinite() || !(gg > variance)) return false;
  const double shrink = 1 - variance / gg;
  for (int a = 0; a < 3; ++a) gradient[a] = shrink * (g(0) * e1[a] + g(1) * e2[a]);
  return true;
}

Vec3 FeatureSmoothing::take_off_lean_along(std::size_t i, double disagreement, const Vec3& smoothed,
                                           const Vec3& gradient) const {
  const double share = this->share(disagreement);
  double f = share == 0 ? 0.0 : lean_of(i, share);
  if (f == 0) return smoothed;
  const double turn = f * std::sqrt(dot(gradient, gradient));
  if (turn > max_lean_turn) f *= max_lean_turn / turn;
  return unit_sum_or(
      Vec3{smoothed[0] - f * gradient[0], smoothed[1] - f * gradient[1], smoothed[2] - f * gradient[2]},
      smoothed);
}

Vec3 FeatureSmoothing::smooth(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i,
                              double disagreement, FaceSums* face, RowCache* cache) const {
  if (widest_run_ <= 16 && ball_cells_ <= gather_capacity) {
    const double share = this->share(disagreement);
    if (face) *face = FaceSums{};
    if (share == 0) return normals[i];
    if (avx_) return smooth_avx(rows, normals, i, share, face, cache);
    return popcount_ ? smooth_popcount(rows, normals, i, share, face, cache)
                     : smooth_baseline(rows, normals, i, share, face, cache);
  }
  return smooth_walk(rows, normals, i, disagreement, face);
}

Vec3 FeatureSmoothing::smooth_walk(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i,
                                   double disagreement, FaceSums* face) const {
  const double share = this->share(disagreement);
  const auto& p = rows.shell()[i];
  const Vec3& own = normals[i];
  if (face) *face = FaceSums{};
  if (share == 0) return own;
  Vec3 sum{0, 0, 0};
  double smallest_dot = 1;
  // With `face`, the face sums are gathered in the same walk (used only where the walk finds an
  // edge, which on mechanical models is most voxels): per cell of the ball its terms are
  // tabulated (terms_). They go to locals, stored once per voxel:
  // the caller's FaceSums lives on its stack, near what other threads read (measured on the
  // smooth shapes: storing into it per neighbour made 2 threads about 25 % slower).
  // Two doubles a vector (GCC/Clang vector extensions): the ten face terms in five adds.
  typedef double Double2 __attribute__((vector_size(16)));
  static_assert(terms_per_cell % 2 == 0);
  Double2 face_sums[terms_per_cell / 2] = {};  // total, mean, second as in FaceSums
  int face_count = 0;
  const double lean = lean_of(i, share);
  LeanSums lean_sums;
  auto visit = [&](std::size_t j, std::size_t cell, auto gather_face) {
    const Vec3& other = normals[j];
    const double agreement = own[0] * other[0] + own[1] * other[1] + own[2] * other[2];
    if (lean != 0) add_lean(lean_sums, j, cell, agreement);
    if (agreement > -0.5) smallest_dot = std::min(smallest_dot, agreement);
    const double* terms = terms_.data() + cell * terms_per_cell;  // the cell's spatial weight first
    const double w = (cell == centre_ ? 1 : share) * terms[0] * angular(1 - agreement);
    sum[0] += w * other[0], sum[1] += w * other[1], sum[2] += w * other[2];
    if constexpr (decltype(gather_face)::value) {
      if (agreement < cos_face_) return;
      for (std::size_t t = 0; t < terms_per_cell / 2; ++t) {
        Double2 v;
        std::memcpy(&v, terms + 2 * t, sizeof v);
        face_sums[t] += v;
      }
      ++face_count;
    }
  };
  if (face) {
    for_neighbours(rows, p, [&](std::size_t j, std::size_t cell) { visit(j, cell, std::true_type{}); });
    FaceSums f;
    double sums[terms_per_cell];
    std::memcpy(sums, face_sums, sizeof sums);
    f.set_terms(sums, face_count);
    f.smallest_dot = smallest_dot;
    *face = f;
  } else {
    for_neighbours(rows, p, [&](std::size_t j, std::size_t cell) { visit(j, cell, std::false_type{}); });
  }
  const Vec3 smoothed = unit_sum_or(sum, own);
  return lean == 0 ? smoothed : lean_off(smoothed, own, lean_sums, lean);
}

void FeatureSmoothing::add_lean(LeanSums& sums, std::size_t j, std::size_t cell, double agreement) const {
  const FirstEstimate& e = estimates_[j];
  const double take = e.lean != 0 && agreement >= cos_edge_ ? 1.0 : 0.0;  // a select, not a branch
  const double* t = terms_.data() + cell * terms_per_cell;                // v, v·d, v·dᵢdⱼ
  double* s = sums.s;
  for (std::size_t k = 0; k < terms_per_cell; ++k) s[k] += take * t[k];
  for (std::size_t k = 0; k < 4; ++k) s[10 + k] += take * t[k] * e.curvature;
  s[14] += take * t[0] * e.curvature * e.curvature;
  s[15] += take * t[0] * t[0];
}

double FeatureSmoothing::lean_of(std::size_t i, double share) const {
  return estimates_.empty() ? 0.0 : estimates_[i].lean * share;
}

Vec3 FeatureSmoothing::lean_off(const Vec3& smoothed, const Vec3& n, const LeanSums& sums,
                                double lean) const {
  const double* s = sums.s;
  const double a0 = s[0];
  if (!(a0 > 0)) return smoothed;
  // A basis (e1, e2) of the tangent plane, and the sums in it: t = (e1·d, e2·d).
  Vec3 e1, e2;
  tangent_frame(n, e1, e2);
  const double second[3][3] = {{s[4], s[7], s[8]}, {s[7], s[5], s[9]}, {s[8], s[9], s[6]}};  // Σ v·d dᵀ
  auto quadratic = [&](const Vec3& p, const Vec3& q) {
    double sum = 0;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) sum += p[a] * second[a][b] * q[b];
    return sum;
  };
  auto along = [](const Vec3& e, const double* v) { return e[0] * v[0] + e[1] * v[1] + e[2] * v[2]; };
  // Normal equations of h ≈ h0 + g1·t1 + g2·t2, M x = r, solved by the inverse (cofactors).
  const double m00 = a0, m01 = along(e1, s + 1), m02 = along(e2, s + 1);
  const double m11 = quadratic(e1, e1), m12 = quadratic(e1, e2), m22 = quadratic(e2, e2);
  const double r[3] = {s[10], along(e1, s + 11), along(e2, s + 11)};
  const double c00 = m11 * m22 - m12 * m12, c01 = m02 * m12 - m01 * m22, c02 = m01 * m12 - m02 * m11;
  const double c11 = m00 * m22 - m02 * m02, c12 = m01 * m02 - m00 * m12, c22 = m00 * m11 - m01 * m01;
  const double det = m00 * c00 + m01 * c01 + m02 * c02;
  // Too few or too collinear neighbours to tell a slope (det relative to the spread's scale).
  if (!(det > 1e-9 * m00 * (m11 + m22) * (m11 + m22))) return smoothed;
  const double inverse[3][3] = {{c00 / det, c01 / det, c02 / det},
                                {c01 / det, c11 / det, c12 / det},
                                {c02 / det, c12 / det, c22 / det}};
  double x[3];
  for (int a = 0; a < 3; ++a) x[a] = inverse[a][0] * r[0] + inverse[a][1] * r[1] + inverse[a][2] * r[2];
  // The residual Σ v·(h − fit)² = Σ v·h² − xᵀ r (at the solution), and the variance of (g1, g2):
  // residual per weight × the trace of their block of M⁻¹ × Σv²/Σv.
  const double residual = s[14] - (x[0] * r[0] + x[1] * r[1] + x[2] * r[2]);
  const double variance = std::max(0.0, residual / a0) * (inverse[1][1] + inverse[2][2]) * s[15] / a0;
  const double gg = x[1] * x[1] + x[2] * x[2];
  if (!(gg > variance)) return smoothed;
  double f = lean * (1 - variance / gg);
  const double turn = f * std::sqrt(gg);
  if (turn > max_lean_turn) f *= max_lean_turn / turn;
  const Vec3 g{x[1] * e1[0] + x[2] * e2[0], x[1] * e1[1] + x[2] * e2[1], x[1] * e1[2] + x[2] * e2[2]};
  return unit_sum_or(Vec3{smoothed[0] - f * g[0], smoothed[1] - f * g[1], smoothed[2] - f * g[2]}, smoothed);
}

double FeatureSmoothing::CurvatureSums::curvature(const Vec3& n) const {
  if (leaves_face) return std::nan("");
  Vec3 e1, e2;
  tangent_frame(n, e1, e2);
  const double second[9] = {t[4], t[7], t[8], t[7], t[5], t[9], t[8], t[9], t[6]};  // Σ v·d dᵀ
  auto form = [](const double* M, const Vec3& x, const Vec3& y) {  // xᵀ M y, M row-major 3 × 3
    double sum = 0;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) sum += x[a] * M[3 * a + b] * y[b];
    return sum;
  };
  const Vec3 first{t[1], t[2], t[3]}, mass{m[0][0], m[1][0], m[2][0]};
  const double md[9] = {m[0][1], m[0][2], m[0][3], m[1][1], m[1][2], m[1][3], m[2][1], m[2][2], m[2][3]};
  const double u = dot(first, e1), v = dot(first, e2);
  const std::array<std::array<double, 3>, 3> g{{{t[0], u, v},
                                                {u, form(second, e1, e1), form(second, e1, e2)},
                                                {v, form(second, e1, e2), form(second, e2, e2)}}};
  const double det = determinant3(g);
  double along1[2], along2[2];  // the slopes of n·e1 and of n·e2 along (u, v)
  if (!fit_slopes(g, {dot(mass, e1), form(md, e1, e1), form(md, e1, e2)}, det, along1) ||
      !fit_slopes(g, {dot(mass, e2), form(md, e2, e1), form(md, e2, e2)}, det, along2))
    return std::nan("");
  return (along1[0] + along2[1]) / 2;
}

double FeatureSmoothing::normals_curvature_walk(const ShellRows& rows, std::span<const Vec3> normals,
                                                std::size_t i) const {
  CurvatureSums sums;
  const Vec3& n = normals[i];
  for_neighbours(rows, rows.shell()[i], [&](std::size_t j, std::size_t cell) {
    const Vec3& o = normals[j];
    sums.add(o, n[0] * o[0] + n[1] * o[1] + n[2] * o[2], terms_.data() + cell * terms_per_cell, cos_face_);
  });
  return sums.curvature(n);
}

template <bool Popcount>
double FeatureSmoothing::curvature_gathered(const ShellRows& rows, std::span<const Vec3> normals,
                                            std::size_t i, RowCache* cache) const {
  std::uint32_t index[gather_capacity + 16], cell[gather_capacity + 16];
  const std::size_t n = gather_ball<Popcount>(rows, i, index, cell, cache);
  CurvatureSums sums;
  const Vec3& own = normals[i];
  for (std::size_t e = 0; e < n; ++e) {
    const Vec3& o = normals[index[e]];
    sums.add(o, own[0] * o[0] + own[1] * o[1] + own[2] * o[2],
             terms_.data() + std::size_t{cell[e]} * terms_per_cell, cos_face_);
  }
  return sums.curvature(own);
}

bool FeatureSmoothing::near_edge(const FaceSums& face) const { return face.smallest_dot < cos_edge_; }

FaceFit fit_face(const FeatureSmoothing::FaceSums& face) {
  FaceFit fit;
  if (face.count < feature_min_line_voxels) return fit;
  double mean[3];
  for (int a = 0; a < 3; ++a) mean[a] = face.mean[a] / face.total;
  std::array<double, 9> covariance;
  const int pairs[6][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};
  for (int k = 0; k < 6; ++k) {
    const int a = pairs[k][0], b = pairs[k][1];
    covariance[3 * a + b] = covariance[3 * b + a] = face.second[k] / face.total - mean[a] * mean[b];
  }
  double smallest = 0, middle = 0;
  const Vec3 n = smallest_eigenvector(covariance, &smallest, &middle);
  const double trace = covariance[0] + covariance[4] + covariance[8], largest = trace - smallest - middle;
  // A plane needs centres spread in two directions (collinear ones leave it undefined).
  if (face.count >= feature_min_voxels && smallest <= feature_planarity * middle && middle > 1e-9 * largest) {
    fit.kind = FaceFit::plane;
    fit.direction = n;
    return fit;
  }
  if (!(middle <= feature_planarity * largest)) return fit;
  // The centres lie along a line (a sharp edge seen next to a corner, whose third face is in the
  // ball): no plane, but on a straight edge the normal is perpendicular to it. The line is C's
  // largest eigenvector, the smallest of trace·I − C (whose eigenvalues are the trace less C's).
  std::array<double, 9> reversed;
  for (int k = 0; k < 9; ++k) reversed[k] = (k % 4 == 0 ? trace : 0.0) - covariance[k];
  fit.kind = FaceFit::line;
  fit.direction = smallest_eigenvector(reversed);
  return fit;
}

Vec3 refit_to_face(const FaceFit& fit, const Vec3& smoothed) {
  static const double cos_turn = std::cos(feature_max_turn_deg * M_PI / 180);
  if (fit.kind == FaceFit::plane) {
    Vec3 n = fit.direction;
    if (dot(n, smoothed) < 0) n = {-n[0], -n[1], -n[2]};
    return dot(n, smoothed) >= cos_turn ? n : smoothed;
  }
  if (fit.kind != FaceFit::line) return smoothed;
  const Vec3& line = fit.direction;
  const double along = dot(smoothed, line);
  const Vec3 across = normalized_or_zero(
      Vec3{smoothed[0] - along * line[0], smoothed[1] - along * line[1], smoothed[2] - along * line[2]});
  return dot(across, smoothed) >= cos_turn ? across : smoothed;
}

Vec3 refit_to_face(const FeatureSmoothing::FaceSums& face, const Vec3& smoothed) {
  return refit_to_face(fit_face(face), smoothed);
}

}  // namespace voxnorm::detail
