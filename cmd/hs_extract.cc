// hs-extract: the per-frame feature stages of an experiment, one subcommand each.
#include <cstdio>
#include <filesystem>
#include <functional>

#include "cmd/common.h"
#include "lib/core/logging.h"
#include "lib/pipeline/experiment.h"
#include "lib/pipeline/gt_cuboids_stage.h"
#include "lib/pipeline/layout_stage.h"

int main(int argc, char** argv) {
  constexpr char kProgram[] = "hs-extract";
  CLI::App app{
      "hs-extract: run one per-frame stage of an experiment into the store.\n"
      "  layout      gravity, floor and walls from the depth (reads: dataset)\n"
      "  gt-cuboids  a ground-truth cuboid per annotated object (reads: dataset, layout)\n"
      "Not built yet: boundaries, superpixels, proposals, features.\n"
      "Example:\n"
      "  hs-extract layout --experiment experiments/demo/experiment.pbtxt --cache cache",
      "hs-extract"};
  app.require_subcommand(1);
  app.fallthrough();  // global flags may follow the subcommand
  hs::cmd::CommonFlags flags;
  hs::cmd::AddCommonFlags(app, &flags);
  std::string experiment_path;
  int threads = -1;
  app.add_option("--experiment", experiment_path, "experiment.pbtxt")->required();
  app.add_option("--threads", threads, "worker threads (default: runtime.threads, 0 = all cores)");
  auto* layout = app.add_subcommand("layout", "gravity, floor and walls per frame");
  auto* gt = app.add_subcommand("gt-cuboids", "ground-truth cuboids per frame");
  CLI11_PARSE(app, argc, argv);
  hs::InitLogging(flags.verbosity);

  auto experiment = hs::LoadExperiment(experiment_path);
  if (!experiment.ok()) return hs::cmd::Report(kProgram, experiment.status());
  hs::EnvironmentOptions store_options = hs::StoreOptionsFrom(*experiment);
  if (app.count("--map-size") > 0)
    store_options.map_size = static_cast<uint64_t>(flags.map_size_gib * 1073741824.0);
  auto store = hs::ArtifactStore::Open(hs::ResolveCacheDir(flags.cache), store_options);
  if (!store.ok()) return hs::cmd::Report(kProgram, store.status());

  hs::StageContext context;
  context.store = store->get();
  context.experiment = &*experiment;
  const std::string dir = std::filesystem::path(experiment_path).parent_path().string();
  context.experiment_dir = dir.empty() ? "." : dir;
  context.runner = hs::RunnerOptionsFrom(*experiment);
  if (threads >= 0) context.runner.threads = threads;

  std::function<hs::StatusOr<hs::StageRunSummary>(const hs::StageContext&)> run;
  if (*layout) run = hs::RunLayoutStage;
  if (*gt) run = hs::RunGtCuboidsStage;
  auto summary = run(context);
  if (!summary.ok()) return hs::cmd::Report(kProgram, summary.status());
  if (summary->cache_hit)
    std::printf("%s: cache hit (%lld frames)\n", summary->key.ToString().c_str(),
                static_cast<long long>(summary->skipped));
  else
    std::printf("%s: %lld frames computed, %lld already there, %.2f s\n",
                summary->key.ToString().c_str(), static_cast<long long>(summary->computed),
                static_cast<long long>(summary->skipped), summary->seconds);
  return 0;
}
