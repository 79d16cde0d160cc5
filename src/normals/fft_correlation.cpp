// FieldCorrelator on FFTW 3: real-to-complex transforms of the zero-padded grid, one set of plans
// per correlator (FFTW_ESTIMATE: planning is quick and does not touch the arrays).
#include "normals/fft_correlation.hpp"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <mutex>
#include <new>
#include <thread>

#include "common/memory.hpp"
#include "common/parallel.hpp"

namespace voxnorm::detail {
namespace {

// FFTW's planner (and plan destruction) is not thread-safe; executing a plan is.
std::mutex& planner_mutex() {
  static std::mutex m;
  return m;
}

constexpr int field_z_parts = 4;  // the field's z pass: parts of its y rows, run on the threads

// Every array on a 64-byte boundary at least (executing a plan on new arrays needs them aligned
// alike, to FFTW's SIMD width); large ones in huge blocks (common/memory.hpp: 2 MiB boundaries,
// transparent huge pages, kept for the next correlator): first touching fresh memory page by
// page can cost more than the transforms.

template <typename T>
AlignedArray<T> allocate(std::size_t count) {
  std::size_t bytes = sizeof(T) * std::max<std::size_t>(count, 1);
  // Huge blocks are on 2 MiB boundaries and kept for reuse (no page faults the next time).
  if (bytes >= huge_block_threshold)
    return AlignedArray<T>(static_cast<T*>(allocate_huge_block(bytes)), {bytes});
  bytes = (bytes + 63) / 64 * 64;
  void* p = std::aligned_alloc(64, bytes);
  if (!p) throw std::bad_alloc();
  return AlignedArray<T>(static_cast<T*>(p), {bytes});
}

fftw_complex* as_fftw(std::complex<double>* p) { return reinterpret_cast<fftw_complex*>(p); }

}  // namespace

void AlignedFree::operator()(void* p) const {
  if (bytes >= huge_block_threshold) {
    free_huge_block(p, bytes);
  } else {
    std::free(p);
  }
}

int smooth_size(int n) {
  for (int m = std::max(n, 1);; ++m) {
    int rest = m;
    for (int p : {2, 3, 5, 7})
      while (rest % p == 0) rest /= p;
    if (rest == 1) return m;
  }
}

std::array<int, 3> FieldCorrelator::padded_size(std::array<int, 3> n, std::array<int, 3> reach) {
  std::array<int, 3> size{};
  for (int a = 0; a < 3; ++a) size[a] = smooth_size(n[a] + reach[a]);
  while (size[0] % 2) size[0] = smooth_size(size[0] + 1);  // x, the real axis: even (FFTW's r2c is faster)
  return size;
}

namespace {
// How many Works (two arrays of 8 bytes a cell each) fit beside the field's spectrum (one such
// array) within 2 GB on the padded grid of `n` and `reach`; below 1, not even one.
double fitting_works(std::array<int, 3> n, std::array<int, 3> reach) {
  const auto L = FieldCorrelator::padded_size(n, reach);
  const double cells = double(L[0]) * L[1] * L[2];
  return std::floor((2e9 / (8 * cells) - 1) / 2);
}
}  // namespace

double FieldCorrelator::cost_ns(std::array<int, 3> n, std::array<int, 3> reach, double transforms) {
  if (fitting_works(n, reach) < 1) return std::numeric_limits<double>::infinity();
  const auto L = padded_size(n, reach);
  const double cells = double(L[0]) * L[1] * L[2];
  return transforms * cells * std::log2(std::max(cells, 2.0)) * 0.3 + 3e6;
}

unsigned FieldCorrelator::max_workers(std::array<int, 3> n, std::array<int, 3> reach) {
  const double fit = fitting_works(n, reach);
  return fit >= 64 ? 64u : std::max(1u, static_cast<unsigned>(fit));
}

// The 3-D transforms as passes of 1-D transforms, in place. Layout: a real row holds 2·Hx doubles
// (Hx = L_x/2 + 1), its spectrum Hx complex values; a z slab L_y rows, padded to `slab_` complex
// values so that every slab starts as aligned as the first (plans run on any slab). Forward: x
// and y per z slab, then z. Backward: y per slab (right after the product), then z only for the
// rows y < ny, then x for the grid's rows. The backward y and z passes are forward transforms of
// the conjugate (FFTW_ESTIMATE picks much slower backward plans for some sizes): then the x pass
// gives each row reversed, out(−x).
struct FieldCorrelator::Plans {
  fftw_plan field_x = nullptr;            // x rows y < ny of one slab
  fftw_plan kernel_x = nullptr;           // x rows of one slab
  fftw_plan forward_y = nullptr;          // y columns of one slab
  fftw_plan forward_z = nullptr;          // z columns, all
  fftw_plan grid_z = nullptr;             // z columns y < ny
  fftw_plan backward_x = nullptr;         // x rows y < ny, z < nz
  std::vector<fftw_plan> field_z;         // the field's z columns, in parts of its y rows
  std::array<fftw_plan, 3> even_lines{};  // per axis: even_batch lines of L_a reals, r2c (set_even)
  Plans() = default;
  Plans(const Plans&) = delete;
  Plans& operator=(const Plans&) = delete;
  ~Plans() {
    const std::lock_guard<std::mutex> lock(planner_mutex());
    for (fftw_plan p : {field_x, kernel_x, forward_y, forward_z, grid_z, backward_x})
      if (p) fftw_destroy_plan(p);
    for (fftw_plan p : field_z)
      if (p) fftw_destroy_plan(p);
    for (fftw_plan p : even_lines)
      if (p) fftw_destroy_plan(p);
  }
  bool complete() const {
    return field_x && kernel_x && forward_y && forward_z && grid_z && backward_x &&
           std::find(field_z.begin(), field_z.end(), nullptr) == field_z.end() &&
           std::find(even_lines.begin(), even_lines.end(), nullptr) == even_lines.end();
  }
};

FieldCorrelator::FieldCorrelator(std::array<int, 3> n, std::array<int, 3> reach,
                                 std::span<const double> field, unsigned threads)
    : size_(padded_size(n, reach)), reach_(reach), plans_(std::make_unique<Plans>()) {
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  const int Lx = size_[0], Ly = size_[1], Lz = size_[2], Hx = Lx / 2 + 1;
  row_ = 2 * static_cast<std::size_t>(Hx);
  slab_ = (static_cast<std::size_t>(Hx) * Ly + 3) / 4 * 4;
  spectrum_cells_ = slab_ * Lz;
  scale_ = 1.0 / (static_cast<double>(Lx) * Ly * Lz);
  field_spectrum_ = allocate<std::complex<double>>(spectrum_cells_);
  fftw_complex* c = as_fftw(field_spectrum_.get());
  double* r = reinterpret_cast<double*>(field_spectrum_.get());
  const int S = static_cast<int>(slab_);
  {
    const std::lock_guard<std::mutex> lock(planner_mutex());
    Plans& p = *plans_;
    const fftw_iodim x_length{Lx, 1, 1};
    const fftw_iodim field_rows{n[1], 2 * Hx, Hx}, kernel_rows{Ly, 2 * Hx, Hx};
    p.field_x = fftw_plan_guru_dft_r2c(1, &x_length, 1, &field_rows, r, c, FFTW_ESTIMATE);
    p.kernel_x = fftw_plan_guru_dft_r2c(1, &x_length, 1, &kernel_rows, r, c, FFTW_ESTIMATE);
    const fftw_iodim y_length{Ly, Hx, Hx}, y_loop{Hx, 1, 1};
    p.forward_y = fftw_plan_guru_dft(1, &y_length, 1, &y_loop, c, c, FFTW_FORWARD, FFTW_ESTIMATE);
    const fftw_iodim z_length{Lz, S, S};
    const fftw_iodim all_columns[2] = {{Hx, 1, 1}, {Ly, Hx, Hx}},
                     grid_columns[2] = {{Hx, 1, 1}, {n[1], Hx, Hx}};
    p.forward_z = fftw_plan_guru_dft(1, &z_length, 2, all_columns, c, c, FFTW_FORWARD, FFTW_ESTIMATE);
    p.grid_z = fftw_plan_guru_dft(1, &z_length, 2, grid_columns, c, c, FFTW_FORWARD, FFTW_ESTIMATE);
    const fftw_iodim out_rows[2] = {{n[1], Hx, 2 * Hx}, {n[2], S, 2 * S}};
    p.backward_x = fftw_plan_guru_dft_c2r(1, &x_length, 2, out_rows, c, r, FFTW_ESTIMATE);
    // set_even's lines, on arrays aligned as a Work's (FFTW_ESTIMATE does not touch them).
    const auto lines = allocate<double>(static_cast<std::size_t>(even_batch) * longest_axis());
    const auto spectra =
        allocate<std::complex<double>>(static_cast<std::size_t>(even_batch) * (longest_axis() / 2 + 1));
    for (int a = 0; a < 3; ++a) {
      const int L = size_[a];
      p.even_lines[a] = fftw_plan_many_dft_r2c(1, &L, even_batch, lines.get(), nullptr, 1, L,
                                               as_fftw(spectra.get()), nullptr, 1, L / 2 + 1, FFTW_ESTIMATE);
    }
    // As many parts whatever the thread count, so that the numbers do not depend on it.
    const int parts = std::min(Ly, field_z_parts);
    for (int part = 0; part < parts; ++part) {
      const int y0 = Ly * part / parts, y1 = Ly * (part + 1) / parts;
      const fftw_iodim part_columns[2] = {{Hx, 1, 1}, {y1 - y0, Hx, Hx}};
      fftw_complex* first = c + static_cast<std::size_t>(Hx) * y0;
      p.field_z.push_back(
          fftw_plan_guru_dft(1, &z_length, 2, part_columns, first, first, FFTW_FORWARD, FFTW_ESTIMATE));
    }
  }
  if (!plans_->complete()) throw std::bad_alloc();
  // The field's transform on the threads: x and y a slab at a time (its slabs z < nz, rows
  // y < ny; the rest stays zero), then z in parts of the y rows.
  parallel_for(static_cast<std::size_t>(Lz), threads, 4, [&](std::size_t begin, std::size_t end) {
    for (std::size_t z = begin; z < end; ++z) {
      std::memset(static_cast<void*>(c + slab_ * z), 0, sizeof(std::complex<double>) * slab_);
      if (z >= static_cast<std::size_t>(n[2])) continue;
      for (int y = 0; y < n[1]; ++y)
        std::copy_n(field.data() + static_cast<std::size_t>(n[0]) * (y + static_cast<std::size_t>(n[1]) * z),
                    n[0], r + row_ * y + 2 * slab_ * z);
      fftw_execute_dft_r2c(plans_->field_x, r + 2 * slab_ * z, c + slab_ * z);
      fftw_execute_dft(plans_->forward_y, c + slab_ * z, c + slab_ * z);
    }
  });
  parallel_for(plans_->field_z.size(), threads, 1, [&](std::size_t begin, std::size_t end) {
    for (std::size_t part = begin; part < end; ++part) fftw_execute(plans_->field_z[part]);
  });
}

FieldCorrelator::~FieldCorrelator() = default;

FieldCorrelator::Work::Work(const FieldCorrelator& correlator)
    : c_(correlator),
      product_(allocate<std::complex<double>>(correlator.spectrum_cells_)),
      output_(reinterpret_cast<const double*>(product_.get())),
      slab_used_(static_cast<std::size_t>(correlator.size_[2]), 0) {}

void FieldCorrelator::Work::set_even(const double* m) {
  set_symmetric({Parity::even, Parity::even, Parity::even}, m);
}

void FieldCorrelator::Work::set_symmetric(std::array<Parity, 3> parity, const double* m) {
  // k(d) = m(|d|)·Π_odd sgn d_a has the spectrum K̂(ω) = Π_a S_a(ω_a) applied to m: on an even
  // axis the cosine sum m(0) + 2·Σ_j m(j)·cos(2πjω/L), on an odd one −2i·Σ_j m(j)·sin(2πjω/L).
  // Both are functions of ω' = min(ω, L − ω) ≤ L/2 (the sine's sign flips past L/2), so they are
  // summed along each axis in turn over the octant alone (an eighth of the grid), as the real
  // part, or minus the imaginary part, of the r2c transform of each line's even or odd extension
  // to the period, a batch of lines at a time. (FFTW's own REDFT00 and RODFT00 do the same sums
  // without SIMD code, three times slower here.) Each pass reads what the one before wrote and
  // writes its lines whole; the extension's other cells stay zero (the transforms are out of
  // place and keep their input).
  const auto& L = c_.size_;
  const auto& R = c_.reach_;
  const std::array<std::size_t, 3> extent{static_cast<std::size_t>(L[0] / 2 + 1),
                                          static_cast<std::size_t>(L[1] / 2 + 1),
                                          static_cast<std::size_t>(L[2] / 2 + 1)};
  const std::array<std::size_t, 3> layout{1, extent[0], extent[0] * extent[1]};
  std::array<std::size_t, 3> current{static_cast<std::size_t>(R[0] + 1), static_cast<std::size_t>(R[1] + 1),
                                     static_cast<std::size_t>(R[2] + 1)};
  if (octant_.empty()) {
    octant_.resize(extent[0] * extent[1] * extent[2]);
    lines_ = allocate<double>(static_cast<std::size_t>(even_batch) * c_.longest_axis());
    line_spectra_ =
        allocate<std::complex<double>>(static_cast<std::size_t>(even_batch) * (c_.longest_axis() / 2 + 1));
  }
  double* v = octant_.data();
  for (std::size_t dz = 0; dz < current[2]; ++dz)
    for (std::size_t dy = 0; dy < current[1]; ++dy)
      std::copy_n(m + current[0] * (dy + current[1] * dz), current[0], v + layout[1] * dy + layout[2] * dz);
  for (int a = 0; a < 3; ++a) {
    const bool odd = parity[static_cast<std::size_t>(a)] == Parity::odd;
    const int b = a == 0 ? 1 : 0, c = a == 2 ? 1 : 2;  // the other two axes
    const std::size_t length = static_cast<std::size_t>(L[a]), count = current[a];
    const std::size_t lines = current[b] * current[c], step = layout[a];
    std::fill_n(lines_.get(), static_cast<std::size_t>(even_batch) * length, 0.0);
    for (std::size_t first = 0; first < lines; first += even_batch) {
      const std::size_t batch = std::min<std::size_t>(even_batch, lines - first);
      auto line_start = [&](std::size_t i) {
        return v + layout[static_cast<std::size_t>(b)] * (i % current[static_cast<std::size_t>(b)]) +
               layout[static_cast<std::size_t>(c)] * (i / current[static_cast<std::size_t>(b)]);
      };
      for (std::size_t t = 0; t < batch; ++t) {
        const double* in = line_start(first + t);
        double* line = lines_.get() + t * length;
        line[0] = odd ? 0.0 : in[0];  // sgn 0 = 0
        for (std::size_t j = 1; j < count; ++j) {
          const double value = in[j * step];
          line[j] = value;
          line[length - j] = odd ? -value : value;
        }
      }
      fftw_execute_dft_r2c(c_.plans_->even_lines[static_cast<std::size_t>(a)], lines_.get(),
                           as_fftw(line_spectra_.get()));
      for (std::size_t t = 0; t < batch; ++t) {
        double* out = line_start(first + t);
        const std::complex<double>* spectrum = line_spectra_.get() + t * (length / 2 + 1);
        if (odd) {
          for (std::size_t k = 0; k < extent[a]; ++k) out[k * step] = -spectrum[k].imag();
          out[0] = 0;                                         // sin 0
          if (length % 2 == 0) out[(length / 2) * step] = 0;  // sin πj
        } else {
          for (std::size_t k = 0; k < extent[a]; ++k) out[k * step] = spectrum[k].real();
        }
      }
    }
    current[a] = extent[a];
  }
  // The spectrum is that of the stored (mirrored) kernel k(−d): conj(K̂) = i^(odd axes)·(signs)·R,
  // with R the octant's sums. correlate() reads it from the octant (expand() writes it out).
  int odd_axes = 0;
  for (Parity p : parity) odd_axes += p == Parity::odd;
  symmetric_ = true;
  parity_ = parity;
  part_ = odd_axes % 2;                 // 0: real, 1: imaginary
  phase_ = odd_axes >= 2 ? -1.0 : 1.0;  // i^k: 1, i, −1, −i
}

void FieldCorrelator::Work::ensure_kernel() {
  if (!kernel_) kernel_ = allocate<std::complex<double>>(c_.spectrum_cells_);
}

double FieldCorrelator::Work::symmetric_sign(int y, int z) const {
  const auto& L = c_.size_;
  const double sz = parity_[2] == Parity::odd && z > L[2] - z ? -1.0 : 1.0;
  return phase_ * sz * (parity_[1] == Parity::odd && y > L[1] - y ? -1.0 : 1.0);
}

const double* FieldCorrelator::Work::symmetric_row(int y, int z) const {
  const auto& L = c_.size_;
  const std::size_t e0 = static_cast<std::size_t>(L[0] / 2 + 1), e1 = static_cast<std::size_t>(L[1] / 2 + 1);
  const std::size_t wy = static_cast<std::size_t>(std::min(y, L[1] - y)),
                    wz = static_cast<std::size_t>(std::min(z, L[2] - z));
  return octant_.data() + e0 * (wy + e1 * wz);
}

void FieldCorrelator::Work::expand() {
  ensure_kernel();
  const auto& L = c_.size_;
  const std::size_t extent0 = static_cast<std::size_t>(L[0] / 2 + 1);
  double* spectrum = reinterpret_cast<double*>(kernel_.get());
  for (int z = 0; z < L[2]; ++z)
    for (int y = 0; y < L[1]; ++y) {
      const double sign = symmetric_sign(y, z);
      const double* from = symmetric_row(y, z);
      double* row = spectrum + c_.row_ * y + 2 * c_.slab_ * z;
      for (std::size_t x = 0; x < extent0; ++x) {
        row[2 * x + part_] = sign * from[x];
        row[2 * x + 1 - part_] = 0;
      }
    }
  symmetric_ = false;
}

void FieldCorrelator::Work::clear() {
  ensure_kernel();
  symmetric_ = false;
  std::memset(static_cast<void*>(kernel_.get()), 0, sizeof(std::complex<double>) * c_.spectrum_cells_);
  std::fill(slab_used_.begin(), slab_used_.end(), 0);
}

void FieldCorrelator::Work::set_row(int dy, int dz, const double* m, int count, double negative,
                                    double positive) {
  // Stored mirrored, at −d (mod L): the convolution of the field with the stored array is the
  // correlation with k.
  const auto& L = c_.size_;
  ensure_kernel();
  symmetric_ = false;
  const int iy = dy > 0 ? L[1] - dy : -dy, iz = dz > 0 ? L[2] - dz : -dz;
  double* row = reinterpret_cast<double*>(kernel_.get()) + c_.row_ * iy + 2 * c_.slab_ * iz;
  slab_used_[static_cast<std::size_t>(iz)] = 1;
  if (negative != 0)
    for (int t = 0; t < count; ++t) row[t] = negative * m[t];  // dx = −t
  if (positive != 0)
    for (int t = 1; t < count; ++t) row[L[0] - t] = positive * m[t];  // dx = t
}

void FieldCorrelator::Work::transform() {
  ensure_kernel();
  symmetric_ = false;
  fftw_complex* k = as_fftw(kernel_.get());
  double* r = reinterpret_cast<double*>(kernel_.get());
  for (std::size_t z = 0; z < slab_used_.size(); ++z) {
    if (!slab_used_[z]) continue;  // zero, and its transform too
    fftw_execute_dft_r2c(c_.plans_->kernel_x, r + 2 * c_.slab_ * z, k + c_.slab_ * z);
    fftw_execute_dft(c_.plans_->forward_y, k + c_.slab_ * z, k + c_.slab_ * z);
  }
  fftw_execute_dft(c_.plans_->forward_z, k, k);
}

void FieldCorrelator::Work::correlate(const Image& image) {
  // G = p·Re k̂ + i q·Im k̂ (+ the same of k̂(Rω) with u, v); the product's conjugate conj(F·G)
  // written out by hand (std::complex's operator* checks for NaNs, which is slow), a slab at a
  // time, each slab's y columns transformed while it is in cache.
  const int Hx = c_.size_[0] / 2 + 1, Ly = c_.size_[1], Lz = c_.size_[2];
  const double p = image.direct + image.direct_conj, q = image.direct - image.direct_conj;
  const bool reflected = image.reflect == 1 || image.reflect == 2;
  const double u = reflected ? image.reflected + image.reflected_conj : 0;
  const double v = reflected ? image.reflected - image.reflected_conj : 0;
  if (symmetric_ && reflected) expand();  // k̂(Rω) read from the written-out spectrum
  const double* f = reinterpret_cast<const double*>(c_.field_spectrum_.get());
  const double* k = reinterpret_cast<const double*>(kernel_.get());
  double* out = reinterpret_cast<double*>(product_.get());
  fftw_complex* w = as_fftw(product_.get());
  for (int z = 0; z < Lz; ++z) {
    for (int y = 0; y < Ly; ++y) {
      const std::size_t row = c_.row_ * y + 2 * c_.slab_ * z;
      const double* fr = f + row;
      double* pr = out + row;
      if (symmetric_) {  // k̂ = sign·R on one part, 0 on the other
        const double sign = symmetric_sign(y, z);
        const double* from = symmetric_row(y, z);
        if (part_ == 0) {
          for (int x = 0; x < Hx; ++x) {
            const double gr = p * (sign * from[x]);
            pr[2 * x] = fr[2 * x] * gr;
            pr[2 * x + 1] = -(fr[2 * x + 1] * gr);
          }
        } else {
          for (int x = 0; x < Hx; ++x) {
            const double gi = q * (sign * from[x]);
            pr[2 * x] = -(fr[2 * x + 1] * gi);
            pr[2 * x + 1] = -(fr[2 * x] * gi);
          }
        }
        continue;
      }
      const double* kr = k + row;  // kernel_ is there: not a set_symmetric kernel
      if (reflected) {
        const int ry = image.reflect == 1 ? (Ly - y) % Ly : y, rz = image.reflect == 2 ? (Lz - z) % Lz : z;
        const double* kq = k + c_.row_ * ry + 2 * c_.slab_ * rz;
        for (int x = 0; x < Hx; ++x) {
          const double a = fr[2 * x], b = fr[2 * x + 1];
          const double gr = p * kr[2 * x] + u * kq[2 * x], gi = q * kr[2 * x + 1] + v * kq[2 * x + 1];
          pr[2 * x] = a * gr - b * gi;
          pr[2 * x + 1] = -(a * gi + b * gr);
        }
      } else {
        for (int x = 0; x < Hx; ++x) {
          const double a = fr[2 * x], b = fr[2 * x + 1];
          const double gr = p * kr[2 * x], gi = q * kr[2 * x + 1];
          pr[2 * x] = a * gr - b * gi;
          pr[2 * x + 1] = -(a * gi + b * gr);
        }
      }
    }
    fftw_execute_dft(c_.plans_->forward_y, w + c_.slab_ * z, w + c_.slab_ * z);
  }
  fftw_execute_dft(c_.plans_->grid_z, w, w);
  fftw_execute_dft_c2r(c_.plans_->backward_x, w, reinterpret_cast<double*>(product_.get()));
}

}  // namespace voxnorm::detail
