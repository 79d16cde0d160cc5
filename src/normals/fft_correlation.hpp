// Correlation of a whole grid field with kernels of bounded support, by FFT (FFTW 3, double
// precision): the tangent method's summation whose cost does not grow with the radius. Built
// only with VOXNORM_WITH_FFTW (the library defines VOXNORM_HAVE_FFTW then).
#pragma once

#include <algorithm>
#include <array>
#include <complex>
#include <cstddef>
#include <memory>
#include <span>
#include <vector>

#include "common/memory.hpp"

namespace voxnorm::detail {

// Frees the correlator's arrays: from huge blocks (common/memory.hpp) from huge_block_threshold
// bytes on, else from std::aligned_alloc.
struct AlignedFree {
  std::size_t bytes = 0;
  void operator()(void* p) const;
};
template <typename T>
using AlignedArray = std::unique_ptr<T[], AlignedFree>;

// The smallest L ≥ n whose prime factors are all 2, 3, 5 or 7 (sizes FFTW transforms fastest).
int smooth_size(int n);

// out(c) = Σ_p field(p) · k(p − c) for every cell c of an n[0] × n[1] × n[2] grid (x fastest),
// for kernels k supported on |d_a| ≤ reach[a]. Each axis is zero-padded to L_a ≥ n_a + reach_a
// (smooth_size; even for x), so the circular convolution of the transforms equals the linear one on the grid.
// The 3-D transforms run axis by axis, in place, skipping the rows that are zero (the field's padding, a
// kernel's empty slabs) or not needed (outputs outside the grid), and x and y one z slab at a time while the
// slab is in cache.
class FieldCorrelator {
 public:
  // The field's transform runs on `threads` (0: all cores).
  FieldCorrelator(std::array<int, 3> n, std::array<int, 3> reach, std::span<const double> field,
                  unsigned threads = 1);
  ~FieldCorrelator();  // destroys the plans (under the planner's lock)
  FieldCorrelator(const FieldCorrelator&) = delete;
  FieldCorrelator& operator=(const FieldCorrelator&) = delete;

  static std::array<int, 3> padded_size(std::array<int, 3> n, std::array<int, 3> reach);
  // Estimated cost on one core, in nanoseconds, of `transforms` transform-sized passes over the
  // padded grid (0.3 ns per N·log2(N), N its cells, measured on this machine with `tangent` on
  // ta_omcv and vengi_cc, r = 3.54 to 100), plus 3 ms of planning and allocation; infinite when
  // the field's spectrum and one Work's two arrays (8 bytes a cell each) would take 2 GB or more.
  // Not a function of the thread count: the summation a method chooses must not be, since the
  // ways of summing differ in rounding and the normals must not depend on the threads.
  static double cost_ns(std::array<int, 3> n, std::array<int, 3> reach, double transforms);
  // How many Works fit beside the field's spectrum within those 2 GB (at least 1): the most
  // threads may run correlations at once.
  static unsigned max_workers(std::array<int, 3> n, std::array<int, 3> reach);
  std::array<int, 3> padded() const { return size_; }

  // A kernel's spectrum k̂ and the correlations with its images. Each thread has its own Work
  // (the plans may run on several threads at once, on different arrays); a kernel gives the same
  // bytes whichever thread transforms it.
  class Work {
   public:
    explicit Work(const FieldCorrelator& correlator);
    Work(const Work&) = delete;
    Work& operator=(const Work&) = delete;

    void clear();  // k = 0
    // One row of k, from magnitudes m[0..count): k(dx, dy, dz) = negative · m[−dx] for
    // −count < dx ≤ 0 and positive · m[dx] for 0 < dx < count (count ≤ reach_x + 1).
    void set_row(int dy, int dz, const double* m, int count, double negative, double positive);
    void transform();  // k̂, after the rows are set
    // k̂ for a kernel of one parity on every axis, k(d) = m(|d_x|, |d_y|, |d_z|)·Π sgn(d_a) over
    // the odd axes, without clear(), set_row() and transform(): m on the octant d ≥ 0,
    // (reach_x + 1)·(reach_y + 1)·(reach_z + 1) values, x fastest (on an odd axis d = 0 is not
    // read: sgn 0 = 0). A fraction of transform()'s cost. set_even: all axes even.
    enum class Parity : unsigned char { even, odd };
    void set_symmetric(std::array<Parity, 3> parity, const double* m);
    void set_even(const double* m);

    // The kernel correlated: k' with spectrum direct·k̂(ω) + direct_conj·conj(k̂(ω)) +
    // reflected·k̂(Rω) + reflected_conj·conj(k̂(Rω)), R the reflection of axis `reflect` (1 = y or
    // 2 = z; 0 or −1: no reflected terms). Since k is real, conj(k̂) is the spectrum of the
    // mirrored kernel k(−d), and k̂(Rω) that of k(R d).
    struct Image {
      double direct = 1, direct_conj = 0, reflected = 0, reflected_conj = 0;
      int reflect = -1;
    };
    // Computes out for an image of the transformed kernel; read it with at() until the next
    // correlate() or clear().
    void correlate(const Image& image);
    double at(int x, int y, int z) const {  // the rows come out reversed (see correlate)
      const std::size_t rx = x == 0 ? 0 : static_cast<std::size_t>(c_.size_[0] - x);
      return output_[rx + c_.row_ * y + 2 * c_.slab_ * z] * c_.scale_;
    }

   private:
    void ensure_kernel();  // kernel_ allocated
    void expand();         // set_symmetric's spectrum written out to kernel_
    double symmetric_sign(int y, int z) const;
    const double* symmetric_row(int y, int z) const;  // the octant's row for spectrum row (y, z)
    const FieldCorrelator& c_;
    // Each a real array and, in place, its spectrum; kernel_ allocated when first needed (a
    // set_symmetric kernel is read from its octant).
    AlignedArray<std::complex<double>> kernel_, product_;
    bool symmetric_ = false;  // the kernel is set_symmetric's, in octant_
    std::array<Parity, 3> parity_{};
    int part_ = 0;      // its spectrum's non-zero part: 0 real, 1 imaginary
    double phase_ = 1;  // and sign
    const double* output_;
    std::vector<char> slab_used_;  // z slabs of the kernel with a row set
    HugeVector<double> octant_;    // set_symmetric's spectrum on the octant, and its lines:
    AlignedArray<double> lines_;
    AlignedArray<std::complex<double>> line_spectra_;
  };

 private:
  static constexpr int even_batch = 32;  // lines set_symmetric transforms at once
  int longest_axis() const { return std::max({size_[0], size_[1], size_[2]}); }
  std::array<int, 3> size_, reach_;
  std::size_t row_ = 0;   // doubles per real row, 2·Hx (Hx = L_x/2 + 1 complex values)
  std::size_t slab_ = 0;  // complex values per z slab: Hx·L_y, rounded up to 64 bytes
  std::size_t spectrum_cells_ = 0;
  double scale_ = 1;  // FFTW's transforms are unnormalised
  AlignedArray<std::complex<double>> field_spectrum_;
  struct Plans;
  std::unique_ptr<Plans> plans_;
};

}  // namespace voxnorm::detail
