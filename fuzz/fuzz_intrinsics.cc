// libFuzzer target: a frame folder's intrinsics.txt ("fx fy cx cy", # comments).
#include "fuzz/fuzz_util.h"
#include "lib/io/frame_folder.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      hs::fuzz::Scratch("intrinsics").Write("intrinsics.txt", hs::fuzz::AsBytes(data, size));
  (void)hs::ReadIntrinsicsFile(path);
  return 0;
}
