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

struct FreeDeleter {
  void operator()(void* p) const noexcept { std::free(p); }
};

// An uninitialised array of trivial T (free()d): from 2 MiB on, 2 MiB-aligned and advised for
// huge pages; below, plain malloc memory.
template <typename T>
using LargeArray = std::unique_ptr<T[], FreeDeleter>;

template <typename T>
LargeArray<T> allocate_large(std::size_t count) {
  static_assert(std::is_trivially_copyable_v<T> && std::is_trivially_destructible_v<T>);
  if (count > (SIZE_MAX - huge_page_bytes) / sizeof(T)) throw std::bad_alloc();
  const std::size_t bytes = count * sizeof(T);
  void* p = nullptr;
  if (bytes >= huge_page_bytes) {
    const std::size_t rounded = (bytes + huge_page_bytes - 1) / huge_page_bytes * huge_page_bytes;
    p = std::aligned_alloc(huge_page_bytes, rounded);
    if (p) advise_huge_pages(p, rounded);  // the last page too
  } else {
    p = std::malloc(std::max<std::size_t>(bytes, 1));
  }
  if (!p) throw std::bad_alloc();
  return LargeArray<T>(static_cast<T*>(p));
}

}  // namespace voxnorm::detail
