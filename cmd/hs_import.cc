// hs-import: the dataset stage. Reads the frames an experiment names into the store.
#include <cstdio>

#include "cmd/common.h"
#include "lib/core/logging.h"
#include "lib/pipeline/dataset_stage.h"

int main(int argc, char** argv) {
  constexpr char kProgram[] = "hs-import";
  CLI::App app{
      "hs-import: read the frames an experiment's `dataset` section names into the store.\n"
      "Reads: the NYUv2 labeled .mat with splits.mat, a SUN RGB-D folder, a synthetic set, or a\n"
      "folder of NAME-rgb.png + NAME-depth-mm.png (+ NAME-label*.png, intrinsics.txt).\n"
      "Writes: dataset/<key>/<NAME> (holiscene.Frame), dataset/<key>/@split and @labels.\n"
      "--shard I/N imports only the frames dealt to shard I of N (see hs-extract --help).\n"
      "Example:\n"
      "  hs-import --experiment experiments/real-frames/experiment.pbtxt --cache cache",
      "hs-import"};
  hs::cmd::CommonFlags flags;
  hs::cmd::AddCommonFlags(app, &flags);
  std::string experiment_path;
  int threads = -1;
  app.add_option("--experiment", experiment_path, "experiment.pbtxt")->required();
  app.add_option("--threads", threads, "worker threads (default: runtime.threads, 0 = all cores)");
  hs::cmd::AddShardFlag(app, &flags);
  CLI11_PARSE(app, argc, argv);
  hs::InitLogging(flags.verbosity);

  auto session = hs::cmd::OpenExperiment(app, flags, experiment_path, /*create=*/true, threads);
  if (!session.ok()) return hs::cmd::Report(kProgram, session.status());
  const hs::StageContext& c = (*session)->context;
  auto summary = hs::RunDatasetStage(*c.store, *c.experiment, c.experiment_dir, c.runner);
  if (!summary.ok()) return hs::cmd::Report(kProgram, summary.status());
  hs::cmd::PrintStageSummary(*summary);
  return 0;
}
