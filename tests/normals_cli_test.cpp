// `voxnorm normals` as a modder runs it: only normal bytes change, every index is valid.
#include <nlohmann/json.hpp>

#include "test_support.hpp"
#include "voxnorm/files.hpp"
#include "voxnorm/normal_table.hpp"
#include "voxnorm/normals.hpp"
#include "voxnorm/shapes.hpp"

namespace voxnorm {
namespace {

using test::q;
using test::run_cli;

using test::write_example;

// The bytes `normals` writes for `model` with `options`, to dir / name (none if it failed).
std::vector<std::uint8_t> normals_output(const test::ScratchDir& dir, const std::filesystem::path& model,
                                         const std::string& name, const std::string& options) {
  const auto r = run_cli("normals " + q(model) + " -o " + q(dir / name) + options, dir.path());
  EXPECT_EQ(r.exit_code, 0) << options << ": " << r.err;
  return r.exit_code == 0 ? test::read_bytes(dir / name) : std::vector<std::uint8_t>{};
}

// `after` must equal `before` in every byte except normal bytes: rebuilding `before` with the
// normal indices of `after` has to give exactly `after`'s bytes. Returns how many normals differ.
std::size_t expect_only_normals_changed(const std::vector<std::uint8_t>& before_bytes,
                                        const std::vector<std::uint8_t>& after_bytes, const std::string& what,
                                        bool table_may_change = false) {
  Model before = read_vxl(before_bytes, what);
  const Model after = read_vxl(after_bytes, what);
  EXPECT_EQ(before_bytes.size(), after_bytes.size()) << what;
  EXPECT_EQ(before.sections.size(), after.sections.size()) << what;
  std::size_t changed = 0;
  for (std::size_t s = 0; s < before.sections.size() && s < after.sections.size(); ++s) {
    Section& b = before.sections[s];
    const Section& a = after.sections[s];
    EXPECT_EQ(b.grid.occupancy().cells(), a.grid.occupancy().cells()) << what;
    const NormalTable* table = NormalTable::for_type(a.normal_type);
    EXPECT_NE(table, nullptr) << what;
    for (std::size_t i = 0; i < b.grid.voxels().size(); ++i) {
      if (!b.grid.occupancy().cells()[i]) continue;
      Voxel& v = b.grid.voxels().cells()[i];
      const Voxel& w = a.grid.voxels().cells()[i];
      EXPECT_EQ(v.colour, w.colour);
      if (table) {
        EXPECT_TRUE(table->valid(w.normal)) << what << " section " << s << " index " << int(w.normal);
      }
      changed += v.normal != w.normal;
      v.normal = w.normal;
    }
    if (table_may_change) b.normal_type = a.normal_type;
  }
  EXPECT_EQ(write_vxl(before), after_bytes) << what << ": bytes other than normals differ";
  return changed;
}

TEST(NormalsCli, ExampleGetsNormalsAndNothingElseChanges) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  const auto r = run_cli("normals " + q(model) + " -o " + q(dir / "out.vxl") + " --json", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::size_t changed =
      expect_only_normals_changed(test::read_bytes(model), test::read_bytes(dir / "out.vxl"), "demo");
  EXPECT_GT(changed, 1000u);  // the example starts with every normal 0
  EXPECT_EQ(test::read_bytes(dir / "out.hva"), test::read_bytes(dir / "demo.hva"));
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["method"], "default");
  EXPECT_EQ(j["files"][0]["normals_changed"].get<std::size_t>(), changed);
  EXPECT_GT(j["files"][0]["surface_voxels"].get<std::size_t>(), 0u);
  EXPECT_TRUE(j["files"][0].contains("milliseconds"));
}

// A mod folder: every .vxl below it (any letter case, subfolders included) gets normals, and with
// --out-dir each output keeps its place below the output folder, its .hva beside it. An output
// folder inside the input folder is not read back as input on the next run.
TEST(NormalsCli, AFolderInputCoversEveryModelBelowIt) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  const auto mod = dir / "mod";
  std::filesystem::create_directories(mod / "units" / "tanks");
  const auto example = test::read_bytes(model), animation = test::read_bytes(dir / "demo.hva");
  test::write_bytes(mod / "a.vxl", example);
  test::write_bytes(mod / "a.hva", animation);
  test::write_bytes(mod / "units" / "tanks" / "HTNK.VXL", example);
  test::write_bytes(mod / "units" / "tanks" / "HTNK.HVA", animation);
  test::write_bytes(mod / "units" / "readme.txt", {'h', 'i'});
  const auto info = run_cli("info " + q(mod) + " --json", dir.path());
  ASSERT_EQ(info.exit_code, 0) << info.err;
  EXPECT_EQ(nlohmann::json::parse(info.out)["files"].size(), 2u);
  const auto r = run_cli("normals " + q(mod) + " --out-dir " + q(mod / "out") + " --json", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["files"].size(), 2u);
  for (const auto& out : {mod / "out" / "a.vxl", mod / "out" / "units" / "tanks" / "HTNK.VXL"}) {
    SCOPED_TRACE(out.string());
    ASSERT_TRUE(std::filesystem::exists(out));
    EXPECT_GT(expect_only_normals_changed(example, test::read_bytes(out), out.string()), 1000u);
  }
  EXPECT_EQ(test::read_bytes(mod / "out" / "units" / "tanks" / "HTNK.HVA"), animation);
  EXPECT_FALSE(std::filesystem::exists(mod / "out" / "units" / "readme.txt"));
  // Again, over the first run's outputs: the output folder is not an input.
  const auto again =
      run_cli("normals " + q(mod) + " --out-dir " + q(mod / "out") + " --force --json", dir.path());
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(nlohmann::json::parse(again.out)["files"].size(), 2u);
  EXPECT_FALSE(std::filesystem::exists(mod / "out" / "out"));
  // A folder without models, and -o with a folder, are errors.
  std::filesystem::create_directories(dir / "empty");
  const auto empty = run_cli("normals " + q(dir / "empty") + " --out-dir " + q(dir / "o"), dir.path());
  EXPECT_EQ(empty.exit_code, 2);
  EXPECT_NE(empty.err.find("no .vxl"), std::string::npos) << empty.err;
  EXPECT_EQ(run_cli("normals " + q(mod) + " -o " + q(dir / "x.vxl"), dir.path()).exit_code, 1);
}

TEST(NormalsCli, SameBytesWhateverTheThreadCount) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  const auto one = normals_output(dir, model, "one.vxl", " --threads 1");
  ASSERT_FALSE(one.empty());
  EXPECT_EQ(one, normals_output(dir, model, "two.vxl", " --threads 2"));
  EXPECT_EQ(one, normals_output(dir, model, "all.vxl", ""));
}

// The radius is --range (the paper's word) or --radius: the same option.
TEST(NormalsCli, RadiusIsAnotherNameForRange) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  // Checked as --range is: a radius below 1 is bad usage, and nothing is written.
  EXPECT_EQ(run_cli("normals " + q(model) + " -o " + q(dir / "x.vxl") + " --radius 0", dir.path()).exit_code,
            1);
  EXPECT_FALSE(std::filesystem::exists(dir / "x.vxl"));
  const auto range = normals_output(dir, model, "range.vxl", " --range 2");
  ASSERT_FALSE(range.empty());
  EXPECT_EQ(range, normals_output(dir, model, "radius.vxl", " --radius 2"));
  EXPECT_NE(range, normals_output(dir, model, "default.vxl", ""));  // the radius did change something
}

// The tangent method summed for the whole grid by FFT gives the direct sums' normals (the same
// bytes here), also on several threads; --summation is checked like the other options.
TEST(NormalsCli, TangentSummationFftGivesTheDirectBytes) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  const std::string tangent = " --method tangent --range 20 --summation ";
  if (!summation_available(Summation::fft)) {
    EXPECT_EQ(
        run_cli("normals " + q(model) + " -o " + q(dir / "f.vxl") + tangent + "fft", dir.path()).exit_code,
        1);
    GTEST_SKIP() << "built without FFTW (VOXNORM_WITH_FFTW)";
  }
  ASSERT_EQ(
      run_cli("normals " + q(model) + " -o " + q(dir / "d.vxl") + tangent + "direct", dir.path()).exit_code,
      0);
  ASSERT_EQ(
      run_cli("normals " + q(model) + " -o " + q(dir / "f1.vxl") + tangent + "fft --threads 1", dir.path())
          .exit_code,
      0);
  ASSERT_EQ(
      run_cli("normals " + q(model) + " -o " + q(dir / "f2.vxl") + tangent + "fft --threads 2", dir.path())
          .exit_code,
      0);
  EXPECT_EQ(test::read_bytes(dir / "d.vxl"), test::read_bytes(dir / "f1.vxl"));
  EXPECT_EQ(test::read_bytes(dir / "f1.vxl"), test::read_bytes(dir / "f2.vxl"));
  EXPECT_EQ(
      run_cli("normals " + q(model) + " -o " + q(dir / "x.vxl") + tangent + "fast", dir.path()).exit_code, 1);
}

TEST(NormalsCli, OnlyMissingKeepsExistingNormals) {
  test::ScratchDir dir;
  ExampleModel ex = make_example_model();
  // Give the upper half of the hull a valid non-zero normal, leave the rest at 0.
  VoxelGrid& g = ex.model.sections[0].grid;
  for (int z = 5; z < g.nz(); ++z)
    for (int y = 0; y < g.ny(); ++y)
      for (int x = 0; x < g.nx(); ++x)
        if (g.solid(x, y, z)) g.at(x, y, z).normal = 77;
  test::write_bytes(dir / "m.vxl", write_vxl(ex.model));
  ASSERT_EQ(run_cli("normals " + q(dir / "m.vxl") + " -o " + q(dir / "o.vxl") + " --only-missing", dir.path())
                .exit_code,
            0);
  const Model out = read_vxl(test::read_bytes(dir / "o.vxl"), "o");
  std::size_t recomputed = 0;
  for (int z = 0; z < g.nz(); ++z)
    for (int y = 0; y < g.ny(); ++y)
      for (int x = 0; x < g.nx(); ++x) {
        if (!g.solid(x, y, z)) continue;
        if (z >= 5) {
          EXPECT_EQ(out.sections[0].grid.at(x, y, z).normal, 77);
        } else {
          recomputed += out.sections[0].grid.at(x, y, z).normal != 0;
        }
      }
  EXPECT_GT(recomputed, 100u);
}

TEST(NormalsCli, GameTsSwitchesTheTable) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  ASSERT_EQ(run_cli("normals " + q(model) + " -o " + q(dir / "ts.vxl") + " --game ts", dir.path()).exit_code,
            0);
  expect_only_normals_changed(test::read_bytes(model), test::read_bytes(dir / "ts.vxl"), "ts", true);
  const Model out = read_vxl(test::read_bytes(dir / "ts.vxl"), "ts");
  for (const Section& s : out.sections) {
    EXPECT_EQ(s.normal_type, 2);
    for (std::size_t i = 0; i < s.grid.voxels().size(); ++i)
      if (s.grid.occupancy().cells()[i]) {
        EXPECT_LT(s.grid.voxels().cells()[i].normal, 36);
      }
  }
}

TEST(NormalsCli, OutDirTakesManyInputsAndCopiesHva) {
  test::ScratchDir dir;
  std::filesystem::create_directories(dir / "mods");
  std::string inputs;
  for (const char* name : {"a", "b", "c"}) {
    const ExampleModel ex = make_example_model();
    test::write_bytes(dir / "mods" / (std::string(name) + ".vxl"), write_vxl(ex.model));
    inputs += " " + q(dir / "mods" / (std::string(name) + ".vxl"));
  }
  test::write_bytes(dir / "mods" / "b.hva", write_hva(make_example_model().animation));
  const auto r = run_cli("normals" + inputs + " --out-dir " + q(dir / "out"), dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* name : {"a", "b", "c"})
    EXPECT_TRUE(std::filesystem::exists(dir / "out" / (std::string(name) + ".vxl")));
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "b.hva"));
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "a.hva"));
}

TEST(NormalsCli, OneBadInputDoesNotStopTheOthers) {
  test::ScratchDir dir;
  const auto good = write_example(dir, "good");
  test::write_bytes(dir / "bad.vxl", {'V', 'o', 'x'});
  const auto r =
      run_cli("normals " + q(dir / "bad.vxl") + " " + q(good) + " --out-dir " + q(dir / "out"), dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("bad.vxl"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "good.vxl"));
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "bad.vxl"));
}

TEST(NormalsCli, InPlaceRewritesOnlyTheModel) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  const auto before = test::read_bytes(model);
  const auto hva = test::read_bytes(dir / "demo.hva");
  ASSERT_EQ(run_cli("normals " + q(model) + " --in-place", dir.path()).exit_code, 0);
  expect_only_normals_changed(before, test::read_bytes(model), "in place");
  EXPECT_EQ(test::read_bytes(dir / "demo.hva"), hva);
}

TEST(NormalsCli, UsageErrors) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  EXPECT_EQ(run_cli("normals " + q(model), dir.path()).exit_code, 1);  // no destination
  EXPECT_EQ(run_cli("normals " + q(model) + " " + q(model) + " -o " + q(dir / "x.vxl"), dir.path()).exit_code,
            1);
  EXPECT_EQ(run_cli("normals " + q(model) + " -o " + q(dir / "x.vxl") + " --in-place", dir.path()).exit_code,
            1);
  EXPECT_EQ(
      run_cli("normals " + q(model) + " -o " + q(dir / "x.vxl") + " --method nope", dir.path()).exit_code, 1);
  EXPECT_EQ(run_cli("normals " + q(model) + " -o " + q(dir / "x.vxl") + " --range 0", dir.path()).exit_code,
            1);
  EXPECT_EQ(run_cli("normals " + q(model) + " -o " + q(dir / "x.vxl") + " --game td", dir.path()).exit_code,
            1);
  EXPECT_FALSE(std::filesystem::exists(dir / "x.vxl"));
  // Writing onto the input without --in-place is refused even with --force.
  EXPECT_EQ(run_cli("normals " + q(model) + " -o " + q(model) + " --force", dir.path()).exit_code, 3);
}

TEST(NormalsCli, RefusesToOverwriteWithoutForce) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  test::write_bytes(dir / "out.vxl", {1});
  EXPECT_EQ(run_cli("normals " + q(model) + " -o " + q(dir / "out.vxl"), dir.path()).exit_code, 3);
  EXPECT_EQ(test::read_bytes(dir / "out.vxl"), (std::vector<std::uint8_t>{1}));
  EXPECT_EQ(run_cli("normals " + q(model) + " -o " + q(dir / "out.vxl") + " --force", dir.path()).exit_code,
            0);
}

TEST(NormalsCliCorpus, EverySharedModelChangesOnlyNormalBytes) {
  VOXNORM_REQUIRE_SHARED("vxl");
  test::ScratchDir dir;
  std::string inputs;
  const auto models = test::shared_models();
  for (const auto& m : models) inputs += " " + q(m);
  const auto r = run_cli("normals" + inputs + " --out-dir " + q(dir / "out") + " --json", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["files"].size(), models.size());
  for (const auto& m : models) {
    const auto out = dir / "out" / m.filename().string();
    expect_only_normals_changed(test::read_bytes(m), test::read_bytes(out), m.filename().string());
    auto hva = m;
    hva.replace_extension(".hva");
    if (std::filesystem::exists(hva)) {
      EXPECT_EQ(test::read_bytes(hva_path_for(out)), test::read_bytes(hva)) << hva;
    }
  }
}

}  // namespace
}  // namespace voxnorm
