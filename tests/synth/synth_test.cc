// Tests for lib/synth: configs, names, determinism, depth and label consistency with the truth,
// non-interpenetration, the Kinect model's holes and noise, scene-type frequencies, the
// accelerometer and the split. Frames are rendered small (160 x 120) to keep this fast.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <google/protobuf/text_format.h>
#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>

#include "lib/synth/generator.h"
#include "lib/synth/render.h"
#include "lib/synth/scene.h"

#ifndef HS_SOURCE_DIR
#define HS_SOURCE_DIR "."
#endif
#ifndef HS_SHARED_DIR
#define HS_SHARED_DIR "../shared"
#endif

namespace hs {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using holiscene::SynthConfig;

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string SharedDir() {
  const char* env = std::getenv("HS_SHARED_DIR");
  return env ? env : HS_SHARED_DIR;
}

SynthConfig LoadConfig(const std::string& name) {
  SynthConfig c;
  const std::string path = std::string(HS_SOURCE_DIR) + "/configs/synth/" + name;
  const std::string text = ReadFile(path);
  EXPECT_FALSE(text.empty()) << path;
  EXPECT_TRUE(google::protobuf::TextFormat::ParseFromString(text, &c)) << path;
  return c;
}

// The demo config at 160 x 120.
SynthConfig SmallConfig() {
  SynthConfig c = LoadConfig("demo.pbtxt");
  c.set_width(160);
  c.set_height(120);
  return c;
}

Matrix3d CameraRotation(const holiscene::SynthFrameTruth& t) {
  Matrix3d r;
  for (int i = 0; i < 9; ++i) r(i / 3, i % 3) = t.camera().room_from_camera().m(i);
  return r;
}

// Back-projects pixel (x, y) at depth z into the room frame.
Vector3d RoomPoint(const holiscene::SynthFrameTruth& t, int x, int y, double z) {
  const auto& k = t.camera().intrinsics();
  const Vector3d pc(z * (x - k.cx()) / k.fx(), z * (y - k.cy()) / k.fy(), z);
  const auto& p = t.camera().position();
  return CameraRotation(t) * pc + Vector3d(p.x(), p.y(), p.z());
}

bool InsideCuboid(const holiscene::Cuboid& c, const Vector3d& p, double margin) {
  const Vector3d d = p - Vector3d(c.centre().x(), c.centre().y(), c.centre().z());
  const double cs = std::cos(c.yaw()), sn = std::sin(c.yaw());
  const double lx = cs * d.x() + sn * d.y(), ly = -sn * d.x() + cs * d.y();
  return std::abs(lx) <= c.size().x() / 2 + margin && std::abs(ly) <= c.size().y() / 2 + margin &&
         std::abs(d.z()) <= c.size().z() / 2 + margin;
}

// Kinect depth noise bound at depth z for the default model: 4 sigma of the disparity noise
// plus one quantisation step, in metres.
double DepthTolerance(const SynthConfig& c, double z) {
  const double fb = c.kinect().focal_px() * c.kinect().baseline_m();
  return z * z * (4 * c.kinect().disparity_noise_px() + c.kinect().disparity_step_px()) / fb + 0.002;
}

// ---------------------------------------------------------------------------------------------

TEST(SynthConfigTest, ShippedConfigsAreValidAndShareTheTable) {
  const SynthConfig demo = LoadConfig("demo.pbtxt");
  const SynthConfig nyu = LoadConfig("nyu-like.pbtxt");
  EXPECT_TRUE(ValidateSynthConfig(demo).ok()) << ValidateSynthConfig(demo).ToString();
  EXPECT_TRUE(ValidateSynthConfig(nyu).ok()) << ValidateSynthConfig(nyu).ToString();
  EXPECT_EQ(demo.frames(), 120);
  EXPECT_EQ(demo.train_frames(), 66);
  EXPECT_EQ(nyu.frames(), 1449);
  EXPECT_EQ(nyu.train_frames(), 795);
  ASSERT_EQ(demo.scene_types_size(), nyu.scene_types_size());
  for (int i = 0; i < demo.scene_types_size(); ++i)
    EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(demo.scene_types(i), nyu.scene_types(i)))
        << demo.scene_types(i).name();
  std::set<std::string> names;
  for (const auto& t : demo.scene_types()) names.insert(t.name());
  for (const char* required : {"bedroom", "kitchen", "living_room", "bathroom", "dining_room",
                               "office", "home_office", "classroom", "bookstore"})
    EXPECT_TRUE(names.count(required)) << required;
}

TEST(SynthConfigTest, ValidationNamesTheField) {
  SynthConfig c = SmallConfig();
  ASSERT_TRUE(ValidateSynthConfig(c).ok());

  SynthConfig bad = c;
  bad.mutable_scene_types(1)->mutable_objects(0)->set_name("couch");
  Status s = ValidateSynthConfig(bad);
  EXPECT_TRUE(s.IsInvalidArgument());
  EXPECT_NE(s.message().find("scene_types[1].objects[0].name"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("couch"), std::string::npos);

  bad = c;
  bad.set_train_frames(bad.frames() + 1);
  s = ValidateSynthConfig(bad);
  EXPECT_TRUE(s.IsInvalidArgument());
  EXPECT_NE(s.message().find("train_frames"), std::string::npos) << s.message();

  bad = c;
  bad.set_room_width_min_m(6);
  bad.set_room_width_max_m(4);
  s = ValidateSynthConfig(bad);
  EXPECT_NE(s.message().find("room_width_min_m"), std::string::npos) << s.message();

  bad = c;
  bad.set_width(8);  // below the schema's (min_value)
  s = ValidateSynthConfig(bad);
  EXPECT_TRUE(s.IsInvalidArgument());
  EXPECT_NE(s.message().find("'width'"), std::string::npos) << s.message();

  bad = c;
  bad.mutable_kinect()->set_disparity_noise_px(-1);
  s = ValidateSynthConfig(bad);
  EXPECT_NE(s.message().find("kinect.disparity_noise_px"), std::string::npos) << s.message();

  bad = c;
  bad.clear_scene_types();
  EXPECT_TRUE(ValidateSynthConfig(bad).IsInvalidArgument());

  EXPECT_TRUE(GenerateFrame(c, 0).status().IsInvalidArgument());
  EXPECT_TRUE(GenerateFrame(c, c.frames() + 1).status().IsInvalidArgument());
}

TEST(SynthNamesTest, LabelNamesAreNyuRawNamesAndCoverTheClasses) {
  const std::string path = SharedDir() + "/data/real/nyuv2-meta/derived/classes894.csv";
  std::ifstream in(path);
  ASSERT_TRUE(in.good()) << path;
  std::set<std::string> nyu;
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    const size_t a = line.find(','), b = line.find(',', a + 1);
    nyu.insert(line.substr(a + 1, b - a - 1));
  }
  ASSERT_GT(nyu.size(), 800u);
  const auto& names = SynthLabelNames();
  std::set<std::string> unique(names.begin(), names.end());
  EXPECT_EQ(unique.size(), names.size());
  for (const std::string& n : names) EXPECT_TRUE(nyu.count(n)) << "'" << n << "' is not an NYU raw name";
  EXPECT_EQ(names[0], "floor");
  EXPECT_EQ(names[1], "wall");
  EXPECT_EQ(names[2], "ceiling");
  ASSERT_EQ(SynthClassNames().size(), 21u);
  std::vector<int> per_class(21, 0);
  for (size_t i = 0; i < names.size(); ++i) {
    const int c = SynthClassOfLabel(static_cast<int>(i) + 1);
    EXPECT_EQ(SynthLabelOf(names[i]), static_cast<int>(i) + 1);
    if (c >= 0) ++per_class[c];
  }
  for (int c = 0; c < 21; ++c) EXPECT_GT(per_class[c], 0) << SynthClassNames()[c];
  EXPECT_EQ(SynthClassNames()[SynthClassOfLabel(SynthLabelOf("night stand"))], "chest");
  EXPECT_EQ(SynthClassNames()[SynthClassOfLabel(SynthLabelOf("coffee table"))], "table");
  EXPECT_EQ(SynthClassNames()[SynthClassOfLabel(SynthLabelOf("bookshelf"))], "shelf");
  EXPECT_EQ(SynthClassOfLabel(SynthLabelOf("pillow")), -1);
  EXPECT_EQ(SynthLabelOf("couch"), 0);
}

// ---------------------------------------------------------------------------------------------

void ExpectSameFrame(const SynthFrameData& a, const SynthFrameData& b) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_TRUE(a.rgb == b.rgb);
  EXPECT_TRUE(a.depth == b.depth);
  EXPECT_TRUE(a.raw_depth == b.raw_depth);
  EXPECT_TRUE(a.true_depth == b.true_depth);
  EXPECT_TRUE(a.labels == b.labels);
  EXPECT_TRUE(a.instances == b.instances);
  EXPECT_TRUE(a.accel == b.accel);
  EXPECT_EQ(a.truth.SerializeAsString(), b.truth.SerializeAsString());
}

TEST(SynthGeneratorTest, FramesAreDeterministicInAnyOrderAndThread) {
  const SynthConfig c = SmallConfig();
  std::vector<SynthFrameData> forward;
  for (int i = 1; i <= 6; ++i) {
    auto f = GenerateFrame(c, i);
    ASSERT_TRUE(f.ok()) << f.status().ToString();
    forward.push_back(std::move(*f));
  }
  // Backwards on another thread, into buffers that held a different frame each time.
  std::vector<SynthFrameData> backward(6);
  std::thread t([&] {
    SynthFrameData reused;
    for (int i = 6; i >= 1; --i) {
      ASSERT_TRUE(GenerateFrameInto(c, i, &reused).ok());
      backward[i - 1] = reused;
    }
  });
  t.join();
  for (int i = 0; i < 6; ++i) {
    SCOPED_TRACE("frame " + std::to_string(i + 1));
    ExpectSameFrame(forward[i], backward[i]);
  }
  for (int i = 1; i < 6; ++i) {
    EXPECT_FALSE(forward[0].rgb == forward[i].rgb);
    EXPECT_FALSE(forward[0].depth == forward[i].depth);
  }
  SynthConfig reseeded = c;
  reseeded.set_seed(c.seed() + 1);
  auto r = GenerateFrame(reseeded, 1);
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(forward[0].rgb == r->rgb);
}

TEST(SynthGeneratorTest, BuffersAndTruthAreWellFormed) {
  const SynthConfig c = SmallConfig();
  for (int i = 1; i <= 12; ++i) {
    auto f = GenerateFrame(c, i);
    ASSERT_TRUE(f.ok()) << f.status().ToString();
    const size_t n = 160 * 120;
    ASSERT_EQ(f->width, 160);
    ASSERT_EQ(f->height, 120);
    ASSERT_EQ(f->rgb.size(), 3 * n);
    ASSERT_EQ(f->depth.size(), n);
    ASSERT_EQ(f->raw_depth.size(), n);
    ASSERT_EQ(f->labels.size(), n);
    ASSERT_EQ(f->instances.size(), n);
    // Filled depth: no holes anywhere, and the raw value wherever the sensor had one.
    for (size_t k = 0; k < n; ++k) {
      ASSERT_TRUE(std::isfinite(f->depth[k]) && f->depth[k] > 0) << "hole at pixel " << k;
      if (f->raw_depth[k] > 0) {
        ASSERT_EQ(f->depth[k], f->raw_depth[k]);
      }
    }
    const auto& t = f->truth;
    EXPECT_EQ(t.frame_index(), i);
    EXPECT_EQ(t.frame_id(), SynthFrameId(i));
    EXPECT_EQ(t.walls_size(), 4);
    EXPECT_EQ(t.floor_height(), 0.0);
    const auto& k = t.camera().intrinsics();
    EXPECT_NEAR(k.fx(), 518.8579 / 4, 1e-9);
    EXPECT_NEAR(k.cx(), (324.5824 + 0.5) / 4 - 0.5, 1e-9);
    const Matrix3d r = CameraRotation(t);
    EXPECT_LT((r * r.transpose() - Matrix3d::Identity()).norm(), 1e-9);
    EXPECT_NEAR(r.determinant(), 1.0, 1e-9);
    const auto& p = t.camera().position();
    EXPECT_GT(p.x(), 0);
    EXPECT_LT(p.x(), t.room_width());
    EXPECT_GT(p.y(), 0);
    EXPECT_LT(p.y(), t.room_depth());
    EXPECT_GE(p.z(), c.camera_height_min_m() - 1e-9);
    EXPECT_LE(p.z(), c.camera_height_max_m() + 1e-9);
    EXPECT_GE(t.camera().pitch_deg(), c.camera_pitch_min_deg() - 1e-9);
    EXPECT_LE(t.camera().pitch_deg(), c.camera_pitch_max_deg() + 1e-9);
    EXPECT_LE(std::abs(t.camera().roll_deg()), c.camera_roll_max_deg() + 1e-9);
    for (const auto& o : t.objects()) {
      EXPECT_NE(std::find(SynthClassNames().begin(), SynthClassNames().end(), o.class_name()),
                SynthClassNames().end());
      EXPECT_EQ(SynthLabelNames()[o.label() - 1], o.raw_name());
      EXPECT_GT(o.pixel_count(), 0);
      EXPECT_GT(o.cuboid().size().x(), 0.0);
    }
  }
}

TEST(SynthGeneratorTest, DepthAgreesWithTheCameraAndTheRoom) {
  const SynthConfig c = SmallConfig();
  const int floor = SynthLabelOf("floor"), wall = SynthLabelOf("wall");
  int floor_pixels = 0, raw_checked = 0, raw_within = 0;
  for (int i = 1; i <= 10; ++i) {
    auto f = GenerateFrame(c, i);
    ASSERT_TRUE(f.ok());
    const auto& t = f->truth;
    for (int y = 0; y < f->height; ++y)
      for (int x = 0; x < f->width; ++x) {
        const size_t k = static_cast<size_t>(y) * f->width + x;
        if (f->labels[k] == floor) {
          ++floor_pixels;
          EXPECT_NEAR(RoomPoint(t, x, y, f->true_depth[k]).z(), 0.0, 1e-3);
          if (f->raw_depth[k] > 0) {
            ++raw_checked;
            // Noise is along the ray; bound the height error by the depth error's vertical share.
            const double dz = std::abs(RoomPoint(t, x, y, f->raw_depth[k]).z());
            raw_within += dz <= DepthTolerance(c, f->true_depth[k]);
          }
        } else if (f->labels[k] == wall) {
          const Vector3d p = RoomPoint(t, x, y, f->true_depth[k]);
          double best = 1e9;
          for (const auto& w : t.walls())
            best = std::min(best, std::abs(w.normal().x() * p.x() + w.normal().y() * p.y() - w.offset()));
          EXPECT_LT(best, 0.02) << "wall pixel off every wall plane";  // baseboards stand 1.2 cm out
        }
        // Raw depth, where valid, is the true depth plus bounded Kinect noise.
        if (f->raw_depth[k] > 0) {
          EXPECT_LE(std::abs(f->raw_depth[k] - f->true_depth[k]), DepthTolerance(c, f->true_depth[k]) * 1.5);
        }
      }
  }
  EXPECT_GT(floor_pixels, 2000);
  ASSERT_GT(raw_checked, 1000);
  EXPECT_GT(static_cast<double>(raw_within) / raw_checked, 0.99);
}

TEST(SynthGeneratorTest, LabelsAndInstancesMatchTheTruth) {
  const SynthConfig c = SmallConfig();
  int objects = 0;
  for (int i = 1; i <= 16; ++i) {
    auto f = GenerateFrame(c, i);
    ASSERT_TRUE(f.ok());
    const auto& t = f->truth;
    std::map<std::pair<int, int>, int> truth_index;
    for (int o = 0; o < t.objects_size(); ++o) {
      const auto key = std::make_pair(t.objects(o).label(), t.objects(o).instance());
      EXPECT_TRUE(truth_index.emplace(key, o).second) << "duplicate (label, instance)";
    }
    std::vector<int> pixels(t.objects_size(), 0), inside(t.objects_size(), 0);
    for (int y = 0; y < f->height; ++y)
      for (int x = 0; x < f->width; ++x) {
        const size_t k = static_cast<size_t>(y) * f->width + x;
        const int label = f->labels[k], inst = f->instances[k];
        EXPECT_EQ(label == 0, inst == 0);
        if (SynthClassOfLabel(label) < 0) continue;
        auto it = truth_index.find({label, inst});
        ASSERT_NE(it, truth_index.end()) << "class pixel without a truth object";
        ++pixels[it->second];
        inside[it->second] += InsideCuboid(t.objects(it->second).cuboid(),
                                           RoomPoint(t, x, y, f->true_depth[k]), 1e-3);
      }
    for (int o = 0; o < t.objects_size(); ++o) {
      EXPECT_EQ(pixels[o], t.objects(o).pixel_count()) << t.objects(o).raw_name();
      // Every pixel of an object is a point of its true cuboid.
      EXPECT_EQ(inside[o], pixels[o]) << t.objects(o).raw_name();
      ++objects;
    }
  }
  EXPECT_GT(objects, 30);
}

TEST(SynthSceneTest, CuboidOverlapVolumeIsExact) {
  const Vector3d one(1, 1, 1);
  EXPECT_NEAR(CuboidOverlapVolume({0, 0, 0}, one, 0, {0.5, 0, 0}, one, 0), 0.5, 1e-12);
  EXPECT_NEAR(CuboidOverlapVolume({0, 0, 0}, one, 0, {0, 0, 0}, one, M_PI / 4), 2 * (std::sqrt(2.0) - 1), 1e-9);
  EXPECT_NEAR(CuboidOverlapVolume({0, 0, 0}, one, 0.3, {0, 0, 0.75}, one, 0.3), 0.25, 1e-9);
  EXPECT_EQ(CuboidOverlapVolume({0, 0, 0}, one, 0, {1, 0, 0}, one, 0), 0.0);  // touching
  EXPECT_EQ(CuboidOverlapVolume({0, 0, 0}, one, 0, {3, 0, 0}, one, 1.0), 0.0);
}

TEST(SynthSceneTest, ObjectsDoNotInterpenetrateAndStayInTheRoom) {
  const SynthConfig c = LoadConfig("nyu-like.pbtxt");
  int pairs = 0, class_objects = 0;
  for (int i = 1; i <= 150; ++i) {
    auto s = BuildScene(c, i);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    std::vector<const SynthObject*> solid;
    for (const SynthObject& o : s->objects) {
      // Class objects and the wall openings they must keep clear of.
      if (o.class_index >= 0 || o.raw_name == "door" || o.raw_name == "window") solid.push_back(&o);
      if (o.class_index < 0) continue;
      ++class_objects;
      const double cs = std::abs(std::cos(o.yaw)), sn = std::abs(std::sin(o.yaw));
      const double ex = cs * o.size.x() / 2 + sn * o.size.y() / 2, ey = sn * o.size.x() / 2 + cs * o.size.y() / 2;
      EXPECT_GE(o.centre.x() - ex, -1e-6) << o.raw_name;
      EXPECT_LE(o.centre.x() + ex, s->width + 1e-6) << o.raw_name;
      EXPECT_GE(o.centre.y() - ey, -1e-6) << o.raw_name;
      EXPECT_LE(o.centre.y() + ey, s->depth + 1e-6) << o.raw_name;
      EXPECT_GE(o.centre.z() - o.size.z() / 2, -1e-6) << o.raw_name;
      EXPECT_LE(o.centre.z() + o.size.z() / 2, s->height + 1e-6) << o.raw_name;
    }
    for (size_t a = 0; a < solid.size(); ++a)
      for (size_t b = a + 1; b < solid.size(); ++b) {
        ++pairs;
        const double v = CuboidOverlapVolume(solid[a]->centre, solid[a]->size, solid[a]->yaw,
                                             solid[b]->centre, solid[b]->size, solid[b]->yaw);
        EXPECT_LT(v, 1e-6) << "frame " << i << ": " << solid[a]->raw_name << " and " << solid[b]->raw_name;
      }
  }
  EXPECT_GT(class_objects, 1000);
  EXPECT_GT(pairs, 10000);
}

TEST(SynthSceneTest, SceneTypesFollowTheTable) {
  SynthConfig c = LoadConfig("nyu-like.pbtxt");
  const int n = 40000;
  c.set_frames(n);
  c.set_train_frames(0);
  std::vector<int> count(c.scene_types_size(), 0);
  for (int i = 1; i <= n; ++i) ++count[ChooseSceneType(c, i)];
  double total = 0;
  for (const auto& t : c.scene_types()) total += t.frequency();
  for (int k = 0; k < c.scene_types_size(); ++k) {
    const double p = c.scene_types(k).frequency() / total;
    const double tol = 4 * std::sqrt(p * (1 - p) / n) + 1e-4;
    EXPECT_NEAR(static_cast<double>(count[k]) / n, p, tol) << c.scene_types(k).name();
  }
  // The scene built for a frame is the type chosen for it.
  for (int i = 1; i <= 60; ++i) {
    auto s = BuildScene(c, i);
    ASSERT_TRUE(s.ok());
    EXPECT_EQ(s->scene_type, c.scene_types(ChooseSceneType(c, i)).name());
  }
}

TEST(SynthSceneTest, SceneTypesDecideTheFurniture) {
  const SynthConfig c = LoadConfig("nyu-like.pbtxt");
  std::map<std::string, std::map<std::string, int>> seen;
  std::map<std::string, int> scenes;
  for (int i = 1; i <= 400; ++i) {
    auto s = BuildScene(c, i);
    ASSERT_TRUE(s.ok());
    ++scenes[s->scene_type];
    std::set<std::string> classes;
    for (const SynthObject& o : s->objects)
      if (o.class_index >= 0) classes.insert(SynthClassNames()[o.class_index]);
    for (const std::string& k : classes) ++seen[s->scene_type][k];
  }
  auto rate = [&](const char* type, const char* cls) {
    return static_cast<double>(seen[type][cls]) / std::max(1, scenes[type]);
  };
  EXPECT_GT(rate("bedroom", "bed"), 0.75);
  EXPECT_LT(rate("kitchen", "bed"), 0.01);
  EXPECT_GT(rate("kitchen", "counter"), 0.8);
  EXPECT_GT(rate("bathroom", "toilet"), 0.5);
  EXPECT_LT(rate("living_room", "toilet"), 0.01);
  EXPECT_GT(rate("living_room", "sofa"), 0.8);
  EXPECT_GT(rate("dining_room", "chair"), 0.8);
}

// ---------------------------------------------------------------------------------------------
// The Kinect model on frames and on a hand-built scene.

TEST(SynthKinectTest, HolesBeyondRangeAndAtDiscontinuitiesNoneInFilledDepth) {
  SynthConfig c = SmallConfig();
  // Large rooms so that part of each view lies beyond the 8 m range.
  c.set_room_width_min_m(11);
  c.set_room_width_max_m(13);
  c.set_room_depth_min_m(11);
  c.set_room_depth_max_m(13);
  c.set_camera_pitch_min_deg(-8);
  c.set_camera_pitch_max_deg(-5);
  for (auto& t : *c.mutable_scene_types()) t.set_room_size_max_m(0);
  size_t far = 0, far_valid = 0, edge = 0, edge_missing = 0, smooth = 0, smooth_missing = 0;
  for (int i = 1; i <= 8; ++i) {
    auto f = GenerateFrame(c, i);
    ASSERT_TRUE(f.ok()) << f.status().ToString();
    const int w = f->width, h = f->height;
    for (int y = 1; y + 1 < h; ++y)
      for (int x = 1; x + 1 < w; ++x) {
        const size_t k = static_cast<size_t>(y) * w + x;
        const float z = f->true_depth[k];
        ASSERT_TRUE(std::isfinite(f->depth[k]));
        ASSERT_GT(f->depth[k], 0.0f) << "filled depth has a hole";
        if (z > c.kinect().max_range_m()) {
          ++far;
          far_valid += f->raw_depth[k] > 0;
          continue;
        }
        float jump = 0;
        for (size_t n : {k - 1, k + 1, k - w, k + w}) jump = std::max(jump, std::abs(f->true_depth[n] - z));
        if (jump > 0.15f * z) {
          ++edge;
          edge_missing += f->raw_depth[k] == 0;
        } else if (jump < 0.01f * z) {
          ++smooth;
          smooth_missing += f->raw_depth[k] == 0;
        }
      }
  }
  EXPECT_GT(far, 500u) << "the test needs pixels beyond range";
  EXPECT_EQ(far_valid, 0u);
  ASSERT_GT(edge, 200u);
  const double edge_rate = static_cast<double>(edge_missing) / edge;
  const double smooth_rate = static_cast<double>(smooth_missing) / smooth;
  EXPECT_GT(edge_rate, 0.3);
  EXPECT_GT(edge_rate, 3 * smooth_rate);
}

// A room with one box 2 m from the camera in front of a wall 4 m away.
SynthScene BoxScene(int width, int height) {
  SynthScene s;
  s.frame_index = 1;
  s.scene_type = "test";
  s.width = 6;
  s.depth = 8;
  s.height = 3;
  SynthMaterial grey;
  grey.albedo_a = grey.albedo_b = Eigen::Vector3f(0.5f, 0.5f, 0.5f);
  s.materials.push_back(grey);
  auto add = [&](const Vector3d& lo, const Vector3d& hi) {
    SynthObject o;
    o.raw_name = "box";
    o.label = SynthLabelOf("box");
    o.centre = (lo + hi) / 2;
    o.size = hi - lo;
    o.first_part = static_cast<int>(s.parts.size());
    o.num_parts = 1;
    SynthPart p;
    p.centre = o.centre;
    p.half_size = o.size / 2;
    p.object = static_cast<int>(s.objects.size());
    s.parts.push_back(p);
    s.objects.push_back(o);
  };
  add({-0.1, -0.1, -0.1}, {6.1, 8.1, 0});        // floor
  add({-0.1, 8, -0.1}, {6.1, 8.1, 3.1});         // far wall, 4 m ahead
  add({-0.1, -0.1, -0.1}, {6.1, 0, 3.1});        // the other walls and the ceiling
  add({-0.1, -0.1, -0.1}, {0, 8.1, 3.1});
  add({6, -0.1, -0.1}, {6.1, 8.1, 3.1});
  add({-0.1, -0.1, 3}, {6.1, 8.1, 3.1});
  add({2.7, 6.0, 1.0}, {3.3, 6.2, 2.0});         // the box, front face at 2 m
  s.lights.push_back({Vector3d(3, 4, 2.9), 1.0f, Eigen::Vector3f(1, 1, 1)});
  SynthCameraPose& c = s.camera;
  c.width = width;
  c.height = height;
  c.fx = 518.8579 * width / 640;
  c.fy = 519.4696 * height / 480;
  c.cx = (324.5824 + 0.5) * width / 640 - 0.5;
  c.cy = (252.7362 + 0.5) * height / 480 - 0.5;
  c.position = Vector3d(3, 4, 1.5);
  Matrix3d base;
  base << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  c.yaw = M_PI / 2;
  c.room_from_camera = Eigen::AngleAxisd(c.yaw, Vector3d::UnitZ()).toRotationMatrix() * base;
  return s;
}

TEST(SynthKinectTest, ProjectorShadowNoiseAndQuantisationFollowTheModel) {
  SynthConfig c = SmallConfig();
  c.set_width(320);
  c.set_height(240);
  c.mutable_kinect()->set_edge_missing_prob(0);
  const SynthScene s = BoxScene(320, 240);
  auto img = RenderScene(s, c);
  ASSERT_TRUE(img.ok()) << img.status().ToString();
  const int w = img->width, row = 120;
  // The box's left edge in this row, from the noise-free depth.
  int left = -1, right = -1;
  for (int x = 0; x < w; ++x) {
    const float z = img->true_depth[static_cast<size_t>(row) * w + x];
    if (z < 2.5f) {
      if (left < 0) left = x;
      right = x;
    }
  }
  ASSERT_GT(left, 20);
  ASSERT_LT(right, w - 20);
  // Shadow band to the box's left, as wide as the disparity jump f b (1/2 - 1/4) at this size.
  const double expected = s.camera.fx * c.kinect().baseline_m() * (1.0 / 2.0 - 1.0 / 4.0);
  int band = 0;
  for (int x = left - 1; x >= 0 && img->raw_depth[static_cast<size_t>(row) * w + x] == 0; --x) ++band;
  EXPECT_NEAR(band, expected, 2.0);
  // No shadow on the right side.
  EXPECT_GT(img->raw_depth[static_cast<size_t>(row) * w + right + 2], 0.0f);
  // The filled depth puts background, not the box, into the shadow.
  EXPECT_GT(img->depth[static_cast<size_t>(row) * w + left - band / 2], 3.5f);

  // Noise grows with z^2: compare the far wall (4 m) with the box face (2 m).
  auto spread = [&](float lo, float hi) {
    double sum = 0, sum2 = 0;
    int n = 0;
    std::set<float> levels;
    for (size_t k = 0; k < img->raw_depth.size(); ++k) {
      const float z = img->true_depth[k], r = img->raw_depth[k];
      if (z < lo || z > hi || r == 0) continue;
      const double e = r - z;
      sum += e;
      sum2 += e * e;
      ++n;
      levels.insert(r);
    }
    EXPECT_GT(n, 500);
    return std::sqrt(sum2 / n - (sum / n) * (sum / n));
  };
  const double near_sd = spread(1.99f, 2.01f), far_sd = spread(3.99f, 4.01f);
  EXPECT_GT(far_sd / near_sd, 2.5);
  EXPECT_LT(far_sd / near_sd, 6.5);
  // Quantised to 1/8 pixel of disparity: raw values on the box face take few distinct levels.
  std::set<float> levels;
  for (size_t k = 0; k < img->raw_depth.size(); ++k)
    if (img->true_depth[k] > 1.99f && img->true_depth[k] < 2.01f && img->raw_depth[k] > 0) levels.insert(img->raw_depth[k]);
  EXPECT_LT(levels.size(), 20u);
  const double step = 2.0 * 2.0 * c.kinect().disparity_step_px() / (c.kinect().focal_px() * c.kinect().baseline_m());
  std::vector<float> sorted(levels.begin(), levels.end());
  for (size_t k = 1; k < sorted.size(); ++k) EXPECT_NEAR(sorted[k] - sorted[k - 1], step, 0.25 * step);
}

TEST(SynthKinectTest, FilledDepthHasNoHolesWhenRawIsMostlyOrAllMissing) {
  SynthConfig c = SmallConfig();
  c.set_width(320);
  c.set_height(240);
  // Only depths of 1.9-2.1 m are in range: the box and a band of floor and of ceiling. The far
  // wall's hole touches every border, and the rows beyond the bands have no valid pixel at all.
  c.mutable_kinect()->set_min_range_m(1.9);
  c.mutable_kinect()->set_max_range_m(2.1);
  auto img = RenderScene(BoxScene(320, 240), c);
  ASSERT_TRUE(img.ok());
  size_t missing = 0;
  for (size_t k = 0; k < img->raw_depth.size(); ++k) {
    missing += img->raw_depth[k] == 0;
    ASSERT_GT(img->depth[k], 0.0f) << "pixel " << k;
    if (img->raw_depth[k] > 0) {
      ASSERT_EQ(img->depth[k], img->raw_depth[k]);
    }
  }
  EXPECT_GT(missing, img->raw_depth.size() / 3);
  // Nothing in range at all: the fill falls back to the maximum range.
  c.mutable_kinect()->set_min_range_m(0.45);
  c.mutable_kinect()->set_max_range_m(0.5);
  auto none = RenderScene(BoxScene(320, 240), c);
  ASSERT_TRUE(none.ok());
  for (size_t k = 0; k < none->raw_depth.size(); ++k) {
    ASSERT_EQ(none->raw_depth[k], 0.0f);
    ASSERT_EQ(none->depth[k], 0.5f);
  }
}

// ---------------------------------------------------------------------------------------------

TEST(SynthGeneratorTest, AccelerometerAgreesWithGravity) {
  const SynthConfig c = SmallConfig();
  for (int i = 1; i <= 20; ++i) {
    auto f = GenerateFrame(c, i);
    ASSERT_TRUE(f.ok());
    const Vector3d up_true = CameraRotation(f->truth).transpose() * Vector3d(0, 0, 1);
    const Vector3d up(f->accel[0], f->accel[1], f->accel[2]);
    EXPECT_NEAR(up.norm(), 1.0, 1e-5);
    const double angle = std::acos(std::clamp(up.normalized().dot(up_true), -1.0, 1.0)) * 180 / M_PI;
    EXPECT_LT(angle, 0.5) << "frame " << i;
    EXPECT_NEAR(f->accel[3], std::asin(up.z()) * 180 / M_PI, 1e-3);
    EXPECT_NEAR(f->accel[3], f->truth.camera().pitch_deg(), 0.5);
    ASSERT_EQ(f->truth.accel_size(), 4);
    EXPECT_EQ(f->truth.accel(3), f->accel[3]);
  }
}

TEST(SynthGeneratorTest, SplitIsDeterministicAndComplete) {
  const SynthConfig demo = LoadConfig("demo.pbtxt");
  auto s = SynthSplitFrames(demo);
  ASSERT_TRUE(s.ok());
  ASSERT_EQ(s->train.size(), 66u);
  ASSERT_EQ(s->test.size(), 54u);
  EXPECT_EQ(s->train.front(), 1);
  EXPECT_EQ(s->train.back(), 66);
  EXPECT_EQ(s->test.front(), 67);

  const SynthConfig nyu = LoadConfig("nyu-like.pbtxt");
  auto a = SynthSplitFrames(nyu);
  auto b = SynthSplitFrames(nyu);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->train, b->train);
  ASSERT_EQ(a->train.size(), 795u);
  ASSERT_EQ(a->test.size(), 654u);
  std::set<int> all(a->train.begin(), a->train.end());
  all.insert(a->test.begin(), a->test.end());
  EXPECT_EQ(all.size(), 1449u);
  EXPECT_EQ(*all.begin(), 1);
  EXPECT_EQ(*all.rbegin(), 1449);
  EXPECT_NE(a->train.back(), 795);  // shuffled, not the first 795
  for (int i : {a->train[0], a->test[0], a->test[10]}) {
    auto t = IsSynthTrainFrame(nyu, i);
    ASSERT_TRUE(t.ok());
    EXPECT_EQ(*t, std::binary_search(a->train.begin(), a->train.end(), i));
  }
  SynthConfig small = nyu;
  small.set_width(160);
  small.set_height(120);
  auto f = GenerateFrame(small, a->test[0]);
  ASSERT_TRUE(f.ok());
  EXPECT_FALSE(f->truth.train());
}

}  // namespace
}  // namespace hs
