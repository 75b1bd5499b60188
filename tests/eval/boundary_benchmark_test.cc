// Tests of the BSDS boundary benchmark (lib/eval/boundary_benchmark.h): matching counts on
// hand-made maps, the sweep against a fresh matching at every threshold, PR scores, thinning,
// the ground-truth makers and argument checks. Images are small and built in code; the default
// tolerance on 100x100 images is 1.06 px. Single-threaded.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "lib/eval/boundary_benchmark.h"

namespace hs {
namespace {

// 100x100 images: the default tolerance is 0.0075 * 141.42 = 1.06 px.
constexpr int kSide = 100;

cv::Mat Blank() { return cv::Mat::zeros(kSide, kSide, CV_8UC1); }

void HorizontalLine(cv::Mat& mask, int y, int x0, int x1) {
  for (int x = x0; x <= x1; ++x) mask.at<uint8_t>(y, x) = 255;
}

cv::Mat Soft(const cv::Mat& mask, float value) {
  cv::Mat soft = cv::Mat::zeros(mask.size(), CV_32FC1);
  soft.setTo(value, mask);
  return soft;
}

BoundaryCounts Count(const cv::Mat& prediction, const cv::Mat& truth,
                     const cv::Mat& evaluated = cv::Mat(),
                     const BoundaryBenchmarkOptions& options = {}) {
  BoundaryCounts counts;
  const Status status = counts.Accumulate(prediction, truth, evaluated, options);
  EXPECT_TRUE(status.ok()) << status.ToString();
  return counts;
}

// Lines that thinning leaves as they are: horizontal, vertical and 8-connected diagonal
// strokes, apart from each other by more than the tolerance.
cv::Mat StableTruth() {
  cv::Mat truth = Blank();
  HorizontalLine(truth, 20, 10, 89);
  for (int y = 30; y <= 90; ++y) truth.at<uint8_t>(y, 15) = 255;
  for (int i = 0; i < 50; ++i) truth.at<uint8_t>(35 + i, 30 + i) = 255;
  return truth;
}

TEST(BoundaryBenchmarkTest, ThresholdsAreBsdsLinspace) {
  const std::vector<double> t = BoundaryThresholds(99);
  ASSERT_EQ(t.size(), 99u);
  EXPECT_DOUBLE_EQ(t.front(), 0.01);
  EXPECT_DOUBLE_EQ(t[49], 0.5);
  EXPECT_DOUBLE_EQ(t.back(), 0.99);
  EXPECT_EQ(BoundaryThresholds(1), std::vector<double>{0.5});
}

TEST(BoundaryBenchmarkTest, PredictionEqualToTruthIsPerfectBelowItsValue) {
  const cv::Mat truth = StableTruth();
  const int64_t n = cv::countNonZero(truth);
  const BoundaryCounts counts = Count(Soft(truth, 0.8f), truth);
  ASSERT_EQ(counts.thresholds.size(), 99u);
  for (size_t k = 0; k < 99; ++k) {
    EXPECT_EQ(counts.truth_pixels[k], n);
    if (counts.thresholds[k] <= 0.8 + 1e-12) {
      EXPECT_EQ(counts.matched_truth[k], n) << "threshold " << counts.thresholds[k];
      EXPECT_EQ(counts.predicted_pixels[k], n);
      EXPECT_EQ(counts.matched_predicted[k], n);
    } else {
      EXPECT_EQ(counts.matched_truth[k], 0);
      EXPECT_EQ(counts.predicted_pixels[k], 0);
    }
  }
  const BoundaryScores scores = ScoreBoundaries(counts);
  for (size_t k = 0; k < 80; ++k) {
    EXPECT_DOUBLE_EQ(scores.precision[k], 1.0);
    EXPECT_DOUBLE_EQ(scores.recall[k], 1.0);
    EXPECT_DOUBLE_EQ(scores.f[k], 1.0);
  }
  // Nothing predicted: P = 1 by convention, R = 0.
  EXPECT_DOUBLE_EQ(scores.precision[80], 1.0);
  EXPECT_DOUBLE_EQ(scores.recall[80], 0.0);
  EXPECT_DOUBLE_EQ(scores.ods_f, 1.0);
  EXPECT_DOUBLE_EQ(scores.ois_f, 1.0);
  EXPECT_NEAR(scores.ap, 1.0, 1e-12);
}

TEST(BoundaryBenchmarkTest, OnePixelShiftMatchesTwoPixelShiftDoesNot) {
  cv::Mat truth = Blank();
  HorizontalLine(truth, 40, 10, 89);
  for (int shift : {1, 2}) {
    cv::Mat predicted = Blank();
    HorizontalLine(predicted, 40 + shift, 10, 89);
    const BoundaryCounts counts = Count(Soft(predicted, 1.0f), truth);
    const int64_t expected = shift == 1 ? 80 : 0;
    for (size_t k = 0; k < counts.thresholds.size(); ++k) {
      EXPECT_EQ(counts.matched_truth[k], expected) << "shift " << shift;
      EXPECT_EQ(counts.matched_predicted[k], expected) << "shift " << shift;
      EXPECT_EQ(counts.predicted_pixels[k], 80);
      EXPECT_EQ(counts.truth_pixels[k], 80);
    }
  }
  // Shifted by (1, 1): each pixel but the last has a truth pixel straight above it, 1 px away;
  // the last one's nearest is sqrt(2) = 1.41 px away, beyond 1.06 px.
  cv::Mat diagonal = Blank();
  HorizontalLine(diagonal, 41, 11, 90);
  EXPECT_EQ(Count(Soft(diagonal, 1.0f), truth).matched_truth[0], 79);
}

TEST(BoundaryBenchmarkTest, HandMadeCaseGivesExactCounts) {
  cv::Mat truth = Blank();
  HorizontalLine(truth, 50, 10, 19);  // 10 truth pixels
  cv::Mat predicted = Blank();
  HorizontalLine(predicted, 51, 10, 14);  // 5 within 1 px of the truth
  predicted.at<uint8_t>(80, 30) = 255;     // 3 far away
  predicted.at<uint8_t>(80, 40) = 255;
  predicted.at<uint8_t>(80, 50) = 255;
  const BoundaryCounts counts = Count(Soft(predicted, 1.0f), truth);
  for (size_t k = 0; k < counts.thresholds.size(); ++k) {
    EXPECT_EQ(counts.matched_truth[k], 5);
    EXPECT_EQ(counts.truth_pixels[k], 10);
    EXPECT_EQ(counts.matched_predicted[k], 5);
    EXPECT_EQ(counts.predicted_pixels[k], 8);
  }
  const BoundaryScores scores = ScoreBoundaries(counts);
  EXPECT_DOUBLE_EQ(scores.precision[0], 5.0 / 8.0);
  EXPECT_DOUBLE_EQ(scores.recall[0], 0.5);

  const StatusOr<PixelCorrespondence> match = CorrespondBoundaryPixels(predicted, truth, 1.0);
  ASSERT_TRUE(match.ok()) << match.status().ToString();
  EXPECT_EQ(match->num_matched, 5);
  EXPECT_EQ(cv::countNonZero(match->matched_predicted), 5);
  EXPECT_EQ(cv::countNonZero(match->matched_truth), 5);
  EXPECT_EQ(match->matched_predicted.at<uint8_t>(80, 30), 0);
  EXPECT_EQ(match->matched_truth.at<uint8_t>(50, 19), 0);
}

TEST(BoundaryBenchmarkTest, MatchingBeatsTheGreedyNearestChoice) {
  // Greedy nearest-first pairs p(1,1) with B(1,0) and leaves q(2,1) alone; the maximum
  // matching is p-A, q-B.
  cv::Mat truth = cv::Mat::zeros(4, 4, CV_8UC1);
  cv::Mat predicted = cv::Mat::zeros(4, 4, CV_8UC1);
  truth.at<uint8_t>(0, 0) = 255;
  truth.at<uint8_t>(0, 1) = 255;
  predicted.at<uint8_t>(1, 1) = 255;
  predicted.at<uint8_t>(1, 2) = 255;
  const StatusOr<PixelCorrespondence> match = CorrespondBoundaryPixels(predicted, truth, 1.5);
  ASSERT_TRUE(match.ok());
  EXPECT_EQ(match->num_matched, 2);
}

// Kuhn's augmenting-path algorithm on the explicit pair list: the reference maximum matching.
int64_t BruteForceMatching(const cv::Mat& predicted, const cv::Mat& truth, double max_dist) {
  std::vector<cv::Point> p, t;
  for (int y = 0; y < predicted.rows; ++y) {
    for (int x = 0; x < predicted.cols; ++x) {
      if (predicted.at<uint8_t>(y, x)) p.emplace_back(x, y);
      if (truth.at<uint8_t>(y, x)) t.emplace_back(x, y);
    }
  }
  std::vector<std::vector<int>> adjacent(p.size());
  for (size_t i = 0; i < p.size(); ++i) {
    for (size_t j = 0; j < t.size(); ++j) {
      const double dx = p[i].x - t[j].x;
      const double dy = p[i].y - t[j].y;
      if (dx * dx + dy * dy <= max_dist * max_dist + 1e-9) adjacent[i].push_back(int(j));
    }
  }
  std::vector<int> owner(t.size(), -1);
  int64_t matched = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    std::vector<char> seen(t.size(), 0);
    std::function<bool(int)> try_vertex = [&](int u) {
      for (int j : adjacent[u]) {
        if (seen[j]) continue;
        seen[j] = 1;
        if (owner[j] < 0 || try_vertex(owner[j])) {
          owner[j] = u;
          return true;
        }
      }
      return false;
    };
    if (try_vertex(int(i))) ++matched;
  }
  return matched;
}

TEST(BoundaryBenchmarkTest, MatchingIsMaximumOnRandomSets) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int trial = 0; trial < 40; ++trial) {
    const double density_p = 0.05 + 0.3 * unit(rng);
    const double density_t = 0.05 + 0.3 * unit(rng);
    const double max_dist = 0.5 + 2.5 * unit(rng);
    cv::Mat predicted = cv::Mat::zeros(14, 17, CV_8UC1);
    cv::Mat truth = cv::Mat::zeros(14, 17, CV_8UC1);
    for (int y = 0; y < 14; ++y) {
      for (int x = 0; x < 17; ++x) {
        if (unit(rng) < density_p) predicted.at<uint8_t>(y, x) = 1;
        if (unit(rng) < density_t) truth.at<uint8_t>(y, x) = 1;
      }
    }
    const StatusOr<PixelCorrespondence> match =
        CorrespondBoundaryPixels(predicted, truth, max_dist);
    ASSERT_TRUE(match.ok());
    EXPECT_EQ(match->num_matched, BruteForceMatching(predicted, truth, max_dist))
        << "trial " << trial;
    // The masks describe a valid matching: same sizes, subsets of the inputs.
    EXPECT_EQ(cv::countNonZero(match->matched_predicted), match->num_matched);
    EXPECT_EQ(cv::countNonZero(match->matched_truth), match->num_matched);
    EXPECT_EQ(cv::countNonZero(match->matched_predicted & (predicted == 0)), 0);
    EXPECT_EQ(cv::countNonZero(match->matched_truth & (truth == 0)), 0);
  }
}

// The sweep carries one matching from threshold to threshold; each threshold's counts must
// equal a fresh maximum matching of that threshold's thinned, masked map.
TEST(BoundaryBenchmarkTest, SweepCountsEqualFreshMatchingAtEveryThreshold) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  for (int trial = 0; trial < 6; ++trial) {
    const int rows = 48, cols = 64;
    // Blobby soft maps (smoothed noise), so that thinning changes the sets a lot between
    // thresholds and pixels both enter and leave.
    cv::Mat noise(rows, cols, CV_32FC1);
    for (int y = 0; y < rows; ++y) {
      for (int x = 0; x < cols; ++x) noise.at<float>(y, x) = unit(rng);
    }
    cv::Mat prediction = cv::Mat::zeros(rows, cols, CV_32FC1);
    for (int y = 1; y < rows - 1; ++y) {
      for (int x = 1; x < cols - 1; ++x) {
        prediction.at<float>(y, x) = cv::mean(noise(cv::Rect(x - 1, y - 1, 3, 3)))[0];
      }
    }
    // Trials 4 and 5 add a second truth map (BSDS's several annotators).
    std::vector<cv::Mat> truths(trial >= 4 ? 2 : 1);
    for (cv::Mat& truth : truths) truth = cv::Mat::zeros(rows, cols, CV_8UC1);
    cv::Mat evaluated = cv::Mat::zeros(rows, cols, CV_8UC1);
    for (int y = 0; y < rows; ++y) {
      for (int x = 0; x < cols; ++x) {
        for (cv::Mat& truth : truths) {
          if (unit(rng) < 0.15f) truth.at<uint8_t>(y, x) = 255;
        }
        evaluated.at<uint8_t>(y, x) = (trial % 2 == 0 || x < 40) ? 255 : 0;
      }
    }
    BoundaryBenchmarkOptions options;
    options.max_dist = 0.01 + 0.005 * trial;  // 0.8 .. 2.8 px
    options.thin = trial != 3;
    BoundaryCounts counts;
    ASSERT_TRUE(counts.Accumulate(prediction, truths, evaluated, options).ok());
    const double tolerance = options.max_dist * std::sqrt(double(rows * rows + cols * cols));
    for (size_t k = 0; k < counts.thresholds.size(); ++k) {
      const cv::Mat above = prediction >= float(counts.thresholds[k]);
      cv::Mat predicted = above;
      if (options.thin) {
        StatusOr<cv::Mat> thinned = ThinBoundaries(above);
        ASSERT_TRUE(thinned.ok());
        predicted = *thinned;
      }
      predicted &= evaluated;
      ASSERT_EQ(counts.predicted_pixels[k], cv::countNonZero(predicted)) << trial << " " << k;
      int64_t matched_sum = 0, matched_max = 0;
      for (const cv::Mat& truth : truths) {
        const StatusOr<PixelCorrespondence> fresh =
            CorrespondBoundaryPixels(predicted, truth, tolerance);
        ASSERT_TRUE(fresh.ok());
        matched_sum += fresh->num_matched;
        matched_max = std::max(matched_max, fresh->num_matched);
      }
      ASSERT_EQ(counts.matched_truth[k], matched_sum) << trial << " " << k;
      if (truths.size() == 1) {
        ASSERT_EQ(counts.matched_predicted[k], matched_sum) << trial << " " << k;
      } else {
        // Which pixels a maximum matching uses is not unique, so the union is only bounded.
        ASSERT_GE(counts.matched_predicted[k], matched_max) << trial << " " << k;
        ASSERT_LE(counts.matched_predicted[k], std::min(matched_sum, counts.predicted_pixels[k]));
      }
    }
  }
}

TEST(BoundaryBenchmarkTest, OdsPicksTheThresholdBetweenTwoLevels) {
  cv::Mat truth = Blank();
  HorizontalLine(truth, 20, 10, 89);
  cv::Mat wrong = Blank();
  HorizontalLine(wrong, 60, 10, 89);
  const cv::Mat prediction = Soft(truth, 0.75f) + Soft(wrong, 0.25f);
  const BoundaryCounts counts = Count(prediction, truth);
  for (bool interpolate : {true, false}) {
    BoundaryScoreOptions score_options;
    score_options.interpolate = interpolate;
    const BoundaryScores scores = ScoreBoundaries(counts, score_options);
    EXPECT_DOUBLE_EQ(scores.precision[24], 0.5);  // t = 0.25: both lines
    EXPECT_DOUBLE_EQ(scores.precision[25], 1.0);  // t = 0.26: the right one only
    EXPECT_DOUBLE_EQ(scores.recall[74], 1.0);     // t = 0.75
    EXPECT_DOUBLE_EQ(scores.recall[75], 0.0);     // t = 0.76
    EXPECT_DOUBLE_EQ(scores.ods_f, 1.0);
    EXPECT_NEAR(scores.ods_threshold, 0.26, 1e-12);
    EXPECT_DOUBLE_EQ(scores.ods_precision, 1.0);
    EXPECT_DOUBLE_EQ(scores.ods_recall, 1.0);
    EXPECT_DOUBLE_EQ(scores.ois_f, 1.0);
  }
}

TEST(BoundaryBenchmarkTest, AveragePrecisionOfAThreeLevelMap) {
  // Truth line A at 0.75, truth line B at 0.25, a false line C at 0.5 (80 px each):
  //   t <= 0.25: R = 1, P = 2/3;  0.26..0.50: R = 0.5, P = 0.5;  0.51..0.75: R = 0.5, P = 1;
  //   t > 0.75: nothing predicted.
  cv::Mat a = Blank(), b = Blank(), c = Blank();
  HorizontalLine(a, 20, 10, 89);
  HorizontalLine(b, 50, 10, 89);
  HorizontalLine(c, 80, 10, 89);
  const cv::Mat truth = a | b;
  const cv::Mat prediction = Soft(a, 0.75f) + Soft(b, 0.25f) + Soft(c, 0.5f);
  const BoundaryScores scores = ScoreBoundaries(Count(prediction, truth));
  // Envelope: 1 up to recall 0.5, 2/3 beyond.
  EXPECT_NEAR(scores.ap, 0.5 + 0.5 * 2.0 / 3.0, 1e-12);
  // BSDS: P(R) through (0, 0), (0.5, 0.5), (1, 2/3), sampled at 0:0.01:1, summed, * 0.01.
  EXPECT_NEAR(scores.ap_bsds, 0.42, 1e-12);
  EXPECT_NEAR(scores.ods_f, 0.8, 1e-12);  // at t = 0.25: 2 * (2/3) / (5/3)
}

TEST(BoundaryBenchmarkTest, EmptyMapScoresZero) {
  const BoundaryScores scores =
      ScoreBoundaries(Count(cv::Mat::zeros(kSide, kSide, CV_32FC1), StableTruth()));
  EXPECT_DOUBLE_EQ(scores.ap, 0.0);
  EXPECT_DOUBLE_EQ(scores.ap_bsds, 0.0);
  EXPECT_DOUBLE_EQ(scores.ods_f, 0.0);
  EXPECT_DOUBLE_EQ(scores.ois_f, 0.0);
  for (double p : scores.precision) EXPECT_DOUBLE_EQ(p, 1.0);
  for (double r : scores.recall) EXPECT_DOUBLE_EQ(r, 0.0);
}

TEST(BoundaryBenchmarkTest, EvaluatedMaskDropsPredictionsOutsideIt) {
  cv::Mat truth = Blank();
  HorizontalLine(truth, 20, 10, 89);
  cv::Mat wrong = Blank();
  HorizontalLine(wrong, 60, 10, 89);
  const cv::Mat prediction = Soft(truth | wrong, 1.0f);
  cv::Mat evaluated = Blank();
  evaluated.rowRange(0, 50).setTo(255);
  const BoundaryCounts everywhere = Count(prediction, truth);
  const BoundaryCounts masked = Count(prediction, truth, evaluated);
  EXPECT_EQ(everywhere.predicted_pixels[0], 160);
  EXPECT_EQ(masked.predicted_pixels[0], 80);
  EXPECT_EQ(masked.matched_predicted[0], 80);
  EXPECT_EQ(masked.matched_truth[0], 80);
  EXPECT_DOUBLE_EQ(ScoreBoundaries(everywhere).precision[0], 0.5);
  EXPECT_DOUBLE_EQ(ScoreBoundaries(masked).precision[0], 1.0);
}

TEST(BoundaryBenchmarkTest, ThinningMakesThickPredictionsCountOnce) {
  cv::Mat truth = Blank();
  HorizontalLine(truth, 40, 10, 89);
  cv::Mat thick = Blank();
  for (int y = 39; y <= 41; ++y) HorizontalLine(thick, y, 10, 89);
  const cv::Mat prediction = Soft(thick, 1.0f);
  BoundaryBenchmarkOptions no_thin;
  no_thin.thin = false;
  const BoundaryScores thinned = ScoreBoundaries(Count(prediction, truth));
  const BoundaryScores unthinned = ScoreBoundaries(Count(prediction, truth, {}, no_thin));
  EXPECT_GT(thinned.precision[0], 0.95);
  EXPECT_GT(thinned.recall[0], 0.95);
  EXPECT_DOUBLE_EQ(unthinned.precision[0], 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(unthinned.recall[0], 1.0);
}

TEST(BoundaryBenchmarkTest, ThinningKeepsStrokesAndReducesBars) {
  const cv::Mat strokes = StableTruth();
  StatusOr<cv::Mat> thinned = ThinBoundaries(strokes);
  ASSERT_TRUE(thinned.ok());
  EXPECT_EQ(cv::countNonZero(*thinned != strokes), 0);

  cv::Mat bar = Blank();
  for (int y = 10; y <= 12; ++y) HorizontalLine(bar, y, 10, 40);
  thinned = ThinBoundaries(bar);
  ASSERT_TRUE(thinned.ok());
  // Away from the ends every column keeps exactly its middle pixel.
  for (int x = 13; x <= 37; ++x) {
    EXPECT_EQ(cv::countNonZero(thinned->col(x)), 1) << "column " << x;
    EXPECT_EQ(thinned->at<uint8_t>(11, x), 255) << "column " << x;
  }
  EXPECT_EQ(cv::countNonZero(*thinned & (bar == 0)), 0);

  cv::Mat single = Blank();
  single.at<uint8_t>(5, 5) = 255;
  thinned = ThinBoundaries(single);
  ASSERT_TRUE(thinned.ok());
  EXPECT_EQ(thinned->at<uint8_t>(5, 5), 255);
}

TEST(BoundaryBenchmarkTest, SeveralTruthMapsPoolPredictedMatches) {
  cv::Mat first = Blank(), second = Blank();
  HorizontalLine(first, 20, 10, 49);
  HorizontalLine(second, 60, 10, 29);
  const cv::Mat prediction = Soft(first, 1.0f);
  const std::vector<cv::Mat> truths = {first, second};
  BoundaryCounts counts;
  ASSERT_TRUE(counts.Accumulate(prediction, truths, cv::Mat()).ok());
  EXPECT_EQ(counts.truth_pixels[0], 60);
  EXPECT_EQ(counts.matched_truth[0], 40);
  EXPECT_EQ(counts.predicted_pixels[0], 40);
  EXPECT_EQ(counts.matched_predicted[0], 40);
}

TEST(BoundaryBenchmarkTest, CountsAddOverImages) {
  cv::Mat truth = Blank();
  HorizontalLine(truth, 20, 10, 89);
  cv::Mat wrong = Blank();
  HorizontalLine(wrong, 60, 10, 89);
  BoundaryCounts total;
  ASSERT_TRUE(total.Accumulate(Soft(truth, 1.0f), truth).ok());
  ASSERT_TRUE(total.Accumulate(Soft(wrong, 1.0f), truth).ok());
  EXPECT_EQ(total.num_images, 2);
  EXPECT_EQ(total.truth_pixels[0], 160);
  EXPECT_EQ(total.matched_truth[0], 80);
  EXPECT_EQ(total.predicted_pixels[0], 160);
  const BoundaryScores scores = ScoreBoundaries(total);
  EXPECT_DOUBLE_EQ(scores.precision[0], 0.5);
  EXPECT_DOUBLE_EQ(scores.recall[0], 0.5);
  // OIS: the first image has F = 1 at every threshold, the second F = 0 (it predicts at all
  // of them); each contributes its first threshold.
  EXPECT_DOUBLE_EQ(scores.ois_precision, 0.5);
  EXPECT_DOUBLE_EQ(scores.ois_recall, 0.5);

  BoundaryBenchmarkOptions other;
  other.max_dist = 0.011;
  EXPECT_TRUE(total.Accumulate(Soft(truth, 1.0f), truth, cv::Mat(), other).IsInvalidArgument());
  StatusOr<BoundaryCounts> different =
      CountBoundaryMatches(Soft(truth, 1.0f), std::span<const cv::Mat>(&truth, 1), cv::Mat(),
                           other);
  ASSERT_TRUE(different.ok());
  EXPECT_TRUE(total.Add(*different).IsInvalidArgument());
}

TEST(BoundaryBenchmarkTest, RejectsBadArguments) {
  const cv::Mat truth = StableTruth();
  const cv::Mat prediction = Soft(truth, 1.0f);
  BoundaryCounts counts;
  // Types.
  cv::Mat as_double;
  prediction.convertTo(as_double, CV_64F);
  EXPECT_TRUE(counts.Accumulate(as_double, truth).IsInvalidArgument());
  cv::Mat truth16;
  truth.convertTo(truth16, CV_16U);
  EXPECT_TRUE(counts.Accumulate(prediction, truth16).IsInvalidArgument());
  EXPECT_TRUE(counts.Accumulate(prediction, truth, cv::Mat::ones(kSide, kSide, CV_32FC1))
                  .IsInvalidArgument());
  // Sizes.
  EXPECT_TRUE(
      counts.Accumulate(prediction, cv::Mat::zeros(kSide, kSide + 1, CV_8UC1)).IsInvalidArgument());
  EXPECT_TRUE(counts.Accumulate(prediction, truth, cv::Mat::ones(kSide + 1, kSide, CV_8UC1))
                  .IsInvalidArgument());
  EXPECT_TRUE(counts.Accumulate(cv::Mat(), truth).IsInvalidArgument());
  // Values.
  cv::Mat out_of_range = prediction.clone();
  out_of_range.at<float>(3, 4) = 1.5f;
  const Status status = counts.Accumulate(out_of_range, truth);
  EXPECT_TRUE(status.IsInvalidArgument());
  EXPECT_NE(status.message().find("x=4, y=3"), std::string::npos) << status.message();
  out_of_range.at<float>(3, 4) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_TRUE(counts.Accumulate(out_of_range, truth).IsInvalidArgument());
  // Options.
  BoundaryBenchmarkOptions options;
  options.max_dist = 0.0;
  EXPECT_TRUE(options.Check().IsInvalidArgument());
  EXPECT_TRUE(counts.Accumulate(prediction, truth, cv::Mat(), options).IsInvalidArgument());
  options = {};
  options.num_thresholds = 0;
  EXPECT_TRUE(options.Check().IsInvalidArgument());
  EXPECT_TRUE(BoundaryBenchmarkOptions{}.Check().ok());
  // No truth map at all.
  EXPECT_TRUE(CountBoundaryMatches(prediction, {}, cv::Mat()).status().IsInvalidArgument());
  EXPECT_EQ(counts.num_images, 0);
  // The helpers.
  EXPECT_TRUE(CorrespondBoundaryPixels(truth, truth16, 1.0).status().IsInvalidArgument());
  EXPECT_TRUE(CorrespondBoundaryPixels(truth, truth, -1.0).status().IsInvalidArgument());
  EXPECT_TRUE(ThinBoundaries(prediction).status().IsInvalidArgument());
}

TEST(BoundaryBenchmarkTest, IsDeterministic) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  cv::Mat prediction(64, 80, CV_32FC1);
  cv::Mat truth = cv::Mat::zeros(64, 80, CV_8UC1);
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 80; ++x) {
      prediction.at<float>(y, x) = unit(rng) * unit(rng);
      if (unit(rng) < 0.1f) truth.at<uint8_t>(y, x) = 255;
    }
  }
  const BoundaryCounts a = Count(prediction, truth);
  const BoundaryCounts b = Count(prediction, truth);
  EXPECT_EQ(a.matched_truth, b.matched_truth);
  EXPECT_EQ(a.matched_predicted, b.matched_predicted);
  EXPECT_EQ(a.predicted_pixels, b.predicted_pixels);
  // Counts never exceed their totals, and the predicted set shrinks as the threshold rises
  // before thinning.
  BoundaryBenchmarkOptions no_thin;
  no_thin.thin = false;
  const BoundaryCounts c = Count(prediction, truth, {}, no_thin);
  for (size_t k = 0; k < a.thresholds.size(); ++k) {
    EXPECT_LE(a.matched_truth[k], a.truth_pixels[k]);
    EXPECT_LE(a.matched_predicted[k], a.predicted_pixels[k]);
    EXPECT_EQ(a.matched_truth[k], a.matched_predicted[k]);  // one truth map
    if (k > 0) {
      EXPECT_LE(c.predicted_pixels[k], c.predicted_pixels[k - 1]);
    }
  }
}

TEST(BoundaryBenchmarkTest, BoundariesOfLabelsMarkOneSide) {
  // 1 1 2 2
  // 1 1 2 2
  // 3 3 3 3
  const int32_t values[] = {1, 1, 2, 2, 1, 1, 2, 2, 3, 3, 3, 3};
  const cv::Mat labels(3, 4, CV_32SC1, const_cast<int32_t*>(values));
  StatusOr<cv::Mat> bounds = BoundariesOfLabels(labels);
  ASSERT_TRUE(bounds.ok());
  const uint8_t expected[] = {0, 255, 0, 0, 255, 255, 255, 255, 0, 0, 0, 0};
  EXPECT_EQ(cv::countNonZero(*bounds != cv::Mat(3, 4, CV_8UC1, const_cast<uint8_t*>(expected))),
            0);

  cv::Mat labels16;
  labels.convertTo(labels16, CV_16U);
  bounds = BoundariesOfLabels(labels16);
  ASSERT_TRUE(bounds.ok());
  EXPECT_EQ(cv::countNonZero(*bounds != cv::Mat(3, 4, CV_8UC1, const_cast<uint8_t*>(expected))),
            0);

  // Ignoring label 3 drops the row-1/row-2 changes, keeps the 1/2 one.
  bounds = BoundariesOfLabels(labels, 3);
  ASSERT_TRUE(bounds.ok());
  const uint8_t ignored[] = {0, 255, 0, 0, 0, 255, 0, 0, 0, 0, 0, 0};
  EXPECT_EQ(cv::countNonZero(*bounds != cv::Mat(3, 4, CV_8UC1, const_cast<uint8_t*>(ignored))),
            0);

  EXPECT_TRUE(BoundariesOfLabels(cv::Mat::zeros(3, 3, CV_8UC1)).status().IsInvalidArgument());
  EXPECT_TRUE(BoundariesOfLabels(cv::Mat()).status().IsInvalidArgument());
}

TEST(BoundaryBenchmarkTest, DepthDiscontinuitiesMarkTheNearSide) {
  auto marked = [](const cv::Mat& depth) {
    StatusOr<cv::Mat> jumps = DepthDiscontinuities(depth, 0.1);
    EXPECT_TRUE(jumps.ok()) << jumps.status().ToString();
    std::vector<int> out;
    for (int y = 0; y < depth.rows; ++y) {
      for (int x = 0; x < depth.cols; ++x) {
        if (jumps.ok() && jumps->at<uint8_t>(y, x) != 0) out.push_back(y * depth.cols + x);
      }
    }
    return out;
  };
  // A step from 1 m to 2 m: only the near pixel next to it, from either direction.
  EXPECT_EQ(marked((cv::Mat_<float>(1, 4) << 1, 1, 2, 2)), std::vector<int>{1});
  EXPECT_EQ(marked((cv::Mat_<float>(1, 4) << 2, 2, 1, 1)), std::vector<int>{2});
  EXPECT_EQ(marked((cv::Mat_<float>(3, 1) << 3, 1, 1)), std::vector<int>{1});
  // A hole between the two depths: nothing (missing depth is no evidence).
  EXPECT_EQ(marked((cv::Mat_<float>(1, 4) << 1, 0, 2, 2)), std::vector<int>{});
  EXPECT_EQ(marked((cv::Mat_<float>(1, 3) << 1, std::numeric_limits<float>::quiet_NaN(), 2)),
            std::vector<int>{});
  // 5% steps on a slanted surface, below the 10% jump: nothing; a 12% step: marked.
  EXPECT_EQ(marked((cv::Mat_<float>(1, 4) << 1, 1.05f, 1.1025f, 1.157625f)), std::vector<int>{});
  EXPECT_EQ(marked((cv::Mat_<float>(1, 2) << 1, 1.12f)), std::vector<int>{0});

  const cv::Mat depth = (cv::Mat_<float>(1, 2) << 1, 2);
  EXPECT_TRUE(DepthDiscontinuities((cv::Mat_<float>(1, 2) << -1, 2), 0.1).status()
                  .IsInvalidArgument());
  EXPECT_TRUE(DepthDiscontinuities(depth, 0.0).status().IsInvalidArgument());
  EXPECT_TRUE(DepthDiscontinuities(cv::Mat::zeros(2, 2, CV_8UC1), 0.1).status()
                  .IsInvalidArgument());
}

}  // namespace
}  // namespace hs
