// Tests for base recall versus K: hand-made frames with known curves, the strict IoU
// threshold, monotonicity on random frames (against a brute-force count per K), frames
// without candidates or objects, and errors naming the frame and index.
// Thread-safety: single-threaded.
#include "lib/eval/recall.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "lib/geometry/iou3d.h"

namespace hs {
namespace {

Cuboid MakeBox(double cx, double cy, double cz, double sx, double sy, double sz, double yaw = 0) {
  return Cuboid{Eigen::Vector3d(cx, cy, cz), Eigen::Vector3d(sx, sy, sz), yaw};
}

Cuboid UnitBoxAt(double x, double y = 0) { return MakeBox(x, y, 0.5, 1, 1, 1); }

TEST(RecallTest, ObjectRecalledOnlyAtRankThree) {
  const Cuboid truth = UnitBoxAt(0);
  RecallFrame frame;
  frame.truth = {truth};
  frame.ranked_candidates = {UnitBoxAt(5), UnitBoxAt(0.8), UnitBoxAt(0.1), truth};
  RecallOptions options;
  options.max_k = 6;
  const auto curve = ComputeBaseRecall(std::vector<RecallFrame>{frame}, options);
  ASSERT_TRUE(curve.ok()) << curve.status().ToString();
  EXPECT_EQ(curve->frames, 1);
  EXPECT_EQ(curve->objects, 1);
  EXPECT_FALSE(curve->no_objects);
  EXPECT_EQ(curve->k, (std::vector<int>{1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(curve->recall, (std::vector<double>{0, 0, 1, 1, 1, 1}));
  EXPECT_EQ(curve->recalled, (std::vector<int>{0, 0, 1, 1, 1, 1}));
  EXPECT_EQ(curve->recall_all_candidates, 1.0);
  EXPECT_EQ(curve->mean_candidates_per_frame, 4.0);
  EXPECT_EQ(curve->mean_candidates_per_frame_capped, 4.0);
  ASSERT_EQ(curve->per_object.size(), 1u);
  EXPECT_EQ(curve->per_object[0].first_recalled_rank, 3);
  EXPECT_NEAR(curve->per_object[0].best_iou, 1.0, 1e-12);
  EXPECT_EQ(curve->per_object[0].best_rank, 4);
}

TEST(RecallTest, TwoFramesGiveFractions) {
  RecallFrame a, b;
  a.truth = {UnitBoxAt(0), UnitBoxAt(10)};
  a.ranked_candidates = {UnitBoxAt(0), UnitBoxAt(3), UnitBoxAt(10.05)};  // recalls at 1 and 3
  b.truth = {UnitBoxAt(0, 5), UnitBoxAt(20)};
  b.ranked_candidates = {UnitBoxAt(0, 5.1)};  // recalls the first at 1; the second never
  RecallOptions options;
  options.max_k = 2;
  const auto curve = ComputeBaseRecall(std::vector<RecallFrame>{a, b}, options);
  ASSERT_TRUE(curve.ok());
  EXPECT_EQ(curve->objects, 4);
  EXPECT_EQ(curve->recall, (std::vector<double>{0.5, 0.5}));
  EXPECT_EQ(curve->recall_all_candidates, 0.75);  // the rank-3 recall lies beyond max_k
  EXPECT_EQ(curve->mean_candidates_per_frame, 2.0);
  EXPECT_EQ(curve->mean_candidates_per_frame_capped, 1.5);
  ASSERT_EQ(curve->per_object.size(), 4u);
  EXPECT_EQ(curve->per_object[1].frame, 0);
  EXPECT_EQ(curve->per_object[1].index, 1);
  EXPECT_EQ(curve->per_object[1].first_recalled_rank, 3);
  EXPECT_EQ(curve->per_object[3].frame, 1);
  EXPECT_EQ(curve->per_object[3].first_recalled_rank, -1);
  EXPECT_EQ(curve->per_object[3].best_iou, 0.0);
  EXPECT_EQ(curve->per_object[3].best_rank, 1);
}

TEST(RecallTest, ThresholdIsStrict) {
  // Unit boxes offset by 1/3 along x: intersection 2/3, union 4/3. In floating point that IoU
  // may land a hair off 0.5, so the exact case uses 3x1x1 boxes offset by 1: 2 / 4 exactly.
  const Cuboid a = MakeBox(0, 0, 0, 3, 1, 1), b = MakeBox(1, 0, 0, 3, 1, 1);
  ASSERT_EQ(IoU3d(a, b), 0.5);
  EXPECT_NEAR(IoU3d(UnitBoxAt(0), UnitBoxAt(1.0 / 3.0)), 0.5, 1e-12);
  RecallFrame frame;
  frame.truth = {a};
  frame.ranked_candidates = {b};
  RecallOptions options;
  options.max_k = 1;
  auto curve = ComputeBaseRecall(std::vector<RecallFrame>{frame}, options);
  ASSERT_TRUE(curve.ok());
  EXPECT_EQ(curve->recall[0], 0.0);
  EXPECT_EQ(curve->per_object[0].best_iou, 0.5);
  EXPECT_EQ(curve->per_object[0].first_recalled_rank, -1);
  options.iou_threshold = 0.49;
  curve = ComputeBaseRecall(std::vector<RecallFrame>{frame}, options);
  ASSERT_TRUE(curve.ok());
  EXPECT_EQ(curve->recall[0], 1.0);
}

TEST(RecallTest, MonotoneInKAndEqualToBruteForce) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> pos(0.0, 2.0), size(0.3, 1.2), yaw(0.0, 3.2);
  std::uniform_int_distribution<int> count(0, 12);
  std::vector<RecallFrame> frames(25);
  for (RecallFrame& frame : frames) {
    const int objects = count(rng) / 2, candidates = count(rng) * 3;
    for (int i = 0; i < objects; ++i) {
      frame.truth.push_back(MakeBox(pos(rng), pos(rng), 0.5, size(rng), size(rng), 1, yaw(rng)));
    }
    for (int i = 0; i < candidates; ++i) {
      if (!frame.truth.empty() && i % 3 == 0) {  // a jittered copy of an object
        Cuboid c = frame.truth[i % frame.truth.size()];
        c.centre.x() += 0.3 * (pos(rng) - 1.0);
        c.size.y() *= 0.6 + 0.4 * pos(rng);
        frame.ranked_candidates.push_back(c);
      } else {
        frame.ranked_candidates.push_back(
            MakeBox(pos(rng), pos(rng), 0.5, size(rng), size(rng), 1, yaw(rng)));
      }
    }
  }
  RecallOptions options;
  options.max_k = 40;
  const auto curve = ComputeBaseRecall(frames, options);
  ASSERT_TRUE(curve.ok());
  ASSERT_GT(curve->objects, 0);
  for (int k = 1; k <= options.max_k; ++k) {
    if (k > 1) {
      EXPECT_GE(curve->recall[k - 1], curve->recall[k - 2]) << "k " << k;
    }
    int brute = 0;
    for (const RecallFrame& frame : frames) {
      for (const Cuboid& truth : frame.truth) {
        bool hit = false;
        for (int c = 0; c < k && c < static_cast<int>(frame.ranked_candidates.size()); ++c) {
          hit = hit || IoU3d(truth, frame.ranked_candidates[c]) > options.iou_threshold;
        }
        brute += hit ? 1 : 0;
      }
    }
    EXPECT_EQ(curve->recalled[k - 1], brute) << "k " << k;
    EXPECT_DOUBLE_EQ(curve->recall[k - 1], static_cast<double>(brute) / curve->objects);
  }
  EXPECT_GT(curve->recall.back(), 0.0);
  EXPECT_LE(curve->recall.back(), curve->recall_all_candidates);
}

TEST(RecallTest, FramesWithoutCandidatesOrObjects) {
  RecallFrame no_candidates;
  no_candidates.truth = {UnitBoxAt(0)};
  RecallFrame no_truth;
  no_truth.ranked_candidates = {UnitBoxAt(0), UnitBoxAt(1), UnitBoxAt(2)};
  auto curve = ComputeBaseRecall(std::vector<RecallFrame>{no_candidates, no_truth}, {});
  ASSERT_TRUE(curve.ok());
  EXPECT_EQ(curve->objects, 1);
  EXPECT_EQ(curve->recall.size(), 50u);
  for (double r : curve->recall) EXPECT_EQ(r, 0.0);
  EXPECT_EQ(curve->per_object[0].best_rank, -1);
  EXPECT_EQ(curve->per_object[0].first_recalled_rank, -1);
  EXPECT_EQ(curve->mean_candidates_per_frame, 1.5);

  curve = ComputeBaseRecall(std::vector<RecallFrame>{no_truth}, {});
  ASSERT_TRUE(curve.ok());
  EXPECT_TRUE(curve->no_objects);
  EXPECT_EQ(curve->objects, 0);
  for (double r : curve->recall) EXPECT_EQ(r, 0.0);  // not NaN
  EXPECT_EQ(curve->recall_all_candidates, 0.0);

  curve = ComputeBaseRecall({}, {});
  ASSERT_TRUE(curve.ok());
  EXPECT_EQ(curve->frames, 0);
  EXPECT_TRUE(curve->no_objects);
  EXPECT_EQ(curve->mean_candidates_per_frame, 0.0);
}

TEST(RecallTest, ErrorsNameFrameAndIndex) {
  std::vector<RecallFrame> frames(3);
  frames[0].truth = {UnitBoxAt(0)};
  frames[2].truth = {UnitBoxAt(0)};
  frames[2].ranked_candidates = {UnitBoxAt(0), UnitBoxAt(1)};
  frames[2].ranked_candidates[1].size.x() = std::numeric_limits<double>::quiet_NaN();
  auto curve = ComputeBaseRecall(frames, {});
  ASSERT_FALSE(curve.ok());
  EXPECT_TRUE(curve.status().IsInvalidArgument());
  EXPECT_NE(curve.status().message().find("frames[2].ranked_candidates[1]"), std::string::npos)
      << curve.status().message();

  frames[2].ranked_candidates[1] = UnitBoxAt(1);
  frames[0].truth[0].centre.z() = std::numeric_limits<double>::infinity();
  curve = ComputeBaseRecall(frames, {});
  ASSERT_FALSE(curve.ok());
  EXPECT_NE(curve.status().message().find("frames[0].truth[0]"), std::string::npos)
      << curve.status().message();

  frames[0].truth[0] = UnitBoxAt(0);
  RecallOptions options;
  options.max_k = 0;
  EXPECT_NE(ComputeBaseRecall(frames, options).status().message().find("RecallOptions.max_k"),
            std::string::npos);
  options = RecallOptions{};
  options.iou_threshold = 1.5;
  EXPECT_NE(
      ComputeBaseRecall(frames, options).status().message().find("RecallOptions.iou_threshold"),
      std::string::npos);
}

}  // namespace
}  // namespace hs
