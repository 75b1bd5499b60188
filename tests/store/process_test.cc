// The store across processes: a stage killed with SIGKILL mid-run, and two processes writing
// different stages into one store at once. Uses the fixture executable hs_test_stage_child.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <map>
#include <thread>

#include <gtest/gtest.h>

#include "lib/pipeline/cache_admin.h"
#include "lib/store/stage_runner.h"
#include "tests/store/test_util.h"

namespace hs {
namespace {

using testing_util::RunProcess;
using testing_util::StartProcess;
using testing_util::TempDir;

std::vector<std::string> Child(const std::string& cache, const std::string& stage, int items,
                               int payload, int delay_ms, int threads, int batch) {
  return {HS_STAGE_CHILD_BIN, cache, stage, std::to_string(items), std::to_string(payload),
          std::to_string(delay_ms), std::to_string(threads), std::to_string(batch)};
}

// Items of one stage (excluding the manifest), key -> value bytes.
std::map<std::string, std::string> Items(ArtifactStore& store, const std::string& stage_prefix) {
  std::map<std::string, std::string> out;
  auto txn = store.env().BeginRead();
  EXPECT_TRUE(txn.ok());
  EXPECT_TRUE(ScanPrefix(**txn, stage_prefix, [&](std::string_view k, std::string_view v) {
                if (k.find("@manifest") == std::string_view::npos) out.emplace(k, v);
                return true;
              }).ok());
  return out;
}

TEST(ProcessTest, KilledMidRunLeavesWholeFramesAndResumesToTheSameResult) {
  TempDir dir;
  const std::string cache = dir.Sub("killed"), clean = dir.Sub("clean");
  constexpr int kItems = 60;
  // Learn the stage key from a complete run elsewhere (the key does not depend on the store).
  const auto reference = RunProcess(Child(clean, "fx", kItems, 20000, 0, 2, 4));
  ASSERT_EQ(reference.exit_code, 0) << reference.err;
  const std::string stage_key = testing_util::StageKeyFromChildOutput(reference.out);
  const std::string prefix = stage_key + "/";

  const int pid = StartProcess(Child(cache, "fx", kItems, 20000, 25, 2, 4));
  ASSERT_GT(pid, 0);
  // Wait until some, not all, frames are committed, then kill without warning.
  size_t seen = 0;
  {
    std::unique_ptr<ArtifactStore> watcher;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (std::chrono::steady_clock::now() < deadline) {
      if (!watcher) {
        auto opened = ArtifactStore::Open(cache, [] {
          EnvironmentOptions o;
          o.create = false;
          return o;
        }());
        if (opened.ok()) watcher = std::move(opened).value();
      }
      if (watcher) seen = Items(*watcher, prefix).size();
      if (seen >= 12) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  ASSERT_EQ(kill(pid, SIGKILL), 0);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  ASSERT_GE(seen, 12u);

  size_t committed = 0;
  {
    auto store = ArtifactStore::Open(cache);
    ASSERT_TRUE(store.ok()) << store.status().ToString();
    auto key = ParseStageKey(stage_key);
    ASSERT_TRUE(key.ok());
    auto manifest = ReadManifest(**store, *key);
    ASSERT_TRUE(manifest.ok());
    EXPECT_FALSE(manifest->complete());
    auto report = VerifyStore(**store);  // every value whole
    ASSERT_TRUE(report.ok());
    EXPECT_TRUE(report->bad.empty()) << report->bad[0];
    committed = Items(**store, prefix).size();
    EXPECT_EQ(static_cast<int64_t>(committed), manifest->items_done());
    EXPECT_LT(committed, static_cast<size_t>(kItems)) << "the child finished before the kill";
  }

  const auto resumed = RunProcess(Child(cache, "fx", kItems, 20000, 0, 1, 4));
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_NE(resumed.out.find("computed=" + std::to_string(kItems - committed) + " "),
            std::string::npos)
      << resumed.out << " after " << committed;
  EXPECT_NE(resumed.out.find("skipped=" + std::to_string(committed) + " "), std::string::npos);

  const auto again = RunProcess(Child(cache, "fx", kItems, 20000, 0, 1, 4));
  EXPECT_NE(again.out.find("cache_hit=1"), std::string::npos) << again.out;

  auto a = ArtifactStore::Open(cache);
  auto b = ArtifactStore::Open(clean);
  ASSERT_TRUE(a.ok() && b.ok());
  const auto got = Items(**a, prefix), want = Items(**b, prefix);
  EXPECT_EQ(got.size(), static_cast<size_t>(kItems));
  EXPECT_TRUE(got == want) << "resumed result differs from an uninterrupted run";
}

TEST(ProcessTest, TwoProcessesWritingDifferentStagesLoseNothing) {
  TempDir dir;
  const std::string cache = dir.Sub("shared");
  constexpr int kItems = 40;
  const int a = StartProcess(Child(cache, "alpha", kItems, 30000, 3, 1, 3));
  const int b = StartProcess(Child(cache, "beta", kItems, 30000, 3, 1, 2));
  ASSERT_GT(a, 0);
  ASSERT_GT(b, 0);
  for (int pid : {a, b}) {
    int status = 0;
    waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFEXITED(status)) << "child killed by signal";
    EXPECT_EQ(WEXITSTATUS(status), 0);
  }
  auto store = ArtifactStore::Open(cache);
  ASSERT_TRUE(store.ok());
  auto stages = ListStages(**store, "");
  ASSERT_TRUE(stages.ok());
  ASSERT_EQ(stages->size(), 2u);
  for (const StageListing& l : *stages) {
    EXPECT_EQ(l.items, kItems) << l.stage;
    ASSERT_TRUE(l.has_manifest);
    EXPECT_TRUE(l.manifest.complete());
    EXPECT_EQ(l.manifest.items_done(), kItems);
  }
  auto report = VerifyStore(**store);
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->values, 2 * (kItems + 1));
  EXPECT_TRUE(report->bad.empty());
}

}  // namespace
}  // namespace hs
