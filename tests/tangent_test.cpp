// The paper's tangent-plane method on shapes the tests digitize themselves.
#include <cmath>
#include <random>

#include "normals/estimators.hpp"
#if VOXNORM_HAVE_FFTW
#include "normals/fft_correlation.hpp"
#endif
#include "test_support.hpp"
#include "voxnorm/normals.hpp"
#include "voxnorm/shapes.hpp"

namespace voxnorm {
namespace {

double angle_deg(const Vec3& a, const Vec3& b) {
  const double d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const double na = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
  const double nb = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
  return std::acos(std::clamp(d / (na * nb), -1.0, 1.0)) * 180.0 / M_PI;
}

NormalOptions tangent(double radius = 3.54, unsigned threads = 0) {
  NormalOptions o;
  o.method = NormalMethod::tangent;
  o.radius = radius;
  o.threads = threads;
  return o;
}

VoxelGrid box_grid(int n, int lo, int hi) {
  return digitize(
      [&](const Vec3& p) {
        double d = -1e9;
        for (int k = 0; k < 3; ++k) d = std::max(d, std::max(lo - p[k], p[k] - hi));
        return d;
      },
      n, n, n, [](int, int, int) { return std::uint8_t{1}; });
}

TEST(Tangent, KernelIsCachedOverTheEuclideanBall) {
  const VoxelGrid grid = box_grid(8, 2, 6);
  const Surface surface(grid, ShellPolicy::shell26);
  // Ball sizes from normal-estimation.md §1.2: r 1.69 -> 18 cells, 3.54 -> 178, 5 -> 514.
  const struct {
    double radius;
    std::size_t side, ball;
  } cases[] = {{1.69, 3, 18}, {3.54, 7, 178}, {5.0, 11, 514}};
  for (const auto& c : cases) {
    const detail::TangentPlaneEstimator estimator(surface, c.radius);
    EXPECT_EQ(estimator.cache_cells(), c.side * c.side * c.side) << c.radius;
    EXPECT_EQ(estimator.ball_cells(), c.ball) << c.radius;
  }
}

// Paper construction on flat faces: the quarter sums lie in the face, their cross product is the
// axis; the ray count picks the outward side.
TEST(Tangent, CubeFaceInteriorsGetExactlyTheAxisNormal) {
  const int n = 30, lo = 5, hi = 25;
  const VoxelGrid grid = box_grid(n, lo, hi);
  const Surface surface(grid, ShellPolicy::shell26);
  const auto& shell = surface.shell();
  const std::vector<Vec3> normals = estimate_normals(surface, shell, tangent());
  int checked = 0;
  for (std::size_t i = 0; i < shell.size(); ++i) {
    const auto& p = shell[i];
    // Face voxels at least r + 1 from every edge of the face.
    for (int axis = 0; axis < 3; ++axis) {
      for (int side = 0; side < 2; ++side) {
        const int face = side ? hi - 1 : lo;
        if (p[axis] != face) continue;
        bool interior = true;
        for (int k = 0; k < 3; ++k)
          if (k != axis && (p[k] < lo + 5 || p[k] > hi - 6)) interior = false;
        if (!interior) continue;
        Vec3 expected{0, 0, 0};
        expected[axis] = side ? 1 : -1;
        EXPECT_EQ(normals[i], expected) << p[0] << "," << p[1] << "," << p[2];
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 6 * 50);
}

TEST(Tangent, AxisAlignedPlaneGetsTheAxisNormal) {
  // A thick slab filling the grid below z = 8: its top is a plane; the sides touch the grid edge.
  const VoxelGrid grid = digitize([](const Vec3& p) { return p[2] - 8; }, 24, 24, 16,
                                  [](int, int, int) { return std::uint8_t{3}; });
  const Surface surface(grid, ShellPolicy::face);
  std::vector<std::array<int, 3>> top;
  for (int y = 6; y < 18; ++y)
    for (int x = 6; x < 18; ++x) top.push_back({x, y, 7});
  for (const Vec3& n : estimate_normals(surface, top, tangent())) EXPECT_EQ(n, (Vec3{0, 0, 1}));
}

struct SphereStats {
  double mean, max;
  double flipped_fraction;
};

SphereStats sphere_errors(double radius, double r, unsigned seed, ShellPolicy policy) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> offset(0, 1);
  const int n = static_cast<int>(2 * radius) + 12;
  const Vec3 c{n / 2.0 + offset(rng), n / 2.0 + offset(rng), n / 2.0 + offset(rng)};
  const VoxelGrid grid =
      digitize([&](const Vec3& p) { return std::hypot(p[0] - c[0], p[1] - c[1], p[2] - c[2]) - radius; }, n,
               n, n, [](int, int, int) { return std::uint8_t{1}; });
  const Surface surface(grid, policy);
  const auto normals = estimate_normals(surface, surface.shell(), tangent(r));
  double sum = 0, worst = 0;
  std::size_t flips = 0;
  for (std::size_t i = 0; i < normals.size(); ++i) {
    const auto& p = surface.shell()[i];
    const Vec3 truth{p[0] + 0.5 - c[0], p[1] + 0.5 - c[1], p[2] + 0.5 - c[2]};
    const double e = angle_deg(normals[i], truth);
    sum += e;
    worst = std::max(worst, e);
    flips += e > 90;
  }
  return {sum / normals.size(), worst, double(flips) / normals.size()};
}

// normal-estimation.md §1.3.5: a faithful re-implementation lands at 11-19° mean on spheres at
// r = 3.54, with up to ~1 % flips. Far better would mean it is no longer the paper's method.
TEST(Tangent, SphereRadius16IsInThePapersBand) {
  for (unsigned seed : {1u, 2u, 3u}) {
    const SphereStats s = sphere_errors(16, 3.54, seed, ShellPolicy::face);
    EXPECT_GE(s.mean, 8.0) << "seed " << seed;
    EXPECT_LE(s.mean, 20.0) << "seed " << seed;
    EXPECT_LT(s.flipped_fraction, 0.02) << "seed " << seed;
    const SphereStats shell = sphere_errors(16, 3.54, seed, ShellPolicy::shell26);
    EXPECT_GE(shell.mean, 8.0) << "seed " << seed;
    EXPECT_LE(shell.mean, 25.0) << "seed " << seed;
    EXPECT_LT(shell.flipped_fraction, 0.02) << "seed " << seed;
    std::printf(
        "sphere R16 r3.54 seed %u: face shell mean %.2f° max %.1f° flips %.3f%%; 26-shell mean %.2f° flips "
        "%.3f%%\n",
        seed, s.mean, s.max, 100 * s.flipped_fraction, shell.mean, 100 * shell.flipped_fraction);
  }
}

TEST(Tangent, ResultDoesNotDependOnThreadCount) {
  std::mt19937 rng(7);
  const VoxelGrid grid =
      digitize([](const Vec3& p) { return std::hypot(p[0] - 20.3, p[1] - 19.6, (p[2] - 20.1) * 1.3) - 15; },
               40, 40, 40, [](int, int, int) { return std::uint8_t{1}; });
  const Surface surface(grid, ShellPolicy::shell26);
  const auto one = estimate_normals(surface, surface.shell(), tangent(3.54, 1));
  const auto two = estimate_normals(surface, surface.shell(), tangent(3.54, 2));
  const auto many = estimate_normals(surface, surface.shell(), tangent(3.54, 7));
  EXPECT_EQ(one, two);
  EXPECT_EQ(one, many);
}

TEST(Tangent, DegenerateNeighbourhoodsGetDocumentedUnitNormals) {
  // Isolated voxel: no direction exists; the documented choice is +z.
  VoxelGrid single(5, 5, 5);
  single.set(2, 2, 2, {1, 0});
  const Surface s1(single, ShellPolicy::shell26);
  EXPECT_EQ(estimate_normals(s1, s1.shell(), tangent())[0], (Vec3{0, 0, 1}));

  // Needle along x: the normal is perpendicular to it (away from its neighbours at the ends).
  VoxelGrid needle(20, 5, 5);
  for (int x = 2; x < 18; ++x) needle.set(x, 2, 2, {1, 0});
  const Surface s2(needle, ShellPolicy::shell26);
  const auto nn = estimate_normals(s2, s2.shell(), tangent());
  for (std::size_t i = 0; i < nn.size(); ++i) {
    EXPECT_NEAR(std::hypot(nn[i][0], nn[i][1], nn[i][2]), 1.0, 1e-9);
    const int x = s2.shell()[i][0];
    if (x > 5 && x < 14) {
      EXPECT_NEAR(nn[i][0], 0.0, 1e-9) << x;
    }
  }

  // One-voxel wall (plate in z): the plate normal, sign by the +z tie-break (both sides are open).
  VoxelGrid wall(20, 20, 5);
  for (int y = 2; y < 18; ++y)
    for (int x = 2; x < 18; ++x) wall.set(x, y, 2, {1, 0});
  const Surface s3(wall, ShellPolicy::shell26);
  const auto wn = estimate_normals(s3, s3.shell(), tangent());
  for (std::size_t i = 0; i < wn.size(); ++i) {
    const auto& p = s3.shell()[i];
    if (p[0] > 6 && p[0] < 13 && p[1] > 6 && p[1] < 13) {
      EXPECT_EQ(wn[i], (Vec3{0, 0, 1}));
    }
  }
}

}  // namespace
}  // namespace voxnorm

namespace voxnorm {
namespace {

// The table frame is the grid frame (vxl-format.md §6.4): recomputed normals must agree with the
// normals a real model with good normals ships with (vengi cc.vxl: mean cosine 0.97 against a
// crude estimate in that study).
TEST(TangentCorpus, AgreesWithTheShippedNormalsOfAWellNormalledModel) {
  VOXNORM_REQUIRE_SHARED("vxl");
  const auto path = shared_dir / "vengi_cc.vxl";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "vengi_cc.vxl not in the shared data";
  const Model original = read_vxl(test::read_bytes(path), path.string());
  Model recomputed = original;
  const NormalTable& table = *NormalTable::for_type(original.sections[0].normal_type);
  NormalOptions options;
  options.method = NormalMethod::tangent;
  recompute_section_normals(recomputed.sections[0], table, options, false);
  const Surface surface(original.sections[0].grid, ShellPolicy::face);
  double sum = 0;
  for (const auto& p : surface.shell()) {
    const Vec3 a = *table.direction(original.sections[0].grid.at(p[0], p[1], p[2]).normal);
    const Vec3 b = *table.direction(recomputed.sections[0].grid.at(p[0], p[1], p[2]).normal);
    sum += a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  }
  const double mean_cosine = sum / surface.shell().size();
  std::printf("vengi_cc: mean cosine between shipped and recomputed normals %.3f\n", mean_cosine);
  EXPECT_GT(mean_cosine, 0.8);
}

}  // namespace
}  // namespace voxnorm

// The tangent method's two ways of summing: per voxel (direct) and for the whole grid by FFT
// convolutions (needs FFTW). Shapes digitized here, radii from the default to beyond the grid.
namespace voxnorm {
namespace {

struct Shape {
  const char* name;
  VoxelGrid grid;
  bool degenerate = false;  // no plane through the neighbourhood (needles): the FFT path sums directly
};

std::vector<Shape> fft_shapes() {
  auto one = [](int, int, int) { return std::uint8_t{1}; };
  std::vector<Shape> shapes;
  shapes.push_back(
      {"sphere",
       digitize([](const Vec3& p) { return std::hypot(p[0] - 15.3, p[1] - 14.8, p[2] - 15.1) - 11; }, 31, 30,
                31, one)});
  shapes.push_back({"torus", digitize(
                                 [](const Vec3& p) {
                                   const double ring = std::hypot(p[0] - 18.2, p[1] - 17.6) - 11;
                                   return std::hypot(ring, p[2] - 8.4) - 4.5;
                                 },
                                 37, 36, 17, one)});
  return shapes;
}

constexpr double fft_radii[] = {3.54, 10, 60};  // 60: beyond every grid above

// Max |a − b| over the voxels and components of one quantity, and the largest |b| of it.
struct Error {
  double worst = 0, scale = 0;
  void add(double a, double b) {
    worst = std::max(worst, std::abs(a - b));
    scale = std::max(scale, std::abs(b));
  }
};

TEST(TangentSummation, FftSumsEqualDirectSums) {
  if (!detail::fft_available()) GTEST_SKIP() << "built without FFTW (VOXNORM_WITH_FFTW)";
  for (const Shape& shape : fft_shapes()) {
    const Surface surface(shape.grid, ShellPolicy::shell26);
    const auto& shell = surface.shell();
    for (double r : fft_radii) {
      const detail::TangentPlaneEstimator estimator(surface, r);
      std::vector<detail::TangentSums> direct(shell.size());
      std::vector<int> axes(shell.size());
      detail::Scratch scratch;
      for (std::size_t i = 0; i < shell.size(); ++i) {
        estimator.direct_sums(shell[i][0], shell[i][1], shell[i][2], -1, direct[i], scratch);
        axes[i] = detail::tangent_normal_axis(direct[i].variation);
      }
      // Quarters for the direct path's normal axes. The FFT path gives NE − SE and SW − SE (the
      // differences the normal is made of), stored as NE and SW.
      const auto fft = estimator.fft_sums(shell, axes, 2);
      ASSERT_EQ(fft.size(), shell.size());
      Error variation, north_east, south_west;
      for (std::size_t i = 0; i < shell.size(); ++i) {
        const auto& q = direct[i].quarters;
        for (int a = 0; a < 3; ++a) {
          variation.add(fft[i].variation[a], direct[i].variation[a]);
          north_east.add(fft[i].quarters[3][a], q[3][a] - q[2][a]);
          south_west.add(fft[i].quarters[0][a], q[0][a] - q[2][a]);
        }
      }
      // 1e-4 relative to the largest magnitude of the quantity over the voxels (the FFT's errors
      // are absolute, alike for every voxel); and within the bound the FFT path's decisions use.
      for (const auto& [name, e] :
           {std::pair{"variation", variation}, {"NE - SE", north_east}, {"SW - SE", south_west}}) {
        EXPECT_GT(e.scale, 0) << shape.name << " r " << r << " " << name;
        EXPECT_LE(e.worst, 1e-4 * e.scale) << shape.name << " r " << r << " " << name;
        EXPECT_LE(e.worst, estimator.fft_noise()) << shape.name << " r " << r << " " << name;
      }
      std::printf(
          "%s r %.2f: max |fft - direct| variation %.2g (of %.3g), NE-SE %.2g, SW-SE %.2g; bound %.2g\n",
          shape.name, r, variation.worst, variation.scale, north_east.worst, south_west.worst,
          estimator.fft_noise());
    }
  }
}

NormalOptions tangent_by(Summation summation, double radius, unsigned threads = 2) {
  NormalOptions o = tangent(radius, threads);
  o.summation = summation;
  return o;
}

TEST(TangentSummation, FftNormalsEqualDirectNormals) {
  if (!detail::fft_available()) GTEST_SKIP() << "built without FFTW (VOXNORM_WITH_FFTW)";
  std::vector<Shape> shapes = fft_shapes();
  const ExampleModel example = make_example_model();
  for (const Section& s : example.model.sections) shapes.push_back({"example section", s.grid});
  // Degenerate neighbourhoods: on a needle the first cross product vanishes.
  VoxelGrid needle(20, 5, 5), wall(20, 20, 5);
  for (int x = 2; x < 18; ++x) needle.set(x, 2, 2, {1, 0});
  for (int y = 2; y < 18; ++y)
    for (int x = 2; x < 18; ++x) wall.set(x, y, 2, {1, 0});
  shapes.push_back({"needle", needle, true});
  shapes.push_back({"one-voxel wall", wall});
  const NormalTable& table = NormalTable::red_alert_2();
  for (const Shape& shape : shapes) {
    const Surface surface(shape.grid, ShellPolicy::shell26);
    const auto& shell = surface.shell();
    for (double r : fft_radii) {
      const auto direct = estimate_normals(surface, shell, tangent_by(Summation::direct, r));
      const auto fft = estimate_normals(surface, shell, tangent_by(Summation::fft, r));
      ASSERT_EQ(direct.size(), fft.size());
      std::size_t disagree = 0;
      for (std::size_t i = 0; i < shell.size(); ++i)
        if (!(angle_deg(direct[i], fft[i]) < 1e-3) && table.nearest(direct[i]) != table.nearest(fft[i]))
          ++disagree;
      EXPECT_EQ(disagree, 0u) << shape.name << " r " << r;
      // The FFT path's result does not depend on the thread count either.
      EXPECT_EQ(fft, estimate_normals(surface, shell, tangent_by(Summation::fft, r, 1)))
          << shape.name << " r " << r;
      EXPECT_EQ(fft, estimate_normals(surface, shell, tangent_by(Summation::fft, r, 5)))
          << shape.name << " r " << r;

      const detail::TangentPlaneEstimator estimator(surface, r, Summation::fft, shell, 2);
      detail::Scratch scratch;
      for (const auto& p : shell) estimator.normal_at(p[0], p[1], p[2], scratch);
      std::printf(
          "%s r %.2f: %zu voxels, %zu summed directly by the FFT path (decisions within its rounding)\n",
          shape.name, r, shell.size(), estimator.direct_fallbacks());
      if (!shape.degenerate) {
        EXPECT_LT(estimator.direct_fallbacks(), shell.size() / 10) << shape.name << " r " << r;
      }
    }
  }
}

TEST(TangentSummation, AutomaticSumsDirectlyAtSmallRadiiAndByFftAtLargeOnes) {
  const VoxelGrid grid = fft_shapes()[0].grid;
  const Surface surface(grid, ShellPolicy::shell26);
  const auto& shell = surface.shell();
  using detail::TangentPlaneEstimator;
  EXPECT_EQ(TangentPlaneEstimator(surface, 3.54, Summation::automatic, shell, 2).strategy(),
            Summation::direct);
  EXPECT_EQ(TangentPlaneEstimator(surface, 60, Summation::direct, shell, 2).strategy(), Summation::direct);
  // Only the voxels asked for are summed: a handful costs less directly, whatever the radius.
  EXPECT_EQ(TangentPlaneEstimator(surface, 60, Summation::automatic, std::span(shell).first(5), 2).strategy(),
            Summation::direct);
  const Summation large = detail::fft_available() ? Summation::fft : Summation::direct;
  EXPECT_EQ(TangentPlaneEstimator(surface, 60, Summation::automatic, shell, 2).strategy(), large);
  EXPECT_EQ(TangentPlaneEstimator(surface, 3.54, Summation::fft, shell, 2).strategy(), large);
  EXPECT_EQ(summation_available(Summation::fft), detail::fft_available());
}

#if VOXNORM_HAVE_FFTW
// A kernel of one parity on every axis, its spectrum from the octant's cosine and sine sums
// (set_symmetric), correlates as the whole kernel's transform does (set_row, transform), and both
// equal the correlation summed cell by cell; every parity, padded sizes odd and even; and images
// of it with reflected and conjugate terms as well.
TEST(FieldCorrelator, ASymmetricKernelFromItsOctantCorrelatesAsItsWholeTransform) {
  using detail::FieldCorrelator;
  using Parity = FieldCorrelator::Work::Parity;
  std::mt19937 random(11);
  std::uniform_real_distribution<double> unit(0, 1);
  const std::array<std::array<int, 3>, 2> cases[] = {
      {{{9, 7, 6}, {3, 3, 3}}}, {{{12, 5, 11}, {11, 4, 10}}}, {{{8, 9, 10}, {2, 8, 1}}}};
  bool odd_size = false;
  for (const auto& [n, reach] : cases) {
    std::vector<double> field(static_cast<std::size_t>(n[0]) * n[1] * n[2]);
    for (double& f : field) f = unit(random) < 0.3 ? 1 : 0;
    const FieldCorrelator correlator(n, reach, field, 2);
    for (int a = 0; a < 3; ++a) odd_size |= correlator.padded()[a] % 2 == 1;
    const int ox = reach[0] + 1, oy = reach[1] + 1, oz = reach[2] + 1;
    for (int pattern = 0; pattern < 8; ++pattern) {
      const std::array<Parity, 3> parity{pattern & 1 ? Parity::odd : Parity::even,
                                         pattern & 2 ? Parity::odd : Parity::even,
                                         pattern & 4 ? Parity::odd : Parity::even};
      std::vector<double> m(static_cast<std::size_t>(ox) * oy * oz);
      for (double& v : m) v = unit(random);
      auto sign = [&](int axis, int d) { return parity[axis] == Parity::odd ? (d > 0) - (d < 0) : 1; };
      auto kernel = [&](int dx, int dy, int dz) {
        return sign(0, dx) * sign(1, dy) * sign(2, dz) *
               m[static_cast<std::size_t>(std::abs(dx) + ox * (std::abs(dy) + oy * std::abs(dz)))];
      };
      FieldCorrelator::Work whole(correlator), symmetric(correlator);
      whole.clear();
      for (int dz = -reach[2]; dz <= reach[2]; ++dz)
        for (int dy = -reach[1]; dy <= reach[1]; ++dy) {
          // set_row's rows: m·(row sign) for dx ≥ 0 and ·(−1 on an odd x) for dx < 0; its dx = 0
          // takes the "negative" factor, so on an odd x that cell is given as 0.
          std::vector<double> row(m.begin() + ox * (std::abs(dy) + oy * std::abs(dz)),
                                  m.begin() + ox * (std::abs(dy) + oy * std::abs(dz)) + ox);
          if (parity[0] == Parity::odd) row[0] = 0;
          const double s = sign(1, dy) * sign(2, dz);
          whole.set_row(dy, dz, row.data(), ox, parity[0] == Parity::odd ? -s : s, s);
        }
      whole.transform();
      whole.correlate({});
      symmetric.set_symmetric(parity, m.data());
      symmetric.correlate({});
      for (int z = 0; z < n[2]; ++z)
        for (int y = 0; y < n[1]; ++y)
          for (int x = 0; x < n[0]; ++x) {
            double sum = 0;  // Σ_p field(p)·k(p − c)
            for (int dz = -reach[2]; dz <= reach[2]; ++dz)
              for (int dy = -reach[1]; dy <= reach[1]; ++dy)
                for (int dx = -reach[0]; dx <= reach[0]; ++dx) {
                  const int px = x + dx, py = y + dy, pz = z + dz;
                  if (px < 0 || py < 0 || pz < 0 || px >= n[0] || py >= n[1] || pz >= n[2]) continue;
                  sum += field[static_cast<std::size_t>(px + n[0] * (py + n[1] * pz))] * kernel(dx, dy, dz);
                }
            ASSERT_NEAR(symmetric.at(x, y, z), whole.at(x, y, z), 1e-12 * (1 + std::abs(sum)))
                << "parity " << pattern << " at " << x << " " << y << " " << z;
            ASSERT_NEAR(symmetric.at(x, y, z), sum, 1e-10 * (1 + std::abs(sum)))
                << "parity " << pattern << " at " << x << " " << y << " " << z;
          }
      // Images with reflected and conjugate terms: the octant's spectrum is then written out.
      for (int reflect : {1, 2}) {
        const FieldCorrelator::Work::Image image{0.5, -1.5, 0.7, 0.25, reflect};
        whole.correlate(image);
        symmetric.correlate(image);
        for (int z = 0; z < n[2]; ++z)
          for (int y = 0; y < n[1]; ++y)
            for (int x = 0; x < n[0]; ++x)
              ASSERT_NEAR(symmetric.at(x, y, z), whole.at(x, y, z), 1e-12 * (1 + std::abs(whole.at(x, y, z))))
                  << "parity " << pattern << " reflect " << reflect << " at " << x << " " << y << " " << z;
      }
    }
  }
  EXPECT_TRUE(odd_size);
}
#endif

}  // namespace
}  // namespace voxnorm
