// Accuracy against ground truth: digitized shapes whose true normal is known everywhere, and the
// angular error statistics of an estimator on them (the engine of `voxnorm eval`).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "voxnorm/normals.hpp"

namespace voxnorm {

struct TruthShape {
  std::string family;  // "sphere", "torus", "ellipsoid", "plate", "bowl", "cube-face", ...
  std::string name;    // with its parameters, e.g. "sphere R16"
  VoxelGrid grid;
  // The true outward unit normal for a voxel centre (cell coordinates + 0.5).
  std::function<Vec3(const Vec3&)> truth;
  bool sign_agnostic = false;  // 1-voxel plates: both sides are outside
  // Which shell voxels are evaluated (all of them when empty).
  std::function<bool(int, int, int)> include;
};

// The seed of the standard shape set's random rotations and sub-voxel offsets (docs/accuracy.md's).
inline constexpr std::uint32_t standard_shapes_seed = 20071010;

// The standard shape set, its random rotations and sub-voxel offsets drawn from `seed` (another
// seed: the same shapes, placed anew). `fast` keeps one small instance per family (for tests).
std::vector<TruthShape> standard_shapes(bool fast, std::uint32_t seed = standard_shapes_seed);
// Shape families outside the accuracy issue's list, for telling whether a method generalizes
// (`voxnorm eval --extra`): boxes with rounded edges, capped cylinders, truncated cones (an acute
// and an obtuse rim) and rods 1.5–3 in radius, each from an exact distance, the truth its
// gradient (at a sharp edge the nearer face's normal, as on a mesh). Placed at random from `seed`.
std::vector<TruthShape> extra_shapes(bool fast, std::uint32_t seed = standard_shapes_seed);

struct ErrorStats {
  std::size_t count = 0;
  double mean = 0, median = 0, p95 = 0, max = 0;
  std::size_t flips = 0;  // error > 90°
};

ErrorStats error_stats(std::vector<double> errors_deg);

// Which of the shape's evaluated voxels (its shell in order, `include` applied) are scored
// without the sign, because both of their sides face the outside: the shape says so (plates),
// the voxel has outside cells one step along +truth and −truth (a part one voxel thick), or it
// is in the exact middle of its digitized wall along the truth (the line through its centre
// leaves the solid at the same distance both ways).
std::vector<bool> scored_without_sign(const TruthShape& shape, ShellPolicy shell = ShellPolicy::shell26);
// Which of the shape's evaluated voxels have cells that contradict the truth: the line through the
// voxel's centre leaves the solid at least one voxel sooner against the truth than along it, so
// the voxels put the nearer outside on the other side. On a voxelized mesh this happens where the
// nearest triangle belongs to another part of the surface than the one the voxel touches (a thin
// slot, a sharp edge); an estimator that reads only the voxels points the other way there.
std::vector<bool> voxels_contradict_truth(const TruthShape& shape, ShellPolicy shell = ShellPolicy::shell26);
// Angular errors (degrees) of `options` on a shape's evaluated voxels; with `table`, of the
// snapped direction. `oracle` measures the true normal itself (snapped: the table's floor).
std::vector<double> shape_errors(const TruthShape& shape, const NormalOptions& options,
                                 const NormalTable* table = nullptr, bool oracle = false);

double angle_degrees(const Vec3& a, const Vec3& b);

// A closed triangle mesh, faces oriented outward.
struct Mesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<int, 3>> triangles;
};
// Reads an OFF file (polygons are split into triangles; faces are turned outward when the mesh
// is oriented inward). Throws Error naming the file.
Mesh read_off(const std::filesystem::path& path);
// Voxelizes with `resolution` voxels on the longest axis (solid where the voxel centre is inside);
// the truth of a voxel is the normal of the nearest triangle.
TruthShape voxelize_mesh(const Mesh& mesh, int resolution, const std::string& name);

// One line of the accuracy table: a method on a family of shapes, unquantized and snapped.
struct EvaluationRow {
  std::string method, family;
  ErrorStats raw, ra2, ts;
  double ra2_floor = 0, ts_floor = 0;  // mean error of snapping the true normal itself
  // Voxels whose cells contradict the truth (voxels_contradict_truth), and how many of raw.flips
  // are among them.
  std::size_t contradicted = 0, contradicted_flips = 0;
};
// Evaluates every method on every shape, pooling the voxels of shapes of the same family.
std::vector<EvaluationRow> evaluate(const std::vector<TruthShape>& shapes,
                                    std::span<const NormalMethod> methods, double radius,
                                    ShellPolicy shell = ShellPolicy::shell26);

namespace detail {
// The truth of the ellipsoids and superellipsoids: the (unnormalized) outward normal of the
// surface Σ|x_k/axes_k|ᵖ = 1 (p ≥ 2) at its point closest to q.
Vec3 closest_point_normal(const Vec3& q, const Vec3& axes, double p);
}  // namespace detail

}  // namespace voxnorm
