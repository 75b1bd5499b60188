// libFuzzer target: a whole SUN RGB-D frame whose depth/NAME.mat is the fuzz input. The image
// (64x48) and calib (the real 000001 Rtilt, K scaled to 64x48) are fixed and written once, so
// each run decodes the point cloud and projects it into the depth map.
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "fuzz/fuzz_util.h"
#include "lib/io/sunrgbd.h"

namespace {

const std::string& FrameDir() {
  static const std::string dir = [] {
    const hs::fuzz::ScratchDir& scratch = hs::fuzz::Scratch("sunrgbd_depth");
    scratch.Write("calib/f.txt",
                  "0.97959 0.012593 0.20061 0.012593 0.99223 -0.12377 -0.20061 0.12377 0.97182\n"
                  "46.4 0 0 0 46.4 0 32 23.2 1\n");
    scratch.Write("image/f.jpg", "");  // creates image/
    cv::Mat image(48, 64, CV_8UC3, cv::Scalar(40, 120, 200));
    cv::imwrite(scratch.Path("image/f.jpg"), image);
    return scratch.dir();
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& dir = FrameDir();
  hs::fuzz::Scratch("sunrgbd_depth").Write("depth/f.mat", hs::fuzz::AsBytes(data, size));
  (void)hs::ReadSunFrame(dir, "f");
  return 0;
}
