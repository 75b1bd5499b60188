#include "lib/io/png.h"

#include <cstdint>
#include <limits>
#include <vector>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "lib/core/proto_text.h"

namespace hs {
namespace {
// Decoding allocates width x height pixels before reading any, so the header's size is checked
// first: a few bytes claiming 30000x30000 would otherwise cost gigabytes. 8192 x 8192 is far
// above any RGB-D frame.
constexpr uint64_t kMaxPngPixels = uint64_t{1} << 26;

uint32_t BigEndian32(std::string_view bytes, size_t at) {
  uint32_t v = 0;
  for (size_t i = 0; i < 4; ++i) v = (v << 8) | static_cast<unsigned char>(bytes[at + i]);
  return v;
}

std::string Describe(const cv::Mat& m) {
  return fmt::format("{} channel(s) of {} bits", m.channels(), m.depth() == CV_16U ? 16 : 8);
}
}  // namespace

StatusOr<cv::Mat> DecodePng(std::string_view bytes, PixelKind kind, std::string_view what) {
  // The whole 8-byte signature, then the IHDR chunk (libpng requires it first): length, "IHDR",
  // width, height (big-endian). cv::imdecode picks its decoder by signature, so without the
  // whole PNG signature other decoders would get the bytes: Debian's OpenCV has GDCM, which
  // aborts the process on a corrupt DICOM (an assert, found by fuzz_png).
  if (bytes.size() < 8 || bytes.substr(0, 8) != std::string_view("\x89PNG\r\n\x1a\n", 8))
    return Status::InvalidArgument(fmt::format("{}: not a PNG file (no PNG signature)", what));
  if (bytes.size() > static_cast<size_t>(std::numeric_limits<int>::max()))
    return Status::InvalidArgument(fmt::format("{}: PNG of {} bytes is too large", what, bytes.size()));
  if (bytes.size() < 24 || bytes.substr(12, 4) != "IHDR")
    return Status::InvalidArgument(
        fmt::format("{}: PNG without an IHDR chunk first (truncated or corrupt?)", what));
  const uint64_t width = BigEndian32(bytes, 16), height = BigEndian32(bytes, 20);
  if (width == 0 || height == 0)
    return Status::InvalidArgument(
        fmt::format("{}: PNG header says {}x{} pixels (empty image)", what, width, height));
  if (width * height > kMaxPngPixels)
    return Status::InvalidArgument(
        fmt::format("{}: PNG header says {}x{} pixels, more than the limit of {}", what, width,
                    height, kMaxPngPixels));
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
