// The huge and page blocks of memory.hpp: mapped in whole 2 MiB (or 4 KiB) pages and kept for
// reuse.
#include "common/memory.hpp"

#include <algorithm>
#include <atomic>
#include <mutex>
#include <new>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#if defined(__SANITIZE_ADDRESS__)
#define VOXNORM_HUGE_BLOCKS_FROM_NEW 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define VOXNORM_HUGE_BLOCKS_FROM_NEW 1
#endif
#endif
#if !defined(__linux__) || !defined(MADV_HUGEPAGE)
#define VOXNORM_HUGE_BLOCKS_FROM_NEW 1
#endif

namespace voxnorm::detail {

#if defined(VOXNORM_HUGE_BLOCKS_FROM_NEW)

// On 2 MiB boundaries as the mapped blocks are (the FFT's arrays need their alignment alike).
void* allocate_huge_block(std::size_t bytes) {
  return ::operator new (bytes, std::align_val_t{huge_page_bytes});
}
void free_huge_block(void* p, std::size_t) noexcept {
  ::operator delete (p, std::align_val_t{huge_page_bytes});
}
void* allocate_page_block(std::size_t bytes) { return ::operator new(bytes); }
void free_page_block(void* p, std::size_t) noexcept { ::operator delete(p); }
void set_page_blocks_from_malloc(bool) noexcept {}
std::size_t cached_huge_block_bytes() { return 0; }
bool huge_blocks_mapped() { return false; }
void release_huge_block_cache() noexcept {}

#else

namespace {

constexpr std::size_t page_bytes = std::size_t{4} << 10;

struct Block {
  void* p;
  std::size_t bytes;  // whole pages of its kind
  bool huge;
};

// The blocks handed out (each with its size, which the caller's byte count need not round to:
// a cached block may be larger) and those kept for reuse, oldest first.
struct Blocks {
  std::mutex mutex;
  std::vector<Block> live, cached;
  std::size_t cached_bytes = 0;
};

Blocks& blocks() {
  static Blocks* const all = new Blocks;  // never destroyed: blocks may be freed during exit
  return *all;
}

void* map_huge(std::size_t bytes) {
  // Mapped with a huge page to spare, then cut to the 2 MiB boundaries inside.
  void* const map =
      mmap(nullptr, bytes + huge_page_bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (map == MAP_FAILED) throw std::bad_alloc();
  const auto first = reinterpret_cast<std::uintptr_t>(map);
  const std::uintptr_t begin = (first + huge_page_bytes - 1) & ~(huge_page_bytes - 1);
  if (begin > first) munmap(map, begin - first);
  const std::uintptr_t end = begin + bytes, last = first + bytes + huge_page_bytes;
  if (last > end) munmap(reinterpret_cast<void*>(end), last - end);
  madvise(reinterpret_cast<void*>(begin), bytes, MADV_HUGEPAGE);  // advice only
  return reinterpret_cast<void*>(begin);
}

void* map_pages(std::size_t bytes) {
  void* const map = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (map == MAP_FAILED) throw std::bad_alloc();
  return map;
}

void* take_block(std::size_t bytes, bool huge) {
  const std::size_t unit = huge ? huge_page_bytes : page_bytes;
  if (bytes > SIZE_MAX - 2 * huge_page_bytes) throw std::bad_alloc();
  const std::size_t rounded = (std::max<std::size_t>(bytes, 1) + unit - 1) / unit * unit;
  Blocks& all = blocks();
  std::lock_guard<std::mutex> lock(all.mutex);
  all.live.reserve(all.live.size() + 1);  // so that recording the block below cannot throw
  // The smallest cached block of the kind that serves, if one is at most twice the size.
  std::size_t best = all.cached.size();
  for (std::size_t k = 0; k < all.cached.size(); ++k) {
    const Block& b = all.cached[k];
    if (b.huge == huge && b.bytes >= rounded && b.bytes <= 2 * rounded &&
        (best == all.cached.size() || b.bytes < all.cached[best].bytes))
      best = k;
  }
  Block block;
  if (best < all.cached.size()) {
    block = all.cached[best];
    all.cached.erase(all.cached.begin() + static_cast<std::ptrdiff_t>(best));
    all.cached_bytes -= block.bytes;
  } else {
    block = {huge ? map_huge(rounded) : map_pages(rounded), rounded, huge};
  }
  all.live.push_back(block);
  return block.p;
}

std::atomic<bool> page_blocks_from_malloc{false};

// False where p is not a block handed out here.
bool give_back(void* p) noexcept {
  if (!p) return true;
  Blocks& all = blocks();
  std::lock_guard<std::mutex> lock(all.mutex);
  std::size_t k = all.live.size();
  while (k > 0 && all.live[k - 1].p != p) --k;  // the latest first: arrays die young
  if (k == 0) return false;
  const Block block = all.live[k - 1];
  all.live[k - 1] = all.live.back();
  all.live.pop_back();
  if (block.bytes > huge_block_cache_bytes) {
    munmap(block.p, block.bytes);
    return true;
  }
  // Room for it: the blocks kept longest go back first (what an earlier, different model left).
  std::size_t evicted = 0, freed = 0;
  while (evicted < all.cached.size() && (all.cached_bytes - freed + block.bytes > huge_block_cache_bytes ||
                                         all.cached.size() - evicted >= huge_block_cache_count)) {
    munmap(all.cached[evicted].p, all.cached[evicted].bytes);
    freed += all.cached[evicted].bytes;
    ++evicted;
  }
  all.cached.erase(all.cached.begin(), all.cached.begin() + static_cast<std::ptrdiff_t>(evicted));
  all.cached_bytes -= freed;
  try {
    all.cached.push_back(block);
    all.cached_bytes += block.bytes;
  } catch (...) {  // no room to remember it: give it back
    munmap(block.p, block.bytes);
  }
  return true;
}

}  // namespace

void* allocate_huge_block(std::size_t bytes) { return take_block(bytes, true); }
void free_huge_block(void* p, std::size_t) noexcept { give_back(p); }
void* allocate_page_block(std::size_t bytes) {
  if (page_blocks_from_malloc.load(std::memory_order_relaxed)) return ::operator new(bytes);
  return take_block(bytes, false);
}
void free_page_block(void* p, std::size_t) noexcept {
  if (!give_back(p)) ::operator delete(p);  // from operator new (set_page_blocks_from_malloc)
}
void set_page_blocks_from_malloc(bool from_malloc) noexcept {
  page_blocks_from_malloc.store(from_malloc, std::memory_order_relaxed);
}

bool huge_blocks_mapped() { return true; }

void release_huge_block_cache() noexcept {
  Blocks& all = blocks();
  std::lock_guard<std::mutex> lock(all.mutex);
  for (const Block& block : all.cached) munmap(block.p, block.bytes);
  all.cached.clear();
  all.cached_bytes = 0;
}

std::size_t cached_huge_block_bytes() {
  Blocks& all = blocks();
  std::lock_guard<std::mutex> lock(all.mutex);
  return all.cached_bytes;
}

#endif

}  // namespace voxnorm::detail
