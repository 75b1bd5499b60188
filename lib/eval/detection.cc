#include "lib/eval/detection.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "lib/geometry/iou3d.h"

namespace hs {
namespace {

double Ratio(int64_t a, int64_t b) { return b > 0 ? double(a) / b : 0.0; }

PrecisionRecall Finish(int64_t tp, int64_t fp, int64_t fn, double recall_scale) {
  PrecisionRecall r;
  r.tp = tp;
  r.fp = fp;
  r.fn = fn;
  r.precision = Ratio(tp, tp + fp);
  r.recall = Ratio(tp, tp + fn) * recall_scale;
  r.f1 = F1(r.precision, r.recall);
  return r;
}

// Detection order: decreasing score, ties by input order.
std::vector<int> ByScore(const std::vector<LabelledBox>& d) {
  std::vector<int> order(d.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return d[a].score > d[b].score; });
  return order;
}

// The release figures after lowering the threshold to each distinct score in turn (see
// BestReleaseThreshold), with that score.
struct SweepPoint {
  double threshold;
  PrecisionRecall figures;
};
std::vector<SweepPoint> SweepThresholds(const std::vector<int>& true_labels,
                                        const std::vector<int>& hypothesis_labels,
                                        const std::vector<double>& scores, double base_recall) {
  const size_t n = std::min({true_labels.size(), hypothesis_labels.size(), scores.size()});
  int64_t positives = 0;
  for (size_t i = 0; i < n; ++i) positives += true_labels[i] != 0;
  // Lowering the threshold past a candidate's score labels it: a true positive when its
  // hypothesis is its class, a false positive when it is background, no change otherwise (a
  // positive labelled the wrong class stays a false negative, as in ReleaseCounts).
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return scores[a] > scores[b]; });
  std::vector<SweepPoint> points;
  int64_t tp = 0, fp = 0;
  for (size_t r = 0; r < n; ++r) {
    const size_t i = order[r];
    if (true_labels[i] == 0) {
      ++fp;
    } else if (hypothesis_labels[i] == true_labels[i]) {
      ++tp;
    }
    // Candidates of equal score are labelled together.
    if (r + 1 < n && scores[order[r + 1]] == scores[i]) continue;
    points.push_back({scores[i], Finish(tp, fp, positives - tp, base_recall)});
  }
  return points;
}

}  // namespace

double F1(double precision, double recall) {
  return precision + recall > 0 ? 2 * precision * recall / (precision + recall) : 0.0;
}

PrecisionRecall ReleaseCounts(const std::vector<int>& true_labels,
                              const std::vector<int>& predicted, double base_recall) {
  int64_t tp = 0, fp = 0, fn = 0;
  for (size_t i = 0; i < true_labels.size() && i < predicted.size(); ++i) {
    if (true_labels[i] != 0) {
      (predicted[i] == true_labels[i] ? tp : fn) += 1;
    } else if (predicted[i] != 0) {
      ++fp;
    }
  }
  return Finish(tp, fp, fn, base_recall);
}

ThresholdChoice BestReleaseThreshold(const std::vector<int>& true_labels,
                                     const std::vector<int>& hypothesis_labels,
                                     const std::vector<double>& scores, double base_recall) {
  const size_t n = std::min({true_labels.size(), hypothesis_labels.size(), scores.size()});
  int64_t positives = 0;
  for (size_t i = 0; i < n; ++i) positives += true_labels[i] != 0;
  ThresholdChoice best;
  best.figures = Finish(0, 0, positives, base_recall);
  for (const SweepPoint& p : SweepThresholds(true_labels, hypothesis_labels, scores, base_recall))
    if (p.figures.f1 > best.figures.f1) {
      best.figures = p.figures;
      best.threshold = p.threshold;
    }
  return best;
}

ReleaseCurve ReleasePrecisionRecallCurve(const std::vector<int>& true_labels,
                                         const std::vector<int>& hypothesis_labels,
                                         const std::vector<double>& scores, double base_recall,
                                         int max_points) {
  const std::vector<SweepPoint> points =
      SweepThresholds(true_labels, hypothesis_labels, scores, base_recall);
  ReleaseCurve curve;
  const size_t n = points.size(), keep = std::min<size_t>(n, std::max(max_points, 2));
  for (size_t j = 0; j < keep; ++j) {
    const SweepPoint& p = points[keep == 1 ? n - 1 : j * (n - 1) / (keep - 1)];
    curve.threshold.push_back(p.threshold);
    curve.precision.push_back(p.figures.precision);
    curve.recall.push_back(p.figures.recall);
    curve.f1.push_back(p.figures.f1);
  }
  return curve;
}

PrecisionRecall PoolCounts(const std::vector<PrecisionRecall>& counts, double base_recall) {
  int64_t tp = 0, fp = 0, fn = 0;
  for (const PrecisionRecall& c : counts) {
    tp += c.tp;
    fp += c.fp;
    fn += c.fn;
  }
  return Finish(tp, fp, fn, base_recall);
}

std::vector<int> ApplyThreshold(const std::vector<int>& hypothesis_labels,
                                const std::vector<double>& scores, double threshold) {
  std::vector<int> labels(hypothesis_labels.size(), 0);
  for (size_t i = 0; i < labels.size() && i < scores.size(); ++i)
    if (scores[i] >= threshold) labels[i] = hypothesis_labels[i];
  return labels;
}

PrecisionRecall ReleaseCountsOfClass(const std::vector<int>& true_labels,
                                     const std::vector<int>& predicted, int label) {
  int64_t tp = 0, fp = 0, fn = 0;
  for (size_t i = 0; i < true_labels.size() && i < predicted.size(); ++i) {
    if (true_labels[i] == label) {
      (predicted[i] == label ? tp : fn) += 1;
    } else if (predicted[i] == label) {
      ++fp;
    }
  }
  return Finish(tp, fp, fn, 1.0);
}

std::vector<int> MatchOneToOne(const std::vector<LabelledBox>& detections,
                               const std::vector<LabelledBox>& truth, double iou) {
  std::vector<int> match(detections.size(), -1);
  std::vector<bool> taken(truth.size(), false);
  for (int d : ByScore(detections)) {
    int best = -1;
    double best_iou = -1;
    for (size_t t = 0; t < truth.size(); ++t) {
      if (taken[t] || truth[t].label != detections[d].label) continue;
      const double v = IoU3d(detections[d].cuboid, truth[t].cuboid);
      if (v >= iou && v > best_iou) {
        best = static_cast<int>(t);
        best_iou = v;
      }
    }
    if (best >= 0) {
      taken[best] = true;
      match[d] = best;
    }
  }
  return match;
}

PrecisionRecall OneToOne(const std::vector<std::vector<LabelledBox>>& detections,
                         const std::vector<std::vector<LabelledBox>>& truth, double iou) {
  int64_t matched = 0, all_detections = 0, all_truth = 0;
  for (size_t f = 0; f < detections.size() && f < truth.size(); ++f) {
    const std::vector<int> m = MatchOneToOne(detections[f], truth[f], iou);
    matched += std::count_if(m.begin(), m.end(), [](int t) { return t >= 0; });
    all_detections += static_cast<int64_t>(detections[f].size());
    all_truth += static_cast<int64_t>(truth[f].size());
  }
  PrecisionRecall r;
  r.tp = matched;
  r.fp = all_detections - matched;
  r.fn = all_truth - matched;
  r.precision = Ratio(matched, all_detections);
  r.recall = Ratio(matched, all_truth);
  r.f1 = F1(r.precision, r.recall);
  return r;
}

AveragePrecision AveragePrecisionPerClass(const std::vector<std::vector<LabelledBox>>& detections,
                                          const std::vector<std::vector<LabelledBox>>& truth,
                                          int classes, double iou) {
  AveragePrecision ap;
  ap.per_class.assign(classes, NAN);
  ap.truth_count.assign(classes, 0);
  ap.curve_recall.assign(classes, {});
  ap.curve_precision.assign(classes, {});
  for (const auto& frame : truth)
    for (const LabelledBox& t : frame)
      if (t.label >= 1 && t.label <= classes) ++ap.truth_count[t.label - 1];
  for (int l = 1; l <= classes; ++l) {
    if (ap.truth_count[l - 1] == 0) continue;
    // Every detection of class l, across frames, by decreasing score (ties: frame, then order).
    struct Ranked {
      double score;
      size_t frame;
      int index;
    };
    std::vector<Ranked> ranked;
    for (size_t f = 0; f < detections.size(); ++f)
      for (size_t d = 0; d < detections[f].size(); ++d)
        if (detections[f][d].label == l) ranked.push_back({detections[f][d].score, f, int(d)});
    std::stable_sort(ranked.begin(), ranked.end(),
                     [](const Ranked& a, const Ranked& b) { return a.score > b.score; });
    std::vector<std::vector<bool>> taken(truth.size());
    for (size_t f = 0; f < truth.size(); ++f) taken[f].assign(truth[f].size(), false);
    std::vector<double> precision, recall;
    int64_t tp = 0, fp = 0;
    for (const Ranked& r : ranked) {
      int best = -1;
      double best_iou = -1;
      if (r.frame < truth.size()) {
        const std::vector<LabelledBox>& frame_truth = truth[r.frame];
        for (size_t t = 0; t < frame_truth.size(); ++t) {
          if (frame_truth[t].label != l) continue;
          const double v = IoU3d(detections[r.frame][r.index].cuboid, frame_truth[t].cuboid);
          if (v > best_iou) {
            best_iou = v;
            best = static_cast<int>(t);
          }
        }
      }
      // As the VOC / SUN RGB-D evaluators: the detection's best-overlapping truth of its class;
      // a true positive when that overlap reaches the threshold and the truth is still free.
      if (best >= 0 && best_iou >= iou && !taken[r.frame][best]) {
        taken[r.frame][best] = true;
        ++tp;
      } else {
        ++fp;
      }
      precision.push_back(double(tp) / (tp + fp));
      recall.push_back(double(tp) / ap.truth_count[l - 1]);
    }
    double area = 0, previous_recall = 0;
    for (int i = static_cast<int>(precision.size()) - 2; i >= 0; --i)
      precision[i] = std::max(precision[i], precision[i + 1]);
    for (size_t i = 0; i < precision.size(); ++i) {
      area += (recall[i] - previous_recall) * precision[i];
      previous_recall = recall[i];
    }
    ap.per_class[l - 1] = area;
    std::vector<size_t> steps;  // where recall steps
    for (size_t i = 0; i < recall.size(); ++i)
      if (i == 0 ? recall[i] > 0 : recall[i] > recall[i - 1]) steps.push_back(i);
    const size_t n = steps.size(), keep = std::min<size_t>(n, AveragePrecision::kCurvePoints);
    for (size_t j = 0; j < keep; ++j) {
      const size_t i = steps[keep == 1 ? n - 1 : j * (n - 1) / (keep - 1)];
      ap.curve_recall[l - 1].push_back(recall[i]);
      ap.curve_precision[l - 1].push_back(precision[i]);
    }
  }
  double sum = 0;
  int n = 0;
  for (int l = 0; l < classes; ++l)
    if (ap.truth_count[l] > 0) {
      sum += ap.per_class[l];
      ++n;
    }
  ap.mean = n > 0 ? sum / n : 0.0;
  return ap;
}

void RemapForAp(const std::vector<std::vector<LabelledBox>>& hypotheses,
                const std::vector<std::vector<LabelledBox>>& truth,
                const std::vector<std::vector<std::string>>& truth_names,
                const std::vector<std::string>& names, const std::vector<int>& mapped,
                std::vector<std::vector<LabelledBox>>* new_hypotheses,
                std::vector<std::vector<LabelledBox>>* new_truth) {
  new_hypotheses->assign(hypotheses.size(), {});
  new_truth->assign(truth.size(), {});
  for (size_t f = 0; f < truth.size(); ++f)
    for (size_t t = 0; t < truth[f].size(); ++t)
      for (size_t n = 0; n < names.size() && n < mapped.size(); ++n)
        if (mapped[n] > 0 && f < truth_names.size() && t < truth_names[f].size() &&
            truth_names[f][t] == names[n])
          (*new_truth)[f].push_back({int(n) + 1, 0, truth[f][t].cuboid});
  for (size_t f = 0; f < hypotheses.size(); ++f)
    for (const LabelledBox& h : hypotheses[f])
      for (size_t n = 0; n < names.size() && n < mapped.size(); ++n)
        if (mapped[n] > 0 && h.label == mapped[n])
          (*new_hypotheses)[f].push_back({int(n) + 1, h.score, h.cuboid});
}

}  // namespace hs
