// Outside flood fill and the surface shell of a section.
#include "voxnorm/surface.hpp"

#include "common/parallel.hpp"

#include <cstdlib>

namespace voxnorm {

Surface::Surface(const VoxelGrid& grid, ShellPolicy policy, unsigned threads)
    : nx_(grid.nx()), ny_(grid.ny()), nz_(grid.nz()), labels_(grid.nx() + 2, grid.ny() + 2, grid.nz() + 2, cavity) {
  // Start with solid / not-yet-reached, then clear everything the outside reaches.
  for (int z = 0; z < nz_; ++z)
    for (int y = 0; y < ny_; ++y)
      for (int x = 0; x < nx_; ++x)
        if (grid.solid(x, y, z)) labels_(x + 1, y + 1, z + 1) = solid;
  // 6-connected fill from the padded corner (0,0,0): the padding makes the whole border outside.
  std::vector<std::size_t> stack{0};
  labels_.cells()[0] = outside;
  const int px = labels_.nx(), py = labels_.ny(), pz = labels_.nz();
  const std::size_t sx = 1, sy = static_cast<std::size_t>(px), sz = static_cast<std::size_t>(px) * py;
  std::uint8_t* cells = labels_.data();
  while (!stack.empty()) {
    const std::size_t i = stack.back();
    stack.pop_back();
    const int x = static_cast<int>(i % px), y = static_cast<int>((i / sy) % py), z = static_cast<int>(i / sz);
    auto visit = [&](bool ok, std::size_t j) {
      if (ok && cells[j] == cavity) {
        cells[j] = outside;
        stack.push_back(j);
      }
    };
    visit(x > 0, i - sx);
    visit(x + 1 < px, i + sx);
    visit(y > 0, i - sy);
    visit(y + 1 < py, i + sy);
    visit(z > 0, i - sz);
    visit(z + 1 < pz, i + sz);
  }
  for (std::uint8_t c : labels_.cells()) cavity_cells_ += c == cavity;

  // Shell classification, slice by slice on all threads; each slice's voxels stay in x-y order
  // and slices are joined in z order, so the list is the same whatever the thread count.
  std::vector<std::vector<std::array<int, 3>>> per_slice(static_cast<std::size_t>(nz_));
  detail::parallel_for(static_cast<std::size_t>(nz_), threads, 4, [&](std::size_t begin, std::size_t end) {
    for (std::size_t zz = begin; zz < end; ++zz) {
      const int z = static_cast<int>(zz);
      for (int y = 0; y < ny_; ++y)
        for (int x = 0; x < nx_; ++x) {
          if (labels_(x + 1, y + 1, z + 1) != solid) continue;
          bool exposed = false;
          for (int dz = -1; dz <= 1 && !exposed; ++dz)
            for (int dy = -1; dy <= 1 && !exposed; ++dy)
              for (int dx = -1; dx <= 1 && !exposed; ++dx) {
                const int manhattan = std::abs(dx) + std::abs(dy) + std::abs(dz);
                if (manhattan == 0 || (policy == ShellPolicy::face && manhattan != 1)) continue;
                exposed = (labels_(x + 1 + dx, y + 1 + dy, z + 1 + dz) & 3) == outside;
              }
          if (exposed) per_slice[zz].push_back({x, y, z});
        }
    }
  });
  for (const auto& slice : per_slice) {
    for (const auto& p : slice) labels_(p[0] + 1, p[1] + 1, p[2] + 1) |= shell_flag;
    shell_.insert(shell_.end(), slice.begin(), slice.end());
  }
}

}  // namespace voxnorm
