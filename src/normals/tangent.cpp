// The paper's tangent-plane normals ("Finding Surface Normals From Voxels", §2.3-2.5), following
// Voxel Section Editor III where the paper leaves a gap (../shared/docs/normal-estimation.md §1.3).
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
        ball_.push_back({dx, dy, dz});
        ball_cache_index_.push_back(index);
      }
}

Vec3 TangentPlaneEstimator::normal_at(int x, int y, int z, Scratch& scratch) const {
  std::vector<int>& selection = scratch.indices;
  // §2.3: the neighbourhood is the surface voxels in the ball (VXLSE 1.4x: the shell cells).
  selection.clear();
  Vec3 variation{0, 0, 0};
  for (std::size_t i = 0; i < ball_.size(); ++i) {
    const auto& d = ball_[i];
    const int px = x + d[0], py = y + d[1], pz = z + d[2];
    if (px < 0 || py < 0 || pz < 0 || px >= surface_.nx() || py >= surface_.ny() || pz >= surface_.nz()) continue;
    if (!surface_.in_shell(px, py, pz)) continue;
    selection.push_back(static_cast<int>(i));
    const Vec3& k = kernel_[ball_cache_index_[i]];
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
  for (int i : selection) {
    const auto& d = ball_[i];
    const Vec3& k = kernel_[ball_cache_index_[i]];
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
