// hs-eval unaries. See unary_evaluation.h.
#include "lib/pipeline/unary_evaluation.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "lib/eval/detection.h"
#include "lib/pipeline/crf_stage.h"
#include "lib/pipeline/features_stage.h"
#include "lib/pipeline/frame_data.h"
#include "lib/pipeline/model_from.h"
#include "schemas/unaries.pb.h"

namespace hs {
namespace {

int Argmax(const float* v, int n) { return static_cast<int>(std::max_element(v, v + n) - v); }

struct GtRow {
  std::vector<float> seg, geo;  // C each (seg without the background entry)
  int label = 0;                // 0-based class
};

Status GtRows(const holiscene::FrameUnaries& f, int classes, const std::string& where,
              std::vector<GtRow>* rows) {
  for (const holiscene::CuboidUnaries& u : f.truth()) {
    HS_RETURN_IF_ERROR(CheckCuboidUnaries(u, classes, where));
    if (u.true_class() < 1 || u.true_class() > classes) continue;
    GtRow r;
    r.seg.assign(u.segmentation().begin() + 1, u.segmentation().end());
    r.geo.assign(u.geometry().begin(), u.geometry().end());
    r.label = u.true_class() - 1;
    rows->push_back(std::move(r));
  }
  return Status::OK();
}

}  // namespace

int ScoreCombination::Predict(const float* seg, const float* geo) const {
  int best = 0;
  double best_score = -std::numeric_limits<double>::infinity();
  for (size_t l = 0; l < bias.size(); ++l) {
    const double s = a * seg[l] + b * geo[l] + bias[l];
    if (s > best_score) best_score = s, best = static_cast<int>(l);
  }
  return best;
}

int ScoreCombination::PredictWithProbability(const float* seg, const float* geo,
                                             double* probability) const {
  const int best = Predict(seg, geo);
  const double top = a * seg[best] + b * geo[best] + bias[best];
  double z = 0;
  for (size_t l = 0; l < bias.size(); ++l) z += std::exp(a * seg[l] + b * geo[l] + bias[l] - top);
  *probability = 1.0 / z;
  return best;
}

ScoreCombination FitScoreCombination(const std::vector<std::vector<float>>& seg,
                                     const std::vector<std::vector<float>>& geo,
                                     const std::vector<int>& labels, int classes) {
  ScoreCombination m;
  m.bias.assign(classes, 0.0);
  const size_t n = labels.size();
  if (n == 0) return m;
  constexpr double kL2 = 1e-4, kStep = 0.5;
  std::vector<double> p(classes), grad_bias(classes);
  for (int iter = 0; iter < 1500; ++iter) {
    double ga = 0, gb = 0;
    std::fill(grad_bias.begin(), grad_bias.end(), 0.0);
    for (size_t i = 0; i < n; ++i) {
      double top = -std::numeric_limits<double>::infinity();
      for (int l = 0; l < classes; ++l) {
        p[l] = m.a * seg[i][l] + m.b * geo[i][l] + m.bias[l];
        top = std::max(top, p[l]);
      }
      double z = 0;
      for (int l = 0; l < classes; ++l) z += (p[l] = std::exp(p[l] - top));
      for (int l = 0; l < classes; ++l) {
        const double r = p[l] / z - (l == labels[i] ? 1.0 : 0.0);
        ga += r * seg[i][l];
        gb += r * geo[i][l];
        grad_bias[l] += r;
      }
    }
    const double inv = 1.0 / static_cast<double>(n);
    m.a -= kStep * (ga * inv + kL2 * m.a);
    m.b -= kStep * (gb * inv + kL2 * m.b);
    for (int l = 0; l < classes; ++l) m.bias[l] -= kStep * (grad_bias[l] * inv + kL2 * m.bias[l]);
  }
  return m;
}

StatusOr<UnaryEvaluation> EvaluateUnaries(const StageContext& context) {
  ArtifactStore& store = *context.store;
  HS_ASSIGN_OR_RETURN(StageKey key, FeaturesStageKey(context));
  HS_ASSIGN_OR_RETURN(std::vector<holiscene::FrameUnaries> frames, ReadFeatureFrames(store, key));
  holiscene::UnaryClasses classes;
  HS_RETURN_IF_ERROR(store.Get(key.ItemKey("@classes"), &classes));
  const int c = classes.objects_size(), s = classes.scenes_size();
  UnaryEvaluation e;
  HS_ASSIGN_OR_RETURN(e.split, EvalSplit(context));
  e.classes.assign(classes.objects().begin(), classes.objects().end());
  e.scenes.assign(classes.scenes().begin(), classes.scenes().end());

  // The combination's training rows: this experiment's training frames, or the model source's.
  std::vector<GtRow> train;
  for (const holiscene::FrameUnaries& f : frames)
    if (f.split() == "train") HS_RETURN_IF_ERROR(GtRows(f, c, key.ItemKey(f.frame_id()), &train));
  e.combination_source = key.ToString();
  const std::vector<holiscene::FrameUnaries>* train_frames = &frames;
  std::vector<holiscene::FrameUnaries> lender_frames;
  const std::string& from = context.experiment->unary_models().model_from();
  if (train.empty() && !from.empty()) {
    HS_ASSIGN_OR_RETURN(std::unique_ptr<OtherExperiment> other,
                        LoadOtherExperiment(context, "unary_models.model_from", from));
    HS_ASSIGN_OR_RETURN(StageKey other_key, FeaturesStageKey(other->context));
    auto other_frames = ReadFeatureFrames(store, other_key);
    if (!other_frames.ok())
      return other_frames.status().WithContext(
          "unary_models.model_from: run hs-extract features on " + from + " first");
    for (const holiscene::FrameUnaries& f : *other_frames)
      if (f.split() == "train") HS_RETURN_IF_ERROR(GtRows(f, c, other_key.ItemKey(f.frame_id()), &train));
    e.combination_source = other_key.ToString();
    lender_frames = std::move(*other_frames);
    train_frames = &lender_frames;
  }
  {
    std::vector<std::vector<float>> seg, geo;
    std::vector<int> labels;
    for (const GtRow& r : train) seg.push_back(r.seg), geo.push_back(r.geo), labels.push_back(r.label);
    const ScoreCombination m = FitScoreCombination(seg, geo, labels, c);
    e.weight_segmentation = m.a;
    e.weight_geometry = m.b;
    e.bias = m.bias;
    e.combination_rows = static_cast<int>(labels.size());
    {
      // The baseline's threshold, on the same training frames' first train_k candidates.
      const int k = context.experiment->crf().learning().train_k();
      const double match_iou = context.experiment->features().match_iou();
      std::vector<int> truth, hypotheses;
      std::vector<double> probabilities;
      int64_t covered = 0, objects = 0;
      for (const holiscene::FrameUnaries& f : *train_frames) {
        if (f.split() != "train") continue;
        const int n = std::min(k, f.candidates_size());
        for (int i = 0; i < n; ++i) {
          const holiscene::CuboidUnaries& u = f.candidates(i);
          if (u.segmentation_size() != c + 1 || u.geometry_size() != c) continue;
          double p = 0;
          hypotheses.push_back(
              m.PredictWithProbability(u.segmentation().data() + 1, u.geometry().data(), &p) + 1);
          probabilities.push_back(p);
          truth.push_back(std::clamp(u.true_class(), 0, c));
        }
        int64_t frame_covered = 0, frame_objects = 0;
        CoveredTruth(f, k, match_iou, c, &frame_covered, &frame_objects);
        covered += frame_covered;
        objects += frame_objects;
      }
      const ThresholdChoice t = BestReleaseThreshold(
          truth, hypotheses, probabilities, objects > 0 ? double(covered) / objects : 0.0);
      e.baseline_threshold = t.threshold;
      e.baseline_threshold_f1 = t.figures.f1;
    }

    auto square = [&](int n) { return std::vector<std::vector<int>>(n, std::vector<int>(n, 0)); };
    e.confusion_segmentation = e.confusion_geometry = e.confusion_seg_geo = square(c);
    e.confusion_scene = square(s);
    e.class_count.assign(c, 0);
    e.per_class.assign(c, {});
    int64_t correct_pixels = 0;
    int correct_scene = 0;
    for (const holiscene::FrameUnaries& f : frames) {
      if (!InEvalSplit(e.split, f.split())) continue;
      ++e.frames;
      std::vector<GtRow> rows;
      HS_RETURN_IF_ERROR(GtRows(f, c, key.ItemKey(f.frame_id()), &rows));
      for (const GtRow& r : rows) {
        const int ps = Argmax(r.seg.data(), c), pg = Argmax(r.geo.data(), c);
        const int pc = m.Predict(r.seg.data(), r.geo.data());
        ++e.confusion_segmentation[r.label][ps];
        ++e.confusion_geometry[r.label][pg];
        ++e.confusion_seg_geo[r.label][pc];
        ++e.class_count[r.label];
        e.per_class[r.label].segmentation += ps == r.label;
        e.per_class[r.label].geometry += pg == r.label;
        e.per_class[r.label].seg_geo += pc == r.label;
        ++e.objects;
      }
      if (f.true_scene() >= 0 && f.true_scene() < s && f.scene_scores_size() == s) {
        const int predicted = Argmax(f.scene_scores().data(), s);
        ++e.confusion_scene[f.true_scene()][predicted];
        correct_scene += predicted == f.true_scene();
        ++e.scene_frames;
      }
      correct_pixels += f.correct_pixels();
      e.labelled_pixels += f.labelled_pixels();
    }
    for (int l = 0; l < c; ++l) {
      e.accuracy.segmentation += e.per_class[l].segmentation;
      e.accuracy.geometry += e.per_class[l].geometry;
      e.accuracy.seg_geo += e.per_class[l].seg_geo;
      if (e.class_count[l] > 0) {
        e.per_class[l].segmentation /= e.class_count[l];
        e.per_class[l].geometry /= e.class_count[l];
        e.per_class[l].seg_geo /= e.class_count[l];
      }
    }
    if (e.objects > 0) {
      e.accuracy.segmentation /= e.objects;
      e.accuracy.geometry /= e.objects;
      e.accuracy.seg_geo /= e.objects;
    }
    e.scene_accuracy = e.scene_frames > 0 ? static_cast<double>(correct_scene) / e.scene_frames : 0;
    e.superpixel_pixel_accuracy =
        e.labelled_pixels > 0 ? static_cast<double>(correct_pixels) / e.labelled_pixels : 0;
  }
  return e;
}

std::string ToJson(const UnaryEvaluation& e) {
  nlohmann::ordered_json per_class = nlohmann::ordered_json::object();
  for (size_t l = 0; l < e.classes.size(); ++l)
    per_class[e.classes[l]] = {{"count", e.class_count[l]},
                               {"segmentation", e.per_class[l].segmentation},
                               {"geometry", e.per_class[l].geometry},
                               {"seg_geo", e.per_class[l].seg_geo}};
  nlohmann::ordered_json j = {
      {"objects",
       {{"segmentation", e.accuracy.segmentation},
        {"geometry", e.accuracy.geometry},
        {"seg_geo", e.accuracy.seg_geo}}},
      {"scene", e.scene_accuracy},
      {"superpixel_pixel_accuracy", e.superpixel_pixel_accuracy},
      {"paper", {{"segmentation", 0.5446}, {"geometry", 0.4285}, {"seg_geo", 0.5902},
                 {"scene", 0.5520}}},
      {"split", e.split},
      {"frames", e.frames},
      {"num_objects", e.objects},
      {"scene_frames", e.scene_frames},
      {"labelled_pixels", e.labelled_pixels},
      {"combination",
       {{"weight_segmentation", e.weight_segmentation},
        {"weight_geometry", e.weight_geometry},
        {"bias", e.bias},
        {"rows", e.combination_rows},
        {"source", e.combination_source},
        {"baseline_threshold", std::isfinite(e.baseline_threshold)
                                   ? nlohmann::json(e.baseline_threshold)
                                   : nlohmann::json(nullptr)},
        {"baseline_threshold_train_f1", e.baseline_threshold_f1}}},
      {"per_class", per_class},
      {"classes", e.classes},
      {"scenes", e.scenes},
      {"confusion",
       {{"segmentation", e.confusion_segmentation},
        {"geometry", e.confusion_geometry},
        {"seg_geo", e.confusion_seg_geo},
        {"scene", e.confusion_scene}}},
  };
  return j.dump(2);
}

}  // namespace hs
