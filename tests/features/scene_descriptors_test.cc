#include "lib/features/scene_descriptors.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace hs {
namespace {

constexpr double kPi = std::numbers::pi;

Intrinsics NyuCamera(int width = 640, int height = 480) {
  Intrinsics k;
  k.fx = 518.86;
  k.fy = 519.47;
  k.cx = (width - 1) / 2.0;
  k.cy = (height - 1) / 2.0;
  k.width = width;
  k.height = height;
  return k;
}

// Room from camera for a camera looking along room +y, pitched down by `pitch_down` radians.
Eigen::Matrix3d PitchedDown(double pitch_down) {
  Eigen::Matrix3d level;
  level << 1, 0, 0, 0, 0, 1, 0, -1, 0;  // camera x -> room x, z -> y, y (down) -> -z
  const double a = -pitch_down;
  Eigen::Matrix3d rx;
  rx << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  return rx * level;
}

// A textured colour frame and the depth of a floor 1.4 m below a camera pitched down 20
// degrees (no depth above the horizon, or beyond 20 m), with that floor and two walls as its
// layout.
SceneInput FloorScene() {
  SceneInput in;
  in.camera = NyuCamera();
  in.room_from_camera = PitchedDown(20 * kPi / 180);
  in.floor_height = -1.4;
  in.floor_found = true;
  in.walls = {{Eigen::Vector3d(0, -1, 0), -4.0}, {Eigen::Vector3d(1, 0, 0), -1.5}};
  in.rgb.create(480, 640, CV_8UC3);
  in.depth.create(480, 640, CV_32FC1);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      in.rgb.at<cv::Vec3b>(v, u) = cv::Vec3b(static_cast<uint8_t>((u * 7 + v * 3) % 256),
                                             static_cast<uint8_t>((u * u / 64 + v) % 256),
                                             static_cast<uint8_t>((v * v / 32) % 256));
      const Eigen::Vector3d ray =
          in.room_from_camera *
          Eigen::Vector3d((u - in.camera.cx) / in.camera.fx, (v - in.camera.cy) / in.camera.fy, 1);
      const double t = ray.z() < -1e-3 ? in.floor_height / ray.z() : 0.0;
      in.depth.at<float>(v, u) = t < 20 ? static_cast<float>(t) : 0.0f;
    }
  return in;
}

// Vertical stripes (intensity varying along u only), period 16 pixels, no depth.
SceneInput Stripes() {
  SceneInput in;
  in.camera = NyuCamera();
  in.rgb.create(480, 640, CV_8UC3);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      const auto g = static_cast<uint8_t>(128 + 100 * std::sin(2 * kPi * u / 16.0));
      in.rgb.at<cv::Vec3b>(v, u) = cv::Vec3b(g, g, g);
    }
  in.depth = cv::Mat::zeros(480, 640, CV_32FC1);
  return in;
}

std::vector<float> MustCompute(const SceneInput& in, const SceneDescriptorOptions& o = {}) {
  auto values = ComputeSceneDescriptor(in, o);
  EXPECT_TRUE(values.ok()) << values.status().ToString();
  return values.ok() ? *values : std::vector<float>();
}

// The values whose names start with `prefix`.
std::vector<float> Block(const std::vector<float>& values, const std::string& prefix,
                         const SceneDescriptorOptions& o = {}) {
  const std::vector<std::string> names = SceneDescriptorNames(o);
  std::vector<float> block;
  for (size_t i = 0; i < names.size() && i < values.size(); ++i)
    if (names[i].rfind(prefix, 0) == 0) block.push_back(values[i]);
  return block;
}

float Value(const std::vector<float>& values, const std::string& name,
            const SceneDescriptorOptions& o = {}) {
  const std::vector<std::string> names = SceneDescriptorNames(o);
  const auto it = std::find(names.begin(), names.end(), name);
  EXPECT_NE(it, names.end()) << name;
  return it == names.end() ? NAN : values[it - names.begin()];
}

int ArgMax(const std::vector<float>& v) {
  return static_cast<int>(std::max_element(v.begin(), v.end()) - v.begin());
}

double Sum(const std::vector<float>& v) {
  double s = 0;
  for (const float x : v) s += x;
  return s;
}

::testing::AssertionResult NamesField(const Status& status, const std::string& field) {
  if (status.code() != StatusCode::kInvalidArgument)
    return ::testing::AssertionFailure() << "want InvalidArgument, got " << status.ToString();
  if (status.message().rfind(field, 0) != 0)
    return ::testing::AssertionFailure()
           << "want a message starting '" << field << "', got '" << status.message() << "'";
  return ::testing::AssertionSuccess();
}

TEST(SceneDescriptorTest, SizesMatchNames) {
  const SceneInput in = FloorScene();
  const std::vector<std::string> names = SceneDescriptorNames();
  EXPECT_EQ(names.size(), 512u + 2 * 252u + 192u + 17u + 26u);
  EXPECT_EQ(MustCompute(in).size(), names.size());
  EXPECT_EQ(std::set<std::string>(names.begin(), names.end()).size(), names.size());
  EXPECT_EQ(names.front(), "gist.s0.o0.c0");
  EXPECT_NE(std::find(names.begin(), names.end(), "gist.s0.o3.c5"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "hog.depth.l2.c15.o11"), names.end());
  EXPECT_EQ(names.back(), "room.height.11");

  SceneDescriptorOptions o;
  o.gist_scales = 3;
  o.gist_orientations = 6;
  o.hog_depth = false;
  o.hog_levels = 2;
  o.hog_bins = 9;
  o.colour_joint_ab_bins = 4;
  o.wall_slots = 0;
  EXPECT_EQ(MustCompute(in, o).size(), SceneDescriptorNames(o).size());
  o = {};
  o.gist = o.hog_rgb = o.hog_depth = o.colour = false;
  EXPECT_EQ(MustCompute(in, o).size(), SceneDescriptorNames(o).size());
  EXPECT_EQ(SceneDescriptorNames(o).size(), 17u + 26u);
}

TEST(SceneDescriptorTest, FiniteWithNoDepthNoFloorAndNoWalls) {
  SceneInput in = FloorScene();
  in.depth.setTo(0.0f);
  in.floor_found = false;
  in.floor_height = 0.0;
  in.walls.clear();
  const std::vector<float> values = MustCompute(in);
  for (size_t i = 0; i < values.size(); ++i)
    ASSERT_TRUE(std::isfinite(values[i])) << SceneDescriptorNames()[i];
  // The documented fallbacks.
  EXPECT_EQ(Value(values, "depth.missing"), 1.0f);
  EXPECT_EQ(Sum(Block(values, "depth.log.")), 0.0);
  EXPECT_EQ(Sum(Block(values, "hog.depth.")), 0.0);
  EXPECT_EQ(Value(values, "room.floor_found"), 0.0f);
  EXPECT_FLOAT_EQ(Value(values, "room.camera_height"),
                  static_cast<float>(SceneDescriptorOptions{}.fallback_camera_height_m));
  EXPECT_EQ(Value(values, "room.num_walls"), 0.0f);
  EXPECT_EQ(Sum(Block(values, "room.wall_distance.")), 0.0);
  EXPECT_EQ(Sum(Block(values, "room.horizontal_distance.")), 0.0);
  EXPECT_EQ(Sum(Block(values, "room.height.")), 0.0);
  EXPECT_GT(Sum(Block(values, "gist.")), 0.0);  // the image is still there
}

TEST(SceneDescriptorTest, MissingWallsTakeTheFarPercentile) {
  SceneInput in = FloorScene();
  in.floor_found = false;
  in.walls = {{Eigen::Vector3d(0, -1, 0), -3.0}};
  const std::vector<float> values = MustCompute(in);
  for (const float v : values) ASSERT_TRUE(std::isfinite(v));
  const float far = Value(values, "room.horizontal_distance.p95");
  EXPECT_GT(far, 1.0f);
  EXPECT_FLOAT_EQ(Value(values, "room.wall_distance.0"), 3.0f);
  for (int k = 1; k < 4; ++k)
    EXPECT_EQ(Value(values, "room.wall_distance." + std::to_string(k)), far) << k;
  EXPECT_FLOAT_EQ(Value(values, "room.camera_height"), 1.3f);
}

TEST(SceneDescriptorTest, RoomStatisticsOfAFloor) {
  const SceneInput in = FloorScene();
  const std::vector<float> values = MustCompute(in);
  EXPECT_EQ(Value(values, "room.floor_found"), 1.0f);
  EXPECT_FLOAT_EQ(Value(values, "room.camera_height"), 1.4f);  // -floor_height
  EXPECT_NEAR(Value(values, "room.camera_pitch"), -20 * kPi / 180, 1e-6);
  EXPECT_NEAR(Value(values, "room.camera_roll"), 0.0, 1e-6);
  EXPECT_EQ(Value(values, "room.num_walls"), 2.0f);
  EXPECT_FLOAT_EQ(Value(values, "room.wall_distance.0"), 1.5f);  // ascending
  EXPECT_FLOAT_EQ(Value(values, "room.wall_distance.1"), 4.0f);
  // Every point is on the floor: height 0, the first bin.
  EXPECT_NEAR(Value(values, "room.height.0"), 1.0, 1e-6);
  EXPECT_NEAR(Sum(Block(values, "room.height.")), 1.0, 1e-5);
  // The nearest floor seen: the bottom image row's ray, 1.4 / tan(20 + 24.8 deg) ~ 1.41 m.
  const float p5 = Value(values, "room.horizontal_distance.p5");
  EXPECT_GT(p5, 1.41f);
  EXPECT_LT(p5, Value(values, "room.horizontal_distance.p50"));
  // Depth block: a distribution over the sampled pixels with the missing ones.
  const double depth_sum = Sum(Block(values, "depth."));
  EXPECT_NEAR(depth_sum, 1.0, 1e-5);
  EXPECT_GT(Value(values, "depth.missing"), 0.0f);  // the sky above the horizon
  // The colour histograms each sum to 1.
  EXPECT_NEAR(Sum(Block(values, "colour.l.")), 1.0, 1e-5);
  EXPECT_NEAR(Sum(Block(values, "colour.a.")), 1.0, 1e-5);
  EXPECT_NEAR(Sum(Block(values, "colour.b.")), 1.0, 1e-5);
  EXPECT_NEAR(Sum(Block(values, "colour.lab.")), 1.0, 1e-5);
  // A sloping floor has depth gradients.
  EXPECT_GT(Sum(Block(values, "hog.depth.")), 0.0);
}

TEST(SceneDescriptorTest, HogOfVerticalStripesPeaksInTheHorizontalGradientBin) {
  SceneInput in = Stripes();
  const std::vector<float> upright = MustCompute(in);
  const std::vector<float> level0 = Block(upright, "hog.rgb.l0.");
  ASSERT_EQ(level0.size(), 12u);
  EXPECT_EQ(ArgMax(level0), 0);
  for (int c = 0; c < 16; ++c)
    EXPECT_EQ(ArgMax(Block(upright, "hog.rgb.l2.c" + std::to_string(c) + ".")), 0) << c;
  EXPECT_EQ(Sum(Block(upright, "hog.depth.")), 0.0);  // no depth, no depth gradients

  // Rotated 90 degrees the stripes are horizontal: the vertical-gradient bin, 90 / 15 = 6.
  cv::rotate(in.rgb, in.rgb, cv::ROTATE_90_CLOCKWISE);
  cv::rotate(in.depth, in.depth, cv::ROTATE_90_CLOCKWISE);
  in.camera = NyuCamera(480, 640);
  const std::vector<float> rotated = MustCompute(in);
  EXPECT_EQ(ArgMax(Block(rotated, "hog.rgb.l0.")), 6);
  for (int c = 0; c < 16; ++c)
    EXPECT_EQ(ArgMax(Block(rotated, "hog.rgb.l2.c" + std::to_string(c) + ".")), 6) << c;
}

TEST(SceneDescriptorTest, GistOfVerticalStripesFavoursTheHorizontalFrequency) {
  const std::vector<float> values = MustCompute(Stripes());
  std::vector<float> per_orientation(8, 0.0f);
  for (int k = 0; k < 8; ++k)
    for (int s = 0; s < 4; ++s)
      per_orientation[k] += static_cast<float>(
          Sum(Block(values, "gist.s" + std::to_string(s) + ".o" + std::to_string(k) + ".")));
  EXPECT_EQ(ArgMax(per_orientation), 0);
}

TEST(SceneDescriptorTest, GistOfABlankImageIsZero) {
  SceneInput in = FloorScene();
  in.rgb.setTo(cv::Scalar(90, 120, 200));
  const std::vector<float> gist = Block(MustCompute(in), "gist.");
  ASSERT_EQ(gist.size(), 512u);
  for (size_t i = 0; i < gist.size(); ++i) ASSERT_EQ(gist[i], 0.0f) << i;
  EXPECT_EQ(Sum(Block(MustCompute(in), "hog.rgb.")), 0.0);
}

TEST(SceneDescriptorTest, DeterministicAcrossCallsAndThreads) {
  const SceneInput in = FloorScene();
  const std::vector<float> first = MustCompute(in);
  std::vector<float> a, b;
  std::thread ta([&] { a = MustCompute(in); });
  std::thread tb([&] { b = MustCompute(in); });
  ta.join();
  tb.join();
  EXPECT_EQ(first, a);
  EXPECT_EQ(first, b);
}

TEST(SceneDescriptorTest, BadInputNamesTheField) {
  const SceneInput good = FloorScene();
  const auto status = [](const SceneInput& in) { return ComputeSceneDescriptor(in).status(); };
  SceneInput in = good;
  cv::cvtColor(good.rgb, in.rgb, cv::COLOR_RGB2GRAY);
  EXPECT_TRUE(NamesField(status(in), "rgb:"));
  in = good;
  in.rgb = cv::Mat();
  EXPECT_TRUE(NamesField(status(in), "rgb:"));
  in = good;
  good.depth.convertTo(in.depth, CV_16U, 1000);
  EXPECT_TRUE(NamesField(status(in), "depth:"));
  in = good;
  in.depth = cv::Mat::zeros(240, 320, CV_32FC1);
  EXPECT_TRUE(NamesField(status(in), "depth:"));
  in = good;
  in.camera = NyuCamera(320, 240);
  EXPECT_TRUE(NamesField(status(in), "camera:"));
  in = good;
  in.camera.fx = 0;
  EXPECT_TRUE(NamesField(status(in), "camera:"));
  in = good;
  in.room_from_camera(0, 0) = 2;
  EXPECT_TRUE(NamesField(status(in), "room_from_camera:"));
  in = good;
  in.room_from_camera = -good.room_from_camera;  // a reflection
  EXPECT_TRUE(NamesField(status(in), "room_from_camera:"));
  in = good;
  in.floor_height = 0.5;
  EXPECT_TRUE(NamesField(status(in), "floor_height:"));
  in.floor_found = false;  // then it is not read
  EXPECT_TRUE(status(in).ok());
  in = good;
  in.walls[0].first = Eigen::Vector3d(0, -0.8, 0.6);
  EXPECT_TRUE(NamesField(status(in), "walls[0].normal:"));
  in = good;
  in.walls[1].second = 0.5;
  EXPECT_TRUE(NamesField(status(in), "walls[1].offset:"));
}

TEST(SceneDescriptorTest, BadOptionsNameTheField) {
  const SceneInput in = FloorScene();
  const auto status = [&](const SceneDescriptorOptions& o) {
    return ComputeSceneDescriptor(in, o).status();
  };
  SceneDescriptorOptions o;
  o.gist_grid = 0;
  EXPECT_TRUE(NamesField(status(o), "gist_grid:"));
  o = {};
  o.gist_grid = 3;  // does not divide 128
  EXPECT_TRUE(NamesField(status(o), "gist_grid:"));
  o = {};
  o.hog_cells = 6;  // not a multiple of 4
  EXPECT_TRUE(NamesField(status(o), "hog_cells:"));
  o = {};
  o.max_depth_m = 0.2;
  EXPECT_TRUE(NamesField(status(o), "max_depth_m:"));
  o = {};
  o.fallback_camera_height_m = NAN;
  EXPECT_TRUE(NamesField(status(o), "fallback_camera_height_m:"));
  o = {};
  o.hog_clip = 0;
  EXPECT_TRUE(NamesField(status(o), "hog_clip:"));
  EXPECT_TRUE(SceneDescriptorOptions{}.Check().ok());
}

}  // namespace
}  // namespace hs
