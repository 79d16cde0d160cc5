// The TS and RA2 tables in the source against ../shared/data/normals, and snapping.
#include <cmath>
#include <fstream>

#include "test_support.hpp"
#include "voxnorm/normal_table.hpp"

namespace voxnorm {
namespace {

std::vector<Vec3> read_table(const std::filesystem::path& file) {
  std::vector<Vec3> rows;
  std::ifstream in(file);
  Vec3 v;
  while (in >> v[0] >> v[1] >> v[2]) rows.push_back(v);
  return rows;
}

void expect_same(const NormalTable& table, const std::filesystem::path& file) {
  const auto rows = read_table(file);
  ASSERT_EQ(rows.size(), table.size()) << file;
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(table.entries()[i][k], rows[i][k], 1e-12) << file << " row " << i;
}

TEST(NormalTable, MatchesSharedTsTable) {
  VOXNORM_REQUIRE_SHARED("normals");
  expect_same(NormalTable::tiberian_sun(), shared_dir / "ts36.txt");
}

TEST(NormalTable, MatchesSharedRa2Table) {
  VOXNORM_REQUIRE_SHARED("normals");
  expect_same(NormalTable::red_alert_2(), shared_dir / "ra2_244.txt");
}

TEST(NormalTable, EntriesAreUnitLength) {
  for (const NormalTable* t : {&NormalTable::tiberian_sun(), &NormalTable::red_alert_2()})
    for (const Vec3& v : t->entries()) EXPECT_NEAR(std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]), 1.0, 1e-6);
}

TEST(NormalTable, EveryEntryMapsToItselfAndDuplicatesToTheLowestIndex) {
  const NormalTable& ts = NormalTable::tiberian_sun();
  for (std::size_t i = 0; i < ts.size(); ++i) EXPECT_EQ(ts.nearest(ts.entries()[i]), i);
  const NormalTable& ra2 = NormalTable::red_alert_2();
  for (std::size_t i = 0; i < ra2.size(); ++i) EXPECT_EQ(ra2.nearest(ra2.entries()[i]), i < 240 ? i : 240u) << i;
  EXPECT_EQ(ra2.entries()[240], ra2.entries()[243]);
}

TEST(NormalTable, IndexValidity) {
  const NormalTable& ra2 = NormalTable::red_alert_2();
  EXPECT_TRUE(ra2.valid(0));
  EXPECT_TRUE(ra2.valid(243));
  ASSERT_TRUE(ra2.direction(244).has_value());  // the game's 245th entry
  EXPECT_EQ(*ra2.direction(244), ra2.entries()[240]);
  EXPECT_FALSE(ra2.valid(245));
  EXPECT_FALSE(ra2.valid(255));
  const NormalTable& ts = NormalTable::tiberian_sun();
  EXPECT_TRUE(ts.valid(35));
  EXPECT_FALSE(ts.valid(36));
  EXPECT_FALSE(ts.valid(244));
  EXPECT_EQ(NormalTable::for_type(2), &ts);
  EXPECT_EQ(NormalTable::for_type(4), &ra2);
  EXPECT_EQ(NormalTable::for_type(3), nullptr);
}

TEST(NormalTable, NearestIsTheLargestDotProduct) {
  const NormalTable& ra2 = NormalTable::red_alert_2();
  std::uint32_t state = 12345;
  auto next = [&] { state = state * 1664525u + 1013904223u; return (state >> 8) / double(1 << 24) * 2 - 1; };
  for (int trial = 0; trial < 500; ++trial) {
    const Vec3 d{next(), next(), next()};
    const std::uint8_t got = ra2.nearest(d);
    const Vec3& g = ra2.entries()[got];
    const double best = g[0] * d[0] + g[1] * d[1] + g[2] * d[2];
    for (const Vec3& e : ra2.entries()) EXPECT_LE(e[0] * d[0] + e[1] * d[1] + e[2] * d[2], best + 1e-15);
  }
}

}  // namespace
}  // namespace voxnorm
