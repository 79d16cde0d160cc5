// The CLI's heap preparation (apps/voxnorm/process_heap.hpp): fresh blocks after it come from
// transparent huge pages, a handful of page faults for megabytes. Skipped where the kernel gives
// no huge page to memory marked for them (THP off, or none free: checked on a mapping of its
// own first) and under a sanitizer (its allocator is not glibc's heap).
#include <gtest/gtest.h>
#include <sys/mman.h>
#include <sys/resource.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>

#include "process_heap.hpp"

namespace {

long minor_faults() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_minflt;
}

// Page faults taken to touch every 4 KiB page of `bytes` at p.
long faults_touching(char* p, std::size_t bytes) {
  const long before = minor_faults();
  for (std::size_t i = 0; i < bytes; i += 4096) p[i] = 1;
  return minor_faults() - before;
}

// Whether the kernel backs a 2 MiB-aligned mapping marked MADV_HUGEPAGE with huge pages now.
bool kernel_gives_huge_pages() {
  std::ifstream mode("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string line;
  if (!std::getline(mode, line) || line.find("[never]") != std::string::npos) return false;
  const std::size_t huge = std::size_t{2} << 20, bytes = 2 * huge;
  void* raw = mmap(nullptr, bytes + huge, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (raw == MAP_FAILED) return false;
  char* p = reinterpret_cast<char*>((reinterpret_cast<std::uintptr_t>(raw) + huge - 1) & ~(huge - 1));
  const bool ok = madvise(p, bytes, MADV_HUGEPAGE) == 0 && faults_touching(p, bytes) <= 8;
  munmap(raw, bytes + huge);
  return ok;
}

TEST(ProcessHeap, FreshBlocksComeFromHugePages) {
#if defined(__SANITIZE_ADDRESS__) || !defined(__GLIBC__)
  GTEST_SKIP() << "not glibc's heap";
#endif
  if (!kernel_gives_huge_pages()) GTEST_SKIP() << "the kernel gives no transparent huge pages here";
  voxnorm::cli::prepare_process_heap();
  const std::size_t bytes = std::size_t{6} << 20;  // 1,536 pages of 4 KiB
  char* block = static_cast<char*>(std::malloc(bytes));
  ASSERT_NE(block, nullptr);
  const long faults = faults_touching(block, bytes);
  std::printf("6 MiB of fresh heap: %ld page faults\n", faults);
  EXPECT_LE(faults, 16);
  // Still an ordinary heap: blocks come and go.
  std::memset(block, 7, bytes);
  char* small = static_cast<char*>(std::malloc(100));
  ASSERT_NE(small, nullptr);
  std::strcpy(small, "voxnorm");
  EXPECT_EQ(block[bytes - 1], 7);
  EXPECT_STREQ(small, "voxnorm");
  std::free(small);
  std::free(block);
}

}  // namespace
