// The real models in ../shared/data/vxl: byte-identical round trips and voxel counts that agree
// with SOURCES.md. Skipped when the shared data is absent.
#include <fstream>
#include <map>
#include <regex>

#include "test_support.hpp"
#include "voxnorm/normal_table.hpp"

namespace voxnorm {
namespace {

struct ExpectedSection {
  int nx, ny, nz;
  std::size_t voxels;
};

// "## name" headings followed by "- sections: NAME: AxBxC, N voxels, ...; ..." lines.
std::map<std::string, std::vector<ExpectedSection>> parse_sources(const std::filesystem::path& file) {
  std::map<std::string, std::vector<ExpectedSection>> result;
  std::ifstream in(file);
  std::string line, current;
  const std::regex section_re(R"((\d+)x(\d+)x(\d+), (\d+) voxels)");
  while (std::getline(in, line)) {
    if (line.rfind("## ", 0) == 0) current = line.substr(3);
    if (line.rfind("- sections: ", 0) == 0 && !current.empty()) {
      for (std::sregex_iterator it(line.begin(), line.end(), section_re), end; it != end; ++it) {
        result[current].push_back({std::stoi((*it)[1]), std::stoi((*it)[2]), std::stoi((*it)[3]),
                                   static_cast<std::size_t>(std::stoul((*it)[4]))});
      }
    }
  }
  return result;
}

TEST(Corpus, EveryModelAndAnimationRoundTripsByteForByte) {
  VOXNORM_REQUIRE_SHARED("vxl");
  const auto models = test::shared_models();
  ASSERT_GE(models.size(), 40u);
  std::size_t animations = 0;
  for (const auto& path : models) {
    const std::vector<std::uint8_t> bytes = test::read_bytes(path);
    const Model model = read_vxl(bytes, path.string());
    EXPECT_EQ(write_vxl(model), bytes) << path;
    auto hva = path;
    hva.replace_extension(".hva");
    if (std::filesystem::exists(hva)) {
      const std::vector<std::uint8_t> hva_bytes = test::read_bytes(hva);
      const Animation a = read_hva(hva_bytes, hva.string());
      EXPECT_EQ(write_hva(a), hva_bytes) << hva;
      EXPECT_EQ(a.section_count(), model.sections.size()) << hva;
      ++animations;
    }
  }
  EXPECT_GE(animations, 35u);
}

TEST(Corpus, VoxelCountsAgreeWithSources) {
  VOXNORM_REQUIRE_SHARED("vxl");
  const auto expected = parse_sources(shared_dir / "SOURCES.md");
  const auto models = test::shared_models();
  ASSERT_EQ(expected.size(), models.size());
  for (const auto& path : models) {
    const std::string key = path.stem().string();
    ASSERT_TRUE(expected.count(key)) << key;
    const Model model = read_vxl(test::read_bytes(path), path.string());
    const auto& sections = expected.at(key);
    ASSERT_EQ(model.sections.size(), sections.size()) << key;
    for (std::size_t i = 0; i < sections.size(); ++i) {
      const VoxelGrid& g = model.sections[i].grid;
      EXPECT_EQ(g.nx(), sections[i].nx) << key << " section " << i;
      EXPECT_EQ(g.ny(), sections[i].ny) << key << " section " << i;
      EXPECT_EQ(g.nz(), sections[i].nz) << key << " section " << i;
      EXPECT_EQ(g.voxel_count(), sections[i].voxels) << key << " section " << i;
    }
  }
}

TEST(Corpus, OutOfRangeNormalsAreKeptAndIndex244IsRead) {
  VOXNORM_REQUIRE_SHARED("vxl");
  const auto path = shared_dir / "rv_tnkd.vxl";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "rv_tnkd.vxl not in the shared data";
  const Model model = read_vxl(test::read_bytes(path), path.string());
  std::size_t count_244 = 0;
  const Section& s = model.sections[0];
  for (std::size_t i = 0; i < s.grid.occupancy().size(); ++i)
    if (s.grid.occupancy().cells()[i] && s.grid.voxels().cells()[i].normal == 244) ++count_244;
  EXPECT_EQ(count_244, 7u);  // SOURCES.md: "7 voxels use index [244]"
  EXPECT_TRUE(NormalTable::red_alert_2().valid(244));
}

}  // namespace
}  // namespace voxnorm
