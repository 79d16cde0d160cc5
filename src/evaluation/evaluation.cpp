// Ground-truth shapes and error statistics for the accuracy evaluation.
#include "voxnorm/evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "voxnorm/shapes.hpp"

namespace voxnorm {
namespace detail {

// The outward normal at the point of the surface Σ|x_k/a_k|ᵖ = 1 (p ≥ 2: an ellipsoid, or a
// superellipsoid) closest to q. Newton's method on the closest-point conditions q − x = t·∇F(x),
// F(x) = 1, from the radial projection of q, each step halved until the residual shrinks. (The
// implicit gradient at q itself is the normal at the radial projection, which near a curved part
// of an elongated shape is up to several degrees away from the closest point's.)
Vec3 closest_point_normal(const Vec3& q, const Vec3& axes, double p) {
  auto value = [&](const Vec3& x) {
    double f = 0;
    for (int k = 0; k < 3; ++k) f += std::pow(std::abs(x[k] / axes[k]), p);
    return f;
  };
  auto gradient = [&](const Vec3& x) {
    Vec3 g;
    for (int k = 0; k < 3; ++k) {
      const double u = x[k] / axes[k];
      g[k] = p * (u < 0 ? -1 : 1) * std::pow(std::abs(u), p - 1) / axes[k];
    }
    return g;
  };
  const double f0 = value(q);
  if (!(f0 > 0)) return {0, 0, 1};  // the centre: any direction
  Vec3 x;
  for (int k = 0; k < 3; ++k) x[k] = q[k] / std::pow(f0, 1 / p);
  Vec3 g = gradient(x);
  double t = 0;
  {
    double num = 0, den = 0;
    for (int k = 0; k < 3; ++k) num += (q[k] - x[k]) * g[k], den += g[k] * g[k];
    t = num / den;
  }
  auto residual = [&](const Vec3& y, double s, Vec3& r) {
    const Vec3 gy = gradient(y);
    double norm = 0;
    for (int k = 0; k < 3; ++k) r[k] = y[k] + s * gy[k] - q[k], norm += r[k] * r[k];
    const double c = value(y) - 1;
    return norm + c * c;
  };
  Vec3 r;
  double error = residual(x, t, r);
  for (int iteration = 0; iteration < 100 && error > 1e-26; ++iteration) {
    g = gradient(x);
    const double c = value(x) - 1;
    // J = [I + t·H, ∇F; ∇Fᵀ, 0] with H diagonal: the Schur complement gives dt, then dx.
    Vec3 inverse;
    double num = 0, den = 0;
    for (int k = 0; k < 3; ++k) {
      const double u = x[k] / axes[k];
      const double h = p * (p - 1) * std::pow(std::abs(u), p - 2) / (axes[k] * axes[k]);
      inverse[k] = 1 / (1 + t * h);
      num += g[k] * inverse[k] * r[k], den += g[k] * inverse[k] * g[k];
    }
    const double dt = (c - num) / den;
    Vec3 dx;
    for (int k = 0; k < 3; ++k) dx[k] = -inverse[k] * (r[k] + g[k] * dt);
    bool better = false;
    for (double step = 1; step > 1e-6 && !better; step /= 2) {
      const Vec3 y{x[0] + step * dx[0], x[1] + step * dx[1], x[2] + step * dx[2]};
      Vec3 ry;
      const double e = residual(y, t + step * dt, ry);
      if (e < error) x = y, t += step * dt, r = ry, error = e, better = true;
    }
    if (!better) break;
  }
  return gradient(x);
}

}  // namespace detail
namespace {
using detail::closest_point_normal;

using Matrix = std::array<double, 9>;  // row-major rotation

Vec3 mul(const Matrix& m, const Vec3& v) {
  return {m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
          m[6] * v[0] + m[7] * v[1] + m[8] * v[2]};
}
Vec3 mul_transposed(const Matrix& m, const Vec3& v) {
  return {m[0] * v[0] + m[3] * v[1] + m[6] * v[2], m[1] * v[0] + m[4] * v[1] + m[7] * v[2],
          m[2] * v[0] + m[5] * v[1] + m[8] * v[2]};
}
Vec3 unit(const Vec3& v) {
  const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  return n > 0 ? Vec3{v[0] / n, v[1] / n, v[2] / n} : Vec3{0, 0, 1};
}

// A uniformly random rotation (from a random unit quaternion).
Matrix random_rotation(std::mt19937& rng) {
  std::normal_distribution<double> g(0, 1);
  double q[4] = {g(rng), g(rng), g(rng), g(rng)};
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (double& c : q) c /= n;
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  return {1 - 2 * (y * y + z * z), 2 * (x * y - w * z),     2 * (x * z + w * y),
          2 * (x * y + w * z),     1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
          2 * (x * z - w * y),     2 * (y * z + w * x),     1 - 2 * (x * x + y * y)};
}

// A shape given in its own frame (centred at the origin), rotated by R and placed at `centre`.
struct Placed {
  Matrix rotation;
  Vec3 centre;
  Vec3 local(const Vec3& p) const {
    return mul_transposed(rotation, {p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]});
  }
  Vec3 world_direction(const Vec3& d) const { return mul(rotation, d); }
};

TruthShape make(const std::string& family, const std::string& name, int size, const Placed& placed,
                std::function<double(const Vec3&)> local_sdf, std::function<Vec3(const Vec3&)> local_normal) {
  TruthShape s;
  s.family = family;
  s.name = name;
  s.grid = digitize([&](const Vec3& p) { return local_sdf(placed.local(p)); }, size, size, size,
                    [](int, int, int) { return std::uint8_t{1}; });
  s.truth = [placed, local_normal](const Vec3& p) {
    return placed.world_direction(unit(local_normal(placed.local(p))));
  };
  return s;
}

}  // namespace

double angle_degrees(const Vec3& a, const Vec3& b) {
  const double d =
      (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) *
                                                   std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]));
  return std::acos(std::clamp(d, -1.0, 1.0)) * 180.0 / M_PI;
}

std::vector<TruthShape> standard_shapes(bool fast, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> offset(0, 1);
  std::vector<TruthShape> shapes;
  auto placed_in = [&](int size, bool rotate) {
    return Placed{rotate ? random_rotation(rng) : Matrix{1, 0, 0, 0, 1, 0, 0, 0, 1},
                  {size / 2.0 + offset(rng), size / 2.0 + offset(rng), size / 2.0 + offset(rng)}};
  };
  // The points within `radius` of a core curve (its nearest point to q: `core`), rotated at
  // random: tori and capsules.
  auto add_tube = [&](const std::string& family, const std::string& name, int size,
                      std::function<Vec3(const Vec3&)> core, double radius) {
    shapes.push_back(make(
        family, name, size, placed_in(size, true),
        [core, radius](const Vec3& q) {
          const Vec3 c = core(q);
          return std::hypot(q[0] - c[0], q[1] - c[1], q[2] - c[2]) - radius;
        },
        [core](const Vec3& q) {
          const Vec3 c = core(q);
          return Vec3{q[0] - c[0], q[1] - c[1], q[2] - c[2]};
        }));
  };
  const std::vector<double> sphere_radii =
      fast ? std::vector<double>{10} : std::vector<double>{6, 8, 10, 16, 24, 40};
  for (double R : sphere_radii) {
    const int size = static_cast<int>(2 * R) + 10;
    shapes.push_back(make(
        "sphere", "sphere R" + std::to_string(int(R)), size, placed_in(size, false),
        [R](const Vec3& q) { return std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]) - R; },
        [](const Vec3& q) { return q; }));
  }
  const std::vector<double> minor_radii = fast ? std::vector<double>{4, 6} : std::vector<double>{4, 6, 8, 12};
  for (double a : minor_radii) {
    const double major = 2.5 * a;
    const int size = static_cast<int>(2 * (major + a)) + 10;
    auto ring = [major](const Vec3& q) {
      const double rho = std::hypot(q[0], q[1]);
      return rho > 0 ? Vec3{major * q[0] / rho, major * q[1] / rho, 0} : Vec3{major, 0, 0};
    };
    add_tube("torus", "torus a" + std::to_string(int(a)), size, ring, a);
  }
  const std::vector<double> ellipsoid_sizes = fast ? std::vector<double>{14} : std::vector<double>{14, 24};
  for (double s : ellipsoid_sizes) {
    const Vec3 axes{s, 0.7 * s, 0.45 * s};
    const int size = static_cast<int>(2 * s) + 10;
    shapes.push_back(make(
        "ellipsoid", "ellipsoid " + std::to_string(int(s)), size, placed_in(size, true),
        [axes](const Vec3& q) {
          // Scaled so that it is a distance near the surface (the sign is what counts).
          const double k = std::sqrt(q[0] * q[0] / (axes[0] * axes[0]) + q[1] * q[1] / (axes[1] * axes[1]) +
                                     q[2] * q[2] / (axes[2] * axes[2]));
          return (k - 1) * axes[2];
        },
        [axes](const Vec3& q) { return closest_point_normal(q, axes, 2); }));
  }
  // 1-voxel plates (sign-agnostic): axis-aligned, so the digitization is one layer thick.
  {
    TruthShape s;
    s.family = "plate";
    s.name = "plate 24x24x1";
    s.grid = VoxelGrid(30, 30, 5);
    for (int y = 3; y < 27; ++y)
      for (int x = 3; x < 27; ++x) s.grid.set(x, y, 2, {1, 0});
    s.truth = [](const Vec3&) { return Vec3{0, 0, 1}; };
    s.sign_agnostic = true;
    shapes.push_back(std::move(s));
  }
  // Bowls: lower hemispherical shells, 2-4 voxels thick.
  const std::vector<double> thicknesses = fast ? std::vector<double>{3} : std::vector<double>{2, 3, 4};
  for (double t : thicknesses) {
    const double outer = 14, inner = outer - t;
    const int size = static_cast<int>(2 * outer) + 10;
    const Placed placed = placed_in(size, true);
    shapes.push_back(make(
        "bowl", "bowl t" + std::to_string(int(t)), size, placed,
        [outer, inner](const Vec3& q) {
          const double r = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
          return std::max({r - outer, inner - r, q[2]});
        },
        [outer, inner](const Vec3& q) {
          const double r = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
          const double to_outer = outer - r, to_inner = r - inner, to_rim = -q[2];
          if (to_rim <= to_outer && to_rim <= to_inner) return Vec3{0, 0, 1};
          return to_outer <= to_inner ? q : Vec3{-q[0], -q[1], -q[2]};
        }));
    // The rim is a sharp edge with no single true normal (like the cube's edges): the family
    // measures the shell, so voxels within 3 cells of the rim plane are left out.
    shapes.back().include = [placed](int x, int y, int z) {
      return placed.local({x + 0.5, y + 0.5, z + 0.5})[2] < -3;
    };
  }
  // A cube, axis-aligned: face interiors, edges (to the edge bisector) and corners (to the corner
  // bisector) are reported as separate families.
  {
    constexpr int lo = 6, hi = 26, size = 32;
    auto classify = [](int x, int y, int z, Vec3* normal) {
      const int c[3] = {x, y, z};
      Vec3 n{0, 0, 0};
      int on = 0;
      for (int k = 0; k < 3; ++k) {
        if (c[k] == lo) n[k] = -1, ++on;
        if (c[k] == hi - 1) n[k] = 1, ++on;
      }
      if (normal) *normal = unit(n);
      return on;
    };
    const char* families[4] = {"", "cube-face", "cube-edge", "cube-corner"};
    for (int kind = 1; kind <= 3; ++kind) {
      TruthShape s;
      s.family = families[kind];
      s.name = std::string("cube 20 ") + (kind == 1 ? "faces" : kind == 2 ? "edges" : "corners");
      s.grid = VoxelGrid(size, size, size);
      for (int z = lo; z < hi; ++z)
        for (int y = lo; y < hi; ++y)
          for (int x = lo; x < hi; ++x) s.grid.set(x, y, z, {1, 0});
      s.truth = [classify](const Vec3& p) {
        Vec3 n;
        classify(static_cast<int>(p[0]), static_cast<int>(p[1]), static_cast<int>(p[2]), &n);
        return n;
      };
      // Face voxels count only 5 or more cells from an edge (a ball of radius ≤ 4 sees one face).
      s.include = [classify, kind](int x, int y, int z) {
        if (classify(x, y, z, nullptr) != kind) return false;
        if (kind != 1) return true;
        const int c[3] = {x, y, z};
        for (int k = 0; k < 3; ++k)
          if (c[k] != lo && c[k] != hi - 1 && (c[k] < lo + 5 || c[k] > hi - 6)) return false;
        return true;
      };
      shapes.push_back(std::move(s));
    }
  }
  // The shapes below come after the others (which keep their draws of the seed).
  // Capsules: a cylinder of radius R capped with hemispheres, its axis 3R long.
  const std::vector<double> capsule_radii = fast ? std::vector<double>{6} : std::vector<double>{5, 8, 12};
  for (double R : capsule_radii) {
    const double half = 1.5 * R;
    const int size = static_cast<int>(2 * (half + R)) + 10;
    auto axis_point = [half](const Vec3& q) { return Vec3{0, 0, std::clamp(q[2], -half, half)}; };
    add_tube("capsule", "capsule R" + std::to_string(int(R)), size, axis_point, R);
  }
  // Superellipsoids |x/a|ᵖ + |y/b|ᵖ + |z/c|ᵖ = 1: boxes with rounded edges and corners, whose
  // curvature changes along the surface.
  struct Super {
    double p;
    Vec3 axes;
  };
  const std::vector<Super> supers =
      fast ? std::vector<Super>{{4, {12, 10, 8}}}
           : std::vector<Super>{
                 {3, {14, 11, 8}}, {4, {12, 10, 8}}, {4, {16, 16, 16}}, {3, {24, 18, 12}}, {6, {20, 20, 12}}};
  for (const Super& e : supers) {
    const int size = static_cast<int>(2 * std::max({e.axes[0], e.axes[1], e.axes[2]})) + 10;
    auto number = [](double v) { return std::to_string(static_cast<int>(v)); };
    const std::string name = "superellipsoid p" + number(e.p) + " " + number(e.axes[0]) + "x" +
                             number(e.axes[1]) + "x" + number(e.axes[2]);
    shapes.push_back(make(
        "superellipsoid", name, size, placed_in(size, true),
        [e](const Vec3& q) {
          double f = 0;
          for (int k = 0; k < 3; ++k) f += std::pow(std::abs(q[k] / e.axes[k]), e.p);
          // Scaled so that it is near a distance at the surface (the sign is what counts).
          return (std::pow(f, 1 / e.p) - 1) * std::min({e.axes[0], e.axes[1], e.axes[2]});
        },
        [e](const Vec3& q) { return closest_point_normal(q, e.axes, e.p); }));
  }
  // Tilted slabs: discs of radius 14 and thickness t at random tilts, scored on their two faces
  // (the rim, a sharp edge, is left out: voxels within 4 cells of it in the disc's plane).
  const std::vector<double> slab_thicknesses =
      fast ? std::vector<double>{3} : std::vector<double>{2, 3, 5, 8};
  for (double t : slab_thicknesses) {
    constexpr double disc = 14;
    const int size = static_cast<int>(2 * disc) + 10;
    const Placed placed = placed_in(size, true);
    shapes.push_back(make(
        "slab", "slab t" + std::to_string(int(t)), size, placed,
        [t](const Vec3& q) { return std::max(std::abs(q[2]) - t / 2, std::hypot(q[0], q[1]) - disc); },
        [](const Vec3& q) {
          return Vec3{0, 0, q[2] < 0 ? -1.0 : 1.0};
        }));
    shapes.back().include = [placed](int x, int y, int z) {
      const Vec3 q = placed.local({x + 0.5, y + 0.5, z + 0.5});
      return std::hypot(q[0], q[1]) < disc - 4;
    };
  }
  return shapes;
}

namespace {
std::string number(double v) {  // as %g
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// A family's sizes: all of them, or with `fast` the one at fast_index.
template <std::size_t N>
std::vector<std::array<double, N>> sizes(bool fast, std::size_t fast_index,
                                         std::vector<std::array<double, N>> all) {
  return fast ? std::vector<std::array<double, N>>{all[fast_index]} : all;
}
}  // namespace

std::vector<TruthShape> extra_shapes(bool fast, std::uint32_t seed) {
  std::mt19937 rng(seed ^ 0x5eed2021u);  // not the standard set's rotations
  std::uniform_real_distribution<double> offset(0, 1);
  std::vector<TruthShape> shapes;
  // Each from an exact distance to its surface (negative inside); the truth is its gradient, the
  // normal of the nearest face (at an edge, of whichever face is nearer).
  auto add = [&](const std::string& family, const std::string& name, double extent,
                 std::function<double(const Vec3&)> distance) {
    const int size = static_cast<int>(2 * extent) + 10;
    const Placed placed{random_rotation(rng),
                        {size / 2.0 + offset(rng), size / 2.0 + offset(rng), size / 2.0 + offset(rng)}};
    shapes.push_back(make(family, name, size, placed, distance, [distance](const Vec3& q) {
      Vec3 g;
      for (int k = 0; k < 3; ++k) {
        Vec3 a = q, b = q;
        a[k] += 1e-4, b[k] -= 1e-4;
        g[k] = distance(a) - distance(b);
      }
      return g;
    }));
  };
  // "<what> box AxBxC <tag><value>"
  auto box_name = [](const std::string& what, const std::array<double, 4>& box, const std::string& tag) {
    return what + " box " + number(box[0]) + "x" + number(box[1]) + "x" + number(box[2]) + " " + tag +
           number(box[3]);
  };
  // Boxes with edges rounded to a cylinder of radius r: the curvature jumps from 0 to 1/r.
  for (const auto& box :
       sizes<4>(fast, 0, {{10, 8, 6, 3}, {14, 10, 8, 5}, {18, 14, 10, 8}, {8, 8, 8, 2}, {20, 12, 6, 4}})) {
    // Named copies, not a structured binding: Clang 14 cannot capture bindings in a lambda.
    const double bx = box[0], by = box[1], bz = box[2], r = box[3];
    add("rounded-box", box_name("rounded", box, "r"), std::hypot(bx, by, bz) + r,
        [bx, by, bz, r](const Vec3& q) {
          const double dx = std::abs(q[0]) - bx, dy = std::abs(q[1]) - by, dz = std::abs(q[2]) - bz;
          return std::hypot(std::max(dx, 0.0), std::max(dy, 0.0), std::max(dz, 0.0)) +
                 std::min(std::max({dx, dy, dz}), 0.0) - r;
        });
  }
  // Cylinders of radius r, 2h long, with flat caps: right-angled rims.
  for (const auto& cylinder : sizes<2>(fast, 0, {{6, 10}, {10, 6}, {16, 20}, {24, 8}})) {
    const double r = cylinder[0], h = cylinder[1];
    add("cylinder", "cylinder r" + number(r) + " h" + number(2 * h), std::hypot(r, h), [r, h](const Vec3& q) {
      const double across = std::hypot(q[0], q[1]) - r, along = std::abs(q[2]) - h;
      return std::min(std::max(across, along), 0.0) + std::hypot(std::max(across, 0.0), std::max(along, 0.0));
    });
  }
  // Truncated cones, radius 10 at the base and `top` at the top, 20 high: the base rim is an
  // acute edge (the faces' normals 101–109° apart), the top rim an obtuse one.
  for (const double top : fast ? std::vector<double>{6} : std::vector<double>{3, 6}) {
    add("cone", "cone 10 to " + std::to_string(int(top)), std::hypot(10.0, 10.0), [top](const Vec3& q) {
      const double slope = (10 - top) / 20, radius = 10 - slope * (q[2] + 10);
      return std::max((std::hypot(q[0], q[1]) - radius) / std::sqrt(1 + slope * slope), std::abs(q[2]) - 10);
    });
  }
  // Rods: capsules of radius 1.5–3 around a segment 30 long (thin parts, as barrels and masts).
  for (const double r : fast ? std::vector<double>{2.5} : std::vector<double>{1.5, 2, 2.5, 3}) {
    add("rod", "rod r" + number(r), 15 + r,
        [r](const Vec3& q) { return std::hypot(q[0], q[1], q[2] - std::clamp(q[2], -15.0, 15.0)) - r; });
  }
  // Faceted solids, as low-poly meshes and the sloped armour of vehicle models are: convex
  // polytopes, whose distance inside is that to the nearest face plane (so the largest of the
  // planes' signed distances is exact where it counts). Regular n-gonal prisms (apothem a, 2h
  // long): edges of 360°/n between the sides, right-angled rims at the caps; the last one's
  // sides are 4.1 cells wide.
  for (const auto& prism :
       sizes<3>(fast, 1, {{6, 8, 10}, {8, 8, 12}, {8, 12, 8}, {12, 14, 10}, {8, 5, 14}})) {
    const int sides = static_cast<int>(prism[0]);
    const double a = prism[1], h = prism[2];
    add("prism", std::to_string(sides) + "-gonal prism a" + number(a) + " h" + number(2 * h),
        std::hypot(a / std::cos(M_PI / sides), h), [sides, a, h](const Vec3& q) {
          double d = std::abs(q[2]) - h;
          for (int k = 0; k < sides; ++k) {
            const double t = 2 * M_PI * k / sides;
            d = std::max(d, q[0] * std::cos(t) + q[1] * std::sin(t) - a);
          }
          return d;
        });
  }
  // Boxes (half extents bx, by, bz) with their 12 edges chamfered at 45° (faces c·√2 wide) and
  // their 8 corners cut by a plane across the three axes, 0.3·c inside the point where the three
  // chamfers meet (x + y + z = bx + by + bz − 1.5·c), so each corner is a small triangle: edges of
  // 45° (face to chamfer) and 35° (chamfer to corner).
  for (const auto& box : sizes<4>(
           fast, 0, {{12, 9, 6, 3}, {16, 12, 8, 5}, {10, 10, 10, 4}, {20, 10, 5, 2.5}, {14, 14, 7, 6}})) {
    const double bx = box[0], by = box[1], bz = box[2], c = box[3];
    add("chamfered-box", box_name("chamfered", box, "c"), std::hypot(bx, by, bz),
        [bx, by, bz, c](const Vec3& q) {
          const double x = std::abs(q[0]), y = std::abs(q[1]), z = std::abs(q[2]);
          const double edge = std::sqrt(0.5), corner = std::sqrt(1.0 / 3);
          return std::max({x - bx, y - by, z - bz, (x + y - (bx + by - c)) * edge,
                           (x + z - (bx + bz - c)) * edge, (y + z - (by + bz - c)) * edge,
                           (x + y + z - (bx + by + bz - 1.8 * c)) * corner});
        });
  }
  return shapes;
}

ErrorStats error_stats(std::vector<double> e) {
  ErrorStats s;
  s.count = e.size();
  if (e.empty()) return s;
  std::sort(e.begin(), e.end());
  double sum = 0;
  for (double v : e) sum += v, s.flips += v > 90;
  s.mean = sum / e.size();
  s.median = e[e.size() / 2];
  s.p95 = e[std::min(e.size() - 1, static_cast<std::size_t>(std::ceil(0.95 * e.size())) - 1)];
  s.max = e.back();
  return s;
}

namespace {

// The estimates and truths of one shape's evaluated voxels, computed once.
struct ShapeNormals {
  std::vector<Vec3> estimates, truths;
  std::vector<bool> sign_agnostic, contradicted;
};

// Distance from p along the unit direction u to where the line leaves the inside cells (solid or
// cavity; beyond the grid is outside), at most `limit`: an exact walk through the cells it crosses.
double exit_distance(const Surface& surface, const Vec3& p, const Vec3& u, double limit) {
  int cell[3];
  double next[3], step_t[3];
  int step[3];
  for (int a = 0; a < 3; ++a) {
    cell[a] = static_cast<int>(std::floor(p[a]));
    if (u[a] > 1e-12) {
      step[a] = 1, step_t[a] = 1 / u[a], next[a] = (cell[a] + 1 - p[a]) / u[a];
    } else if (u[a] < -1e-12) {
      step[a] = -1, step_t[a] = -1 / u[a], next[a] = (p[a] - cell[a]) / -u[a];
    } else {
      step[a] = 0, step_t[a] = 0, next[a] = 1e300;
    }
  }
  auto inside = [&surface](const int* c) {
    return c[0] >= 0 && c[1] >= 0 && c[2] >= 0 && c[0] < surface.nx() && c[1] < surface.ny() &&
           c[2] < surface.nz() && surface.inside(c[0], c[1], c[2]);
  };
  double t = 0;
  while (t < limit) {
    if (!inside(cell)) return t;
    const int a = next[0] <= next[1] && next[0] <= next[2] ? 0 : next[1] <= next[2] ? 1 : 2;
    t = next[a];
    next[a] += step_t[a];
    cell[a] += step[a];
  }
  return limit;
}

// A voxel with no single outward side is scored without the sign: both sides are seen in game.
// That is a voxel with outside cells one step along both +truth and −truth (a part one voxel
// thick), or one in the exact middle of its digitized wall along the truth: the line through its
// centre leaves the solid at the same distance both ways, so the cells it has are symmetric about
// it and which surface is nearer is below what the voxels record.
bool open_both_ways(const Surface& surface, const std::array<int, 3>& v, const Vec3& n) {
  auto outside_at = [&](double sign) {
    const int x = static_cast<int>(std::floor(v[0] + 0.5 + sign * n[0]));
    const int y = static_cast<int>(std::floor(v[1] + 0.5 + sign * n[1]));
    const int z = static_cast<int>(std::floor(v[2] + 0.5 + sign * n[2]));
    if (x < 0 || y < 0 || z < 0 || x >= surface.nx() || y >= surface.ny() || z >= surface.nz()) return true;
    return surface.outside_cell(x, y, z);
  };
  if (outside_at(1) && outside_at(-1)) return true;
  constexpr double limit = 8;
  const Vec3 centre{v[0] + 0.5, v[1] + 0.5, v[2] + 0.5};
  const double ahead = exit_distance(surface, centre, n, limit);
  const double behind = exit_distance(surface, centre, {-n[0], -n[1], -n[2]}, limit);
  return ahead < limit && std::abs(ahead - behind) < 1e-9;
}

// See voxels_contradict_truth.
bool contradicts(const Surface& surface, const std::array<int, 3>& v, const Vec3& n) {
  constexpr double limit = 8;
  const Vec3 centre{v[0] + 0.5, v[1] + 0.5, v[2] + 0.5};
  const double ahead = exit_distance(surface, centre, n, limit);
  const double behind = exit_distance(surface, centre, {-n[0], -n[1], -n[2]}, limit);
  return ahead - behind >= 1;
}

std::vector<std::array<int, 3>> evaluated_voxels(const TruthShape& shape, const Surface& surface) {
  std::vector<std::array<int, 3>> voxels;
  for (const auto& p : surface.shell())
    if (!shape.include || shape.include(p[0], p[1], p[2])) voxels.push_back(p);
  return voxels;
}

ShapeNormals shape_normals(const TruthShape& shape, const NormalOptions& options, bool oracle) {
  const Surface surface(shape.grid, options.shell);
  const std::vector<std::array<int, 3>> voxels = evaluated_voxels(shape, surface);
  ShapeNormals r;
  for (const auto& v : voxels) {
    r.truths.push_back(shape.truth({v[0] + 0.5, v[1] + 0.5, v[2] + 0.5}));
    r.sign_agnostic.push_back(shape.sign_agnostic || open_both_ways(surface, v, r.truths.back()));
    r.contradicted.push_back(!r.sign_agnostic.back() && contradicts(surface, v, r.truths.back()));
  }
  r.estimates = oracle ? r.truths : estimate_normals(surface, voxels, options);
  return r;
}

std::vector<double> errors_of(const ShapeNormals& s, const NormalTable* table) {
  std::vector<double> errors;
  errors.reserve(s.truths.size());
  for (std::size_t i = 0; i < s.truths.size(); ++i) {
    const Vec3 n = table ? table->entries()[table->nearest(s.estimates[i])] : s.estimates[i];
    double e = angle_degrees(n, s.truths[i]);
    if (s.sign_agnostic[i]) e = std::min(e, 180 - e);
    errors.push_back(e);
  }
  return errors;
}

}  // namespace

std::vector<bool> scored_without_sign(const TruthShape& shape, ShellPolicy shell) {
  const Surface surface(shape.grid, shell);
  std::vector<bool> out;
  for (const auto& v : evaluated_voxels(shape, surface))
    out.push_back(shape.sign_agnostic ||
                  open_both_ways(surface, v, shape.truth({v[0] + 0.5, v[1] + 0.5, v[2] + 0.5})));
  return out;
}

std::vector<bool> voxels_contradict_truth(const TruthShape& shape, ShellPolicy shell) {
  const Surface surface(shape.grid, shell);
  std::vector<bool> out;
  for (const auto& v : evaluated_voxels(shape, surface)) {
    const Vec3 truth = shape.truth({v[0] + 0.5, v[1] + 0.5, v[2] + 0.5});
    out.push_back(!shape.sign_agnostic && !open_both_ways(surface, v, truth) &&
                  contradicts(surface, v, truth));
  }
  return out;
}

std::vector<double> shape_errors(const TruthShape& shape, const NormalOptions& options,
                                 const NormalTable* table, bool oracle) {
  return errors_of(shape_normals(shape, options, oracle), table);
}

std::vector<EvaluationRow> evaluate(const std::vector<TruthShape>& shapes,
                                    std::span<const NormalMethod> methods, double radius, ShellPolicy shell) {
  std::vector<std::string> families;
  for (const TruthShape& s : shapes)
    if (std::find(families.begin(), families.end(), s.family) == families.end()) families.push_back(s.family);
  std::vector<EvaluationRow> rows;
  for (NormalMethod method : methods) {
    NormalOptions options;
    options.method = method;
    options.radius = radius;
    options.shell = shell;
    for (const std::string& family : families) {
      std::vector<double> raw, ra2, ts, ra2_floor, ts_floor;
      std::size_t contradicted = 0, contradicted_flips = 0;
      for (const TruthShape& s : shapes) {
        if (s.family != family) continue;
        auto append = [](std::vector<double>& to, const std::vector<double>& from) {
          to.insert(to.end(), from.begin(), from.end());
        };
        const ShapeNormals estimated = shape_normals(s, options, false),
                           oracle = shape_normals(s, options, true);
        const std::vector<double> errors = errors_of(estimated, nullptr);
        for (std::size_t i = 0; i < errors.size(); ++i)
          if (estimated.contradicted[i]) ++contradicted, contradicted_flips += errors[i] > 90;
        append(raw, errors);
        append(ra2, errors_of(estimated, &NormalTable::red_alert_2()));
        append(ts, errors_of(estimated, &NormalTable::tiberian_sun()));
        append(ra2_floor, errors_of(oracle, &NormalTable::red_alert_2()));
        append(ts_floor, errors_of(oracle, &NormalTable::tiberian_sun()));
      }
      EvaluationRow row;
      row.method = normal_method_name(method);
      row.family = family;
      row.raw = error_stats(std::move(raw));
      row.ra2 = error_stats(std::move(ra2));
      row.ts = error_stats(std::move(ts));
      row.ra2_floor = error_stats(std::move(ra2_floor)).mean;
      row.ts_floor = error_stats(std::move(ts_floor)).mean;
      row.contradicted = contradicted;
      row.contradicted_flips = contradicted_flips;
      rows.push_back(std::move(row));
    }
  }
  return rows;
}

}  // namespace voxnorm
