// The colour-depth unary of CPMC-RGBD. See cpmc_unary.h.
#include "lib/segment/cpmc_unary.h"

#include <algorithm>
#include <limits>

#include <opencv2/imgproc.hpp>

namespace hs::cpmc_detail {

PixelFeatures FeaturesOf(const cv::Mat& rgb, const cv::Mat& depth) {
  PixelFeatures f;
  f.width = rgb.cols;
  f.height = rgb.rows;
  cv::Mat rgb_f, lab;
  rgb.convertTo(rgb_f, CV_32FC3, 1.0 / 255.0);
  cv::cvtColor(rgb_f, lab, cv::COLOR_RGB2Lab);  // L in [0, 100], a and b about +-100
  const size_t n = static_cast<size_t>(f.width) * f.height;
  f.lab.resize(3 * n);
  f.depth.resize(n);
  for (int y = 0; y < f.height; ++y) {
    const cv::Vec3f* row = lab.ptr<cv::Vec3f>(y);
    const float* d = depth.ptr<float>(y);
    for (int x = 0; x < f.width; ++x) {
      const size_t i = static_cast<size_t>(y) * f.width + x;
      for (int c = 0; c < 3; ++c) f.lab[3 * i + c] = row[x][c] / 100.0f;
      f.depth[i] = std::isfinite(d[x]) && d[x] > 0 ? d[x] : 0.0f;
    }
  }
  return f;
}

// k-means (Lloyd) over the pixels `pixels` in the weighted space (alpha * Lab, (1 - alpha) * D),
// from the farthest-point initialisation (the first centre is the pixel nearest the mean).
// Pixels with depth are clustered when there are any; the others then do not count.
std::vector<Centre> KMeansModel(const PixelFeatures& f, const std::vector<int>& all_pixels,
                                const CpmcOptions& options) {
  std::vector<int> with_depth;
  for (int p : all_pixels)
    if (f.depth[p] > 0) with_depth.push_back(p);
  const bool use_depth = !with_depth.empty();
  const std::vector<int>& source = use_depth ? with_depth : all_pixels;
  std::vector<int> pixels;
  const size_t stride =
      std::max<size_t>(1, (source.size() + options.kmeans_max_points - 1) / options.kmeans_max_points);
  for (size_t i = 0; i < source.size(); i += stride) pixels.push_back(source[i]);
  if (pixels.empty()) return {};

  const float a = static_cast<float>(options.alpha);
  const int dims = use_depth ? 4 : 3;
  auto point = [&](int p, float* out) {
    for (int c = 0; c < 3; ++c) out[c] = (use_depth ? a : 1.0f) * f.lab[3 * p + c];
    if (use_depth) out[3] = (1 - a) * f.depth[p];
  };
  const size_t n = pixels.size();
  std::vector<float> x(n * dims);
  for (size_t i = 0; i < n; ++i) point(pixels[i], &x[i * dims]);
  auto dist2 = [&](const float* p, const float* q) {
    float s = 0;
    for (int c = 0; c < dims; ++c) s += (p[c] - q[c]) * (p[c] - q[c]);
    return s;
  };

  const int k = static_cast<int>(std::min<size_t>(options.kmeans_k, n));
  std::vector<float> centres(static_cast<size_t>(k) * dims, 0.0f);
  {
    std::vector<double> mean(dims, 0.0);
    for (size_t i = 0; i < n; ++i)
      for (int c = 0; c < dims; ++c) mean[c] += x[i * dims + c];
    std::vector<float> m(dims);
    for (int c = 0; c < dims; ++c) m[c] = static_cast<float>(mean[c] / n);
    size_t first = 0;
    float best = std::numeric_limits<float>::max();
    for (size_t i = 0; i < n; ++i) {
      const float d = dist2(&x[i * dims], m.data());
      if (d < best) best = d, first = i;
    }
    std::copy_n(&x[first * dims], dims, centres.data());
    std::vector<float> nearest(n, std::numeric_limits<float>::max());
    for (int j = 1; j < k; ++j) {
      size_t far = 0;
      float far_d = -1;
      for (size_t i = 0; i < n; ++i) {
        nearest[i] = std::min(nearest[i], dist2(&x[i * dims], &centres[(j - 1) * dims]));
        if (nearest[i] > far_d) far_d = nearest[i], far = i;
      }
      std::copy_n(&x[far * dims], dims, &centres[static_cast<size_t>(j) * dims]);
    }
  }
  std::vector<int> assign(n, 0);
  std::vector<double> sums(static_cast<size_t>(k) * dims);
  std::vector<int> counts(k);
  for (int it = 0; it < options.kmeans_iterations; ++it) {
    bool changed = it == 0;
    for (size_t i = 0; i < n; ++i) {
      int best_j = 0;
      float best = std::numeric_limits<float>::max();
      for (int j = 0; j < k; ++j) {
        const float d = dist2(&x[i * dims], &centres[static_cast<size_t>(j) * dims]);
        if (d < best) best = d, best_j = j;
      }
      if (assign[i] != best_j) changed = true;
      assign[i] = best_j;
    }
    if (!changed) break;
    std::fill(sums.begin(), sums.end(), 0.0);
    std::fill(counts.begin(), counts.end(), 0);
    for (size_t i = 0; i < n; ++i) {
      ++counts[assign[i]];
      for (int c = 0; c < dims; ++c) sums[assign[i] * dims + c] += x[i * dims + c];
    }
    for (int j = 0; j < k; ++j)
      if (counts[j] > 0)
        for (int c = 0; c < dims; ++c)
          centres[static_cast<size_t>(j) * dims + c] = static_cast<float>(sums[j * dims + c] / counts[j]);
  }
  std::vector<Centre> model(k);
  for (int j = 0; j < k; ++j) {
    const float* c = &centres[static_cast<size_t>(j) * dims];
    for (int d = 0; d < 3; ++d) model[j].lab[d] = use_depth ? c[d] / a : c[d];
    if (use_depth) {
      model[j].depth = c[3] / (1 - a);
      model[j].has_depth = true;
    }
  }
  // alpha = 0 or 1 makes the weighted space degenerate in one part; the centres then come from
  // the cluster means directly.
  if (use_depth && (a <= 0 || a >= 1)) {
    std::vector<double> s(static_cast<size_t>(k) * 4, 0.0);
    std::vector<int> cnt(k, 0);
    for (size_t i = 0; i < n; ++i) {
      const int p = pixels[i];
      ++cnt[assign[i]];
      for (int d = 0; d < 3; ++d) s[assign[i] * 4 + d] += f.lab[3 * p + d];
      s[assign[i] * 4 + 3] += f.depth[p];
    }
    for (int j = 0; j < k; ++j)
      if (cnt[j] > 0) {
        for (int d = 0; d < 3; ++d) model[j].lab[d] = static_cast<float>(s[j * 4 + d] / cnt[j]);
        model[j].depth = static_cast<float>(s[j * 4 + 3] / cnt[j]);
      }
  }
  return model;
}

// min_j d(i, c_j) for every pixel, as a CV_32FC1 image.
cv::Mat NearestCentreDistance(const PixelFeatures& f, const std::vector<Centre>& model,
                              float alpha) {
  cv::Mat out(f.height, f.width, CV_32FC1);
  float* o = out.ptr<float>();
  const size_t n = static_cast<size_t>(f.width) * f.height;
  for (size_t i = 0; i < n; ++i) {
    float best = std::numeric_limits<float>::max();
    for (const Centre& c : model) best = std::min(best, Distance(f, i, c, alpha));
    o[i] = model.empty() ? 0.0f : best;
  }
  return out;
}

bool OnBorder(CpmcBorder border, int x, int y, int width, int height, int band) {
  const bool left = x < band, right = x >= width - band, top = y < band,
             bottom = y >= height - band;
  switch (border) {
    case CpmcBorder::kAll: return left || right || top || bottom;
    case CpmcBorder::kNoBottom: return left || right || top;
    case CpmcBorder::kNoTop: return left || right || bottom;
    case CpmcBorder::kNoLeft: return right || top || bottom;
    case CpmcBorder::kNoRight: return left || top || bottom;
  }
  return false;
}

PixelPairWeights BoundaryPairWeights(const cv::Mat& b, const CpmcOptions& options) {
  const cv::Size size = b.size();
  const int width = b.cols, height = b.rows;
  cv::Mat right(size, CV_32FC1, cv::Scalar(0)), down(size, CV_32FC1, cv::Scalar(0)),
      down_right(size, CV_32FC1, cv::Scalar(0)), down_left(size, CV_32FC1, cv::Scalar(0));
  const float inv_sigma = static_cast<float>(1.0 / options.sigma_sq);
  const float w = static_cast<float>(options.pairwise_weight);
  const float w_diag = static_cast<float>(options.pairwise_weight / std::sqrt(2.0));
  auto g = [&](float p, float q) {
    float m = std::max(p, q);
    if (!std::isfinite(m)) m = 1.0f;
    return std::exp(-std::clamp(m, 0.0f, 1.0f) * inv_sigma);
  };
  for (int y = 0; y < height; ++y) {
    const float* row = b.ptr<float>(y);
    const float* next = y + 1 < height ? b.ptr<float>(y + 1) : nullptr;
    for (int x = 0; x < width; ++x) {
      if (x + 1 < width) right.at<float>(y, x) = w * g(row[x], row[x + 1]);
      if (next) {
        down.at<float>(y, x) = w * g(row[x], next[x]);
        if (x + 1 < width) down_right.at<float>(y, x) = w_diag * g(row[x], next[x + 1]);
        if (x > 0) down_left.at<float>(y, x) = w_diag * g(row[x], next[x - 1]);
      }
    }
  }
  return PixelPairWeights{right, down, down_right, down_left};
}

}  // namespace hs::cpmc_detail
