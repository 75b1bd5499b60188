// Tests for FitCuboid: recovery of a known box from noisy surface samples with outliers (all
// faces, and only the faces a camera sees), the quantile definition, the yaw fold at 0/90
// degrees, the normals fallback, determinism and input errors. Thread-safety: single-threaded.
#include "lib/geometry/cuboid_fit.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "lib/geometry/iou3d.h"

namespace hs {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

// Yaw difference modulo the box's 90-degree symmetry, in degrees, in [0, 45].
double YawErrorDeg(double a, double b) {
  double d = std::fmod(std::abs(a - b), kPi / 2);
  return std::min(d, kPi / 2 - d) / kDeg;
}

struct Cloud {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3d> normals;
  int faces_used = 0;  // bit f set when face f (own -x,+x,-y,+y,-z,+z) was sampled
};

Eigen::Vector3d RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Vector3d v;
  do {
    v = Eigen::Vector3d(g(rng), g(rng), g(rng));
  } while (v.norm() < 1e-6);
  return v.normalized();
}

// Points on the faces of `box`, Gaussian noise `sigma` (metres) per coordinate, normals with
// small angular noise. Without a camera every face is sampled by area and normals get random
// signs (as from an unoriented estimator). With a camera only the faces facing it are sampled,
// by projected area (area x cos of the viewing angle), with normals turned towards it. Then
// outliers: `outlier_fraction` of the final cloud, uniform in the box's centre +- (1.5, 1.5,
// 1.0) m (room axes), with random normals.
Cloud SampleBox(const Cuboid& box, int surface_points, double sigma, double outlier_fraction,
                const Eigen::Vector3d* camera, uint64_t seed) {
  std::mt19937_64 rng(seed);
  const Eigen::Vector3d half = 0.5 * box.size;
  const double c = std::cos(box.yaw), s = std::sin(box.yaw);
  auto rotate = [&](const Eigen::Vector3d& v) {
    return Eigen::Vector3d(c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z());
  };
  std::vector<double> face_weight(6, 0.0);
  for (int f = 0; f < 6; ++f) {
    const int axis = f / 2;
    Eigen::Vector3d local_normal = Eigen::Vector3d::Zero();
    local_normal[axis] = (f % 2 == 0) ? -1.0 : 1.0;
    const double area = 4.0 * half[(axis + 1) % 3] * half[(axis + 2) % 3];
    if (camera == nullptr) {
      face_weight[f] = area;
    } else {
      const Eigen::Vector3d face_centre = box.FromLocal(local_normal.cwiseProduct(half));
      const Eigen::Vector3d to_camera = (*camera - face_centre).normalized();
      face_weight[f] = area * std::max(0.0, rotate(local_normal).dot(to_camera));
    }
  }
  Cloud cloud;
  for (int f = 0; f < 6; ++f) {
    if (face_weight[f] > 0.0) cloud.faces_used |= 1 << f;
  }
  std::discrete_distribution<int> pick_face(face_weight.begin(), face_weight.end());
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, sigma);
  std::normal_distribution<double> normal_noise(0.0, 0.03);
  std::bernoulli_distribution flip(0.5);
  for (int i = 0; i < surface_points; ++i) {
    const int f = pick_face(rng);
    const int axis = f / 2;
    Eigen::Vector3d local(unit(rng) * half.x(), unit(rng) * half.y(), unit(rng) * half.z());
    local[axis] = (f % 2 == 0) ? -half[axis] : half[axis];
    Eigen::Vector3d local_normal = Eigen::Vector3d::Zero();
    local_normal[axis] = (f % 2 == 0) ? -1.0 : 1.0;
    const Eigen::Vector3d p =
        box.FromLocal(local) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    Eigen::Vector3d n =
        (rotate(local_normal) +
         Eigen::Vector3d(normal_noise(rng), normal_noise(rng), normal_noise(rng)))
            .normalized();
    if (camera == nullptr) {
      if (flip(rng)) n = -n;
    } else if (n.dot(*camera - p) < 0.0) {
      n = -n;
    }
    cloud.points.push_back(p);
    cloud.normals.push_back(n);
  }
  const int outliers = static_cast<int>(
      std::lround(outlier_fraction / (1.0 - outlier_fraction) * surface_points));
  std::uniform_real_distribution<double> ox(-1.5, 1.5), oy(-1.5, 1.5), oz(-1.0, 1.0);
  for (int i = 0; i < outliers; ++i) {
    cloud.points.push_back(box.centre + Eigen::Vector3d(ox(rng), oy(rng), oz(rng)));
    cloud.normals.push_back(RandomUnit(rng));
  }
  // Interleave outliers with surface points so no method can profit from the order.
  std::shuffle(cloud.points.begin(), cloud.points.end(), std::mt19937_64(seed + 1));
  std::shuffle(cloud.normals.begin(), cloud.normals.end(), std::mt19937_64(seed + 1));
  return cloud;
}

const Cuboid kTruth{Eigen::Vector3d(1.5, -0.7, 0.4), Eigen::Vector3d(1.2, 0.6, 0.8), 27 * kDeg};

CuboidFitOptions Options(CuboidFitMethod method) {
  CuboidFitOptions options;
  options.method = method;
  return options;
}

// Quantile extents of noisy SURFACE samples are inflated, not shrunk: each face is a point mass
// at its axis' extreme, smeared by the noise, and the q-quantile lands in that face's outer
// tail (q = 5% of 22% face mass on the 0.6 m axis is its 23rd percentile, -0.7 sigma; with
// kMinimalBox's 2.5% it is -1.2 sigma; the outliers beyond the face eat part of the budget and
// push it further out). At sigma = 1 cm on a 1.2 x 0.6 x 0.8 m box that costs ~0.06 IoU for
// kReleased and ~0.11 for kMinimalBox (measured over 50 seeds: kReleased 0.938..0.942,
// kMinimalBox 0.883..0.890), so IoU > 0.95 is out of reach for both at the defaults; these are
// the honest floors without outlier removal (with it, see the next test). Without noise both are
// > 0.99 (NoiselessSurfacesWithOutliersAreRecovered).
constexpr double kMinIoUReleased = 0.93;
constexpr double kMinIoUMinimalBox = 0.87;

double MinIoU(CuboidFitMethod method) {
  return method == CuboidFitMethod::kReleased ? kMinIoUReleased : kMinIoUMinimalBox;
}

TEST(CuboidFitTest, AllSurfacesWithNoiseAndOutliersBothMethods) {
  constexpr double kSigma = 0.01;
  const Cloud cloud = SampleBox(kTruth, 20000, kSigma, 0.05, nullptr, 7);
  for (CuboidFitMethod method : {CuboidFitMethod::kReleased, CuboidFitMethod::kMinimalBox}) {
    const bool released = method == CuboidFitMethod::kReleased;
    const auto fit = FitCuboid(cloud.points, cloud.normals, Options(method));
    ASSERT_TRUE(fit.ok()) << fit.status().ToString();
    const double iou = IoU3d(fit->cuboid, kTruth);
    const Cuboid canonical = Canonicalized(fit->cuboid);
    std::printf("all surfaces, %s: IoU %.4f, yaw error %.3f deg, size %.3f x %.3f x %.3f, "
                "inside %.3f\n",
                released ? "kReleased" : "kMinimalBox", iou,
                YawErrorDeg(fit->cuboid.yaw, kTruth.yaw), canonical.size.x(),
                canonical.size.y(), canonical.size.z(), fit->inside_fraction);
    EXPECT_GT(iou, MinIoU(method));
    EXPECT_LT(YawErrorDeg(fit->cuboid.yaw, kTruth.yaw), released ? 0.2 : 1.0);
    // The error is the noise inflation described above: the fit holds the true box, and each
    // side is 0..3 sigma too far out, centred to within 5 mm.
    EXPECT_GT(IntersectionVolume(fit->cuboid, kTruth) / kTruth.Volume(), 0.99);
    for (int k = 0; k < 3; ++k) {
      EXPECT_GT(canonical.size[k], kTruth.size[k]) << "axis " << k;
      EXPECT_LT(canonical.size[k], kTruth.size[k] + 6.0 * kSigma) << "axis " << k;
    }
    EXPECT_LT((fit->cuboid.centre - kTruth.centre).norm(), 0.005);
    EXPECT_EQ(fit->yaw_from_normals, released);
    EXPECT_EQ(fit->num_points, static_cast<int64_t>(cloud.points.size()));
    EXPECT_GE(fit->cuboid.yaw, 0.0);
    EXPECT_LT(fit->cuboid.yaw, kPi / 2);
    // Each axis interval drops at most 2t of the points, so the box keeps at least 1 - 6t.
    const double trim = released ? 0.05 : 0.025;
    EXPECT_GE(fit->inside_fraction, 1.0 - 6.0 * trim);
    EXPECT_LE(fit->inside_fraction, 1.0);
  }
}

// With the outlier removal on, the outliers no longer eat the trim budget: kReleased recovers
// the box to IoU > 0.95 (0.959 at this seed; the remaining error is the noise inflation above),
// and nearly every outlier is dropped while nearly every surface point is kept.
TEST(CuboidFitTest, OutlierRemovalRecoversTheBoxUnderNoiseAndOutliers) {
  constexpr double kSigma = 0.01;
  const Cloud cloud = SampleBox(kTruth, 20000, kSigma, 0.05, nullptr, 7);
  const int64_t outliers = static_cast<int64_t>(cloud.points.size()) - 20000;
  CuboidFitOptions options = Options(CuboidFitMethod::kReleased);
  options.outlier_cell_m = 0.05;
  const auto fit = FitCuboid(cloud.points, cloud.normals, options);
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  const double iou = IoU3d(fit->cuboid, kTruth);
  std::printf("outliers removed, kReleased: IoU %.4f, %lld of %lld outliers dropped\n", iou,
              static_cast<long long>(fit->num_outliers), static_cast<long long>(outliers));
  EXPECT_GT(iou, 0.95);
  EXPECT_LT(YawErrorDeg(fit->cuboid.yaw, kTruth.yaw), 0.2);
  // Outliers uniform in 18 m^3 are sparse: at most a few land near the surface.
  EXPECT_GE(fit->num_outliers, outliers * 9 / 10);
  EXPECT_LE(fit->num_outliers, outliers + 20000 / 100);
  // Dropped points count as outside.
  EXPECT_LE(fit->inside_fraction,
            1.0 - static_cast<double>(fit->num_outliers) / cloud.points.size() + 1e-12);
}

TEST(CuboidFitTest, NoiselessSurfacesWithOutliersAreRecovered) {
  const Cloud cloud = SampleBox(kTruth, 20000, 0.0, 0.05, nullptr, 7);
  for (CuboidFitMethod method : {CuboidFitMethod::kReleased, CuboidFitMethod::kMinimalBox}) {
    const auto fit = FitCuboid(cloud.points, cloud.normals, Options(method));
    ASSERT_TRUE(fit.ok()) << fit.status().ToString();
    EXPECT_GT(IoU3d(fit->cuboid, kTruth), 0.99);
  }
}

TEST(CuboidFitTest, ReleasedWithoutNormalsFallsBackToTheSearch) {
  const Cloud cloud = SampleBox(kTruth, 20000, 0.01, 0.05, nullptr, 11);
  const auto fit = FitCuboid(cloud.points, {}, Options(CuboidFitMethod::kReleased));
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  EXPECT_FALSE(fit->yaw_from_normals);
  const double iou = IoU3d(fit->cuboid, kTruth);
  std::printf("all surfaces, kReleased without normals: IoU %.4f, yaw error %.3f deg\n", iou,
              YawErrorDeg(fit->cuboid.yaw, kTruth.yaw));
  EXPECT_GT(iou, kMinIoUReleased);  // the search's yaw, kReleased's extents
  EXPECT_LT(YawErrorDeg(fit->cuboid.yaw, kTruth.yaw), 1.0);
}

TEST(CuboidFitTest, VerticalNormalsOnlyFallBackToTheSearch) {
  Cloud cloud = SampleBox(kTruth, 5000, 0.01, 0.0, nullptr, 12);
  for (auto& n : cloud.normals) n = Eigen::Vector3d(0.0, 0.0, 1.0);
  const auto fit = FitCuboid(cloud.points, cloud.normals, Options(CuboidFitMethod::kReleased));
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  EXPECT_FALSE(fit->yaw_from_normals);
  EXPECT_LT(YawErrorDeg(fit->cuboid.yaw, kTruth.yaw), 1.0);
}

// The realistic case: a camera up and to the side sees the top and two side faces, never the
// bottom or the far sides. The near faces sit at the extremes of their axes, but towards the far
// side of each axis the points thin out gradually, so the trimmed quantiles cut into the box
// there. kReleased's 5% trim makes the fit systematically small (measured over 50 seeds: IoU
// 0.810..0.823, sizes ~1.13 x 0.59 x 0.77 against 1.2 x 0.6 x 0.8); kMinimalBox's 2.5% trim
// cuts less on the far sides while the noise and outliers inflate the near ones, and lands
// closer (0.882..0.903), but its yaw is looser (up to 1.2 degrees off).
TEST(CuboidFitTest, VisibleSurfacesOnly) {
  const Eigen::Vector3d camera = kTruth.centre + Eigen::Vector3d(-2.0, -2.5, 1.2);
  const Cloud cloud = SampleBox(kTruth, 20000, 0.01, 0.05, &camera, 5);
  // Own -x, -y and +z faces: bits 0, 2, 5.
  ASSERT_EQ(cloud.faces_used, (1 << 0) | (1 << 2) | (1 << 5));
  for (CuboidFitMethod method : {CuboidFitMethod::kReleased, CuboidFitMethod::kMinimalBox}) {
    const bool released = method == CuboidFitMethod::kReleased;
    const auto fit = FitCuboid(cloud.points, cloud.normals, Options(method));
    ASSERT_TRUE(fit.ok()) << fit.status().ToString();
    const double iou = IoU3d(fit->cuboid, kTruth);
    const Cuboid canonical = Canonicalized(fit->cuboid);
    std::printf("visible faces, %s: IoU %.4f, yaw error %.3f deg, size %.3f x %.3f x %.3f\n",
                released ? "kReleased" : "kMinimalBox", iou,
                YawErrorDeg(fit->cuboid.yaw, kTruth.yaw), canonical.size.x(),
                canonical.size.y(), canonical.size.z());
    EXPECT_EQ(fit->yaw_from_normals, released);
    if (released) {
      EXPECT_GT(iou, 0.78);
      EXPECT_LT(YawErrorDeg(fit->cuboid.yaw, kTruth.yaw), 0.2);
      // The error is mostly shrinkage: nearly all of the fit lies inside the true box (the
      // near faces still bulge out by the noise inflation).
      EXPECT_GT(IntersectionVolume(fit->cuboid, kTruth) / fit->cuboid.Volume(), 0.93);
      EXPECT_LT(fit->cuboid.Volume(), kTruth.Volume());
    } else {
      EXPECT_GT(iou, 0.85);
      EXPECT_LT(YawErrorDeg(fit->cuboid.yaw, kTruth.yaw), 2.0);
    }
  }
}

TEST(CuboidFitTest, YawNearTheFoldRecovered) {
  const double yaws_deg[] = {0.3, 45.0, 89.7, 117.0, -20.0};
  for (int i = 0; i < 5; ++i) {
    const double yaw_deg = yaws_deg[i];
    Cuboid truth = kTruth;
    truth.yaw = yaw_deg * kDeg;
    const Cloud cloud = SampleBox(truth, 10000, 0.01, 0.05, nullptr, 100 + i);
    for (CuboidFitMethod method : {CuboidFitMethod::kReleased, CuboidFitMethod::kMinimalBox}) {
      const auto fit = FitCuboid(cloud.points, cloud.normals, Options(method));
      ASSERT_TRUE(fit.ok()) << fit.status().ToString();
      EXPECT_GT(IoU3d(fit->cuboid, truth), MinIoU(method)) << "yaw " << yaw_deg;
      EXPECT_LT(YawErrorDeg(fit->cuboid.yaw, truth.yaw), 1.0) << "yaw " << yaw_deg;
    }
  }
}

TEST(CuboidFitTest, FarFromTheOriginRecovered) {
  Cuboid truth = kTruth;
  truth.centre += Eigen::Vector3d(5000.0, -3000.0, 10.0);
  const Cloud cloud = SampleBox(truth, 10000, 0.01, 0.05, nullptr, 8);
  for (CuboidFitMethod method : {CuboidFitMethod::kReleased, CuboidFitMethod::kMinimalBox}) {
    const auto fit = FitCuboid(cloud.points, cloud.normals, Options(method));
    ASSERT_TRUE(fit.ok()) << fit.status().ToString();
    EXPECT_GT(IoU3d(fit->cuboid, truth), MinIoU(method));
  }
}

TEST(CuboidFitTest, NoiselessSurfacesWithoutTrimmingAreExact) {
  const Cloud cloud = SampleBox(kTruth, 20000, 0.0, 0.0, nullptr, 9);
  CuboidFitOptions released = Options(CuboidFitMethod::kReleased);
  released.quantile = 0.0;
  CuboidFitOptions minimal = Options(CuboidFitMethod::kMinimalBox);
  minimal.coverage = 1.0;
  minimal.max_search_points = 0;
  for (const CuboidFitOptions& options : {released, minimal}) {
    const auto fit = FitCuboid(cloud.points, cloud.normals, options);
    ASSERT_TRUE(fit.ok()) << fit.status().ToString();
    // Normal noise (3 degrees per point) averages out; the search grid refines to 0.1 degree.
    EXPECT_GT(IoU3d(fit->cuboid, kTruth), 0.99);
    EXPECT_LT(YawErrorDeg(fit->cuboid.yaw, kTruth.yaw), 0.2);
    EXPECT_DOUBLE_EQ(fit->inside_fraction, 1.0);
  }
}

TEST(CuboidFitTest, QuantilesAreLinearlyInterpolatedOrderStatistics) {
  // Eleven points 0..10 m along x: the 0.05 and 0.95 quantiles are 0.5 and 9.5.
  std::vector<Eigen::Vector3d> points, normals;
  for (int i = 0; i <= 10; ++i) {
    points.emplace_back(i, 0.0, 2.0);
    normals.emplace_back(1.0, 0.0, 0.0);
  }
  const auto fit = FitCuboid(points, normals, Options(CuboidFitMethod::kReleased));
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  ASSERT_TRUE(fit->yaw_from_normals);
  const Cuboid box = Canonicalized(fit->cuboid);
  EXPECT_NEAR(box.yaw, 0.0, 1e-9);
  EXPECT_NEAR(box.size.x(), 9.0, 1e-9);
  EXPECT_NEAR(box.size.y(), 0.0, 1e-9);
  EXPECT_NEAR(box.size.z(), 0.0, 1e-9);
  EXPECT_NEAR(box.centre.x(), 5.0, 1e-9);
  EXPECT_NEAR(box.centre.z(), 2.0, 1e-9);
  EXPECT_NEAR(fit->inside_fraction, 9.0 / 11.0, 1e-12);  // 1..9 inside; 0 and 10 trimmed

  // kMinimalBox with coverage 1 on a 1.0 x 0.5 x 0.5 m grid is its bounding box, yaw 0.
  std::vector<Eigen::Vector3d> grid;
  for (int i = 0; i <= 20; ++i) {
    for (int j = 0; j <= 10; ++j) {
      for (int k = 0; k <= 10; ++k) grid.emplace_back(0.05 * i, 0.05 * j, 0.05 * k);
    }
  }
  CuboidFitOptions minimal = Options(CuboidFitMethod::kMinimalBox);
  minimal.coverage = 1.0;
  const auto grid_fit = FitCuboid(grid, {}, minimal);
  ASSERT_TRUE(grid_fit.ok()) << grid_fit.status().ToString();
  EXPECT_NEAR(grid_fit->cuboid.yaw, 0.0, 1e-12);
  EXPECT_LT((grid_fit->cuboid.size - Eigen::Vector3d(1.0, 0.5, 0.5)).norm(), 1e-9);
  EXPECT_LT((grid_fit->cuboid.centre - Eigen::Vector3d(0.5, 0.25, 0.25)).norm(), 1e-9);
  EXPECT_DOUBLE_EQ(grid_fit->inside_fraction, 1.0);
}

TEST(CuboidFitTest, SubsampledSearchAgreesWithTheFullSearch) {
  const Cloud cloud = SampleBox(kTruth, 40000, 0.01, 0.05, nullptr, 21);
  CuboidFitOptions full = Options(CuboidFitMethod::kMinimalBox);
  full.max_search_points = 0;
  const auto a = FitCuboid(cloud.points, {}, full);
  const auto b = FitCuboid(cloud.points, {}, Options(CuboidFitMethod::kMinimalBox));
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_LT(YawErrorDeg(a->cuboid.yaw, b->cuboid.yaw), 0.5);
  EXPECT_GT(IoU3d(a->cuboid, b->cuboid), 0.98);
}

TEST(CuboidFitTest, DeterministicAcrossCalls) {
  const Cloud cloud = SampleBox(kTruth, 5000, 0.01, 0.05, nullptr, 3);
  for (CuboidFitMethod method : {CuboidFitMethod::kReleased, CuboidFitMethod::kMinimalBox}) {
    const auto a = FitCuboid(cloud.points, cloud.normals, Options(method));
    const auto b = FitCuboid(cloud.points, cloud.normals, Options(method));
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->cuboid.yaw, b->cuboid.yaw);
    EXPECT_EQ(a->cuboid.centre, b->cuboid.centre);
    EXPECT_EQ(a->cuboid.size, b->cuboid.size);
    EXPECT_EQ(a->inside_fraction, b->inside_fraction);
  }
}

TEST(CuboidFitTest, TooFewPointsIsAnError) {
  const std::vector<Eigen::Vector3d> points(5, Eigen::Vector3d(1.0, 2.0, 3.0));
  const auto fit = FitCuboid(points, {}, {});
  ASSERT_FALSE(fit.ok());
  EXPECT_TRUE(fit.status().IsInvalidArgument());
  EXPECT_NE(fit.status().message().find("min_points"), std::string::npos)
      << fit.status().message();
  EXPECT_FALSE(FitCuboid({}, {}, {}).ok());
  CuboidFitOptions few;
  few.min_points = 5;
  EXPECT_TRUE(FitCuboid(points, {}, few).ok());  // five identical points: a zero-size box
}

TEST(CuboidFitTest, BadInputsAreErrorsNamingTheField) {
  const Cloud cloud = SampleBox(kTruth, 100, 0.01, 0.0, nullptr, 4);
  std::vector<Eigen::Vector3d> short_normals(cloud.normals.begin(), cloud.normals.end() - 1);
  const auto mismatch = FitCuboid(cloud.points, short_normals, {});
  ASSERT_FALSE(mismatch.ok());
  EXPECT_NE(mismatch.status().message().find("normals"), std::string::npos);

  std::vector<Eigen::Vector3d> bad_points = cloud.points;
  bad_points[17].y() = std::nan("");
  const auto nan = FitCuboid(bad_points, cloud.normals, {});
  ASSERT_FALSE(nan.ok());
  EXPECT_NE(nan.status().message().find("points[17]"), std::string::npos);

  // A bad normal is skipped, not an error.
  std::vector<Eigen::Vector3d> bad_normals = cloud.normals;
  bad_normals[3] = Eigen::Vector3d(std::nan(""), 0.0, 0.0);
  bad_normals[4] = Eigen::Vector3d::Zero();
  EXPECT_TRUE(FitCuboid(cloud.points, bad_normals, {}).ok());

  struct Case {
    const char* field;
    void (*mutate)(CuboidFitOptions&);
  };
  const Case cases[] = {
      {"quantile", [](CuboidFitOptions& o) { o.quantile = 0.5; }},
      {"quantile", [](CuboidFitOptions& o) { o.quantile = -0.1; }},
      {"outlier_cell_m", [](CuboidFitOptions& o) { o.outlier_cell_m = -0.01; }},
      {"outlier_min_density", [](CuboidFitOptions& o) { o.outlier_min_density = 1.5; }},
      {"coverage", [](CuboidFitOptions& o) { o.coverage = 0.0; }},
      {"yaw_step_deg", [](CuboidFitOptions& o) { o.yaw_step_deg = 0.0; }},
      {"yaw_step_deg", [](CuboidFitOptions& o) { o.yaw_step_deg = 91.0; }},
      {"max_search_points", [](CuboidFitOptions& o) { o.max_search_points = -1; }},
      {"num_yaw_bins", [](CuboidFitOptions& o) { o.num_yaw_bins = 2; }},
      {"kernel_bandwidth_deg", [](CuboidFitOptions& o) { o.kernel_bandwidth_deg = 0.0; }},
      {"min_mean_normal_weight", [](CuboidFitOptions& o) { o.min_mean_normal_weight = 2.0; }},
      {"min_points", [](CuboidFitOptions& o) { o.min_points = 0; }},
  };
  for (const Case& c : cases) {
    CuboidFitOptions options;
    c.mutate(options);
    const Status check = options.Check();
    EXPECT_TRUE(check.IsInvalidArgument()) << c.field;
    EXPECT_NE(check.message().find(c.field), std::string::npos) << check.message();
    EXPECT_FALSE(FitCuboid(cloud.points, cloud.normals, options).ok()) << c.field;
  }
  EXPECT_TRUE(CuboidFitOptions().Check().ok());
}

}  // namespace
}  // namespace hs
