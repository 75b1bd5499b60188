// libFuzzer target: the NYU labeled-file reader (MATLAB v7.3 = HDF5) on arbitrary file bytes.
// Open validates the layout; every frame (up to 4) is then read and checked.
#include "fuzz/fuzz_util.h"
#include "lib/io/nyu_mat.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = hs::fuzz::Scratch("nyu_mat73").Write("labeled.mat",
                                                                  hs::fuzz::AsBytes(data, size));
  hs::StatusOr<hs::NyuMatReader> reader = hs::NyuMatReader::Open(path);
  if (reader.ok()) {
    hs::NyuImage frame;
    for (int i = 0; i < reader->num_frames() && i < 4; ++i) (void)reader->ReadFrameInto(i, &frame);
  }
  (void)hs::ReadCellStrings(path, "names");
  return 0;
}
