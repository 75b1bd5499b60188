// gPb-style boundaries for one RGB-D frame: the cues of each modality and their combination.
//
// Cues. Colour: oriented chi-squared histogram gradients (lib/boundary/oriented_gradient.h) of
// the CIELab L, a, b and texton channels (lib/boundary/channels.h) at each radius; depth: those
// of the depth-residual channel (depth against its smoothed self, so slanted planes make no
// edges) and the surface-normal channel. Each modality adds the
// spectral cue (lib/boundary/spectral.h) computed from the mean of its local cues on a grid
// shrunk by `spectral_downsample`, brought back to the working size. A cue is a response per
// orientation, in [0, 1].
//
// Combination. At each pixel the dominant orientation is the argmax over orientations of the
// mean of all cues of both modalities (one orientation map for the frame); a modality's boundary
// probability is 1 / (1 + exp(-(bias + sum_c w_c * cue_c(dominant orientation)))), with weights
// learned by logistic regression (lib/pipeline/boundary_stage.h) or the built-in default.
// gPb_rgbd = rgb_weight * gPb_rgb + (1 - rgb_weight) * gPb_depth (the paper: 0.3).
//
// Everything runs at the size of the images given; the stage shrinks frames first.
// Determinism: the texton clustering is seeded by `seed`; same input and seed, same bytes.
// Thread-safety: all functions are reentrant.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "lib/core/status.h"

namespace hs {

struct GpbOptions {
  // Orientations over [0, pi). Count, >= 2. Default 8.
  int num_orientations = 8;
  // Half-disc radii of the local cues in pixels of the given images; empty = the
  // oriented-gradient defaults. Default empty.
  std::vector<int> radii;
  // Eigenvectors of the spectral cue (the constant one excluded); 0 = no spectral cue.
  // Count, >= 0. Default 16.
  int num_eigenvectors = 16;
  // The spectral cue's grid is the given size divided by this. Factor, >= 1. Default 2.
  int spectral_downsample = 2;
  // Seed of the texton clustering. Default 1.
  uint64_t seed = 1;

  Status Check() const;
};

// Camera of the depth image as given (already scaled to its size).
struct GpbCamera {
  double fx = 0, fy = 0, cx = 0, cy = 0;  // pixels
};

// The cues of one modality: responses[c][o] is cue c at orientation o * pi / num_orientations,
// CV_32FC1 of the image size, in [0, 1].
struct BoundaryCues {
  std::vector<std::string> names;
  std::vector<std::vector<cv::Mat>> responses;
};

// Where the time went, in milliseconds (one call).
struct GpbTimings {
  double channels_ms = 0;   // channel quantisation (Lab, textons; depth, normals)
  double gradients_ms = 0;  // oriented histogram gradients
  double spectral_ms = 0;   // affinity, eigenvectors and their gradients
};

// Scratch memory kept between frames by a caller that computes many (one per thread): on the
// project's VMs touching fresh memory costs ~4 ms per MB, as much as the arithmetic, and a
// frame's cues are tens of MB. Not thread-safe.
struct GpbWorkspace;
std::unique_ptr<GpbWorkspace, void (*)(GpbWorkspace*)> NewGpbWorkspace();

// `rgb`: CV_8UC3 in R, G, B order. `cues` is overwritten, reusing its images' memory when they
// have the right size (clone what must outlive the next call). Adds to `timings` when given.
Status ComputeRgbCues(const cv::Mat& rgb, const GpbOptions& options, GpbWorkspace& workspace,
                      BoundaryCues* cues, GpbTimings* timings = nullptr);
// `depth`: CV_32FC1 metres, 0 or non-finite = missing (masked, never filled).
Status ComputeDepthCues(const cv::Mat& depth, const GpbCamera& camera, const GpbOptions& options,
                        GpbWorkspace& workspace, BoundaryCues* cues, GpbTimings* timings = nullptr);

// The same with fresh memory.
StatusOr<BoundaryCues> ComputeRgbCues(const cv::Mat& rgb, const GpbOptions& options,
                                      GpbTimings* timings = nullptr);
StatusOr<BoundaryCues> ComputeDepthCues(const cv::Mat& depth, const GpbCamera& camera,
                                        const GpbOptions& options, GpbTimings* timings = nullptr);

// The dominant orientation per pixel (CV_8UC1 index) over the cues of all `modalities`.
cv::Mat DominantOrientation(const std::vector<const BoundaryCues*>& modalities);

// One modality's probability of boundary (CV_32FC1 in (0, 1)) with `weights` (one per cue) and
// `bias`, the cues taken at `orientation`. InvalidArgument on a weight count mismatch.
StatusOr<cv::Mat> CombineCues(const BoundaryCues& cues, const cv::Mat& orientation,
                              const std::vector<double>& weights, double bias);

// The names of the cues ComputeRgbCues / ComputeDepthCues return for `options`, in order.
std::vector<std::string> RgbCueNames(const GpbOptions& options);
std::vector<std::string> DepthCueNames(const GpbOptions& options);

// The built-in weights for `num_cues` cues: every cue alike, scaled so that a pixel whose cues
// all read 0.3 is at p = 0.5 and one at 0 is at p ~ 0.05 (the cues' typical values on and off
// edges).
void DefaultCueWeights(int num_cues, std::vector<double>* weights, double* bias);

// Non-maximum suppression of a boundary map across its edges: a pixel is kept when its value
// is at least the (bilinearly interpolated) values one pixel away on both sides, along the
// normal of its orientation o (the edge runs along (cos t, -sin t), t = o * pi /
// num_orientations, so the normal is (sin t, cos t)); others become 0. The thin map is what the
// boundary benchmark measures, as gPb's is.
cv::Mat NonMaxSuppressed(const cv::Mat& probability, const cv::Mat& orientation,
                         int num_orientations);

// The values of every cue at pixel (x, y) at its orientation (for training samples).
void CueVector(const BoundaryCues& cues, const cv::Mat& orientation, int x, int y,
               std::vector<float>* out);

}  // namespace hs
