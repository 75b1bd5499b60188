#include "lib/pipeline/frame_data.h"

#include <algorithm>

#include <fmt/format.h>

#include "lib/core/rng.h"
#include "lib/io/png.h"

namespace hs {

Intrinsics IntrinsicsOf(const holiscene::Frame& frame) {
  Intrinsics k;
  k.fx = frame.intrinsics().fx();
  k.fy = frame.intrinsics().fy();
  k.cx = frame.intrinsics().cx();
  k.cy = frame.intrinsics().cy();
  k.width = frame.width();
  k.height = frame.height();
  return k;
}

namespace {
// A uint16 millimetre PNG as metres.
StatusOr<DepthImage> DepthFromPng(const std::string& png, const std::string& what) {
  HS_ASSIGN_OR_RETURN(cv::Mat mm, DecodePng(png, PixelKind::kGray16, what));
  DepthImage d;
  d.width = mm.cols;
  d.height = mm.rows;
  d.depth.resize(static_cast<size_t>(mm.cols) * mm.rows);
  for (int v = 0; v < mm.rows; ++v)
    for (int u = 0; u < mm.cols; ++u)
      d.depth[static_cast<size_t>(v) * mm.cols + u] = mm.at<uint16_t>(v, u) * 0.001f;
  return d;
}
}  // namespace

StatusOr<DepthImage> DepthOf(const holiscene::Frame& frame) {
  return DepthFromPng(frame.depth_png(), fmt::format("frame {} depth", frame.id()));
}

StatusOr<std::optional<DepthImage>> RawDepthOf(const holiscene::Frame& frame) {
  if (frame.raw_depth_png().empty()) return std::optional<DepthImage>();
  HS_ASSIGN_OR_RETURN(DepthImage d,
                      DepthFromPng(frame.raw_depth_png(), fmt::format("frame {} raw depth", frame.id())));
  return std::optional<DepthImage>(std::move(d));
}

StatusOr<cv::Mat> LabelsOf(const holiscene::Frame& frame) {
  if (frame.labels_png().empty()) return cv::Mat();
  return DecodePng(frame.labels_png(), PixelKind::kLabel16, fmt::format("frame {} labels", frame.id()));
}

StatusOr<cv::Mat> InstancesOf(const holiscene::Frame& frame) {
  if (frame.instances_png().empty()) return cv::Mat();
  return DecodePng(frame.instances_png(), PixelKind::kLabel16,
                   fmt::format("frame {} instances", frame.id()));
}

StatusOr<cv::Mat> RgbOf(const holiscene::Frame& frame) {
  return DecodePng(frame.rgb_png(), PixelKind::kRgb8, fmt::format("frame {} rgb", frame.id()));
}

Cuboid CuboidFromProto(const holiscene::Cuboid& c) {
  Cuboid out;
  out.centre = {c.centre().x(), c.centre().y(), c.centre().z()};
  out.size = {c.size().x(), c.size().y(), c.size().z()};
  out.yaw = c.yaw();
  return out;
}

void CuboidToProto(const Cuboid& c, holiscene::Cuboid* out) {
  out->mutable_centre()->set_x(c.centre.x());
  out->mutable_centre()->set_y(c.centre.y());
  out->mutable_centre()->set_z(c.centre.z());
  out->mutable_size()->set_x(c.size.x());
  out->mutable_size()->set_y(c.size.y());
  out->mutable_size()->set_z(c.size.z());
  out->set_yaw(c.yaw);
}

Eigen::Matrix3d ToMatrix(const holiscene::Rotation3& r) {
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  if (r.m_size() == 9)
    for (int i = 0; i < 9; ++i) m(i / 3, i % 3) = r.m(i);
  return m;
}

void FromMatrix(const Eigen::Matrix3d& m, holiscene::Rotation3* r) {
  r->clear_m();
  for (int i = 0; i < 9; ++i) r->add_m(m(i / 3, i % 3));
}

std::optional<Eigen::Vector3d> UpPriorOf(const holiscene::Frame& frame) {
  if (frame.room_from_camera_prior().m_size() == 9) {
    const Eigen::Vector3d up = ToMatrix(frame.room_from_camera_prior()).row(2).transpose();
    if (up.allFinite() && up.norm() > 0.5) return up.normalized();
  }
  if (frame.accel_size() >= 3) {
    const Eigen::Vector3d up(frame.accel(0), frame.accel(1), frame.accel(2));
    if (up.allFinite() && up.norm() > 1e-6) return up.normalized();
  }
  return std::nullopt;
}

StatusOr<std::vector<std::string>> ListStageItems(ArtifactStore& store, const StageKey& key) {
  std::vector<std::string> items;
  HS_ASSIGN_OR_RETURN(auto txn, store.env().BeginRead());
  const std::string prefix = key.Prefix();
  HS_RETURN_IF_ERROR(ScanPrefix(*txn, prefix, [&](std::string_view k, std::string_view) {
    const std::string_view item = k.substr(prefix.size());
    if (!IsStageLevelItem(item)) items.emplace_back(item);
    return true;
  }));
  return items;
}

holiscene::FoldAssignment AssignFrameFolds(const std::vector<std::string>& frames, int folds,
                                           uint64_t seed, std::string_view stream) {
  std::vector<std::string> order = frames;
  std::sort(order.begin(), order.end());
  Rng rng = FrameRng(seed, stream, "");
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.UniformInt(i)]);
  holiscene::FoldAssignment out;
  out.set_folds(folds);
  for (size_t i = 0; i < order.size(); ++i)
    (*out.mutable_fold_of_frame())[order[i]] = static_cast<int>(i % folds);
  return out;
}

}  // namespace hs
