// Baseline boundary detectors for the boundary benchmark's comparison rows (lib/eval/
// boundary_benchmark.h): soft maps in [0, 1], CV_32FC1 of the input size, where the benchmark's
// threshold sweep does the final binarisation.
//
// Common steps. Grey = 0.299 R + 0.587 G + 0.114 B of the 8-bit input scaled to [0, 1] (in
// float, no rounding to 8 bits). Smoothing is a Gaussian of standard deviation `sigma` pixels
// on a (2 * ceil(3 sigma) + 1)-wide kernel, none when sigma = 0. Gradients are the 3x3 Sobel
// derivatives divided by 8, i.e. per-pixel differences of the smoothed image. Image borders are
// replicated everywhere, so the frame's edge is never a boundary.
//
// Normalisation rule: a map is divided by the response the same pipeline gives at the peak of
// an ideal straight step of `full_scale_*` height (computed once per call on a synthetic step,
// so it is exact for the kernel sizes in use), then clipped to [0, 1]. A value is thus the
// local step height as a fraction of the full-scale step, the same for every image: the
// benchmark's thresholds t = 0.01..0.99 become fixed contrast thresholds, as Canny's own
// thresholds are, rather than fractions of each image's strongest edge.
//
//  CannyBoundaries: the Canny detector without its hysteresis step: smoothed grey, gradient
//    magnitude, non-maximum suppression along the gradient direction with the two neighbours
//    at +-1 px along it bilinearly interpolated (Canny's original scheme; a pixel survives when
//    it is > the neighbour ahead and >= the one behind, so a step that falls exactly between
//    two pixels keeps one of them, on its brighter side). Suppressed pixels are 0; survivors
//    keep their normalised magnitude.
//
//  SobelRgbdBoundaries: the normalised Sobel gradient magnitude of the smoothed grey image and
//    of the smoothed log depth, combined per pixel by `combination` (max by default, so an edge
//    seen in either channel reaches full strength; or their mean). Log depth makes the depth
//    term relative: ln(z2 / z1) is the same jump at 1 m and at 5 m; full scale is a step of
//    `full_scale_log_depth` in ln z. Missing depth (0 or non-finite) is filled before
//    smoothing with the value of the nearest valid pixel (city-block distance, found by a
//    breadth-first flood from all valid pixels at once, ties to the earlier pixel in raster
//    order): a hole inside a surface of one depth therefore fills flat and makes no edge,
//    while a hole between two depths (the shadow beside an occluding contour) puts the step
//    along the line halfway across it. With no valid depth at all the depth term is 0.
//    Either input may be empty for a one-modality row (grey only, depth only); no
//    non-maximum suppression, so edges are a few pixels wide and the benchmark's thinning
//    reduces them to strokes.
//
// Deterministic. Thread-safety: both functions are reentrant.
#pragma once

#include <opencv2/core.hpp>

#include "lib/core/status.h"

namespace hs {

struct CannyOptions {
  // Standard deviation of the Gaussian smoothing. Pixels, in [0, 20]. Default 2 (BSDS's Canny
  // baseline sweeps 1..4).
  double sigma = 2.0;

  // Height of the grey step (grey in [0, 1]) that maps to 1. Unitless, in (0, 1]. Default 0.5.
  double full_scale_contrast = 0.5;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

// rgb: CV_8UC3 in R, G, B order, non-empty. Errors (InvalidArgument): options out of range, an
// empty or wrongly typed image.
StatusOr<cv::Mat> CannyBoundaries(const cv::Mat& rgb, const CannyOptions& options = {});

enum class SobelCombination {
  kMax,   // max(grey term, depth term)
  kMean,  // (grey term + depth term) / 2
};

struct SobelOptions {
  // Standard deviation of the Gaussian smoothing of both channels. Pixels, in [0, 20].
  // Default 1.
  double sigma = 1.0;

  // Height of the grey step (grey in [0, 1]) that maps to 1. Unitless, in (0, 1]. Default 0.5.
  double full_scale_contrast = 0.5;

  // Height of the log-depth step ln(z_far / z_near) that maps to 1. Unitless, in (0, 10].
  // Default 0.1 (a 10.5% jump). Smooth slopes read too: ln z rising 0.01 per pixel (a plane
  // seen nearly edge-on) reads about 0.3 at sigma 1.
  double full_scale_log_depth = 0.1;

  // How the two terms combine when both inputs are given. Default kMax.
  SobelCombination combination = SobelCombination::kMax;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

// rgb: CV_8UC3 R, G, B, or empty; depth: CV_32FC1 metres (0 or non-finite = missing), or empty.
// At least one must be given; when both are, their sizes must match. Errors (InvalidArgument):
// options out of range, both inputs empty, a wrong type or size, a negative depth.
StatusOr<cv::Mat> SobelRgbdBoundaries(const cv::Mat& rgb, const cv::Mat& depth,
                                      const SobelOptions& options = {});

}  // namespace hs
