// Cuboid: gravity-aligned room-frame box. See cuboid.h. Thread-safety: pure functions.
#include "lib/geometry/cuboid.h"

#include <cmath>
#include <numbers>
#include <string>

namespace hs {

namespace {

// Own-frame corner signs in the documented order (bottom CCW, then top CCW).
constexpr std::array<std::array<double, 3>, 8> kCornerSigns = {{
    {-1, -1, -1}, {+1, -1, -1}, {+1, +1, -1}, {-1, +1, -1},
    {-1, -1, +1}, {+1, -1, +1}, {+1, +1, +1}, {-1, +1, +1},
}};

}  // namespace

std::array<Eigen::Vector3d, 8> Cuboid::Corners() const {
  std::array<Eigen::Vector3d, 8> corners;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d local(0.5 * kCornerSigns[i][0] * size.x(),
                                0.5 * kCornerSigns[i][1] * size.y(),
                                0.5 * kCornerSigns[i][2] * size.z());
    corners[i] = FromLocal(local);
  }
  return corners;
}

std::array<Eigen::Vector2d, 4> Cuboid::Footprint() const {
  const double c = std::cos(yaw);
  const double s = std::sin(yaw);
  std::array<Eigen::Vector2d, 4> footprint;
  for (int i = 0; i < 4; ++i) {
    const double lx = 0.5 * kCornerSigns[i][0] * size.x();
    const double ly = 0.5 * kCornerSigns[i][1] * size.y();
    footprint[i] = Eigen::Vector2d(centre.x() + c * lx - s * ly, centre.y() + s * lx + c * ly);
  }
  return footprint;
}

Eigen::Vector3d Cuboid::ToLocal(const Eigen::Vector3d& point) const {
  const double c = std::cos(yaw);
  const double s = std::sin(yaw);
  const Eigen::Vector3d d = point - centre;
  return Eigen::Vector3d(c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z());
}

Eigen::Vector3d Cuboid::FromLocal(const Eigen::Vector3d& local) const {
  const double c = std::cos(yaw);
  const double s = std::sin(yaw);
  return centre + Eigen::Vector3d(c * local.x() - s * local.y(), s * local.x() + c * local.y(),
                                  local.z());
}

bool Cuboid::Contains(const Eigen::Vector3d& point, double margin) const {
  const Eigen::Vector3d local = ToLocal(point);
  return std::abs(local.x()) <= 0.5 * size.x() + margin &&
         std::abs(local.y()) <= 0.5 * size.y() + margin &&
         std::abs(local.z()) <= 0.5 * size.z() + margin;
}

Status ValidateCuboid(const Cuboid& cuboid, std::string_view field) {
  static constexpr const char* kAxis[3] = {"x", "y", "z"};
  for (int k = 0; k < 3; ++k) {
    if (!std::isfinite(cuboid.centre[k])) {
      return Status::InvalidArgument(std::string(field) + ": centre." + kAxis[k] +
                                     " is not finite");
    }
    if (!std::isfinite(cuboid.size[k]) || cuboid.size[k] < 0.0) {
      return Status::InvalidArgument(std::string(field) + ": size." + kAxis[k] + " is " +
                                     std::to_string(cuboid.size[k]) +
                                     ", want a finite value >= 0");
    }
  }
  if (!std::isfinite(cuboid.yaw)) {
    return Status::InvalidArgument(std::string(field) + ": yaw is not finite");
  }
  return Status::OK();
}

double WrapAngleTwoPi(double radians) {
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  double wrapped = std::fmod(radians, kTwoPi);
  if (wrapped < 0.0) wrapped += kTwoPi;
  // fmod of a tiny negative number plus 2*pi can round to exactly 2*pi.
  if (wrapped >= kTwoPi) wrapped = 0.0;
  return wrapped;
}

Cuboid MovedBy(const Cuboid& cuboid, const Eigen::Matrix3d& rotation,
               const Eigen::Vector3d& translation) {
  Cuboid out = cuboid;
  out.centre = rotation * cuboid.centre + translation;
  const Eigen::Vector3d heading =
      rotation * Eigen::Vector3d(std::cos(cuboid.yaw), std::sin(cuboid.yaw), 0.0);
  out.yaw = std::atan2(heading.y(), heading.x());
  return out;
}

Cuboid Canonicalized(const Cuboid& cuboid) {
  constexpr double kQuarter = 0.5 * std::numbers::pi;
  const double wrapped = WrapAngleTwoPi(cuboid.yaw);
  long quarters = static_cast<long>(std::floor(wrapped / kQuarter));
  double yaw = wrapped - static_cast<double>(quarters) * kQuarter;
  // Rounding can leave yaw a hair outside [0, pi/2); move it to the neighbouring quarter.
  if (yaw >= kQuarter) {
    yaw -= kQuarter;
    ++quarters;
  } else if (yaw < 0.0) {
    yaw += kQuarter;
    --quarters;
  }
  if (yaw >= kQuarter) yaw = 0.0;
  Cuboid out = cuboid;
  out.yaw = yaw;
  if (quarters % 2 != 0) std::swap(out.size.x(), out.size.y());
  return out;
}

}  // namespace hs
