// The shell-row lookups and the feature-preserving smoothing that `default` applies last.
#include "normals/smoothing.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <span>

#include "normals/estimators.hpp"
#include "test_support.hpp"
#include "voxnorm/evaluation.hpp"
#include "voxnorm/shapes.hpp"

namespace voxnorm {
namespace {

// Half the divergence of a unit normal field at p (central differences of step h): the mean
// curvature of the surface through p that the field is normal to (> 0 where convex).
template <typename UnitNormal>
double half_divergence(const UnitNormal& unit_normal, const Vec3& p, double h) {
  double divergence = 0;
  for (int a = 0; a < 3; ++a) {
    Vec3 ahead = p, behind = p;
    ahead[a] += h, behind[a] -= h;
    divergence += (unit_normal(ahead)[a] - unit_normal(behind)[a]) / (2 * h);
  }
  return divergence / 2;
}

VoxelGrid box(int n, int lo, int hi) {
  VoxelGrid g(n, n, n);
  for (int z = lo; z < hi; ++z)
    for (int y = lo; y < hi; ++y)
      for (int x = lo; x < hi; ++x) g.set(x, y, z, {1, 0});
  return g;
}

TEST(ShellRows, FindsEveryShellVoxelAndNothingElse) {
  const VoxelGrid sphere =
      digitize([](const Vec3& p) { return std::hypot(p[0] - 9.2, p[1] - 8.7, p[2] - 9.4) - 7; }, 19, 18, 20,
               [](int, int, int) { return std::uint8_t{1}; });
  const Surface surface(sphere, ShellPolicy::shell26);
  const detail::ShellRows rows(surface);
  for (std::size_t i = 0; i < surface.shell().size(); ++i) {
    const auto& p = surface.shell()[i];
    EXPECT_EQ(rows.find(p[0], p[1], p[2]), static_cast<std::ptrdiff_t>(i));
  }
  std::size_t found = 0;
  for (int z = -1; z <= surface.nz(); ++z)
    for (int y = -1; y <= surface.ny(); ++y)
      for (int x = -1; x <= surface.nx(); ++x) {
        const std::ptrdiff_t k = rows.find(x, y, z);
        if (k < 0) continue;
        ++found;
        EXPECT_TRUE(surface.in_shell(x, y, z));
      }
  EXPECT_EQ(found, surface.shell().size());
}

// Normals of a cube's shell: each face's own normal, and noise of a few degrees on top.
std::vector<Vec3> noisy_face_normals(const Surface& surface, int lo, int hi, double noise_deg,
                                     std::mt19937& rng) {
  std::normal_distribution<double> g(0, noise_deg * M_PI / 180);
  std::vector<Vec3> normals;
  for (const auto& p : surface.shell()) {
    Vec3 n{0, 0, 0};
    for (int a = 0; a < 3; ++a) n[a] = p[a] == lo ? -1 : p[a] == hi - 1 ? 1 : 0;
    const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (int a = 0; a < 3; ++a) n[a] = n[a] / len + g(rng);
    const double l2 = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    normals.push_back({n[0] / l2, n[1] / l2, n[2] / l2});
  }
  return normals;
}

TEST(FeatureSmoothing, AveragesNoiseOnAFaceButDoesNotMixFacesAcrossAnEdge) {
  constexpr int lo = 4, hi = 20;
  const Surface surface(box(24, lo, hi), ShellPolicy::shell26);
  const detail::ShellRows rows(surface);
  std::mt19937 rng(7);
  const std::vector<Vec3> normals = noisy_face_normals(surface, lo, hi, 4.0, rng);
  const detail::FeatureSmoothing smoothing(3.54, detail::feature_angle_deg);
  double before = 0, after = 0;
  std::size_t face = 0;
  for (std::size_t i = 0; i < surface.shell().size(); ++i) {
    const auto& p = surface.shell()[i];
    if (p[2] != hi - 1 || p[0] == lo || p[0] == hi - 1 || p[1] == lo || p[1] == hi - 1) continue;
    const Vec3 s = smoothing.smooth(rows, normals, i, 1.0);
    // Next to the edge the other face (90° away) must not pull: well under the 4° noise.
    if (p[1] == hi - 2) {
      EXPECT_LE(angle_degrees(s, {0, 0, 1}), 4.0);
    }
    before += angle_degrees(normals[i], {0, 0, 1});
    after += angle_degrees(s, {0, 0, 1});
    ++face;
  }
  ASSERT_GT(face, 100u);
  EXPECT_LT(after / face, 0.5 * before / face);  // noise averaged out over the neighbours
}

TEST(FeatureSmoothing, LeavesAVoxelAloneWhenItsScalesAgreed) {
  const Surface surface(box(12, 2, 10), ShellPolicy::shell26);
  const detail::ShellRows rows(surface);
  std::mt19937 rng(3);
  const std::vector<Vec3> normals = noisy_face_normals(surface, 2, 10, 5.0, rng);
  const detail::FeatureSmoothing smoothing(3.54, detail::feature_angle_deg);
  for (std::size_t i = 0; i < normals.size(); ++i)
    EXPECT_EQ(smoothing.smooth(rows, normals, i, 0.0), normals[i]);
}

// smooth() gathers the ball's shell voxels into a buffer first and weighs them without
// branches (counting bits with POPCNT, and four neighbours at a time with AVX, where the
// processor has them); smooth_walk() visits them one by one. Every way must give the same
// normal and, next to an edge, the same face sums (to rounding).
// Leans and curvatures of every kind for a shell: none, some 0 (not used), noisy, a slope along x.
std::vector<detail::FirstEstimate> random_first_estimates(const Surface& surface, std::mt19937& rng) {
  std::uniform_real_distribution<double> unit(0, 1);
  std::vector<detail::FirstEstimate> estimates(surface.shell().size());
  for (std::size_t i = 0; i < estimates.size(); ++i) {
    estimates[i].lean = unit(rng) < 0.15 ? 0.0 : 1 + 2 * unit(rng);
    estimates[i].curvature = 0.02 * surface.shell()[i][0] + 0.05 * unit(rng);
  }
  return estimates;
}

// fn(rows, normals, estimates) for each grid: `gaussian`'s normals and random_first_estimates.
template <typename Fn>
void for_each_smoothing_case(std::span<const VoxelGrid> grids, std::mt19937& rng, Fn fn) {
  for (const VoxelGrid& grid : grids) {
    const Surface surface(grid, ShellPolicy::shell26);
    const detail::ShellRows rows(surface);
    const std::vector<Vec3> normals =
        estimate_normals(surface, surface.shell(), {.method = NormalMethod::gaussian});
    fn(rows, normals, random_first_estimates(surface, rng));
  }
}

TEST(FeatureSmoothing, TheGatheredBallEqualsTheWalk) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> unit(0, 1);
  const VoxelGrid shapes[] = {
      box(24, 4, 20),
      [] {  // a bar with rows of 70 shell voxels, longer than a window can be shifted along
        VoxelGrid g(72, 6, 7);
        for (int z = 1; z < 6; ++z)
          for (int y = 1; y < 5; ++y)
            for (int x = 1; x < 71; ++x) g.set(x, y, z, {1, 0});
        return g;
      }(),
      digitize([](const Vec3& p) { return std::hypot(p[0] - 14.2, p[1] - 13.7, p[2] - 12.4) - 11; }, 29, 28,
               26, [](int, int, int) { return std::uint8_t{1}; }),
      digitize(
          [](const Vec3& p) {
            return std::max(std::abs(p[2] - 6.3) - 1.2, std::hypot(p[0] - 9, p[1] - 9) - 8);
          },
          19, 19, 13, [](int, int, int) { return std::uint8_t{1}; }),
  };
  std::size_t near_edges = 0, compared = 0, moved = 0, curvatures = 0;
  for_each_smoothing_case(
      shapes, rng,
      [&](const detail::ShellRows& rows, const std::vector<Vec3>& normals,
          const std::vector<detail::FirstEstimate>& estimates) {
        for (const double radius : {3.54, 1.7, 4.0, 7.0})  // rows of up to 7, 3, 9 and 15 cells
          for (const bool leans : {false, true}) {
            using Extensions = detail::FeatureSmoothing::Extensions;
            for (const Extensions extensions : {Extensions::avx, Extensions::popcount, Extensions::none}) {
              detail::FeatureSmoothing smoothing(radius, detail::feature_angle_deg, extensions);
              const detail::FeatureSmoothing plain(radius, detail::feature_angle_deg, extensions);
              if (leans) smoothing.correct_leans(estimates);
              // The voxels in shell order with one RowCache, as estimate.cpp smooths them: the
              // windows shifted along each row (over the voxels of share 0 too, which skip the
              // gathering) give the same bytes as gathered afresh.
              detail::FeatureSmoothing::RowCache cache, curvature_cache;
              for (std::size_t i = 0; i < normals.size(); ++i) {
                // The normals' curvature: the same bits gathered (with and without the cache) and walked.
                const double walked_curvature = smoothing.normals_curvature_walk(rows, normals, i);
                for (const double h : {smoothing.normals_curvature(rows, normals, i),
                                       smoothing.normals_curvature(rows, normals, i, &curvature_cache)}) {
                  ASSERT_EQ(std::isnan(h), std::isnan(walked_curvature)) << radius << " " << i;
                  if (!std::isnan(h)) {
                    ASSERT_EQ(h, walked_curvature) << radius << " " << i;
                  }
                }
                curvatures += !std::isnan(walked_curvature);
                const double disagreement = unit(rng) < 0.2 ? 0.0 : unit(rng) * 3e-4;  // shares 0 to 1
                detail::FeatureSmoothing::FaceSums a, b, c;
                const Vec3 gathered = smoothing.smooth(rows, normals, i, disagreement, &a);
                ASSERT_EQ(smoothing.smooth(rows, normals, i, disagreement, &c, &cache), gathered)
                    << radius << " " << i;
                ASSERT_TRUE(a.total == c.total && a.count == c.count && a.smallest_dot == c.smallest_dot &&
                            std::equal(a.mean, a.mean + 3, c.mean) &&
                            std::equal(a.second, a.second + 6, c.second))
                    << radius << " " << i;
                if (leans) {
                  const Vec3 unleaned = plain.smooth(rows, normals, i, disagreement);
                  moved += std::hypot(gathered[0] - unleaned[0], gathered[1] - unleaned[1],
                                      gathered[2] - unleaned[2]) > 1e-6;
                }
                const Vec3 walked = smoothing.smooth_walk(rows, normals, i, disagreement, &b);
                // |a − b| (acos would not resolve below 1e-8 rad).
                ASSERT_LT(
                    std::hypot(gathered[0] - walked[0], gathered[1] - walked[1], gathered[2] - walked[2]),
                    1e-12)
                    << radius << " " << i;
                ASSERT_EQ(smoothing.smooth(rows, normals, i, disagreement), gathered);
                ASSERT_EQ(smoothing.near_edge(a), smoothing.near_edge(b));
                ASSERT_EQ(a.smallest_dot, b.smallest_dot);
                if (!smoothing.near_edge(a)) continue;
                ++near_edges;
                ASSERT_EQ(a.count, b.count);
                ASSERT_NEAR(a.total, b.total, 1e-12 * b.total);
                for (int k = 0; k < 3; ++k) ASSERT_NEAR(a.mean[k], b.mean[k], 1e-12 * b.total);
                for (int k = 0; k < 6; ++k) ASSERT_NEAR(a.second[k], b.second[k], 1e-11 * b.total);
                ++compared;
              }
            }
          }
      });
  EXPECT_GT(near_edges, 1000u);
  EXPECT_EQ(compared, near_edges);
  EXPECT_GT(moved, 1000u);  // the leans were taken off somewhere, by every way alike
  EXPECT_GT(curvatures, 1000u);
}

// estimate.cpp smooths first and takes the lean off afterwards (take_off_lean), so that the
// curvature of the lean fit can be read off the smoothed normals: the same numbers as smooth()
// with correct_leans, bit for bit, in every way of smoothing (the walk from rows of 17 cells on).
TEST(FeatureSmoothing, TakingOffTheLeanAfterwardsIsTheSame) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(0, 1);
  const VoxelGrid shapes[] = {
      box(24, 4, 20),
      digitize([](const Vec3& p) { return std::hypot(p[0] - 14.2, p[1] - 13.7, p[2] - 12.4) - 11; }, 29, 28,
               26, [](int, int, int) { return std::uint8_t{1}; }),
  };
  std::size_t moved = 0, refits = 0;
  for_each_smoothing_case(
      shapes, rng,
      [&](const detail::ShellRows& rows, const std::vector<Vec3>& normals,
          const std::vector<detail::FirstEstimate>& estimates) {
        for (const double radius : {3.54, 4.0, 7.0, 8.5}) {
          using Extensions = detail::FeatureSmoothing::Extensions;
          for (const Extensions extensions : {Extensions::avx, Extensions::popcount, Extensions::none}) {
            detail::FeatureSmoothing leaned(radius, detail::feature_angle_deg, extensions);
            const detail::FeatureSmoothing plain(radius, detail::feature_angle_deg, extensions);
            leaned.correct_leans(estimates);
            detail::FeatureSmoothing::RowCache cache;
            for (std::size_t i = 0; i < normals.size(); ++i) {
              const double disagreement = unit(rng) < 0.2 ? 0.0 : unit(rng) * 3e-4;
              detail::FeatureSmoothing::FaceSums face;
              const Vec3 unleaned = plain.smooth(rows, normals, i, disagreement, &face);
              const Vec3 at_once = leaned.smooth(rows, normals, i, disagreement);
              ASSERT_EQ(leaned.take_off_lean(rows, normals, i, disagreement, unleaned), at_once)
                  << radius << " " << i;
              ASSERT_EQ(leaned.take_off_lean(rows, normals, i, disagreement, unleaned, &cache), at_once)
                  << radius << " " << i;
              moved += !(at_once == unleaned);
              if (!plain.near_edge(face)) continue;
              ASSERT_EQ(detail::refit_to_face(detail::fit_face(face), at_once),
                        detail::refit_to_face(face, at_once));
              ++refits;
            }
          }
        }
      });
  EXPECT_GT(moved, 1000u);
  EXPECT_GT(refits, 1000u);
}

// The curvature of the lean fit, from the normals (here the true ones at the voxel centres): on a
// sphere of radius R the centres' normals give 1/ρ, ρ their distance from the centre (about R − 1
// to R; compared with 1/(R − 0.5)); on a cylinder half that; on a plane 0; and nothing where the ball reaches
// another face.
TEST(FeatureSmoothing, TakesTheCurvatureFromTheNormals) {
  const Vec3 c{16.3, 15.8, 16.1};
  const double R = 12;
  const VoxelGrid ball =
      digitize([&](const Vec3& p) { return std::hypot(p[0] - c[0], p[1] - c[1], p[2] - c[2]) - R; }, 33, 33,
               33, [](int, int, int) { return std::uint8_t{1}; });
  // A cylinder along z, longer than the grid (its ends are cut off by the grid's faces).
  const VoxelGrid rod = digitize([&](const Vec3& p) { return std::hypot(p[0] - c[0], p[1] - c[1]) - R; }, 33,
                                 33, 20, [](int, int, int) { return std::uint8_t{1}; });
  const detail::FeatureSmoothing smoothing(detail::smoothing_radius, detail::feature_angle_deg);
  for (const bool cylinder : {false, true}) {
    SCOPED_TRACE(cylinder);
    const Surface surface(cylinder ? rod : ball, ShellPolicy::shell26);
    const detail::ShellRows rows(surface);
    std::vector<Vec3> normals;
    for (const auto& p : surface.shell()) {
      const Vec3 d{p[0] + 0.5 - c[0], p[1] + 0.5 - c[1], cylinder ? 0.0 : p[2] + 0.5 - c[2]};
      const double l = std::sqrt(detail::dot(d, d));
      normals.push_back({d[0] / l, d[1] / l, d[2] / l});
    }
    std::size_t measured = 0;
    double error = 0;
    for (std::size_t i = 0; i < normals.size(); ++i) {
      const auto& p = surface.shell()[i];
      if (cylinder && (p[2] < 5 || p[2] > 14)) continue;  // the grid's ends are not the cylinder's
      const double h = smoothing.normals_curvature(rows, normals, i);
      ASSERT_FALSE(std::isnan(h)) << i;  // over 4 cells the normals turn by 19° at most
      const double expected = (cylinder ? 0.5 : 1.0) / (R - 0.5);
      EXPECT_NEAR(h, expected, 0.06 * expected) << i;
      error += std::abs(h - expected) / expected;
      ++measured;
    }
    EXPECT_GT(measured, 500u);
    EXPECT_LT(error / measured, 0.03);
  }
  // A box: 0 on its faces, NaN next to its edges (within the ball of 4).
  constexpr int lo = 4, hi = 20;
  const Surface surface(box(24, lo, hi), ShellPolicy::shell26);
  const detail::ShellRows rows(surface);
  std::vector<Vec3> normals;  // the faces' (the mean of two or three at edges and corners)
  for (const auto& p : surface.shell()) {
    Vec3 n{0, 0, 0};
    for (int a = 0; a < 3; ++a) n[a] = p[a] == lo ? -1 : p[a] == hi - 1 ? 1 : 0;
    const double l = std::sqrt(detail::dot(n, n));
    normals.push_back({n[0] / l, n[1] / l, n[2] / l});
  }
  std::size_t flat = 0, edge = 0;
  for (std::size_t i = 0; i < normals.size(); ++i) {
    const auto& p = surface.shell()[i];
    int margin = hi, faces = 0;  // to the nearest edge of the voxel's face; 0 on edges and corners
    for (int a = 0; a < 3; ++a) {
      if (p[a] == lo || p[a] == hi - 1)
        ++faces;
      else
        margin = std::min({margin, p[a] - lo, hi - 1 - p[a]});
    }
    if (faces > 1) margin = 0;
    const double h = smoothing.normals_curvature(rows, normals, i);
    if (margin > 4) {
      EXPECT_NEAR(h, 0.0, 1e-12) << i;
      ++flat;
    } else if (margin < 3) {
      EXPECT_TRUE(std::isnan(h)) << i;
      ++edge;
    }
  }
  EXPECT_GT(flat, 100u);
  EXPECT_GT(edge, 100u);
}

// The lean taken off is FirstEstimate::lean times the slope of the curvature along the surface:
// on a face whose (given) curvature grows along x by 0.01 a voxel with lean 2 turns by
// atan(0.02) toward −x; where the curvature is constant up to noise it hardly turns; with lean 0
// nothing changes; and across the edge the other faces' curvature does not count.
TEST(FeatureSmoothing, TakesOffTheLeanAlongTheCurvatureGradient) {
  constexpr int lo = 4, hi = 28;
  const Surface surface(box(32, lo, hi), ShellPolicy::shell26);
  const detail::ShellRows rows(surface);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> unit(0, 1);
  const std::vector<Vec3> normals = noisy_face_normals(surface, lo, hi, 0.0, rng);
  const auto& shell = surface.shell();
  std::vector<detail::FirstEstimate> slope(shell.size()), noisy(shell.size()), none(shell.size());
  for (std::size_t i = 0; i < shell.size(); ++i) {
    // On the top face a slope along x; elsewhere a wild one, which must not leak across edges.
    slope[i] = {.disagreement = 1,
                .curvature = shell[i][2] == hi - 1 ? 0.01 * shell[i][0] : 0.5 * shell[i][1],
                .lean = 2};
    noisy[i] = {.disagreement = 1, .curvature = 0.1 + 0.05 * (unit(rng) - 0.5), .lean = 2};
    none[i] = {.disagreement = 1, .curvature = slope[i].curvature, .lean = 0};
  }
  detail::FeatureSmoothing with_slope(4.0, detail::feature_angle_deg),
      with_noise(4.0, detail::feature_angle_deg), without(4.0, detail::feature_angle_deg);
  with_slope.correct_leans(slope);
  with_noise.correct_leans(noisy);
  without.correct_leans(none);
  const detail::FeatureSmoothing plain(4.0, detail::feature_angle_deg);
  const double expected = std::atan(0.02) * 180 / M_PI;
  double noise_turn = 0;
  std::size_t checked = 0, near_edge = 0;
  for (std::size_t i = 0; i < shell.size(); ++i) {
    const auto& p = shell[i];
    if (p[2] != hi - 1 || p[0] < lo + 5 || p[0] > hi - 6) continue;
    if (p[1] == hi - 2) {  // next to the edge with the side face y = hi − 1 and its wild curvature
      const Vec3 turned = with_slope.smooth(rows, normals, i, 1.0),
                 unturned = plain.smooth(rows, normals, i, 1.0);
      EXPECT_NEAR(angle_degrees(turned, unturned), expected, 0.05 * expected) << p[0];
      EXPECT_LT(turned[0], unturned[0]);
      ++near_edge;
    }
    // Away from the edges by more than the ball (their voxels would add to the plain smoothing).
    if (p[1] < lo + 5 || p[1] > hi - 6) continue;
    const Vec3 turned = with_slope.smooth(rows, normals, i, 1.0);
    EXPECT_NEAR(angle_degrees(turned, {0, 0, 1}), expected, 0.01 * expected) << p[0] << " " << p[1];
    EXPECT_LT(turned[0], 0.0);
    EXPECT_NEAR(turned[1], 0.0, 1e-9);
    noise_turn += angle_degrees(with_noise.smooth(rows, normals, i, 1.0), {0, 0, 1});
    EXPECT_EQ(without.smooth(rows, normals, i, 1.0), plain.smooth(rows, normals, i, 1.0));
    ++checked;
  }
  ASSERT_GT(checked, 100u);
  EXPECT_EQ(near_edge, std::size_t{hi - lo - 10});
  EXPECT_LT(noise_turn / checked, 0.1 * expected);
}

// Below r = 2.8 the floor on the scales makes two of them equal (σ 0.7 twice at the TS preset's
// r = 1.7). Until session 22 both were kept: they always agree, so where the largest scale
// disagreed the second 0.7 was kept, with a disagreement of 0 against the first, and the
// smoothing took those edge voxels for a flat face and left them alone. With one scale of each
// σ the finest is kept there, as at the default radius, and its disagreement is the next
// scale's.
TEST(FeatureSmoothing, EdgeVoxelsAtTheTsPresetRadiusAreNotTakenForAFlatFace) {
  std::size_t finest = 0, voxels = 0;
  for (const TruthShape& shape : extra_shapes(true)) {
    const Surface surface(shape.grid, ShellPolicy::shell26);
    const auto& shell = surface.shell();
    NormalOptions options;
    options.radius = 1.7;
    const auto estimator = detail::make_estimator(surface, options, shell);
    std::vector<Vec3> first(shell.size());
    std::vector<detail::FirstEstimate> estimates(shell.size());
    estimator->estimate_all(shell, first.data(), estimates.data(), 1);
    voxels += shell.size();
    for (const auto& e : estimates) {
      if (!e.finest) continue;
      ++finest;
      EXPECT_GT(e.disagreement, 0.0) << shape.name;
    }
  }
  std::printf("voxels of the fast extra set that keep the finest scale at r = 1.7: %zu of %zu\n", finest,
              voxels);
  EXPECT_GT(finest, 0u);
}

// The lean model itself, apart from the curvature that feeds it: `default`'s first estimates of
// the fast shape set, smoothed, with each voxel's curvature taken from the truth (half the
// divergence of the true normal field at its centre) instead of from the normals or the moments.
// Taking off FirstEstimate::lean (σ² of the chosen scale) times that curvature's gradient removes
// a third to 70 % of the error, and half or twice that lean removes less: the σ²·∇H of
// FeatureSmoothing::correct_leans is the right amount (this fails with 2σ² or σ²/2 in
// lean_terms). Measured when written (session 20), mean error with none / half / all / twice
// the lean taken off: superellipsoid p4 12x10x8 4.38 / 2.55 / 1.29 / 3.35°, ellipsoid 14 2.59 /
// 1.48 / 1.26 / 3.07°, capsule R6 2.16 / 1.75 / 1.48 / 1.74°. The full `default`, whose
// curvatures are estimated, was at 3.24, 1.90 and 1.97° on the same shapes: most of what was
// left there was in the curvature, not in the model (2.28, 1.55 and 1.88° since the wide fit of
// its gradient, WideCurvatureFit).
TEST(FeatureSmoothing, TakesOffTheRightLeanGivenTheTrueCurvature) {
  std::size_t checked = 0;
  for (const TruthShape& shape : standard_shapes(true)) {
    if (shape.family != "superellipsoid" && shape.family != "ellipsoid" && shape.family != "capsule")
      continue;
    const Surface surface(shape.grid, ShellPolicy::shell26);
    const auto& shell = surface.shell();
    const detail::ShellRows rows(surface);
    const auto estimator = detail::make_estimator(surface, NormalOptions{}, shell);
    std::vector<Vec3> first(shell.size());
    std::vector<detail::FirstEstimate> estimates(shell.size());
    estimator->estimate_all(shell, first.data(), estimates.data(), 1);
    const detail::FeatureSmoothing plain(detail::smoothing_radius, detail::feature_angle_deg);
    std::vector<Vec3> smoothed(shell.size());
    for (std::size_t k = 0; k < shell.size(); ++k)
      smoothed[k] = plain.smooth(rows, first, k, estimates[k].disagreement);
    auto true_unit = [&](const Vec3& p) { return detail::normalized_or_zero(shape.truth(p)); };
    std::vector<double> curvatures(shell.size());
    for (std::size_t k = 0; k < shell.size(); ++k)
      curvatures[k] =
          half_divergence(true_unit, {shell[k][0] + 0.5, shell[k][1] + 0.5, shell[k][2] + 0.5}, 1e-3);
    std::vector<double> mean_error;  // per share of the lean taken off
    const double shares[] = {0.0, 0.5, 1.0, 2.0};
    for (const double share : shares) {
      std::vector<detail::FirstEstimate> true_estimates = estimates;
      for (std::size_t k = 0; k < shell.size(); ++k) {
        true_estimates[k].curvature = curvatures[k];
        true_estimates[k].lean *= share;
      }
      detail::FeatureSmoothing leaned(detail::smoothing_radius, detail::feature_angle_deg);
      leaned.correct_leans(true_estimates);
      double sum = 0;
      std::size_t count = 0;
      for (std::size_t k = 0; k < shell.size(); ++k) {
        const auto& v = shell[k];
        if (estimates[k].lean == 0 || (shape.include && !shape.include(v[0], v[1], v[2]))) continue;
        const Vec3 n = leaned.take_off_lean(rows, first, k, estimates[k].disagreement, smoothed[k]);
        sum += angle_degrees(n, shape.truth({v[0] + 0.5, v[1] + 0.5, v[2] + 0.5}));
        ++count;
      }
      ASSERT_GT(count, 1000u) << shape.name;
      mean_error.push_back(sum / count);
    }
    EXPECT_LT(mean_error[2], 0.75 * mean_error[0]) << shape.name;
    EXPECT_LT(mean_error[2], mean_error[1]) << shape.name;
    EXPECT_LT(mean_error[2], mean_error[3]) << shape.name;
    EXPECT_LT(mean_error[2], 1.6) << shape.name;
    ++checked;
  }
  EXPECT_EQ(checked, 3u);
}

// WideCurvatureFit from the exact normals at the voxel centres (the normalized gradient of the
// implicit function): on an ellipsoid of semi-axes 36, 28 and 20 its gradient of the mean
// curvature is the truth's (half the divergence of that normal field, differentiated along the
// surface) to within a quarter; on a sphere of radius 30, where the curvature is constant, it
// finds next to none. Next to a cube's edge the ball is not one face, and on a flat face there
// is no gradient.
TEST(WideCurvatureFit, FindsTheGradientOfTheMeanCurvatureFromTheNormals) {
  struct Case {
    Vec3 axes;
    bool sphere;
  };
  for (const Case& c : {Case{{36, 28, 20}, false}, Case{{30, 30, 30}, true}}) {
    const Vec3 centre{40.3, 32.6, 24.2};
    auto field = [&](const Vec3& p) {
      double f = 0;
      for (int a = 0; a < 3; ++a) f += std::pow((p[a] - centre[a]) / c.axes[a], 2);
      return std::sqrt(f) - 1;
    };
    auto normal = [&](const Vec3& p) {
      Vec3 g;
      for (int a = 0; a < 3; ++a) g[a] = (p[a] - centre[a]) / (c.axes[a] * c.axes[a]);
      return detail::normalized_or_zero(g);
    };
    auto curvature = [&](const Vec3& p) { return half_divergence(normal, p, 1e-4); };
    const VoxelGrid grid = digitize(field, 81, 66, 49, [](int, int, int) { return std::uint8_t{1}; });
    const Surface surface(grid, ShellPolicy::shell26);
    const auto& shell = surface.shell();
    const detail::ShellRows rows(surface);
    std::vector<Vec3> normals;
    for (const auto& v : shell) normals.push_back(normal({v[0] + 0.5, v[1] + 0.5, v[2] + 0.5}));
    for (const double radius : detail::wide_lean_radii) {
      SCOPED_TRACE(testing::Message() << (c.sphere ? "sphere" : "ellipsoid") << " r " << radius);
      const detail::WideCurvatureFit fit(radius);
      double error = 0, size = 0;
      std::size_t found = 0;
      for (std::size_t k = 0; k < shell.size(); ++k) {
        Vec3 g;
        if (!fit.gradient(rows, normals, k, g)) continue;
        ++found;
        const Vec3 p{shell[k][0] + 0.5, shell[k][1] + 0.5, shell[k][2] + 0.5}, n = normals[k];
        Vec3 truth;
        for (int a = 0; a < 3; ++a) {
          Vec3 ahead = p, behind = p;
          ahead[a] += 0.1, behind[a] -= 0.1;
          truth[a] = (curvature(ahead) - curvature(behind)) / 0.2;
        }
        const double along = detail::dot(truth, n);
        for (int a = 0; a < 3; ++a) truth[a] -= along * n[a];
        const Vec3 miss{g[0] - truth[0], g[1] - truth[1], g[2] - truth[2]};
        error += std::sqrt(detail::dot(miss, miss)), size += std::sqrt(detail::dot(truth, truth));
      }
      if (c.sphere) {
        // The centres' scatter about the surface leaves a gradient of 0.00023–0.00025 (a turn of
        // 0.04° at σ = 1.77) where half the voxels find one.
        EXPECT_LT(error, 4e-4 * static_cast<double>(found));
      } else {
        // Measured 0.00019 and 0.00024 off, the truth's gradient being 0.0013.
        EXPECT_GT(found, 9 * shell.size() / 10);
        EXPECT_LT(error, 0.25 * size);
      }
    }
  }
  // Next to an edge of a 20³ cube, in the middle of a face: within 6 of the edge, not one face.
  const Surface cube(box(24, 2, 22), ShellPolicy::shell26);
  const detail::ShellRows rows(cube);
  std::vector<Vec3> normals;
  for (const auto& v : cube.shell()) {
    Vec3 n{0, 0, 0};
    for (int a = 0; a < 3; ++a) n[a] = v[a] == 2 ? -1.0 : v[a] == 21 ? 1.0 : 0.0;
    normals.push_back(detail::normalized_or_zero(n));
  }
  const detail::WideCurvatureFit six(6);
  EXPECT_TRUE(six.one_face(rows, normals, static_cast<std::size_t>(rows.find(11, 11, 21))));
  EXPECT_FALSE(six.one_face(rows, normals, static_cast<std::size_t>(rows.find(11, 16, 21))));
  Vec3 g;
  EXPECT_FALSE(six.gradient(rows, normals, static_cast<std::size_t>(rows.find(11, 11, 21)), g));  // flat
}

// `default`'s normals of a 20³ cube (cells 2 to 21 of a 24³ grid), with its shell in the same order.
std::pair<std::vector<std::array<int, 3>>, std::vector<Vec3>> cube_shell_normals() {
  VoxelGrid cube(24, 24, 24);
  for (int z = 2; z < 22; ++z)
    for (int y = 2; y < 22; ++y)
      for (int x = 2; x < 22; ++x) cube.set(x, y, z, {1, 0});
  const Surface surface(cube, ShellPolicy::shell26);
  return {surface.shell(), estimate_normals(surface, surface.shell(), NormalOptions{})};
}

// Next to a cube's edge the moments lean toward it (16°, 7° and 4° at 1, 2 and 3 cells before the
// refit); the plane of the face's own shell voxels does not, so the face normal comes out exact.
TEST(FeatureRefit, FaceVoxelsNextToACubeEdgeGetTheFaceNormal) {
  const auto [shell, normals] = cube_shell_normals();
  std::size_t checked = 0;
  for (std::size_t i = 0; i < normals.size(); ++i) {
    const auto& v = shell[i];
    const int from_edge = v[0] - 2;  // top face, by distance from the x = 2 edge, away from the others
    if (v[2] != 21 || v[1] < 8 || v[1] > 15 || from_edge < 1 || from_edge > 3) continue;
    EXPECT_LT(angle_degrees(normals[i], {0, 0, 1}), 1e-6) << "cells from the edge " << from_edge;
    ++checked;
  }
  EXPECT_EQ(checked, 3u * 8u);
}

// Next to a cube's corner, an edge voxel's moments and smoothing see the corner's third face and
// lean toward it (5.4° before session 11); its own face cluster (the neighbours within
// feature_face_deg) is the edge line, no plane, and the normal loses its component along that
// line: the edge bisector, exact.
TEST(FeatureRefit, EdgeVoxelsNextToACubeCornerArePerpendicularToTheEdge) {
  const auto [shell, normals] = cube_shell_normals();
  std::size_t checked = 0;
  for (std::size_t i = 0; i < normals.size(); ++i) {
    const auto& v = shell[i];
    int on_faces = 0, next_to_corner = 0;
    Vec3 bisector{0, 0, 0};
    for (int k = 0; k < 3; ++k) {
      if (v[k] == 2 || v[k] == 21) ++on_faces, bisector[k] = v[k] == 2 ? -1 : 1;
      if (v[k] == 3 || v[k] == 20) ++next_to_corner;
    }
    if (on_faces != 2 || next_to_corner != 1) continue;  // an edge voxel one cell from a corner
    const double length = std::sqrt(detail::dot(bisector, bisector));
    for (double& c : bisector) c /= length;
    EXPECT_LT(angle_degrees(normals[i], bisector), 1e-6) << v[0] << " " << v[1] << " " << v[2];
    ++checked;
  }
  EXPECT_EQ(checked, 24u);  // 12 edges, two ends each
}

// A 3-voxel wall seen along its normal: the middle layer is symmetric about itself, so the
// evaluation scores it without the sign; the outer layers keep their sign.
TEST(Evaluation, VoxelsInTheMiddleOfAWallAreScoredWithoutSign) {
  TruthShape wall;
  wall.family = wall.name = "wall";
  wall.grid = VoxelGrid(12, 12, 7);
  for (int z = 2; z < 5; ++z)
    for (int y = 1; y < 11; ++y)
      for (int x = 1; x < 11; ++x) wall.grid.set(x, y, z, {1, 0});
  wall.truth = [](const Vec3& p) { return Vec3{0, 0, p[2] < 3.5 ? -1.0 : 1.0}; };
  const Surface surface(wall.grid, ShellPolicy::shell26);
  const std::vector<bool> unsigned_voxels = scored_without_sign(wall);
  ASSERT_EQ(unsigned_voxels.size(), surface.shell().size());
  std::size_t middle = 0;
  for (std::size_t i = 0; i < unsigned_voxels.size(); ++i) {
    const int z = surface.shell()[i][2];
    EXPECT_EQ(unsigned_voxels[i], z == 3) << "z " << z;
    middle += z == 3;
  }
  EXPECT_GT(middle, 0u);  // the rim of the middle layer is in the 26-shell
}

// A sphere scored against its outward normal has no voxel whose cells contradict the truth;
// scored against the inward one, every voxel does, and every flip of the (outward) estimate is
// counted among them.
TEST(Evaluation, CountsTheFlipsWhereTheVoxelsContradictTheTruth) {
  const VoxelGrid ball =
      digitize([](const Vec3& p) { return std::hypot(p[0] - 9.2, p[1] - 8.9, p[2] - 9.1) - 7; }, 19, 19, 19,
               [](int, int, int) { return std::uint8_t{1}; });
  auto outward = [](const Vec3& p) {
    const Vec3 d{p[0] - 9.2, p[1] - 8.9, p[2] - 9.1};
    const double l = std::hypot(d[0], d[1], d[2]);
    return Vec3{d[0] / l, d[1] / l, d[2] / l};
  };
  TruthShape right{"right", "right", ball, outward, false, {}};
  TruthShape inverted{"inverted",
                      "inverted",
                      ball,
                      [&](const Vec3& p) {
                        const Vec3 n = outward(p);
                        return Vec3{-n[0], -n[1], -n[2]};
                      },
                      false,
                      {}};
  const std::vector<bool> none = voxels_contradict_truth(right), all = voxels_contradict_truth(inverted);
  ASSERT_FALSE(none.empty());
  EXPECT_EQ(std::count(none.begin(), none.end(), true), 0);
  EXPECT_EQ(std::count(all.begin(), all.end(), true), static_cast<std::ptrdiff_t>(all.size()));
  const NormalMethod methods[] = {NormalMethod::best};
  const auto rows = evaluate({right, inverted}, methods, 3.54);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].contradicted, 0u);
  EXPECT_EQ(rows[0].raw.flips, 0u);
  EXPECT_EQ(rows[1].contradicted, all.size());
  EXPECT_EQ(rows[1].raw.flips, all.size());
  EXPECT_EQ(rows[1].contradicted_flips, all.size());
}

}  // namespace
}  // namespace voxnorm
