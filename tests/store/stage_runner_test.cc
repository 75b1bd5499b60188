// Tests for lib/store/stage_runner, in process: completion, cache hits, thread-count
// invariance, errors and resumption.
#include <atomic>
#include <map>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "lib/core/rng.h"
#include "lib/store/stage_runner.h"
#include "tests/fixtures/fixture.pb.h"
#include "tests/fixtures/fixture_stage.h"
#include "tests/store/test_util.h"

namespace hs {
namespace {

using holiscene::test::FixturePayload;
using holiscene::test::FixtureStageConfig;
using testing_util::TempDir;

std::vector<std::string> Items(int n) { return testing_util::FixtureItems(n); }

ComputeFn Fixture(const FixtureStageConfig& config, std::atomic<int>* calls,
                  std::string fail_on = "") {
  return testing_util::FixtureCompute(config, calls, std::move(fail_on));
}

std::map<std::string, std::string> Dump(ArtifactStore& store, const StageKey& key) {
  std::map<std::string, std::string> out;
  auto txn = store.env().BeginRead();
  EXPECT_TRUE(ScanPrefix(**txn, key.Prefix(), [&](std::string_view k, std::string_view v) {
                if (k.substr(key.Prefix().size()) != kManifestItem) out.emplace(k, v);
                return true;
              }).ok());
  return out;
}

RunnerOptions Quiet(int threads, int batch) {
  RunnerOptions o;
  o.threads = threads;
  o.batch_items = batch;
  o.progress = Progress::Mode::kSilent;
  return o;
}

TEST(StageRunnerTest, CompletesThenIsACacheHit) {
  TempDir dir;
  auto store = ArtifactStore::Open(dir.Sub("store"));
  ASSERT_TRUE(store.ok());
  FixtureStageConfig config;
  std::atomic<int> calls{0};
  const StageDefinition def{"fx", 1, &config, {}};
  FixturePayload summary_value;
  summary_value.set_item("all");
  auto first = RunPerFrameStage(**store, def, Items(37), Fixture(config, &calls), Quiet(2, 5),
                                {{"@summary", &summary_value}});
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  EXPECT_FALSE(first->cache_hit);
  EXPECT_EQ(first->computed, 37);
  EXPECT_EQ(calls.load(), 37);
  auto manifest = ReadManifest(**store, first->key);
  ASSERT_TRUE(manifest.ok());
  EXPECT_TRUE(manifest->complete());
  EXPECT_EQ(manifest->items_done(), 37);
  EXPECT_EQ(manifest->items_expected(), 37);
  EXPECT_EQ(manifest->stage(), "fx");
  EXPECT_EQ(manifest->key_hex(), first->key.hex());
  EXPECT_NE(manifest->config_text().find("payload_bytes: 1000"), std::string::npos);
  EXPECT_EQ(manifest->runs(), 1);
  EXPECT_TRUE(RequireComplete(**store, first->key).ok());
  // The stage-level item is written with the last frame and is not counted as a frame.
  FixturePayload stored_summary;
  ASSERT_TRUE((*store)->Get(first->key.ItemKey("@summary"), &stored_summary).ok());
  EXPECT_EQ(stored_summary.item(), "all");
  EXPECT_EQ(Dump(**store, first->key).size(), 38u);

  auto second = RunPerFrameStage(**store, def, Items(37), Fixture(config, &calls), Quiet(2, 5));
  ASSERT_TRUE(second.ok());
  EXPECT_TRUE(second->cache_hit);
  EXPECT_EQ(second->computed, 0);
  EXPECT_EQ(calls.load(), 37);
  EXPECT_EQ(second->key, first->key);
  // The hit from the manifest alone, as the runner gives it.
  auto hit = CacheHit(**store, first->key);
  ASSERT_TRUE(hit.ok()) << hit.status().ToString();
  ASSERT_TRUE(hit->has_value());
  EXPECT_TRUE((*hit)->cache_hit);
  EXPECT_EQ((*hit)->skipped, 37);
  EXPECT_EQ((*hit)->computed, 0);
  EXPECT_EQ((*hit)->key, first->key);
  EXPECT_EQ((*hit)->skipped, second->skipped);
  // A stage that never ran: no hit, no error.
  FixtureStageConfig other = config;
  other.set_payload_bytes(config.payload_bytes() + 1);
  auto never = CacheHit(**store, KeyOf(StageDefinition{"fx", 1, &other, {}}));
  ASSERT_TRUE(never.ok());
  EXPECT_FALSE(never->has_value());
}

TEST(StageRunnerTest, ResultsDoNotDependOnThreadsOrBatches) {
  TempDir dir;
  FixtureStageConfig config;
  std::atomic<int> calls{0};
  std::map<std::string, std::string> reference;
  StageKey reference_key;
  for (auto [threads, batch] : {std::pair{1, 1}, {2, 7}, {5, 64}}) {
    auto store = ArtifactStore::Open(dir.Sub(fmt::format("s{}_{}", threads, batch)));
    ASSERT_TRUE(store.ok());
    config.set_threads(threads);  // not in the key
    auto r = RunPerFrameStage(**store, {"fx", 1, &config, {}}, Items(50), Fixture(config, &calls),
                              Quiet(threads, batch));
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    const auto dump = Dump(**store, r->key);
    if (reference.empty()) {
      reference = dump;
      reference_key = r->key;
    } else {
      EXPECT_EQ(r->key, reference_key);
      EXPECT_EQ(dump, reference);
    }
  }
  EXPECT_EQ(reference.size(), 50u);
}

TEST(StageRunnerTest, AnErrorNamesTheItemKeepsFinishedWorkAndAResumeDoesTheRest) {
  TempDir dir;
  auto store = ArtifactStore::Open(dir.Sub("store"));
  ASSERT_TRUE(store.ok());
  FixtureStageConfig config;
  std::atomic<int> calls{0};
  const StageDefinition def{"fx", 1, &config, {}};
  FixturePayload summary_value;
  auto failed = RunPerFrameStage(**store, def, Items(40), Fixture(config, &calls, "000031"),
                                 Quiet(1, 4), {{"@summary", &summary_value}});
  ASSERT_FALSE(failed.ok());
  EXPECT_NE(failed.status().message().find("000031"), std::string::npos)
      << failed.status().message();
  EXPECT_NE(failed.status().message().find("field 'depth'"), std::string::npos);
  const StageKey key = KeyOf(def);
  auto manifest = ReadManifest(**store, key);
  ASSERT_TRUE(manifest.ok());
  EXPECT_FALSE(manifest->complete());
  const size_t kept = Dump(**store, key).size();
  EXPECT_EQ(kept, 30u);  // one thread: items 1..30 were computed before 31 failed
  FixturePayload absent;
  EXPECT_TRUE((*store)->Get(key.ItemKey("@summary"), &absent).IsNotFound());
  EXPECT_EQ(RequireComplete(**store, key).code(), StatusCode::kFailedPrecondition);
  auto no_hit = CacheHit(**store, key);  // incomplete: no hit
  ASSERT_TRUE(no_hit.ok());
  EXPECT_FALSE(no_hit->has_value());

  calls = 0;
  auto resumed = RunPerFrameStage(**store, def, Items(40), Fixture(config, &calls), Quiet(2, 4));
  ASSERT_TRUE(resumed.ok()) << resumed.status().ToString();
  EXPECT_EQ(resumed->skipped, 30);
  EXPECT_EQ(resumed->computed, 10);
  EXPECT_EQ(calls.load(), 10);
  manifest = ReadManifest(**store, key);
  EXPECT_TRUE(manifest->complete());
  EXPECT_EQ(manifest->runs(), 2);

  // Equal to an uninterrupted run.
  auto clean = ArtifactStore::Open(dir.Sub("clean"));
  ASSERT_TRUE(RunPerFrameStage(**clean, def, Items(40), Fixture(config, &calls), Quiet(2, 4)).ok());
  EXPECT_EQ(Dump(**store, key), Dump(**clean, key));
}

TEST(StageRunnerTest, RejectsBadDefinitions) {
  TempDir dir;
  auto store = ArtifactStore::Open(dir.Sub("store"));
  FixtureStageConfig config;
  std::atomic<int> calls{0};
  EXPECT_TRUE(RunPerFrameStage(**store, {"Bad/Name", 1, &config, {}}, Items(2),
                               Fixture(config, &calls), Quiet(1, 1))
                  .status()
                  .IsInvalidArgument());
  EXPECT_TRUE(RunPerFrameStage(**store, {"fx", 1, &config, {}}, {"a", "a"},
                               Fixture(config, &calls), Quiet(1, 1))
                  .status()
                  .IsInvalidArgument());
  EXPECT_EQ(calls.load(), 0);
}

TEST(StageRunnerTest, EmptyItemListCompletesAtOnce) {
  TempDir dir;
  auto store = ArtifactStore::Open(dir.Sub("store"));
  FixtureStageConfig config;
  std::atomic<int> calls{0};
  auto r = RunPerFrameStage(**store, {"fx", 1, &config, {}}, {}, Fixture(config, &calls),
                            Quiet(1, 1));
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(RequireComplete(**store, r->key).ok());
}

}  // namespace
}  // namespace hs
