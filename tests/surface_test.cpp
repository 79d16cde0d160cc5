// Outside flood fill, cavities and the two shell policies.
#include <deque>
#include <random>

#include "test_support.hpp"
#include "voxnorm/surface.hpp"

namespace voxnorm {
namespace {

// A hollow 7³ box (walls one voxel thick) with an enclosed 5³ cavity.
VoxelGrid hollow_box() {
  VoxelGrid g(9, 9, 9);
  for (int z = 1; z < 8; ++z)
    for (int y = 1; y < 8; ++y)
      for (int x = 1; x < 8; ++x)
        if (x == 1 || x == 7 || y == 1 || y == 7 || z == 1 || z == 7) g.set(x, y, z, {1, 0});
  return g;
}

TEST(Surface, EnclosedCavitiesCountAsInterior) {
  const Surface s(hollow_box(), ShellPolicy::shell26);
  EXPECT_EQ(s.cavity_cells(), 125u);
  EXPECT_TRUE(s.inside(4, 4, 4));
  EXPECT_FALSE(s.in_shell(4, 4, 4));
  EXPECT_TRUE(s.outside_cell(0, 0, 0));
  // Every wall voxel touches the outside; the cavity side does not count as outside.
  EXPECT_EQ(s.shell().size(), 7u * 7 * 7 - 125);
}

TEST(Surface, OpenCavityIsOutside) {
  VoxelGrid g = hollow_box();
  g.clear(4, 4, 7);  // a hole in the lid
  const Surface s(g, ShellPolicy::face);
  EXPECT_EQ(s.cavity_cells(), 0u);
  EXPECT_TRUE(s.outside_cell(4, 4, 4));
}

TEST(Surface, FacePolicyVersusShell26) {
  // A solid 5³ cube: the 26-shell adds nothing for a convex box, but a notch creates a second layer.
  VoxelGrid g(7, 7, 7);
  for (int z = 1; z < 6; ++z)
    for (int y = 1; y < 6; ++y)
      for (int x = 1; x < 6; ++x) g.set(x, y, z, {1, 0});
  const Surface face(g, ShellPolicy::face), shell(g, ShellPolicy::shell26);
  EXPECT_EQ(face.shell().size(), 125u - 27u);
  EXPECT_EQ(shell.shell().size(), 125u - 27u);
  // Remove an edge voxel: (2,1,1)... the voxel diagonal to the gap at (2,2,2) is only 26-exposed.
  g.clear(1, 1, 1);
  const Surface face2(g, ShellPolicy::face), shell2(g, ShellPolicy::shell26);
  EXPECT_FALSE(face2.in_shell(2, 2, 2));
  EXPECT_TRUE(shell2.in_shell(2, 2, 2));
  EXPECT_EQ(shell2.shell().size(), face2.shell().size() + 1);
}

TEST(Surface, SolidTouchingTheGridBorderIsExposed) {
  VoxelGrid g(3, 3, 3);
  for (int z = 0; z < 3; ++z)
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 3; ++x) g.set(x, y, z, {1, 0});
  const Surface s(g, ShellPolicy::face);
  EXPECT_EQ(s.shell().size(), 26u);
  EXPECT_FALSE(s.in_shell(1, 1, 1));
}

// The plain definition, cell by cell: the outside is the 6-connected component of empty cells
// that contains a corner of the grid padded by one empty cell on every side (breadth first);
// the shell is every solid voxel with an outside cell among its 6 or 26 neighbours.
struct Reference {
  int px, py, pz;
  std::vector<std::uint8_t> labels;  // Surface::Label values without the shell flag
  std::vector<std::array<int, 3>> shell;
  std::vector<bool> in_shell;  // per padded cell
  std::size_t cavity = 0;
  std::uint8_t at(int x, int y, int z) const { return labels[static_cast<std::size_t>((x + 1) + px * ((y + 1) + py * (z + 1)))]; }
};

Reference reference(const VoxelGrid& g, ShellPolicy policy) {
  Reference r{g.nx() + 2, g.ny() + 2, g.nz() + 2, {}, {}, {}, 0};
  r.labels.assign(static_cast<std::size_t>(r.px) * r.py * r.pz, Surface::cavity);
  r.in_shell.assign(r.labels.size(), false);
  auto idx = [&](int x, int y, int z) { return static_cast<std::size_t>(x + r.px * (y + r.py * z)); };
  for (int z = 0; z < g.nz(); ++z)
    for (int y = 0; y < g.ny(); ++y)
      for (int x = 0; x < g.nx(); ++x)
        if (g.solid(x, y, z)) r.labels[idx(x + 1, y + 1, z + 1)] = Surface::solid;
  std::deque<std::array<int, 3>> queue{{0, 0, 0}};
  r.labels[0] = Surface::outside;
  const int steps[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  while (!queue.empty()) {
    const auto c = queue.front();
    queue.pop_front();
    for (const auto& d : steps) {
      const int x = c[0] + d[0], y = c[1] + d[1], z = c[2] + d[2];
      if (x < 0 || y < 0 || z < 0 || x >= r.px || y >= r.py || z >= r.pz || r.labels[idx(x, y, z)] != Surface::cavity) continue;
      r.labels[idx(x, y, z)] = Surface::outside;
      queue.push_back({x, y, z});
    }
  }
  for (std::uint8_t c : r.labels) r.cavity += c == Surface::cavity;
  for (int z = 0; z < g.nz(); ++z)
    for (int y = 0; y < g.ny(); ++y)
      for (int x = 0; x < g.nx(); ++x) {
        if (r.at(x, y, z) != Surface::solid) continue;
        bool exposed = false;
        for (int dz = -1; dz <= 1; ++dz)
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              const int m = std::abs(dx) + std::abs(dy) + std::abs(dz);
              if (m == 0 || (policy == ShellPolicy::face && m != 1)) continue;
              exposed |= r.at(x + dx, y + dy, z + dz) == Surface::outside;
            }
        if (exposed) {
          r.shell.push_back({x, y, z});
          r.in_shell[idx(x + 1, y + 1, z + 1)] = true;
        }
      }
  return r;
}

// Every label (padding included), the shell list in order and the cavity count, for both
// policies and several thread counts.
void expect_matches_reference(const VoxelGrid& g, const std::string& what) {
  for (ShellPolicy policy : {ShellPolicy::face, ShellPolicy::shell26}) {
    const Reference r = reference(g, policy);
    for (unsigned threads : {1u, 2u, 3u, 8u}) {
      const Surface s(g, policy, threads);
      SCOPED_TRACE(what + (policy == ShellPolicy::face ? ", face" : ", shell26") + ", " + std::to_string(threads) + " threads");
      ASSERT_EQ(s.cavity_cells(), r.cavity);
      ASSERT_EQ(s.shell(), r.shell);
      std::size_t wrong = 0;
      for (int z = -1; z <= g.nz(); ++z)
        for (int y = -1; y <= g.ny(); ++y)
          for (int x = -1; x <= g.nx(); ++x) {
            const bool in_shell = r.in_shell[static_cast<std::size_t>((x + 1) + r.px * ((y + 1) + r.py * (z + 1)))];
            wrong += s.label(x, y, z) != (r.at(x, y, z) | (in_shell ? Surface::shell_flag : 0));
          }
      ASSERT_EQ(wrong, 0u);
    }
  }
}

TEST(SurfaceFill, MatchesTheReferenceOnRandomGrids) {
  std::mt19937 random(12345);
  for (int trial = 0; trial < 300; ++trial) {
    std::uniform_int_distribution<int> size(1, trial < 100 ? 4 : 13);
    const int nx = size(random), ny = size(random), nz = size(random);
    const double density = std::uniform_real_distribution<double>(0.2, 0.9)(random);
    VoxelGrid g(nx, ny, nz);
    for (int z = 0; z < nz; ++z)
      for (int y = 0; y < ny; ++y)
        for (int x = 0; x < nx; ++x)
          if (std::bernoulli_distribution(density)(random)) g.set(x, y, z, {1, 0});
    expect_matches_reference(g, "trial " + std::to_string(trial) + " " + std::to_string(nx) + "x" + std::to_string(ny) + "x" +
                                    std::to_string(nz));
  }
}

TEST(SurfaceFill, CavitiesTunnelsAndDiagonalGaps) {
  // Long rows (the fill scans eight cells at a time) with nested shells: an outer hollow box
  // whose wall has a diagonal-only gap (closed to a 6-connected fill), holding a second hollow
  // box with a tunnel through it.
  VoxelGrid g(37, 21, 19);
  auto box = [&](int x0, int y0, int z0, int x1, int y1, int z1) {
    for (int z = z0; z <= z1; ++z)
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x)
          if (x == x0 || x == x1 || y == y0 || y == y1 || z == z0 || z == z1) g.set(x, y, z, {1, 0});
  };
  box(1, 1, 1, 35, 19, 17);
  box(8, 5, 5, 28, 15, 13);
  for (int x = 8; x <= 28; ++x) g.clear(x, 10, 9);  // the tunnel: along x through the inner box
  // A diagonal gap in the lid, made two layers thick there: the inner cell opens to the cavity,
  // the outer one to the outside, and they share an edge only, so the cavity stays closed to the
  // 6-connected fill (the 26-shell still sees through it).
  for (int y = 8; y <= 12; ++y)
    for (int x = 18; x <= 23; ++x) g.set(x, y, 18, {1, 0});
  g.clear(20, 10, 17);
  g.clear(21, 10, 18);
  expect_matches_reference(g, "nested boxes");
  const Surface s(g, ShellPolicy::shell26, 2);
  EXPECT_TRUE(s.inside(20, 10, 17));        // the inner gap cell belongs to the cavity
  EXPECT_TRUE(s.outside_cell(21, 10, 18));  // the outer one to the outside
  EXPECT_TRUE(s.inside(10, 3, 9));          // between the boxes
  EXPECT_TRUE(s.inside(18, 10, 9));         // in the tunnel

  // A spiral corridor that the fill has to follow back and forth in every axis.
  VoxelGrid spiral(30, 30, 9);
  for (int z = 0; z < 9; ++z)
    for (int y = 0; y < 30; ++y)
      for (int x = 0; x < 30; ++x) spiral.set(x, y, z, {1, 0});
  for (int ring = 1; ring < 14; ring += 2) {
    const int lo = ring, hi = 29 - ring, z = 1 + ring % 7;
    for (int t = lo; t <= hi; ++t) spiral.clear(t, lo, z), spiral.clear(hi, t, z), spiral.clear(t, hi, z), spiral.clear(lo, t, z);
    spiral.clear(lo, lo, z + (z < 7 ? 1 : -1));  // a step up or down to the next ring
  }
  spiral.clear(0, 1, 2);  // the entrance
  expect_matches_reference(spiral, "spiral");
}

TEST(SurfaceFill, GridsOfSizeOneOrZeroInSomeAxis) {
  for (const auto& dims : std::vector<std::array<int, 3>>{{1, 1, 1}, {1, 9, 9}, {9, 1, 9}, {9, 9, 1}, {1, 1, 40}, {40, 1, 1},
                                                          {0, 3, 3}, {3, 0, 3}, {3, 3, 0}, {0, 0, 0}}) {
    VoxelGrid full(dims[0], dims[1], dims[2]), holes(dims[0], dims[1], dims[2]);
    for (int z = 0; z < dims[2]; ++z)
      for (int y = 0; y < dims[1]; ++y)
        for (int x = 0; x < dims[0]; ++x) {
          full.set(x, y, z, {1, 0});
          if ((x + 2 * y + 3 * z) % 4 != 0) holes.set(x, y, z, {1, 0});
        }
    const std::string name = std::to_string(dims[0]) + "x" + std::to_string(dims[1]) + "x" + std::to_string(dims[2]);
    expect_matches_reference(full, name + " full");
    expect_matches_reference(holes, name + " with holes");
  }
}

TEST(SurfaceFill, LargeHollowSphereWithAnEnclosedCavity) {
  // Big enough that every pass splits over threads (rows of 130 cells, 2·10⁶ cells).
  const double c = 64.3;
  const VoxelGrid g = digitize(
      [&](const Vec3& p) {
        const double d = std::hypot(p[0] - c, p[1] - c, p[2] - c);
        return std::max(d - 60, 50 - d);  // a shell 10 voxels thick around an empty core
      },
      130, 128, 127, [](int, int, int) { return std::uint8_t{1}; });
  const Reference r = reference(g, ShellPolicy::shell26);
  EXPECT_GT(r.cavity, 500000u);
  for (unsigned threads : {1u, 2u}) {
    const Surface s(g, ShellPolicy::shell26, threads);
    EXPECT_EQ(s.cavity_cells(), r.cavity);
    EXPECT_EQ(s.shell(), r.shell);
  }
}

}  // namespace
}  // namespace voxnorm
