// Cuboid geometry features and hull averages. See geometry_features.h.
#include "lib/features/geometry_features.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

namespace hs {

namespace {

// The angle between two horizontal directions modulo quarter turns: in [0, pi/4].
double QuarterTurnAngle(double a, double b) {
  const double quarter = 0.5 * std::numbers::pi;
  double d = std::fmod(std::abs(a - b), quarter);
  return std::min(d, quarter - d);
}

}  // namespace

GeometryFeatures CuboidGeometryFeatures(const Cuboid& cuboid, const RoomPlanes& room) {
  GeometryFeatures f{};
  const double height = cuboid.size.z();
  const double long_side = std::max(cuboid.size.x(), cuboid.size.y());
  const double short_side = std::min(cuboid.size.x(), cuboid.size.y());
  f[0] = height;
  f[1] = long_side;
  f[2] = short_side;
  f[3] = long_side / std::max(short_side, kMinSide);
  f[4] = height / std::max(long_side, kMinSide);
  f[5] = long_side * short_side;
  f[6] = cuboid.Volume();
  // The nearest wall: the smallest distance of a footprint corner to its plane (a corner behind
  // the wall counts as touching it).
  const auto footprint = cuboid.Footprint();
  double best_distance = std::numeric_limits<double>::infinity();
  double best_angle = 0.0;
  for (const auto& [normal, offset] : room.walls) {
    double d = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector2d& c : footprint)
      d = std::min(d, normal.x() * c.x() + normal.y() * c.y() - offset);
    d = std::max(d, 0.0);
    if (d < best_distance) {
      best_distance = d;
      // The wall runs along the direction perpendicular to its normal; the box's sides along
      // yaw and yaw + pi/2. Quarter turns make the normal's direction as good as the wall's.
      best_angle = QuarterTurnAngle(cuboid.yaw, std::atan2(normal.y(), normal.x()));
    }
  }
  if (std::isfinite(best_distance)) {
    f[7] = std::exp(-best_angle / 0.1);
    f[8] = std::exp(-best_distance / 0.1);
  }
  f[9] = std::exp(-std::abs(cuboid.ZMin() - room.floor_height) / 0.1);
  return f;
}

const std::vector<std::string>& GeometryFeatureNames() {
  static const std::vector<std::string> names = {
      "height", "long_width", "short_width", "aspect_horizontal", "aspect_vertical",
      "area",   "volume",     "parallel_wall", "close_wall",      "close_ground"};
  return names;
}

cv::Mat ProjectedHullMask(const Cuboid& cuboid, const Eigen::Matrix3d& camera_from_room,
                          const Intrinsics& camera) {
  constexpr double kNear = 0.05;
  cv::Mat mask(camera.height, camera.width, CV_8UC1, cv::Scalar(0));
  const Eigen::Vector3d centre = camera_from_room * cuboid.centre;
  std::vector<cv::Point2f> projected;
  int in_front = 0;
  for (const Eigen::Vector3d& corner_room : cuboid.Corners()) {
    Eigen::Vector3d p = camera_from_room * corner_room;
    if (p.z() >= kNear) {
      ++in_front;
    } else if (centre.z() > kNear) {
      // Along the segment from the centre (in front) to the corner, stop at z = kNear.
      const double t = (centre.z() - kNear) / (centre.z() - p.z());
      p = centre + t * (p - centre);
    } else {
      continue;
    }
    projected.emplace_back(static_cast<float>(camera.fx * p.x() / p.z() + camera.cx),
                           static_cast<float>(camera.fy * p.y() / p.z() + camera.cy));
  }
  if (in_front == 0 || projected.size() < 3) return mask;
  std::vector<cv::Point2f> hull_f;
  cv::convexHull(projected, hull_f);
  // Clamp far-away vertices so the integer rasteriser never overflows; the image crops the rest.
  const float limit = 4.0f * static_cast<float>(std::max(camera.width, camera.height));
  std::vector<cv::Point> hull;
  constexpr int kShift = 4;  // sub-pixel vertices, 1/16 px
  for (const cv::Point2f& q : hull_f)
    hull.emplace_back(static_cast<int>(std::lround(std::clamp(q.x, -limit, limit) * (1 << kShift))),
                      static_cast<int>(std::lround(std::clamp(q.y, -limit, limit) * (1 << kShift))));
  cv::fillConvexPoly(mask, hull, cv::Scalar(1), cv::LINE_8, kShift);
  return mask;
}

StatusOr<std::vector<double>> AverageOverMask(const cv::Mat& labels, int count,
                                              std::span<const float> scores, int classes,
                                              const cv::Mat& mask) {
  if (labels.type() != CV_32SC1 || labels.empty())
    return Status::InvalidArgument("labels: not a non-empty CV_32SC1 image");
  if (count < 1 || classes < 1)
    return Status::InvalidArgument(fmt::format("count {} / classes {}: must be >= 1", count, classes));
  if (scores.size() != static_cast<size_t>(count) * classes)
    return Status::InvalidArgument(fmt::format("scores: {} values, want count x classes = {}",
                                               scores.size(), static_cast<size_t>(count) * classes));
  std::vector<double> out(classes, 0.0);
  if (mask.empty()) return out;
  if (mask.type() != CV_8UC1 || mask.size() != labels.size())
    return Status::InvalidArgument(fmt::format(
        "mask: want CV_8UC1 of the labels' size {}x{}", labels.cols, labels.rows));
  std::vector<int64_t> inside(count, 0);
  int64_t total = 0;
  for (int y = 0; y < labels.rows; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    const int32_t* l = labels.ptr<int32_t>(y);
    for (int x = 0; x < labels.cols; ++x) {
      if (!m[x]) continue;
      if (l[x] < 0 || l[x] >= count)
        return Status::InvalidArgument(
            fmt::format("labels: {} at ({}, {}) is not in [0, {})", l[x], x, y, count));
      ++inside[l[x]];
      ++total;
    }
  }
  if (total == 0) return out;
  for (int s = 0; s < count; ++s) {
    if (inside[s] == 0) continue;
    const double w = static_cast<double>(inside[s]);
    const float* row = scores.data() + static_cast<size_t>(s) * classes;
    for (int c = 0; c < classes; ++c) out[c] += w * row[c];
  }
  for (double& v : out) v /= static_cast<double>(total);
  return out;
}

}  // namespace hs
