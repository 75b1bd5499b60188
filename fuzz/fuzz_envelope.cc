// libFuzzer target: the artifact store's envelope decoding (DecodeEnvelope into a Frame,
// VerifyEnvelope, DecodeAnyEnvelope and showing what it decoded, as hs-cache does).
#include "fuzz/fuzz_util.h"
#include "lib/core/proto_text.h"
#include "lib/store/artifact_store.h"
#include "schemas/dataset.pb.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes = hs::fuzz::AsBytes(data, size);
  holiscene::Frame frame;
  (void)hs::DecodeEnvelope(bytes, "fuzz/key/000001", &frame);
  std::string schema;
  (void)hs::VerifyEnvelope(bytes, "fuzz/key/000001", &schema);
  auto any = hs::DecodeAnyEnvelope(bytes, "fuzz/key/000001");
  if (any.ok()) (void)hs::ToTextFormat(**any);
  return 0;
}
