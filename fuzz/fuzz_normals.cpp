// libFuzzer target for the estimators: any occupancy of a small grid, any method, radius, shell
// policy and summation must give a finite unit normal for every shell voxel, and the same normals
// on one thread as on two (the library promises that the thread count never changes a result).
// The first bytes choose the settings and the grid's size; the rest are the occupancy bits.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "voxnorm/normals.hpp"
#include "voxnorm/surface.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 6) return 0;
  const int nx = 1 + data[0] % 20, ny = 1 + data[1] % 20, nz = 1 + data[2] % 20;
  const auto methods = voxnorm::all_normal_methods();
  voxnorm::NormalOptions options;
  options.method = methods[data[3] % methods.size()];
  options.radius = 1 + (data[4] % 128) / 16.0;  // 1 .. 8.9
  options.shell = data[5] & 1 ? voxnorm::ShellPolicy::face : voxnorm::ShellPolicy::shell26;
  const voxnorm::Summation summations[] = {voxnorm::Summation::automatic, voxnorm::Summation::direct,
                                           voxnorm::Summation::rows, voxnorm::Summation::grid,
                                           voxnorm::Summation::fft};
  options.summation = summations[(data[5] >> 1) % 5];
  if (!voxnorm::summation_available(options.summation)) options.summation = voxnorm::Summation::automatic;
  voxnorm::VoxelGrid grid(nx, ny, nz);
  std::size_t bit = 0;
  for (int z = 0; z < nz; ++z)
    for (int y = 0; y < ny; ++y)
      for (int x = 0; x < nx; ++x, ++bit) {
        const std::size_t byte = 6 + bit / 8;
        if (byte < size && (data[byte] >> (bit % 8) & 1)) grid.set(x, y, z, {1, 0});
      }
  const voxnorm::Surface surface(grid, options.shell, 1);
  options.threads = 1;
  const std::vector<voxnorm::Vec3> one = voxnorm::estimate_normals(surface, surface.shell(), options);
  if (one.size() != surface.shell().size()) __builtin_trap();
  for (const voxnorm::Vec3& n : one) {
    const double length = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (!(std::abs(length - 1) < 1e-6)) __builtin_trap();  // not a unit vector, or not finite
  }
  options.threads = 2;
  if (voxnorm::estimate_normals(surface, surface.shell(), options) != one) __builtin_trap();
  return 0;
}
