// Accuracy of the estimators on the evaluation's ground-truth shapes (fast subset). The bounds
// are the required column of the accuracy issue where `default` meets it today, and the measured
// anchors of normal-estimation.md §4 for the others; they guard against regressions.
#include <algorithm>
#include <cmath>
#include <map>
#include <random>

#include "test_support.hpp"
#include "voxnorm/evaluation.hpp"

namespace voxnorm {
namespace {

const std::vector<TruthShape>& shapes() {
  static const std::vector<TruthShape> fast = standard_shapes(true);
  return fast;
}

ErrorStats stats_for(NormalMethod method, const std::string& name, const NormalTable* table = nullptr,
                     double radius = NormalOptions{}.radius) {
  for (const TruthShape& s : shapes()) {
    if (s.name != name) continue;
    NormalOptions o;
    o.method = method;
    o.radius = radius;
    const ErrorStats st = error_stats(shape_errors(s, o, table));
    std::printf("%-10s %-16s mean %6.2f  p95 %6.2f  max %6.2f  flips %zu of %zu\n",
                normal_method_name(method), name.c_str(), st.mean, st.p95, st.max, st.flips, st.count);
    return st;
  }
  ADD_FAILURE() << "no shape " << name;
  return {};
}

TEST(Estimators, EveryMethodIsSelectableByName) {
  for (NormalMethod m : all_normal_methods()) EXPECT_EQ(parse_normal_method(normal_method_name(m)), m);
  EXPECT_EQ(parse_normal_method("default"), NormalMethod::best);
  EXPECT_FALSE(parse_normal_method("nope").has_value());
  EXPECT_EQ(NormalOptions{}.method, NormalMethod::best);
}

TEST(Estimators, DefaultOnSmoothShapes) {
  const ErrorStats sphere = stats_for(NormalMethod::best, "sphere R10");
  EXPECT_LE(sphere.mean, 1.5);
  EXPECT_LE(sphere.p95, 4.0);
  EXPECT_EQ(sphere.flips, 0u);
  const ErrorStats thin_torus = stats_for(NormalMethod::best, "torus a4");
  EXPECT_LE(thin_torus.mean, 3.0);
  EXPECT_EQ(thin_torus.flips, 0u);
  EXPECT_LE(stats_for(NormalMethod::best, "torus a6").mean, 2.0);
  // The smallest ellipsoid's tips curve with radius 2.8, and its curvature changes fast: 2.6°
  // before the lean along the curvature's gradient was taken off (FeatureSmoothing), 1.5° since.
  EXPECT_LE(stats_for(NormalMethod::best, "ellipsoid 14").mean, 2.0);
  const ErrorStats bowl = stats_for(NormalMethod::best, "bowl t3");
  EXPECT_LE(bowl.mean, 3.0);
  EXPECT_EQ(bowl.flips, 0u);
}

// Just above the default radius `default` keeps its accuracy: until the Gaussian weight reached
// σ = 3 (radii below 6), boxes took over from σ = 2 and the lean went uncorrected there, so at
// r = 5 these measured 2.76°, 2.90° and 2.17° (1.75°, 2.33° and 1.58° since).
TEST(Estimators, DefaultKeepsItsAccuracyJustAboveTheDefaultRadius) {
  EXPECT_LE(stats_for(NormalMethod::best, "ellipsoid 14", nullptr, 5.0).mean, 2.0);
  EXPECT_LE(stats_for(NormalMethod::best, "superellipsoid p4 12x10x8", nullptr, 5.0).mean, 2.6);
  EXPECT_LE(stats_for(NormalMethod::best, "torus a6", nullptr, 5.0).mean, 2.0);
}

// At the TS preset radius (1.7) the orientation ball still holds the 26 neighbours: a voxel
// exposed only at a corner once got an arbitrary sign there (about 6 % of a sphere's voxels
// flipped with `default`, more with the plane fits).
TEST(Estimators, NoFlipsAtTheTsPresetRadius) {
  for (const char* shape : {"sphere R10", "torus a4", "bowl t3"}) {
    SCOPED_TRACE(shape);
    const ErrorStats best = stats_for(NormalMethod::best, shape, nullptr, 1.7);
    EXPECT_EQ(best.flips, 0u);
    EXPECT_LE(best.mean, 5.0);
  }
  EXPECT_EQ(stats_for(NormalMethod::pca, "sphere R10", nullptr, 1.7).flips, 0u);
  // There the finest scales once were σ 0.6 and 0.42, which weigh little but the 26 neighbours:
  // in a wall 2 voxels thick their first moment is next to nothing, and their covariance, though
  // with no clear thin direction, holds the wall's plane. Session 21's rule for acute edges
  // (MomentScale::normal_from) takes the moment there; with those scales this slab measured 0.68°
  // (3.26° with the rule as it is and no floor on the scales), 0.12° with the floor.
  NormalOptions ts;
  ts.radius = 1.7;
  for (const TruthShape& s : standard_shapes(false)) {
    if (s.name != "slab t2") continue;
    const ErrorStats slab = error_stats(shape_errors(s, ts));
    std::printf("default on slab t2 at r = 1.7: mean %.2f\n", slab.mean);
    EXPECT_LE(slab.mean, 0.3);
    return;
  }
  FAIL() << "no slab t2";
}

// At the TS preset radius the finer scales would be σ 0.6 and 0.42, which see little beyond the
// face neighbours; since session 21 they go no finer than 0.7 (MultiScaleEstimator::min_sigma).
// Before, the 1-voxel plate's rim voxels took the rim's direction (14.4° mean over the plate,
// 0.6° since) and these rods flipped 12 voxels (none since). The extra set's cylinders and cones
// flipped 35 rim voxels; 17 with the floor while the rule for acute edges still left out the
// scales where the moment has no share, 3 since.
TEST(Estimators, TheTsPresetTakesThePlateNormalAndFlipsNoRod) {
  const ErrorStats plate = stats_for(NormalMethod::best, "plate 24x24x1", nullptr, 1.7);
  EXPECT_LE(plate.mean, 1.0);
  std::vector<TruthShape> rods;
  for (TruthShape& s : extra_shapes(false))
    if (s.family == "rod") rods.push_back(std::move(s));
  ASSERT_EQ(rods.size(), 4u);
  const NormalMethod best[] = {NormalMethod::best};
  const std::vector<EvaluationRow> rows = evaluate(rods, best, 1.7);
  ASSERT_EQ(rows.size(), 1u);
  std::printf("default on the extra rods at r = 1.7: mean %.2f, flips %zu\n", rows[0].raw.mean,
              rows[0].raw.flips);
  EXPECT_EQ(rows[0].raw.flips, 0u);
  std::vector<TruthShape> rims;
  for (TruthShape& s : extra_shapes(false))
    if (s.family == "cylinder" || s.family == "cone") rims.push_back(std::move(s));
  std::size_t flips = 0;
  for (const EvaluationRow& r : evaluate(rims, best, 1.7)) flips += r.raw.flips;
  std::printf("default on the extra cylinders and cones at r = 1.7: %zu flips\n", flips);
  EXPECT_LE(flips, 3u);
}

// Beyond the default radius the orientation ball reaches across a bowl's wall: a voxel that
// touches the air inside the bowl only at a corner once took the outer side (here 1 to 16
// flips with the plane fits at r = 5 and 8; one in eval's whole bowl set with `default`).
TEST(Estimators, NoFlipsOnThickWallsAtLargeRadii) {
  for (double radius : {5.0, 8.0})
    for (NormalMethod method : {NormalMethod::best, NormalMethod::covariance, NormalMethod::pca}) {
      SCOPED_TRACE(radius);
      EXPECT_EQ(stats_for(method, "bowl t3", nullptr, radius).flips, 0u);
    }
}

// The accuracy issue's required column for `default`, on the whole standard shape set (a few
// seconds: `default` only), per family as `voxnorm eval` reports it.
TEST(Estimators, DefaultMeetsTheRequiredColumnOnEveryFamily) {
  const NormalMethod best[] = {NormalMethod::best};
  const std::vector<EvaluationRow> rows = evaluate(standard_shapes(false), best, 3.54);
  std::map<std::string, EvaluationRow> by_family;
  for (const EvaluationRow& r : rows) by_family[r.family] = r;
  for (const char* smooth : {"sphere", "torus", "ellipsoid"}) {
    SCOPED_TRACE(smooth);
    ASSERT_TRUE(by_family.count(smooth));
    EXPECT_LE(by_family[smooth].raw.mean, 1.5);
    EXPECT_LE(by_family[smooth].raw.p95, 4.0);
  }
  for (const auto& [family, r] : by_family) {
    SCOPED_TRACE(family);
    EXPECT_EQ(r.raw.flips, 0u);
    if (family == "cube-edge") continue;  // sharp edges have no target (reported apart)
    // Superellipsoids were at the 0.3° on RA2 until session 20 (0.2997 in session 19, 0.302
    // before, 0.33 until session 16), 0.280 since its wide fit of the curvature's gradient
    // (WideCurvatureFit); on other placements they still miss it once (0.334 at --seed 3).
    EXPECT_LE(r.ra2.mean - r.ra2_floor, 0.3);
    EXPECT_LE(r.ts.mean - r.ts_floor, 0.3);
  }
  // Since session 19 the lean fit reads the curvature off the smoothed normals, not the first
  // estimates, whose noise it amplified (spheres 0.78° before, 0.72° since).
  EXPECT_LE(by_family["sphere"].raw.mean, 0.75);
  // Since session 20 the gradient of the curvature comes, where a ball of 8 or 6 is one face,
  // from a cubic fitted to the normals over it (WideCurvatureFit): spheres 0.724 → 0.689°,
  // superellipsoids 1.531 → 1.467°. Guarded between.
  EXPECT_LE(by_family["sphere"].raw.mean, 0.71);
  EXPECT_LE(by_family["superellipsoid"].raw.mean, 1.5);
  // The other smooth shapes.
  for (const char* family : {"capsule", "superellipsoid", "slab"})
    ASSERT_TRUE(by_family.count(family)) << family;
  EXPECT_LE(by_family["capsule"].raw.mean, 1.5);
  EXPECT_LE(by_family["slab"].raw.mean, 1.5);
  EXPECT_LE(by_family["superellipsoid"].raw.mean, 1.9);
  // Since session 16 the lean fit takes the curvature from the normals where it can
  // (FeatureSmoothing::normals_curvature): spheres 0.97° → 0.91°, ellipsoids 1.30° → 1.24°,
  // superellipsoids 1.67° → 1.57°; then the near-axis refit (plane_refit.hpp): 0.78°, 1.16°,
  // 1.54°. Guarded between the first two.
  EXPECT_LE(by_family["sphere"].raw.mean, 0.94);
  EXPECT_LE(by_family["ellipsoid"].raw.mean, 1.27);
  EXPECT_LE(by_family["superellipsoid"].raw.mean, 1.62);
  EXPECT_LE(by_family["bowl"].raw.mean, 3.0);
  EXPECT_LE(by_family["plate"].raw.max, 1.0);
  EXPECT_EQ(by_family["cube-face"].raw.max, 0.0);
  EXPECT_LE(by_family["cube-corner"].raw.max, 2.0);
  // Since session 23 the finest scale is kept where the largest is off it by more than twice its
  // allowance, even though the scale between agreed (MultiScaleEstimator::finish): cube
  // edges 0.517 → 0.116°, bowls 1.504 → 1.498°. Guarded between on the edges.
  EXPECT_LE(by_family["cube-edge"].raw.mean, 0.3);
}

// Where the air a voxel touches lies on both sides of the plane or in it (thin parts, rims,
// blade edges), `default` takes the plane's side from the first moment (MomentScale::normal_from).
// When the whole orientation ball's outside cells decided there, rotor measured 55 flips (39
// since, 41 from session 13's smoothing of the voxels where the finest scale is kept; cow 30 → 28). On the
// shared meshes, when they are there.
TEST(Estimators, DefaultSidesOfThinPartsOnTheSharedRotor) {
  VOXNORM_REQUIRE_SHARED("meshes");
  const std::filesystem::path rotor = shared_dir / "rotor.off";
  if (!std::filesystem::exists(rotor)) GTEST_SKIP() << "rotor.off not in the shared meshes";
  const NormalMethod best[] = {NormalMethod::best};
  const std::vector<EvaluationRow> rows = evaluate({voxelize_mesh(read_off(rotor), 64, "rotor")}, best, 3.54);
  ASSERT_EQ(rows.size(), 1u);
  std::printf("default on rotor: mean %.2f, flips %zu\n", rows[0].raw.mean, rows[0].raw.flips);
  EXPECT_LE(rows[0].raw.flips, 45u);
}

// Where the finest scale's normal is kept (the next scale disagrees with it: edges, corners, thin
// parts), it is the noisiest of the three and is smoothed. Until session 13 it was left as it was,
// as if every scale had agreed: on this 2-voxel slab, placed by another seed than the standard
// one, `default` measured 2.95° mean and 17.8° p95 (1.57° and 5.6° since).
TEST(Estimators, DefaultSmoothsWhereTheFinestScaleIsKept) {
  const NormalMethod best[] = {NormalMethod::best};
  for (const TruthShape& s : standard_shapes(false, 1)) {
    if (s.name != "slab t2") continue;
    const std::vector<EvaluationRow> rows = evaluate({s}, best, 3.54);
    ASSERT_EQ(rows.size(), 1u);
    std::printf("default on slab t2 (seed 1): mean %.2f, p95 %.2f\n", rows[0].raw.mean, rows[0].raw.p95);
    EXPECT_LE(rows[0].raw.mean, 2.0);
    EXPECT_LE(rows[0].raw.p95, 8.0);
    return;
  }
  FAIL() << "no slab t2";
}

// A voxel whose face-adjacent air all lies behind its normal is exposed the other way: `default`
// turns such a normal round. On the 2-voxel bowls of other placements than the standard one, the
// apex voxels where the digitized wall steps by a cell were flipped (2, 1, 4 and 4 flips with
// these seeds before session 13).
TEST(Estimators, DefaultFacesTheAirItTouches) {
  const NormalMethod best[] = {NormalMethod::best};
  for (const std::uint32_t seed : {1u, 4u, 6u, 7u})
    for (const TruthShape& s : standard_shapes(false, seed)) {
      if (s.name != "bowl t2") continue;
      const std::vector<EvaluationRow> rows = evaluate({s}, best, 3.54);
      ASSERT_EQ(rows.size(), 1u);
      EXPECT_EQ(rows[0].raw.flips, 0u) << "seed " << seed;
    }
}

// At an acute edge the covariance of a voxel's neighbourhood has no thin direction, and its axis
// runs across the wedge, from one face toward the other, about 90° from the first moment: not
// the plane of a thin part. Until session 21 `default` blended it in there, and took it alone
// where it fell on the far side of the moment: on the extra set's cones at these placements, 10
// rim voxels up to 112° from the nearest face (`cubed` and `gaussian` have none). Since, the
// first moment alone where the axis is so placed (MomentScale::normal_from): one is left, at 95°,
// where the finest scale's covariance is all but isotropic (smallest ÷ middle 0.93) and its axis
// happens to lie 55° from the moment. Taking the moment wherever that ratio is above 0.9 removed
// it but cost the slabs 0.10 → 0.12° and the held-out meshes' RA2 excess 0.007–0.024.
TEST(Estimators, DefaultTakesNoAxisAcrossAnAcuteEdge) {
  std::vector<TruthShape> cones;
  for (const std::uint32_t seed : {1u, 2u, 3u, 4u})
    for (TruthShape& s : extra_shapes(false, seed))
      if (s.family == "cone") cones.push_back(std::move(s));
  ASSERT_EQ(cones.size(), 8u);
  const NormalMethod best[] = {NormalMethod::best};
  const std::vector<EvaluationRow> rows = evaluate(cones, best, 3.54);
  ASSERT_EQ(rows.size(), 1u);
  std::printf("default on 8 cones: mean %.2f, max %.1f, flips %zu\n", rows[0].raw.mean, rows[0].raw.max,
              rows[0].raw.flips);
  EXPECT_LE(rows[0].raw.flips, 1u);
}

// Families the accuracy issue does not list and nothing was tuned on (`voxnorm eval --extra`):
// `default` is the most accurate method on the rounded box, the cylinder and the cone of the fast
// set (2.16°, 5.54°, 5.17° in session 21, the next best 5.18°, 8.05°, 6.35°), with no flips.
// On the rod of radius 2.5 `gaussian` is ahead (4.35° against 4.51°; README, Accuracy).
TEST(Estimators, DefaultLeadsOnTheExtraFamilies) {
  std::vector<NormalMethod> methods(all_normal_methods().begin(), all_normal_methods().end());
  const std::vector<EvaluationRow> rows = evaluate(extra_shapes(true), methods, 3.54);
  std::map<std::string, std::map<std::string, ErrorStats>> by;
  for (const EvaluationRow& r : rows) by[r.family][r.method] = r.raw;
  for (const char* family : {"rounded-box", "cylinder", "cone", "rod", "prism", "chamfered-box"}) {
    SCOPED_TRACE(family);
    ASSERT_TRUE(by.count(family));
    const ErrorStats& best = by[family]["default"];
    std::printf("default on the extra %s: mean %.2f, flips %zu\n", family, best.mean, best.flips);
    EXPECT_EQ(best.flips, 0u);
    if (std::string(family) == "rod") {
      EXPECT_LE(best.mean, 5.0);
      continue;
    }
    // The fast set's chamfered box: `default` 10.15°, `cubed` 10.19° (session 22), too close for
    // a ranking to test; a bound instead. Next to its 45° edges every method blurs the faces.
    if (std::string(family) == "chamfered-box") {
      EXPECT_LE(best.mean, 10.5);
      continue;
    }
    for (const auto& [method, st] : by[family]) {
      if (method != "default") {
        EXPECT_LT(best.mean, st.mean) << method;
      }
    }
  }
}

// A plane a few degrees off an axis is digitized as terraces longer than any moment scale
// (about 1/tan θ cells), and until session 14 `default` banded with them: on the central 40 × 40
// of this box's top, 3.92° mean at θ = 2°, 4.57° at 6° and 2.59° at 9° (every other method
// alike). The top's voxels now take the digital plane through the face (plane_refit.hpp):
// 0.31°, 0.05° and 0.02° in session 14; closer still to an axis the flatness test turned down
// most samples until session 15, when its early test took the digital planes' own curvature into
// account: at θ = 1° 0.56° mean with voxels 12.8° off then (0.40°, worst 1.25° now), at 3° 0.30°
// with voxels 10.6° off (0.11°, worst 3.27°), at 2° 0.22° (worst 0.34°). Asked for only those
// voxels, `default` gives the normals it gives them among the whole shell, and the same on any
// number of threads.
TEST(Estimators, DefaultTakesTheDigitalPlaneOfANearAxisFace) {
  for (const double tilt : {1.0, 2.0, 3.0, 6.0, 9.0}) {
    SCOPED_TRACE(tilt);
    const double a = tilt * M_PI / 180, b = 1.3 * M_PI / 180;
    Vec3 n{std::sin(a), std::sin(b), std::cos(a) * std::cos(b)};
    const double length = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    n = {n[0] / length, n[1] / length, n[2] / length};
    const VoxelGrid grid = digitize(
        [&](const Vec3& p) {
          const double top = (p[0] - 32) * n[0] + (p[1] - 32) * n[1] + (p[2] - 20) * n[2];
          return std::max({top, 2 - p[2], p[0] - 62, 2 - p[0], p[1] - 62, 2 - p[1]});
        },
        64, 64, 40, [](int, int, int) { return std::uint8_t{1}; });
    const Surface surface(grid, ShellPolicy::shell26);
    std::vector<std::array<int, 3>> top;
    std::vector<std::size_t> where;
    for (std::size_t i = 0; i < surface.shell().size(); ++i) {
      const auto& p = surface.shell()[i];
      if (p[0] >= 12 && p[0] < 52 && p[1] >= 12 && p[1] < 52 && p[2] > 8)
        top.push_back(p), where.push_back(i);
    }
    ASSERT_GT(top.size(), 1500u);
    const std::vector<Vec3> asked = estimate_normals(surface, top, NormalOptions{});
    const std::vector<Vec3> all = estimate_normals(surface, surface.shell(), NormalOptions{});
    for (const unsigned threads : {1u, 3u}) {  // the samples' planes are found on all threads
      NormalOptions options;
      options.threads = threads;
      EXPECT_TRUE(estimate_normals(surface, surface.shell(), options) == all) << threads << " threads";
    }
    double sum = 0, worst = 0;
    for (std::size_t k = 0; k < top.size(); ++k) {
      const double error = angle_degrees(asked[k], n);
      sum += error, worst = std::max(worst, error);
      EXPECT_EQ(asked[k], all[where[k]]);
    }
    std::printf("default on a top tilted %.0f°: mean %.2f, max %.2f\n", tilt, sum / top.size(), worst);
    EXPECT_LE(sum / top.size(), 0.45);
    EXPECT_LE(worst, 3.5);
  }
}

// A large sphere is close to flat over the plane refit's balls, and its faces pass the slab
// test: there the quadric's curvature keeps the refit away (plane_refit.hpp). Without that check
// this cap measured 1.02° mean (0.80° without the refit, 0.84° with it and the check).
TEST(Estimators, DefaultKeepsLargeSpheresRound) {
  const double radius = 100, c = 103.31;
  const VoxelGrid grid =
      digitize([&](const Vec3& p) { return std::hypot(p[0] - c, p[1] - c + 0.17, p[2] - c - 0.23) - radius; },
               206, 206, 206, [](int, int, int) { return std::uint8_t{1}; });
  const Surface surface(grid, ShellPolicy::shell26);
  std::vector<std::array<int, 3>> cap;
  for (const auto& p : surface.shell())
    if (p[2] > c + radius / 2) cap.push_back(p);
  const std::vector<Vec3> normals = estimate_normals(surface, cap, NormalOptions{});
  double sum = 0;
  for (std::size_t i = 0; i < cap.size(); ++i) {
    const Vec3 d{cap[i][0] + 0.5 - c, cap[i][1] + 0.5 - c + 0.17, cap[i][2] + 0.5 - c - 0.23};
    const double length = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    sum += angle_degrees(normals[i], {d[0] / length, d[1] / length, d[2] / length});
  }
  std::printf("default on a cap of a sphere of radius 100: mean %.2f over %zu voxels\n", sum / cap.size(),
              cap.size());
  EXPECT_LE(sum / cap.size(), 0.9);
}

// A large surface curved gently close to an axis bands with its terraces as a near-axis plane
// does, but over the plane refit's balls it is not flat enough for the 0.7° budget. Where the
// plane is still much nearer the surface than the voxels' normals are, it is taken
// (plane_refit.hpp): caps of spheres about 3° off an axis, radius 300 and 600, measured 3.67° and
// 2.89° at the start of session 15, 0.87° and 0.59° since.
TEST(Estimators, DefaultTakesPlanesOnLargeNearAxisCurves) {
  for (const double radius : {300.0, 600.0}) {
    SCOPED_TRACE(radius);
    const int n = 96;
    const Vec3 c{n / 2 + 0.31 - radius * 0.05, n / 2 - 0.17 + radius * 0.03, 30 - radius};
    const VoxelGrid grid = digitize(
        [&](const Vec3& p) {
          return std::max({std::hypot(p[0] - c[0], p[1] - c[1], p[2] - c[2]) - radius, 2 - p[2],
                           p[0] - (n - 2), 2 - p[0], p[1] - (n - 2), 2 - p[1]});
        },
        n, n, 40, [](int, int, int) { return std::uint8_t{1}; });
    const Surface surface(grid, ShellPolicy::shell26);
    const std::vector<Vec3> normals = estimate_normals(surface, surface.shell(), NormalOptions{});
    double sum = 0;
    std::size_t count = 0;
    for (std::size_t k = 0; k < surface.shell().size(); ++k) {
      const auto& p = surface.shell()[k];
      if (p[0] < 24 || p[0] >= n - 24 || p[1] < 24 || p[1] >= n - 24 || p[2] < 6) continue;
      const Vec3 d{p[0] + 0.5 - c[0], p[1] + 0.5 - c[1], p[2] + 0.5 - c[2]};
      const double length = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      sum += angle_degrees(normals[k], {d[0] / length, d[1] / length, d[2] / length}), ++count;
    }
    ASSERT_GT(count, 2000u);
    std::printf("default on a cap of radius %.0f near an axis: mean %.2f\n", radius, sum / count);
    EXPECT_LE(sum / count, 1.2);
  }
}

// Where a curved surface's normal passes close to an axis its digitization is terraces longer
// than the moments reach (a sphere's pole is a plateau about √(2R) wide), and the normals band
// with them. The quadric height field through the face's top voxels takes them over
// (refit_near_axis_quadrics, plane_refit.hpp): spheres of radius 20 and 32, within 10° of an
// axis, measured 3.34° and 3.53° before it (5.6° at the TS preset radius 1.7), 0.74° and 0.55°
// with it (0.83° and 0.97°).
TEST(Estimators, DefaultReadsTheTerracesNearAnAxis) {
  for (const double R : {20.0, 32.0})
    for (const double radius : {3.54, 1.7}) {
      SCOPED_TRACE(R);
      SCOPED_TRACE(radius);
      const Vec3 c{R + 4.37, R + 3.81, R + 4.13};
      const int n = static_cast<int>(2 * R) + 9;
      const VoxelGrid grid =
          digitize([&](const Vec3& p) { return std::hypot(p[0] - c[0], p[1] - c[1], p[2] - c[2]) - R; }, n, n,
                   n, [](int, int, int) { return std::uint8_t{1}; });
      const Surface surface(grid, ShellPolicy::shell26);
      NormalOptions options;
      options.radius = radius;
      const std::vector<Vec3> normals = estimate_normals(surface, surface.shell(), options);
      double near = 0, all = 0;
      std::size_t near_count = 0;
      for (std::size_t k = 0; k < normals.size(); ++k) {
        const auto& p = surface.shell()[k];
        const Vec3 d{p[0] + 0.5 - c[0], p[1] + 0.5 - c[1], p[2] + 0.5 - c[2]};
        const double length = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        const Vec3 truth{d[0] / length, d[1] / length, d[2] / length};
        const double error = angle_degrees(normals[k], truth);
        all += error;
        const double axis = std::max({std::abs(truth[0]), std::abs(truth[1]), std::abs(truth[2])});
        if (axis >= std::cos(10 * M_PI / 180)) near += error, ++near_count;
      }
      ASSERT_GT(near_count, 200u);
      std::printf("default, sphere R%.0f at r = %.2f: within 10° of an axis %.2f, all %.2f\n", R, radius,
                  near / near_count, all / normals.size());
      EXPECT_LE(near / near_count, 1.5);
      EXPECT_LE(all / normals.size(), radius < 2 ? 1.5 : 1.0);
    }
}

TEST(Estimators, DefaultOnPlatesAndCubes) {
  EXPECT_LE(stats_for(NormalMethod::best, "plate 24x24x1").max, 1e-6);  // the plate normal, exactly
  const ErrorStats faces = stats_for(NormalMethod::best, "cube 20 faces");
  EXPECT_EQ(faces.max, 0.0);
  EXPECT_LE(stats_for(NormalMethod::best, "cube 20 corners").max, 2.0);
}

TEST(Estimators, DefaultSnapsCloseToTheFloor) {
  for (const NormalTable* table : {&NormalTable::red_alert_2(), &NormalTable::tiberian_sun()}) {
    for (const TruthShape& s : shapes()) {
      if (s.family != "sphere") continue;
      NormalOptions o;
      const double floor = error_stats(shape_errors(s, o, table, true)).mean;
      const double got = error_stats(shape_errors(s, o, table)).mean;
      std::printf("%s %s: floor %.2f°, default %.2f° (excess %.2f°)\n", table->name(), s.name.c_str(), floor,
                  got, got - floor);
      EXPECT_LE(got - floor, 0.3) << table->name();  // the required excess over the floor
    }
  }
}

TEST(Estimators, BaselinesLandWhereThePrototypesDid) {
  EXPECT_NEAR(stats_for(NormalMethod::neighbors, "sphere R10").mean, 11.0, 3.0);
  EXPECT_NEAR(stats_for(NormalMethod::cubed, "sphere R10").mean, 4.0, 1.5);
  EXPECT_NEAR(stats_for(NormalMethod::gaussian, "sphere R10").mean, 1.7, 0.6);
  EXPECT_NEAR(stats_for(NormalMethod::covariance, "sphere R10").mean, 2.1, 0.6);
  EXPECT_NEAR(stats_for(NormalMethod::pca, "sphere R10").mean, 2.0, 0.8);
  const ErrorStats tangent = stats_for(NormalMethod::tangent, "sphere R10");
  EXPECT_GE(tangent.mean, 8.0);
  EXPECT_LE(tangent.mean, 20.0);
  // First-moment methods return nothing useful on a 1-voxel plate; plane fits get it exactly.
  EXPECT_EQ(stats_for(NormalMethod::covariance, "plate 24x24x1").mean, 0.0);
  EXPECT_EQ(stats_for(NormalMethod::pca, "plate 24x24x1").mean, 0.0);
}

// Beyond one window of bit rows (r > 27.5) the plane fits sum their ball cell by cell; on a plate
// they still find its normal exactly.
TEST(Estimators, PlaneFitsBeyondOneBitWindowFindAPlate) {
  VoxelGrid plate(24, 24, 3);
  for (int y = 2; y < 22; ++y)
    for (int x = 2; x < 22; ++x) plate.set(x, y, 1, {1, 0});
  const Surface surface(plate, ShellPolicy::shell26);
  for (NormalMethod method : {NormalMethod::covariance, NormalMethod::pca}) {
    NormalOptions o;
    o.method = method;
    o.radius = 28;
    for (const Vec3& n : estimate_normals(surface, surface.shell(), o))
      ASSERT_EQ(std::abs(n[2]), 1.0) << normal_method_name(method);
  }
}

// What `voxnorm normals` writes (recompute_section_normals) is what `voxnorm eval` measures: the
// snapped estimate_normals of the shell, for every method (for `default` including its smoothing
// and edge refit, which a per-voxel shortcut once skipped).
TEST(Estimators, RecomputedNormalsAreTheSnappedEstimates) {
  Section section;
  section.grid = digitize(
      [](const Vec3& p) {
        const double ball = std::hypot(p[0] - 12.3, p[1] - 11.8, p[2] - 10.1) - 8;
        const double box =
            std::max({std::abs(p[0] - 24.5), std::abs(p[1] - 12.2), std::abs(p[2] - 10.4)}) - 6;
        return std::min(ball, box);
      },
      34, 24, 22, [](int, int, int) { return std::uint8_t{1}; });
  section.normal_type = 4;
  const Surface surface(section.grid, ShellPolicy::shell26);
  for (NormalMethod method : all_normal_methods()) {
    NormalOptions options;
    options.method = method;
    const std::vector<Vec3> normals = estimate_normals(surface, surface.shell(), options);
    Section recomputed = section;
    const SectionNormalStats stats =
        recompute_section_normals(recomputed, NormalTable::red_alert_2(), options, false);
    ASSERT_EQ(stats.recomputed, surface.shell().size());
    std::size_t differ = 0;
    for (std::size_t i = 0; i < normals.size(); ++i) {
      const auto& p = surface.shell()[i];
      differ += recomputed.grid.at(p[0], p[1], p[2]).normal != NormalTable::red_alert_2().nearest(normals[i]);
    }
    EXPECT_EQ(differ, 0u) << normal_method_name(method);
  }
}

// The ellipsoids' and superellipsoids' truth is the normal of the surface point closest to the
// voxel centre: for points near the surface, the point along the normal line from q lies no
// farther than any of many points sampled on the surface, and its own normal is the same.
TEST(Evaluation, TheTruthOfImplicitShapesIsTheClosestPointsNormal) {
  auto unit_of = [](const Vec3& v) {
    const double l = std::hypot(v[0], v[1], v[2]);
    return Vec3{v[0] / l, v[1] / l, v[2] / l};
  };
  struct Shape {
    Vec3 axes;
    double p;
  };
  std::mt19937 random(5);
  std::uniform_real_distribution<double> unit(-1, 1);
  for (const Shape& shape : {Shape{{14, 9.8, 6.3}, 2}, Shape{{12, 10, 8}, 4}, Shape{{20, 20, 12}, 6}}) {
    auto value = [&](const Vec3& x) {
      double f = 0;
      for (int k = 0; k < 3; ++k) f += std::pow(std::abs(x[k] / shape.axes[k]), shape.p);
      return f;
    };
    auto on_surface = [&](Vec3 u) {  // the radial projection of u
      const double scale = std::pow(value(u), -1 / shape.p);
      return Vec3{u[0] * scale, u[1] * scale, u[2] * scale};
    };
    std::vector<Vec3> samples;
    for (int i = 0; i < 200000; ++i)
      samples.push_back(on_surface({unit(random), unit(random), unit(random)}));
    int checked = 0;
    while (checked < 40) {
      const Vec3 q{unit(random) * (shape.axes[0] + 1), unit(random) * (shape.axes[1] + 1),
                   unit(random) * (shape.axes[2] + 1)};
      const Vec3 n = unit_of(detail::closest_point_normal(q, shape.axes, shape.p));
      // The surface along the normal line through q: q − s·n for s in [−2, 2], by bisection.
      double lo = -2, hi = 2;
      auto side = [&](double s) { return value({q[0] - s * n[0], q[1] - s * n[1], q[2] - s * n[2]}) < 1; };
      if (side(lo) == side(hi)) continue;  // farther than 2 from the surface
      for (int i = 0; i < 80; ++i) (side((lo + hi) / 2) == side(lo) ? lo : hi) = (lo + hi) / 2;
      const double distance = std::abs(lo);
      if (distance > 0.9) continue;
      double nearest = 1e300;
      for (const Vec3& x : samples)
        nearest = std::min(nearest, std::hypot(q[0] - x[0], q[1] - x[1], q[2] - x[2]));
      EXPECT_LE(distance, nearest + 1e-9);
      const Vec3 x{q[0] - lo * n[0], q[1] - lo * n[1], q[2] - lo * n[2]};
      const Vec3 there = unit_of(detail::closest_point_normal(x, shape.axes, shape.p));
      EXPECT_GT(n[0] * there[0] + n[1] * there[1] + n[2] * there[2], 1 - 1e-9);
      ++checked;
    }
  }
}

}  // namespace
}  // namespace voxnorm
