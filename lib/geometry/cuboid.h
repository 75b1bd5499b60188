// Cuboid: a gravity-aligned 3D box in the ROOM frame, the shape every object hypothesis,
// ground-truth annotation and evaluation match in holiscene is expressed in.
//
// Frame: metres, +z up (gravity is -z). The box's own axes are the room's x and y turned by
// `yaw` radians counter-clockwise about +z (seen from above), and the room's z. `size` holds
// the FULL extents along the box's own x, y and z. A point p of the room is in the box's own
// frame at R(-yaw) * (p - centre).
//
// A box is symmetric under 90-degree turns with x and y sizes swapped, and under 180-degree
// turns; Canonicalized() picks one representative (yaw in [0, pi/2)) for comparisons.
//
// Thread-safety: a plain value type; all functions are pure and safe to call concurrently.
#pragma once

#include <array>
#include <string_view>

#include <Eigen/Core>

#include "lib/core/status.h"

namespace hs {

struct Cuboid {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // room frame, metres
  Eigen::Vector3d size = Eigen::Vector3d::Zero();    // full extents along own x, y, z; metres, >= 0
  double yaw = 0.0;                                  // radians, counter-clockwise about +z

  // Corners 0..3 are the bottom face (z = centre.z - size.z / 2), counter-clockwise seen from
  // above, starting at own-frame (-x/2, -y/2) then (+,-), (+,+), (-,+); corners 4..7 are the top
  // face in the same order, so corner i + 4 is straight above corner i.
  std::array<Eigen::Vector3d, 8> Corners() const;

  // The top-view (xy) outline: corners 0..3 projected, counter-clockwise (positive signed area).
  std::array<Eigen::Vector2d, 4> Footprint() const;

  double Volume() const { return size.x() * size.y() * size.z(); }
  double FootprintArea() const { return size.x() * size.y(); }
  double ZMin() const { return centre.z() - 0.5 * size.z(); }
  double ZMax() const { return centre.z() + 0.5 * size.z(); }

  // `point` (room frame) expressed in the box's own frame (origin at the centre).
  Eigen::Vector3d ToLocal(const Eigen::Vector3d& point) const;
  Eigen::Vector3d FromLocal(const Eigen::Vector3d& local) const;

  // True when `point` is inside or on the boundary grown by `margin` metres on every side
  // (a negative margin shrinks the box).
  bool Contains(const Eigen::Vector3d& point, double margin = 0.0) const;
};

// InvalidArgument unless every field is finite and every size is >= 0. `field` names the box in
// the message ("objects[3].cuboid: size.y is -0.2").
Status ValidateCuboid(const Cuboid& cuboid, std::string_view field);

// Wraps an angle into [0, 2*pi).
double WrapAngleTwoPi(double radians);

// The same solid with yaw brought into [0, pi/2) by quarter turns (x and y sizes swap on every
// odd quarter turn). Two boxes describe the same solid iff their canonical forms are equal
// (up to the tie at yaw ~ pi/2, which wraps to 0).
Cuboid Canonicalized(const Cuboid& cuboid);

// The cuboid in another gravity-aligned frame, p' = rotation * p + translation: the centre
// exactly, the yaw by the rotation's turn of the heading about the vertical (any tilt between
// the two frames is dropped, as a gravity-aligned box cannot carry it).
Cuboid MovedBy(const Cuboid& cuboid, const Eigen::Matrix3d& rotation,
               const Eigen::Vector3d& translation = Eigen::Vector3d::Zero());

}  // namespace hs
