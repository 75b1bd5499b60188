// Intersection-over-union of gravity-aligned cuboids: the overlap measure detections are matched
// to ground truth with, and non-maximum suppression runs on.
//
// Because both boxes share the z axis, their intersection is a prism: (top-view convex polygon
// intersection) x (overlap of the z intervals). The polygon intersection is our own
// Sutherland-Hodgman clipping of one footprint by the other, with a tolerance so identical,
// touching and zero-area footprints give exact 1 / 0 answers and never NaN.
//
// Inputs are expected to pass ValidateCuboid(); a box with a non-finite field or a negative size
// gets IoU 0 with anything, and two zero-volume boxes have IoU 0 (an empty union).
//
// Thread-safety: pure functions, safe to call concurrently.
#pragma once

#include <span>
#include <vector>

#include <Eigen/Core>

#include "lib/geometry/cuboid.h"

namespace hs {

// Signed shoelace area: positive for a counter-clockwise polygon. Fewer than 3 vertices -> 0.
double PolygonSignedArea(std::span<const Eigen::Vector2d> polygon);

// The part of convex polygon `subject` inside convex polygon `clip`, both counter-clockwise.
// The result is convex and counter-clockwise; it may hold repeated or collinear vertices and is
// empty (or zero-area) when the polygons do not overlap. Clockwise input gives garbage.
std::vector<Eigen::Vector2d> ClipConvexPolygon(std::span<const Eigen::Vector2d> subject,
                                               std::span<const Eigen::Vector2d> clip);

// Area of the intersection of the two boxes' footprints (square metres).
double FootprintIntersectionArea(const Cuboid& a, const Cuboid& b);

// Volume of the intersection of the two boxes (cubic metres).
double IntersectionVolume(const Cuboid& a, const Cuboid& b);

// The axis-aligned room box around a cuboid, [lo, hi] per axis: a cheap test that skips pairs
// which cannot overlap before IoU3d.
struct RoomBox {
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
};
RoomBox BoundingRoomBox(const Cuboid& cuboid);
// True when the boxes are certainly disjoint (touching boxes are not).
bool Disjoint(const RoomBox& a, const RoomBox& b);

// Volume IoU in [0, 1]; symmetric in its arguments.
double IoU3d(const Cuboid& a, const Cuboid& b);

// Top-view (footprint) IoU in [0, 1], ignoring z.
double IoUTopView(const Cuboid& a, const Cuboid& b);

}  // namespace hs
