// The voxnorm binary as a user runs it: outputs, exit codes, refusals, nothing lost on failure.
#include <nlohmann/json.hpp>

#include "test_support.hpp"
#include "voxnorm/files.hpp"
#include "voxnorm/shapes.hpp"

namespace voxnorm {
namespace {

using test::run_cli;

using test::write_example;

using test::q;

TEST(Cli, NoArgumentsIsUsageError) {
  test::ScratchDir dir;
  const auto r = run_cli("", dir.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(r.out.empty());
}

TEST(Cli, UnknownOptionIsUsageError) {
  test::ScratchDir dir;
  EXPECT_EQ(run_cli("info --bogus x.vxl", dir.path()).exit_code, 1);
  EXPECT_EQ(run_cli("convert only-input.vxl", dir.path()).exit_code, 1);
}

TEST(Cli, HelpDocumentsExitCodes) {
  test::ScratchDir dir;
  const auto r = run_cli("--help", dir.path());
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("3 output could not be"), std::string::npos);
}

TEST(Cli, InfoDescribesTheExample) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  const auto r = run_cli("info " + q(model), dir.path());
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("'BODY' 40x24x10"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("'TURRET'"), std::string::npos);
  EXPECT_NE(r.out.find("1 frame(s)"), std::string::npos);
}

TEST(Cli, InfoJsonIsOneDocumentWithCounts) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  const ExampleModel ex = make_example_model();
  const auto r = run_cli("info --json " + q(model), dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["files"].size(), 1u);
  const auto& f = j["files"][0];
  EXPECT_TRUE(f["ok"].get<bool>());
  EXPECT_EQ(f["hva"]["frames"], 1);
  ASSERT_EQ(f["sections"].size(), 2u);
  EXPECT_EQ(f["sections"][0]["voxels"].get<std::size_t>(), ex.model.sections[0].grid.voxel_count());
  EXPECT_EQ(f["sections"][0]["normal_table"], "RA2");
  EXPECT_EQ(f["sections"][0]["invalid_normals"], 0);
}

TEST(Cli, InfoWithOneBadInputReportsBothAndFails) {
  test::ScratchDir dir;
  const auto good = write_example(dir);
  test::write_bytes(dir / "bad.vxl", {'n', 'o', 'p', 'e'});
  const auto r = run_cli("info --json " + q(good) + " " + q(dir / "bad.vxl"), dir.path());
  EXPECT_EQ(r.exit_code, 2);
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["files"].size(), 2u);
  EXPECT_TRUE(j["files"][0]["ok"].get<bool>());
  EXPECT_FALSE(j["files"][1]["ok"].get<bool>());
  EXPECT_NE(r.err.find("bad.vxl"), std::string::npos);
  EXPECT_NE(r.err.find("not a Westwood VXL"), std::string::npos);
}

TEST(Cli, ConvertWritesModelAndHvaIdentically) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  const auto r = run_cli("convert " + q(model) + " -o " + q(dir / "out.vxl"), dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(r.out.empty());
  EXPECT_EQ(test::read_bytes(dir / "out.vxl"), test::read_bytes(model));
  EXPECT_EQ(test::read_bytes(dir / "out.hva"), test::read_bytes(dir / "demo.hva"));
}

TEST(Cli, ConvertRefusesToOverwriteWithoutForce) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  test::write_bytes(dir / "out.vxl", {1, 2, 3});
  auto r = run_cli("convert " + q(model) + " -o " + q(dir / "out.vxl"), dir.path());
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("--force"), std::string::npos);
  EXPECT_EQ(test::read_bytes(dir / "out.vxl"), (std::vector<std::uint8_t>{1, 2, 3}));
  EXPECT_FALSE(std::filesystem::exists(dir / "out.hva"));
  r = run_cli("convert " + q(model) + " -o " + q(dir / "out.vxl") + " --force", dir.path());
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(test::read_bytes(dir / "out.vxl"), test::read_bytes(model));
}

TEST(Cli, ConvertNeverRewritesItsInput) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  const auto before = test::read_bytes(model);
  const auto r = run_cli("convert " + q(model) + " -o " + q(model) + " --force", dir.path());
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_EQ(test::read_bytes(model), before);
}

TEST(Cli, ConvertOfBadInputWritesNothing) {
  test::ScratchDir dir;
  auto bytes = write_vxl(make_example_model().model);
  bytes.resize(bytes.size() / 2);
  test::write_bytes(dir / "cut.vxl", bytes);
  const auto r = run_cli("convert " + q(dir / "cut.vxl") + " -o " + q(dir / "out.vxl"), dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("cut.vxl"), std::string::npos);
  EXPECT_NE(r.err.find("truncated"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir / "out.vxl"));
}

TEST(Cli, ConvertWithBadHvaWritesNothing) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  auto hva = test::read_bytes(dir / "demo.hva");
  hva.pop_back();
  test::write_bytes(dir / "demo.hva", hva);
  const auto r = run_cli("convert " + q(model) + " -o " + q(dir / "out.vxl"), dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("demo.hva"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir / "out.vxl"));
  EXPECT_FALSE(std::filesystem::exists(dir / "out.hva"));
}

TEST(Cli, ConvertToMissingFolderIsWriteError) {
  test::ScratchDir dir;
  const auto model = write_example(dir);
  const auto r = run_cli("convert " + q(model) + " -o " + q(dir / "no" / "such" / "out.vxl"), dir.path());
  EXPECT_EQ(r.exit_code, 3);
}

TEST(Cli, ExampleProgramWritesTheDemo) {
  test::ScratchDir dir;
  const std::string cmd = std::string("'") + VOXNORM_EXAMPLE_PATH + "' " + q(dir / "d.vxl");
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  EXPECT_EQ(test::read_bytes(dir / "d.vxl"), write_vxl(make_example_model().model));
  EXPECT_TRUE(std::filesystem::exists(dir / "d.hva"));
}

// The "Done when" of the format issue, through the binary: every shared model round-trips.
TEST(CliCorpus, ConvertRoundTripsEverySharedModel) {
  VOXNORM_REQUIRE_SHARED("vxl");
  test::ScratchDir dir;
  for (const auto& model : test::shared_models()) {
    const auto out = dir / model.filename().string();
    const auto r = run_cli("convert " + q(model) + " -o " + q(out), dir.path());
    ASSERT_EQ(r.exit_code, 0) << model << r.err;
    EXPECT_EQ(test::read_bytes(out), test::read_bytes(model)) << model;
    auto hva = model;
    hva.replace_extension(".hva");
    if (std::filesystem::exists(hva)) {
      EXPECT_EQ(test::read_bytes(hva_path_for(out)), test::read_bytes(hva)) << hva;
    }
  }
}

TEST(CliCorpus, InfoJsonReportsEverySharedModel) {
  VOXNORM_REQUIRE_SHARED("vxl");
  test::ScratchDir dir;
  std::string args = "info --json";
  const auto models = test::shared_models();
  for (const auto& m : models) args += " " + q(m);
  const auto r = run_cli(args, dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["files"].size(), models.size());
  for (std::size_t i = 0; i < models.size(); ++i) {
    const Model m = read_vxl(test::read_bytes(models[i]), models[i].string());
    std::size_t voxels = 0;
    for (const auto& s : m.sections) voxels += s.grid.voxel_count();
    EXPECT_EQ(j["files"][i]["voxels"].get<std::size_t>(), voxels) << models[i];
  }
}

}  // namespace
}  // namespace voxnorm
