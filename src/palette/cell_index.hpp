// A cube-map index of the unit sphere for NormalTable::nearest(): directions fall into 6 × n × n
// cells (by the component of largest magnitude, then the two others divided by it), and each
// cell lists, in index order, every entry that can have the largest dot product with some
// direction of the cell. The bound: the cell lies in a cone (axis c, half-angle θ, widened by
// 1e-6 rad), over which an entry at angle α from c has a dot product between |e|·cos(α + θ) and
// |e|·cos(max(0, α − θ)); an entry is listed when its upper bound reaches the largest lower bound
// less 1e-9. The margins are far above rounding, so the listed entries include whichever the
// full scan picks, and comparing only them (same products, same tie rule) gives the same index.
// Directions the index is not for (zero, not finite, tiny or huge) take the full scan.
//
// The tables are fixed, so the index is built once, at build time (make_cell_index.cpp writes
// it as constant arrays): building it at run time cost about 0.7 ms in every process, on one
// thread while the others waited.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "voxnorm/normal_table.hpp"

namespace voxnorm::detail {

// Cells per face edge. Finer cells list fewer entries (RA2: about 3 at 16, 7 at 8); the arrays
// grow with n² (16: 1,537 offsets and about 5,000 entry bytes for RA2).
inline constexpr int cell_index_n = 16;

// Cell coordinate of s in [−1, 1] (what rounding puts outside is clamped).
inline int cell_coordinate(double s, int n) {
  const int k = static_cast<int>(std::floor((s + 1) * 0.5 * n));
  return std::clamp(k, 0, n - 1);
}

// The cell of a direction, or −1 when it needs the full scan.
inline int cell_of(const Vec3& d, int n) {
  if (!std::isfinite(d[0]) || !std::isfinite(d[1]) || !std::isfinite(d[2])) return -1;
  const double ax = std::abs(d[0]), ay = std::abs(d[1]), az = std::abs(d[2]);
  const int axis = ax >= ay && ax >= az ? 0 : ay >= az ? 1 : 2;
  const double m = std::abs(d[axis]);
  if (!(m >= 1e-150 && m <= 1e150)) return -1;  // zero, or so far from length 1 that products lose digits
  const int face = 2 * axis + (d[axis] < 0 ? 1 : 0);
  return (face * n + cell_coordinate(d[(axis + 2) % 3] / m, n)) * n +
         cell_coordinate(d[(axis + 1) % 3] / m, n);
}

struct CellIndex {
  std::vector<std::uint32_t> start;  // 6·n·n + 1 offsets into entries
  std::vector<std::uint8_t> entries;
};

// Builds the index (make_cell_index.cpp and the tests).
inline CellIndex build_cell_index(std::span<const Vec3> table, int n) {
  auto dot = [](const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
  // The unit direction of face coordinates (s, t): ±1 along the face's axis.
  auto on_face = [&](int face, double s, double t) {
    const int axis = face / 2;
    Vec3 v{};
    v[static_cast<std::size_t>(axis)] = face % 2 ? -1.0 : 1.0;
    v[static_cast<std::size_t>((axis + 1) % 3)] = s;
    v[static_cast<std::size_t>((axis + 2) % 3)] = t;
    const double length = std::sqrt(dot(v, v));
    return Vec3{v[0] / length, v[1] / length, v[2] / length};
  };
  std::vector<double> lengths(table.size()), upper(table.size());
  std::vector<Vec3> units(table.size());
  for (std::size_t e = 0; e < table.size(); ++e) {
    lengths[e] = std::sqrt(dot(table[e], table[e]));
    units[e] = {table[e][0] / lengths[e], table[e][1] / lengths[e], table[e][2] / lengths[e]};
  }
  CellIndex index;
  index.start.push_back(0);
  for (int face = 0; face < 6; ++face)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const double s0 = -1 + 2.0 * i / n, s1 = -1 + 2.0 * (i + 1) / n;
        const double t0 = -1 + 2.0 * j / n, t1 = -1 + 2.0 * (j + 1) / n;
        const Vec3 axis = on_face(face, (s0 + s1) / 2, (t0 + t1) / 2);
        double half_angle = 0;
        for (double s : {s0, s1})
          for (double t : {t0, t1})
            half_angle =
                std::max(half_angle, std::acos(std::clamp(dot(axis, on_face(face, s, t)), -1.0, 1.0)));
        half_angle += 1e-6;
        const double cos_t = std::cos(half_angle), sin_t = std::sin(half_angle);
        double threshold = -1e300;
        for (std::size_t e = 0; e < table.size(); ++e) {
          const double cos_a = std::clamp(dot(units[e], axis), -1.0, 1.0),
                       sin_a = std::sqrt(1 - cos_a * cos_a);
          upper[e] = lengths[e] * (cos_a >= cos_t ? 1.0 : cos_a * cos_t + sin_a * sin_t);
          threshold =
              std::max(threshold, lengths[e] * (cos_a <= -cos_t ? -1.0 : cos_a * cos_t - sin_a * sin_t));
        }
        for (std::size_t e = 0; e < table.size(); ++e)
          if (upper[e] >= threshold - 1e-9) index.entries.push_back(static_cast<std::uint8_t>(e));
        index.start.push_back(static_cast<std::uint32_t>(index.entries.size()));
      }
  return index;
}

}  // namespace voxnorm::detail
