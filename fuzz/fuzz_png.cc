// libFuzzer target: the PNG frame loader (DecodePng for RGB, depth and label pixels).
#include "fuzz/fuzz_util.h"
#include "lib/io/png.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes = hs::fuzz::AsBytes(data, size);
  for (hs::PixelKind kind : {hs::PixelKind::kRgb8, hs::PixelKind::kGray16,
                             hs::PixelKind::kLabel16}) {
    hs::StatusOr<cv::Mat> image = hs::DecodePng(bytes, kind, "fuzz.png");
    if (image.ok()) (void)hs::EncodePng(*image, "fuzz.png");
  }
  return 0;
}
