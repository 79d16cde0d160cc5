// Memory for large arrays that are written whole right after allocation (label grids, row
// sums). On Linux every freshly touched 4 KiB page costs a page fault; on the project's (virtual)
// machine that is about 10 µs, i.e. 3 ms per MB, more than writing the memory itself. Arrays of
// a few MB and more therefore ask for transparent huge pages (2 MiB, one fault each), which the
// kernel gives to regions marked MADV_HUGEPAGE when THP is in its default "madvise" mode.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <new>
#include <type_traits>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace voxnorm::detail {

inline constexpr std::size_t huge_page_bytes = std::size_t{2} << 20;

// Marks the whole 2 MiB pages inside [p, p + bytes) for transparent huge pages (a hint: nothing
// changes where the system does not support it). Only for memory that is not yet touched.
inline void advise_huge_pages([[maybe_unused]] const void* p, [[maybe_unused]] std::size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  const auto first = reinterpret_cast<std::uintptr_t>(p);
  const std::uintptr_t begin = (first + huge_page_bytes - 1) & ~(huge_page_bytes - 1);
  const std::uintptr_t end = (first + bytes) & ~(huge_page_bytes - 1);
  if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#endif
}

// A std::vector of `count` value-initialised elements whose memory is advised for huge pages
// before anything touches it (for arrays handed to the caller, which are std::vectors).
template <typename T>
std::vector<T> advised_vector(std::size_t count) {
  std::vector<T> v;
  v.reserve(count);
  advise_huge_pages(v.data(), count * sizeof(T));
  v.resize(count);
  return v;
}

// Blocks of huge_block_threshold bytes and more for HugeVector (below): whole 2 MiB pages
// advised for transparent huge pages and, on Linux, mapped by the library itself rather than
// taken from malloc. A call of `default` on a Kirov-size model allocates a few MB of per-voxel
// arrays and frees them at its end; glibc returns the top of its heap to the system when that
// much is free (and maps blocks above its threshold anew each time), so every call touched
// fresh 4 KiB pages again: about 380 page faults a call on ta_omcv in-process, at 12–15 µs
// each on the project's virtual machine (session 17: 4 MiB of fresh 4 KiB pages took 15.6 ms
// to touch, of huge pages 0.23 ms), and 37,000–58,000 on the 10⁶-voxel sphere. A freed block is
// kept for the next call (a block at least as large and at most twice as large serves), up to
// huge_block_cache_bytes and huge_block_cache_count in all; beyond that the blocks kept longest go
// back to the system (until session 18 the block freed last did). In
// builds with AddressSanitizer the blocks come from operator new (on 2 MiB boundaries still),
// so that it still sees every array.
inline constexpr std::size_t huge_block_threshold = std::size_t{256} << 10;
inline constexpr std::size_t huge_block_cache_bytes = std::size_t{64} << 20;
inline constexpr std::size_t huge_block_cache_count = 256;  // at most this many kept (each call scans them)
void* allocate_huge_block(std::size_t bytes);               // throws std::bad_alloc
void free_huge_block(void* p, std::size_t bytes) noexcept;
// Blocks from page_block_threshold to huge_block_threshold bytes: whole 4 KiB pages, mapped and
// kept for reuse in the same way (and in the same bound), without the huge-page advice. After
// session 17 these sizes still came from malloc, and on a Kirov-size model (11,000–12,000 shell
// voxels: per-voxel arrays of 47–256 KiB) they were most of the page faults left: 150–310 a
// call of `default` in-process (session 18, ta_omcv and vengi_cc on one and two threads; 7.7 µs
// each on that machine, so 1–2 ms of a 9–17 ms call). Smaller arrays stay with malloc, whose
// heap keeps them.
inline constexpr std::size_t page_block_threshold = std::size_t{16} << 10;
// With set_page_blocks_from_malloc(true) (voxnorm::small_working_arrays_from_malloc), new page
// blocks come from operator new instead; free_page_block frees either kind.
void* allocate_page_block(std::size_t bytes);  // throws std::bad_alloc
void free_page_block(void* p, std::size_t bytes) noexcept;
void set_page_blocks_from_malloc(bool from_malloc) noexcept;
// The bytes kept for reuse now (both kinds), and whether the blocks are mapped here at all (not
// with AddressSanitizer, nor off Linux); for tests.
std::size_t cached_huge_block_bytes();
bool huge_blocks_mapped();
// Gives the cached blocks back to the system.
void release_huge_block_cache() noexcept;

// `bytes` from allocate_huge_block from huge_block_threshold on, from allocate_page_block from
// page_block_threshold on, else from operator new; and freeing them (with the same count).
inline void* allocate_working(std::size_t bytes) {
  if (bytes >= huge_block_threshold) return allocate_huge_block(bytes);
  if (bytes >= page_block_threshold) return allocate_page_block(bytes);
  return ::operator new(bytes);
}
inline void free_working(void* p, std::size_t bytes) noexcept {
  if (bytes >= huge_block_threshold) {
    free_huge_block(p, bytes);
  } else if (bytes >= page_block_threshold) {
    free_page_block(p, bytes);
  } else {
    ::operator delete(p);
  }
}

// A std::allocator for per-voxel and per-cell arrays (allocate_working).
template <typename T>
struct HugePageAllocator {
  using value_type = T;
  static_assert(alignof(T) <= __STDCPP_DEFAULT_NEW_ALIGNMENT__);
  HugePageAllocator() noexcept = default;
  template <typename U>
  HugePageAllocator(const HugePageAllocator<U>&) noexcept {}
  T* allocate(std::size_t n) {
    if (n > SIZE_MAX / sizeof(T)) throw std::bad_array_new_length();
    return static_cast<T*>(allocate_working(n * sizeof(T)));
  }
  void deallocate(T* p, std::size_t n) noexcept { free_working(p, n * sizeof(T)); }
  template <typename U>
  bool operator==(const HugePageAllocator<U>&) const noexcept {
    return true;
  }
};

template <typename T>
using HugeVector = std::vector<T, HugePageAllocator<T>>;

// An uninitialised array of trivial T from the same blocks (for arrays that are written whole
// right after allocation).
struct HugeBlockDeleter {
  std::size_t bytes = 0;
  void operator()(void* p) const noexcept { free_working(p, bytes); }
};
template <typename T>
using HugeArray = std::unique_ptr<T[], HugeBlockDeleter>;

template <typename T>
HugeArray<T> allocate_huge(std::size_t count) {
  static_assert(std::is_trivially_copyable_v<T> && std::is_trivially_destructible_v<T>);
  static_assert(alignof(T) <= __STDCPP_DEFAULT_NEW_ALIGNMENT__);
  if (count > SIZE_MAX / sizeof(T)) throw std::bad_alloc();
  const std::size_t bytes = std::max<std::size_t>(count, 1) * sizeof(T);
  return HugeArray<T>(static_cast<T*>(allocate_working(bytes)), HugeBlockDeleter{bytes});
}

}  // namespace voxnorm::detail
