// Reader/writer behaviour on project-made models: round trips, canonical encoding, HVA layout.
#include <cstring>

#include "test_support.hpp"

namespace voxnorm {
namespace {

using test::small_model;

std::uint32_t u32_at(const std::vector<std::uint8_t>& b, std::size_t at) {
  std::uint32_t v;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}

TEST(VxlFormat, RoundTripKeepsEveryField) {
  Model m = small_model();
  Section second = m.sections[0];
  second.set_name("TURRET");
  second.number = 1;
  second.unknown1 = 4;
  second.unknown2 = 2;
  second.scale = 0.83333f;
  second.transform = {0.5f, 0, 0, 1.25f, 0, 1, 0, -3, 0, 0, 2, 7.5f};
  second.normal_type = 2;
  second.raw_name[10] = 0x7f;  // garbage after the NUL is kept
  m.sections.push_back(second);
  m.palettes[0].remap_start = 0x11;
  const std::vector<std::uint8_t> bytes = write_vxl(m);
  std::vector<Warning> warnings;
  const Model back = read_vxl(bytes, "mem", &warnings);
  EXPECT_TRUE(warnings.empty());
  ASSERT_EQ(back.sections.size(), 2u);
  EXPECT_EQ(back.sections[1].name(), "TURRET");
  EXPECT_EQ(back.sections[1].raw_name, second.raw_name);
  EXPECT_EQ(back.sections[1].unknown1, 4u);
  EXPECT_EQ(back.sections[1].transform, second.transform);
  EXPECT_EQ(back.sections[1].scale, second.scale);
  EXPECT_EQ(back.sections[1].normal_type, 2);
  EXPECT_EQ(back.palettes[0].remap_start, 0x11);
  EXPECT_EQ(back.palettes[0].rgb, m.palettes[0].rgb);
  for (std::size_t s = 0; s < 2; ++s) {
    EXPECT_EQ(back.sections[s].grid.occupancy().cells(), m.sections[s].grid.occupancy().cells());
    EXPECT_EQ(back.sections[s].grid.voxels().cells(), m.sections[s].grid.voxels().cells());
  }
  EXPECT_EQ(write_vxl(back), bytes);
}

TEST(VxlFormat, FileLayoutMatchesTheSpec) {
  const Model m = small_model(4, 3, 6);
  const std::vector<std::uint8_t> b = write_vxl(m);
  EXPECT_EQ(std::memcmp(b.data(), "Voxel Animation\0", 16), 0);
  EXPECT_EQ(u32_at(b, 16), 1u);  // palette_count
  EXPECT_EQ(u32_at(b, 20), 1u);
  EXPECT_EQ(u32_at(b, 24), 1u);
  const std::uint32_t body = u32_at(b, 28);
  EXPECT_EQ(b[32], 0x10);
  EXPECT_EQ(b[33], 0x1F);
  EXPECT_EQ(b.size(), 802u + 28u + body + 92u);
  const std::size_t tailer = 802 + 28 + body;
  EXPECT_EQ(u32_at(b, tailer + 0), 0u);
  EXPECT_EQ(u32_at(b, tailer + 4), 4u * 12);
  EXPECT_EQ(u32_at(b, tailer + 8), 8u * 12);
  EXPECT_EQ(b[tailer + 88], 4);
  EXPECT_EQ(b[tailer + 89], 3);
  EXPECT_EQ(b[tailer + 90], 6);
  EXPECT_EQ(b[tailer + 91], 4);
}

// One column, written by hand per vxl-format.md §2.6, compared with the writer's bytes.
TEST(VxlFormat, ColumnEncodingIsCanonical) {
  Model m;
  Section s;
  s.grid = VoxelGrid(1, 2, 8);
  // column (0,0): voxels at z = 1, 2, 5 -> runs (1,2,..,2) (2,1,..,1) (2,0,0)
  s.grid.set(0, 0, 1, {11, 1});
  s.grid.set(0, 0, 2, {12, 2});
  s.grid.set(0, 0, 5, {15, 5});
  // column (0,1): voxels at z = 0 and 7 (top full) -> (0,1,..,1) (6,1,..,1), no trailing record
  s.grid.set(0, 1, 0, {20, 0});
  s.grid.set(0, 1, 7, {27, 7});
  m.sections.push_back(s);
  const std::vector<std::uint8_t> b = write_vxl(m);
  const std::size_t body = 802 + 28;
  const std::vector<std::uint8_t> expected_data{1, 2, 11, 1, 12, 2, 2, 2, 1, 15, 5, 1, 2, 0, 0,
                                                0, 1, 20, 0, 1, 6, 1, 27, 7, 1};
  EXPECT_EQ(u32_at(b, body + 0), 0u);                        // span_start[0]
  EXPECT_EQ(u32_at(b, body + 4), 15u);                       // span_start[1]
  EXPECT_EQ(u32_at(b, body + 8), 14u);                       // span_end[0], inclusive
  EXPECT_EQ(u32_at(b, body + 12), 24u);                      // span_end[1]
  EXPECT_EQ(std::vector<std::uint8_t>(b.begin() + body + 16, b.begin() + body + 16 + 25), expected_data);
  EXPECT_EQ(u32_at(b, 28), 16u + 25u);
}

TEST(VxlFormat, EmptyColumnsAreMinusOne) {
  Model m;
  Section s;
  s.grid = VoxelGrid(2, 1, 3);
  s.grid.set(1, 0, 0, {1, 1});
  m.sections.push_back(s);
  const std::vector<std::uint8_t> b = write_vxl(m);
  EXPECT_EQ(u32_at(b, 830), 0xFFFFFFFFu);
  EXPECT_EQ(u32_at(b, 838), 0xFFFFFFFFu);
  const Model back = read_vxl(b, "mem");
  EXPECT_EQ(back.sections[0].grid.voxel_count(), 1u);
}

TEST(VxlFormat, ColourZeroIsAVisibleVoxel) {
  Model m;
  Section s;
  s.grid = VoxelGrid(1, 1, 2);
  s.grid.set(0, 0, 1, {0, 0});
  m.sections.push_back(s);
  const Model back = read_vxl(write_vxl(m), "mem");
  EXPECT_TRUE(back.sections[0].grid.solid(0, 0, 1));
  EXPECT_FALSE(back.sections[0].grid.solid(0, 0, 0));
}

TEST(VxlFormat, PaletteCountOtherThanOneIsHonoured) {
  Model m = small_model();
  m.palettes.push_back(m.palettes[0]);
  m.palettes[1].rgb[5] = 99;
  const std::vector<std::uint8_t> b = write_vxl(m);
  EXPECT_EQ(u32_at(b, 16), 2u);
  const Model back = read_vxl(b, "mem");
  ASSERT_EQ(back.palettes.size(), 2u);
  EXPECT_EQ(back.palettes[1].rgb[5], 99);
  EXPECT_EQ(write_vxl(back), b);
  m.palettes.clear();
  const Model none = read_vxl(write_vxl(m), "mem");
  EXPECT_TRUE(none.palettes.empty());
}

TEST(VxlFormat, NameIsCutAtFirstNul) {
  Section s;
  const char raw[16] = {'D', 'U', 'M', 'M', 'Y', '0', '3', 0, 2, 0, 2, 0, 4, 1, 8, 0};
  std::memcpy(s.raw_name.data(), raw, 16);
  EXPECT_EQ(s.name(), "DUMMY03");
  s.set_name("A_VERY_LONG_SECTION_NAME");
  EXPECT_EQ(s.name(), "A_VERY_LONG_SEC");
  EXPECT_EQ(s.raw_name[15], 0);
}

TEST(HvaFormat, FrameMajorRoundTrip) {
  Animation a;
  a.frame_count = 3;
  a.raw_section_names.resize(2);
  a.raw_section_names[0][0] = 'A';
  a.raw_section_names[1][0] = 'B';
  const char name[16] = {'O', 'S', '_', 'H', 'V', 'A', '_', 'B', 'U', 'I', 'L', 'D', 'E', 'R', ' ', ' '};
  std::memcpy(a.raw_name.data(), name, 16);  // no NUL at all
  for (std::uint32_t f = 0; f < 3; ++f)
    for (int s = 0; s < 2; ++s) a.matrices.push_back({1, 0, 0, float(f), 0, 1, 0, float(s), 0, 0, 1, 0});
  const std::vector<std::uint8_t> b = write_hva(a);
  ASSERT_EQ(b.size(), 24u + 32u + 48u * 6u);
  // matrix (f = 2, s = 1) sits at 24 + 16·S + 48·(f·S + s); its t_x is float 3
  float tx, ty;
  std::memcpy(&tx, b.data() + 24 + 32 + 48 * (2 * 2 + 1) + 12, 4);
  std::memcpy(&ty, b.data() + 24 + 32 + 48 * (2 * 2 + 1) + 28, 4);
  EXPECT_EQ(tx, 2.0f);
  EXPECT_EQ(ty, 1.0f);
  const Animation back = read_hva(b, "mem");
  EXPECT_EQ(back.frame_count, 3u);
  EXPECT_EQ(back.matrix(2, 1)[3], 2.0f);
  EXPECT_EQ(back.raw_name, a.raw_name);
  EXPECT_EQ(write_hva(back), b);
}

TEST(HvaFormat, ZeroFramesIsAWarningNotAnError) {
  Animation a;
  a.frame_count = 0;
  a.raw_section_names.resize(1);
  std::vector<Warning> warnings;
  const Animation back = read_hva(write_hva(a), "mem", &warnings);
  EXPECT_EQ(back.frame_count, 0u);
  EXPECT_EQ(warnings.size(), 1u);
}

}  // namespace
}  // namespace voxnorm
