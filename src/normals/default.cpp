// `default`: the most accurate estimator voxnorm has. Two smoothly weighted moments of the solid
// cells around the voxel:
//  * the first moment (minus the gradient of the smoothed occupancy) is the most accurate
//    direction where the neighbourhood sees one side of the surface;
//  * the covariance's smallest eigenvector, oriented toward the outside, still finds the plane
//    where it sees both sides of a thin part (plates, shells, legs), where the first moment
//    shrinks toward zero and turns unreliable.
// They are blended by how much of the first moment a flat one-sided surface would give
// (ρ = |M1| / M1_flat): ρ ≥ 0.6 uses the first moment alone, ρ ≤ 0.2 the covariance alone.
//
// The weight is separable, w(d) = b(dx)·b(dy)·b(dz), with b five box filters in a row (a
// B-spline close to a Gaussian of σ = r/2). That makes the moments of the whole grid
// computable with running sums in a time that does not depend on the radius (the "grid" path);
// for few voxels or small radii the direct sum over the (2H+1)³ support is faster. Both give the
// same numbers (tests check it to 1e-9).
#include <algorithm>

#include "estimators.hpp"

namespace voxnorm::detail {
namespace {

// Σ w·1, Σ w·d and Σ w·d·dᵀ (xx, yy, zz, xy, xz, yz) over the solid cells, d = p − c.
struct LocalMoments {
  double mass = 0;
  Vec3 first{0, 0, 0};
  std::array<double, 6> second{};
};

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

class DefaultEstimator : public Estimator {
 public:
  DefaultEstimator(const Surface& surface, double radius, Summation summation, std::size_t targets)
      : surface_(surface), boxes_(box_half_widths(radius / 2.0, box_count)) {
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
    double total = 0, half = 0;
    for (int k = -reach_; k <= reach_; ++k) {
      total += weight(k);
      if (k < 0) half += -k * weight(k);
    }
    flat_moment_ = half * total * total;
    orientation_ball_ = ball_offsets(std::min(radius, 4.0));

    const double cells = double(surface.nx()) * surface.ny() * surface.nz();
    const double side = 2.0 * reach_ + 1;
    const bool grid_fits = cells * 10 * sizeof(double) < 2e9;
    use_grid_ = summation == Summation::grid ||
                (summation == Summation::automatic && grid_fits && cells * 200 < double(targets) * side * side * side);
    if (use_grid_) build_fields();
  }

  Vec3 normal_at(int x, int y, int z, Scratch&) const override {
    return normal_from(use_grid_ ? from_fields(x, y, z) : direct(x, y, z), x, y, z);
  }

  LocalMoments direct(int x, int y, int z) const {
    LocalMoments m;
    for (int dz = -reach_; dz <= reach_; ++dz) {
      const int pz = z + dz;
      if (pz < 0 || pz >= surface_.nz()) continue;
      for (int dy = -reach_; dy <= reach_; ++dy) {
        const int py = y + dy;
        if (py < 0 || py >= surface_.ny()) continue;
        const double wyz = weight(dy) * weight(dz);
        for (int dx = -reach_; dx <= reach_; ++dx) {
          const int px = x + dx;
          if (px < 0 || px >= surface_.nx() || !surface_.inside(px, py, pz)) continue;
          const double w = wyz * weight(dx);
          m.mass += w;
          m.first[0] += w * dx, m.first[1] += w * dy, m.first[2] += w * dz;
          m.second[0] += w * dx * dx, m.second[1] += w * dy * dy, m.second[2] += w * dz * dz;
          m.second[3] += w * dx * dy, m.second[4] += w * dx * dz, m.second[5] += w * dy * dz;
        }
      }
    }
    return m;
  }

  LocalMoments from_fields(int x, int y, int z) const {
    const std::size_t i = index(x, y, z);
    auto f = [&](int k) { return fields_[k][i]; };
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

  bool uses_grid() const { return use_grid_; }

 private:
  double weight(int k) const { return weights_[static_cast<std::size_t>(k + reach_)]; }
  std::size_t index(int x, int y, int z) const {
    return static_cast<std::size_t>(x) + static_cast<std::size_t>(surface_.nx()) * (y + static_cast<std::size_t>(surface_.ny()) * z);
  }

  // The ten fields Σ_p w(p − c)·inside(p)·P(p) for P ∈ {1, x, y, z, x², y², z², xy, xz, yz},
  // by three running box sums along each axis. Inputs live in the grid and outputs are needed
  // only in it, so every 1-D pass can stay on one grid line (with a margin for the spreading).
  void build_fields() {
    const int n[3] = {surface_.nx(), surface_.ny(), surface_.nz()};
    const std::size_t cells = static_cast<std::size_t>(n[0]) * n[1] * n[2];
    for (auto& field : fields_) field.assign(cells, 0.0);
    for (int z = 0; z < n[2]; ++z)
      for (int y = 0; y < n[1]; ++y)
        for (int x = 0; x < n[0]; ++x) {
          if (!surface_.inside(x, y, z)) continue;
          const std::size_t i = index(x, y, z);
          const double values[10] = {1, double(x), double(y), double(z), double(x) * x, double(y) * y,
                                     double(z) * z, double(x) * y, double(x) * z, double(y) * z};
          for (int k = 0; k < 10; ++k) fields_[k][i] = values[k];
        }
    std::vector<double> buffer, scratch;
    const std::size_t stride[3] = {1, static_cast<std::size_t>(n[0]), static_cast<std::size_t>(n[0]) * n[1]};
    for (int axis = 0; axis < 3; ++axis) {
      const int length = n[axis];
      const int a1 = axis == 0 ? 1 : 0, a2 = axis == 2 ? 1 : 2;
      buffer.assign(static_cast<std::size_t>(length + 2 * reach_), 0.0);
      double* line = buffer.data() + reach_;
      for (auto& field : fields_) {
        for (int v = 0; v < n[a2]; ++v)
          for (int u = 0; u < n[a1]; ++u) {
            const std::size_t base = u * stride[a1] + v * stride[a2];
            std::fill(buffer.begin(), buffer.end(), 0.0);
            for (int t = 0; t < length; ++t) line[t] = field[base + t * stride[axis]];
            int begin = 0, end = length;
            for (int h : boxes_) {
              box_pass(line, begin, end, h, scratch);
              begin -= h, end += h;
            }
            for (int t = 0; t < length; ++t) field[base + t * stride[axis]] = line[t];
          }
      }
    }
  }

  Vec3 normal_from(const LocalMoments& m, int x, int y, int z) const {
    const Vec3 moment{-m.first[0], -m.first[1], -m.first[2]};
    const double reliability = std::sqrt(dot(moment, moment)) / flat_moment_;
    const double blend = std::clamp((reliability - 0.2) / 0.4, 0.0, 1.0);
    const Vec3 mass_normal = normalized_or_zero(moment);
    if (blend >= 1.0) return mass_normal;
    std::array<double, 9> covariance;
    const double mean[3] = {m.first[0] / m.mass, m.first[1] / m.mass, m.first[2] / m.mass};
    const int pairs[6][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};
    for (int k = 0; k < 6; ++k) {
      const int a = pairs[k][0], b = pairs[k][1];
      covariance[3 * a + b] = covariance[3 * b + a] = m.second[k] / m.mass - mean[a] * mean[b];
    }
    // The sign comes from the outside cells around the voxel, never from the mass moment: on a
    // thin curved shell the moment leans toward the convex side whichever side the voxel is on.
    const Vec3 plane_normal = orient_to_outside(surface_, orientation_ball_, x, y, z, smallest_eigenvector(covariance));
    if (dot(plane_normal, mass_normal) <= 0) return plane_normal;
    const Vec3 mixed{blend * mass_normal[0] + (1 - blend) * plane_normal[0],
                     blend * mass_normal[1] + (1 - blend) * plane_normal[1],
                     blend * mass_normal[2] + (1 - blend) * plane_normal[2]};
    const Vec3 n = normalized_or_zero(mixed);
    return n == Vec3{0, 0, 0} ? local_mass_fallback(surface_, x, y, z) : n;
  }

  const Surface& surface_;
  std::vector<int> boxes_;
  int reach_ = 0;
  std::vector<double> weights_;
  double flat_moment_ = 0;
  std::vector<BallOffset> orientation_ball_;
  bool use_grid_ = false;
  std::array<std::vector<double>, 10> fields_;
};

}  // namespace

std::unique_ptr<Estimator> make_default(const Surface& surface, double radius, Summation summation, std::size_t targets) {
  return std::make_unique<DefaultEstimator>(surface, radius, summation, targets);
}

}  // namespace voxnorm::detail
