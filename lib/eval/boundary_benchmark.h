// The BSDS boundary benchmark (Martin, Fowlkes, Malik, PAMI 2004; Arbelaez, Maire, Fowlkes,
// Malik, PAMI 2011: `evaluation_bdry_image`, `correspondPixels`, `collect_eval_bdry`), for soft
// boundary maps against binary ground truth, plus the ground-truth makers this project needs.
//
// Per image and per threshold t_k = k / (num_thresholds + 1), k = 1..num_thresholds (99
// thresholds 0.01..0.99 by default, BSDS's `linspace(1/(n+1), 1-1/(n+1), n)`):
//   1. the predicted set is {prediction >= t_k}, the comparison made in float (a value v is
//      predicted at t iff v >= float(t), so 0.7f counts at t = 0.70);
//   2. when `thin`, that set is thinned to 1-px strokes by the algorithm MATLAB's
//      bwmorph(..., 'thin', Inf) documents (Lam, Lee, Suen, "Thinning methodologies - a
//      comprehensive survey", PAMI 1992, p. 879: two parallel subiterations with the conditions
//      G1, G2, G3 and G1, G2, G3', repeated until nothing changes), as BSDS does;
//   3. predicted pixels outside `evaluated` are dropped (after thinning, so the mask's border
//      does not change the strokes' shape); ground-truth pixels are never dropped, so a caller
//      with partial ground truth marks truth only where it is known;
//   4. predicted and ground-truth pixels are matched one-to-one, a pair being allowed when the
//      Euclidean distance between the pixel centres is <= max_dist * diagonal (a relative slack
//      of 1e-9 keeps exact-integer tolerances inclusive: 6 px on 640x480 at the default);
//   5. counts: cntR += matched truth pixels, sumR += truth pixels, cntP += predicted pixels
//      matched to any truth map, sumP += predicted pixels (BSDS's accP union over several human
//      annotations; with one truth map cntP == cntR).
//
// Matching. BSDS solves a min-cost perfect assignment (Goldberg's CSA) on the pairs within the
// tolerance, with outlier nodes costing 100 * tolerance; since every real pair is far cheaper
// than two outliers, that optimum is a maximum-cardinality matching (the CSA graph's random
// sparse outlier edges can, rarely, make it fall a few pixels short). Here the matching is an
// exact maximum-cardinality bipartite matching on the sparse graph of pairs within the
// tolerance, built once per image for the pixels predicted at the lowest threshold, each
// pixel's pairs listed nearest first. The thresholds are swept from high to low carrying one
// matching along: pixels that leave the predicted set (thinning can drop a pixel a higher
// threshold kept) free their partners, which get one backward augmenting-path search each;
// pixels that join get one forward search each, nearest pairs first (or, when they outnumber
// the free truth pixels, every free truth pixel gets one backward search). Each step is Kuhn's
// algorithm resumed from a maximum matching, so every threshold's matching is maximum (the
// argument is at SweepMatcher in the .cc; a test checks every threshold against a fresh
// matching). CorrespondBoundaryPixels matches one pair of maps from scratch: Hopcroft-Karp
// started from a greedy matching that takes pairs in order of increasing distance. The counts
// are therefore exact maxima; only which of several equally large matchings is chosen differs
// from BSDS (which prefers the least total distance among them), and that matters for cntP
// only through the union over several truth maps.
// Cost per 640x480 image at 99 thresholds, 2-core VM shared with other work: about 25 ms for a
// non-maximum-suppressed map (the Canny baseline on synthetic room frames); about 0.5 s for a
// dense unsuppressed one (the Sobel baseline, nearly every pixel above 0.01), mostly thinning
// the near-solid low-threshold sets, and about 0.12 s for that map without thinning.
//
// Scores (ScoreBoundaries), from counts summed over the dataset:
//   P_k = cntP / sumP, with P = 1 when nothing is predicted (sumP = 0): an empty prediction
//     makes no false claim. BSDS's collect_eval_bdry divides by (sumP + (sumP == 0)), i.e. puts
//     P = 0 there; with any truth F is the same either way (R = 0 then), only the PR curve's
//     end point differs.
//   R_k = cntR / sumR, with R = 1 when there is no ground truth (sumR = 0): nothing was missed.
//     BSDS puts 0 there; it matters only for images without any truth (OIS below) and makes
//     "predict nothing" the best answer on such an image.
//   F = 2PR / (P + R), 0 when P + R = 0.
//   ODS (optimal dataset scale): the best F over thresholds of the dataset-summed P, R. With
//     `interpolate` (default, as BSDS's maxF) P, R and t are also linearly interpolated at 100
//     evenly spaced points between neighbouring thresholds; the first (lowest-threshold) best
//     is kept.
//   OIS (optimal image scale): each image's best threshold (first maximum of its own,
//     uninterpolated F, as BSDS's ff(1)); the four counts at those thresholds are summed over
//     the images and scored once.
//   ap: the area under the monotone envelope of the PR curve, P_env(r) = max{P_k : R_k >= r}
//     (0 when no R_k reaches r), as a right Riemann sum at r = 0.01, 0.02, ..., 1.00 (times
//     0.01). A perfect map scores exactly 1, an empty or entirely wrong map 0; the sampling at
//     0.01 makes it exact to within 0.01 of the envelope's integral.
//   ap_bsds: collect_eval_bdry's Area_PR, for comparison with published tables: BSDS's P and R
//     conventions (0 for 0/0), the curve's unique recall values (first occurrence in threshold
//     order, as MATLAB's unique since R2013a), precision linearly interpolated at
//     r = 0:0.01:1 (0 outside the curve's recall range), summed and times 0.01; 0 when the
//     curve has a single recall value (so a perfect map scores 0 there, a BSDS quirk).
//
// Thread-safety: every function is reentrant (per-call scratch only). A BoundaryCounts is a
// plain value: accumulate separate ones on separate threads and Add them.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include <opencv2/core.hpp>

#include "lib/core/status.h"

namespace hs {

struct BoundaryBenchmarkOptions {
  // Matching tolerance as a fraction of the image diagonal. Unitless, in (0, 0.05]. Default
  // 0.0075 (BSDS's maxDist; NYUD evaluations often use 0.011). The pair graph grows with its
  // square.
  double max_dist = 0.0075;

  // Number of thresholds, evenly spaced in (0, 1) as k / (num_thresholds + 1). Count, in
  // [1, 10000]. Default 99.
  int num_thresholds = 99;

  // Whether each thresholded prediction is thinned to 1-px strokes before matching (BSDS's
  // thinpb). Default true.
  bool thin = true;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;

  bool operator==(const BoundaryBenchmarkOptions&) const = default;
};

// The thresholds k / (num_thresholds + 1), k = 1..num_thresholds, ascending; empty when
// num_thresholds < 1.
std::vector<double> BoundaryThresholds(int num_thresholds);

// Per-threshold counts of one image or summed over many (BSDS's cntR, sumR, cntP, sumP).
struct BoundaryCounts {
  // What every image in these counts was evaluated with; set by the first Accumulate or Add.
  BoundaryBenchmarkOptions options;
  std::vector<double> thresholds;             // ascending, in (0, 1)
  std::vector<int64_t> matched_truth;         // cntR: truth pixels matched
  std::vector<int64_t> truth_pixels;          // sumR: truth pixels
  std::vector<int64_t> matched_predicted;     // cntP: predicted pixels matched to any truth
  std::vector<int64_t> predicted_pixels;      // sumP: predicted pixels (after thinning, masking)

  // OIS: the four counts at each image's best threshold, summed over the images.
  int64_t ois_matched_truth = 0;
  int64_t ois_truth_pixels = 0;
  int64_t ois_matched_predicted = 0;
  int64_t ois_predicted_pixels = 0;

  int64_t num_images = 0;

  // Evaluates one image (see CountBoundaryMatches) and adds its counts.
  Status Accumulate(const cv::Mat& prediction, const cv::Mat& truth,
                    const cv::Mat& evaluated = cv::Mat(),
                    const BoundaryBenchmarkOptions& options = {});
  // The same against several truth maps of one image (BSDS's several human annotations).
  Status Accumulate(const cv::Mat& prediction, std::span<const cv::Mat> truths,
                    const cv::Mat& evaluated, const BoundaryBenchmarkOptions& options = {});

  // Adds another set of counts. An empty `this` (num_images == 0) takes other's options;
  // otherwise the options must be equal (InvalidArgument).
  Status Add(const BoundaryCounts& other);
};

// The counts of one image.
//   prediction: CV_32FC1, every value finite and in [0, 1].
//   truths: one or more CV_8UC1 maps of the prediction's size, nonzero = boundary.
//   evaluated: empty (everywhere), or CV_8UC1 of that size, nonzero = predicted pixels count.
// Errors (InvalidArgument, naming the argument): options out of range, an empty prediction, a
// wrong type or size, no truth map, a prediction value outside [0, 1] or not finite.
StatusOr<BoundaryCounts> CountBoundaryMatches(const cv::Mat& prediction,
                                              std::span<const cv::Mat> truths,
                                              const cv::Mat& evaluated,
                                              const BoundaryBenchmarkOptions& options = {});

struct BoundaryScoreOptions {
  // Whether ODS also looks between neighbouring thresholds (BSDS's maxF: 100 linearly
  // interpolated points per interval). Default true.
  bool interpolate = true;

  Status Check() const;
};

struct BoundaryScores {
  double ods_f = 0, ods_threshold = 0, ods_precision = 0, ods_recall = 0;
  double ois_f = 0, ois_precision = 0, ois_recall = 0;
  double ap = 0;       // area under the PR envelope; see the top of this file
  double ap_bsds = 0;  // collect_eval_bdry's Area_PR
  // Per threshold, from the dataset-summed counts.
  std::vector<double> thresholds, precision, recall, f;
};

// Scores summed counts. Counts with no thresholds give all zeros and empty curves.
BoundaryScores ScoreBoundaries(const BoundaryCounts& counts,
                               const BoundaryScoreOptions& options = {});

// BSDS's correspondPixels: a maximum one-to-one matching between the nonzero pixels of
// `predicted` and `truth` (both CV_8UC1, one size) within max_dist_px pixels (>= 0, same rule
// and slack as above). The masks are CV_8UC1, 255 at matched pixels.
struct PixelCorrespondence {
  cv::Mat matched_predicted;
  cv::Mat matched_truth;
  int64_t num_matched = 0;
};
StatusOr<PixelCorrespondence> CorrespondBoundaryPixels(const cv::Mat& predicted,
                                                       const cv::Mat& truth,
                                                       double max_dist_px);

// Thins the nonzero pixels of a CV_8UC1 map as bwmorph(..., 'thin', Inf) (see above); 8-
// connected 1-px strokes keep their pixels, endpoints stay. Output CV_8UC1, 255 = kept.
StatusOr<cv::Mat> ThinBoundaries(const cv::Mat& binary);

// Ground truth from a label image (CV_16UC1 or CV_32SC1): a pixel is a boundary when its right
// or lower 4-neighbour has a different label, so each change of label marks exactly one pixel
// (the left or upper one) and boundaries are 1 px thick. A pair where either label equals
// `ignore_label` (e.g. 0 = unlabelled) marks nothing. Output CV_8UC1, 255 = boundary.
StatusOr<cv::Mat> BoundariesOfLabels(const cv::Mat& labels,
                                     std::optional<int64_t> ignore_label = std::nullopt);

// Occluding contours of a depth image (CV_32FC1 metres; 0 or non-finite = missing, negative =
// InvalidArgument): a valid pixel with depth z is marked when some valid 4-neighbour is farther
// by more than relative_jump * z. Only the nearer side of the jump is marked, the pixel on the
// occluding surface; missing pixels are never marked and never make a neighbour marked.
// relative_jump is unitless, finite and > 0. Output CV_8UC1, 255 = discontinuity.
StatusOr<cv::Mat> DepthDiscontinuities(const cv::Mat& depth, double relative_jump);

}  // namespace hs
