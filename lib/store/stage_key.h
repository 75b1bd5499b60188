// Stage keys: where a stage's artifacts live, derived from everything that decides them.
//
// key = XXH3-128(stage name, stage code version, canonical text of the stage's config section,
// the keys of its input stages). Values live under "<stage>/<32 hex>/<item>"; the manifest is
// the item "@manifest". Nothing machine- or run-specific enters a key (no counters, no paths,
// no thread counts), so shard stores can be merged by union. Thread-safety: pure functions.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <google/protobuf/message.h>

#include "lib/core/hash.h"
#include "lib/core/status.h"

namespace hs {

inline constexpr std::string_view kManifestItem = "@manifest";

// Items whose name starts with '@' (the manifest, a dataset's "@split") are stage-level values,
// not per-frame ones: they are not counted as frames.
inline bool IsStageLevelItem(std::string_view item) { return !item.empty() && item[0] == '@'; }

struct StageKey {
  std::string stage;
  Hash128 hash;

  std::string hex() const { return hash.ToHex(); }
  // "<stage>/<hex>"
  std::string ToString() const { return stage + "/" + hex(); }
  // "<stage>/<hex>/" — every item of the stage starts with this.
  std::string Prefix() const { return ToString() + "/"; }
  std::string ItemKey(std::string_view item) const { return Prefix() + std::string(item); }
  std::string ManifestKey() const { return ItemKey(kManifestItem); }
  friend bool operator==(const StageKey&, const StageKey&) = default;
};

// Stage names are lowercase letters, digits, '-' and '_' (they become key prefixes).
Status ValidateStageName(std::string_view stage);
// Items are non-empty, without '/', and at most 200 bytes.
Status ValidateItemName(std::string_view item);

// `canonical_text`, when not null, receives the config text that was hashed.
StageKey ComputeStageKey(std::string_view stage, int code_version,
                         const google::protobuf::Message& config,
                         const std::vector<StageKey>& inputs,
                         std::string* canonical_text = nullptr);

// Splits "<stage>/<hex>/<item>" (item may be empty for "<stage>/<hex>/" or "<stage>/<hex>").
struct ParsedKey {
  std::string stage;
  std::string hex;
  std::string item;
};
StatusOr<ParsedKey> ParseStoreKey(std::string_view key);
// Parses "<stage>/<hex>".
StatusOr<StageKey> ParseStageKey(std::string_view text);

}  // namespace hs
