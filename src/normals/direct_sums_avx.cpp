// DirectSums' three-scale column sums with AVX's four-double vectors, for processors that have
// it (chosen at run time: the library is built for the x86-64 baseline). Only the functions
// here are compiled for AVX, with intrinsics (sum_column_scales with four-double generic vectors,
// inlined into an AVX function, still came out as SSE code, slower than the two-double one).
// Each lane does the operations of sum_column_scales<3, Double2, 2, T>, in the same order: the
// same numbers.
#include "common/cpu.hpp"
#include "direct_sums.hpp"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define VOXNORM_HAVE_AVX_PATH 1
#endif

namespace voxnorm::detail {

bool DirectSums::avx_available() {
#ifdef VOXNORM_HAVE_AVX_PATH
  return cpu_features().avx;
#else
  return false;
#endif
}

#ifdef VOXNORM_HAVE_AVX_PATH

// Lanes: the three scales and a zero lane (lanes_ = 4), as in the tables.
template <std::size_t T>
VOXNORM_AVX_TARGET void DirectSums::plane_avx(int x, int y, int pz, double* partial) const {
  const int reach = reach_max_;
  const std::uint64_t row_mask = (std::uint64_t{1} << (2 * reach + 1)) - 1;
  __m256d p[6];
  for (auto& v : p) v = _mm256_setzero_pd();
  for (int dy = std::max(-reach, -y); dy <= std::min(reach, surface_.ny() - 1 - y); ++dy) {
    const std::uint64_t row = bits_.window(x - reach, y + dy, pz) & row_mask;
    if (!row) continue;
    __m256d s0 = _mm256_setzero_pd(), s1 = s0, s2 = s0;  // Σ b(dx)·inside·dxᵏ
    for (std::size_t c = 0; c < (T ? T : tables_); ++c) {
      const double* e = table_.data() + (c * 256 + ((row >> (8 * c)) & 0xFF)) * 12;
      s0 = _mm256_add_pd(s0, _mm256_loadu_pd(e));
      s1 = _mm256_add_pd(s1, _mm256_loadu_pd(e + 4));
      s2 = _mm256_add_pd(s2, _mm256_loadu_pd(e + 8));
    }
    const double* rw = row_weights_.data() + static_cast<std::size_t>(dy + reach) * 12;
    const __m256d w0 = _mm256_loadu_pd(rw), w1 = _mm256_loadu_pd(rw + 4), w2 = _mm256_loadu_pd(rw + 8);
    p[0] = _mm256_add_pd(p[0], _mm256_mul_pd(w0, s0));
    p[1] = _mm256_add_pd(p[1], _mm256_mul_pd(w0, s1));
    p[3] = _mm256_add_pd(p[3], _mm256_mul_pd(w1, s0));
    p[2] = _mm256_add_pd(p[2], _mm256_mul_pd(w0, s2));
    p[4] = _mm256_add_pd(p[4], _mm256_mul_pd(w1, s1));
    p[5] = _mm256_add_pd(p[5], _mm256_mul_pd(w2, s0));
  }
  for (std::size_t j = 0; j < 6; ++j) _mm256_storeu_pd(partial + 4 * j, p[j]);
}

template <std::size_t T>
VOXNORM_AVX_TARGET void DirectSums::column_avx(int x, int y, std::span<const int> zs,
                                               LocalMoments* out) const {
  if (zs.empty()) return;
  const int reach = reach_max_;
  const int z0 = std::max(0, zs.front() - reach), z1 = std::min(surface_.nz() - 1, zs.back() + reach);
  thread_local std::vector<double> planes;  // per plane: 6 partial sums × 4 lanes; per thread
  planes.resize(static_cast<std::size_t>(z1 - z0 + 1) * 24);
  // Only the planes some voxel reaches (a column can have gaps wider than the reach).
  std::size_t next = 0;
  for (int pz = z0; pz <= z1; ++pz) {
    while (next < zs.size() && zs[next] + reach < pz) ++next;
    if (next < zs.size() && zs[next] - reach <= pz)
      plane_avx<T>(x, y, pz, planes.data() + static_cast<std::size_t>(pz - z0) * 24);
  }
  for (std::size_t i = 0; i < zs.size(); ++i) {
    const int z = zs[i];
    __m256d m[10];
    for (auto& v : m) v = _mm256_setzero_pd();
    for (int dz = std::max(-reach, -z); dz <= std::min(reach, surface_.nz() - 1 - z); ++dz) {
      const double* pl = planes.data() + static_cast<std::size_t>(z + dz - z0) * 24;
      __m256d p[6];
      for (std::size_t j = 0; j < 6; ++j) p[j] = _mm256_loadu_pd(pl + 4 * j);
      const double* rw = row_weights_.data() + static_cast<std::size_t>(dz + reach) * 12;
      const __m256d w = _mm256_loadu_pd(rw), wd = _mm256_loadu_pd(rw + 4), wdd = _mm256_loadu_pd(rw + 8);
      m[0] = _mm256_add_pd(m[0], _mm256_mul_pd(w, p[0]));
      m[1] = _mm256_add_pd(m[1], _mm256_mul_pd(w, p[1]));
      m[2] = _mm256_add_pd(m[2], _mm256_mul_pd(w, p[3]));
      m[3] = _mm256_add_pd(m[3], _mm256_mul_pd(wd, p[0]));
      m[4] = _mm256_add_pd(m[4], _mm256_mul_pd(w, p[2]));
      m[5] = _mm256_add_pd(m[5], _mm256_mul_pd(w, p[5]));
      m[6] = _mm256_add_pd(m[6], _mm256_mul_pd(wdd, p[0]));
      m[7] = _mm256_add_pd(m[7], _mm256_mul_pd(w, p[4]));
      m[8] = _mm256_add_pd(m[8], _mm256_mul_pd(wd, p[1]));
      m[9] = _mm256_add_pd(m[9], _mm256_mul_pd(wd, p[3]));
    }
    alignas(32) double lanes[10][4];
    for (std::size_t j = 0; j < 10; ++j) _mm256_store_pd(lanes[j], m[j]);
    for (std::size_t k = 0; k < 3; ++k) {
      LocalMoments& o = out[i * 3 + k];
      o.mass = lanes[0][k];
      o.first = {lanes[1][k], lanes[2][k], lanes[3][k]};
      for (std::size_t j = 0; j < 6; ++j) o.second[j] = lanes[4 + j][k];
    }
  }
}

#else

template <std::size_t T>
void DirectSums::plane_avx(int, int, int, double*) const {}

template <std::size_t T>
void DirectSums::column_avx(int x, int y, std::span<const int> zs, LocalMoments* out) const {
  column<3, Double2, 2, T>(x, y, zs, out);
}

#endif

template void DirectSums::column_avx<0>(int, int, std::span<const int>, LocalMoments*) const;
template void DirectSums::column_avx<2>(int, int, std::span<const int>, LocalMoments*) const;

}  // namespace voxnorm::detail
