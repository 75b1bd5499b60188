// hs-eval detect / per-class / ap: the detection figures of the CRF's labels (stage crf-scores)
// on the eval split, for every "candidates" configuration and for a context-free baseline (the
// first K candidates labelled by the argmax over the object classes of hs-eval unaries' learned
// segmentation + geometry combination, scored by its softmax probability):
//   detect     per K, precision, recall and F1 by the authors' release computation (candidate
//              labels by 3D IoU >= features.match_iou; recall times the base recall at K), and
//              by the paper's text (one-to-one, IoU >= 0.5) (Table 2);
//              With them, per K and configuration, the release's precision-recall curve: the
//              threshold on each candidate's best-class score (the CRF's max-marginal margin of
//              its best class over background; the baseline's softmax probability) swept over
//              the scores, recall times the base recall (lib/eval/detection.h
//              ReleasePrecisionRecallCurve), beside each configuration's operating point (its
//              decision rule's figures, which lie on the curve when the rule is a threshold);
//   per-class  at K = 15 (or the nearest scored K), per class the test ground-truth count m, F1
//              by the release's per-class counts, and F1 * m / m_max (Table 3); and "overall",
//              Table 3's overall row: the F1 of every class's counts pooled (tp, fp and fn summed
//              over the classes), recall times the base recall at that K as in Table 2. (The
//              paper's overall row sits just under its Table 2 F1 at K = 15 in all five columns,
//              35.04 against 35.56 for all, as pooled counts with the base recall do: they differ
//              from Table 2's only in counting a positive labelled another class as that class's
//              false positive. Without the base recall it would sit far above.)
//   ap         average precision per class at 3D IoU 0.25 and 0.5 at the largest scored K: every
//              candidate is a hypothesis of its best object class by max-marginal (the baseline:
//              by the combination), ranked across frames by score (the class's max-marginal
//              minus the background's; the baseline: its softmax probability), whatever its MAP
//              label (lib/eval/detection.h); and the mean over classes with test ground truth.
// The labels (detect, per-class) follow each configuration's decision rule (CrfModel.decision:
// MAP labels, or a threshold on the max-marginal margin chosen on the validation frames); the
// MAP labels' figures are kept beside them.
// On synthetic data (eval.synth_truth set), one-to-one detection figures and AP also against the
// generator's true, whole (amodal) boxes of the same objects, beside the fitted truth the paper
// uses (evaluate.h AmodalBoxes).
// On SUN RGB-D data (dataset.source SUNRGBD), AP also over the 10 classes later work reports
// (bed, table, sofa, chair, toilet, desk, dresser, night_stand, bookshelf, bathtub; VoteNet's
// list): a ground-truth cuboid is of one of them when its raw label is that name; the
// hypotheses of each are those of the class the name maps to through gt_cuboids.class_map (so
// desk and table share the hypotheses of "table", dresser and night_stand those of "chest",
// bookshelf those of "shelf" under sunrgbd21: the map merges them, and a merged class's every
// hypothesis is scored against each name's truth). Names the map does not carry are left out.
// Per frame, the one-to-one figures of the fullest configuration ("all") at the per-class K
// (`frames`), for a report to pick its best and worst frames; and per class the interpolated
// precision-recall curves behind each AP.
// Thread-safety: reads the store in its own transactions.
#pragma once

#include <string>
#include <vector>

#include "lib/eval/detection.h"
#include "lib/pipeline/stage_context.h"

namespace hs {

struct DetectionEvaluation {
  std::string split;
  int frames = 0, objects = 0;
  std::vector<int> ks;
  std::vector<double> base_recall;              // per K
  // "baseline", the candidate configurations, then "baseline, threshold" (the baseline labelled
  // by UnaryEvaluation::baseline_threshold, chosen on the training frames).
  std::vector<std::string> configurations;
  // How each configuration labels a candidate an object: "argmax" (the baseline), "map" (its
  // MAP label) or "threshold" (its best class by max-marginal when the margin over background
  // is >= threshold; CrfModel.decision, chosen on the validation frames).
  struct Decision {
    std::string rule;
    double threshold = 0;
  };
  std::vector<Decision> decisions;              // [configuration]
  // By each configuration's decision, and by its MAP labels.
  std::vector<std::vector<PrecisionRecall>> release, one_to_one;  // [K][configuration]
  std::vector<std::vector<PrecisionRecall>> release_map, one_to_one_map;
  // The release's precision-recall curve of every configuration's best-class scores; the two
  // baselines share theirs.
  std::vector<std::vector<ReleaseCurve>> release_curves;  // [K][configuration]
  // Table 3.
  int per_class_k = 0;
  std::vector<std::string> classes;
  std::vector<int> class_count;                  // test ground truth per class
  std::vector<std::vector<PrecisionRecall>> per_class;  // [configuration][class]
  std::vector<PrecisionRecall> per_class_pooled;        // [configuration]: classes pooled
  // AP.
  int ap_k = 0;
  std::vector<AveragePrecision> ap_25, ap_50;    // [configuration]
  // Against the amodal boxes (synthetic data only; empty otherwise).
  bool amodal = false;
  int amodal_objects = 0;
  std::vector<std::vector<PrecisionRecall>> amodal_one_to_one;  // [K][configuration]
  std::vector<AveragePrecision> amodal_ap_25, amodal_ap_50;
  // SUN RGB-D's 10 classes (empty on other data).
  std::vector<std::string> sun10_classes;
  std::vector<AveragePrecision> sun10_ap_25, sun10_ap_50;  // [configuration]
  // Per eval frame, one-to-one figures of `frame_configuration` at per_class_k.
  struct FrameScore {
    std::string frame;
    PrecisionRecall figures;
  };
  std::string frame_configuration;
  std::vector<FrameScore> frame_scores;
};

StatusOr<DetectionEvaluation> EvaluateDetections(const StageContext& context);
std::string DetectJson(const DetectionEvaluation& e);
std::string PerClassJson(const DetectionEvaluation& e);
std::string ApJson(const DetectionEvaluation& e);

}  // namespace hs
