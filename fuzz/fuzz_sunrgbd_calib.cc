// libFuzzer target: SUN RGB-D calib/NAME.txt (Rtilt and K).
#include <Eigen/Core>

#include "fuzz/fuzz_util.h"
#include "lib/io/sunrgbd.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      hs::fuzz::Scratch("sunrgbd_calib").Write("calib.txt", hs::fuzz::AsBytes(data, size));
  Eigen::Matrix3d rtilt, k;
  (void)hs::ReadSunCalib(path, &rtilt, &k);
  return 0;
}
