// Tests of the baseline boundary maps (lib/boundary/baselines.h): Canny's peak and zero flat
// parts on a step, the fixed normalisation rule, the Sobel RGB-D depth term's hole handling,
// value range, determinism and argument checks. Single-threaded.
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "lib/boundary/baselines.h"

namespace hs {
namespace {

constexpr int kRows = 40;
constexpr int kCols = 60;
constexpr int kEdge = 30;  // the step lies between columns kEdge - 1 and kEdge

// Grey levels left and right of a vertical step (equal R, G, B, so grey = level / 255).
cv::Mat StepImage(uint8_t left, uint8_t right) {
  cv::Mat rgb(kRows, kCols, CV_8UC3, cv::Scalar(left, left, left));
  rgb.colRange(kEdge, kCols).setTo(cv::Scalar(right, right, right));
  return rgb;
}

void ExpectInUnitRange(const cv::Mat& map) {
  ASSERT_EQ(map.type(), CV_32FC1);
  for (int y = 0; y < map.rows; ++y) {
    for (int x = 0; x < map.cols; ++x) {
      const float v = map.at<float>(y, x);
      ASSERT_TRUE(std::isfinite(v) && v >= 0.0f && v <= 1.0f) << v << " at " << x << ", " << y;
    }
  }
}

TEST(BaselinesTest, CannyPeaksAtTheStepAndIsZeroOnFlatParts) {
  const cv::Mat rgb = StepImage(51, 178);  // grey 0.2 -> 0.698, a 0.498 step
  const StatusOr<cv::Mat> map = CannyBoundaries(rgb);
  ASSERT_TRUE(map.ok()) << map.status().ToString();
  ASSERT_EQ(map->size(), rgb.size());
  ExpectInUnitRange(*map);
  for (int y = 0; y < kRows; ++y) {
    cv::Point peak;
    double peak_value = 0.0;
    cv::minMaxLoc(map->row(y), nullptr, &peak_value, nullptr, &peak);
    EXPECT_GE(peak.x, kEdge - 1) << "row " << y;
    EXPECT_LE(peak.x, kEdge + 1) << "row " << y;
    // Full scale is a 0.5 step, so a 0.498 step reads 0.996.
    EXPECT_NEAR(peak_value, 0.498 / 0.5, 0.01) << "row " << y;
    // Non-maximum suppression leaves one pixel per row.
    EXPECT_EQ(cv::countNonZero(map->row(y) > 0.05f), 1) << "row " << y;
    for (int x = 0; x < kCols; ++x) {
      if (std::abs(x - kEdge) > 8) {
        EXPECT_LT(map->at<float>(y, x), 1e-4f) << x << ", " << y;
      }
    }
  }
}

TEST(BaselinesTest, CannyStrengthIsLinearInContrastAndFixedAcrossImages) {
  const StatusOr<cv::Mat> strong = CannyBoundaries(StepImage(64, 192));  // 0.502 step
  const StatusOr<cv::Mat> weak = CannyBoundaries(StepImage(64, 128));    // 0.251 step
  ASSERT_TRUE(strong.ok() && weak.ok());
  double strong_peak = 0.0, weak_peak = 0.0;
  cv::minMaxLoc(*strong, nullptr, &strong_peak);
  cv::minMaxLoc(*weak, nullptr, &weak_peak);
  EXPECT_NEAR(strong_peak, 1.0, 0.01);  // clipped at 1
  EXPECT_NEAR(weak_peak, 64.0 / 255.0 / 0.5, 0.01);
  // Halving the full scale doubles the reading: the rule is fixed, not per-image.
  CannyOptions options;
  options.full_scale_contrast = 0.25;
  const StatusOr<cv::Mat> rescaled = CannyBoundaries(StepImage(64, 128), options);
  ASSERT_TRUE(rescaled.ok());
  double rescaled_peak = 0.0;
  cv::minMaxLoc(*rescaled, nullptr, &rescaled_peak);
  EXPECT_NEAR(rescaled_peak, 64.0 / 255.0 / 0.25, 0.01);
}

TEST(BaselinesTest, CannyOnAFlatImageIsZero) {
  const StatusOr<cv::Mat> map = CannyBoundaries(StepImage(90, 90));
  ASSERT_TRUE(map.ok());
  double peak = 0.0;
  cv::minMaxLoc(*map, nullptr, &peak);
  EXPECT_LT(peak, 1e-5);
}

cv::Mat FlatDepthWithHole(float z) {
  cv::Mat depth(kRows, kCols, CV_32FC1, cv::Scalar(z));
  depth(cv::Rect(20, 10, 15, 12)).setTo(0.0f);
  depth.at<float>(30, 45) = std::numeric_limits<float>::quiet_NaN();
  return depth;
}

TEST(BaselinesTest, SobelDepthHoleInFlatDepthMakesNoEdge) {
  const cv::Mat depth = FlatDepthWithHole(2.0f);
  for (const cv::Mat& rgb : {cv::Mat(), StepImage(100, 100)}) {
    const StatusOr<cv::Mat> map = SobelRgbdBoundaries(rgb, depth);
    ASSERT_TRUE(map.ok()) << map.status().ToString();
    ExpectInUnitRange(*map);
    double peak = 0.0;
    cv::minMaxLoc(*map, nullptr, &peak);
    EXPECT_LT(peak, 1e-4);
  }
}

TEST(BaselinesTest, SobelDepthStepIsAnEdgeAndCombinesWithGrey) {
  cv::Mat depth(kRows, kCols, CV_32FC1, cv::Scalar(1.0f));
  depth.colRange(kEdge, kCols).setTo(2.0f);  // ln 2 = 0.69, far above full scale
  const cv::Mat flat_rgb = StepImage(100, 100);
  SobelOptions options;
  StatusOr<cv::Mat> map = SobelRgbdBoundaries(flat_rgb, depth, options);
  ASSERT_TRUE(map.ok());
  ExpectInUnitRange(*map);
  EXPECT_FLOAT_EQ(map->at<float>(20, kEdge), 1.0f);
  EXPECT_FLOAT_EQ(map->at<float>(20, kEdge - 1), 1.0f);
  EXPECT_LT(map->at<float>(20, 5), 1e-5f);
  EXPECT_LT(map->at<float>(20, 55), 1e-5f);

  options.combination = SobelCombination::kMean;
  map = SobelRgbdBoundaries(flat_rgb, depth, options);
  ASSERT_TRUE(map.ok());
  EXPECT_FLOAT_EQ(map->at<float>(20, kEdge), 0.5f);

  // The same step in relative terms at 5 m (5 -> 10 m) reads the same.
  cv::Mat far_depth = depth * 5.0f;
  map = SobelRgbdBoundaries(cv::Mat(), far_depth, options);
  const StatusOr<cv::Mat> near_map = SobelRgbdBoundaries(cv::Mat(), depth, options);
  ASSERT_TRUE(map.ok() && near_map.ok());
  EXPECT_LT(cv::norm(*map, *near_map, cv::NORM_INF), 1e-5);
}

TEST(BaselinesTest, SobelHoleBetweenTwoDepthsPutsTheStepHalfwayAcross) {
  cv::Mat depth(kRows, kCols, CV_32FC1, cv::Scalar(1.0f));
  depth.colRange(kEdge, kCols).setTo(2.0f);
  depth.colRange(24, 36).setTo(0.0f);  // the step falls inside a 12-px hole
  SobelOptions options;
  options.full_scale_log_depth = 10.0;  // keep the response below saturation
  const StatusOr<cv::Mat> map = SobelRgbdBoundaries(cv::Mat(), depth, options);
  ASSERT_TRUE(map.ok());
  for (int y = 0; y < kRows; ++y) {
    cv::Point peak;
    cv::minMaxLoc(map->row(y), nullptr, nullptr, nullptr, &peak);
    EXPECT_GE(peak.x, 28) << "row " << y;
    EXPECT_LE(peak.x, 31) << "row " << y;
  }
}

TEST(BaselinesTest, OutputsStayInUnitRangeOnNoise) {
  std::mt19937 rng(11);
  cv::Mat rgb(kRows, kCols, CV_8UC3);
  cv::Mat depth(kRows, kCols, CV_32FC1);
  std::uniform_int_distribution<int> byte(0, 255);
  std::uniform_real_distribution<float> metres(0.5f, 8.0f);
  for (int y = 0; y < kRows; ++y) {
    for (int x = 0; x < kCols; ++x) {
      rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(byte(rng), byte(rng), byte(rng));
      depth.at<float>(y, x) = byte(rng) < 30 ? 0.0f : metres(rng);
    }
  }
  CannyOptions canny;
  canny.sigma = 0.0;
  const StatusOr<cv::Mat> canny_map = CannyBoundaries(rgb, canny);
  ASSERT_TRUE(canny_map.ok());
  ExpectInUnitRange(*canny_map);
  for (SobelCombination combination : {SobelCombination::kMax, SobelCombination::kMean}) {
    SobelOptions options;
    options.combination = combination;
    const StatusOr<cv::Mat> map = SobelRgbdBoundaries(rgb, depth, options);
    ASSERT_TRUE(map.ok());
    ExpectInUnitRange(*map);
  }
  // No valid depth at all: the depth term is 0.
  const StatusOr<cv::Mat> empty_depth =
      SobelRgbdBoundaries(cv::Mat(), cv::Mat::zeros(kRows, kCols, CV_32FC1));
  ASSERT_TRUE(empty_depth.ok());
  EXPECT_EQ(cv::countNonZero(*empty_depth), 0);
}

TEST(BaselinesTest, IsDeterministic) {
  const cv::Mat rgb = StepImage(30, 200);
  const cv::Mat depth = FlatDepthWithHole(3.0f);
  const StatusOr<cv::Mat> a = SobelRgbdBoundaries(rgb, depth);
  const StatusOr<cv::Mat> b = SobelRgbdBoundaries(rgb, depth);
  const StatusOr<cv::Mat> c = CannyBoundaries(rgb);
  const StatusOr<cv::Mat> d = CannyBoundaries(rgb);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok() && d.ok());
  EXPECT_EQ(cv::norm(*a, *b, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(*c, *d, cv::NORM_INF), 0.0);
}

TEST(BaselinesTest, RejectsBadArguments) {
  const cv::Mat rgb = StepImage(10, 200);
  const cv::Mat depth(kRows, kCols, CV_32FC1, cv::Scalar(1.0f));
  EXPECT_TRUE(CannyBoundaries(cv::Mat()).status().IsInvalidArgument());
  EXPECT_TRUE(CannyBoundaries(cv::Mat::zeros(kRows, kCols, CV_8UC1)).status().IsInvalidArgument());
  EXPECT_TRUE(
      CannyBoundaries(cv::Mat::zeros(kRows, kCols, CV_32FC3)).status().IsInvalidArgument());
  CannyOptions canny;
  canny.sigma = -1.0;
  EXPECT_TRUE(canny.Check().IsInvalidArgument());
  EXPECT_TRUE(CannyBoundaries(rgb, canny).status().IsInvalidArgument());
  canny = {};
  canny.full_scale_contrast = 0.0;
  EXPECT_TRUE(CannyBoundaries(rgb, canny).status().IsInvalidArgument());

  EXPECT_TRUE(SobelRgbdBoundaries(cv::Mat(), cv::Mat()).status().IsInvalidArgument());
  EXPECT_TRUE(SobelRgbdBoundaries(cv::Mat::zeros(kRows, kCols, CV_8UC1), depth)
                  .status()
                  .IsInvalidArgument());
  EXPECT_TRUE(SobelRgbdBoundaries(rgb, cv::Mat::zeros(kRows, kCols, CV_16UC1))
                  .status()
                  .IsInvalidArgument());
  EXPECT_TRUE(SobelRgbdBoundaries(rgb, cv::Mat::ones(kRows + 1, kCols, CV_32FC1))
                  .status()
                  .IsInvalidArgument());
  cv::Mat negative = depth.clone();
  negative.at<float>(2, 3) = -0.5f;
  EXPECT_TRUE(SobelRgbdBoundaries(rgb, negative).status().IsInvalidArgument());
  SobelOptions sobel;
  sobel.full_scale_log_depth = 0.0;
  EXPECT_TRUE(SobelRgbdBoundaries(rgb, depth, sobel).status().IsInvalidArgument());
  EXPECT_TRUE(SobelOptions{}.Check().ok());
  EXPECT_TRUE(CannyOptions{}.Check().ok());
}

}  // namespace
}  // namespace hs
