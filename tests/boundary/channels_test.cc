// Tests for the Lab, texton, log-depth and normal channels: bins of pure colours, texton
// determinism and texture separation, the log-depth spacing, normals of known planes, holes
// (no oriented-gradient response at their border), real depth and normal edges, input errors,
// and a timing printout at 320x240 (printed, never asserted). Thread-safety: single-threaded.
#include "lib/boundary/channels.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "lib/boundary/oriented_gradient.h"
#include "lib/core/rng.h"

namespace hs {
namespace {

bool BitIdentical(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int y = 0; y < a.rows; ++y) {
    if (std::memcmp(a.ptr(y), b.ptr(y), a.cols * a.elemSize()) != 0) return false;
  }
  return true;
}

bool Constant(const cv::Mat& m) {
  double lo = 0, hi = 0;
  cv::minMaxLoc(m, &lo, &hi);
  return lo == hi;
}

// Max over every scale and orientation of the oriented gradient of `c`.
double MaxResponse(const BinnedChannel& c) {
  auto og = ComputeOrientedGradients(c, {});
  EXPECT_TRUE(og.ok()) << og.status().ToString();
  double best = 0.0;
  for (const auto& scale : og->responses) {
    for (const cv::Mat& m : scale) {
      double hi = 0.0;
      cv::minMaxLoc(m, nullptr, &hi);
      best = std::max(best, hi);
    }
  }
  return best;
}

// Camera for 320x240 (a 640x480 Kinect-like camera at half resolution).
NormalChannelOptions Camera() {
  NormalChannelOptions o;
  o.fx = 262.5;
  o.fy = 262.5;
  o.cx = 159.5;
  o.cy = 119.5;
  return o;
}

// Depth of the plane {p : n . p = d} (camera coordinates) at every pixel, 0 where the ray
// misses it.
cv::Mat PlaneDepth(const NormalChannelOptions& cam, cv::Vec3d n, double d, int w = 320,
                   int h = 240) {
  cv::Mat z(h, w, CV_32FC1);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const cv::Vec3d ray((x - cam.cx) / cam.fx, (y - cam.cy) / cam.fy, 1.0);
      const double t = d / n.dot(ray);
      z.at<float>(y, x) = t > 0 ? static_cast<float>(t) : 0.0f;
    }
  }
  return z;
}

TEST(Channels, LabBinsOfPureColoursAreConstant) {
  const cv::Vec3b red(255, 0, 0), blue(0, 0, 255), grey(128, 128, 128);
  std::vector<LabChannels> lab;
  for (const cv::Vec3b& c : {red, blue, grey}) {
    auto r = ComputeLabChannels(cv::Mat(60, 80, CV_8UC3, cv::Scalar(c[0], c[1], c[2])));
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_TRUE(Constant(r->l.bins) && Constant(r->a.bins) && Constant(r->b.bins));
    EXPECT_TRUE(r->l.valid.empty());
    EXPECT_EQ(r->l.num_bins, 25);
    EXPECT_DOUBLE_EQ(r->l.smoothing_sigma_bins, 2.5);
    EXPECT_DOUBLE_EQ(r->a.smoothing_sigma_bins, 1.25);
    lab.push_back(std::move(r).value());
  }
  auto bin = [](const BinnedChannel& c) { return static_cast<int>(c.bins.at<uint8_t>(0, 0)); };
  // Grey is neutral: a* = b* = 0 -> bins floor(86.2 / 184.5 * 25) = 11, floor(107.9 / 202.4 *
  // 25) = 13; L* = 53.6 -> 13.
  EXPECT_EQ(bin(lab[2].a), 11);
  EXPECT_EQ(bin(lab[2].b), 13);
  EXPECT_EQ(bin(lab[2].l), 13);
  // Red (given as R, G, B): a* = 80, b* = 67, both well above neutral; blue: b* = -108 -> 0.
  EXPECT_GE(bin(lab[0].a), 21);
  EXPECT_GE(bin(lab[0].b), 20);
  EXPECT_EQ(bin(lab[1].b), 0);
  EXPECT_LT(bin(lab[1].l), bin(lab[0].l));
}

// Left half: vertical stripes (period 6 px); right half: flat grey.
cv::Mat StripesAndFlat(int w = 120, int h = 80) {
  cv::Mat rgb(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const uint8_t v = x < w / 2 ? ((x / 3) % 2 ? 220 : 40) : 128;
      rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(v, v, v);
    }
  }
  return rgb;
}

TEST(Channels, TextonsAreDeterministicAndSeparateTextureFromFlat) {
  const cv::Mat rgb = StripesAndFlat();
  TextonChannelOptions options;
  options.num_textons = 8;
  auto a = ComputeTextonChannel(rgb, options);
  auto b = ComputeTextonChannel(rgb, options);
  ASSERT_TRUE(a.ok() && b.ok()) << a.status().ToString();
  EXPECT_TRUE(BitIdentical(a->bins, b->bins));
  EXPECT_EQ(a->num_bins, 8);
  EXPECT_TRUE(a->valid.empty());
  EXPECT_EQ(a->smoothing_sigma_bins, 0.0);
  // The flat region's interior (beyond the filters' 3 sigma reach of the texture) is one
  // texton; no texton of the striped interior is that one.
  std::set<int> flat, striped;
  for (int y = 10; y < 70; ++y) {
    for (int x = 10; x < 50; ++x) striped.insert(a->bins.at<uint8_t>(y, x));
    for (int x = 70; x < 110; ++x) flat.insert(a->bins.at<uint8_t>(y, x));
  }
  ASSERT_EQ(flat.size(), 1u);
  EXPECT_EQ(striped.count(*flat.begin()), 0u);
  EXPECT_GE(striped.size(), 2u);  // the stripes' two sides and edges differ
  // Its oriented gradient finds the texture boundary: at column 60, vertical orientation,
  // large radius, the halves' histograms are disjoint or nearly so.
  OrientedGradientOptions og_options;
  og_options.radii = {12};
  auto og = ComputeOrientedGradients(*a, og_options);
  ASSERT_TRUE(og.ok());
  EXPECT_GT(og->responses[0][4].at<float>(40, 60), 0.8f);
  EXPECT_LT(og->responses[0][4].at<float>(40, 90), 1e-6f);
}

TEST(Channels, TextonSeedChangesOnlyTheSample) {
  const cv::Mat rgb = StripesAndFlat();
  TextonChannelOptions options;
  options.num_textons = 8;
  options.seed = 99;
  auto a = ComputeTextonChannel(rgb, options);
  ASSERT_TRUE(a.ok());
  std::set<int> flat;
  for (int y = 10; y < 70; ++y) {
    for (int x = 70; x < 110; ++x) flat.insert(a->bins.at<uint8_t>(y, x));
  }
  EXPECT_EQ(flat.size(), 1u);
  // A flat image has one texton everywhere (every other centre repeats it and loses ties).
  auto f = ComputeTextonChannel(cv::Mat(40, 40, CV_8UC3, cv::Scalar(90, 90, 90)), options);
  ASSERT_TRUE(f.ok());
  EXPECT_TRUE(Constant(f->bins));
}

TEST(Channels, DepthBinsAreLogarithmic) {
  DepthChannelOptions options;
  cv::Mat z(1, 6, CV_32FC1);
  const float values[6] = {0.6f, 0.9f, 4.0f, 6.0f, 0.1f, 20.0f};
  for (int i = 0; i < 6; ++i) z.at<float>(0, i) = values[i];
  auto c = ComputeDepthChannel(z, options);
  ASSERT_TRUE(c.ok());
  auto bin = [&](int i) { return static_cast<int>(c->bins.at<uint8_t>(0, i)); };
  // A 1.5x step is ln 1.5 / (ln 20 / 40) = 5.4 bins near and far.
  EXPECT_NEAR(bin(1) - bin(0), 5.4, 1.0);
  EXPECT_NEAR(bin(3) - bin(2), 5.4, 1.0);
  EXPECT_EQ(bin(4), 0);                      // nearer than the range: first bin
  EXPECT_EQ(bin(5), options.num_bins - 1);   // farther: last bin
  EXPECT_EQ(cv::countNonZero(c->valid), 6);
  EXPECT_DOUBLE_EQ(c->smoothing_sigma_bins, 1.0);
}

// A fronto-parallel wall at 2 m with a rectangular hole (and a few NaN and negative pixels):
// the depth and normal channels mask the hole, and their oriented gradients are 0 everywhere,
// including the hole's border. Bound 1e-6: every valid half holds one bin, so the distance is
// exactly 0; the bound only allows for float rounding.
TEST(Channels, HoleInFlatDepthGivesNoEdges) {
  cv::Mat z(240, 320, CV_32FC1, cv::Scalar(2.0f));
  z(cv::Rect(100, 80, 60, 40)).setTo(0.0f);
  z.at<float>(200, 30) = std::numeric_limits<float>::quiet_NaN();
  z.at<float>(10, 300) = -1.0f;
  auto depth = ComputeDepthChannel(z);
  ASSERT_TRUE(depth.ok());
  EXPECT_EQ(cv::countNonZero(depth->valid), 320 * 240 - 60 * 40 - 2);
  EXPECT_LE(MaxResponse(*depth), 1e-6);

  auto normals = ComputeNormalChannel(z, Camera());
  ASSERT_TRUE(normals.ok()) << normals.status().ToString();
  EXPECT_EQ(normals->valid.at<uint8_t>(100, 130), 0);  // in the hole
  EXPECT_EQ(normals->valid.at<uint8_t>(100, 98), 0);   // its differences reach the hole
  EXPECT_EQ(normals->valid.at<uint8_t>(100, 97), 1);
  // (0, 0, -1) is nearest to the first direction of the lattice.
  std::set<int> bins;
  for (int y = 0; y < 240; ++y) {
    for (int x = 0; x < 320; ++x) {
      if (normals->valid.at<uint8_t>(y, x)) bins.insert(normals->bins.at<uint8_t>(y, x));
    }
  }
  EXPECT_EQ(bins, std::set<int>{0});
  EXPECT_LE(MaxResponse(*normals), 1e-6);
}

// The same for a tilted plane (a wall seen at 40 degrees) whose normal is one of the bin
// directions, so that smoothing's small bias near the hole stays inside that bin.
TEST(Channels, HoleInTiltedPlaneGivesNoNormalEdges) {
  const NormalChannelOptions cam = Camera();
  const std::vector<cv::Vec3f> dirs = NormalBinDirections(cam.num_bins);
  int pick = -1;
  for (int i = 0; i < cam.num_bins; ++i) {
    const double angle = std::acos(-dirs[i][2]) * 180.0 / std::numbers::pi;
    if (angle > 30 && angle < 50) {
      pick = i;
      break;
    }
  }
  ASSERT_GE(pick, 0);
  const cv::Vec3d n(dirs[pick][0], dirs[pick][1], dirs[pick][2]);
  cv::Mat z = PlaneDepth(cam, n, -2.0);
  z(cv::Rect(120, 90, 50, 40)).setTo(0.0f);
  auto normals = ComputeNormalChannel(z, cam);
  ASSERT_TRUE(normals.ok());
  std::set<int> bins;
  for (int y = 0; y < 240; ++y) {
    for (int x = 0; x < 320; ++x) {
      if (normals->valid.at<uint8_t>(y, x)) bins.insert(normals->bins.at<uint8_t>(y, x));
    }
  }
  EXPECT_EQ(bins, std::set<int>{pick});
  EXPECT_LE(MaxResponse(*normals), 1e-6);
}

// A depth step (2 m wall, 3 m wall beyond column 160) and a crease (a fronto-parallel wall
// meeting one turned by 45 degrees, no depth step): the depth channel responds at the step,
// the normal channel at the crease, both near 1 at the vertical orientation.
TEST(Channels, DepthStepAndCreaseRespond) {
  cv::Mat step(240, 320, CV_32FC1, cv::Scalar(2.0f));
  step(cv::Rect(160, 0, 160, 240)).setTo(3.0f);
  auto depth = ComputeDepthChannel(step);
  ASSERT_TRUE(depth.ok());
  OrientedGradientOptions options;
  options.radii = {6};
  auto og = ComputeOrientedGradients(*depth, options);
  ASSERT_TRUE(og.ok());
  // 2 m -> 3 m is 5.4 bins; the channel's 1-bin smoothing (cut at 3 bins) makes the two
  // histograms overlap a little: 0.986, not 1.
  EXPECT_GT(og->responses[0][4].at<float>(120, 160), 0.95f);
  EXPECT_LT(og->responses[0][4].at<float>(120, 100), 1e-6f);

  const NormalChannelOptions cam = Camera();
  // Wall z = 2 on the left; on the right a plane turned by 45 degrees about the vertical
  // line of the wall seen at column 160, so depth is continuous there.
  const double x0 = (160 - cam.cx) / cam.fx * 2.0;
  const cv::Vec3d n(std::sqrt(0.5), 0.0, -std::sqrt(0.5));
  const double d = n.dot(cv::Vec3d(x0, 0.0, 2.0));
  cv::Mat crease = PlaneDepth(cam, cv::Vec3d(0, 0, -1), -2.0);
  const cv::Mat turned = PlaneDepth(cam, n, d);
  turned(cv::Rect(160, 0, 160, 240)).copyTo(crease(cv::Rect(160, 0, 160, 240)));
  auto normals = ComputeNormalChannel(crease, cam);
  ASSERT_TRUE(normals.ok());
  auto og_n = ComputeOrientedGradients(*normals, options);
  ASSERT_TRUE(og_n.ok());
  float best = 0.0f;
  for (int x = 155; x <= 165; ++x) best = std::max(best, og_n->responses[0][4].at<float>(120, x));
  EXPECT_GT(best, 0.8f);
  EXPECT_LT(og_n->responses[0][4].at<float>(120, 60), 1e-6f);
  EXPECT_LT(og_n->responses[0][4].at<float>(120, 260), 1e-6f);
}

TEST(Channels, NormalBinDirectionsCoverTheHemisphere) {
  const std::vector<cv::Vec3f> dirs = NormalBinDirections(24);
  ASSERT_EQ(dirs.size(), 24u);
  for (const cv::Vec3f& d : dirs) {
    EXPECT_NEAR(cv::norm(d), 1.0, 1e-6);
    EXPECT_LT(d[2], 0.0f);
  }
  // Evenly spread: every direction's nearest neighbour is 20..45 degrees away.
  for (size_t i = 0; i < dirs.size(); ++i) {
    double nearest = 180.0;
    for (size_t j = 0; j < dirs.size(); ++j) {
      if (i == j) continue;
      nearest = std::min(nearest, std::acos(std::clamp<double>(dirs[i].dot(dirs[j]), -1, 1)) *
                                      180.0 / std::numbers::pi);
    }
    EXPECT_GT(nearest, 20.0);
    EXPECT_LT(nearest, 45.0);
  }
}

TEST(Channels, RejectBadInput) {
  auto expect_invalid = [](const Status& s, const std::string& field) {
    EXPECT_TRUE(s.IsInvalidArgument()) << s.ToString();
    EXPECT_NE(s.message().find(field), std::string::npos) << s.ToString();
  };
  const cv::Mat rgb(20, 20, CV_8UC3, cv::Scalar(1, 2, 3));
  const cv::Mat depth(20, 20, CV_32FC1, cv::Scalar(1.0f));
  expect_invalid(ComputeLabChannels(cv::Mat(20, 20, CV_8UC1)).status(), "rgb");
  expect_invalid(ComputeLabChannels(cv::Mat()).status(), "rgb");
  LabChannelOptions lab;
  lab.a_bins = 1;
  expect_invalid(ComputeLabChannels(rgb, lab).status(), "options: a_bins");
  lab = {};
  lab.l_smoothing_sigma_bins = -1;
  expect_invalid(ComputeLabChannels(rgb, lab).status(), "options: l_smoothing_sigma_bins");

  expect_invalid(ComputeTextonChannel(cv::Mat(20, 20, CV_32FC3)).status(), "rgb");
  TextonChannelOptions tex;
  tex.num_textons = 300;
  expect_invalid(ComputeTextonChannel(rgb, tex).status(), "options: num_textons");
  tex = {};
  tex.sigma_large = 1.0;
  expect_invalid(ComputeTextonChannel(rgb, tex).status(), "options: sigma_large");
  tex = {};
  tex.num_samples = 4;
  expect_invalid(ComputeTextonChannel(rgb, tex).status(), "options: num_samples");
  expect_invalid(ComputeTextonChannel(cv::Mat(4, 4, CV_8UC3)).status(), "rgb");

  expect_invalid(ComputeDepthChannel(cv::Mat(20, 20, CV_16UC1)).status(), "depth_m");
  DepthChannelOptions dep;
  dep.max_depth_m = 0.3;
  expect_invalid(ComputeDepthChannel(depth, dep).status(), "options: max_depth_m");
  dep = {};
  dep.min_depth_m = 0.0;
  expect_invalid(ComputeDepthChannel(depth, dep).status(), "options: min_depth_m");

  expect_invalid(ComputeNormalChannel(depth, NormalChannelOptions{}).status(), "options: fx");
  NormalChannelOptions nor = Camera();
  nor.normal_step_px = 0;
  expect_invalid(ComputeNormalChannel(depth, nor).status(), "options: normal_step_px");
  nor = Camera();
  nor.cy = std::nan("");
  expect_invalid(ComputeNormalChannel(depth, nor).status(), "options: cy");
  nor = Camera();
  nor.max_incidence_deg = 0.0;
  expect_invalid(ComputeNormalChannel(depth, nor).status(), "options: max_incidence_deg");
  expect_invalid(ComputeNormalChannel(cv::Mat(20, 20, CV_64FC1), Camera()).status(), "depth_m");
}

// A synthetic 320x240 RGB-D frame: a textured floor and a wall, three boxes of different
// colours and depths, sensor-like noise and holes along the boxes' left edges.
struct SyntheticFrame {
  cv::Mat rgb;
  cv::Mat depth;
};

SyntheticFrame MakeFrame() {
  const NormalChannelOptions cam = Camera();
  Rng rng(17);
  SyntheticFrame f;
  f.rgb.create(240, 320, CV_8UC3);
  f.depth = PlaneDepth(cam, cv::Vec3d(0, 0, -1), -4.0);
  const cv::Mat floor = PlaneDepth(cam, cv::Vec3d(0, -1, 0), -1.2);  // 1.2 m below the camera
  for (int y = 0; y < 240; ++y) {
    for (int x = 0; x < 320; ++x) {
      const float fz = floor.at<float>(y, x);
      const bool is_floor = fz > 0 && fz < f.depth.at<float>(y, x);
      if (is_floor) f.depth.at<float>(y, x) = fz;
      const int tex = ((x / 4 + y / 4) % 2) * 30;
      f.rgb.at<cv::Vec3b>(y, x) =
          is_floor ? cv::Vec3b(120 + tex, 100 + tex, 80) : cv::Vec3b(200, 200, 190);
    }
  }
  const cv::Rect boxes[3] = {{40, 100, 60, 70}, {130, 90, 70, 60}, {230, 110, 50, 80}};
  const cv::Vec3b colours[3] = {{200, 40, 40}, {40, 160, 60}, {50, 60, 190}};
  const float depths[3] = {2.0f, 2.6f, 3.1f};
  for (int b = 0; b < 3; ++b) {
    f.rgb(boxes[b]).setTo(cv::Scalar(colours[b][0], colours[b][1], colours[b][2]));
    f.depth(boxes[b]).setTo(depths[b]);
    f.depth(cv::Rect(boxes[b].x - 4, boxes[b].y, 4, boxes[b].height)).setTo(0.0f);
  }
  for (int y = 0; y < 240; ++y) {
    for (int x = 0; x < 320; ++x) {
      float& z = f.depth.at<float>(y, x);
      if (z > 0) z *= static_cast<float>(1.0 + rng.Normal(0.0, 0.002 * z));
      cv::Vec3b& p = f.rgb.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) {
        p[c] = cv::saturate_cast<uint8_t>(p[c] + rng.Normal(0.0, 3.0));
      }
    }
  }
  return f;
}

TEST(Channels, TimingPrintout) {
  const SyntheticFrame f = MakeFrame();
  auto time_ms = [](auto&& fn) {
    double best = 1e9;
    for (int rep = 0; rep < 5; ++rep) {
      const auto t0 = std::chrono::steady_clock::now();
      fn();
      const auto t1 = std::chrono::steady_clock::now();
      best = std::min(best, std::chrono::duration<double, std::milli>(t1 - t0).count());
    }
    return best;
  };
  LabChannels lab;
  BinnedChannel tex, depth, normals;
  const double lab_ms = time_ms([&] { lab = ComputeLabChannels(f.rgb).value(); });
  const double tex_ms = time_ms([&] { tex = ComputeTextonChannel(f.rgb).value(); });
  const double depth_ms = time_ms([&] { depth = ComputeDepthChannel(f.depth).value(); });
  const double normal_ms = time_ms([&] { normals = ComputeNormalChannel(f.depth, Camera()).value(); });
  std::printf("[ timing ] 320x240 channels: Lab %.1f ms, textons %.1f ms, depth %.1f ms, "
              "normals %.1f ms\n",
              lab_ms, tex_ms, depth_ms, normal_ms);
  OrientedGradientWorkspace workspace;
  OrientedGradients out;
  double total = 0.0;
  const std::pair<const char*, const BinnedChannel*> channels[] = {
      {"L", &lab.l}, {"a", &lab.a}, {"b", &lab.b}, {"texton", &tex}, {"depth", &depth},
      {"normals", &normals}};
  for (const auto& [name, channel_ptr] : channels) {
    const BinnedChannel* channel = channel_ptr;  // a structured binding is not captured (C++17)
    const double ms = time_ms([&] { ASSERT_TRUE(ComputeOrientedGradients(*channel, {}, workspace, &out).ok()); });
    total += ms;
    std::printf("[ timing ] 320x240 oriented gradients, 8 orientations, radii {3,6,12}, %s "
                "(%d bins): %.1f ms\n",
                name, channel->num_bins, ms);
  }
  std::printf("[ timing ] all six channels' oriented gradients: %.1f ms\n", total);
}

}  // namespace
}  // namespace hs
