// Tests of lib/segment/superpixels: label validity (0..count-1, one 4-connected component per
// label, count within a factor 1.25 of w * h / S^2, no orphans), boundary recall (>= 0.95 of
// true boundary pixels within 1 pixel, i.e. in the 3x3 neighbourhood, of a superpixel
// boundary; >= 0.9 for depth-only edges) and achievable segmentation accuracy (>= 0.99 or
// 0.995) on synthetic colour and depth-only scenes, missing depth, determinism, the
// contraction helpers against brute force (1e-12 relative), and input errors.
#include "lib/segment/superpixels.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <utility>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "lib/core/rng.h"

namespace hs {
namespace {

constexpr int kWidth = 320;
constexpr int kHeight = 240;

// A region map (CV_32SC1) with a background, rectangles and discs, and its RGB rendering with
// distinct colours plus uniform noise of +-noise per channel.
struct Scene {
  cv::Mat regions;
  cv::Mat rgb;
};

Scene ColourScene(uint64_t seed, int noise) {
  Scene scene;
  scene.regions = cv::Mat::zeros(kHeight, kWidth, CV_32SC1);
  cv::rectangle(scene.regions, cv::Rect(20, 30, 90, 70), cv::Scalar(1), cv::FILLED);
  cv::rectangle(scene.regions, cv::Rect(150, 120, 120, 90), cv::Scalar(2), cv::FILLED);
  cv::circle(scene.regions, cv::Point(230, 60), 40, cv::Scalar(3), cv::FILLED);
  cv::circle(scene.regions, cv::Point(80, 180), 35, cv::Scalar(4), cv::FILLED);
  cv::circle(scene.regions, cv::Point(190, 150), 25, cv::Scalar(5), cv::FILLED);  // overlaps 2
  // Region 5 differs from region 2 around it by only ~15 CIELab units.
  const uint8_t colours[6][3] = {{190, 190, 180}, {200, 40, 40},  {40, 160, 60},
                                 {50, 60, 200},   {220, 200, 40}, {75, 160, 85}};
  Rng rng(seed);
  scene.rgb.create(kHeight, kWidth, CV_8UC3);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const int region = scene.regions.at<int32_t>(y, x);
      for (int c = 0; c < 3; ++c) {
        const int value = colours[region][c] + static_cast<int>(rng.UniformInt(2 * noise + 1)) -
                          noise;
        scene.rgb.at<cv::Vec3b>(y, x)[c] = static_cast<uint8_t>(std::clamp(value, 0, 255));
      }
    }
  }
  return scene;
}

// Pixels with a 4-neighbour of another label.
cv::Mat BoundaryOf(const cv::Mat& labels) {
  cv::Mat boundary = cv::Mat::zeros(labels.size(), CV_8UC1);
  for (int y = 0; y < labels.rows; ++y) {
    for (int x = 0; x < labels.cols; ++x) {
      const int32_t l = labels.at<int32_t>(y, x);
      const bool edge = (x > 0 && labels.at<int32_t>(y, x - 1) != l) ||
                        (x + 1 < labels.cols && labels.at<int32_t>(y, x + 1) != l) ||
                        (y > 0 && labels.at<int32_t>(y - 1, x) != l) ||
                        (y + 1 < labels.rows && labels.at<int32_t>(y + 1, x) != l);
      if (edge) boundary.at<uint8_t>(y, x) = 1;
    }
  }
  return boundary;
}

// Fraction of the true boundary pixels with a superpixel boundary pixel within 1 pixel.
double BoundaryRecall(const cv::Mat& truth, const cv::Mat& labels) {
  const cv::Mat true_boundary = BoundaryOf(truth);
  cv::Mat found;
  cv::dilate(BoundaryOf(labels), found, cv::Mat::ones(3, 3, CV_8UC1));
  int total = 0;
  int hit = 0;
  for (int y = 0; y < truth.rows; ++y) {
    for (int x = 0; x < truth.cols; ++x) {
      if (!true_boundary.at<uint8_t>(y, x)) continue;
      ++total;
      if (found.at<uint8_t>(y, x)) ++hit;
    }
  }
  return total > 0 ? static_cast<double>(hit) / total : 1.0;
}

// Achievable segmentation accuracy: the fraction of pixels that lie in the true region holding
// most of their superpixel, i.e. 1 - the pixels of superpixels that leak across a true
// boundary. Stricter than boundary recall at S = 10, where about 85% of all pixels lie within
// 1 pixel of some superpixel boundary.
double AchievableAccuracy(const cv::Mat& truth, const Superpixels& sp) {
  std::map<std::pair<int, int>, int> overlap;
  for (int y = 0; y < truth.rows; ++y) {
    for (int x = 0; x < truth.cols; ++x) {
      ++overlap[{sp.labels.at<int32_t>(y, x), truth.at<int32_t>(y, x)}];
    }
  }
  std::vector<int> best(sp.count, 0);
  for (const auto& [key, pixels] : overlap) best[key.first] = std::max(best[key.first], pixels);
  double total = 0;
  for (const int pixels : best) total += pixels;
  return total / (static_cast<double>(truth.rows) * truth.cols);
}

// Checks labels are CV_32SC1 in 0..count-1, every label is used and is one 4-connected
// component, and labels are numbered in raster order of their first pixel.
void ExpectValidLabelling(const Superpixels& sp) {
  ASSERT_EQ(sp.labels.type(), CV_32SC1);
  ASSERT_GE(sp.count, 1);
  const int w = sp.labels.cols;
  const int h = sp.labels.rows;
  std::vector<int> components(sp.count, 0);
  std::vector<uint8_t> seen(static_cast<size_t>(w) * h, 0);
  int next_new_label = 0;
  std::vector<int> stack;
  for (int start = 0; start < w * h; ++start) {
    const int32_t label = sp.labels.at<int32_t>(start / w, start % w);
    ASSERT_GE(label, 0);
    ASSERT_LT(label, sp.count);
    if (seen[start]) continue;
    if (components[label] == 0) {
      EXPECT_EQ(label, next_new_label) << "labels not in raster order of first pixel";
      ++next_new_label;
    }
    ++components[label];
    seen[start] = 1;
    stack.push_back(start);
    while (!stack.empty()) {
      const int p = stack.back();
      stack.pop_back();
      const int x = p % w;
      const int y = p / w;
      const int neighbours[4][2] = {{x - 1, y}, {x + 1, y}, {x, y - 1}, {x, y + 1}};
      for (const auto& q : neighbours) {
        if (q[0] < 0 || q[0] >= w || q[1] < 0 || q[1] >= h) continue;
        const int qi = q[1] * w + q[0];
        if (!seen[qi] && sp.labels.at<int32_t>(q[1], q[0]) == label) {
          seen[qi] = 1;
          stack.push_back(qi);
        }
      }
    }
  }
  for (int l = 0; l < sp.count; ++l) EXPECT_EQ(components[l], 1) << "label " << l;
}

double TargetCount(int region_size) {
  return static_cast<double>(kWidth) * kHeight / (region_size * region_size);
}

TEST(SuperpixelsTest, LabelsValidConnectedAndCountNearTarget) {
  const Scene scene = ColourScene(1, 12);
  for (const int region_size : {6, 10, 16, 25}) {
    SuperpixelOptions options;
    options.region_size = region_size;
    const auto sp = ComputeSuperpixels(scene.rgb, cv::Mat(), cv::Mat(), options);
    ASSERT_TRUE(sp.ok()) << sp.status().ToString();
    ExpectValidLabelling(*sp);
    // Within a factor 1.25 of w * h / S^2 either way.
    const double target = TargetCount(region_size);
    EXPECT_GT(sp->count, target / 1.25) << "region_size " << region_size;
    EXPECT_LT(sp->count, target * 1.25) << "region_size " << region_size;
    // No orphans: every superpixel has >= min_size_fraction * S^2 pixels, up to 10% for the
    // grid step, which differs from S by < 5% per axis.
    const auto counts = PixelCountPerLabel(sp->labels, sp->count);
    ASSERT_TRUE(counts.ok());
    EXPECT_GE(*std::min_element(counts->begin(), counts->end()),
              0.9 * options.min_size_fraction * region_size * region_size)
        << "region_size " << region_size;
  }
}

TEST(SuperpixelsTest, ColourBoundaryRecall) {
  const Scene scene = ColourScene(2, 30);
  for (const int region_size : {8, 10, 12}) {
    SuperpixelOptions options;
    options.region_size = region_size;
    const auto sp = ComputeSuperpixels(scene.rgb, cv::Mat(), cv::Mat(), options);
    ASSERT_TRUE(sp.ok()) << sp.status().ToString();
    EXPECT_GE(BoundaryRecall(scene.regions, sp->labels), 0.95) << "region_size " << region_size;
    EXPECT_GE(AchievableAccuracy(scene.regions, *sp), 0.99) << "region_size " << region_size;
  }
}

TEST(SuperpixelsTest, BoundaryMapPlacesSeedsAndKeepsRecall) {
  const Scene scene = ColourScene(3, 12);
  cv::Mat boundary;
  BoundaryOf(scene.regions).convertTo(boundary, CV_32FC1);
  const auto sp = ComputeSuperpixels(scene.rgb, cv::Mat(), boundary, {});
  ASSERT_TRUE(sp.ok()) << sp.status().ToString();
  ExpectValidLabelling(*sp);
  EXPECT_GE(BoundaryRecall(scene.regions, sp->labels), 0.95);
  EXPECT_GE(AchievableAccuracy(scene.regions, *sp), 0.995);
}

// One colour everywhere (with noise); a disc and a rectangle at 1 m in front of a 2 m wall.
struct DepthScene {
  cv::Mat regions;
  cv::Mat rgb;
  cv::Mat depth;
};

DepthScene DepthOnlyScene() {
  DepthScene scene;
  scene.regions = cv::Mat::zeros(kHeight, kWidth, CV_32SC1);
  cv::circle(scene.regions, cv::Point(100, 110), 60, cv::Scalar(1), cv::FILLED);
  cv::rectangle(scene.regions, cv::Rect(190, 40, 100, 150), cv::Scalar(1), cv::FILLED);
  scene.rgb.create(kHeight, kWidth, CV_8UC3);
  scene.depth.create(kHeight, kWidth, CV_32FC1);
  Rng rng(5);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const int g = 150 + static_cast<int>(rng.UniformInt(25)) - 12;
      scene.rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(g, g, g);
      const float z = scene.regions.at<int32_t>(y, x) ? 1.0f : 2.0f;
      scene.depth.at<float>(y, x) = z * static_cast<float>(1.0 + rng.Uniform(-0.005, 0.005));
    }
  }
  return scene;
}

TEST(SuperpixelsTest, DepthOnlyEdgeIsSeparated) {
  const DepthScene scene = DepthOnlyScene();
  const auto with_depth = ComputeSuperpixels(scene.rgb, scene.depth, cv::Mat(), {});
  ASSERT_TRUE(with_depth.ok()) << with_depth.status().ToString();
  ExpectValidLabelling(*with_depth);
  EXPECT_GE(BoundaryRecall(scene.regions, with_depth->labels), 0.9);
  const double accuracy_with = AchievableAccuracy(scene.regions, *with_depth);
  EXPECT_GE(accuracy_with, 0.995);

  // Without depth the edge is invisible and need not be followed; the labelling is still valid
  // and, measured strictly, clearly worse (it is what the depth term buys).
  const auto without = ComputeSuperpixels(scene.rgb, cv::Mat(), cv::Mat(), {});
  ASSERT_TRUE(without.ok()) << without.status().ToString();
  ExpectValidLabelling(*without);
  EXPECT_LT(AchievableAccuracy(scene.regions, *without), accuracy_with - 0.005);
}

TEST(SuperpixelsTest, DepthEdgeIsSeparatedNearAndFar) {
  // The same relative jump (x2) at 4 m -> 8 m reads like 1 m -> 2 m under log depth.
  DepthScene scene = DepthOnlyScene();
  scene.depth *= 4.0;
  const auto sp = ComputeSuperpixels(scene.rgb, scene.depth, cv::Mat(), {});
  ASSERT_TRUE(sp.ok()) << sp.status().ToString();
  EXPECT_GE(BoundaryRecall(scene.regions, sp->labels), 0.9);
  EXPECT_GE(AchievableAccuracy(scene.regions, *sp), 0.995);
}

TEST(SuperpixelsTest, MissingDepthHoleIsHarmless) {
  const Scene scene = ColourScene(6, 12);
  cv::Mat depth(kHeight, kWidth, CV_32FC1);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      depth.at<float>(y, x) = scene.regions.at<int32_t>(y, x) ? 1.5f : 3.0f;
    }
  }
  // A hole of zeros across region borders, and a few non-finite values.
  depth(cv::Rect(60, 50, 140, 100)).setTo(0.0f);
  depth.at<float>(5, 5) = std::numeric_limits<float>::quiet_NaN();
  depth.at<float>(6, 5) = std::numeric_limits<float>::infinity();
  const auto sp = ComputeSuperpixels(scene.rgb, depth, cv::Mat(), {});
  ASSERT_TRUE(sp.ok()) << sp.status().ToString();
  ExpectValidLabelling(*sp);
  EXPECT_GT(sp->count, TargetCount(10) / 1.25);
  EXPECT_LT(sp->count, TargetCount(10) * 1.25);
  EXPECT_GE(BoundaryRecall(scene.regions, sp->labels), 0.95);
  EXPECT_GE(AchievableAccuracy(scene.regions, *sp), 0.995);

  // Depth that is missing everywhere is exactly no depth.
  const auto all_missing = ComputeSuperpixels(
      scene.rgb, cv::Mat::zeros(kHeight, kWidth, CV_32FC1), cv::Mat(), {});
  const auto none = ComputeSuperpixels(scene.rgb, cv::Mat(), cv::Mat(), {});
  ASSERT_TRUE(all_missing.ok() && none.ok());
  EXPECT_EQ(all_missing->count, none->count);
  EXPECT_EQ(cv::countNonZero(all_missing->labels != none->labels), 0);
}

TEST(SuperpixelsTest, Deterministic) {
  const DepthScene scene = DepthOnlyScene();
  const Scene colour = ColourScene(7, 20);
  const auto first = ComputeSuperpixels(colour.rgb, scene.depth, cv::Mat(), {});
  const auto second = ComputeSuperpixels(colour.rgb.clone(), scene.depth.clone(), cv::Mat(), {});
  ASSERT_TRUE(first.ok() && second.ok());
  EXPECT_EQ(first->count, second->count);
  EXPECT_EQ(cv::countNonZero(first->labels != second->labels), 0);
}

TEST(SuperpixelsTest, TinyAndNonContinuousImages) {
  const Scene scene = ColourScene(8, 12);
  // A region of interest (non-continuous rows) and images smaller than one cell.
  const cv::Mat roi = scene.rgb(cv::Rect(13, 17, 101, 77));
  const auto sp = ComputeSuperpixels(roi, cv::Mat(), cv::Mat(), {});
  ASSERT_TRUE(sp.ok()) << sp.status().ToString();
  ExpectValidLabelling(*sp);
  EXPECT_EQ(sp->labels.size(), roi.size());
  for (const cv::Size size : {cv::Size(1, 1), cv::Size(3, 2), cv::Size(1, 40)}) {
    const auto tiny = ComputeSuperpixels(scene.rgb(cv::Rect(cv::Point(0, 0), size)), cv::Mat(),
                                         cv::Mat(), {});
    ASSERT_TRUE(tiny.ok()) << tiny.status().ToString();
    ExpectValidLabelling(*tiny);
  }
  SuperpixelOptions one;
  one.region_size = 1;
  one.iterations = 2;
  const auto single = ComputeSuperpixels(roi(cv::Rect(0, 0, 12, 9)), cv::Mat(), cv::Mat(), one);
  ASSERT_TRUE(single.ok()) << single.status().ToString();
  ExpectValidLabelling(*single);
}

// A hand-made 7x6 labelling with two labels in two pieces each (0 and 1) and an unused label (5).
cv::Mat TinyLabels() {
  const int32_t values[6][7] = {{0, 0, 1, 1, 1, 2, 2}, {0, 0, 1, 3, 1, 2, 2},
                                {0, 4, 4, 3, 3, 2, 0}, {4, 4, 3, 3, 2, 2, 0},
                                {4, 1, 1, 3, 2, 6, 6}, {4, 1, 3, 3, 6, 6, 6}};
  cv::Mat labels(6, 7, CV_32SC1);
  for (int y = 0; y < 6; ++y) {
    for (int x = 0; x < 7; ++x) labels.at<int32_t>(y, x) = values[y][x];
  }
  return labels;
}

cv::Mat RandomImage(int rows, int cols, int type, uint64_t seed) {
  Rng rng(seed);
  cv::Mat image(rows, cols, type);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      if (type == CV_32FC1) {
        image.at<float>(y, x) = static_cast<float>(rng.Uniform(0, 3));
      } else {
        image.at<double>(y, x) = rng.Uniform(-2, 3);
      }
    }
  }
  return image;
}

TEST(ContractPixelEdgesTest, EqualsBruteForce) {
  const cv::Mat labels = TinyLabels();
  const int count = 7;
  PixelPairWeights weights;
  weights.right = RandomImage(6, 7, CV_32FC1, 11);
  weights.down = RandomImage(6, 7, CV_32FC1, 12);
  weights.down_right = RandomImage(6, 7, CV_32FC1, 13);
  weights.down_left = RandomImage(6, 7, CV_32FC1, 14);

  std::vector<size_t> num_pairs;
  for (const bool diagonals : {true, false}) {
    PixelPairWeights used = weights;
    if (!diagonals) used.down_right = used.down_left = cv::Mat();
    std::map<std::pair<int, int>, std::pair<double, int>> expected;
    for (int y = 0; y < 6; ++y) {
      for (int x = 0; x < 7; ++x) {
        const struct {
          const cv::Mat& w;
          int dx, dy;
        } dirs[] = {{used.right, 1, 0}, {used.down, 0, 1}, {used.down_right, 1, 1},
                    {used.down_left, -1, 1}};
        for (const auto& d : dirs) {
          const int qx = x + d.dx;
          const int qy = y + d.dy;
          if (d.w.empty() || qx < 0 || qx >= 7 || qy >= 6) continue;
          const int a = labels.at<int32_t>(y, x);
          const int b = labels.at<int32_t>(qy, qx);
          if (a == b) continue;
          auto& entry = expected[{std::min(a, b), std::max(a, b)}];
          entry.first += d.w.at<float>(y, x);
          ++entry.second;
        }
      }
    }
    const auto edges = ContractPixelEdges(labels, count, used);
    ASSERT_TRUE(edges.ok()) << edges.status().ToString();
    ASSERT_EQ(edges->size(), expected.size());
    size_t i = 0;
    for (const auto& [key, value] : expected) {  // std::map is sorted by (a, b)
      const SuperpixelEdge& e = (*edges)[i++];
      EXPECT_EQ(e.a, key.first);
      EXPECT_EQ(e.b, key.second);
      EXPECT_NEAR(e.weight, value.first, 1e-12 * std::max(1.0, std::abs(value.first)));
      EXPECT_EQ(e.pixel_pairs, value.second);
    }
    int total = 0;
    for (const auto& [key, value] : expected) total += value.second;
    num_pairs.push_back(total);
  }
  EXPECT_GT(num_pairs[0], num_pairs[1]);  // the diagonals were exercised
}

TEST(ContractPixelEdgesTest, UnitWeightsCountBoundaryPairsOfSuperpixels) {
  const Scene scene = ColourScene(9, 12);
  const auto sp = ComputeSuperpixels(scene.rgb, cv::Mat(), cv::Mat(), {});
  ASSERT_TRUE(sp.ok());
  PixelPairWeights ones;
  ones.right = cv::Mat::ones(kHeight, kWidth, CV_32FC1);
  ones.down = ones.right;
  ones.down_right = ones.right;
  ones.down_left = ones.right;
  const auto edges = ContractPixelEdges(sp->labels, sp->count, ones);
  ASSERT_TRUE(edges.ok());
  int64_t brute = 0;
  const cv::Mat& l = sp->labels;
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      if (x + 1 < kWidth && l.at<int32_t>(y, x + 1) != l.at<int32_t>(y, x)) ++brute;
      if (y + 1 < kHeight && l.at<int32_t>(y + 1, x) != l.at<int32_t>(y, x)) ++brute;
      if (x + 1 < kWidth && y + 1 < kHeight && l.at<int32_t>(y + 1, x + 1) != l.at<int32_t>(y, x))
        ++brute;
      if (x > 0 && y + 1 < kHeight && l.at<int32_t>(y + 1, x - 1) != l.at<int32_t>(y, x)) ++brute;
    }
  }
  int64_t total_pairs = 0;
  double total_weight = 0;
  for (size_t i = 0; i < edges->size(); ++i) {
    const SuperpixelEdge& e = (*edges)[i];
    EXPECT_LT(e.a, e.b);
    if (i > 0) {
      const SuperpixelEdge& p = (*edges)[i - 1];
      EXPECT_TRUE(p.a < e.a || (p.a == e.a && p.b < e.b));
    }
    total_pairs += e.pixel_pairs;
    total_weight += e.weight;
  }
  EXPECT_EQ(total_pairs, brute);
  EXPECT_EQ(total_weight, static_cast<double>(brute));  // sums of ones are exact
}

TEST(SumPerLabelTest, EqualsBruteForceAndCounts) {
  const cv::Mat labels = TinyLabels();
  const int count = 7;
  for (const int type : {CV_32FC1, CV_64FC1}) {
    const cv::Mat image = RandomImage(6, 7, type, 21);
    std::vector<double> expected(count, 0.0);
    std::vector<int> expected_counts(count, 0);
    for (int y = 0; y < 6; ++y) {
      for (int x = 0; x < 7; ++x) {
        const int l = labels.at<int32_t>(y, x);
        expected[l] += type == CV_32FC1 ? image.at<float>(y, x) : image.at<double>(y, x);
        ++expected_counts[l];
      }
    }
    const auto sums = SumPerLabel(labels, count, image);
    ASSERT_TRUE(sums.ok()) << sums.status().ToString();
    ASSERT_EQ(sums->size(), static_cast<size_t>(count));
    for (int l = 0; l < count; ++l) {
      EXPECT_NEAR((*sums)[l], expected[l], 1e-12 * std::max(1.0, std::abs(expected[l])));
    }
    const auto counts = PixelCountPerLabel(labels, count);
    ASSERT_TRUE(counts.ok());
    EXPECT_EQ(*counts, expected_counts);
  }
  EXPECT_EQ((*PixelCountPerLabel(labels, count))[5], 0);
}

TEST(MaskFromSelectionTest, RoundTrip) {
  const Scene scene = ColourScene(10, 12);
  const auto sp = ComputeSuperpixels(scene.rgb, cv::Mat(), cv::Mat(), {});
  ASSERT_TRUE(sp.ok());
  std::vector<uint8_t> selected(sp->count);
  Rng rng(31);
  for (uint8_t& s : selected) s = rng.Bernoulli(0.4) ? 1 : 0;
  const auto mask = MaskFromSelection(sp->labels, sp->count, selected);
  ASSERT_TRUE(mask.ok()) << mask.status().ToString();
  ASSERT_EQ(mask->type(), CV_8UC1);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      ASSERT_EQ(mask->at<uint8_t>(y, x), selected[sp->labels.at<int32_t>(y, x)] ? 255 : 0);
    }
  }
  // Back to the selection: the mean of the mask over each superpixel is exactly 0 or 255.
  cv::Mat mask_f;
  mask->convertTo(mask_f, CV_64FC1);
  const auto sums = SumPerLabel(sp->labels, sp->count, mask_f);
  const auto counts = PixelCountPerLabel(sp->labels, sp->count);
  ASSERT_TRUE(sums.ok() && counts.ok());
  for (int l = 0; l < sp->count; ++l) {
    ASSERT_GT((*counts)[l], 0);
    EXPECT_EQ((*sums)[l] / (*counts)[l], selected[l] ? 255.0 : 0.0) << "label " << l;
  }
}

void ExpectInvalid(const Status& status, const std::string& field) {
  EXPECT_TRUE(status.IsInvalidArgument()) << status.ToString();
  EXPECT_NE(status.message().find(field), std::string::npos)
      << "'" << status.message() << "' does not name " << field;
}

TEST(SuperpixelsTest, InvalidInputsNameTheField) {
  const Scene scene = ColourScene(12, 12);
  const cv::Mat depth(kHeight, kWidth, CV_32FC1, cv::Scalar(1.0));
  ExpectInvalid(ComputeSuperpixels(cv::Mat(), cv::Mat(), cv::Mat(), {}).status(), "rgb");
  cv::Mat grey;
  cv::cvtColor(scene.rgb, grey, cv::COLOR_RGB2GRAY);
  ExpectInvalid(ComputeSuperpixels(grey, cv::Mat(), cv::Mat(), {}).status(), "rgb");
  ExpectInvalid(ComputeSuperpixels(scene.rgb, depth(cv::Rect(0, 0, 100, 100)), cv::Mat(), {})
                    .status(),
                "depth");
  cv::Mat depth_mm;
  depth.convertTo(depth_mm, CV_16UC1, 1000.0);
  ExpectInvalid(ComputeSuperpixels(scene.rgb, depth_mm, cv::Mat(), {}).status(), "depth");
  cv::Mat negative = depth.clone();
  negative.at<float>(3, 4) = -1.0f;
  ExpectInvalid(ComputeSuperpixels(scene.rgb, negative, cv::Mat(), {}).status(), "depth");
  ExpectInvalid(ComputeSuperpixels(scene.rgb, depth, depth(cv::Rect(0, 0, 10, 10)), {}).status(),
                "boundary");

  const struct {
    SuperpixelOptions options;
    const char* field;
  } bad[] = {
      {{.region_size = 0}, "region_size"},
      {{.region_size = -3}, "region_size"},
      {{.compactness = 0.0}, "compactness"},
      {{.compactness = std::numeric_limits<double>::quiet_NaN()}, "compactness"},
      {{.depth_scale = -0.1}, "depth_scale"},
      {{.iterations = 0}, "iterations"},
      {{.min_size_fraction = -1.0}, "min_size_fraction"},
  };
  for (const auto& b : bad) {
    ExpectInvalid(b.options.Check(), b.field);
    ExpectInvalid(ComputeSuperpixels(scene.rgb, depth, cv::Mat(), b.options).status(), b.field);
  }
  EXPECT_TRUE(SuperpixelOptions{}.Check().ok());
}

TEST(ContractPixelEdgesTest, InvalidInputsNameTheField) {
  const cv::Mat labels = TinyLabels();
  PixelPairWeights weights;
  weights.right = cv::Mat::ones(6, 7, CV_32FC1);
  ExpectInvalid(ContractPixelEdges(labels, 0, weights).status(), "count");
  ExpectInvalid(ContractPixelEdges(labels, 6, weights).status(), "labels");  // label 6 >= 6
  cv::Mat labels_u8;
  labels.convertTo(labels_u8, CV_8UC1);
  ExpectInvalid(ContractPixelEdges(labels_u8, 7, weights).status(), "labels");
  PixelPairWeights wrong_size;
  wrong_size.down = cv::Mat::ones(7, 6, CV_32FC1);
  ExpectInvalid(ContractPixelEdges(labels, 7, wrong_size).status(), "weights.down");
  PixelPairWeights wrong_type;
  wrong_type.down_left = cv::Mat::ones(6, 7, CV_64FC1);
  ExpectInvalid(ContractPixelEdges(labels, 7, wrong_type).status(), "weights.down_left");

  ExpectInvalid(SumPerLabel(labels, 7, cv::Mat::ones(6, 7, CV_8UC1)).status(), "image");
  ExpectInvalid(SumPerLabel(labels, 7, cv::Mat::ones(5, 7, CV_32FC1)).status(), "image");
  ExpectInvalid(PixelCountPerLabel(labels, 3).status(), "labels");
  const std::vector<uint8_t> too_short(6, 1);
  ExpectInvalid(MaskFromSelection(labels, 7, too_short).status(), "selected");
}

}  // namespace
}  // namespace hs
