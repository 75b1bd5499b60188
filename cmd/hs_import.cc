// hs-import: the dataset stage. Reads the frames an experiment names into the store.
#include <cstdio>
#include <filesystem>

#include "cmd/common.h"
#include "lib/core/logging.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/experiment.h"

int main(int argc, char** argv) {
  constexpr char kProgram[] = "hs-import";
  CLI::App app{
      "hs-import: read the frames an experiment's `dataset` section names into the store.\n"
      "Reads: a folder of NAME-rgb.png + NAME-depth-mm.png (+ NAME-label*.png, intrinsics.txt).\n"
      "Writes: dataset/<key>/<NAME> (holiscene.Frame) and dataset/<key>/@split.\n"
      "Not built yet: the NYUv2 .mat and SUN RGB-D readers.\n"
      "Example:\n"
      "  hs-import --experiment experiments/real-frames/experiment.pbtxt --cache cache",
      "hs-import"};
  hs::cmd::CommonFlags flags;
  hs::cmd::AddCommonFlags(app, &flags);
  std::string experiment_path;
  int threads = -1;
  app.add_option("--experiment", experiment_path, "experiment.pbtxt")->required();
  app.add_option("--threads", threads, "worker threads (default: runtime.threads, 0 = all cores)");
  CLI11_PARSE(app, argc, argv);
  hs::InitLogging(flags.verbosity);

  auto experiment = hs::LoadExperiment(experiment_path);
  if (!experiment.ok()) return hs::cmd::Report(kProgram, experiment.status());
  hs::RunnerOptions runner = hs::RunnerOptionsFrom(*experiment);
  if (threads >= 0) runner.threads = threads;
  hs::EnvironmentOptions store_options = hs::StoreOptionsFrom(*experiment);
  if (app.count("--map-size") > 0)
    store_options.map_size = static_cast<uint64_t>(flags.map_size_gib * 1073741824.0);
  auto store = hs::ArtifactStore::Open(hs::ResolveCacheDir(flags.cache), store_options);
  if (!store.ok()) return hs::cmd::Report(kProgram, store.status());
  const std::string dir = std::filesystem::path(experiment_path).parent_path().string();
  auto summary = hs::RunDatasetStage(**store, *experiment, dir.empty() ? "." : dir, runner);
  if (!summary.ok()) return hs::cmd::Report(kProgram, summary.status());
  if (summary->cache_hit)
    std::printf("%s: cache hit (%lld frames)\n", summary->key.ToString().c_str(),
                static_cast<long long>(summary->skipped));
  else
    std::printf("%s: %lld frames imported, %lld already there, %.2f s\n",
                summary->key.ToString().c_str(), static_cast<long long>(summary->computed),
                static_cast<long long>(summary->skipped), summary->seconds);
  return 0;
}
