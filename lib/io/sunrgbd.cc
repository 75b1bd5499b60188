#include "lib/io/sunrgbd.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <sstream>

#include <fmt/format.h>
#include <Eigen/Dense>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "lib/core/proto_text.h"
#include "lib/io/nyu_mat.h"

namespace hs {
namespace {
namespace fs = std::filesystem;

StatusOr<std::vector<double>> ReadNumbers(std::istream& in, int count, const std::string& path,
                                          int line) {
  std::vector<double> v(count);
  for (double& x : v)
    if (!(in >> x) || !std::isfinite(x))
      return Status::InvalidArgument(fmt::format("{}:{}: expected {} numbers", path, line, count));
  return v;
}

}  // namespace

Status ReadSunCalib(const std::string& path, Eigen::Matrix3d* rtilt, Eigen::Matrix3d* k) {
  std::string text;
  HS_RETURN_IF_ERROR(ReadFileToString(path, &text));
  std::istringstream lines(text);
  lines.imbue(std::locale::classic());
  std::string l1, l2;
  std::getline(lines, l1);
  std::getline(lines, l2);
  std::istringstream a(l1), b(l2);
  a.imbue(std::locale::classic());
  b.imbue(std::locale::classic());
  HS_ASSIGN_OR_RETURN(std::vector<double> r, ReadNumbers(a, 9, path, 1));
  HS_ASSIGN_OR_RETURN(std::vector<double> kk, ReadNumbers(b, 9, path, 2));
  for (int i = 0; i < 9; ++i) {
    (*rtilt)(i % 3, i / 3) = r[i];  // column-major in the file
    (*k)(i % 3, i / 3) = kk[i];
  }
  // Orthonormal with determinant +1 (the files print 5 digits, so ~1e-5 off): a determinant
  // alone passes shears and scalings such as diag(2, 0.5, 1).
  const double off_orthonormal =
      (rtilt->transpose() * (*rtilt) - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (std::abs(rtilt->determinant() - 1.0) > 1e-3 || !(off_orthonormal <= 1e-3))
    return Status::InvalidArgument(fmt::format("{}:1: Rtilt is not a rotation", path));
  if (!((*k)(0, 0) > 0) || !((*k)(1, 1) > 0) || (*k)(2, 2) != 1.0)
    return Status::InvalidArgument(fmt::format("{}:2: K is not an intrinsics matrix", path));
  return Status::OK();
}

StatusOr<std::vector<SunBox>> ReadSunLabels(const std::string& path) {
  std::string text;
  HS_RETURN_IF_ERROR(ReadFileToString(path, &text));
  std::istringstream lines(text);
  std::string line;
  std::vector<SunBox> boxes;
  int number = 0;
  while (std::getline(lines, line)) {
    ++number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream in(line);
    in.imbue(std::locale::classic());
    SunBox box;
    in >> box.class_name;
    HS_ASSIGN_OR_RETURN(std::vector<double> v, ReadNumbers(in, 12, path, number));
    box.box2d = {v[0], v[1], v[2], v[3]};
    box.centre = {v[4], v[5], v[6]};
    box.size = {2 * v[7], 2 * v[8], 2 * v[9]};
    if (!(box.size.minCoeff() > 0))
      return Status::InvalidArgument(fmt::format("{}:{}: box extents must be positive", path, number));
    if (v[10] == 0 && v[11] == 0)
      return Status::InvalidArgument(fmt::format("{}:{}: heading vector is zero", path, number));
    box.yaw = std::atan2(v[11], v[10]);
    boxes.push_back(std::move(box));
  }
  return boxes;
}

StatusOr<std::vector<std::string>> ListSunFrames(const std::string& dir) {
  std::error_code ec;
  const fs::path images = fs::path(dir) / "image";
  if (!fs::is_directory(images, ec))
    return Status::NotFound(fmt::format("{}: no image/ folder (not a SUN RGB-D layout)", dir));
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(images, ec))
    if (e.path().extension() == ".jpg") names.push_back(e.path().stem().string());
  std::sort(names.begin(), names.end());
  if (names.empty()) return Status::NotFound(fmt::format("{}: no image/*.jpg", dir));
  return names;
}

StatusOr<SunFrame> ReadSunFrame(const std::string& dir, const std::string& name) {
  SunFrame f;
  f.name = name;
  const fs::path root(dir);
  const std::string image_path = (root / "image" / (name + ".jpg")).string();
  {
    // The JPEG signature first: cv::imdecode hands bytes to whichever decoder's signature
    // matches, and some (GDCM's DICOM reader) abort the process on corrupt input.
    std::string bytes;
    HS_RETURN_IF_ERROR(ReadFileToString(image_path, &bytes));
    if (bytes.size() < 3 || bytes.compare(0, 3, "\xff\xd8\xff") != 0)
      return Status::InvalidArgument(
          fmt::format("{}: not a JPEG file (no JPEG signature)", image_path));
    try {
      f.rgb = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, bytes.data()),
                           cv::IMREAD_COLOR);
    } catch (const cv::Exception& e) {
      return Status::InvalidArgument(
          fmt::format("{}: cannot decode the image: {}", image_path, e.what()));
    }
  }
  if (f.rgb.empty())
    return Status::InvalidArgument(fmt::format("{}: cannot read the image", image_path));
  cv::cvtColor(f.rgb, f.rgb, cv::COLOR_BGR2RGB);
  HS_RETURN_IF_ERROR(ReadSunCalib((root / "calib" / (name + ".txt")).string(), &f.rtilt, &f.k));
  Eigen::Matrix3d flip;  // our camera (x right, y down, z forward) -> SUN camera (x, y fwd, z up)
  flip << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  f.room_from_camera = f.rtilt * flip;
  const std::string label_path = (root / "label" / (name + ".txt")).string();
  if (fs::exists(label_path)) {
    HS_ASSIGN_OR_RETURN(f.boxes, ReadSunLabels(label_path));
  }

  const std::string depth_path = (root / "depth" / (name + ".mat")).string();
  HS_ASSIGN_OR_RETURN(NumericMatrix cloud, ReadNumericMatrix(depth_path, "instance"));
  if (cloud.cols != 6)
    return Status::InvalidArgument(fmt::format(
        "{}: variable 'instance' has {} columns, expected 6 (X Y Z R G B)", depth_path, cloud.cols));
  f.points = static_cast<int>(cloud.rows);
  // Back to our camera frame, then through K; keep the nearest point per pixel.
  const Eigen::Matrix3d camera_from_room = f.room_from_camera.transpose();
  cv::Mat depth(f.rgb.rows, f.rgb.cols, CV_32F, cv::Scalar(std::numeric_limits<float>::infinity()));
  for (int i = 0; i < f.points; ++i) {
    const double* p = &cloud.values[static_cast<size_t>(i) * 6];
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
      return Status::Corruption(
          fmt::format("{}: variable 'instance', point {}: not finite", depth_path, i + 1));
    const Eigen::Vector3d c = camera_from_room * Eigen::Vector3d(p[0], p[1], p[2]);
    if (c.z() <= 0.05) continue;
    // Range-checked before rounding: a far-off point (or a huge K) would overflow lround and
    // the int, and wrap onto some pixel of the image.
    const double uf = f.k(0, 0) * c.x() / c.z() + f.k(0, 2);
    const double vf = f.k(1, 1) * c.y() / c.z() + f.k(1, 2);
    if (!(uf >= -0.5 && vf >= -0.5 && uf < depth.cols - 0.5 && vf < depth.rows - 0.5)) continue;
    const int u = static_cast<int>(std::lround(uf));
    const int v = static_cast<int>(std::lround(vf));
    if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) continue;
    float& d = depth.at<float>(v, u);
    d = std::min(d, static_cast<float>(c.z()));
    f.projected++;
  }
  f.depth_mm = cv::Mat(depth.size(), CV_16UC1);
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) {
      const float d = depth.at<float>(v, u);
      f.depth_mm.at<uint16_t>(v, u) =
          std::isfinite(d) ? static_cast<uint16_t>(std::min(65535.0f, std::round(d * 1000.0f))) : 0;
    }
  return f;
}

}  // namespace hs
