// libFuzzer target: the experiment config loader (protobuf text format against
// schemas/config.proto, with the schema's range checks; what LoadExperiment runs on a file's
// text), then the canonical text a stage key hashes, of whatever parsed.
#include "fuzz/fuzz_util.h"
#include "lib/core/proto_text.h"
#include "schemas/config.pb.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  holiscene::ExperimentConfig config;
  const hs::Status s =
      hs::ParseTextProto(hs::fuzz::AsBytes(data, size), "fuzz/experiment.pbtxt", &config);
  if (s.ok()) {
    const std::string canonical = hs::CanonicalText(config);
    // The canonical text must parse back to the same canonical text.
    holiscene::ExperimentConfig again;
    if (hs::ParseTextProto(canonical, "canonical", &again).ok() &&
        hs::CanonicalText(again) != canonical) {
      __builtin_trap();
    }
  }
  return 0;
}
