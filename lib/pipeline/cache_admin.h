// Inspecting and maintaining the artifact store: what `hs-cache` does, as library calls.
// Thread-safety: each call uses its own transactions; calls may run while stages write.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "lib/core/status.h"
#include "lib/store/artifact_store.h"
#include "schemas/store.pb.h"

namespace hs {

struct StageListing {
  std::string stage;
  std::string hex;
  int64_t items = 0;          // per-frame values (not the manifest or other '@' items)
  int64_t bytes = 0;          // keys + values
  bool has_manifest = false;
  holiscene::Manifest manifest;  // when has_manifest
};

// Every "<stage>/<hex>" under `prefix` (empty = all), in key order. Keys that are not stage
// keys are listed with stage "?" and the key as hex.
StatusOr<std::vector<StageListing>> ListStages(ArtifactStore& store, const std::string& prefix);

struct VerifyReport {
  int64_t values = 0;
  int64_t bytes = 0;
  int64_t stages = 0;
  std::vector<std::string> bad;  // "KEY: why", one per bad value or inconsistent manifest
};

// Reads every value and checks its envelope; checks every complete manifest's item count.
StatusOr<VerifyReport> VerifyStore(ArtifactStore& store);

// Deletes every key starting with `prefix` (non-empty), in bounded transactions; returns how
// many were deleted.
StatusOr<int64_t> RemovePrefix(ArtifactStore& store, const std::string& prefix);

// A value as text, or for "<stage>/<hex>" the stage's manifest and item count.
StatusOr<std::string> ShowKey(ArtifactStore& store, const std::string& key);

// Sizes and counts of the store, as "name: value" lines.
StatusOr<std::string> StoreStats(ArtifactStore& store);

// "1.5 MiB"
std::string FormatBytes(int64_t bytes);

}  // namespace hs
