// The process's heap laid out for few page faults (process_heap.hpp).
#include "process_heap.hpp"

#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "voxnorm/normals.hpp"

#if defined(__GLIBC__) && defined(__linux__)
#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>
#endif

namespace voxnorm::cli {

namespace {
// The filler block below (volatile: a block nobody reads would be optimized away, malloc and all).
void* volatile filler = nullptr;
}  // namespace

void prepare_process_heap() {
#if defined(__GLIBC__) && defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr std::size_t huge = std::size_t{2} << 20;  // a transparent huge page
  constexpr std::size_t reserve = std::size_t{32} << 20;
  // Every block from the one heap (the worker threads allocate little: scratch per chunk), kept
  // there when freed, and the heap grown 32 MiB at a time (address space only until touched).
  if (mallopt(M_ARENA_MAX, 1) != 1 || mallopt(M_MMAP_THRESHOLD, 32 << 20) != 1 ||
      mallopt(M_TRIM_THRESHOLD, 128 << 20) != 1 || mallopt(M_TOP_PAD, static_cast<int>(reserve)) != 1)
    return;
  // A block larger than any freed at start-up is cut from the top of the heap, which grows
  // (by `reserve`) to hold it; freed, it goes back to the top, which starts where it started.
  constexpr std::size_t probe_bytes = std::size_t{1} << 20;
  void* probe = std::malloc(probe_bytes);
  if (!probe) return;
  const auto top = reinterpret_cast<std::uintptr_t>(probe) - 2 * sizeof(std::size_t);  // its header
  std::free(probe);
  const auto end = reinterpret_cast<std::uintptr_t>(sbrk(0));
  // Only where the probe came from the sbrk heap (a sanitizer's allocator, say, maps its own).
  if (!(top < end && end - top <= reserve + probe_bytes + huge)) return;
  // Above the probe: glibc wrote the header of the top beyond it, and a huge page can only back
  // a 2 MiB range that nothing has touched yet.
  const std::uintptr_t first = (top + probe_bytes + 4096 + huge - 1) & ~(huge - 1), last = end & ~(huge - 1);
  if (last <= first) return;
  // The untouched heap from the first whole huge page on: huge pages on first touch.
  if (madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE) != 0) return;
  // Blocks from there on: a block that is never touched nor freed fills the heap below it, so
  // that the top of the heap starts at `first` (its pages cost nothing until touched; glibc
  // writes its header, on a page already in use, and the top's, at `first`). A block of n bytes
  // takes n + 16 rounded up to 16, with its 16-byte header in front.
  filler = std::malloc(first - top - 2 * sizeof(std::size_t));
  // Now this heap serves the library's working arrays below 256 KiB better than its own mappings
  // of 4 KiB pages, which a new process would touch fresh (voxnorm::small_working_arrays_from_malloc;
  // session 18: ta_omcv 24.7 ms a process before the library had them, 25.5 ms with them).
  if (filler) voxnorm::small_working_arrays_from_malloc(true);
#endif
}

}  // namespace voxnorm::cli
