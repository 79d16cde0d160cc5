// The TS and RA2 tables in the source against ../shared/data/normals, and snapping.
#include "voxnorm/normal_table.hpp"

#include <cmath>
#include <fstream>
#include <limits>
#include <random>

#include "cell_index_tables.inc"
#include "palette/cell_index.hpp"
#include "palette/normal_entries.hpp"
#include "test_support.hpp"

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
    for (const Vec3& v : t->entries())
      EXPECT_NEAR(std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]), 1.0, 1e-6);
}

TEST(NormalTable, EveryEntryMapsToItselfAndDuplicatesToTheLowestIndex) {
  const NormalTable& ts = NormalTable::tiberian_sun();
  for (std::size_t i = 0; i < ts.size(); ++i) EXPECT_EQ(ts.nearest(ts.entries()[i]), i);
  const NormalTable& ra2 = NormalTable::red_alert_2();
  for (std::size_t i = 0; i < ra2.size(); ++i)
    EXPECT_EQ(ra2.nearest(ra2.entries()[i]), i < 240 ? i : 240u) << i;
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
  auto next = [&] {
    state = state * 1664525u + 1013904223u;
    return (state >> 8) / double(1 << 24) * 2 - 1;
  };
  for (int trial = 0; trial < 500; ++trial) {
    const Vec3 d{next(), next(), next()};
    const std::uint8_t got = ra2.nearest(d);
    const Vec3& g = ra2.entries()[got];
    const double best = g[0] * d[0] + g[1] * d[1] + g[2] * d[2];
    for (const Vec3& e : ra2.entries()) EXPECT_LE(e[0] * d[0] + e[1] * d[1] + e[2] * d[2], best + 1e-15);
  }
}

TEST(NormalTable, TheGeneratedCellIndexIsWhatTheBuilderMakes) {
  // normal_table.cpp uses the arrays make_cell_index wrote at build time.
  const detail::CellIndex ts = detail::build_cell_index(detail::ts_entries, detail::cell_index_n);
  const detail::CellIndex ra2 = detail::build_cell_index(detail::ra2_entries, detail::cell_index_n);
  ASSERT_EQ(detail::generated_cell_index_n, detail::cell_index_n);
  EXPECT_TRUE(std::equal(ts.start.begin(), ts.start.end(), std::begin(detail::ts_cell_start),
                         std::end(detail::ts_cell_start)));
  EXPECT_TRUE(std::equal(ts.entries.begin(), ts.entries.end(), std::begin(detail::ts_cell_entries),
                         std::end(detail::ts_cell_entries)));
  EXPECT_TRUE(std::equal(ra2.start.begin(), ra2.start.end(), std::begin(detail::ra2_cell_start),
                         std::end(detail::ra2_cell_start)));
  EXPECT_TRUE(std::equal(ra2.entries.begin(), ra2.entries.end(), std::begin(detail::ra2_cell_entries),
                         std::end(detail::ra2_cell_entries)));
  // Every cell has a candidate, and RA2 compares about 3 entries instead of 244.
  for (std::size_t c = 0; c + 1 < ra2.start.size(); ++c) EXPECT_LT(ra2.start[c], ra2.start[c + 1]) << c;
  EXPECT_LT(double(ra2.entries.size()) / double(ra2.start.size() - 1), 4.0);
}

TEST(NormalTable, NearestEqualsTheFullScanEverywhere) {
  // nearest() compares only the entries a cube-map cell can need; it must pick exactly what the
  // full scan picks: random directions of any length, cell and face boundaries, cube corners,
  // the entries and the midpoints between them (ties), and what takes the full scan.
  std::mt19937_64 random(7);
  std::normal_distribution<double> gauss;
  std::uniform_real_distribution<double> uniform(-1, 1);
  std::vector<Vec3> directions;
  for (int i = 0; i < 400000; ++i) {
    const double scale = std::pow(10.0, uniform(random) * 6);
    directions.push_back({gauss(random) * scale, gauss(random) * scale, gauss(random) * scale});
  }
  const int n = detail::cell_index_n;
  for (int i = 0; i < 100000; ++i) {  // on the cells' edges (s, t = −1 + 2k/n) and the faces' edges
    const double edge = -1 + 2.0 * static_cast<int>(random() % (n + 1)) / n;
    Vec3 v{uniform(random), uniform(random), uniform(random)};
    v[random() % 3] = (random() % 2 ? 1 : -1) * std::max({std::abs(v[0]), std::abs(v[1]), std::abs(v[2])});
    v[random() % 3] = edge * std::max({std::abs(v[0]), std::abs(v[1]), std::abs(v[2])});
    directions.push_back(v);
    directions.push_back({v[0] + 1e-17, v[1], v[2] - 1e-17});
  }
  for (double x : {-1.0, 0.0, 1.0})
    for (double y : {-1.0, 0.0, 1.0})
      for (double z : {-1.0, 0.0, 1.0}) directions.push_back({x, y, z});
  for (const NormalTable* t : {&NormalTable::tiberian_sun(), &NormalTable::red_alert_2()})
    for (const Vec3& a : t->entries()) {
      directions.push_back(a);
      directions.push_back({-a[0], -a[1], -a[2]});
      for (const Vec3& b : t->entries()) directions.push_back({a[0] + b[0], a[1] + b[1], a[2] + b[2]});
    }
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  for (const Vec3& v : std::vector<Vec3>{{1e-200, 0, 0},
                                         {0, -1e-300, 1e-310},
                                         {1e200, 1e199, -1e201},
                                         {inf, 0, 0},
                                         {nan, 1, 0},
                                         {1, nan, nan},
                                         {-inf, inf, 1}})
    directions.push_back(v);
  for (const NormalTable* t : {&NormalTable::tiberian_sun(), &NormalTable::red_alert_2()}) {
    std::size_t wrong = 0;
    for (const Vec3& d : directions)
      if (t->nearest(d) != t->nearest_by_full_scan(d) && ++wrong <= 5)
        ADD_FAILURE() << t->name() << " (" << d[0] << ", " << d[1] << ", " << d[2]
                      << "): " << int(t->nearest(d)) << " vs " << int(t->nearest_by_full_scan(d));
    EXPECT_EQ(wrong, 0u) << t->name() << " of " << directions.size();
  }
}

}  // namespace
}  // namespace voxnorm
