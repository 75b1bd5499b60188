// Tests of the dense RGB-D kernel descriptors: the finite maps of known patches (constant,
// ramps, constant colour, a floor and a wall seen by a tilted camera), the model's determinism
// and round trip, the pooling rule, the region statistics and the input checks.
#include "lib/features/kernel_descriptors.h"

#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "lib/core/rng.h"

namespace hs {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kWidth = 64;
constexpr int kHeight = 48;

Intrinsics TestCamera() {
  Intrinsics k;
  k.fx = k.fy = 60.0;
  k.cx = (kWidth - 1) / 2.0;
  k.cy = (kHeight - 1) / 2.0;
  k.width = kWidth;
  k.height = kHeight;
  return k;
}

// Camera looking along room +y, pitched by `pitch` radians (negative = down): p_room = R p_cam.
Eigen::Matrix3d RoomFromCamera(double pitch) {
  Eigen::Matrix3d level;
  level << 1, 0, 0,  //
      0, 0, 1,       //
      0, -1, 0;
  const Eigen::Matrix3d tilt =
      Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()).toRotationMatrix();
  return tilt * level;
}

// Depth of the nearest of the room-frame planes n . p = d in front of the camera (0 if none).
cv::Mat RenderPlanes(const Intrinsics& k, const Eigen::Matrix3d& room_from_camera,
                     const std::vector<std::pair<Eigen::Vector3d, double>>& planes) {
  cv::Mat depth(k.height, k.width, CV_32FC1, cv::Scalar(0));
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d ray =
          room_from_camera * Eigen::Vector3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
      double best = 0.0;
      for (const auto& [n, d] : planes) {
        const double denom = n.dot(ray);
        if (std::abs(denom) < 1e-9) continue;
        const double t = d / denom;
        if (t > 0.0 && (best == 0.0 || t < best)) best = t;
      }
      depth.at<float>(v, u) = static_cast<float>(best);  // the ray's z in the camera is 1
    }
  }
  return depth;
}

KdesFrame FlatFrame(cv::Scalar rgb) {
  KdesFrame frame;
  frame.rgb = cv::Mat(kHeight, kWidth, CV_8UC3, rgb);
  frame.depth = cv::Mat(kHeight, kWidth, CV_32FC1, cv::Scalar(2.0));
  frame.camera = TestCamera();
  return frame;
}

// A room corner (floor 1.3 m below the camera, a wall 3 m ahead) with a seeded texture.
KdesFrame TexturedFrame(uint64_t seed, double pitch) {
  KdesFrame frame;
  frame.camera = TestCamera();
  frame.room_from_camera = RoomFromCamera(pitch);
  frame.floor_height = -1.3;
  frame.depth = RenderPlanes(frame.camera, frame.room_from_camera,
                             {{Eigen::Vector3d(0, 0, 1), -1.3}, {Eigen::Vector3d(0, -1, 0), -3.0}});
  Rng rng(seed);
  frame.rgb = cv::Mat(kHeight, kWidth, CV_8UC3);
  const double fx = rng.Uniform(0.1, 0.5), fy = rng.Uniform(0.1, 0.5);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const bool check = ((x / 6) + (y / 5)) % 2 == 0;
      const double wave = 0.5 + 0.5 * std::sin(fx * x + fy * y * y * 0.1);
      cv::Vec3b& p = frame.rgb.at<cv::Vec3b>(y, x);
      p[0] = cv::saturate_cast<uint8_t>(40 + 150 * wave + rng.Uniform(-10, 10));
      p[1] = cv::saturate_cast<uint8_t>((check ? 200 : 60) + rng.Uniform(-10, 10));
      p[2] = cv::saturate_cast<uint8_t>(100 + 100 * wave * (check ? 1 : 0.3));
    }
  }
  frame.measured = cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(255));
  frame.measured(cv::Rect(0, 0, 10, 10)).setTo(0);
  return frame;
}

KdesOptions TestOptions() {
  KdesOptions options;
  options.training_patches_per_frame = 100;
  options.gamma_pairs = 400;
  return options;
}

const holiscene::KernelDescriptorModel& TestModel() {
  static const holiscene::KernelDescriptorModel model = [] {
    const std::vector<KdesFrame> frames = {TexturedFrame(1, -0.3), TexturedFrame(2, -0.2)};
    auto learned = LearnKdesModel(frames, TestOptions(), 7);
    EXPECT_TRUE(learned.ok()) << learned.status().ToString();
    return learned.ok() ? *learned : holiscene::KernelDescriptorModel();
  }();
  return model;
}

const holiscene::KdesTypeModel& TypeModel(KdesType type) {
  for (const auto& t : TestModel().types()) {
    if (t.type() == static_cast<int>(type) + 1) return t;
  }
  static const holiscene::KdesTypeModel none;
  return none;
}

// Sum over the position basis of one patch's finite map: its attribute-basis profile.
std::vector<double> AttributeProfile(const DenseKernelDescriptors& d, int patch,
                                     int attribute_size) {
  std::vector<double> profile(attribute_size, 0.0);
  for (int i = 0; i < d.dims; ++i) {
    profile[i % attribute_size] += d.values[static_cast<size_t>(patch) * d.dims + i];
  }
  return profile;
}

int ArgMax(const std::vector<double>& v) {
  return static_cast<int>(std::max_element(v.begin(), v.end()) - v.begin());
}

// A central patch of the grid (away from the image border).
int CentralPatch(const KdesPatchGrid& grid) { return (grid.rows / 2) * grid.cols + grid.cols / 2; }

// (1 / p^2) sum_z k_p(z, X_j), the documented position kernel.
std::vector<double> PositionSums(const holiscene::KdesTypeModel& t, int side) {
  const int ps = t.position_side();
  std::vector<double> sums(ps * ps, 0.0);
  for (int jy = 0; jy < ps; ++jy) {
    for (int jx = 0; jx < ps; ++jx) {
      for (int dy = 0; dy < side; ++dy) {
        for (int dx = 0; dx < side; ++dx) {
          const double ex = (dx + 0.5) / side - (jx + 0.5) / ps;
          const double ey = (dy + 0.5) / side - (jy + 0.5) / ps;
          sums[jy * ps + jx] += std::exp(-t.position_gamma() * (ex * ex + ey * ey));
        }
      }
    }
  }
  for (double& s : sums) s /= side * side;
  return sums;
}

TEST(KernelDescriptorsTest, GradientOfConstantPatchIsZero) {
  ASSERT_GT(TestModel().types_size(), 0);
  auto d = ComputeDenseKernelDescriptors(TestModel(), KdesType::kGradient,
                                         FlatFrame(cv::Scalar(90, 120, 30)), KdesStage::kFiniteMap);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  ASSERT_EQ(d->dims, TypeModel(KdesType::kGradient).finite_dims());
  for (const float v : d->values) ASSERT_EQ(v, 0.0f);
}

TEST(KernelDescriptorsTest, LbpAndDepthGradientOfConstantPatchesAreZero) {
  for (const KdesType type : {KdesType::kLbp, KdesType::kDepthGradient}) {
    auto d = ComputeDenseKernelDescriptors(TestModel(), type, FlatFrame(cv::Scalar(10, 200, 90)),
                                           KdesStage::kFiniteMap);
    ASSERT_TRUE(d.ok()) << d.status().ToString();
    for (const float v : d->values) ASSERT_EQ(v, 0.0f) << KdesTypeName(type);
  }
}

TEST(KernelDescriptorsTest, DepthShapeOfAFrontalPlaneIsAtZeroAndOfASlantFollowsIt) {
  const holiscene::KdesTypeModel& t = TypeModel(KdesType::kDepthShape);
  const int na = t.attribute_size();
  ASSERT_EQ(na, 9);  // linspace(-1, 1, 9): index 4 is 0
  const int side = TestModel().patch_side();
  const std::vector<double> position = PositionSums(t, side);
  {
    // Constant depth: every pixel's relative depth is 0.
    auto d = ComputeDenseKernelDescriptors(TestModel(), KdesType::kDepthShape,
                                           FlatFrame(cv::Scalar(0, 0, 0)), KdesStage::kFiniteMap);
    ASSERT_TRUE(d.ok()) << d.status().ToString();
    const int patch = CentralPatch(d->grid);
    for (int j = 0; j < static_cast<int>(position.size()); ++j) {
      for (int c = 0; c < na; ++c) {
        const double b = t.attribute_basis(c);
        EXPECT_NEAR(d->values[static_cast<size_t>(patch) * d->dims + j * na + c],
                    std::exp(-t.attribute_gamma() * b * b) * position[j], 1e-5);
      }
    }
  }
  {
    // Depth growing to the right by one patch width across the patch (z_c ~ 2 m): relative
    // depths from -7/8 to +7/8 of a patch width.
    KdesFrame frame = FlatFrame(cv::Scalar(0, 0, 0));
    const double slope = 2.0 / frame.camera.fx;  // metres per pixel: z_c * p / fx per p pixels
    for (int y = 0; y < kHeight; ++y) {
      for (int x = 0; x < kWidth; ++x) {
        frame.depth.at<float>(y, x) = static_cast<float>(2.0 + slope * (x - frame.camera.cx));
      }
    }
    auto d = ComputeDenseKernelDescriptors(TestModel(), KdesType::kDepthShape, frame,
                                           KdesStage::kFiniteMap);
    ASSERT_TRUE(d.ok()) << d.status().ToString();
    const int patch = CentralPatch(d->grid);
    const int ps = t.position_side();
    // The profile's centroid over the basis (index 4 = relative depth 0) at position (jx, jy).
    auto centroid_at = [&](int jx, int jy) {
      double sum = 0.0, moment = 0.0;
      for (int c = 0; c < na; ++c) {
        const double v = d->values[static_cast<size_t>(patch) * d->dims + (jy * ps + jx) * na + c];
        sum += v;
        moment += c * v;
      }
      return moment / sum;
    };
    // The left third sees depths below the centre's, the middle around it, the right above.
    for (int jy = 0; jy < ps; ++jy) {
      EXPECT_LT(centroid_at(0, jy), na / 2 - 0.3);
      EXPECT_NEAR(centroid_at(ps / 2, jy), na / 2, 1e-3);
      EXPECT_GT(centroid_at(ps - 1, jy), na / 2 + 0.3);
      EXPECT_NEAR(centroid_at(0, jy) + centroid_at(ps - 1, jy), 2 * (na / 2), 1e-3);
    }
  }
}

TEST(KernelDescriptorsTest, GradientOfRampPeaksAtItsOrientation) {
  const int na = TypeModel(KdesType::kGradient).attribute_size();
  ASSERT_EQ(na, 12);
  // Ramps of 4 grey levels a pixel along +x, +y (90 degrees on), -x and -y.
  const std::vector<std::pair<cv::Point, int>> ramps = {
      {{1, 0}, 0}, {{0, 1}, na / 4}, {{-1, 0}, na / 2}, {{0, -1}, 3 * na / 4}};
  for (const auto& [direction, expected] : ramps) {
    KdesFrame frame = FlatFrame(cv::Scalar(0, 0, 0));
    for (int y = 0; y < kHeight; ++y) {
      for (int x = 0; x < kWidth; ++x) {
        const int value = 100 + 2 * (direction.x * x + direction.y * y);
        frame.rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(value, value, value);
      }
    }
    auto d = ComputeDenseKernelDescriptors(TestModel(), KdesType::kGradient, frame,
                                           KdesStage::kFiniteMap);
    ASSERT_TRUE(d.ok()) << d.status().ToString();
    const std::vector<double> profile = AttributeProfile(*d, CentralPatch(d->grid), na);
    EXPECT_EQ(ArgMax(profile), expected) << direction;
    // Symmetric about the peak (the ramp lies exactly on a basis orientation).
    EXPECT_NEAR(profile[(expected + 1) % na], profile[(expected + na - 1) % na],
                1e-4 * profile[expected]);
    EXPECT_GT(profile[expected], 2.0 * profile[(expected + 1) % na]);
  }
}

TEST(KernelDescriptorsTest, ColourOfConstantPatchIsAttributeKernelTimesPositionSums) {
  const holiscene::KdesTypeModel& t = TypeModel(KdesType::kColour);
  const int na = t.attribute_size();
  const cv::Vec3b colour(200, 40, 120);
  auto d = ComputeDenseKernelDescriptors(TestModel(), KdesType::kColour,
                                         FlatFrame(cv::Scalar(colour[0], colour[1], colour[2])),
                                         KdesStage::kFiniteMap);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  const std::vector<double> position = PositionSums(t, TestModel().patch_side());
  for (int patch : {0, CentralPatch(d->grid), d->grid.size() - 1}) {
    for (int j = 0; j < static_cast<int>(position.size()); ++j) {
      for (int c = 0; c < na; ++c) {
        double d2 = 0.0;
        for (int ch = 0; ch < 3; ++ch) {
          const double diff = colour[ch] / 255.0 - t.attribute_basis(3 * c + ch);
          d2 += diff * diff;
        }
        const double expected = std::exp(-t.attribute_gamma() * d2) * position[j];
        EXPECT_NEAR(d->values[static_cast<size_t>(patch) * d->dims + j * na + c], expected, 1e-5);
      }
    }
  }
}

TEST(KernelDescriptorsTest, NormalOfFloorPeaksUpAndOfWallAtAHorizontalDirection) {
  const holiscene::KdesTypeModel& t = TypeModel(KdesType::kNormal);
  const int na = t.attribute_size();
  ASSERT_EQ(na, 26);  // up, 8 at +45 degrees, 8 horizontal, 8 at -45, down
  const double full = [&] {
    double sum = 0.0;
    for (const double s : PositionSums(t, TestModel().patch_side())) sum += s;
    return sum;
  }();
  {
    // A floor 1.2 m below a camera pitched 45 degrees down: every pixel sees it.
    KdesFrame frame = FlatFrame(cv::Scalar(128, 128, 128));
    frame.room_from_camera = RoomFromCamera(-kPi / 4);
    frame.floor_height = -1.2;
    frame.depth =
        RenderPlanes(frame.camera, frame.room_from_camera, {{Eigen::Vector3d(0, 0, 1), -1.2}});
    auto d =
        ComputeDenseKernelDescriptors(TestModel(), KdesType::kNormal, frame, KdesStage::kFiniteMap);
    ASSERT_TRUE(d.ok()) << d.status().ToString();
    const std::vector<double> profile = AttributeProfile(*d, CentralPatch(d->grid), na);
    EXPECT_EQ(ArgMax(profile), 0);
    // Within ~5 degrees of up: k_a(n, up) > 0.95.
    EXPECT_GT(profile[0], 0.95 * full);
    EXPECT_LE(profile[0], full * (1 + 1e-5));
  }
  {
    // A wall 3 m ahead (room y = 3, facing the camera), the camera pitched 20 degrees down.
    KdesFrame frame = FlatFrame(cv::Scalar(128, 128, 128));
    frame.room_from_camera = RoomFromCamera(-20.0 * kPi / 180.0);
    frame.depth =
        RenderPlanes(frame.camera, frame.room_from_camera, {{Eigen::Vector3d(0, -1, 0), -3.0}});
    auto d =
        ComputeDenseKernelDescriptors(TestModel(), KdesType::kNormal, frame, KdesStage::kFiniteMap);
    ASSERT_TRUE(d.ok()) << d.status().ToString();
    const std::vector<double> profile = AttributeProfile(*d, CentralPatch(d->grid), na);
    // The horizontal ring is columns 9..16; azimuth 180 degrees (towards the camera) is 9 + 4.
    EXPECT_EQ(ArgMax(profile), 13);
    EXPECT_GT(profile[13], 0.95 * full);
  }
}

TEST(KernelDescriptorsTest, LearningIsDeterministicAndDependsOnTheSeed) {
  const std::vector<KdesFrame> frames = {TexturedFrame(1, -0.3), TexturedFrame(2, -0.2)};
  auto a = LearnKdesModel(frames, TestOptions(), 7);
  auto b = LearnKdesModel(frames, TestOptions(), 7);
  auto c = LearnKdesModel(frames, TestOptions(), 8);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok()) << a.status().ToString();
  EXPECT_EQ(a->SerializeAsString(), b->SerializeAsString());
  EXPECT_EQ(a->SerializeAsString(), TestModel().SerializeAsString());
  EXPECT_NE(a->SerializeAsString(), c->SerializeAsString());
  ASSERT_EQ(a->types_size(), kNumKdesTypes);
  for (const auto& t : a->types()) {
    EXPECT_EQ(t.projection_size(), t.projected_dims() * t.finite_dims());
    EXPECT_GT(t.explained_variance(), 0.5);
    EXPECT_LE(t.explained_variance(), 1.0);
    EXPECT_GT(t.rff_gamma(), 0.0);
    EXPECT_EQ(t.training_patches(), 200);  // 100 from each frame
  }
  EXPECT_TRUE(ValidateKdesModel(*a).ok());
}

TEST(KernelDescriptorsTest, SuperpixelFeaturesAreDeterministicFiniteAndSurviveARoundTrip) {
  const KdesFrame frame = TexturedFrame(3, -0.25);
  // 8x8 cells.
  cv::Mat labels(kHeight, kWidth, CV_32SC1);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) labels.at<int32_t>(y, x) = (y / 8) * (kWidth / 8) + x / 8;
  }
  const int count = (kHeight / 8) * (kWidth / 8);
  KdesTimings timings;
  auto a = ComputeSuperpixelFeatures(TestModel(), frame, labels, count, &timings);
  auto b = ComputeSuperpixelFeatures(TestModel(), frame, labels, count);
  ASSERT_TRUE(a.ok() && b.ok()) << a.status().ToString();
  const std::vector<std::string> names = SuperpixelFeatureNames(TestModel());
  EXPECT_EQ(a->count, count);
  EXPECT_EQ(a->dims, static_cast<int>(names.size()));
  EXPECT_EQ(a->dims, 6 * 100 + kNumKdesRegionStats);
  EXPECT_EQ(names.front(), "gradient.0");
  EXPECT_EQ(names.back(), "region.normal_up_std");
  ASSERT_EQ(a->values.size(), static_cast<size_t>(count) * a->dims);
  for (const float v : a->values) ASSERT_TRUE(std::isfinite(v));
  EXPECT_EQ(a->values, b->values);
  EXPECT_GT(timings.maps_ms + timings.project_ms, 0.0);

  holiscene::KernelDescriptorModel parsed;
  ASSERT_TRUE(parsed.ParseFromString(TestModel().SerializeAsString()));
  auto c = ComputeSuperpixelFeatures(parsed, frame, labels, count);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(a->values, c->values);
}

TEST(KernelDescriptorsTest, PoolingIsTheMeanOverPatchCentresOrTheNearestPatch) {
  const KdesFrame frame = TexturedFrame(4, -0.3);
  // Left half 0, right half 1, the top-left 2x2 pixels 2 (no patch centre there).
  cv::Mat labels(kHeight, kWidth, CV_32SC1);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      labels.at<int32_t>(y, x) = x < 2 && y < 2 ? 2 : x < kWidth / 2 ? 0 : 1;
    }
  }
  auto pooled = ComputeSuperpixelFeatures(TestModel(), frame, labels, 3);
  ASSERT_TRUE(pooled.ok()) << pooled.status().ToString();
  int column = 0;
  for (const auto& t : TestModel().types()) {
    const KdesType type = static_cast<KdesType>(t.type() - 1);
    auto d = ComputeDenseKernelDescriptors(TestModel(), type, frame, KdesStage::kRandomFeatures);
    ASSERT_TRUE(d.ok()) << d.status().ToString();
    ASSERT_EQ(d->dims, t.rff_dims());
    std::vector<double> left(d->dims, 0.0);
    int left_count = 0;
    for (int p = 0; p < d->grid.size(); ++p) {
      if (d->grid.CentrePixel(p).x >= kWidth / 2) continue;
      ++left_count;
      for (int r = 0; r < d->dims; ++r) left[r] += d->values[static_cast<size_t>(p) * d->dims + r];
    }
    ASSERT_GT(left_count, 0);
    for (int r = 0; r < d->dims; ++r) {
      EXPECT_NEAR(pooled->values[column + r], left[r] / left_count, 1e-5);
      // Superpixel 2's centroid (0.5, 0.5) is nearest patch 0.
      EXPECT_EQ(pooled->values[2 * static_cast<size_t>(pooled->dims) + column + r], d->values[r]);
    }
    // The random features of one patch: |phi|^2 averages to 1 over many dimensions.
    double norm2 = 0.0;
    for (int r = 0; r < d->dims; ++r) norm2 += d->values[r] * d->values[r];
    EXPECT_NEAR(norm2, 1.0, 0.5);
    column += t.rff_dims();
  }
}

TEST(KernelDescriptorsTest, RegionStatisticsOfAFloor) {
  KdesFrame frame = FlatFrame(cv::Scalar(128, 128, 128));
  frame.room_from_camera = RoomFromCamera(-kPi / 4);
  frame.floor_height = -1.2;
  frame.depth =
      RenderPlanes(frame.camera, frame.room_from_camera, {{Eigen::Vector3d(0, 0, 1), -1.2}});
  frame.measured = cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(1));
  frame.measured(cv::Rect(0, 0, kWidth, kHeight / 4)).setTo(0);
  const cv::Mat labels(kHeight, kWidth, CV_32SC1, cv::Scalar(0));
  auto f = ComputeSuperpixelFeatures(TestModel(), frame, labels, 1);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  const std::vector<std::string> names = SuperpixelFeatureNames(TestModel());
  auto stat = [&](const std::string& name) {
    const auto it = std::find(names.begin(), names.end(), "region." + name);
    EXPECT_NE(it, names.end()) << name;
    return f->values[it - names.begin()];
  };
  EXPECT_NEAR(stat("area_fraction"), 1.0, 1e-6);
  EXPECT_NEAR(stat("centroid_x"), 0.5, 1e-6);
  EXPECT_NEAR(stat("centroid_y"), 0.5, 1e-6);
  EXPECT_NEAR(stat("x_min"), 0.5 / kWidth, 1e-6);
  EXPECT_NEAR(stat("y_max"), 1.0 - 0.5 / kHeight, 1e-6);
  EXPECT_NEAR(stat("missing_depth_fraction"), 0.25, 1e-6);
  EXPECT_NEAR(stat("height_mean"), 0.0, 1e-4);
  EXPECT_NEAR(stat("height_min"), 0.0, 1e-4);
  EXPECT_NEAR(stat("height_max"), 0.0, 1e-4);
  EXPECT_GT(stat("normal_up_mean"), 0.99);
  EXPECT_LT(stat("normal_up_std"), 0.02);
  EXPECT_GT(stat("depth_mean"), 1.2);
  EXPECT_GT(stat("depth_std"), 0.0);
}

void ExpectInvalid(const Status& status, const std::string& field) {
  EXPECT_TRUE(status.IsInvalidArgument()) << status.ToString();
  EXPECT_NE(status.message().find(field), std::string::npos)
      << "'" << status.message() << "' does not name " << field;
}

TEST(KernelDescriptorsTest, BadInputIsInvalidArgumentNamingTheField) {
  const KdesFrame good = TexturedFrame(5, -0.3);
  const cv::Mat labels(kHeight, kWidth, CV_32SC1, cv::Scalar(0));
  auto run = [&](const KdesFrame& frame, const cv::Mat& l, int count) {
    return ComputeSuperpixelFeatures(TestModel(), frame, l, count).status();
  };
  ASSERT_TRUE(run(good, labels, 1).ok());
  {
    KdesFrame f = good;
    f.rgb.convertTo(f.rgb, CV_32FC3);
    ExpectInvalid(run(f, labels, 1), "rgb");
  }
  {
    KdesFrame f = good;
    f.depth.convertTo(f.depth, CV_64FC1);
    ExpectInvalid(run(f, labels, 1), "depth");
  }
  {
    KdesFrame f = good;
    f.depth = cv::Mat(kHeight - 1, kWidth, CV_32FC1, cv::Scalar(1));
    ExpectInvalid(run(f, labels, 1), "depth");
  }
  {
    KdesFrame f = good;
    f.measured = cv::Mat(kHeight, kWidth, CV_16UC1, cv::Scalar(1));
    ExpectInvalid(run(f, labels, 1), "measured");
  }
  {
    KdesFrame f = good;
    f.camera.width = kWidth * 2;
    ExpectInvalid(run(f, labels, 1), "camera");
  }
  {
    KdesFrame f = good;
    f.room_from_camera(0, 0) = 2.0;
    ExpectInvalid(run(f, labels, 1), "room_from_camera");
  }
  {
    KdesFrame f = good;
    f.floor_height = std::nan("");
    ExpectInvalid(run(f, labels, 1), "floor_height");
  }
  ExpectInvalid(run(good, cv::Mat(kHeight, kWidth, CV_16UC1, cv::Scalar(0)), 1), "labels");
  ExpectInvalid(run(good, cv::Mat(kHeight, kWidth / 2, CV_32SC1, cv::Scalar(0)), 1), "labels");
  {
    cv::Mat l = labels.clone();
    l.at<int32_t>(3, 4) = 5;
    ExpectInvalid(run(good, l, 5), "labels");
    ExpectInvalid(run(good, labels, 0), "count");
    ExpectInvalid(run(good, labels, kWidth * kHeight + 1), "count");
  }
  {
    holiscene::KernelDescriptorModel bad = TestModel();
    bad.mutable_types(1)->mutable_projection()->RemoveLast();
    ExpectInvalid(ComputeSuperpixelFeatures(bad, good, labels, 1).status(),
                  "model: types[1]: projection");
    bad = TestModel();
    bad.set_stride(0);
    ExpectInvalid(ValidateKdesModel(bad), "model: stride");
  }
  {
    KdesFrame tiny = good;
    tiny.rgb = good.rgb(cv::Rect(0, 0, 5, 5)).clone();
    tiny.depth = good.depth(cv::Rect(0, 0, 5, 5)).clone();
    tiny.measured = cv::Mat();
    tiny.camera.width = tiny.camera.height = 5;
    ExpectInvalid(
        ComputeDenseKernelDescriptors(TestModel(), KdesType::kGradient, tiny, KdesStage::kFiniteMap)
            .status(),
        "smaller than one patch");
  }

  const std::vector<KdesFrame> frames = {good};
  auto learn = [&](const KdesOptions& o) { return LearnKdesModel(frames, o, 1).status(); };
  {
    KdesOptions o = TestOptions();
    o.stride = 0;
    ExpectInvalid(learn(o), "options: stride");
    o = TestOptions();
    o.patch_side = 1;
    ExpectInvalid(learn(o), "options: patch_side");
    o = TestOptions();
    o.lbp.projected_dims = 100000;
    ExpectInvalid(learn(o), "options: lbp: projected_dims");
    o = TestOptions();
    o.colour.attribute_size = 9;
    ExpectInvalid(learn(o), "options: colour: attribute_size");
    o = TestOptions();
    o.gradient.weight_floor = -1;
    ExpectInvalid(learn(o), "options: gradient: weight_floor");
    o = TestOptions();
    o.normal.rff_gamma_scale = std::nan("");
    ExpectInvalid(learn(o), "options: normal: rff_gamma_scale");
    o = TestOptions();
    for (KdesType type : kAllKdesTypes) o.ForType(type).enabled = false;
    ExpectInvalid(learn(o), "options: enabled");
  }
  ExpectInvalid(LearnKdesModel({}, TestOptions(), 1).status(), "frames");
  {
    std::vector<KdesFrame> with_bad = {good, good};
    with_bad[1].depth = cv::Mat();
    ExpectInvalid(LearnKdesModel(with_bad, TestOptions(), 1).status(), "frames[1]: depth");
  }
}

TEST(KernelDescriptorsTest, DisabledTypesAreLeftOut) {
  KdesOptions o = TestOptions();
  o.lbp.enabled = false;
  o.colour.rff_dims = 20;
  const std::vector<KdesFrame> frames = {TexturedFrame(1, -0.3)};
  auto model = LearnKdesModel(frames, o, 3);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ(model->types_size(), kNumKdesTypes - 1);
  EXPECT_EQ(SuperpixelFeatureNames(*model).size(),
            static_cast<size_t>(4 * 100 + 20 + kNumKdesRegionStats));
  EXPECT_TRUE(
      ComputeDenseKernelDescriptors(*model, KdesType::kLbp, frames[0], KdesStage::kFiniteMap)
          .status()
          .IsInvalidArgument());
}

TEST(KernelDescriptorsTest, PatchGridIsCentred) {
  const KdesPatchGrid grid = MakeKdesPatchGrid(320, 240, 8, 4);
  EXPECT_EQ(grid.cols, 79);
  EXPECT_EQ(grid.rows, 59);
  EXPECT_EQ(grid.origin_x, 0);
  EXPECT_EQ(grid.origin_y, 0);
  const KdesPatchGrid odd = MakeKdesPatchGrid(67, 49, 8, 4);
  EXPECT_EQ(odd.cols, 15);
  EXPECT_EQ(odd.origin_x, 1);  // (67 - 8 - 56) / 2
  EXPECT_EQ(odd.rows, 11);
  EXPECT_EQ(odd.origin_y, 0);
  EXPECT_EQ(odd.CentrePixel(odd.cols + 1), cv::Point(1 + 4 + 4, 4 + 4));
  EXPECT_EQ(MakeKdesPatchGrid(5, 5, 8, 4).size(), 0);
}

}  // namespace
}  // namespace hs
