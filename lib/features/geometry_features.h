// The geometry of a cuboid in its room (Lin et al. 2013, Fig. 3), the input of the geometry
// unary's per-class RBF SVMs, and the projection of a cuboid into its image, which the
// segmentation unary averages superpixel scores over.
//
// The ten features, in this order, of a gravity-aligned cuboid in the room frame (+z up,
// metres; lib/geometry/cuboid.h):
//   0 height          size.z
//   1 long_width      max(size.x, size.y)
//   2 short_width     min(size.x, size.y)
//   3 aspect_horizontal  long / short (short floored at kMinSide)
//   4 aspect_vertical    height / long (long floored at kMinSide)
//   5 area            long * short (the footprint), m^2
//   6 volume          m^3
//   7 parallel_wall   exp(-angle / 0.1): angle (radians, in [0, pi/4]) between the box's sides
//                     and the nearest wall, modulo quarter turns
//   8 close_wall      exp(-distance / 0.1): distance (metres) from the box's footprint to the
//                     nearest wall plane (0 for a box touching or crossing it)
//   9 close_ground    exp(-distance / 0.1): |bottom - floor| (metres)
// The paper's figure prints exp without the minus; the minus is meant (the features are 1 for a
// box against the wall or on the floor and fall off within about 10 cm or 6 degrees).
// "Nearest wall" is the wall plane closest to the box's footprint; its angle gives feature 7.
// A frame with no wall found gets 0 for features 7 and 8 (as if every wall were infinitely far);
// without a floor found the layout's floor_height is its upper bound (the lowest points seen),
// used as the floor.
//
// Thread-safety: pure functions.
#pragma once

#include <array>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "lib/core/status.h"
#include "lib/geometry/cuboid.h"
#include "lib/geometry/point_cloud.h"

namespace hs {

inline constexpr int kNumGeometryFeatures = 10;
// Sides below this are taken as this in the aspect ratios. Metres.
inline constexpr double kMinSide = 0.01;

// A room's planes, as the layout stage finds them (room frame).
struct RoomPlanes {
  double floor_height = 0.0;  // the floor is z = floor_height
  // Vertical walls n . p = offset, n unit and horizontal, pointing into the room.
  std::vector<std::pair<Eigen::Vector3d, double>> walls;
};

using GeometryFeatures = std::array<double, kNumGeometryFeatures>;

GeometryFeatures CuboidGeometryFeatures(const Cuboid& cuboid, const RoomPlanes& room);
const std::vector<std::string>& GeometryFeatureNames();

// The convex hull of a cuboid's eight corners projected into an image of camera `camera`
// (pixel centres at integer coordinates, as lib/geometry/point_cloud.h), rasterised: CV_8UC1
// of camera.width x camera.height, 1 inside. camera_from_room maps room-frame vectors to the
// camera frame (the transpose of the layout's room_from_camera; both frames share the origin).
// Corners closer than 5 cm in front of the camera (or behind it) are moved onto the plane
// z = 5 cm along the ray from the box's centre, so a box reaching behind the camera still
// projects to its visible part's neighbourhood. An empty mask for a box wholly behind the
// camera.
cv::Mat ProjectedHullMask(const Cuboid& cuboid, const Eigen::Matrix3d& camera_from_room,
                          const Intrinsics& camera);

// Per class, the average of `scores` (count x classes, row-major: superpixel s, class l) over
// the pixels of `mask` (CV_8UC1, nonzero = inside), each superpixel weighted by its number of
// pixels inside the mask (the paper's definition of the segmentation potential). labels:
// CV_32SC1 of the mask's size, superpixel ids in [0, count). An empty mask (or one with no
// pixel inside) gives all zeros. InvalidArgument naming the argument on mismatched sizes or
// types, a label out of range.
StatusOr<std::vector<double>> AverageOverMask(const cv::Mat& labels, int count,
                                              std::span<const float> scores, int classes,
                                              const cv::Mat& mask);

}  // namespace hs
