// Bad inputs, and what each gets: experiment files with unknown fields, bad types or values out
// of range (the file, line and field named); a dataset without training frames (each training
// stage says so); a store value written by a newer build (the key named, "newer", nothing
// overwritten); a store directory this process may not write (opening for write refused, reading
// still works); a data.mdb truncated or overwritten (refused as damaged, never a crash).
#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <functional>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "lib/pipeline/boundary_stage.h"
#include "lib/pipeline/cache_admin.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/descriptor_stage.h"
#include "lib/pipeline/experiment.h"
#include "lib/pipeline/gt_cuboids_stage.h"
#include "lib/pipeline/layout_stage.h"
#include "lib/pipeline/proposal_stage.h"
#include "lib/pipeline/superpixel_stage.h"
#include "lib/pipeline/unary_models_stage.h"
#include "lib/store/artifact_store.h"
#include "lib/store/stage_runner.h"
#include "schemas/store.pb.h"
#include "tests/pipeline/stage_test_util.h"
#include "tests/store/test_util.h"

namespace hs {
namespace {

namespace fs = std::filesystem;
using testing_util::RunProcess;
using testing_util::TempDir;

const std::string kRepo = HS_SOURCE_DIR;
const std::string kBin = HS_BIN_DIR;

bool Has(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// ---------------------------------------------------------------------------------------------
// Experiment files.

struct LoadCase {
  const char* text;
  const char* position;  // "LINE:" the message must give after the file name
  std::vector<std::string> names;  // what the message must also say
};

TEST(BadExperimentTest, EachBadFileIsRefusedNamingFileLineAndField) {
  TempDir dir;
  const std::vector<LoadCase> cases = {
      // Unknown fields, at the top and inside a section.
      {"name: \"x\"\nframes: 3\n", "2:", {"frames"}},
      {"name: \"x\"\nlayout {\n  stride: 2\n  strid: 3\n}\n", "4:", {"strid", "LayoutConfig"}},
      // A wrong type.
      {"runtime { threads: \"two\" }\n", "1:", {"threads"}},
      // Out of the schema's ranges: a negative thread count, thresholds outside [0, 1].
      {"runtime {\n  threads: -2\n}\n", "2:", {"runtime.threads", "-2"}},
      {"features { match_iou: 1.5 }\n", "1:", {"features.match_iou", "1.5"}},
      {"boundaries {\n rgb_weight: -0.1 }\n", "2:", {"boundaries.rgb_weight"}},
      {"gt_cuboids { coverage: 1.01 }\n", "1:", {"gt_cuboids.coverage"}},
      {"store { map_size_gib: 0 }\n", "1:", {"store.map_size_gib"}},
      {"layout { max_depth_m: nan }\n", "1:", {"layout.max_depth_m"}},
      // Added by the loader: non-finite values, grids of values, ordered pairs.
      {"\n\nlayout { max_depth_m: inf }\n", "3:", {"layout.max_depth_m", "finite"}},
      {"ranker {\n  c_values: 1\n  c_values: -1\n}\n", "3:", {"ranker.c_values[1]", "> 0"}},
      {"unary_models { scene_gamma_values: 0 }\n", "1:", {"unary_models.scene_gamma_values[0]"}},
      {"crf {\n learning {\n  epsilon_values: -0.5 } }\n", "3:",
       {"crf.learning.epsilon_values[0]"}},
      {"crf { inference { k: 8 k: 0 } }\n", "1:", {"crf.inference.k[1]"}},
      {"proposals {\n subframe_scales: 1.5 }\n", "2:", {"proposals.subframe_scales[0]", "(0, 1]"}},
      {"layout {\n min_depth_m: 5\n max_depth_m: 2 }\n", "3:",
       {"layout.max_depth_m", "layout.min_depth_m"}},
  };
  int i = 0;
  for (const LoadCase& c : cases) {
    SCOPED_TRACE(c.text);
    const std::string path = dir.Sub(fmt::format("e{}.pbtxt", i++));
    std::ofstream(path) << c.text;
    auto e = LoadExperiment(path);
    ASSERT_FALSE(e.ok());
    EXPECT_TRUE(e.status().IsInvalidArgument()) << e.status().ToString();
    const std::string& m = e.status().message();
    EXPECT_EQ(m.rfind(path + ":" + c.position, 0), 0u) << m;
    for (const std::string& name : c.names) EXPECT_TRUE(Has(m, name)) << m;
    EXPECT_FALSE(Has(m, "\n")) << "one line: " << m;
  }
  // A missing file is named.
  auto missing = LoadExperiment(dir.Sub("absent.pbtxt"));
  EXPECT_TRUE(missing.status().IsNotFound());
  EXPECT_TRUE(Has(missing.status().message(), dir.Sub("absent.pbtxt")));
}

TEST(BadExperimentTest, TheRepositorysExperimentsAndDefaultsStillLoad) {
  int loaded = 0;
  for (const auto& entry : fs::directory_iterator(kRepo + "/experiments")) {
    const fs::path file = entry.path() / "experiment.pbtxt";
    if (!fs::exists(file)) continue;
    auto e = LoadExperiment(file.string());
    EXPECT_TRUE(e.ok()) << e.status().ToString();
    ++loaded;
  }
  EXPECT_GE(loaded, 5);
  // The edges of the ranges load.
  TempDir dir;
  const std::string path = dir.Sub("edges.pbtxt");
  std::ofstream(path) << "runtime { threads: 0 }\nfeatures { match_iou: 1 }\n"
                         "boundaries { rgb_weight: 0 }\nlayout { min_depth_m: 0 max_depth_m: 0.1 }\n"
                         "proposals { subframe_scales: 1 }\n";
  auto e = LoadExperiment(path);
  EXPECT_TRUE(e.ok()) << e.status().ToString();
}

// The executables map a bad experiment to exit code 2 and the loader's one line.
TEST(BadExperimentTest, AnExecutableGivenABadFileSaysTheLoadersLineAndExitsTwo) {
  TempDir dir;
  const std::string path = dir.Sub("bad.pbtxt");
  std::ofstream(path) << "name: \"x\"\nruntime {\n  threads: -1\n}\n";
  const auto r = RunProcess({kBin + "/hs-extract", "layout", "--experiment", path, "--cache",
                             dir.Sub("cache")});
  EXPECT_EQ(r.exit_code, 2) << r.out << r.err;
  EXPECT_EQ(r.err.rfind("hs-extract: error: " + path + ":3:", 0), 0u) << r.err;
  EXPECT_TRUE(Has(r.err, "runtime.threads")) << r.err;
  EXPECT_FALSE(fs::exists(dir.Sub("cache"))) << "a refused config made a store";
}

// ---------------------------------------------------------------------------------------------
// A dataset with no training frames.

TEST(NoTrainingFramesTest, EveryTrainingStageSaysThereAreNoTrainingFrames) {
  TempDir dir;
  ASSERT_TRUE(testing_util::WriteSmallDemoDataset(kRepo, dir.Sub("synth"), 3, 0).ok());
  holiscene::ExperimentConfig e;
  e.mutable_dataset()->set_source(holiscene::DatasetConfig::NYUV2);
  e.mutable_dataset()->set_path(dir.Sub("synth") + "/nyu_depth_v2_labeled.mat");
  e.mutable_gt_cuboids()->set_class_map(kRepo + "/configs/classes/nyu21.pbtxt");
  e.mutable_boundaries()->set_num_eigenvectors(0);
  e.mutable_boundaries()->set_samples_per_frame(400);
  e.mutable_proposals()->set_grid(3);
  e.mutable_proposals()->set_num_lambdas(8);
  e.mutable_proposals()->set_max_proposals(80);
  e.mutable_ranker();
  e.mutable_descriptors();
  e.mutable_unary_models();
  auto store = ArtifactStore::Open(dir.Sub("cache"));
  ASSERT_TRUE(store.ok());
  const StageContext context = testing_util::ContextFor(**store, e, 2);
  ASSERT_TRUE(RunDatasetStage(**store, e, "/", context.runner).ok());
  ASSERT_TRUE(RunLayoutStage(context).ok());
  ASSERT_TRUE(RunGtCuboidsStage(context).ok());
  const auto boundaries = RunBoundaryStages(context);
  std::printf("[no train] boundaries: %s\n", boundaries.status().ToString().c_str());
  ASSERT_TRUE(boundaries.ok()) << boundaries.status().ToString();
  // The proposals' pre-ranker learns on training frames: refused, naming the way out.
  const auto prerank = RunProposalsStage(context);
  std::printf("[no train] proposals: %s\n", prerank.status().ToString().c_str());
  ASSERT_FALSE(prerank.ok());
  EXPECT_EQ(prerank.status().code(), StatusCode::kFailedPrecondition) << prerank.status().ToString();
  EXPECT_EQ(prerank.status().message(),
            "proposals.prerank_frames: the dataset's @split has no training frames to learn the "
            "pre-ranker from (set proposals.prerank_model_from, or prerank_frames: 0)");
  // Taken at its word, the proposals run.
  e.mutable_proposals()->set_prerank_frames(0);
  const auto proposals = RunProposalsStage(context);
  ASSERT_TRUE(proposals.ok()) << proposals.status().ToString();
  // The training stages that the chain reaches without a training frame refuse, saying why
  // and what to set instead (unary-models and the CRF need the ranker's candidates first, so
  // they are not reached; their own checks are "unary-models: 0 training frames; need at least
  // 2 (or set unary_models.model_from)" and "crf: the experiment has no training frames ...").
  const auto ranker = RunRankerStage(context);
  std::printf("[no train] ranker: %s\n", ranker.status().ToString().c_str());
  ASSERT_FALSE(ranker.ok());
  EXPECT_EQ(ranker.status().code(), StatusCode::kFailedPrecondition) << ranker.status().ToString();
  EXPECT_EQ(ranker.status().message(),
            "ranker: the dataset's @split has no training frames to learn the ranker from");
  ASSERT_TRUE(RunSuperpixelsStage(context).ok());
  const auto descriptors = RunDescriptorStages(context);
  std::printf("[no train] descriptors: %s\n", descriptors.status().ToString().c_str());
  ASSERT_FALSE(descriptors.ok());
  EXPECT_EQ(descriptors.status().code(), StatusCode::kFailedPrecondition)
      << descriptors.status().ToString();
  EXPECT_TRUE(Has(descriptors.status().message(),
                  "descriptors: the dataset's @split has no training frames"))
      << descriptors.status().message();
  EXPECT_TRUE(Has(descriptors.status().message(), "descriptors.model_from"))
      << descriptors.status().message();
  // What the refusals left in the store is whole.
  auto summary = VerifyStore(**store);
  ASSERT_TRUE(summary.ok());
  EXPECT_TRUE(summary->bad.empty());
}

// ---------------------------------------------------------------------------------------------
// The store.

// A stage "fx" with one item whose value and manifest are given bytes.
holiscene::RuntimeConfig FixtureConfig() {
  holiscene::RuntimeConfig c;
  c.set_threads(1);
  return c;
}

StageDefinition FixtureStage(const holiscene::RuntimeConfig& config) {
  return StageDefinition{"fx", 1, &config, {}};
}

ComputeFn FixtureCompute() {
  return [](const std::string& item) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
    auto m = std::make_unique<holiscene::Manifest>();
    m->set_stage("item " + item);
    return std::unique_ptr<google::protobuf::Message>(std::move(m));
  };
}

RunnerOptions Quiet() {
  RunnerOptions o;
  o.progress = Progress::Mode::kSilent;
  o.threads = 1;
  return o;
}

// The bytes of `message` in an envelope claiming format version `version`.
std::string EnvelopeOfVersion(const google::protobuf::Message& message, uint32_t version) {
  auto bytes = EncodeEnvelope(message);
  EXPECT_TRUE(bytes.ok());
  holiscene::Envelope env;
  EXPECT_TRUE(env.ParseFromString(*bytes));
  env.set_format_version(version);
  return env.SerializeAsString();
}

TEST(NewerStoreTest, AValueOfANewerFormatIsRefusedNamingTheKeyAndNothingIsOverwritten) {
  TempDir dir;
  const std::string path = dir.Sub("store");
  const holiscene::RuntimeConfig config = FixtureConfig();
  const StageDefinition def = FixtureStage(config);
  const StageKey key = KeyOf(def);
  const std::string newer = EnvelopeOfVersion(holiscene::Manifest(), kEnvelopeVersion + 1);
  {
    auto store = ArtifactStore::Open(path);
    ASSERT_TRUE(store.ok());
    auto txn = (*store)->env().BeginWrite();
    ASSERT_TRUE(txn.ok());
    ASSERT_TRUE((*txn)->Put(key.ManifestKey(), newer).ok());
    ASSERT_TRUE((*txn)->Commit().ok());

    holiscene::Manifest m;
    const Status s = (*store)->Get(key.ManifestKey(), &m);
    EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition) << s.ToString();
    EXPECT_TRUE(Has(s.message(), "'" + key.ManifestKey() + "'")) << s.message();
    EXPECT_TRUE(Has(s.message(), "newer")) << s.message();
    EXPECT_TRUE(Has(s.message(), fmt::format("version {}", kEnvelopeVersion + 1))) << s.message();
    EXPECT_TRUE(Has(s.message(), path) || Has(s.message(), fs::canonical(path).string()))
        << s.message();

    // The stage does not run over it, and the newer value is still there, byte for byte.
    auto run = RunPerFrameStage(**store, def, {"000001"}, FixtureCompute(), Quiet());
    ASSERT_FALSE(run.ok());
    EXPECT_TRUE(Has(run.status().message(), "newer")) << run.status().ToString();
    auto read = (*store)->env().BeginRead();
    std::string_view bytes;
    ASSERT_TRUE((*read)->Get(key.ManifestKey(), &bytes).ok());
    EXPECT_TRUE(bytes == newer);
    EXPECT_EQ(testing_util::CountKeys(**store, key.Prefix()), 1);
  }
  // hs-cache verify names it and fails.
  const auto verify = RunProcess({kBin + "/hs-cache", "--cache", path, "verify"});
  EXPECT_EQ(verify.exit_code, 1) << verify.out << verify.err;
  EXPECT_TRUE(Has(verify.out + verify.err, key.ManifestKey())) << verify.out << verify.err;
  EXPECT_TRUE(Has(verify.out + verify.err, "newer")) << verify.out << verify.err;
  // An older (or missing) version is corruption, as before.
  holiscene::Manifest m;
  const Status old = DecodeEnvelope(EnvelopeOfVersion(m, 0), "fx/k/000001", &m);
  EXPECT_TRUE(old.IsCorruption()) << old.ToString();
}

// Runs `body` in a child process that cannot write `dir` (as user nobody when this process is
// root, whom permissions do not stop); returns the child's exit code and what it printed.
struct ChildResult {
  int exit_code = -1;
  std::string out;
};
ChildResult AsUnprivileged(const std::function<int(FILE*)>& body) {
  int fds[2];
  if (pipe(fds) != 0) return {};
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    close(fds[0]);
    FILE* out = fdopen(fds[1], "w");
    if (geteuid() == 0 && (setgid(65534) != 0 || setuid(65534) != 0)) {
      std::fprintf(out, "cannot drop to nobody\n");
      std::fflush(out);
      _exit(90);
    }
    const int code = body(out);
    std::fflush(out);
    _exit(code);
  }
  close(fds[1]);
  ChildResult r;
  char buf[4096];
  ssize_t n;
  while ((n = read(fds[0], buf, sizeof buf)) > 0) r.out.append(buf, static_cast<size_t>(n));
  close(fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
  return r;
}

// A store of `n` items of the fixture stage, each a value of about `bytes` bytes.
void WriteStore(const std::string& path, int n, int bytes) {
  auto store = ArtifactStore::Open(path);
  ASSERT_TRUE(store.ok());
  const holiscene::RuntimeConfig config = FixtureConfig();
  std::vector<std::string> items;
  for (int i = 1; i <= n; ++i) items.push_back(fmt::format("{:06}", i));
  auto run = RunPerFrameStage(
      **store, FixtureStage(config), items,
      [bytes](const std::string& item) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
        auto m = std::make_unique<holiscene::Manifest>();
        m->set_stage(item);
        m->set_config_text(std::string(bytes, static_cast<char>('a' + item.back() % 26)));
        return std::unique_ptr<google::protobuf::Message>(std::move(m));
      },
      Quiet());
  ASSERT_TRUE(run.ok()) << run.status().ToString();
}

TEST(ReadOnlyStoreTest, WritingIsRefusedClearlyAndReadingStillWorks) {
  TempDir dir;
  ASSERT_EQ(chmod(dir.path().c_str(), 0755), 0);
  const std::string path = dir.Sub("store");
  WriteStore(path, 5, 3000);
  for (const char* f : {"data.mdb", "lock.mdb"}) ASSERT_EQ(chmod((path + "/" + f).c_str(), 0444), 0);
  ASSERT_EQ(chmod(path.c_str(), 0555), 0);
  const std::string canonical = fs::canonical(path).string();

  const ChildResult r = AsUnprivileged([&](FILE* out) -> int {
    auto writable = ArtifactStore::Open(path, EnvironmentOptions{});
    if (writable.ok()) return 10;
    std::fprintf(out, "write: %s\n", writable.status().ToString().c_str());
    EnvironmentOptions ro;
    ro.read_only = true;
    ro.create = false;
    auto store = ArtifactStore::Open(path, ro);
    if (!store.ok()) {
      std::fprintf(out, "read: %s\n", store.status().ToString().c_str());
      return 11;
    }
    auto report = VerifyStore(**store);
    if (!report.ok() || !report->bad.empty()) return 12;
    std::fprintf(out, "verified %lld values\n", static_cast<long long>(report->values));
    const holiscene::RuntimeConfig config = FixtureConfig();
    const StageKey key = KeyOf(FixtureStage(config));
    holiscene::Manifest m;
    if (!(*store)->Get(key.ItemKey("000003"), &m).ok() || m.stage() != "000003") return 13;
    if ((*store)->Put(key.ItemKey("000009"), m).code() != StatusCode::kFailedPrecondition) return 14;
    return 0;
  });
  ASSERT_EQ(chmod(path.c_str(), 0755), 0);  // for the TempDir's removal
  ASSERT_NE(r.exit_code, 90) << r.out;
  EXPECT_EQ(r.exit_code, 0) << r.out;
  EXPECT_TRUE(Has(r.out, "write: IOError")) << r.out;
  EXPECT_TRUE(Has(r.out, canonical + ": cannot open the store for writing")) << r.out;
  EXPECT_TRUE(Has(r.out, "read-only for this process")) << r.out;
  EXPECT_TRUE(Has(r.out, "verified 6 values")) << r.out;  // 5 items and the manifest

  ASSERT_EQ(chmod(path.c_str(), 0755), 0);  // for the TempDir's removal
}

// Through the executables: hs-cache verify (a reader) works; a stage (a writer) is refused in
// one line naming the store, exit code 1, before it reads the dataset.
TEST(ReadOnlyStoreTest, TheToolsReadItAndTheStagesRefuseItInOneLine) {
  TempDir dir;
  ASSERT_EQ(chmod(dir.path().c_str(), 0755), 0);
  const std::string path = dir.Sub("store");
  WriteStore(path, 5, 3000);
  for (const char* f : {"data.mdb", "lock.mdb"}) ASSERT_EQ(chmod((path + "/" + f).c_str(), 0444), 0);
  ASSERT_EQ(chmod(path.c_str(), 0555), 0);
  const std::string canonical = fs::canonical(path).string();
  const std::string experiment = dir.Sub("experiment.pbtxt");
  std::ofstream(experiment) << "name: \"ro\"\ndataset { source: NYUV2 path: \"/absent.mat\" }\n";
  ASSERT_EQ(chmod(experiment.c_str(), 0644), 0);
  const ChildResult tool = AsUnprivileged([&](FILE* out) -> int {
    const auto verify = RunProcess({kBin + "/hs-cache", "--cache", path, "verify"});
    const auto import = RunProcess({kBin + "/hs-import", "--experiment", experiment, "--cache",
                                    path, "-q"});
    std::fprintf(out, "verify %d\n%s%s@@\nimport %d\n%s%s", verify.exit_code, verify.out.c_str(),
                 verify.err.c_str(), import.exit_code, import.out.c_str(), import.err.c_str());
    return 0;
  });
  std::printf("[read-only] as another user: %s\n", tool.out.c_str());
  ASSERT_EQ(tool.exit_code, 0) << tool.out;
  const size_t split = tool.out.find("@@\n");
  ASSERT_NE(split, std::string::npos) << tool.out;
  const std::string verify_text = tool.out.substr(0, split), import_text = tool.out.substr(split + 3);
  EXPECT_EQ(verify_text.rfind("verify 0\n", 0), 0u) << verify_text;
  EXPECT_TRUE(Has(verify_text, "all good")) << verify_text;
  EXPECT_EQ(import_text.rfind("import 1\nhs-import: error: " + canonical +
                                  ": cannot open the store for writing",
                              0),
            0u)
      << import_text;
  EXPECT_EQ(std::count(import_text.begin(), import_text.end(), '\n'), 2) << "one line: " << import_text;
  ASSERT_EQ(chmod(path.c_str(), 0755), 0);  // for the TempDir's removal
}

TEST(DamagedStoreTest, ATruncatedDataFileIsRefusedAsDamagedNotACrash) {
  TempDir dir;
  const std::string path = dir.Sub("store");
  WriteStore(path, 40, 6000);
  const std::string data = path + "/data.mdb";
  const auto size = fs::file_size(data);
  ASSERT_GT(size, 200000u);
  const std::string copy = dir.Sub("copy.mdb");
  fs::copy_file(data, copy);

  for (uintmax_t cut : {size / 2, uintmax_t{5000}}) {
    SCOPED_TRACE(cut);
    fs::copy_file(copy, data, fs::copy_options::overwrite_existing);
    fs::resize_file(data, cut);
    for (bool read_only : {false, true}) {
      EnvironmentOptions o;
      o.create = false;
      o.read_only = read_only;
      auto store = ArtifactStore::Open(path, o);
      ASSERT_FALSE(store.ok()) << "opened a truncated store";
      EXPECT_TRUE(store.status().IsCorruption()) << store.status().ToString();
      EXPECT_TRUE(Has(store.status().message(), fs::canonical(path).string()))
          << store.status().message();
      EXPECT_TRUE(Has(store.status().message(), "damaged") ||
                  Has(store.status().message(), "truncated"))
          << store.status().message();
    }
    const auto verify = RunProcess({kBin + "/hs-cache", "--cache", path, "verify"});
    EXPECT_EQ(verify.exit_code, 1) << verify.out << verify.err;
    EXPECT_EQ(verify.err.find('\n'), verify.err.size() - 1) << "one line: " << verify.err;
    EXPECT_TRUE(Has(verify.err, "damaged")) << verify.err;
  }
  // Restored, it is whole again (refusing did not change it).
  fs::copy_file(copy, data, fs::copy_options::overwrite_existing);
  auto store = ArtifactStore::Open(path);
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  auto report = VerifyStore(**store);
  ASSERT_TRUE(report.ok());
  EXPECT_TRUE(report->bad.empty());
  EXPECT_EQ(report->values, 41);
}

TEST(DamagedStoreTest, AnEmptyDataFileIsNotReadAsAStore) {
  TempDir dir;
  const std::string path = dir.Sub("store");
  WriteStore(path, 3, 100);
  fs::resize_file(path + "/data.mdb", 0);
  EnvironmentOptions o;
  o.create = false;
  o.read_only = true;
  auto store = ArtifactStore::Open(path, o);
  ASSERT_FALSE(store.ok());
  EXPECT_TRUE(store.status().IsCorruption()) << store.status().ToString();
  EXPECT_TRUE(Has(store.status().message(), "data.mdb is empty")) << store.status().message();
}

TEST(DamagedStoreTest, OverwrittenHeaderPagesAreRefusedAsDamaged) {
  TempDir dir;
  const std::string path = dir.Sub("store");
  WriteStore(path, 10, 3000);
  {
    std::fstream f(path + "/data.mdb", std::ios::in | std::ios::out | std::ios::binary);
    const std::string junk(2 * 4096, '\x5a');
    f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  auto store = ArtifactStore::Open(path, [] {
    EnvironmentOptions o;
    o.create = false;
    return o;
  }());
  ASSERT_FALSE(store.ok());
  EXPECT_TRUE(store.status().IsCorruption()) << store.status().ToString();
  EXPECT_TRUE(Has(store.status().message(), "damaged")) << store.status().message();
  const auto verify = RunProcess({kBin + "/hs-cache", "--cache", path, "verify"});
  EXPECT_EQ(verify.exit_code, 1) << verify.out << verify.err;
  EXPECT_TRUE(Has(verify.err, "damaged")) << verify.err;
}

}  // namespace
}  // namespace hs
