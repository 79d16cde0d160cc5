// Method dispatch, threading, the shared sign and fallback rules, and writing normals back.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <type_traits>

#include "common/memory.hpp"
#include "estimators.hpp"
#include "plane_refit.hpp"
#include "smoothing.hpp"

namespace voxnorm {
namespace {

constexpr NormalMethod methods[] = {NormalMethod::best,  NormalMethod::tangent,  NormalMethod::neighbors,
                                    NormalMethod::cubed, NormalMethod::gaussian, NormalMethod::covariance,
                                    NormalMethod::pca};
using detail::normalized_or_zero;

}  // namespace

std::optional<NormalMethod> parse_normal_method(std::string_view name) {
  for (NormalMethod m : methods)
    if (name == normal_method_name(m)) return m;
  return std::nullopt;
}

const char* normal_method_name(NormalMethod method) {
  switch (method) {
    case NormalMethod::best:
      return "default";
    case NormalMethod::tangent:
      return "tangent";
    case NormalMethod::neighbors:
      return "neighbors";
    case NormalMethod::cubed:
      return "cubed";
    case NormalMethod::gaussian:
      return "gaussian";
    case NormalMethod::covariance:
      return "covariance";
    case NormalMethod::pca:
      return "pca";
  }
  return "?";
}

std::span<const NormalMethod> all_normal_methods() { return methods; }

bool summation_available(Summation summation) {
  return summation != Summation::fft || detail::fft_available();
}

namespace detail {

std::unique_ptr<Estimator> make_neighbors(const Surface& surface);
std::unique_ptr<Estimator> make_cubed(const Surface& surface, double radius, Summation summation,
                                      std::span<const std::array<int, 3>> voxels, unsigned threads);
std::unique_ptr<Estimator> make_gaussian(const Surface& surface, double radius, Summation summation,
                                         std::span<const std::array<int, 3>> voxels, unsigned threads);
std::unique_ptr<Estimator> make_covariance(const Surface& surface, double radius, Summation summation,
                                           std::span<const std::array<int, 3>> voxels, unsigned threads);
std::unique_ptr<Estimator> make_pca(const Surface& surface, double radius, Summation summation,
                                    std::span<const std::array<int, 3>> voxels, unsigned threads);
std::unique_ptr<Estimator> make_default(const Surface& surface, double radius, Summation summation,
                                        std::span<const std::array<int, 3>> voxels, unsigned threads);

std::unique_ptr<Estimator> make_estimator(const Surface& surface, const NormalOptions& options,
                                          std::span<const std::array<int, 3>> voxels) {
  const double radius = options.radius;
  const NormalMethod method = options.method;
  switch (method) {
    case NormalMethod::best:
      return make_default(surface, radius, options.summation, voxels, options.threads);
    case NormalMethod::tangent:
      return std::make_unique<TangentPlaneEstimator>(surface, radius, options.summation, voxels,
                                                     options.threads);
    case NormalMethod::neighbors:
      return make_neighbors(surface);
    case NormalMethod::cubed:
      return make_cubed(surface, radius, options.summation, voxels, options.threads);
    case NormalMethod::gaussian:
      return make_gaussian(surface, radius, options.summation, voxels, options.threads);
    case NormalMethod::covariance:
      return make_covariance(surface, radius, options.summation, voxels, options.threads);
    case NormalMethod::pca:
      return make_pca(surface, radius, options.summation, voxels, options.threads);
  }
  return nullptr;
}

std::vector<BallOffset> ball_offsets(double radius) {
  const int reach = static_cast<int>(std::floor(radius));
  return ball_offsets(radius, {reach, reach, reach});
}

std::vector<BallOffset> ball_offsets(double radius, std::array<int, 3> limit) {
  std::vector<BallOffset> ball;
  const int reach = static_cast<int>(std::floor(radius));
  for (int a = 0; a < 3; ++a)
    limit[static_cast<std::size_t>(a)] = std::min(limit[static_cast<std::size_t>(a)], reach);
  for (int dz = -limit[2]; dz <= limit[2]; ++dz)
    for (int dy = -limit[1]; dy <= limit[1]; ++dy)
      for (int dx = -limit[0]; dx <= limit[0]; ++dx) {
        const int d2 = dx * dx + dy * dy + dz * dz;
        if (d2 > 0 && d2 <= radius * radius)
          ball.push_back({dx, dy, dz, std::sqrt(double(d2)), 1.0 / (double(d2) * d2)});
      }
  std::stable_sort(ball.begin(), ball.end(),
                   [](const BallOffset& a, const BallOffset& b) { return a.length < b.length; });
  return ball;
}

std::size_t ball_offset_count(double radius, std::array<int, 3> limit) {
  const int reach = static_cast<int>(std::floor(radius));
  for (int a = 0; a < 3; ++a)
    limit[static_cast<std::size_t>(a)] = std::min(limit[static_cast<std::size_t>(a)], reach);
  std::size_t count = 0;
  for (int dz = -limit[2]; dz <= limit[2]; ++dz)
    for (int dy = -limit[1]; dy <= limit[1]; ++dy) {
      const double rest = radius * radius - dy * dy - dz * dz;
      if (rest < 0) continue;
      // dx² ≤ rest, as ball_offsets tests d² ≤ r² (with d2 an integer: ⌊√rest⌋, nudged exact).
      int half = std::min(limit[0], static_cast<int>(std::floor(std::sqrt(rest))));
      while (half < limit[0] && double(half + 1) * (half + 1) + dy * dy + dz * dz <= radius * radius) ++half;
      while (half >= 0 && double(half) * half + dy * dy + dz * dz > radius * radius) --half;
      if (half >= 0) count += static_cast<std::size_t>(2 * half + 1) - (dy == 0 && dz == 0 ? 1 : 0);
    }
  return count;
}

std::size_t ball_row_count(double radius) {
  const int reach = static_cast<int>(std::floor(radius));
  std::size_t rows = 0;
  for (int dz = -reach; dz <= reach; ++dz)
    for (int dy = -reach; dy <= reach; ++dy) rows += dy * dy + dz * dz <= radius * radius;
  return rows;
}

Vec3 prefer_sky(Vec3 n) {
  if (n[2] < 0 || (n[2] == 0 && (n[1] < 0 || (n[1] == 0 && n[0] < 0)))) n = {-n[0], -n[1], -n[2]};
  return n;
}

void gather_outside(const Surface& surface, const std::vector<BallOffset>& ball, int x, int y, int z,
                    OutsideCells& cells) {
  cells = OutsideCells{};
  if (ball.empty()) return;
  const int reach = static_cast<int>(std::ceil(ball.back().length));  // the ball is sorted by length
  const bool interior = x >= reach && y >= reach && z >= reach && x + reach < surface.nx() &&
                        y + reach < surface.ny() && z + reach < surface.nz();
  for (const BallOffset& o : ball) {
    const int px = x + o.dx, py = y + o.dy, pz = z + o.dz;
    if ((interior || in_grid(surface, px, py, pz)) && !surface.outside_cell(px, py, pz)) continue;
    const double w = o.orientation_weight;
    cells.sum[0] += o.dx * w, cells.sum[1] += o.dy * w, cells.sum[2] += o.dz * w;
    cells.magnitude += o.length * w;
    if (std::abs(o.dx) <= 1 && std::abs(o.dy) <= 1 && std::abs(o.dz) <= 1)
      cells.neighbours |= OutsideCells::neighbour_bit(o.dx, o.dy, o.dz);
  }
}

int side_of_neighbours(std::uint32_t neighbours, const Vec3& n) {
  // The air the voxel touches first: when its outside neighbours are all on one side of the
  // plane (or in it) and lie clearly along n (their offsets, weighted as below, at most 60° from
  // it on average), the voxel is a surface voxel of that side, whatever lies farther away: a
  // ball that reaches across a wall a few voxels thick can hold more air there than a voxel
  // exposed only at an edge or a corner touches on its own side. (A direction far from the air
  // the voxel touches, an estimate gone wrong, is left to the whole ball.)
  // Per neighbour bit: its offset, its weight and its length × weight (the same numbers as
  // computing them here, without a division and a square root per neighbour).
  struct Neighbour {
    double dx, dy, dz, weight, weighted_length;
  };
  static constexpr auto table = [] {
    std::array<Neighbour, 27> t{};
    for (int k = 0; k < 27; ++k) {
      const int dx = k % 3 - 1, dy = k / 3 % 3 - 1, dz = k / 9 - 1;
      const int d2 = dx * dx + dy * dy + dz * dz;
      const double w = d2 == 0 ? 0.0 : 1.0 / (d2 * d2);
      // √d2 for d2 = 1, 2, 3, correctly rounded (std::sqrt is, and is not constexpr).
      const double length = d2 == 1 ? 1.0 : d2 == 2 ? 1.4142135623730951 : d2 == 3 ? 1.7320508075688772 : 0.0;
      t[static_cast<std::size_t>(k)] = {double(dx), double(dy), double(dz), w, length * w};
    }
    return t;
  }();
  bool front = false, back = false;
  double along_sum = 0, length_sum = 0;
  for (std::uint32_t bits = neighbours; bits; bits &= bits - 1) {
    const Neighbour& e = table[static_cast<std::size_t>(std::countr_zero(bits))];
    const double along = n[0] * e.dx + n[1] * e.dy + n[2] * e.dz;
    front |= along > 1e-9, back |= along < -1e-9;
    along_sum += along * e.weight, length_sum += e.weighted_length;
  }
  if (front != back && std::abs(along_sum) >= 0.5 * length_sum) return front ? 1 : -1;
  return 0;
}

Vec3 orient_by_sums(const OutsideCells& cells, Vec3 n) {
  // Outside neighbours on both sides (a thin part) or none: the outside cells on each side of
  // the plane, each by its distance from the plane weighted
  // by 1/|d|⁴ (so 1/|d|³ per unit of distance: the nearest weigh most, and on a thin shell the
  // air the voxel touches outweighs the larger but farther air on the other side). The front
  // side's total minus the back side's is n·Σw, so the sum of the weighted offsets decides; a
  // difference within rounding of the cells' total weight is a tie (a wall open on both sides).
  const double difference = dot(n, cells.sum);
  if (cells.magnitude == 0 || std::abs(difference) <= 1e-9 * cells.magnitude) return prefer_sky(n);
  return difference > 0 ? n : Vec3{-n[0], -n[1], -n[2]};
}

Vec3 orient_by_outside(const OutsideCells& cells, Vec3 n) {
  if (const int side = side_of_neighbours(cells.neighbours, n))
    return side > 0 ? n : Vec3{-n[0], -n[1], -n[2]};
  return orient_by_sums(cells, n);
}

Vec3 orient_to_outside(const Surface& surface, const std::vector<BallOffset>& ball, int x, int y, int z,
                       Vec3 n, OutsideCells& buffer) {
  gather_outside(surface, ball, x, y, z, buffer);
  return orient_by_outside(buffer, n);
}

namespace {

// The common case of smallest_eigenvector without trigonometry: a positive semi-definite matrix
// whose smallest eigenvalue stands well apart from the others (a planar neighbourhood), which is
// what `default` and the refit meet most. The characteristic polynomial p(λ) = det(A − λI) is
// convex and decreasing from 0 to its smallest root, so Newton's first step from 0, c0/c1, lands
// below the root; Halley's method (cubic convergence) goes on from there, each step checked. The
// eigenvector is the largest cross product of two rows of A − λI. False where the matrix is not
// of that kind or the steps do not settle within 8 (Eigen then decides).
bool separated_smallest_eigenvector(const std::array<double, 9>& m, Vec3& vector, double& smallest,
                                    double& middle) {
  const double a00 = m[0], a11 = m[4], a22 = m[8], a01 = m[1], a02 = m[2], a12 = m[5];
  const double c2 = a00 + a11 + a22;
  const double c1 = a00 * a11 - a01 * a01 + a00 * a22 - a02 * a02 + a11 * a22 - a12 * a12;
  const double c0 =
      a00 * (a11 * a22 - a12 * a12) - a01 * (a01 * a22 - a12 * a02) + a02 * (a01 * a12 - a11 * a02);
  if (!(c2 > 0 && c1 > 0 && c0 >= 0)) return false;
  double lambda = c0 / c1;
  bool converged = false;
  for (int step = 0; step < 8 && !converged; ++step) {
    const double value = ((c2 - lambda) * lambda - c1) * lambda + c0;
    const double slope = (2 * c2 - 3 * lambda) * lambda - c1;
    const double curvature = 2 * c2 - 6 * lambda;
    const double denominator = 2 * slope * slope - value * curvature;
    if (!(slope < 0 && denominator > 0)) return false;
    const double change = 2 * value * slope / denominator;
    lambda -= change;
    // Once a step is below 1e-7 of the trace, the error left is below about 1e-21 of it over
    // the squared gap to the next root (at least 1e-2 of the trace, below): 1e-17.
    converged = std::abs(change) <= 1e-7 * c2;
  }
  if (!converged) return false;
  // The other two roots: their sum is c2 − λ and their product c1 − λ·(c2 − λ).
  const double rest = c2 - lambda, discriminant = rest * rest - 4 * (c1 - lambda * rest);
  const double next = (rest - std::sqrt(std::max(0.0, discriminant))) / 2;
  if (!(next - lambda > 1e-2 * c2)) return false;
  const Vec3 r0{a00 - lambda, a01, a02}, r1{a01, a11 - lambda, a12}, r2{a02, a12, a22 - lambda};
  const Vec3 candidates[3] = {cross(r0, r1), cross(r0, r2), cross(r1, r2)};
  double best = 0;
  for (const Vec3& c : candidates)
    if (const double d = dot(c, c); d > best) best = d, vector = c;
  // The cross products are the columns of the adjugate, g₁·g₂·u·uᵀ (u the eigenvector, g the
  // gaps from λ to the other roots): the longest is at least g₁·g₂/√3, unless rounding ruled.
  if (!(best > 1e-6 * (next - lambda) * (next - lambda) * (next - lambda) * (next - lambda))) return false;
  const double length = std::sqrt(best);
  vector = {vector[0] / length, vector[1] / length, vector[2] / length};
  smallest = lambda;
  middle = next;
  return true;
}

}  // namespace

Vec3 smallest_eigenvector(const std::array<double, 9>& m, double* smallest, double* middle) {
  Vec3 vector;
  double low = 0, mid = 0;
  if (separated_smallest_eigenvector(m, vector, low, mid)) {
    if (smallest) *smallest = low;
    if (middle) *middle = mid;
    return vector;
  }
  Eigen::Matrix3d a;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) a(r, c) = m[3 * r + c];
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver;
  solver.computeDirect(a);  // eigenvalues ascending
  const Eigen::Vector3d v = solver.eigenvectors().col(0);
  if (smallest) *smallest = solver.eigenvalues()(0);
  if (middle) *middle = solver.eigenvalues()(1);
  return normalized_or_zero({v(0), v(1), v(2)});
}

Vec3 local_mass_fallback(const Surface& surface, int x, int y, int z) {
  Vec3 away{0, 0, 0}, open{0, 0, 0};
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int m = std::abs(dx) + std::abs(dy) + std::abs(dz);
        if (m == 0) continue;
        const bool inside = surface.nx() > 0 && x + dx >= 0 && y + dy >= 0 && z + dz >= 0 &&
                            x + dx < surface.nx() && y + dy < surface.ny() && z + dz < surface.nz() &&
                            surface.inside(x + dx, y + dy, z + dz);
        const double w = 1.0 / std::pow(std::sqrt(double(m)), 3);
        if (inside) {
          away[0] -= dx * w, away[1] -= dy * w, away[2] -= dz * w;
        } else if (m == 1) {
          open[0] += dx, open[1] += dy, open[2] += dz;
        }
      }
  Vec3 n = normalized_or_zero(away);
  if (n == Vec3{0, 0, 0}) n = normalized_or_zero(open);
  if (n == Vec3{0, 0, 0}) n = {0, 0, 1};  // no direction at all (isolated voxel): face the sky
  return n;
}

Vec3 orient_by_ray_count(const Surface& surface, int x, int y, int z, Vec3 n) {
  // VXLSE: 12 unit steps each way from the voxel centre, the cell taken by truncation, each
  // newly entered cell counted once; solid and enclosed cells count, outside the grid counts 0.
  constexpr int steps = 12;
  auto count_along = [&](double sign) {
    int solids = 0;
    int last[3] = {x, y, z};
    for (int s = 1; s <= steps; ++s) {
      const int cx = static_cast<int>(std::floor(x + 0.5 + sign * s * n[0]));
      const int cy = static_cast<int>(std::floor(y + 0.5 + sign * s * n[1]));
      const int cz = static_cast<int>(std::floor(z + 0.5 + sign * s * n[2]));
      if (cx == last[0] && cy == last[1] && cz == last[2]) continue;
      last[0] = cx, last[1] = cy, last[2] = cz;
      if (cx >= 0 && cy >= 0 && cz >= 0 && cx < surface.nx() && cy < surface.ny() && cz < surface.nz() &&
          surface.inside(cx, cy, cz))
        ++solids;
    }
    return solids;
  };
  return orient_by_counts(n, count_along(1), count_along(-1));
}

Vec3 orient_by_counts(Vec3 n, int front, int back) {
  // VXLSE 1.4x breaks ties toward the sky (+z); then +y, +x so the choice is always defined.
  if (front == back) return prefer_sky(n);
  if (front > back) n = {-n[0], -n[1], -n[2]};
  return n;
}

void Estimator::estimate_all(std::span<const std::array<int, 3>> voxels, Vec3* normals,
                             FirstEstimate* estimates, unsigned threads) const {
  parallel_for(voxels.size(), threads, 256, [&](std::size_t begin, std::size_t end) {
    Scratch scratch;  // one per thread: no allocation per voxel
    for (std::size_t i = begin; i < end; ++i) {
      const auto& v = voxels[i];
      if (estimates) {
        normals[i] = first_estimate(v[0], v[1], v[2], scratch, &estimates[i]);
      } else {
        normals[i] = normal_at(v[0], v[1], v[2], scratch);
      }
    }
  });
}

}  // namespace detail

namespace {

// A vector of `count` value-initialised normals: advised for huge pages for the caller's
// std::vector, from the working blocks for HugeVector.
template <typename Normals>
Normals normal_vector(std::size_t count) {
  if constexpr (std::is_same_v<Normals, std::vector<Vec3>>) {
    return detail::advised_vector<Vec3>(count);
  } else {
    return Normals(count);
  }
}

// Normals: std::vector<Vec3> for the caller, HugeVector<Vec3> inside `default`.
template <typename Normals = std::vector<Vec3>>
Normals estimate_each(const Surface& surface, std::span<const std::array<int, 3>> voxels,
                      const NormalOptions& options,
                      detail::HugeVector<detail::FirstEstimate>* estimates = nullptr) {
  Normals normals = normal_vector<Normals>(voxels.size());
  if (estimates) estimates->assign(voxels.size(), detail::FirstEstimate{});
  const std::unique_ptr<detail::Estimator> estimator = detail::make_estimator(surface, options, voxels);
  estimator->estimate_all(voxels, normals.data(), estimates ? estimates->data() : nullptr, options.threads);
  return normals;
}

// `default`: its moment estimates at every shell voxel (and at the requested voxels off the
// shell), then the feature-preserving smoothing among shell voxels (smoothing.cpp). Normals as
// estimate_each's.
template <typename Normals = std::vector<Vec3>>
Normals estimate_default(const Surface& surface, std::span<const std::array<int, 3>> voxels,
                         const NormalOptions& options) {
  const detail::ShellRows rows(surface);
  const auto& shell = surface.shell();
  // The first estimates cover the whole shell (the smoothing reads every neighbour's) and any
  // other requested voxel after it; where[i] is voxel i's place among them. Usually the voxels
  // are the shell itself.
  const bool whole_shell =
      voxels.size() == shell.size() && std::equal(voxels.begin(), voxels.end(), shell.begin());
  std::vector<std::ptrdiff_t> where;
  std::vector<std::array<int, 3>> all;
  if (!whole_shell) {
    where.resize(voxels.size());
    detail::parallel_for(voxels.size(), options.threads, 1024, [&](std::size_t begin, std::size_t end) {
      for (std::size_t i = begin; i < end; ++i)
        where[i] = rows.find(voxels[i][0], voxels[i][1], voxels[i][2]);
    });
    all.assign(shell.begin(), shell.end());
    for (std::size_t i = 0; i < voxels.size(); ++i)
      if (where[i] < 0) {
        where[i] = static_cast<std::ptrdiff_t>(all.size());
        all.push_back(voxels[i]);
      }
  }
  // The per-voxel arrays in huge blocks (common/memory.hpp), but the one returned.
  detail::HugeVector<detail::FirstEstimate> estimates;
  const detail::HugeVector<Vec3> first = estimate_each<detail::HugeVector<Vec3>>(
      surface, whole_shell ? std::span<const std::array<int, 3>>(shell) : all, options, &estimates);
  // The smoothing ball is the same whatever the radius: the largest scale already averages over
  // r, and the smoothing only has to even out the voxel noise between neighbours.
  detail::FeatureSmoothing smoothing(detail::smoothing_radius, detail::feature_angle_deg);
  // Each shell voxel's normal is smoothed, and the voxels next to an edge are refitted to their
  // own face (its plane, or the line of an edge seen next to a corner). The curvature is then read
  // off these normals, and the lean toward its gradient is taken off (correct_leans) every normal
  // but those that took their face's plane, before the refit is applied again (where the line of
  // an edge was taken, the lean comes off the refitted normal and the line takes it back).
  // Every shell voxel is smoothed (the plane refit below reads its neighbours' smoothed normals).
  Normals smoothed_shell = normal_vector<Normals>(shell.size());  // returned if whole_shell
  // Per shell voxel: 1 a sharp edge in its smoothing ball, 2 that and its face's plane taken.
  detail::HugeVector<char> near_edge(shell.size(), 0);
  detail::HugeVector<detail::FaceFit> face_fits(shell.size());  // where the refit is made
  detail::parallel_for(shell.size(), options.threads, 256, [&](std::size_t begin, std::size_t end) {
    detail::FeatureSmoothing::FaceSums face;
    detail::FeatureSmoothing::RowCache cache;  // the voxels of a chunk in shell order: row by row
    for (std::size_t k = begin; k < end; ++k) {
      const Vec3 smoothed = smoothing.smooth(rows, first, k, estimates[k].disagreement, &face, &cache);
      smoothed_shell[k] = smoothed;
      near_edge[k] = smoothing.near_edge(face);
      // Not refitted where the finest scale's normal was kept: its moments reach too little to
      // lean toward an edge, and on the rims of blades a voxel or two thick the face plane is
      // the blade's, not the rim's (with the refit there, the shared meshes' flips 78 → 91 for an
      // RA2 excess 5.32 → 5.29).
      if (!near_edge[k] || estimates[k].finest) continue;
      face_fits[k] = detail::fit_face(face);
      smoothed_shell[k] = detail::refit_to_face(face_fits[k], smoothed);
      if (face_fits[k].kind == detail::FaceFit::plane && !(smoothed_shell[k] == smoothed)) near_edge[k] = 2;
    }
  });
  // The curvature whose gradient the lean fit takes: the smoothed normals' where the ball is one
  // face (see FeatureSmoothing::normals_curvature), elsewhere the moments'. Only the voxels whose
  // lean is taken off or used. Until session 19 it came from the first estimates, whose noise
  // the lean fit then amplified: from the smoothed normals, spheres 0.78 → 0.72°, tori 1.26 →
  // 1.24°, ellipsoids 1.17 → 1.14°, capsules 1.365 → 1.345°, superellipsoids 1.545 → 1.531° (RA2
  // excess 0.302 → 0.2997), bowls 1.52 → 1.50°, and alike on seeds 1–7 and at r = 1.7, 5 and 8;
  // the meshes' RA2 excess 5.277 → 5.282 (held-out 7.317 → 7.321, 6.216 → 6.217), flips the same.
  // Where a wider ball (8, else 6) is one face, the curvature's gradient comes instead from a
  // cubic height field fitted to the smoothed normals over it (WideCurvatureFit), which sees past
  // the blur and the shared noise of the curvatures. Measured (session 20, `voxnorm eval`):
  // spheres 0.724 → 0.689°, tori 1.240 → 1.213°, ellipsoids 1.138 → 1.115°, capsules 1.345 →
  // 1.339°, superellipsoids 1.531 → 1.467° (RA2 excess 0.2997 → 0.280), each of them lower on
  // each of seeds 1–7 too (superellipsoids' excess at seed 3 0.350 → 0.334); bowls, slabs and
  // the cube the same; the meshes' RA2 excess 5.282 → 5.283, held-out 7.321 → 7.334 and 6.217 →
  // 6.213, flips the same. At r = 5 ellipsoids, capsules and cube edges are worse (1.230 →
  // 1.252°, 1.377 → 1.423°, 0.257 → 0.288°), spheres and superellipsoids better.
  const detail::WideCurvatureFit wide[] = {detail::WideCurvatureFit(detail::wide_lean_radii[0]),
                                           detail::WideCurvatureFit(detail::wide_lean_radii[1])};
  detail::HugeVector<Vec3> wide_gradients(shell.size());
  detail::HugeVector<char> has_wide_gradient(shell.size(), 0);
  detail::parallel_for(shell.size(), options.threads, 256, [&](std::size_t begin, std::size_t end) {
    detail::FeatureSmoothing::RowCache cache;
    for (std::size_t k = begin; k < end; ++k) {
      if (estimates[k].lean == 0) continue;
      const double h = smoothing.normals_curvature(rows, smoothed_shell, k, &cache);
      if (!std::isnan(h)) estimates[k].curvature = h;
      if (near_edge[k] || estimates[k].disagreement == 0) continue;  // no lean comes off there
      if (!wide[1].one_face(rows, smoothed_shell, k)) continue;      // nor is the wider ball one
      for (const auto& ball : wide)
        if (ball.gradient(rows, smoothed_shell, k, wide_gradients[k])) {
          has_wide_gradient[k] = 1;
          break;
        }
    }
  });
  smoothing.correct_leans(estimates);
  detail::parallel_for(shell.size(), options.threads, 256, [&](std::size_t begin, std::size_t end) {
    detail::FeatureSmoothing::RowCache cache;
    for (std::size_t k = begin; k < end; ++k) {
      if (estimates[k].lean == 0 || near_edge[k] == 2) continue;
      const bool refitted = near_edge[k] && !estimates[k].finest;
      const double disagreement = estimates[k].disagreement;
      const Vec3 smoothed =
          has_wide_gradient[k]
              ? smoothing.take_off_lean_along(k, disagreement, smoothed_shell[k], wide_gradients[k])
              : smoothing.take_off_lean(rows, first, k, disagreement, smoothed_shell[k], &cache);
      smoothed_shell[k] = refitted ? detail::refit_to_face(face_fits[k], smoothed) : smoothed;
    }
  });
  // Then the faces that are digital planes over a wide ball take their plane's normal, and near
  // an axis, where the terraces are longer than the moments reach, the other voxels take the
  // quadric height field's through their face (both plane_refit.hpp), but for those next to a
  // sharp edge: the edge refit's, whose face ends within the smoothing ball, so that a disc
  // of 6 crosses the edge. Leaving them out cost nothing measurable (the shapes within 0.02°,
  // the meshes' RA2 excess 5.264 → 5.275, held-out 7.326 → 7.317, 6.215 the same) and took what
  // the refit adds on ta_omcv from 3.5 to 0.7 ms on two threads (in-process, against the library
  // without it; most of its voxels in the band are next to edges, and their discs failed).
  detail::HugeVector<char> left_alone;
  detail::refit_to_digital_planes(rows, smoothed_shell, options.threads, &left_alone);
  for (std::size_t k = 0; k < shell.size(); ++k) left_alone[k] |= near_edge[k] != 0;
  detail::refit_near_axis_quadrics(rows, smoothed_shell, options.radius, options.threads, &left_alone);
  if (whole_shell) return smoothed_shell;
  Normals normals = normal_vector<Normals>(voxels.size());
  for (std::size_t i = 0; i < voxels.size(); ++i) {
    const auto k = static_cast<std::size_t>(where[i]);
    normals[i] = k < shell.size() ? smoothed_shell[k] : first[k];
  }
  return normals;
}

}  // namespace

std::vector<Vec3> estimate_normals(const Surface& surface, std::span<const std::array<int, 3>> voxels,
                                   const NormalOptions& options) {
  if (options.method == NormalMethod::best) return estimate_default(surface, voxels, options);
  return estimate_each(surface, voxels, options);
}

void release_working_memory() noexcept { detail::release_huge_block_cache(); }

void small_working_arrays_from_malloc(bool from_malloc) noexcept {
  detail::set_page_blocks_from_malloc(from_malloc);
}

SectionNormalStats recompute_section_normals(Section& section, const NormalTable& table,
                                             const NormalOptions& options, bool only_missing) {
  SectionNormalStats stats;
  const Surface surface(section.grid, options.shell, options.threads);
  const NormalTable* old_table = NormalTable::for_type(section.normal_type);
  const bool table_changes = old_table != &table;
  stats.surface_voxels = surface.shell().size();
  std::array<bool, 256> has_direction{};
  if (old_table)
    for (int i = 0; i < 256; ++i)
      has_direction[static_cast<std::size_t>(i)] = old_table->valid(static_cast<std::uint8_t>(i));

  // The voxels to estimate and those whose direction is carried over, x fastest then y then z:
  // collected slice by slice on all threads, each block of slices in order, blocks joined in z
  // order (the same lists whatever the thread count).
  VoxelGrid& grid = section.grid;
  const int nx = grid.nx(), ny = grid.ny(), nz = grid.nz();
  using VoxelList = detail::HugeVector<std::array<int, 3>>;  // in page or huge blocks: no fresh pages
  struct Part {
    VoxelList targets, keep;
    std::size_t voxels = 0;
  };
  std::vector<Part> parts(static_cast<std::size_t>(nz));  // indexed by the block's first slice
  const Voxel* const voxels = grid.voxels().data();
  const std::size_t slice =
      std::max<std::size_t>(1, static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny));
  detail::parallel_for(
      static_cast<std::size_t>(nz), options.threads, std::max<std::size_t>(1, (1 << 18) / slice),
      [&](std::size_t begin, std::size_t end) {
        if (begin >= end) return;
        Part& part = parts[begin];
        // Usually the targets are the block's shell voxels (the shell is in z order).
        const auto& shell = surface.shell();
        auto first_at = [&](std::size_t z) {
          return std::lower_bound(shell.begin(), shell.end(), static_cast<int>(z),
                                  [](const auto& p, int v) { return p[2] < v; });
        };
        part.targets.reserve(static_cast<std::size_t>(first_at(end) - first_at(begin)));
        for (std::size_t zz = begin; zz < end; ++zz)
          for (int y = 0; y < ny; ++y) {
            const int z = static_cast<int>(zz);
            const std::uint8_t* const labels = surface.label_row(y, z);
            const Voxel* const row =
                voxels + static_cast<std::size_t>(nx) *
                             (static_cast<std::size_t>(y) + static_cast<std::size_t>(ny) * zz);
            for (int x = 0; x < nx; ++x) {
              const std::uint8_t label = labels[x];
              if ((label & 3) != Surface::solid) continue;
              ++part.voxels;
              const std::uint8_t index = row[x].normal;
              const bool has = has_direction[index];
              if ((label & Surface::shell_flag) ? (!only_missing || !has || index == 0) : !has) {
                part.targets.push_back({x, y, z});
              } else if (table_changes) {
                part.keep.push_back({x, y, z});
              }
            }
          }
      });
  std::size_t target_count = 0, keep_count = 0;
  for (const Part& p : parts)
    target_count += p.targets.size(), keep_count += p.keep.size(), stats.voxels += p.voxels;
  VoxelList targets, keep;
  if (!parts.empty() && parts[0].targets.size() == target_count && parts[0].keep.size() == keep_count) {
    targets = std::move(parts[0].targets);  // one block
    keep = std::move(parts[0].keep);
  } else {
    targets.reserve(target_count);
    keep.reserve(keep_count);
    for (Part& p : parts) {
      targets.insert(targets.end(), p.targets.begin(), p.targets.end());
      keep.insert(keep.end(), p.keep.begin(), p.keep.end());
      p = Part{};
    }
  }

  // Estimation and snapping; every voxel is written by one thread only, and the estimators read
  // the surface, never the grid. `default` smooths and refits between neighbours after its
  // per-voxel estimates, so it goes through estimate_normals (exactly what `eval` measures); the
  // single-pass methods estimate and snap in one pass, without a vector of normals.
  std::atomic<std::size_t> changed{0};
  detail::HugeVector<Vec3> estimated;
  std::unique_ptr<detail::Estimator> estimator;
  if (options.method == NormalMethod::best) {
    estimated = estimate_default<detail::HugeVector<Vec3>>(surface, targets, options);  // as estimate_normals
  } else {
    estimator = detail::make_estimator(surface, options, targets);
  }
  detail::parallel_for(targets.size(), options.threads, 256, [&](std::size_t begin, std::size_t end) {
    detail::Scratch scratch;  // one per thread: no allocation per voxel
    std::size_t block_changed = 0;
    for (std::size_t i = begin; i < end; ++i) {
      const auto& p = targets[i];
      const Vec3 n = estimator ? estimator->normal_at(p[0], p[1], p[2], scratch) : estimated[i];
      const std::uint8_t index = table.nearest(n);
      Voxel& v = grid.at(p[0], p[1], p[2]);
      block_changed += index != v.normal;
      v.normal = index;
    }
    changed += block_changed;
  });
  detail::parallel_for(keep.size(), options.threads, 1024, [&](std::size_t begin, std::size_t end) {
    std::size_t block_changed = 0;
    for (std::size_t i = begin; i < end; ++i) {
      Voxel& v = grid.at(keep[i][0], keep[i][1], keep[i][2]);
      const std::uint8_t index = table.nearest(*old_table->direction(v.normal));
      block_changed += index != v.normal;
      v.normal = index;
    }
    changed += block_changed;
  });
  stats.changed = changed;
  stats.recomputed = targets.size();
  section.normal_type = table.type();
  return stats;
}

}  // namespace voxnorm
