#include "lib/store/stage_key.h"

#include <fmt/format.h>

#include "lib/core/proto_text.h"

namespace hs {

Status ValidateStageName(std::string_view stage) {
  if (stage.empty() || stage.size() > 64)
    return Status::InvalidArgument(fmt::format("stage name '{}': must be 1-64 characters", stage));
  for (char c : stage) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' || c == '_';
    if (!ok)
      return Status::InvalidArgument(
          fmt::format("stage name '{}': only a-z, 0-9, '-' and '_' are allowed", stage));
  }
  return Status::OK();
}

Status ValidateItemName(std::string_view item) {
  if (item.empty() || item.size() > 200 || item.find('/') != std::string_view::npos)
    return Status::InvalidArgument(
        fmt::format("item name '{}': must be 1-200 characters without '/'", item));
  return Status::OK();
}

StageKey ComputeStageKey(std::string_view stage, int code_version,
                         const google::protobuf::Message& config,
                         const std::vector<StageKey>& inputs, std::string* canonical_text) {
  const std::string text = CanonicalText(config);
  Hasher h;
  h.AddString("holiscene-stage-key-v1");
  h.AddString(stage);
  h.AddI64(code_version);
  h.AddString(config.GetDescriptor()->full_name());
  h.AddString(text);
  h.AddU64(inputs.size());
  for (const StageKey& in : inputs) h.AddString(in.ToString());
  if (canonical_text != nullptr) *canonical_text = text;
  return StageKey{std::string(stage), h.Finish()};
}

StatusOr<ParsedKey> ParseStoreKey(std::string_view key) {
  const size_t a = key.find('/');
  if (a == std::string_view::npos)
    return Status::InvalidArgument(fmt::format("key '{}': expected <stage>/<hex>/<item>", key));
  ParsedKey p;
  p.stage = std::string(key.substr(0, a));
  const std::string_view rest = key.substr(a + 1);
  const size_t b = rest.find('/');
  p.hex = std::string(rest.substr(0, b));
  if (b != std::string_view::npos) p.item = std::string(rest.substr(b + 1));
  Hash128 unused;
  if (!Hash128::FromHex(p.hex, &unused))
    return Status::InvalidArgument(
        fmt::format("key '{}': '{}' is not 32 lowercase hex digits", key, p.hex));
  return p;
}

StatusOr<StageKey> ParseStageKey(std::string_view text) {
  HS_ASSIGN_OR_RETURN(ParsedKey p, ParseStoreKey(text));
  StageKey k;
  k.stage = p.stage;
  Hash128::FromHex(p.hex, &k.hash);
  return k;
}

}  // namespace hs
