// hs-extract: the per-frame feature stages of an experiment, one subcommand each.
#include <cstdio>
#include <functional>

#include "cmd/common.h"
#include "lib/core/logging.h"
#include "lib/pipeline/boundary_stage.h"
#include "lib/pipeline/descriptor_stage.h"
#include "lib/pipeline/features_stage.h"
#include "lib/pipeline/gt_cuboids_stage.h"
#include "lib/pipeline/layout_stage.h"
#include "lib/pipeline/proposal_stage.h"
#include "lib/pipeline/superpixel_stage.h"

int main(int argc, char** argv) {
  constexpr char kProgram[] = "hs-extract";
  CLI::App app{
      "hs-extract: run one per-frame stage of an experiment into the store.\n"
      "  layout      gravity, floor and walls from the depth (reads: dataset)\n"
      "  gt-cuboids  a ground-truth cuboid per annotated object (reads: dataset, layout)\n"
      "  boundaries  gPb_rgb, gPb_depth and gPb_rgbd maps, with the cue weights learned on\n"
      "              training frames first (reads: dataset)\n"
      "  proposals   CPMC-RGBD segments (frame and subframe seeds), the ones a pre-ranker\n"
      "              learned on training frames first scores best with their cuboids and\n"
      "              ranking features (reads: dataset, layout, boundaries, gt-cuboids)\n"
      "  candidates  proposals scored by the ranker (hs-train-ranker), suppressed, the best\n"
      "              kept (reads: proposals, ranker)\n"
      "  superpixels SLIC superpixels on colour and depth, seeded on gPb_rgbd minima\n"
      "              (reads: dataset, boundaries)\n"
      "  descriptors RGB-D kernel descriptors pooled per superpixel, their projections learned\n"
      "              on training frames first, and a scene descriptor per frame\n"
      "              (reads: dataset, layout, superpixels)\n"
      "  features    every unary of every candidate and ground-truth cuboid, and the scene's\n"
      "              (reads: descriptors, candidates, gt-cuboids, unary-models of hs-train-svm)\n"
      "--shard I/N computes shard I's frames into a store of the shard's own, and stops where a\n"
      "step learns from every frame (printing \"shard done\"); --learn-only, on the merged store,\n"
      "runs that step (boundaries, proposals, descriptors) and stops before the per-frame work.\n"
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
  hs::cmd::AddShardFlag(app, &flags);
  bool learn_only = false;
  app.add_flag("--learn-only", learn_only,
               "boundaries, proposals, descriptors: learn the stage's model on the training "
               "frames and stop (no per-frame work)");
  auto* layout = app.add_subcommand("layout", "gravity, floor and walls per frame");
  auto* gt = app.add_subcommand("gt-cuboids", "ground-truth cuboids per frame");
  auto* boundaries = app.add_subcommand("boundaries", "boundary maps per frame");
  auto* proposals = app.add_subcommand("proposals", "CPMC-RGBD proposals and cuboids per frame");
  auto* candidates = app.add_subcommand("candidates", "ranked, suppressed candidates per frame");
  auto* superpixels = app.add_subcommand("superpixels", "superpixels per frame");
  auto* descriptors = app.add_subcommand("descriptors", "superpixel and scene descriptors per frame");
  auto* features = app.add_subcommand("features", "the unaries of every cuboid per frame");
  CLI11_PARSE(app, argc, argv);
  hs::InitLogging(flags.verbosity);

  auto session = hs::cmd::OpenExperiment(app, flags, experiment_path, /*create=*/true, threads);
  if (!session.ok()) return hs::cmd::Report(kProgram, session.status());
  (*session)->context.learn_only = learn_only;
  std::function<hs::StatusOr<hs::StageRunSummary>(const hs::StageContext&)> run;
  if (*layout) run = hs::RunLayoutStage;
  if (*gt) run = hs::RunGtCuboidsStage;
  if (*boundaries) run = hs::RunBoundaryStages;
  if (*proposals) run = hs::RunProposalsStage;
  if (*candidates) run = hs::RunCandidatesStage;
  if (*superpixels) run = hs::RunSuperpixelsStage;
  if (*descriptors) run = hs::RunDescriptorStages;
  if (*features) run = hs::RunFeaturesStage;
  if (learn_only && !(*boundaries || *proposals || *descriptors))
    return hs::cmd::Report(kProgram, hs::Status::InvalidArgument(
        "--learn-only: only boundaries, proposals and descriptors learn a model in hs-extract"));
  auto summary = run((*session)->context);
  if (!summary.ok()) return hs::cmd::ReportShard(kProgram, flags, summary.status());
  if (learn_only) {
    // The model is stored, learned now or found there (the stage's log says which).
    std::printf("%s: model stored\n", summary->key.ToString().c_str());
    return 0;
  }
  hs::cmd::PrintStageSummary(*summary);
  return 0;
}
