// Faults, through the real executables on 12 small synthetic frames (6 train) in temporary stores:
// - every stage's executable killed with SIGKILL at a seeded random point (per-frame stages after
//   the Nth committed item seen in the store, training stages after a delay drawn within their
//   measured run time), then rerun: every value is byte-identical to an uninterrupted run's and
//   every manifest equal but for its timings and run count;
// - two experiments that share their early stages run at once by two `make -j2` of
//   experiments/experiment.mk on one store: both finish, `hs-cache verify` passes, every stage is
//   complete and equal to the uninterrupted run's; and two runs of one stage at once never leave
//   a complete stage marked incomplete (the fixture stage, polled);
// - the LMDB map filling up mid-stage (--map-size) and the disk filling up (a tmpfs of a few MiB;
//   skipped when this process cannot mount one): one clear line naming the store and what to do,
//   `hs-cache verify` passes, and a rerun with room ends equal to an uninterrupted run.
// The whole file is one ctest (the uninterrupted chain runs once per process).
#include <signal.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <regex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "lib/pipeline/cache_admin.h"
#include "lib/store/artifact_store.h"
#include "lib/store/stage_key.h"
#include "lib/store/stage_runner.h"
#include "schemas/store.pb.h"
#include "tests/pipeline/stage_test_util.h"
#include "tests/store/test_util.h"

namespace hs {
namespace {

namespace fs = std::filesystem;
using testing_util::ProcessResult;
using testing_util::RunProcess;
using testing_util::StartProcess;
using testing_util::TempDir;
using Clock = std::chrono::steady_clock;

const std::string kRepo = HS_SOURCE_DIR;
const std::string kBin = HS_BIN_DIR;
constexpr int kFrames = 12;
constexpr int kTrainFrames = 6;
constexpr uint32_t kSeed = 20240601;  // the kill points derive from it (printed per stage)

double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// The experiment every fault runs: the unary stages test's cheap configuration, and a CRF of one
// ground-truth and one candidates configuration. Frames commit one at a time (more kill points).
std::string ExperimentText(const std::string& data, const std::string& extra = "") {
  return fmt::format(R"(name: "faults"
seed: 1
runtime {{ threads: 2 batch_frames: 1 }}
dataset {{ source: NYUV2 path: "{0}/nyu_depth_v2_labeled.mat" }}
gt_cuboids {{ class_map: "{1}/configs/classes/nyu21.pbtxt" }}
boundaries {{ num_eigenvectors: 0 train_frames: 2 samples_per_frame: 400 }}
proposals {{ grid: 3 num_lambdas: 8 max_proposals: 80 }}
ranker {{ max_samples: 400 cv_samples: 200 }}
candidates {{ }}
superpixels {{ {2} }}
descriptors {{ train_frames: 3 }}
unary_models {{ folds: 3 segmentation_samples: 3000 max_rows: 600 cv_rows: 300 min_scene_frames: 2 }}
features {{ }}
crf {{
  configurations {{ name: "seg. + geo." on: "truth" potentials: "segmentation" potentials: "geometry" }}
  configurations {{ name: "candidates" on: "candidates" potentials: "segmentation"
                    potentials: "geometry" potentials: "ranking" potentials: "scene" }}
  learning {{ train_k: 6 c_values: 0.01 c_values: 0.1 epsilon_values: 1 validation_fraction: 0.5
             outer_iterations: 12 tolerance: 0 checkpoint_every: 2 }}
  inference {{ k: 3 k: 6 }}
}}
)",
                     data, kRepo, extra);
}

// One executable run of the chain.
struct Step {
  std::string name;
  std::vector<std::string> command;  // program (in kBin) and subcommand
  bool per_frame;                    // killed after the Nth committed item, else after a delay
};

const std::vector<Step>& Steps() {
  static const std::vector<Step> steps = {
      {"import", {"hs-import"}, true},
      {"layout", {"hs-extract", "layout"}, true},
      {"gt-cuboids", {"hs-extract", "gt-cuboids"}, true},
      {"boundaries", {"hs-extract", "boundaries"}, true},
      {"proposals", {"hs-extract", "proposals"}, true},
      {"ranker", {"hs-train-ranker"}, false},
      {"candidates", {"hs-extract", "candidates"}, true},
      {"superpixels", {"hs-extract", "superpixels"}, true},
      {"descriptors", {"hs-extract", "descriptors"}, true},
      {"unary-models", {"hs-train-svm"}, false},
      {"features", {"hs-extract", "features"}, true},
      {"crf-learning", {"hs-train-crf"}, false},
      {"crf-scores", {"hs-score"}, true},
  };
  return steps;
}

std::vector<std::string> Command(const Step& step, const std::string& experiment,
                                 const std::string& cache,
                                 const std::vector<std::string>& extra = {}) {
  std::vector<std::string> argv = {kBin + "/" + step.command[0]};
  argv.insert(argv.end(), step.command.begin() + 1, step.command.end());
  for (const std::string& a : {std::string("--experiment"), experiment, std::string("--cache"),
                               cache, std::string("-q")})
    argv.push_back(a);
  argv.insert(argv.end(), extra.begin(), extra.end());
  return argv;
}

std::string Describe(const ProcessResult& r) {
  return fmt::format("exit {}\nstdout: {}\nstderr: {}", r.exit_code, r.out, r.err);
}

EnvironmentOptions Existing(bool read_only = false) {
  EnvironmentOptions o;
  o.create = false;
  o.read_only = read_only;
  return o;
}

// "<stage>/<hex>/" -> number of its keys, for every stage in the store.
std::map<std::string, int64_t> StagePrefixes(ArtifactStore& store) {
  std::map<std::string, int64_t> out;
  auto txn = store.env().BeginRead();
  if (!txn.ok()) return out;
  (void)ScanPrefix(**txn, "", [&](std::string_view k, std::string_view) {
    auto parsed = ParseStoreKey(k);
    if (parsed.ok()) ++out[parsed->stage + "/" + parsed->hex + "/"];
    return true;
  });
  return out;
}

// Every key under any of `prefixes` with its raw value.
std::map<std::string, std::string> ValuesUnder(ArtifactStore& store,
                                               const std::set<std::string>& prefixes) {
  std::map<std::string, std::string> out;
  auto txn = store.env().BeginRead();
  EXPECT_TRUE(txn.ok());
  if (!txn.ok()) return out;
  for (const std::string& p : prefixes)
    EXPECT_TRUE(ScanPrefix(**txn, p, [&](std::string_view k, std::string_view v) {
                  out.emplace(k, v);
                  return true;
                }).ok());
  return out;
}

// Items (not stage-level values, not the manifest) committed under `prefixes`; -1 if unreadable.
int64_t ItemsUnder(ArtifactStore& store, const std::set<std::string>& prefixes) {
  auto txn = store.env().BeginRead();
  if (!txn.ok()) return -1;
  int64_t n = 0;
  for (const std::string& p : prefixes)
    if (!ScanPrefix(**txn, p, [&](std::string_view k, std::string_view) {
           if (!IsStageLevelItem(k.substr(p.size()))) ++n;
           return true;
         }).ok())
      return -1;
  return n;
}

// A manifest with what differs between runs of the same work (timings, run count, build)
// cleared, as text; or the error.
std::string ManifestWithoutTimings(std::string_view bytes, std::string_view key) {
  holiscene::Manifest m;
  const Status s = DecodeEnvelope(bytes, key, &m);
  if (!s.ok()) return s.ToString();
  m.clear_runs();
  m.clear_wall_seconds();
  m.clear_updated_unix();
  m.clear_tool_version();
  return m.DebugString();
}

// The store `got` under `prefixes` equals the uninterrupted `want`: the same keys, the same value
// bytes, manifests equal but for their timings. Returns how many keys were compared.
int64_t ExpectSameArtifacts(ArtifactStore& got, ArtifactStore& want,
                            const std::set<std::string>& prefixes) {
  const auto a = ValuesUnder(got, prefixes), b = ValuesUnder(want, prefixes);
  for (const auto& [k, v] : b)
    if (!a.count(k)) ADD_FAILURE() << "missing after the rerun: " << k;
  for (const auto& [k, v] : a) {
    auto it = b.find(k);
    if (it == b.end()) {
      ADD_FAILURE() << "not in the uninterrupted run: " << k;
      continue;
    }
    if (k.size() >= std::string_view(kManifestItem).size() &&
        k.substr(k.size() - std::string_view(kManifestItem).size()) == kManifestItem) {
      EXPECT_EQ(ManifestWithoutTimings(v, k), ManifestWithoutTimings(it->second, k)) << k;
      holiscene::Manifest m;
      if (DecodeEnvelope(v, k, &m).ok()) EXPECT_TRUE(m.complete()) << k;
    } else {
      EXPECT_TRUE(v == it->second) << k << ": value bytes differ from the uninterrupted run's";
    }
  }
  return static_cast<int64_t>(a.size());
}

// Writes the keys of `from` under `prefixes` into a new store at `dir`.
Status CopyPrefixes(ArtifactStore& from, const std::string& dir,
                    const std::set<std::string>& prefixes) {
  HS_ASSIGN_OR_RETURN(auto to, ArtifactStore::Open(dir));
  HS_ASSIGN_OR_RETURN(auto read, from.env().BeginRead());
  HS_ASSIGN_OR_RETURN(auto write, to->env().BeginWrite());
  Status put;
  for (const std::string& p : prefixes) {
    HS_RETURN_IF_ERROR(ScanPrefix(*read, p, [&](std::string_view k, std::string_view v) {
      put = write->Put(k, v);
      return put.ok();
    }));
    HS_RETURN_IF_ERROR(put);
  }
  return write->Commit();
}

// Sums "N <unit> computed, M already there" over a command's summary lines.
struct Printed {
  int64_t computed = 0, already = 0, lines = 0, hits = 0;
};
Printed ParseSummaries(const std::string& out) {
  Printed p;
  static const std::regex run(R"((\d+) \S+ computed, (\d+) already there)");
  static const std::regex hit(R"(: cache hit \()");
  for (auto it = std::sregex_iterator(out.begin(), out.end(), run); it != std::sregex_iterator();
       ++it) {
    p.computed += std::stoll((*it)[1]);
    p.already += std::stoll((*it)[2]);
    ++p.lines;
  }
  for (auto it = std::sregex_iterator(out.begin(), out.end(), hit); it != std::sregex_iterator();
       ++it)
    ++p.hits;
  return p;
}

// The uninterrupted chain, once per process: each step's stage prefixes and wall time.
class Reference {
 public:
  static Reference& Get() {
    static Reference* r = new Reference;
    return *r;
  }
  const std::string& error() const { return error_; }
  ArtifactStore& store() { return *store_; }
  const std::string& experiment() const { return experiment_; }
  const std::string& data() const { return data_; }
  TempDir& dir() { return dir_; }
  const std::set<std::string>& PrefixesOf(const std::string& step) { return prefixes_[step]; }
  int64_t ItemsOf(const std::string& step) { return items_[step]; }
  double SecondsOf(const std::string& step) { return seconds_[step]; }
  // The prefixes of every step before `step` (its inputs and theirs), or through it.
  std::set<std::string> Upstream(const std::string& step, bool inclusive) {
    std::set<std::string> out;
    for (const Step& s : Steps()) {
      if (s.name == step && !inclusive) break;
      out.insert(prefixes_[s.name].begin(), prefixes_[s.name].end());
      if (s.name == step) break;
    }
    return out;
  }

 private:
  Reference() {
    const auto t0 = Clock::now();
    data_ = dir_.Sub("synth");
    Status s = testing_util::WriteSmallDemoDataset(kRepo, data_, kFrames, kTrainFrames);
    if (!s.ok()) {
      error_ = "dataset: " + s.ToString();
      return;
    }
    experiment_ = dir_.Sub("experiment.pbtxt");
    std::ofstream(experiment_) << ExperimentText(data_);
    const std::string cache = dir_.Sub("reference");
    std::map<std::string, int64_t> before;
    for (const Step& step : Steps()) {
      const auto t = Clock::now();
      const ProcessResult r = RunProcess(Command(step, experiment_, cache));
      seconds_[step.name] = SecondsSince(t);
      if (r.exit_code != 0) {
        error_ = step.name + ": " + Describe(r);
        return;
      }
      auto store = ArtifactStore::Open(cache, Existing(true));
      if (!store.ok()) {
        error_ = step.name + ": " + store.status().ToString();
        return;
      }
      const auto after = StagePrefixes(**store);
      for (const auto& [prefix, keys] : after)
        if (!before.count(prefix)) prefixes_[step.name].insert(prefix);
      items_[step.name] = ItemsUnder(**store, prefixes_[step.name]);
      before = after;
      std::printf("[timing] reference %s: %.1f s, %zu stages, %lld items\n", step.name.c_str(),
                  seconds_[step.name], prefixes_[step.name].size(),
                  static_cast<long long>(items_[step.name]));
    }
    auto store = ArtifactStore::Open(cache, Existing(true));
    if (!store.ok()) {
      error_ = store.status().ToString();
      return;
    }
    store_ = std::move(store).value();
    std::printf("[timing] reference chain: %.1f s\n", SecondsSince(t0));
  }

  TempDir dir_;
  std::string data_, experiment_, error_;
  std::unique_ptr<ArtifactStore> store_;
  std::map<std::string, std::set<std::string>> prefixes_;
  std::map<std::string, int64_t> items_;
  std::map<std::string, double> seconds_;
};

class FaultTest : public testing::Test {
 protected:
  void SetUp() override {
    if (!Reference::Get().error().empty())
      FAIL() << "the uninterrupted chain did not run: " << Reference::Get().error();
  }
};

// ---------------------------------------------------------------------------------------------
// Killed with SIGKILL at a random point, then rerun.

class KilledStageTest : public FaultTest, public testing::WithParamInterface<int> {};

TEST_P(KilledStageTest, RerunAfterSigkillEqualsAnUninterruptedRun) {
  const Step& step = Steps()[GetParam()];
  Reference& ref = Reference::Get();
  const std::set<std::string>& own = ref.PrefixesOf(step.name);
  ASSERT_FALSE(own.empty()) << step.name << " wrote no stage in the uninterrupted run";
  const int64_t items = ref.ItemsOf(step.name);
  std::mt19937 rng(kSeed + GetParam());
  const auto t0 = Clock::now();

  // Up to three attempts at a kill that lands while the stage runs (a drawn point past the end
  // is drawn again, earlier).
  std::string cache;
  int64_t committed_at_kill = -1;
  bool killed = false;
  for (int attempt = 0; attempt < 3 && !killed; ++attempt) {
    cache = ref.dir().Sub(fmt::format("killed-{}-{}", step.name, attempt));
    ASSERT_TRUE(CopyPrefixes(ref.store(), cache, ref.Upstream(step.name, false)).ok());
    int64_t kill_after_items = -1;
    double kill_after_s = -1;
    if (step.per_frame && items >= 3) {
      kill_after_items = std::uniform_int_distribution<int64_t>(1, std::max<int64_t>(1, (items - 2) >> attempt))(rng);
    } else {
      kill_after_s = std::uniform_real_distribution<double>(0.15, 0.75)(rng) *
                     ref.SecondsOf(step.name) / (1 << attempt);
    }
    std::printf("[kill] %s: attempt %d, after %s\n", step.name.c_str(), attempt,
                kill_after_items >= 0 ? fmt::format("{} of {} items", kill_after_items, items).c_str()
                                      : fmt::format("{:.2f} s", kill_after_s).c_str());
    const int pid = StartProcess(Command(step, ref.experiment(), cache));
    ASSERT_GT(pid, 0);
    int status = 0;
    bool exited = false;
    const auto start = Clock::now();
    if (kill_after_items >= 0) {
      auto watcher = ArtifactStore::Open(cache, Existing(true));
      ASSERT_TRUE(watcher.ok()) << watcher.status().ToString();
      while (SecondsSince(start) < 120) {
        if (ItemsUnder(**watcher, own) >= kill_after_items) break;
        if (waitpid(pid, &status, WNOHANG) == pid) {
          exited = true;
          break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
    } else {
      while (SecondsSince(start) < kill_after_s) {
        if (waitpid(pid, &status, WNOHANG) == pid) {
          exited = true;
          break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
    }
    if (!exited) {
      ASSERT_EQ(kill(pid, SIGKILL), 0);
      ASSERT_EQ(waitpid(pid, &status, 0), pid);
    }
    if (WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) {
      killed = true;
      // A fast stage can finish its last commit between the watcher's look and the signal: a
      // kill after every stage it writes is complete interrupted nothing; again, earlier.
      auto store = ArtifactStore::Open(cache, Existing(true));
      ASSERT_TRUE(store.ok()) << store.status().ToString();
      int64_t complete = 0;
      for (const std::string& p : own) {
        holiscene::Manifest m;
        if ((*store)->Get(p + std::string(kManifestItem), &m).ok() && m.complete()) ++complete;
      }
      if (complete == static_cast<int64_t>(own.size())) {
        killed = false;
        std::printf("[kill] %s was complete when the kill landed; again, earlier\n",
                    step.name.c_str());
      }
    } else {
      ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
          << step.name << " failed on its own, status " << status;
      std::printf("[kill] %s finished before the kill landed; again, earlier\n", step.name.c_str());
    }
  }
  ASSERT_TRUE(killed) << step.name << " finished before every drawn kill point";

  // Whole values only, and the killed stage is not complete.
  {
    auto store = ArtifactStore::Open(cache, Existing());
    ASSERT_TRUE(store.ok()) << store.status().ToString();
    auto report = VerifyStore(**store);
    ASSERT_TRUE(report.ok()) << report.status().ToString();
    EXPECT_TRUE(report->bad.empty()) << report->bad.front();
    committed_at_kill = ItemsUnder(**store, own);
    int64_t complete = 0;
    for (const std::string& p : own) {
      holiscene::Manifest m;
      const std::string key = p + std::string(kManifestItem);
      if ((*store)->Get(key, &m).ok() && m.complete()) ++complete;
    }
    EXPECT_LT(complete, static_cast<int64_t>(own.size()))
        << step.name << ": every stage it writes was complete at the kill";
    std::printf("[kill] %s: killed with %lld of %lld items committed\n", step.name.c_str(),
                static_cast<long long>(committed_at_kill), static_cast<long long>(items));
  }

  const ProcessResult rerun = RunProcess(Command(step, ref.experiment(), cache));
  ASSERT_EQ(rerun.exit_code, 0) << Describe(rerun);
  if (step.per_frame) {
    // It resumed: what was committed is not computed again.
    const Printed p = ParseSummaries(rerun.out);
    EXPECT_GT(p.lines + p.hits, 0) << rerun.out;
    EXPECT_LE(p.computed, items - committed_at_kill) << rerun.out;
  }
  // Once complete, a run is a cache hit that writes nothing (not even its manifest).
  std::map<std::string, std::string> complete;
  {
    auto store = ArtifactStore::Open(cache, Existing(true));
    ASSERT_TRUE(store.ok()) << store.status().ToString();
    complete = ValuesUnder(**store, own);
  }
  const ProcessResult again = RunProcess(Command(step, ref.experiment(), cache));
  ASSERT_EQ(again.exit_code, 0) << Describe(again);
  EXPECT_EQ(ParseSummaries(again.out).computed, 0) << "a complete stage ran again: " << again.out;

  auto got = ArtifactStore::Open(cache, Existing(true));
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  EXPECT_TRUE(ValuesUnder(**got, own) == complete) << "a complete stage was written again";
  const int64_t compared =
      ExpectSameArtifacts(**got, ref.store(), ref.Upstream(step.name, true));
  EXPECT_GT(compared, 0);
  EXPECT_EQ(StagePrefixes(**got).size(), ref.Upstream(step.name, true).size())
      << "the rerun wrote a stage the uninterrupted run did not";
  std::printf("[timing] %s killed and rerun: %.1f s (%lld keys compared)\n", step.name.c_str(),
              SecondsSince(t0), static_cast<long long>(compared));
}

INSTANTIATE_TEST_SUITE_P(EveryStage, KilledStageTest,
                         testing::Range(0, static_cast<int>(Steps().size())),
                         [](const testing::TestParamInfo<int>& info) {
                           std::string name = Steps()[info.param].name;
                           for (char& c : name)
                             if (c == '-') c = '_';
                           return name;
                         });

// ---------------------------------------------------------------------------------------------
// Two experiments sharing one store, at once.

// Two runs of one per-frame stage at once (the fixture stage, the second started once the first
// has committed some items): the manifest, polled all along, never goes back from complete to
// incomplete, and never says fewer items done than are stored. A regression would make the
// next stage of the first run refuse its input ("incomplete: rerun it").
TEST(ConcurrentStageTest, TwoRunsOfOneStageNeverMarkACompleteStageIncomplete) {
  TempDir dir;
  const std::string cache = dir.Sub("shared");
  constexpr int kItems = 40;
  auto child = [&](int delay_ms) {
    return std::vector<std::string>{HS_STAGE_CHILD_BIN, cache, "shared", std::to_string(kItems),
                                    "2000", std::to_string(delay_ms), "1", "1"};
  };
  const int first = StartProcess(child(10));
  ASSERT_GT(first, 0);
  std::unique_ptr<ArtifactStore> watcher;
  const auto start = Clock::now();
  int second = -1;
  bool first_done = false, second_done = false, seen_complete = false, regressed = false;
  std::string regression;
  auto reap = [&](int pid, bool* done) {
    int status = 0;
    if (pid > 0 && !*done && waitpid(pid, &status, WNOHANG) == pid) {
      *done = true;
      EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "child status " << status;
    }
  };
  while (SecondsSince(start) < 60 && !(first_done && second_done)) {
    if (!watcher) {
      auto opened = ArtifactStore::Open(cache, Existing(true));
      if (opened.ok()) watcher = std::move(opened).value();
    }
    if (watcher) {
      auto txn = watcher->env().BeginRead();
      ASSERT_TRUE(txn.ok());
      int64_t stored = 0;
      holiscene::Manifest m;
      bool have = false;
      ASSERT_TRUE(ScanPrefix(**txn, "shared/", [&](std::string_view k, std::string_view v) {
                    auto parsed = ParseStoreKey(k);
                    if (!parsed.ok()) return true;
                    if (parsed->item == kManifestItem) have = DecodeEnvelope(v, k, &m).ok();
                    else ++stored;
                    return true;
                  }).ok());
      if (have && m.complete()) seen_complete = true;
      if (have && !m.complete() && seen_complete && !regressed) {
        regressed = true;
        regression = fmt::format("{} of {} items done, {} stored", m.items_done(),
                                 m.items_expected(), stored);
      }
      if (second < 0 && stored >= 10) {
        second = StartProcess(child(1));
        ASSERT_GT(second, 0);
      }
    }
    reap(first, &first_done);
    reap(second, &second_done);
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_GT(second, 0) << "the second run never started";
  ASSERT_TRUE(first_done && second_done) << "the stage runs did not end in 60 s";
  EXPECT_TRUE(seen_complete);
  EXPECT_FALSE(regressed) << "a complete stage was marked incomplete by the other run: "
                          << regression;
  ASSERT_TRUE(watcher);
  auto report = VerifyStore(*watcher);
  ASSERT_TRUE(report.ok());
  EXPECT_TRUE(report->bad.empty());
  EXPECT_EQ(report->values, kItems + 1);
}

// Two experiments that share import and boundaries and differ in their superpixels, each made
// (goal `superpixels`) with -j2 by experiments/experiment.mk, both at once on one store.
TEST_F(FaultTest, TwoExperimentsMadeAtOnceOnOneStoreLoseNothingAndRecomputeNothingComplete) {
  Reference& ref = Reference::Get();
  TempDir dir;
  const std::string cache = dir.Sub("cache");
  for (const auto& [name, extra] :
       std::vector<std::pair<std::string, std::string>>{{"a", ""}, {"b", "region_size: 14"}}) {
    fs::create_directories(dir.Sub("experiments/" + name));
    std::ofstream(dir.Sub("experiments/" + name + "/experiment.pbtxt"))
        << ExperimentText(ref.data(), extra);
  }
  auto make = [&](const std::string& exp) {
    return std::vector<std::string>{"/usr/bin/make", "-s", "-C", dir.path(), "-j2", "-f",
                                    kRepo + "/experiments/experiment.mk", "EXP=" + exp,
                                    "BIN=" + kBin, "CACHE=" + cache, "superpixels"};
  };
  const auto t0 = Clock::now();
  // Both makes at once; their output collected by a thread each.
  ProcessResult ra, rb;
  std::thread ta([&] { ra = RunProcess(make("a")); });
  std::thread tb([&] { rb = RunProcess(make("b")); });
  ta.join();
  tb.join();
  std::printf("[timing] two makes at once: %.1f s\n", SecondsSince(t0));
  ASSERT_EQ(ra.exit_code, 0) << Describe(ra);
  ASSERT_EQ(rb.exit_code, 0) << Describe(rb);

  const ProcessResult verify = RunProcess({kBin + "/hs-cache", "--cache", cache, "verify"});
  EXPECT_EQ(verify.exit_code, 0) << Describe(verify);
  EXPECT_NE(verify.out.find("all good"), std::string::npos) << verify.out;

  auto store = ArtifactStore::Open(cache, Existing(true));
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  // a's stages are the uninterrupted chain's, byte for byte; b adds one superpixels stage.
  std::set<std::string> shared;
  for (const char* s : {"import", "boundaries", "superpixels"})
    shared.insert(ref.PrefixesOf(s).begin(), ref.PrefixesOf(s).end());
  ExpectSameArtifacts(**store, ref.store(), shared);
  const auto stages = StagePrefixes(**store);
  EXPECT_EQ(stages.size(), shared.size() + 1) << "b should add exactly its own superpixels";
  for (const auto& [prefix, keys] : stages) {
    holiscene::Manifest m;
    ASSERT_TRUE((*store)->Get(prefix + std::string(kManifestItem), &m).ok()) << prefix;
    EXPECT_TRUE(m.complete()) << prefix;
    EXPECT_EQ(m.items_done(), m.items_expected()) << prefix;
  }
  // What the two makes printed (for the log: two runs of a stage that start before either has
  // committed a frame both compute it; the store keeps one copy).
  const Printed pa = ParseSummaries(ra.out), pb = ParseSummaries(rb.out);
  std::printf("[concurrent] a: %lld computed, %lld already there, %lld cache hits; b: %lld, %lld, "
              "%lld\n", static_cast<long long>(pa.computed), static_cast<long long>(pa.already),
              static_cast<long long>(pa.hits), static_cast<long long>(pb.computed),
              static_cast<long long>(pb.already), static_cast<long long>(pb.hits));
  // Made again, both are cache hits through and through: nothing in the store changes.
  std::set<std::string> all;
  for (const auto& [prefix, keys] : stages) all.insert(prefix);
  const auto before = ValuesUnder(**store, all);
  store->reset();
  for (const std::string& exp : {std::string("a"), std::string("b")}) {
    const ProcessResult again = RunProcess(make(exp));
    ASSERT_EQ(again.exit_code, 0) << Describe(again);
    const Printed p = ParseSummaries(again.out);
    EXPECT_EQ(p.computed, 0) << again.out;
    EXPECT_EQ(p.lines, 0) << again.out;
    EXPECT_GT(p.hits, 0) << again.out;
  }
  auto reopened = ArtifactStore::Open(cache, Existing(true));
  ASSERT_TRUE(reopened.ok());
  EXPECT_TRUE(ValuesUnder(**reopened, all) == before) << "a complete stage was written again";
}

// ---------------------------------------------------------------------------------------------
// The store filling up.

// Bytes of the import stage's values in the uninterrupted run.
int64_t ImportBytes() {
  Reference& ref = Reference::Get();
  int64_t n = 0;
  for (const auto& [k, v] : ValuesUnder(ref.store(), ref.PrefixesOf("import"))) n += v.size();
  return n;
}

// After a store-full failure at `cache`: one line naming the store and what to do, a store that
// opens and verifies, some frames kept and the stage incomplete.
void ExpectCleanFullFailure(const ProcessResult& r, const std::string& cache,
                            const std::string& what_to_do) {
  EXPECT_EQ(r.exit_code, 1) << Describe(r);
  ASSERT_FALSE(r.err.empty());
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "one line: " << r.err;
  EXPECT_NE(r.err.find(fs::canonical(cache).string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(what_to_do), std::string::npos) << r.err;
  const ProcessResult verify = RunProcess({kBin + "/hs-cache", "--cache", cache, "verify"});
  EXPECT_EQ(verify.exit_code, 0) << Describe(verify);
  EXPECT_NE(verify.out.find("all good"), std::string::npos) << verify.out;
  auto store = ArtifactStore::Open(cache, Existing(true));
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  Reference& ref = Reference::Get();
  const int64_t kept = ItemsUnder(**store, ref.PrefixesOf("import"));
  std::printf("[full] %lld of %d frames committed before the store was full\n",
              static_cast<long long>(kept), kFrames);
  EXPECT_GT(kept, 0);
  EXPECT_LT(kept, kFrames);
}

TEST_F(FaultTest, MapFullMidStageFailsCleanlyAndARerunWithRoomFinishes) {
  Reference& ref = Reference::Get();
  const int64_t bytes = ImportBytes();
  // Room for about half the frames (but LMDB's 1 MiB floor of the flag).
  const double gib = std::max(0.001, 0.5 * static_cast<double>(bytes) / 1073741824.0);
  ASSERT_LT(gib * 1073741824.0, 0.8 * bytes) << "the frames are too small to fill the map";
  TempDir dir;
  const std::string cache = dir.Sub("cache");
  const Step& import = Steps()[0];
  const ProcessResult full =
      RunProcess(Command(import, ref.experiment(), cache, {"--map-size", fmt::format("{}", gib)}));
  ExpectCleanFullFailure(full, cache, "--map-size");
  EXPECT_NE(full.err.find("map size"), std::string::npos) << full.err;
  // A rerun with the default map (64 GiB) finishes what is missing.
  const ProcessResult rerun = RunProcess(Command(import, ref.experiment(), cache));
  ASSERT_EQ(rerun.exit_code, 0) << Describe(rerun);
  auto store = ArtifactStore::Open(cache, Existing(true));
  ASSERT_TRUE(store.ok());
  ExpectSameArtifacts(**store, ref.store(), ref.PrefixesOf("import"));
}

// A tmpfs of the given size mounted on `dir` for the test's lifetime.
class TmpfsMount {
 public:
  TmpfsMount(const std::string& dir, int64_t bytes) : dir_(dir) {
    fs::create_directories(dir);
    const std::string options = fmt::format("size={}", bytes);
    if (mount("tmpfs", dir.c_str(), "tmpfs", 0, options.c_str()) == 0) mounted_ = true;
    else error_ = std::strerror(errno);
  }
  ~TmpfsMount() {
    if (mounted_) umount2(dir_.c_str(), MNT_DETACH);
  }
  bool mounted() const { return mounted_; }
  const std::string& error() const { return error_; }
  bool Resize(int64_t bytes) {
    const std::string options = fmt::format("size={}", bytes);
    return mount("tmpfs", dir_.c_str(), "tmpfs", MS_REMOUNT, options.c_str()) == 0;
  }

 private:
  std::string dir_;
  bool mounted_ = false;
  std::string error_;
};

TEST_F(FaultTest, DiskFullMidStageFailsCleanlyAndARerunWithRoomFinishes) {
  Reference& ref = Reference::Get();
  const int64_t bytes = ImportBytes();
  TempDir dir;
  const std::string cache = dir.Sub("small-disk");
  // Room for about half the frames (the lock file and LMDB's pages take a little).
  TmpfsMount disk(cache, bytes / 2);
  if (!disk.mounted())
    GTEST_SKIP() << "cannot mount a small tmpfs here (" << disk.error()
                 << "): the disk-full case needs CAP_SYS_ADMIN; the map-full case still runs";
  const Step& import = Steps()[0];
  const ProcessResult full = RunProcess(Command(import, ref.experiment(), cache));
  ExpectCleanFullFailure(full, cache, "disk");
  EXPECT_NE(full.err.find("No space left on device"), std::string::npos) << full.err;
  ASSERT_TRUE(disk.Resize(4 * bytes + (16 << 20)));
  const ProcessResult rerun = RunProcess(Command(import, ref.experiment(), cache));
  ASSERT_EQ(rerun.exit_code, 0) << Describe(rerun);
  auto store = ArtifactStore::Open(cache, Existing(true));
  ASSERT_TRUE(store.ok());
  ExpectSameArtifacts(**store, ref.store(), ref.PrefixesOf("import"));
}

}  // namespace
}  // namespace hs
