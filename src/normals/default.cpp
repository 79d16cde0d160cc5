// `default`: the most accurate estimator voxnorm has. Two Gaussian-weighted moments of the solid
// cells around the voxel (σ = r / 2):
//  * the first moment (minus the gradient of the smoothed occupancy) is the most accurate
//    direction where the ball sees one side of the surface;
//  * the covariance's smallest eigenvector, oriented toward the outside, still finds the plane
//    where the ball sees both sides of a thin part (plates, shells, legs), where the first
//    moment shrinks toward zero and turns unreliable.
// They are blended by how much of the first moment a flat one-sided surface would give
// (ρ = |M1| / M1_flat): ρ ≥ 0.6 uses the first moment alone, ρ ≤ 0.2 the covariance alone.
#include <algorithm>

#include "estimators.hpp"

namespace voxnorm::detail {
namespace {

class DefaultEstimator : public Estimator {
 public:
  DefaultEstimator(const Surface& surface, double radius) : surface_(surface) {
    const double sigma = radius / 2.0;
    ball_ = ball_offsets(std::min(3 * sigma, radius + 2));
    for (const BallOffset& o : ball_) weight_.push_back(std::exp(-o.length * o.length / (2 * sigma * sigma)));
    // The first moment of a flat half-space through the voxel (cells with dz ≤ 0 solid).
    for (std::size_t i = 0; i < ball_.size(); ++i)
      if (ball_[i].dz < 0) flat_moment_ += -ball_[i].dz * weight_[i];
    orientation_ball_ = ball_offsets(radius);
  }

  Vec3 normal_at(int x, int y, int z, Scratch&) const override {
    double mass = 1;  // the voxel itself, weight 1 at offset 0
    Vec3 first{0, 0, 0};
    std::array<double, 9> second{};
    for (std::size_t i = 0; i < ball_.size(); ++i) {
      const BallOffset& o = ball_[i];
      if (!inside_cell(surface_, x + o.dx, y + o.dy, z + o.dz)) continue;
      const double w = weight_[i];
      const double d[3] = {double(o.dx), double(o.dy), double(o.dz)};
      mass += w;
      for (int a = 0; a < 3; ++a) {
        first[a] += w * d[a];
        for (int b = a; b < 3; ++b) second[3 * a + b] += w * d[a] * d[b];
      }
    }
    const Vec3 moment{-first[0], -first[1], -first[2]};
    const double reliability = std::sqrt(dot(moment, moment)) / flat_moment_;
    const double blend = std::clamp((reliability - 0.2) / 0.4, 0.0, 1.0);
    const Vec3 mass_normal = normalized_or_zero(moment);
    if (blend >= 1.0) return mass_normal;

    for (int a = 0; a < 3; ++a)
      for (int b = a; b < 3; ++b) {
        second[3 * a + b] = second[3 * a + b] / mass - first[a] * first[b] / (mass * mass);
        second[3 * b + a] = second[3 * a + b];
      }
    // The sign comes from the outside cells around the voxel, never from the mass moment: on a
    // thin curved shell the moment leans toward the convex side whichever side the voxel is on.
    const Vec3 plane_normal = orient_to_outside(surface_, orientation_ball_, x, y, z, smallest_eigenvector(second));
    if (dot(plane_normal, mass_normal) <= 0) return plane_normal;
    const Vec3 mixed{blend * mass_normal[0] + (1 - blend) * plane_normal[0],
                     blend * mass_normal[1] + (1 - blend) * plane_normal[1],
                     blend * mass_normal[2] + (1 - blend) * plane_normal[2]};
    const Vec3 n = normalized_or_zero(mixed);
    return n == Vec3{0, 0, 0} ? local_mass_fallback(surface_, x, y, z) : n;
  }

 private:
  const Surface& surface_;
  std::vector<BallOffset> ball_, orientation_ball_;
  std::vector<double> weight_;
  double flat_moment_ = 0;
};

}  // namespace

std::unique_ptr<Estimator> make_default(const Surface& surface, double radius) {
  return std::make_unique<DefaultEstimator>(surface, radius);
}

}  // namespace voxnorm::detail
