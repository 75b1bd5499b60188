// Lab, texton, log-depth and normal channels. See channels.h.
// Thread-safety: reentrant; every buffer is local to the call.
#include "lib/boundary/channels.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <numbers>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "lib/core/rng.h"

namespace hs {

namespace {

// sRGB gamut extents of CIELab a* and b* (D65), the range their bins cover.
constexpr double kAMin = -86.2, kAMax = 98.3;
constexpr double kBMin = -107.9, kBMax = 94.5;

// Texton features: six per scale, two scales.
constexpr int kTextonPerScale = 6;
constexpr int kTextonDims = 2 * kTextonPerScale;

// As in oriented_gradient.cc: clones for AVX-512 and AVX2, no fused multiply-add, so every
// clone rounds alike.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define HS_CH_MULTIVERSION \
  __attribute__((target_clones("arch=x86-64-v4", "avx2", "default"), optimize("fp-contract=off")))
#else
#define HS_CH_MULTIVERSION
#endif

Status CheckRgb(const cv::Mat& rgb) {
  if (rgb.empty()) return Status::InvalidArgument("rgb: empty image");
  if (rgb.type() != CV_8UC3) {
    return Status::InvalidArgument("rgb: type must be CV_8UC3 (R, G, B), got type " +
                                   std::to_string(rgb.type()));
  }
  return Status::OK();
}

Status CheckDepth(const cv::Mat& depth) {
  if (depth.empty()) return Status::InvalidArgument("depth_m: empty image");
  if (depth.type() != CV_32FC1) {
    return Status::InvalidArgument("depth_m: type must be CV_32FC1 (metres), got type " +
                                   std::to_string(depth.type()));
  }
  return Status::OK();
}

Status CheckBins(const char* field, int bins) {
  if (bins < 2 || bins > 255) {
    return Status::InvalidArgument(std::string(field) + ": " + std::to_string(bins) +
                                   " is not in [2, 255]");
  }
  return Status::OK();
}

Status CheckNonNegative(const char* field, double v) {
  if (!std::isfinite(v) || v < 0.0) {
    return Status::InvalidArgument(std::string(field) + ": must be finite and >= 0");
  }
  return Status::OK();
}

inline bool ValidDepth(float z) { return std::isfinite(z) && z > 0.0f; }

// Bin of value v in [lo, hi] cut into `bins` equal parts, clamped.
int UniformBin(double v, double lo, double hi, int bins) {
  const int b = static_cast<int>(std::floor((v - lo) / (hi - lo) * bins));
  return std::clamp(b, 0, bins - 1);
}

// Normalised sampled Gaussian of `sigma`, cut at 3 sigma (at least radius 1).
std::vector<float> GaussianKernel(double sigma) {
  const int radius = std::max(1, static_cast<int>(std::ceil(3.0 * sigma)));
  std::vector<double> w(2 * radius + 1);
  double total = 0.0;
  for (int k = -radius; k <= radius; ++k) {
    w[k + radius] = std::exp(-0.5 * (k / sigma) * (k / sigma));
    total += w[k + radius];
  }
  std::vector<float> out(w.size());
  for (size_t k = 0; k < w.size(); ++k) out[k] = static_cast<float>(w[k] / total);
  return out;
}

// dst[i] = sum_k kernel[k] * src[i + (k - radius) * step] over n positions.
HS_CH_MULTIVERSION
void Convolve1D(const float* __restrict src, ptrdiff_t step, const float* __restrict kernel,
                int taps, float* __restrict dst, int n) {
  const int radius = taps / 2;
  for (int i = 0; i < n; ++i) dst[i] = 0.0f;
  for (int k = 0; k < taps; ++k) {
    const float w = kernel[k];
    const float* s = src + (k - radius) * step;
    for (int i = 0; i < n; ++i) dst[i] += w * s[i];
  }
}

// Separable Gaussian blur of a CV_32FC1 image with mirrored borders (the border pixel not
// repeated, OpenCV's BORDER_REFLECT_101). Written out, rather than cv::GaussianBlur, so that
// the result does not depend on OpenCV's dispatch or thread count.
cv::Mat GaussianBlur(const cv::Mat& src, double sigma) {
  const std::vector<float> kernel = GaussianKernel(sigma);
  const int taps = static_cast<int>(kernel.size()), radius = taps / 2;
  const int w = src.cols, h = src.rows;
  // Horizontal pass on a mirrored copy of each row, vertical pass on a mirrored stack of rows.
  cv::Mat horizontal(h + 2 * radius, w, CV_32FC1);
  std::vector<float> row(w + 2 * radius);
  auto mirror = [](int i, int n) {
    if (n == 1) return 0;
    const int period = 2 * (n - 1);
    i %= period;
    if (i < 0) i += period;
    return i < n ? i : period - i;
  };
  for (int y = 0; y < h; ++y) {
    const float* s = src.ptr<float>(y);
    for (int i = 0; i < w + 2 * radius; ++i) row[i] = s[mirror(i - radius, w)];
    Convolve1D(row.data() + radius, 1, kernel.data(), taps, horizontal.ptr<float>(y + radius), w);
  }
  for (int k = 0; k < radius; ++k) {
    horizontal.row(radius + mirror(-1 - k, h)).copyTo(horizontal.row(radius - 1 - k));
    horizontal.row(radius + mirror(h + k, h)).copyTo(horizontal.row(radius + h + k));
  }
  cv::Mat out(h, w, CV_32FC1);
  const ptrdiff_t step = static_cast<ptrdiff_t>(horizontal.step1());
  for (int y = 0; y < h; ++y) {
    Convolve1D(horizontal.ptr<float>(y + radius), step, kernel.data(), taps, out.ptr<float>(y),
               w);
  }
  return out;
}

// Adds to dist[i] the squared distance of point i (coordinates planes[d][i]) to `centre`.
HS_CH_MULTIVERSION
void SquaredDistances(const float* const* planes, int dims, const float* centre,
                      float* __restrict dist, int n) {
  for (int i = 0; i < n; ++i) dist[i] = 0.0f;
  for (int d = 0; d < dims; ++d) {
    const float c = centre[d];
    const float* __restrict p = planes[d];
    for (int i = 0; i < n; ++i) {
      const float e = p[i] - c;
      dist[i] += e * e;
    }
  }
}

HS_CH_MULTIVERSION
void KeepNearer(const float* __restrict dist, int label, float* __restrict best,
                int32_t* __restrict best_label, int n) {
  for (int i = 0; i < n; ++i) {
    const bool nearer = dist[i] < best[i];
    best[i] = nearer ? dist[i] : best[i];
    best_label[i] = nearer ? label : best_label[i];
  }
}

// Nearest centre (lowest index on ties) of each of n points given as `dims` planes; centres
// are k rows of dims floats. Blocked so that a block's planes stay in the L1 cache.
void AssignNearest(const std::vector<const float*>& planes, int n, const std::vector<float>& centres,
                   int k, std::vector<int32_t>& labels) {
  constexpr int kBlock = 1024;
  const int dims = static_cast<int>(planes.size());
  labels.resize(n);
  std::vector<float> dist(kBlock), best(kBlock);
  std::vector<const float*> block_planes(dims);
  for (int start = 0; start < n; start += kBlock) {
    const int m = std::min(kBlock, n - start);
    for (int d = 0; d < dims; ++d) block_planes[d] = planes[d] + start;
    int32_t* block_labels = labels.data() + start;
    SquaredDistances(block_planes.data(), dims, centres.data(), best.data(), m);
    std::fill(block_labels, block_labels + m, 0);
    for (int c = 1; c < k; ++c) {
      SquaredDistances(block_planes.data(), dims, centres.data() + static_cast<size_t>(c) * dims,
                       dist.data(), m);
      KeepNearer(dist.data(), c, best.data(), block_labels, m);
    }
  }
}

}  // namespace

Status LabChannelOptions::Check() const {
  HS_RETURN_IF_ERROR(CheckBins("l_bins", l_bins));
  HS_RETURN_IF_ERROR(CheckBins("a_bins", a_bins));
  HS_RETURN_IF_ERROR(CheckBins("b_bins", b_bins));
  HS_RETURN_IF_ERROR(CheckNonNegative("l_smoothing_sigma_bins", l_smoothing_sigma_bins));
  HS_RETURN_IF_ERROR(CheckNonNegative("ab_smoothing_sigma_bins", ab_smoothing_sigma_bins));
  return Status::OK();
}

StatusOr<LabChannels> ComputeLabChannels(const cv::Mat& rgb, const LabChannelOptions& options) {
  HS_RETURN_IF_ERROR(options.Check().WithContext("options"));
  HS_RETURN_IF_ERROR(CheckRgb(rgb));
  // OpenCV's 8-bit Lab: L = L* 255 / 100, a = a* + 128, b = b* + 128.
  cv::Mat lab;
  cv::cvtColor(rgb, lab, cv::COLOR_RGB2Lab);
  std::array<uint8_t, 256> l_lut, a_lut, b_lut;
  for (int v = 0; v < 256; ++v) {
    l_lut[v] = static_cast<uint8_t>(UniformBin(v * 100.0 / 255.0, 0.0, 100.0, options.l_bins));
    a_lut[v] = static_cast<uint8_t>(UniformBin(v - 128.0, kAMin, kAMax, options.a_bins));
    b_lut[v] = static_cast<uint8_t>(UniformBin(v - 128.0, kBMin, kBMax, options.b_bins));
  }
  LabChannels out;
  out.l = {cv::Mat(rgb.size(), CV_8UC1), options.l_bins, cv::Mat(), options.l_smoothing_sigma_bins};
  out.a = {cv::Mat(rgb.size(), CV_8UC1), options.a_bins, cv::Mat(), options.ab_smoothing_sigma_bins};
  out.b = {cv::Mat(rgb.size(), CV_8UC1), options.b_bins, cv::Mat(), options.ab_smoothing_sigma_bins};
  for (int y = 0; y < lab.rows; ++y) {
    const uint8_t* src = lab.ptr<uint8_t>(y);
    uint8_t* l = out.l.bins.ptr<uint8_t>(y);
    uint8_t* a = out.a.bins.ptr<uint8_t>(y);
    uint8_t* b = out.b.bins.ptr<uint8_t>(y);
    for (int x = 0; x < lab.cols; ++x) {
      l[x] = l_lut[src[3 * x]];
      a[x] = a_lut[src[3 * x + 1]];
      b[x] = b_lut[src[3 * x + 2]];
    }
  }
  return out;
}

Status TextonChannelOptions::Check() const {
  HS_RETURN_IF_ERROR(CheckBins("num_textons", num_textons));
  if (!(sigma_small >= 0.5 && sigma_small <= 20.0)) {
    return Status::InvalidArgument("sigma_small: must be in [0.5, 20]");
  }
  if (!(sigma_large >= 0.5 && sigma_large <= 20.0) || !(sigma_small < sigma_large)) {
    return Status::InvalidArgument("sigma_large: must be in [0.5, 20] and above sigma_small");
  }
  if (!(std::isfinite(contrast_constant) && contrast_constant > 0.0)) {
    return Status::InvalidArgument("contrast_constant: must be finite and > 0");
  }
  if (num_samples < num_textons || num_samples > 1000000) {
    return Status::InvalidArgument("num_samples: " + std::to_string(num_samples) +
                                   " is not in [num_textons, 1e6]");
  }
  if (kmeans_iterations < 0 || kmeans_iterations > 100) {
    return Status::InvalidArgument("kmeans_iterations: " + std::to_string(kmeans_iterations) +
                                   " is not in [0, 100]");
  }
  return Status::OK();
}

StatusOr<BinnedChannel> ComputeTextonChannel(const cv::Mat& rgb,
                                             const TextonChannelOptions& options) {
  HS_RETURN_IF_ERROR(options.Check().WithContext("options"));
  HS_RETURN_IF_ERROR(CheckRgb(rgb));
  const int w = rgb.cols, h = rgb.rows, n = w * h;
  const int k = options.num_textons;
  if (n < k) {
    return Status::InvalidArgument("rgb: " + std::to_string(n) +
                                   " pixels, fewer than options.num_textons");
  }

  cv::Mat grey8, grey;
  cv::cvtColor(rgb, grey8, cv::COLOR_RGB2GRAY);
  grey8.convertTo(grey, CV_32FC1, 1.0 / 255.0);
  const cv::Mat blurred[2] = {GaussianBlur(grey, options.sigma_small),
                              GaussianBlur(grey, options.sigma_large)};
  const float scales[2] = {static_cast<float>(options.sigma_small),
                           static_cast<float>(options.sigma_large)};
  const float inv_c = static_cast<float>(1.0 / options.contrast_constant);

  // The contrast-normalised features of pixel (x, y): six per scale, whose Euclidean distances
  // are those of the full bank (channels.h). One function for the sample and for the image, so
  // both see the same numbers; the image is featurised a block of pixels at a time, so no
  // full-size feature planes are ever allocated.
  const float sqrt2 = std::sqrt(2.0f), sqrt15 = std::sqrt(1.5f);
  auto features = [&](int x, int y, float* f) {
    const int xl = std::max(x - 1, 0), xr = std::min(x + 1, w - 1);
    const int yu = std::max(y - 1, 0), yd = std::min(y + 1, h - 1);
    float norm2 = 0.0f;
    for (int si = 0; si < 2; ++si) {
      const float* up = blurred[si].ptr<float>(yu);
      const float* mid = blurred[si].ptr<float>(y);
      const float* down = blurred[si].ptr<float>(yd);
      const float s1 = scales[si], s2 = s1 * s1;
      const float dxx = mid[xr] - 2.0f * mid[x] + mid[xl];
      const float dyy = down[x] - 2.0f * mid[x] + up[x];
      const float dxy = 0.25f * (down[xr] - down[xl] - up[xr] + up[xl]);
      float* g = f + si * kTextonPerScale;
      g[0] = sqrt2 * s1 * 0.5f * (mid[xr] - mid[xl]);
      g[1] = sqrt2 * s1 * 0.5f * (down[x] - up[x]);
      g[2] = s2 * dxx;
      g[3] = s2 * dyy;
      g[4] = sqrt2 * s2 * dxy;
      g[5] = sqrt15 * s2 * (dxx + dyy);
      for (int d = 0; d < kTextonPerScale; ++d) norm2 += g[d] * g[d];
    }
    // Contrast normalisation: |F| -> log(1 + |F| / c), direction kept.
    if (norm2 > 0.0f) {
      const float norm = std::sqrt(norm2);
      const float gain = std::log1p(norm * inv_c) / norm;
      for (int d = 0; d < kTextonDims; ++d) f[d] *= gain;
    }
  };

  // Seeded sample, k-means++ seeding, Lloyd iterations; double sums in sample order.
  Rng rng(options.seed);
  const int m = std::min(options.num_samples, n);
  std::vector<std::vector<float>> sample(kTextonDims, std::vector<float>(m));
  float f[kTextonDims];
  for (int j = 0; j < m; ++j) {
    const int i = static_cast<int>(rng.UniformInt(static_cast<uint64_t>(n)));
    features(i % w, i / w, f);
    for (int d = 0; d < kTextonDims; ++d) sample[d][j] = f[d];
  }
  std::vector<const float*> sample_planes(kTextonDims);
  for (int d = 0; d < kTextonDims; ++d) sample_planes[d] = sample[d].data();
  std::vector<float> centres(static_cast<size_t>(k) * kTextonDims);
  auto set_centre = [&](int c, int j) {
    for (int d = 0; d < kTextonDims; ++d) {
      centres[static_cast<size_t>(c) * kTextonDims + d] = sample[d][j];
    }
  };
  set_centre(0, static_cast<int>(rng.UniformInt(m)));
  std::vector<float> nearest(m), dist(m);
  SquaredDistances(sample_planes.data(), kTextonDims, centres.data(), nearest.data(), m);
  for (int c = 1; c < k; ++c) {
    double total = 0.0;
    for (int j = 0; j < m; ++j) total += nearest[j];
    int pick = 0;
    if (total > 0.0) {
      const double target = rng.Uniform() * total;
      double run = 0.0;
      pick = m - 1;
      for (int j = 0; j < m; ++j) {
        run += nearest[j];
        if (run > target && nearest[j] > 0.0f) {
          pick = j;
          break;
        }
      }
    }
    // With every sample already on a centre (a flat image) the rest repeat sample 0; ties
    // go to the lowest index, so those copies never win a pixel.
    set_centre(c, pick);
    SquaredDistances(sample_planes.data(), kTextonDims,
                     centres.data() + static_cast<size_t>(c) * kTextonDims, dist.data(), m);
    for (int j = 0; j < m; ++j) nearest[j] = std::min(nearest[j], dist[j]);
  }
  std::vector<int32_t> labels, previous;
  for (int it = 0; it < options.kmeans_iterations; ++it) {
    AssignNearest(sample_planes, m, centres, k, labels);
    if (labels == previous) break;
    std::vector<double> sums(static_cast<size_t>(k) * kTextonDims, 0.0);
    std::vector<int> counts(k, 0);
    for (int j = 0; j < m; ++j) {
      const int c = labels[j];
      ++counts[c];
      for (int d = 0; d < kTextonDims; ++d) {
        sums[static_cast<size_t>(c) * kTextonDims + d] += sample[d][j];
      }
    }
    for (int c = 0; c < k; ++c) {
      if (counts[c] == 0) continue;  // an empty cluster keeps its centre
      for (int d = 0; d < kTextonDims; ++d) {
        centres[static_cast<size_t>(c) * kTextonDims + d] =
            static_cast<float>(sums[static_cast<size_t>(c) * kTextonDims + d] / counts[c]);
      }
    }
    previous.swap(labels);
  }

  BinnedChannel out;
  out.num_bins = k;
  out.bins.create(h, w, CV_8UC1);
  // Label the image a few rows at a time (the block's planes stay in the L1/L2 cache).
  const int block_rows = std::max(1, 2048 / w);
  std::vector<std::vector<float>> block(kTextonDims, std::vector<float>(block_rows * w));
  std::vector<const float*> block_planes(kTextonDims);
  for (int d = 0; d < kTextonDims; ++d) block_planes[d] = block[d].data();
  for (int y0 = 0; y0 < h; y0 += block_rows) {
    const int y1 = std::min(h, y0 + block_rows);
    for (int y = y0; y < y1; ++y) {
      for (int x = 0; x < w; ++x) {
        features(x, y, f);
        const size_t j = static_cast<size_t>(y - y0) * w + x;
        for (int d = 0; d < kTextonDims; ++d) block[d][j] = f[d];
      }
    }
    AssignNearest(block_planes, (y1 - y0) * w, centres, k, labels);
    for (int y = y0; y < y1; ++y) {
      uint8_t* row = out.bins.ptr<uint8_t>(y);
      for (int x = 0; x < w; ++x) row[x] = static_cast<uint8_t>(labels[static_cast<size_t>(y - y0) * w + x]);
    }
  }
  return out;
}

Status DepthChannelOptions::Check() const {
  HS_RETURN_IF_ERROR(CheckBins("num_bins", num_bins));
  if (!(std::isfinite(min_depth_m) && min_depth_m > 0.0)) {
    return Status::InvalidArgument("min_depth_m: must be finite and > 0");
  }
  if (!(std::isfinite(max_depth_m) && max_depth_m > min_depth_m)) {
    return Status::InvalidArgument("max_depth_m: must be finite and above min_depth_m");
  }
  HS_RETURN_IF_ERROR(CheckNonNegative("smoothing_sigma_bins", smoothing_sigma_bins));
  return Status::OK();
}

StatusOr<BinnedChannel> ComputeDepthChannel(const cv::Mat& depth_m,
                                            const DepthChannelOptions& options) {
  HS_RETURN_IF_ERROR(options.Check().WithContext("options"));
  HS_RETURN_IF_ERROR(CheckDepth(depth_m));
  // Bin edges in depth, geometric: edge i = min (max / min)^(i / bins); bin = edges <= z.
  std::vector<float> edges(options.num_bins - 1);
  for (int i = 1; i < options.num_bins; ++i) {
    edges[i - 1] = static_cast<float>(
        options.min_depth_m *
        std::pow(options.max_depth_m / options.min_depth_m, static_cast<double>(i) / options.num_bins));
  }
  BinnedChannel out;
  out.num_bins = options.num_bins;
  out.smoothing_sigma_bins = options.smoothing_sigma_bins;
  out.bins.create(depth_m.size(), CV_8UC1);
  out.valid.create(depth_m.size(), CV_8UC1);
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* z = depth_m.ptr<float>(y);
    uint8_t* bin = out.bins.ptr<uint8_t>(y);
    uint8_t* valid = out.valid.ptr<uint8_t>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      if (!ValidDepth(z[x])) {
        bin[x] = 0;
        valid[x] = 0;
        continue;
      }
      bin[x] = static_cast<uint8_t>(std::upper_bound(edges.begin(), edges.end(), z[x]) -
                                    edges.begin());
      valid[x] = 1;
    }
  }
  return out;
}

Status DepthResidualChannelOptions::Check() const {
  HS_RETURN_IF_ERROR(CheckBins("num_bins", num_bins));
  if (!(range > 0.0 && range <= 1.0)) return Status::InvalidArgument("range: must be in (0, 1]");
  if (!(smoothing_px >= 0.5 && smoothing_px <= 50.0))
    return Status::InvalidArgument("smoothing_px: must be in [0.5, 50]");
  HS_RETURN_IF_ERROR(CheckNonNegative("smoothing_sigma_bins", smoothing_sigma_bins));
  return Status::OK();
}

StatusOr<BinnedChannel> ComputeDepthResidualChannel(const cv::Mat& depth_m,
                                                    const DepthResidualChannelOptions& options) {
  HS_RETURN_IF_ERROR(options.Check().WithContext("options"));
  HS_RETURN_IF_ERROR(CheckDepth(depth_m));
  cv::Mat z(depth_m.size(), CV_32FC1), mask(depth_m.size(), CV_32FC1);
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* in = depth_m.ptr<float>(y);
    float* zo = z.ptr<float>(y);
    float* mo = mask.ptr<float>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      const bool ok = ValidDepth(in[x]);
      zo[x] = ok ? in[x] : 0.0f;
      mo[x] = ok ? 1.0f : 0.0f;
    }
  }
  cv::Mat zs, ms;
  cv::GaussianBlur(z, zs, cv::Size(), options.smoothing_px, options.smoothing_px,
                   cv::BORDER_REPLICATE);
  cv::GaussianBlur(mask, ms, cv::Size(), options.smoothing_px, options.smoothing_px,
                   cv::BORDER_REPLICATE);
  BinnedChannel out;
  out.num_bins = options.num_bins;
  out.smoothing_sigma_bins = options.smoothing_sigma_bins;
  out.bins.create(depth_m.size(), CV_8UC1);
  out.valid.create(depth_m.size(), CV_8UC1);
  const double scale = options.num_bins / (2.0 * options.range);
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* zi = z.ptr<float>(y);
    const float* mi = mask.ptr<float>(y);
    const float* zsi = zs.ptr<float>(y);
    const float* msi = ms.ptr<float>(y);
    uint8_t* bin = out.bins.ptr<uint8_t>(y);
    uint8_t* valid = out.valid.ptr<uint8_t>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      if (mi[x] == 0.0f || msi[x] < 1e-3f) {
        bin[x] = 0;
        valid[x] = 0;
        continue;
      }
      const double smooth = static_cast<double>(zsi[x]) / msi[x];
      const double r = (zi[x] - smooth) / smooth;
      const double b = std::floor((r + options.range) * scale);
      bin[x] = static_cast<uint8_t>(std::clamp(b, 0.0, options.num_bins - 1.0));
      valid[x] = 1;
    }
  }
  return out;
}

Status NormalChannelOptions::Check() const {
  if (!(std::isfinite(fx) && fx > 0.0)) return Status::InvalidArgument("fx: must be finite and > 0");
  if (!(std::isfinite(fy) && fy > 0.0)) return Status::InvalidArgument("fy: must be finite and > 0");
  if (!std::isfinite(cx)) return Status::InvalidArgument("cx: must be finite");
  if (!std::isfinite(cy)) return Status::InvalidArgument("cy: must be finite");
  HS_RETURN_IF_ERROR(CheckBins("num_bins", num_bins));
  if (!(normal_smoothing_px >= 0.0 && normal_smoothing_px <= 10.0)) {
    return Status::InvalidArgument("normal_smoothing_px: must be in [0, 10]");
  }
  if (normal_step_px < 1 || normal_step_px > 10) {
    return Status::InvalidArgument("normal_step_px: " + std::to_string(normal_step_px) +
                                   " is not in [1, 10]");
  }
  if (!(max_incidence_deg > 0.0 && max_incidence_deg <= 90.0)) {
    return Status::InvalidArgument("max_incidence_deg: must be in (0, 90]");
  }
  return Status::OK();
}

std::vector<cv::Vec3f> NormalBinDirections(int num_bins) {
  // Fibonacci lattice on the hemisphere z < 0: z uniform in area, azimuth by the golden angle.
  std::vector<cv::Vec3f> dirs(std::max(num_bins, 0));
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < num_bins; ++i) {
    const double z = -(1.0 - (i + 0.5) / num_bins);
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double phi = golden * i;
    dirs[i] = cv::Vec3f(static_cast<float>(r * std::cos(phi)), static_cast<float>(r * std::sin(phi)),
                        static_cast<float>(z));
  }
  return dirs;
}

StatusOr<BinnedChannel> ComputeNormalChannel(const cv::Mat& depth_m,
                                             const NormalChannelOptions& options) {
  HS_RETURN_IF_ERROR(options.Check().WithContext("options"));
  HS_RETURN_IF_ERROR(CheckDepth(depth_m));
  const int w = depth_m.cols, h = depth_m.rows;
  const int step = options.normal_step_px;

  cv::Mat valid(h, w, CV_8UC1);
  cv::Mat weighted(h, w, CV_32FC1), weight(h, w, CV_32FC1);
  for (int y = 0; y < h; ++y) {
    const float* z = depth_m.ptr<float>(y);
    uint8_t* v = valid.ptr<uint8_t>(y);
    float* zw = weighted.ptr<float>(y);
    float* ww = weight.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      v[x] = ValidDepth(z[x]) ? 1 : 0;
      zw[x] = v[x] ? z[x] : 0.0f;
      ww[x] = v[x] ? 1.0f : 0.0f;
    }
  }
  // Normalised convolution: the smoothed depth of a pixel is the Gaussian-weighted mean of the
  // VALID depths around it, so holes neither pull depths towards 0 nor get filled.
  cv::Mat smooth = weighted;
  if (options.normal_smoothing_px > 0.0) {
    const cv::Mat num = GaussianBlur(weighted, options.normal_smoothing_px);
    const cv::Mat den = GaussianBlur(weight, options.normal_smoothing_px);
    smooth = cv::Mat(h, w, CV_32FC1);
    for (int y = 0; y < h; ++y) {
      const float* a = num.ptr<float>(y);
      const float* b = den.ptr<float>(y);
      const uint8_t* v = valid.ptr<uint8_t>(y);
      float* s = smooth.ptr<float>(y);
      for (int x = 0; x < w; ++x) s[x] = (v[x] && b[x] > 0.0f) ? a[x] / b[x] : 0.0f;
    }
  }

  const std::vector<cv::Vec3f> dirs = NormalBinDirections(options.num_bins);
  const float min_cos = static_cast<float>(std::cos(options.max_incidence_deg * std::numbers::pi / 180.0));
  const float inv_fx = static_cast<float>(1.0 / options.fx), inv_fy = static_cast<float>(1.0 / options.fy);
  const float cx = static_cast<float>(options.cx), cy = static_cast<float>(options.cy);
  auto point = [&](int x, int y) {
    const float z = smooth.at<float>(y, x);
    return cv::Vec3f((x - cx) * inv_fx * z, (y - cy) * inv_fy * z, z);
  };

  BinnedChannel out;
  out.num_bins = options.num_bins;
  out.bins = cv::Mat::zeros(h, w, CV_8UC1);
  out.valid = cv::Mat::zeros(h, w, CV_8UC1);
  for (int y = step; y < h - step; ++y) {
    const uint8_t* v_up = valid.ptr<uint8_t>(y - step);
    const uint8_t* v_mid = valid.ptr<uint8_t>(y);
    const uint8_t* v_down = valid.ptr<uint8_t>(y + step);
    uint8_t* bin = out.bins.ptr<uint8_t>(y);
    uint8_t* ok = out.valid.ptr<uint8_t>(y);
    for (int x = step; x < w - step; ++x) {
      if (!(v_mid[x] && v_mid[x - step] && v_mid[x + step] && v_up[x] && v_down[x])) continue;
      const cv::Vec3f tx = point(x + step, y) - point(x - step, y);
      const cv::Vec3f ty = point(x, y + step) - point(x, y - step);
      cv::Vec3f n = tx.cross(ty);
      const cv::Vec3f p = point(x, y);
      const float n_norm = std::sqrt(n.dot(n)), p_norm = std::sqrt(p.dot(p));
      if (!(n_norm > 0.0f) || !(p_norm > 0.0f)) continue;
      n *= 1.0f / n_norm;
      float facing = -n.dot(p) / p_norm;  // cos of the angle between n and the ray back
      if (facing < 0.0f) {
        n = -n;
        facing = -facing;
      }
      if (facing < min_cos) continue;
      int best = 0;
      float best_dot = n.dot(dirs[0]);
      for (int i = 1; i < options.num_bins; ++i) {
        const float d = n.dot(dirs[i]);
        if (d > best_dot) {
          best_dot = d;
          best = i;
        }
      }
      bin[x] = static_cast<uint8_t>(best);
      ok[x] = 1;
    }
  }
  return out;
}

}  // namespace hs
