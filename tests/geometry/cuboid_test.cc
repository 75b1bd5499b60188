// Tests for Cuboid: corner order, footprint orientation, containment, validation and the
// quarter-turn canonical form. Thread-safety: single-threaded test code.
#include "lib/geometry/cuboid.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <gtest/gtest.h>

#include "lib/geometry/iou3d.h"

namespace hs {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTol = 1e-12;

Cuboid MakeBox(double cx, double cy, double cz, double sx, double sy, double sz, double yaw) {
  return Cuboid{Eigen::Vector3d(cx, cy, cz), Eigen::Vector3d(sx, sy, sz), yaw};
}

TEST(CuboidTest, AxisAlignedCornersFollowDocumentedOrder) {
  const Cuboid box = MakeBox(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0);
  const auto corners = box.Corners();
  const Eigen::Vector3d expected[8] = {
      {0, 0, 0}, {2, 0, 0}, {2, 4, 0}, {0, 4, 0}, {0, 0, 6}, {2, 0, 6}, {2, 4, 6}, {0, 4, 6},
  };
  for (int i = 0; i < 8; ++i) {
    EXPECT_LT((corners[i] - expected[i]).norm(), kTol) << "corner " << i;
  }
}

TEST(CuboidTest, YawTurnsCornersCounterClockwise) {
  // A quarter turn maps own +x onto room +y.
  const Cuboid box = MakeBox(0.0, 0.0, 0.0, 2.0, 1.0, 1.0, kPi / 2);
  const auto corners = box.Corners();
  // Own (+1, -0.5) -> room (0.5, 1).
  EXPECT_LT((corners[1] - Eigen::Vector3d(0.5, 1.0, -0.5)).norm(), kTol);
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(corners[i + 4].x(), corners[i].x(), kTol);
    EXPECT_NEAR(corners[i + 4].y(), corners[i].y(), kTol);
    EXPECT_NEAR(corners[i + 4].z() - corners[i].z(), 1.0, kTol);
  }
}

TEST(CuboidTest, FootprintIsCounterClockwiseWithTheBoxArea) {
  for (double yaw : {0.0, 0.3, 1.2, 2.9, -0.7, 5.5}) {
    const Cuboid box = MakeBox(0.4, -1.1, 0.5, 1.2, 0.6, 0.8, yaw);
    const auto footprint = box.Footprint();
    EXPECT_NEAR(PolygonSignedArea(footprint), 1.2 * 0.6, 1e-12) << "yaw " << yaw;
    const auto corners = box.Corners();
    for (int i = 0; i < 4; ++i) {
      EXPECT_NEAR(footprint[i].x(), corners[i].x(), kTol);
      EXPECT_NEAR(footprint[i].y(), corners[i].y(), kTol);
    }
  }
}

TEST(CuboidTest, VolumeAndZRange) {
  const Cuboid box = MakeBox(0.0, 0.0, 1.0, 1.2, 0.6, 0.8, 0.4);
  EXPECT_NEAR(box.Volume(), 1.2 * 0.6 * 0.8, kTol);
  EXPECT_NEAR(box.FootprintArea(), 0.72, kTol);
  EXPECT_NEAR(box.ZMin(), 0.6, kTol);
  EXPECT_NEAR(box.ZMax(), 1.4, kTol);
}

TEST(CuboidTest, ContainsRespectsYawAndMargin) {
  const Cuboid box = MakeBox(1.0, 1.0, 0.5, 2.0, 0.2, 1.0, kPi / 4);
  EXPECT_TRUE(box.Contains(box.centre));
  // 0.9 m along the box's own x axis (the room diagonal) is inside; along room x it is not.
  const Eigen::Vector3d own_x(std::cos(kPi / 4), std::sin(kPi / 4), 0.0);
  EXPECT_TRUE(box.Contains(box.centre + 0.9 * own_x));
  EXPECT_FALSE(box.Contains(box.centre + Eigen::Vector3d(0.9, 0.0, 0.0)));
  EXPECT_FALSE(box.Contains(box.centre + 1.1 * own_x));
  EXPECT_TRUE(box.Contains(box.centre + 1.1 * own_x, 0.15));
  EXPECT_FALSE(box.Contains(box.centre + 0.9 * own_x, -0.15));
  EXPECT_FALSE(box.Contains(box.centre + Eigen::Vector3d(0, 0, 0.51)));
  // Corners are on the boundary; step them a hair towards the centre to dodge rounding.
  for (const auto& corner : box.Corners()) {
    EXPECT_TRUE(box.Contains(corner + 1e-9 * (box.centre - corner)));
  }
}

TEST(CuboidTest, LocalRoundTrip) {
  const Cuboid box = MakeBox(3.0, -2.0, 1.0, 1.0, 2.0, 3.0, 2.2);
  const Eigen::Vector3d p(0.3, 4.4, -1.0);
  EXPECT_LT((box.FromLocal(box.ToLocal(p)) - p).norm(), 1e-12);
}

TEST(CuboidTest, ValidateNamesTheField) {
  EXPECT_TRUE(ValidateCuboid(MakeBox(0, 0, 0, 1, 1, 1, 0), "box").ok());
  EXPECT_TRUE(ValidateCuboid(MakeBox(0, 0, 0, 0, 0, 0, 0), "box").ok());
  const Status negative = ValidateCuboid(MakeBox(0, 0, 0, 1, -0.2, 1, 0), "objects[3].cuboid");
  EXPECT_TRUE(negative.IsInvalidArgument());
  EXPECT_NE(negative.message().find("objects[3].cuboid: size.y"), std::string::npos)
      << negative.message();
  const Status nan_yaw = ValidateCuboid(MakeBox(0, 0, 0, 1, 1, 1, std::nan("")), "b");
  EXPECT_TRUE(nan_yaw.IsInvalidArgument());
  EXPECT_NE(nan_yaw.message().find("yaw"), std::string::npos);
  EXPECT_TRUE(ValidateCuboid(MakeBox(INFINITY, 0, 0, 1, 1, 1, 0), "b").IsInvalidArgument());
}

TEST(CuboidTest, CanonicalizedIsTheSameSolidWithYawInFirstQuarter) {
  for (double yaw : {0.0, 0.2, kPi / 2 + 0.2, kPi + 0.2, 1.5 * kPi + 0.2, -0.2, -kPi / 2 - 0.2,
                     7.0, 100.0}) {
    const Cuboid box = MakeBox(0.5, 0.5, 0.5, 1.2, 0.6, 0.8, yaw);
    const Cuboid canonical = Canonicalized(box);
    EXPECT_GE(canonical.yaw, 0.0);
    EXPECT_LT(canonical.yaw, kPi / 2);
    EXPECT_NEAR(IoU3d(box, canonical), 1.0, 1e-9) << "yaw " << yaw;
    // Every corner of one is a corner of the other.
    const auto a = box.Corners();
    const auto b = canonical.Corners();
    for (const auto& p : a) {
      double nearest = 1e9;
      for (const auto& q : b) nearest = std::min(nearest, (p - q).norm());
      EXPECT_LT(nearest, 1e-9) << "yaw " << yaw;
    }
  }
  const Cuboid odd = Canonicalized(MakeBox(0, 0, 0, 1.2, 0.6, 0.8, kPi / 2 + 0.2));
  EXPECT_NEAR(odd.yaw, 0.2, 1e-12);
  EXPECT_NEAR(odd.size.x(), 0.6, kTol);
  EXPECT_NEAR(odd.size.y(), 1.2, kTol);
  const Cuboid even = Canonicalized(MakeBox(0, 0, 0, 1.2, 0.6, 0.8, kPi + 0.2));
  EXPECT_NEAR(even.yaw, 0.2, 1e-12);
  EXPECT_NEAR(even.size.x(), 1.2, kTol);
}

TEST(CuboidTest, WrapAngleTwoPi) {
  EXPECT_NEAR(WrapAngleTwoPi(-0.5), 2 * kPi - 0.5, 1e-12);
  EXPECT_NEAR(WrapAngleTwoPi(2 * kPi + 0.5), 0.5, 1e-12);
  EXPECT_GE(WrapAngleTwoPi(-1e-20), 0.0);
  EXPECT_LT(WrapAngleTwoPi(-1e-20), 2 * kPi);
}

}  // namespace
}  // namespace hs
