// `cubed`: Voxel Section Editor III's "Cubed" normalizer (normal-estimation.md §1.4): the kernel
// (c−p)/|c−p|³ summed over the solid cells of the ball, each component divided by the sum of its
// magnitudes. The sign is intrinsic: the vector points out of the mass.
//
// Both sums are correlations of the solid cells with fixed kernels (k_a = −sgn(d_a)·m_a and
// |k_a| = m_a, m_a = |d_a|/|d|³ on the ball), so besides summing per voxel over the ball (cost
// r³, bounded by the grid) they can be summed for all voxels at once by FFT (KernelSums: cost set
// by the grid), the cheaper picked by a cost model.
#include <mutex>
#include <optional>

#include "estimators.hpp"
#include "kernel_sums.hpp"

namespace voxnorm::detail {
namespace {

// Measured on this machine (ta_omcv, one thread, r = 3.54): a ball cell costs about 4.6 ns.
constexpr double direct_ns_per_cell = 4.6;

class CubedEstimator : public Estimator {
 public:
  CubedEstimator(const Surface& surface, double radius, Summation summation,
                 std::span<const std::array<int, 3>> voxels, unsigned threads)
      : surface_(surface), radius_(radius) {
    // The ball without the offsets that reach beyond the grid from every cell (they never meet a
    // solid cell): the same sums, in the same order.
    const int n[3] = {surface.nx(), surface.ny(), surface.nz()};
    const std::array<int, 3> reach = KernelSums::clipped_reach(surface, radius);
    reach_ = reach;
    bool fft = summation == Summation::fft;
    if (summation == Summation::automatic)
      fft = double(voxels.size()) * double(ball_offset_count(radius, reach)) * direct_ns_per_cell >
            KernelSums::cost_ns({n[0], n[1], n[2]}, reach, 6);
    if (!fft || !KernelSums::available() || voxels.empty()) return;  // the ball is listed when first needed
    // The kernels' magnitudes on the octant: k_a (odd on a) for the sums, |k_a| for the magnitudes.
    std::vector<SymmetricKernel> kernels(6);
    const int ox = reach[0] + 1, oy = reach[1] + 1, oz = reach[2] + 1;
    for (int a = 0; a < 3; ++a) {
      kernels[static_cast<std::size_t>(a)].odd[static_cast<std::size_t>(a)] = true;
      for (SymmetricKernel* k :
           {&kernels[static_cast<std::size_t>(a)], &kernels[static_cast<std::size_t>(a + 3)]})
        k->octant.assign(static_cast<std::size_t>(ox) * oy * oz, 0.0);
    }
    for (int dz = 0; dz < oz; ++dz)
      for (int dy = 0; dy < oy; ++dy)
        for (int dx = 0; dx < ox; ++dx) {
          const int d2 = dx * dx + dy * dy + dz * dz;
          if (d2 == 0 || d2 > radius * radius) continue;
          const double length = std::sqrt(double(d2)), w = 1.0 / (length * length * length);
          const int d[3] = {dx, dy, dz};
          const std::size_t i = static_cast<std::size_t>(dx + ox * (dy + oy * dz));
          for (std::size_t a = 0; a < 3; ++a) {
            kernels[a].octant[i] = -d[a] * w;  // k_a = −d_a·w = −sgn(d_a)·|d_a|·w
            kernels[a + 3].octant[i] = d[a] * w;
          }
        }
    const auto field = cell_field(surface, [&](int x, int y, int z) { return surface.inside(x, y, z); });
    sums_.emplace(surface, field, reach, kernels, voxels, threads);
  }

  Vec3 normal_at(int x, int y, int z, Scratch&) const override {
    if (sums_) {
      if (const int slot = sums_->slot(x, y, z); slot >= 0) {
        // The FFT's sums, unless a decision lies within their rounding bound of its threshold
        // (a magnitude that may be 0, a vector that may be too short to normalize): then the
        // voxel is summed directly, so both ways give the same normals.
        const double noise = sums_->noise();
        Vec3 v;
        double error = 0;  // a bound on |v − v_direct|, each component within 2·noise/magnitude
        bool clear = true;
        for (std::size_t a = 0; a < 3 && clear; ++a) {
          const double magnitude = sums_->sum(slot, a + 3);
          clear = magnitude > 4 * noise;
          v[a] = clear ? sums_->sum(slot, a) / magnitude : 0;
          error += clear ? 2 * noise / magnitude : 0;
        }
        const double length = std::sqrt(dot(v, v));
        if (clear && length > 4 * error && length > 1e-9)
          return {v[0] / length, v[1] / length, v[2] / length};
      }
    }
    std::call_once(ball_listed_, [this] { ball_ = ball_offsets(radius_, reach_); });
    Vec3 sum{0, 0, 0}, magnitude{0, 0, 0};
    for (const BallOffset& o : ball_) {
      if (!inside_cell(surface_, x + o.dx, y + o.dy, z + o.dz)) continue;
      const double w = 1.0 / (o.length * o.length * o.length);
      const Vec3 k{-o.dx * w, -o.dy * w, -o.dz * w};
      for (int a = 0; a < 3; ++a) sum[a] += k[a], magnitude[a] += std::abs(k[a]);
    }
    for (int a = 0; a < 3; ++a) sum[a] = magnitude[a] > 0 ? sum[a] / magnitude[a] : 0;  // VXLSE per-axis step
    const Vec3 n = normalized_or_zero(sum);
    return n == Vec3{0, 0, 0} ? local_mass_fallback(surface_, x, y, z) : n;
  }

 private:
  const Surface& surface_;
  double radius_;
  std::array<int, 3> reach_;  // ⌊r⌋ clipped to the grid
  mutable std::once_flag ball_listed_;
  mutable std::vector<BallOffset> ball_;  // listed when the direct path first needs it
  std::optional<KernelSums> sums_;        // the FFT path's sums (when it is the cheaper)
};

}  // namespace

std::unique_ptr<Estimator> make_cubed(const Surface& surface, double radius, Summation summation,
                                      std::span<const std::array<int, 3>> voxels, unsigned threads) {
  return std::make_unique<CubedEstimator>(surface, radius, summation, voxels, threads);
}

}  // namespace voxnorm::detail
