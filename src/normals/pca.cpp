// `pca`: the plane fitted to the centres of the nearby surface voxels (as point-cloud tools do:
// smallest eigenvector of their covariance), oriented toward the outside. Uses the voxels with an
// outside face, so the fitted points lie on one sheet.
#include "estimators.hpp"

namespace voxnorm::detail {
namespace {

class PcaEstimator : public Estimator {
 public:
  PcaEstimator(const Surface& surface, double radius) : surface_(surface), ball_(ball_offsets(radius)) {}
  Vec3 normal_at(int x, int y, int z, Scratch& scratch) const override {
    OffsetMoments m;
    if (face_exposed(x, y, z)) m.add(0, 0, 0);
    for (const BallOffset& o : ball_)
      if (in_grid(surface_, x + o.dx, y + o.dy, z + o.dz) && face_exposed(x + o.dx, y + o.dy, z + o.dz)) m.add(o.dx, o.dy, o.dz);
    if (m.count < 3) return local_mass_fallback(surface_, x, y, z);
    return orient_to_outside(surface_, ball_, x, y, z, smallest_eigenvector(m.covariance()), scratch.outside);
  }

 private:
  bool face_exposed(int x, int y, int z) const {
    if (!surface_.inside(x, y, z)) return false;
    const int d[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    for (const auto& o : d)
      if (!inside_cell(surface_, x + o[0], y + o[1], z + o[2]) &&
          (!in_grid(surface_, x + o[0], y + o[1], z + o[2]) || surface_.outside_cell(x + o[0], y + o[1], z + o[2])))
        return true;
    return false;
  }
  const Surface& surface_;
  std::vector<BallOffset> ball_;
};

}  // namespace

std::unique_ptr<Estimator> make_pca(const Surface& surface, double radius) {
  return std::make_unique<PcaEstimator>(surface, radius);
}

}  // namespace voxnorm::detail
