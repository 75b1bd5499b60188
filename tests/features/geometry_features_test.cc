// Tests of lib/features/geometry_features.h: the ten features of known boxes beside known walls,
// and the hull average against a brute-force per-pixel average.
#include "lib/features/geometry_features.h"

#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

namespace hs {
namespace {

Cuboid Box(Eigen::Vector3d centre, Eigen::Vector3d size, double yaw) {
  Cuboid c;
  c.centre = centre;
  c.size = size;
  c.yaw = yaw;
  return c;
}

TEST(GeometryFeaturesTest, BoxBesideAWallHasTheExpectedValues) {
  // A 1.2 x 0.5 x 0.8 m box turned 3 degrees, its back 0.2 m in front of the wall y = 3 (normal
  // -y, pointing into the room: -y . p = -3), standing 0.05 m above the floor z = -1.4.
  const double yaw = 3.0 * std::numbers::pi / 180.0;
  RoomPlanes room;
  room.floor_height = -1.4;
  room.walls.push_back({Eigen::Vector3d(0, -1, 0), -3.0});
  room.walls.push_back({Eigen::Vector3d(1, 0, 0), -4.0});  // x = -4, far away
  // Place it so that its farthest footprint corner is at y = 2.8.
  Cuboid box = Box(Eigen::Vector3d(0.5, 0, -1.4 + 0.05 + 0.4), Eigen::Vector3d(1.2, 0.5, 0.8), yaw);
  double max_y = -1e9;
  for (const auto& c : box.Footprint()) max_y = std::max(max_y, c.y());
  box.centre.y() += 2.8 - max_y;

  const GeometryFeatures f = CuboidGeometryFeatures(box, room);
  EXPECT_NEAR(f[0], 0.8, 1e-12);
  EXPECT_NEAR(f[1], 1.2, 1e-12);
  EXPECT_NEAR(f[2], 0.5, 1e-12);
  EXPECT_NEAR(f[3], 2.4, 1e-12);
  EXPECT_NEAR(f[4], 0.8 / 1.2, 1e-12);
  EXPECT_NEAR(f[5], 0.6, 1e-12);
  EXPECT_NEAR(f[6], 0.48, 1e-12);
  EXPECT_NEAR(f[7], std::exp(-yaw / 0.1), 1e-9);
  EXPECT_NEAR(f[8], std::exp(-0.2 / 0.1), 1e-9);
  EXPECT_NEAR(f[9], std::exp(-0.05 / 0.1), 1e-9);
  ASSERT_EQ(GeometryFeatureNames().size(), static_cast<size_t>(kNumGeometryFeatures));
}

TEST(GeometryFeaturesTest, QuarterTurnsAndWallSidesAreTheSame) {
  RoomPlanes room;
  room.floor_height = -1;
  room.walls.push_back({Eigen::Vector3d(1, 0, 0), -2.0});  // the wall x = -2
  // Turned 88 degrees = 2 degrees off a quarter turn; crossing the wall: distance 0.
  const double yaw = 88.0 * std::numbers::pi / 180.0;
  const Cuboid box = Box(Eigen::Vector3d(-2, 0, -0.5), Eigen::Vector3d(1, 1, 1), yaw);
  const GeometryFeatures f = CuboidGeometryFeatures(box, room);
  EXPECT_NEAR(f[7], std::exp(-(2.0 * std::numbers::pi / 180.0) / 0.1), 1e-9);
  EXPECT_DOUBLE_EQ(f[8], 1.0);
  EXPECT_DOUBLE_EQ(f[9], 1.0);
}

TEST(GeometryFeaturesTest, NoWallGivesZeroesNotNaN) {
  RoomPlanes room;
  room.floor_height = -1.5;
  const GeometryFeatures f =
      CuboidGeometryFeatures(Box(Eigen::Vector3d(0, 2, -0.5), Eigen::Vector3d(0, 0.3, 0.2), 0), room);
  for (double v : f) EXPECT_TRUE(std::isfinite(v));
  EXPECT_EQ(f[7], 0.0);
  EXPECT_EQ(f[8], 0.0);
  EXPECT_NEAR(f[3], 0.3 / kMinSide, 1e-9);  // a zero side is floored
}

TEST(GeometryFeaturesTest, HullOfABoxInFrontCoversItsProjectedCorners) {
  const Intrinsics camera{259.4, 259.7, 159.5, 119.5, 320, 240};
  // Camera frame = room frame turned so that room +y is camera +z and room +z is camera -y.
  Eigen::Matrix3d camera_from_room;
  camera_from_room << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  const Cuboid box = Box(Eigen::Vector3d(0.2, 3, -0.6), Eigen::Vector3d(0.8, 0.6, 0.9), 0.3);
  const cv::Mat mask = ProjectedHullMask(box, camera_from_room, camera);
  ASSERT_EQ(mask.type(), CV_8UC1);
  int inside = 0;
  for (const Eigen::Vector3d& corner : box.Corners()) {
    const Eigen::Vector3d p = camera_from_room * corner;
    const int u = static_cast<int>(std::lround(camera.fx * p.x() / p.z() + camera.cx));
    const int v = static_cast<int>(std::lround(camera.fy * p.y() / p.z() + camera.cy));
    ASSERT_TRUE(u >= 0 && v >= 0 && u < 320 && v < 240);
    inside += mask.at<uint8_t>(v, u) != 0;
  }
  EXPECT_GE(inside, 6);  // hull corners lie on the outline: the rasteriser may leave an odd one
  const Eigen::Vector3d c = camera_from_room * box.centre;
  EXPECT_EQ(mask.at<uint8_t>(static_cast<int>(camera.fy * c.y() / c.z() + camera.cy),
                             static_cast<int>(camera.fx * c.x() / c.z() + camera.cx)),
            1);
  // Behind the camera: nothing.
  const Cuboid behind = Box(Eigen::Vector3d(0, -3, 0), Eigen::Vector3d(1, 1, 1), 0);
  EXPECT_EQ(cv::countNonZero(ProjectedHullMask(behind, camera_from_room, camera)), 0);
}

TEST(GeometryFeaturesTest, HullAverageEqualsBruteForcePerPixelAverage) {
  const Intrinsics camera{259.4, 259.7, 159.5, 119.5, 320, 240};
  Eigen::Matrix3d camera_from_room;
  camera_from_room << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  // A drawn frame: superpixels are 16x12 blocks with a jagged split inside each.
  cv::Mat labels(240, 320, CV_32SC1);
  const int bx = 20, by = 20;
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x) {
      const int block = (y / 12) * bx + x / 16;
      labels.at<int32_t>(y, x) = 2 * block + ((x % 16) > (y % 12) ? 1 : 0);
    }
  const int count = 2 * bx * by, classes = 5;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<float> scores(static_cast<size_t>(count) * classes);
  for (float& s : scores) s = u(rng);
  const Cuboid box = Box(Eigen::Vector3d(-0.3, 2.5, -0.4), Eigen::Vector3d(0.7, 0.5, 1.1), 0.7);
  const cv::Mat mask = ProjectedHullMask(box, camera_from_room, camera);
  ASSERT_GT(cv::countNonZero(mask), 1000);
  auto average = AverageOverMask(labels, count, scores, classes, mask);
  ASSERT_TRUE(average.ok()) << average.status().ToString();
  std::vector<double> brute(classes, 0.0);
  int64_t n = 0;
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x)
      if (mask.at<uint8_t>(y, x)) {
        ++n;
        for (int c = 0; c < classes; ++c)
          brute[c] += scores[static_cast<size_t>(labels.at<int32_t>(y, x)) * classes + c];
      }
  for (int c = 0; c < classes; ++c) EXPECT_NEAR((*average)[c], brute[c] / n, 1e-9);
}

TEST(GeometryFeaturesTest, HullAverageRejectsBadInput) {
  cv::Mat labels(4, 4, CV_32SC1, cv::Scalar(0));
  std::vector<float> scores(2, 0.5f);
  cv::Mat mask(4, 4, CV_8UC1, cv::Scalar(1));
  EXPECT_TRUE(AverageOverMask(labels, 1, scores, 2, mask).ok());
  auto wrong = AverageOverMask(labels, 1, std::vector<float>(3), 2, mask);
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("scores"), std::string::npos);
  labels.at<int32_t>(1, 1) = 5;
  auto out_of_range = AverageOverMask(labels, 1, scores, 2, mask);
  ASSERT_FALSE(out_of_range.ok());
  EXPECT_NE(out_of_range.status().message().find("labels"), std::string::npos);
  auto bad_mask = AverageOverMask(labels, 1, scores, 2, cv::Mat(3, 4, CV_8UC1));
  ASSERT_FALSE(bad_mask.ok());
  EXPECT_NE(bad_mask.status().message().find("mask"), std::string::npos);
}

}  // namespace
}  // namespace hs
