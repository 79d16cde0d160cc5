// Internal interface of the estimators: one function per method, called on a slice of voxels.
#pragma once

#include <array>
#include <span>

#include "voxnorm/normals.hpp"

namespace voxnorm::detail {

// The paper's tangent-plane method (tangent.cpp).
class TangentPlaneEstimator {
 public:
  TangentPlaneEstimator(const Surface& surface, double radius);
  Vec3 normal_at(int x, int y, int z, std::vector<int>& scratch) const;
  std::size_t cache_cells() const { return kernel_.size(); }
  std::size_t ball_cells() const { return ball_.size(); }

 private:
  const Surface& surface_;
  int reach_;                 // ⌊r⌋: the kernel cache spans (2⌊r⌋+1)³ cells
  std::vector<Vec3> kernel_;  // (c−p)/|c−p|³ for offsets d = p − c with 0 < |d| ≤ r, else 0
  std::vector<std::array<int, 3>> ball_;  // offsets with a non-zero kernel, in cache order
  std::vector<int> ball_cache_index_;
};

// Points away from the solid mass of the 26 neighbours, else along the open faces, else +z:
// the fallback for voxels whose neighbourhood gives no direction (isolated voxels, needles).
Vec3 local_mass_fallback(const Surface& surface, int x, int y, int z);

// Chooses the sign of an unsigned direction by casting rays both ways from the voxel centre and
// counting solid cells (paper §2.4): the side with fewer solids is outside.
Vec3 orient_by_ray_count(const Surface& surface, int x, int y, int z, Vec3 n);

}  // namespace voxnorm::detail
