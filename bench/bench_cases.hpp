// The benchmark cases shared by the Google Benchmark target and the table command: two real
// models of Kirov size from ../shared/data (when present) and spheres that scale from 10³ to 10⁶
// surface voxels.
#pragma once

#include <cmath>
#include <filesystem>
#include <optional>
#include <string>

#include "voxnorm/files.hpp"
#include "voxnorm/formats.hpp"
#include "voxnorm/shapes.hpp"

namespace voxnorm::bench {

inline std::filesystem::path shared_vxl_dir() {
  const char* env = std::getenv("VOXNORM_SHARED_DATA");
  return std::filesystem::path(env ? env : VOXNORM_SHARED_DATA_DEFAULT) / "vxl";
}

// A real model by file stem (e.g. "ta_omcv"), or nullopt when the shared data is absent.
inline std::optional<Model> load_shared_model(const std::string& stem) {
  const auto path = shared_vxl_dir() / (stem + ".vxl");
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return std::nullopt;
  return read_vxl(read_file(path), path.string());
}

// A solid sphere with about `surface_voxels` voxels in its 26-shell (≈ 4πR²·1.6).
inline Model sphere_model(double surface_voxels) {
  const double radius = std::sqrt(surface_voxels / (4 * M_PI * 1.6));
  const int n = static_cast<int>(2 * radius) + 6;
  const double c = n / 2.0 + 0.37;
  Model m;
  Section s;
  s.set_name("SPHERE");
  s.grid = digitize([&](const Vec3& p) { return std::hypot(p[0] - c, p[1] - c, p[2] - c) - radius; }, n, n, n,
                    [](int, int, int) { return std::uint8_t{1}; });
  m.sections.push_back(std::move(s));
  return m;
}

}  // namespace voxnorm::bench
