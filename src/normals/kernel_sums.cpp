#include "kernel_sums.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>

#include "common/parallel.hpp"
#if VOXNORM_HAVE_FFTW
#include "normals/fft_correlation.hpp"
#endif

namespace voxnorm::detail {

bool KernelSums::available() {
#if VOXNORM_HAVE_FFTW
  return true;
#else
  return false;
#endif
}

double KernelSums::cost_ns(std::array<int, 3> n, std::array<int, 3> reach, std::size_t kernels) {
#if VOXNORM_HAVE_FFTW
  // Measured on ta_omcv at r = 100 (160 × 60 × 75, 4.2 ms a transform): the field's transform
  // costs about 0.7 of one, each kernel's spectrum (set_symmetric) and correlation together 1.3.
  return FieldCorrelator::cost_ns(n, reach, 0.7 + 1.3 * double(kernels));
#else
  (void)n, (void)reach, (void)kernels;
  return std::numeric_limits<double>::infinity();
#endif
}

std::array<int, 3> KernelSums::clipped_reach(const Surface& surface, double radius) {
  const int r = static_cast<int>(std::floor(radius));
  return {std::min(r, surface.nx() - 1), std::min(r, surface.ny() - 1), std::min(r, surface.nz() - 1)};
}

KernelSums::KernelSums(const Surface& surface, std::span<const double> field, std::array<int, 3> reach,
                       const std::vector<SymmetricKernel>& kernels,
                       std::span<const std::array<int, 3>> voxels, unsigned threads)
    : nx_(surface.nx()), ny_(surface.ny()), kernels_(kernels.size()) {
  slot_.assign(static_cast<std::size_t>(surface.nx()) * surface.ny() * surface.nz(), -1);
  for (std::size_t i = 0; i < voxels.size(); ++i)
    slot_[cell(voxels[i][0], voxels[i][1], voxels[i][2])] = static_cast<int>(i);
  sums_.assign(voxels.size() * kernels.size(), 0.0);
#if VOXNORM_HAVE_FFTW
  const std::array<int, 3> n{surface.nx(), surface.ny(), surface.nz()};
  const FieldCorrelator correlator(n, reach, field, threads);
  // The rounding bound (see noise()).
  double field_l1 = 0, field_l2 = 0;
  for (double f : field) field_l1 += std::abs(f), field_l2 += f * f;
  field_l2 = std::sqrt(field_l2);
  const auto L = correlator.padded();
  const double cells = double(L[0]) * L[1] * L[2];
  for (const SymmetricKernel& k : kernels) {
    // Each octant value stands for its mirror images (2 per non-zero offset on each axis).
    double l1 = 0, l2 = 0;
    const int ox = reach[0] + 1, oy = reach[1] + 1;
    for (int dz = 0; dz <= reach[2]; ++dz)
      for (int dy = 0; dy <= reach[1]; ++dy)
        for (int dx = 0; dx <= reach[0]; ++dx) {
          if ((k.odd[0] && dx == 0) || (k.odd[1] && dy == 0) || (k.odd[2] && dz == 0)) continue;
          const double m = std::abs(k.octant[static_cast<std::size_t>(dx + ox * (dy + oy * dz))]);
          const double images = (dx ? 2 : 1) * (dy ? 2 : 1) * (dz ? 2 : 1);
          l1 += images * m, l2 += images * m * m;
        }
    noise_ = std::max(noise_, 2 * std::numeric_limits<double>::epsilon() * std::log2(std::max(cells, 2.0)) *
                                  (2 * field_l2 * l1 + field_l1 * std::sqrt(l2)));
  }
  // One kernel a job, each thread with its own working memory (allocated here, on the calling
  // thread, and kept for all the jobs): as many threads as there are Works, at most as many as
  // fit in memory (which of them sums a kernel does not change its bytes).
  const unsigned workers =
      std::max(1u, std::min({threads == 0 ? std::thread::hardware_concurrency() : threads,
                             static_cast<unsigned>(std::max<std::size_t>(1, kernels.size())),
                             FieldCorrelator::max_workers(n, reach)}));
  std::mutex pool_mutex;
  std::vector<std::unique_ptr<FieldCorrelator::Work>> pool;
  for (unsigned t = 0; t < workers; ++t) pool.push_back(std::make_unique<FieldCorrelator::Work>(correlator));
  using Parity = FieldCorrelator::Work::Parity;
  parallel_for(kernels.size(), workers, 1, [&](std::size_t begin, std::size_t end) {
    std::unique_ptr<FieldCorrelator::Work> work;
    {
      const std::lock_guard<std::mutex> lock(pool_mutex);
      work = std::move(pool.back());
      pool.pop_back();
    }
    for (std::size_t k = begin; k < end; ++k) {
      const SymmetricKernel& kernel = kernels[k];
      work->set_symmetric(
          {kernel.odd[0] ? Parity::odd : Parity::even, kernel.odd[1] ? Parity::odd : Parity::even,
           kernel.odd[2] ? Parity::odd : Parity::even},
          kernel.octant.data());
      work->correlate({});
      for (std::size_t i = 0; i < voxels.size(); ++i)
        sums_[i * kernels_ + k] = work->at(voxels[i][0], voxels[i][1], voxels[i][2]);
    }
    const std::lock_guard<std::mutex> lock(pool_mutex);
    pool.push_back(std::move(work));
  });
#else
  (void)field, (void)reach, (void)threads;
  noise_ = std::numeric_limits<double>::infinity();
#endif
}

}  // namespace voxnorm::detail
