// `voxnorm render INPUT [-o OUT.png] [--view ...] [--against OTHER] [--frame N]
// [--yaw DEG --pitch DEG | --turntable K] [--zoom PX] [--palette FILE.pal] [--light X,Y,Z] [--force]`:
// a PNG preview of a model.
#include <cmath>
#include <iostream>

#include "cli_common.hpp"
#include "voxnorm/files.hpp"
#include "voxnorm/render.hpp"

namespace voxnorm::cli {
namespace {

struct RenderArgs {
  std::string input, output, view = "lit", against, palette;
  std::size_t frame = 0;
  double yaw = 45, pitch = 30, zoom = 4;
  int turntable = 0;
  std::vector<double> light;
  bool force = false;
};

RenderView parse_view(const std::string& name) {
  if (name == "normals") return RenderView::normals;
  if (name == "colors") return RenderView::colors;
  if (name == "direction") return RenderView::direction;
  return RenderView::lit;
}

// Names the model in errors the renderer raises without knowing the file.
[[noreturn]] void rethrow_for(const Error& e, const std::string& file) {
  if (!e.file().empty()) throw e;
  throw Error(e.kind(), file, e.section(), {}, e.offset(), e.message());
}

int run(const RenderArgs& a) {
  const std::filesystem::path output = a.output.empty()
                                           ? std::filesystem::path(a.input).replace_extension(".png")
                                           : std::filesystem::path(a.output);
  const ModelFile model = load_model_file(a.input);
  print_warnings(model);
  std::optional<ModelFile> other;
  if (!a.against.empty()) {
    other = load_model_file(a.against);
    print_warnings(*other);
  }
  // The renderer checks the frame too, but only here is it known which file lacks it.
  const ModelFile* const inputs[2] = {&model, other ? &*other : nullptr};
  for (const ModelFile* f : inputs) {
    const std::size_t frames =
        f && f->animation && f->animation->frame_count > 0 ? f->animation->frame_count : 1;
    if (f && a.frame >= frames) {
      throw Error(Error::Kind::invalid_input, f->path.string(), std::nullopt, {}, std::nullopt,
                  "frame " + std::to_string(a.frame) + " does not exist: the model has " +
                      std::to_string(frames) + " frame(s), numbered from 0" +
                      (f->animation ? "" : " (no .hva)"));
    }
  }
  std::optional<Palette> external;
  if (!a.palette.empty()) external = read_palette(read_file(a.palette, 1 << 20), a.palette);

  RenderOptions options;
  options.view = parse_view(a.view);
  options.pitch_degrees = a.pitch;
  options.pixels_per_voxel = a.zoom;
  options.frame = a.frame;
  if (!a.light.empty()) options.light = {a.light[0], a.light[1], a.light[2]};
  options.palette = choose_palette(model.model, external);
  if (external && !model.model.palettes.empty() && !model.model.palettes[0].all_zero()) {
    std::cerr << "voxnorm: note: " << a.input << " has its own palette; --palette is not used\n";
  }

  const int views = a.turntable > 0 ? a.turntable : 1;
  std::vector<Image> pictures;
  for (int i = 0; i < views; ++i) {
    options.yaw_degrees = a.yaw + 360.0 * i / views;
    try {
      if (other) {
        pictures.push_back(render_comparison(model.model, model.animation ? &*model.animation : nullptr,
                                             other->model, other->animation ? &*other->animation : nullptr,
                                             options));
      } else {
        pictures.push_back(render_model(model.model, model.animation ? &*model.animation : nullptr, options));
      }
    } catch (const Error& e) {
      rethrow_for(e, a.input);
    }
  }
  // A comparison is a row of three panels: turntable views of it stack as rows.
  const Image sheet = pictures.size() == 1 ? pictures[0] : tile_images(pictures, other ? 1 : views);

  std::error_code ec;
  if (std::filesystem::equivalent(a.input, output, ec) ||
      (!a.against.empty() && std::filesystem::equivalent(a.against, output, ec)) ||
      (model.hva_path && std::filesystem::equivalent(*model.hva_path, output, ec))) {
    throw Error(Error::Kind::io_write, output.string(), std::nullopt, {}, std::nullopt,
                "is an input; render never writes over its input, choose another output");
  }
  std::vector<std::uint8_t> png;
  try {
    png = encode_png(sheet);
  } catch (const Error& e) {
    rethrow_for(e, output.string());
  }
  AtomicWriteBatch batch;
  batch.stage(output, png, a.force);
  batch.commit();
  return exit_ok;
}

}  // namespace

void add_render(CLI::App& app, int& exit_code) {
  auto* cmd = app.add_subcommand("render",
                                 "Draw a model as a PNG preview (lit, normals, colours, direction, compare)");
  auto a = std::make_shared<RenderArgs>();
  cmd->add_option("INPUT", a->input, "VXL model to draw; a sibling .hva places its sections")->required();
  cmd->add_option("-o,--output", a->output, "PNG to write (default: INPUT with extension .png)");
  cmd->add_option(
         "--view", a->view,
         "lit: palette colour x (ambient + diffuse max(n.L, 0)); normals: grey by how much the normal "
         "faces the camera; colors: palette only; direction: normal as RGB; compare: INPUT and "
         "--against side by side plus their normal angle (white 0 deg to red 90 deg)")
      ->check(CLI::IsMember({"lit", "normals", "colors", "direction", "compare"}));
  cmd->add_option("--against", a->against, "second model for --view compare (same geometry)");
  cmd->add_option("--frame", a->frame, "HVA frame that places the sections (default 0)");
  auto* yaw = cmd->add_option("--yaw", a->yaw, "camera yaw in degrees (default 45: front-left of the model)");
  cmd->add_option("--pitch", a->pitch, "camera elevation in degrees (default 30, the game's)")
      ->check(CLI::Range(-90.0, 90.0));
  auto* turntable =
      cmd->add_option("--turntable", a->turntable, "K views, yaw stepping by 360/K, on one sheet")
          ->check(CLI::Range(1, 64));
  turntable->excludes(yaw);
  cmd->add_option("--zoom", a->zoom, "pixels per voxel (default 4)")->check(CLI::Range(0.25, 64.0));
  cmd->add_option("--palette", a->palette,
                  "768-byte .pal (6- or 8-bit) used when the model's own palette is all zeros");
  cmd->add_option("--light", a->light,
                  "direction toward the light in the camera frame: X,Y,Z "
                  "(x right, y up, z toward the viewer; default -0.5,0.7,0.5)")
      ->delimiter(',')
      ->expected(3);
  cmd->add_flag("--force", a->force, "Overwrite the output if it exists");
  cmd->callback([a, &exit_code] {
    const bool compare = a->view == "compare";
    if (compare != !a->against.empty()) {
      std::cerr << "voxnorm: error: --view compare and --against OTHER go together\n";
      exit_code = exit_usage;
      return;
    }
    const bool light_ok = a->light.empty() || (std::isfinite(a->light[0]) && std::isfinite(a->light[1]) &&
                                               std::isfinite(a->light[2]) &&
                                               (a->light[0] != 0 || a->light[1] != 0 || a->light[2] != 0));
    if (!light_ok || !std::isfinite(a->yaw) || !std::isfinite(a->pitch) || !std::isfinite(a->zoom)) {
      std::cerr
          << "voxnorm: error: --yaw, --pitch, --zoom and --light need finite numbers, --light a non-zero "
             "direction\n";
      exit_code = exit_usage;
      return;
    }
    try {
      exit_code = combine(exit_code, run(*a));
    } catch (const Error& e) {
      print_error(e);
      exit_code = combine(exit_code, exit_code_for(e));
    }
  });
}

}  // namespace voxnorm::cli
