// `gaussian`: minus the gradient of the occupancy smoothed by a Gaussian, evaluated at the voxel
// centre: −Σ_solid ∇G(c − p) ∝ −Σ d·exp(−|d|²/2σ²). σ = r / 2.36 (r = 3.54 gives σ = 1.5, the
// sweet spot measured in normal-estimation.md §4.3), truncated at ⌊3σ⌋ cells on each axis (the
// Gaussian is separable, so its sums come from rows of the occupancy bits: DirectSums). The sums
// are correlations of the solid cells with fixed separable kernels (−d_a·w(d), odd on axis a), so
// at large radii they come for all voxels at once instead, in a time set by the grid and not by
// the radius: by three passes of one-dimensional sums (SeparableFirstMoments, `grid`), or by FFT
// (KernelSums, `fft`), whichever a cost model finds cheapest.
#include <optional>

#include "direct_sums.hpp"
#include "estimators.hpp"
#include "kernel_sums.hpp"
#include "separable_sums.hpp"

namespace voxnorm::detail {
namespace {

// On this machine (ta_omcv, one thread): the row sums cost about 3.4 ns a row of a voxel's box
// (measured); the cell-by-cell sum beyond the rows' reach is taken at 3 ns a cell (cubed's walk
// measured 4.6 ns a cell, doing more per cell).
constexpr double row_ns = 3.4, cell_ns = 3.0;

class GaussianEstimator : public Estimator {
 public:
  GaussianEstimator(const Surface& surface, double radius, Summation summation,
                    std::span<const std::array<int, 3>> voxels, unsigned threads)
      : surface_(surface), bits_(surface, threads) {
    const double sigma = radius / 2.36;
    reach_ = static_cast<int>(std::floor(3 * sigma));
    for (int d = -reach_; d <= reach_; ++d) weights_.push_back(std::exp(-d * d / (2 * sigma * sigma)));
    const DirectSums::Scale scale[] = {{reach_, &weights_}};
    sums_.emplace(bits_, surface, scale);
    const int n[3] = {surface.nx(), surface.ny(), surface.nz()};
    const std::array<int, 3> reach = KernelSums::clipped_reach(surface, reach_);
    bool fft = summation == Summation::fft;
    bool grid = summation == Summation::grid;
    if (summation == Summation::automatic && !voxels.empty()) {
      const double side = 2.0 * reach_ + 1;
      const double direct =
          double(voxels.size()) *
          (sums_->usable() ? side * side * row_ns
                           : double(2 * reach[0] + 1) * (2 * reach[1] + 1) * (2 * reach[2] + 1) * cell_ns);
      const double by_grid = SeparableFirstMoments::cost_ns(surface, reach_, voxels.size());
      const double by_fft = KernelSums::cost_ns({n[0], n[1], n[2]}, reach, 3);
      grid = by_grid < std::min(direct, by_fft);
      fft = !grid && by_fft < direct;
    }
    if (grid && !voxels.empty()) {
      grid_.emplace(surface, weights_, reach_, voxels, threads);
      return;
    }
    if (!fft || !KernelSums::available() || voxels.empty()) return;
    const int ox = reach[0] + 1, oy = reach[1] + 1, oz = reach[2] + 1;
    std::vector<SymmetricKernel> kernels(3);
    for (std::size_t a = 0; a < 3; ++a) {
      kernels[a].odd[a] = true;
      kernels[a].octant.assign(static_cast<std::size_t>(ox) * oy * oz, 0.0);
    }
    for (int dz = 0; dz < oz; ++dz)
      for (int dy = 0; dy < oy; ++dy)
        for (int dx = 0; dx < ox; ++dx) {
          const double w = weight(dx) * weight(dy) * weight(dz);
          const int d[3] = {dx, dy, dz};
          for (std::size_t a = 0; a < 3; ++a)
            kernels[a].octant[static_cast<std::size_t>(dx + ox * (dy + oy * dz))] = -d[a] * w;
        }
    const auto field = cell_field(surface, [&](int x, int y, int z) { return surface.inside(x, y, z); });
    fft_.emplace(surface, field, reach, kernels, voxels, threads);
  }

  Vec3 normal_at(int x, int y, int z, Scratch&) const override {
    if (grid_) {  // as the FFT's below, with the passes' rounding bound
      if (const int slot = grid_->slot(x, y, z); slot >= 0) {
        const Vec3 v{-grid_->first(slot, 0), -grid_->first(slot, 1), -grid_->first(slot, 2)};
        const double length = std::sqrt(dot(v, v));
        if (length > 8 * grid_->noise() && length > 1e-9)
          return {v[0] / length, v[1] / length, v[2] / length};
      }
    }
    if (fft_) {
      // The FFT's sum, unless it may be too short to normalize within its rounding bound: then the
      // voxel is summed directly, so both ways give the same normals.
      if (const int slot = fft_->slot(x, y, z); slot >= 0) {
        const Vec3 v{fft_->sum(slot, 0), fft_->sum(slot, 1), fft_->sum(slot, 2)};
        const double length = std::sqrt(dot(v, v));
        if (length > 8 * fft_->noise() && length > 1e-9) return {v[0] / length, v[1] / length, v[2] / length};
      }
    }
    Vec3 sum{0, 0, 0};
    if (sums_->usable()) {
      const LocalMoments m = sums_->first_one(x, y, z);
      sum = {-m.first[0], -m.first[1], -m.first[2]};
    } else {  // a radius beyond the tables' reach: the same sum cell by cell
      for (int dz = std::max(-reach_, -z); dz <= std::min(reach_, surface_.nz() - 1 - z); ++dz)
        for (int dy = std::max(-reach_, -y); dy <= std::min(reach_, surface_.ny() - 1 - y); ++dy)
          for (int dx = std::max(-reach_, -x); dx <= std::min(reach_, surface_.nx() - 1 - x); ++dx) {
            if (!surface_.inside(x + dx, y + dy, z + dz)) continue;
            const double w = weight(dx) * weight(dy) * weight(dz);
            sum[0] -= dx * w, sum[1] -= dy * w, sum[2] -= dz * w;
          }
    }
    const Vec3 n = normalized_or_zero(sum);
    return n == Vec3{0, 0, 0} ? local_mass_fallback(surface_, x, y, z) : n;
  }

 private:
  double weight(int d) const { return weights_[static_cast<std::size_t>(d + reach_)]; }

  const Surface& surface_;
  const OccupancyBits bits_;
  int reach_ = 0;
  std::vector<double> weights_;  // exp(−d²/2σ²) for d in [−reach, reach]
  std::optional<DirectSums> sums_;
  std::optional<SeparableFirstMoments> grid_;  // the grid path's sums (when it is the cheapest)
  std::optional<KernelSums> fft_;              // the FFT path's sums (when it is the cheapest)
};

}  // namespace

std::unique_ptr<Estimator> make_gaussian(const Surface& surface, double radius, Summation summation,
                                         std::span<const std::array<int, 3>> voxels, unsigned threads) {
  return std::make_unique<GaussianEstimator>(surface, radius, summation, voxels, threads);
}

}  // namespace voxnorm::detail
