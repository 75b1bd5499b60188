// RGB-D superpixels (SLIC on colour, depth and position) and the helpers that contract a
// pixel graph onto them.
//
// The superpixels contract CPMC's region-proposal graph: a min-cut over labelings that are
// constant on superpixels is the pixel energy restricted to those labelings, so the unary terms
// are summed per superpixel (SumPerLabel) and the pairwise terms per pair of adjacent
// superpixels (ContractPixelEdges). Their boundaries must therefore follow object boundaries in
// colour and in depth.
//
// ComputeSuperpixels is SLIC (R. Achanta et al., "SLIC superpixels compared to state-of-the-art
// superpixel methods", PAMI 2012), written from the paper, on a per-pixel feature of CIELab
// colour, log depth and image position. The squared distance of pixel i to centre c is
//
//   D^2 = |lab_i - lab_c|^2 / m^2  +  |xy_i - xy_c|^2 / S^2  +  v_i v_c (ln z_i - ln_z_c)^2 / s_z^2
//
// with m = compactness, S = the grid step, s_z = depth_scale, v = 1 where depth is valid.
// The depth term compares log depth: ln(z_i / z_c) ~ (z_i - z_c) / z_c is a relative
// difference, symmetric in the two depths, so one scale serves a 1 m jump at 1 m and a 4 m jump
// at 4 m (and Kinect's noise, roughly proportional to depth, weighs the same near and far). A
// pixel without depth (0 or non-finite), or a centre none of whose pixels has depth, drops the
// term and is placed by colour and position alone.
//
// Steps: (1) Lab from the 8-bit RGB by OpenCV's integer (bit-exact) conversion, rescaled to
// L in [0, 100] and a, b in [-128, 127]. (2) Seeds on a regular grid of nx = round(w / S0) by
// ny = round(h / S0) cells (S0 = region_size), each at its cell centre; the steps are
// sx = w / nx, sy = h / ny and S = sqrt(sx * sy) ~ S0. Each seed then moves to the lowest-cost
// pixel of its 3x3 neighbourhood (SLIC's seed perturbation), where the cost is the boundary
// map when one is given and otherwise the squared central-difference gradient of the feature,
// weighted like D^2. The boundary map is used only here: a per-pixel term added to D^2 is the
// same for every candidate centre and cannot change an assignment. (3) `iterations` rounds of:
// every pixel within ceil(sx) columns and ceil(sy) rows of a centre takes the nearest such
// centre by D^2 (ties to the earlier centre; a pixel no window reaches keeps its label), then
// every centre moves to the mean feature of its pixels (a centre that lost all pixels stays).
// (4) Connectivity: the 4-connected components of the labels are found; a component smaller
// than min_size_fraction * S^2 pixels is merged into the adjacent component closest in mean
// colour and log depth (smallest first, repeated while the merged region is still small; ties
// to the lower component); every other component becomes a superpixel of its own. (5)
// Superpixels are numbered 0..count-1 in raster order of their first pixel. Every superpixel is
// one 4-connected region.
//
// Arithmetic is single-threaded in a fixed order (float distances, double sums), with no
// randomness: the same input gives bit-identical labels.
//
// Thread-safety: every function is reentrant; all scratch is local to the call.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include <opencv2/core.hpp>

#include "lib/core/status.h"

namespace hs {

struct SuperpixelOptions {
  // Target superpixel side S: the grid step of the seeds, so count ~ w * h / S^2 (before
  // connectivity enforcement). Pixels, in [1, 10000]. Default 10 (~780 superpixels at 320x240
  // of ~100 pixels each: CPMC's graph shrinks 100x).
  int region_size = 10;

  // SLIC's compactness m: the Lab distance that costs as much as a spatial offset of S.
  // Larger values give more regular, less boundary-adherent superpixels. CIELab units (L in
  // [0, 100]), in (0, 1000], finite. Default 10 (the paper's choice for Lab). On five NYU
  // frames at 320x240, S = 10, m = 5 raises boundary recall from 0.90 to 0.93 and lowers the
  // undersegmentation error from 0.153 to 0.146, for 10% more boundary length.
  double compactness = 10.0;

  // The relative depth difference |ln(z_i / z_c)| that costs as much as a spatial offset of S.
  // Unitless (0.1 ~ a 10% depth jump), in (0, 100], finite. Default 0.1: a 1 m -> 1.5 m
  // occlusion is as far as an offset of 4 S, Kinect noise (~1% of depth) as 0.1 S, and a floor
  // seen at a grazing angle (~2% per pixel, 20% across S = 10) as 2 S, so such a floor is cut
  // into somewhat elongated strips. 0.05 and 0.2 measured no better on the NYU frames.
  double depth_scale = 0.1;

  // Number of assign / update rounds. In [1, 100]. Default 10 (the paper's; SLIC's residual
  // is small after ~4 and the labels change little after 10).
  int iterations = 10;

  // Connected components smaller than min_size_fraction * S^2 pixels are merged into a
  // neighbour. Unitless, in [0, 4]. Default 0.25 (SLIC's S^2 / 4); 0 keeps every component.
  double min_size_fraction = 0.25;

  // Whether seeds move to the lowest-cost pixel of their 3x3 neighbourhood (see the file
  // comment). Default true.
  bool perturb_seeds = true;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

struct Superpixels {
  cv::Mat labels;  // CV_32SC1 of the input size, values 0..count-1 (see the file comment)
  int count = 0;   // number of superpixels, >= 1
};

// rgb: CV_8UC3 in R, G, B order, non-empty. depth: CV_32FC1 metres of the same size, 0 or
// non-finite = missing; may be empty (colour and position only). boundary: CV_32FC1 of the same
// size, a boundary probability in [0, 1] (non-finite reads as 1); may be empty. Errors
// (InvalidArgument, "options: <field>: ...", "rgb: ...", "depth: ..." or "boundary: ..."):
// options out of range, an empty or wrongly typed image, a size that differs from rgb's, a
// negative depth.
StatusOr<Superpixels> ComputeSuperpixels(const cv::Mat& rgb, const cv::Mat& depth,
                                         const cv::Mat& boundary,
                                         const SuperpixelOptions& options = {});

// Weights of the pixel pairs of a grid graph, one image per forward direction: element (y, x)
// of `right` is the weight of the pair ((x, y), (x + 1, y)), of `down` of ((x, y), (x, y + 1)),
// of `down_right` of ((x, y), (x + 1, y + 1)), of `down_left` of ((x, y), (x - 1, y + 1)).
// Each is CV_32FC1 of the labels' size, or empty for a direction the graph does not have (a
// 4-connected graph leaves the diagonals empty). Elements whose pair leaves the image are
// ignored.
struct PixelPairWeights {
  cv::Mat right;
  cv::Mat down;
  cv::Mat down_right;
  cv::Mat down_left;
};

// One pair of adjacent superpixels.
struct SuperpixelEdge {
  int a = 0;            // label, a < b
  int b = 0;            // label
  double weight = 0;    // sum of the weights of the pixel pairs between a and b
  int pixel_pairs = 0;  // number of those pixel pairs (over the non-empty directions)
};

// The pixel pairs (in the directions given) whose labels differ, accumulated per unordered
// label pair, sorted by (a, b). Sums are in double, in raster order. O(pixels) with a hash table
// over the label pairs. labels: CV_32SC1, values in [0, count). Errors (InvalidArgument): a
// wrongly typed labels image or weight image, a weight image of another size, a label out of
// range, count < 1.
StatusOr<std::vector<SuperpixelEdge>> ContractPixelEdges(const cv::Mat& labels, int count,
                                                         const PixelPairWeights& weights);

// Per label, the sum (in double, in raster order) of `image` (CV_32FC1 or CV_64FC1, the labels'
// size) over its pixels. Errors as ContractPixelEdges, naming "image".
StatusOr<std::vector<double>> SumPerLabel(const cv::Mat& labels, int count, const cv::Mat& image);

// Per label, its number of pixels. Errors as ContractPixelEdges.
StatusOr<std::vector<int>> PixelCountPerLabel(const cv::Mat& labels, int count);

// The pixel mask of a superpixel selection: CV_8UC1 of the labels' size, 255 where
// selected[label] != 0, else 0. selected.size() must equal count. Errors as ContractPixelEdges,
// naming "selected" for a size mismatch.
StatusOr<cv::Mat> MaskFromSelection(const cv::Mat& labels, int count,
                                    std::span<const uint8_t> selected);

}  // namespace hs
