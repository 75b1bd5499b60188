#include "lib/eval/detection.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include <gtest/gtest.h>

namespace hs {
namespace {

Cuboid Box(double x, double size = 1.0) {
  Cuboid c;
  c.centre = {x, 0, 0.5};
  c.size = {size, size, size};
  return c;
}

// The threshold of the best release F1 among the scores, checked against every threshold tried
// by hand; the labels it implies give the same figures through ReleaseCounts.
TEST(Detection, BestReleaseThresholdIsTheBestOfEveryThreshold) {
  const std::vector<int> truth = {0, 2, 1, 0, 0, 3, 0, 1, 0, 0};
  const std::vector<int> hypothesis = {1, 2, 1, 2, 1, 1, 3, 1, 2, 1};
  const std::vector<double> score = {0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, -1.0};
  const double base = 0.5;
  const ThresholdChoice c = BestReleaseThreshold(truth, hypothesis, score, base);
  double best_f1 = 0;
  for (double t : score)
    best_f1 =
        std::max(best_f1, ReleaseCounts(truth, ApplyThreshold(hypothesis, score, t), base).f1);
  EXPECT_DOUBLE_EQ(c.figures.f1, best_f1);
  const PrecisionRecall again =
      ReleaseCounts(truth, ApplyThreshold(hypothesis, score, c.threshold), base);
  EXPECT_DOUBLE_EQ(again.f1, c.figures.f1);
  EXPECT_EQ(again.tp, c.figures.tp);
  EXPECT_EQ(again.fp, c.figures.fp);
  // Here: down to 0.7, tp 2 and fp 1 (F1 0.364); down to 0.2, tp 3 and fp 4 (precision 3/7,
  // recall 3/4 x 0.5: F1 0.400, the best).
  EXPECT_DOUBLE_EQ(c.threshold, 0.2);
  EXPECT_EQ(c.figures.tp, 3);
  EXPECT_EQ(c.figures.fp, 4);
  EXPECT_NEAR(c.figures.f1, 0.4, 1e-12);
  // Nothing worth labelling: +infinity, everything background.
  const ThresholdChoice none = BestReleaseThreshold({0, 0}, {1, 1}, {0.5, 0.1}, 1.0);
  EXPECT_TRUE(std::isinf(none.threshold));
  EXPECT_EQ(ApplyThreshold({1, 1}, {0.5, 0.1}, none.threshold), (std::vector<int>{0, 0}));
}

// The precision-recall curve: every point is what ReleaseCounts gives for the labels its
// threshold implies (1e-12); at BestReleaseThreshold's threshold it holds the chosen figures;
// thinned, it keeps the first and the last points and at most the points asked for.
TEST(Detection, ReleaseCurvePointsAreTheReleaseCountsOfTheirThresholds) {
  // 600 candidates of 4 classes + background, scores on a coarse grid (so that many tie).
  std::vector<int> truth, hypothesis;
  std::vector<double> score;
  uint32_t state = 12345;
  auto next = [&]() { return state = state * 1664525u + 1013904223u; };
  for (int i = 0; i < 600; ++i) {
    const int t = (next() >> 8) % 10 < 6 ? 0 : 1 + (next() >> 8) % 4;
    // Right class more often when the candidate is an object; scores higher for objects.
    const int h = t != 0 && (next() >> 8) % 3 != 0 ? t : 1 + (next() >> 8) % 4;
    truth.push_back(t);
    hypothesis.push_back(h);
    score.push_back(std::round(((next() >> 8) % 1000 / 1000.0 + (t != 0 ? 0.4 : 0.0)) * 50) / 50);
  }
  const double base = 0.6;
  const ReleaseCurve full = ReleasePrecisionRecallCurve(truth, hypothesis, score, base, 100000);
  ASSERT_GT(full.threshold.size(), 30u);
  ASSERT_LT(full.threshold.size(), 100u) << "the scores tie: one point per distinct score";
  for (size_t i = 0; i < full.threshold.size(); ++i) {
    const PrecisionRecall r =
        ReleaseCounts(truth, ApplyThreshold(hypothesis, score, full.threshold[i]), base);
    EXPECT_NEAR(full.precision[i], r.precision, 1e-12) << i;
    EXPECT_NEAR(full.recall[i], r.recall, 1e-12) << i;
    EXPECT_NEAR(full.f1[i], r.f1, 1e-12) << i;
    if (i > 0) {
      EXPECT_LT(full.threshold[i], full.threshold[i - 1]);
      EXPECT_GE(full.recall[i], full.recall[i - 1]);
    }
  }
  // Everything labelled at the last point.
  const PrecisionRecall all = ReleaseCounts(truth, hypothesis, base);
  EXPECT_NEAR(full.recall.back(), all.recall, 1e-12);
  EXPECT_NEAR(full.precision.back(), all.precision, 1e-12);
  // The chosen threshold is on the curve with the chosen figures, which ApplyThreshold's labels
  // give again.
  const ThresholdChoice best = BestReleaseThreshold(truth, hypothesis, score, base);
  const auto at = std::find(full.threshold.begin(), full.threshold.end(), best.threshold);
  ASSERT_NE(at, full.threshold.end());
  const size_t i = static_cast<size_t>(at - full.threshold.begin());
  const PrecisionRecall chosen =
      ReleaseCounts(truth, ApplyThreshold(hypothesis, score, best.threshold), base);
  EXPECT_NEAR(full.precision[i], chosen.precision, 1e-12);
  EXPECT_NEAR(full.recall[i], chosen.recall, 1e-12);
  EXPECT_NEAR(full.f1[i], best.figures.f1, 1e-12);
  EXPECT_NEAR(*std::max_element(full.f1.begin(), full.f1.end()), best.figures.f1, 1e-12);
  // Thinned to 10: the first and last kept, every point one of the full curve's.
  const ReleaseCurve thin = ReleasePrecisionRecallCurve(truth, hypothesis, score, base, 10);
  ASSERT_EQ(thin.threshold.size(), 10u);
  EXPECT_EQ(thin.threshold.front(), full.threshold.front());
  EXPECT_EQ(thin.threshold.back(), full.threshold.back());
  for (size_t j = 0; j < thin.threshold.size(); ++j) {
    const auto k = std::find(full.threshold.begin(), full.threshold.end(), thin.threshold[j]);
    ASSERT_NE(k, full.threshold.end()) << j;
    EXPECT_EQ(thin.recall[j], full.recall[k - full.threshold.begin()]) << j;
    EXPECT_EQ(thin.precision[j], full.precision[k - full.threshold.begin()]) << j;
  }
  // The default keeps at most ReleaseCurve::kPoints; no candidates, no curve.
  EXPECT_EQ(ReleasePrecisionRecallCurve(truth, hypothesis, score, base).threshold.size(),
            full.threshold.size());
  EXPECT_TRUE(ReleasePrecisionRecallCurve({}, {}, {}, base).threshold.empty());
}

TEST(Detection, ReleaseCountsAsTheAuthorsCountThem) {
  // true:      1  1  2  0  0  3
  // predicted: 1  2  0  0  1  3
  // tp = 2 (the first 1 and the 3), fn = 2 (1 -> 2, 2 -> 0), fp = 1 (0 -> 1).
  const std::vector<int> truth = {1, 1, 2, 0, 0, 3}, predicted = {1, 2, 0, 0, 1, 3};
  const PrecisionRecall r = ReleaseCounts(truth, predicted, 0.5);
  EXPECT_EQ(r.tp, 2);
  EXPECT_EQ(r.fn, 2);
  EXPECT_EQ(r.fp, 1);
  EXPECT_DOUBLE_EQ(r.precision, 2.0 / 3);
  EXPECT_DOUBLE_EQ(r.recall, 0.5 * 0.5);
  EXPECT_DOUBLE_EQ(r.f1, 2 * (2.0 / 3) * 0.25 / (2.0 / 3 + 0.25));
  // Class 1: tp 1, fn 1 (predicted 2), fp 1 (a background predicted 1).
  const PrecisionRecall c1 = ReleaseCountsOfClass(truth, predicted, 1);
  EXPECT_EQ(c1.tp, 1);
  EXPECT_EQ(c1.fn, 1);
  EXPECT_EQ(c1.fp, 1);
  EXPECT_DOUBLE_EQ(c1.recall, 0.5);
  // Class 2: never right: precision and F1 are 0, not NaN.
  const PrecisionRecall c2 = ReleaseCountsOfClass(truth, predicted, 2);
  EXPECT_EQ(c2.precision, 0.0);
  EXPECT_EQ(c2.f1, 0.0);
  // Pooled over the classes (Table 3's overall): the release's tp and fn, and its fp plus the
  // positive labelled another class (1 -> 2 is also a false positive of class 2).
  std::vector<PrecisionRecall> per_class;
  for (int l = 1; l <= 3; ++l) per_class.push_back(ReleaseCountsOfClass(truth, predicted, l));
  const PrecisionRecall pooled = PoolCounts(per_class, 0.5);
  EXPECT_EQ(pooled.tp, r.tp);
  EXPECT_EQ(pooled.fn, r.fn);
  EXPECT_EQ(pooled.fp, r.fp + 1);
  EXPECT_DOUBLE_EQ(pooled.precision, 2.0 / 4);
  EXPECT_DOUBLE_EQ(pooled.recall, r.recall);
  EXPECT_DOUBLE_EQ(pooled.f1, 2 * 0.5 * 0.25 / (0.5 + 0.25));
}

TEST(Detection, OneToOneMatchesEachTruthOnce) {
  // Two detections of the same object: the higher-scoring one matches, the other is a false
  // positive; a detection of the wrong class does not match.
  const std::vector<LabelledBox> truth = {{1, 0, Box(0)}, {2, 0, Box(5)}};
  const std::vector<LabelledBox> detections = {
      {1, 0.2, Box(0.05)}, {1, 0.9, Box(0.1)}, {1, 0.5, Box(5)}};
  const std::vector<int> m = MatchOneToOne(detections, truth, 0.5);
  EXPECT_EQ(m[1], 0);
  EXPECT_EQ(m[0], -1);
  EXPECT_EQ(m[2], -1);
  const PrecisionRecall r = OneToOne({detections}, {truth}, 0.5);
  EXPECT_DOUBLE_EQ(r.precision, 1.0 / 3);
  EXPECT_DOUBLE_EQ(r.recall, 0.5);
}

TEST(Detection, AveragePrecisionIntegratesTheInterpolatedCurve) {
  // One class, two frames, three truths. Ranked detections: TP, FP, TP, (truth 3 never found).
  // Precision 1, 1/2, 2/3 at recall 1/3, 1/3, 2/3: interpolated 1, 2/3, 2/3 -> AP = 1/3 * 1 +
  // 1/3 * 2/3 = 5/9.
  const std::vector<std::vector<LabelledBox>> truth = {{{1, 0, Box(0)}, {1, 0, Box(3)}},
                                                       {{1, 0, Box(0)}}};
  const std::vector<std::vector<LabelledBox>> detections = {
      {{1, 0.9, Box(0)}, {1, 0.8, Box(10)}}, {{1, 0.7, Box(0)}}};
  const AveragePrecision ap = AveragePrecisionPerClass(detections, truth, 2, 0.5);
  EXPECT_NEAR(ap.per_class[0], 5.0 / 9, 1e-12);
  EXPECT_TRUE(std::isnan(ap.per_class[1]));  // no truth of class 2
  EXPECT_EQ(ap.truth_count[0], 3);
  EXPECT_NEAR(ap.mean, 5.0 / 9, 1e-12);
  // A duplicate detection of an already matched truth is a false positive.
  const AveragePrecision dup =
      AveragePrecisionPerClass({{{1, 0.9, Box(0)}, {1, 0.8, Box(0)}}}, {{{1, 0, Box(0)}}}, 1, 0.5);
  EXPECT_NEAR(dup.per_class[0], 1.0, 1e-12);  // recall reaches 1 at precision 1 first
  // Perfect detections give AP 1; none give 0.
  EXPECT_NEAR(AveragePrecisionPerClass({{{1, 1, Box(0)}}}, {{{1, 0, Box(0)}}}, 1, 0.25).mean, 1.0, 1e-12);
  EXPECT_EQ(AveragePrecisionPerClass({{}}, {{{1, 0, Box(0)}}}, 1, 0.25).mean, 0.0);
}

TEST(Detection, AveragePrecisionKeepsItsCurve) {
  const AveragePrecision ap = AveragePrecisionPerClass(
      {{{1, 0.9, Box(0)}, {1, 0.8, Box(10)}}, {{1, 0.7, Box(0)}}},
      {{{1, 0, Box(0)}, {1, 0, Box(3)}}, {{1, 0, Box(0)}}}, 1, 0.5);
  // The recall steps: 1/3 at precision 1, 2/3 at (interpolated) 2/3.
  ASSERT_EQ(ap.curve_recall[0].size(), 2u);
  EXPECT_NEAR(ap.curve_recall[0][0], 1.0 / 3, 1e-12);
  EXPECT_NEAR(ap.curve_precision[0][0], 1.0, 1e-12);
  EXPECT_NEAR(ap.curve_recall[0][1], 2.0 / 3, 1e-12);
  EXPECT_NEAR(ap.curve_precision[0][1], 2.0 / 3, 1e-12);
}

TEST(Detection, RemapForApSharesAMergedClassAmongTheNamesMappedToIt) {
  // Detector class 1 ("table") stands for both "table" and "desk"; "lamp" has no detector class.
  const std::vector<std::string> names = {"table", "desk", "lamp"};
  const std::vector<int> mapped = {1, 1, 0};
  const std::vector<std::vector<LabelledBox>> truth = {{{1, 0, Box(0)}, {1, 0, Box(5)}, {2, 0, Box(9)}}};
  const std::vector<std::vector<std::string>> raw = {{"table", "desk", "lamp"}};
  const std::vector<std::vector<LabelledBox>> hypotheses = {{{1, 0.9, Box(0)}, {1, 0.5, Box(5)}, {2, 0.4, Box(9)}}};
  std::vector<std::vector<LabelledBox>> h10, t10;
  RemapForAp(hypotheses, truth, raw, names, mapped, &h10, &t10);
  ASSERT_EQ(t10[0].size(), 2u);  // the lamp is left out
  EXPECT_EQ(t10[0][0].label, 1);
  EXPECT_EQ(t10[0][1].label, 2);
  ASSERT_EQ(h10[0].size(), 4u);  // each "table" hypothesis once as table and once as desk
  const AveragePrecision ap = AveragePrecisionPerClass(h10, t10, 3, 0.5);
  // table: the 0.9 box is the table (TP), the 0.5 box a FP -> AP 1; desk: 0.9 FP then 0.5 TP ->
  // AP 1/2; lamp: no truth, out of the mean.
  EXPECT_NEAR(ap.per_class[0], 1.0, 1e-12);
  EXPECT_NEAR(ap.per_class[1], 0.5, 1e-12);
  EXPECT_TRUE(std::isnan(ap.per_class[2]));
  EXPECT_NEAR(ap.mean, 0.75, 1e-12);
}

}  // namespace
}  // namespace hs
