// The default method's three ways of summing its moments give the same normals: per voxel over
// the neighbourhood, by pre-smoothed rows, and for the whole grid with running sums (cost
// independent of the radius).
#include <cmath>

#include "test_support.hpp"
#include "voxnorm/normals.hpp"
#include "voxnorm/shapes.hpp"

namespace voxnorm {
namespace {

double max_difference(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  double worst = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(a[i][k] - b[i][k]));
  return worst;
}

void expect_same(const VoxelGrid& grid, double radius) {
  const Surface surface(grid, ShellPolicy::shell26);
  NormalOptions direct, whole_grid, rows;
  direct.radius = whole_grid.radius = rows.radius = radius;
  direct.summation = Summation::direct;
  whole_grid.summation = Summation::grid;
  rows.summation = Summation::rows;
  const auto a = estimate_normals(surface, surface.shell(), direct);
  const auto b = estimate_normals(surface, surface.shell(), whole_grid);
  const auto c = estimate_normals(surface, surface.shell(), rows);
  ASSERT_EQ(a.size(), b.size());
  // Unit vectors: absolute differences of 1e-9 (double sums) and 1e-5 (rows kept as floats) are
  // inside the required 1e-4 relative.
  EXPECT_LT(max_difference(a, b), 1e-9) << "radius " << radius;
  EXPECT_LT(max_difference(a, c), 1e-5) << "radius " << radius;
}

TEST(Summation, GridEqualsDirectOnASphere) {
  const VoxelGrid sphere = digitize([](const Vec3& p) { return std::hypot(p[0] - 15.3, p[1] - 14.8, p[2] - 15.1) - 11; },
                                    31, 30, 31, [](int, int, int) { return std::uint8_t{1}; });
  for (double r : {1.7, 3.54, 5.0, 9.0}) expect_same(sphere, r);
}

TEST(Summation, GridEqualsDirectOnTheExampleModelAndAtLargeRadii) {
  const ExampleModel ex = make_example_model();
  for (const Section& s : ex.model.sections)
    for (double r : {3.54, 25.0}) expect_same(s.grid, r);
}

TEST(Summation, GridEqualsDirectOnThinParts) {
  VoxelGrid plate(20, 20, 5);
  for (int y = 2; y < 18; ++y)
    for (int x = 2; x < 18; ++x) plate.set(x, y, 2, {1, 0});
  expect_same(plate, 3.54);
}

}  // namespace
}  // namespace voxnorm
