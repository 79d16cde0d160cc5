// Estimating a unit outward normal per surface voxel, and writing them into a section as table
// indices. Each method lives in its own file under src/normals/.
#pragma once

#include <array>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "voxnorm/model.hpp"
#include "voxnorm/normal_table.hpp"
#include "voxnorm/surface.hpp"

namespace voxnorm {

enum class NormalMethod {
  best,        // "default": the most accurate (Gaussian first moment, covariance on thin parts)
  tangent,     // the paper's tangent-plane heuristic (Voxel Section Editor III), faithful
  neighbors,   // sum of the 26 neighbour offsets (vengi): a baseline
  cubed,       // VXLSE's "Cubed": kernel sum over solid cells, per-axis normalised
  gaussian,    // gradient of the Gaussian-smoothed occupancy
  covariance,  // integral-invariant covariance of ball ∩ solid, smallest eigenvector
  pca,         // plane fitted to nearby surface voxel centres
};

std::optional<NormalMethod> parse_normal_method(std::string_view name);
const char* normal_method_name(NormalMethod method);
// All methods, in the order --help and the evaluation list them.
std::span<const NormalMethod> all_normal_methods();

// How a method sums over its neighbourhoods; every way gives the same normals (to float
// rounding), only the cost differs. `direct`: per voxel over its whole neighbourhood (cost grows
// as r³, bounded by the grid). `default` also has `rows` (every grid row smoothed once, the rows
// of each neighbourhood folded: grows as r², bounded by the grid) and `grid` (the moments of the
// whole grid with running sums: independent of r); `gaussian` has `grid` too (its separable sums
// for the whole grid in three passes of one-dimensional sums: bounded by the grid, not by r, and
// in any build). `tangent`, `cubed`, `gaussian`, `covariance`
// and `pca` also have `fft` (their sums for the whole grid as FFT convolutions: independent of r;
// only in builds with FFTW, see summation_available, else direct). A method without the
// requested way, and `automatic`, pick the cheapest by a cost model.
enum class Summation { automatic, direct, rows, grid, fft };

// False for `fft` in a build without FFTW (VOXNORM_WITH_FFTW=OFF or FFTW not found).
bool summation_available(Summation summation);

struct NormalOptions {
  NormalMethod method = NormalMethod::best;
  double radius = 3.54;  // neighbourhood radius in voxels (VXLSE "RA2 range"; its TS preset is 1.7)
  ShellPolicy shell = ShellPolicy::shell26;
  unsigned threads = 0;  // 0: all cores. The result does not depend on it.
  Summation summation = Summation::automatic;
};

// Unit outward normals for `voxels` (section coordinates) of the analysed section. Every method
// returns a unit vector for every voxel (degenerate neighbourhoods use documented fallbacks).
std::vector<Vec3> estimate_normals(const Surface& surface, std::span<const std::array<int, 3>> voxels,
                                   const NormalOptions& options);

struct SectionNormalStats {
  std::size_t voxels = 0;          // solid voxels of the section
  std::size_t surface_voxels = 0;  // voxels in the shell (those that receive normals)
  std::size_t recomputed = 0;      // voxels whose normal was estimated
  std::size_t changed = 0;         // voxels whose stored index differs afterwards
};

// Recomputes the normals of a section and stores them as indices of `table` (which becomes the
// section's table type). Shell voxels are recomputed (with `only_missing`, only those whose index
// is 0 or invalid). Other voxels keep their direction: re-snapped when the table changes,
// estimated when their index has no direction, so every index written is valid.
SectionNormalStats recompute_section_normals(Section& section, const NormalTable& table,
                                             const NormalOptions& options, bool only_missing);

// The estimators' large working arrays (per voxel and per grid cell, from 256 KiB on) come from
// whole 2 MiB huge pages, and those a call frees are kept for the next calls, up to 64 MiB in
// all, so that the next model touches no fresh memory for them (on the project's machine a
// fresh 4 KiB page costs 12–15 µs; `default` on a Kirov-size model used to touch about 380 a
// call). This gives the kept ones back to the system now; otherwise they stay until the process
// ends.
void release_working_memory() noexcept;

// The working arrays from 16 KiB to 256 KiB come, by default, from the library's own cached
// mappings of 4 KiB pages (as the larger ones from huge pages), so that the next call touches
// no fresh page for them either. A program that lays out its heap for that itself (the CLI backs
// its heap with huge pages and keeps what is freed there) can have them from malloc instead,
// where a new process's first call faults less. May be called at any time; blocks already
// handed out are freed where they came from.
void small_working_arrays_from_malloc(bool from_malloc) noexcept;

}  // namespace voxnorm
