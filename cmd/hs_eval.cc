// hs-eval: measurements of an experiment's stored results, as JSON (--json) or a short text.
// Every evaluation is stored as metrics (lib/pipeline/metrics_stage.h): a rerun with nothing
// changed reads them back.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cmd/common.h"
#include "lib/core/logging.h"
#include "lib/pipeline/evaluate.h"
#include "lib/pipeline/experiment.h"
#include "lib/pipeline/metrics_stage.h"

namespace {

using json = nlohmann::ordered_json;

double Num(const json& j, const char* key) {
  auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : 0.0;
}

std::string Percent(const json& v) {
  return v.is_number() ? fmt::format("{:6.2f}", 100 * v.get<double>()) : std::string("     -");
}

void PrintLayout(const json& e) {
  std::printf("layout: %d %s frames (truth: %s)\n", e.value("frames", 0),
              e.value("split", "").c_str(), e.value("truth", "").c_str());
  const json& g = e["gravity_error_deg"];
  std::printf("  gravity error: median %.2f deg, p90 %.2f deg, max %.2f deg\n", Num(g, "median"),
              Num(g, "p90"), Num(g, "max"));
  if (e.value("frames_with_second", 0) > 0) {
    const json& s = e["second_error_deg"];
    const json& a = e["references_apart_deg"];
    std::printf("  against %s (%d frames): median %.2f deg, max %.2f deg; the two references "
                "apart: median %.2f deg, max %.2f deg\n",
                e.value("second_truth", "").c_str(), e.value("frames_with_second", 0),
                Num(s, "median"), Num(s, "max"), Num(a, "median"), Num(a, "max"));
  }
  const json& d = e["depth_error_deg"];
  if (e.value("frames_with_depth_up", 0) > 0)
    std::printf("  the depth's own up (%d frames, kept or not): median %.2f deg, p90 %.2f deg, "
                "max %.2f deg\n", e.value("frames_with_depth_up", 0), Num(d, "median"),
                Num(d, "p90"), Num(d, "max"));
  if (e.value("frames_with_prior", 0) > 0) {
    const json& p = e["prior_error_deg"];
    std::printf("  the frames' own priors (%d frames) against it: median %.2f deg, max %.2f deg\n",
                e.value("frames_with_prior", 0), Num(p, "median"), Num(p, "max"));
  }
  if (e.value("frames_with_floor", 0) > 0) {
    const json& f = e["floor_error_m"];
    std::printf("  floor error:   median %.3f m, p90 %.3f m (%d frames)\n", Num(f, "median"),
                Num(f, "p90"), e.value("frames_with_floor", 0));
  }
  const json& h = e["camera_height_m"];
  std::printf("  floor found in %d of %d frames; camera height above it: median %.2f m\n",
              e.value("frames_floor_found", 0), e.value("frames", 0), Num(h, "median"));
  // Per frame, when there are few (real frames).
  const json frames = e.value("per_frame", json::array());
  if (!frames.empty() && frames.size() <= 20) {
    auto deg = [](const json& v) {
      return v.is_number() ? fmt::format("{:6.2f}", v.get<double>()) : std::string("     -");
    };
    std::printf("  %-12s %-14s %7s %7s %7s  %-11s %s\n", "frame", "truth", "error", "second",
                "apart", "gravity", "camera height (m)");
    for (const json& f : frames) {
      const json height = f.value("camera_height_m", json());
      const json guess = f.value("camera_height_guess_m", json());
      std::printf("  %-12s %-14s %7s %7s %7s  %-11s %s\n", f.value("id", "").c_str(),
                  f.value("truth", "").c_str(), deg(f["gravity_error_deg"]).c_str(),
                  deg(f["second_error_deg"]).c_str(), deg(f["references_apart_deg"]).c_str(),
                  f.value("gravity_source", "").c_str(),
                  height.is_number() ? fmt::format("{:.2f}", height.get<double>()).c_str()
                  : guess.is_number()
                      ? fmt::format("no floor ({:.2f}, a guess)", guess.get<double>()).c_str()
                      : "no floor");
    }
  }
}

void PrintGtFit(const json& e) {
  std::printf("gt-fit: %d objects of %s frames (%d ignored, %d difficult, %d unmatched)\n",
              e.value("objects", 0), e.value("split", "").c_str(), e.value("ignored", 0),
              e.value("difficult", 0), e.value("unmatched", 0));
  std::printf("  IoU: median %.3f, p10 %.3f\n", Num(e["iou"], "median"), Num(e["iou"], "p10"));
  std::printf("  IoU with the difficult ones: median %.3f, p10 %.3f\n",
              Num(e["iou_with_difficult"], "median"), Num(e["iou_with_difficult"], "p10"));
  for (const json& w : e.value("worst", json::array()))
    std::printf("  worst: %s\n", w.get<std::string>().c_str());
}

void PrintBoundaries(const json& e) {
  std::printf("boundaries: %d %s frames (truth: %s)\n", e.value("frames", 0),
              e.value("split", "").c_str(), e.value("truth", "").c_str());
  for (const auto& [name, f] : e["ods_f"].items())
    std::printf("  %-6s ODS F %.3f (P %.3f, R %.3f at %.2f), AP %.3f\n", name.c_str(),
                f.get<double>(), Num(e["ods_precision"], name.c_str()),
                Num(e["ods_recall"], name.c_str()), Num(e["ods_threshold"], name.c_str()),
                Num(e["ap"], name.c_str()));
}

void PrintProposals(const json& e) {
  std::printf("proposals: %d objects in %d %s frames, %.1f proposals per frame\n",
              e.value("objects", 0), e.value("frames", 0), e.value("split", "").c_str(),
              Num(e, "proposals_per_frame"));
  std::printf("  best region IoU: median %.3f, p10 %.3f; > 0.5 for %.3f, > 0.7 for %.3f\n",
              Num(e["best_region_iou"], "median"), Num(e["best_region_iou"], "p10"),
              Num(e, "region_recall_50"), Num(e, "region_recall_70"));
  std::printf("  3D IoU of that proposal: median %.3f; best 3D IoU median %.3f, > 0.5 for %.3f\n",
              Num(e["cuboid_iou_of_best_region"], "median"), Num(e["best_cuboid_iou"], "median"),
              Num(e, "cuboid_recall_50"));
  std::printf("  a segment of region IoU > 0.7 gives a box of 3D IoU > 0.5 for %.3f\n",
              Num(e, "cuboid_given_region_70"));
  if (e.contains("worst") && !e["worst"].empty()) {
    std::printf("  the frames missing most (hs-show --candidates 50 --frame ID):\n");
    for (const json& w : e["worst"]) std::printf("    %s\n", w.get<std::string>().c_str());
  }
  for (const char* part : {"by_size", "by_class"}) {
    if (!e.contains(part)) continue;
    std::printf("  %-16s %7s %10s %10s %12s\n",
                part == std::string("by_size") ? "visible area" : "class", "objects",
                "region>.5", "3D IoU>.5", "fit failures");
    for (const json& row : e[part])
      std::printf("  %-16s %7d %10.3f %10.3f %12d\n", row.value("name", "").c_str(),
                  row.value("objects", 0), Num(row, "region_recall_50"),
                  Num(row, "cuboid_recall_50"), row.value("fit_failures", 0));
  }
}

void PrintRecall(const json& e) {
  std::printf("recall: %d objects in %d %s frames, %.1f candidates per frame\n",
              e.value("objects", 0), e.value("frames", 0), e.value("split", "").c_str(),
              Num(e, "candidates_per_frame"));
  const json& ranked = e["recall"]["ranked"];
  const json& nms = e["recall"]["ranked_nms"];
  for (int k : {1, 8, 15, 30, 50})
    if (k <= static_cast<int>(ranked.size()) && k <= static_cast<int>(nms.size()))
      std::printf("  K = %2d: ranked %.3f, with NMS %.3f\n", k, ranked[k - 1].get<double>(),
                  nms[k - 1].get<double>());
  std::printf("  all %.1f proposals: %.3f\n", Num(e, "proposals_per_frame"),
              Num(e, "recall_all_proposals"));
}

void PrintUnaries(const json& e) {
  std::printf("unaries: %d ground-truth cuboids in %d %s frames (paper, NYUv2: 54.46, 42.85, "
              "59.02; scene 55.20)\n", e.value("num_objects", 0), e.value("frames", 0),
              e.value("split", "").c_str());
  const json& o = e["objects"];
  std::printf("  accuracy: segmentation %.2f%%, geometry %.2f%%, seg + geo %.2f%%\n",
              100 * Num(o, "segmentation"), 100 * Num(o, "geometry"), 100 * Num(o, "seg_geo"));
  std::printf("  scene: %.2f%% of %d frames\n", 100 * Num(e, "scene"), e.value("scene_frames", 0));
  std::printf("  superpixel pixel accuracy: %.2f%% of %lld labelled pixels\n",
              100 * Num(e, "superpixel_pixel_accuracy"),
              static_cast<long long>(Num(e, "labelled_pixels")));
  for (const auto& [name, c] : e["per_class"].items())
    if (c.value("count", 0) > 0)
      std::printf("    %-14s %5d  seg %5.1f%%  geo %5.1f%%  both %5.1f%%\n", name.c_str(),
                  c.value("count", 0), 100 * Num(c, "segmentation"), 100 * Num(c, "geometry"),
                  100 * Num(c, "seg_geo"));
}

void PrintTable1(const json& t) {
  std::printf("table1: %d %s frames; object and scene accuracy (%%), paper (NYUv2) beside\n",
              t.value("frames", 0), t.value("split", "").c_str());
  std::printf("  %-32s %7s %7s   %7s %7s  %9s\n", "configuration", "objects", "scenes", "paper",
              "paper", "certified");
  for (const json& r : t["configs"])
    std::printf("  %-32s %7s %7s   %7s %7s  %8.1f%%\n", r.value("name", "").c_str(),
                Percent(r["objects"]).c_str(), Percent(r["scenes"]).c_str(),
                Percent(r["paper"]["objects"]).c_str(), Percent(r["paper"]["scenes"]).c_str(),
                100 * Num(r, "certified"));
}

void PrintLearning(const json& l) {
  std::printf("learning: per CRF configuration, the chosen C and epsilon and the final run\n");
  std::printf("  %-32s %-10s %8s %8s %6s %10s %10s\n", "configuration", "on", "C", "epsilon",
              "iters", "objective", "gap");
  for (const auto& [name, c] : l["configurations"].items()) {
    const json& curve = c["curve"];
    const json last = curve.empty() ? json::object() : curve.back();
    std::printf("  %-32s %-10s %8g %8g %6zu %10.4g %10.3g%s\n", name.c_str(),
                c.value("on", "").c_str(), Num(c, "c"), Num(c, "epsilon"), curve.size(),
                Num(last, "objective"), Num(last, "duality_gap"),
                c.value("converged", false) ? "" : "  (not converged)");
  }
}

void PrintDetect(const json& e) {
  std::printf("detect: %d objects in %d %s frames; recall / precision / F1 (%%), release "
              "computation [one-to-one]\n", e.value("objects", 0), e.value("frames", 0),
              e.value("split", "").c_str());
  // The JSON's keys sort as text ("15" before "8"): printed by K.
  std::vector<std::string> ks;
  for (const auto& [k, row] : e["K"].items()) ks.push_back(k);
  std::sort(ks.begin(), ks.end(), [](const std::string& a, const std::string& b) {
    return std::atoi(a.c_str()) < std::atoi(b.c_str());
  });
  for (const std::string& k : ks) {
    const json& row = e["K"][k];
    std::printf("  K = %s (base recall %.1f%%)\n", k.c_str(), 100 * Num(e["base_recall"], k.c_str()));
    for (const json& name : e["configurations"]) {
      const std::string c = name.get<std::string>();
      const json& r = row[c];
      const json& o = e["one_to_one"][k][c];
      std::printf("    %-16s %5.1f %5.1f %5.1f   [%5.1f %5.1f %5.1f]\n", c.c_str(),
                  100 * Num(r, "recall"), 100 * Num(r, "precision"), 100 * Num(r, "f1"),
                  100 * Num(o, "recall"), 100 * Num(o, "precision"), 100 * Num(o, "f1"));
    }
  }
}

void PrintPerClass(const json& e) {
  std::printf("per-class F1 (%%) at K = %d, %s split\n  %-14s %6s", e.value("K", 0),
              e.value("split", "").c_str(), "class", "m");
  for (const json& c : e["configurations"]) std::printf(" %16s", c.get<std::string>().c_str());
  std::printf("\n");
  for (const json& l : e["classes"]) {
    std::printf("  %-14s %6d", l.value("name", "").c_str(), l.value("count", 0));
    for (const json& c : e["configurations"])
      std::printf(" %16.1f", 100 * Num(l["f1"], c.get<std::string>().c_str()));
    std::printf("\n");
  }
}

void PrintAp(const json& e) {
  std::printf("ap: detections at K = %d, %s split; mAP (%%) at 3D IoU 0.25 / 0.5\n",
              e.value("K", 0), e.value("split", "").c_str());
  const json& configs = e["configurations"];
  const bool amodal = e.contains("amodal"), sun10 = e.contains("sun10");
  if (amodal || sun10)
    std::printf("  %-16s %13s %s\n", "", "", amodal ? "  against the generator's whole boxes"
                                                    : "  SUN RGB-D's 10 classes");
  for (const auto& [name, c] : configs.items()) {
    std::printf("  %-16s %5.1f / %5.1f", name.c_str(), 100 * Num(c["iou_0.25"], "mAP"),
                100 * Num(c["iou_0.5"], "mAP"));
    for (const char* extra : {"amodal", "sun10"})
      if (c.contains(extra))
        std::printf("   %5.1f / %5.1f", 100 * Num(c[extra]["iou_0.25"], "mAP"),
                    100 * Num(c[extra]["iou_0.5"], "mAP"));
    std::printf("\n");
  }
}

void PrintText(const std::string& evaluation, const json& j) {
  if (evaluation == "layout") PrintLayout(j);
  else if (evaluation == "gt-fit") PrintGtFit(j);
  else if (evaluation == "boundaries") PrintBoundaries(j);
  else if (evaluation == "proposals") PrintProposals(j);
  else if (evaluation == "recall") PrintRecall(j);
  else if (evaluation == "unaries") PrintUnaries(j);
  else if (evaluation == "table1") PrintTable1(j);
  else if (evaluation == "learning") PrintLearning(j);
  else if (evaluation == "detect") PrintDetect(j);
  else if (evaluation == "per-class") PrintPerClass(j);
  else if (evaluation == "ap") PrintAp(j);
}

}  // namespace

int main(int argc, char** argv) {
  constexpr char kProgram[] = "hs-eval";
  CLI::App app{
      "hs-eval: measure an experiment's results against its truth. Each evaluation is stored in\n"
      "the store (stage eval-NAME, keyed by what it reads), so a rerun with nothing changed\n"
      "reads it back and hs-report lays it out without recomputing.\n"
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
      "           the ground-truth cuboids, beside the paper's figures, with the confusion\n"
      "           matrices of the fullest (after hs-train-crf and hs-score)\n"
      "  learning the CRF learning of every configuration: C and epsilon chosen, convergence\n"
      "  detect   Table 2: per K, precision, recall and F1 of the CRF's labelled candidates (the\n"
      "           authors' release computation, and one-to-one under \"one_to_one\"), beside a\n"
      "           context-free baseline; per frame the fullest configuration's figures\n"
      "  per-class  Table 3: per class F1 at K = 15 and F1 * m / m_max\n"
      "  ap       average precision per class at 3D IoU 0.25 and 0.5, and the mean (on SUN\n"
      "           RGB-D also over the 10 classes later work reports)\n"
      "  all      every evaluation that applies to the experiment, stored\n"
      "  list     the names of the evaluations that apply (what make runs, one rule each)\n"
      "Example:\n"
      "  hs-eval layout --experiment experiments/demo/experiment.pbtxt --cache cache --json",
      "hs-eval"};
  app.require_subcommand(1);
  app.fallthrough();
  hs::cmd::CommonFlags flags;
  hs::cmd::AddCommonFlags(app, &flags);
  std::string experiment_path;
  bool json_out = false;
  app.add_option("--experiment", experiment_path, "experiment.pbtxt")->required();
  app.add_flag("--json", json_out, "print the figures as JSON");
  std::vector<std::pair<std::string, CLI::App*>> commands;
  const std::vector<std::pair<std::string, std::string>> help = {
      {"layout", "gravity and floor errors"},
      {"gt-fit", "IoU of fitted against true cuboids"},
      {"boundaries", "boundary precision and recall"},
      {"recall", "base recall of the candidates against K"},
      {"proposals", "segment and cuboid quality of the proposals"},
      {"unaries", "accuracy of the unaries alone"},
      {"table1", "Table 1: CRF label accuracy on ground-truth cuboids"},
      {"learning", "the CRF learning curves and choices"},
      {"detect", "Table 2: precision, recall, F1 of the detections"},
      {"per-class", "Table 3: per-class F1 at K = 15"},
      {"ap", "average precision per class at 3D IoU 0.25 and 0.5"}};
  for (const auto& [name, text] : help) commands.push_back({name, app.add_subcommand(name, text)});
  auto* all = app.add_subcommand("all", "every evaluation that applies, stored");
  auto* list = app.add_subcommand("list", "the evaluations that apply, one a line (no store needed)");
  std::string svg_path;
  for (auto& [name, sub] : commands)
    if (name == "recall")
      sub->add_option("--svg", svg_path, "also write the recall curves to this SVG file");
  CLI11_PARSE(app, argc, argv);
  hs::InitLogging(flags.verbosity);

  if (*list) {
    auto experiment = hs::LoadExperiment(experiment_path);
    if (!experiment.ok()) return hs::cmd::Report(kProgram, experiment.status());
    hs::StageContext context;
    context.experiment = &*experiment;
    for (const std::string& name : hs::ApplicableEvaluations(context)) std::printf("%s\n", name.c_str());
    return 0;
  }
  auto session = hs::cmd::OpenExperiment(app, flags, experiment_path, /*create=*/false);
  if (!session.ok()) return hs::cmd::Report(kProgram, session.status());
  const hs::StageContext& context = (*session)->context;

  if (*all) {
    // Every applicable evaluation; one that cannot run yet (its stages missing) is named and
    // the rest still run.
    int failed = 0;
    for (const std::string& name : hs::ApplicableEvaluations(context)) {
      auto m = hs::EvaluateAndStore(context, name);
      if (!m.ok()) {
        std::fprintf(stderr, "%s: %s: %s\n", kProgram, name.c_str(), m.status().message().c_str());
        ++failed;
        continue;
      }
      std::printf("%s: %s (%s)\n", m->key.ToString().c_str(),
                  m->computed ? fmt::format("evaluated in {:.2f} s", m->seconds).c_str()
                              : "stored", name.c_str());
    }
    return failed > 0 ? 1 : 0;
  }
  std::string evaluation;
  for (auto& [name, sub] : commands)
    if (*sub) evaluation = name;
  auto stored = hs::EvaluateAndStore(context, evaluation);
  if (!stored.ok()) return hs::cmd::Report(kProgram, stored.status());
  if (!svg_path.empty()) {
    auto e = hs::EvaluateRecall(context);
    if (!e.ok()) return hs::cmd::Report(kProgram, e.status());
    auto svg = hs::RecallSvg(*e, context.experiment->name() + ": base recall, " + e->split);
    if (!svg.ok()) return hs::cmd::Report(kProgram, svg.status());
    std::FILE* f = std::fopen(svg_path.c_str(), "wb");
    if (!f || std::fwrite(svg->data(), 1, svg->size(), f) != svg->size() || std::fclose(f) != 0)
      return hs::cmd::Report(kProgram, hs::Status::IOError(svg_path + ": cannot write"));
  }
  if (json_out) {
    std::printf("%s\n", stored->metrics.json().c_str());
    return 0;
  }
  auto parsed = json::parse(stored->metrics.json(), nullptr, /*allow_exceptions=*/false);
  if (parsed.is_discarded())
    return hs::cmd::Report(kProgram, hs::Status::Corruption(stored->key.ItemKey(hs::kMetricsItem) +
                                                            ": the stored figures are not JSON"));
  PrintText(evaluation, parsed);
  return 0;
}
