#include "plane_refit.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>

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
double plane_at(const ShellRows& rows, const std::vector<Vec3>& normals, std::size_t i, double cos_face,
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
    }
    plane = candidate;
    found = plane_refit_radii[k];
  }
  if (found > 0 && !slab_bounds_curvature(found)) {
    const double error = found == plane_flat_check_radius ? error_at_check : flat_error(plane, found);
    if (!(error <= plane_max_error_deg * M_PI / 180)) {
      if (!plane_closer(plane, found)) return 0;  // (`quadric` is the fit at `found`)
    }
  }
  return found;
}

// The voxels whose balls are tested: one in plane_sample_spacing of the cells, on a lattice
// that meets every plane about as densely (x + 2y + 4z ≡ 0 modulo the spacing).
bool plane_sample(const std::array<int, 3>& p) {
  return (p[0] + 2 * p[1] + 4 * p[2]) % plane_sample_spacing == 0;
}

}  // namespace

void refit_to_digital_planes(const ShellRows& rows, std::vector<Vec3>& normals, unsigned threads) {
  const auto& shell = rows.shell();
  const double cos_face = std::cos(feature_face_deg * M_PI / 180);
  const double cos_change = std::cos(plane_max_change_deg * M_PI / 180);
  // The samples' planes, on all threads.
  std::vector<std::size_t> samples;
  for (std::size_t i = 0; i < shell.size(); ++i)
    if (plane_sample(shell[i])) samples.push_back(i);
  std::vector<double> reach(samples.size(), 0);
  std::vector<Vec3> planes(samples.size());
  std::vector<Slab> slabs(samples.size());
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
  std::vector<Best> best(shell.size());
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
  for (std::size_t j = 0; j < shell.size(); ++j) {
    if (best[j].ball == 0) continue;
    const Vec3& v = planes[best[j].sample];
    normals[j] = dot(v, normals[j]) > 0 ? v : Vec3{-v[0], -v[1], -v[2]};
  }
}

}  // namespace voxnorm::detail
