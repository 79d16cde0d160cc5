// The paper's tangent-plane normals ("Finding Surface Normals From Voxels", §2.3-2.5), following
// Voxel Section Editor III where the paper leaves a gap (../shared/docs/normal-estimation.md §1.3).
//
// Every sum of the method is a correlation of the shell's indicator with a fixed kernel (the
// three |k_a| for the variation, k's components masked to a quarter for the quarter sums), so
// besides summing per voxel it can sum the whole grid at once by FFT: the cost then depends on
// the grid, not on the radius.
#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>

#include "estimators.hpp"
#if VOXNORM_HAVE_FFTW
#include "normals/fft_correlation.hpp"
#endif

namespace voxnorm::detail {
namespace {

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }

enum Quarter { south_west, north_west, south_east, north_east };

// The locked axes a0 < a1 for a normal axis.
std::array<int, 2> locked_axes(int normal_axis) {
  return {normal_axis == 0 ? 1 : 0, normal_axis == 2 ? 1 : 2};
}

// Whether orient_by_ray_count gives n's answer for every direction within `margin` of n: no
// cell a ray steps into is within reach of a cell boundary, and when the counts tie, the sign
// prefer_sky goes by is not within reach of 0. Mirrors orient_by_ray_count's steps, and gives
// its counts (`front`, `back`: orient_by_counts then orients n as orient_by_ray_count does).
bool ray_count_is_stable(const Surface& surface, int x, int y, int z, const Vec3& n, double margin,
                         int& front, int& back) {
  constexpr int steps = 12;
  auto count_along = [&](double sign, bool& stable) {
    int solids = 0;
    int last[3] = {x, y, z};
    const int start[3] = {x, y, z};
    for (int s = 1; s <= steps; ++s) {
      int c[3];
      for (int a = 0; a < 3; ++a) {
        const double t = start[a] + 0.5 + sign * s * n[a];
        const double below = std::floor(t), fraction = t - below;  // to the nearest boundary:
        if (std::min(fraction, 1 - fraction) <= s * margin + 1e-12 * (1 + std::abs(t))) stable = false;
        c[a] = static_cast<int>(below);
      }
      if (c[0] == last[0] && c[1] == last[1] && c[2] == last[2]) continue;
      last[0] = c[0], last[1] = c[1], last[2] = c[2];
      if (in_grid(surface, c[0], c[1], c[2]) && surface.inside(c[0], c[1], c[2])) ++solids;
    }
    return solids;
  };
  bool stable = true;
  front = count_along(1, stable), back = count_along(-1, stable);
  if (!stable) return false;
  // A tie goes to prefer_sky, which looks at n's z first and at y and x only when z is exactly
  // 0: a z within reach of 0 can go either way.
  return front != back || std::abs(n[2]) > margin;
}

#if VOXNORM_HAVE_FFTW
// Cost of each path on one core (measured on this machine: ta_omcv and vengi_cc, r = 3.54 to
// 100): direct, 2.8 ns per cell of each voxel's clipped ball box; FFT, FieldCorrelator::cost_ns
// of this many transforms: the field ½, variation 3·(½ + ½), 3 axes · 3 · (1 + 2·½).
constexpr double direct_ns_per_cell = 2.8;
constexpr double fft_transforms = 21.5;
#endif

}  // namespace

int tangent_normal_axis(const Vec3& variation) {
  // The two axes of highest variation are "locked": the plane spreads along them.
  int normal_axis = 0;
  for (int a = 1; a < 3; ++a)
    if (variation[a] < variation[normal_axis]) normal_axis = a;
  return normal_axis;
}

bool fft_available() {
#if VOXNORM_HAVE_FFTW
  return true;
#else
  return false;
#endif
}

TangentPlaneEstimator::TangentPlaneEstimator(const Surface& surface, double radius)
    : TangentPlaneEstimator(surface, radius, Summation::direct, {}, 1) {}

TangentPlaneEstimator::TangentPlaneEstimator(const Surface& surface, double radius, Summation summation,
                                             std::span<const std::array<int, 3>> voxels, unsigned threads)
    : surface_(surface), radius_(radius) {
  const int reach = static_cast<int>(std::floor(radius));
  const int n[3] = {surface.nx(), surface.ny(), surface.nz()};
  for (int a = 0; a < 3; ++a) reach_[a] = std::max(0, std::min(reach, n[a] - 1));
  // ‖k‖₁ and ‖k‖₂ over the ball clipped to the grid, for the FFT's error bound (one octant,
  // each offset counted with its mirror images).
  double l2 = 0;
  for (int dz = 0; dz <= reach_[2]; ++dz)
    for (int dy = 0; dy <= reach_[1]; ++dy)
      for (int dx = 0; dx <= reach_[0]; ++dx) {
        const double d2 = dx * dx + dy * dy + dz * dz;
        if (d2 == 0 || d2 > radius * radius) continue;
        const double images = (dx ? 2 : 1) * (dy ? 2 : 1) * (dz ? 2 : 1);
        kernel_l1_ += images / d2;  // |k(d)| = 1/|d|²
        l2 += images / (d2 * d2);
      }
  kernel_l2_ = std::sqrt(l2);

  // Direct: every voxel visits its ball's box, clipped to the grid. FFT: a number of transforms of
  // the padded grid, whatever the radius (which only sets the padding).
  strategy_ = Summation::direct;
  if (fft_available() && !voxels.empty() && summation != Summation::direct) {
    bool use_fft = summation == Summation::fft;
#if VOXNORM_HAVE_FFTW
    if (!use_fft) {
      double visits = 0;
      for (const auto& v : voxels) {
        double box = 1;
        for (int a = 0; a < 3; ++a)
          box *= std::min(reach_[a], v[a]) + std::min(reach_[a], n[a] - 1 - v[a]) + 1;
        visits += box;
      }
      use_fft =
          visits * direct_ns_per_cell > FieldCorrelator::cost_ns({n[0], n[1], n[2]}, reach_, fft_transforms);
    }
#endif
    if (use_fft) strategy_ = Summation::fft;
  }
  if (strategy_ == Summation::fft) {
    sums_ = fft_sums(voxels, {}, threads);
    noise_ = fft_noise();
    slot_.assign(static_cast<std::size_t>(n[0]) * n[1] * n[2], -1);
    for (std::size_t i = 0; i < voxels.size(); ++i)
      slot_[cell(voxels[i][0], voxels[i][1], voxels[i][2])] = static_cast<int>(i);
  } else {
    ensure_cache();
  }
}

void TangentPlaneEstimator::ensure_cache() const {
  std::call_once(cache_built_, [this] {
    // Paper §2.5: the derivative kernel is computed once and cached in a (2⌊r⌋+1)³ grid, here
    // clipped to the section's grid (offsets beyond it never reach a cell). The paper's formula
    // (2) is the derivative of 1/|c−p|; VXLSE stores −d/|d|³ = (c−p)/|c−p|³.
    const int sx = 2 * reach_[0] + 1, sy = 2 * reach_[1] + 1, sz = 2 * reach_[2] + 1;
    kernel_.assign(static_cast<std::size_t>(sx) * sy * sz, Vec3{0, 0, 0});
    for (int dz = -reach_[2]; dz <= reach_[2]; ++dz)
      for (int dy = -reach_[1]; dy <= reach_[1]; ++dy)
        for (int dx = -reach_[0]; dx <= reach_[0]; ++dx) {
          const double d2 = dx * dx + dy * dy + dz * dz;
          if (d2 == 0 || d2 > radius_ * radius_) continue;  // Euclidean ball, centre excluded
          const double inv3 = 1.0 / (d2 * std::sqrt(d2));
          const int index = (dx + reach_[0]) + sx * ((dy + reach_[1]) + sy * (dz + reach_[2]));
          kernel_[index] = {-dx * inv3, -dy * inv3, -dz * inv3};
          ++ball_cells_;
        }
  });
}

bool TangentPlaneEstimator::direct_sums(int x, int y, int z, int axis, TangentSums& sums,
                                        Scratch& scratch) const {
  ensure_cache();
  std::vector<int>& selection = scratch.indices;
  // §2.3: the neighbourhood is the surface voxels in the ball (VXLSE 1.4x: the shell cells).
  selection.clear();
  sums = {};
  // The ball, clipped to the section's grid (same order as the cache: z, then y, then x), so a
  // large radius costs at most the grid's cells per voxel, not the whole ball's.
  const int sx = 2 * reach_[0] + 1, sy = 2 * reach_[1] + 1;
  for (int dz = std::max(-reach_[2], -z); dz <= std::min(reach_[2], surface_.nz() - 1 - z); ++dz)
    for (int dy = std::max(-reach_[1], -y); dy <= std::min(reach_[1], surface_.ny() - 1 - y); ++dy)
      for (int dx = std::max(-reach_[0], -x); dx <= std::min(reach_[0], surface_.nx() - 1 - x); ++dx) {
        if (!surface_.in_shell(x + dx, y + dy, z + dz)) continue;
        const int index = (dx + reach_[0]) + sx * ((dy + reach_[1]) + sy * (dz + reach_[2]));
        const Vec3& k = kernel_[index];
        if (k[0] == 0 && k[1] == 0 && k[2] == 0) continue;  // outside the ball, or the voxel itself
        selection.push_back(index);
        for (int a = 0; a < 3; ++a) sums.variation[a] += std::abs(k[a]);  // Σ positive − Σ negative
      }
  if (selection.empty()) return false;  // isolated voxel

  const auto [a0, a1] = locked_axes(axis >= 0 ? axis : tangent_normal_axis(sums.variation));
  // Four quarter sums of the kernel, split at the voxel itself on the two locked axes (VXLSE
  // 1.37 and 1.4x); cells on a split line belong to both halves, as in VXLSE. The third axis is
  // integrated whole.
  for (int index : selection) {
    const int d[3] = {index % sx - reach_[0], (index / sx) % sy - reach_[1], index / (sx * sy) - reach_[2]};
    const Vec3& k = kernel_[index];
    auto add = [&k](Vec3& v) {
      for (int a = 0; a < 3; ++a) v[a] += k[a];
    };
    if (d[a0] <= 0 && d[a1] <= 0) add(sums.quarters[south_west]);
    if (d[a0] <= 0 && d[a1] >= 0) add(sums.quarters[north_west]);
    if (d[a0] >= 0 && d[a1] <= 0) add(sums.quarters[south_east]);
    if (d[a0] >= 0 && d[a1] >= 0) add(sums.quarters[north_east]);
  }
  return true;
}

std::optional<Vec3> TangentPlaneEstimator::finish(int x, int y, int z, const TangentSums& sums, bool empty,
                                                  double noise) const {
  // `noise` > 0: FFT sums, with errors up to it and only the first cross product's differences;
  // any decision within reach of its threshold, or needing another product, is left to direct
  // summation (nullopt).
  if (empty) return local_mass_fallback(surface_, x, y, z);  // isolated voxel
  const int normal_axis = tangent_normal_axis(sums.variation);
  for (int a = 0; a < 3 && noise > 0; ++a)
    if (a != normal_axis && std::abs(sums.variation[a] - sums.variation[normal_axis]) <= 2 * noise)
      return std::nullopt;
  const auto& q = sums.quarters;
  // §2.4: the normal is the cross product of three vertices: VXLSE's (NE−SE)×(SW−SE), then the
  // other three corners in turn when that one is zero. All four have the same orientation.
  const std::array<Vec3, 2> edges[4] = {
      {sub(q[north_east], q[south_east]), sub(q[south_west], q[south_east])},
      {sub(q[north_west], q[north_east]), sub(q[south_east], q[north_east])},
      {sub(q[south_west], q[north_west]), sub(q[north_east], q[north_west])},
      {sub(q[south_east], q[south_west]), sub(q[north_west], q[south_west])},
  };
  constexpr double zero_length = 1e-12;
  const double edge_noise = std::sqrt(3.0) * noise;  // a difference the FFT computed, as a vector
  for (const auto& [u, v] : edges) {
    const Vec3 c = cross(u, v);
    const double length = norm(c);
    const double length_noise =
        2 * (edge_noise * (norm(u) + norm(v) + 2 * edge_noise) + edge_noise * edge_noise);
    if (noise > 0 && length <= zero_length + length_noise) return std::nullopt;
    if (length > zero_length) {
      const Vec3 n{c[0] / length, c[1] / length, c[2] / length};
      if (noise == 0) return orient_by_ray_count(surface_, x, y, z, n);
      int front, back;
      if (!ray_count_is_stable(surface_, x, y, z, n, 2 * length_noise / length, front, back))
        return std::nullopt;
      return orient_by_counts(n, front, back);
    }
  }
  // A needle or a lone line of voxels: no plane. Documented fallback (the paper has none).
  return local_mass_fallback(surface_, x, y, z);
}

Vec3 TangentPlaneEstimator::normal_at(int x, int y, int z, Scratch& scratch) const {
  if (strategy_ == Summation::fft) {
    const int slot = slot_[cell(x, y, z)];
    if (slot >= 0) {
      // No shell cell in the ball: Σ_a|k_a| is 0, else at least 1/r² (one cell at most r away).
      const TangentSums& s = sums_[static_cast<std::size_t>(slot)];
      const double mass = s.variation[0] + s.variation[1] + s.variation[2];
      const double threshold = 0.5 / (radius_ * radius_);
      if (std::abs(mass - threshold) > 3 * noise_) {
        if (const auto n = finish(x, y, z, s, mass < threshold, noise_)) return *n;
      }
    }
    ++fallbacks_;
  }
  TangentSums sums;
  const bool found = direct_sums(x, y, z, -1, sums, scratch);
  return *finish(x, y, z, sums, !found, 0);
}

double TangentPlaneEstimator::fft_noise() const {
#if VOXNORM_HAVE_FFTW
  // A normwise bound for y = F⁻¹(F s · F k) in floating point: each transform errs by at most
  // about ε·log2(N) of its norm, and |F k| ≤ ‖k‖₁, |F s| ≤ ‖s‖₁, so every output errs by less than
  // 2ε·log2(N)·(2‖s‖₂‖k‖₁ + ‖s‖₁‖k‖₂) (twice the usual constant; tangent_test checks it holds).
  // The field s is the shell's indicator; k any of the kernels, bounded by |k(d)|.
  const auto L = FieldCorrelator::padded_size({surface_.nx(), surface_.ny(), surface_.nz()}, reach_);
  const double cells = double(L[0]) * L[1] * L[2];
  const double shell = double(surface_.shell().size());
  return 2 * std::numeric_limits<double>::epsilon() * std::log2(std::max(cells, 2.0)) *
         (2 * std::sqrt(shell) * kernel_l1_ + shell * kernel_l2_);
#else
  return 0;
#endif
}

HugeVector<TangentSums> TangentPlaneEstimator::fft_sums(std::span<const std::array<int, 3>> voxels,
                                                        std::span<const int> axes, unsigned threads) const {
#if VOXNORM_HAVE_FFTW
  const std::array<int, 3> n{surface_.nx(), surface_.ny(), surface_.nz()};
  HugeVector<TangentSums> sums(voxels.size());
  if (voxels.empty()) return sums;
  HugeVector<double> field(static_cast<std::size_t>(n[0]) * n[1] * n[2], 0.0);
  for (const auto& p : surface_.shell()) field[cell(p[0], p[1], p[2])] = 1;
  const FieldCorrelator correlator(n, reach_, field, threads);

  // |k_a(d)| = |d_a|/|d|³ over one octant (d ≥ 0) of the clipped ball, 0 outside it: every kernel
  // below is these magnitudes with signs. Rows along x, for each (|dy|, |dz|).
  const int ox = reach_[0] + 1, oy = reach_[1] + 1, oz = reach_[2] + 1;
  std::array<HugeVector<double>, 3> octant;
  for (auto& o : octant) o.assign(static_cast<std::size_t>(ox) * oy * oz, 0.0);
  for (int dz = 0; dz < oz; ++dz)
    for (int dy = 0; dy < oy; ++dy)
      for (int dx = 0; dx < ox; ++dx) {
        const double d2 = dx * dx + dy * dy + dz * dz;
        if (d2 == 0 || d2 > radius_ * radius_) continue;
        const double inv3 = 1.0 / (d2 * std::sqrt(d2));
        const std::size_t i = dx + static_cast<std::size_t>(ox) * (dy + static_cast<std::size_t>(oy) * dz);
        octant[0][i] = dx * inv3, octant[1][i] = dy * inv3, octant[2][i] = dz * inv3;
      }
  auto octant_row = [&](int component, int dy, int dz) {
    return octant[static_cast<std::size_t>(component)].data() +
           static_cast<std::size_t>(ox) * (std::abs(dy) + static_cast<std::size_t>(oy) * std::abs(dz));
  };
  auto sign = [](int v) { return v > 0 ? 1.0 : v < 0 ? -1.0 : 0.0; };

  // Working memory per thread, allocated here on the calling thread (so that it comes from this
  // thread's malloc arena, which keeps it for the next call) and kept for both passes: fresh
  // pages cost more than the arithmetic.
  // As many threads as Works (at most the jobs, and as many as fit in memory): a thread without
  // one would find the pool empty.
  const unsigned workers =
      std::max(1u, std::min({threads == 0 ? std::thread::hardware_concurrency() : threads, 12u,
                             FieldCorrelator::max_workers(n, reach_)}));
  std::mutex pool_mutex;
  std::vector<std::unique_ptr<FieldCorrelator::Work>> pool;
  for (unsigned t = 0; t < workers; ++t) pool.push_back(std::make_unique<FieldCorrelator::Work>(correlator));
  auto acquire = [&] {
    const std::lock_guard<std::mutex> lock(pool_mutex);
    auto w = std::move(pool.back());
    pool.pop_back();
    return w;
  };
  auto release = [&](std::unique_ptr<FieldCorrelator::Work> w) {
    const std::lock_guard<std::mutex> lock(pool_mutex);
    pool.push_back(std::move(w));
  };

  // The variation Σ|k_a| (a = 0, 1, 2), and the quarter differences of the first cross product,
  // NE − SE and SW − SE, for the normal axes that occur (the other products are needed only
  // where this one is zero, which is rare: those voxels are summed directly). One kernel
  // spectrum per axis and component, SW's (d[a0] ≤ 0, d[a1] ≤ 0); the other quarters are images
  // of it. k is odd, so a quarter's mirror −k(−d) is the opposite quarter (SW → NE), and
  // reflecting a1 turns SW into NW, with s = −1 for k's a1 component (+1 for the others):
  // NE = −conj(ŜW) and SE = −s·conj(ŜW(Rω)) in the spectrum.
  // Which axes occur depends on the variation. When the voxels bring no axes, all three are
  // summed in the same pass as the variation (for every voxel; each keeps its own axis's
  // afterwards): a few transforms more when an axis does not occur, but one pass over all the
  // transforms keeps the threads busy until the end.
  std::array<std::vector<std::size_t>, 3> by_axis;
  std::array<bool, 3> axis_used{};
  if (!axes.empty()) {
    for (std::size_t i = 0; i < voxels.size(); ++i) by_axis[static_cast<std::size_t>(axes[i])].push_back(i);
    for (std::size_t a = 0; a < 3; ++a) axis_used[a] = !by_axis[a].empty();
  } else {
    axis_used.fill(true);
  }
  struct Job {
    int axis, component;  // axis < 0: the variation of `component`
  };
  std::vector<Job> jobs;  // the longer quarter jobs (one transform, two correlations) first
  for (int axis = 0; axis < 3; ++axis)
    if (axis_used[static_cast<std::size_t>(axis)])
      for (int component = 0; component < 3; ++component) jobs.push_back({axis, component});
  for (int a = 0; a < 3; ++a) jobs.push_back({-1, a});
  // Without given axes, each axis's differences for every voxel, until the axes are known.
  std::array<HugeVector<std::array<Vec3, 2>>, 3> candidates;
  if (axes.empty())
    for (auto& c : candidates) c.resize(voxels.size());
  parallel_for(jobs.size(), workers, 1, [&](std::size_t begin, std::size_t end) {
    auto held = acquire();
    FieldCorrelator::Work& work = *held;
    for (std::size_t j = begin; j < end; ++j) {
      const auto [axis, component] = jobs[j];
      if (axis < 0) {
        work.set_even(octant[static_cast<std::size_t>(component)].data());  // |k_c| is even
        work.correlate({});
        for (std::size_t i = 0; i < voxels.size(); ++i)
          sums[i].variation[component] = work.at(voxels[i][0], voxels[i][1], voxels[i][2]);
        continue;
      }
      work.clear();
      const auto [a0, a1] = locked_axes(axis);
      // k_c(d) = −sign(d_c)·|k_c(d)| on SW: rows with d[a0] ≤ 0 and d[a1] ≤ 0 (and dx ≤ 0 only,
      // when x is locked).
      for (int dz = -reach_[2]; dz <= reach_[2]; ++dz)
        for (int dy = -reach_[1]; dy <= reach_[1]; ++dy) {
          const int d[3] = {0, dy, dz};
          if ((a0 != 0 && d[a0] > 0) || d[a1] > 0) continue;
          const double row_sign = component == 0 ? 0 : -sign(d[component]);
          const double negative = component == 0 ? 1 : row_sign;  // dx ≤ 0: −sign(dx) = +1
          const double positive = a0 == 0 ? 0 : component == 0 ? -1 : row_sign;
          work.set_row(dy, dz, octant_row(component, dy, dz), ox, negative, positive);
        }
      work.transform();
      const double s = component == a1 ? -1 : 1;
      using Image = FieldCorrelator::Work::Image;
      const Image differences[2] = {
          {0, -1, 0, s, a1},  // NE − SE = −conj(ŜW) + s·conj(ŜW(Rω))
          {1, 0, 0, s, a1},   // SW − SE = ŜW + s·conj(ŜW(Rω))
      };
      for (std::size_t d = 0; d < 2; ++d) {
        work.correlate(differences[d]);
        const Quarter quarter = d == 0 ? north_east : south_west;
        if (axes.empty()) {
          auto& out = candidates[static_cast<std::size_t>(axis)];
          for (std::size_t i = 0; i < voxels.size(); ++i)
            out[i][d][component] = work.at(voxels[i][0], voxels[i][1], voxels[i][2]);
        } else {
          for (std::size_t i : by_axis[static_cast<std::size_t>(axis)])
            sums[i].quarters[quarter][component] = work.at(voxels[i][0], voxels[i][1], voxels[i][2]);
        }
      }
    }
    release(std::move(held));
  });
  if (axes.empty())
    for (std::size_t i = 0; i < voxels.size(); ++i) {
      const auto& c = candidates[static_cast<std::size_t>(tangent_normal_axis(sums[i].variation))][i];
      sums[i].quarters[north_east] = c[0];
      sums[i].quarters[south_west] = c[1];
    }
  return sums;
#else
  (void)voxels, (void)axes, (void)threads;
  return {};
#endif
}

}  // namespace voxnorm::detail
