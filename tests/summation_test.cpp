// The default method's three ways of summing its moments give the same moments at every scale:
// per voxel over the neighbourhood, by pre-smoothed rows, and for the whole grid with running
// sums (cost independent of the radius).
#include <cmath>
#include <cstdio>

#include "normals/direct_sums.hpp"
#include "normals/estimators.hpp"
#include "normals/kernel_sums.hpp"
#include "normals/occupancy_bits.hpp"
#include "normals/separable_sums.hpp"
#include "test_support.hpp"
#include "voxnorm/normals.hpp"
#include "voxnorm/shapes.hpp"

namespace voxnorm {
namespace {

// Largest difference between two sets of moments, relative to the largest magnitude of each
// quantity over the voxels.
double relative_difference(const std::vector<std::array<double, 10>>& a,
                           const std::vector<std::array<double, 10>>& b) {
  double worst = 0;
  for (int k = 0; k < 10; ++k) {
    double scale = 0;
    for (const auto& m : a) scale = std::max(scale, std::abs(m[k]));
    if (scale == 0) continue;
    for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::abs(a[i][k] - b[i][k]) / scale);
  }
  return worst;
}

// Every scale `default` uses at this radius (σ = r/2, and 0.7, 0.5 of min(r, 3.54)/2), each summed
// the three ways.
void expect_same(const VoxelGrid& grid, double radius) {
  const Surface surface(grid, ShellPolicy::shell26);
  for (double ratio : {0.5, 0.7, 1.0}) {
    const double sigma = ratio == 1.0 ? radius / 2 : ratio * std::min(radius, 3.54) / 2;
    const auto a = detail::default_scale_moments(surface, surface.shell(), sigma, Summation::direct, 2);
    const auto b = detail::default_scale_moments(surface, surface.shell(), sigma, Summation::grid, 2);
    const auto c = detail::default_scale_moments(surface, surface.shell(), sigma, Summation::rows, 2);
    ASSERT_EQ(a.size(), b.size());
    // Double sums agree to rounding; rows are kept as floats (about 1e-7 relative). Both are
    // inside the required 1e-4 relative.
    EXPECT_LT(relative_difference(a, b), 1e-9) << "radius " << radius << " sigma " << sigma;
    EXPECT_LT(relative_difference(a, c), 1e-5) << "radius " << radius << " sigma " << sigma;
  }
  // And the normals that come out agree for any thread count.
  NormalOptions one, two;
  one.radius = two.radius = radius;
  one.threads = 1, two.threads = 2;
  EXPECT_EQ(estimate_normals(surface, surface.shell(), one), estimate_normals(surface, surface.shell(), two));
}

TEST(Summation, GridEqualsDirectOnASphere) {
  const VoxelGrid sphere =
      digitize([](const Vec3& p) { return std::hypot(p[0] - 15.3, p[1] - 14.8, p[2] - 15.1) - 11; }, 31, 30,
               31, [](int, int, int) { return std::uint8_t{1}; });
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

// The bit rows the direct sums read hold exactly the surface's inside cells, and read as outside
// beyond the grid on both sides (windows start left of the grid for voxels near x = 0).
// `default` sums the moments of the voxels it is told of column by column, each plane of a
// column's neighbourhood once for all of its voxels; a voxel it was not told of is summed on its
// own. Both give the same normals, bit for bit (the same sums in the same order), on a shape with
// columns of many voxels, of one, and with gaps, and at the grid's faces.
TEST(Summation, ColumnBatchesEqualOneVoxelAtATime) {
  const VoxelGrid grid = digitize(
      [](const Vec3& p) {
        const double ball = std::hypot(p[0] - 9.3, p[1] - 8.1, p[2] - 9.6) - 7.2;
        const double slab = std::max(std::abs(p[2] - 3.0) - 1.5,
                                     std::max(std::abs(p[0] - 9) - 8.0, std::abs(p[1] - 9) - 8.0));
        return std::min(ball, slab);  // a ball standing on a plate, the plate touching the grid's sides
      },
      19, 19, 19, [](int, int, int) { return std::uint8_t{1}; });
  const Surface surface(grid, ShellPolicy::shell26);
  for (double radius : {1.7, 3.54}) {
    NormalOptions options;
    options.radius = radius;
    options.threads = 2;
    const auto& shell = surface.shell();
    const auto estimator = detail::make_estimator(surface, options, shell);
    std::vector<Vec3> batched(shell.size());
    std::vector<detail::FirstEstimate> batched_estimates(shell.size());
    estimator->estimate_all(shell, batched.data(), batched_estimates.data(), 2);
    detail::Scratch scratch;
    std::size_t checked = 0;
    for (std::size_t i = 0; i < shell.size(); ++i) {
      const auto& p = shell[i];
      detail::FirstEstimate estimate;
      const Vec3 alone = estimator->first_estimate(p[0], p[1], p[2], scratch, &estimate);
      ASSERT_EQ(batched[i], alone) << p[0] << " " << p[1] << " " << p[2] << " r " << radius;
      ASSERT_EQ(batched_estimates[i].disagreement, estimate.disagreement)
          << p[0] << " " << p[1] << " " << p[2];
      ASSERT_EQ(batched_estimates[i].curvature, estimate.curvature) << p[0] << " " << p[1] << " " << p[2];
      ASSERT_EQ(batched_estimates[i].lean, estimate.lean) << p[0] << " " << p[1] << " " << p[2];
      ++checked;
    }
    EXPECT_GT(checked, 500u);
  }
}

// The three-scale column sums run with AVX's four-double vectors where the processor has it
// and with two-double vectors elsewhere: both must give sum()'s numbers exactly.
TEST(Summation, ColumnSumsWithAndWithoutAvxEqualOneVoxelAtATime) {
  const VoxelGrid grid = digitize(
      [](const Vec3& p) {
        return std::min(std::hypot(p[0] - 9.3, p[1] - 8.1, p[2] - 9.6) - 7.2, std::abs(p[2] - 3.0) - 1.5);
      },
      19, 19, 19, [](int, int, int) { return std::uint8_t{1}; });
  const Surface surface(grid, ShellPolicy::shell26);
  const detail::OccupancyBits bits(surface, 1);
  for (const int widest : {5, 9}) {  // rows of 11 and 19 cells: two and three tables a row
    std::vector<double> weights[3];
    std::array<detail::DirectSums::Scale, 3> scales;
    for (int k = 0; k < 3; ++k) {
      const int reach = widest - 2 + k;  // finest first, the last the widest
      const double sigma = reach / 2.5;
      for (int d = -reach; d <= reach; ++d) weights[k].push_back(std::exp(-d * d / (2 * sigma * sigma)));
      scales[static_cast<std::size_t>(k)] = {reach, &weights[k]};
    }
    detail::DirectSums sums(bits, surface, scales);
    ASSERT_TRUE(sums.usable());
    std::size_t checked = 0;
    for (const bool avx : {true, false}) {
      if (avx && !detail::DirectSums::avx_available()) {
        std::printf("(this processor has no AVX: only the two-double path is checked)\n");
        continue;
      }
      sums.use_avx(avx);
      for (int y = 0; y < surface.ny(); ++y)
        for (int x = 0; x < surface.nx(); ++x) {
          std::vector<int> zs;
          for (int z = 0; z < surface.nz(); ++z)
            if (surface.in_shell(x, y, z)) zs.push_back(z);
          if (zs.empty()) continue;
          std::vector<detail::LocalMoments> column(zs.size() * 3);
          sums.sum_column(x, y, zs, column.data());
          for (std::size_t i = 0; i < zs.size(); ++i) {
            std::array<detail::LocalMoments, 3> alone;
            sums.sum(x, y, zs[i], alone);
            for (std::size_t k = 0; k < 3; ++k) {
              const detail::LocalMoments& a = column[i * 3 + k];
              ASSERT_EQ(a.mass, alone[k].mass) << x << " " << y << " " << zs[i] << " avx " << avx;
              ASSERT_EQ(a.first, alone[k].first);
              ASSERT_EQ(a.second, alone[k].second);
            }
            ++checked;
          }
        }
    }
    EXPECT_GT(checked, 500u);
  }
}

// Rows of 19 and 27 cells (eight-cell steps and a rest), and a hollow ball whose enclosed cavity
// counts as inside.
TEST(OccupancyBits, WindowsAreTheInsideCellsAndOutsideBeyondTheGrid) {
  const VoxelGrid blob =
      digitize([](const Vec3& p) { return std::hypot(p[0] - 9.3, p[1] - 6.8, p[2] - 7.1) - 6.5; }, 19, 14, 15,
               [](int, int, int) { return std::uint8_t{1}; });
  const VoxelGrid hollow = digitize(
      [](const Vec3& p) {
        const double r = std::hypot(p[0] - 13.6, p[1] - 8.2, p[2] - 8.4);
        return std::max(r - 7.5, 4.0 - r);
      },
      27, 17, 17, [](int, int, int) { return std::uint8_t{1}; });
  for (const VoxelGrid* grid : {&blob, &hollow}) {
    const Surface surface(*grid, ShellPolicy::shell26);
    std::size_t cavity = 0;
    for (int z = 0; z < surface.nz(); ++z)
      for (int y = 0; y < surface.ny(); ++y)
        for (int x = 0; x < surface.nx(); ++x) cavity += (surface.label(x, y, z) & 3) == Surface::cavity;
    EXPECT_EQ(cavity > 0, grid == &hollow);
    const detail::OccupancyBits bits(surface, 2);
    std::size_t set = 0;
    for (int z = 0; z < surface.nz(); ++z)
      for (int y = 0; y < surface.ny(); ++y)
        for (int x0 = -detail::OccupancyBits::padding;
             x0 + detail::OccupancyBits::window_cells <= surface.nx() + detail::OccupancyBits::padding;
             ++x0) {
          const std::uint64_t w = bits.window(x0, y, z);
          for (int i = 0; i < detail::OccupancyBits::window_cells; ++i) {
            const int x = x0 + i;
            const bool inside = x >= 0 && x < surface.nx() && surface.inside(x, y, z);
            ASSERT_EQ((w >> i & 1) != 0, inside) << x << " " << y << " " << z;
            set += inside;
          }
        }
    EXPECT_GT(set, 0u);
  }
}

// The orientation ball's outside cells summed from the bit rows equal gather_outside's cell by
// cell sums (to rounding: the order differs), and its outside neighbours are the same, near the
// grid's faces and around an enclosed cavity (inside, so never counted) too; and orienting from
// the neighbours first gives the same signs.
TEST(BallOutside, SumsEqualGatherOutside) {
  const VoxelGrid shell = digitize(
      [](const Vec3& p) {
        const double r = std::hypot(p[0] - 7.3, p[1] - 6.8, p[2] - 7.1);
        return std::max(r - 6.5, 2.5 - r);  // a ball with a hollow middle
      },
      15, 14, 15, [](int, int, int) { return std::uint8_t{1}; });
  const Surface surface(shell, ShellPolicy::shell26);
  const detail::OccupancyBits bits(surface, 2);
  for (double radius : {1.7, 3.54, 4.0, 6.0}) {  // tabled rows up to 4, bit by bit from 5
    const detail::BallOutside fast(bits, surface, radius);
    const auto ball = detail::ball_offsets(radius);
    std::size_t checked = 0;
    for (int z = 0; z < surface.nz(); ++z)
      for (int y = 0; y < surface.ny(); ++y)
        for (int x = 0; x < surface.nx(); ++x) {
          if (!surface.inside(x, y, z)) continue;
          detail::OutsideCells a, b;
          detail::gather_outside(surface, ball, x, y, z, a);
          fast.gather(x, y, z, b);
          const double tolerance = 1e-12 * std::max(1.0, a.magnitude);
          ASSERT_NEAR(a.magnitude, b.magnitude, tolerance) << x << " " << y << " " << z << " r " << radius;
          for (int k = 0; k < 3; ++k) ASSERT_NEAR(a.sum[k], b.sum[k], tolerance) << x << " " << y << " " << z;
          ASSERT_EQ(a.neighbours, b.neighbours) << x << " " << y << " " << z << " r " << radius;
          // Oriented lazily (the ball summed only when the neighbours leave the sign open), every
          // direction gets the sign the whole gather gives it.
          const Vec3 radial = detail::normalized_or_zero({x - 7.3, y - 6.8, z - 7.1});
          for (const Vec3& n : {radial, Vec3{-radial[0], -radial[1], -radial[2]}, Vec3{0, 0, 1},
                                detail::normalized_or_zero({1, -2, 0.5}), Vec3{radial[1], -radial[0], 0}}) {
            detail::OutsideCells lazy;
            fast.gather_neighbours(x, y, z, lazy);
            ASSERT_EQ(fast.orient(x, y, z, n, lazy), detail::orient_by_outside(b, n))
                << x << " " << y << " " << z;
          }
          ++checked;
        }
    EXPECT_GT(checked, 500u);
  }
}

// A voxel that touches the air only at one corner: the ball reaches the air across a wall two
// voxels thick, which holds more cells than the one corner, but the voxel is a surface voxel of
// the corner's side. A direction far from the air the voxel touches is left to the whole ball.
TEST(Orientation, TheAirAVoxelTouchesDecidesItsSide) {
  // Air below z = 1 and above z = 5; solid between, but for a channel (5, 5, 3..5) down from the
  // air above. The voxel (4, 4, 2) touches the air only at the channel's corner (5, 5, 3).
  VoxelGrid grid(9, 9, 7);
  for (int z = 1; z <= 5; ++z)
    for (int y = 0; y < 9; ++y)
      for (int x = 0; x < 9; ++x)
        if (z <= 2 || !(x == 5 && y == 5)) grid.set(x, y, z, Voxel{1, 0});
  const Surface surface(grid, ShellPolicy::shell26);
  ASSERT_TRUE(surface.in_shell(4, 4, 2));
  const auto ball = detail::ball_offsets(4.0);
  detail::OutsideCells cells;
  detail::gather_outside(surface, ball, 4, 4, 2, cells);
  EXPECT_EQ(cells.neighbours, detail::OutsideCells::neighbour_bit(1, 1, 1));
  const double s = 1 / std::sqrt(3.0);
  const Vec3 down{-s, -s, -s};
  // Weighed over the whole ball the air below wins (more of it within reach)…
  EXPECT_GT(detail::dot(down, cells.sum), 0.0);
  // …but the voxel touches the corner's air: the normal points there.
  const Vec3 n = detail::orient_by_outside(cells, down);
  EXPECT_GT(n[0] + n[1] + n[2], 0.0);
  // A direction nearly in the wall's plane does not go by the one corner.
  detail::OutsideCells only_corner;
  only_corner.neighbours = detail::OutsideCells::neighbour_bit(1, 1, 1);
  only_corner.sum = {-1, -1, -4};
  only_corner.magnitude = 10;
  const Vec3 sideways = detail::normalized_or_zero({1, -1, 0.2});
  EXPECT_LT(detail::orient_by_outside(only_corner, sideways)[2], 0.0);
}

// side_of_neighbours tabulates each neighbour's offset, weight 1/|d|⁴ and |d|/|d|⁴: the same
// answer as computing them neighbour by neighbour, for random masks and directions (the
// directions of the neighbours themselves among them, where `along` is exactly 0 for some).
TEST(Orientation, SideOfNeighboursEqualsItsDefinition) {
  auto by_definition = [](std::uint32_t neighbours, const Vec3& n) {
    bool front = false, back = false;
    double along_sum = 0, length_sum = 0;
    for (int k = 0; k < 27; ++k) {
      if (!(neighbours >> k & 1)) continue;
      const int dx = k % 3 - 1, dy = k / 3 % 3 - 1, dz = k / 9 - 1;
      const int d2 = dx * dx + dy * dy + dz * dz;
      const double along = n[0] * dx + n[1] * dy + n[2] * dz;
      front |= along > 1e-9, back |= along < -1e-9;
      const double w = 1.0 / (d2 * d2);
      along_sum += along * w, length_sum += std::sqrt(double(d2)) * w;
    }
    if (front != back && std::abs(along_sum) >= 0.5 * length_sum) return front ? 1 : -1;
    return 0;
  };
  std::uint64_t state = 12345;
  auto next = [&] {
    state = state * 6364136223846793005u + 1442695040888963407u;
    return static_cast<std::uint32_t>(state >> 33);
  };
  const std::uint32_t centre = detail::OutsideCells::neighbour_bit(0, 0, 0);
  std::size_t sides[3] = {0, 0, 0};
  for (int trial = 0; trial < 20000; ++trial) {
    // Sparse masks (one to four neighbours) as often as dense ones.
    std::uint32_t mask = 0;
    if (trial % 2) {
      for (int b = 0; b < 1 + trial % 4; ++b) mask |= std::uint32_t{1} << (next() % 27);
    } else {
      mask = next() & ((std::uint32_t{1} << 27) - 1);
    }
    mask &= ~centre;
    Vec3 n;
    if (trial % 3 == 0) {
      const int k = static_cast<int>(next() % 27);
      n = detail::normalized_or_zero({double(k % 3 - 1), double(k / 3 % 3 - 1), double(k / 9 - 1)});
    } else {
      n = detail::normalized_or_zero(
          {double(next() % 2001) - 1000, double(next() % 2001) - 1000, double(next() % 2001) - 1000});
    }
    const int side = detail::side_of_neighbours(mask, n);
    ASSERT_EQ(side, by_definition(mask, n)) << mask;
    ++sides[side + 1];
  }
  EXPECT_GT(sides[0], 100u);
  EXPECT_GT(sides[1], 100u);
  EXPECT_GT(sides[2], 100u);
}

// The normals of `options` on `surface` summed each of the `ways` (into `normals`, when given),
// and the largest |a − b| (of unit vectors: the angle between them, in radians) between the
// first way's and any other's.
double worst_between_summations(const Surface& surface, NormalOptions options,
                                std::initializer_list<Summation> ways,
                                std::vector<std::vector<Vec3>>* normals = nullptr) {
  std::vector<std::vector<Vec3>> all;
  for (Summation way : ways) {
    options.summation = way;
    all.push_back(estimate_normals(surface, surface.shell(), options));
  }
  double worst = 0;
  for (std::size_t k = 1; k < all.size(); ++k) {
    EXPECT_EQ(all[k].size(), all[0].size());
    for (std::size_t i = 0; i < std::min(all[0].size(), all[k].size()); ++i) {
      const Vec3& a = all[0][i];
      const Vec3& b = all[k][i];
      worst = std::max(worst, std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]));
    }
  }
  if (normals) *normals = std::move(all);
  return worst;
}

// `cubed` and `gaussian` summed for all voxels at once by FFT give the normals of their direct
// sums (to rounding, and exactly where a decision lies within the FFT's rounding bound: those
// voxels are summed directly), and `covariance` and `pca` exactly the same normals (their
// moments are integers), at radii up to beyond the grid; `automatic` picks either.
TEST(KernelSums, EveryMethodByFftGivesTheDirectNormals) {
  if (!detail::KernelSums::available()) GTEST_SKIP() << "built without FFTW (VOXNORM_WITH_FFTW)";
  const auto solid = [](int, int, int) { return std::uint8_t{1}; };
  const VoxelGrid ball =
      digitize([](const Vec3& p) { return std::hypot(p[0] - 11.3, p[1] - 10.6, p[2] - 9.8) - 8.4; }, 23, 22,
               21, solid);
  const VoxelGrid plate = digitize(
      [](const Vec3& p) {
        return std::max(std::abs(p[2] - 6.5) - 0.5, std::hypot(p[0] - 9, p[1] - 8) - 7.5);
      },
      18, 16, 13, solid);
  const VoxelGrid torus = digitize(
      [](const Vec3& p) {
        const double ring = std::hypot(p[0] - 13.2, p[1] - 12.7) - 8.5;
        return std::hypot(ring, p[2] - 6.4) - 3.6;
      },
      27, 26, 13, solid);
  for (const VoxelGrid* grid : {&ball, &plate, &torus}) {
    const Surface surface(*grid, ShellPolicy::shell26);
    for (NormalMethod method :
         {NormalMethod::cubed, NormalMethod::gaussian, NormalMethod::covariance, NormalMethod::pca})
      for (double radius : {3.54, 9.0, 40.0}) {
        std::vector<std::vector<Vec3>> by_way;
        const double worst =
            worst_between_summations(surface, {.method = method, .radius = radius, .threads = 2},
                                     {Summation::direct, Summation::fft, Summation::automatic}, &by_way);
        const auto& direct = by_way[0];
        const auto& fft = by_way[1];
        const auto& automatic = by_way[2];
        EXPECT_LT(worst, 1e-9) << normal_method_name(method) << " r " << radius;
        if (method == NormalMethod::covariance || method == NormalMethod::pca) {
          EXPECT_EQ(direct, fft) << normal_method_name(method) << " r " << radius;
          EXPECT_EQ(direct, automatic) << normal_method_name(method) << " r " << radius;
        }
      }
  }
}

// Where every ball holds the whole grid, `covariance`'s and `pca`'s moments are the field's
// global ones about each voxel (no FFT, so in any build): the same normals as the direct sums, and
// the sign from the outside within orientation_radius(r), not from the whole ball.
TEST(BallMomentSums, GlobalMomentsGiveTheDirectNormals) {
  const auto solid = [](int, int, int) { return std::uint8_t{1}; };
  const VoxelGrid shape = digitize(
      [](const Vec3& p) {
        const double ring = std::hypot(p[0] - 9.2, p[1] - 8.7) - 5.5;
        return std::hypot(ring, p[2] - 5.4) - 2.6;
      },
      19, 18, 11, solid);
  const Surface surface(shape, ShellPolicy::shell26);
  EXPECT_DOUBLE_EQ(detail::orientation_radius(40.0), detail::max_orientation_radius);
  EXPECT_DOUBLE_EQ(detail::orientation_radius(1.7), detail::min_orientation_radius);
  EXPECT_DOUBLE_EQ(detail::orientation_radius(3.54), 3.54);
  for (NormalMethod method : {NormalMethod::covariance, NormalMethod::pca}) {
    std::vector<std::vector<Vec3>> by_way;
    const double worst = worst_between_summations(surface, {.method = method, .radius = 40.0, .threads = 2},
                                                  {Summation::direct, Summation::automatic}, &by_way);
    EXPECT_EQ(worst, 0.0) << normal_method_name(method);
    EXPECT_EQ(by_way[0], by_way[1]) << normal_method_name(method);
  }
}

// `gaussian`'s grid path (three passes of one-dimensional sums) gives the first moments of the
// cell-by-cell sums within its rounding bound, on every voxel or a scattered few of them, on a
// grid narrower than the reach on some axes; and the normals of the direct path on whole
// shapes, at radii up to beyond the grid, on 1 and 2 threads; `automatic` too.
TEST(SeparableSums, GaussianByGridGivesTheDirectSumsAndNormals) {
  const auto solid = [](int, int, int) { return std::uint8_t{1}; };
  const VoxelGrid lumpy =
      digitize([](const Vec3& p) { return std::hypot(p[0] - 9.2, (p[1] - 5.1) * 1.4, p[2] - 6.4) - 4.9; }, 19,
               11, 14, solid);
  const Surface surface(lumpy, ShellPolicy::shell26);
  const double sigma = 3.1;
  const int reach = 9;  // beyond the grid's 11 cells along y
  std::vector<double> weights;
  for (int d = -reach; d <= reach; ++d) weights.push_back(std::exp(-d * d / (2 * sigma * sigma)));
  std::vector<std::array<int, 3>> some;
  for (std::size_t i = 0; i < surface.shell().size(); i += 7) some.push_back(surface.shell()[i]);
  const std::vector<std::array<int, 3>>* lists[] = {&surface.shell(), &some};
  for (const auto* voxels : lists)
    for (unsigned threads : {1u, 2u}) {
      const detail::SeparableFirstMoments sums(surface, weights, reach, *voxels, threads);
      EXPECT_GT(sums.noise(), 0.0);
      EXPECT_LT(sums.noise(), 1e-9);
      double worst = 0;
      for (std::size_t i = 0; i < voxels->size(); ++i) {
        const auto& v = (*voxels)[i];
        ASSERT_EQ(sums.slot(v[0], v[1], v[2]), static_cast<int>(i));
        double direct[3] = {0, 0, 0};
        for (int dz = -reach; dz <= reach; ++dz)
          for (int dy = -reach; dy <= reach; ++dy)
            for (int dx = -reach; dx <= reach; ++dx) {
              if (!detail::inside_cell(surface, v[0] + dx, v[1] + dy, v[2] + dz)) continue;
              const double w = weights[dx + reach] * weights[dy + reach] * weights[dz + reach];
              direct[0] += dx * w, direct[1] += dy * w, direct[2] += dz * w;
            }
        for (std::size_t a = 0; a < 3; ++a)
          worst = std::max(worst, std::abs(sums.first(static_cast<int>(i), a) - direct[a]));
      }
      EXPECT_LE(worst, sums.noise());
    }
  EXPECT_EQ(detail::SeparableFirstMoments(surface, weights, reach, some, 1).slot(-1, 0, 0), -1);

  const VoxelGrid plate = digitize(
      [](const Vec3& p) {
        return std::max(std::abs(p[2] - 6.5) - 0.5, std::hypot(p[0] - 9, p[1] - 8) - 7.5);
      },
      18, 16, 13, solid);
  const VoxelGrid ball =
      digitize([](const Vec3& p) { return std::hypot(p[0] - 11.3, p[1] - 10.6, p[2] - 9.8) - 8.4; }, 23, 22,
               21, solid);
  for (const VoxelGrid* grid : {&ball, &plate, &lumpy}) {
    const Surface s(*grid, ShellPolicy::shell26);
    for (double radius : {1.7, 3.54, 9.0, 40.0})
      for (unsigned threads : {1u, 2u}) {
        const double worst = worst_between_summations(
            s, {.method = NormalMethod::gaussian, .radius = radius, .threads = threads},
            {Summation::direct, Summation::grid, Summation::automatic});
        EXPECT_LT(worst, 1e-9) << "r " << radius << ", " << threads << " threads";
      }
  }
}

// KernelSums' sums equal the cell-by-cell sums within its rounding bound (noise()) and to 1e-4
// relative, for kernels of every parity, with the reach clipped to the grid on some axes.
TEST(KernelSums, SumsEqualTheCellByCellSumsWithinTheirBound) {
  if (!detail::KernelSums::available()) GTEST_SKIP() << "built without FFTW (VOXNORM_WITH_FFTW)";
  const VoxelGrid grid =
      digitize([](const Vec3& p) { return std::hypot(p[0] - 8.2, (p[1] - 6.1) * 1.3, p[2] - 5.4) - 5.2; }, 17,
               13, 11, [](int, int, int) { return std::uint8_t{1}; });
  const Surface surface(grid, ShellPolicy::shell26);
  const auto field =
      detail::cell_field(surface, [&](int x, int y, int z) { return surface.inside(x, y, z); });
  const std::array<int, 3> reach{9, 12, 10};  // y and z clipped to the grid (12 and 10 cells)
  std::vector<detail::SymmetricKernel> kernels(8);
  const int ox = reach[0] + 1, oy = reach[1] + 1, oz = reach[2] + 1;
  for (int pattern = 0; pattern < 8; ++pattern) {
    auto& k = kernels[static_cast<std::size_t>(pattern)];
    k.odd = {(pattern & 1) != 0, (pattern & 2) != 0, (pattern & 4) != 0};
    k.octant.resize(static_cast<std::size_t>(ox) * oy * oz);
    for (int dz = 0; dz < oz; ++dz)
      for (int dy = 0; dy < oy; ++dy)
        for (int dx = 0; dx < ox; ++dx)
          k.octant[static_cast<std::size_t>(dx + ox * (dy + oy * dz))] =
              (1 + pattern) / (1.0 + dx * dx + 2 * dy * dy + 3 * dz * dz);
  }
  const auto& voxels = surface.shell();
  const detail::KernelSums sums(surface, field, reach, kernels, voxels, 2);
  for (std::size_t k = 0; k < kernels.size(); ++k) {
    const auto& kernel = kernels[k];
    double worst = 0, scale = 0;
    for (const auto& v : voxels) {
      double direct = 0;
      for (int dz = -reach[2]; dz <= reach[2]; ++dz)
        for (int dy = -reach[1]; dy <= reach[1]; ++dy)
          for (int dx = -reach[0]; dx <= reach[0]; ++dx) {
            const int x = v[0] + dx, y = v[1] + dy, z = v[2] + dz;
            if (!detail::inside_cell(surface, x, y, z)) continue;
            const int d[3] = {dx, dy, dz};
            double sign = 1;
            for (int a = 0; a < 3; ++a)
              if (kernel.odd[static_cast<std::size_t>(a)]) sign *= (d[a] > 0) - (d[a] < 0);
            direct += sign * kernel.octant[static_cast<std::size_t>(std::abs(dx) +
                                                                    ox * (std::abs(dy) + oy * std::abs(dz)))];
          }
      const int slot = sums.slot(v[0], v[1], v[2]);
      ASSERT_GE(slot, 0);
      worst = std::max(worst, std::abs(sums.sum(slot, k) - direct));
      scale = std::max(scale, std::abs(direct));
    }
    EXPECT_LE(worst, sums.noise()) << "kernel " << k;
    EXPECT_LE(worst, 1e-4 * scale) << "kernel " << k;
  }
}

}  // namespace
}  // namespace voxnorm
