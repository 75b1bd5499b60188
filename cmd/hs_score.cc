// hs-score: MAP labels of every frame under every CRF configuration (stage "crf-scores").
#include <cstdio>

#include "cmd/common.h"
#include "lib/core/logging.h"
#include "lib/pipeline/crf_stage.h"

int main(int argc, char** argv) {
  constexpr char kProgram[] = "hs-score";
  CLI::App app{
      "hs-score: label every frame by MAP inference in the learned CRF (LP relaxation by dual\n"
      "  block coordinate ascent, a duality-gap certificate, an exact branch where the\n"
      "  relaxation is not tight): for \"truth\" configurations its ground-truth cuboids and\n"
      "  scene, for \"candidates\" configurations its first K candidates for each K of\n"
      "  crf.inference.k (default 8, 15, 30, 50): the labelled detections (class, score = the\n"
      "  label's max-marginal minus the background's, cuboid) and the scene label.\n"
      "  Reads: features, crf-tables, crf-model. Writes: crf-scores (one key per configuration).\n"
      "Example:\n"
      "  hs-score --experiment experiments/demo/experiment.pbtxt --cache cache",
      "hs-score"};
  hs::cmd::CommonFlags flags;
  hs::cmd::AddCommonFlags(app, &flags);
  std::string experiment_path;
  int threads = -1;
  std::vector<std::string> only;
  app.add_option("--experiment", experiment_path, "experiment.pbtxt")->required();
  app.add_option("--threads", threads, "threads (default: runtime.threads, 0 = all cores)");
  app.add_option("--configuration", only, "score only these configurations (by name)");
  std::vector<int> indices;
  app.add_option("--index", indices, "score only these configurations, by 1-based index (--list)");
  bool list = false;
  app.add_flag("--list", list, "print the configurations' names, one a line, in index order");
  hs::cmd::AddShardFlag(app, &flags);
  CLI11_PARSE(app, argc, argv);
  hs::InitLogging(flags.verbosity);

  if (list) return hs::cmd::PrintCrfConfigurations(kProgram, experiment_path);
  auto session = hs::cmd::OpenExperiment(app, flags, experiment_path, /*create=*/true, threads);
  if (!session.ok()) return hs::cmd::Report(kProgram, session.status());
  const hs::StageContext& context = (*session)->context;
  if (auto s = hs::cmd::CrfConfigurationsAt(context, indices, &only); !s.ok())
    return hs::cmd::Report(kProgram, s);
  auto summaries = hs::RunCrfScoresStages(context, only);
  if (!summaries.ok()) return hs::cmd::Report(kProgram, summaries.status());
  auto keys = hs::CrfKeys(context);
  if (!keys.ok()) return hs::cmd::Report(kProgram, keys.status());
  for (const hs::StageRunSummary& s : *summaries) {
    for (const auto& e : keys->configurations)
      if (e.scores == s.key) std::printf("%-32s ", e.configuration.name.c_str());
    hs::cmd::PrintStageSummary(s);
  }
  return 0;
}
