// Digitization of implicit shapes and the bundled example model.
#include <algorithm>
#include <cmath>

#include "voxnorm/shapes.hpp"

namespace voxnorm {

VoxelGrid digitize(const Implicit& shape, int nx, int ny, int nz,
                   const std::function<std::uint8_t(int, int, int)>& colour) {
  VoxelGrid grid(nx, ny, nz);
  for (int z = 0; z < nz; ++z)
    for (int y = 0; y < ny; ++y)
      for (int x = 0; x < nx; ++x)
        if (shape({x + 0.5, y + 0.5, z + 0.5}) < 0) grid.set(x, y, z, Voxel{colour(x, y, z), 0});
  return grid;
}

namespace {

double box_distance(const Vec3& p, const Vec3& centre, const Vec3& half, double rounding) {
  double outside = 0, inside = -1e9;
  for (int k = 0; k < 3; ++k) {
    const double d = std::abs(p[k] - centre[k]) - (half[k] - rounding);
    outside += std::max(d, 0.0) * std::max(d, 0.0);
    inside = std::max(inside, d);
  }
  return std::sqrt(outside) + std::min(inside, 0.0) - rounding;
}

Section make_section(const char* name, std::uint32_t number, VoxelGrid grid) {
  Section s;
  s.set_name(name);
  s.number = number;
  s.unknown1 = 1;
  s.unknown2 = 2;
  s.normal_type = 4;
  s.min_bounds = {-grid.nx() / 2.0f, -grid.ny() / 2.0f, 0.0f};
  s.max_bounds = {grid.nx() / 2.0f, grid.ny() / 2.0f, static_cast<float>(grid.nz())};
  s.grid = std::move(grid);
  return s;
}

}  // namespace

ExampleModel make_example_model() {
  ExampleModel example;
  Model& m = example.model;
  // A grey-green ramp at 32..47 and a house-colour ramp at 16..31, as unit palettes have.
  PaletteBlock& p = m.palettes[0];
  for (int i = 0; i < 256; ++i) {
    const int level = (i % 16) * 12 + 40;
    const bool house = i >= 16 && i < 32;
    p.rgb[3 * i + 0] = static_cast<std::uint8_t>(house ? std::min(255, level + 40) : level * 7 / 10);
    p.rgb[3 * i + 1] = static_cast<std::uint8_t>(house ? level / 4 : level * 8 / 10);
    p.rgb[3 * i + 2] = static_cast<std::uint8_t>(house ? level / 4 : level * 6 / 10);
  }
  // Hull: a rounded box with a sloped front, tracks as darker boxes on the sides.
  const Implicit hull = [](const Vec3& q) {
    const double body = box_distance(q, {20, 12, 5.5}, {17, 8, 4.5}, 1.5);
    const double slope = (q[0] - 30) * 0.6 + (q[2] - 8);  // cut the front top corner
    const double tracks = std::min(box_distance(q, {20, 3, 3}, {19, 3, 3}, 2.5), box_distance(q, {20, 21, 3}, {19, 3, 3}, 2.5));
    return std::min(std::max(body, slope), tracks);
  };
  m.sections.push_back(make_section("BODY", 0, digitize(hull, 40, 24, 10, [](int, int y, int z) {
                                      return static_cast<std::uint8_t>((y < 6 || y >= 18) ? 36 : 40 + z / 3);
                                    })));
  // Turret: a flattened dome with a barrel along +x.
  const Implicit turret = [](const Vec3& q) {
    const double dx = (q[0] - 9) / 7.5, dy = (q[1] - 8) / 7.5, dz = q[2] / 6.5;
    const double dome = std::sqrt(dx * dx + dy * dy + dz * dz) - 1.0;
    const double barrel_radius = std::hypot(q[1] - 8, q[2] - 3.5) - 1.6;
    const double barrel = std::max(barrel_radius, std::max(10 - q[0], q[0] - 27));
    return std::min(dome * 6.5, barrel);
  };
  m.sections.push_back(make_section("TURRET", 1, digitize(turret, 28, 16, 7, [](int x, int, int) {
                                      return static_cast<std::uint8_t>(x > 16 ? 34 : 20 + x / 2);
                                    })));
  Animation& a = example.animation;
  a.frame_count = 1;
  a.raw_section_names.resize(2);
  for (std::size_t s = 0; s < 2; ++s) a.raw_section_names[s] = m.sections[s].raw_name;
  a.matrices = {{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0}, {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 10 * 12.0f}};
  return example;
}

}  // namespace voxnorm
