// Smoothly weighted moments of the solid cells around a voxel, summed directly from the
// occupancy bits: what `default`'s scales and `gaussian` read. The weight is separable,
// w(d) = b(dx)·b(dy)·b(dz), with b tabulated per scale.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <span>
#include <vector>

#include "estimators.hpp"
#include "occupancy_bits.hpp"

namespace voxnorm::detail {

// Σ w·1, Σ w·d and Σ w·d·dᵀ (xx, yy, zz, xy, xz, yz) over the solid cells, d = p − c.
struct LocalMoments {
  double mass = 0;
  Vec3 first{0, 0, 0};
  std::array<double, 6> second{};

  // Adds a row at offset (dy, dz) with weight w whose x-sums are s_k = Σ b(dx)·inside·dxᵏ.
  void add_row(double w, int dy, int dz, double s0, double s1, double s2) {
    mass += w * s0;
    first[0] += w * s1, first[1] += w * dy * s0, first[2] += w * dz * s0;
    second[0] += w * s2, second[1] += w * dy * dy * s0, second[2] += w * dz * dz * s0;
    second[3] += w * dy * s1, second[4] += w * dz * s1, second[5] += w * dy * dz * s0;
  }
};

// The moments of up to three scales at (x, y, z), summed directly in one walk over the largest
// one's neighbourhood. The weight is separable: along each row (fixed dy, dz) the sums
// Σ b_k(dx)·inside·dxᵏ (k ≤ 2) of every scale come together from one table per 8 cells of the
// row's occupancy (a row costs a load and a lookup or two, whatever the count); the rows of one
// dz are summed with their dy factors, then each dz is folded in with its own.
class DirectSums {
 public:
  static constexpr std::size_t max_scales = 3;
  // The largest reach the tables handle: the neighbourhood row fits one OccupancyBits window.
  static constexpr int max_reach = (OccupancyBits::window_cells - 1) / 2;

  // One scale's weight b(d), tabulated over [−reach, reach].
  struct Scale {
    int reach;
    const std::vector<double>* weights;
  };

  DirectSums(const OccupancyBits& bits, const Surface& surface, std::span<const Scale> scales)
      : bits_(bits), surface_(surface), count_(scales.size()) {
    for (std::size_t k = 0; k < count_; ++k) {
      reach_[k] = scales[k].reach;
      reach_max_ = std::max(reach_max_, reach_[k]);
    }
    usable_ = count_ > 0 && count_ <= max_scales && reach_max_ <= max_reach;
    if (!usable_) return;
    auto weight = [&](std::size_t k, int d) {
      return (*scales[k].weights)[static_cast<std::size_t>(d + scales[k].reach)];
    };
    const int side = 2 * reach_max_ + 1;
    for (std::size_t k = 0; k < count_; ++k)
      for (int d = -reach_max_; d <= reach_max_; ++d)
        weight_[k].push_back(std::abs(d) <= reach_[k] ? weight(k, d) : 0.0);
    // Scales side by side in lanes (count 3: 4 lanes, the last 0), so that a row's work is a
    // few operations on short vectors: per table entry s0, s1, s2 of every lane; per dy the
    // weights w, w·dy, w·dy² of every lane.
    lanes_ = count_ == 3 ? 4 : count_;
    tables_ = static_cast<std::size_t>((side + 7) / 8);
    const std::size_t stride = 3 * lanes_;
    table_.assign(tables_ * 256 * stride, 0.0);
    for (std::size_t c = 0; c < tables_; ++c)
      for (int bits_set = 0; bits_set < 256; ++bits_set) {
        double* e = table_.data() + (c * 256 + static_cast<std::size_t>(bits_set)) * stride;
        for (std::size_t k = 0; k < count_; ++k)
          for (int i = 0; i < 8; ++i) {
            const int dx = static_cast<int>(8 * c) + i - reach_max_;
            if (!(bits_set >> i & 1) || std::abs(dx) > reach_[k]) continue;
            const double w = weight(k, dx);
            e[k] += w, e[lanes_ + k] += w * dx, e[2 * lanes_ + k] += w * dx * dx;
          }
      }
    row_weights_.assign(static_cast<std::size_t>(side) * stride, 0.0);
    for (int d = -reach_max_; d <= reach_max_; ++d) {
      double* r = row_weights_.data() + static_cast<std::size_t>(d + reach_max_) * stride;
      for (std::size_t k = 0; k < count_; ++k) {
        const double w = weight_[k][static_cast<std::size_t>(d + reach_max_)], wd = w * d;
        r[k] = w, r[lanes_ + k] = wd, r[2 * lanes_ + k] = wd * d;
      }
    }
  }

  // False beyond max_reach or max_scales: sum() must not be called then.
  bool usable() const { return usable_; }
  // Tables a row reads: the cost of a row (MomentScale's cost model).
  std::size_t tables() const { return tables_; }

  // The moments of the first scale at (x, y, z) (made for sums of a single scale).
  LocalMoments sum_one(int x, int y, int z) const {
    std::array<LocalMoments, max_scales> m;
    sum(x, y, z, m);
    return m[0];
  }
  // The mass and first moment of the first scale at (x, y, z); the second moments are left 0
  // for a single scale's sums (and summed anyway for several).
  LocalMoments first_one(int x, int y, int z) const {
    if (count_ != 1) return sum_one(x, y, z);
    LocalMoments m;
    if (tables_ == 2) {
      sum_scales<1, double, 1, 2, false>(x, y, z, &m);
    } else {
      sum_scales<1, double, 1, 0, false>(x, y, z, &m);
    }
    return m;
  }
  // The moments of every scale at (x, y, z), out[0 .. scales).
  void sum(int x, int y, int z, std::array<LocalMoments, max_scales>& out) const { sum(x, y, z, out.data()); }
  // The same for the voxels (x, y, zs[i]) of one column, zs ascending: out[i · scales + k]. Each
  // plane of the column's neighbourhood is summed once for all of them; the numbers are those
  // of sum().
  void sum_column(int x, int y, std::span<const int> zs, LocalMoments* out) const {
    switch (count_) {
      case 1:
        return tables_ == 2 ? column<1, double, 1, 2>(x, y, zs, out) : column<1, double, 1, 0>(x, y, zs, out);
      case 2:
        return tables_ == 2 ? column<2, Double2, 2, 2>(x, y, zs, out)
                            : column<2, Double2, 2, 0>(x, y, zs, out);
      default:
        if (avx_) return tables_ == 2 ? column_avx<2>(x, y, zs, out) : column_avx<0>(x, y, zs, out);
        return tables_ == 2 ? column<3, Double2, 2, 2>(x, y, zs, out)
                            : column<3, Double2, 2, 0>(x, y, zs, out);
    }
  }
  // Whether the processor runs AVX (x86-64; glibc's record of it) and the three-scale column
  // sums take its four-double vectors (direct_sums_avx.cpp).
  static bool avx_available();
  // Whether sum_column uses that path (by default where available; the tests turn it off).
  void use_avx(bool on) { avx_ = on && avx_available(); }

 private:
  void sum(int x, int y, int z, LocalMoments* out) const {
    switch (count_) {
      case 1:
        return sum_one_scale(x, y, z, out);
      case 2:
        return sum_two_scales(x, y, z, out);
      default:
        return sum_three_scales(x, y, z, out);
    }
  }

  // Two doubles (a GCC and Clang vector extension; SSE2 registers on x86-64): the scales'
  // lanes side by side, two at a time.
  typedef double Double2 __attribute__((vector_size(16)));
  // sum_column_scales<3, Double2, 2, T> with the three scales' four lanes in one AVX vector
  // (direct_sums_avx.cpp): the same operations in the same order, without fused multiply-adds,
  // so the same numbers.
#if defined(__x86_64__) || defined(__i386__)
#define VOXNORM_AVX_TARGET __attribute__((target("avx")))
#else
#define VOXNORM_AVX_TARGET
#endif
  template <std::size_t T>
  VOXNORM_AVX_TARGET void column_avx(int x, int y, std::span<const int> zs, LocalMoments* out) const;
  template <std::size_t T>
  VOXNORM_AVX_TARGET void plane_avx(int x, int y, int pz, double* partial) const;

  // N scales side by side in L lanes, NV vectors of type V (W doubles each, or plain doubles for
  // W = 1).
  template <std::size_t N, typename V, std::size_t W>
  struct Lanes {
    static constexpr std::size_t L = N == 3 ? 4 : N;  // lanes_
    static constexpr std::size_t NV = (L + W - 1) / W;
    static_assert(NV * W == L);
    // Per lane (scale), over one plane dz of the neighbourhood: Σ_dy wy·(s0, s1, s2), wy·dy·(s0, s1),
    // wy·dy²·s0.
    struct Plane {
      V partial[6][NV];
    };
  };

  // One plane z + dz (= pz) of the neighbourhood of (x, y, ·): its rows summed with their dy
  // factors. It depends on x, y and pz only, so the voxels of one column share it.
  template <std::size_t N, typename V, std::size_t W, std::size_t T, bool Second>
  [[gnu::always_inline]] inline void plane_sums(int x, int y, int pz,
                                                typename Lanes<N, V, W>::Plane& plane) const {
    using Ln = Lanes<N, V, W>;
    constexpr std::size_t Q = Second ? 3 : 2;  // the powers of dx a row's sums need
    constexpr std::size_t L = Ln::L, NV = Ln::NV;
    auto add = [](V& v, const double* p) {  // v += p[0 .. W)
      V t;
      std::memcpy(&t, p, sizeof t);
      v += t;
    };
    const int reach = reach_max_;
    const std::uint64_t row_mask = (std::uint64_t{1} << (2 * reach + 1)) - 1;
    auto& partial = plane.partial;
    for (auto& row : partial)
      for (auto& v : row) v = V{};
    for (int dy = std::max(-reach, -y); dy <= std::min(reach, surface_.ny() - 1 - y); ++dy) {
      const std::uint64_t row = bits_.window(x - reach, y + dy, pz) & row_mask;
      if (!row) continue;
      V sums[3][NV] = {};  // Σ b(dx)·inside·dxᵏ, k = 0, 1, 2, of every lane
      for (std::size_t c = 0; c < (T ? T : tables_); ++c) {
        const double* e = table_.data() + (c * 256 + ((row >> (8 * c)) & 0xFF)) * (3 * L);
        for (std::size_t q = 0; q < Q; ++q)
          for (std::size_t v = 0; v < NV; ++v) add(sums[q][v], e + q * L + v * W);
      }
      const double* row_weight = row_weights_.data() + static_cast<std::size_t>(dy + reach) * (3 * L);
      for (std::size_t v = 0; v < NV; ++v) {
        V w[3] = {};  // w, w·dy, w·dy²
        for (std::size_t q = 0; q < Q; ++q) add(w[q], row_weight + q * L + v * W);
        partial[0][v] += w[0] * sums[0][v], partial[1][v] += w[0] * sums[1][v];
        partial[3][v] += w[1] * sums[0][v];
        if constexpr (Second) {
          partial[2][v] += w[0] * sums[2][v];
          partial[4][v] += w[1] * sums[1][v], partial[5][v] += w[2] * sums[0][v];
        }
      }
    }
  }

  // The moments of every scale while they are summed: in lanes like the planes' partial sums
  // (mass, first[3], second[6]).
  template <std::size_t N, typename V, std::size_t W>
  struct Folded {
    V m[10][Lanes<N, V, W>::NV];
  };

  // Folds plane dz into the moments of every scale, all lanes at once. The weights w, w·dz,
  // w·dz² are those of the rows (row_weights_); a lane past its scale's reach has w = 0 and adds
  // zeros, which leave a sum as it is: each lane's numbers are a scalar fold's.
  template <std::size_t N, typename V, std::size_t W, bool Second>
  [[gnu::always_inline]] inline void fold_plane(int dz, const typename Lanes<N, V, W>::Plane& plane,
                                                Folded<N, V, W>& f) const {
    using Ln = Lanes<N, V, W>;
    constexpr std::size_t L = Ln::L, NV = Ln::NV;
    const double* rw = row_weights_.data() + static_cast<std::size_t>(dz + reach_max_) * (3 * L);
    const auto& p = plane.partial;
    for (std::size_t v = 0; v < NV; ++v) {
      V w, wd, wdd;
      std::memcpy(&w, rw + v * W, sizeof w);
      std::memcpy(&wd, rw + L + v * W, sizeof wd);
      std::memcpy(&wdd, rw + 2 * L + v * W, sizeof wdd);
      f.m[0][v] += w * p[0][v];
      f.m[1][v] += w * p[1][v], f.m[2][v] += w * p[3][v], f.m[3][v] += wd * p[0][v];
      if constexpr (!Second) continue;
      f.m[4][v] += w * p[2][v], f.m[5][v] += w * p[5][v], f.m[6][v] += wdd * p[0][v];
      f.m[7][v] += w * p[4][v], f.m[8][v] += wd * p[1][v], f.m[9][v] += wd * p[3][v];
    }
  }

  // The folded lanes into the moments of each scale.
  template <std::size_t N, typename V, std::size_t W>
  static void unfold(const Folded<N, V, W>& f, LocalMoments* out) {
    for (std::size_t k = 0; k < N; ++k) {
      double m[10];
      for (std::size_t j = 0; j < 10; ++j) {
        if constexpr (W == 1) {
          m[j] = f.m[j][k];
        } else {
          m[j] = f.m[j][k / W][k % W];
        }
      }
      LocalMoments& o = out[k];
      o.mass = m[0];
      o.first = {m[1], m[2], m[3]};
      for (std::size_t j = 0; j < 6; ++j) o.second[j] = m[4 + j];
    }
  }

  // sum() for N scales (the count fixed at compile time), the lanes of the rows' work in vectors
  // of type V (W doubles each, or plain doubles for W = 1). Every lane does the same operations in
  // the same order as a sum of its scale alone would: the vectors change no result.
  // T: the tables a row reads, when fixed at compile time (0: tables_). Without Second, only the
  // mass and the first moment are summed (the second moments stay 0).
  template <std::size_t N, typename V, std::size_t W, std::size_t T, bool Second = true>
  [[gnu::always_inline]] inline void sum_scales(int x, int y, int z, LocalMoments* out) const {
    const int reach = reach_max_;
    Folded<N, V, W> f{};
    typename Lanes<N, V, W>::Plane plane;
    for (int dz = std::max(-reach, -z); dz <= std::min(reach, surface_.nz() - 1 - z); ++dz) {
      plane_sums<N, V, W, T, Second>(x, y, z + dz, plane);
      fold_plane<N, V, W, Second>(dz, plane, f);
    }
    unfold(f, out);
  }

  // sum_scales for the voxels (x, y, zs[i]) of one column (zs ascending): each plane of the
  // column is summed once and folded into every voxel within reach of it, in the same order as
  // sum_scales would (the same numbers). `planes`: working memory.
  template <std::size_t N, typename V, std::size_t W, std::size_t T>
  [[gnu::always_inline]] inline void sum_column_scales(
      int x, int y, std::span<const int> zs, LocalMoments* out,
      std::vector<typename Lanes<N, V, W>::Plane>& planes) const {
    if (zs.empty()) return;
    const int reach = reach_max_;
    const int z0 = std::max(0, zs.front() - reach), z1 = std::min(surface_.nz() - 1, zs.back() + reach);
    planes.resize(static_cast<std::size_t>(z1 - z0 + 1));
    // Only the planes some voxel reaches (a column can have gaps wider than the reach).
    std::size_t next = 0;
    for (int pz = z0; pz <= z1; ++pz) {
      while (next < zs.size() && zs[next] + reach < pz) ++next;
      if (next < zs.size() && zs[next] - reach <= pz)
        plane_sums<N, V, W, T, true>(x, y, pz, planes[static_cast<std::size_t>(pz - z0)]);
    }
    for (std::size_t i = 0; i < zs.size(); ++i) {
      const int z = zs[i];
      Folded<N, V, W> f{};
      for (int dz = std::max(-reach, -z); dz <= std::min(reach, surface_.nz() - 1 - z); ++dz)
        fold_plane<N, V, W, true>(dz, planes[static_cast<std::size_t>(z + dz - z0)], f);
      unfold(f, out + i * N);
    }
  }

  template <std::size_t N, typename V, std::size_t W, std::size_t T>
  void column(int x, int y, std::span<const int> zs, LocalMoments* out) const {
    thread_local std::vector<typename Lanes<N, V, W>::Plane> planes;  // working memory, per thread
    sum_column_scales<N, V, W, T>(x, y, zs, out, planes);
  }

  // Most reaches (up to 7: σ up to about 3 for `default`) read two tables a row.
  void sum_one_scale(int x, int y, int z, LocalMoments* out) const {
    if (tables_ == 2) return sum_scales<1, double, 1, 2>(x, y, z, out);
    sum_scales<1, double, 1, 0>(x, y, z, out);
  }
  void sum_two_scales(int x, int y, int z, LocalMoments* out) const {
    if (tables_ == 2) return sum_scales<2, Double2, 2, 2>(x, y, z, out);
    sum_scales<2, Double2, 2, 0>(x, y, z, out);
  }
  void sum_three_scales(int x, int y, int z, LocalMoments* out) const {
    if (tables_ == 2) return sum_scales<3, Double2, 2, 2>(x, y, z, out);
    sum_scales<3, Double2, 2, 0>(x, y, z, out);
  }

  const OccupancyBits& bits_;
  const Surface& surface_;
  std::size_t count_;
  int reach_[max_scales] = {};
  int reach_max_ = 0;
  bool usable_ = false;
  bool avx_ = avx_available();
  std::vector<double> weight_[max_scales];  // b_k(d) for d in [−reach_max, reach_max], 0 past its reach
  std::size_t lanes_ = 0;                   // scales side by side, padded (see the constructor)
  std::size_t tables_ = 0;                  // per 8 cells of a row
  std::vector<double> table_;               // per table and byte of occupancy: s0, s1, s2, each of every lane
  std::vector<double> row_weights_;  // per dy in [−reach_max, reach_max]: w, w·dy, w·dy², each of every lane
};

}  // namespace voxnorm::detail
