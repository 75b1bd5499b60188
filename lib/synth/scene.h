// Procedural NYU-like rooms: the geometry, materials, lights and camera of one synthetic frame.
//
// A scene is a closed box room (room frame: metres, +z up, floor at z = 0, walls at x = 0,
// x = width, y = 0, y = depth) furnished from the config's scene-type table. Every visible
// thing is a set of yaw-rotated boxes (parts) grouped into objects; an object carries one NYU
// raw name (its label) and, for the paper's 21 classes, a true cuboid. Placement keeps the
// cuboids of class objects (and of doors, windows, the camera's standing space) from
// interpenetrating; clutter only avoids the parts of other objects, so books sit inside a
// shelf's cuboid and a box may stand under a table, as in real rooms.
//
// BuildScene is a pure function of (config, frame index): it draws only from
// hs::FrameRng(seed, "synth-scene", frame id). Thread-safety: all functions are pure; the name
// tables are immutable after first use (function-local statics).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "lib/core/status.h"
#include "schemas/synth.pb.h"

namespace hs {

// The 21 classes of Lin, Fidler & Urtasun (ICCV 2013), in the paper's table order.
const std::vector<std::string>& SynthClassNames();

// Every label the generator writes: label i (1-based) is SynthLabelNames()[i - 1]. First the
// room structure ("floor", "wall", "ceiling", "door", "window"), then the NYU raw names of the
// 21 classes ("mantel", ..., "table", "desk", "coffee table", ...), then clutter ("box",
// "pillow", "lamp", "books", ...). All are spelled as in NYUv2's 894 names. Frame-independent.
const std::vector<std::string>& SynthLabelNames();

// 1-based label of a raw name, 0 if it is not in SynthLabelNames().
int SynthLabelOf(std::string_view raw_name);

// Index into SynthClassNames() of a label's class, -1 for structure, clutter and 0.
int SynthClassOfLabel(int label);

// Raw names that a scene-type table may list: those of the 21 classes.
bool SynthIsBuildable(std::string_view raw_name);

// "000012": the id of a 1-based frame index, as streams and truth name it.
std::string SynthFrameId(int frame_index);

enum class SynthTexture : uint8_t {
  kFlat,     // albedo_a
  kNoise,    // value noise mixing albedo_a and albedo_b (fabric, granite, carpet, cork)
  kWood,     // grain stripes along the face's first axis, warped by noise
  kPlanks,   // wood grain with seams every `scale_m` across (floors)
  kStripesH, // horizontal bands of period scale_m (blinds' slats, drawer rows)
  kFolds,    // vertical shading waves of period scale_m (curtains)
  kTiles,    // square tiles of side scale_m with albedo_b grout
};

struct SynthMaterial {
  Eigen::Vector3f albedo_a{0.5f, 0.5f, 0.5f};  // linear RGB, 0..1
  Eigen::Vector3f albedo_b{0.4f, 0.4f, 0.4f};
  SynthTexture texture = SynthTexture::kFlat;
  float scale_m = 0.1f;   // texture period, metres
  float contrast = 1.0f;  // 0 = albedo_a only
  Eigen::Vector3f emission{0, 0, 0};  // radiance added regardless of lights (daylight, screens)
  bool ir_absorbing = false;          // glass, mirrors: the depth sensor sees nothing
  uint32_t seed = 0;                  // texture noise seed
};

// One box: centre in the room frame, half extents along its own axes (x, y rotated by yaw
// about +z; z up).
struct SynthPart {
  Eigen::Vector3d centre{0, 0, 0};
  Eigen::Vector3d half_size{0, 0, 0};
  double yaw = 0;
  int material = 0;  // index into SynthScene::materials
  int object = 0;    // index into SynthScene::objects
};

struct SynthObject {
  std::string raw_name;  // NYU raw name, always set (also for unlabeled clutter)
  int label = 0;         // 1-based into SynthLabelNames(); 0 = left unlabeled
  int class_index = -1;  // into SynthClassNames(); -1 for structure and clutter
  // True cuboid in the room frame: centre, full size (x along the heading `yaw`, y across it,
  // z up) and heading in radians (counter-clockwise from +x). Objects against a wall head
  // into the room.
  Eigen::Vector3d centre{0, 0, 0};
  Eigen::Vector3d size{0, 0, 0};
  double yaw = 0;
  int first_part = 0;
  int num_parts = 0;
};

struct SynthLight {
  Eigen::Vector3d position{0, 0, 0};
  float intensity = 1;  // direct light at 2 m on a surface facing it, before exposure
  Eigen::Vector3f colour{1, 1, 1};
};

struct SynthCameraPose {
  Eigen::Matrix3d room_from_camera = Eigen::Matrix3d::Identity();  // v_room = R v_camera
  Eigen::Vector3d position{0, 0, 0};
  double yaw = 0, pitch = 0, roll = 0;  // radians; see schemas/synth.proto SynthCamera
  // Intrinsics at the frame's width x height, 0-based pixel centres.
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;
};

struct SynthScene {
  int frame_index = 0;
  std::string scene_type;
  double width = 0, depth = 0, height = 0;  // room extent, metres
  SynthCameraPose camera;
  std::vector<SynthObject> objects;
  std::vector<SynthPart> parts;
  std::vector<SynthMaterial> materials;
  std::vector<SynthLight> lights;
  float ambient = 0.3f;
};

// Checks what the schema's bounds cannot: min <= max pairs, train_frames <= frames, a
// non-empty scene-type table with known raw names. Also applies the (min_value)/(max_value)
// bounds, since configs built in code never went through the text loader. Messages name the
// field ("scene_types[2].objects[0].name: 'couch' is not a raw name the generator builds").
Status ValidateSynthConfig(const holiscene::SynthConfig& config);

// The index into config.scene_types() of frame `frame_index`'s scene type, drawn with
// probability proportional to `frequency` from hs::FrameRng(seed, "synth-scene-type", id).
// Cheap: for checking the table's frequencies over many frames. Assumes a valid config.
int ChooseSceneType(const holiscene::SynthConfig& config, int frame_index);

// The room, furniture, lights and camera of one frame. InvalidArgument on a bad config or a
// frame index outside 1..frames.
StatusOr<SynthScene> BuildScene(const holiscene::SynthConfig& config, int frame_index);

// Camera intrinsics of the config at its width x height (the 640 x 480 values scaled about
// pixel edges: cx' = (cx + 0.5) * width / 640 - 0.5).
void SynthScaledIntrinsics(const holiscene::SynthConfig& config, double* fx, double* fy,
                           double* cx, double* cy);

// Volume (m^3) shared by two yaw-rotated boxes (centre, full size, yaw); exact (convex polygon
// clipping of the footprints times the z overlap).
double CuboidOverlapVolume(const Eigen::Vector3d& centre_a, const Eigen::Vector3d& size_a,
                           double yaw_a, const Eigen::Vector3d& centre_b,
                           const Eigen::Vector3d& size_b, double yaw_b);

}  // namespace hs
