// The paper's tangent-plane normals ("Finding Surface Normals From Voxels", §2.3-2.5), following
// Voxel Section Editor III where the paper leaves a gap (../shared/docs/normal-estimation.md §1.3).
#include <algorithm>
#include <cmath>

#include "estimators.hpp"

namespace voxnorm::detail {
namespace {

Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }

}  // namespace

TangentPlaneEstimator::TangentPlaneEstimator(const Surface& surface, double radius)
    : surface_(surface), reach_(static_cast<int>(std::floor(radius))) {
  // Paper §2.5: the derivative kernel is computed once and cached in a (2⌊r⌋+1)³ grid. The
  // paper's formula (2) is the derivative of 1/|c−p|; VXLSE stores −d/|d|³ = (c−p)/|c−p|³.
  const int side = 2 * reach_ + 1;
  kernel_.assign(static_cast<std::size_t>(side) * side * side, Vec3{0, 0, 0});
  for (int dz = -reach_; dz <= reach_; ++dz)
    for (int dy = -reach_; dy <= reach_; ++dy)
      for (int dx = -reach_; dx <= reach_; ++dx) {
        const double d2 = dx * dx + dy * dy + dz * dz;
        if (d2 == 0 || d2 > radius * radius) continue;  // Euclidean ball, centre excluded
        const double inv3 = 1.0 / (d2 * std::sqrt(d2));
        const int index = (dx + reach_) + side * ((dy + reach_) + side * (dz + reach_));
        kernel_[index] = {-dx * inv3, -dy * inv3, -dz * inv3};
        ++ball_cells_;
      }
}

Vec3 TangentPlaneEstimator::normal_at(int x, int y, int z, Scratch& scratch) const {
  std::vector<int>& selection = scratch.indices;
  // §2.3: the neighbourhood is the surface voxels in the ball (VXLSE 1.4x: the shell cells).
  selection.clear();
  Vec3 variation{0, 0, 0};
  // The ball, clipped to the section's grid (same order as the cache: z, then y, then x), so a
  // large radius costs at most the grid's cells per voxel, not the whole ball's.
  const int side = 2 * reach_ + 1;
  for (int dz = std::max(-reach_, -z); dz <= std::min(reach_, surface_.nz() - 1 - z); ++dz)
    for (int dy = std::max(-reach_, -y); dy <= std::min(reach_, surface_.ny() - 1 - y); ++dy)
      for (int dx = std::max(-reach_, -x); dx <= std::min(reach_, surface_.nx() - 1 - x); ++dx) {
        if (!surface_.in_shell(x + dx, y + dy, z + dz)) continue;
        const int index = (dx + reach_) + side * ((dy + reach_) + side * (dz + reach_));
        const Vec3& k = kernel_[index];
        if (k[0] == 0 && k[1] == 0 && k[2] == 0) continue;  // outside the ball, or the voxel itself
        selection.push_back(index);
        for (int a = 0; a < 3; ++a) variation[a] += std::abs(k[a]);  // Σ positive − Σ negative
      }
  if (selection.empty()) return local_mass_fallback(surface_, x, y, z);  // isolated voxel

  // The two axes of highest variation are "locked": the plane spreads along them.
  int normal_axis = 0;
  for (int a = 1; a < 3; ++a)
    if (variation[a] < variation[normal_axis]) normal_axis = a;
  const int a0 = normal_axis == 0 ? 1 : 0;
  const int a1 = normal_axis == 2 ? 1 : 2;

  // Four quarter sums of the kernel, split at the voxel itself on the two locked axes (VXLSE
  // 1.37 and 1.4x); cells on a split line belong to both halves, as in VXLSE. The third axis is
  // integrated whole.
  Vec3 south_west{0, 0, 0}, north_west{0, 0, 0}, south_east{0, 0, 0}, north_east{0, 0, 0};
  for (int index : selection) {
    const int d[3] = {index % side - reach_, (index / side) % side - reach_, index / (side * side) - reach_};
    const Vec3& k = kernel_[index];
    auto add = [&k](Vec3& v) {
      for (int a = 0; a < 3; ++a) v[a] += k[a];
    };
    if (d[a0] <= 0 && d[a1] <= 0) add(south_west);
    if (d[a0] <= 0 && d[a1] >= 0) add(north_west);
    if (d[a0] >= 0 && d[a1] <= 0) add(south_east);
    if (d[a0] >= 0 && d[a1] >= 0) add(north_east);
  }
  // §2.4: the normal is the cross product of three vertices: VXLSE's (NE−SE)×(SW−SE), then the
  // other three corners in turn when that one is zero. All four have the same orientation.
  const Vec3 candidates[4] = {
      cross(sub(north_east, south_east), sub(south_west, south_east)),
      cross(sub(north_west, north_east), sub(south_east, north_east)),
      cross(sub(south_west, north_west), sub(north_east, north_west)),
      cross(sub(south_east, south_west), sub(north_west, south_west)),
  };
  for (const Vec3& c : candidates) {
    const double length = norm(c);
    if (length > 1e-12) {
      return orient_by_ray_count(surface_, x, y, z, {c[0] / length, c[1] / length, c[2] / length});
    }
  }
  // A needle or a lone line of voxels: no plane. Documented fallback (the paper has none).
  return local_mass_fallback(surface_, x, y, z);
}

}  // namespace voxnorm::detail
