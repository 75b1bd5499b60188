// Segment features. See segment_features.h.
#include "lib/segment/segment_features.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

namespace hs {

const std::vector<std::string>& SegmentFeatureNames() {
  static const std::vector<std::string> names = {
      // 2D: the region and its contour on the grid.
      "area",                // pixels / image pixels
      "perimeter",           // contour pixels / sqrt(area)
      "contour_boundary",    // mean gPb_rgbd on the contour
      "inside_boundary",     // mean gPb_rgbd inside
      "convexity",           // area / area of the convex hull
      "centroid_x",          // / width
      "centroid_y",          // / height
      "box_width",           // 2D box / width
      "box_height",          // / height
      "box_fill",            // area / 2D box area
      "border_contact",      // fraction of the contour on the image border
      // The cut.
      "lambda",
      "energy_per_area",     // E_lambda / area
      "cut_per_perimeter",   // pairwise cost / contour pixels
      // 3D: depth.
      "depth_fraction",      // pixels with a measured depth / area
      "depth_mean",          // metres
      "depth_spread",        // standard deviation / mean
      "depth_contrast",      // mean (outside - inside) / inside depth across the contour
      "occluding_fraction",  // contour where the outside is more than 5% farther
      // 3D: the cuboid and the points.
      "extent_max",          // largest horizontal side, metres
      "extent_min",          // smallest horizontal side
      "extent_z",            // height of the box
      "log_volume",          // ln(m^3 + 1e-4)
      "log_points",          // ln(1 + points)
      "fit_inside",          // fraction of the points inside the box
      "normal_spread",       // 1 - |mean normal|
      "vertical_normals",    // fraction of normals within 25 degrees of vertical
      "bottom_above_floor",  // metres, clipped to [-1, 3]
      "top_above_floor",     // metres, clipped to [-1, 4]
      "wall_distance",       // centre to nearest wall, metres, clipped to [0, 5]
      "has_cuboid",          // 0 or 1
  };
  return names;
}

StatusOr<std::vector<float>> ComputeSegmentFeatures(const SegmentScene& scene, const cv::Mat& mask,
                                                    const SegmentCut& cut, const SegmentBox& box) {
  const int w = scene.boundary.cols, h = scene.boundary.rows;
  if (mask.type() != CV_8UC1 || mask.cols != w || mask.rows != h)
    return Status::InvalidArgument(
        fmt::format("mask: expected CV_8UC1 {}x{}, got type {} {}x{}", w, h, mask.type(),
                    mask.cols, mask.rows));
  int64_t area = 0, contour = 0, on_border = 0, points = 0, normals = 0, vertical = 0;
  int64_t depth_count = 0, contrast_count = 0, occluding = 0;
  double contour_b = 0, inside_b = 0, sx = 0, sy = 0, sd = 0, sdd = 0, contrast = 0;
  Eigen::Vector3d normal_sum = Eigen::Vector3d::Zero();
  int x0 = w, y0 = h, x1 = -1, y1 = -1;
  std::vector<cv::Point> contour_points;
  auto inside = [&](int x, int y) { return mask.at<uint8_t>(y, x) != 0; };
  // The mask's bounding box bounds every loop.
  cv::Rect roi = cv::boundingRect(mask);
  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(y);
    const float* b = scene.boundary.ptr<float>(y);
    const float* d = scene.depth.ptr<float>(y);
    const cv::Vec3f* p = scene.points.ptr<cv::Vec3f>(y);
    const cv::Vec3f* n = scene.normals.ptr<cv::Vec3f>(y);
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      if (!m[x]) continue;
      ++area;
      sx += x;
      sy += y;
      x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
      const bool border = x == 0 || y == 0 || x == w - 1 || y == h - 1;
      bool edge = border;
      const int nx[4] = {x - 1, x + 1, x, x}, ny[4] = {y, y, y - 1, y + 1};
      for (int k = 0; k < 4; ++k) {
        if (nx[k] < 0 || ny[k] < 0 || nx[k] >= w || ny[k] >= h || inside(nx[k], ny[k])) continue;
        edge = true;
        const float din = d[x], dout = scene.depth.at<float>(ny[k], nx[k]);
        if (din > 0 && dout > 0) {
          const double r = std::clamp((dout - din) / din, -1.0f, 1.0f);
          contrast += r;
          ++contrast_count;
          if (r > 0.05) ++occluding;
        }
      }
      if (edge) {
        ++contour;
        contour_b += b[x];
        if (border) ++on_border;
        contour_points.emplace_back(x, y);
      } else {
        inside_b += b[x];
      }
      if (d[x] > 0) {
        ++depth_count;
        sd += d[x];
        sdd += static_cast<double>(d[x]) * d[x];
      }
      if (std::isfinite(p[x][0])) ++points;
      const Eigen::Vector3d nv(n[x][0], n[x][1], n[x][2]);
      if (nv.squaredNorm() > 0.25) {
        ++normals;
        normal_sum += nv.normalized();
        if (std::abs(nv.normalized().z()) > std::cos(25.0 * 3.14159265358979 / 180.0)) ++vertical;
      }
    }
  }
  if (area == 0) return Status::InvalidArgument("mask: empty segment");

  double hull_area = 0;
  if (contour_points.size() >= 3) {
    std::vector<cv::Point> hull;
    cv::convexHull(contour_points, hull);
    // Pixel count of the hull by Pick's theorem's correction: area + half the perimeter + 1.
    hull_area = cv::contourArea(hull) + 0.5 * cv::arcLength(hull, true) + 1;
  }
  const double a = static_cast<double>(area);
  const double mean_depth = depth_count ? sd / depth_count : 0;
  const double var_depth = depth_count ? std::max(0.0, sdd / depth_count - mean_depth * mean_depth) : 0;

  std::vector<float> f;
  f.reserve(SegmentFeatureNames().size());
  auto put = [&](double v) { f.push_back(static_cast<float>(std::isfinite(v) ? v : 0.0)); };
  put(a / (static_cast<double>(w) * h));
  put(contour / std::sqrt(a));
  put(contour ? contour_b / contour : 0);
  put(area > contour ? inside_b / (area - contour) : 0);
  put(hull_area > 0 ? std::min(1.0, a / hull_area) : 1);
  put(sx / a / w);
  put(sy / a / h);
  put(static_cast<double>(x1 - x0 + 1) / w);
  put(static_cast<double>(y1 - y0 + 1) / h);
  put(a / (static_cast<double>(x1 - x0 + 1) * (y1 - y0 + 1)));
  put(contour ? static_cast<double>(on_border) / contour : 0);
  put(cut.lambda);
  put(cut.energy / a);
  put(contour ? cut.cut / contour : 0);
  put(static_cast<double>(points) / a);
  put(mean_depth);
  put(mean_depth > 0 ? std::sqrt(var_depth) / mean_depth : 0);
  put(contrast_count ? contrast / contrast_count : 0);
  put(contrast_count ? static_cast<double>(occluding) / contrast_count : 0);
  if (box.has_cuboid) {
    const Cuboid& c = box.cuboid;
    put(std::max(c.size.x(), c.size.y()));
    put(std::min(c.size.x(), c.size.y()));
    put(c.size.z());
    put(std::log(c.Volume() + 1e-4));
  } else {
    for (int i = 0; i < 3; ++i) put(0);
    put(std::log(1e-4));
  }
  put(std::log1p(static_cast<double>(box.num_points)));
  put(box.inside_fraction);
  put(normals ? 1 - normal_sum.norm() / normals : 1);
  put(normals ? static_cast<double>(vertical) / normals : 0);
  if (box.has_cuboid && scene.floor_found) {
    put(std::clamp(box.cuboid.ZMin() - scene.floor_height, -1.0, 3.0));
    put(std::clamp(box.cuboid.ZMax() - scene.floor_height, -1.0, 4.0));
  } else {
    put(0);
    put(0);
  }
  double wall = 5;
  if (box.has_cuboid)
    for (const auto& [normal, offset] : scene.walls)
      wall = std::min(wall, std::abs(normal.dot(box.cuboid.centre) - offset));
  put(std::clamp(wall, 0.0, 5.0));
  put(box.has_cuboid ? 1 : 0);
  return f;
}

}  // namespace hs
