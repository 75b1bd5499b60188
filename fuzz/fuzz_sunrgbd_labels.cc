// libFuzzer target: SUN RGB-D label/NAME.txt (one 3D box a line).
#include "fuzz/fuzz_util.h"
#include "lib/io/sunrgbd.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      hs::fuzz::Scratch("sunrgbd_labels").Write("label.txt", hs::fuzz::AsBytes(data, size));
  (void)hs::ReadSunLabels(path);
  return 0;
}
