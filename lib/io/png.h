// PNG images at the edges and inside the store (lossless: RGB8, uint16 depth in mm, labels).
// OpenCV's codecs do the work; these functions check what was decoded against what the caller
// needs and name the file in every error. Thread-safety: pure functions.
#pragma once

#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include "lib/core/status.h"

namespace hs {

enum class PixelKind {
  kRgb8,     // CV_8UC3, returned in RGB channel order
  kGray16,   // CV_16UC1
  kLabel16,  // CV_8UC1 or CV_16UC1 on disk, returned as CV_16UC1
};

// Decodes PNG bytes; `what` names them in errors ("dir/a-rgb.png").
StatusOr<cv::Mat> DecodePng(std::string_view bytes, PixelKind kind, std::string_view what);
StatusOr<cv::Mat> ReadPng(const std::string& path, PixelKind kind);

// Encodes CV_8UC3 (RGB order), CV_16UC1 or CV_8UC1 losslessly.
StatusOr<std::string> EncodePng(const cv::Mat& image, std::string_view what);

}  // namespace hs
