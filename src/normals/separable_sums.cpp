#include "separable_sums.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/parallel.hpp"

namespace voxnorm::detail {

namespace {

// Taps of a pass along an axis of n cells: at most 2·reach + 1, and never more than the grid.
int taps(int reach, int n) { return std::min(2 * reach + 1, n); }

}  // namespace

SeparableFirstMoments::SeparableFirstMoments(const Surface& surface, const std::vector<double>& weights,
                                             int reach, std::span<const std::array<int, 3>> voxels,
                                             unsigned threads)
    : nx_(surface.nx()), ny_(surface.ny()), nz_(surface.nz()) {
  const std::size_t nx = static_cast<std::size_t>(nx_), plane = nx * static_cast<std::size_t>(ny_);
  const std::size_t cells = plane * static_cast<std::size_t>(nz_);
  slot_.assign(cells, -1);
  first_.assign(voxels.size() * 3, 0.0);
  if (voxels.empty() || cells == 0) return;
  auto g = [&](int d) { return weights[static_cast<std::size_t>(d + reach)]; };
  // The voxels by plane, then row.
  std::vector<std::vector<std::size_t>> by_plane(static_cast<std::size_t>(nz_));
  for (std::size_t i = 0; i < voxels.size(); ++i) {
    const auto& v = voxels[i];
    slot_[static_cast<std::size_t>(v[0]) +
          nx * (static_cast<std::size_t>(v[1]) + static_cast<std::size_t>(ny_) * v[2])] = static_cast<int>(i);
    by_plane[static_cast<std::size_t>(v[2])].push_back(i);
  }
  for (auto& ids : by_plane)
    std::stable_sort(ids.begin(), ids.end(),
                     [&](std::size_t a, std::size_t b) { return voxels[a][1] < voxels[b][1]; });
  HugeVector<float> solid(cells, 0.0f);
  parallel_for(static_cast<std::size_t>(nz_), threads, 4, [&](std::size_t begin, std::size_t end) {
    for (std::size_t z = begin; z < end; ++z)
      for (int y = 0; y < ny_; ++y)
        for (int x = 0; x < nx_; ++x)
          if (surface.inside(x, y, static_cast<int>(z)))
            solid[static_cast<std::size_t>(x) +
                  nx * (static_cast<std::size_t>(y) + static_cast<std::size_t>(ny_) * z)] = 1.0f;
  });
  parallel_for(static_cast<std::size_t>(nz_), threads, 1, [&](std::size_t begin, std::size_t end) {
    std::vector<double> z0(plane), z1(plane), y00(nx), y01(nx), y10(nx);
    for (std::size_t zi = begin; zi < end; ++zi) {
      const std::vector<std::size_t>& ids = by_plane[zi];
      if (ids.empty()) continue;
      const int z = static_cast<int>(zi);
      std::fill(z0.begin(), z0.end(), 0.0);
      std::fill(z1.begin(), z1.end(), 0.0);
      for (int dz = std::max(-reach, -z); dz <= std::min(reach, nz_ - 1 - z); ++dz) {
        const double w = g(dz), wd = dz * w;
        const float* p = solid.data() + plane * static_cast<std::size_t>(z + dz);
        for (std::size_t c = 0; c < plane; ++c) {
          z0[c] += w * p[c];
          z1[c] += wd * p[c];
        }
      }
      // Each row that holds a voxel, once, then its voxels (ids are sorted by row).
      for (std::size_t first = 0; first < ids.size();) {
        const int y = voxels[ids[first]][1];
        std::size_t last = first;
        while (last < ids.size() && voxels[ids[last]][1] == y) ++last;
        std::fill(y00.begin(), y00.end(), 0.0);
        std::fill(y01.begin(), y01.end(), 0.0);
        std::fill(y10.begin(), y10.end(), 0.0);
        for (int dy = std::max(-reach, -y); dy <= std::min(reach, ny_ - 1 - y); ++dy) {
          const double w = g(dy), wd = dy * w;
          const double* a = z0.data() + nx * static_cast<std::size_t>(y + dy);
          const double* b = z1.data() + nx * static_cast<std::size_t>(y + dy);
          for (std::size_t x = 0; x < nx; ++x) {
            y00[x] += w * a[x];
            y01[x] += wd * a[x];
            y10[x] += w * b[x];
          }
        }
        for (; first < last; ++first) {
          const std::size_t j = ids[first];
          const int x = voxels[j][0];
          double mx = 0, my = 0, mz = 0;
          for (int dx = std::max(-reach, -x); dx <= std::min(reach, nx_ - 1 - x); ++dx) {
            const double w = g(dx);
            const std::size_t c = static_cast<std::size_t>(x + dx);
            mx += dx * w * y00[c];
            my += w * y01[c];
            mz += w * y10[c];
          }
          first_[j * 3] = mx, first_[j * 3 + 1] = my, first_[j * 3 + 2] = mz;
        }
      }
    }
  });
  // Each sum is at most taps(x) + taps(y) + taps(z) additions deep over terms of magnitude at most
  // those of the kernel's 1-norm Σ|d_a|·w(d); a generous multiple of the unit roundoff on it.
  double sum_g = 0, sum_dg = 0;
  for (int d = -reach; d <= reach; ++d) sum_g += g(d), sum_dg += std::abs(d) * g(d);
  const double depth = taps(reach, nx_) + taps(reach, ny_) + taps(reach, nz_) + 3;
  noise_ = 4 * depth * std::numeric_limits<double>::epsilon() * sum_dg * sum_g * sum_g;
}

int SeparableFirstMoments::slot(int x, int y, int z) const {
  if (x < 0 || y < 0 || z < 0 || x >= nx_ || y >= ny_ || z >= nz_) return -1;
  return slot_[static_cast<std::size_t>(x) +
               static_cast<std::size_t>(nx_) *
                   (static_cast<std::size_t>(y) + static_cast<std::size_t>(ny_) * z)];
}

double SeparableFirstMoments::cost_ns(const Surface& surface, int reach, std::size_t voxels) {
  const double nx = surface.nx(), ny = surface.ny(), nz = surface.nz();
  const double v = static_cast<double>(voxels);
  const double planes = std::min(nz, v), rows = std::min(ny * nz, v);
  const double vector_taps =
      planes * nx * ny * 2 * taps(reach, surface.nz()) + rows * nx * 3 * taps(reach, surface.ny());
  const double voxel_taps = v * 3 * taps(reach, surface.nx());
  return 0.25 * vector_taps + 0.8 * voxel_taps + 2e5;  // + set-up
}

}  // namespace voxnorm::detail
