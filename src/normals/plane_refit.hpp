// The last step of `default`: where a voxel's face is a digital plane over a wide ball, the
// voxel takes that plane's normal (plane_refit.cpp).
//
// A plane a few degrees off an axis is digitized as terraces about 1/tan θ cells long (29 at
// 2°, 10 at 6°), longer than any of the moment scales, so the normals of such a face band with
// its terraces: 2.6–4.8° off at θ = 2–9°, for every method. Over a ball much wider than the
// terraces the shell voxel centres of the face still lie in a slab |v|₁ thick (v the plane's
// unit normal), spread evenly across it: their covariance's smallest eigenvalue is |v|₁²/12 and
// its eigenvector is v. A curved face differs in ways that the tests below measure: the voxels
// leave that slab (the eigenvalue grows), their normals turn with the position, and a quadric
// through them curves.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include "common/memory.hpp"
#include "smoothing.hpp"
#include "voxnorm/model.hpp"

namespace voxnorm::detail {

// The balls tried, smallest first; each only if every smaller one passed. The first is a gate:
// its plane is not used, only the balls from plane_first_used on give one.
inline constexpr double plane_refit_radii[] = {4, 6, 9, 13, 18, 25};
inline constexpr std::size_t plane_first_used = 1;
// The voxel's face: the shell voxels in the ball whose normals are within feature_face_deg of
// the voxel's own (smoothing.hpp; the edge refit's face), and, beyond the first ball that
// passes, within plane_slab cells of the slab of the plane found so far (other faces lie beyond
// it, even parallel ones). In a ball of radius R it is a digital plane when
//  * it holds at least plane_min_fill of the voxels that a plane through the ball's centre
//    would (π R² |v|₁: the shell of a digital plane has |v|₁ voxels a unit of area), so that
//    half a disc at the face's edge passes, and a strip along a cylinder does not;
//  * the smallest eigenvalue of its centres' covariance is at most |v|₁²/12 + plane_margin / R.
//    Over 60 random digital planes it exceeded |v|₁²/12 by at most 0.022 at R = 5, 0.016 at 9
//    and 0.004 at 13 (session 14);
//  * up to plane_turn_radius, its normals do not turn with the position: a linear fit of their
//    components in the plane against the position changes by at most plane_max_turn_across_deg
//    over the radius (a sphere of radius 40 turns by 8.6° over 6 cells). In the small balls the
//    slab test alone lets curved faces pass, because the selection by normal keeps a patch only
//    as wide as its normals allow (superellipsoids 1.71 → 2.0–2.5° without this test). From R =
//    13 on the slab test alone was as good, and the normals' sums cost most of the time there;
//  * the plane is within plane_max_change_deg of the voxel's normal;
//  * in the largest ball that passes, the face is flat: a quadric fitted to its centres curves
//    by at most κ with κ·R/2 ≤ plane_max_error_deg (the voxels that take the plane lie up to R/2
//    away). The slab test, finer with the radius, still lets large spheres through: without this
//    check a cap of a sphere of radius 100 measured 1.02° (0.80° without the refit, 0.84° with
//    the check; test DefaultKeepsLargeSpheresRound). From R ≈ 21 on the slab test alone bounds
//    that error (slab_bounds_curvature in plane_refit.cpp), and the quadric is not fitted. At
//    plane_flat_check_radius a face whose κ·R/2 exceeds plane_flat_exit_deg is turned down at
//    once, without the larger balls: no digital plane curves that much there. Over 400 random
//    digital planes (session 15) the quadric's κ·R/2 at R = 9 reached 3.81° (p99 1.34°; 3.67°
//    for planes within 3° of an axis, more than half of which exceed plane_max_error_deg there),
//    and for planes within 2° of an axis 2.6° at R = 13, 1.9° at 18 and 1.4° at 25: a single
//    terrace step in the ball bends the quadric. Until session 15 the early test was
//    plane_max_error_deg itself and the last one was made at every radius, which turned down
//    most samples of planes within a few degrees of an axis (top tilted 1°: 0.56° mean, voxels
//    12.8° off; 0.40° and 1.25° since; slabs 0.18° → 0.11°). The 10⁶-voxel sphere costs about
//    30 % more since (in-process, 1.85–1.97 s → 2.41–2.50 s): its samples, which pass the early
//    test, grow their balls further before the slab or the last test turns them down. Since
//    session 17 a face curved beyond plane_max_error_deg at plane_flat_check_radius must pass
//    the test below (plane_closer_factor) there already, or it is turned down without the larger
//    balls: their planes lie further from the quadric (its error grows with the radius) while
//    the voxels' normals stay as they are. The 10⁶-voxel sphere's plane refit 1.69 → 1.19 s
//    (in-process, 2 threads; the whole 3.3–3.8 → 2.9 s in three interleaved pairs); the shapes
//    and meshes the same within 0.002° but slabs 0.107° → 0.105° (shared meshes' RA2 excess
//    5.275 → 5.277, held-out 7.317 and 6.215 → 6.216, flips the same).
//  * or, where it is not that flat, the plane is nearer the surface than the voxels' normals
//    are: over the face's voxels within R/2 that would take it, the RMS angle between the
//    plane and the quadric's normals is at most plane_closer_factor times that between their
//    own normals and the quadric's. A large surface gently curved close to an axis bands with
//    its terraces as a plane does, several degrees, while its plane over a ball of 9–18 is off
//    by one or two (caps of spheres about 3° off an axis, radius 150, 300, 600: 3.21°, 3.67°,
//    2.16° without this, 1.59°, 0.87°, 0.59° with it; session 15). The factor is a margin: the
//    quadric is the reference of both, and near an axis a terrace step bends it as well (up to
//    2.6° at R = 13, above). At 1 the cap of radius 100 measured 0.92°, at 0.7 0.86°, at 0.5
//    0.83° (0.84° without; test DefaultKeepsLargeSpheresRound).
// The balls are tested around one voxel in plane_sample_spacing (on a lattice that meets any
// plane about evenly), not around every voxel: a ball of 6 costs about 2 µs, and testing each
// voxel made `default` three times slower (slabs 0.14° then, 0.11° with one sample in 8, 0.11°
// with one in 16 before the flatness check). Each voxel of a sample's face within half the
// sample's largest passing ball takes that plane (oriented like the voxel's normal, and only
// within plane_max_change_deg of it); where several samples reach a voxel, the one with the
// largest ball, then the nearest, then the first.
inline constexpr int plane_sample_spacing = 16;
inline constexpr double plane_slab = 2;
inline constexpr double plane_min_fill = 0.4;
inline constexpr double plane_margin = 0.12;
inline constexpr double plane_max_turn_across_deg = 6;
inline constexpr double plane_turn_radius = 9;
inline constexpr double plane_max_change_deg = 15;
inline constexpr double plane_flat_check_radius = 9;
inline constexpr double plane_max_error_deg = 0.7;
inline constexpr double plane_flat_exit_deg = 4;
inline constexpr double plane_closer_factor = 0.5;

// `normals`: every shell voxel's (in rows.shell()'s order), replaced by the digital planes'
// where a face passes; the same whatever `threads` is.
// With `taken`, which voxels took a plane (1) or not (0).
void refit_to_digital_planes(const ShellRows& rows, std::span<Vec3> normals, unsigned threads,
                             HugeVector<char>* taken = nullptr);

// Near an axis a curved surface is digitized as terraces too, and where they are longer than
// the moments reach (a normal within atan(1/r) of the axis, r the radius; within
// atan(1/smoothing_radius) at any r, since the smoothing ball does not see past them either) the
// normals band with them: a sphere's pole is a plateau about √(2R) wide, which every estimator
// reads as the axis. Until session 16 `default` was 3.3–3.5° off within 10° of an axis on
// spheres of radius 20 and 32 (5.6° at r = 1.7), against 0.8–0.9° over all their voxels. There
// the surface is a height field over the other two axes, and the voxels that have the outside
// straight above them along the axis are its digitization, one per column: their heights are
// the surface's less a fraction of a cell. A quadric height fitted to them by least squares over
// a disc of columns spans several terraces; where it reproduces every height to within 0.5 +
// near_axis_tolerance cells (the voxels are its digitization, up to the tolerance), its normal
// at the voxel replaces the voxel's. The disc is near_axis_radii[0], then, where that passes,
// near_axis_radii[1] (its ring beyond the first disc on a checkerboard of columns: a quarter
// less work for the same normals, measured); the largest that passes is used. In each column
// the face is the top voxels within feature_face_deg of the voxel's normal and near its tangent
// plane; it must fill plane_min_fill of the disc's columns, and the normal may turn by at most
// plane_max_change_deg. A disc whose heights are all the same is left alone (the plane refit's
// case), and so are a normal exactly along the axis and the voxels that estimate.cpp skips.
//
// Measured in session 16 (`voxnorm eval`, standard placement): spheres 0.91° → 0.78°, tori 1.30°
// → 1.26°, ellipsoids 1.24° → 1.17°, capsules 1.39° → 1.37°, superellipsoids 1.57° → 1.55° (RA2
// excess 0.310 → 0.306), bowls 1.57° → 1.50°, alike on seeds 1–3; the spheres above 0.74° and
// 0.55° (0.83° and 0.97° at r = 1.7); the meshes' RA2 excess 5.286 → 5.264 (held-out 7.316 →
// 7.326, 6.238 → 6.215), no flip more; with the voxels next to sharp edges left out (estimate.cpp)
// the shapes within 0.02° (superellipsoids 0.302), the meshes 5.275, 7.317 and 6.215. Wider bands hurt:
// within 30° of an axis at r = 3.54 (past where the moments see whole terraces) tori measured 1.40°,
// superellipsoids 1.71°. Fitting around one voxel in 2, 4 or 8 and giving the fit's normal at their own place
// to the voxels around it was cheaper but lost most of the gain on tori and superellipsoids (tori 1.29–
// 1.31°): a voxel whose own disc fails should keep its normal.
inline constexpr double near_axis_radii[] = {6, 9};
inline constexpr double near_axis_tolerance = 0.25;

// `skip`, if given: the voxels to leave alone (estimate.cpp: those that took a digital plane,
// and those next to a sharp edge).
void refit_near_axis_quadrics(const ShellRows& rows, std::span<Vec3> normals, double radius, unsigned threads,
                              const HugeVector<char>* skip = nullptr);

}  // namespace voxnorm::detail
