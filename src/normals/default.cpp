// `default`: the most accurate estimator voxnorm has. At each of three scales (σ = r/2, and 0.7
// and 0.5 of it) two smoothly weighted moments of the solid cells around the voxel:
//  * the first moment (minus the gradient of the smoothed occupancy) is the most accurate
//    direction where the neighbourhood sees one side of the surface;
//  * the covariance's smallest eigenvector, oriented toward the outside, still finds the plane
//    where it sees both sides of a thin part (plates, shells, legs), where the first moment
//    shrinks toward zero and turns unreliable.
// They are blended by how much of the first moment a flat one-sided surface would give
// (ρ = |M1| / M1_flat): ρ ≥ 0.6 uses the first moment alone, ρ ≤ 0.2 the covariance alone.
// The scale is chosen per voxel (MultiScaleEstimator, below): the largest one that agrees with
// every finer one. estimate.cpp then smooths the result between neighbours (smoothing.cpp).
//
// The weight is separable, w(d) = b(dx)·b(dy)·b(dz). Below σ = 3 (radii below 6, the default
// 3.54 and the TS preset 1.7 among them), b is a sampled Gaussian: the product is isotropic, so
// a curved surface is weighed alike in every direction. From σ = 3 up, b is five box filters in
// a row (a B-spline close to a Gaussian, slightly less round), which makes the moments of the
// whole grid computable with running sums in a time that does not depend on the radius (the
// "grid" path); for few voxels or small radii the direct sum over the (2H+1)³ support, or the
// rows path, is faster. All give the same numbers (tests check it).
#include <algorithm>
#include <limits>
#include <optional>
#include <span>

#include "common/memory.hpp"
#include "direct_sums.hpp"
#include "estimators.hpp"

namespace voxnorm::detail {
namespace {

// Half-widths of `count` boxes (each of variance h(h+1)/3) whose summed variance is closest to
// σ²: h or h + 1 each. Five boxes in a row are close to a Gaussian, and so close to isotropic.
std::vector<int> box_half_widths(double sigma, int count) {
  const double per_box = sigma * sigma / count;
  const int h = std::max(0, static_cast<int>(std::floor((-1 + std::sqrt(1 + 12 * per_box)) / 2)));
  std::vector<int> best;
  double best_error = 1e300;
  for (int wider = 0; wider <= count; ++wider) {
    const double variance = ((count - wider) * h * (h + 1) + wider * (h + 1) * (h + 2)) / 3.0;
    const double error = std::abs(variance - sigma * sigma);
    if (error < best_error) {
      best_error = error;
      best.assign(static_cast<std::size_t>(count - wider), h);
      best.insert(best.end(), static_cast<std::size_t>(wider), h + 1);
    }
  }
  return best;
}

// In-place running box sum of half-width h over line[0, n) (values beyond are zero); the result
// is written over `line`, which must have room for n + 2h cells around the data: `line` points at
// index 0 of a buffer with `margin` cells before it and after n.
void box_pass(double* line, int begin, int end, int h, std::vector<double>& scratch) {
  // Output support grows by h on each side: [begin − h, end + h).
  const int out_begin = begin - h, out_end = end + h;
  scratch.assign(static_cast<std::size_t>(out_end - out_begin), 0.0);
  double running = 0;
  // out[i] = Σ_{j=i−h}^{i+h} in[j]
  for (int i = out_begin; i < out_end; ++i) {
    const int add = i + h, drop = i - h - 1;
    if (add >= begin && add < end) running += line[add];
    if (drop >= begin && drop < end) running -= line[drop];
    scratch[static_cast<std::size_t>(i - out_begin)] = running;
  }
  for (int i = out_begin; i < out_end; ++i) line[i] = scratch[static_cast<std::size_t>(i - out_begin)];
}

constexpr int box_count = 5;
// Below this σ the weight is a sampled Gaussian rather than a cascade of boxes. The boxes are
// there for the grid path, which pays off only at large radii; the Gaussian is more accurate,
// and only with it is the lean toward the curvature's gradient taken off (lean_terms). At
// σ = 1.77 (the default radius) the Gaussian measured 0.77° on the spheres against the boxes'
// 0.87 (slabs 0.89 vs 1.06, superellipsoids 2.14 vs 2.23), the meshes within ±0.05. Until
// session 10 the boxes began at σ = 2, and accuracy fell off a cliff just above r = 4: at
// r = 4, 5 and 5.9 the Gaussian (this bound) measured ellipsoids 1.28°, 1.34°, 1.48° against the
// boxes' 1.72°, 2.09°, 2.15°, superellipsoids 1.79°, 1.80°, 1.94° against 2.76°, 2.85°, 2.58°,
// the shared meshes' RA2 excess 5.47, 5.44, 5.45 against 5.69, 5.53, 5.48, with spheres
// 0.02–0.06° worse; ta_omcv took as long either way. At σ = 4 (r = 8) the Gaussian is no
// longer better (spheres 1.08° against 0.79°: its lean correction, σ² times the curvature's
// gradient, amplifies that gradient's noise), so the boxes take over from σ = 3.
constexpr double small_sigma = 3.0;
// Measured on this machine (ta_omcv, one thread): the grid path costs about as much per grid cell
// as the direct path does per 300 neighbourhood cells of a voxel.
constexpr double grid_cost_per_cell = 300;

// Smooths grid lines with the scale's weight b: out[t] = Σ_s b(t − s)·in[s]·s^power for t in the
// line, either with b tabulated (cost length·min(length, 2·reach + 1) a line) or with the box
// cascade, each box a difference of prefix sums (cost about 2·(length + the spread still
// needed) a box, whatever the radius), whichever does fewer operations. Several lines side by
// side are smoothed together, a row of lines at a time (contiguous, vectorizable).
class LineSmoother {
 public:
  // `kernel` is b tabulated over [−reach, reach], `boxes` the cascade's half-widths (Σ = reach).
  LineSmoother(int length, int reach, const std::vector<int>& boxes, const std::vector<double>& kernel)
      : length_(length), reach_(reach), boxes_(boxes), kernel_(kernel) {
    // Box k reads the spread of the boxes before it and writes what the ones after it still
    // spread into the line: positions [−S_k, L − 1 + S_k] in, [−S_(k+1), L − 1 + S_(k+1)] out,
    // S_k the half-widths from box k on (the first box's input is the line itself).
    double box_cost = 0;
    int after = reach;
    for (std::size_t k = 0; k < boxes.size(); ++k) {
      const int before = after;
      after -= boxes[k];
      box_cost += (k == 0 ? length : length + 2.0 * before) + (length + 2.0 * after);
    }
    const double direct_cost = double(length) * std::min(length, 2 * reach + 1);
    by_boxes_ = !boxes.empty() && box_cost < direct_cost;
    line_cost_ = by_boxes_ ? box_cost : direct_cost;
  }

  // Operations smooth_lines() spends on each line.
  double line_cost() const { return line_cost_; }

  // One output of smooth(), out[t], summed with the tabulated kernel (its direct way, the same
  // operations): about min(length, 2·reach + 1) operations, for lines of which few outputs are
  // wanted.
  double at(const double* in, std::size_t stride, int power, int t) const {
    double sum = 0;
    const int s0 = std::max(0, t - reach_), s1 = std::min(length_ - 1, t + reach_);
    for (int u = s0; u <= s1; ++u) {
      const double v = in[static_cast<std::size_t>(u) * stride], uu = static_cast<double>(u);
      sum += kernel_[static_cast<std::size_t>(t - u + reach_)] * (power == 0   ? v
                                                                  : power == 1 ? v * uu
                                                                               : v * uu * uu);
    }
    return sum;
  }

  // One line, element t at in[t·stride], to out[t·out_stride].
  void smooth(const double* in, std::size_t stride, int power, double* out, std::size_t out_stride) {
    bool any = false;
    for (int t = 0; t < length_; ++t) any |= in[t * stride] != 0;
    if (!any) {
      for (int t = 0; t < length_; ++t) out[t * out_stride] = 0;
      return;
    }
    smooth_lines(in, stride, 1, power, out, out_stride);
  }

  // `width` lines side by side: element t of line j at in[t·step + j], to out[t·out_step + j].
  // Every line gets the same operations in the same order, whatever the width.
  void smooth_lines(const double* in, std::size_t step, std::size_t width, int power, double* out,
                    std::size_t out_step) {
    const std::size_t w = width, L = static_cast<std::size_t>(length_);
    auto scaled = [&](double* to, std::size_t t, const double* from) {
      const double tt = static_cast<double>(t);
      if (power == 0)
        for (std::size_t j = 0; j < w; ++j) to[j] = from[j];
      else if (power == 1)
        for (std::size_t j = 0; j < w; ++j) to[j] = from[j] * tt;
      else
        for (std::size_t j = 0; j < w; ++j) to[j] = from[j] * tt * tt;
    };
    if (!by_boxes_) {
      lines_.resize(L * w);
      for (std::size_t t = 0; t < L; ++t) scaled(lines_.data() + t * w, t, in + t * step);
      for (int t = 0; t < length_; ++t) {
        double* sum = out + static_cast<std::size_t>(t) * out_step;
        std::fill_n(sum, w, 0.0);
        const int s0 = std::max(0, t - reach_), s1 = std::min(length_ - 1, t + reach_);
        for (int u = s0; u <= s1; ++u) {
          const double k = kernel_[static_cast<std::size_t>(t - u + reach_)];
          const double* b = lines_.data() + static_cast<std::size_t>(u) * w;
          for (std::size_t j = 0; j < w; ++j) sum[j] += k * b[j];
        }
      }
      return;
    }
    // Position p of the spread line at row p + reach of lines_; prefix row m: Σ of the m rows
    // from the box's first input row.
    const std::size_t rows = L + 2 * static_cast<std::size_t>(reach_);
    lines_.resize(rows * w);
    line_prefix_.resize((rows + 1) * w);
    const std::size_t pad = static_cast<std::size_t>(reach_);
    for (std::size_t t = 0; t < L; ++t) scaled(lines_.data() + (t + pad) * w, t, in + t * step);
    std::size_t after = pad;
    for (std::size_t k = 0; k < boxes_.size(); ++k) {
      const std::size_t h = static_cast<std::size_t>(boxes_[k]), before = after;
      after -= h;
      // Input rows [first, first + count): the line itself for the first box (zero around it).
      const std::size_t first = k == 0 ? pad : pad - before, count = k == 0 ? L : L + 2 * before;
      double* prefix = line_prefix_.data();
      std::fill_n(prefix, w, 0.0);
      for (std::size_t i = 0; i < count; ++i) {
        const double* b = lines_.data() + (first + i) * w;
        for (std::size_t j = 0; j < w; ++j) prefix[(i + 1) * w + j] = prefix[i * w + j] + b[j];
      }
      // Output rows [pad − after, pad + L + after): the window [row − h, row + h] of input rows,
      // clamped to the input (the first box's zeros add nothing).
      for (std::size_t row = pad - after; row < pad + L + after; ++row) {
        const long r = static_cast<long>(row) - static_cast<long>(first), span = static_cast<long>(h);
        const long lo = std::clamp(r - span, 0L, static_cast<long>(count)),
                   hi = std::clamp(r + span + 1, lo, static_cast<long>(count));
        const double* top = prefix + static_cast<std::size_t>(hi) * w;
        const double* bottom = prefix + static_cast<std::size_t>(lo) * w;
        double* b = lines_.data() + row * w;
        for (std::size_t j = 0; j < w; ++j) b[j] = top[j] - bottom[j];
      }
    }
    for (std::size_t t = 0; t < L; ++t) std::copy_n(lines_.data() + (t + pad) * w, w, out + t * out_step);
  }

 private:
  int length_, reach_;
  const std::vector<int>& boxes_;
  const std::vector<double>& kernel_;
  bool by_boxes_ = false;
  double line_cost_ = 0;
  std::vector<double> lines_, line_prefix_;  // a row of lines each
};

// The moments of one scale: the weight w(d) = b(dx)·b(dy)·b(dz) of standard deviation σ, summed
// directly, by rows or over the whole grid (whichever the cost model finds cheapest).
class MomentScale {
 public:
  // `radius`: the method's radius (orient_to_outside looks in orientation_radius(radius)).
  // `bits`: the surface's occupancy, shared by the scales (read by the direct sums).
  MomentScale(const Surface& surface, const OccupancyBits& bits, double sigma, double radius,
              Summation summation, std::span<const std::array<int, 3>> voxels, unsigned threads)
      : surface_(surface) {
    if (sigma < small_sigma) {
      // A sampled Gaussian over ±2.5σ (at most 8 cells a side), summed directly or by rows
      // (the cost model does not choose the grid path, whose running sums need boxes; asked
      // for, it smooths its lines with the tabulated weight).
      reach_ = static_cast<int>(std::ceil(2.5 * sigma));
      weights_.assign(static_cast<std::size_t>(2 * reach_ + 1), 0.0);
      for (int k = -reach_; k <= reach_; ++k)
        weights_[static_cast<std::size_t>(k + reach_)] = std::exp(-k * k / (2 * sigma * sigma));
    } else {
      boxes_ = box_half_widths(sigma, box_count);
      for (int h : boxes_) reach_ += h;
      // b = box ∗ box ∗ box, tabulated over [−reach, reach].
      weights_.assign(static_cast<std::size_t>(2 * reach_ + 1), 0.0);
      weights_[static_cast<std::size_t>(reach_)] = 1;
      std::vector<double> scratch;
      int begin = reach_, end = reach_ + 1;
      for (int h : boxes_) {
        box_pass(weights_.data(), begin, end, h, scratch);
        begin -= h, end += h;
      }
    }
    double total = 0, half = 0;
    for (int k = -reach_; k <= reach_; ++k) {
      total += weight(k);
      if (k < 0) half += -k * weight(k);
    }
    flat_moment_ = half * total * total;
    const DirectSums::Scale self[] = {{reach_, &weights_}};
    own_sums_.emplace(bits, surface, self);
    outside_.emplace(bits, surface, orientation_radius(radius));

    // Cost of each way of summing, in units of one neighbourhood cell visited by the direct sum
    // cell by cell, about 1.8 ns (constants measured on this machine, ta_omcv, one thread). The
    // table-driven direct sum costs about 1.3 + 2 ns per neighbourhood row and per table.
    const double cells = double(surface.nx()) * surface.ny() * surface.nz();
    const double targets = double(voxels.size());
    const double side = 2.0 * reach_ + 1;
    const double rows_y = std::min(side, double(surface.ny())), rows_z = std::min(side, double(surface.nz()));
    const double direct_cost = !own_sums_->usable()
                                   ? targets * side * side * std::min(side, double(surface.nx()))
                                   : targets * rows_y * rows_z * (0.7 + 1.1 * double(own_sums_->tables()));
    const double rows_cost = cells * 20 + targets * rows_y * rows_z * 4;
    const double grid_cost = cells * grid_cost_per_cell;
    const bool grid_fits =
        !boxes_.empty() && cells * 7 * sizeof(double) < 4e9;  // peak: about 7 doubles per cell
    strategy_ = summation;
    if (summation == Summation::automatic || summation == Summation::fft) {  // fft: tangent only
      strategy_ = Summation::rows;
      if (direct_cost < rows_cost) strategy_ = Summation::direct;
      if (grid_fits && grid_cost < std::min(direct_cost, rows_cost)) strategy_ = Summation::grid;
    }
    if (strategy_ == Summation::grid) build_fields(voxels, threads);
    if (strategy_ == Summation::rows) build_rows(threads);
  }

  LocalMoments direct(int x, int y, int z) const {
    if (!own_sums_->usable()) return direct_by_cells(x, y, z);
    return own_sums_->sum_one(x, y, z);
  }

  // The direct sum cell by cell, for reaches beyond the tables' (only ever chosen when the
  // grid path cannot be: a very large radius on a huge grid).
  LocalMoments direct_by_cells(int x, int y, int z) const {
    LocalMoments m;
    const int x0 = std::max(-reach_, -x), x1 = std::min(reach_, surface_.nx() - 1 - x);
    for (int dz = std::max(-reach_, -z); dz <= std::min(reach_, surface_.nz() - 1 - z); ++dz) {
      for (int dy = std::max(-reach_, -y); dy <= std::min(reach_, surface_.ny() - 1 - y); ++dy) {
        double s0 = 0, s1 = 0, s2 = 0;
        for (int dx = x0; dx <= x1; ++dx) {
          if (!surface_.inside(x + dx, y + dy, z + dz)) continue;
          const double w = weight(dx);
          s0 += w, s1 += w * dx, s2 += w * dx * dx;
        }
        if (s0 == 0) continue;
        m.add_row(weight(dy) * weight(dz), dy, dz, s0, s1, s2);
      }
    }
    return m;
  }

  LocalMoments from_fields(int x, int y, int z) const {
    const int t = slot_[index(x, y, z)];
    if (t < 0) return direct(x, y, z);  // not among the voxels the fields were built for
    const auto& field = target_fields_[static_cast<std::size_t>(t)];
    auto f = [&](int k) { return field[k]; };
    const double s0 = f(0), sx = f(1), sy = f(2), sz = f(3);
    LocalMoments m;
    m.mass = s0;
    m.first = {sx - x * s0, sy - y * s0, sz - z * s0};
    m.second[0] = f(4) - 2.0 * x * sx + double(x) * x * s0;
    m.second[1] = f(5) - 2.0 * y * sy + double(y) * y * s0;
    m.second[2] = f(6) - 2.0 * z * sz + double(z) * z * s0;
    m.second[3] = f(7) - x * sy - y * sx + double(x) * y * s0;
    m.second[4] = f(8) - x * sz - z * sx + double(x) * z * s0;
    m.second[5] = f(9) - y * sz - z * sy + double(y) * z * s0;
    return m;
  }

  // Rows: every grid row smoothed along x once (local moments Σ b(dx)·inside·dxᵏ, k ≤ 2, stored
  // as floats: 12 bytes per cell), then each voxel folds in the rows of its y-z neighbourhood.
  void build_rows(unsigned threads) {
    const int nx = surface_.nx(), ny = surface_.ny(), nz = surface_.nz();
    const std::size_t cells = static_cast<std::size_t>(nx) * ny * nz;
    rows_ = allocate_huge<float>(3 * cells);  // uninitialised: every row is written below, on all threads
    parallel_for(static_cast<std::size_t>(ny) * nz, threads, 64, [&](std::size_t begin, std::size_t end) {
      LineSmoother smoother(nx, reach_, boxes_, weights_);
      std::vector<double> line(static_cast<std::size_t>(nx)), out[3];
      for (auto& o : out) o.assign(static_cast<std::size_t>(nx), 0.0);
      for (std::size_t r = begin; r < end; ++r) {
        const int y = static_cast<int>(r % ny), z = static_cast<int>(r / ny);
        bool any = false;
        for (int x = 0; x < nx; ++x) any |= (line[x] = surface_.inside(x, y, z) ? 1.0 : 0.0) != 0;
        float* row = rows_.get() + 3 * index(0, y, z);
        if (!any) {
          std::fill(row, row + 3 * static_cast<std::size_t>(nx), 0.0f);
          continue;
        }
        for (int k = 0; k < 3; ++k) {
          std::fill(out[k].begin(), out[k].end(), 0.0);
          smoother.smooth(line.data(), 1, k, out[k].data(), 1);
        }
        for (int x = 0; x < nx; ++x) {  // absolute powers of p → powers of d = p − x
          row[3 * x + 0] = static_cast<float>(out[0][x]);
          row[3 * x + 1] = static_cast<float>(out[1][x] - x * out[0][x]);
          row[3 * x + 2] = static_cast<float>(out[2][x] - 2.0 * x * out[1][x] + double(x) * x * out[0][x]);
        }
      }
    });
  }

  LocalMoments from_rows(int x, int y, int z) const {
    LocalMoments m;
    for (int dz = std::max(-reach_, -z); dz <= std::min(reach_, surface_.nz() - 1 - z); ++dz) {
      for (int dy = std::max(-reach_, -y); dy <= std::min(reach_, surface_.ny() - 1 - y); ++dy) {
        const float* cell = rows_.get() + 3 * index(x, y + dy, z + dz);
        const double s0 = cell[0], s1 = cell[1], s2 = cell[2];
        if (s0 == 0) continue;
        m.add_row(weight(dy) * weight(dz), dy, dz, s0, s1, s2);
      }
    }
    return m;
  }

  double weight(int k) const { return weights_[static_cast<std::size_t>(k + reach_)]; }
  const std::vector<double>& weights() const { return weights_; }  // b over [−reach, reach]
  int reach() const { return reach_; }
  Summation strategy() const { return strategy_; }

 private:
  std::size_t index(int x, int y, int z) const {
    return static_cast<std::size_t>(x) +
           static_cast<std::size_t>(surface_.nx()) * (y + static_cast<std::size_t>(surface_.ny()) * z);
  }

  // The ten sums Σ_p w(p − c)·inside(p)·P(p) for P = xᵃ·yᵇ·zᶜ, (a, b, c) in the order of
  // from_fields, at every target voxel. The weight is separable, so each is three 1-D smoothings,
  // and the polynomial factors of the other axes are constant along a line: along x only
  // xᵃ·inside (a ≤ 2) needs smoothing (3 lines), along y the six yᵇ·A_a, along z the ten
  // zᶜ·B_ab. Inputs live in the grid and outputs are needed only there, so every 1-D pass stays
  // on one grid line. The x and y passes run slice by slice (A lives one slice at a time), the z
  // pass column by column, keeping only the target voxels' values.
  void build_fields(std::span<const std::array<int, 3>> targets, unsigned threads) {
    const int nx = surface_.nx(), ny = surface_.ny(), nz = surface_.nz();
    const std::size_t cells = static_cast<std::size_t>(nx) * ny * nz,
                      slice = static_cast<std::size_t>(nx) * ny;
    slot_.assign(cells, -1);
    for (std::size_t t = 0; t < targets.size(); ++t)
      slot_[index(targets[t][0], targets[t][1], targets[t][2])] = static_cast<int>(t);
    target_fields_.assign(targets.size(), {});

    // (source A index, power of y) for the six B fields.
    static constexpr int b_jobs[6][2] = {{0, 0}, {0, 1}, {0, 2}, {1, 0}, {1, 1}, {2, 0}};
    std::array<HugeArray<double>, 6> b_fields;  // uninitialised: the y pass writes every cell
    for (auto& f : b_fields) f = allocate_huge<double>(cells);
    parallel_for(static_cast<std::size_t>(nz), threads, 1, [&](std::size_t begin, std::size_t end) {
      LineSmoother along_x(nx, reach_, boxes_, weights_), along_y(ny, reach_, boxes_, weights_);
      std::vector<double> occupancy(slice), a_fields[3];
      for (auto& f : a_fields) f.resize(slice);
      for (std::size_t z = begin; z < end; ++z) {
        for (int y = 0; y < ny; ++y)
          for (int x = 0; x < nx; ++x)
            occupancy[y * nx + x] = surface_.inside(x, y, static_cast<int>(z)) ? 1.0 : 0.0;
        for (int y = 0; y < ny; ++y)
          for (int k = 0; k < 3; ++k)
            along_x.smooth(occupancy.data() + y * nx, 1, k, a_fields[k].data() + y * nx, 1);
        for (int j = 0; j < 6; ++j)  // the slice's columns side by side
          along_y.smooth_lines(a_fields[b_jobs[j][0]].data(), static_cast<std::size_t>(nx),
                               static_cast<std::size_t>(nx), b_jobs[j][1], b_fields[j].get() + z * slice,
                               static_cast<std::size_t>(nx));
      }
    });
    // (source B index, power of z) for the ten fields, in from_fields order:
    // 1, x, y, z, x², y², z², xy, xz, yz.
    static constexpr int z_jobs[10][2] = {{0, 0}, {3, 0}, {1, 0}, {0, 1}, {5, 0},
                                          {2, 0}, {0, 2}, {4, 0}, {3, 1}, {1, 1}};
    // Blocks of `block` adjacent columns side by side, those with a target voxel only.
    constexpr std::size_t block = 64;
    const std::size_t blocks = (slice + block - 1) / block;
    parallel_for(blocks, threads, 1, [&](std::size_t begin, std::size_t end) {
      LineSmoother along_z(nz, reach_, boxes_, weights_);
      std::vector<double> columns(static_cast<std::size_t>(nz) * block);
      for (std::size_t b = begin; b < end; ++b) {
        const std::size_t c0 = b * block, width = std::min(block, slice - c0);
        std::size_t wanted = 0;
        for (int z = 0; z < nz; ++z)
          for (std::size_t c = c0; c < c0 + width; ++c) wanted += slot_[c + z * slice] >= 0;
        if (wanted == 0) continue;
        // Few targets under a wide kernel (a column of a shell holds a few voxels): each output
        // summed on its own, at about twice the cost per operation of the lines side by side.
        if (2.0 * double(wanted) * std::min(nz, 2 * reach_ + 1) < double(width) * along_z.line_cost()) {
          for (std::size_t c = c0; c < c0 + width; ++c)
            for (int z = 0; z < nz; ++z)
              if (const int t = slot_[c + z * slice]; t >= 0)
                for (int j = 0; j < 10; ++j)
                  target_fields_[static_cast<std::size_t>(t)][j] =
                      along_z.at(b_fields[z_jobs[j][0]].get() + c, slice, z_jobs[j][1], z);
          continue;
        }
        for (int j = 0; j < 10; ++j) {
          along_z.smooth_lines(b_fields[z_jobs[j][0]].get() + c0, slice, width, z_jobs[j][1], columns.data(),
                               width);
          for (int z = 0; z < nz; ++z)
            for (std::size_t c = c0; c < c0 + width; ++c)
              if (const int t = slot_[c + z * slice]; t >= 0)
                target_fields_[static_cast<std::size_t>(t)][j] =
                    columns[static_cast<std::size_t>(z) * width + c - c0];
        }
      }
    });
  }

 public:
  // The scale's normal from its moments at (x, y, z).
  // `outside`: the orientation ball's outside cells (BallOutside::gather_neighbours here when
  // `gathered` is false, the ball's sums only if the neighbours leave the sign open; shared by
  // the scales of one voxel).
  Vec3 normal_from(const LocalMoments& m, int x, int y, int z, OutsideCells& outside, bool& gathered) const {
    const Vec3 moment{-m.first[0], -m.first[1], -m.first[2]};
    const double blend = first_moment_share(m);
    const Vec3 mass_normal = normalized_or_zero(moment);
    if (blend >= 1.0) return mass_normal;
    std::array<double, 9> covariance;
    const double mean[3] = {m.first[0] / m.mass, m.first[1] / m.mass, m.first[2] / m.mass};
    const int pairs[6][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};
    for (int k = 0; k < 6; ++k) {
      const int a = pairs[k][0], b = pairs[k][1];
      covariance[3 * a + b] = covariance[3 * b + a] = m.second[k] / m.mass - mean[a] * mean[b];
    }
    double smallest = 0, middle = 0;
    const Vec3 axis = smallest_eigenvector(covariance, &smallest, &middle);
    // Where the covariance has no thin direction (its two smallest variances within a quarter of
    // each other) and its axis is more than 60° from the first moment's, the neighbourhood is not
    // a thin part the voxel lies on but an acute edge (a wedge whose axis runs across it, from
    // one face to the other) or a rod (whose axis is any direction of its cross-section): the
    // first moment alone. Until session 21 the axis entered there too, and where it fell on the
    // other side of the moment it was taken alone: on cones whose base rim is acute, rim voxels
    // faced up to 143° from the nearest face (Estimators.DefaultTakesNoAxisAcrossAnAcuteEdge).
    // Measured (session 21): flips on the shared meshes 78 → 72, on the held-out ones 195 → 181
    // and 137 → 120, their RA2 excess 5.283 → 5.285, 7.334 → 7.342 and 6.213 → 6.221; the
    // evaluation's shapes within 0.005° on every family and seeds 1–7 (no flips); at r = 5 cube
    // corners 2.37° → 1.53°, at r = 8 cube edges 0.40° → 0.34°; on `voxnorm eval --extra`
    // (standard placement and seeds 1–3) no flips on the cones (6, 0, 2 and 5 before). Before the
    // scales had a floor (MultiScaleEstimator::min_sigma) the rule had to leave out the scales
    // where the moment has no share in the blend: at σ 0.42 it is next to nothing, and the TS
    // preset's 2-voxel slab went 0.11° → 0.68° (3.26° with the floor removed now). With the floor
    // that condition only cost flips at r = 1.7: `eval --extra`'s cylinders and cones 10 and 7
    // with it, 1 and 2 without. The orientation's neighbours are gathered only past this point.
    if (!(mass_normal == Vec3{0, 0, 0}) && smallest > no_thin_direction * middle &&
        std::abs(dot(axis, mass_normal)) < 0.5)
      return mass_normal;
    // The sign: where the air the voxel touches lies on one side of the plane, clearly along its
    // normal, that side (side_of_neighbours), never the mass moment's: on a shell a few voxels
    // thick the moment leans toward the convex side whichever side the voxel is on. Where that
    // air does not tell (it lies on both sides, a part one voxel thick, or in the plane, the rim
    // of a plate or a blade's edge), the first moment does: it points away from the solid the
    // weight sees, so its side of the plane holds less of it. The ball's outside cells decide
    // only what neither does (a moment in the plane). Measured (session 10) against the ball's
    // cells deciding both of those cases: flips on the shared meshes 97 → 79 (rotor 55 → 39), on
    // the 29 held-out meshes 351 → 341, the same at r = 5 to 12; bowls 1.59 → 1.61°.
    if (!gathered) outside_->gather_neighbours(x, y, z, outside);
    gathered = true;
    const Vec3 reversed{-axis[0], -axis[1], -axis[2]};
    const double along = dot(axis, mass_normal);
    const int side = side_of_neighbours(outside.neighbours, axis);
    const Vec3 plane_normal = side != 0    ? (side > 0 ? axis : reversed)
                              : along != 0 ? (along > 0 ? axis : reversed)
                                           : outside_->orient(x, y, z, axis, outside);
    if (dot(plane_normal, mass_normal) <= 0) return plane_normal;
    const Vec3 mixed{blend * mass_normal[0] + (1 - blend) * plane_normal[0],
                     blend * mass_normal[1] + (1 - blend) * plane_normal[1],
                     blend * mass_normal[2] + (1 - blend) * plane_normal[2]};
    const Vec3 n = normalized_or_zero(mixed);
    return n == Vec3{0, 0, 0} ? local_mass_fallback(surface_, x, y, z) : n;
  }

  static constexpr double no_thin_direction = 0.75;  // smallest ÷ middle variance, see normal_from

  // Whether the weight is a sampled Gaussian (σ below small_sigma), whose moments give the
  // smoothed occupancy's derivatives exactly: ∇f = M1/σ², ∇²f = M2/σ⁴ − M0·I/σ².
  bool gaussian() const { return boxes_.empty(); }
  // The weights' sum over the whole neighbourhood (the mass of an all-solid one).
  double full_mass() const {
    double line = 0;
    for (double w : weights_) line += w;
    return line * line * line;
  }
  // The first moment's share in normal_from's blend.
  double first_moment_share(const LocalMoments& m) const {
    const double reliability = std::sqrt(dot(m.first, m.first)) / flat_moment_;
    return std::clamp((reliability - 0.2) / 0.4, 0.0, 1.0);
  }

  LocalMoments moments(int x, int y, int z) const {
    return strategy_ == Summation::grid   ? from_fields(x, y, z)
           : strategy_ == Summation::rows ? from_rows(x, y, z)
                                          : direct(x, y, z);
  }

 private:
  const Surface& surface_;
  std::vector<int> boxes_;
  int reach_ = 0;
  std::vector<double> weights_;
  std::optional<DirectSums> own_sums_;  // the direct path's tables
  double flat_moment_ = 0;
  std::optional<BallOutside> outside_;  // the orientation ball's outside cells
  Summation strategy_ = Summation::direct;
  HugeVector<int> slot_;  // per cell: its index among the targets, or −1
  HugeVector<std::array<double, 10>> target_fields_;
  HugeArray<float> rows_;  // 3 per cell (rows summation)
};

}  // namespace

// `default`: the moments at three scales, σ = r/2 and 0.7 and 0.5 of it (of 3.54/2 at most, see
// below), and the largest scale
// whose normal agrees with every finer one (the intersection-of-confidence-intervals rule): on a
// smooth surface the largest scale averages out the voxel noise; near an edge, a corner or a
// part thinner than its ball it leans, disagrees with the finer scales, and a finer scale that
// still sees one side is used. Two normals agree when their angle is within κ·(e_i + e_j),
// where e(σ) = 4.5°/σ² is about the third quartile of a scale's own error on digitized spheres
// (its voxel noise) and κ = 1.25. Where the scale that disagreed is off the finest by more than
// twice that (strong_disagreement_), the finest is kept even when the one between agreed with it.
class MultiScaleEstimator : public Estimator {
 public:
  MultiScaleEstimator(const Surface& surface, double radius, Summation summation,
                      std::span<const std::array<int, 3>> voxels, unsigned threads)
      : bits_(surface, threads), surface_(surface) {
    const double largest = radius / 2;
    std::vector<double> noise_deg;          // per scale
    for (double ratio : {0.5, 0.7, 1.0}) {  // finest first
      // The finer scales are there to resolve voxel-sized features: beyond the default radius
      // they stay where they are at it (σ 0.89 and 1.24) instead of growing with r, and below
      // it they go no finer than min_sigma (nor past r/2).
      const double sigma =
          ratio == 1.0
              ? largest
              : std::min(largest, std::max(min_sigma, ratio * std::min(largest, default_radius / 2)));
      // Below r = 2.8 the floor makes scales equal (σ 0.7 twice at the TS preset's r = 1.7): one
      // of them. Two equal scales always agree, so where the largest disagreed the second was
      // kept with a disagreement of 0 against the first, which the smoothing takes for a flat
      // face and leaves alone; with one, the finest is kept and smoothed, as at the default
      // radius (and it is summed once).
      if (!sigmas_.empty() && sigma == sigmas_.back()) continue;
      scales_.push_back(
          std::make_unique<MomentScale>(surface, bits_, sigma, radius, summation, voxels, threads));
      sigmas_.push_back(sigma);
      full_masses_.push_back(scales_.back()->full_mass());
      noise_deg.push_back(noise_at_sigma / (sigma * sigma));
    }
    for (std::size_t i = 0; i < scales_.size(); ++i)
      for (std::size_t j = 0; j < scales_.size(); ++j)
        agreement_[i][j] = std::cos(std::min(90.0, kappa * (noise_deg[i] + noise_deg[j])) * M_PI / 180);
    for (std::size_t k = 0; k < scales_.size(); ++k)
      strong_disagreement_[k] =
          std::cos(std::min(90.0, 2 * kappa * (noise_deg[0] + noise_deg[k])) * M_PI / 180);
    finest_past_strong_disagreement_ = sigmas_.back() <= default_radius / 2;
    for (const auto& s : scales_)
      if (s->strategy() == Summation::direct) direct_[direct_count_++] = s.get();
    std::array<DirectSums::Scale, 3> direct_scales;
    for (std::size_t k = 0; k < direct_count_; ++k)
      direct_scales[k] = {direct_[k]->reach(), &direct_[k]->weights()};
    fused_.emplace(bits_, surface, std::span<const DirectSums::Scale>(direct_scales.data(), direct_count_));
  }

  Vec3 normal_at(int x, int y, int z, Scratch& scratch) const override {
    FirstEstimate unused;
    return first_estimate(x, y, z, scratch, &unused);
  }

  Vec3 first_estimate(int x, int y, int z, Scratch& scratch, FirstEstimate* estimate) const override {
    std::array<LocalMoments, 3> m;
    direct_moments(x, y, z, m);  // the directly summed scales, in one walk (the others on demand)
    return finish(x, y, z, m, scratch, estimate);
  }

  // Column by column: the voxels of one column (x, y) share the planes of their neighbourhoods
  // (DirectSums::sum_column; on ta_omcv 3.9 planes a voxel instead of 11), the same numbers as
  // one by one. Each column's voxels are finished as soon as they are summed, so that nothing
  // larger than the normals goes through memory.
  void estimate_all(std::span<const std::array<int, 3>> voxels, Vec3* normals, FirstEstimate* estimates,
                    unsigned threads) const override {
    const std::size_t nx = static_cast<std::size_t>(surface_.nx()), columns = nx * surface_.ny();
    if (direct_count_ == 0 || !fused_->usable() || voxels.empty() || columns == 0 ||
        voxels.size() >= std::numeric_limits<std::uint32_t>::max())
      return Estimator::estimate_all(voxels, normals, estimates, threads);
    auto column = [nx](const std::array<int, 3>& v) {
      return static_cast<std::size_t>(v[0]) + nx * static_cast<std::size_t>(v[1]);
    };
    std::vector<std::uint32_t> first(columns + 1, 0), order(voxels.size());  // voxels by column
    for (const auto& v : voxels) ++first[column(v) + 1];
    for (std::size_t c = 0; c < columns; ++c) first[c + 1] += first[c];
    {
      std::vector<std::uint32_t> fill(first.begin(), first.end() - 1);
      for (std::size_t i = 0; i < voxels.size(); ++i)
        order[fill[column(voxels[i])]++] = static_cast<std::uint32_t>(i);
    }
    parallel_for(columns, threads, 16, [&](std::size_t begin, std::size_t end) {
      Scratch scratch;
      std::vector<int> zs;
      std::vector<LocalMoments> sums;
      for (std::size_t c = begin; c < end; ++c) {
        const std::span<std::uint32_t> ids(order.data() + first[c], first[c + 1] - first[c]);
        if (ids.empty()) continue;
        std::sort(ids.begin(), ids.end(),
                  [&](std::uint32_t a, std::uint32_t b) { return voxels[a][2] < voxels[b][2]; });
        zs.clear();
        for (std::uint32_t i : ids) zs.push_back(voxels[i][2]);  // a voxel asked twice is summed twice
        sums.resize(zs.size() * direct_count_);
        const int x = static_cast<int>(c % nx), y = static_cast<int>(c / nx);
        fused_->sum_column(x, y, zs, sums.data());
        for (std::size_t j = 0; j < ids.size(); ++j) {
          std::array<LocalMoments, 3> m;
          place_direct(sums.data() + j * direct_count_, m);
          FirstEstimate estimate;
          normals[ids[j]] = finish(x, y, zs[j], m, scratch, &estimate);
          if (estimates) estimates[ids[j]] = estimate;
        }
      }
    });
  }

 private:
  // The scale rule, from the moments of the directly summed scales (the others summed here).
  Vec3 finish(int x, int y, int z, std::array<LocalMoments, 3>& m, Scratch& scratch,
              FirstEstimate* estimate) const {
    auto normal_of = [&](std::size_t k, bool& gathered) {
      const MomentScale& s = *scales_[k];
      if (s.strategy() != Summation::direct) m[k] = s.moments(x, y, z);
      return s.normal_from(m[k], x, y, z, scratch.outside, gathered);
    };
    std::array<Vec3, 3> n;
    std::size_t chosen = 0;
    bool gathered = false;
    n[0] = normal_of(0, gathered);
    for (std::size_t k = 1; k < scales_.size(); ++k) {
      n[k] = normal_of(k, gathered);
      bool agrees = true;
      for (std::size_t j = 0; j < k && agrees; ++j) agrees = dot(n[k], n[j]) >= agreement_[k][j];
      if (!agrees) break;
      chosen = k;
    }
    // A scale between the finest and one that disagreed agrees with the finest within the noise
    // of both, but its ball reaches toward whatever the larger one saw. Where that one is off the
    // finest by more than twice its own allowance, which digitization noise on a smooth surface
    // next to never gives (at r = 3.54 on `voxnorm eval`'s spheres, tori and capsules it kept the
    // finest at no voxel more, on its ellipsoids and superellipsoids at one each, of 6620 and
    // 26594), what it saw is a feature: an edge, a corner, a thin part, and the finest scale,
    // which sees least of it, is kept (bowls 2 to 4 voxels thick: at 96 voxels more). Measured
    // (session 23, `voxnorm eval`, standard placement): spheres, tori, ellipsoids, capsules and
    // superellipsoids the same to 0.001°, bowls 1.504 → 1.498°, cube edges 0.517 → 0.116°, the
    // shared meshes' RA2 excess 5.285 → 5.262 (held-out 7.342 → 7.256 and 6.221 → 6.144, flips
    // 72, 181, 120 → 72, 180, 119); `eval --extra` prisms 7.52 → 7.44°, cylinders 2.97 → 2.95°,
    // the rest within 0.02°; seeds 1–3 alike (cones there 5.05 → 5.00, 4.89 → 4.84, 5.09 →
    // 5.19°). At 1.75 times the allowance the meshes gained more (5.223, 7.169, 6.099) and the
    // smooth shapes lost up to 0.002°; at 2.5 the shared meshes lost (5.294). Beyond the default
    // radius the largest scale, wider, is off the finest on smooth surfaces more often (at r = 5
    // the rule fired on 0.36 % of the spheres' voxels, 0.7 % of ellipsoids'; spheres 0.646 →
    // 0.677°, ellipsoids 1.252 → 1.301°; at r = 8 rods 4.57 → 5.56°): there it is not applied.
    if (finest_past_strong_disagreement_ && chosen > 0 && chosen + 1 < scales_.size() &&
        dot(n[chosen + 1], n[0]) < strong_disagreement_[chosen + 1])
      chosen = 0;
    // Where the finest scale is kept, a larger one disagreed with it: the voxel is at an edge, a
    // corner or a thin part, and its normal the noisiest of the three. Its disagreement is the
    // next scale's (not 0, which would tell the smoothing that every scale agreed, as on a flat
    // face, and leave the normal as it is: so it was until session 13; the shared meshes' RA2
    // excess 5.47 → 5.32, the 29 held-out ones' 7.39 → 7.33 and 6.47 → 6.35, flips 418 → 419 in
    // all).
    estimate->finest = chosen == 0 && scales_.size() > 1;
    estimate->disagreement = 1 - dot(n[estimate->finest ? 1 : chosen], n[0]);
    lean_terms(*scales_[chosen], sigmas_[chosen], full_masses_[chosen], m[chosen], estimate);
    if (faces_away_from_its_air(x, y, z, n[chosen])) {
      estimate->curvature = estimate->lean = 0;  // the moments' level set is the other side's
      return {-n[chosen][0], -n[chosen][1], -n[chosen][2]};
    }
    return n[chosen];
  }

  // Whether every outside cell across a face of the voxel lies behind n (and there is one): the
  // voxel is exposed through those faces, so the surface it lies on faces that way (the surface
  // in front is at least 1.5 cells away, or the cell in front would be outside too), and n is on
  // the wrong side. It happens where the moments, which lean toward the convex side of a shell a
  // few voxels thick whichever side the voxel is on, see the shell's other side: at the apex of
  // a bowl 2 voxels thick whose digitized wall steps up by one cell (on other placements of the
  // evaluation's bowls than the standard one: 2 to 4 flips in 4 of 7 seeds, none since). Found
  // and measured in session 13 (`voxnorm eval --seed`).
  bool faces_away_from_its_air(int x, int y, int z, const Vec3& n) const {
    static constexpr int faces[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    bool front = false, back = false;
    for (const auto& e : faces) {
      if (!surface_.outside_cell(x + e[0], y + e[1], z + e[2])) continue;  // the labels are padded
      const double along = n[0] * e[0] + n[1] * e[1] + n[2] * e[2];
      front |= along > 1e-9, back |= along < -1e-9;
    }
    return back && !front;
  }

  // FirstEstimate's curvature and lean from the chosen scale's moments, where its weight is a
  // Gaussian and its normal the first moment's alone (where the plane of the covariance enters,
  // the level set is not the surface's: a thin part's two sides). The smoothed occupancy f has
  // ∇f = M1/σ² and ∇²f = M2/σ⁴ − M0·I/σ²; the mean curvature of its level set through the voxel
  // is −tr(P ∇²f P)/(2|∇f|), P the projection onto the plane normal to ∇f (> 0 where convex: f
  // falls along the tangent plane). That level set lies d = (F/2 − M0)/|∇f| outside the surface
  // (F: the mass of an all-solid neighbourhood; f falls through F/2 at the surface), where a
  // curvature H becomes H/(1 + d·H): the surface's is taken back from it. The first moment's
  // normal leans by σ²·∇H (FeatureSmoothing::correct_leans).
  static void lean_terms(const MomentScale& scale, double sigma, double full_mass, const LocalMoments& m,
                         FirstEstimate* estimate) {
    estimate->curvature = estimate->lean = 0;
    if (!scale.gaussian() || scale.first_moment_share(m) < 1) return;
    const double s2 = sigma * sigma, s4 = s2 * s2;
    const Vec3 gradient{m.first[0] / s2, m.first[1] / s2, m.first[2] / s2};
    const double length = std::sqrt(dot(gradient, gradient));
    if (!(length > 0)) return;
    const Vec3 u{gradient[0] / length, gradient[1] / length, gradient[2] / length};
    const int pairs[6][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};
    double hessian[3][3];
    for (int k = 0; k < 6; ++k) {
      const int a = pairs[k][0], b = pairs[k][1];
      hessian[a][b] = hessian[b][a] = m.second[k] / s4 - (a == b ? m.mass / s2 : 0.0);
    }
    double along = 0;  // uᵀ ∇²f u
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) along += u[a] * hessian[a][b] * u[b];
    const double trace = hessian[0][0] + hessian[1][1] + hessian[2][2];
    const double level = -(trace - along) / (2 * length);
    const double outside = (full_mass / 2 - m.mass) / length;
    const double denominator = 1 - outside * level;
    if (!(denominator > 0.2)) return;  // past the first-order picture: no lean taken off
    estimate->curvature = level / denominator;
    estimate->lean = s2;
  }

  // The directly summed scales' moments (direct_count_ of them, finest first) into their places.
  void place_direct(const LocalMoments* sums, std::array<LocalMoments, 3>& m) const {
    for (std::size_t k = 0, d = 0; k < scales_.size(); ++k)
      if (scales_[k]->strategy() == Summation::direct) m[k] = sums[d++];
  }

  // The moments of every directly summed scale, in one walk over the largest one's
  // neighbourhood (DirectSums; each scale's own direct sum beyond its reach limit).
  void direct_moments(int x, int y, int z, std::array<LocalMoments, 3>& m) const {
    if (direct_count_ == 0) return;
    std::array<LocalMoments, 3> sums;
    if (fused_->usable()) {
      fused_->sum(x, y, z, sums);
    } else {
      for (std::size_t k = 0; k < direct_count_; ++k) sums[k] = direct_[k]->direct(x, y, z);
    }
    place_direct(sums.data(), m);
  }

  static constexpr double default_radius = 3.54;  // NormalOptions' default
  static constexpr double noise_at_sigma = 4.5;   // degrees at σ = 1
  // The finest a scale goes (the TS preset's r = 1.7 would take σ 0.6 and 0.42). Below about 0.7
  // a Gaussian weighs the face neighbours at under a third of the voxel (e^(−1/2σ²): 0.25 at
  // 0.6, 0.06 at 0.42) and sees little else: in a voxel that touches the air only across an edge
  // or a corner its first moment is next to nothing and its covariance all but isotropic, so
  // the two finest scales gave arbitrary axes that agreed with each other. Measured (session 21,
  // r = 1.7, with MomentScale::normal_from's rule for acute edges as it is now): the 1-voxel
  // plate 14.4° → 0.6° (its rim voxels took the rim's direction), flips on `eval --extra`'s
  // cylinders, cones and rods 22, 13, 12 → 1, 2, 0 (rods 8.47 → 6.70°), on the shared meshes
  // 81 → 63 and the held-out ones 261 → 190 and 169 → 116, seed 1's one flip on a
  // superellipsoid gone; but the smooth shapes 0.01–0.02° worse (spheres 1.227 → 1.238°) and the
  // meshes' RA2 excess 5.148 → 5.150, 6.800 → 6.794 and 5.373 → 5.452. At r = 2.5 (σ 0.625 →
  // 0.7): spheres 0.883 → 0.859°, ellipsoids 1.520 → 1.476°, plates 14.4 → 0.6°, rods 4.95 →
  // 4.68°, cylinders' and cones' flips 10 and 7 → 1 and 2, the meshes' excess 5.110 → 5.093,
  // but cylinders 2.53 → 2.58°. From r = 2.8 up nothing changes.
  static constexpr double min_sigma = 0.7;
  static constexpr double kappa = 1.25;
  const OccupancyBits bits_;
  std::vector<std::unique_ptr<MomentScale>> scales_;
  std::array<const MomentScale*, 3> direct_{};  // the directly summed scales, finest first
  std::size_t direct_count_ = 0;
  std::optional<DirectSums> fused_;  // the directly summed scales together
  const Surface& surface_;
  std::array<std::array<double, 3>, 3> agreement_{};
  std::array<double, 3> strong_disagreement_{};   // per scale, with the finest: see finish
  bool finest_past_strong_disagreement_ = false;  // up to the default radius, see finish
  std::vector<double> sigmas_, full_masses_;      // per scale, finest first: σ, MomentScale::full_mass
};

std::vector<std::array<double, 10>> default_scale_moments(const Surface& surface,
                                                          std::span<const std::array<int, 3>> voxels,
                                                          double sigma, Summation summation,
                                                          unsigned threads) {
  const OccupancyBits bits(surface, threads);
  const MomentScale scale(surface, bits, sigma, 2 * sigma, summation, voxels, threads);
  std::vector<std::array<double, 10>> out;
  out.reserve(voxels.size());
  for (const auto& p : voxels) {
    const LocalMoments m = scale.moments(p[0], p[1], p[2]);
    out.push_back({m.mass, m.first[0], m.first[1], m.first[2], m.second[0], m.second[1], m.second[2],
                   m.second[3], m.second[4], m.second[5]});
  }
  return out;
}

std::unique_ptr<Estimator> make_default(const Surface& surface, double radius, Summation summation,
                                        std::span<const std::array<int, 3>> voxels, unsigned threads) {
  return std::make_unique<MultiScaleEstimator>(surface, radius, summation, voxels, threads);
}

}  // namespace voxnorm::detail
