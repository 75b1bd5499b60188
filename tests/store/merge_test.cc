// Tests for shards (--shard I/N in the runner), lib/store/merge (hs-cache merge, export,
// import): a stage run in N shard stores and merged equals the stage run whole, byte for byte;
// the manifest completes only with every shard; differing bytes are an error that writes
// nothing; bundles round-trip and refuse damage.
#include <atomic>
#include <filesystem>
#include <fstream>
#include <map>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "lib/core/rng.h"
#include "lib/store/merge.h"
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
ComputeFn Fixture(const FixtureStageConfig& config) { return testing_util::FixtureCompute(config); }

RunnerOptions Shard(int index, int count) {
  RunnerOptions o;
  o.threads = 2;
  o.batch_items = 3;
  o.progress = Progress::Mode::kSilent;
  o.shard_index = index;
  o.shard_count = count;
  return o;
}

// Every key and value of the store except manifests, shard records and the shard marker.
std::map<std::string, std::string> Values(ArtifactStore& store) {
  std::map<std::string, std::string> out;
  auto txn = store.env().BeginRead();
  EXPECT_TRUE(txn.ok());
  EXPECT_TRUE(ScanPrefix(**txn, "", [&](std::string_view k, std::string_view v) {
                const bool bookkeeping = k.find("/@manifest") != std::string_view::npos ||
                                         k.find("/@shard-") != std::string_view::npos ||
                                         k == kStoreShardKey;
                if (!bookkeeping) out.emplace(k, v);
                return true;
              }).ok());
  return out;
}

std::unique_ptr<ArtifactStore> Open(const std::string& dir) {
  auto s = ArtifactStore::Open(dir);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return std::move(s).value();
}

struct Fixture3 {
  FixtureStageConfig config;
  StageDefinition def;
  holiscene::test::FixturePayload level;  // a stage-level value every shard writes alike
  Fixture3() {
    config.set_seed(7);
    config.set_payload_bytes(100);
    def = StageDefinition{"fixture", 1, &config, {}};
    level.set_item("@split");
  }
  Status Run(ArtifactStore& store, const RunnerOptions& o, int n = 40) {
    return RunPerFrameStage(store, def, Items(n), Fixture(config), o, {{"@split", &level}}).status();
  }
};

TEST(ShardTest, ItemsAreDealtByNameAloneAndEveryItemToOneShard) {
  const std::vector<std::string> items = Items(200);
  std::vector<int> per(4, 0);
  for (const std::string& item : items) {
    const int s = ShardOfItem(item, 4);
    ASSERT_GE(s, 0);
    ASSERT_LT(s, 4);
    per[s]++;
    int in = 0;
    for (int i = 0; i < 4; ++i) in += InShard(item, Shard(i, 4));
    EXPECT_EQ(in, 1) << item;
    EXPECT_EQ(ShardOfItem(item, 4), ShardOfItem(std::string(item), 4));
  }
  // A hash deals evenly enough: each of 4 shards within 50 +- 20 of 200.
  for (int n : per) EXPECT_NEAR(n, 50, 20);
  EXPECT_EQ(ShardOfItem("000001", 1), 0);
}

TEST(ShardTest, ParseShardTakesIOverNAndRefusesTheRest) {
  RunnerOptions o;
  EXPECT_TRUE(ParseShard("2/4", "--shard", &o).ok());
  EXPECT_EQ(o.shard_index, 2);
  EXPECT_EQ(o.shard_count, 4);
  for (const char* bad : {"4/4", "-1/4", "1/0", "1", "a/b", "1/4x", "/4", "1/"}) {
    const Status s = ParseShard(bad, "--shard", &o);
    EXPECT_TRUE(s.IsInvalidArgument()) << bad;
    EXPECT_NE(s.message().find("--shard"), std::string::npos) << s.message();
  }
}

TEST(MergeTest, ShardsMergedEqualTheWholeRunAndCompleteOnlyWithEveryShard) {
  TempDir tmp;
  Fixture3 fx;
  auto whole = Open(tmp.Sub("whole"));
  ASSERT_TRUE(fx.Run(*whole, Shard(0, 1)).ok());
  const StageKey key = KeyOf(fx.def);

  std::vector<std::unique_ptr<ArtifactStore>> shards;
  int64_t dealt = 0;
  for (int i = 0; i < 3; ++i) {
    shards.push_back(Open(tmp.Sub(fmt::format("shard-{}", i))));
    ASSERT_TRUE(CheckStoreShard(*shards.back(), Shard(i, 3)).ok());
    ASSERT_TRUE(fx.Run(*shards.back(), Shard(i, 3)).ok());
    auto m = ReadManifest(*shards.back(), key);
    ASSERT_TRUE(m.ok());
    EXPECT_TRUE(m->complete());
    EXPECT_EQ(m->shard_index(), i);
    EXPECT_EQ(m->shard_count(), 3);
    dealt += m->items_expected();
  }
  EXPECT_EQ(dealt, 40);

  // Two of three shards: everything they hold, the stage not complete.
  auto merged = Open(tmp.Sub("merged"));
  auto first = MergeInto(*merged, {StoreSource(*shards[0]), StoreSource(*shards[2])});
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  auto m = ReadManifest(*merged, key);
  ASSERT_TRUE(m.ok());
  EXPECT_FALSE(m->complete());
  EXPECT_FALSE(RequireComplete(*merged, key).ok());
  // The third later: complete, and equal to the whole run byte for byte.
  auto second = MergeInto(*merged, {StoreSource(*shards[1])});
  ASSERT_TRUE(second.ok()) << second.status().ToString();
  m = ReadManifest(*merged, key);
  ASSERT_TRUE(m.ok());
  EXPECT_TRUE(m->complete());
  EXPECT_EQ(m->items_expected(), 40);
  EXPECT_EQ(m->shard_count(), 1);
  EXPECT_EQ(m->config_text(), ReadManifest(*whole, key)->config_text());
  EXPECT_TRUE(RequireComplete(*merged, key).ok());
  EXPECT_EQ(Values(*merged), Values(*whole));
  // A merged store is a whole store: a rerun there is a cache hit.
  auto rerun = RunPerFrameStage(*merged, fx.def, Items(40), Fixture(fx.config), Shard(0, 1));
  ASSERT_TRUE(rerun.ok());
  EXPECT_TRUE(rerun->cache_hit);
  // Merging again changes nothing.
  auto again = MergeInto(*merged, {StoreSource(*shards[0]), StoreSource(*shards[1])});
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->values_written, 0);
  // hs-cache diff's comparison: the same (manifests differ only in timings and shards).
  auto diff = CompareSources(StoreSource(*whole), StoreSource(*merged));
  ASSERT_TRUE(diff.ok()) << diff.status().ToString();
  EXPECT_TRUE(diff->same()) << (diff->examples.empty() ? "" : diff->examples[0]);
  EXPECT_EQ(diff->values_equal, 41);  // 40 frames and @split
  EXPECT_EQ(diff->manifests_equal, 1);
  // Against one shard alone: the other shards' frames only in the whole store, and the
  // manifests differ (items, complete).
  auto part = CompareSources(StoreSource(*whole), StoreSource(*shards[0]));
  ASSERT_TRUE(part.ok());
  EXPECT_FALSE(part->same());
  EXPECT_EQ(part->only_a, 40 - ReadManifest(*shards[0], key)->items_expected());
  EXPECT_EQ(part->only_b, 0);
  EXPECT_EQ(part->differ, 1);
}

TEST(MergeTest, CompareSeesAValueThatDiffersInOneByte) {
  TempDir tmp;
  Fixture3 fx;
  auto a = Open(tmp.Sub("a"));
  auto b = Open(tmp.Sub("b"));
  ASSERT_TRUE(fx.Run(*a, Shard(0, 1), 10).ok());
  ASSERT_TRUE(fx.Run(*b, Shard(0, 1), 10).ok());
  // The same value with one byte of its payload changed, under the key of frame 000003.
  const std::string key = KeyOf(fx.def).ToString() + "/000003";
  FixturePayload p;
  ASSERT_TRUE(b->Get(key, &p).ok());
  (*p.mutable_data())[5] ^= 1;
  ASSERT_TRUE(b->Put(key, p).ok());
  auto diff = CompareSources(StoreSource(*a), StoreSource(*b));
  ASSERT_TRUE(diff.ok());
  EXPECT_EQ(diff->differ, 1);
  EXPECT_EQ(diff->values_equal, 10);
  ASSERT_EQ(diff->examples.size(), 1u);
  EXPECT_NE(diff->examples[0].find(key), std::string::npos) << diff->examples[0];
}

TEST(MergeTest, DifferingBytesUnderOneKeyAreAnErrorAndNothingIsWritten) {
  TempDir tmp;
  Fixture3 fx;
  auto a = Open(tmp.Sub("a"));
  auto b = Open(tmp.Sub("b"));
  ASSERT_TRUE(CheckStoreShard(*a, Shard(0, 2)).ok());
  ASSERT_TRUE(CheckStoreShard(*b, Shard(1, 2)).ok());
  ASSERT_TRUE(fx.Run(*a, Shard(0, 2)).ok());
  ASSERT_TRUE(fx.Run(*b, Shard(1, 2)).ok());
  // b's @split differs from a's.
  const StageKey key = KeyOf(fx.def);
  holiscene::test::FixturePayload other;
  other.set_item("something else");
  ASSERT_TRUE(b->Put(key.ItemKey("@split"), other).ok());
  auto merged = Open(tmp.Sub("merged"));
  auto result = MergeInto(*merged, {StoreSource(*a), StoreSource(*b)});
  ASSERT_FALSE(result.ok());
  EXPECT_NE(result.status().message().find(key.ItemKey("@split")), std::string::npos)
      << result.status().message();
  EXPECT_TRUE(Values(*merged).empty());
}

TEST(MergeTest, AShardMayNotWriteIntoAWholeStoreNorAWholeRunIntoAShardStore) {
  TempDir tmp;
  Fixture3 fx;
  auto whole = Open(tmp.Sub("whole"));
  ASSERT_TRUE(fx.Run(*whole, Shard(0, 1)).ok());
  const Status s = CheckStoreShard(*whole, Shard(1, 4));
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(s.message().find("--shard 1/4"), std::string::npos) << s.message();

  auto shard = Open(tmp.Sub("shard"));
  ASSERT_TRUE(CheckStoreShard(*shard, Shard(1, 4)).ok());
  EXPECT_TRUE(CheckStoreShard(*shard, Shard(1, 4)).ok());
  const Status w = CheckStoreShard(*shard, Shard(0, 1));
  EXPECT_EQ(w.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(w.message().find("shard 1/4"), std::string::npos) << w.message();
  EXPECT_EQ(CheckStoreShard(*shard, Shard(2, 4)).code(), StatusCode::kFailedPrecondition);
  // Nor does a merge write into a shard's store.
  EXPECT_EQ(MergeInto(*shard, {StoreSource(*whole)}).status().code(),
            StatusCode::kFailedPrecondition);
}

TEST(MergeTest, AModelStageRefusesToRunInAShard) {
  TempDir tmp;
  Fixture3 fx;
  auto shard = Open(tmp.Sub("shard"));
  FixturePayload model;
  const auto s = RunPerFrameStage(*shard, fx.def, {}, nullptr, Shard(1, 2), {{"@model", &model}});
  ASSERT_FALSE(s.ok());
  EXPECT_TRUE(s.status().IsUnavailable()) << s.status().ToString();
  EXPECT_TRUE(RequireWholeStore(Shard(0, 1), "x", "y").ok());
}

TEST(BundleTest, ExportImportRoundTripsAndAShardImportTakesItsFramesOnly) {
  TempDir tmp;
  Fixture3 fx;
  auto whole = Open(tmp.Sub("whole"));
  // A "dataset" stage names the frames; "fixture" is a per-frame stage over them.
  FixtureStageConfig dataset_config;
  dataset_config.set_seed(1);
  dataset_config.set_payload_bytes(10);
  const StageDefinition dataset{"dataset", 1, &dataset_config, {}};
  ASSERT_TRUE(RunPerFrameStage(*whole, dataset, Items(40), Fixture(dataset_config), Shard(0, 1)).ok());
  ASSERT_TRUE(fx.Run(*whole, Shard(0, 1)).ok());
  const StageKey key = KeyOf(fx.def);
  const std::string dir = tmp.Sub("bundles");
  std::filesystem::create_directories(dir);
  auto n = WriteBundle(*whole, key.Prefix(), dir + "/fixture.hsb");
  ASSERT_TRUE(n.ok()) << n.status().ToString();
  EXPECT_EQ(*n, 40 + 2);  // frames, @split, @manifest
  ASSERT_TRUE(WriteBundle(*whole, KeyOf(dataset).Prefix(), dir + "/dataset.hsb").ok());
  auto files = BundleFiles(dir);
  ASSERT_TRUE(files.ok());
  ASSERT_EQ(files->size(), 2u);

  auto copy = Open(tmp.Sub("copy"));
  std::vector<MergeSource> sources;
  for (const std::string& f : *files) sources.push_back(BundleSource(f));
  ASSERT_TRUE(MergeInto(*copy, sources).ok());
  EXPECT_EQ(Values(*copy), Values(*whole));
  EXPECT_TRUE(RequireComplete(*copy, key).ok());

  // Shard 1 of 3: its frames, the stage-level values, a complete manifest of that shard.
  auto shard = Open(tmp.Sub("shard"));
  MergeOptions options;
  options.shard_index = 1;
  options.shard_count = 3;
  ASSERT_TRUE(MergeInto(*shard, sources, options).ok());
  auto marker = StoreShard(*shard);
  ASSERT_TRUE(marker.ok());
  EXPECT_EQ(*marker, (std::pair<int, int>{1, 3}));
  auto m = ReadManifest(*shard, key);
  ASSERT_TRUE(m.ok());
  EXPECT_TRUE(m->complete());
  EXPECT_EQ(m->shard_index(), 1);
  int expected = 0;
  for (const std::string& item : Items(40)) expected += ShardOfItem(item, 3) == 1;
  EXPECT_EQ(m->items_expected(), expected);
  FixturePayload split;
  EXPECT_TRUE(shard->Get(key.ItemKey("@split"), &split).ok());
  // The stage rerun in the shard is a cache hit.
  auto rerun = fx.Run(*shard, Shard(1, 3));
  EXPECT_TRUE(rerun.ok());
}

TEST(BundleTest, ADamagedBundleIsRefusedNamingItAndNothingIsWritten) {
  TempDir tmp;
  Fixture3 fx;
  auto whole = Open(tmp.Sub("whole"));
  ASSERT_TRUE(fx.Run(*whole, Shard(0, 1)).ok());
  const std::string path = tmp.Sub("fixture.hsb");
  ASSERT_TRUE(WriteBundle(*whole, KeyOf(fx.def).Prefix(), path).ok());
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  auto refused = [&](const std::string& damaged, const char* what) {
    const std::string p = tmp.Sub("damaged.hsb");
    std::ofstream(p, std::ios::binary | std::ios::trunc) << damaged;
    auto dst = ArtifactStore::Open(tmp.Sub(std::string("dst-") + what));
    ASSERT_TRUE(dst.ok());
    auto r = MergeInto(**dst, {BundleSource(p)});
    ASSERT_FALSE(r.ok()) << what;
    EXPECT_NE(r.status().message().find(p), std::string::npos) << r.status().message();
    EXPECT_TRUE(Values(**dst).empty()) << what;
  };
  refused(bytes.substr(0, bytes.size() / 2), "truncated");
  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x20;
  refused(flipped, "flipped");
  refused("not a bundle at all", "garbage");
  std::string newer = bytes;
  newer[8] = 9;  // format version 9
  refused(newer, "newer");
}

}  // namespace
}  // namespace hs
