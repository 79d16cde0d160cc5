// peers_bench [--meshes DIR]: voxnorm against the normal estimators of Open3D (EstimateNormals)
// and CGAL (pca_estimate_normals, jet_estimate_normals) on the same surface voxel centres, with
// time and accuracy against the evaluation's ground truth, in one run. Built only when Open3D
// and CGAL are installed (libopen3d-dev, libcgal-dev).
//
// The peers return unoriented normals, so their errors are taken without sign (min(e, 180° − e));
// voxnorm's are signed, which is the stricter measure.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/jet_estimate_normals.h>
#include <CGAL/pca_estimate_normals.h>
#include <CGAL/property_map.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/geometry/PointCloud.h>

#include "voxnorm/evaluation.hpp"

namespace {

using namespace voxnorm;
using Clock = std::chrono::steady_clock;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using PointWithNormal = std::pair<Kernel::Point_3, Kernel::Vector_3>;

struct Case {
  std::vector<Vec3> points, truths;
  std::vector<std::array<int, 3>> voxels;
  const TruthShape* shape;
  std::unique_ptr<Surface> surface;
};

struct Tally {
  double ms = 0;
  std::vector<double> errors;
};

double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

void add_errors(Tally& tally, const Case& c, const std::vector<Vec3>& normals, bool signed_error) {
  for (std::size_t i = 0; i < normals.size(); ++i) {
    double e = angle_degrees(normals[i], c.truths[i]);
    if (!signed_error || c.shape->sign_agnostic) e = std::min(e, 180 - e);
    tally.errors.push_back(e);
  }
}

void report(const char* name, const Tally& t, double reference_ms) {
  const ErrorStats s = error_stats(t.errors);
  std::printf("| %-34s | %8zu | %9.1f | %7.1f× | %6.2f | %6.2f | %6zu |\n", name, s.count, t.ms, t.ms / reference_ms, s.mean,
              s.p95, s.flips);
}

}  // namespace

int main(int argc, char** argv) {
  std::string meshes;
  for (int i = 1; i < argc; ++i)
    if (!std::strcmp(argv[i], "--meshes") && i + 1 < argc) meshes = argv[++i];
  std::vector<TruthShape> shapes = standard_shapes(false);
  if (!meshes.empty())
    for (const auto& e : std::filesystem::directory_iterator(meshes))
      if (e.path().extension() == ".off") shapes.push_back(voxelize_mesh(read_off(e.path()), 64, "mesh " + e.path().stem().string()));

  for (const char* group : {"smooth", "meshes"}) {
    std::vector<Case> cases;
    for (const TruthShape& s : shapes) {
      const bool is_mesh = s.family.rfind("mesh", 0) == 0;
      const bool smooth = s.family == "sphere" || s.family == "torus" || s.family == "ellipsoid";
      if (std::string(group) == "smooth" ? !smooth : !is_mesh) continue;
      Case c;
      c.shape = &s;
      c.surface = std::make_unique<Surface>(s.grid, ShellPolicy::shell26);
      for (const auto& v : c.surface->shell()) {
        const Vec3 centre{v[0] + 0.5, v[1] + 0.5, v[2] + 0.5};
        c.voxels.push_back(v);
        c.points.push_back(centre);
        c.truths.push_back(s.truth(centre));
      }
      cases.push_back(std::move(c));
    }
    if (cases.empty()) continue;
    std::printf("\n%s shapes (%zu), r = 3.54 for voxnorm and Open3D's radius, k = 30 for CGAL\n\n", group, cases.size());
    std::printf("| %-34s | %8s | %9s | %8s | %6s | %6s | %6s |\n|---|---|---|---|---|---|---|\n", "method", "voxels", "ms", "÷ voxnorm",
                "mean", "p95", "flips");
    Tally ours1, ours2, ours_unsigned, open3d, cgal_pca, cgal_jet;
    for (const Case& c : cases) {
      for (unsigned threads : {1u, 2u}) {
        NormalOptions o;
        o.threads = threads;
        auto t0 = Clock::now();
        const auto n = estimate_normals(*c.surface, c.voxels, o);
        (threads == 1 ? ours1 : ours2).ms += ms_since(t0);
        add_errors(threads == 1 ? ours1 : ours2, c, n, true);
        if (threads == 1) add_errors(ours_unsigned, c, n, false);
      }
      {
        open3d::geometry::PointCloud cloud;
        for (const Vec3& p : c.points) cloud.points_.emplace_back(p[0], p[1], p[2]);
        auto t0 = Clock::now();
        cloud.EstimateNormals(open3d::geometry::KDTreeSearchParamHybrid(3.54, 60));
        open3d.ms += ms_since(t0);
        std::vector<Vec3> n;
        for (const auto& v : cloud.normals_) n.push_back({v(0), v(1), v(2)});
        add_errors(open3d, c, n, false);
      }
      for (int jet = 0; jet < 2; ++jet) {
        std::vector<PointWithNormal> points;
        for (const Vec3& p : c.points) points.push_back({Kernel::Point_3(p[0], p[1], p[2]), Kernel::Vector_3(0, 0, 0)});
        const auto params = CGAL::parameters::point_map(CGAL::First_of_pair_property_map<PointWithNormal>())
                                .normal_map(CGAL::Second_of_pair_property_map<PointWithNormal>());
        auto t0 = Clock::now();
        if (jet) {
          CGAL::jet_estimate_normals<CGAL::Sequential_tag>(points, 30, params);
        } else {
          CGAL::pca_estimate_normals<CGAL::Sequential_tag>(points, 30, params);
        }
        (jet ? cgal_jet : cgal_pca).ms += ms_since(t0);
        std::vector<Vec3> n;
        for (const auto& p : points) n.push_back({p.second.x(), p.second.y(), p.second.z()});
        add_errors(jet ? cgal_jet : cgal_pca, c, n, false);
      }
    }
    report("voxnorm default, 1 thread", ours1, ours1.ms);
    report("voxnorm default, 2 threads", ours2, ours1.ms);
    ours_unsigned.ms = ours1.ms;  // the same run, scored like the peers
    report("voxnorm default, scored without sign", ours_unsigned, ours1.ms);
    report("Open3D EstimateNormals (hybrid r, 60)", open3d, ours1.ms);
    report("CGAL pca_estimate_normals (k 30)", cgal_pca, ours1.ms);
    report("CGAL jet_estimate_normals (k 30)", cgal_jet, ours1.ms);
  }
  return 0;
}
