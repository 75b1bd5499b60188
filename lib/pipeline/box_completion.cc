// Box completion. See box_completion.h.
#include "lib/pipeline/box_completion.h"

#include <cmath>
#include <limits>
#include <numbers>

namespace hs {

double SeenEmptyFraction(const Cuboid& region, const Eigen::Matrix3d& camera_from_room,
                         const Intrinsics& k, const DepthImage& measured) {
  constexpr int kSamples = 6;
  int in_view = 0, empty = 0;
  for (int i = 0; i < kSamples; ++i)
    for (int j = 0; j < kSamples; ++j)
      for (int l = 0; l < kSamples; ++l) {
        const Eigen::Vector3d f((i + 0.5) / kSamples - 0.5, (j + 0.5) / kSamples - 0.5,
                                (l + 0.5) / kSamples - 0.5);
        const Eigen::Vector3d p = camera_from_room * region.FromLocal(f.cwiseProduct(region.size));
        if (p.z() <= 0.1) continue;
        const int u = static_cast<int>(std::lround(k.fx * p.x() / p.z() + k.cx));
        const int v = static_cast<int>(std::lround(k.fy * p.y() / p.z() + k.cy));
        if (u < 0 || v < 0 || u >= measured.width || v >= measured.height) continue;
        const float z = measured.At(u, v);
        if (!IsValidDepth(z)) continue;
        ++in_view;
        if (z > p.z() + 0.03 + 0.02 * p.z()) ++empty;
      }
  return in_view == 0 ? 0.0 : static_cast<double>(empty) / in_view;
}

void ExtendToWalls(const holiscene::RoomLayout& layout, double snap, double max_free,
                   const Eigen::Matrix3d& camera_from_room, const Intrinsics& k,
                   const DepthImage& measured, Cuboid* box) {
  const double cos_square = std::cos(10.0 * std::numbers::pi / 180.0);
  for (const holiscene::WallPlane& wall : layout.walls()) {
    Eigen::Vector3d n(wall.normal().x(), wall.normal().y(), 0);
    if (n.norm() < 0.5) continue;
    n.normalize();
    double nearest = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& c : box->Corners()) nearest = std::min(nearest, n.dot(c));
    const double gap = nearest - wall.offset();  // the room side of a wall has n . p > offset
    if (!(gap > 0 && gap <= snap)) continue;
    const Eigen::Vector3d ax(std::cos(box->yaw), std::sin(box->yaw), 0);
    const Eigen::Vector3d ay(-std::sin(box->yaw), std::cos(box->yaw), 0);
    int axis;
    Eigen::Vector3d towards;  // the box axis that points at the wall
    if (std::abs(ax.dot(n)) >= cos_square) axis = 0, towards = ax.dot(n) < 0 ? ax : -ax;
    else if (std::abs(ay.dot(n)) >= cos_square) axis = 1, towards = ay.dot(n) < 0 ? ay : -ay;
    else continue;
    const double along = gap / -towards.dot(n);  // the gap measured along the box's axis
    Cuboid between = *box;
    between.size[axis] = along;
    between.centre = box->centre + towards * ((box->size[axis] + along) / 2);
    if (SeenEmptyFraction(between, camera_from_room, k, measured) > max_free) continue;
    box->size[axis] += along;
    box->centre += towards * (along / 2);
  }
}


void ExtendToFloor(double floor_height, double snap, double max_free,
                   const Eigen::Matrix3d& camera_from_room, const Intrinsics& k,
                   const DepthImage& measured, const ScenePoints& scene, int self, Cuboid* box) {
  const double gap = box->ZMin() - floor_height;
  if (!(gap > 0 && gap <= snap)) return;
  if (gap > 0.05) {
    Cuboid below = *box;
    below.size.z() = gap;
    below.centre.z() = floor_height + gap / 2;
    // Whatever is seen under the box, above floor level, other than the object itself, holds
    // it up (a monitor on a desk, a microwave on a counter).
    Cuboid support = below;
    support.size.x() *= 0.8;
    support.size.y() *= 0.8;
    support.size.z() = gap - 0.05;
    support.centre.z() = floor_height + 0.05 + support.size.z() / 2;
    // support.Contains for every scene point, its rotation computed once (the same arithmetic).
    const double c = std::cos(support.yaw), s = std::sin(support.yaw);
    const Eigen::Vector3d half = 0.5 * support.size;
    int under = 0;
    for (size_t i = 0; i < scene.points.size(); ++i) {
      const Eigen::Vector3d d = scene.points[i] - support.centre;
      if (scene.object[i] == self || !(std::abs(d.z()) <= half.z())) continue;
      if (std::abs(c * d.x() + s * d.y()) <= half.x() && std::abs(-s * d.x() + c * d.y()) <= half.y())
        ++under;
    }
    if (under >= 10) return;
    if (SeenEmptyFraction(below, camera_from_room, k, measured) > max_free) return;
  }
  box->size.z() += gap;
  box->centre.z() -= gap / 2;
}

}  // namespace hs
