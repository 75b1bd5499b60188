// Depth images as 3D points: back-projection through pinhole intrinsics and per-point surface
// normals estimated from the depth image itself (the input of the layout estimator).
//
// Frames and units: the CAMERA frame is OpenCV's (x right, y down, z forward), metres. Pixel
// (u, v) is 0-based (column, row), its centre at integer coordinates: u = fx * x / z + cx,
// v = fy * y / z + cy. A depth value is the z coordinate (not the ray length) in metres; 0, a
// negative value or NaN means "no depth".
//
// Thread-safety: plain value types and pure functions; safe to call concurrently.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "lib/core/status.h"

namespace hs {

// Pinhole intrinsics of the depth image (no distortion: Kinect depth is close enough once
// registered). Kept free of protobuf so geometry code does not depend on the schemas.
struct Intrinsics {
  double fx = 0.0;  // focal length along u, pixels, > 0
  double fy = 0.0;  // focal length along v, pixels, > 0
  double cx = 0.0;  // principal point, pixels, 0-based
  double cy = 0.0;
  int width = 0;  // image size the intrinsics are for, pixels, > 0
  int height = 0;
};

// InvalidArgument unless the focal lengths are finite and > 0, the principal point is finite
// and the size is positive.
Status ValidateIntrinsics(const Intrinsics& intrinsics);

// A depth image, row-major: pixel (u, v) is depth[v * width + u], metres.
struct DepthImage {
  int width = 0;
  int height = 0;
  std::vector<float> depth;

  float At(int u, int v) const {
    return depth[static_cast<size_t>(v) * static_cast<size_t>(width) + static_cast<size_t>(u)];
  }
};

// True for a usable depth sample: finite and > 0.
inline bool IsValidDepth(float z) { return z > 0.0f && z < 1e30f; }  // NaN fails both tests

// InvalidArgument unless the intrinsics are valid, the image has width * height samples and its
// size is the intrinsics' size.
Status ValidateDepthImage(const DepthImage& depth, const Intrinsics& intrinsics);

// The camera-frame point seen at pixel (u, v) with depth z.
inline Eigen::Vector3d BackProjectPixel(const Intrinsics& k, double u, double v, double z) {
  return {(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z};
}

struct PointCloud {
  std::vector<Eigen::Vector3d> points;  // camera frame, metres
  std::vector<Eigen::Vector2i> pixels;  // (u, v) each point was seen at
};

// Back-projects every `stride`-th pixel along both axes (u, v = 0, stride, 2 * stride, ...) that
// has a valid depth. Errors (InvalidArgument): an invalid image or intrinsics, stride < 1.
StatusOr<PointCloud> BackProject(const DepthImage& depth, const Intrinsics& intrinsics,
                                 int stride = 1);

struct NormalOptions {
  // Pixels between sampled points along u and v (the points get normals; the windows read the
  // full-resolution image). Pixels, >= 1. Default 4.
  int stride = 4;

  // Half size of the square window a sample's plane is fitted to, at 1 m depth. The window grows
  // as z^2 (its pixel radius as fx * z), like the Kinect's depth noise, so the fit's relative
  // noise (and the curvature test below) does not depend on depth. Metres, > 0. Default 0.015
  // (8 pixels at 1 m and fx = 525, 31 pixels at 4 m).
  double window_radius_m = 0.015;
  // The pixel radius is clamped to [min_window_radius_px, max_window_radius_px]. Pixels,
  // 1 <= min <= max. Defaults 2 and 40.
  int min_window_radius_px = 2;
  int max_window_radius_px = 40;
  // The window is sampled on a (2 h + 1) x (2 h + 1) lattice, h = window_half_samples, whatever
  // its radius: constant cost per normal. Count, in [1, 16]. Default 3 (49 samples).
  int window_half_samples = 3;

  // Depth discontinuities: the lattice is grown from the centre, a sample joining when its depth
  // is within tan(max_incidence_deg) * z * step / fx (the depth change per lattice step of a plane
  // seen at that angle from head-on) plus twice the noise of a depth difference,
  // 2 * sqrt(2) * depth_noise_coeff * z^2, of an already joined neighbour nearer the centre.
  // Growing (rather than comparing with the centre alone) keeps a surface behind an edge out
  // whatever the window size. Degrees, in (0, 90), and 1 / metres, >= 0. Defaults 85 and 0.0025.
  double max_incidence_deg = 85.0;
  double depth_noise_coeff = 0.0025;

  // Fewest window samples left after the discontinuity check. Count, >= 3. Default 12.
  int min_window_points = 12;

  // Largest surface variation lambda_min / (lambda_0 + lambda_1 + lambda_2) of the window's
  // scatter: above it the window is a crease, a corner or noise and the point gets no normal.
  // Unitless, in (0, 1/3]. Default 0.08.
  double max_curvature = 0.08;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

// Points with normals, one entry per sampled pixel whose window passed the checks.
struct OrientedPointCloud {
  std::vector<Eigen::Vector3d> points;   // camera frame, metres
  std::vector<Eigen::Vector3d> normals;  // unit, oriented towards the camera (n . p < 0)
  std::vector<Eigen::Vector2i> pixels;   // (u, v)
  // Every sampled pixel with a valid depth, normal or not (the layout estimator counts these as
  // the points seen behind a wall or below a floor).
  PointCloud all;
  int64_t num_valid_pixels = 0;  // valid depth samples in the full image
};

// Samples the image on the options' stride grid and fits a plane (PCA) to each sample's window,
// leaving out window samples across depth discontinuities. Errors (InvalidArgument): an invalid
// image, intrinsics or options.
StatusOr<OrientedPointCloud> ComputeOrientedPoints(const DepthImage& depth,
                                                   const Intrinsics& intrinsics,
                                                   const NormalOptions& options = {});

}  // namespace hs
