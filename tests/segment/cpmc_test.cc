// Tests of lib/segment/cpmc (CPMC-RGBD segments) and lib/segment/segment_features on a drawn
// RGB-D scene, one box standing on a floor in front of a wall: the box is recovered by some
// segment to region IoU > 0.9 on superpixels and on the pixel graph; every segment is a distinct,
// ascending node set holding its seed, one 8-connected pixel region, within the area limits;
// one problem's segments are nested, growing with lambda; two runs are identical; option and
// input errors name the field. Segment features: one name per value, exact 2D shape values
// (to 1e-6) on a rectangle, the convexity of an L (to 0.02), errors on empty or misfit masks.
#include "lib/segment/cpmc.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "lib/core/rng.h"
#include "lib/segment/segment_features.h"
#include "lib/segment/superpixels.h"

namespace hs {
namespace {

enum Region : uint8_t { kWall = 0, kFloor = 1, kBox = 2 };

// A camera looking at a wall 4 m away; the floor meets it at row horizon_y and comes to
// 1.5 m at the bottom row; a box (its front face at 2 m) stands on the floor.
struct BoxScene {
  cv::Mat rgb;       // CV_8UC3
  cv::Mat depth;     // CV_32FC1 metres
  cv::Mat boundary;  // CV_32FC1 in [0, 1]
  cv::Mat regions;   // CV_8UC1 Region
  cv::Mat box_mask;  // CV_8UC1 255 on the box
};

// The scene at width x height; the geometry scales with the size (320x240 is the reference).
BoxScene DrawBoxScene(int width, int height, uint64_t seed) {
  BoxScene s;
  const double sx = width / 320.0, sy = height / 240.0;
  const int horizon_y = static_cast<int>(std::lround(130 * sy));
  const cv::Rect box(static_cast<int>(std::lround(120 * sx)), static_cast<int>(std::lround(100 * sy)),
                     static_cast<int>(std::lround(80 * sx)), static_cast<int>(std::lround(90 * sy)));
  s.regions.create(height, width, CV_8UC1);
  s.regions.rowRange(0, horizon_y).setTo(kWall);
  s.regions.rowRange(horizon_y, height).setTo(kFloor);
  s.regions(box).setTo(kBox);
  s.box_mask = (s.regions == kBox);

  const uint8_t colours[3][3] = {{185, 175, 150}, {120, 80, 55}, {40, 90, 180}};
  Rng rng(seed);
  s.rgb.create(height, width, CV_8UC3);
  s.depth.create(height, width, CV_32FC1);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const int r = s.regions.at<uint8_t>(y, x);
      for (int c = 0; c < 3; ++c) {
        const int v = colours[r][c] + static_cast<int>(rng.UniformInt(13)) - 6;  // +-6 noise
        s.rgb.at<cv::Vec3b>(y, x)[c] = static_cast<uint8_t>(std::clamp(v, 0, 255));
      }
      double z = 4.0;
      if (r == kFloor)  // 1.5 m at the bottom row, 4 m at the horizon
        z = 1.5 + 2.5 * (height - 1 - y) / static_cast<double>(height - 1 - horizon_y);
      if (r == kBox) z = 2.0;
      s.depth.at<float>(y, x) = static_cast<float>(z + 0.005 * rng.Normal());  // 5 mm noise
    }

  // High (0.8) on the region discontinuities, low (0.1) elsewhere, blurred a little.
  cv::Mat edges(height, width, CV_32FC1, cv::Scalar(0.1));
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const uint8_t r = s.regions.at<uint8_t>(y, x);
      const bool edge = (x + 1 < width && s.regions.at<uint8_t>(y, x + 1) != r) ||
                        (y + 1 < height && s.regions.at<uint8_t>(y + 1, x) != r) ||
                        (x > 0 && s.regions.at<uint8_t>(y, x - 1) != r) ||
                        (y > 0 && s.regions.at<uint8_t>(y - 1, x) != r);
      if (edge) edges.at<float>(y, x) = 0.8f;
    }
  cv::GaussianBlur(edges, s.boundary, cv::Size(3, 3), 0.8);
  s.boundary = cv::max(s.boundary, 0.1);
  return s;
}

// The scene's superpixels of side 8, the proposals' default graph.
StatusOr<Superpixels> SuperpixelsOf(const BoxScene& scene) {
  SuperpixelOptions sp;
  sp.region_size = 8;
  return ComputeSuperpixels(scene.rgb, scene.depth, scene.boundary, sp);
}

// CV_8UC1 mask (255 inside) of a segment's nodes.
cv::Mat SegmentMask(const cv::Mat& nodes, int num_nodes, const CpmcSegment& segment) {
  std::vector<uint8_t> selected(num_nodes, 0);
  for (int v : segment.nodes) selected[v] = 1;
  cv::Mat mask(nodes.size(), CV_8UC1);
  for (int i = 0; i < static_cast<int>(nodes.total()); ++i)
    mask.ptr<uint8_t>()[i] = selected[nodes.ptr<int>()[i]] ? 255 : 0;
  return mask;
}

double RegionIoU(const cv::Mat& a, const cv::Mat& b) {
  const double inter = cv::countNonZero(a & b), uni = cv::countNonZero(a | b);
  return uni > 0 ? inter / uni : 0.0;
}

// The node image of the pixel graph (one node per pixel).
cv::Mat PixelNodes(cv::Size size) {
  cv::Mat nodes(size, CV_32SC1);
  for (int i = 0; i < size.area(); ++i) nodes.ptr<int>()[i] = i;
  return nodes;
}

// The centre pixel of seed `index` on a grid x grid lattice, as cpmc.h places it.
cv::Point SeedCentre(cv::Size size, int grid, int index) {
  const int i = index % grid, j = index / grid;
  return {static_cast<int>(std::lround((i + 1.0) * size.width / (grid + 1.0))),
          static_cast<int>(std::lround((j + 1.0) * size.height / (grid + 1.0)))};
}

// The nodes of seed `index`'s square (of the subframe lattice when `subframe`).
std::vector<int> SeedNodes(const cv::Mat& nodes, const CpmcOptions& o, int index,
                           bool subframe = false) {
  const int w = nodes.cols, h = nodes.rows;
  const cv::Point c = SeedCentre(nodes.size(), subframe ? o.subframe_grid : o.grid, index);
  const int cx = c.x, cy = c.y;
  const int x0 = std::clamp(cx - o.seed_size / 2, 0, w - 1);
  const int y0 = std::clamp(cy - o.seed_size / 2, 0, h - 1);
  std::vector<int> out;
  for (int y = y0; y < std::min(h, y0 + o.seed_size); ++y)
    for (int x = x0; x < std::min(w, x0 + o.seed_size); ++x) out.push_back(nodes.at<int>(y, x));
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

// Checks every invariant of cpmc.h on `segments` and returns the best region IoU with the box.
double CheckSegments(const BoxScene& scene, const cv::Mat& nodes, int num_nodes,
                     const CpmcOptions& options, const std::vector<CpmcSegment>& segments) {
  const int pixels = scene.rgb.rows * scene.rgb.cols;
  std::vector<int> node_area(num_nodes, 0);
  for (int i = 0; i < pixels; ++i) ++node_area[nodes.ptr<int>()[i]];
  std::map<std::vector<int>, int> distinct;
  double best_iou = 0;
  for (size_t k = 0; k < segments.size(); ++k) {
    const CpmcSegment& s = segments[k];
    SCOPED_TRACE(testing::Message() << "segment " << k << " seed " << s.seed << " border "
                                    << CpmcBorderName(s.border) << " lambda " << s.lambda);
    EXPECT_FALSE(s.nodes.empty());
    if (s.nodes.empty()) continue;
    EXPECT_TRUE(std::is_sorted(s.nodes.begin(), s.nodes.end()));
    EXPECT_TRUE(std::adjacent_find(s.nodes.begin(), s.nodes.end()) == s.nodes.end());
    EXPECT_GE(s.nodes.front(), 0);
    EXPECT_LT(s.nodes.back(), num_nodes);
    EXPECT_TRUE(distinct.emplace(s.nodes, static_cast<int>(k)).second)
        << "same nodes as segment " << distinct[s.nodes];
    int64_t area = 0;
    for (int v : s.nodes) area += node_area[v];
    EXPECT_EQ(s.area, area);
    EXPECT_GE(s.area, options.min_area);
    EXPECT_LE(s.area, options.max_area_fraction * pixels);
    EXPECT_GE(s.seed, 0);
    const int grid = s.subframe >= 0 ? options.subframe_grid : options.grid;
    EXPECT_LT(s.seed, grid * grid);
    const std::vector<int> seed = SeedNodes(nodes, options, s.seed, s.subframe >= 0);
    EXPECT_TRUE(std::includes(s.nodes.begin(), s.nodes.end(), seed.begin(), seed.end()))
        << "the segment lacks its seed's nodes";
    EXPECT_GE(s.cut, 0.0);
    const cv::Mat mask = SegmentMask(nodes, num_nodes, s);
    cv::Mat labels;
    // The graph has diagonal pairs, so a figure is one 8-connected region (2 = background + 1).
    EXPECT_EQ(cv::connectedComponents(mask, labels, 8), 2);
    best_iou = std::max(best_iou, RegionIoU(mask, scene.box_mask));
  }
  // One problem's segments (seed, border, family) come in lambda order and are nested: the
  // cuts of the parametric schedule grow with lambda, and so does their seed's component.
  for (size_t k = 1; k < segments.size(); ++k) {
    const CpmcSegment& a = segments[k - 1];
    const CpmcSegment& b = segments[k];
    if (std::tie(a.seed, a.border, a.uniform, a.subframe) !=
        std::tie(b.seed, b.border, b.uniform, b.subframe))
      continue;
    EXPECT_LT(a.lambda, b.lambda) << "segment " << k;
    EXPECT_TRUE(std::includes(b.nodes.begin(), b.nodes.end(), a.nodes.begin(), a.nodes.end()))
        << "segment " << k << " does not contain segment " << k - 1;
  }
  return best_iou;
}

void ExpectSameSegments(const std::vector<CpmcSegment>& a, const std::vector<CpmcSegment>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].nodes, b[k].nodes) << k;
    EXPECT_EQ(a[k].area, b[k].area) << k;
    EXPECT_EQ(a[k].seed, b[k].seed) << k;
    EXPECT_EQ(a[k].border, b[k].border) << k;
    EXPECT_EQ(a[k].uniform, b[k].uniform) << k;
    EXPECT_EQ(a[k].subframe, b[k].subframe) << k;
    EXPECT_EQ(a[k].lambda, b[k].lambda) << k;  // bit-identical, not merely close
    EXPECT_EQ(a[k].energy, b[k].energy) << k;
    EXPECT_EQ(a[k].cut, b[k].cut) << k;
  }
}

TEST(CpmcTest, SuperpixelGraphRecoversTheBox) {
  const BoxScene scene = DrawBoxScene(320, 240, 7);
  auto superpixels = SuperpixelsOf(scene);
  ASSERT_TRUE(superpixels.ok()) << superpixels.status().ToString();
  const CpmcInput input{scene.rgb, scene.depth, scene.boundary, superpixels->labels,
                        superpixels->count};
  const CpmcOptions options;
  CpmcTimings timings;
  auto segments = ComputeCpmcSegments(input, options, &timings);
  ASSERT_TRUE(segments.ok()) << segments.status().ToString();
  ASSERT_FALSE(segments->empty());
  EXPECT_GT(timings.problems, 0);
  EXPECT_GE(timings.cuts, static_cast<int64_t>(segments->size()));
  const double best = CheckSegments(scene, superpixels->labels, superpixels->count, options,
                                    *segments);
  std::printf("superpixels: %d nodes, %zu segments, best box IoU %.4f\n", superpixels->count,
              segments->size(), best);
  // The box differs from both neighbours in colour and depth and its outline is a strong
  // boundary, so a segment follows it; 0.9 leaves room for superpixels that straddle the edge.
  EXPECT_GT(best, 0.9);

  auto again = ComputeCpmcSegments(input, options);
  ASSERT_TRUE(again.ok());
  ExpectSameSegments(*segments, *again);
}

TEST(CpmcTest, PixelGraphRecoversTheBox) {
  // The pixel graph is 64 times larger than the superpixel one: 25 seeds by 4 variants took
  // 3.5 s at 160x120 (and about four times that at 320x240). Half the size, a 3x3 seed grid
  // (its centre seed is on the box) and two background variants keep it under a second.
  const BoxScene scene = DrawBoxScene(160, 120, 11);
  const CpmcInput input{scene.rgb, scene.depth, scene.boundary, {}, 0};
  CpmcOptions options;
  options.grid = 3;
  options.borders = {CpmcBorder::kAll, CpmcBorder::kNoBottom};
  options.min_area = 15;  // 60 at 320x240, scaled to a quarter of the pixels
  auto segments = ComputeCpmcSegments(input, options);
  ASSERT_TRUE(segments.ok()) << segments.status().ToString();
  ASSERT_FALSE(segments->empty());
  const cv::Mat nodes = PixelNodes(scene.rgb.size());
  const double best = CheckSegments(scene, nodes, nodes.rows * nodes.cols, options, *segments);
  std::printf("pixels: %zu segments, best box IoU %.4f\n", segments->size(), best);
  EXPECT_GT(best, 0.9);  // a cut along the blurred outline: within a pixel of the box's edge
}

TEST(CpmcTest, UniformFamilyGivesSegmentsToo) {
  const BoxScene scene = DrawBoxScene(160, 120, 3);
  auto superpixels = SuperpixelsOf(scene);
  ASSERT_TRUE(superpixels.ok()) << superpixels.status().ToString();
  const CpmcInput input{scene.rgb, scene.depth, scene.boundary, superpixels->labels,
                        superpixels->count};
  CpmcOptions options;
  options.lambdas.clear();
  options.uniform_lambdas = {0.002, 0.01, 0.05, 0.1, 0.2, 0.5};
  options.min_area = 15;
  auto segments = ComputeCpmcSegments(input, options);
  ASSERT_TRUE(segments.ok()) << segments.status().ToString();
  ASSERT_FALSE(segments->empty());
  for (const CpmcSegment& s : *segments) EXPECT_TRUE(s.uniform);
  CheckSegments(scene, superpixels->labels, superpixels->count, options, *segments);
}

TEST(CpmcTest, SubframesAreLocalAndRecoverTheBox) {
  const BoxScene scene = DrawBoxScene(320, 240, 5);
  auto superpixels = SuperpixelsOf(scene);
  ASSERT_TRUE(superpixels.ok()) << superpixels.status().ToString();
  const CpmcInput input{scene.rgb, scene.depth, scene.boundary, superpixels->labels,
                        superpixels->count};
  CpmcOptions frame_only;
  frame_only.grid = 2;  // a frame problem's seeds; the subframes have their own lattice
  CpmcOptions options = frame_only;
  options.subframe_scales = {0.4, 0.6};
  options.subframe_grid = 5;
  CpmcTimings frame_timings, timings;
  auto base = ComputeCpmcSegments(input, frame_only, &frame_timings);
  auto segments = ComputeCpmcSegments(input, options, &timings);
  ASSERT_TRUE(base.ok() && segments.ok()) << segments.status().ToString();
  // The frame problems come first and are the same; at most one problem per seed and scale is
  // added (a seed whose rectangle holds only its own nodes is skipped).
  ASSERT_GE(segments->size(), base->size());
  for (size_t k = 0; k < base->size(); ++k) EXPECT_EQ((*segments)[k].nodes, (*base)[k].nodes);
  EXPECT_GT(timings.problems, frame_timings.problems);
  EXPECT_LE(timings.problems, frame_timings.problems + 25 * 2);
  const double best = CheckSegments(scene, superpixels->labels, superpixels->count, options,
                                    *segments);
  EXPECT_GT(best, 0.9);
  // Every subframe segment lies in its rectangle: each node's centre within it.
  int subframe_segments = 0;
  double best_subframe = 0;
  std::vector<double> cx(superpixels->count, 0), cy(superpixels->count, 0), n(superpixels->count, 0);
  for (int y = 0; y < 240; ++y)
    for (int x = 0; x < 320; ++x) {
      const int v = superpixels->labels.at<int>(y, x);
      cx[v] += x, cy[v] += y, n[v] += 1;
    }
  for (const CpmcSegment& s : *segments) {
    if (s.subframe < 0) continue;
    ++subframe_segments;
    EXPECT_LT(s.subframe, 2);
    const double scale = options.subframe_scales[s.subframe];
    const cv::Point c = SeedCentre(cv::Size(320, 240), options.subframe_grid, s.seed);
    const double half_w = std::lround(scale * 320) / 2.0 + 1, half_h = std::lround(scale * 240) / 2.0 + 1;
    for (int v : s.nodes) {
      EXPECT_LE(std::abs(cx[v] / n[v] - c.x), half_w) << "seed " << s.seed << " node " << v;
      EXPECT_LE(std::abs(cy[v] / n[v] - c.y), half_h) << "seed " << s.seed << " node " << v;
    }
    best_subframe = std::max(best_subframe, RegionIoU(SegmentMask(superpixels->labels,
                                                                  superpixels->count, s),
                                                      scene.box_mask));
  }
  EXPECT_GT(subframe_segments, 0);
  // The centre subframe seed (160, 120) is on the box (120..200 x 100..190), whose 80x90
  // outline fits in a 0.4 or 0.6 rectangle around it.
  EXPECT_GT(best_subframe, 0.9);

  options.subframe_scales = {0.5, 0.4};
  EXPECT_FALSE(ComputeCpmcSegments(input, options).ok());
}

// The message of a failed run, or "" when it succeeded.
std::string ErrorOf(const CpmcInput& input, const CpmcOptions& options) {
  auto r = ComputeCpmcSegments(input, options);
  if (r.ok()) return "";
  EXPECT_TRUE(r.status().IsInvalidArgument()) << r.status().ToString();
  return std::string(r.status().message());
}

TEST(CpmcTest, ErrorsNameTheField) {
  const BoxScene scene = DrawBoxScene(64, 48, 1);
  const CpmcInput good{scene.rgb, scene.depth, scene.boundary, {}, 0};
  auto expect_error = [](const std::string& message, const std::string& field) {
    EXPECT_EQ(message.rfind(field + ":", 0), 0u) << "\"" << message << "\" should start with "
                                                 << field;
  };
  {
    CpmcOptions o;
    o.grid = 0;
    expect_error(ErrorOf(good, o), "grid");
  }
  {
    CpmcOptions o;
    o.lambdas.clear();
    o.uniform_lambdas.clear();
    expect_error(ErrorOf(good, o), "lambdas");
  }
  {
    CpmcOptions o;
    o.lambdas = {0.0, 1.0, 1.0};
    expect_error(ErrorOf(good, o), "lambdas");
    o.lambdas = {0.0, 2.0, 1.0};
    expect_error(ErrorOf(good, o), "lambdas");
  }
  {
    CpmcOptions o;
    o.uniform_lambdas = {0.0, 0.5};
    expect_error(ErrorOf(good, o), "uniform_lambdas");
    o.uniform_lambdas = {-0.1};
    expect_error(ErrorOf(good, o), "uniform_lambdas");
    o.uniform_lambdas = {0.5, 0.2};
    expect_error(ErrorOf(good, o), "uniform_lambdas");
  }
  const CpmcOptions o;
  {
    CpmcInput in = good;
    scene.depth.convertTo(in.depth, CV_64FC1);
    expect_error(ErrorOf(in, o), "depth");
    in.depth = cv::Mat(24, 32, CV_32FC1, cv::Scalar(2));
    expect_error(ErrorOf(in, o), "depth");
    in.depth = cv::Mat();
    expect_error(ErrorOf(in, o), "depth");
  }
  {
    CpmcInput in = good;
    scene.boundary.convertTo(in.boundary, CV_8UC1, 255);
    expect_error(ErrorOf(in, o), "boundary");
    in.boundary = cv::Mat(48, 65, CV_32FC1, cv::Scalar(0.1));
    expect_error(ErrorOf(in, o), "boundary");
  }
  {
    CpmcInput in = good;
    in.rgb = cv::Mat(48, 64, CV_8UC1, cv::Scalar(0));
    expect_error(ErrorOf(in, o), "rgb");
  }
  {
    CpmcInput in = good;
    in.nodes = cv::Mat(48, 64, CV_32SC1, cv::Scalar(0));
    in.num_nodes = 4;
    in.nodes.at<int>(10, 10) = 4;  // one past the last node
    expect_error(ErrorOf(in, o), "nodes");
    in.nodes.at<int>(10, 10) = -1;
    expect_error(ErrorOf(in, o), "nodes");
    in.nodes.at<int>(10, 10) = 0;
    in.num_nodes = 0;
    expect_error(ErrorOf(in, o), "num_nodes");
    in.num_nodes = 4;
    in.nodes = cv::Mat(48, 64, CV_32FC1, cv::Scalar(0));
    expect_error(ErrorOf(in, o), "nodes");
  }
  CpmcOptions small;  // the same input is fine
  small.grid = 1;
  small.borders = {CpmcBorder::kAll};
  EXPECT_EQ(ErrorOf(good, small), "");
}

TEST(CpmcTest, BorderNamesRoundTrip) {
  for (CpmcBorder b : {CpmcBorder::kAll, CpmcBorder::kNoBottom, CpmcBorder::kNoTop,
                       CpmcBorder::kNoLeft, CpmcBorder::kNoRight}) {
    auto parsed = ParseCpmcBorder(CpmcBorderName(b));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, b);
  }
  auto bad = ParseCpmcBorder("sideways");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("sideways"), std::string::npos);
}

// A flat scene for the features: boundary 0.1, depth 2 m, points and normals unset.
SegmentScene FlatScene(int width, int height) {
  SegmentScene scene;
  scene.boundary = cv::Mat(height, width, CV_32FC1, cv::Scalar(0.1));
  scene.depth = cv::Mat(height, width, CV_32FC1, cv::Scalar(2.0));
  scene.points = cv::Mat(height, width, CV_32FC3,
                         cv::Scalar::all(std::numeric_limits<float>::quiet_NaN()));
  scene.normals = cv::Mat(height, width, CV_32FC3, cv::Scalar::all(0));
  return scene;
}

float Feature(const std::vector<float>& f, const std::string& name) {
  const auto& names = SegmentFeatureNames();
  const auto it = std::find(names.begin(), names.end(), name);
  EXPECT_TRUE(it != names.end()) << name;
  return it == names.end() ? NAN : f[it - names.begin()];
}

TEST(SegmentFeaturesTest, RectangleHasItsExactShape) {
  const SegmentScene scene = FlatScene(320, 240);
  cv::Mat mask = cv::Mat::zeros(240, 320, CV_8UC1);
  mask(cv::Rect(50, 40, 100, 60)).setTo(1);  // x 50..149, y 40..99
  auto f = ComputeSegmentFeatures(scene, mask, SegmentCut{1.5, 300.0, 20.0}, SegmentBox{});
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_EQ(f->size(), SegmentFeatureNames().size());
  // Exact up to float rounding (1e-6).
  EXPECT_NEAR(Feature(*f, "area"), 6000.0 / (320 * 240), 1e-6);
  EXPECT_NEAR(Feature(*f, "box_fill"), 1.0, 1e-6);
  // The hull of the rectangle's pixel centres, corrected to a pixel count, is the rectangle.
  EXPECT_NEAR(Feature(*f, "convexity"), 1.0, 1e-6);
  EXPECT_NEAR(Feature(*f, "box_width"), 100.0 / 320, 1e-6);
  EXPECT_NEAR(Feature(*f, "box_height"), 60.0 / 240, 1e-6);
  EXPECT_NEAR(Feature(*f, "centroid_x"), 99.5 / 320, 1e-6);
  EXPECT_NEAR(Feature(*f, "centroid_y"), 69.5 / 240, 1e-6);
  // 316 contour pixels (2 * 100 + 2 * 58).
  EXPECT_NEAR(Feature(*f, "perimeter"), 316.0 / std::sqrt(6000.0), 1e-5);
  EXPECT_NEAR(Feature(*f, "border_contact"), 0.0, 1e-6);
  EXPECT_NEAR(Feature(*f, "contour_boundary"), 0.1, 1e-6);
  EXPECT_NEAR(Feature(*f, "depth_mean"), 2.0, 1e-6);
  EXPECT_NEAR(Feature(*f, "depth_spread"), 0.0, 1e-6);
  EXPECT_NEAR(Feature(*f, "lambda"), 1.5, 1e-6);
  EXPECT_NEAR(Feature(*f, "energy_per_area"), 300.0 / 6000, 1e-6);
  EXPECT_NEAR(Feature(*f, "cut_per_perimeter"), 20.0 / 316, 1e-6);
  EXPECT_EQ(Feature(*f, "has_cuboid"), 0.0f);
}

TEST(SegmentFeaturesTest, LShapeIsLessConvex) {
  const SegmentScene scene = FlatScene(320, 240);
  cv::Mat mask = cv::Mat::zeros(240, 320, CV_8UC1);
  // Three quarters of a 100 x 100 square: its hull cuts the missing quarter diagonally, so the
  // convexity is 3/4 / 7/8 = 0.857 in the continuum (0.02: the pixel-count correction).
  mask(cv::Rect(100, 50, 100, 50)).setTo(1);
  mask(cv::Rect(100, 100, 50, 50)).setTo(1);
  auto f = ComputeSegmentFeatures(scene, mask, SegmentCut{}, SegmentBox{});
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_NEAR(Feature(*f, "convexity"), 6.0 / 7.0, 0.02);
  EXPECT_NEAR(Feature(*f, "box_fill"), 0.75, 1e-6);
}

TEST(SegmentFeaturesTest, BadMasksAreInvalidArguments) {
  const SegmentScene scene = FlatScene(64, 48);
  const cv::Mat empty = cv::Mat::zeros(48, 64, CV_8UC1);
  auto r = ComputeSegmentFeatures(scene, empty, SegmentCut{}, SegmentBox{});
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(r.status().IsInvalidArgument());
  EXPECT_NE(r.status().message().find("mask"), std::string::npos) << r.status().ToString();
  auto wrong_size = ComputeSegmentFeatures(scene, cv::Mat::ones(48, 63, CV_8UC1), SegmentCut{},
                                           SegmentBox{});
  ASSERT_FALSE(wrong_size.ok());
  EXPECT_TRUE(wrong_size.status().IsInvalidArgument());
  auto wrong_type = ComputeSegmentFeatures(scene, cv::Mat::ones(48, 64, CV_32FC1), SegmentCut{},
                                           SegmentBox{});
  ASSERT_FALSE(wrong_type.ok());
  EXPECT_TRUE(wrong_type.status().IsInvalidArgument());
}

}  // namespace
}  // namespace hs
