// Tests for run-length masks (round trips, areas, boxes and intersections against brute force)
// and greedy non-maximum suppression: on random candidate sets, for both overlap measures, no
// two kept candidates overlap above the threshold and every dropped one is covered by an
// earlier kept one. Thread-safety: single-threaded.
#include "lib/segment/nms.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "lib/geometry/iou3d.h"

namespace hs {
namespace {

using Pixels = std::vector<uint8_t>;

// A random mask: a few filled rectangles plus salt noise, so runs of all lengths occur.
Pixels RandomPixels(std::mt19937& rng, int width, int height, double noise) {
  Pixels pixels(static_cast<size_t>(width) * height, 0);
  std::uniform_int_distribution<int> num_rects(0, 3);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const int rects = num_rects(rng);
  for (int r = 0; r < rects; ++r) {
    const int x0 = static_cast<int>(unit(rng) * width), y0 = static_cast<int>(unit(rng) * height);
    const int x1 = x0 + static_cast<int>(unit(rng) * (width - x0));
    const int y1 = y0 + static_cast<int>(unit(rng) * (height - y0));
    for (int y = y0; y <= std::min(y1, height - 1); ++y) {
      for (int x = x0; x <= std::min(x1, width - 1); ++x) pixels[y * width + x] = 1;
    }
  }
  for (auto& p : pixels) {
    if (unit(rng) < noise) p = p ? 0 : 7;  // any nonzero value is inside
  }
  return pixels;
}

Pixels Decoded(const RunLengthMask& mask) {
  Pixels out(static_cast<size_t>(mask.width) * mask.height, 99);
  DecodeMask(mask, out.data());
  return out;
}

Pixels Binarized(Pixels pixels) {
  for (auto& p : pixels) p = p ? 1 : 0;
  return pixels;
}

int64_t BruteIntersection(const Pixels& a, const Pixels& b) {
  int64_t n = 0;
  for (size_t i = 0; i < a.size(); ++i) n += (a[i] && b[i]) ? 1 : 0;
  return n;
}

double BruteIoU(const Pixels& a, const Pixels& b) {
  int64_t inter = 0, uni = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    inter += (a[i] && b[i]) ? 1 : 0;
    uni += (a[i] || b[i]) ? 1 : 0;
  }
  return uni == 0 ? 0.0 : static_cast<double>(inter) / uni;
}

RunLengthMask Rectangle(int width, int height, int x0, int y0, int x1, int y1) {
  Pixels pixels(static_cast<size_t>(width) * height, 0);
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) pixels[y * width + x] = 1;
  }
  return EncodeMask(pixels.data(), width, height);
}

Cuboid MakeBox(double cx, double cy, double cz, double sx, double sy, double sz, double yaw) {
  return Cuboid{Eigen::Vector3d(cx, cy, cz), Eigen::Vector3d(sx, sy, sz), yaw};
}

TEST(RunLengthMaskTest, SpecialMasksHaveCanonicalRuns) {
  const int w = 5, h = 3, n = w * h;
  Pixels zeros(n, 0), ones(n, 1), first(n, 0), last(n, 0);
  first[0] = 1;
  last[n - 1] = 1;
  EXPECT_EQ(EncodeMask(zeros.data(), w, h).runs, (std::vector<int32_t>{n}));
  EXPECT_EQ(EncodeMask(ones.data(), w, h).runs, (std::vector<int32_t>{0, n}));
  EXPECT_EQ(EncodeMask(first.data(), w, h).runs, (std::vector<int32_t>{0, 1, n - 1}));
  EXPECT_EQ(EncodeMask(last.data(), w, h).runs, (std::vector<int32_t>{n - 1, 1}));
  for (const Pixels* p : {&zeros, &ones, &first, &last}) {
    const RunLengthMask mask = EncodeMask(p->data(), w, h);
    EXPECT_TRUE(ValidateMask(mask, "mask").ok());
    EXPECT_EQ(Decoded(mask), *p);
  }
  EXPECT_EQ(MaskArea(EncodeMask(ones.data(), w, h)), n);
  EXPECT_EQ(MaskArea(EncodeMask(zeros.data(), w, h)), 0);

  const RunLengthMask empty = EncodeMask(nullptr, 0, 4);
  EXPECT_TRUE(empty.runs.empty());
  EXPECT_TRUE(ValidateMask(empty, "mask").ok());
  EXPECT_TRUE(MaskBoundingBox(empty).empty());
  EXPECT_EQ(MaskIoU(empty, empty), 0.0);

  const uint8_t one = 1;
  const RunLengthMask single = EncodeMask(&one, 1, 1);
  EXPECT_EQ(single.runs, (std::vector<int32_t>{0, 1}));
  EXPECT_EQ(MaskIoU(single, single), 1.0);
}

TEST(RunLengthMaskTest, RoundTripsRandomMasks) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 300; ++trial) {
    const int w = 1 + trial % 23, h = 1 + (trial * 7) % 17;
    const double noise = (trial % 4) * 0.1;
    const Pixels pixels = RandomPixels(rng, w, h, noise);
    const RunLengthMask mask = EncodeMask(pixels.data(), w, h);
    ASSERT_TRUE(ValidateMask(mask, "mask").ok()) << ValidateMask(mask, "mask").ToString();
    EXPECT_EQ(mask.width, w);
    EXPECT_EQ(mask.height, h);
    for (size_t i = 1; i < mask.runs.size(); ++i) EXPECT_GT(mask.runs[i], 0) << "trial " << trial;
    EXPECT_EQ(Decoded(mask), Binarized(pixels)) << "trial " << trial;
    const int64_t area = std::count_if(pixels.begin(), pixels.end(), [](uint8_t p) { return p; });
    EXPECT_EQ(MaskArea(mask), area);

    // Bounding box against brute force.
    PixelBox brute;
    brute.x_min = w;
    brute.y_min = h;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        if (!pixels[y * w + x]) continue;
        brute.x_min = std::min(brute.x_min, x);
        brute.x_max = std::max(brute.x_max, x);
        brute.y_min = std::min(brute.y_min, y);
        brute.y_max = std::max(brute.y_max, y);
      }
    }
    const PixelBox box = MaskBoundingBox(mask);
    if (area == 0) {
      EXPECT_TRUE(box.empty());
    } else {
      EXPECT_EQ(box.x_min, brute.x_min) << "trial " << trial;
      EXPECT_EQ(box.x_max, brute.x_max) << "trial " << trial;
      EXPECT_EQ(box.y_min, brute.y_min) << "trial " << trial;
      EXPECT_EQ(box.y_max, brute.y_max) << "trial " << trial;
    }
  }
}

TEST(RunLengthMaskTest, IntersectionEqualsBruteForce) {
  std::mt19937 rng(11);
  for (int trial = 0; trial < 200; ++trial) {
    const int w = 1 + trial % 31, h = 1 + (trial * 5) % 19;
    const Pixels a = RandomPixels(rng, w, h, 0.05 * (trial % 5));
    const Pixels b = RandomPixels(rng, w, h, 0.05 * ((trial + 2) % 5));
    RunLengthMask ma = EncodeMask(a.data(), w, h);
    const RunLengthMask mb = EncodeMask(b.data(), w, h);
    if (trial % 3 == 0 && ma.runs.size() >= 2) {
      // A non-canonical encoding of the same mask: split a run with a zero-length run between.
      const int32_t run = ma.runs[1];
      ma.runs.erase(ma.runs.begin() + 1);
      ma.runs.insert(ma.runs.begin() + 1, {run / 2, 0, run - run / 2});
      ASSERT_EQ(Decoded(ma), Binarized(a));
    }
    EXPECT_EQ(MaskIntersection(ma, mb), BruteIntersection(a, b)) << "trial " << trial;
    EXPECT_EQ(MaskIntersection(mb, ma), BruteIntersection(a, b)) << "trial " << trial;
    EXPECT_NEAR(MaskIoU(ma, mb), BruteIoU(a, b), 1e-15) << "trial " << trial;
  }
}

TEST(RunLengthMaskTest, ValidateNamesTheProblem) {
  RunLengthMask mask{3, 2, {2, 3}};
  Status s = ValidateMask(mask, "masks[4]");
  EXPECT_TRUE(s.IsInvalidArgument());
  EXPECT_NE(s.message().find("masks[4]"), std::string::npos) << s.message();
  mask.runs = {7, -1};
  s = ValidateMask(mask, "masks[4]");
  EXPECT_NE(s.message().find("runs[1]"), std::string::npos) << s.message();
  mask.runs = {6};
  EXPECT_TRUE(ValidateMask(mask, "masks[4]").ok());
}

// Checks the two properties that define greedy NMS, given the overlap of any pair.
template <typename Overlap>
void ExpectGreedyNmsProperties(const std::vector<double>& scores, const std::vector<int>& kept,
                               double threshold, Overlap overlap, const std::string& what) {
  const int n = static_cast<int>(scores.size());
  auto before = [&](int a, int b) {  // a is visited before b
    return scores[a] > scores[b] || (scores[a] == scores[b] && a < b);
  };
  std::vector<bool> is_kept(n, false);
  for (size_t i = 0; i < kept.size(); ++i) {
    ASSERT_GE(kept[i], 0);
    ASSERT_LT(kept[i], n);
    ASSERT_FALSE(is_kept[kept[i]]) << what << ": index kept twice";
    is_kept[kept[i]] = true;
    if (i > 0) {
      EXPECT_TRUE(before(kept[i - 1], kept[i])) << what << ": not in score order";
    }
  }
  for (size_t i = 0; i < kept.size(); ++i) {
    for (size_t j = i + 1; j < kept.size(); ++j) {
      EXPECT_LE(overlap(kept[i], kept[j]), threshold)
          << what << ": kept " << kept[i] << " and " << kept[j] << " overlap";
    }
  }
  for (int d = 0; d < n; ++d) {
    if (is_kept[d]) continue;
    bool covered = false;
    for (int k : kept) covered = covered || (before(k, d) && overlap(k, d) > threshold);
    EXPECT_TRUE(covered) << what << ": dropped " << d << " overlaps no earlier kept candidate";
  }
}

TEST(NmsTest, RegionOverlapKeepsExactlyWhatGreedyMay) {
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> tied_score(0, 9);
  for (int trial = 0; trial < 40; ++trial) {
    const int w = 24, h = 18, n = 5 + trial * 3;
    std::vector<Pixels> pixels;
    std::vector<RunLengthMask> masks;
    std::vector<double> scores;
    std::uniform_int_distribution<int> xs(0, w - 1), ys(0, h - 1);
    for (int i = 0; i < n; ++i) {
      if (i % 7 == 6) {
        pixels.push_back(RandomPixels(rng, w, h, 0.02));
      } else {  // a rectangle, so that many pairs overlap partly and many not at all
        const int x0 = xs(rng), y0 = ys(rng);
        const int x1 = std::min(w - 1, x0 + xs(rng) / 2), y1 = std::min(h - 1, y0 + ys(rng) / 2);
        Pixels p(w * h, 0);
        for (int y = y0; y <= y1; ++y) {
          for (int x = x0; x <= x1; ++x) p[y * w + x] = 1;
        }
        pixels.push_back(p);
      }
      masks.push_back(EncodeMask(pixels.back().data(), w, h));
      scores.push_back(trial % 2 ? tied_score(rng) : std::uniform_real_distribution<>(0, 1)(rng));
    }
    for (double threshold : {0.0, 0.3, 0.5, 0.8}) {
      NmsOptions options;
      options.threshold = threshold;
      const auto kept = NonMaximumSuppression(scores, NmsCandidates{.masks = masks}, options);
      ASSERT_TRUE(kept.ok()) << kept.status().ToString();
      ExpectGreedyNmsProperties(
          scores, *kept, threshold,
          [&](int a, int b) { return BruteIoU(pixels[a], pixels[b]); },
          "trial " + std::to_string(trial) + " threshold " + std::to_string(threshold));

      // Precomputed boxes give the same answer.
      std::vector<PixelBox> boxes;
      for (const auto& m : masks) boxes.push_back(MaskBoundingBox(m));
      const auto with_boxes = NonMaximumSuppression(
          scores, NmsCandidates{.masks = masks, .mask_boxes = boxes}, options);
      ASSERT_TRUE(with_boxes.ok());
      EXPECT_EQ(*with_boxes, *kept);

      // max_keep gives a prefix of the unlimited answer.
      for (int max_keep : {1, 2, 5}) {
        options.max_keep = max_keep;
        const auto limited = NonMaximumSuppression(scores, NmsCandidates{.masks = masks}, options);
        ASSERT_TRUE(limited.ok());
        const size_t want = std::min<size_t>(max_keep, kept->size());
        ASSERT_EQ(limited->size(), want);
        EXPECT_TRUE(std::equal(limited->begin(), limited->end(), kept->begin()));
      }
    }
  }
}

TEST(NmsTest, CuboidOverlapKeepsExactlyWhatGreedyMay) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> pos(0.0, 3.0), size(0.2, 1.5), yaw(0.0, 3.2);
  std::uniform_int_distribution<int> tied_score(0, 5);
  for (int trial = 0; trial < 30; ++trial) {
    const int n = 5 + trial * 4;
    std::vector<Cuboid> cuboids;
    std::vector<double> scores;
    for (int i = 0; i < n; ++i) {
      if (i > 0 && i % 4 == 0) {  // a perturbed copy, for high overlaps
        Cuboid c = cuboids[i - 1];
        c.centre.x() += 0.1 * size(rng);
        c.yaw += 0.05 * yaw(rng);
        cuboids.push_back(c);
      } else {
        cuboids.push_back(
            MakeBox(pos(rng), pos(rng), 0.5 * pos(rng), size(rng), size(rng), size(rng), yaw(rng)));
      }
      scores.push_back(trial % 2 ? tied_score(rng) : std::uniform_real_distribution<>(0, 1)(rng));
    }
    for (double threshold : {0.0, 0.25, 0.5, 0.7}) {
      NmsOptions options;
      options.overlap = NmsOverlap::kCuboidIoU3d;
      options.threshold = threshold;
      const auto kept = NonMaximumSuppression(scores, NmsCandidates{.cuboids = cuboids}, options);
      ASSERT_TRUE(kept.ok()) << kept.status().ToString();
      ExpectGreedyNmsProperties(
          scores, *kept, threshold,
          [&](int a, int b) { return IoU3d(cuboids[a], cuboids[b]); },
          "trial " + std::to_string(trial) + " threshold " + std::to_string(threshold));
      options.max_keep = 3;
      const auto limited =
          NonMaximumSuppression(scores, NmsCandidates{.cuboids = cuboids}, options);
      ASSERT_TRUE(limited.ok());
      EXPECT_EQ(limited->size(), std::min<size_t>(3, kept->size()));
      EXPECT_TRUE(std::equal(limited->begin(), limited->end(), kept->begin()));
    }
  }
}

TEST(NmsTest, TiedScoresAreBrokenByIndex) {
  const int w = 10, h = 10;
  const RunLengthMask left = Rectangle(w, h, 0, 0, 4, 9);
  const RunLengthMask right = Rectangle(w, h, 5, 0, 9, 9);
  // 0 and 2 are the same region; 1 is disjoint from both.
  const std::vector<RunLengthMask> masks = {left, right, left, right};
  const std::vector<double> scores = {1.0, 1.0, 1.0, 2.0};
  const auto kept = NonMaximumSuppression(scores, NmsCandidates{.masks = masks}, NmsOptions{});
  ASSERT_TRUE(kept.ok());
  EXPECT_EQ(*kept, (std::vector<int>{3, 0}));
  for (int repeat = 0; repeat < 3; ++repeat) {
    EXPECT_EQ(*NonMaximumSuppression(scores, NmsCandidates{.masks = masks}, NmsOptions{}), *kept);
  }
  // Infinite scores are fine and sort as expected.
  const std::vector<double> inf_scores = {-std::numeric_limits<double>::infinity(), 0.0, 0.0,
                                          std::numeric_limits<double>::infinity()};
  EXPECT_EQ(*NonMaximumSuppression(inf_scores, NmsCandidates{.masks = masks}, NmsOptions{}),
            (std::vector<int>{3, 2}));
  // Empty input, empty output.
  const auto none = NonMaximumSuppression({}, NmsCandidates{}, NmsOptions{});
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->empty());
}

TEST(NmsTest, ThresholdIsStrictAndOneKeepsAll) {
  // Two 3x1x1 boxes offset by 1: intersection 2, union 4, IoU exactly 0.5.
  const std::vector<Cuboid> cuboids = {MakeBox(0, 0, 0, 3, 1, 1, 0), MakeBox(1, 0, 0, 3, 1, 1, 0)};
  ASSERT_EQ(IoU3d(cuboids[0], cuboids[1]), 0.5);
  const std::vector<double> scores = {0.9, 0.8};
  NmsOptions options;
  options.overlap = NmsOverlap::kCuboidIoU3d;
  EXPECT_EQ(*NonMaximumSuppression(scores, NmsCandidates{.cuboids = cuboids}, options),
            (std::vector<int>{0, 1}));
  options.threshold = 0.49;
  EXPECT_EQ(*NonMaximumSuppression(scores, NmsCandidates{.cuboids = cuboids}, options),
            (std::vector<int>{0}));
  const std::vector<Cuboid> same = {cuboids[0], cuboids[0]};
  options.threshold = 1.0;
  EXPECT_EQ(*NonMaximumSuppression(scores, NmsCandidates{.cuboids = same}, options),
            (std::vector<int>{0, 1}));
}

TEST(NmsTest, CustomOverlapFunction) {
  const std::vector<double> scores = {0.1, 0.9, 0.5};
  // Everything overlaps everything: only the best is kept.
  const auto kept = NonMaximumSuppression(
      scores, OverlapFn([](int, int) { return 1.0; }), NmsOptions{});
  ASSERT_TRUE(kept.ok());
  EXPECT_EQ(*kept, (std::vector<int>{1}));
  EXPECT_TRUE(
      NonMaximumSuppression(scores, OverlapFn(), NmsOptions{}).status().IsInvalidArgument());
}

TEST(NmsTest, ErrorsNameTheField) {
  const RunLengthMask a = Rectangle(4, 4, 0, 0, 1, 1);
  const std::vector<RunLengthMask> masks = {a, a};
  const std::vector<double> scores = {1.0, 0.5};
  auto message = [](const StatusOr<std::vector<int>>& r) {
    EXPECT_FALSE(r.ok());
    EXPECT_TRUE(r.status().IsInvalidArgument());
    return r.status().message();
  };
  auto has = [](const std::string& message, const std::string& part) {
    return message.find(part) != std::string::npos;
  };

  NmsOptions options;
  for (double bad : {-0.1, 1.5, std::numeric_limits<double>::quiet_NaN()}) {
    options.threshold = bad;
    EXPECT_TRUE(has(message(NonMaximumSuppression(scores, NmsCandidates{.masks = masks}, options)),
                    "NmsOptions.threshold"));
  }
  options = NmsOptions{};
  options.max_keep = -1;
  EXPECT_TRUE(has(message(NonMaximumSuppression(scores, NmsCandidates{.masks = masks}, options)),
                  "max_keep"));
  options = NmsOptions{};

  const std::vector<double> nan_scores = {1.0, std::numeric_limits<double>::quiet_NaN()};
  EXPECT_TRUE(
      has(message(NonMaximumSuppression(nan_scores, NmsCandidates{.masks = masks}, options)),
          "scores[1] is NaN"));

  const std::vector<double> three = {1.0, 0.5, 0.2};
  EXPECT_TRUE(has(message(NonMaximumSuppression(three, NmsCandidates{.masks = masks}, options)),
                  "2 masks for 3 scores"));

  const std::vector<RunLengthMask> mixed = {a, Rectangle(5, 4, 0, 0, 1, 1)};
  EXPECT_TRUE(has(message(NonMaximumSuppression(scores, NmsCandidates{.masks = mixed}, options)),
                  "masks[1] is 5 x 4 but masks[0] is 4 x 4"));

  RunLengthMask broken = a;
  broken.runs.push_back(3);
  const std::vector<RunLengthMask> bad_runs = {a, broken};
  EXPECT_TRUE(has(message(NonMaximumSuppression(scores, NmsCandidates{.masks = bad_runs}, options)),
                  "masks[1]"));

  const std::vector<PixelBox> one_box = {MaskBoundingBox(a)};
  EXPECT_TRUE(has(message(NonMaximumSuppression(
                      scores, NmsCandidates{.masks = masks, .mask_boxes = one_box}, options)),
                  "mask_boxes"));

  options.overlap = NmsOverlap::kCuboidIoU3d;
  EXPECT_TRUE(has(message(NonMaximumSuppression(scores, NmsCandidates{.masks = masks}, options)),
                  "0 cuboids for 2 scores"));
  std::vector<Cuboid> cuboids = {MakeBox(0, 0, 0, 1, 1, 1, 0), MakeBox(0, 0, 0, 1, 1, 1, 0)};
  cuboids[1].centre.y() = std::numeric_limits<double>::infinity();
  const NmsCandidates by_cuboid{.cuboids = cuboids};
  EXPECT_TRUE(has(message(NonMaximumSuppression(scores, by_cuboid, options)), "cuboids[1]"));
  options.overlap = static_cast<NmsOverlap>(7);
  EXPECT_TRUE(
      has(message(NonMaximumSuppression(scores, by_cuboid, options)), "NmsOptions.overlap"));
}

}  // namespace
}  // namespace hs
