// hs-eval: measurements of an experiment's stored results, as JSON (--json) or a short text.
#include <cstdio>

#include "cmd/common.h"
#include "lib/core/logging.h"
#include "lib/pipeline/evaluate.h"

int main(int argc, char** argv) {
  constexpr char kProgram[] = "hs-eval";
  CLI::App app{
      "hs-eval: measure an experiment's results against its truth.\n"
      "  layout   gravity angle and floor height errors (truth: hs-synth's truth.pb, SUN\n"
      "           RGB-D's Rtilt, or NYU's camera_rotations_NYU.txt; set in the eval section)\n"
      "  gt-fit   IoU of the fitted ground-truth cuboids against hs-synth's true cuboids\n"
      "  boundaries  BSDS-style boundary precision/recall (ODS F, AP) of gPb_rgb, gPb_depth,\n"
      "           gPb_rgbd and two baselines (Canny; Sobel on image + depth)\n"
      "Not built yet: recall, labels, detections.\n"
      "Example:\n"
      "  hs-eval layout --experiment experiments/demo/experiment.pbtxt --cache cache --json",
      "hs-eval"};
  app.require_subcommand(1);
  app.fallthrough();
  hs::cmd::CommonFlags flags;
  hs::cmd::AddCommonFlags(app, &flags);
  std::string experiment_path;
  bool json = false;
  app.add_option("--experiment", experiment_path, "experiment.pbtxt")->required();
  app.add_flag("--json", json, "print the figures as JSON");
  auto* layout = app.add_subcommand("layout", "gravity and floor errors");
  auto* gt_fit = app.add_subcommand("gt-fit", "IoU of fitted against true cuboids");
  auto* boundaries = app.add_subcommand("boundaries", "boundary precision and recall");
  CLI11_PARSE(app, argc, argv);
  hs::InitLogging(flags.verbosity);

  auto session = hs::cmd::OpenExperiment(app, flags, experiment_path, /*create=*/false);
  if (!session.ok()) return hs::cmd::Report(kProgram, session.status());
  const hs::StageContext& context = (*session)->context;

  if (*layout) {
    auto e = hs::EvaluateLayout(context);
    if (!e.ok()) return hs::cmd::Report(kProgram, e.status());
    if (json) {
      std::printf("%s\n", hs::ToJson(*e).c_str());
    } else {
      std::printf("layout: %d %s frames (truth: %s)\n", e->frames, e->split.c_str(), e->truth.c_str());
      std::printf("  gravity error: median %.2f deg, p90 %.2f deg, max %.2f deg\n",
                  e->gravity_error_deg.median, e->gravity_error_deg.p90, e->gravity_error_deg.max);
      if (e->frames_with_floor > 0)
        std::printf("  floor error:   median %.3f m, p90 %.3f m (%d frames)\n",
                    e->floor_error_m.median, e->floor_error_m.p90, e->frames_with_floor);
    }
    return 0;
  }
  if (*gt_fit) {
    auto e = hs::EvaluateGtFit(context);
    if (!e.ok()) return hs::cmd::Report(kProgram, e.status());
    if (json) {
      std::printf("%s\n", hs::ToJson(*e).c_str());
    } else {
      std::printf("gt-fit: %d objects of %s frames (%d ignored, %d difficult, %d unmatched)\n",
                  e->objects, e->split.c_str(), e->ignored, e->difficult, e->unmatched);
      std::printf("  IoU: median %.3f, p10 %.3f\n", e->iou.median, e->iou.p10);
      std::printf("  IoU with the difficult ones: median %.3f, p10 %.3f\n",
                  e->iou_with_difficult.median, e->iou_with_difficult.p10);
      for (const std::string& w : e->worst) std::printf("  worst: %s\n", w.c_str());
    }
    return 0;
  }
  if (*boundaries) {
    auto e = hs::EvaluateBoundaries(context);
    if (!e.ok()) return hs::cmd::Report(kProgram, e.status());
    if (json) {
      std::printf("%s\n", hs::ToJson(*e).c_str());
    } else {
      std::printf("boundaries: %d %s frames (truth: %s)\n", e->frames, e->split.c_str(),
                  e->truth.c_str());
      for (const auto& [name, s] : e->scores)
        std::printf("  %-6s ODS F %.3f (P %.3f, R %.3f at %.2f), AP %.3f\n", name.c_str(),
                    s.ods_f, s.ods_precision, s.ods_recall, s.ods_threshold, s.ap);
    }
    return 0;
  }
  return 2;
}
