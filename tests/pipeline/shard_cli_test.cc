// A run split into shards through the real executables, as experiments/slurm/phase.sh does it:
// each shard in a store of its own (hs-import / hs-extract --shard I/N) stopping where a model
// learns from every frame ("shard done"), its stages carried out as bundles (hs-cache export),
// the merge (hs-cache import of every shard's bundles) learning the model (--learn-only), the
// next phase's shards starting from the merged bundles (import --shard). The final merged store
// equals the unsharded run's, byte for byte (hs-cache diff). Also: a shard's store refuses an
// unsharded run, and hs-cache gc drops only what no kept experiment uses.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "tests/pipeline/stage_test_util.h"
#include "tests/store/test_util.h"

namespace hs {
namespace {

namespace fs = std::filesystem;
using testing_util::ProcessResult;
using testing_util::RunProcess;
using testing_util::TempDir;

const std::string kRepo = HS_SOURCE_DIR;
const std::string kBin = HS_BIN_DIR;
constexpr int kShards = 2;

std::string ExperimentText(const std::string& data, const std::string& layout = "") {
  return fmt::format(R"(name: "shards"
seed: 1
runtime {{ threads: 2 }}
dataset {{ source: NYUV2 path: "{0}/nyu_depth_v2_labeled.mat" }}
layout {{ {2} }}
gt_cuboids {{ class_map: "{1}/configs/classes/nyu21.pbtxt" }}
boundaries {{ num_eigenvectors: 0 train_frames: 3 samples_per_frame: 400 }}
superpixels {{ }}
descriptors {{ train_frames: 3 }}
)",
                     data, kRepo, layout);
}

// The STATE column of `stage`'s row in hs-cache status's table ("" when there is no row).
std::string StateOf(const std::string& table, const std::string& stage) {
  std::istringstream lines(table);
  std::string line;
  while (std::getline(lines, line)) {
    std::istringstream cells(line);
    std::string name, key, state;
    cells >> name >> key >> state;
    if (name == stage) return state;
  }
  return "";
}

std::string Describe(const ProcessResult& r) {
  return fmt::format("exit {}\nstdout: {}\nstderr: {}", r.exit_code, r.out, r.err);
}

class ShardCliTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    tmp_ = new TempDir();
    ASSERT_TRUE(testing_util::WriteSmallDemoDataset(kRepo, tmp_->Sub("data"), 8, 4).ok());
    experiment_ = tmp_->Sub("shards.pbtxt");
    std::ofstream(experiment_) << ExperimentText(tmp_->Sub("data"));
  }
  static void TearDownTestSuite() {
    delete tmp_;
    tmp_ = nullptr;
  }

  // hs-extract STEP / hs-import with the experiment on `cache`, and `extra` flags.
  static ProcessResult Run(const std::vector<std::string>& command, const std::string& cache,
                           const std::vector<std::string>& extra = {},
                           const std::string& experiment = experiment_) {
    std::vector<std::string> argv = {kBin + "/" + command[0]};
    argv.insert(argv.end(), command.begin() + 1, command.end());
    for (const std::string& a : {std::string("--experiment"), experiment, std::string("--cache"),
                                 cache, std::string("-q")})
      argv.push_back(a);
    argv.insert(argv.end(), extra.begin(), extra.end());
    return RunProcess(argv);
  }
  static ProcessResult Cache(const std::string& cache, std::vector<std::string> args) {
    std::vector<std::string> argv = {kBin + "/hs-cache", "--cache", cache, "-q"};
    argv.insert(argv.end(), args.begin(), args.end());
    return RunProcess(argv);
  }
  static std::string Shard(int i) { return fmt::format("{}/{}", i, kShards); }

  static TempDir* tmp_;
  static std::string experiment_;
};
TempDir* ShardCliTest::tmp_ = nullptr;
std::string ShardCliTest::experiment_;

TEST_F(ShardCliTest, ShardedPhasesMergedEqualTheWholeRunByteForByte) {
  const std::vector<std::vector<std::string>> chain = {{"hs-import"},
                                                       {"hs-extract", "layout"},
                                                       {"hs-extract", "gt-cuboids"},
                                                       {"hs-extract", "boundaries"},
                                                       {"hs-extract", "superpixels"},
                                                       {"hs-extract", "descriptors"}};
  const std::string whole = tmp_->Sub("whole");
  for (const auto& step : chain) {
    const ProcessResult r = Run(step, whole);
    ASSERT_EQ(r.exit_code, 0) << step.back() << ": " << Describe(r);
  }

  // Each phase: the shards' steps (those that stop where a model is learned say so), then the
  // merge's learning step; `expect_done` = the steps that stop in a shard.
  struct Phase {
    std::vector<std::vector<std::string>> shard_steps;
    std::vector<std::string> stops;      // steps whose shards print "shard done"
    std::vector<std::string> learn;      // the merge's --learn-only step ("" none)
  };
  const std::vector<Phase> phases = {
      {{{"hs-import"}, {"hs-extract", "layout"}, {"hs-extract", "gt-cuboids"},
        {"hs-extract", "boundaries"}},
       {"boundaries"},
       {"hs-extract", "boundaries"}},
      {{{"hs-extract", "boundaries"}, {"hs-extract", "superpixels"}, {"hs-extract", "descriptors"}},
       {"descriptors"},
       {"hs-extract", "descriptors"}},
      {{{"hs-extract", "descriptors"}}, {}, {}},
  };
  const std::string merged = tmp_->Sub("merged-bundles");
  fs::create_directories(merged);
  for (size_t p = 0; p < phases.size(); ++p) {
    std::vector<std::string> inputs;
    if (p > 0) inputs.push_back(merged);
    for (int i = 0; i < kShards; ++i) {
      const std::string store = tmp_->Sub(fmt::format("p{}-shard{}", p, i));
      if (p > 0) {
        const ProcessResult in = Cache(store, {"import", merged, "--shard", Shard(i)});
        ASSERT_EQ(in.exit_code, 0) << Describe(in);
      }
      for (const auto& step : phases[p].shard_steps) {
        const ProcessResult r = Run(step, store, {"--shard", Shard(i)});
        ASSERT_EQ(r.exit_code, 0) << "phase " << p << " " << step.back() << ": " << Describe(r);
        const bool stops = std::find(phases[p].stops.begin(), phases[p].stops.end(),
                                     step.back()) != phases[p].stops.end();
        EXPECT_EQ(r.out.find("shard done") != std::string::npos, stops)
            << "phase " << p << " " << step.back() << ": " << Describe(r);
      }
      // An unsharded run on a shard's store is refused, naming the shard.
      if (p == 0 && i == 0) {
        const ProcessResult r = Run({"hs-extract", "layout"}, store);
        EXPECT_NE(r.exit_code, 0);
        EXPECT_NE(r.err.find("shard 0/2"), std::string::npos) << Describe(r);
      }
      const std::string out = tmp_->Sub(fmt::format("p{}-bundles{}", p, i));
      const ProcessResult ex = Cache(store, {"export", "--to", out, "--skip-in", merged});
      ASSERT_EQ(ex.exit_code, 0) << Describe(ex);
      if (fs::exists(out) && !fs::is_empty(out)) inputs.push_back(out);
    }
    const std::string store = tmp_->Sub(fmt::format("p{}-merge", p));
    std::vector<std::string> import = {"import"};
    import.insert(import.end(), inputs.begin(), inputs.end());
    const ProcessResult in = Cache(store, import);
    ASSERT_EQ(in.exit_code, 0) << Describe(in);
    if (!phases[p].learn.empty()) {
      const ProcessResult r = Run(phases[p].learn, store, {"--learn-only"});
      ASSERT_EQ(r.exit_code, 0) << Describe(r);
    }
    const ProcessResult ex = Cache(store, {"export", "--to", merged, "--skip-in", merged});
    ASSERT_EQ(ex.exit_code, 0) << Describe(ex);
  }

  const std::string final_store = tmp_->Sub("final");
  const ProcessResult in = Cache(final_store, {"import", merged});
  ASSERT_EQ(in.exit_code, 0) << Describe(in);
  const ProcessResult diff = RunProcess({kBin + "/hs-cache", "diff", whole, final_store});
  EXPECT_EQ(diff.exit_code, 0) << Describe(diff);
  EXPECT_NE(diff.out.find("the same"), std::string::npos) << diff.out;
  // And the whole run's stages are complete there: a rerun of the last step is a cache hit.
  const ProcessResult again = Run({"hs-extract", "descriptors"}, final_store);
  EXPECT_EQ(again.exit_code, 0) << Describe(again);
  const ProcessResult status = RunProcess({kBin + "/hs-cache", "status", "--experiment",
                                           experiment_, "--cache", final_store});
  for (const char* stage : {"dataset", "layout", "gt-cuboids", "boundary-samples", "boundary-model",
                            "boundaries", "superpixels", "descriptor-model", "descriptors"})
    EXPECT_EQ(StateOf(status.out, stage), "complete") << stage << "\n" << status.out;
}

TEST_F(ShardCliTest, GcDropsOnlyTheStagesNoKeptExperimentUses) {
  const std::string store = tmp_->Sub("gc");
  const std::string other = tmp_->Sub("other.pbtxt");
  std::ofstream(other) << ExperimentText(tmp_->Sub("data"), "max_depth_m: 9");
  for (const auto& step :
       std::vector<std::vector<std::string>>{{"hs-import"}, {"hs-extract", "layout"}}) {
    ASSERT_EQ(Run(step, store).exit_code, 0);
    ASSERT_EQ(Run(step, store, {}, other).exit_code, 0);
  }
  auto layouts = [&] {
    const ProcessResult ls = Cache(store, {"ls", "layout/"});
    int n = 0;
    for (size_t at = 0; (at = ls.out.find("layout", at)) != std::string::npos; ++at) ++n;
    return n;
  };
  ASSERT_EQ(layouts(), 2);
  const ProcessResult dry = Cache(store, {"gc", "--keep", experiment_, "--dry-run"});
  ASSERT_EQ(dry.exit_code, 0) << Describe(dry);
  EXPECT_NE(dry.out.find("would drop"), std::string::npos) << dry.out;
  EXPECT_EQ(layouts(), 2);
  const ProcessResult gc = Cache(store, {"gc", "--keep", experiment_});
  ASSERT_EQ(gc.exit_code, 0) << Describe(gc);
  EXPECT_EQ(layouts(), 1) << gc.out;
  // The kept experiment's stages are still complete; of the other's, the dataset it shares is
  // kept and its own layout is gone.
  const ProcessResult status = RunProcess(
      {kBin + "/hs-cache", "status", "--experiment", experiment_, "--cache", store});
  EXPECT_EQ(StateOf(status.out, "dataset"), "complete") << status.out;
  EXPECT_EQ(StateOf(status.out, "layout"), "complete") << status.out;
  const ProcessResult status_other =
      RunProcess({kBin + "/hs-cache", "status", "--experiment", other, "--cache", store});
  EXPECT_EQ(StateOf(status_other.out, "dataset"), "complete") << status_other.out;
  EXPECT_EQ(StateOf(status_other.out, "layout"), "missing") << status_other.out;
}

}  // namespace
}  // namespace hs
