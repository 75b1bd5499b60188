// The colour-depth unary of CPMC-RGBD (lib/segment/cpmc.cc): per-pixel features, k-means
// models of seed pixels and their distances, and the image borders. Shared with the max-flow
// comparison of make bench (bench/maxflow_compare.cc), which builds the same graphs.
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include <opencv2/core.hpp>

#include "lib/segment/cpmc.h"
#include "lib/segment/superpixels.h"

namespace hs::cpmc_detail {

// Per-pixel features of the unary: CIELab / 100 and depth (metres, 0 = missing).
struct PixelFeatures {
  int width = 0, height = 0;
  std::vector<float> lab;    // 3 per pixel
  std::vector<float> depth;  // 1 per pixel
};

// A colour-depth model: k-means centres of a set of pixels.
struct Centre {
  float lab[3] = {0, 0, 0};
  float depth = 0;
  bool has_depth = false;
};

// The unary's distance of pixel i to centre c (see cpmc.h).
inline float Distance(const PixelFeatures& f, size_t i, const Centre& c, float alpha) {
  const float* p = &f.lab[3 * i];
  const float colour = std::abs(p[0] - c.lab[0]) + std::abs(p[1] - c.lab[1]) +
                       std::abs(p[2] - c.lab[2]);
  if (!c.has_depth || f.depth[i] <= 0) return colour;
  return alpha * colour + (1 - alpha) * std::abs(f.depth[i] - c.depth);
}

// The CIELab / 100 and depth of every pixel of an 8-bit BGR image and a CV_32F depth map.
PixelFeatures FeaturesOf(const cv::Mat& rgb, const cv::Mat& depth);

// k-means (Lloyd) over `all_pixels` in the weighted space (see cpmc.cc).
std::vector<Centre> KMeansModel(const PixelFeatures& f, const std::vector<int>& all_pixels,
                                const CpmcOptions& options);

// min_j d(i, c_j) for every pixel, as a CV_32FC1 image.
cv::Mat NearestCentreDistance(const PixelFeatures& f, const std::vector<Centre>& model,
                              float alpha);

// The pairwise weights of CPMC's pixel graph from a boundary map b (CV_32FC1, 0..1):
// pairwise_weight * exp(-max(b_p, b_q) / sigma_sq) to the right and down neighbours, and
// divided by sqrt 2 to the diagonal ones (a non-finite value counts as 1).
PixelPairWeights BoundaryPairWeights(const cv::Mat& b, const CpmcOptions& options);

// Whether pixel (x, y) is in the band of `border` (`band` pixels wide).
bool OnBorder(CpmcBorder border, int x, int y, int width, int height, int band);

}  // namespace hs::cpmc_detail
