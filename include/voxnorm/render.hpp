// A software renderer for previews: every voxel drawn as a cube whose faces all take that voxel's
// colour and normal (as the game and VXLSE do), orthographic camera, depth buffer, transparent
// background. Sections are placed by their tailer bounds and the HVA matrix of one frame
// (vxl-format.md §2.7); normals are turned with their section so that lighting stays right.
//
// Frames: the model frame of the file (x forward, y right, z up, OpenRA's reading) is shown
// mirrored in y, as OpenRA does, so that a model is not drawn as its mirror image. The camera
// frame has x to the right of the picture, y up the picture and z toward the viewer.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "voxnorm/model.hpp"
#include "voxnorm/normal_table.hpp"

namespace voxnorm {

// 8-bit RGBA pixels, row-major from the top-left corner; alpha 0 where nothing was drawn.
struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgba;  // 4 * width * height bytes

  Image() = default;
  Image(int w, int h) : width(w), height(h), rgba(static_cast<std::size_t>(w) * h * 4, 0) {}
  std::uint8_t* pixel(int x, int y) { return &rgba[(static_cast<std::size_t>(y) * width + x) * 4]; }
  const std::uint8_t* pixel(int x, int y) const {
    return &rgba[(static_cast<std::size_t>(y) * width + x) * 4];
  }
};

// 256 RGB triples, 8-bit.
using Palette = std::array<std::uint8_t, 768>;

// Index i is grey 48 + 207·i/255: neutral, and dark indices stay visible on a dark page.
Palette grey_ramp_palette();
// A 768-byte .pal file; 6-bit when every value is at most 63 (scaled to 0..255), else 8-bit.
// Throws Error(invalid_input) naming `source` for any other size.
Palette read_palette(std::span<const std::uint8_t> bytes, const std::string& source);
// The palette rule of `voxnorm render`: the model's own palette when it is not all zeros, else
// `external` (a --palette file), else the grey ramp.
Palette choose_palette(const Model& model, const std::optional<Palette>& external);

enum class RenderView {
  lit,        // palette colour × (ambient + diffuse · max(n·L, 0))
  normals,    // grey 255 · max(n·view, 0): white where the normal faces the camera
  colors,     // palette colour only
  direction,  // the camera-frame normal as RGB, (n + 1) / 2 · 255
};

// Drawn for voxels whose normal index has no direction in lit, normals and direction views.
inline constexpr std::array<std::uint8_t, 3> no_direction_colour{255, 0, 255};  // magenta
// Drawn in the angle panel of render_comparison for voxels that `other` does not have.
inline constexpr std::array<std::uint8_t, 3> no_counterpart_colour{0, 128, 255};  // blue

struct RenderOptions {
  RenderView view = RenderView::lit;
  // Default camera: the game's isometric view. Yaw 45° puts the camera in front of the model and
  // to its left (the model's front points to the lower left of the picture); pitch 30° is the
  // elevation that makes the game's 2:1 diamond tiles.
  double yaw_degrees = 45.0;
  double pitch_degrees = 30.0;
  double pixels_per_voxel = 4.0;  // pixels per model unit (one voxel when bounds/size is 1)
  std::size_t frame = 0;          // HVA frame; must be < frame_count when there is an animation
  // Toward the light, in the camera frame: from the upper left, a little in front of the model,
  // so that tops are bright and the sides facing the camera half lit. Need not be unit length.
  Vec3 light{-0.5, 0.7, 0.5};
  double ambient = 0.6, diffuse = 0.4;  // OpenRA's RenderVoxels defaults
  Palette palette = grey_ramp_palette();
};

// Renders one model (and optional animation). The picture is cropped to the projected bounds
// of the model plus a one-pixel margin. Throws Error(invalid_input) when the frame is out of
// range (a model without animation has frame 0 only) or the picture would be over 16384 pixels
// a side or 16 million in all.
Image render_model(const Model& model, const Animation* animation, const RenderOptions& options);

// Three panels side by side with the same camera and framing: `model` lit, `other` lit, and
// `model`'s geometry coloured by the angle between the two normals of each voxel (paired by
// section index and grid position): white at 0°, turning to pure red at 90° and beyond;
// no_direction_colour when either normal has no direction, no_counterpart_colour when `other`
// has no voxel there.
Image render_comparison(const Model& model, const Animation* animation, const Model& other,
                        const Animation* other_animation, const RenderOptions& options);

// Lays images out on a sheet, `columns` per row, each centred in a cell as big as the largest.
Image tile_images(std::span<const Image> images, int columns);

// PNG (8-bit RGBA, no timestamp: the same image always gives the same bytes) through libpng.
std::vector<std::uint8_t> encode_png(const Image& image);
// Throws Error(invalid_input) naming `source` when the bytes are not a PNG libpng can read.
Image decode_png(std::span<const std::uint8_t> bytes, const std::string& source);

}  // namespace voxnorm
