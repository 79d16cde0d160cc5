// All-or-nothing writes and sibling .hva lookup.
#include "test_support.hpp"
#include "voxnorm/files.hpp"

namespace voxnorm {
namespace {

std::size_t entries_in(const std::filesystem::path& dir) {
  return static_cast<std::size_t>(std::distance(std::filesystem::directory_iterator(dir), {}));
}

TEST(AtomicWriteBatch, WritesAllOnCommit) {
  test::ScratchDir dir;
  {
    AtomicWriteBatch batch;
    batch.stage(dir / "a.vxl", {1, 2, 3}, false);
    batch.stage(dir / "a.hva", {4}, false);
    EXPECT_FALSE(std::filesystem::exists(dir / "a.vxl"));  // nothing in place before commit
    batch.commit();
  }
  EXPECT_EQ(test::read_bytes(dir / "a.vxl"), (std::vector<std::uint8_t>{1, 2, 3}));
  EXPECT_EQ(test::read_bytes(dir / "a.hva"), (std::vector<std::uint8_t>{4}));
  EXPECT_EQ(entries_in(dir.path()), 2u);
}

TEST(AtomicWriteBatch, RefusesToOverwriteAndLeavesNoTemporaries) {
  test::ScratchDir dir;
  test::write_bytes(dir / "b.hva", {9, 9});
  try {
    AtomicWriteBatch batch;
    batch.stage(dir / "b.vxl", {1}, false);
    batch.stage(dir / "b.hva", {2}, false);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), Error::Kind::io_write);
    EXPECT_NE(std::string(e.what()).find("b.hva"), std::string::npos);
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "b.vxl"));  // the first file was not left behind
  EXPECT_EQ(test::read_bytes(dir / "b.hva"), (std::vector<std::uint8_t>{9, 9}));
  EXPECT_EQ(entries_in(dir.path()), 1u);
}

TEST(AtomicWriteBatch, OverwritesWhenAsked) {
  test::ScratchDir dir;
  test::write_bytes(dir / "c.vxl", {7});
  AtomicWriteBatch batch;
  batch.stage(dir / "c.vxl", {8}, true);
  batch.commit();
  EXPECT_EQ(test::read_bytes(dir / "c.vxl"), (std::vector<std::uint8_t>{8}));
}

TEST(AtomicWriteBatch, UnwritableFolderIsAnIoWriteError) {
  test::ScratchDir dir;
  AtomicWriteBatch batch;
  EXPECT_THROW(batch.stage(dir / "missing-folder" / "x.vxl", {1}, false), Error);
}

TEST(Files, SiblingHvaInAnyCase) {
  test::ScratchDir dir;
  test::write_bytes(dir / "tank.vxl", {1});
  EXPECT_FALSE(find_sibling_hva(dir / "tank.vxl").has_value());
  test::write_bytes(dir / "tank.HvA", {1});
  ASSERT_TRUE(find_sibling_hva(dir / "tank.vxl").has_value());
  EXPECT_EQ(find_sibling_hva(dir / "tank.vxl")->filename(), "tank.HvA");
  EXPECT_EQ(hva_path_for("out/TANK.VXL").filename(), "TANK.HVA");
  EXPECT_EQ(hva_path_for("out/tank.vxl").filename(), "tank.hva");
}

TEST(Files, ReadFileErrorsNameThePath) {
  try {
    read_file("/nonexistent/voxnorm.vxl");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), Error::Kind::io_read);
    EXPECT_NE(std::string(e.what()).find("/nonexistent/voxnorm.vxl"), std::string::npos);
  }
}

}  // namespace
}  // namespace voxnorm
