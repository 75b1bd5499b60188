// hs-train-ranker: learns the proposal ranker of an experiment (stage "ranker").
#include <cstdio>

#include "cmd/common.h"
#include "lib/core/logging.h"
#include "lib/pipeline/proposal_stage.h"
#include "schemas/proposals.pb.h"

int main(int argc, char** argv) {
  constexpr char kProgram[] = "hs-train-ranker";
  CLI::App app{
      "hs-train-ranker: learn the segment ranker, an RBF SVR from a proposal's features to its\n"
      "best 3D IoU with a ground-truth cuboid, on the training split; C and gamma are chosen\n"
      "by cross-validation (printed). Reads: proposals, gt-cuboids. Writes: ranker/<key>/@model.\n"
      "Example:\n"
      "  hs-train-ranker --experiment experiments/demo/experiment.pbtxt --cache cache",
      "hs-train-ranker"};
  hs::cmd::CommonFlags flags;
  hs::cmd::AddCommonFlags(app, &flags);
  std::string experiment_path;
  app.add_option("--experiment", experiment_path, "experiment.pbtxt")->required();
  CLI11_PARSE(app, argc, argv);
  hs::InitLogging(flags.verbosity);

  auto session = hs::cmd::OpenExperiment(app, flags, experiment_path, /*create=*/true, -1);
  if (!session.ok()) return hs::cmd::Report(kProgram, session.status());
  const hs::StageContext& context = (*session)->context;
  auto summary = hs::RunRankerStage(context);
  if (!summary.ok()) return hs::cmd::Report(kProgram, summary.status());
  hs::cmd::PrintStageSummary(*summary);
  holiscene::RankerModel model;
  if (context.store->Get(summary->key.ItemKey("@model"), &model).ok()) {
    std::printf("ranker: %d rows of %d training frames; C %g, gamma %g\n", model.train_samples(),
                model.train_frames(), model.c(), model.gamma());
    std::printf("  cross-validated (%d rows, %d folds): correlation %.3f, MSE %.4f\n",
                model.cv_samples(), model.cv_folds(), model.cv_correlation(), model.cv_mse());
    for (const holiscene::RankerCvCell& c : model.cv_grid())
      std::printf("    C %-6g gamma %-6g correlation %.3f  MSE %.4f\n", c.c(), c.gamma(),
                  c.correlation(), c.mse());
  }
  return 0;
}
