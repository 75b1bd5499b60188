// The per-frame stage runner every per-frame stage uses.
//
// Given a stage definition (name, code version, config section, input keys), the list of items
// and a function item -> message, it: returns at once when the stage's manifest says complete
// (a cache hit); otherwise skips the items already committed, computes the rest on worker
// threads, and commits them from one writer (this thread) in batches bounded by count and
// bytes. The manifest is written with complete = false in the first batch and complete = true
// in the same transaction as the last item, so a stage killed at any point leaves whole frames
// and an incomplete manifest, and a rerun does only what is missing. Results do not depend on
// the thread count as long as `compute` depends only on its item (use FrameRng).
// Thread-safety: `compute` is called concurrently from worker threads.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string_view>
#include <utility>
#include <string>
#include <vector>

#include <google/protobuf/message.h>

#include "lib/core/progress.h"
#include "lib/core/status.h"
#include "lib/store/artifact_store.h"
#include "lib/store/stage_key.h"
#include "schemas/store.pb.h"

namespace hs {

struct StageDefinition {
  std::string stage;      // e.g. "layout"
  int code_version = 1;   // bump when the algorithm changes
  const google::protobuf::Message* config = nullptr;  // the stage's config section
  std::vector<StageKey> inputs;                        // keys of the stages it reads
};

struct RunnerOptions {
  // Worker threads; 0 = one per core. Default 0.
  int threads = 0;
  // Items per commit. Default 16.
  int batch_items = 16;
  // A batch commits early once it holds this many bytes. Default 64 MiB.
  int64_t batch_bytes = int64_t{64} << 20;
  // How progress is shown. Default: a line on a terminal, log lines otherwise.
  Progress::Mode progress = Progress::Mode::kAuto;
  // A shard of the frames (--shard I/N): a per-frame stage computes only the items InShard
  // deals to shard_index, and its manifest says complete when those are. Default 0 of 1 (all).
  int shard_index = 0;
  int shard_count = 1;
};

// The shard an item belongs to among `count`: XXH3-64 of its name, modulo count. A function of
// the name alone, so a frame is in the same shard whichever list (all frames, the training
// frames, a seeded subset) it is dealt from.
int ShardOfItem(std::string_view item, int count);
inline bool InShard(std::string_view item, const RunnerOptions& o) {
  return o.shard_count <= 1 || ShardOfItem(item, o.shard_count) == o.shard_index;
}
// Parses "I/N" (0 <= I < N, N >= 1); InvalidArgument naming `flag` otherwise.
Status ParseShard(std::string_view text, std::string_view flag, RunnerOptions* options);

// OK outside a shard; in one, Unavailable saying that `step` learns from every shard's frames
// and runs on the merged store (`how`: the command that runs it there).
Status RequireWholeStore(const RunnerOptions& options, std::string_view step,
                         std::string_view how);

// A store made for one shard carries a marker ("store-shard/0.../@shard", a Manifest with the
// shard fields); every run on it must name the same shard, and a merge skips the marker.
inline constexpr std::string_view kStoreShardKey =
    "store-shard/00000000000000000000000000000000/@shard";
// OK when the store's marker (none = the whole store) agrees with `options`' shard. A sharded
// run on an unmarked store marks it, when the store holds no stage yet; a store with stages
// and no marker is a whole store, and a shard may not write into it.
Status CheckStoreShard(ArtifactStore& store, const RunnerOptions& options);
// The marker of the store: {0, 1} for a whole store.
StatusOr<std::pair<int, int>> StoreShard(ArtifactStore& store);
Status MarkStoreShard(ArtifactStore& store, int index, int count);

struct StageRunSummary {
  StageKey key;
  bool cache_hit = false;  // the stage was complete already: nothing ran
  int64_t computed = 0;    // items computed by this run
  int64_t skipped = 0;     // items found committed by an earlier, interrupted run
  double seconds = 0;
};

// A stage-level value ("@split", ...) written in the transaction that completes the stage.
struct StageLevelItem {
  std::string item;  // starts with '@'
  const google::protobuf::Message* message = nullptr;
};

using ComputeFn =
    std::function<StatusOr<std::unique_ptr<google::protobuf::Message>>(const std::string& item)>;

StageKey KeyOf(const StageDefinition& def, std::string* canonical_text = nullptr);

StatusOr<StageRunSummary> RunPerFrameStage(ArtifactStore& store, const StageDefinition& def,
                                           const std::vector<std::string>& items,
                                           const ComputeFn& compute,
                                           const RunnerOptions& options = {},
                                           const std::vector<StageLevelItem>& stage_items = {});

// The manifest of a stage: NotFound if the stage never committed anything.
StatusOr<holiscene::Manifest> ReadManifest(ArtifactStore& store, const StageKey& key);

// OK when the stage exists and is complete; FailedPrecondition naming it otherwise.
Status RequireComplete(ArtifactStore& store, const StageKey& key);

// The summary RunPerFrameStage returns for a complete stage (cache_hit, skipped = its items),
// read from its manifest alone; nullopt when the stage has not run or is incomplete. Stage
// functions call it first, so that a cache hit reads no input, model or item list.
StatusOr<std::optional<StageRunSummary>> CacheHit(ArtifactStore& store, const StageKey& key);

// The summary of a learned step that has just been stored (or was there): its cache-hit
// summary, or computed = 0 when the stage has no manifest (a stage without a model).
StatusOr<StageRunSummary> LearnedModelSummary(ArtifactStore& store, const StageKey& key);

}  // namespace hs
