// Tests for cuboid IoU: exact hand-computed cases, degenerate inputs, symmetries and agreement
// with a Monte-Carlo estimate on random rotated pairs. Thread-safety: single-threaded.
#include "lib/geometry/iou3d.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

namespace hs {
namespace {

constexpr double kPi = std::numbers::pi;

Cuboid MakeBox(double cx, double cy, double cz, double sx, double sy, double sz, double yaw) {
  return Cuboid{Eigen::Vector3d(cx, cy, cz), Eigen::Vector3d(sx, sy, sz), yaw};
}

TEST(IoU3dTest, IdenticalBoxesGiveOne) {
  for (double yaw : {0.0, 0.3, kPi / 4, 1.0, 3.0}) {
    const Cuboid box = MakeBox(12.3, -45.6, 0.9, 1.2, 0.6, 0.8, yaw);
    EXPECT_NEAR(IoU3d(box, box), 1.0, 1e-12) << "yaw " << yaw;
    EXPECT_NEAR(IoUTopView(box, box), 1.0, 1e-12) << "yaw " << yaw;
  }
}

TEST(IoU3dTest, DisjointBoxesGiveZero) {
  const Cuboid a = MakeBox(0, 0, 0, 1, 1, 1, 0.2);
  EXPECT_EQ(IoU3d(a, MakeBox(5, 0, 0, 1, 1, 1, 0.7)), 0.0);
  // Overlapping footprints but separate heights.
  EXPECT_EQ(IoU3d(a, MakeBox(0, 0, 2, 1, 1, 1, 0.2)), 0.0);
  EXPECT_GT(IoUTopView(a, MakeBox(0, 0, 2, 1, 1, 1, 0.2)), 0.999);
  // Rotated boxes whose bounding rectangles overlap but whose footprints do not: a diamond
  // (45 degrees, half-diagonal 0.707) next to a unit square, 1.25 apart.
  EXPECT_EQ(IoU3d(MakeBox(0, 0, 0, 1, 1, 1, 0), MakeBox(0.9, 0.9, 0, 1, 1, 1, kPi / 4)), 0.0);
}

TEST(IoU3dTest, TouchingBoxesGiveZero) {
  const Cuboid a = MakeBox(0, 0, 0, 2, 2, 2, 0);
  EXPECT_NEAR(IoU3d(a, MakeBox(2, 0, 0, 2, 2, 2, 0)), 0.0, 1e-12);     // shared face
  EXPECT_NEAR(IoU3d(a, MakeBox(2, 2, 0, 2, 2, 2, 0)), 0.0, 1e-12);     // shared edge
  EXPECT_NEAR(IoU3d(a, MakeBox(0, 0, 2, 2, 2, 2, 0)), 0.0, 1e-12);     // stacked
}

TEST(IoU3dTest, HalfOverlapIsExact) {
  // 2x2x2 cubes shifted by 1 along x: intersection 1x2x2 = 4, union 8 + 8 - 4 = 12.
  const Cuboid a = MakeBox(0, 0, 0, 2, 2, 2, 0);
  EXPECT_NEAR(IoU3d(a, MakeBox(1, 0, 0, 2, 2, 2, 0)), 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(IntersectionVolume(a, MakeBox(1, 0, 0, 2, 2, 2, 0)), 4.0, 1e-12);
  EXPECT_NEAR(IoUTopView(a, MakeBox(1, 0, 0, 2, 2, 2, 0)), 1.0 / 3.0, 1e-12);
  // The same shift along z: footprints coincide, z overlap halves.
  EXPECT_NEAR(IoU3d(a, MakeBox(0, 0, 1, 2, 2, 2, 0)), 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(IoUTopView(a, MakeBox(0, 0, 1, 2, 2, 2, 0)), 1.0, 1e-12);
  // Shift along both x and y: intersection 1x1x2 = 2, union 14.
  EXPECT_NEAR(IoU3d(a, MakeBox(1, 1, 0, 2, 2, 2, 0)), 2.0 / 14.0, 1e-12);
}

TEST(IoU3dTest, NestedBoxesGiveVolumeRatio) {
  const Cuboid big = MakeBox(0, 0, 0, 2, 2, 2, 0.4);
  const Cuboid small = MakeBox(0.1, -0.1, 0.2, 0.5, 0.5, 0.5, 1.3);
  EXPECT_NEAR(IoU3d(big, small), small.Volume() / big.Volume(), 1e-12);
}

TEST(IoU3dTest, SquareAndItsFortyFiveDegreeTurnGiveOneOverRootTwo) {
  // The intersection is a regular octagon of area 2 (sqrt 2 - 1) s^2; IoU = 1 / sqrt 2.
  const Cuboid a = MakeBox(0.3, 0.3, 0, 1, 1, 1, 0);
  const Cuboid b = MakeBox(0.3, 0.3, 0, 1, 1, 1, kPi / 4);
  EXPECT_NEAR(FootprintIntersectionArea(a, b), 2.0 * (std::sqrt(2.0) - 1.0), 1e-12);
  EXPECT_NEAR(IoU3d(a, b), 1.0 / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(IoUTopView(a, b), 1.0 / std::sqrt(2.0), 1e-12);
}

TEST(IoU3dTest, DegenerateAndInvalidBoxesGiveZeroNotNaN) {
  const Cuboid a = MakeBox(0, 0, 0, 1, 1, 1, 0);
  const Cuboid flat = MakeBox(0, 0, 0, 1, 1, 0, 0);
  const Cuboid line = MakeBox(0, 0, 0, 1, 0, 1, 0.3);
  const Cuboid point = MakeBox(0, 0, 0, 0, 0, 0, 0);
  EXPECT_EQ(IoU3d(a, flat), 0.0);
  EXPECT_EQ(IoU3d(a, line), 0.0);
  EXPECT_EQ(IoU3d(a, point), 0.0);
  EXPECT_EQ(IoU3d(point, point), 0.0);
  EXPECT_EQ(IoU3d(flat, flat), 0.0);
  EXPECT_NEAR(IoUTopView(flat, flat), 1.0, 1e-12);
  EXPECT_EQ(IoUTopView(line, line), 0.0);
  EXPECT_EQ(IoU3d(a, MakeBox(0, 0, 0, 1, -1, 1, 0)), 0.0);
  EXPECT_EQ(IoU3d(a, MakeBox(std::nan(""), 0, 0, 1, 1, 1, 0)), 0.0);
  EXPECT_EQ(IoU3d(a, MakeBox(0, 0, 0, 1, 1, 1, INFINITY)), 0.0);
}

TEST(IoU3dTest, ClipConvexPolygonSquares) {
  const std::vector<Eigen::Vector2d> a = {{0, 0}, {2, 0}, {2, 2}, {0, 2}};
  const std::vector<Eigen::Vector2d> b = {{1, 1}, {3, 1}, {3, 3}, {1, 3}};
  EXPECT_NEAR(PolygonSignedArea(ClipConvexPolygon(a, b)), 1.0, 1e-12);
  EXPECT_NEAR(PolygonSignedArea(ClipConvexPolygon(a, a)), 4.0, 1e-12);
  const std::vector<Eigen::Vector2d> far = {{5, 5}, {6, 5}, {6, 6}, {5, 6}};
  EXPECT_NEAR(PolygonSignedArea(ClipConvexPolygon(a, far)), 0.0, 1e-12);
  // A triangle whose slanted sides leave [0,2]^2 above y = 2 keeps the band 1 <= y <= 2;
  // a wedge with apex (1,1) keeps the triangle (0,0), (2,0), (1,1).
  const std::vector<Eigen::Vector2d> tri = {{-1, 1}, {3, 1}, {1, 3}};
  EXPECT_NEAR(PolygonSignedArea(ClipConvexPolygon(tri, a)), 2.0, 1e-12);
  const std::vector<Eigen::Vector2d> wedge = {{-1, -1}, {3, -1}, {1, 1}};
  EXPECT_NEAR(PolygonSignedArea(ClipConvexPolygon(a, wedge)), 1.0, 1e-12);
  EXPECT_TRUE(ClipConvexPolygon(std::vector<Eigen::Vector2d>{{0, 0}, {1, 1}}, a).empty());
}

TEST(IoU3dTest, SymmetricAndQuarterTurnInvariant) {
  std::mt19937_64 rng(20130901);
  std::uniform_real_distribution<double> offset(-0.6, 0.6);
  std::uniform_real_distribution<double> extent(0.2, 1.5);
  std::uniform_real_distribution<double> angle(0.0, 2.0 * kPi);
  for (int trial = 0; trial < 200; ++trial) {
    const Cuboid a = MakeBox(offset(rng), offset(rng), offset(rng), extent(rng), extent(rng),
                             extent(rng), angle(rng));
    const Cuboid b = MakeBox(offset(rng), offset(rng), offset(rng), extent(rng), extent(rng),
                             extent(rng), angle(rng));
    const double iou = IoU3d(a, b);
    EXPECT_EQ(iou, IoU3d(b, a)) << "trial " << trial;  // bit-identical by construction
    EXPECT_EQ(IoUTopView(a, b), IoUTopView(b, a)) << "trial " << trial;
    EXPECT_GE(iou, 0.0);
    EXPECT_LE(iou, 1.0);
    // Turning a box by 90 degrees with swapped x/y sizes, or by 180 degrees, is the same solid.
    Cuboid a_quarter = a;
    a_quarter.yaw += kPi / 2;
    std::swap(a_quarter.size.x(), a_quarter.size.y());
    Cuboid b_half = b;
    b_half.yaw -= kPi;
    EXPECT_NEAR(IoU3d(a_quarter, b), iou, 1e-9) << "trial " << trial;
    EXPECT_NEAR(IoU3d(a, b_half), iou, 1e-9) << "trial " << trial;
    EXPECT_NEAR(IoU3d(Canonicalized(a), Canonicalized(b)), iou, 1e-9) << "trial " << trial;
    // Translating both boxes far away changes nothing.
    Cuboid a_far = a, b_far = b;
    a_far.centre += Eigen::Vector3d(1000.0, -2000.0, 3.0);
    b_far.centre += Eigen::Vector3d(1000.0, -2000.0, 3.0);
    EXPECT_NEAR(IoU3d(a_far, b_far), iou, 1e-9) << "trial " << trial;
  }
}

TEST(IoU3dTest, MatchesMonteCarloOnRandomRotatedPairs) {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> offset(-0.3, 0.3);
  std::uniform_real_distribution<double> extent(0.4, 1.5);
  std::uniform_real_distribution<double> angle(0.0, 2.0 * kPi);
  constexpr int kPairs = 12;
  constexpr int kSamples = 250000;
  int overlapping = 0;
  std::uniform_real_distribution<double> jitter(-0.1, 0.1);
  std::uniform_real_distribution<double> scale(0.8, 1.2);
  for (int pair = 0; pair < kPairs; ++pair) {
    const Cuboid a = MakeBox(offset(rng), offset(rng), 0.5 * offset(rng), extent(rng),
                             extent(rng), extent(rng), angle(rng));
    // Even pairs are independent (low IoU); odd pairs perturb `a` (high IoU, like a detection
    // against its ground truth).
    Cuboid b;
    if (pair % 2 == 0) {
      b = MakeBox(offset(rng), offset(rng), 0.5 * offset(rng), extent(rng), extent(rng),
                  extent(rng), angle(rng));
    } else {
      b = a;
      b.centre += Eigen::Vector3d(jitter(rng), jitter(rng), jitter(rng));
      b.size = b.size.cwiseProduct(Eigen::Vector3d(scale(rng), scale(rng), scale(rng)));
      b.yaw += 3.0 * jitter(rng);
    }
    Eigen::Vector3d lo = a.Corners()[0], hi = lo;
    for (const Cuboid* box : {&a, static_cast<const Cuboid*>(&b)}) {
      for (const auto& corner : box->Corners()) {
        lo = lo.cwiseMin(corner);
        hi = hi.cwiseMax(corner);
      }
    }
    std::uniform_real_distribution<double> ux(lo.x(), hi.x()), uy(lo.y(), hi.y()),
        uz(lo.z(), hi.z());
    int64_t in_a = 0, in_b = 0, in_both = 0;
    for (int i = 0; i < kSamples; ++i) {
      const Eigen::Vector3d p(ux(rng), uy(rng), uz(rng));
      const bool ia = a.Contains(p);
      const bool ib = b.Contains(p);
      in_a += ia;
      in_b += ib;
      in_both += ia && ib;
    }
    const double mc = static_cast<double>(in_both) / static_cast<double>(in_a + in_b - in_both);
    const double iou = IoU3d(a, b);
    std::printf("pair %2d: IoU3d %.4f  Monte-Carlo %.4f\n", pair, iou, mc);
    EXPECT_NEAR(iou, mc, 0.01) << "pair " << pair;
    if (iou > 0.05) ++overlapping;
  }
  // The pairs must exercise real rotated overlaps, not just empty intersections.
  EXPECT_GE(overlapping, kPairs / 2);
}

}  // namespace
}  // namespace hs
