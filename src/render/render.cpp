// The preview renderer: places each section's voxels in the camera frame, turns each visible
// voxel into up to three camera-facing cube faces of one flat colour, and rasterizes them with a
// depth buffer.
#include "voxnorm/render.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>

#include "voxnorm/error.hpp"

namespace voxnorm {
namespace {

using Rgb = std::array<std::uint8_t, 3>;
using Mat3 = std::array<double, 9>;  // row-major

Vec3 mul(const Mat3& m, const Vec3& v) {
  return {m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
          m[6] * v[0] + m[7] * v[1] + m[8] * v[2]};
}

Mat3 mul(const Mat3& a, const Mat3& b) {
  Mat3 r{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) r[3 * i + j] += a[3 * i + k] * b[3 * k + j];
  return r;
}

Vec3 column(const Mat3& m, int j) { return {m[j], m[3 + j], m[6 + j]}; }

Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

Vec3 normalized(const Vec3& v) {
  const double length = std::sqrt(dot(v, v));
  if (!(length > 0) || !std::isfinite(length)) return {0, 0, 0};
  return {v[0] / length, v[1] / length, v[2] / length};
}

bool finite(const Vec3& v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

// Model frame → camera frame: the y mirror of the display (see render.hpp), then the camera
// rotation whose rows are the picture's right, up and toward-the-viewer directions.
Mat3 view_matrix(double yaw_degrees, double pitch_degrees) {
  const double yaw = yaw_degrees * std::numbers::pi / 180, pitch = pitch_degrees * std::numbers::pi / 180;
  const double cy = std::cos(yaw), sy = std::sin(yaw), cp = std::cos(pitch), sp = std::sin(pitch);
  const Mat3 camera{-sy, cy, 0, -sp * cy, -sp * sy, cp, cp * cy, cp * sy, sp};
  const Mat3 mirror_y{1, 0, 0, 0, -1, 0, 0, 0, 1};
  return mul(camera, mirror_y);
}

// Where a section's grid goes: camera position of grid point g (voxel centre = index + 0.5) is
// linear · g + offset; its normals turn with the cofactor matrix (the inverse transpose up to
// a positive factor), which stays right for scaled and anisotropic placements.
struct Placement {
  Mat3 linear;
  Vec3 offset;
  Mat3 normal;
};

Placement place_section(const Section& s, const std::array<float, 12>& m, const Mat3& view) {
  const int size[3] = {s.grid.nx(), s.grid.ny(), s.grid.nz()};
  Vec3 ratio{};
  for (int k = 0; k < 3; ++k) ratio[k] = (double{s.max_bounds[k]} - s.min_bounds[k]) / size[k];
  const Mat3 rotation{m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]};
  // vxl-format.md §2.7: the translation is in HVA units, scale · (max - min) / size per axis.
  const Vec3 translation{m[3] * s.scale * ratio[0], m[7] * s.scale * ratio[1], m[11] * s.scale * ratio[2]};
  const Mat3 to_model = mul(rotation, Mat3{ratio[0], 0, 0, 0, ratio[1], 0, 0, 0, ratio[2]});
  Placement p;
  p.linear = mul(view, to_model);
  const Vec3 min_bounds{s.min_bounds[0], s.min_bounds[1], s.min_bounds[2]};
  const Vec3 model_offset = mul(rotation, min_bounds);
  p.offset = mul(view, Vec3{model_offset[0] + translation[0], model_offset[1] + translation[1],
                            model_offset[2] + translation[2]});
  const Vec3 a = column(p.linear, 0), b = column(p.linear, 1), c = column(p.linear, 2);
  const double sign = dot(a, cross(b, c)) < 0 ? -1.0 : 1.0;
  const Vec3 n0 = cross(b, c), n1 = cross(c, a), n2 = cross(a, b);
  p.normal = {sign * n0[0], sign * n1[0], sign * n2[0], sign * n0[1], sign * n1[1],
              sign * n2[1], sign * n0[2], sign * n1[2], sign * n2[2]};
  return p;
}

// The matrix that places section `index` in `frame` (checked by check_frame): the HVA's when it
// has that section, else the tailer transform.
const std::array<float, 12>& section_matrix(const Section& s, std::size_t index, const Animation* animation,
                                            std::size_t frame) {
  if (animation && animation->frame_count > 0) {
    if (index < animation->section_count()) return animation->matrix(frame, index);
  }
  return s.transform;
}

void check_frame(const Animation* animation, std::size_t frame) {
  const std::size_t frames = animation && animation->frame_count > 0 ? animation->frame_count : 1;
  if (animation && animation->matrices.size() < frames * animation->section_count()) {
    throw Error(Error::Kind::invalid_input, {}, std::nullopt, {}, std::nullopt,
                "the animation has fewer matrices than frames x sections");
  }
  if (frame >= frames) {
    throw Error(Error::Kind::invalid_input, {}, std::nullopt, {}, std::nullopt,
                "frame " + std::to_string(frame) + " does not exist: the model has " +
                    std::to_string(frames) + " frame(s), numbered from 0" + (animation ? "" : " (no .hva)"));
  }
}

// One camera-facing cube face in the camera frame: corners centre ± span_a/2 ± span_b/2.
struct Face {
  Vec3 centre, span_a, span_b;
  Rgb rgb;
};

// Colour of one voxel: section index, grid position, the voxel, its camera-frame unit normal
// (nullopt when the index has no direction).
using VoxelShader = std::function<Rgb(std::size_t section, int x, int y, int z, const Voxel&,
                                      const std::optional<Vec3>& normal)>;

void collect_faces(const Model& model, const Animation* animation, const RenderOptions& options,
                   const VoxelShader& shade, std::vector<Face>& faces) {
  check_frame(animation, options.frame);
  const Mat3 view = view_matrix(options.yaw_degrees, options.pitch_degrees);
  for (std::size_t si = 0; si < model.sections.size(); ++si) {
    const Section& s = model.sections[si];
    const VoxelGrid& grid = s.grid;
    if (grid.nx() == 0 || grid.ny() == 0 || grid.nz() == 0) continue;
    const Placement p = place_section(s, section_matrix(s, si, animation, options.frame), view);
    const Vec3 edge[3] = {column(p.linear, 0), column(p.linear, 1), column(p.linear, 2)};
    if (!finite(p.offset) || !finite(edge[0]) || !finite(edge[1]) || !finite(edge[2])) continue;
    // Which of the two faces along each axis looks at the camera (z of its outward normal).
    int facing[3];
    for (int k = 0; k < 3; ++k) {
      const double z = column(p.normal, k)[2];
      facing[k] = z > 1e-12 ? 1 : z < -1e-12 ? -1 : 0;
    }
    const NormalTable* table = NormalTable::for_type(s.normal_type);
    for (int z = 0; z < grid.nz(); ++z)
      for (int y = 0; y < grid.ny(); ++y)
        for (int x = 0; x < grid.nx(); ++x) {
          if (!grid.solid(x, y, z)) continue;
          bool open[3] = {false, false, false};
          bool any_open = false;
          for (int k = 0; k < 3; ++k) {
            if (facing[k] == 0) continue;
            int n[3] = {x, y, z};
            n[k] += facing[k];
            open[k] = !grid.contains(n[0], n[1], n[2]) || !grid.solid(n[0], n[1], n[2]);
            any_open = any_open || open[k];
          }
          if (!any_open) continue;
          const Voxel& v = grid.at(x, y, z);
          std::optional<Vec3> normal;
          if (table) {
            if (const auto d = table->direction(v.normal)) normal = normalized(mul(p.normal, *d));
          }
          const Rgb rgb = shade(si, x, y, z, v, normal);
          const Vec3 centre = mul(p.linear, Vec3{x + 0.5, y + 0.5, z + 0.5});
          for (int k = 0; k < 3; ++k) {
            if (!open[k]) continue;
            const Vec3& e = edge[k];
            const double half = 0.5 * facing[k];
            Face f;
            f.centre = {centre[0] + p.offset[0] + half * e[0], centre[1] + p.offset[1] + half * e[1],
                        centre[2] + p.offset[2] + half * e[2]};
            f.span_a = edge[(k + 1) % 3];
            f.span_b = edge[(k + 2) % 3];
            f.rgb = rgb;
            faces.push_back(f);
          }
        }
  }
}

// The framing of a picture in camera units: x and y extents of every face.
struct Bounds {
  double min_x = std::numeric_limits<double>::infinity(), max_x = -std::numeric_limits<double>::infinity();
  double min_y = std::numeric_limits<double>::infinity(), max_y = -std::numeric_limits<double>::infinity();
  void add(const std::vector<Face>& faces) {
    for (const Face& f : faces) {
      const double ex = 0.5 * (std::abs(f.span_a[0]) + std::abs(f.span_b[0]));
      const double ey = 0.5 * (std::abs(f.span_a[1]) + std::abs(f.span_b[1]));
      min_x = std::min(min_x, f.centre[0] - ex);
      max_x = std::max(max_x, f.centre[0] + ex);
      min_y = std::min(min_y, f.centre[1] - ey);
      max_y = std::max(max_y, f.centre[1] + ey);
    }
  }
};

constexpr double margin_pixels = 1.0;
constexpr double max_side_pixels = 16384;
constexpr double max_pixels = 16.0 * 1024 * 1024;

// Pixel centre (px + 0.5, py + 0.5) ↔ camera (x, y): px = zoom·x - left, py = top - zoom·y.
struct Framing {
  double zoom = 1, left = 0, top = 0;
  int width = 0, height = 0;
};

Framing framing_for(const Bounds& b, double zoom) {
  if (!(zoom > 0) || !std::isfinite(zoom)) {
    throw Error(Error::Kind::invalid_input, {}, std::nullopt, {}, std::nullopt,
                "pixels per voxel must be a positive number");
  }
  Framing f;
  f.zoom = zoom;
  if (!(b.min_x <= b.max_x)) {  // nothing to draw
    f.width = f.height = static_cast<int>(2 * margin_pixels);
    return f;
  }
  const double w = std::ceil(zoom * (b.max_x - b.min_x) + 2 * margin_pixels);
  const double h = std::ceil(zoom * (b.max_y - b.min_y) + 2 * margin_pixels);
  if (!(w <= max_side_pixels && h <= max_side_pixels && w * h <= max_pixels)) {
    throw Error(Error::Kind::invalid_input, {}, std::nullopt, {}, std::nullopt,
                "the picture would be " + std::to_string(w) + " x " + std::to_string(h) +
                    " pixels (the limit is 16384 a side and 16 million in all); lower the zoom "
                    "or check the section bounds and HVA matrices");
  }
  f.width = static_cast<int>(w);
  f.height = static_cast<int>(h);
  // Centre the model in the rounded-up picture.
  f.left = zoom * (b.min_x + b.max_x) / 2 - w / 2;
  f.top = zoom * (b.min_y + b.max_y) / 2 + h / 2;
  return f;
}

Image rasterize(const std::vector<Face>& faces, const Framing& framing) {
  Image image(framing.width, framing.height);
  std::vector<double> depth(static_cast<std::size_t>(framing.width) * framing.height,
                            -std::numeric_limits<double>::infinity());
  const double zoom = framing.zoom;
  constexpr double inside = 0.5 + 1e-7;  // a hair over the edge so shared edges leave no crack
  for (const Face& f : faces) {
    const double cx = zoom * f.centre[0] - framing.left, cy = framing.top - zoom * f.centre[1];
    const double ax = zoom * f.span_a[0], ay = -zoom * f.span_a[1];
    const double bx = zoom * f.span_b[0], by = -zoom * f.span_b[1];
    const double det = ax * by - ay * bx;
    if (std::abs(det) < 1e-9) continue;  // edge-on
    const double ex = 0.5 * (std::abs(ax) + std::abs(bx)), ey = 0.5 * (std::abs(ay) + std::abs(by));
    const int x0 = std::max(0, static_cast<int>(std::floor(cx - ex - 0.5)));
    const int x1 = std::min(framing.width - 1, static_cast<int>(std::ceil(cx + ex - 0.5)));
    const int y0 = std::max(0, static_cast<int>(std::floor(cy - ey - 0.5)));
    const int y1 = std::min(framing.height - 1, static_cast<int>(std::ceil(cy + ey - 0.5)));
    for (int py = y0; py <= y1; ++py)
      for (int px = x0; px <= x1; ++px) {
        const double qx = px + 0.5 - cx, qy = py + 0.5 - cy;
        const double s = (qx * by - qy * bx) / det, t = (ax * qy - ay * qx) / det;
        if (std::abs(s) > inside || std::abs(t) > inside) continue;
        const double d = f.centre[2] + s * f.span_a[2] + t * f.span_b[2];
        double& stored = depth[static_cast<std::size_t>(py) * framing.width + px];
        if (d <= stored) continue;
        stored = d;
        std::uint8_t* out = image.pixel(px, py);
        out[0] = f.rgb[0];
        out[1] = f.rgb[1];
        out[2] = f.rgb[2];
        out[3] = 255;
      }
  }
  return image;
}

std::uint8_t to_byte(double v) { return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L)); }

Rgb palette_colour(const Palette& palette, std::uint8_t index) {
  return {palette[3 * index], palette[3 * index + 1], palette[3 * index + 2]};
}

VoxelShader view_shader(const RenderOptions& options, RenderView view) {
  Vec3 light = normalized(options.light);
  if (light == Vec3{0, 0, 0}) light = {0, 0, 1};
  return [&options, view, light](std::size_t, int, int, int, const Voxel& v,
                                 const std::optional<Vec3>& n) -> Rgb {
    const Rgb colour = palette_colour(options.palette, v.colour);
    if (view == RenderView::colors) return colour;
    if (!n) return no_direction_colour;
    switch (view) {
      case RenderView::lit: {
        const double k = options.ambient + options.diffuse * std::max(dot(*n, light), 0.0);
        return {to_byte(colour[0] * k), to_byte(colour[1] * k), to_byte(colour[2] * k)};
      }
      case RenderView::normals: {
        const std::uint8_t grey = to_byte(255 * std::max((*n)[2], 0.0));
        return {grey, grey, grey};
      }
      case RenderView::direction:
        return {to_byte(((*n)[0] + 1) / 2 * 255), to_byte(((*n)[1] + 1) / 2 * 255),
                to_byte(((*n)[2] + 1) / 2 * 255)};
      case RenderView::colors:
        break;
    }
    return colour;
  };
}

}  // namespace

Image render_model(const Model& model, const Animation* animation, const RenderOptions& options) {
  std::vector<Face> faces;
  collect_faces(model, animation, options, view_shader(options, options.view), faces);
  Bounds bounds;
  bounds.add(faces);
  return rasterize(faces, framing_for(bounds, options.pixels_per_voxel));
}

Image render_comparison(const Model& model, const Animation* animation, const Model& other,
                        const Animation* other_animation, const RenderOptions& options) {
  const VoxelShader lit = view_shader(options, RenderView::lit);
  std::vector<Face> first, second, angles;
  collect_faces(model, animation, options, lit, first);
  collect_faces(other, other_animation, options, lit, second);
  // Angles are taken in the grid frame, between the two models' stored normals of a voxel.
  const VoxelShader angle_between = [&model, &other](std::size_t si, int x, int y, int z, const Voxel& v,
                                                     const std::optional<Vec3>&) -> Rgb {
    if (si >= other.sections.size()) return no_counterpart_colour;
    const Section& theirs = other.sections[si];
    if (!theirs.grid.contains(x, y, z) || !theirs.grid.solid(x, y, z)) return no_counterpart_colour;
    const NormalTable* table_a = NormalTable::for_type(model.sections[si].normal_type);
    const NormalTable* table_b = NormalTable::for_type(theirs.normal_type);
    const std::optional<Vec3> a = table_a ? table_a->direction(v.normal) : std::nullopt;
    const std::optional<Vec3> b = table_b ? table_b->direction(theirs.grid.at(x, y, z).normal) : std::nullopt;
    if (!a || !b) return no_direction_colour;
    const double cosine = std::clamp(dot(normalized(*a), normalized(*b)), -1.0, 1.0);
    const double degrees = std::acos(cosine) * 180 / std::numbers::pi;
    const std::uint8_t fade = to_byte(255 * (1 - std::min(degrees, 90.0) / 90));
    return {255, fade, fade};
  };
  collect_faces(model, animation, options, angle_between, angles);
  Bounds bounds;
  bounds.add(first);
  bounds.add(second);
  const Framing framing = framing_for(bounds, options.pixels_per_voxel);
  const Image panels[3] = {rasterize(first, framing), rasterize(second, framing), rasterize(angles, framing)};
  return tile_images(panels, 3);
}

Image tile_images(std::span<const Image> images, int columns) {
  if (images.empty() || columns <= 0) return Image(1, 1);
  int cell_w = 1, cell_h = 1;
  for (const Image& i : images) {
    cell_w = std::max(cell_w, i.width);
    cell_h = std::max(cell_h, i.height);
  }
  const int count = static_cast<int>(images.size());
  const int cols = std::min(columns, count), rows = (count + cols - 1) / cols;
  if (static_cast<double>(cell_w) * cols * cell_h * rows > max_pixels) {
    throw Error(Error::Kind::invalid_input, {}, std::nullopt, {}, std::nullopt,
                "the sheet would be over 16 million pixels; lower the zoom or the number of views");
  }
  Image sheet(cell_w * cols, cell_h * rows);
  for (int n = 0; n < count; ++n) {
    const Image& i = images[n];
    const int ox = (n % cols) * cell_w + (cell_w - i.width) / 2;
    const int oy = (n / cols) * cell_h + (cell_h - i.height) / 2;
    for (int y = 0; y < i.height; ++y) std::copy_n(i.pixel(0, y), 4 * i.width, sheet.pixel(ox, oy + y));
  }
  return sheet;
}

}  // namespace voxnorm
