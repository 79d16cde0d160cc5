#include "plane_refit.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <optional>

#include "common/parallel.hpp"
#include "estimators.hpp"

namespace voxnorm::detail {
namespace {

constexpr std::size_t radius_count = std::size(plane_refit_radii);

// The rows (dy, dz) of the balls, each with the x half-width it has in ball k and in ball k − 1
// (−1: not in it), so that ball k adds only its new cells to ball k − 1's sums.
struct BallRow {
  int dy, dz, half, previous;
};

// Ball k's rows, dz outer and dy inner, and where each dz's rows begin.
struct BallRows {
  std::vector<BallRow> rows;
  std::vector<std::size_t> dz_begin;  // 2·reach + 2 entries: dz = −reach .. reach, then the end
  int reach = 0;
};

const std::array<BallRows, radius_count>& ball_rows() {
  static const auto rows = [] {
    std::array<BallRows, radius_count> by_ball;
    auto half_width = [](double radius, int dy, int dz) {
      const double rest = radius * radius - dy * dy - dz * dz;
      return rest < 0 ? -1 : static_cast<int>(std::floor(std::sqrt(rest)));
    };
    for (std::size_t k = 0; k < radius_count; ++k) {
      const double radius = plane_refit_radii[k];
      BallRows& ball = by_ball[k];
      ball.reach = static_cast<int>(std::floor(radius));
      for (int dz = -ball.reach; dz <= ball.reach; ++dz) {
        ball.dz_begin.push_back(ball.rows.size());
        for (int dy = -ball.reach; dy <= ball.reach; ++dy) {
          const int half = half_width(radius, dy, dz);
          const int previous = k == 0 ? -1 : half_width(plane_refit_radii[k - 1], dy, dz);
          if (half > previous) ball.rows.push_back({dy, dz, half, previous});
        }
      }
      ball.dz_begin.push_back(ball.rows.size());
    }
    return by_ball;
  }();
  return rows;
}

// The face's sums over the cells gathered so far: centres d relative to the voxel (integers,
// so exact), normals m.
struct FaceMoments {
  long count = 0;
  std::array<long, 3> d{};     // Σ d
  std::array<long, 6> dd{};    // Σ d dᵀ: xx, yy, zz, xy, xz, yz
  std::array<double, 3> m{};   // Σ m
  std::array<double, 9> md{};  // Σ m dᵀ (row: m's component)
  // With_normals: also m and m dᵀ (needed only up to plane_turn_radius).
  template <bool With_normals>
  void add(const std::array<int, 3>& o, const Vec3& normal) {
    ++count;
    d[0] += o[0], d[1] += o[1], d[2] += o[2];
    dd[0] += o[0] * o[0], dd[1] += o[1] * o[1], dd[2] += o[2] * o[2];
    dd[3] += o[0] * o[1], dd[4] += o[0] * o[2], dd[5] += o[1] * o[2];
    if constexpr (With_normals)
      for (int a = 0; a < 3; ++a) {
        m[a] += normal[a];
        for (int b = 0; b < 3; ++b) md[3 * a + b] += normal[a] * o[b];
      }
  }
  std::array<double, 9> second() const {  // Σ d dᵀ, row-major
    return {double(dd[0]), double(dd[3]), double(dd[4]), double(dd[3]), double(dd[1]),
            double(dd[5]), double(dd[4]), double(dd[5]), double(dd[2])};
  }
};

// xᵀ M y for a row-major 3 × 3 M.
double form(const std::array<double, 9>& M, const Vec3& x, const Vec3& y) {
  double s = 0;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) s += x[a] * M[3 * a + b] * y[b];
  return s;
}

// The plane of the face's sums if it passes the header's tests at `radius` (oriented like n).
bool digital_plane(const FaceMoments& f, double radius, const Vec3& n, const Vec3& e1, const Vec3& e2,
                   Vec3& plane) {
  if (f.count < 10) return false;
  const double c = double(f.count);
  const double mean[3] = {double(f.d[0]) / c, double(f.d[1]) / c, double(f.d[2]) / c};
  const std::array<double, 9> second = f.second();
  std::array<double, 9> covariance;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) covariance[3 * a + b] = second[3 * a + b] / c - mean[a] * mean[b];
  double smallest = 0;
  const Vec3 v = smallest_eigenvector(covariance, &smallest);
  const double thickness = std::abs(v[0]) + std::abs(v[1]) + std::abs(v[2]);  // |v|₁
  if (c < plane_min_fill * M_PI * radius * radius * thickness) return false;
  if (!(smallest <= thickness * thickness / 12 + plane_margin / radius)) return false;
  const double along = dot(v, n);
  if (std::abs(along) < std::cos(plane_max_change_deg * M_PI / 180)) return false;
  if (radius > plane_turn_radius) {  // wide enough for the slab alone to show a curvature
    plane = along > 0 ? v : Vec3{-v[0], -v[1], -v[2]};
    return true;
  }
  // The normals' components along e1 and e2, fitted linearly against the position (u, v).
  const Vec3 d{double(f.d[0]), double(f.d[1]), double(f.d[2])};
  const double su = dot(d, e1), sv = dot(d, e2);
  const std::array<std::array<double, 3>, 3> g{{{c, su, sv},
                                                {su, form(second, e1, e1), form(second, e1, e2)},
                                                {sv, form(second, e1, e2), form(second, e2, e2)}}};
  const double det = determinant3(g);
  const Vec3 m{f.m[0], f.m[1], f.m[2]};
  double ja[2], jb[2];
  if (!fit_slopes(g, {dot(m, e1), form(f.md, e1, e1), form(f.md, e1, e2)}, det, ja) ||
      !fit_slopes(g, {dot(m, e2), form(f.md, e2, e1), form(f.md, e2, e2)}, det, jb))
    return false;
  const double turn = std::sqrt(ja[0] * ja[0] + ja[1] * ja[1] + jb[0] * jb[0] + jb[1] * jb[1]) * radius;
  if (!(turn <= plane_max_turn_across_deg * M_PI / 180)) return false;
  plane = along > 0 ? v : Vec3{-v[0], -v[1], -v[2]};
  return true;
}

// Calls visit(j, d) for the shell voxels j of row p + (·, dy, dz) from x = p.x + x0 to p.x + x1,
// d their offset from p.
template <typename Visit>
void for_row_segment(const ShellRows& rows, const std::array<int, 3>& p, int dy, int dz, int x0, int x1,
                     Visit&& visit) {
  const int y = p[1] + dy, z = p[2] + dz;
  if (y < 0 || y >= rows.ny() || z < 0 || z >= rows.nz()) return;
  x0 = std::max(p[0] + x0, 0), x1 = std::min(p[0] + x1, rows.nx() - 1);
  if (x0 > x1) return;
  const auto& shell = rows.shell();
  const std::size_t last = rows.row_range(y, z).second;
  for (std::size_t j = rows.first_at(x0, y, z); j < last && shell[j][0] <= x1; ++j)
    visit(j, std::array<int, 3>{shell[j][0] - p[0], dy, dz});
}

// The cells within `reach` of a plane v·d = level (d relative to the voxel): the slab of a
// digital plane (|v|₁ thick) widened by plane_slab.
struct Slab {
  Vec3 v{0, 0, 0};
  double level = 0, reach = 0;
  // The dy of the rows at height dz whose cells within `radius` can meet the slab; false: none.
  bool rows(int dz, double radius, int& low, int& high) const {
    const double c = v[2] * dz - level, bound = reach + std::abs(v[0]) * radius;
    if (std::abs(v[1]) < 1e-9) {
      low = std::numeric_limits<int>::min(), high = std::numeric_limits<int>::max();
      return std::abs(c) <= bound;
    }
    double a = (-bound - c) / v[1], b = (bound - c) / v[1];
    if (a > b) std::swap(a, b);
    low = static_cast<int>(std::max(std::ceil(a), -1e9)),
    high = static_cast<int>(std::min(std::floor(b), 1e9));
    return low <= high;
  }
  // [x0, x1] narrowed to the row's cells in the slab; false: none.
  bool cells(int dy, int dz, int& x0, int& x1) const {
    const double rest = v[1] * dy + v[2] * dz - level;
    if (std::abs(v[0]) < 1e-9) return std::abs(rest) <= reach && x0 <= x1;
    double a = (-reach - rest) / v[0], b = (reach - rest) / v[0];
    if (a > b) std::swap(a, b);
    x0 = std::max(x0, static_cast<int>(std::max(std::ceil(a), -1e9)));
    x1 = std::min(x1, static_cast<int>(std::min(std::floor(b), 1e9)));
    return x0 <= x1;
  }
};

// The curvature of the face around the voxel: a quadric h = a + b·u + c·v + d·u² + e·uv + f·v²
// fitted by least squares to its centres in the frame (u, v along the plane, h along v), and
// |d| + |f| + |e|/2 of it (1/R on a sphere of radius R); infinite when the fit is singular.
struct QuadricFit {
  std::array<std::array<double, 6>, 6> a{};
  std::array<double, 6> b{};
  void add(double u, double v, double h) {  // the upper triangle of a only
    const double f[6] = {1, u, v, u * u, u * v, v * v};
    for (int i = 0; i < 6; ++i) {
      b[i] += f[i] * h;
      for (int j = i; j < 6; ++j) a[i][j] += f[i] * f[j];
    }
  }
  // The coefficients (a, b, c, d, e, f); false when the fit is singular.
  bool solve(double out[6]) const {
    auto m = a;
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < i; ++j) m[i][j] = m[j][i];
    auto x = b;
    for (int c = 0; c < 6; ++c) {  // Gaussian elimination with partial pivoting
      int pivot = c;
      for (int r = c + 1; r < 6; ++r)
        if (std::abs(m[r][c]) > std::abs(m[pivot][c])) pivot = r;
      if (!(std::abs(m[pivot][c]) > 1e-9 * std::max(1.0, std::abs(m[0][0])))) return false;
      std::swap(m[c], m[pivot]);
      std::swap(x[c], x[pivot]);
      for (int r = 0; r < 6; ++r) {
        if (r == c) continue;
        const double factor = m[r][c] / m[c][c];
        for (int k = c; k < 6; ++k) m[r][k] -= factor * m[c][k];
        x[r] -= factor * x[c];
      }
    }
    for (int i = 0; i < 6; ++i) out[i] = x[i] / m[i][i];
    return true;
  }
  double curvature() const {
    double x[6];
    if (!solve(x)) return std::numeric_limits<double>::infinity();
    return std::abs(x[3]) + std::abs(x[5]) + std::abs(x[4]) / 2;
  }
};

// Calls visit(j, d) for the shell voxels j within `radius` of p that lie in `slab`.
template <typename Visit>
void for_ball_in_slab(const ShellRows& rows, const std::array<int, 3>& p, double radius, const Slab& slab,
                      Visit&& visit) {
  const int r = static_cast<int>(std::floor(radius));
  for (int dz = -r; dz <= r; ++dz) {
    int low, high;
    if (!slab.rows(dz, radius, low, high)) continue;
    for (int dy = std::max(-r, low); dy <= std::min(r, high); ++dy) {
      const double rest = radius * radius - dy * dy - dz * dz;
      if (rest < 0) continue;
      int x0 = -static_cast<int>(std::floor(std::sqrt(rest))), x1 = -x0;
      if (slab.cells(dy, dz, x0, x1)) for_row_segment(rows, p, dy, dz, x0, x1, visit);
    }
  }
}

// Whether the slab test at `radius` alone keeps the plane within plane_max_error_deg of the
// surface at the voxels that take it. Over a ball of radius R a surface of curvature κ (a sphere
// of radius 1/κ; a cylinder's is less) spreads the heights of the face's centres about its
// plane by a variance of κ²R⁴/48 beyond the digitization's |v|₁²/12, so a face that passes
// (plane_margin / R of extra variance) curves by κ ≤ √(48·plane_margin / R⁵), and its normal
// turns by at most κ·R/2 = √(12·plane_margin / R³) up to R/2 away: 2.5° at R = 9, 1.5° at 13,
// 0.90° at 18, 0.55° at 25. From R ≈ 21 on that is within plane_max_error_deg, and the quadric
// (which a single terrace step in the ball of a plane within 2° of an axis makes curve by up to
// 1.4° there, session 15) is not needed.
bool slab_bounds_curvature(double radius) {
  return std::sqrt(12 * plane_margin / (radius * radius * radius)) <= plane_max_error_deg * M_PI / 180;
}

// The largest ball around shell voxel i whose face is a digital plane, and that plane; 0 when
// none is.
double plane_at(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i, double cos_face,
                Vec3& plane, Slab& slab) {
  const auto& p = rows.shell()[i];
  const Vec3& n = normals[i];
  Vec3 e1, e2;
  tangent_frame(n, e1, e2);
  FaceMoments face;
  bool with_normals = true;
  auto add = [&](std::size_t j, const std::array<int, 3>& d) {
    if (dot(normals[j], n) < cos_face) return;
    if (with_normals) {
      face.add<true>(d, normals[j]);
    } else {
      face.add<false>(d, normals[j]);
    }
  };
  // After the first ball that passes, a larger one looks only within the slab of the latest plane
  // (beyond it lie other faces, even if parallel), and only at the rows that meet it.
  bool in_slab = false;
  auto segment = [&](int dy, int dz, int x0, int x1) {
    if (!in_slab || slab.cells(dy, dz, x0, x1)) for_row_segment(rows, p, dy, dz, x0, x1, add);
  };
  // The error that the face's curvature κ within `radius` gives the plane `v` at a voxel half
  // the radius away (κ·R/2, radians; infinite where the quadric is undefined).
  Vec3 f1, f2;
  QuadricFit quadric;
  auto flat_error = [&](const Vec3& v, double radius) {
    tangent_frame(v, f1, f2);
    quadric = QuadricFit{};
    for_ball_in_slab(rows, p, radius, slab, [&](std::size_t j, const std::array<int, 3>& d) {
      if (dot(normals[j], n) < cos_face) return;
      const Vec3 o{double(d[0]), double(d[1]), double(d[2])};
      quadric.add(dot(o, f1), dot(o, f2), dot(o, v));
    });
    return quadric.curvature() * radius / 2;
  };
  // Whether the plane `v` is nearer the normals of the face's quadric (`quadric`, fitted in the
  // frame f1, f2, v) than the voxels' own normals are, by plane_closer_factor in RMS angle, over
  // the face's voxels within radius / 2 that would take it.
  auto plane_closer = [&](const Vec3& v, double radius) {
    double c[6];
    if (!quadric.solve(c)) return false;
    static const double cos_change = std::cos(plane_max_change_deg * M_PI / 180);
    double plane_sq = 0, own_sq = 0;
    long count = 0;
    for_ball_in_slab(rows, p, radius / 2, slab, [&](std::size_t j, const std::array<int, 3>& d) {
      if (dot(normals[j], n) < cos_face || std::abs(dot(v, normals[j])) < cos_change) return;
      const Vec3 o{double(d[0]), double(d[1]), double(d[2])};
      const double u = dot(o, f1), w = dot(o, f2);
      const double hu = c[1] + 2 * c[3] * u + c[4] * w, hw = c[2] + c[4] * u + 2 * c[5] * w;
      const Vec3 q = normalized_or_zero(Vec3{v[0] - hu * f1[0] - hw * f2[0], v[1] - hu * f1[1] - hw * f2[1],
                                             v[2] - hu * f1[2] - hw * f2[2]});
      // 2·(1 − cos θ) for θ² (within 2 % up to 25°, and without acos).
      plane_sq += 2 * (1 - dot(q, v)), own_sq += 2 * (1 - std::abs(dot(q, normals[j]))), ++count;
    });
    return count > 0 && plane_sq < plane_closer_factor * plane_closer_factor * own_sq;
  };
  double error_at_check = 0;
  bool closer_at_check = false;
  double found = 0;
  const auto& balls = ball_rows();
  for (std::size_t k = 0; k < radius_count; ++k) {
    const BallRows& ball = balls[k];
    with_normals = plane_refit_radii[k] <= plane_turn_radius;
    for (int dz = -ball.reach; dz <= ball.reach; ++dz) {
      const std::size_t block = static_cast<std::size_t>(dz + ball.reach);
      auto first = ball.rows.begin() + static_cast<std::ptrdiff_t>(ball.dz_begin[block]);
      auto last = ball.rows.begin() + static_cast<std::ptrdiff_t>(ball.dz_begin[block + 1]);
      if (in_slab) {
        int low, high;
        if (!slab.rows(dz, plane_refit_radii[k], low, high)) continue;
        first = std::lower_bound(first, last, low, [](const BallRow& r, int dy) { return r.dy < dy; });
        last = std::upper_bound(first, last, high, [](int dy, const BallRow& r) { return dy < r.dy; });
      }
      for (auto r = first; r != last; ++r) {
        if (r->previous < 0) {
          segment(r->dy, r->dz, -r->half, r->half);
        } else {
          segment(r->dy, r->dz, -r->half, -r->previous - 1);
          segment(r->dy, r->dz, r->previous + 1, r->half);
        }
      }
    }
    Vec3 candidate;
    if (!digital_plane(face, plane_refit_radii[k], n, e1, e2, candidate)) break;
    {  // the slab of the latest plane
      in_slab = true;
      slab.v = candidate;
      const double c = double(face.count);
      slab.level = (candidate[0] * double(face.d[0]) + candidate[1] * double(face.d[1]) +
                    candidate[2] * double(face.d[2])) /
                   c;
      slab.reach =
          (std::abs(candidate[0]) + std::abs(candidate[1]) + std::abs(candidate[2])) / 2 + plane_slab;
    }
    if (plane_refit_radii[k] < plane_refit_radii[plane_first_used]) continue;  // a gate only
    // The slab test, however fine, lets a gentle curvature through: the face must also be flat
    // enough in the largest ball that passes (below). Here, once the ball is wide enough to
    // tell, a face curved beyond what digitization gives a plane is turned down at once (no
    // larger ball is tried).
    if (plane_refit_radii[k] == plane_flat_check_radius) {
      error_at_check = flat_error(candidate, plane_refit_radii[k]);
      if (!(error_at_check <= plane_flat_exit_deg * M_PI / 180)) return 0;
      // Curved beyond plane_max_error_deg here, the face can take a plane only by being nearer
      // the quadric than its voxels' normals are (plane_closer), and a larger ball's plane is
      // further from it (the curvature's error grows with the radius; the voxels' own normals
      // stay as they are): turned down here unless it already is nearer here.
      if (error_at_check > plane_max_error_deg * M_PI / 180) {
        if (!plane_closer(candidate, plane_refit_radii[k])) return 0;
        closer_at_check = true;
      }
    }
    plane = candidate;
    found = plane_refit_radii[k];
  }
  if (found > 0 && !slab_bounds_curvature(found)) {
    const double error = found == plane_flat_check_radius ? error_at_check : flat_error(plane, found);
    if (!(error <= plane_max_error_deg * M_PI / 180)) {
      const bool closer = found == plane_flat_check_radius ? closer_at_check : plane_closer(plane, found);
      if (!closer) return 0;  // (`quadric` is the fit at `found`)
    }
  }
  return found;
}

// The voxels whose balls are tested: one in plane_sample_spacing of the cells, on a lattice
// that meets every plane about as densely (x + 2y + 4z ≡ 0 modulo the spacing).
bool plane_sample(const std::array<int, 3>& p) {
  return (p[0] + 2 * p[1] + 4 * p[2]) % plane_sample_spacing == 0;
}

// The axis nearest to a normal (k), its direction along it (±1) and the other two axes; its
// index among the six directions.
struct AxisFrame {
  int k = 0, along = 1, a1 = 1, a2 = 2;
  explicit AxisFrame(const Vec3& n) {
    for (int a = 1; a < 3; ++a)
      if (std::abs(n[a]) > std::abs(n[k])) k = a;
    along = n[k] > 0 ? 1 : -1, a1 = (k + 1) % 3, a2 = (k + 2) % 3;
  }
  int direction() const { return 2 * k + (along > 0 ? 1 : 0); }
  // The frame of direction(): axis d / 2, + for odd d.
  static AxisFrame of_direction(int d) {
    Vec3 n{0, 0, 0};
    n[static_cast<std::size_t>(d / 2)] = d % 2 ? 1 : -1;
    return AxisFrame(n);
  }
};

// For one of the six directions, the shell voxels that have the outside straight above them
// along it, by column (the cell along the other two axes a1, a2): where the surface faces that
// way, one voxel a column. Each with its height (its coordinate along the axis) and normal, in
// the column's order, so that a disc of columns is read in a few runs of memory.
class TopColumns {
 public:
  struct Top {
    Vec3 normal;
    int height;
  };
  TopColumns(const ShellRows& rows, std::span<const Vec3> normals, const AxisFrame& f)
      : n1_(extent(rows, f.a1)), n2_(extent(rows, f.a2)) {
    const Surface& surface = rows.surface();
    const auto& shell = rows.shell();
    begin_.assign(static_cast<std::size_t>(n1_) * static_cast<std::size_t>(n2_) + 1, 0);
    HugeVector<std::uint32_t> column(shell.size(), 0);
    constexpr std::uint32_t none = std::numeric_limits<std::uint32_t>::max();
    for (std::size_t j = 0; j < shell.size(); ++j) {
      std::array<int, 3> above = shell[j];
      above[f.k] += f.along;
      column[j] = surface.outside_cell(above[0], above[1], above[2])
                      ? static_cast<std::uint32_t>(index(shell[j][f.a1], shell[j][f.a2]))
                      : none;
      if (column[j] != none) ++begin_[column[j] + 1];
    }
    for (std::size_t c = 1; c < begin_.size(); ++c) begin_[c] += begin_[c - 1];
    tops_.resize(begin_.back());
    HugeVector<std::uint32_t> next(begin_.begin(), begin_.end() - 1);
    for (std::size_t j = 0; j < shell.size(); ++j)
      if (column[j] != none) tops_[next[column[j]]++] = {normals[j], shell[j][f.k]};
    first_.resize(begin_.size());
    for (std::size_t c = 0; c < begin_.size(); ++c) first_[c] = tops_.data() + begin_[c];
  }
  // Row c2 of the columns: entry c1 points at the first top of column (c1, c2), entry c1 + 1
  // past its last.
  const Top* const* row(int c2) const { return first_.data() + index(0, c2); }
  int n1() const { return n1_; }
  int n2() const { return n2_; }

 private:
  static int extent(const ShellRows& rows, int axis) {
    return axis == 0 ? rows.nx() : axis == 1 ? rows.ny() : rows.nz();
  }
  std::size_t index(int c1, int c2) const {
    return static_cast<std::size_t>(c1) + static_cast<std::size_t>(n1_) * static_cast<std::size_t>(c2);
  }
  int n1_, n2_;
  HugeVector<std::uint32_t> begin_;
  HugeVector<Top> tops_;
  HugeVector<const Top*> first_;  // per column, then one past the last
};

// The unit normal of the quadric height field h = c0 + c1·u + c2·w + c3·u² + c4·uw + c5·w² at
// the voxel (u = w = 0), u, w and h along the frame's a1, a2 and k·along.
Vec3 field_normal(const AxisFrame& f, const double c[6]) {
  Vec3 m{0, 0, 0};  // (−∂h/∂u, −∂h/∂w, 1)
  m[f.a1] = -c[1], m[f.a2] = -c[2], m[f.k] = f.along;
  return normalized_or_zero(m);
}

// The least-squares sums of a quadric height field h = c0 + c1·u + c2·w + c3·u² + c4·uw + c5·w²
// over points (u, w, h): the moments Σ u^a w^b (a + b ≤ 4, in the order 1 u w u² uw w² u³ u²w
// uw² w³ u⁴ u³w u²w² uw³ w⁴) and Σ h·u^a w^b (a + b ≤ 2), and the count.
struct HeightSums {
  std::array<double, 15> m{};
  std::array<double, 6> h{};
  long count = 0;
  HeightSums& operator+=(const HeightSums& o) {
    for (std::size_t k = 0; k < 15; ++k) m[k] += o.m[k];
    for (std::size_t k = 0; k < 6; ++k) h[k] += o.h[k];
    count += o.count;
    return *this;
  }
  // The coefficients c0..c5; false when the fit is singular.
  bool solve(double c[6]) const {
    // Where u^a w^b is among the moments.
    static constexpr int place[5][5] = {
        {0, 2, 5, 9, 14}, {1, 4, 8, 13, -1}, {3, 7, 12, -1, -1}, {6, 11, -1, -1, -1}, {10, -1, -1, -1, -1}};
    static constexpr int powers[6][2] = {{0, 0}, {1, 0}, {0, 1}, {2, 0}, {1, 1}, {0, 2}};
    QuadricFit fit;
    for (int r = 0; r < 6; ++r) {
      for (int col = r; col < 6; ++col)
        fit.a[r][col] =
            m[static_cast<std::size_t>(place[powers[r][0] + powers[col][0]][powers[r][1] + powers[col][1]])];
      fit.b[r] = h[static_cast<std::size_t>(r)];
    }
    return fit.solve(c);
  }
};

// The columns of the two discs of refit_near_axis_quadrics, relative to the voxel: the inner
// disc's (du² + dw² ≤ R₀²) and the ring's beyond it (up to R₁², on a checkerboard: du + dw
// even), each column's moments, and the sums of those over each set. A face that has one
// voxel in every column (most do) has the set's moments; a column without one is taken off,
// a column with two is added again, so that the moments cost nothing per voxel.
struct DiscColumns {
  static constexpr int span = static_cast<int>(near_axis_radii[1]);
  static constexpr int side = 2 * span + 1;
  std::array<std::array<double, 15>, side * side> moments{};  // by (du + span) + side·(dw + span)
  HeightSums inner, ring;                                     // the moments and counts only
  std::vector<std::array<int, 2>> offsets[2];                 // each set's (du, dw), dw outer
  static int set_of(int du, int dw) {                         // 0 inner, 1 ring, −1 neither
    const int d2 = du * du + dw * dw;
    if (d2 <= near_axis_radii[0] * near_axis_radii[0]) return 0;
    return d2 <= near_axis_radii[1] * near_axis_radii[1] && (du + dw) % 2 == 0 ? 1 : -1;
  }
  static std::size_t at(int du, int dw) { return static_cast<std::size_t>(du + span + side * (dw + span)); }
  DiscColumns() {
    for (int dw = -span; dw <= span; ++dw)
      for (int du = -span; du <= span; ++du) {
        const double u = du, w = dw, uu = u * u, ww = w * w;
        auto& c = moments[at(du, dw)];
        c = {1,      u,      w,       uu,         u * w,   ww,         uu * u, uu * w,
             u * ww, ww * w, uu * uu, uu * u * w, uu * ww, u * ww * w, ww * ww};
        const int set = set_of(du, dw);
        if (set < 0) continue;
        offsets[set].push_back({du, dw});
        HeightSums& sums = set == 0 ? inner : ring;
        for (std::size_t k = 0; k < 15; ++k) sums.m[k] += c[k];
        ++sums.count;
      }
  }
};

const DiscColumns& disc_columns() {
  static const DiscColumns columns;
  return columns;
}

// Whether every point (u, w, h) is within `tolerance` of the field c.
bool within(const std::vector<std::array<double, 3>>& points, const double c[6], double tolerance) {
  constexpr std::size_t block = 16;  // points tested between exits
  for (std::size_t b = 0; b < points.size(); b += block) {
    double worst = 0;
    for (std::size_t e = b; e < std::min(points.size(), b + block); ++e) {
      const double u = points[e][0], w = points[e][1];
      worst = std::max(worst, std::abs(points[e][2] - (c[0] + c[1] * u + c[2] * w + c[3] * u * u +
                                                       c[4] * u * w + c[5] * w * w)));
    }
    if (!(worst <= tolerance)) return false;
  }
  return true;
}

// The normal of the quadric height field through the face of shell voxel i
// (refit_near_axis_quadrics) on the largest disc that passes; false where none does. `inner`
// and `ring` are scratch: the face's points (u, w, h) in the inner disc's columns and the ring's.
bool near_axis_normal(const ShellRows& rows, const TopColumns& tops, std::span<const Vec3> normals,
                      std::size_t i, double cos_face, std::vector<std::array<double, 3>>& inner,
                      std::vector<std::array<double, 3>>& ring, Vec3& normal) {
  static_assert(std::size(near_axis_radii) == 2);
  const DiscColumns& discs = disc_columns();
  const Vec3& n = normals[i];
  const AxisFrame f(n);
  const auto& p = rows.shell()[i];
  // The face: in each column, the top voxels whose normals are within feature_face_deg of n
  // and that lie within `reach` of n's tangent plane along the axis (over the disc the face's
  // normals, within feature_face_deg, keep its heights closer than that).
  const double reach = 1 + near_axis_radii[1] * std::tan(feature_face_deg * M_PI / 180) / 2;
  const double slope1 = -n[f.a1] / n[f.k], slope2 = -n[f.a2] / n[f.k];  // n's tangent plane, along k
  const int c1 = p[f.a1], c2 = p[f.a2], ck = p[f.k];
  int level = std::numeric_limits<int>::min();
  bool varies[2] = {false, false};
  // The sums of one set's columns: its moments less those of the columns without a face voxel,
  // plus those of the columns with more than one.
  auto walk = [&](int set, std::vector<std::array<double, 3>>& points) {
    HeightSums sums = set == 0 ? discs.inner : discs.ring;
    points.clear();
    double h1 = 0, hu = 0, hw = 0, huu = 0, huw = 0, hww = 0;
    auto adjust = [&](int du, int dw, double times) {  // times × the column's moments
      const auto& c = discs.moments[DiscColumns::at(du, dw)];
      for (std::size_t k = 0; k < 15; ++k) sums.m[k] += times * c[k];
      sums.count += static_cast<long>(times);
    };
    int row_dw = std::numeric_limits<int>::min();
    const TopColumns::Top* const* row = nullptr;
    for (const auto& [du, dw] : discs.offsets[set]) {
      if (dw != row_dw) row_dw = dw, row = c2 + dw >= 0 && c2 + dw < tops.n2() ? tops.row(c2 + dw) : nullptr;
      if (!row || c1 + du < 0 || c1 + du >= tops.n1()) {
        adjust(du, dw, -1);
        continue;
      }
      const double plane = slope1 * du + slope2 * dw;
      int found = 0;
      for (const TopColumns::Top* t = row[c1 + du]; t != row[c1 + du + 1]; ++t) {
        const int dk = t->height - ck;
        if (std::abs(dk - plane) > reach || dot(t->normal, n) < cos_face) continue;
        const double u = du, w = dw, z = f.along * dk;
        points.push_back({u, w, z});
        h1 += z, hu += z * u, hw += z * w, huu += z * u * u, huw += z * u * w, hww += z * w * w;
        if (level == std::numeric_limits<int>::min()) level = dk;
        varies[set] |= dk != level;
        ++found;
      }
      if (found != 1) adjust(du, dw, found - 1);
    }
    sums.h = {h1, hu, hw, huu, huw, hww};
    return sums;
  };
  // The inner disc, then, if it passes, the ring. A disc whose heights are all the same says
  // nothing that the plane refit does not.
  HeightSums sums = walk(0, inner);
  bool found = false;
  for (std::size_t k = 0; k < 2; ++k) {
    // The ring's columns are half of those of its area, so a filled disc has fewer than π R².
    const double columns = k == 0 ? double(discs.inner.count) : double(discs.inner.count + discs.ring.count);
    if (k == 1) sums += walk(1, ring);
    double c[6];
    if (!(k == 0 ? varies[0] : varies[0] || varies[1]) || sums.count < plane_min_fill * columns ||
        !sums.solve(c))
      break;
    if (!within(inner, c, 0.5 + near_axis_tolerance) ||
        (k == 1 && !within(ring, c, 0.5 + near_axis_tolerance)))
      break;
    normal = field_normal(f, c);
    found = true;
  }
  return found;
}

}  // namespace

void refit_near_axis_quadrics(const ShellRows& rows, std::span<Vec3> normals, double radius, unsigned threads,
                              const HugeVector<char>* skip) {
  const double band = std::max(std::atan(1 / radius), std::atan(1 / smoothing_radius));
  const double cos_band = std::cos(band), cos_face = std::cos(feature_face_deg * M_PI / 180);
  const double cos_change = std::cos(plane_max_change_deg * M_PI / 180);
  const auto& shell = rows.shell();
  // The voxels in the band, in shell order (a normal exactly along an axis is left as it is),
  // and the columns of their directions, on all threads.
  HugeVector<std::size_t> voxels;
  std::array<bool, 6> needed{};
  for (std::size_t i = 0; i < shell.size(); ++i) {
    const Vec3& n = normals[i];
    const double axis = std::max({std::abs(n[0]), std::abs(n[1]), std::abs(n[2])});
    if (!(axis >= cos_band && axis < 1) || (skip && (*skip)[i])) continue;
    voxels.push_back(i);
    needed[static_cast<std::size_t>(AxisFrame(n).direction())] = true;
  }
  std::vector<int> directions;
  for (int d = 0; d < 6; ++d)
    if (needed[static_cast<std::size_t>(d)]) directions.push_back(d);
  std::array<std::optional<TopColumns>, 6> tops;
  parallel_for(directions.size(), threads, 1, [&](std::size_t begin, std::size_t end) {
    for (std::size_t d = begin; d < end; ++d)
      tops[static_cast<std::size_t>(directions[d])].emplace(rows, normals,
                                                            AxisFrame::of_direction(directions[d]));
  });
  HugeVector<Vec3> refitted(normals.size());
  HugeVector<char> changed(normals.size(), 0);
  parallel_for(voxels.size(), threads, 16, [&](std::size_t begin, std::size_t end) {
    std::vector<std::array<double, 3>> inner, ring;
    for (std::size_t v = begin; v < end; ++v) {
      const std::size_t i = voxels[v];
      const TopColumns& columns = *tops[static_cast<std::size_t>(AxisFrame(normals[i]).direction())];
      Vec3 q;
      if (near_axis_normal(rows, columns, normals, i, cos_face, inner, ring, q) &&
          dot(q, normals[i]) >= cos_change)
        refitted[i] = q, changed[i] = 1;
    }
  });
  // Written only now: every fit above read the normals as they came.
  for (std::size_t i = 0; i < normals.size(); ++i)
    if (changed[i]) normals[i] = refitted[i];
}

void refit_to_digital_planes(const ShellRows& rows, std::span<Vec3> normals, unsigned threads,
                             HugeVector<char>* taken) {
  const auto& shell = rows.shell();
  const double cos_face = std::cos(feature_face_deg * M_PI / 180);
  const double cos_change = std::cos(plane_max_change_deg * M_PI / 180);
  // The samples' planes, on all threads.
  HugeVector<std::size_t> samples;
  for (std::size_t i = 0; i < shell.size(); ++i)
    if (plane_sample(shell[i])) samples.push_back(i);
  HugeVector<double> reach(samples.size(), 0);
  HugeVector<Vec3> planes(samples.size());
  HugeVector<Slab> slabs(samples.size());
  parallel_for(samples.size(), threads, 64, [&](std::size_t begin, std::size_t end) {
    for (std::size_t s = begin; s < end; ++s)
      reach[s] = plane_at(rows, normals, samples[s], cos_face, planes[s], slabs[s]);
  });
  // Each voxel of a sample's face within half its ball takes the plane of the sample with the
  // largest ball, the nearest of those, the first in shell order of those (an order of its own:
  // the same whichever sample is visited first).
  struct Best {
    double ball = 0, distance = 0;
    std::size_t sample = 0;
  };
  HugeVector<Best> best(shell.size());
  for (std::size_t s = 0; s < samples.size(); ++s) {
    if (reach[s] == 0) continue;
    const std::size_t i = samples[s];
    const Vec3& n = normals[i];
    const Vec3& v = planes[s];
    for_ball_in_slab(rows, shell[i], reach[s] / 2, slabs[s], [&](std::size_t j, const std::array<int, 3>& d) {
      if (dot(normals[j], n) < cos_face || std::abs(dot(v, normals[j])) < cos_change) return;
      const double distance = std::sqrt(double(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]));
      Best& b = best[j];
      if (reach[s] > b.ball || (reach[s] == b.ball && distance < b.distance)) b = {reach[s], distance, s};
    });
  }
  // Written only now: everything above reads the normals as they came.
  if (taken) taken->assign(shell.size(), 0);
  for (std::size_t j = 0; j < shell.size(); ++j) {
    if (best[j].ball == 0) continue;
    if (taken) (*taken)[j] = 1;
    const Vec3& v = planes[best[j].sample];
    normals[j] = dot(v, normals[j]) > 0 ? v : Vec3{-v[0], -v[1], -v[2]};
  }
}

}  // namespace voxnorm::detail
