// Closed triangle meshes (OFF) as ground truth: voxelized by an inside test at voxel centres,
// with the normal of the nearest triangle as the true normal of each voxel.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "voxnorm/error.hpp"
#include "voxnorm/evaluation.hpp"

namespace voxnorm {
namespace {

[[noreturn]] void mesh_fail(const std::filesystem::path& path, const std::string& message) {
  throw Error(Error::Kind::invalid_input, path.string(), std::nullopt, {}, std::nullopt, message);
}

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double dot3(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// Squared distance from p to triangle abc (closest point by region, Ericson's formulation).
double distance2_to_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = sub(b, a), ac = sub(c, a), ap = sub(p, a);
  const double d1 = dot3(ab, ap), d2 = dot3(ac, ap);
  auto at = [&](const Vec3& q) {
    const Vec3 d = sub(p, q);
    return dot3(d, d);
  };
  if (d1 <= 0 && d2 <= 0) return at(a);
  const Vec3 bp = sub(p, b);
  const double d3 = dot3(ab, bp), d4 = dot3(ac, bp);
  if (d3 >= 0 && d4 <= d3) return at(b);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return at({a[0] + v * ab[0], a[1] + v * ab[1], a[2] + v * ab[2]});
  }
  const Vec3 cp = sub(p, c);
  const double d5 = dot3(ab, cp), d6 = dot3(ac, cp);
  if (d6 >= 0 && d5 <= d6) return at(c);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return at({a[0] + w * ac[0], a[1] + w * ac[1], a[2] + w * ac[2]});
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return at({b[0] + w * (c[0] - b[0]), b[1] + w * (c[1] - b[1]), b[2] + w * (c[2] - b[2])});
  }
  const double denom = 1 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return at({a[0] + ab[0] * v + ac[0] * w, a[1] + ab[1] * v + ac[1] * w, a[2] + ab[2] * v + ac[2] * w});
}

}  // namespace

Mesh read_off(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) mesh_fail(path, "cannot open");
  std::string header;
  in >> header;
  // OFF, and the variants with a normal (N), a colour (C) or both after each vertex's position,
  // one vertex a line (as CGAL's data writes them): what follows the position is skipped.
  const bool extras = header == "COFF" || header == "NOFF" || header == "CNOFF";
  if (header != "OFF" && !extras)
    mesh_fail(path, "not an OFF mesh (first word is not 'OFF', 'COFF', 'NOFF' or 'CNOFF')");
  long vertices = 0, faces = 0, edges = 0;
  if (!(in >> vertices >> faces >> edges) || vertices <= 0 || faces <= 0 || vertices > 50'000'000 ||
      faces > 50'000'000)
    mesh_fail(path, "bad vertex/face counts");
  Mesh mesh;
  mesh.vertices.resize(static_cast<std::size_t>(vertices));
  std::string rest;
  if (extras) std::getline(in, rest);  // the end of the counts' line
  for (auto& v : mesh.vertices) {
    if (!(in >> v[0] >> v[1] >> v[2])) mesh_fail(path, "truncated vertex list");
    if (extras) std::getline(in, rest);
  }
  for (long f = 0; f < faces; ++f) {
    int n = 0;
    if (!(in >> n) || n < 3) mesh_fail(path, "bad face " + std::to_string(f));
    std::vector<int> ids(static_cast<std::size_t>(n));
    for (int& id : ids)
      if (!(in >> id) || id < 0 || id >= vertices)
        mesh_fail(path, "bad vertex index in face " + std::to_string(f));
    for (int k = 1; k + 1 < n; ++k) mesh.triangles.push_back({ids[0], ids[k], ids[k + 1]});  // fan
    std::getline(in, rest);  // optional colour
  }
  // Orient outward: a closed mesh with outward faces has a positive signed volume.
  double volume = 0;
  for (const auto& t : mesh.triangles)
    volume += dot3(mesh.vertices[t[0]], cross(mesh.vertices[t[1]], mesh.vertices[t[2]]));
  if (volume < 0)
    for (auto& t : mesh.triangles) std::swap(t[1], t[2]);
  return mesh;
}

TruthShape voxelize_mesh(const Mesh& mesh, int resolution, const std::string& name) {
  Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  for (const Vec3& v : mesh.vertices)
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], v[k]), hi[k] = std::max(hi[k], v[k]);
  const double extent = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
  const double scale = resolution / extent;
  const int pad = 4;
  std::vector<Vec3> points(mesh.vertices.size());
  for (std::size_t i = 0; i < points.size(); ++i)
    for (int k = 0; k < 3; ++k) points[i][k] = (mesh.vertices[i][k] - lo[k]) * scale + pad;
  int dims[3];
  for (int k = 0; k < 3; ++k) dims[k] = static_cast<int>(std::ceil((hi[k] - lo[k]) * scale)) + 2 * pad;

  TruthShape shape;
  shape.family = name;
  shape.name = name + " (" + std::to_string(resolution) + " voxels)";
  shape.grid = VoxelGrid(dims[0], dims[1], dims[2]);
  // Inside test by crossing parity along +x through each row of voxel centres. A row that runs
  // exactly along a mesh edge or face would count a crossing wrongly, so each row is cast three
  // times, moved off the lattice by different tiny amounts, and a cell is solid when at least two
  // of the three casts say so.
  const double jitter[3][2] = {{1.3e-4, 2.9e-4}, {-2.1e-4, 0.7e-4}, {0.5e-4, -3.1e-4}};
  Grid3<std::uint8_t> votes(dims[0], dims[1], dims[2], 0);
  for (const auto& j : jitter) {
    std::vector<std::vector<double>> crossings(static_cast<std::size_t>(dims[1]) * dims[2]);
    for (const auto& t : mesh.triangles) {
      const Vec3 &a = points[t[0]], &b = points[t[1]], &c = points[t[2]];
      const double ymin = std::min({a[1], b[1], c[1]}), ymax = std::max({a[1], b[1], c[1]});
      const double zmin = std::min({a[2], b[2], c[2]}), zmax = std::max({a[2], b[2], c[2]});
      const double d = (b[1] - a[1]) * (c[2] - a[2]) - (c[1] - a[1]) * (b[2] - a[2]);
      if (d == 0) continue;  // parallel to the rows
      for (int z = std::max(0, static_cast<int>(std::floor(zmin - 0.5)));
           z <= std::min(dims[2] - 1, static_cast<int>(zmax)); ++z)
        for (int y = std::max(0, static_cast<int>(std::floor(ymin - 0.5)));
             y <= std::min(dims[1] - 1, static_cast<int>(ymax)); ++y) {
          const double py = y + 0.5 + j[0], pz = z + 0.5 + j[1];
          // Barycentric test of (py, pz) in the triangle's projection onto the y-z plane.
          const double u = ((py - a[1]) * (c[2] - a[2]) - (c[1] - a[1]) * (pz - a[2])) / d;
          const double v = ((b[1] - a[1]) * (pz - a[2]) - (py - a[1]) * (b[2] - a[2])) / d;
          if (u < 0 || v < 0 || u + v > 1) continue;
          crossings[static_cast<std::size_t>(z) * dims[1] + y].push_back(a[0] + u * (b[0] - a[0]) +
                                                                         v * (c[0] - a[0]));
        }
    }
    for (int z = 0; z < dims[2]; ++z)
      for (int y = 0; y < dims[1]; ++y) {
        auto& xs = crossings[static_cast<std::size_t>(z) * dims[1] + y];
        std::sort(xs.begin(), xs.end());
        for (std::size_t i = 0; i + 1 < xs.size(); i += 2)
          for (int x = std::max(0, static_cast<int>(std::ceil(xs[i] - 0.5)));
               x < dims[0] && x + 0.5 < xs[i + 1]; ++x)
            ++votes(x, y, z);
      }
  }
  for (int z = 0; z < dims[2]; ++z)
    for (int y = 0; y < dims[1]; ++y)
      for (int x = 0; x < dims[0]; ++x)
        if (votes(x, y, z) >= 2) shape.grid.set(x, y, z, {1, 0});

  // Nearest triangle by bins of 4 voxels: evaluated voxels lie within about a voxel of the
  // surface, so the 3³ bins around a voxel hold its nearest triangle.
  constexpr int bin = 4;
  const int bx = dims[0] / bin + 1, by = dims[1] / bin + 1, bz = dims[2] / bin + 1;
  auto bins = std::make_shared<std::vector<std::vector<int>>>(static_cast<std::size_t>(bx) * by * bz);
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    const auto& t = mesh.triangles[i];
    int lo_b[3], hi_b[3];
    for (int k = 0; k < 3; ++k) {
      const double mn = std::min({points[t[0]][k], points[t[1]][k], points[t[2]][k]});
      const double mx = std::max({points[t[0]][k], points[t[1]][k], points[t[2]][k]});
      lo_b[k] = std::max(0, static_cast<int>(mn) / bin);
      hi_b[k] = std::min((k == 0 ? bx : k == 1 ? by : bz) - 1, static_cast<int>(mx) / bin);
    }
    for (int z = lo_b[2]; z <= hi_b[2]; ++z)
      for (int y = lo_b[1]; y <= hi_b[1]; ++y)
        for (int x = lo_b[0]; x <= hi_b[0]; ++x)
          (*bins)[(static_cast<std::size_t>(z) * by + y) * bx + x].push_back(static_cast<int>(i));
  }
  auto normals = std::make_shared<std::vector<Vec3>>();
  for (const auto& t : mesh.triangles) {
    const Vec3 n = cross(sub(points[t[1]], points[t[0]]), sub(points[t[2]], points[t[0]]));
    const double len = std::sqrt(dot3(n, n));
    normals->push_back(len > 0 ? Vec3{n[0] / len, n[1] / len, n[2] / len} : Vec3{0, 0, 1});
  }
  auto shared_points = std::make_shared<std::vector<Vec3>>(std::move(points));
  auto triangles = std::make_shared<std::vector<std::array<int, 3>>>(mesh.triangles);
  shape.truth = [=](const Vec3& p) {
    const int cx = static_cast<int>(p[0]) / bin, cy = static_cast<int>(p[1]) / bin,
              cz = static_cast<int>(p[2]) / bin;
    double best = 1e300;
    Vec3 n{0, 0, 1};
    for (int z = std::max(0, cz - 1); z <= std::min(bz - 1, cz + 1); ++z)
      for (int y = std::max(0, cy - 1); y <= std::min(by - 1, cy + 1); ++y)
        for (int x = std::max(0, cx - 1); x <= std::min(bx - 1, cx + 1); ++x)
          for (int i : (*bins)[(static_cast<std::size_t>(z) * by + y) * bx + x]) {
            const auto& t = (*triangles)[i];
            const double d = distance2_to_triangle(p, (*shared_points)[t[0]], (*shared_points)[t[1]],
                                                   (*shared_points)[t[2]]);
            if (d < best) best = d, n = (*normals)[i];
          }
    return n;
  };
  return shape;
}

}  // namespace voxnorm
