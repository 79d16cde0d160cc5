// The huge and page blocks of common/memory.hpp: HugeVector keeps what is written at every size,
// and freed blocks are reused, within the cache's bounds.
#include "common/memory.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <numeric>
#include <vector>

#include "voxnorm/normals.hpp"

namespace voxnorm::detail {
namespace {

TEST(HugeBlocks, HugeVectorsHoldWhatIsWrittenAtEverySize) {
  const std::size_t threshold = huge_block_threshold / sizeof(double);
  const std::size_t pages = page_block_threshold / sizeof(double);
  for (const std::size_t n :
       {std::size_t{0}, std::size_t{1}, std::size_t{1000}, pages - 1, pages, pages + 1, threshold - 1,
        threshold, threshold + 1, (std::size_t{5} << 20) / sizeof(double)}) {
    SCOPED_TRACE(n);
    HugeVector<double> v(n);
    if (n * sizeof(double) >= huge_block_threshold) {  // a huge block, in every build
      EXPECT_EQ(reinterpret_cast<std::uintptr_t>(v.data()) % huge_page_bytes, 0u);
    }
    std::iota(v.begin(), v.end(), 1.0);
    HugeVector<double> copy = v;
    HugeVector<double> moved = std::move(v);
    moved.resize(2 * n + 3, -1.0);  // grows into another block
    ASSERT_EQ(copy.size(), n);
    for (std::size_t i = 0; i < n; ++i) {
      ASSERT_EQ(copy[i], double(i + 1));
      ASSERT_EQ(moved[i], double(i + 1));
    }
    for (std::size_t i = n; i < moved.size(); ++i) ASSERT_EQ(moved[i], -1.0);
  }
}

TEST(HugeBlocks, AFreedBlockServesTheNextArrayOfItsSize) {
  if (!huge_blocks_mapped())
    GTEST_SKIP() << "blocks from operator new in this build (sanitizer or not Linux)";
  release_huge_block_cache();
  EXPECT_EQ(cached_huge_block_bytes(), 0u);
  const std::size_t n = (std::size_t{3} << 20) / sizeof(double);  // 3 MiB: a block of two huge pages
  const std::size_t before = 0;
  const double* first;
  {
    HugeVector<double> v(n, 1.0);
    first = v.data();
    EXPECT_EQ(reinterpret_cast<std::uintptr_t>(first) % huge_page_bytes, 0u);
  }
  EXPECT_EQ(cached_huge_block_bytes(), before + (std::size_t{4} << 20));
  {
    HugeVector<double> again(n - 1000, 2.0);  // a little smaller: the same block serves
    EXPECT_EQ(again.data(), first);
    EXPECT_EQ(cached_huge_block_bytes(), before);
    HugeVector<double> other(n);  // the cached block is taken: a new one
    EXPECT_NE(other.data(), first);
  }
  {
    HugeVector<double> larger(3 * n);  // more than the cached blocks: not theirs
    EXPECT_NE(larger.data(), first);
  }
  // Now a block of five huge pages is cached too, and with the two of four taken, it is too large
  // (more than twice) for an array of 3 MiB.
  HugeVector<double> a(n), b(n);
  EXPECT_EQ(cached_huge_block_bytes(), std::size_t{10} << 20);
  HugeVector<double> c(n);
  EXPECT_EQ(cached_huge_block_bytes(), std::size_t{10} << 20);
}

TEST(HugeBlocks, TheCacheStaysWithinItsBound) {
  if (!huge_blocks_mapped())
    GTEST_SKIP() << "blocks from operator new in this build (sanitizer or not Linux)";
  release_huge_block_cache();
  std::vector<HugeVector<std::uint8_t>> many;
  const std::size_t each = std::size_t{3} << 20;
  for (std::size_t k = 0; k < 2 * huge_block_cache_bytes / each; ++k)
    many.emplace_back(each, std::uint8_t(k));
  for (std::size_t k = 0; k < many.size(); ++k) EXPECT_EQ(many[k][each - 1], std::uint8_t(k));
  many.clear();
  EXPECT_LE(cached_huge_block_bytes(), huge_block_cache_bytes);
  EXPECT_GT(cached_huge_block_bytes(), huge_block_cache_bytes / 2);
}

TEST(HugeBlocks, AFreedPageBlockServesTheNextArrayOfItsSize) {
  if (!huge_blocks_mapped())
    GTEST_SKIP() << "blocks from operator new in this build (sanitizer or not Linux)";
  release_huge_block_cache();
  const std::size_t n = (std::size_t{40} << 10) / sizeof(double);  // 40 KiB: ten pages
  const double* first;
  {
    HugeVector<double> v(n, 1.0);
    first = v.data();
    EXPECT_EQ(reinterpret_cast<std::uintptr_t>(first) % 4096, 0u);
  }
  EXPECT_EQ(cached_huge_block_bytes(), std::size_t{40} << 10);
  {
    HugeVector<double> again(n - 100, 2.0);  // a little smaller: the same block serves
    EXPECT_EQ(again.data(), first);
    EXPECT_EQ(cached_huge_block_bytes(), 0u);
    HugeVector<double> small(100);  // below page_block_threshold: malloc's, nothing cached after
    EXPECT_NE(small.data(), first);
  }
  EXPECT_EQ(cached_huge_block_bytes(), std::size_t{40} << 10);
  {
    HugeVector<double> larger(3 * n);  // more than twice: not the cached block
    EXPECT_NE(larger.data(), first);
  }
  EXPECT_EQ(cached_huge_block_bytes(), std::size_t{160} << 10);
  release_huge_block_cache();
}

TEST(HugeBlocks, PageBlocksCanComeFromMalloc) {
  if (!huge_blocks_mapped())
    GTEST_SKIP() << "blocks from operator new in this build (sanitizer or not Linux)";
  release_huge_block_cache();
  const std::size_t n = (std::size_t{40} << 10) / sizeof(double);
  auto mapped = std::make_unique<HugeVector<double>>(n, 1.0);  // before the switch: a mapped block
  small_working_arrays_from_malloc(true);
  {
    HugeVector<double> from_malloc(n, 2.0);
    EXPECT_EQ(from_malloc[n - 1], 2.0);
  }
  EXPECT_EQ(cached_huge_block_bytes(), 0u);  // freed to malloc, not kept
  mapped.reset();                            // freed where it came from: kept
  EXPECT_EQ(cached_huge_block_bytes(), std::size_t{40} << 10);
  {
    HugeVector<double> huge((std::size_t{1} << 20) / sizeof(double));  // huge blocks as before
  }
  EXPECT_EQ(cached_huge_block_bytes(), (std::size_t{40} << 10) + (std::size_t{2} << 20));
  small_working_arrays_from_malloc(false);
  HugeVector<double> again(n);
  EXPECT_EQ(cached_huge_block_bytes(), std::size_t{2} << 20);  // the kept page block serves again
  release_huge_block_cache();
}

TEST(HugeBlocks, TheBlocksKeptLongestMakeRoomForNewOnes) {
  if (!huge_blocks_mapped())
    GTEST_SKIP() << "blocks from operator new in this build (sanitizer or not Linux)";
  release_huge_block_cache();
  {
    // The cache full of 4 MiB blocks (of an earlier, larger model, say).
    std::vector<HugeVector<std::uint8_t>> old;
    for (std::size_t k = 0; k < huge_block_cache_bytes / (std::size_t{4} << 20); ++k)
      old.emplace_back(std::size_t{3} << 20);
  }
  EXPECT_EQ(cached_huge_block_bytes(), huge_block_cache_bytes);
  const void* first;
  {
    HugeVector<std::uint8_t> other(std::size_t{9} << 20);  // no cached block serves: mapped anew
    first = other.data();
  }
  // Three of the oldest went back to make room for its five huge pages.
  EXPECT_EQ(cached_huge_block_bytes(),
            huge_block_cache_bytes - (std::size_t{12} << 20) + (std::size_t{10} << 20));
  HugeVector<std::uint8_t> again(std::size_t{9} << 20);  // kept, in place of the oldest
  EXPECT_EQ(again.data(), first);
  // And no more than huge_block_cache_count blocks, however small.
  release_huge_block_cache();
  {
    std::vector<HugeVector<std::uint8_t>> many;
    for (std::size_t k = 0; k < huge_block_cache_count + 50; ++k) many.emplace_back(page_block_threshold);
  }
  EXPECT_EQ(cached_huge_block_bytes(), huge_block_cache_count * page_block_threshold);
  release_huge_block_cache();
}

TEST(HugeBlocks, ReleasingTheWorkingMemoryEmptiesTheCache) {
  { HugeVector<double> v((std::size_t{1} << 20) / sizeof(double), 1.0); }
  if (huge_blocks_mapped()) {
    EXPECT_GT(cached_huge_block_bytes(), 0u);
  }
  release_working_memory();
  EXPECT_EQ(cached_huge_block_bytes(), 0u);
}

}  // namespace
}  // namespace voxnorm::detail
