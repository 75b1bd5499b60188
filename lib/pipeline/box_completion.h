// Completing a box fitted to the visible points of an object where the depth allows it: down
// to the floor it stands on, back to the wall it stands against, unless the depth shows the gap
// empty. The ground-truth cuboids and the candidate cuboids of the proposals use the same rules,
// so a candidate on the right segment comes out as its ground truth does.
// Thread-safety: pure functions.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "lib/geometry/cuboid.h"
#include "lib/geometry/point_cloud.h"
#include "schemas/geometry.pb.h"

namespace hs {

// Fraction of sample points of `region` seen empty: in front of the depth measured at the pixel
// they project to (by more than the sensor's noise). Points out of view, or whose pixel has no
// measurement, are unknown and not counted; 0 when none is in view.
double SeenEmptyFraction(const Cuboid& region, const Eigen::Matrix3d& camera_from_room,
                         const Intrinsics& k, const DepthImage& measured);

// Extends `box` to each wall one of its side faces is within `snap` metres of and square to
// (within 10 degrees), unless the gap between them is seen empty (more than `max_free` of it):
// what stands against a wall is seen from the front only, and the camera cannot see behind it.
void ExtendToWalls(const holiscene::RoomLayout& layout, double snap, double max_free,
                   const Eigen::Matrix3d& camera_from_room, const Intrinsics& k,
                   const DepthImage& measured, Cuboid* box);

struct ScenePoints {
  std::vector<Eigen::Vector3d> points;  // room frame
  std::vector<int> object;              // index of the object each was seen on, or -1
};
// (ExtendToFloor's `self` is the object index of the box being extended.)

// Extends `box` down to the floor when its bottom is at most `snap` above it, nothing of the
// scene is seen between them (the object does not stand on something else) and the space
// between them is not seen empty (more than `max_free` of it): furniture stands on the floor,
// and its lowest part is the part most often hidden.
void ExtendToFloor(double floor_height, double snap, double max_free,
                   const Eigen::Matrix3d& camera_from_room, const Intrinsics& k,
                   const DepthImage& measured, const ScenePoints& scene, int self, Cuboid* box);

}  // namespace hs
