// Canny (no hysteresis) and Sobel RGB-D baseline boundary maps. See baselines.h.
// Thread-safety: reentrant; all scratch is local to the call.
#include "lib/boundary/baselines.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace hs {

namespace {

Status CheckSigma(double sigma) {
  if (!(std::isfinite(sigma) && sigma >= 0.0 && sigma <= 20.0)) {
    return Status::InvalidArgument("sigma: " + std::to_string(sigma) + " is not in [0, 20]");
  }
  return Status::OK();
}

Status CheckContrast(double contrast) {
  if (!(std::isfinite(contrast) && contrast > 0.0 && contrast <= 1.0)) {
    return Status::InvalidArgument("full_scale_contrast: " + std::to_string(contrast) +
                                   " is not in (0, 1]");
  }
  return Status::OK();
}

Status CheckRgb(const cv::Mat& rgb) {
  if (rgb.empty()) return Status::InvalidArgument("rgb: empty");
  if (rgb.type() != CV_8UC3) return Status::InvalidArgument("rgb: must be CV_8UC3 (R, G, B)");
  return Status::OK();
}

cv::Mat GreyOf(const cv::Mat& rgb) {
  cv::Mat scaled;
  rgb.convertTo(scaled, CV_32FC3, 1.0 / 255.0);
  cv::Mat grey;
  cv::cvtColor(scaled, grey, cv::COLOR_RGB2GRAY);
  return grey;
}

cv::Mat Smooth(const cv::Mat& image, double sigma) {
  if (sigma <= 0.0) return image.clone();
  const int half = static_cast<int>(std::ceil(3.0 * sigma));
  const int size = 2 * half + 1;
  cv::Mat out;
  cv::GaussianBlur(image, out, cv::Size(size, size), sigma, sigma, cv::BORDER_REPLICATE);
  return out;
}

void Gradient(const cv::Mat& image, cv::Mat* gx, cv::Mat* gy) {
  cv::Sobel(image, *gx, CV_32F, 1, 0, 3, 1.0 / 8.0, 0.0, cv::BORDER_REPLICATE);
  cv::Sobel(image, *gy, CV_32F, 0, 1, 3, 1.0 / 8.0, 0.0, cv::BORDER_REPLICATE);
}

// The gradient magnitude the smoothing + Sobel pipeline gives at the peak of an ideal straight
// unit step.
double UnitStepPeak(double sigma) {
  const int half = sigma > 0.0 ? static_cast<int>(std::ceil(3.0 * sigma)) : 0;
  const int width = 2 * (half + 4);
  cv::Mat step = cv::Mat::zeros(3, width, CV_32FC1);
  step.colRange(width / 2, width).setTo(1.0f);
  cv::Mat gx, gy;
  Gradient(Smooth(step, sigma), &gx, &gy);
  double peak = 0.0;
  cv::minMaxLoc(cv::abs(gx.row(1)), nullptr, &peak);
  return peak;
}

float Bilinear(const cv::Mat& image, float x, float y) {
  x = std::clamp(x, 0.0f, static_cast<float>(image.cols - 1));
  y = std::clamp(y, 0.0f, static_cast<float>(image.rows - 1));
  const int x0 = std::min(static_cast<int>(x), image.cols - 1);
  const int y0 = std::min(static_cast<int>(y), image.rows - 1);
  const int x1 = std::min(x0 + 1, image.cols - 1);
  const int y1 = std::min(y0 + 1, image.rows - 1);
  const float ax = x - static_cast<float>(x0);
  const float ay = y - static_cast<float>(y0);
  const float top = (1.0f - ax) * image.at<float>(y0, x0) + ax * image.at<float>(y0, x1);
  const float bottom = (1.0f - ax) * image.at<float>(y1, x0) + ax * image.at<float>(y1, x1);
  return (1.0f - ay) * top + ay * bottom;
}

// Nearest-valid fill of `values` where `valid` is 0, by a breadth-first flood over
// 4-neighbours started from every valid pixel in raster order. False when nothing is valid.
bool FillFromNearest(cv::Mat& values, const cv::Mat& valid) {
  const int width = values.cols;
  const int height = values.rows;
  std::vector<int> queue;
  queue.reserve(static_cast<size_t>(width) * height);
  cv::Mat reached = valid.clone();
  for (int y = 0; y < height; ++y) {
    const uint8_t* row = valid.ptr<uint8_t>(y);
    for (int x = 0; x < width; ++x) {
      if (row[x] != 0) queue.push_back(y * width + x);
    }
  }
  if (queue.empty()) return false;
  for (size_t head = 0; head < queue.size(); ++head) {
    const int x = queue[head] % width;
    const int y = queue[head] / width;
    const float v = values.at<float>(y, x);
    const int nx[4] = {x + 1, x - 1, x, x};
    const int ny[4] = {y, y, y + 1, y - 1};
    for (int i = 0; i < 4; ++i) {
      if (nx[i] < 0 || nx[i] >= width || ny[i] < 0 || ny[i] >= height) continue;
      uint8_t& seen = reached.at<uint8_t>(ny[i], nx[i]);
      if (seen != 0) continue;
      seen = 1;
      values.at<float>(ny[i], nx[i]) = v;
      queue.push_back(ny[i] * width + nx[i]);
    }
  }
  return true;
}

// Normalised Sobel magnitude of `image` (already in its working units).
cv::Mat NormalisedMagnitude(const cv::Mat& image, double sigma, double full_scale) {
  cv::Mat gx, gy, magnitude;
  Gradient(Smooth(image, sigma), &gx, &gy);
  cv::magnitude(gx, gy, magnitude);
  magnitude *= 1.0 / (full_scale * UnitStepPeak(sigma));
  cv::min(magnitude, 1.0, magnitude);
  return magnitude;
}

}  // namespace

Status CannyOptions::Check() const {
  HS_RETURN_IF_ERROR(CheckSigma(sigma));
  return CheckContrast(full_scale_contrast);
}

Status SobelOptions::Check() const {
  HS_RETURN_IF_ERROR(CheckSigma(sigma));
  HS_RETURN_IF_ERROR(CheckContrast(full_scale_contrast));
  if (!(std::isfinite(full_scale_log_depth) && full_scale_log_depth > 0.0 &&
        full_scale_log_depth <= 10.0)) {
    return Status::InvalidArgument("full_scale_log_depth: " +
                                   std::to_string(full_scale_log_depth) + " is not in (0, 10]");
  }
  if (combination != SobelCombination::kMax && combination != SobelCombination::kMean) {
    return Status::InvalidArgument("combination: not a SobelCombination value");
  }
  return Status::OK();
}

StatusOr<cv::Mat> CannyBoundaries(const cv::Mat& rgb, const CannyOptions& options) {
  HS_RETURN_IF_ERROR(options.Check().WithContext("options"));
  HS_RETURN_IF_ERROR(CheckRgb(rgb));
  cv::Mat gx, gy, magnitude;
  Gradient(Smooth(GreyOf(rgb), options.sigma), &gx, &gy);
  cv::magnitude(gx, gy, magnitude);
  const float scale =
      static_cast<float>(1.0 / (options.full_scale_contrast * UnitStepPeak(options.sigma)));

  cv::Mat out = cv::Mat::zeros(rgb.size(), CV_32FC1);
  for (int y = 0; y < magnitude.rows; ++y) {
    const float* m_row = magnitude.ptr<float>(y);
    const float* gx_row = gx.ptr<float>(y);
    const float* gy_row = gy.ptr<float>(y);
    float* out_row = out.ptr<float>(y);
    for (int x = 0; x < magnitude.cols; ++x) {
      const float m = m_row[x];
      if (!(m > 0.0f)) continue;
      const float ux = gx_row[x] / m;
      const float uy = gy_row[x] / m;
      const float ahead = Bilinear(magnitude, static_cast<float>(x) + ux,
                                   static_cast<float>(y) + uy);
      const float behind = Bilinear(magnitude, static_cast<float>(x) - ux,
                                    static_cast<float>(y) - uy);
      if (m > ahead && m >= behind) out_row[x] = std::min(1.0f, m * scale);
    }
  }
  return out;
}

StatusOr<cv::Mat> SobelRgbdBoundaries(const cv::Mat& rgb, const cv::Mat& depth,
                                      const SobelOptions& options) {
  HS_RETURN_IF_ERROR(options.Check().WithContext("options"));
  if (rgb.empty() && depth.empty()) {
    return Status::InvalidArgument("rgb, depth: both empty; give at least one");
  }
  if (!rgb.empty()) HS_RETURN_IF_ERROR(CheckRgb(rgb));
  if (!depth.empty()) {
    if (depth.type() != CV_32FC1) return Status::InvalidArgument("depth: must be CV_32FC1");
    if (!rgb.empty() && depth.size() != rgb.size()) {
      return Status::InvalidArgument("depth: size differs from the rgb image's");
    }
  }

  cv::Mat grey_term;
  if (!rgb.empty()) {
    grey_term = NormalisedMagnitude(GreyOf(rgb), options.sigma, options.full_scale_contrast);
  }
  if (depth.empty()) return grey_term;

  cv::Mat log_depth(depth.size(), CV_32FC1, cv::Scalar(0.0f));
  cv::Mat valid = cv::Mat::zeros(depth.size(), CV_8UC1);
  for (int y = 0; y < depth.rows; ++y) {
    const float* row = depth.ptr<float>(y);
    float* log_row = log_depth.ptr<float>(y);
    uint8_t* valid_row = valid.ptr<uint8_t>(y);
    for (int x = 0; x < depth.cols; ++x) {
      const float z = row[x];
      if (z < 0.0f) {
        return Status::InvalidArgument("depth: negative value " + std::to_string(z) +
                                       " at (x=" + std::to_string(x) +
                                       ", y=" + std::to_string(y) + ")");
      }
      if (std::isfinite(z) && z > 0.0f) {
        log_row[x] = std::log(z);
        valid_row[x] = 1;
      }
    }
  }
  cv::Mat depth_term;
  if (FillFromNearest(log_depth, valid)) {
    depth_term =
        NormalisedMagnitude(log_depth, options.sigma, options.full_scale_log_depth);
  } else {
    depth_term = cv::Mat::zeros(depth.size(), CV_32FC1);
  }
  if (grey_term.empty()) return depth_term;

  cv::Mat combined;
  if (options.combination == SobelCombination::kMax) {
    cv::max(grey_term, depth_term, combined);
  } else {
    cv::addWeighted(grey_term, 0.5, depth_term, 0.5, 0.0, combined);
  }
  return combined;
}

}  // namespace hs
