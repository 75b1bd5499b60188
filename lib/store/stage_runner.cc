#include "lib/store/stage_runner.h"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <ctime>
#include <deque>
#include <mutex>
#include <thread>
#include <unordered_set>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "lib/core/hash.h"
#include "lib/core/thread_pool.h"

#ifndef HS_VERSION
#define HS_VERSION "dev"
#endif

namespace hs {
namespace {

struct Encoded {
  std::string item;
  std::string bytes;
  bool already = false;  // another run committed the item meanwhile: nothing to write
};

// Hand-over from the workers to the writer; bounded so fast workers cannot outrun the disk.
class BoundedQueue {
 public:
  BoundedQueue(size_t max_items, int64_t max_bytes) : max_items_(max_items), max_bytes_(max_bytes) {}

  void Push(Encoded e) {
    std::unique_lock lock(mu_);
    not_full_.wait(lock, [&] {
      return closed_ || q_.empty() || (q_.size() < max_items_ && bytes_ < max_bytes_);
    });
    bytes_ += static_cast<int64_t>(e.bytes.size());
    q_.push_back(std::move(e));
    not_empty_.notify_one();
  }
  // False when closed and drained.
  bool Pop(Encoded* out) {
    std::unique_lock lock(mu_);
    not_empty_.wait(lock, [&] { return closed_ || !q_.empty(); });
    if (q_.empty()) return false;
    *out = std::move(q_.front());
    q_.pop_front();
    bytes_ -= static_cast<int64_t>(out->bytes.size());
    not_full_.notify_all();
    return true;
  }
  void Close() {
    std::lock_guard lock(mu_);
    closed_ = true;
    not_empty_.notify_all();
    not_full_.notify_all();
  }

 private:
  std::mutex mu_;
  std::condition_variable not_full_, not_empty_;
  std::deque<Encoded> q_;
  size_t max_items_;
  int64_t max_bytes_;
  int64_t bytes_ = 0;
  bool closed_ = false;
};

}  // namespace

int ShardOfItem(std::string_view item, int count) {
  if (count <= 1) return 0;
  return static_cast<int>(HashBytes64(item) % static_cast<uint64_t>(count));
}

Status ParseShard(std::string_view text, std::string_view flag, RunnerOptions* options) {
  const size_t slash = text.find('/');
  int index = -1, count = 0;
  bool ok = slash != std::string_view::npos && slash > 0 && slash + 1 < text.size();
  if (ok) {
    try {
      size_t used = 0;
      const std::string a(text.substr(0, slash)), b(text.substr(slash + 1));
      index = std::stoi(a, &used);
      ok = used == a.size();
      count = std::stoi(b, &used);
      ok = ok && used == b.size();
    } catch (const std::exception&) {
      ok = false;
    }
  }
  if (!ok || count < 1 || index < 0 || index >= count || count > 100000)
    return Status::InvalidArgument(fmt::format(
        "{} '{}': expected I/N with 0 <= I < N (e.g. 0/4 for the first of 4 shards)", flag, text));
  options->shard_index = index;
  options->shard_count = count;
  return Status::OK();
}

Status RequireWholeStore(const RunnerOptions& options, std::string_view step,
                         std::string_view how) {
  if (options.shard_count <= 1) return Status::OK();
  return Status::Unavailable(fmt::format(
      "shard {}/{}: {} learns from every shard's frames: merge the shards (hs-cache merge), "
      "then run `{}` on the merged store",
      options.shard_index, options.shard_count, step, how));
}

StatusOr<std::pair<int, int>> StoreShard(ArtifactStore& store) {
  holiscene::Manifest marker;
  const Status s = store.Get(kStoreShardKey, &marker);
  if (s.IsNotFound()) return std::pair<int, int>{0, 1};
  HS_RETURN_IF_ERROR(s);
  return std::pair<int, int>{marker.shard_index(), marker.shard_count()};
}

Status MarkStoreShard(ArtifactStore& store, int index, int count) {
  holiscene::Manifest marker;
  marker.set_stage("store-shard");
  marker.set_shard_index(index);
  marker.set_shard_count(count);
  return store.Put(kStoreShardKey, marker);
}

Status CheckStoreShard(ArtifactStore& store, const RunnerOptions& options) {
  HS_ASSIGN_OR_RETURN(const auto shard, StoreShard(store));
  const auto [index, count] = shard;
  if (index == options.shard_index && count == options.shard_count) return Status::OK();
  if (count > 1)
    return Status::FailedPrecondition(fmt::format(
        "{}: this store holds shard {}/{} of a run: {}; merge the shards (hs-cache merge) for "
        "a whole store", store.dir(), index, count,
        options.shard_count > 1 ? fmt::format("it cannot take shard {}/{}", options.shard_index,
                                              options.shard_count)
                                : std::string("run its stages with --shard ") +
                                      std::to_string(index) + "/" + std::to_string(count)));
  // A whole store: a shard may start in it only while it is empty.
  bool empty = true;
  {
    HS_ASSIGN_OR_RETURN(auto txn, store.env().BeginRead());
    HS_ASSIGN_OR_RETURN(auto cursor, txn->OpenCursor());
    HS_RETURN_IF_ERROR(cursor->SeekToFirst());
    empty = !cursor->Valid();
  }
  if (!empty)
    return Status::FailedPrecondition(fmt::format(
        "{}: --shard {}/{}: the store holds a whole run's stages; a shard writes into a store of "
        "its own (an empty directory, or one filled by `hs-cache import --shard`)",
        store.dir(), options.shard_index, options.shard_count));
  if (store.env().read_only()) return Status::OK();
  return MarkStoreShard(store, options.shard_index, options.shard_count);
}

StageKey KeyOf(const StageDefinition& def, std::string* canonical_text) {
  return ComputeStageKey(def.stage, def.code_version, *def.config, def.inputs, canonical_text);
}

StatusOr<holiscene::Manifest> ReadManifest(ArtifactStore& store, const StageKey& key) {
  holiscene::Manifest m;
  const Status s = store.Get(key.ManifestKey(), &m);
  if (s.IsNotFound())
    return Status::NotFound(fmt::format("{}: stage {} has not run", store.dir(), key.ToString()));
  HS_RETURN_IF_ERROR(s);
  return m;
}

Status RequireComplete(ArtifactStore& store, const StageKey& key) {
  auto m = ReadManifest(store, key);
  if (!m.ok()) {
    if (m.status().IsNotFound())
      return Status::FailedPrecondition(fmt::format(
          "{}: input stage {} has not run: run it first", store.dir(), key.ToString()));
    return m.status();
  }
  if (!m->complete())
    return Status::FailedPrecondition(fmt::format(
        "{}: input stage {} is incomplete ({}/{} items): rerun it to finish", store.dir(),
        key.ToString(), m->items_done(), m->items_expected()));
  return Status::OK();
}

namespace {
StageRunSummary HitSummary(const StageKey& key, const holiscene::Manifest& manifest) {
  StageRunSummary summary;
  summary.key = key;
  summary.cache_hit = true;
  summary.skipped = manifest.items_done();
  spdlog::info("{}: cache hit ({} items)", key.ToString(), manifest.items_done());
  return summary;
}
}  // namespace

StatusOr<std::optional<StageRunSummary>> CacheHit(ArtifactStore& store, const StageKey& key) {
  holiscene::Manifest manifest;
  const Status s = store.Get(key.ManifestKey(), &manifest);
  if (s.IsNotFound()) return std::optional<StageRunSummary>();
  HS_RETURN_IF_ERROR(s);
  if (!manifest.complete()) return std::optional<StageRunSummary>();
  return std::optional<StageRunSummary>(HitSummary(key, manifest));
}

StatusOr<StageRunSummary> LearnedModelSummary(ArtifactStore& store, const StageKey& key) {
  HS_ASSIGN_OR_RETURN(std::optional<StageRunSummary> hit, CacheHit(store, key));
  if (hit) return *hit;
  StageRunSummary summary;
  summary.key = key;
  return summary;
}

StatusOr<StageRunSummary> RunPerFrameStage(ArtifactStore& store, const StageDefinition& def,
                                           const std::vector<std::string>& all_items,
                                           const ComputeFn& compute,
                                           const RunnerOptions& options,
                                           const std::vector<StageLevelItem>& stage_items) {
  const auto start = std::chrono::steady_clock::now();
  HS_RETURN_IF_ERROR(ValidateStageName(def.stage));
  if (def.config == nullptr)
    return Status::InvalidArgument(fmt::format("stage {}: no config section given", def.stage));
  {
    std::unordered_set<std::string> seen;
    for (const std::string& item : all_items) {
      HS_RETURN_IF_ERROR(ValidateItemName(item).WithContext("stage " + def.stage));
      if (IsStageLevelItem(item))
        return Status::InvalidArgument(
            fmt::format("stage {}: frame item '{}' may not start with '@'", def.stage, item));
      if (!seen.insert(item).second)
        return Status::InvalidArgument(
            fmt::format("stage {}: item '{}' listed twice", def.stage, item));
    }
  }
  for (const StageLevelItem& extra : stage_items) {
    if (!IsStageLevelItem(extra.item) || extra.item == kManifestItem || extra.message == nullptr)
      return Status::InvalidArgument(fmt::format(
          "stage {}: stage-level item '{}' must start with '@' and have a value", def.stage,
          extra.item));
  }
  std::string config_text;
  StageRunSummary summary;
  summary.key = KeyOf(def, &config_text);
  const StageKey& key = summary.key;

  // What is there already.
  holiscene::Manifest manifest;
  bool have_manifest = false;
  std::string initial_manifest;  // its bytes, to tell another run's writes from this one's
  std::unordered_set<std::string> done;
  {
    HS_ASSIGN_OR_RETURN(auto txn, store.env().BeginRead());
    const Status s = GetMessage(*txn, key.ManifestKey(), &manifest);
    if (s.ok()) {
      have_manifest = true;
      std::string_view raw;
      if (txn->Get(key.ManifestKey(), &raw).ok()) initial_manifest = std::string(raw);
    }
    else if (!s.IsNotFound()) return s;
    if (have_manifest && manifest.complete()) return HitSummary(key, manifest);
    const std::string prefix = key.Prefix();
    HS_RETURN_IF_ERROR(ScanPrefix(*txn, prefix, [&](std::string_view k, std::string_view) {
      const std::string_view item = k.substr(prefix.size());
      if (!IsStageLevelItem(item)) done.emplace(item);
      return true;
    }));
  }
  // A stage of stage-level values alone (a model) learns from every frame: not in a shard.
  if (all_items.empty() && !stage_items.empty())
    HS_RETURN_IF_ERROR(RequireWholeStore(options, def.stage, "the stage's command"));
  // A shard's items: the ones dealt to it (every item outside a shard).
  std::vector<std::string> shard_items;
  for (const std::string& item : all_items)
    if (InShard(item, options)) shard_items.push_back(item);
  const std::vector<std::string>& items = shard_items;
  std::vector<std::string> pending;
  for (const std::string& item : items)
    if (!done.count(item)) pending.push_back(item);
  summary.skipped = static_cast<int64_t>(items.size() - pending.size());
  if (summary.skipped > 0)
    spdlog::info("{}: resuming, {} of {} items already committed", key.ToString(),
                 summary.skipped, items.size());

  if (!have_manifest) {
    manifest.set_stage(def.stage);
    manifest.set_key_hex(key.hex());
    manifest.set_code_version(def.code_version);
    manifest.set_config_text(config_text);
    for (const StageKey& in : def.inputs) manifest.add_input_keys(in.ToString());
  }
  manifest.set_items_expected(static_cast<int64_t>(items.size()));
  if (options.shard_count > 1) {
    manifest.set_shard_index(options.shard_index);
    manifest.set_shard_count(options.shard_count);
  }
  manifest.set_tool_version(HS_VERSION);
  manifest.set_runs(manifest.runs() + 1);
  const double previous_seconds = manifest.wall_seconds();
  int64_t items_done = summary.skipped;

  // The manifest as this run last wrote it. Another run of the same stage may commit into the
  // store meanwhile (two makes sharing a store): when the stored manifest is not ours, the
  // items stored are counted, and a manifest that says complete is never written back as
  // incomplete.
  std::string last_manifest = initial_manifest;
  bool shared = false;
  auto commit_batch = [&](std::vector<Encoded>& batch) -> Status {
    HS_ASSIGN_OR_RETURN(auto txn, store.env().BeginWrite());
    for (const Encoded& e : batch)
      if (!e.already) HS_RETURN_IF_ERROR(txn->Put(key.ItemKey(e.item), e.bytes));
    bool other_complete = false;
    std::string_view stored;
    const Status got = txn->Get(key.ManifestKey(), &stored);
    if (!got.ok() && !got.IsNotFound()) return got;
    // Once another run is seen writing, every commit counts what is stored: an item this run
    // computed may have been committed (and counted) by the other meanwhile.
    shared = shared || (got.ok() && stored != last_manifest);
    if (shared && got.ok()) {
      holiscene::Manifest theirs;
      HS_RETURN_IF_ERROR(DecodeEnvelope(stored, key.ManifestKey(), &theirs));
      other_complete = theirs.complete();
      int64_t stored_items = 0;
      const std::string prefix = key.Prefix();
      HS_RETURN_IF_ERROR(ScanPrefix(*txn, prefix, [&](std::string_view k, std::string_view) {
        if (!IsStageLevelItem(k.substr(prefix.size()))) ++stored_items;
        return true;
      }));
      items_done = stored_items;
    } else {
      items_done += static_cast<int64_t>(batch.size());
    }
    const bool complete = other_complete || items_done >= static_cast<int64_t>(items.size());
    items_done = std::min(items_done, static_cast<int64_t>(items.size()));
    if (complete) {
      items_done = static_cast<int64_t>(items.size());
      for (const StageLevelItem& extra : stage_items)
        HS_RETURN_IF_ERROR(PutMessage(*txn, key.ItemKey(extra.item), *extra.message));
    }
    manifest.set_items_done(items_done);
    manifest.set_complete(complete);
    manifest.set_wall_seconds(
        previous_seconds +
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    manifest.set_updated_unix(static_cast<int64_t>(std::time(nullptr)));
    HS_ASSIGN_OR_RETURN(std::string bytes, EncodeEnvelope(manifest));
    HS_RETURN_IF_ERROR(txn->Put(key.ManifestKey(), bytes));
    HS_RETURN_IF_ERROR(txn->Commit());
    last_manifest = std::move(bytes);
    batch.clear();
    return Status::OK();
  };

  Progress progress(def.stage, static_cast<int64_t>(items.size()), "items", options.progress);
  progress.Advance(summary.skipped);

  const int batch_items = std::max(1, options.batch_items);
  const int64_t batch_bytes = std::max<int64_t>(1, options.batch_bytes);
  BoundedQueue queue(static_cast<size_t>(2 * batch_items), 2 * batch_bytes);
  Status worker_status;
  std::atomic<bool> writer_failed{false};
  std::thread workers([&] {
    worker_status = ParallelFor(
        static_cast<int64_t>(pending.size()), options.threads, [&](int64_t i) -> Status {
          if (writer_failed.load())
            return Status::FailedPrecondition("stopped: the writer failed");
          const std::string& item = pending[i];
          // Committed by another run of the stage since this one started: not computed again.
          {
            HS_ASSIGN_OR_RETURN(auto txn, store.env().BeginRead());
            std::string_view existing;
            const Status got = txn->Get(key.ItemKey(item), &existing);
            if (got.ok()) {
              queue.Push({item, std::string(), true});
              return Status::OK();
            }
            if (!got.IsNotFound()) return got;
          }
          auto message = compute(item);
          if (!message.ok())
            return message.status().WithContext(fmt::format("stage {}, item {}", def.stage, item));
          auto bytes = EncodeEnvelope(**message);
          if (!bytes.ok()) return bytes.status();
          queue.Push({item, std::move(bytes).value()});
          return Status::OK();
        });
    queue.Close();
  });

  // The writer: this thread. On a commit failure it keeps draining so workers can finish.
  Status writer_status;
  std::vector<Encoded> batch;
  int64_t bytes_in_batch = 0;
  Encoded e;
  while (queue.Pop(&e)) {
    if (!writer_status.ok()) continue;
    bytes_in_batch += static_cast<int64_t>(e.bytes.size());
    progress.Advance(1);
    if (e.already) summary.skipped++;
    else summary.computed++;
    batch.push_back(std::move(e));
    if (static_cast<int>(batch.size()) >= batch_items || bytes_in_batch >= batch_bytes) {
      writer_status = commit_batch(batch);
      writer_failed.store(!writer_status.ok());
      bytes_in_batch = 0;
    }
  }
  workers.join();
  // What the workers finished before an error is still good: commit it, then report.
  if (writer_status.ok()) writer_status = commit_batch(batch);
  progress.Finish();
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  HS_RETURN_IF_ERROR(writer_status);
  HS_RETURN_IF_ERROR(worker_status);
  spdlog::info("{}: {} computed, {} resumed, {:.2f} s", key.ToString(), summary.computed,
               summary.skipped, summary.seconds);
  return summary;
}

}  // namespace hs
