// Outside flood fill and the surface shell of a section.
//
// Every pass works on whole rows of the padded label grid (x fastest), without a division per
// cell: the label initialisation and the shell classification run slice by slice on all
// threads; the fill is a serial scanline fill over x-runs of empty cells.
#include "voxnorm/surface.hpp"

#include <bit>
#include <cstring>

#include "common/memory.hpp"
#include "common/parallel.hpp"

namespace voxnorm {
namespace {

constexpr std::uint8_t outside = Surface::outside, solid = Surface::solid, cavity = Surface::cavity;
constexpr std::uint64_t ones = 0x0101010101010101ull, highs = 0x8080808080808080ull;
constexpr bool little_endian = std::endian::native == std::endian::little;

std::uint64_t load8(const std::uint8_t* p) {
  std::uint64_t w;
  std::memcpy(&w, p, 8);
  return w;
}

// First i in [x, end) with row[i] != cavity, else end.
std::size_t run_end(const std::uint8_t* row, std::size_t x, std::size_t end) {
  if constexpr (little_endian) {
    for (; x + 8 <= end; x += 8)
      if (const std::uint64_t d = load8(row + x) ^ (ones * cavity)) return x + static_cast<std::size_t>(std::countr_zero(d)) / 8;
  }
  while (x < end && row[x] == cavity) ++x;
  return x;
}

// First i in [x, end) with row[i] == cavity, else end.
std::size_t next_cavity(const std::uint8_t* row, std::size_t x, std::size_t end) {
  if constexpr (little_endian) {
    for (; x + 8 <= end; x += 8) {
      const std::uint64_t d = load8(row + x) ^ (ones * cavity);  // zero bytes are cavity cells
      // The lowest set bit marks the lowest zero byte exactly (borrows only run upward).
      if (const std::uint64_t zero = (d - ones) & ~d & highs) return x + static_cast<std::size_t>(std::countr_zero(zero)) / 8;
    }
  }
  while (x < end && row[x] != cavity) ++x;
  return x;
}

// Smallest b ≤ x with row[b, x] all cavity (row[x] is cavity).
std::size_t run_begin(const std::uint8_t* row, std::size_t x) {
  if constexpr (little_endian) {
    for (; x >= 8; x -= 8)
      if (const std::uint64_t d = load8(row + x - 8) ^ (ones * cavity))
        return x - 8 + static_cast<std::size_t>(63 - std::countl_zero(d)) / 8 + 1;
  }
  while (x > 0 && row[x - 1] == cavity) --x;
  return x;
}

// Labels outside every cell of the 6-connected component of cavity cells that contains cell 0
// of the px × py × pz grid. Scanline fill: a seed's whole x-run is filled at once, then each of
// the four neighbouring rows (y ± 1, z ± 1) gets one seed per cavity run it has under the run.
void fill_outside(std::uint8_t* cells, std::size_t px, std::size_t py, std::size_t pz) {
  struct Seed {
    std::size_t x, y, z;
  };
  const std::size_t slice = px * py;
  std::vector<Seed> stack{{0, 0, 0}};
  while (!stack.empty()) {
    const Seed s = stack.back();
    stack.pop_back();
    std::uint8_t* row = cells + s.z * slice + s.y * px;
    if (row[s.x] != cavity) continue;  // filled since it was pushed
    const std::size_t begin = run_begin(row, s.x), end = run_end(row, s.x + 1, px);
    std::memset(row + begin, outside, end - begin);
    auto seed_row = [&](std::size_t y, std::size_t z) {
      const std::uint8_t* next = cells + z * slice + y * px;
      for (std::size_t x = next_cavity(next, begin, end); x < end; x = next_cavity(next, run_end(next, x + 1, end), end))
        stack.push_back({x, y, z});
    };
    if (s.y > 0) seed_row(s.y - 1, s.z);
    if (s.y + 1 < py) seed_row(s.y + 1, s.z);
    if (s.z > 0) seed_row(s.y, s.z - 1);
    if (s.z + 1 < pz) seed_row(s.y, s.z + 1);
  }
}

}  // namespace

Surface::Surface(const VoxelGrid& grid, ShellPolicy policy, unsigned threads)
    : nx_(grid.nx()),
      ny_(grid.ny()),
      nz_(grid.nz()),
      row_(static_cast<std::size_t>(nx_) + 2),
      slice_(row_ * (static_cast<std::size_t>(ny_) + 2)),
      labels_(detail::allocate_large<std::uint8_t>(slice_ * (static_cast<std::size_t>(nz_) + 2)).release()) {
  const std::size_t px = row_, py = static_cast<std::size_t>(ny_) + 2, pz = static_cast<std::size_t>(nz_) + 2;
  const std::size_t nx = static_cast<std::size_t>(nx_), ny = static_cast<std::size_t>(ny_);
  std::uint8_t* const cells = labels_.get();

  // Solid or not yet reached (cavity), padded slice by slice on all threads.
  const std::uint8_t* const occupancy = grid.occupancy().data();
  // Passes this cheap split only from some 10⁵ cells per thread (less is quicker on one).
  auto slices_per_thread = [&](std::size_t cells_per_thread) { return std::max<std::size_t>(1, cells_per_thread / slice_); };
  detail::parallel_for(pz, threads, slices_per_thread(1 << 17), [&](std::size_t begin, std::size_t end) {
    for (std::size_t z = begin; z < end; ++z) {
      std::uint8_t* const slice = cells + z * slice_;
      if (z == 0 || z + 1 == pz) {
        std::memset(slice, cavity, slice_);
        continue;
      }
      std::memset(slice, cavity, px);
      std::memset(slice + (py - 1) * px, cavity, px);
      for (std::size_t y = 1; y + 1 < py; ++y) {
        std::uint8_t* const row = slice + y * px;
        const std::uint8_t* const in = occupancy + nx * ((y - 1) + ny * (z - 1));
        row[0] = row[px - 1] = cavity;
        for (std::size_t x = 0; x < nx; ++x) row[x + 1] = in[x] != 0 ? solid : cavity;
      }
    }
  });

  // The padding makes the whole border outside, so the fill starts at the corner.
  fill_outside(cells, px, py, pz);

  // Shell classification and cavity count, slice by slice on all threads. Each block of slices
  // keeps its voxels in x-y-z order and blocks are joined in z order, so the list is the same
  // whatever the thread count. Per row, `near[x]` says whether one of the rows around (the 3 × 3
  // rows of y ± 1, z ± 1 for shell26; the 4 face rows for face) is outside at padded x.
  struct Part {
    std::vector<std::array<int, 3>> shell;
    std::size_t cavity = 0;
  };
  std::vector<Part> parts(static_cast<std::size_t>(nz_));  // indexed by the block's first slice
  detail::parallel_for(static_cast<std::size_t>(nz_), threads, slices_per_thread(1 << 15), [&](std::size_t begin, std::size_t end) {
    if (begin >= end) return;
    Part& part = parts[begin];
    std::vector<std::uint8_t> near(px);
    for (std::size_t zz = begin; zz < end; ++zz) {
      const int z = static_cast<int>(zz);
      for (int y = 0; y < ny_; ++y) {
        const std::uint8_t* const centre = cells + index(-1, y, z);
        const std::uint8_t* const north = centre - px;
        const std::uint8_t* const south = centre + px;
        const std::uint8_t *const below = centre - slice_, *const above = centre + slice_;
        std::size_t cavities = 0;
        bool any_solid = false;
        for (std::size_t x = 1; x <= nx; ++x) {
          cavities += centre[x] == cavity;
          any_solid |= centre[x] == solid;
        }
        part.cavity += cavities;
        if (!any_solid) continue;
        if (policy == ShellPolicy::shell26) {
          const std::uint8_t *const bn = below - px, *const bs = below + px, *const an = above - px, *const as = above + px;
          for (std::size_t x = 0; x < px; ++x)
            near[x] = (centre[x] == outside) | (north[x] == outside) | (south[x] == outside) | (below[x] == outside) |
                      (above[x] == outside) | (bn[x] == outside) | (bs[x] == outside) | (an[x] == outside) |
                      (as[x] == outside);
          for (std::size_t x = 1; x <= nx; ++x)
            if (centre[x] == solid && (near[x - 1] | near[x] | near[x + 1]))
              part.shell.push_back({static_cast<int>(x) - 1, y, z});
        } else {
          for (std::size_t x = 1; x <= nx; ++x)
            near[x] = (north[x] == outside) | (south[x] == outside) | (below[x] == outside) | (above[x] == outside) |
                      (centre[x - 1] == outside) | (centre[x + 1] == outside);
          for (std::size_t x = 1; x <= nx; ++x)
            if (centre[x] == solid && near[x]) part.shell.push_back({static_cast<int>(x) - 1, y, z});
        }
      }
    }
  });

  std::vector<std::size_t> offsets(parts.size() + 1, 0);
  for (std::size_t i = 0; i < parts.size(); ++i) {
    offsets[i + 1] = offsets[i] + parts[i].shell.size();
    cavity_cells_ += parts[i].cavity;
  }
  shell_.reserve(offsets.back());
  detail::advise_huge_pages(shell_.data(), offsets.back() * sizeof(shell_[0]));
  shell_.resize(offsets.back());
  detail::parallel_for(parts.size(), offsets.back() < (1 << 17) ? 1 : threads, 4, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      std::copy(parts[i].shell.begin(), parts[i].shell.end(), shell_.begin() + static_cast<std::ptrdiff_t>(offsets[i]));
      for (const auto& p : parts[i].shell) cells[index(p[0], p[1], p[2])] |= shell_flag;
    }
  });
}

}  // namespace voxnorm
