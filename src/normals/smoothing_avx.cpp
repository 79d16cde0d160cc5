// FeatureSmoothing::smooth_gathered with four neighbours at a time in AVX vectors, for processors
// that have AVX (chosen at run time; the library is built for the x86-64 baseline). Only this
// function is built for AVX, with intrinsics. The weights are those of the scalar loop, lane by
// lane (the same operations in the same order); the weighted sum adds its four lanes at the
// end, so it differs from the scalar sum by rounding (TheGatheredBallEqualsTheWalk bounds it).
// The face sums keep the scalar order: their lanes are terms, not neighbours.
#include <algorithm>
#include <cmath>

#include "estimators.hpp"
#include "smoothing.hpp"
#include "smoothing_gather.hpp"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace voxnorm::detail {

#if defined(__x86_64__) || defined(__i386__)

namespace {

// The face sums of the neighbours within feature_face_deg (agreements ≥ cos_face): the terms of
// their cells, in order, into sums[0 .. 12) (the last two are not terms); their count. A function
// of its own, so that its accumulators stay in registers.
__attribute__((target("avx"), noinline)) int face_sums_avx(const double* terms, const std::uint32_t* cell,
                                                           const double* agreements, std::size_t n,
                                                           double cos_face, double* sums) {
  __m256d f0 = _mm256_setzero_pd(), f1 = f0, f2 = f0;
  const __m256d threshold = _mm256_set1_pd(cos_face);
  int count = 0;
  for (std::size_t e = 0; e < n; ++e) {
    const double* cell_terms = terms + std::size_t{cell[e]} * 10;
    const __m256d take = _mm256_cmp_pd(_mm256_broadcast_sd(agreements + e), threshold, _CMP_GE_OQ);
    f0 = _mm256_add_pd(f0, _mm256_and_pd(take, _mm256_loadu_pd(cell_terms)));
    f1 = _mm256_add_pd(f1, _mm256_and_pd(take, _mm256_loadu_pd(cell_terms + 4)));
    f2 = _mm256_add_pd(f2, _mm256_and_pd(take, _mm256_loadu_pd(cell_terms + 8)));
    count += _mm256_movemask_pd(take) & 1;
  }
  _mm256_store_pd(sums, f0);
  _mm256_store_pd(sums + 4, f1);
  _mm256_store_pd(sums + 8, f2);
  return count;
}

// FeatureSmoothing::add_lean for the n gathered neighbours, in their order: the same operations
// on the same numbers (take·t as a mask, products in the same order), four terms a vector.
__attribute__((target("avx"), noinline)) void lean_sums_avx(const double* terms, const std::uint32_t* cell,
                                                            const std::uint32_t* index,
                                                            const double* agreements,
                                                            const FirstEstimate* estimates, std::size_t n,
                                                            double cos_edge, double* out) {
  __m256d f0 = _mm256_setzero_pd(), f1 = f0, f2 = f0, f3 = f0, f4 = f0, f5 = f0;
  const __m256d threshold = _mm256_set1_pd(cos_edge), zero = _mm256_setzero_pd();
  for (std::size_t e = 0; e < n; ++e) {
    const FirstEstimate& est = estimates[index[e]];
    const double* t = terms + std::size_t{cell[e]} * 10;
    const __m256d take =
        _mm256_and_pd(_mm256_cmp_pd(_mm256_broadcast_sd(agreements + e), threshold, _CMP_GE_OQ),
                      _mm256_cmp_pd(_mm256_broadcast_sd(&est.lean), zero, _CMP_NEQ_UQ));
    const __m256d h = _mm256_broadcast_sd(&est.curvature);
    const __m256d raw = _mm256_loadu_pd(t);
    const __m256d first = _mm256_and_pd(take, raw);  // take·(v, v·d)
    f0 = _mm256_add_pd(f0, first);
    f1 = _mm256_add_pd(f1, _mm256_and_pd(take, _mm256_loadu_pd(t + 4)));
    f2 = _mm256_add_pd(f2, _mm256_and_pd(take, _mm256_loadu_pd(t + 8)));
    const __m256d weighted = _mm256_mul_pd(first, h);  // (take·v)·h, ...
    f3 = _mm256_add_pd(f3, weighted);
    f4 = _mm256_add_pd(f4, _mm256_mul_pd(weighted, h));  // lane 0: ((take·v)·h)·h
    f5 = _mm256_add_pd(f5, _mm256_mul_pd(first, raw));   // lane 0: (take·v)·v
  }
  alignas(32) double lanes[6][4];
  _mm256_store_pd(lanes[0], f0);
  _mm256_store_pd(lanes[1], f1);
  _mm256_store_pd(lanes[2], f2);
  _mm256_store_pd(lanes[3], f3);
  _mm256_store_pd(lanes[4], f4);
  _mm256_store_pd(lanes[5], f5);
  for (int k = 0; k < 4; ++k) out[k] = lanes[0][k], out[4 + k] = lanes[1][k], out[10 + k] = lanes[3][k];
  out[8] = lanes[2][0], out[9] = lanes[2][1], out[14] = lanes[4][0], out[15] = lanes[5][0];
}

// Four gathered neighbours' normals (index[0..3] into `all`), a component a vector, and their
// cosines with the voxel's normal (ox, oy, oz): smooth_avx's and lean_avx's, the same operations.
struct FourNormals {
  __m256d x, y, z, agreement;
};
__attribute__((target("avx"), always_inline)) inline FourNormals four_normals(const Vec3* all,
                                                                              const std::uint32_t* index,
                                                                              __m256d ox, __m256d oy,
                                                                              __m256d oz) {
  const Vec3& a = all[index[0]];
  const Vec3& b = all[index[1]];
  const Vec3& c = all[index[2]];
  const Vec3& d = all[index[3]];
  FourNormals f;
  f.x = _mm256_set_pd(d[0], c[0], b[0], a[0]);
  f.y = _mm256_set_pd(d[1], c[1], b[1], a[1]);
  f.z = _mm256_set_pd(d[2], c[2], b[2], a[2]);
  f.agreement =
      _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(ox, f.x), _mm256_mul_pd(oy, f.y)), _mm256_mul_pd(oz, f.z));
  return f;
}

}  // namespace

VOXNORM_SMOOTHING_AVX_TARGET Vec3 FeatureSmoothing::smooth_avx(const ShellRows& rows,
                                                               std::span<const Vec3> normals, std::size_t i,
                                                               double share, FaceSums* face,
                                                               RowCache* cache) const {
  std::uint32_t index[gather_capacity + 16], cell[gather_capacity + 16];
  alignas(32) double agreements[gather_capacity + 16];
  const std::size_t n = gather_ball<true>(rows, i, index, cell, cache);
  // Up to three entries past the last (gather_ball): the voxel itself, weight 0 (below).
  const Vec3& own = normals[i];
  const Vec3* const all = normals.data();
  const double* const terms = terms_.data();
  const double* const table = angular_table_.data();
  const __m256d ox = _mm256_set1_pd(own[0]), oy = _mm256_set1_pd(own[1]), oz = _mm256_set1_pd(own[2]);
  const __m256d one = _mm256_set1_pd(1.0), zero = _mm256_setzero_pd(), low = _mm256_set1_pd(-0.5);
  const __m256d inverse = _mm256_set1_pd(angular_inverse_), steps = _mm256_set1_pd(angular_steps);
  const __m256d limit = _mm256_set1_pd(angular_steps * angular_range);
  __m256d sx = zero, sy = zero, sz = zero, smallest = one;
  for (std::size_t e = 0; e < n; e += 4) {
    const auto [x, y, z, agreement] = four_normals(all, index + e, ox, oy, oz);
    _mm256_store_pd(agreements + e, agreement);
    // Lanes past n hold the voxel itself (agreement about 1): they change no minimum.
    // (As and/or: GCC turns a blend with a constant into a branch per lane.)
    const __m256d counts = _mm256_cmp_pd(agreement, low, _CMP_GT_OQ);
    smallest = _mm256_min_pd(smallest,
                             _mm256_or_pd(_mm256_and_pd(counts, agreement), _mm256_andnot_pd(counts, one)));
    // angular(): t = max(0, (1 − a)·inverse)·steps, 0 from the limit on, else the table.
    const __m256d t =
        _mm256_mul_pd(_mm256_max_pd(zero, _mm256_mul_pd(_mm256_sub_pd(one, agreement), inverse)), steps);
    const __m256d beyond = _mm256_cmp_pd(t, limit, _CMP_GE_OQ);
    const __m128i k = _mm256_cvttpd_epi32(_mm256_min_pd(t, limit));  // ≤ 1280: table has 1282 entries
    const __m256d f = _mm256_sub_pd(t, _mm256_cvtepi32_pd(k));
    alignas(16) int ks[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(ks), k);
    const __m256d t0 = _mm256_set_pd(table[ks[3]], table[ks[2]], table[ks[1]], table[ks[0]]);
    const __m256d t1 = _mm256_set_pd(table[ks[3] + 1], table[ks[2] + 1], table[ks[1] + 1], table[ks[0] + 1]);
    const __m256d angular =
        _mm256_andnot_pd(beyond, _mm256_add_pd(t0, _mm256_mul_pd(f, _mm256_sub_pd(t1, t0))));
    const __m256d v = _mm256_set_pd(
        terms[std::size_t{cell[e + 3]} * terms_per_cell], terms[std::size_t{cell[e + 2]} * terms_per_cell],
        terms[std::size_t{cell[e + 1]} * terms_per_cell], terms[std::size_t{cell[e]} * terms_per_cell]);
    __m256d w = _mm256_mul_pd(v, angular);
    if (e + 4 > n) {  // the last group: lanes past n weigh 0
      const __m256d lane = _mm256_set_pd(3, 2, 1, 0);
      w = _mm256_and_pd(w, _mm256_cmp_pd(lane, _mm256_set1_pd(static_cast<double>(n - e)), _CMP_LT_OQ));
    }
    sx = _mm256_add_pd(sx, _mm256_mul_pd(w, x));
    sy = _mm256_add_pd(sy, _mm256_mul_pd(w, y));
    sz = _mm256_add_pd(sz, _mm256_mul_pd(w, z));
  }
  alignas(32) double lanes[4][4];
  _mm256_store_pd(lanes[0], sx);
  _mm256_store_pd(lanes[1], sy);
  _mm256_store_pd(lanes[2], sz);
  _mm256_store_pd(lanes[3], smallest);
  Vec3 sum;
  for (int a = 0; a < 3; ++a) sum[a] = (lanes[a][0] + lanes[a][1]) + (lanes[a][2] + lanes[a][3]);
  const double smallest_dot =
      std::min(std::min(lanes[3][0], lanes[3][1]), std::min(lanes[3][2], lanes[3][3]));
  const double self =
      terms[centre_ * terms_per_cell] * angular(1 - (own[0] * own[0] + own[1] * own[1] + own[2] * own[2]));
  for (int a = 0; a < 3; ++a) sum[a] = share * sum[a] + (1 - share) * self * own[a];
  if (face) {
    FaceSums f;
    f.smallest_dot = smallest_dot;
    if (near_edge(f)) {
      // The ten terms of a cell in three vectors (the last two lanes read the next cell's first
      // terms, or the padding, and are dropped).
      static_assert(terms_per_cell == 10);  // face_sums_avx's layout
      alignas(32) double sums[12];
      f.set_terms(sums, face_sums_avx(terms, cell, agreements, n, cos_face_, sums));
    }
    *face = f;
  }
  const Vec3 smoothed = unit_sum_or(sum, own);
  const double lean = lean_of(i, share);
  if (lean == 0) return smoothed;
  LeanSums lean_sums;
  lean_sums_avx(terms, cell, index, agreements, estimates_.data(), n, cos_edge_, lean_sums.s);
  return lean_off(smoothed, own, lean_sums, lean);
}

VOXNORM_SMOOTHING_AVX_TARGET double FeatureSmoothing::curvature_avx(const ShellRows& rows,
                                                                    std::span<const Vec3> normals,
                                                                    std::size_t i, RowCache* cache) const {
  std::uint32_t index[gather_capacity + 16], cell[gather_capacity + 16];
  const std::size_t n = gather_ball<true>(rows, i, index, cell, cache);
  const Vec3& own = normals[i];
  // CurvatureSums::add's operations, lane by lane: the terms in three vectors (the last two
  // lanes of the third read past the cell and are dropped), (take·m_a)·(v, v·d) one vector each.
  // Most voxels of mechanical models have an edge in the ball: they are told first, and cheaply.
  static_assert(terms_per_cell == 10);
  alignas(32) double agreements[gather_capacity + 16];
  for (std::size_t e = 0; e < n; ++e) {
    const Vec3& o = normals[index[e]];
    const double agreement = own[0] * o[0] + own[1] * o[1] + own[2] * o[2];
    if (agreement < cos_face_ && agreement > -0.5) return std::nan("");  // (CurvatureSums::leaves_face)
    agreements[e] = agreement;
  }
  __m256d t0 = _mm256_setzero_pd(), t1 = t0, t2 = t0, m0 = t0, m1 = t0, m2 = t0;
  const __m256d threshold = _mm256_set1_pd(cos_face_);
  for (std::size_t e = 0; e < n; ++e) {
    const Vec3& o = normals[index[e]];
    const double agreement = agreements[e];
    const double* terms = terms_.data() + std::size_t{cell[e]} * terms_per_cell;
    const __m256d take = _mm256_cmp_pd(_mm256_set1_pd(agreement), threshold, _CMP_GE_OQ);
    const __m256d first = _mm256_loadu_pd(terms);
    t0 = _mm256_add_pd(t0, _mm256_and_pd(take, first));
    t1 = _mm256_add_pd(t1, _mm256_and_pd(take, _mm256_loadu_pd(terms + 4)));
    t2 = _mm256_add_pd(t2, _mm256_and_pd(take, _mm256_loadu_pd(terms + 8)));
    m0 = _mm256_add_pd(m0, _mm256_mul_pd(_mm256_and_pd(take, _mm256_set1_pd(o[0])), first));
    m1 = _mm256_add_pd(m1, _mm256_mul_pd(_mm256_and_pd(take, _mm256_set1_pd(o[1])), first));
    m2 = _mm256_add_pd(m2, _mm256_mul_pd(_mm256_and_pd(take, _mm256_set1_pd(o[2])), first));
  }
  CurvatureSums sums;
  alignas(32) double last[4];
  _mm256_storeu_pd(sums.t, t0);
  _mm256_storeu_pd(sums.t + 4, t1);
  _mm256_store_pd(last, t2);
  sums.t[8] = last[0], sums.t[9] = last[1];
  _mm256_storeu_pd(sums.m[0], m0);
  _mm256_storeu_pd(sums.m[1], m1);
  _mm256_storeu_pd(sums.m[2], m2);
  return sums.curvature(own);
}

VOXNORM_SMOOTHING_AVX_TARGET Vec3 FeatureSmoothing::lean_avx(const ShellRows& rows,
                                                             std::span<const Vec3> normals, std::size_t i,
                                                             double lean, const Vec3& smoothed,
                                                             RowCache* cache) const {
  alignas(32) double agreements[gather_capacity + 16];
  std::uint32_t index[gather_capacity + 16], cell[gather_capacity + 16];
  const std::size_t n = gather_ball<true>(rows, i, index, cell, cache);
  const Vec3& own = normals[i];
  const __m256d ox = _mm256_set1_pd(own[0]), oy = _mm256_set1_pd(own[1]), oz = _mm256_set1_pd(own[2]);
  for (std::size_t e = 0; e < n; e += 4)  // smooth_avx's agreements
    _mm256_store_pd(agreements + e, four_normals(normals.data(), index + e, ox, oy, oz).agreement);
  LeanSums sums;
  lean_sums_avx(terms_.data(), cell, index, agreements, estimates_.data(), n, cos_edge_, sums.s);
  return lean_off(smoothed, own, sums, lean);
}

#else

Vec3 FeatureSmoothing::lean_avx(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i,
                                double lean, const Vec3& smoothed, RowCache* cache) const {
  return lean_popcount(rows, normals, i, lean, smoothed, cache);
}

double FeatureSmoothing::curvature_avx(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i,
                                       RowCache* cache) const {
  return curvature_popcount(rows, normals, i, cache);
}

Vec3 FeatureSmoothing::smooth_avx(const ShellRows& rows, std::span<const Vec3> normals, std::size_t i,
                                  double share, FaceSums* face, RowCache* cache) const {
  return smooth_popcount(rows, normals, i, share, face, cache);
}

#endif

}  // namespace voxnorm::detail
