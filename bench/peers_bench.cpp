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
// The peers return unoriented normals, so their errors are taken without sign (min(e, 180° − e));
// voxnorm's are signed, which is the stricter measure, except where the evaluation scores a
// voxel without sign (scored_without_sign).
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/jet_estimate_normals.h>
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
using PointWithNormal = std::pair<Kernel::Point_3, Kernel::Vector_3>;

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
  bool oriented;  // its normals have a sign (voxnorm's), scored with it
  bool peer;
  std::vector<double> round_ms;
  std::vector<double> errors;  // of the first round
  ErrorStats stats;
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

std::vector<Vec3> open3d_normals(const Case& c, double& ms) {
  open3d::geometry::PointCloud cloud;
  for (const Vec3& p : c.points) cloud.points_.emplace_back(p[0], p[1], p[2]);
  const auto t0 = Clock::now();
  cloud.EstimateNormals(open3d::geometry::KDTreeSearchParamHybrid(3.54, 60));
  ms = ms_since(t0);
  std::vector<Vec3> n;
  for (const auto& v : cloud.normals_) n.push_back({v(0), v(1), v(2)});
  return n;
}

template <typename Tag>
std::vector<Vec3> cgal_normals(const Case& c, double& ms, bool jet) {
  std::vector<PointWithNormal> points;
  for (const Vec3& p : c.points)
    points.push_back({Kernel::Point_3(p[0], p[1], p[2]), Kernel::Vector_3(0, 0, 0)});
  const auto params = CGAL::parameters::point_map(CGAL::First_of_pair_property_map<PointWithNormal>())
                          .normal_map(CGAL::Second_of_pair_property_map<PointWithNormal>());
  const auto t0 = Clock::now();
  if (jet) {
    CGAL::jet_estimate_normals<Tag>(points, 30, params);
  } else {
    CGAL::pca_estimate_normals<Tag>(points, 30, params);
  }
  ms = ms_since(t0);
  std::vector<Vec3> n;
  for (const auto& p : points) n.push_back({p.second.x(), p.second.y(), p.second.z()});
  return n;
}

void report(const Entry& e, double reference_ms) {
  std::printf("| %-38s | %8zu | %9.1f | %8.2f | %6.2f | %6.2f | %6zu |\n", e.name.c_str(), e.stats.count,
              e.ms, e.ms / reference_ms, e.stats.mean, e.stats.p95, e.stats.flips);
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
    entries.push_back({"Open3D EstimateNormals (hybrid r, 60)", open3d_normals, false, true});
    entries.push_back({std::string("CGAL pca_estimate_normals (k 30, ") + cgal_threads + ")",
                       [](const Case& c, double& ms) { return cgal_normals<CgalTag>(c, ms, false); }, false,
                       true});
    entries.push_back({std::string("CGAL jet_estimate_normals (k 30, ") + cgal_threads + ")",
                       [](const Case& c, double& ms) { return cgal_normals<CgalTag>(c, ms, true); }, false,
                       true});

    for (int round = 0; round < rounds; ++round)
      for (Entry& e : entries) {
        double total = 0;
        for (const Case& c : cases) {
          double ms = 0;
          const std::vector<Vec3> n = e.run(c, ms);
          total += ms;
          if (round > 0) continue;
          for (std::size_t i = 0; i < n.size(); ++i) {
            double err = angle_degrees(n[i], c.truths[i]);
            if (!e.oriented || c.unsigned_voxels[i]) err = std::min(err, 180 - err);
            e.errors.push_back(err);
          }
        }
        e.round_ms.push_back(total);
      }
    for (Entry& e : entries) {
      e.ms = median(e.round_ms);
      e.stats = error_stats(e.errors);
    }

    std::printf(
        "\n%s shapes (%zu), r = 3.54 for voxnorm and Open3D's radius, k = 30 for CGAL; ms: median of %d "
        "rounds\n\n",
        group, cases.size(), rounds);
    std::printf("| %-38s | %8s | %9s | %8s | %6s | %6s | %6s |\n|---|---|---|---|---|---|---|\n", "method",
                "voxels", "ms", "÷ default", "mean", "p95", "flips");
    const double reference = entries[1].ms;  // voxnorm default on all cores
    for (const Entry& e : entries) report(e, reference);

    // The target: the fastest peer's time ÷ voxnorm's, voxnorm at equal or better accuracy.
    const Entry* fastest_peer = nullptr;
    for (const Entry& e : entries)
      if (e.peer && (!fastest_peer || e.ms < fastest_peer->ms)) fastest_peer = &e;
    const Entry* fastest_ours = nullptr;
    for (const Entry& e : entries)
      if (!e.peer && e.stats.mean <= fastest_peer->stats.mean && (!fastest_ours || e.ms < fastest_ours->ms))
        fastest_ours = &e;
    std::printf("\nfastest peer (%s, %.1f ms, %.2f°) ÷ voxnorm default on %u threads (%.2f°): %.2f",
                fastest_peer->name.c_str(), fastest_peer->ms, fastest_peer->stats.mean, cores,
                entries[1].stats.mean, fastest_peer->ms / reference);
    if (fastest_ours)
      std::printf("; ÷ the fastest voxnorm method at equal or better accuracy (%s, %.2f°): %.2f",
                  fastest_ours->name.c_str(), fastest_ours->stats.mean, fastest_peer->ms / fastest_ours->ms);
    std::printf("\n");
  }
  return 0;
}
