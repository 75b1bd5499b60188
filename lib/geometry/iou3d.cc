// Cuboid IoU via Sutherland-Hodgman footprint clipping. See iou3d.h. Thread-safety: pure.
#include "lib/geometry/iou3d.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <tuple>

namespace hs {

namespace {

double Cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

bool IsUsable(const Cuboid& c) {
  return c.centre.allFinite() && c.size.allFinite() && std::isfinite(c.yaw) &&
         (c.size.array() >= 0.0).all();
}

// Clips `subject` by every edge of `clip`. `tolerance` (metres) treats vertices that far outside
// an edge as on it, so shared edges of identical or touching boxes do not flicker in and out.
std::vector<Eigen::Vector2d> ClipWithTolerance(std::span<const Eigen::Vector2d> subject,
                                               std::span<const Eigen::Vector2d> clip,
                                               double tolerance) {
  std::vector<Eigen::Vector2d> current(subject.begin(), subject.end());
  std::vector<Eigen::Vector2d> next;
  std::vector<double> distance;
  const size_t num_clip = clip.size();
  for (size_t e = 0; e < num_clip && !current.empty(); ++e) {
    const Eigen::Vector2d& c0 = clip[e];
    const Eigen::Vector2d edge = clip[(e + 1) % num_clip] - c0;
    const double length = edge.norm();
    // A zero-length edge bounds nothing; the caller rejects zero-area clips beforehand.
    if (!(length > 0.0)) continue;
    const size_t n = current.size();
    distance.resize(n);
    // Signed distance to the edge's line, positive on the left (the inside of a CCW polygon).
    for (size_t i = 0; i < n; ++i) distance[i] = Cross(edge, current[i] - c0) / length;
    next.clear();
    for (size_t i = 0; i < n; ++i) {
      const size_t prev = (i + n - 1) % n;
      const bool prev_in = distance[prev] >= -tolerance;
      const bool cur_in = distance[i] >= -tolerance;
      if (prev_in != cur_in) {
        // Exactly one side is beyond -tolerance, so the denominator is strictly positive in
        // magnitude; the clamp only absorbs the tolerance band.
        const double t =
            std::clamp(distance[prev] / (distance[prev] - distance[i]), 0.0, 1.0);
        next.push_back(current[prev] + t * (current[i] - current[prev]));
      }
      if (cur_in) next.push_back(current[i]);
    }
    current.swap(next);
  }
  return current;
}

// Orders a pair so the computation (and so the rounding) does not depend on argument order.
bool ComesFirst(const Cuboid& a, const Cuboid& b) {
  return std::tie(a.centre.x(), a.centre.y(), a.centre.z(), a.size.x(), a.size.y(), a.size.z(),
                  a.yaw) <= std::tie(b.centre.x(), b.centre.y(), b.centre.z(), b.size.x(),
                                     b.size.y(), b.size.z(), b.yaw);
}

double ZOverlap(const Cuboid& a, const Cuboid& b) {
  return std::max(0.0, std::min(a.ZMax(), b.ZMax()) - std::max(a.ZMin(), b.ZMin()));
}

}  // namespace

double PolygonSignedArea(std::span<const Eigen::Vector2d> polygon) {
  const size_t n = polygon.size();
  if (n < 3) return 0.0;
  // Relative to the first vertex, which keeps the sum well-conditioned far from the origin.
  double twice = 0.0;
  for (size_t i = 1; i + 1 < n; ++i) {
    twice += Cross(polygon[i] - polygon[0], polygon[i + 1] - polygon[0]);
  }
  return 0.5 * twice;
}

std::vector<Eigen::Vector2d> ClipConvexPolygon(std::span<const Eigen::Vector2d> subject,
                                               std::span<const Eigen::Vector2d> clip) {
  if (subject.size() < 3 || clip.size() < 3) return {};
  double scale = 0.0;
  for (const auto& p : subject) scale = std::max(scale, p.cwiseAbs().maxCoeff());
  for (const auto& p : clip) scale = std::max(scale, p.cwiseAbs().maxCoeff());
  return ClipWithTolerance(subject, clip, 1e-12 * std::max(scale, 1.0));
}

double FootprintIntersectionArea(const Cuboid& a_in, const Cuboid& b_in) {
  if (!IsUsable(a_in) || !IsUsable(b_in)) return 0.0;
  const bool in_order = ComesFirst(a_in, b_in);
  const Cuboid& a = in_order ? a_in : b_in;
  const Cuboid& b = in_order ? b_in : a_in;
  const double area_a = a.FootprintArea();
  const double area_b = b.FootprintArea();
  if (!(area_a > 0.0) || !(area_b > 0.0)) return 0.0;

  // Work relative to the midpoint of the centres: room coordinates can be metres from the
  // origin while the overlap is decided at the millimetre scale.
  const Eigen::Vector2d origin = 0.5 * (a.centre.head<2>() + b.centre.head<2>());
  std::array<Eigen::Vector2d, 4> fa = a.Footprint();
  std::array<Eigen::Vector2d, 4> fb = b.Footprint();
  Eigen::Vector2d min_a = fa[0] - origin, max_a = min_a, min_b = fb[0] - origin, max_b = min_b;
  for (int i = 0; i < 4; ++i) {
    fa[i] -= origin;
    fb[i] -= origin;
    min_a = min_a.cwiseMin(fa[i]);
    max_a = max_a.cwiseMax(fa[i]);
    min_b = min_b.cwiseMin(fb[i]);
    max_b = max_b.cwiseMax(fb[i]);
  }
  if ((max_a.array() < min_b.array()).any() || (max_b.array() < min_a.array()).any()) return 0.0;

  const double scale = std::max({max_a.cwiseAbs().maxCoeff(), min_a.cwiseAbs().maxCoeff(),
                                 max_b.cwiseAbs().maxCoeff(), min_b.cwiseAbs().maxCoeff()});
  const std::vector<Eigen::Vector2d> overlap =
      ClipWithTolerance(fa, fb, 1e-12 * std::max(scale, 1e-9));
  const double area = PolygonSignedArea(overlap);
  return std::clamp(area, 0.0, std::min(area_a, area_b));
}

double IntersectionVolume(const Cuboid& a, const Cuboid& b) {
  if (!IsUsable(a) || !IsUsable(b)) return 0.0;
  const double dz = ZOverlap(a, b);
  if (!(dz > 0.0)) return 0.0;
  return FootprintIntersectionArea(a, b) * dz;
}

double IoU3d(const Cuboid& a, const Cuboid& b) {
  if (!IsUsable(a) || !IsUsable(b)) return 0.0;
  const double intersection = IntersectionVolume(a, b);
  const double union_volume = a.Volume() + b.Volume() - intersection;
  if (!(union_volume > 0.0)) return 0.0;
  return std::clamp(intersection / union_volume, 0.0, 1.0);
}

double IoUTopView(const Cuboid& a, const Cuboid& b) {
  if (!IsUsable(a) || !IsUsable(b)) return 0.0;
  const double intersection = FootprintIntersectionArea(a, b);
  const double union_area = a.FootprintArea() + b.FootprintArea() - intersection;
  if (!(union_area > 0.0)) return 0.0;
  return std::clamp(intersection / union_area, 0.0, 1.0);
}

RoomBox BoundingRoomBox(const Cuboid& cuboid) {
  RoomBox box;
  box.lo.setConstant(std::numeric_limits<double>::infinity());
  box.hi.setConstant(-std::numeric_limits<double>::infinity());
  for (const Eigen::Vector3d& corner : cuboid.Corners()) {
    box.lo = box.lo.cwiseMin(corner);
    box.hi = box.hi.cwiseMax(corner);
  }
  return box;
}

bool Disjoint(const RoomBox& a, const RoomBox& b) {
  for (int axis = 0; axis < 3; ++axis)
    if (a.hi[axis] < b.lo[axis] || b.hi[axis] < a.lo[axis]) return true;
  return false;
}

}  // namespace hs
