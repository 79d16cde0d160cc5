// Outside flood fill and the surface shell of a section.
//
// Every pass works on whole rows of the padded label grid (x fastest), without a division per
// cell. The label initialisation already marks outside what the padding reaches along x (empty
// rows, and each row's cells before its first and after its last solid voxel), so the serial
// scanline fill is left with the gaps between the solid voxels of a row; the initialisation,
// the search for gaps that touch the outside and the shell classification run slice by slice
// on all threads.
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

struct Seed {
  std::size_t x, y, z;  // a cavity cell of the padded grid
};

// Labels outside the cavity cells 6-connected to `seeds` (cavity cells next to the outside) in
// the px × py × pz grid, and returns how many. Scanline fill: a seed's whole x-run is filled at
// once, then each of the four neighbouring rows (y ± 1, z ± 1) gets one seed per cavity run it
// has under the run.
std::size_t fill_outside(std::uint8_t* cells, std::size_t px, std::size_t py, std::size_t pz, std::vector<Seed> stack) {
  const std::size_t slice = px * py;
  std::size_t filled = 0;
  while (!stack.empty()) {
    const Seed s = stack.back();
    stack.pop_back();
    std::uint8_t* row = cells + s.z * slice + s.y * px;
    if (row[s.x] != cavity) continue;  // filled since it was pushed
    const std::size_t begin = run_begin(row, s.x), end = run_end(row, s.x + 1, px);
    std::memset(row + begin, outside, end - begin);
    filled += end - begin;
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
  return filled;
}

// Whether row[x] is outside for some x in [begin, end).
bool any_outside(const std::uint8_t* row, std::size_t begin, std::size_t end) {
  std::size_t x = begin;
  for (; x + 8 <= end; x += 8) {
    const std::uint64_t w = load8(row + x);
    if ((w - ones) & ~w & highs) return true;  // a zero byte
  }
  for (; x < end; ++x)
    if (row[x] == outside) return true;
  return false;
}

// First non-zero byte of in[0, n), or n.
std::size_t first_nonzero(const std::uint8_t* in, std::size_t n) {
  std::size_t x = 0;
  if constexpr (little_endian) {
    for (; x + 8 <= n; x += 8)
      if (const std::uint64_t w = load8(in + x)) return x + static_cast<std::size_t>(std::countr_zero(w)) / 8;
  }
  while (x < n && in[x] == 0) ++x;
  return x;
}

// One past the last non-zero byte of in[0, n), or 0.
std::size_t last_nonzero_end(const std::uint8_t* in, std::size_t n) {
  std::size_t x = n;
  if constexpr (little_endian) {
    for (; x >= 8; x -= 8)
      if (const std::uint64_t w = load8(in + x - 8)) return x - 8 + static_cast<std::size_t>(63 - std::countl_zero(w)) / 8 + 1;
  }
  while (x > 0 && in[x - 1] == 0) --x;
  return x;
}

// near[x] = 1 where one of the rows is outside at x, else 0, for x in [0, n).
void outside_in_any(const std::uint8_t* __restrict a, const std::uint8_t* __restrict b, const std::uint8_t* __restrict c,
                    const std::uint8_t* __restrict d, std::size_t n, std::uint8_t* __restrict near) {
  for (std::size_t x = 0; x < n; ++x)
    near[x] = static_cast<std::uint8_t>((a[x] == outside) | (b[x] == outside) | (c[x] == outside) | (d[x] == outside));
}
void outside_in_any(const std::uint8_t* __restrict a, const std::uint8_t* __restrict b, const std::uint8_t* __restrict c,
                    const std::uint8_t* __restrict d, const std::uint8_t* __restrict e, const std::uint8_t* __restrict f,
                    const std::uint8_t* __restrict g, const std::uint8_t* __restrict h, const std::uint8_t* __restrict i,
                    std::size_t n, std::uint8_t* __restrict near) {
  for (std::size_t x = 0; x < n; ++x)
    near[x] = static_cast<std::uint8_t>((a[x] == outside) | (b[x] == outside) | (c[x] == outside) | (d[x] == outside) |
                                        (e[x] == outside) | (f[x] == outside) | (g[x] == outside) | (h[x] == outside) |
                                        (i[x] == outside));
}

// One row of labels from one row of occupancy (n cells); returns the solid count.
std::uint32_t labels_from_occupancy(const std::uint8_t* __restrict in, std::size_t n, std::uint8_t* __restrict row) {
  std::uint32_t solids = 0;
  for (std::size_t x = 0; x < n; ++x) {
    row[x] = in[x] != 0 ? solid : cavity;
    solids += in[x] != 0;
  }
  return solids;
}

// hit[x] = 1 for the solid cells of a row (centre[1 + x], x < n) next to an outside cell. shell26:
// near[x] marks the 3 × 3 rows around at padded x; face: the 4 face rows, plus the row itself.
void exposed_26(const std::uint8_t* __restrict centre, const std::uint8_t* __restrict near, std::size_t n,
                std::uint8_t* __restrict hit) {
  for (std::size_t x = 0; x < n; ++x) hit[x] = (centre[x + 1] == solid) & (near[x] | near[x + 1] | near[x + 2]);
}
void exposed_face(const std::uint8_t* __restrict centre, const std::uint8_t* __restrict near, std::size_t n,
                  std::uint8_t* __restrict hit) {
  for (std::size_t x = 0; x < n; ++x)
    hit[x] = (centre[x + 1] == solid) & (near[x + 1] | (centre[x] == outside) | (centre[x + 2] == outside));
}

// Calls take(x) for every x in [0, n) with hit[x] != 0, in order.
template <typename Take>
void for_each_hit(const std::uint8_t* hit, std::size_t n, Take take) {
  std::size_t x = 0;
  for (; x + 8 <= n; x += 8)
    if (load8(hit + x) != 0)
      for (std::size_t i = x; i < x + 8; ++i)
        if (hit[i]) take(i);
  for (; x < n; ++x)
    if (hit[x]) take(x);
}

}  // namespace

void Surface::Free::operator()(std::uint8_t* p) const noexcept { detail::free_working(p, bytes); }

std::unique_ptr<std::uint8_t[], Surface::Free> Surface::labels_array(std::size_t cells) {
  const std::size_t bytes = std::max<std::size_t>(cells, 1);
  return {static_cast<std::uint8_t*>(detail::allocate_working(bytes)), Free{bytes}};
}

Surface::Surface(const VoxelGrid& grid, ShellPolicy policy, unsigned threads)
    : nx_(grid.nx()),
      ny_(grid.ny()),
      nz_(grid.nz()),
      row_(static_cast<std::size_t>(nx_) + 2),
      slice_(row_ * (static_cast<std::size_t>(ny_) + 2)),
      labels_(labels_array(slice_ * (static_cast<std::size_t>(nz_) + 2))) {
  const std::size_t px = row_, py = static_cast<std::size_t>(ny_) + 2, pz = static_cast<std::size_t>(nz_) + 2;
  const std::size_t nx = static_cast<std::size_t>(nx_), ny = static_cast<std::size_t>(ny_);
  std::uint8_t* const cells = labels_.get();

  // Labels, padded slice by slice on all threads: solid; outside for the padding and the empty
  // cells that a row's padding reaches along x; cavity (not reached yet) for the gaps between
  // the solid voxels of a row. Per inner row: its solid count, its gap count and where the
  // solid voxels start and end (padded x).
  const std::uint8_t* const occupancy = grid.occupancy().data();
  struct RowInfo {
    std::uint32_t solids = 0, gaps = 0;
    std::uint32_t begin = 0, end = 0;  // padded x of the first solid voxel and past the last
  };
  detail::HugeVector<RowInfo> rows(ny * static_cast<std::size_t>(nz_));
  // Passes this cheap split only from some 2·10⁵ cells per thread: below, waking a thread and
  // moving the rows between caches cost more than they save.
  auto slices_per_thread = [&](std::size_t cells_per_thread) { return std::max<std::size_t>(1, cells_per_thread / slice_); };
  detail::parallel_for(pz, threads, slices_per_thread(1 << 18), [&](std::size_t begin, std::size_t end) {
    for (std::size_t z = begin; z < end; ++z) {
      std::uint8_t* const slice = cells + z * slice_;
      if (z == 0 || z + 1 == pz) {
        std::memset(slice, outside, slice_);
        continue;
      }
      std::memset(slice, outside, px);
      std::memset(slice + (py - 1) * px, outside, px);
      for (std::size_t y = 1; y + 1 < py; ++y) {
        std::uint8_t* const row = slice + y * px;
        const std::uint8_t* const in = occupancy + nx * ((y - 1) + ny * (z - 1));
        RowInfo& info = rows[(y - 1) + ny * (z - 1)];
        const std::size_t first = first_nonzero(in, nx);
        if (first == nx) {
          std::memset(row, outside, px);
          continue;
        }
        const std::size_t last = last_nonzero_end(in, nx);
        std::memset(row, outside, first + 1);
        info.solids = labels_from_occupancy(in + first, last - first, row + 1 + first);
        std::memset(row + 1 + last, outside, px - 1 - last);
        info.gaps = static_cast<std::uint32_t>(last - first) - info.solids;
        info.begin = static_cast<std::uint32_t>(first + 1);
        info.end = static_cast<std::uint32_t>(last + 1);
      }
    }
  });

  // The gaps that touch the outside through a face (y ± 1 or z ± 1: along x they end at solid
  // voxels) seed the fill, found on all threads; the fill takes the outside through the gaps.
  // What it does not reach is enclosed cavity.
  std::vector<std::vector<Seed>> seed_parts(static_cast<std::size_t>(nz_));  // by first slice of a block
  detail::parallel_for(static_cast<std::size_t>(nz_), threads, slices_per_thread(1 << 18), [&](std::size_t begin, std::size_t end) {
    if (begin >= end) return;
    std::vector<Seed>& seeds = seed_parts[begin];
    for (std::size_t z = begin + 1; z < end + 1; ++z)
      for (std::size_t y = 1; y + 1 < py; ++y) {
        const RowInfo& info = rows[(y - 1) + ny * (z - 1)];
        if (info.gaps == 0) continue;
        const std::uint8_t* const row = cells + z * slice_ + y * px;
        for (std::size_t x = next_cavity(row, info.begin, info.end); x < info.end;) {
          const std::size_t run = run_end(row, x + 1, info.end);
          if (any_outside(row - px, x, run) || any_outside(row + px, x, run) || any_outside(row - slice_, x, run) ||
              any_outside(row + slice_, x, run))
            seeds.push_back({x, y, z});
          x = next_cavity(row, run, info.end);
        }
      }
  });
  std::vector<Seed> seeds;
  for (auto& part : seed_parts) seeds.insert(seeds.end(), part.begin(), part.end());
  seed_parts = {};
  const std::size_t filled = fill_outside(cells, px, py, pz, std::move(seeds));
  std::size_t gap_cells = 0;
  for (const RowInfo& info : rows) gap_cells += info.gaps;
  cavity_cells_ = gap_cells - filled;

  // Shell classification, slice by slice on all threads. Each block of slices keeps its voxels
  // in x-y-z order and blocks are joined in z order, so the list is the same whatever the thread
  // count. Per row, `near[x]` says whether one of the rows around (the 3 × 3 rows of y ± 1,
  // z ± 1 for shell26; the 4 face rows for face) is outside at padded x.
  // A block's x positions, row after row; the rows' counts are in row_shell.
  struct Part {
    detail::HugeVector<std::uint32_t> xs;
    std::size_t end = 0;  // past the block's last slice
  };
  std::vector<Part> parts(static_cast<std::size_t>(nz_));  // by first slice of a block
  detail::HugeVector<std::uint32_t> row_shell(ny * static_cast<std::size_t>(nz_), 0);
  detail::parallel_for(static_cast<std::size_t>(nz_), threads, slices_per_thread(1 << 18), [&](std::size_t begin, std::size_t end) {
    if (begin >= end) return;
    Part& part = parts[begin];
    part.end = end;
    std::vector<std::uint8_t> near(px), hit(nx);
    for (std::size_t zz = begin; zz < end; ++zz) {
      for (std::size_t y = 0; y < ny; ++y) {
        if (rows[y + ny * zz].solids == 0) continue;
        const std::uint8_t* const centre = cells + index(-1, static_cast<int>(y), static_cast<int>(zz));
        const std::uint8_t* const north = centre - px;
        const std::uint8_t* const south = centre + px;
        const std::uint8_t *const below = centre - slice_, *const above = centre + slice_;
        if (policy == ShellPolicy::shell26) {
          outside_in_any(centre, north, south, below, above, below - px, below + px, above - px, above + px, px, near.data());
          exposed_26(centre, near.data(), nx, hit.data());
        } else {
          outside_in_any(north, south, below, above, px, near.data());
          exposed_face(centre, near.data(), nx, hit.data());
        }
        const std::size_t before = part.xs.size();
        for_each_hit(hit.data(), nx, [&](std::size_t x) { part.xs.push_back(static_cast<std::uint32_t>(x)); });
        row_shell[y + ny * zz] = static_cast<std::uint32_t>(part.xs.size() - before);
      }
    }
  });

  std::vector<std::size_t> offsets(parts.size() + 1, 0);
  for (std::size_t i = 0; i < parts.size(); ++i) offsets[i + 1] = offsets[i] + parts[i].xs.size();
  shell_.reserve(offsets.back());
  detail::advise_huge_pages(shell_.data(), offsets.back() * sizeof(shell_[0]));
  shell_.resize(offsets.back());
  detail::parallel_for(parts.size(), offsets.back() < (1 << 17) ? 1 : threads, 4, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      const std::uint32_t* x = parts[i].xs.data();
      std::array<int, 3>* out = shell_.data() + offsets[i];
      for (std::size_t z = i; z < parts[i].end; ++z)
        for (std::size_t y = 0; y < ny; ++y)
          for (std::uint32_t k = row_shell[y + ny * z]; k > 0; --k, ++x) {
            *out++ = {static_cast<int>(*x), static_cast<int>(y), static_cast<int>(z)};
            cells[index(static_cast<int>(*x), static_cast<int>(y), static_cast<int>(z))] |= shell_flag;
          }
    }
  });
}

}  // namespace voxnorm
