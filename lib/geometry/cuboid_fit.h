// Cuboid fitting: the gravity-aligned box around a 3D point set (room frame, +z up). The same
// function turns ground-truth object points into annotation boxes and every proposal segment
// into a candidate box, so it is linear-time apart from a fixed-size yaw search, and it is
// deterministic (no randomness; the same input gives bit-identical output).
//
// Two methods:
//
//  kReleased ("as the authors' release did"): the yaw is the mode of a weighted kernel density of
//    the points' horizontal normal orientations; the extents are per-axis [q, 1 - q] quantiles of
//    the points in the box's own frame, and the centre is the middle of each quantile interval.
//
//    Orientation folding: the face normals of a box with yaw psi point at psi, psi + 90,
//    psi + 180 and psi + 270 degrees, and a box is the same solid under 90-degree turns (sizes
//    swapped). So each theta = atan2(n_y, n_x) is folded modulo 90 degrees into [0, 90), which
//    pools the evidence of all four side faces into one peak. That fold includes the 180-degree
//    one, so flipping normals into one hemisphere (the release's step; normals from depth come
//    with arbitrary sign) is implied: n and -n fold to the same theta and carry the same weight.
//    Weight (n_x^2 + n_y^2) / |n|^2 makes near-vertical normals (table tops, floors) count
//    little. `num_yaw_bins` bins cover [0, 90) (default 180 -> 0.5 degree bins); the density is
//    the circular convolution of a linearly-binned weight histogram with a Gaussian of
//    `kernel_bandwidth_deg`, and its mode is refined between bins by a parabola. When normals
//    are empty, or carry too little horizontal weight (a lone table top), the yaw comes from the
//    kMinimalBox search instead, run with this method's trim q.
//
//  kMinimalBox ("the paper's text"): the yaw in [0, 90) minimising the footprint area of the box
//    that "holds `coverage` of the points". Here that means, exactly: on EACH of the box's three
//    axes, the interval between the t and 1 - t quantiles of the points' coordinates, with
//    t = (1 - coverage) / 2 trimmed from each end; so every axis interval holds `coverage` of the
//    points, and the box (the intersection of the three slabs) holds at least
//    1 - 3 * (1 - coverage) of them (85% at coverage 0.95) and at most `coverage`; noisy
//    surface samples of a box land near 90%, as CuboidFitResult::inside_fraction reports. The
//    exact "smallest box holding 95% of the points" is a combinatorial problem; the per-axis
//    version is what makes the search linear-time. The z interval does not depend on yaw, so
//    minimising volume would pick the same yaw as minimising footprint area; only area is used.
//    The search is a grid over [0, 90) at `yaw_step_deg`, then (if `refine_yaw`) a grid at a
//    tenth of the step over the best cell's +-1 step neighbourhood. It runs on a deterministic
//    stride subset of at most `max_search_points` points; the final extents use all points.
//
// Quantiles are linearly interpolated order statistics (the "type 7" definition), found with
// std::nth_element on the tails only (a stride sample brackets them; exact, not approximate).
// Cost per 50k points on a 2-core VM: ~1.5 ms kReleased with normals, ~5 ms for the yaw search
// (kMinimalBox, or kReleased without normals); the search is ~110 area evaluations on the
// 4096-point subset, so it does not grow with the point count.
//
// Bias to expect: on noisy samples of a box's SURFACES each face is a point mass at the extreme
// of its axis, smeared by the noise, so the trimmed quantile lands in that face's outer tail and
// the box comes out ~0.7 sigma (kReleased) to ~1.2 sigma (kMinimalBox) too large per side; on
// sides the camera does not see the points thin out instead and the box comes out too small.
//
// The returned yaw is always in [0, pi/2): a fit cannot tell a box's front, so size.x is not
// necessarily the longer side.
//
// Thread-safety: FitCuboid is reentrant (per-call scratch only); safe to call concurrently.
#pragma once

#include <cstdint>
#include <span>

#include <Eigen/Core>

#include "lib/core/status.h"
#include "lib/geometry/cuboid.h"

namespace hs {

enum class CuboidFitMethod {
  kReleased,    // yaw from the normal-orientation density; [q, 1 - q] quantile extents
  kMinimalBox,  // yaw minimising the trimmed footprint area; coverage-trimmed extents
};

struct CuboidFitOptions {
  // Which method to use. Default kReleased.
  CuboidFitMethod method = CuboidFitMethod::kReleased;

  // kReleased: fraction q trimmed from EACH end of each axis; extents are the [q, 1 - q]
  // quantiles. Unitless, in [0, 0.5). Default 0.05.
  double quantile = 0.05;

  // kMinimalBox: fraction of the points each axis interval holds; (1 - coverage) / 2 is trimmed
  // from each end of each axis. Unitless, in (0, 1]. Default 0.95.
  double coverage = 0.95;

  // Yaw search grid step over [0, 90) (kMinimalBox, and kReleased without usable normals).
  // Degrees, in (0, 90]. Default 1.
  double yaw_step_deg = 1.0;

  // Whether to re-search the best grid cell's +-1 step neighbourhood at a tenth of the step.
  // Default true.
  bool refine_yaw = true;

  // Most points the yaw search looks at (an evenly strided subset); 0 = all points. The final
  // extents always use every point. Count, >= 0. Default 4096.
  int max_search_points = 4096;

  // kReleased: number of orientation histogram bins over [0, 90) degrees. Count, >= 4.
  // Default 180 (0.5 degree bins).
  int num_yaw_bins = 180;

  // kReleased: standard deviation of the Gaussian kernel of the orientation density.
  // Degrees, > 0. Default 2.
  double kernel_bandwidth_deg = 2.0;

  // kReleased: the normals are ignored (and the yaw searched for) when their mean horizontal
  // weight (n_x^2 + n_y^2) / |n|^2 over all points is below this. Unitless, in [0, 1].
  // Default 0.02.
  double min_mean_normal_weight = 0.02;

  // Outlier removal before everything else: the points are binned into cubic cells of this
  // side, and a point whose cell and 26 neighbours together hold fewer than
  // `outlier_min_density` times the median of that count over all points is dropped (stray
  // points and flying pixels between surfaces are sparse; a surface seen by a depth camera is
  // dense at any range, the median adapts to the range). Skipped when it would leave fewer than
  // `min_points`. It removes what the release's trimming was left to absorb, so with it a
  // smaller trim fits better; off by default, as the release had no such step. 0 = off.
  // Metres, >= 0. Default 0.
  double outlier_cell_m = 0.0;
  // See outlier_cell_m. Unitless, in [0, 1]. Default 0.1.
  double outlier_min_density = 0.1;

  // Fewer points than this is an InvalidArgument error. Count, >= 1. Default 10.
  int min_points = 10;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

struct CuboidFitResult {
  Cuboid cuboid;                  // room frame; yaw in [0, pi/2)
  // Fraction of ALL given points inside the box (boundary in); the points the outlier removal
  // dropped count as outside.
  double inside_fraction = 0.0;
  int64_t num_points = 0;         // points given
  int64_t num_outliers = 0;       // points the outlier removal dropped
  bool yaw_from_normals = false;  // false when the yaw came from the search
};

// Fits a cuboid around `points` (room frame, metres). `normals` is empty or holds one normal per
// point (any length, any sign; non-finite or zero normals are skipped); only kReleased reads it.
// Errors (InvalidArgument): options out of range, fewer than options.min_points points, a
// normals count that is neither 0 nor the point count, a non-finite point.
StatusOr<CuboidFitResult> FitCuboid(std::span<const Eigen::Vector3d> points,
                                    std::span<const Eigen::Vector3d> normals,
                                    const CuboidFitOptions& options = {});

}  // namespace hs
