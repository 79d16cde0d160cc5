// peers_bench [--meshes DIR] [--rounds N]: voxnorm against the normal estimators of Open3D
// (EstimateNormals) and CGAL (pca_estimate_normals, jet_estimate_normals) on the same surface
// voxel centres, with time and accuracy against the evaluation's ground truth, in one run. Built
// only when Open3D and CGAL are installed (libopen3d-dev, libcgal-dev; CGAL runs on all cores
// when TBB is there too, libtbb-dev).
//
// Every method runs on every shape in each of N rounds (default 5), the methods interleaved, and
// a method's time is the median of its rounds' totals. Each side's clock covers what it needs
// from the points or the voxels: the peers' neighbour search (a k-d tree built from the points)
// and voxnorm's surface analysis (the outside flood fill and the shell) are both inside it.
//
// Two comparisons. Directions: every method's errors taken without sign (min(e, 180° − e)), since
// the peers' estimators return unoriented normals. Oriented normals, what lighting needs: each
// peer's estimator followed by its library's own orientation (CGAL's mst_orient_normals, seeded
// at the highest point facing +z; Open3D's OrientNormalsConsistentTangentPlane, whose overall
// sign is arbitrary, so each cloud is given the overall sign that agrees with more of the truth),
// both in its time, and every method's errors taken with sign, except where the evaluation
// scores a voxel without sign (scored_without_sign).
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/jet_estimate_normals.h>
#include <CGAL/mst_orient_normals.h>
#include <CGAL/pca_estimate_normals.h>
#include <CGAL/property_map.h>
#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/geometry/PointCloud.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <functional>
#include <thread>

#include "voxnorm/evaluation.hpp"

namespace {

using namespace voxnorm;
using Clock = std::chrono::steady_clock;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
// A point, its normal and its place in the case (mst_orient_normals reorders the points).
using PointWithNormal = std::tuple<Kernel::Point_3, Kernel::Vector_3, std::size_t>;

struct Case {
  std::vector<Vec3> points, truths;
  std::vector<bool> unsigned_voxels;  // scored without sign by the evaluation's rule
  const TruthShape* shape;
};

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// One method's normals for a case, and the milliseconds its clock measured.
using Method = std::function<std::vector<Vec3>(const Case&, double& ms)>;

struct Entry {
  std::string name;
  Method run;
  bool oriented;  // its normals have a sign (voxnorm's, a peer's after its orientation)
  bool peer;
  std::vector<double> round_ms;
  std::vector<double> signed_errors, unsigned_errors;  // of the first round
  ErrorStats signed_stats, unsigned_stats;
  double ms = 0;  // median over rounds
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v.size() % 2 ? v[v.size() / 2] : (v[v.size() / 2 - 1] + v[v.size() / 2]) / 2;
}

Method voxnorm_method(NormalMethod method, unsigned threads) {
  return [=](const Case& c, double& ms) {
    NormalOptions o;
    o.method = method;
    o.threads = threads;
    const auto t0 = Clock::now();
    const Surface surface(c.shape->grid, ShellPolicy::shell26, threads);
    auto n = estimate_normals(surface, surface.shell(), o);
    ms = ms_since(t0);
    return n;
  };
}

// The overall sign that agrees with more of the truth (for Open3D's orientation, which has no
// rule for it).
void give_overall_sign(const Case& c, std::vector<Vec3>& n) {
  double agreement = 0;
  for (std::size_t i = 0; i < n.size(); ++i)
    agreement += n[i][0] * c.truths[i][0] + n[i][1] * c.truths[i][1] + n[i][2] * c.truths[i][2];
  if (agreement < 0)
    for (Vec3& v : n) v = {-v[0], -v[1], -v[2]};
}

std::vector<Vec3> open3d_normals(const Case& c, double& ms, bool orient) {
  open3d::geometry::PointCloud cloud;
  for (const Vec3& p : c.points) cloud.points_.emplace_back(p[0], p[1], p[2]);
  const auto t0 = Clock::now();
  cloud.EstimateNormals(open3d::geometry::KDTreeSearchParamHybrid(3.54, 60));
  if (orient) cloud.OrientNormalsConsistentTangentPlane(30);
  ms = ms_since(t0);
  std::vector<Vec3> n;
  for (const auto& v : cloud.normals_) n.push_back({v(0), v(1), v(2)});
  if (orient) give_overall_sign(c, n);
  return n;
}

template <typename Tag>
std::vector<Vec3> cgal_normals(const Case& c, double& ms, bool jet, bool orient) {
  std::vector<PointWithNormal> points;
  for (std::size_t i = 0; i < c.points.size(); ++i) {
    const Vec3& p = c.points[i];
    points.push_back({Kernel::Point_3(p[0], p[1], p[2]), Kernel::Vector_3(0, 0, 0), i});
  }
  const auto params = CGAL::parameters::point_map(CGAL::Nth_of_tuple_property_map<0, PointWithNormal>())
                          .normal_map(CGAL::Nth_of_tuple_property_map<1, PointWithNormal>());
  const auto t0 = Clock::now();
  if (jet) {
    CGAL::jet_estimate_normals<Tag>(points, 30, params);
  } else {
    CGAL::pca_estimate_normals<Tag>(points, 30, params);
  }
  // The points it could not reach keep their estimator's sign.
  if (orient) CGAL::mst_orient_normals(points, 30, params);
  ms = ms_since(t0);
  std::vector<Vec3> n(points.size());
  for (const auto& [point, normal, i] : points) n[i] = {normal.x(), normal.y(), normal.z()};
  return n;
}

// One row: time, then the errors without sign, then with sign (for oriented normals only).
void report(const Entry& e, double reference_ms) {
  std::printf("| %-58s | %8zu | %9.1f | %8.2f | %6.2f | %6.2f |", e.name.c_str(), e.unsigned_stats.count,
              e.ms, e.ms / reference_ms, e.unsigned_stats.mean, e.unsigned_stats.p95);
  if (e.oriented) {
    std::printf(" %6.2f | %6.2f | %6zu |\n", e.signed_stats.mean, e.signed_stats.p95, e.signed_stats.flips);
  } else {
    std::printf(" %6s | %6s | %6s |\n", "-", "-", "-");
  }
}

// The target: the fastest peer's time ÷ that of the fastest voxnorm method at equal or
// better accuracy, among the peers that produce `oriented` normals (or all of them) and scored
// with sign (or without).
void report_target(const std::vector<Entry>& entries, bool oriented, unsigned cores) {
  auto stats = [oriented](const Entry& e) -> const ErrorStats& {
    return oriented ? e.signed_stats : e.unsigned_stats;
  };
  const Entry* fastest_peer = nullptr;
  for (const Entry& e : entries)
    if (e.peer && (e.oriented || !oriented) && (!fastest_peer || e.ms < fastest_peer->ms)) fastest_peer = &e;
  if (!fastest_peer) return;
  const Entry* fastest_ours = nullptr;
  for (const Entry& e : entries)
    if (!e.peer && stats(e).mean <= stats(*fastest_peer).mean && (!fastest_ours || e.ms < fastest_ours->ms))
      fastest_ours = &e;
  const Entry& reference = entries[1];  // voxnorm default on all cores
  std::printf("%s: fastest peer (%s, %.1f ms, %.2f°) ÷ voxnorm default on %u threads (%.2f°): %.2f",
              oriented ? "oriented normals, with sign" : "directions, without sign",
              fastest_peer->name.c_str(), fastest_peer->ms, stats(*fastest_peer).mean, cores,
              stats(reference).mean, fastest_peer->ms / reference.ms);
  if (fastest_ours)
    std::printf("; ÷ the fastest voxnorm method at equal or better accuracy (%s, %.2f°): %.2f",
                fastest_ours->name.c_str(), stats(*fastest_ours).mean, fastest_peer->ms / fastest_ours->ms);
  std::printf("\n\n");
}

}  // namespace

int main(int argc, char** argv) {
  std::string meshes;
  int rounds = 5;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--meshes") && i + 1 < argc) {
      meshes = argv[++i];
    } else if (!std::strcmp(argv[i], "--rounds") && i + 1 < argc) {
      rounds = std::max(1, std::atoi(argv[++i]));
    } else {
      std::fprintf(stderr, "usage: peers_bench [--meshes DIR] [--rounds N]\n");
      return 2;
    }
  }
  std::vector<TruthShape> shapes = standard_shapes(false);
  if (!meshes.empty())
    for (const auto& e : std::filesystem::directory_iterator(meshes))
      if (e.path().extension() == ".off")
        shapes.push_back(voxelize_mesh(read_off(e.path()), 64, "mesh " + e.path().stem().string()));
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
#if defined(CGAL_LINKED_WITH_TBB)
  const char* cgal_threads = "all cores";
  using CgalTag = CGAL::Parallel_tag;
#else
  const char* cgal_threads = "1 thread";
  using CgalTag = CGAL::Sequential_tag;
#endif

  std::printf(
      "\nTwo comparisons. *Directions*: every method's errors without sign (min(e, 180° − e)), because the "
      "peers' estimators return unoriented normals. *Oriented normals*, what lighting needs: each peer's "
      "estimator followed by its library's orientation (CGAL's mst_orient_normals, k = 30, seeded at the "
      "highest point facing +z; Open3D's OrientNormalsConsistentTangentPlane(30), whose overall sign is "
      "arbitrary, so each of its clouds is given the overall sign that agrees with more of the truth), "
      "timed together, and errors with sign (except where the evaluation scores a voxel without sign); "
      "voxnorm's normals are oriented already.\n");
  for (const char* group : {"smooth", "meshes"}) {
    std::vector<Case> cases;
    for (const TruthShape& s : shapes) {
      const bool is_mesh = s.family.rfind("mesh", 0) == 0;
      const bool smooth = s.family == "sphere" || s.family == "torus" || s.family == "ellipsoid";
      if (std::string(group) == "smooth" ? !smooth : !is_mesh) continue;
      Case c;
      c.shape = &s;
      const Surface surface(s.grid, ShellPolicy::shell26);
      for (const auto& v : surface.shell()) {
        const Vec3 centre{v[0] + 0.5, v[1] + 0.5, v[2] + 0.5};
        c.points.push_back(centre);
        c.truths.push_back(s.truth(centre));
      }
      c.unsigned_voxels = scored_without_sign(s);
      cases.push_back(std::move(c));
    }
    if (cases.empty()) continue;

    std::vector<Entry> entries;
    for (unsigned threads : {1u, cores})
      entries.push_back(
          {"voxnorm default, " + std::to_string(threads) + (threads == 1 ? " thread" : " threads"),
           voxnorm_method(NormalMethod::best, threads), true, false});
    for (NormalMethod m :
         {NormalMethod::gaussian, NormalMethod::covariance, NormalMethod::pca, NormalMethod::cubed})
      entries.push_back(
          {std::string("voxnorm ") + normal_method_name(m) + ", " + std::to_string(cores) + " threads",
           voxnorm_method(m, cores), true, false});
    for (bool orient : {false, true}) {
      const std::string then = orient ? " + orientation" : "";
      entries.push_back({"Open3D EstimateNormals (hybrid r, 60)" + then,
                         [orient](const Case& c, double& ms) { return open3d_normals(c, ms, orient); },
                         orient, true});
      for (bool jet : {false, true})
        entries.push_back(
            {std::string("CGAL ") + (jet ? "jet" : "pca") + "_estimate_normals (k 30, " + cgal_threads + ")" +
                 then,
             [orient, jet](const Case& c, double& ms) { return cgal_normals<CgalTag>(c, ms, jet, orient); },
             orient, true});
    }

    for (int round = 0; round < rounds; ++round)
      for (Entry& e : entries) {
        double total = 0;
        for (const Case& c : cases) {
          double ms = 0;
          const std::vector<Vec3> n = e.run(c, ms);
          total += ms;
          if (round > 0) continue;
          for (std::size_t i = 0; i < n.size(); ++i) {
            const double err = angle_degrees(n[i], c.truths[i]);
            e.unsigned_errors.push_back(std::min(err, 180 - err));
            e.signed_errors.push_back(c.unsigned_voxels[i] ? std::min(err, 180 - err) : err);
          }
        }
        e.round_ms.push_back(total);
      }
    for (Entry& e : entries) {
      e.ms = median(e.round_ms);
      e.signed_stats = error_stats(e.signed_errors);
      e.unsigned_stats = error_stats(e.unsigned_errors);
    }

    std::printf(
        "\n%s shapes (%zu), r = 3.54 for voxnorm and Open3D's radius, k = 30 for CGAL; ms: median of %d "
        "rounds; errors in degrees without sign (directions) and with sign (oriented normals only)\n\n",
        group, cases.size(), rounds);
    std::printf(
        "| %-58s | %8s | %9s | %8s | %6s | %6s | %6s | %6s | %6s |\n|---|---|---|---|---|---|---|---|---|\n",
        "method", "voxels", "ms", "÷ default", "mean", "p95", "signed mean", "signed p95", "flips");
    const double reference = entries[1].ms;  // voxnorm default on all cores
    for (const Entry& e : entries) report(e, reference);
    std::printf("\n");
    report_target(entries, false, cores);
    report_target(entries, true, cores);
  }
  return 0;
}
