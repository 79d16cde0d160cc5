// The preview renderer (render.hpp) on project-made models, the `voxnorm render` command, and every
// shared model rendered once.
#include "voxnorm/render.hpp"

#include <cmath>
#include <numbers>

#include "test_support.hpp"
#include "voxnorm/files.hpp"
#include "voxnorm/model_file.hpp"
#include "voxnorm/shapes.hpp"

namespace voxnorm {
namespace {

using test::run_cli;

using test::q;

// A palette where index 1 is white, 2 red, 3 green, 4 blue (the rest black).
Palette test_palette() {
  Palette p{};
  const std::uint8_t colours[5][3] = {{0, 0, 0}, {255, 255, 255}, {255, 0, 0}, {0, 255, 0}, {0, 0, 255}};
  for (int i = 0; i < 5; ++i)
    for (int c = 0; c < 3; ++c) p[3 * i + c] = colours[i][c];
  return p;
}

Section section_of(VoxelGrid grid, const char* name) {
  Section s;
  s.set_name(name);
  s.normal_type = 4;
  s.min_bounds = {-grid.nx() / 2.0f, -grid.ny() / 2.0f, 0.0f};
  s.max_bounds = {grid.nx() / 2.0f, grid.ny() / 2.0f, static_cast<float>(grid.nz())};
  s.grid = std::move(grid);
  return s;
}

// A digitized sphere of radius r whose voxels carry the exact sphere normal, snapped to RA2.
Model sphere_model(double r) {
  const int n = static_cast<int>(std::ceil(2 * r)) + 2;
  const double c = n / 2.0;
  VoxelGrid grid = digitize([c, r](const Vec3& p) { return std::hypot(p[0] - c, p[1] - c, p[2] - c) - r; }, n,
                            n, n, [](int, int, int) { return std::uint8_t{1}; });
  const NormalTable& table = NormalTable::red_alert_2();
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x)
        if (grid.solid(x, y, z))
          grid.at(x, y, z).normal = table.nearest({x + 0.5 - c, y + 0.5 - c, z + 0.5 - c});
  Model m;
  m.sections.push_back(section_of(std::move(grid), "SPHERE"));
  return m;
}

double luminance(const std::uint8_t* px) { return (px[0] + px[1] + px[2]) / 3.0; }

// The unit vector toward the camera, in the model frame (render.hpp: the display mirrors y).
Vec3 toward_camera(double yaw_degrees, double pitch_degrees) {
  const double yaw = yaw_degrees * std::numbers::pi / 180, pitch = pitch_degrees * std::numbers::pi / 180;
  return {std::cos(pitch) * std::cos(yaw), -std::cos(pitch) * std::sin(yaw), std::sin(pitch)};
}

TEST(Render, SphereLitFromTheCameraIsBrightestAtItsCentre) {
  const Model sphere = sphere_model(12);
  RenderOptions o;
  o.palette = test_palette();
  o.light = {0, 0, 1};
  o.ambient = 0;
  o.diffuse = 1;
  const Image image = render_model(sphere, nullptr, o);
  double brightest = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      if (image.pixel(x, y)[3]) brightest = std::max(brightest, luminance(image.pixel(x, y)));
  const int cx = image.width / 2, cy = image.height / 2;
  EXPECT_GE(luminance(image.pixel(cx, cy)), brightest - 8) << "centre " << luminance(image.pixel(cx, cy));
  EXPECT_GT(brightest, 245);
  // Brightness falls off from the centre: mean over rings of growing radius decreases.
  const double radius_px = 12 * o.pixels_per_voxel;
  double previous = 256;
  for (double ring : {0.1, 0.5, 0.75, 0.9}) {
    double sum = 0;
    int count = 0;
    for (int a = 0; a < 64; ++a) {
      const double t = a * 2 * std::numbers::pi / 64;
      const int x = cx + static_cast<int>(std::lround(ring * radius_px * std::cos(t)));
      const int y = cy + static_cast<int>(std::lround(ring * radius_px * std::sin(t)));
      ASSERT_GT(image.pixel(x, y)[3], 0) << "ring " << ring << " should lie on the sphere";
      sum += luminance(image.pixel(x, y));
      ++count;
    }
    const double mean = sum / count;
    EXPECT_LT(mean, previous + 1e-9) << "ring " << ring;
    previous = mean;
  }
  EXPECT_LT(previous, 160);
}

TEST(Render, NormalsViewGreyIsMonotoneInNormalDotView) {
  // One voxel per RA2 direction; the normals view of it is one flat grey.
  RenderOptions o;
  o.view = RenderView::normals;
  const Vec3 view = toward_camera(o.yaw_degrees, o.pitch_degrees);
  std::vector<std::pair<double, int>> samples;  // (n·view, grey)
  const NormalTable& table = NormalTable::red_alert_2();
  for (std::size_t i = 0; i < table.size(); ++i) {
    VoxelGrid grid(1, 1, 1);
    grid.set(0, 0, 0, Voxel{1, static_cast<std::uint8_t>(i)});
    Model m;
    m.sections.push_back(section_of(std::move(grid), "ONE"));
    const Image image = render_model(m, nullptr, o);
    const std::uint8_t* px = image.pixel(image.width / 2, image.height / 2);
    ASSERT_EQ(px[3], 255);
    EXPECT_EQ(px[0], px[1]);
    EXPECT_EQ(px[1], px[2]);
    const Vec3 n = table.entries()[i];
    const double d = n[0] * view[0] + n[1] * view[1] + n[2] * view[2];
    EXPECT_NEAR(px[0], 255 * std::max(d, 0.0), 1.01) << "entry " << i;
    samples.push_back({d, px[0]});
  }
  std::sort(samples.begin(), samples.end());
  for (std::size_t i = 1; i < samples.size(); ++i) {
    EXPECT_LE(samples[i - 1].second, samples[i].second) << "at n.view " << samples[i].first;
  }
  EXPECT_EQ(samples.front().second, 0);
  EXPECT_GE(samples.back().second, 250);
}

TEST(Render, EmptyPixelsAreTransparent) {
  const Image image = render_model(sphere_model(8), nullptr, RenderOptions{});
  int drawn = 0, empty = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      const std::uint8_t* px = image.pixel(x, y);
      ASSERT_TRUE(px[3] == 0 || px[3] == 255);
      if (px[3] == 0) {
        EXPECT_EQ(px[0] | px[1] | px[2], 0);
        ++empty;
      } else {
        ++drawn;
      }
    }
  EXPECT_EQ(image.pixel(0, 0)[3], 0);
  EXPECT_EQ(image.pixel(image.width - 1, image.height - 1)[3], 0);
  EXPECT_GT(drawn, 0);
  EXPECT_GT(empty, 0);
  Model nothing;
  nothing.sections.push_back(section_of(VoxelGrid(3, 3, 3), "EMPTY"));
  const Image blank = render_model(nothing, nullptr, RenderOptions{});
  for (std::uint8_t b : blank.rgba) EXPECT_EQ(b, 0);
}

TEST(Render, NormalsWithoutDirectionAreMagenta) {
  VoxelGrid grid(2, 2, 2);
  for (int i = 0; i < 8; ++i) grid.set(i % 2, (i / 2) % 2, i / 4, Voxel{1, 250});  // 250: no RA2 direction
  Model m;
  m.sections.push_back(section_of(std::move(grid), "BAD"));
  for (RenderView view : {RenderView::lit, RenderView::normals, RenderView::direction}) {
    RenderOptions o;
    o.view = view;
    const Image image = render_model(m, nullptr, o);
    const std::uint8_t* px = image.pixel(image.width / 2, image.height / 2);
    EXPECT_EQ(px[0], no_direction_colour[0]);
    EXPECT_EQ(px[1], no_direction_colour[1]);
    EXPECT_EQ(px[2], no_direction_colour[2]);
  }
  RenderOptions colors;
  colors.view = RenderView::colors;
  colors.palette = test_palette();
  const Image image = render_model(m, nullptr, colors);
  EXPECT_EQ(image.pixel(image.width / 2, image.height / 2)[1], 255);  // palette white
}

// Two 2×2×2 cubes: section 0 red, section 1 green; each frame of the HVA moves section 1.
struct TwoSections {
  Model model;
  Animation animation;
};

TwoSections two_sections() {
  TwoSections t;
  for (std::uint8_t colour : {std::uint8_t{2}, std::uint8_t{3}}) {
    VoxelGrid grid(2, 2, 2);
    for (int i = 0; i < 8; ++i) grid.set(i % 2, (i / 2) % 2, i / 4, Voxel{colour, 0});
    t.model.sections.push_back(section_of(std::move(grid), colour == 2 ? "RED" : "GREEN"));
  }
  t.model.palettes[0].rgb = test_palette();
  t.animation.frame_count = 2;
  t.animation.raw_section_names.resize(2);
  const std::array<float, 12> identity{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
  // Translations are in HVA units: × scale (1/12) × bounds/size (1) gives voxels.
  std::array<float, 12> up10 = identity, side6 = identity;
  up10[11] = 10 * 12.0f;
  side6[7] = 6 * 12.0f;
  t.animation.matrices = {identity, up10, identity, side6};
  return t;
}

// Mean pixel position of a colour (palette index 2 = red, 3 = green).
std::array<double, 2> centroid(const Image& image, int channel) {
  double sx = 0, sy = 0;
  int n = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      const std::uint8_t* px = image.pixel(x, y);
      if (px[3] && px[channel] > 100 && px[(channel + 1) % 3] < 50) {
        sx += x;
        sy += y;
        ++n;
      }
    }
  EXPECT_GT(n, 0) << "colour channel " << channel << " not drawn";
  return {sx / std::max(n, 1), sy / std::max(n, 1)};
}

TEST(Render, SectionsGoWhereTheHvaMatricesPutThem) {
  const TwoSections t = two_sections();
  RenderOptions o;
  o.view = RenderView::colors;
  o.palette = t.model.palettes[0].rgb;
  o.yaw_degrees = 0;  // looking along -x: the picture's right is the model's -y, up is +z
  o.pitch_degrees = 0;
  o.pixels_per_voxel = 5;
  const Image frame0 = render_model(t.model, &t.animation, o);
  const auto red0 = centroid(frame0, 0), green0 = centroid(frame0, 1);
  EXPECT_NEAR(green0[0], red0[0], 0.5);
  EXPECT_NEAR(red0[1] - green0[1], 10 * 5, 0.5);  // green 10 voxels higher
  o.frame = 1;
  const Image frame1 = render_model(t.model, &t.animation, o);
  const auto red1 = centroid(frame1, 0), green1 = centroid(frame1, 1);
  EXPECT_NEAR(green1[1], red1[1], 0.5);
  EXPECT_NEAR(red1[0] - green1[0], 6 * 5, 0.5);  // +y is to the left in the mirrored display
  o.frame = 2;
  EXPECT_THROW(render_model(t.model, &t.animation, o), Error);
  // Without the HVA the tailer transforms (identity) put both cubes in the same place.
  o.frame = 0;
  const Image still = render_model(t.model, nullptr, o);
  EXPECT_LT(still.width, frame1.width);
}

TEST(Render, RotatedSectionTurnsItsNormals) {
  // A voxel whose normal is +x, in a section turned 90° about z (x → y): lit from the model's +y,
  // it must be as bright as the unturned voxel lit from +x.
  VoxelGrid grid(1, 1, 1);
  grid.set(0, 0, 0, Voxel{1, NormalTable::red_alert_2().nearest({1, 0, 0})});
  Model m;
  m.sections.push_back(section_of(grid, "ONE"));
  m.palettes[0].rgb = test_palette();
  Animation turned;
  turned.frame_count = 1;
  turned.raw_section_names.resize(1);
  turned.matrices = {{0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1, 0}};
  RenderOptions o;
  o.palette = test_palette();
  o.ambient = 0;
  o.diffuse = 1;
  o.pitch_degrees = 0;
  // Camera straight in front of the lit direction, light from the camera: brightest possible.
  o.light = {0, 0, 1};
  o.yaw_degrees = 0;  // toward camera = model +x
  const Image plain = render_model(m, nullptr, o);
  o.yaw_degrees = -90;  // toward camera = model +y
  const Image rotated = render_model(m, &turned, o);
  const std::uint8_t* a = plain.pixel(plain.width / 2, plain.height / 2);
  const std::uint8_t* b = rotated.pixel(rotated.width / 2, rotated.height / 2);
  EXPECT_GT(a[0], 240);
  EXPECT_NEAR(a[0], b[0], 2);
  const Image unturned_there = render_model(m, nullptr, o);
  EXPECT_LT(unturned_there.pixel(unturned_there.width / 2, unturned_there.height / 2)[0], 40);
}

TEST(Render, SameInputGivesSamePngBytes) {
  const Model sphere = sphere_model(9);
  const Image image = render_model(sphere, nullptr, RenderOptions{});
  const auto first = encode_png(image);
  const auto second = encode_png(render_model(sphere, nullptr, RenderOptions{}));
  EXPECT_EQ(first, second);
  const Image decoded = decode_png(first, "sphere.png");
  EXPECT_EQ(decoded.width, image.width);
  EXPECT_EQ(decoded.height, image.height);
  EXPECT_EQ(decoded.rgba, image.rgba);
  EXPECT_THROW(decode_png(std::vector<std::uint8_t>{1, 2, 3}, "junk.png"), Error);
}

TEST(Render, ComparisonShowsTheAngleBetweenNormals) {
  const Model a = sphere_model(8);
  Model b = a;
  const Image same = render_comparison(a, nullptr, b, nullptr, RenderOptions{});
  const Image single = render_model(a, nullptr, RenderOptions{});
  EXPECT_EQ(same.width, 3 * single.width);
  EXPECT_EQ(same.height, single.height);
  // Third panel: every drawn pixel white when the normals agree.
  const int w = single.width;
  for (int y = 0; y < same.height; ++y)
    for (int x = 2 * w; x < 3 * w; ++x)
      if (same.pixel(x, y)[3]) {
        ASSERT_EQ(same.pixel(x, y)[1], 255);
      }
  // Flip every normal of b: 180° everywhere, drawn pure red.
  VoxelGrid& g = b.sections[0].grid;
  const NormalTable& table = NormalTable::red_alert_2();
  for (Voxel& v : g.voxels().cells()) {
    const Vec3 d = *table.direction(v.normal);
    v.normal = table.nearest({-d[0], -d[1], -d[2]});
  }
  const Image flipped = render_comparison(a, nullptr, b, nullptr, RenderOptions{});
  const std::uint8_t* px = flipped.pixel(2 * w + w / 2, flipped.height / 2);
  EXPECT_EQ(px[0], 255);
  EXPECT_EQ(px[1], 0);
  EXPECT_EQ(px[2], 0);
}

TEST(Render, TileImagesCentresEachInItsCell) {
  std::vector<Image> images{Image(4, 2), Image(2, 6)};
  images[1].pixel(0, 0)[3] = 255;
  const Image sheet = tile_images(images, 2);
  EXPECT_EQ(sheet.width, 8);
  EXPECT_EQ(sheet.height, 6);
  EXPECT_EQ(sheet.pixel(5, 0)[3], 255);
}

TEST(Palettes, SixBitFilesAreScaledAndWrongSizesRefused) {
  std::vector<std::uint8_t> six(768, 0), eight(768, 0);
  six[0] = 63;
  six[1] = 32;
  eight[0] = 64;
  eight[1] = 200;
  const Palette a = read_palette(six, "six.pal");
  EXPECT_EQ(a[0], 255);
  EXPECT_EQ(a[1], 130);
  const Palette b = read_palette(eight, "eight.pal");
  EXPECT_EQ(b[0], 64);
  EXPECT_EQ(b[1], 200);
  EXPECT_THROW(read_palette(std::vector<std::uint8_t>(767), "short.pal"), Error);

  Model zero;
  EXPECT_EQ(choose_palette(zero, std::nullopt), grey_ramp_palette());
  EXPECT_EQ(choose_palette(zero, b), b);
  Model own = zero;  // a copy: GCC 12 warns falsely on a second default-constructed Model here
  own.palettes[0].rgb[5] = 9;
  EXPECT_EQ(choose_palette(own, b), own.palettes[0].rgb);
}

// ---- the command ----

std::filesystem::path write_two_sections(const test::ScratchDir& dir) {
  const TwoSections t = two_sections();
  test::write_bytes(dir / "two.vxl", write_vxl(t.model));
  test::write_bytes(dir / "two.hva", write_hva(t.animation));
  return dir / "two.vxl";
}

TEST(RenderCli, WritesAPngOfTheExpectedSize) {
  test::ScratchDir dir;
  const auto model = write_two_sections(dir);
  const auto r = run_cli("render " + q(model), dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const ModelFile f = load_model_file(model);
  RenderOptions defaults;
  defaults.palette = choose_palette(f.model, std::nullopt);
  const Image expected = render_model(f.model, &*f.animation, defaults);
  const Image png = decode_png(test::read_bytes(dir / "two.png"), "two.png");
  EXPECT_EQ(png.width, expected.width);
  EXPECT_EQ(png.height, expected.height);
  EXPECT_EQ(png.rgba, expected.rgba);

  const auto sheet =
      run_cli("render " + q(model) + " --turntable 4 --zoom 2 -o " + q(dir / "sheet.png"), dir.path());
  ASSERT_EQ(sheet.exit_code, 0) << sheet.err;
  std::vector<Image> views;
  for (int i = 0; i < 4; ++i) {
    RenderOptions o = defaults;
    o.pixels_per_voxel = 2;
    o.yaw_degrees = 45 + 90 * i;
    views.push_back(render_model(f.model, &*f.animation, o));
  }
  const Image turntable = decode_png(test::read_bytes(dir / "sheet.png"), "sheet.png");
  EXPECT_EQ(turntable.rgba, tile_images(views, 4).rgba);

  const auto compare =
      run_cli("render " + q(model) + " --view compare --against " + q(model) + " -o " + q(dir / "cmp.png"),
              dir.path());
  ASSERT_EQ(compare.exit_code, 0) << compare.err;
  EXPECT_EQ(decode_png(test::read_bytes(dir / "cmp.png"), "cmp.png").width, 3 * expected.width);
}

TEST(RenderCli, RefusesToOverwriteWithoutForce) {
  test::ScratchDir dir;
  const auto model = write_two_sections(dir);
  test::write_bytes(dir / "out.png", {'k', 'e', 'e', 'p'});
  const auto r = run_cli("render " + q(model) + " -o " + q(dir / "out.png"), dir.path());
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_EQ(test::read_text(dir / "out.png"), "keep");
  EXPECT_EQ(run_cli("render " + q(model) + " -o " + q(dir / "out.png") + " --force", dir.path()).exit_code,
            0);
  EXPECT_NE(test::read_text(dir / "out.png"), "keep");
  // Never over the input, even with --force.
  const auto before = test::read_bytes(model);
  EXPECT_EQ(run_cli("render " + q(model) + " -o " + q(model) + " --force", dir.path()).exit_code, 3);
  EXPECT_EQ(test::read_bytes(model), before);
}

TEST(RenderCli, BadFrameBadPaletteAndBadUsage) {
  test::ScratchDir dir;
  const auto model = write_two_sections(dir);
  const auto frame = run_cli("render " + q(model) + " --frame 2", dir.path());
  EXPECT_EQ(frame.exit_code, 2);
  EXPECT_NE(frame.err.find("frame 2"), std::string::npos) << frame.err;
  EXPECT_NE(frame.err.find("two.vxl"), std::string::npos) << frame.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "two.png"));
  EXPECT_EQ(run_cli("render " + q(model) + " --frame 1", dir.path()).exit_code, 0);

  test::write_bytes(dir / "bad.pal", std::vector<std::uint8_t>(100, 1));
  const auto pal = run_cli(
      "render " + q(model) + " --palette " + q(dir / "bad.pal") + " -o " + q(dir / "p.png"), dir.path());
  EXPECT_EQ(pal.exit_code, 2);
  EXPECT_NE(pal.err.find("768"), std::string::npos) << pal.err;

  EXPECT_EQ(run_cli("render " + q(model) + " --view compare", dir.path()).exit_code, 1);
  EXPECT_EQ(run_cli("render " + q(model) + " --view shiny", dir.path()).exit_code, 1);
  EXPECT_EQ(run_cli("render " + q(model) + " --yaw 10 --turntable 3", dir.path()).exit_code, 1);
  EXPECT_EQ(run_cli("render " + q(dir / "missing.vxl"), dir.path()).exit_code, 2);
}

TEST(RenderCli, EveryViewAndThePaletteRule) {
  test::ScratchDir dir;
  TwoSections t = two_sections();
  t.model.palettes[0].rgb.fill(0);  // all zeros: --palette applies
  test::write_bytes(dir / "zero.vxl", write_vxl(t.model));
  test::write_bytes(dir / "zero.hva", write_hva(t.animation));
  std::vector<std::uint8_t> pal(768, 0);
  pal[3 * 2] = 63;  // 6-bit: index 2 is full red
  test::write_bytes(dir / "red.pal", pal);
  for (const char* view : {"lit", "normals", "colors", "direction"}) {
    const auto r = run_cli("render " + q(dir / "zero.vxl") + " --view " + view + " --palette " +
                               q(dir / "red.pal") + " -o " + q(dir / (std::string(view) + ".png")),
                           dir.path());
    EXPECT_EQ(r.exit_code, 0) << view << ": " << r.err;
  }
  const Image colors = decode_png(test::read_bytes(dir / "colors.png"), "colors.png");
  const auto red = centroid(colors, 0);
  const std::uint8_t* px = colors.pixel(static_cast<int>(red[0]), static_cast<int>(red[1]));
  EXPECT_EQ(px[0], 255);
  EXPECT_EQ(px[1], 0);
  // Without --palette the grey ramp: index 2 is grey 49.
  ASSERT_EQ(run_cli("render " + q(dir / "zero.vxl") + " --view colors -o " + q(dir / "grey.png"), dir.path())
                .exit_code,
            0);
  const Image grey = decode_png(test::read_bytes(dir / "grey.png"), "grey.png");
  bool found = false;
  for (std::size_t i = 0; i + 3 < grey.rgba.size(); i += 4)
    if (grey.rgba[i + 3])
      found = found || (grey.rgba[i] == 49 && grey.rgba[i + 1] == 49 && grey.rgba[i + 2] == 49);
  EXPECT_TRUE(found);
}

// ---- every shared model ----

TEST(RenderCorpus, EverySharedModelRendersInEveryFrame) {
  VOXNORM_REQUIRE_SHARED("vxl");
  int rendered = 0;
  for (const auto& path : test::shared_models()) {
    SCOPED_TRACE(path.string());
    const ModelFile f = load_model_file(path);
    const std::size_t frames = f.animation && f.animation->frame_count > 0 ? f.animation->frame_count : 1;
    for (std::size_t step = 0; step <= frames; ++step) {  // frame 0 twice: lit and normals
      RenderOptions o;
      o.view = step == frames ? RenderView::normals : RenderView::lit;
      o.frame = step == frames ? 0 : step;
      o.palette = choose_palette(f.model, std::nullopt);
      const Image image = render_model(f.model, f.animation ? &*f.animation : nullptr, o);
      ASSERT_GT(image.width, 2);
      ASSERT_GT(image.height, 2);
      std::size_t drawn = 0;
      for (std::size_t i = 3; i < image.rgba.size(); i += 4) drawn += image.rgba[i] != 0;
      EXPECT_GT(drawn, 10u);
      EXPECT_FALSE(encode_png(image).empty());
    }
    ++rendered;
  }
  EXPECT_GT(rendered, 0);
}

}  // namespace
}  // namespace voxnorm
