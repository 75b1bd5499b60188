// Synthetic frame generator: scene + render + truth + split; see generator.h.
// Thread-safety: pure functions.
#include "lib/synth/generator.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>

#include "lib/core/rng.h"
#include "lib/synth/render.h"

namespace hs {
namespace {

std::vector<bool> TrainMask(const holiscene::SynthConfig& config) {
  const int n = config.frames();
  std::vector<bool> train(n + 1, false);
  if (!config.shuffle_split()) {
    for (int i = 1; i <= config.train_frames(); ++i) train[i] = true;
    return train;
  }
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 1);
  Rng rng = FrameRng(config.seed(), "synth-split", "all");
  for (int i = n - 1; i > 0; --i)
    std::swap(order[i], order[rng.UniformInt(static_cast<uint64_t>(i) + 1)]);
  for (int i = 0; i < config.train_frames(); ++i) train[order[i]] = true;
  return train;
}

void SetVec3(holiscene::Vec3* v, double x, double y, double z) {
  v->set_x(x);
  v->set_y(y);
  v->set_z(z);
}

}  // namespace

StatusOr<bool> IsSynthTrainFrame(const holiscene::SynthConfig& config, int frame_index) {
  HS_RETURN_IF_ERROR(ValidateSynthConfig(config));
  if (frame_index < 1 || frame_index > config.frames())
    return Status::InvalidArgument("synth: frame index " + std::to_string(frame_index) +
                                   " is outside 1..frames (" + std::to_string(config.frames()) + ")");
  if (!config.shuffle_split()) return frame_index <= config.train_frames();
  return static_cast<bool>(TrainMask(config)[frame_index]);
}

StatusOr<SynthSplit> SynthSplitFrames(const holiscene::SynthConfig& config) {
  HS_RETURN_IF_ERROR(ValidateSynthConfig(config));
  const std::vector<bool> mask = TrainMask(config);
  SynthSplit split;
  for (int i = 1; i <= config.frames(); ++i) (mask[i] ? split.train : split.test).push_back(i);
  return split;
}

StatusOr<SynthFrameData> GenerateFrame(const holiscene::SynthConfig& config, int frame_index) {
  SynthFrameData out;
  HS_RETURN_IF_ERROR(GenerateFrameInto(config, frame_index, &out));
  return out;
}

Status GenerateFrameInto(const holiscene::SynthConfig& config, int frame_index,
                         SynthFrameData* data) {
  HS_ASSIGN_OR_RETURN(const bool train, IsSynthTrainFrame(config, frame_index));
  HS_ASSIGN_OR_RETURN(SynthScene scene, BuildScene(config, frame_index));
  SynthFrameData& out = *data;
  // Render straight into the caller's buffers (moved, not copied, both ways).
  SynthImages img;
  img.rgb = std::move(out.rgb);
  img.depth = std::move(out.depth);
  img.raw_depth = std::move(out.raw_depth);
  img.true_depth = std::move(out.true_depth);
  img.labels = std::move(out.labels);
  img.instances = std::move(out.instances);
  const Status rendered = RenderSceneInto(scene, config, &img);
  out.rgb = std::move(img.rgb);
  out.depth = std::move(img.depth);
  out.raw_depth = std::move(img.raw_depth);
  out.true_depth = std::move(img.true_depth);
  out.labels = std::move(img.labels);
  out.instances = std::move(img.instances);
  HS_RETURN_IF_ERROR(rendered);
  out.width = img.width;
  out.height = img.height;
  out.accel = img.accel;
  out.truth.Clear();

  holiscene::SynthFrameTruth& t = out.truth;
  t.set_frame_index(frame_index);
  t.set_frame_id(SynthFrameId(frame_index));
  t.set_scene_type(scene.scene_type);
  t.set_train(train);
  const SynthCameraPose& cam = scene.camera;
  holiscene::SynthCamera* c = t.mutable_camera();
  for (int row = 0; row < 3; ++row)
    for (int col = 0; col < 3; ++col) c->mutable_room_from_camera()->add_m(cam.room_from_camera(row, col));
  SetVec3(c->mutable_position(), cam.position.x(), cam.position.y(), cam.position.z());
  holiscene::CameraIntrinsics* k = c->mutable_intrinsics();
  k->set_fx(cam.fx);
  k->set_fy(cam.fy);
  k->set_cx(cam.cx);
  k->set_cy(cam.cy);
  k->set_width(cam.width);
  k->set_height(cam.height);
  constexpr double kToDeg = 180.0 / std::numbers::pi;
  c->set_yaw_deg(cam.yaw * kToDeg);
  c->set_pitch_deg(cam.pitch * kToDeg);
  c->set_roll_deg(cam.roll * kToDeg);
  t.set_floor_height(0.0);
  t.set_ceiling_height(scene.height);
  t.set_room_width(scene.width);
  t.set_room_depth(scene.depth);
  const double walls[4][4] = {{0, 1, 0, 0},
                              {-1, 0, 0, -scene.width},
                              {0, -1, 0, -scene.depth},
                              {1, 0, 0, 0}};
  for (const auto& w : walls) {
    holiscene::Plane* p = t.add_walls();
    SetVec3(p->mutable_normal(), w[0], w[1], w[2]);
    p->set_offset(w[3]);
  }
  const std::vector<std::string>& classes = SynthClassNames();
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const SynthObject& obj = scene.objects[o];
    if (obj.class_index < 0 || img.object_instance[o] == 0) continue;
    holiscene::SynthObjectTruth* ot = t.add_objects();
    ot->set_class_name(classes[obj.class_index]);
    ot->set_raw_name(obj.raw_name);
    ot->set_label(obj.label);
    ot->set_instance(img.object_instance[o]);
    holiscene::Cuboid* cb = ot->mutable_cuboid();
    SetVec3(cb->mutable_centre(), obj.centre.x(), obj.centre.y(), obj.centre.z());
    SetVec3(cb->mutable_size(), obj.size.x(), obj.size.y(), obj.size.z());
    cb->set_yaw(obj.yaw);
    ot->set_pixel_count(img.object_pixels[o]);
  }
  for (float a : out.accel) t.add_accel(a);
  return Status::OK();
}

}  // namespace hs
