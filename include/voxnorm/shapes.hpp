// Synthetic shapes digitized into voxel grids: the project's own fixtures for tests, the accuracy
// evaluation and the bundled example model. A cell is solid when its centre is inside the shape.
#pragma once

#include <functional>

#include "voxnorm/model.hpp"
#include "voxnorm/normal_table.hpp"

namespace voxnorm {

// Signed implicit function: negative inside. Evaluated at voxel centres (x + 0.5, y + 0.5, z + 0.5).
using Implicit = std::function<double(const Vec3&)>;

// Marks every cell of an nx × ny × nz grid whose centre is inside; `colour` picks the colour
// index per solid cell (normal indices stay 0).
VoxelGrid digitize(const Implicit& shape, int nx, int ny, int nz,
                   const std::function<std::uint8_t(int, int, int)>& colour);

// A two-section demo vehicle (hull and turret with a barrel), normals all 0, with a one-frame
// HVA. Used by the README demo and by CLI tests.
struct ExampleModel {
  Model model;
  Animation animation;
};
ExampleModel make_example_model();

}  // namespace voxnorm
