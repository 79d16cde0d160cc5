// What the processor offers beyond the x86-64 baseline the library is built for, asked once
// (one cpuid, which a virtual machine traps). The paths that use it are chosen at run time.
#pragma once

namespace voxnorm::detail {

struct CpuFeatures {
  bool popcount = false;  // POPCNT (everywhere but x86: the compiler's own bit count)
  bool avx = false;       // AVX, with the operating system saving its registers
};

const CpuFeatures& cpu_features();

}  // namespace voxnorm::detail
