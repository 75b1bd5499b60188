// What stages need from a stored Frame, decoded: depth in metres, intrinsics, labels and
// instances as images, and the items of an upstream stage.
// Thread-safety: pure functions.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "lib/core/status.h"
#include "lib/geometry/cuboid.h"
#include "lib/geometry/point_cloud.h"
#include "lib/store/artifact_store.h"
#include "lib/store/stage_key.h"
#include "schemas/dataset.pb.h"
#include "schemas/geometry.pb.h"
#include "schemas/unaries.pb.h"

namespace hs {

Intrinsics IntrinsicsOf(const holiscene::Frame& frame);
// The filled depth (depth_png) in metres; 0 = none.
StatusOr<DepthImage> DepthOf(const holiscene::Frame& frame);
// The measured depth (raw_depth_png) in metres, 0 = none; nullopt when the frame has none.
StatusOr<std::optional<DepthImage>> RawDepthOf(const holiscene::Frame& frame);
// labels_png / instances_png as CV_16UC1; an empty Mat when the frame has none.
StatusOr<cv::Mat> LabelsOf(const holiscene::Frame& frame);
StatusOr<cv::Mat> InstancesOf(const holiscene::Frame& frame);
StatusOr<cv::Mat> RgbOf(const holiscene::Frame& frame);

// The up direction in the camera frame that the source gives, if any: SUN RGB-D's Rtilt, or
// NYU / synthetic accelData read as the accelerometer's reaction to gravity (pointing up) in
// the camera frame (x right, y down, z forward).
std::optional<Eigen::Vector3d> UpPriorOf(const holiscene::Frame& frame);

Cuboid CuboidFromProto(const holiscene::Cuboid& c);
void CuboidToProto(const Cuboid& c, holiscene::Cuboid* out);

Eigen::Matrix3d ToMatrix(const holiscene::Rotation3& r);
void FromMatrix(const Eigen::Matrix3d& m, holiscene::Rotation3* r);

// `frames` dealt into `folds` folds, whole frames to a fold: sorted, shuffled by `seed` under the
// name `stream` (each stage that makes folds its own draw), then round-robin.
holiscene::FoldAssignment AssignFrameFolds(const std::vector<std::string>& frames, int folds,
                                           uint64_t seed, std::string_view stream);

// Per-frame items of a stage (not its '@' items), in key order.
StatusOr<std::vector<std::string>> ListStageItems(ArtifactStore& store, const StageKey& key);

}  // namespace hs
