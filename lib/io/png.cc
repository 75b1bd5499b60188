#include "lib/io/png.h"

#include <vector>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "lib/core/proto_text.h"

namespace hs {
namespace {
std::string Describe(const cv::Mat& m) {
  return fmt::format("{} channel(s) of {} bits", m.channels(), m.depth() == CV_16U ? 16 : 8);
}
}  // namespace

StatusOr<cv::Mat> DecodePng(std::string_view bytes, PixelKind kind, std::string_view what) {
  if (bytes.size() < 8 || bytes.substr(1, 3) != "PNG")
    return Status::InvalidArgument(fmt::format("{}: not a PNG file", what));
  const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8UC1,
                       const_cast<char*>(bytes.data()));
  cv::Mat image;
  try {
    image = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return Status::InvalidArgument(fmt::format("{}: cannot decode PNG: {}", what, e.what()));
  }
  if (image.empty())
    return Status::InvalidArgument(fmt::format("{}: cannot decode PNG (truncated?)", what));
  switch (kind) {
    case PixelKind::kRgb8:
      if (image.type() != CV_8UC3)
        return Status::InvalidArgument(
            fmt::format("{}: expected RGB with 8 bits per channel, found {}", what, Describe(image)));
      cv::cvtColor(image, image, cv::COLOR_BGR2RGB);
      return image;
    case PixelKind::kGray16:
      if (image.type() != CV_16UC1)
        return Status::InvalidArgument(
            fmt::format("{}: expected one 16-bit channel, found {}", what, Describe(image)));
      return image;
    case PixelKind::kLabel16:
      if (image.type() == CV_8UC1) image.convertTo(image, CV_16U);
      if (image.type() != CV_16UC1)
        return Status::InvalidArgument(
            fmt::format("{}: expected one 8- or 16-bit channel, found {}", what, Describe(image)));
      return image;
  }
  return Status::Internal("unknown pixel kind");
}

StatusOr<cv::Mat> ReadPng(const std::string& path, PixelKind kind) {
  std::string bytes;
  HS_RETURN_IF_ERROR(ReadFileToString(path, &bytes));
  return DecodePng(bytes, kind, path);
}

StatusOr<std::string> EncodePng(const cv::Mat& image, std::string_view what) {
  cv::Mat out = image;
  if (image.type() == CV_8UC3) cv::cvtColor(image, out, cv::COLOR_RGB2BGR);
  else if (image.type() != CV_16UC1 && image.type() != CV_8UC1)
    return Status::InvalidArgument(fmt::format("{}: cannot store {} as PNG", what, Describe(image)));
  std::vector<unsigned char> buf;
  // Level 1: a third of the time of the default for a few percent more bytes.
  if (!cv::imencode(".png", out, buf, {cv::IMWRITE_PNG_COMPRESSION, 1}))
    return Status::Internal(fmt::format("{}: PNG encoding failed", what));
  return std::string(buf.begin(), buf.end());
}

}  // namespace hs
