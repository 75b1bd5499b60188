// libFuzzer target: the small NYU MAT v5 files (splits.mat, classMapping40.mat) and the SUN RGB-D
// depth matrix, through matio, on arbitrary file bytes.
#include "fuzz/fuzz_util.h"
#include "lib/io/nyu_mat.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      hs::fuzz::Scratch("nyu_mat5").Write("small.mat", hs::fuzz::AsBytes(data, size));
  (void)hs::ReadNyuSplits(path, 1449);
  (void)hs::ReadNyuClassMapping40(path);
  (void)hs::ReadNumericMatrix(path, "instance");
  return 0;
}
