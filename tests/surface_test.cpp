// Outside flood fill, cavities and the two shell policies.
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

}  // namespace
}  // namespace voxnorm
