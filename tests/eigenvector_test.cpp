// smallest_eigenvector (estimators.hpp): its fast path for well-separated eigenvalues and Eigen's
// solver behind it, against matrices built from known eigenvectors.
#include <cmath>
#include <random>

#include "normals/estimators.hpp"
#include "test_support.hpp"

namespace voxnorm::detail {
namespace {

// R·diag(values)·Rᵀ for a random rotation R; `vectors` gets R's columns.
std::array<double, 9> with_eigen(std::mt19937_64& random, const Vec3& values, std::array<Vec3, 3>& vectors) {
  std::normal_distribution<double> gauss;
  double q[4];
  double length = 0;
  for (double& c : q) c = gauss(random), length += c * c;
  for (double& c : q) c /= std::sqrt(length);
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  const double r[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
                          {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
                          {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}};
  for (int k = 0; k < 3; ++k) vectors[static_cast<std::size_t>(k)] = {r[0][k], r[1][k], r[2][k]};
  std::array<double, 9> m{};
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      for (int k = 0; k < 3; ++k)
        m[static_cast<std::size_t>(3 * a + b)] += r[a][k] * values[static_cast<std::size_t>(k)] * r[b][k];
  return m;
}

// The angle between the lines of a and b (atan2 of |a × b| and |a · b|: acos would not resolve
// angles below 1e-8).
double angle_to_axis(const Vec3& a, const Vec3& b) {
  const Vec3 c{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
  return std::atan2(std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]),
                    std::abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2]));
}

TEST(SmallestEigenvector, FindsTheKnownEigenvectorAtEveryScaleAndGap) {
  std::mt19937_64 random(11);
  std::uniform_real_distribution<double> unit(0, 1);
  int tested = 0;
  for (double scale : {1e-8, 1e-3, 1.0, 1e4, 1e9})
    for (double gap : {1.0, 0.3, 0.05, 1e-2, 1e-3}) {  // smallest = (1 − gap) · middle
      for (int trial = 0; trial < 300; ++trial) {
        const double middle = scale * (0.5 + unit(random)), largest = middle * (1 + 2 * unit(random));
        const double smallest = middle * (1 - gap);
        std::array<Vec3, 3> vectors;
        const std::array<double, 9> m = with_eigen(random, {smallest, middle, largest}, vectors);
        double low = 0, mid = 0;
        const Vec3 n = smallest_eigenvector(m, &low, &mid);
        ASSERT_NEAR(std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]), 1.0, 1e-12);
        // Rounding in m is about 1e-16 of the largest eigenvalue; the eigenvector moves by that
        // over the gap.
        const double tolerance = 1e-12 * largest / (middle - smallest) + 1e-12;
        ASSERT_LT(angle_to_axis(n, vectors[0]), tolerance) << scale << " " << gap << " " << trial;
        ASSERT_NEAR(low, smallest, 1e-12 * largest) << scale << " " << gap;
        // The middle one (only ever compared with the smallest in ratios) comes from a quadratic
        // whose roots may be close: about √ε of the largest.
        ASSERT_NEAR(mid, middle, 1e-7 * largest) << scale << " " << gap;
        ++tested;
      }
    }
  EXPECT_EQ(tested, 5 * 5 * 300);
}

TEST(SmallestEigenvector, DegenerateMatricesGiveAUnitVector) {
  std::mt19937_64 random(12);
  const auto unit_length = [](const Vec3& n) { return std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]); };
  // Zero, isotropic, a line (two zero eigenvalues) and a plane of points (one, rounded).
  EXPECT_NEAR(unit_length(smallest_eigenvector({0, 0, 0, 0, 0, 0, 0, 0, 0})), 1.0, 1e-12);
  EXPECT_NEAR(unit_length(smallest_eigenvector({2, 0, 0, 0, 2, 0, 0, 0, 2})), 1.0, 1e-12);
  for (int trial = 0; trial < 200; ++trial) {
    std::array<Vec3, 3> vectors;
    const std::array<double, 9> line = with_eigen(random, {0, 0, 1}, vectors);
    const Vec3 n = smallest_eigenvector(line);
    EXPECT_NEAR(unit_length(n), 1.0, 1e-12);
    EXPECT_NEAR(angle_to_axis(n, vectors[2]), M_PI / 2, 1e-7);  // across the line
    const std::array<double, 9> plane = with_eigen(random, {0, 1, 3}, vectors);
    EXPECT_LT(angle_to_axis(smallest_eigenvector(plane), vectors[0]), 1e-12);
    const std::array<double, 9> negative = with_eigen(random, {-1e-17, 1, 3}, vectors);  // rounding below 0
    EXPECT_LT(angle_to_axis(smallest_eigenvector(negative), vectors[0]), 1e-12);
  }
}

}  // namespace
}  // namespace voxnorm::detail
