// Oriented histogram gradients: the local cue (mPb) of gPb (Arbelaez et al., "Contour Detection
// and Hierarchical Image Segmentation", PAMI 2011), for any quantised channel (L, a, b, textons,
// depth, surface normals).
//
// At every pixel p, for every orientation theta and radius r, the response is the chi-squared
// distance
//     chi2(g, h) = 0.5 * sum_b (g_b - h_b)^2 / (g_b + h_b)      (terms with g_b + h_b = 0 are 0)
// between the normalised bin histograms g and h of the two halves of a neighbourhood of p split by
// the line through p with orientation theta. It is in [0, 1]: 0 for equal histograms, 1 for
// disjoint ones.
//
// Angle convention (image x right, y down, pixel (x, y) is column x of row y): theta is the
// orientation of the EDGE, measured counter-clockwise as seen on screen from the +x axis, so the
// edge runs along (cos theta, -sin theta) in (x, y). Orientation index o in [0, num_orientations)
// has theta_o = o * pi / num_orientations. o = 0 is a horizontal edge (halves above and below
// p), o = num_orientations / 2 a vertical edge (halves left and right), o = num_orientations / 4
// an edge rising to the right on screen (along x + y = const), o = 3 * num_orientations / 4 one
// falling to the right (along x - y = const).
//
// The neighbourhood and how it is computed (the approximation; what is measured is unchanged):
//  * Half-discs are replaced by their bounding rectangles: each half is the r x (2r + 1) box of
//    pixels at distance 1..r from the line across it and -r..r along it. The pixels ON the line
//    belong to neither half, so a step between columns c - 1 and c gives equal responses at
//    c - 1 and c (the edge lies between them) rather than favouring one side. A half-disc has
//    pi/4 of the box's area; radii are in box terms (see OrientedGradientOptions::radii).
//  * Each orientation's bin image is rotated so that the line becomes a row of a "frame". The
//    rotation is the three-shear (Paeth) decomposition with integer shifts, which moves every
//    pixel to a distinct frame position: nothing is resampled, duplicated or dropped, so every
//    histogram counts real pixels exactly once, and each response is read back at exactly the
//    position its pixel was moved to (no interpolation on the way back either). The price is
//    that the rotated boxes are digital: their sides are staircases within ~1 px of the exact
//    rotated rectangle. Orientations above pi/2 use the rotation by theta - pi (the same line;
//    the halves swap, chi2 is symmetric), which keeps the shears small.
//  * In the frame, per-bin box sums come from integral images (16-bit, wrapping: a box sum is
//    exact because it is below 2^16), so the cost per pixel, bin and radius is O(1) and does not
//    depend on the radii. A bin that does not occur within reach of a band of frame rows costs
//    nothing there, so channels whose bins are spatially coherent (L, a, b, depth) cost less
//    than the worst case.
//
// Missing pixels (BinnedChannel::valid == 0) and pixels outside the image are excluded from
// both histograms; each half is normalised by its own count of valid pixels, so a half that
// reaches over a hole is compared by its valid part only. A half with fewer valid pixels than
// min_valid_fraction of its box gives response 0: a hole in an otherwise uniform channel makes
// no response at its border (its valid part matches the other half, or it is too small to
// count), and along the image border the halves outside the image are empty likewise.
//
// Histogram smoothing (ordinal channels): a channel may ask for its histograms to be smoothed
// along the bin axis with a Gaussian of BinnedChannel::smoothing_sigma_bins, as gPb does for L
// (0.1 * 25 bins) and a, b (0.05 * 25 bins). It is applied as soft binning (each pixel adds
// Gaussian weights to the bins around its own, renormalised to sum to 1 within [0, num_bins)),
// which is the same as smoothing each half's histogram. Weights are quantised to 1/S, S the
// largest power of two <= 128 (a weight must fit a byte) for which S times the largest half's
// area stays below 2^16 (S = 128 at r = 12, 16 at r = 40; smoothing is coarse beyond r ~ 60 and
// has no effect at r = 180).
//
// Output: responses[scale][orientation], CV_32FC1, the input's size, values in [0, 1]. The same
// input gives bit-identical output on every run (integer histograms; the float arithmetic is
// element-wise in a fixed order, with no fused multiply-add).
//
// Cost, one core of the project's VM (AVX-512), 320x240, 8 orientations, radii {3, 6, 12},
// with a kept workspace: 11-19 ms per channel of a synthetic RGB-D frame (L 16, a 14, b 13,
// textons 19, log-depth 11, normals 12 ms) and 24 ms in the worst case (32 bins of i.i.d.
// noise: every bin everywhere). About half goes to the chi2 terms (one division per two bins
// per pixel, radius and orientation), a quarter to the integral images, the rest to moving
// pixels in and out of the frames. Roughly linear in pixels x orientations x bins that occur
// together; independent of the radii. Without a kept workspace and output, first touches of
// the fresh memory add ~25 ms.
//
// Thread-safety: the functions are reentrant and safe to call concurrently, as long as no
// OrientedGradientWorkspace or output is shared between concurrent calls.
#pragma once

#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "lib/core/status.h"

namespace hs {

// A quantised image: one bin index per pixel.
struct BinnedChannel {
  // Bin per pixel: CV_8UC1, every value (masked or not) in [0, num_bins).
  cv::Mat bins;
  // Number of bins, in [1, 255].
  int num_bins = 0;
  // Empty = every pixel valid; else CV_8UC1 of bins' size, 0 = missing (a depth hole, a pixel
  // whose normal could not be estimated), anything else = valid. Missing pixels are left out
  // of every histogram.
  cv::Mat valid;
  // Gaussian smoothing of the histograms along the bin axis, for channels whose bins are
  // ordered (neighbouring bins are similar values). Bins, >= 0 and finite; 0 = none (textons,
  // normal directions). Default 0.
  double smoothing_sigma_bins = 0.0;
};

struct OrientedGradientOptions {
  // Orientations over [0, pi): theta_o = o * pi / num_orientations. Count, in [1, 32].
  // Default 8 (gPb's).
  int num_orientations = 8;

  // Radii r of the half-boxes (r x (2r + 1) pixels each side of the line), in pixels of the
  // image given; one response scale per radius. Each in [1, 180]; 1 to 8 radii. gPb used
  // {3, 5, 10} (brightness) and {5, 10, 20} (colour, texture) half-disc radii on 481x321 BSDS
  // images; at 320x240 (x0.69) with equal-area boxes (x0.89, a box has 4/pi the half-disc's
  // area) those are ~{2, 3, 6} and ~{3, 6, 12}. Default {3, 6, 12}.
  std::vector<int> radii = {3, 6, 12};

  // A half whose valid pixels are fewer than this fraction of its r x (2r + 1) box gives
  // response 0 at that pixel, orientation and radius. Unitless, in (0, 1]. Default 0.25: a band
  // of missing depth up to ~1.5 r wide between two surfaces (the shadow a depth camera leaves
  // at an occlusion) still gives an edge at its centre, while a half that only reaches a few
  // stray pixels past a hole's border does not.
  double min_valid_fraction = 0.25;

  // Whether to honour BinnedChannel::smoothing_sigma_bins. Default true.
  bool smooth_histograms = true;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

struct OrientedGradients {
  // responses[s][o]: radius radii[s], orientation theta_o; CV_32FC1, input size, in [0, 1].
  std::vector<std::vector<cv::Mat>> responses;
  std::vector<int> radii;
  int num_orientations = 0;
};

// theta_o = o * pi / num_orientations, radians (see the angle convention above).
double OrientationAngle(int orientation, int num_orientations);

// Scratch buffers of ComputeOrientedGradients, kept by a caller that computes many channels or
// frames so that, after the first call, nothing is allocated and no fresh page is touched
// (first touches of fresh memory cost ~4 ms per MB on the development VM, as much as the
// computation itself). Not thread-safe: one workspace per thread.
class OrientedGradientWorkspace {
 public:
  OrientedGradientWorkspace();
  ~OrientedGradientWorkspace();
  OrientedGradientWorkspace(OrientedGradientWorkspace&&) noexcept;
  OrientedGradientWorkspace& operator=(OrientedGradientWorkspace&&) noexcept;

  struct Buffers;  // defined in the .cc

 private:
  friend Status ComputeOrientedGradients(const BinnedChannel&, const OrientedGradientOptions&,
                                         OrientedGradientWorkspace&, OrientedGradients*);
  std::unique_ptr<Buffers> buffers_;
};

// The oriented gradients of `channel` (see the file comment). Errors (InvalidArgument, naming
// the field): options out of range; channel.bins empty or not CV_8UC1; channel.num_bins out of
// [1, 255]; a bin value >= num_bins; channel.valid neither empty nor a CV_8UC1 image of the
// bins' size; channel.smoothing_sigma_bins negative or not finite.
StatusOr<OrientedGradients> ComputeOrientedGradients(const BinnedChannel& channel,
                                                     const OrientedGradientOptions& options = {});

// The same into `out`, reusing `workspace` and out's images: an image of out that already has
// the right size and type is overwritten in place (cv::Mat::create), so clone any response that
// must outlive the next call. On error `out` is left unspecified.
Status ComputeOrientedGradients(const BinnedChannel& channel,
                                const OrientedGradientOptions& options,
                                OrientedGradientWorkspace& workspace, OrientedGradients* out);

struct OrientationMax {
  cv::Mat value;        // CV_32FC1: max over orientations
  cv::Mat orientation;  // CV_8UC1: its orientation index o (the lowest one on ties)
};

// Per-pixel max and argmax over `per_orientation` (one image per orientation, all CV_32FC1 of
// one size, e.g. OrientedGradients::responses[s]). Errors (InvalidArgument): empty list, more
// than 255 images, a wrong type or size.
StatusOr<OrientationMax> MaxOverOrientations(const std::vector<cv::Mat>& per_orientation);

}  // namespace hs
