// hs-eval: measurements of an experiment's stored results, as JSON (--json) or a short text.
#include <cstdio>

#include <fmt/format.h>

#include "cmd/common.h"
#include "lib/core/logging.h"
#include "lib/pipeline/crf_evaluation.h"
#include "lib/pipeline/detection_evaluation.h"
#include "lib/pipeline/evaluate.h"
#include "lib/pipeline/unary_evaluation.h"

int main(int argc, char** argv) {
  constexpr char kProgram[] = "hs-eval";
  CLI::App app{
      "hs-eval: measure an experiment's results against its truth.\n"
      "  layout   gravity angle and floor height errors (truth: hs-synth's truth.pb, SUN\n"
      "           RGB-D's Rtilt, or NYU's camera_rotations_NYU.txt; set in the eval section)\n"
      "  gt-fit   IoU of the fitted ground-truth cuboids against hs-synth's true cuboids\n"
      "  boundaries  BSDS-style boundary precision/recall (ODS F, AP) of gPb_rgb, gPb_depth,\n"
      "           gPb_rgbd and two baselines (Canny; Sobel on image + depth)\n"
      "  recall   base recall against K of the candidates (3D IoU > 0.5), ranked without and\n"
      "           with non-maximum suppression (--svg FILE draws the two curves)\n"
      "  proposals  per object, the best proposal's region IoU with its mask and 3D IoU\n"
      "  unaries  accuracy of each unary alone on the ground-truth cuboids (segmentation,\n"
      "           geometry, their learned combination), scene accuracy and superpixel pixel\n"
      "           accuracy, with per-class figures and confusion matrices (--json)\n"
      "  table1   the paper's Table 1: object and scene accuracy of every CRF configuration on\n"
      "           the ground-truth cuboids, beside the paper's figures (after hs-train-crf and\n"
      "           hs-score)\n"
      "  detect   Table 2: per K, precision, recall and F1 of the CRF's labelled candidates (the\n"
      "           authors' release computation, and one-to-one under \"one_to_one\"), beside a\n"
      "           context-free baseline\n"
      "  per-class  Table 3: per class F1 at K = 15 and F1 * m / m_max\n"
      "  ap       average precision per class at 3D IoU 0.25 and 0.5, and the mean\n"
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
  auto* recall = app.add_subcommand("recall", "base recall of the candidates against K");
  auto* proposals = app.add_subcommand("proposals", "segment and cuboid quality of the proposals");
  auto* unaries = app.add_subcommand("unaries", "accuracy of the unaries alone");
  auto* table1 = app.add_subcommand("table1", "Table 1: CRF label accuracy on ground-truth cuboids");
  auto* detect = app.add_subcommand("detect", "Table 2: precision, recall, F1 of the detections");
  auto* per_class = app.add_subcommand("per-class", "Table 3: per-class F1 at K = 15");
  auto* ap = app.add_subcommand("ap", "average precision per class at 3D IoU 0.25 and 0.5");
  std::string svg_path;
  recall->add_option("--svg", svg_path, "also write the recall curves to this SVG file");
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
  if (*proposals) {
    auto e = hs::EvaluateProposals(context);
    if (!e.ok()) return hs::cmd::Report(kProgram, e.status());
    if (json) {
      std::printf("%s\n", hs::ToJson(*e).c_str());
    } else {
      std::printf("proposals: %d objects in %d %s frames, %.1f proposals per frame\n", e->objects,
                  e->frames, e->split.c_str(), e->proposals_per_frame);
      std::printf("  best region IoU: median %.3f, p10 %.3f; > 0.5 for %.3f, > 0.7 for %.3f\n",
                  e->best_region_iou.median, e->best_region_iou.p10, e->region_recall_50,
                  e->region_recall_70);
      std::printf("  3D IoU of that proposal: median %.3f; best 3D IoU median %.3f, > 0.5 for %.3f\n",
                  e->cuboid_iou_of_best_region.median, e->best_cuboid_iou.median,
                  e->cuboid_recall_50);
      std::printf("  a segment of region IoU > 0.7 gives a box of 3D IoU > 0.5 for %.3f\n",
                  e->cuboid_given_region_70);
    }
    return 0;
  }
  if (*unaries) {
    auto e = hs::EvaluateUnaries(context);
    if (!e.ok()) return hs::cmd::Report(kProgram, e.status());
    if (json) {
      std::printf("%s\n", hs::ToJson(*e).c_str());
    } else {
      std::printf("unaries: %d ground-truth cuboids in %d %s frames (paper, NYUv2: 54.46, 42.85, "
                  "59.02; scene 55.20)\n", e->objects, e->frames, e->split.c_str());
      std::printf("  accuracy: segmentation %.2f%%, geometry %.2f%%, seg + geo %.2f%%\n",
                  100 * e->accuracy.segmentation, 100 * e->accuracy.geometry,
                  100 * e->accuracy.seg_geo);
      std::printf("  scene: %.2f%% of %d frames\n", 100 * e->scene_accuracy, e->scene_frames);
      std::printf("  superpixel pixel accuracy: %.2f%% of %lld labelled pixels\n",
                  100 * e->superpixel_pixel_accuracy, static_cast<long long>(e->labelled_pixels));
      for (size_t l = 0; l < e->classes.size(); ++l)
        if (e->class_count[l] > 0)
          std::printf("    %-14s %5d  seg %5.1f%%  geo %5.1f%%  both %5.1f%%\n",
                      e->classes[l].c_str(), e->class_count[l], 100 * e->per_class[l].segmentation,
                      100 * e->per_class[l].geometry, 100 * e->per_class[l].seg_geo);
    }
    return 0;
  }
  if (*detect || *per_class || *ap) {
    auto e = hs::EvaluateDetections(context);
    if (!e.ok()) return hs::cmd::Report(kProgram, e.status());
    if (json) {
      std::printf("%s\n", (*detect ? hs::DetectJson(*e) : *per_class ? hs::PerClassJson(*e)
                                                                      : hs::ApJson(*e)).c_str());
    } else if (*detect) {
      std::printf("detect: %d objects in %d %s frames; recall / precision / F1 (%%), release "
                  "computation [one-to-one]\n", e->objects, e->frames, e->split.c_str());
      for (size_t k = 0; k < e->ks.size(); ++k) {
        std::printf("  K = %d (base recall %.1f%%)\n", e->ks[k], 100 * e->base_recall[k]);
        for (size_t c = 0; c < e->configurations.size(); ++c) {
          const hs::PrecisionRecall& r = e->release[k][c];
          const hs::PrecisionRecall& o = e->one_to_one[k][c];
          std::printf("    %-16s %5.1f %5.1f %5.1f   [%5.1f %5.1f %5.1f]\n",
                      e->configurations[c].c_str(), 100 * r.recall, 100 * r.precision,
                      100 * r.f1, 100 * o.recall, 100 * o.precision, 100 * o.f1);
        }
      }
    } else if (*per_class) {
      std::printf("per-class F1 (%%) at K = %d, %s split\n  %-14s %6s", e->per_class_k,
                  e->split.c_str(), "class", "m");
      for (const std::string& c : e->configurations) std::printf(" %16s", c.c_str());
      std::printf("\n");
      for (size_t l = 0; l < e->classes.size(); ++l) {
        std::printf("  %-14s %6d", e->classes[l].c_str(), e->class_count[l]);
        for (size_t c = 0; c < e->configurations.size(); ++c)
          std::printf(" %16.1f", 100 * e->per_class[c][l].f1);
        std::printf("\n");
      }
    } else {
      std::printf("ap: detections at K = %d, %s split; mAP (%%) at 3D IoU 0.25 / 0.5\n",
                  e->ap_k, e->split.c_str());
      if (e->amodal)
        std::printf("  %-16s %13s   against the generator's whole boxes\n", "", "");
      for (size_t c = 0; c < e->configurations.size() && c < e->ap_25.size(); ++c) {
        std::printf("  %-16s %5.1f / %5.1f", e->configurations[c].c_str(),
                    100 * e->ap_25[c].mean, 100 * e->ap_50[c].mean);
        if (c < e->amodal_ap_25.size())
          std::printf("   %5.1f / %5.1f", 100 * e->amodal_ap_25[c].mean,
                      100 * e->amodal_ap_50[c].mean);
        std::printf("\n");
      }
    }
    return 0;
  }
  if (*table1) {
    auto t = hs::EvaluateTable1(context);
    if (!t.ok()) return hs::cmd::Report(kProgram, t.status());
    if (json) {
      std::printf("%s\n", hs::ToJson(*t).c_str());
    } else {
      auto percent = [](const std::optional<double>& v) {
        return v ? fmt::format("{:6.2f}", 100 * *v) : std::string("     -");
      };
      std::printf("table1: %d %s frames; object and scene accuracy (%%), paper (NYUv2) beside\n",
                  t->frames, t->split.c_str());
      std::printf("  %-32s %7s %7s   %7s %7s  %9s\n", "configuration", "objects", "scenes",
                  "paper", "paper", "certified");
      for (const hs::Table1Row& r : t->rows)
        std::printf("  %-32s %7s %7s   %7s %7s  %8.1f%%\n", r.name.c_str(),
                    percent(r.objects).c_str(), percent(r.scenes).c_str(),
                    percent(r.paper_objects).c_str(), percent(r.paper_scenes).c_str(),
                    r.scenes_solved > 0 ? 100.0 * r.certified / r.scenes_solved : 0.0);
    }
    return 0;
  }
  if (*recall) {
    auto e = hs::EvaluateRecall(context);
    if (!e.ok()) return hs::cmd::Report(kProgram, e.status());
    if (!svg_path.empty()) {
      auto svg = hs::RecallSvg(*e, context.experiment->name() + ": base recall, " + e->split);
      if (!svg.ok()) return hs::cmd::Report(kProgram, svg.status());
      std::FILE* f = std::fopen(svg_path.c_str(), "wb");
      if (!f || std::fwrite(svg->data(), 1, svg->size(), f) != svg->size() || std::fclose(f) != 0)
        return hs::cmd::Report(kProgram, hs::Status::IOError(svg_path + ": cannot write"));
    }
    if (json) {
      std::printf("%s\n", hs::ToJson(*e).c_str());
    } else {
      std::printf("recall: %d objects in %d %s frames, %.1f candidates per frame\n", e->objects,
                  e->frames, e->split.c_str(), e->candidates_per_frame);
      for (int k : {1, 8, 15, 30, 50})
        if (k <= static_cast<int>(e->k.size()))
          std::printf("  K = %2d: ranked %.3f, with NMS %.3f\n", k, e->ranked[k - 1],
                      e->ranked_nms[k - 1]);
      std::printf("  all %.1f proposals: %.3f\n", e->proposals_per_frame, e->recall_all_proposals);
    }
    return 0;
  }
  return 2;
}
