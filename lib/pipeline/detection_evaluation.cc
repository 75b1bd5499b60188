#include "lib/pipeline/detection_evaluation.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "lib/pipeline/class_map.h"
#include "lib/pipeline/crf_stage.h"
#include "lib/pipeline/gt_cuboids_stage.h"
#include "lib/pipeline/evaluate.h"
#include "lib/pipeline/features_stage.h"
#include "lib/pipeline/frame_data.h"
#include "lib/pipeline/unary_evaluation.h"

namespace hs {
namespace {

constexpr char kBaselineThreshold[] = "baseline, threshold";

// One frame's labels under one configuration at one K.
struct FrameLabelsAtK {
  std::vector<int> labels;             // per considered candidate
  std::vector<LabelledBox> detections;  // the candidates labelled as objects
  std::vector<LabelledBox> hypotheses;  // every candidate with its best class and score (AP)
};

// The baseline: argmax over classes of a * seg_l + b * geo_l + bias_l, scored by the softmax.
FrameLabelsAtK Baseline(const holiscene::FrameUnaries& f, int k, const UnaryEvaluation& u) {
  FrameLabelsAtK out;
  const ScoreCombination m{u.weight_segmentation, u.weight_geometry, u.bias};
  const int n = std::min(k, f.candidates_size());
  for (int i = 0; i < n; ++i) {
    const holiscene::CuboidUnaries& c = f.candidates(i);
    double p = 0;
    const int best = m.PredictWithProbability(c.segmentation().data() + 1, c.geometry().data(), &p);
    out.labels.push_back(best + 1);
    out.detections.push_back({best + 1, p, CuboidFromProto(c.cuboid())});
    out.hypotheses.push_back(out.detections.back());
  }
  return out;
}

// The labels a threshold decision gives: a candidate is its hypothesis' class when the
// hypothesis' score (max-marginal margin) is >= threshold, else background.
FrameLabelsAtK ByThreshold(FrameLabelsAtK l, double threshold) {
  std::vector<int> classes;
  std::vector<double> scores;
  for (const LabelledBox& h : l.hypotheses) {
    classes.push_back(h.label);
    scores.push_back(h.score);
  }
  l.labels = ApplyThreshold(classes, scores, threshold);
  l.detections.clear();
  for (const LabelledBox& h : l.hypotheses)
    if (h.score >= threshold) l.detections.push_back(h);
  return l;
}

StatusOr<FrameLabelsAtK> FromScores(ArtifactStore& store, const StageKey& scores,
                                    const holiscene::FrameUnaries& f, int k) {
  holiscene::FrameLabels labels;
  const std::string key = scores.ItemKey(f.frame_id());
  HS_RETURN_IF_ERROR(store.Get(key, &labels));
  for (const holiscene::LabelsAtK& r : labels.results()) {
    if (r.k() != k) continue;
    FrameLabelsAtK out;
    out.labels.assign(r.labels().begin(), r.labels().end());
    for (const holiscene::Detection& d : r.detections())
      out.detections.push_back({d.label(), d.score(), CuboidFromProto(d.cuboid())});
    for (const holiscene::Detection& d : r.hypotheses())
      out.hypotheses.push_back({d.label(), d.score(), CuboidFromProto(d.cuboid())});
    return out;
  }
  return Status::Corruption(fmt::format("{}: no labels at K = {}", key, k));
}

// SUN RGB-D's 10 classes as later work reports them (VoteNet's sunrgbd_utils type2class), by
// the raw label the files spell.
const std::vector<std::string>& Sun10Classes() {
  static const std::vector<std::string> names = {"bed",  "table",   "sofa",        "chair",
                                                  "toilet", "desk", "dresser", "night_stand",
                                                  "bookshelf", "bathtub"};
  return names;
}

}  // namespace

StatusOr<DetectionEvaluation> EvaluateDetections(const StageContext& context) {
  ArtifactStore& store = *context.store;
  DetectionEvaluation e;
  HS_ASSIGN_OR_RETURN(e.split, EvalSplit(context));
  HS_ASSIGN_OR_RETURN(const CrfStageKeys keys, CrfKeys(context));
  HS_ASSIGN_OR_RETURN(const UnaryEvaluation unaries, EvaluateUnaries(context));
  HS_ASSIGN_OR_RETURN(std::vector<holiscene::FrameUnaries> all_frames,
                      ReadFeatureFrames(store, keys.features));
  const std::vector<const holiscene::FrameUnaries*> frames = EvalFrames(all_frames, e.split);
  e.frames = static_cast<int>(frames.size());
  e.ks = CrfScoreKs(context.experiment->crf());
  std::sort(e.ks.begin(), e.ks.end());
  e.classes = unaries.classes;
  const int C = static_cast<int>(e.classes.size());
  const double match_iou = context.experiment->features().match_iou();

  std::vector<const CrfStageKeys::Entry*> configs;
  e.configurations.push_back("baseline");
  for (const auto& entry : keys.configurations)
    if (entry.configuration.on_candidates) {
      if (!RequireComplete(store, entry.scores).ok())
        return Status::FailedPrecondition(fmt::format(
            "crf-scores \"{}\" ({}) is not complete: run hs-train-crf and hs-score first",
            entry.configuration.name, entry.scores.ToString()));
      configs.push_back(&entry);
      e.configurations.push_back(entry.configuration.name);
    }
  // Last, the baseline again, labelled by its threshold (chosen on the training frames).
  e.configurations.push_back(kBaselineThreshold);
  const int n_configs = static_cast<int>(e.configurations.size());
  const int thresholded_baseline = n_configs - 1;
  // Each configuration's decision rule, from its model (the baseline: its argmax).
  e.decisions.push_back({"argmax", NAN});
  for (const CrfStageKeys::Entry* entry : configs) {
    holiscene::CrfModel model;
    HS_RETURN_IF_ERROR(store.Get(entry->model.ItemKey("model"), &model));
    const bool threshold = model.decision() == "threshold";
    e.decisions.push_back({threshold ? "threshold" : "map",
                           threshold ? model.decision_threshold() : NAN});
  }
  e.decisions.push_back({"threshold", unaries.baseline_threshold});

  // The truth of every frame.
  std::vector<std::vector<LabelledBox>> truth(frames.size());
  e.class_count.assign(C, 0);
  for (size_t f = 0; f < frames.size(); ++f)
    for (const holiscene::CuboidUnaries& t : frames[f]->truth())
      if (t.true_class() >= 1 && t.true_class() <= C) {
        truth[f].push_back({t.true_class(), 0, CuboidFromProto(t.cuboid())});
        ++e.class_count[t.true_class() - 1];
        ++e.objects;
      }
  // SUN RGB-D: the raw label of every truth cuboid, and the class each 10-class name maps to.
  const bool sun10 = context.experiment->dataset().source() == holiscene::DatasetConfig::SUNRGBD;
  std::vector<std::vector<std::string>> raw(frames.size());
  std::vector<int> sun10_mapped;
  if (sun10) {
    HS_ASSIGN_OR_RETURN(const ClassMapIndex class_map,
                        ClassMapIndex::Load(ResolveExperimentPath(
                            context, context.experiment->gt_cuboids().class_map())));
    for (const std::string& name : Sun10Classes()) sun10_mapped.push_back(class_map.ClassOf(name));
    e.sun10_classes = Sun10Classes();
    HS_ASSIGN_OR_RETURN(const StageKey gt_key, GtCuboidsStageKey(context));
    for (size_t f = 0; f < frames.size(); ++f) {
      holiscene::FrameTruth ft;
      HS_RETURN_IF_ERROR(store.Get(gt_key.ItemKey(frames[f]->frame_id()), &ft));
      for (const holiscene::CuboidUnaries& t : frames[f]->truth())
        if (t.true_class() >= 1 && t.true_class() <= C)
          raw[f].push_back(t.object() >= 0 && t.object() < ft.objects_size()
                               ? ft.objects(t.object()).raw_name() : std::string());
    }
  }
  // The same objects' amodal boxes, where the generator says.
  HS_ASSIGN_OR_RETURN(const auto amodal_boxes, AmodalBoxes(context));
  e.amodal = !amodal_boxes.empty();
  std::vector<std::vector<LabelledBox>> amodal(frames.size());
  for (size_t f = 0; e.amodal && f < frames.size(); ++f) {
    auto it = amodal_boxes.find(frames[f]->frame_id());
    if (it == amodal_boxes.end()) continue;
    for (const holiscene::CuboidUnaries& t : frames[f]->truth())
      if (t.true_class() >= 1 && t.true_class() <= C && t.object() >= 0 &&
          t.object() < static_cast<int>(it->second.size()) && it->second[t.object()]) {
        amodal[f].push_back({t.true_class(), 0, *it->second[t.object()]});
        ++e.amodal_objects;
      }
  }
  // A configuration's MAP labels (the baselines': their argmax).
  auto labels_of = [&](int config, size_t f, int k) -> StatusOr<FrameLabelsAtK> {
    if (config == 0 || config == thresholded_baseline) return Baseline(*frames[f], k, unaries);
    return FromScores(store, configs[config - 1]->scores, *frames[f], k);
  };

  e.per_class_k = e.ks.empty() ? 15 : e.ks[0];
  for (int k : e.ks)
    if (std::abs(k - 15) < std::abs(e.per_class_k - 15)) e.per_class_k = k;
  e.ap_k = e.ks.empty() ? 0 : e.ks.back();
  e.per_class.assign(n_configs, {});
  e.per_class_pooled.assign(n_configs, {});
  // The fullest: "all" when present, else the last CRF configuration.
  int frame_config = std::max(0, thresholded_baseline - 1);
  for (int c = 0; c < n_configs; ++c)
    if (e.configurations[c] == "all") frame_config = c;
  e.frame_configuration = e.configurations[frame_config];
  for (int k : e.ks) {
    // Base recall at K: truth covered by one of the first K candidates.
    int64_t covered = 0;
    std::vector<int> true_labels;  // of every considered candidate, all frames
    for (size_t f = 0; f < frames.size(); ++f) {
      const int n = std::min(k, frames[f]->candidates_size());
      for (int i = 0; i < n; ++i)
        true_labels.push_back(std::clamp(frames[f]->candidates(i).true_class(), 0, C));
      int64_t frame_covered = 0, frame_objects = 0;
      CoveredTruth(*frames[f], k, match_iou, C, &frame_covered, &frame_objects);
      covered += frame_covered;
    }
    const double base_recall = e.objects > 0 ? double(covered) / e.objects : 0.0;
    e.base_recall.push_back(base_recall);
    std::vector<PrecisionRecall> release_row, one_row, amodal_row, release_map_row, one_map_row;
    std::vector<ReleaseCurve> curve_row;
    for (int c = 0; c < n_configs; ++c) {
      const DetectionEvaluation::Decision& decision = e.decisions[c];
      std::vector<int> predicted, predicted_map, hypothesis_labels;
      std::vector<double> hypothesis_scores;
      std::vector<std::vector<LabelledBox>> detections(frames.size()), hypotheses(frames.size()),
          detections_map(frames.size());
      for (size_t f = 0; f < frames.size(); ++f) {
        HS_ASSIGN_OR_RETURN(FrameLabelsAtK map, labels_of(c, f, k));
        FrameLabelsAtK l =
            decision.rule == "threshold" ? ByThreshold(map, decision.threshold) : map;
        const int n = std::min(k, frames[f]->candidates_size());
        if (static_cast<int>(l.labels.size()) != n || static_cast<int>(map.labels.size()) != n)
          return Status::Corruption(fmt::format("{}: {} labels at K = {} for {} candidates",
                                                frames[f]->frame_id(), map.labels.size(), k, n));
        if (static_cast<int>(l.hypotheses.size()) != n)
          return Status::Corruption(fmt::format("{}: {} hypotheses at K = {} for {} candidates",
                                                frames[f]->frame_id(), l.hypotheses.size(), k, n));
        for (const LabelledBox& h : l.hypotheses) {
          hypothesis_labels.push_back(h.label);
          hypothesis_scores.push_back(h.score);
        }
        predicted.insert(predicted.end(), l.labels.begin(), l.labels.end());
        predicted_map.insert(predicted_map.end(), map.labels.begin(), map.labels.end());
        detections[f] = std::move(l.detections);
        hypotheses[f] = std::move(l.hypotheses);
        detections_map[f] = std::move(map.detections);
      }
      release_row.push_back(ReleaseCounts(true_labels, predicted, base_recall));
      one_row.push_back(OneToOne(detections, truth, 0.5));
      release_map_row.push_back(ReleaseCounts(true_labels, predicted_map, base_recall));
      if (c == thresholded_baseline && c > 0) {
        curve_row.push_back(curve_row.front());  // the baseline's scores again
      } else {
        curve_row.push_back(ReleasePrecisionRecallCurve(true_labels, hypothesis_labels,
                                                        hypothesis_scores, base_recall));
      }
      one_map_row.push_back(OneToOne(detections_map, truth, 0.5));
      if (e.amodal) amodal_row.push_back(OneToOne(detections, amodal, 0.5));
      if (k == e.per_class_k) {
        for (int l = 1; l <= C; ++l)
          e.per_class[c].push_back(ReleaseCountsOfClass(true_labels, predicted, l));
        e.per_class_pooled[c] = PoolCounts(e.per_class[c], base_recall);
        if (c == frame_config)
          for (size_t f = 0; f < frames.size(); ++f)
            e.frame_scores.push_back(
                {frames[f]->frame_id(), OneToOne({detections[f]}, {truth[f]}, 0.5)});
      }
      if (k == e.ap_k) {
        e.ap_25.push_back(AveragePrecisionPerClass(hypotheses, truth, C, 0.25));
        e.ap_50.push_back(AveragePrecisionPerClass(hypotheses, truth, C, 0.5));
        if (e.amodal) {
          e.amodal_ap_25.push_back(AveragePrecisionPerClass(hypotheses, amodal, C, 0.25));
          e.amodal_ap_50.push_back(AveragePrecisionPerClass(hypotheses, amodal, C, 0.5));
        }
        if (sun10) {
          std::vector<std::vector<LabelledBox>> hypotheses10, truth10;
          RemapForAp(hypotheses, truth, raw, Sun10Classes(), sun10_mapped, &hypotheses10,
                     &truth10);
          const int n10 = static_cast<int>(Sun10Classes().size());
          e.sun10_ap_25.push_back(AveragePrecisionPerClass(hypotheses10, truth10, n10, 0.25));
          e.sun10_ap_50.push_back(AveragePrecisionPerClass(hypotheses10, truth10, n10, 0.5));
        }
      }
    }
    e.release.push_back(std::move(release_row));
    e.one_to_one.push_back(std::move(one_row));
    e.release_map.push_back(std::move(release_map_row));
    e.release_curves.push_back(std::move(curve_row));
    e.one_to_one_map.push_back(std::move(one_map_row));
    if (e.amodal) e.amodal_one_to_one.push_back(std::move(amodal_row));
  }
  return e;
}

namespace {

nlohmann::json Figures(const PrecisionRecall& r) {
  return {{"recall", r.recall}, {"precision", r.precision}, {"f1", r.f1},
          {"tp", r.tp}, {"fp", r.fp}, {"fn", r.fn}};
}

nlohmann::json ApJsonOf(const AveragePrecision& ap, const std::vector<std::string>& classes) {
  nlohmann::json per_class = nlohmann::json::object();
  for (size_t l = 0; l < classes.size() && l < ap.per_class.size(); ++l)
    if (ap.truth_count[l] > 0) per_class[classes[l]] = ap.per_class[l];
  return {{"mAP", ap.mean}, {"per_class", per_class}};
}

nlohmann::json CurvesOf(const AveragePrecision& ap, const std::vector<std::string>& classes) {
  nlohmann::json curves = nlohmann::json::object();
  for (size_t l = 0; l < classes.size() && l < ap.curve_recall.size(); ++l)
    if (ap.truth_count[l] > 0)
      curves[classes[l]] = {{"recall", ap.curve_recall[l]}, {"precision", ap.curve_precision[l]}};
  return curves;
}

}  // namespace

std::string DetectJson(const DetectionEvaluation& e) {
  nlohmann::json by_k = nlohmann::json::object(), one = nlohmann::json::object(),
                 base = nlohmann::json::object(), by_k_map = nlohmann::json::object(),
                 one_map = nlohmann::json::object();
  for (size_t k = 0; k < e.ks.size(); ++k) {
    nlohmann::json row = nlohmann::json::object(), row1 = nlohmann::json::object();
    nlohmann::json row_map = nlohmann::json::object(), row1_map = nlohmann::json::object();
    for (size_t c = 0; c < e.configurations.size(); ++c) {
      row[e.configurations[c]] = Figures(e.release[k][c]);
      row1[e.configurations[c]] = Figures(e.one_to_one[k][c]);
      row_map[e.configurations[c]] = Figures(e.release_map[k][c]);
      row1_map[e.configurations[c]] = Figures(e.one_to_one_map[k][c]);
    }
    by_k[std::to_string(e.ks[k])] = row;
    one[std::to_string(e.ks[k])] = row1;
    by_k_map[std::to_string(e.ks[k])] = row_map;
    one_map[std::to_string(e.ks[k])] = row1_map;
    base[std::to_string(e.ks[k])] = e.base_recall[k];
  }
  nlohmann::json decisions = nlohmann::json::object();
  for (size_t c = 0; c < e.configurations.size() && c < e.decisions.size(); ++c) {
    decisions[e.configurations[c]] = {{"rule", e.decisions[c].rule}};
    if (e.decisions[c].rule == "threshold")
      decisions[e.configurations[c]]["threshold"] = e.decisions[c].threshold;
  }
  // "K" and "one_to_one" are by each configuration's decision rule ("decision": MAP labels, or
  // the threshold on the max-marginal margin chosen on the validation frames); "map" holds the
  // MAP labels' figures beside them.
  nlohmann::json j = {{"split", e.split},
                      {"frames", e.frames},
                      {"objects", e.objects},
                      {"K", by_k},
                      {"one_to_one", one},
                      {"base_recall", base},
                      {"configurations", e.configurations},
                      {"decision", decisions},
                      {"map", {{"K", by_k_map}, {"one_to_one", one_map}}}};
  if (e.amodal) {
    nlohmann::json amodal = nlohmann::json::object();
    for (size_t k = 0; k < e.ks.size(); ++k) {
      nlohmann::json row = nlohmann::json::object();
      for (size_t c = 0; c < e.configurations.size(); ++c)
        row[e.configurations[c]] = Figures(e.amodal_one_to_one[k][c]);
      amodal[std::to_string(e.ks[k])] = row;
    }
    j["amodal"] = {{"objects", e.amodal_objects}, {"one_to_one", amodal}};
  }
  // Per K and configuration, the release's precision-recall curve of its best-class scores
  // (thresholds decreasing) and its operating point: the figures of its decision rule, as "K"
  // holds them.
  nlohmann::json curves = nlohmann::json::object();
  for (size_t k = 0; k < e.ks.size() && k < e.release_curves.size(); ++k) {
    nlohmann::json row = nlohmann::json::object();
    for (size_t c = 0; c < e.configurations.size() && c < e.release_curves[k].size(); ++c) {
      const ReleaseCurve& curve = e.release_curves[k][c];
      const PrecisionRecall& at = e.release[k][c];
      nlohmann::json point = {{"rule", e.decisions[c].rule},
                              {"precision", at.precision},
                              {"recall", at.recall},
                              {"f1", at.f1}};
      if (e.decisions[c].rule == "threshold") point["threshold"] = e.decisions[c].threshold;
      row[e.configurations[c]] = {{"threshold", curve.threshold},
                                  {"precision", curve.precision},
                                  {"recall", curve.recall},
                                  {"operating_point", point}};
    }
    curves[std::to_string(e.ks[k])] = row;
  }
  j["pr_curve"] = curves;
  nlohmann::json frames = nlohmann::json::array();
  for (const DetectionEvaluation::FrameScore& f : e.frame_scores)
    frames.push_back({{"frame", f.frame}, {"f1", f.figures.f1}, {"tp", f.figures.tp},
                      {"fp", f.figures.fp}, {"fn", f.figures.fn}});
  j["per_frame"] = frames;
  j["per_frame_configuration"] = e.frame_configuration;
  j["per_frame_k"] = e.per_class_k;
  return j.dump(2);
}

std::string PerClassJson(const DetectionEvaluation& e) {
  const int m_max = e.class_count.empty()
                        ? 0 : *std::max_element(e.class_count.begin(), e.class_count.end());
  nlohmann::json classes = nlohmann::json::array();
  for (size_t l = 0; l < e.classes.size(); ++l) {
    nlohmann::json f1 = nlohmann::json::object(), reweighted = nlohmann::json::object();
    for (size_t c = 0; c < e.configurations.size(); ++c) {
      const double v = e.per_class[c].empty() ? 0.0 : e.per_class[c][l].f1;
      f1[e.configurations[c]] = v;
      reweighted[e.configurations[c]] = m_max > 0 ? v * e.class_count[l] / m_max : 0.0;
    }
    classes.push_back({{"name", e.classes[l]}, {"count", e.class_count[l]}, {"f1", f1},
                       {"reweighted_f1", reweighted}});
  }
  // Every class's counts pooled: F1 from the summed tp, fp and fn, recall times the base recall
  // (not reweighted).
  nlohmann::json overall_f1 = nlohmann::json::object(), overall_counts = nlohmann::json::object();
  int total = 0;
  for (int m : e.class_count) total += m;
  double base_recall = 0;
  for (size_t k = 0; k < e.ks.size() && k < e.base_recall.size(); ++k)
    if (e.ks[k] == e.per_class_k) base_recall = e.base_recall[k];
  for (size_t c = 0; c < e.configurations.size() && c < e.per_class_pooled.size(); ++c) {
    overall_f1[e.configurations[c]] = e.per_class_pooled[c].f1;
    overall_counts[e.configurations[c]] = Figures(e.per_class_pooled[c]);
  }
  nlohmann::json j = {{"split", e.split}, {"K", e.per_class_k}, {"classes", classes},
                      {"overall", {{"count", total}, {"f1", overall_f1},
                                   {"figures", overall_counts}, {"base_recall", base_recall}}},
                      {"configurations", e.configurations}};
  return j.dump(2);
}

std::string ApJson(const DetectionEvaluation& e) {
  nlohmann::json configs = nlohmann::json::object(), curves = nlohmann::json::object();
  for (size_t c = 0; c < e.configurations.size() && c < e.ap_25.size(); ++c) {
    configs[e.configurations[c]] = {{"iou_0.25", ApJsonOf(e.ap_25[c], e.classes)},
                                    {"iou_0.5", ApJsonOf(e.ap_50[c], e.classes)}};
    if (c < e.amodal_ap_25.size())
      configs[e.configurations[c]]["amodal"] = {
          {"iou_0.25", ApJsonOf(e.amodal_ap_25[c], e.classes)},
          {"iou_0.5", ApJsonOf(e.amodal_ap_50[c], e.classes)}};
    if (c < e.sun10_ap_25.size())
      configs[e.configurations[c]]["sun10"] = {
          {"iou_0.25", ApJsonOf(e.sun10_ap_25[c], e.sun10_classes)},
          {"iou_0.5", ApJsonOf(e.sun10_ap_50[c], e.sun10_classes)}};
    curves[e.configurations[c]] = {{"iou_0.25", CurvesOf(e.ap_25[c], e.classes)},
                                   {"iou_0.5", CurvesOf(e.ap_50[c], e.classes)}};
  }
  // The top level: the fullest model ("all" when present, else the last configuration).
  // (the last before the thresholded baseline)
  size_t main = e.configurations.size() >= 2 ? e.configurations.size() - 2 : 0;
  for (size_t c = 0; c < e.configurations.size(); ++c)
    if (e.configurations[c] == "all") main = c;
  nlohmann::json j = {{"split", e.split}, {"K", e.ap_k}, {"configurations", configs},
                      {"curves", curves}};
  if (main < e.ap_25.size()) {
    j["configuration"] = e.configurations[main];
    j["iou_0.25"] = ApJsonOf(e.ap_25[main], e.classes);
    j["iou_0.5"] = ApJsonOf(e.ap_50[main], e.classes);
    if (main < e.amodal_ap_25.size())
      j["amodal"] = {{"iou_0.25", ApJsonOf(e.amodal_ap_25[main], e.classes)},
                     {"iou_0.5", ApJsonOf(e.amodal_ap_50[main], e.classes)}};
    if (main < e.sun10_ap_25.size())
      j["sun10"] = {{"classes", e.sun10_classes},
                    {"iou_0.25", ApJsonOf(e.sun10_ap_25[main], e.sun10_classes)},
                    {"iou_0.5", ApJsonOf(e.sun10_ap_50[main], e.sun10_classes)}};
  }
  return j.dump(2);
}

}  // namespace hs
