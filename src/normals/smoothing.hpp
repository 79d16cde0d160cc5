// Neighbour lookups among the shell voxels, and the feature-preserving smoothing of normals that
// `default` applies after its moment estimates (smoothing.cpp).
#pragma once

#include <array>
#include <cstddef>
#include <utility>
#include <vector>

#include "voxnorm/model.hpp"
#include "voxnorm/normal_table.hpp"
#include "voxnorm/surface.hpp"

namespace voxnorm::detail {

// The surface's shell list seen by grid row (y, z): memory proportional to the shell and the
// rows, not to the grid.
class ShellRows {
 public:
  explicit ShellRows(const Surface& surface);
  // Index of (x, y, z) in surface.shell(), or −1.
  std::ptrdiff_t find(int x, int y, int z) const;
  std::pair<std::size_t, std::size_t> row_range(int y, int z) const {
    return {begin_[row(y, z)], begin_[row(y, z) + 1]};
  }
  const std::vector<std::array<int, 3>>& shell() const { return shell_; }
  int ny() const { return surface_.ny(); }
  int nz() const { return surface_.nz(); }

 private:
  std::size_t row(int y, int z) const {
    return static_cast<std::size_t>(y) +
           static_cast<std::size_t>(surface_.ny()) * static_cast<std::size_t>(z);
  }
  const Surface& surface_;
  const std::vector<std::array<int, 3>>& shell_;
  std::vector<std::size_t> begin_;  // per row: index of its first shell voxel; one past the end last
};

// The angle (σ of its Gaussian weight) over which two neighbours' normals stop mixing.
inline constexpr double feature_angle_deg = 20;
// The largest ball the smoothing averages over (voxels).
inline constexpr double smoothing_radius = 4.0;

class FeatureSmoothing {
 public:
  FeatureSmoothing(double radius, double angle_sigma_deg);
  // The smoothed normal of shell voxel i, from the normals of every shell voxel; `disagreement`
  // (1 − cos) is between its estimates at the chosen and the finest scale.
  // Per-thread state that makes consecutive voxels of a row cheap (no search per voxel).
  struct Cursor {
    int x = 0, y = -1, z = -1;
    std::vector<std::size_t> first;
  };
  Vec3 smooth(const ShellRows& rows, const std::vector<Vec3>& normals, std::size_t i, double disagreement,
              Cursor& cursor) const;

 private:
  double angular(double one_minus_cos) const;
  static constexpr int angular_steps = 64, angular_range = 20;
  double radius_, spatial_inverse_, angular_inverse_, full_share_disagreement_;
  std::vector<double> spatial_;        // by squared distance
  std::vector<int> half_width_;        // by row offset (dz, dy)
  std::vector<double> angular_table_;  // exp(−k / angular_steps)
};

inline double FeatureSmoothing::angular(double one_minus_cos) const {
  // exp(−t) for t = (1 − cos θ)/(1 − cos σ), from a table with linear interpolation (relative
  // error below 1e−5); beyond t = 20 the weight is below 2e−9 and taken as 0.
  const double t = std::max(0.0, one_minus_cos * angular_inverse_) * angular_steps;
  if (t >= angular_steps * angular_range) return 0;
  const auto k = static_cast<std::size_t>(t);
  const double f = t - double(k);
  return angular_table_[k] + f * (angular_table_[k + 1] - angular_table_[k]);
}

}  // namespace voxnorm::detail
