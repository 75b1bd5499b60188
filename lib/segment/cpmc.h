// CPMC-RGBD: figure-ground segments by constrained parametric min-cuts on an RGB-D image
// (Carreira and Sminchisescu, CVPR 2010; extended to depth by Lin, Fidler and Urtasun, ICCV 2013).
//
// For each foreground seed and each background-seed variant, the energy over labels x (1 =
// figure) is
//   E_lambda(x) = sum_u D_lambda(x_u) + sum_{(u,v)} V(x_u, x_v),
//   D_lambda(x_u = 0) = inf for a foreground-seed pixel, f(u) + lambda otherwise;
//   D_lambda(x_u = 1) = inf for a background-seed pixel, 0 otherwise;
//   V(x_u, x_v) = [x_u != x_v] * pairwise_weight * g(u, v) / |u - v|,
//   g(u, v) = exp(-max(b(u), b(v)) / sigma_sq), b = gPb_rgbd, over 8-connected pixel pairs (the
//   diagonal pairs weigh 1 / sqrt 2, so a cut's cost is about its length);
//   f(u) = ln p_f(u) - ln p_b(u), p_f(u) = exp(-gamma * min_j d(u, c_j)) with c_j the k-means
//   centres of the seed region's pixels, d(u, c) = alpha * |I(u) - I_c|_1 + (1 - alpha) *
//   |D(u) - D_c|, I the CIELab colour / 100 and D the depth in metres (pixels without depth use
//   the colour term alone, weighted 1).
//   p_b is the same model built from the background seed's pixels (the frame border of the
//   variant): f is then the log-ratio of the two nearest-centre likelihoods, so a pixel that
//   looks like the border leans to the ground and one that looks like the seed to the figure.
// CPMC's uniform unary (f = 0) is the second family: there only the seeds, lambda and the
// boundaries shape the segment. Of every cut only the connected part holding the seed is kept
// (a figure is one region; the unary alone would add every far pixel of the seed's colour).
// Increasing lambda makes the figure grow; its minimum cuts are nested. Each seed and variant is
// solved on one graph whose flow and search trees are reused across the lambda schedule
// (lib/segment/max_flow.h). Every distinct cut of every problem is a segment.
//
// The graph. Pixels may be grouped into nodes (superpixels, lib/segment/superpixels.h): the
// energy is then minimised over the labelings constant on each node, with a node's unary the sum
// of its pixels' and an edge's capacity the sum over the pixel pairs across it; one node per
// pixel gives CPMC's pixel graph. A seed is a small square of pixels (seed_size); its nodes are
// the nodes of those pixels, and its region (the colour model's pixels) all of their pixels.
//
// Deterministic: no randomness (k-means starts from the farthest-point initialisation).
// Thread-safety: reentrant; each call owns its graphs.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "lib/core/status.h"

namespace hs {

// Which frame-border pixels are background seeds in a variant (CPMC's frame seeds).
enum class CpmcBorder : uint8_t {
  kAll,       // all four sides
  kNoBottom,  // left, top, right: objects cut by the bottom of the image (tables, beds)
  kNoTop,     // left, bottom, right
  kNoLeft,    // top, right, bottom
  kNoRight,   // top, left, bottom
};
// "all", "no_bottom", "no_top", "no_left", "no_right".
StatusOr<CpmcBorder> ParseCpmcBorder(const std::string& name);
const char* CpmcBorderName(CpmcBorder border);

struct CpmcOptions {
  // Foreground seeds on a grid x grid lattice, the seed (i, j) centred at ((i + 1) / (grid + 1)
  // of the width, (j + 1) / (grid + 1) of the height). Count, >= 1. Default 9 (CPMC's is 5x5).
  int grid = 9;
  // Side of each seed square. Pixels, >= 1. Default 3.
  int seed_size = 3;
  // Background-seed variants; each seed is solved once per variant. Non-empty. Default all,
  // no_bottom.
  std::vector<CpmcBorder> borders = {CpmcBorder::kAll, CpmcBorder::kNoBottom};
  // Width of the frame-border band that is background seed. Pixels, >= 1. Default 2.
  int border_width = 2;
  // Colour weight alpha of the unary's distance (1 - alpha weighs depth). In [0, 1]. Default 0.5.
  double alpha = 0.5;
  // gamma of p_f and p_b. 1 / distance unit, > 0. Default 10.
  double gamma = 10.0;
  // k-means centres of a seed region's and of a border's pixels. Count, >= 1. Default 5.
  int kmeans_k = 5;
  // Lloyd iterations of that k-means. Count, >= 1. Default 10.
  int kmeans_iterations = 10;
  // Most pixels a k-means sees (an evenly strided subset). Count, >= 1. Default 2000.
  int kmeans_max_points = 2000;
  // sigma^2 of g(u, v). Unitless (gPb is a probability), > 0. Default 0.1.
  double sigma_sq = 0.1;
  // Scale of the pairwise term against the unary (nats per pixel of cut). >= 0. Default 20.
  double pairwise_weight = 20.0;
  // The lambda schedule of the colour-depth unary, strictly increasing (nats per pixel).
  // Default 14 values from -3 to 5: lambda_i = -3 + 8 * (i / 13)^2, denser where segments are
  // small. Empty = no colour-depth problems.
  std::vector<double> lambdas = DefaultCpmcLambdas();
  // The lambda schedule of CPMC's uniform unary (f = 0: only the seeds, lambda and the
  // pairwise term), strictly increasing, > 0. Empty = no uniform problems. Default empty.
  std::vector<double> uniform_lambdas;
  // CPMC's subframes: foreground seeds on a subframe_grid x subframe_grid lattice (placed as
  // `grid`'s), each solved once per scale with the outside of a rectangle centred on it as
  // background: the rectangle is `scale` of the image's width and height, clipped to the image,
  // and its nodes are those whose centre lies inside it, at least border_width pixels from its
  // edge. The background's colour-depth model is the k-means of the rectangle's band of
  // 2 * border_width pixels; a node's unary takes it at its mean colour and depth (its area
  // times the mean's distance to the nearest centre, for the seed's model and the band's). A subframe problem is solved on its rectangle's nodes alone (the
  // pairwise terms to the outside become costs of the figure), so it costs about `scale`^2 of
  // a frame problem. Each uses the lambda schedule of the colour-depth unary. Empty scales = no
  // subframes. Scales in (0, 1], strictly increasing; subframe_grid >= 1. Defaults empty, 12.
  std::vector<double> subframe_scales;
  int subframe_grid = 12;
  // Segments with fewer pixels are dropped. Pixels, >= 1. Default 60 (0.08% of 320x240).
  int min_area = 60;
  // Segments covering more than this fraction of the image are dropped. In (0, 1]. Default 0.8.
  double max_area_fraction = 0.8;

  Status Check() const;
  static std::vector<double> DefaultCpmcLambdas();
};

struct CpmcInput {
  cv::Mat rgb;       // CV_8UC3, R, G, B
  cv::Mat depth;     // CV_32FC1 metres, 0 = missing; same size
  cv::Mat boundary;  // CV_32FC1 gPb_rgbd in [0, 1]; same size
  // CV_32SC1 node of each pixel, 0..num_nodes-1 (superpixels); empty = one node per pixel.
  cv::Mat nodes;
  int num_nodes = 0;
};

struct CpmcSegment {
  std::vector<int> nodes;  // the figure's nodes, ascending
  int64_t area = 0;        // pixels
  int seed = 0;            // seed index j * grid + i (of subframe_grid for a subframe)
  CpmcBorder border = CpmcBorder::kAll;
  int subframe = -1;       // index into subframe_scales, -1 for a frame problem
  bool uniform = false;    // from the uniform unary (else the colour-depth one)
  double lambda = 0;       // the smallest lambda of the schedule giving this cut in its problem
  double energy = 0;       // E_lambda at that lambda, seed and border infinities excluded
  double cut = 0;          // the pairwise part of the energy (the cut's boundary cost)
};

// Where the time went, in milliseconds (adds up over calls).
struct CpmcTimings {
  double models_ms = 0;    // colour/depth features, k-means, unaries
  double graph_ms = 0;     // pairwise weights and their contraction onto nodes
  double max_flow_ms = 0;  // parametric min-cuts
  double collect_ms = 0;   // deduplication
  int64_t problems = 0;    // seed x border problems solved
  int64_t cuts = 0;        // cuts found (before deduplication)
};

// The distinct segments (by node set) of all problems, in problem order (the frame problems by
// seed, then border; then the subframe problems by seed, then scale), then lambda. A seed whose nodes touch a background seed is skipped for that variant.
// Errors: options out of range, images of wrong type or size (naming the field).
StatusOr<std::vector<CpmcSegment>> ComputeCpmcSegments(const CpmcInput& input,
                                                       const CpmcOptions& options,
                                                       CpmcTimings* timings = nullptr);

}  // namespace hs
