// Detection metrics of labelled cuboids (Lin et al. 2013, Tables 2 and 3; and AP as later work
// reports it), as pure functions over plain values.
//
// Release counts (the authors' release, ../shared/REFERENCE.md): every candidate carries its
// true label (the class of a ground-truth cuboid it overlaps with 3D IoU >= 0.5, else 0) and a
// predicted one. tp: non-background candidates predicted their class; fn: non-background
// candidates predicted wrong or background; fp: background candidates predicted a class.
// precision = tp / (tp + fp); recall = tp / (tp + fn) * base recall (the fraction of
// ground-truth objects the candidates cover at that K); F1 from those two; an empty ratio is 0.
// Per class the same counts restricted to the class (a candidate counts for class l when its true
// or its predicted label is l), recall not multiplied by base recall.
//
// One-to-one (the paper's text): within a frame, detections in decreasing score greedily take the
// unmatched ground-truth cuboid of their class with the highest 3D IoU above the threshold;
// recall = matched truth / all truth, precision = matched detections / all detections.
//
// Average precision per class: the detections of every frame ranked by score (ties keep input
// order), each matched one-to-one as above (a truth cuboid matched once; later detections of it
// are false positives), precision made non-increasing from the right and integrated over every
// recall step ("all-point interpolation", as VOC 2010+ and the SUN RGB-D / VoteNet evaluators
// do). Classes without ground truth are left out of the mean. Unlike those evaluators, no
// "difficult" truth is ignored here (the caller passes the evaluated cuboids only) and IoU is the
// gravity-aligned 3D IoU of lib/geometry/iou3d.h.
// Thread-safety: pure functions.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "lib/geometry/cuboid.h"

namespace hs {

struct PrecisionRecall {
  double precision = 0, recall = 0, f1 = 0;
  int64_t tp = 0, fp = 0, fn = 0;
};

double F1(double precision, double recall);

// Release counts over (true, predicted) label pairs, recall times `base_recall`.
PrecisionRecall ReleaseCounts(const std::vector<int>& true_labels,
                              const std::vector<int>& predicted, double base_recall);
// The same for one class (recall not multiplied).
PrecisionRecall ReleaseCountsOfClass(const std::vector<int>& true_labels,
                                     const std::vector<int>& predicted, int label);

// Counts summed (per-class counts pooled: Table 3's "overall"), precision, recall and F1 from
// the sums, recall times `base_recall`. Pooled per-class counts differ from ReleaseCounts' in one
// way: a positive labelled another class is a false positive of that class as well as a false
// negative of its own, so the pooled precision is at most the release's.
PrecisionRecall PoolCounts(const std::vector<PrecisionRecall>& counts, double base_recall);

// A decision by threshold: candidate i is labelled hypothesis_labels[i] (its best object class)
// when scores[i] >= threshold, else background. BestReleaseThreshold picks, among the scores
// themselves (and +infinity: label nothing), the threshold of the highest release F1 over the
// (true, hypothesis, score) triples, recall times `base_recall`; ties go to the higher
// threshold. ApplyThreshold gives the labels it implies.
struct ThresholdChoice {
  double threshold = INFINITY;
  PrecisionRecall figures;
};
ThresholdChoice BestReleaseThreshold(const std::vector<int>& true_labels,
                                     const std::vector<int>& hypothesis_labels,
                                     const std::vector<double>& scores, double base_recall);
std::vector<int> ApplyThreshold(const std::vector<int>& hypothesis_labels,
                                const std::vector<double>& scores, double threshold);

// The release figures of every threshold BestReleaseThreshold tries (each distinct score, in
// decreasing order: the candidates of that score and above labelled their hypothesis, the others
// background; +infinity, labelling nothing, left out), thinned evenly to at most `max_points`
// (the first and the last always kept). Point i is what
// ReleaseCounts(true_labels, ApplyThreshold(hypothesis_labels, scores, threshold[i]),
// base_recall) gives. Recall rises along it; precision need not fall.
struct ReleaseCurve {
  static constexpr int kPoints = 100;
  std::vector<double> threshold, precision, recall, f1;
};
ReleaseCurve ReleasePrecisionRecallCurve(const std::vector<int>& true_labels,
                                         const std::vector<int>& hypothesis_labels,
                                         const std::vector<double>& scores, double base_recall,
                                         int max_points = ReleaseCurve::kPoints);

struct LabelledBox {
  int label = 0;       // class, >= 1
  double score = 0;    // detections only
  Cuboid cuboid;
};

// The detections' matches in one frame: for each detection the index of the truth it took, or
// -1 (greedy by decreasing score, the highest IoU above `iou` of its class).
std::vector<int> MatchOneToOne(const std::vector<LabelledBox>& detections,
                               const std::vector<LabelledBox>& truth, double iou);

// One-to-one precision and recall over frames.
PrecisionRecall OneToOne(const std::vector<std::vector<LabelledBox>>& detections,
                         const std::vector<std::vector<LabelledBox>>& truth, double iou);

struct AveragePrecision {
  std::vector<double> per_class;  // index l - 1; NaN where the class has no ground truth
  std::vector<int> truth_count;   // ground-truth cuboids per class
  double mean = 0;                // over classes with ground truth
  // Per class, the interpolated precision-recall curve: the points where recall steps (a true
  // positive), thinned evenly to at most kCurvePoints; empty where the class has no ground truth.
  static constexpr int kCurvePoints = 100;
  std::vector<std::vector<double>> curve_recall, curve_precision;
};
AveragePrecision AveragePrecisionPerClass(const std::vector<std::vector<LabelledBox>>& detections,
                                          const std::vector<std::vector<LabelledBox>>& truth,
                                          int classes, double iou);

// The hypotheses and truth of every frame relabelled onto another class list `names` (AP over
// SUN RGB-D's 10 classes from the detector's 21): truth box t of frame f becomes class n + 1
// when truth_names[f][t] == names[n]; a hypothesis of class l becomes one of every new class n
// with mapped[n] == l (several names may share a detector class: each gets its hypotheses);
// names with mapped[n] == 0 get neither.
void RemapForAp(const std::vector<std::vector<LabelledBox>>& hypotheses,
                const std::vector<std::vector<LabelledBox>>& truth,
                const std::vector<std::vector<std::string>>& truth_names,
                const std::vector<std::string>& names, const std::vector<int>& mapped,
                std::vector<std::vector<LabelledBox>>* new_hypotheses,
                std::vector<std::vector<LabelledBox>>* new_truth);

}  // namespace hs
