#include "common/cpu.hpp"

#if defined(__x86_64__) || defined(__i386__)
#include <cpuid.h>
#endif

namespace voxnorm::detail {

const CpuFeatures& cpu_features() {
  static const CpuFeatures features = [] {
    CpuFeatures f;
#if defined(__x86_64__) || defined(__i386__)
    unsigned a = 0, b = 0, c = 0, d = 0;
    if (__get_cpuid(1, &a, &b, &c, &d)) {
      f.popcount = (c & bit_POPCNT) != 0;
      if ((c & bit_AVX) && (c & bit_OSXSAVE)) {
        unsigned low = 0, high = 0;
        __asm__("xgetbv" : "=a"(low), "=d"(high) : "c"(0));  // XCR0: the OS saves SSE and AVX state
        f.avx = (low & 6) == 6;
      }
    }
#else
    f.popcount = true;
#endif
    return f;
  }();
  return features;
}

}  // namespace voxnorm::detail
