// SUN RGB-D frames in the layout of shared/data/real/sunrgbd-frames:
//   image/NAME.jpg   colour image (Kinect v2: 730x530)
//   calib/NAME.txt   line 1: Rtilt, 9 floats column-major; line 2: K, 9 floats column-major
//   depth/NAME.mat   MAT v5, variable `instance`, N x 6 single: X Y Z in upright depth
//                    coordinates (metres, Z up, Y forward), then R G B in [0, 1]
//   label/NAME.txt   one box a line: class xmin ymin w h cx cy cz sx sy sz ox oy
//                    (2D box; 3D centroid in upright coordinates; half-extents; heading vector)
// The point cloud is projected back through K into a depth map of the image's size (nearest
// point per pixel, 0 = none). Upright coordinates become our room frame directly (z up), with the
// camera at the origin: room_from_camera = Rtilt * [x, z, -y] (our camera frame is x right,
// y down, z forward). Thread-safety: pure functions.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "lib/core/status.h"

namespace hs {

struct SunBox {
  std::string class_name;  // as the label file spells it, e.g. "night_stand"
  Eigen::Vector4d box2d;   // xmin, ymin, width, height (pixels)
  Eigen::Vector3d centre;  // room (upright) frame, metres
  Eigen::Vector3d size;    // full extents: 2 * the file's half-extents
  double yaw = 0;          // atan2(oy, ox), radians
};

struct SunFrame {
  std::string name;
  cv::Mat rgb;                        // CV_8UC3, RGB order
  cv::Mat depth_mm;                   // CV_16UC1, millimetres along the optical axis, 0 = none
  Eigen::Matrix3d k;                  // intrinsics, 0-based pixel centres
  Eigen::Matrix3d rtilt;              // upright from SUN camera (x right, y forward, z up)
  Eigen::Matrix3d room_from_camera;   // upright from our camera frame (x right, y down, z fwd)
  std::vector<SunBox> boxes;
  int points = 0;                     // points in the cloud
  int projected = 0;                  // of them, landing inside the image in front of the camera
};

// Frame names (file stems of image/*.jpg) in name order.
StatusOr<std::vector<std::string>> ListSunFrames(const std::string& dir);

StatusOr<SunFrame> ReadSunFrame(const std::string& dir, const std::string& name);

// Parses calib/NAME.txt into Rtilt and K (both row-major here); errors name the file and line.
Status ReadSunCalib(const std::string& path, Eigen::Matrix3d* rtilt, Eigen::Matrix3d* k);
StatusOr<std::vector<SunBox>> ReadSunLabels(const std::string& path);

}  // namespace hs
