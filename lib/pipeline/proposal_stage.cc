// The proposal stages. See proposal_stage.h.
#include "lib/pipeline/proposal_stage.h"

#include <algorithm>
#include <chrono>
#include <map>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <optional>
#include <span>
#include <sstream>

#include <Eigen/Dense>
#include <fmt/format.h>
#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include "lib/core/stopwatch.h"
#include "lib/core/hash.h"
#include "lib/geometry/cuboid_fit.h"
#include "lib/geometry/iou3d.h"
#include "lib/learn/svm.h"
#include "lib/pipeline/boundary_stage.h"
#include "lib/pipeline/box_completion.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/experiment.h"
#include "lib/pipeline/frame_data.h"
#include "lib/pipeline/gt_cuboids_stage.h"
#include "lib/pipeline/layout_stage.h"
#include "lib/pipeline/model_from.h"
#include "lib/segment/cpmc.h"
#include "lib/segment/nms.h"
#include "lib/segment/segment_features.h"
#include "lib/segment/superpixels.h"

namespace hs {
namespace {

using Clock = SteadyClock;

// The stages' definitions, the one source of their keys.
StatusOr<StageDefinition> PrerankSamplesDefinition(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageKey dataset,
                      DatasetStageKey(*context.experiment, context.experiment_dir));
  HS_ASSIGN_OR_RETURN(StageKey layout, LayoutStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey boundaries, BoundariesStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey truth, GtCuboidsStageKey(context));
  return StageDefinition{"prerank-samples", kProposalsCodeVersion,
                         &context.experiment->proposals(), {dataset, layout, boundaries, truth}};
}
StatusOr<StageDefinition> PrerankModelDefinition(const StageContext& context);

// The pre-ranker model stage this experiment's proposals read; nullopt when there is none.
StatusOr<std::optional<StageKey>> PrerankModelKey(const StageContext& context) {
  const holiscene::ProposalsConfig& config = context.experiment->proposals();
  if (!config.prerank_model_from().empty()) {
    HS_ASSIGN_OR_RETURN(std::unique_ptr<OtherExperiment> other,
                        LoadOtherExperiment(context, "proposals.prerank_model_from",
                                            config.prerank_model_from()));
    if (!other->experiment.proposals().prerank_model_from().empty() ||
        other->experiment.proposals().prerank_frames() == 0)
      return Status::InvalidArgument(fmt::format(
          "proposals.prerank_model_from: {} does not learn a pre-ranker itself (prerank_frames "
          "0 or its own prerank_model_from); name the one that does",
          config.prerank_model_from()));
    HS_ASSIGN_OR_RETURN(StageDefinition def, PrerankModelDefinition(other->context));
    return std::optional<StageKey>(KeyOf(def));
  }
  if (config.prerank_frames() == 0) return std::optional<StageKey>();
  HS_ASSIGN_OR_RETURN(StageDefinition def, PrerankModelDefinition(context));
  return std::optional<StageKey>(KeyOf(def));
}

StatusOr<StageDefinition> PrerankModelDefinition(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageDefinition samples, PrerankSamplesDefinition(context));
  return StageDefinition{"prerank-model", kProposalsCodeVersion, &context.experiment->proposals(),
                         {KeyOf(samples)}};
}

StatusOr<StageDefinition> ProposalsDefinition(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageKey dataset,
                      DatasetStageKey(*context.experiment, context.experiment_dir));
  HS_ASSIGN_OR_RETURN(StageKey layout, LayoutStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey boundaries, BoundariesStageKey(context));
  HS_ASSIGN_OR_RETURN(std::optional<StageKey> prerank, PrerankModelKey(context));
  StageDefinition def{"proposals", kProposalsCodeVersion, &context.experiment->proposals(),
                      {dataset, layout, boundaries}};
  if (prerank) def.inputs.push_back(*prerank);
  return def;
}
StatusOr<StageDefinition> RankerDefinition(const StageContext& context);

// The ranker stage of the experiment ranker.model_from names.
StatusOr<StageKey> RankerFromKey(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(std::unique_ptr<OtherExperiment> other,
                      LoadLender(context, "ranker.model_from",
                                 context.experiment->ranker().model_from(), "ranker",
                                 [](const holiscene::ExperimentConfig& x) {
                                   return !x.ranker().model_from().empty();
                                 }));
  HS_ASSIGN_OR_RETURN(StageDefinition def, RankerDefinition(other->context));
  return KeyOf(def);
}

StatusOr<StageDefinition> RankerDefinition(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageDefinition proposals, ProposalsDefinition(context));
  if (!context.experiment->ranker().model_from().empty()) {
    HS_ASSIGN_OR_RETURN(StageKey from, RankerFromKey(context));
    return StageDefinition{"ranker", kRankerCodeVersion, &context.experiment->ranker(),
                           {KeyOf(proposals), from}};
  }
  HS_ASSIGN_OR_RETURN(StageKey truth, GtCuboidsStageKey(context));
  return StageDefinition{"ranker", kRankerCodeVersion, &context.experiment->ranker(),
                         {KeyOf(proposals), truth, SeedKey(context.experiment->seed())}};
}
StatusOr<StageDefinition> CandidatesDefinition(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageDefinition proposals, ProposalsDefinition(context));
  HS_ASSIGN_OR_RETURN(StageDefinition ranker, RankerDefinition(context));
  return StageDefinition{"candidates", kCandidatesCodeVersion, &context.experiment->candidates(),
                         {KeyOf(proposals), KeyOf(ranker)}};
}

StatusOr<std::vector<CpmcBorder>> ParseBorders(const std::string& list) {
  std::vector<CpmcBorder> borders;
  std::stringstream in(list);
  std::string name;
  while (std::getline(in, name, ',')) {
    name.erase(0, name.find_first_not_of(' '));
    name.erase(name.find_last_not_of(' ') + 1);
    if (name.empty()) continue;
    auto b = ParseCpmcBorder(name);
    if (!b.ok()) return Status::InvalidArgument("proposals." + b.status().message());
    borders.push_back(*b);
  }
  if (borders.empty()) return Status::InvalidArgument("proposals.borders: no background variant");
  return borders;
}

StatusOr<CpmcOptions> CpmcOptionsFrom(const holiscene::ProposalsConfig& c) {
  CpmcOptions o;
  o.grid = c.grid();
  o.seed_size = c.seed_size();
  HS_ASSIGN_OR_RETURN(o.borders, ParseBorders(c.borders()));
  o.border_width = c.border_width();
  o.alpha = c.alpha();
  o.gamma = c.gamma();
  o.kmeans_k = c.kmeans_k();
  o.sigma_sq = c.sigma_sq();
  o.pairwise_weight = c.pairwise_weight();
  if (!(c.lambda_max() > c.lambda_min()) && c.num_lambdas() > 1)
    return Status::InvalidArgument(fmt::format(
        "proposals.lambda_max: {} is not above lambda_min {}", c.lambda_max(), c.lambda_min()));
  o.lambdas.resize(c.num_lambdas());
  for (int i = 0; i < c.num_lambdas(); ++i) {
    const double t = c.num_lambdas() == 1 ? 0.0 : static_cast<double>(i) / (c.num_lambdas() - 1);
    o.lambdas[i] = c.lambda_min() + (c.lambda_max() - c.lambda_min()) * t * t;
  }
  o.uniform_lambdas.resize(c.num_uniform_lambdas());
  if (c.num_uniform_lambdas() > 1 && !(c.uniform_lambda_max() > c.uniform_lambda_min()))
    return Status::InvalidArgument(fmt::format(
        "proposals.uniform_lambda_max: {} is not above uniform_lambda_min {}",
        c.uniform_lambda_max(), c.uniform_lambda_min()));
  for (int i = 0; i < c.num_uniform_lambdas(); ++i) {
    const double t =
        c.num_uniform_lambdas() == 1 ? 0.0 : static_cast<double>(i) / (c.num_uniform_lambdas() - 1);
    o.uniform_lambdas[i] =
        c.uniform_lambda_min() * std::pow(c.uniform_lambda_max() / c.uniform_lambda_min(), t);
  }
  if (c.subframe_grid() > 0) {
    o.subframe_scales.assign(c.subframe_scales().begin(), c.subframe_scales().end());
    if (o.subframe_scales.empty()) o.subframe_scales = {0.25, 0.45};
    o.subframe_grid = c.subframe_grid();
  }
  o.min_area = c.min_area();
  o.max_area_fraction = c.max_area_fraction();
  HS_RETURN_IF_ERROR(o.Check().WithContext("proposals"));
  return o;
}

struct FrameScene {
  cv::Mat rgb;             // CV_8UC3 on the proposal grid
  cv::Mat filled;          // CV_32FC1 filled depth, 0 = none
  DepthImage measured;     // the measured depth on the grid (the filled one without a raw one)
  Intrinsics camera;       // of the grid
  SegmentScene segment;    // boundary, depth, points, normals, layout
  ScenePoints scene;       // every other grid point, room frame (for the floor completion)
  std::vector<int> scene_pixel;  // grid pixel of each scene point
};

StatusOr<FrameScene> PrepareScene(const holiscene::Frame& frame,
                                  const holiscene::RoomLayout& layout, const cv::Mat& boundary) {
  FrameScene s;
  HS_ASSIGN_OR_RETURN(cv::Mat rgb, RgbOf(frame));
  HS_ASSIGN_OR_RETURN(DepthImage filled, DepthOf(frame));
  HS_ASSIGN_OR_RETURN(std::optional<DepthImage> raw, RawDepthOf(frame));
  const int w = boundary.cols, h = boundary.rows;
  const int factor = rgb.cols / w;
  if (factor < 1 || rgb.cols / factor != w || rgb.rows / factor != h)
    return Status::FailedPrecondition(fmt::format(
        "frame {}: boundary maps are {}x{}, not the frame's {}x{} shrunk by an integer factor",
        frame.id(), w, h, rgb.cols, rgb.rows));
  cv::resize(rgb(cv::Rect(0, 0, w * factor, h * factor)), s.rgb, cv::Size(w, h), 0, 0,
             cv::INTER_AREA);
  s.filled = ShrinkDepth(filled, factor);
  // The points are the measured depth at the centre pixel of each block, not a block mean: a
  // mean across a depth edge is a point in mid-air that no surface has, and a few of them at a
  // segment's outline stretch its box far along the view ray.
  const DepthImage& source = raw ? *raw : filled;
  cv::Mat measured(h, w, CV_32FC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float z = source.At(x * factor + factor / 2, y * factor + factor / 2);
      measured.at<float>(y, x) = IsValidDepth(z) ? z : 0.0f;
    }
  s.measured.width = w;
  s.measured.height = h;
  s.measured.depth.assign(measured.ptr<float>(), measured.ptr<float>() + w * h);
  const Intrinsics k = IntrinsicsOf(frame);
  s.camera = {k.fx / factor, k.fy / factor, (k.cx + 0.5) / factor - 0.5,
              (k.cy + 0.5) / factor - 0.5, w, h};
  const Eigen::Matrix3d room_from_camera = ToMatrix(layout.room_from_camera());

  SegmentScene& g = s.segment;
  g.boundary = boundary;
  g.depth = s.filled;
  g.points.create(h, w, CV_32FC3);
  g.points.setTo(cv::Scalar::all(std::numeric_limits<float>::quiet_NaN()));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float z = measured.at<float>(y, x);
      if (!IsValidDepth(z)) continue;
      const Eigen::Vector3d p = room_from_camera * BackProjectPixel(s.camera, x, y, z);
      g.points.at<cv::Vec3f>(y, x) = cv::Vec3f(p.x(), p.y(), p.z());
      if (x % 2 == 0 && y % 2 == 0) {
        s.scene.points.push_back(p);
        s.scene.object.push_back(-1);
        s.scene_pixel.push_back(y * w + x);
      }
    }
  // Normals of the filled depth on a stride-4 lattice, each pixel taking its nearest sample's.
  DepthImage small{w, h, std::vector<float>(s.filled.ptr<float>(), s.filled.ptr<float>() + w * h)};
  NormalOptions normal_options;
  normal_options.stride = 4;
  g.normals = cv::Mat(h, w, CV_32FC3, cv::Scalar::all(0));
  auto oriented = ComputeOrientedPoints(small, s.camera, normal_options);
  if (oriented.ok()) {
    for (size_t i = 0; i < oriented->pixels.size(); ++i) {
      const Eigen::Vector3d n = room_from_camera * oriented->normals[i];
      const int u = oriented->pixels[i].x(), v = oriented->pixels[i].y();
      for (int dy = -2; dy < 2; ++dy)
        for (int dx = -2; dx < 2; ++dx)
          if (v + dy >= 0 && u + dx >= 0 && v + dy < h && u + dx < w)
          g.normals.at<cv::Vec3f>(v + dy, u + dx) = cv::Vec3f(n.x(), n.y(), n.z());
    }
  }
  g.floor_found = layout.floor_found();
  g.floor_height = layout.floor_height();
  for (const holiscene::WallPlane& wall : layout.walls())
    g.walls.emplace_back(Eigen::Vector3d(wall.normal().x(), wall.normal().y(), wall.normal().z()),
                         wall.offset());
  return s;
}

// The box of the segment `mask` (CV_8UC1 on the grid, inside `bounds`), fitted as the ground
// truth is (lib/geometry/cuboid_fit.h) and completed down to the floor and back to the walls.
StatusOr<SegmentBox> FitBoxOnGrid(FrameScene& scene, const holiscene::RoomLayout& layout,
                                  const cv::Mat& mask, const cv::Rect& bounds,
                                  const holiscene::ProposalsConfig& config) {
  CuboidFitOptions fit;
  fit.quantile = config.quantile();
  HS_RETURN_IF_ERROR(fit.Check().WithContext("proposals"));
  const int w = mask.cols;
  const uint8_t* m = mask.ptr<uint8_t>();
  std::vector<int> with_points;
  for (int y = bounds.y; y < bounds.y + bounds.height; ++y)
    for (int x = bounds.x; x < bounds.x + bounds.width; ++x)
      if (m[y * w + x] && std::isfinite(scene.segment.points.at<cv::Vec3f>(y, x)[0]))
        with_points.push_back(y * w + x);
  SegmentBox box;
  box.num_points = static_cast<int64_t>(with_points.size());
  const size_t stride = std::max<size_t>(
      1, (with_points.size() + config.max_fit_points() - 1) / config.max_fit_points());
  std::vector<Eigen::Vector3d> points, normals;
  for (size_t i = 0; i < with_points.size(); i += stride) {
    const cv::Vec3f p = scene.segment.points.at<cv::Vec3f>(with_points[i] / w, with_points[i] % w);
    const cv::Vec3f n = scene.segment.normals.at<cv::Vec3f>(with_points[i] / w, with_points[i] % w);
    points.emplace_back(p[0], p[1], p[2]);
    normals.emplace_back(n[0], n[1], n[2]);
  }
  if (static_cast<int>(points.size()) < fit.min_points) return box;
  auto fitted = FitCuboid(points, normals, fit);
  if (!fitted.ok()) return box;
  box.has_cuboid = true;
  box.cuboid = fitted->cuboid;
  box.inside_fraction = fitted->inside_fraction;
  const Eigen::Matrix3d camera_from_room = ToMatrix(layout.room_from_camera()).transpose();
  if (layout.floor_found() && config.floor_snap_m() > 0) {
    ScenePoints& scene_points = scene.scene;
    for (size_t i = 0; i < scene_points.points.size(); ++i)
      scene_points.object[i] = m[scene.scene_pixel[i]] ? 0 : -1;
    ExtendToFloor(layout.floor_height(), config.floor_snap_m(), config.max_free_fraction(),
                  camera_from_room, scene.camera, scene.measured, scene_points, 0, &box.cuboid);
  }
  if (config.wall_snap_m() > 0)
    ExtendToWalls(layout, config.wall_snap_m(), config.max_free_fraction(), camera_from_room,
                  scene.camera, scene.measured, &box.cuboid);
  return box;
}

// What the pre-ranker's features need of each node (superpixel), summed over its pixels.
struct NodeSums {
  double area = 0, points = 0, depth = 0, boundary = 0;
  double x = 0, y = 0, z = 0, xx = 0, yy = 0, zz = 0;
  double z_min = std::numeric_limits<double>::max(), z_max = std::numeric_limits<double>::lowest();
  int x0 = std::numeric_limits<int>::max(), y0 = std::numeric_limits<int>::max(), x1 = -1, y1 = -1;
  bool on_border = false;
};

std::vector<NodeSums> SumNodes(const FrameScene& scene, const std::vector<std::vector<int>>& pixels_of) {
  const int w = scene.rgb.cols, h = scene.rgb.rows;
  std::vector<NodeSums> sums(pixels_of.size());
  for (size_t v = 0; v < pixels_of.size(); ++v) {
    NodeSums& n = sums[v];
    for (int p : pixels_of[v]) {
      const int x = p % w, y = p / w;
      n.area += 1;
      n.boundary += scene.segment.boundary.at<float>(y, x);
      n.depth += scene.filled.at<float>(y, x);
      n.x0 = std::min(n.x0, x), n.y0 = std::min(n.y0, y);
      n.x1 = std::max(n.x1, x + 1), n.y1 = std::max(n.y1, y + 1);
      n.on_border = n.on_border || x == 0 || y == 0 || x == w - 1 || y == h - 1;
      const cv::Vec3f q = scene.segment.points.at<cv::Vec3f>(y, x);
      if (!std::isfinite(q[0])) continue;
      n.points += 1;
      n.x += q[0], n.y += q[1], n.z += q[2];
      n.xx += q[0] * q[0], n.yy += q[1] * q[1], n.zz += q[2] * q[2];
      n.z_min = std::min<double>(n.z_min, q[2]);
      n.z_max = std::max<double>(n.z_max, q[2]);
    }
  }
  return sums;
}

// The pre-ranker's features of one segment (PrerankFeatureNames' order).
std::vector<float> PrerankFeaturesOf(const CpmcSegment& c, const std::vector<NodeSums>& nodes,
                                     const CpmcOptions& options, const FrameScene& scene,
                                     const holiscene::RoomLayout& layout) {
  const int w = scene.rgb.cols, h = scene.rgb.rows;
  NodeSums t;
  int border_nodes = 0;
  for (int v : c.nodes) {
    const NodeSums& n = nodes[v];
    t.area += n.area, t.points += n.points, t.depth += n.depth, t.boundary += n.boundary;
    t.x += n.x, t.y += n.y, t.z += n.z, t.xx += n.xx, t.yy += n.yy, t.zz += n.zz;
    if (n.points > 0) t.z_min = std::min(t.z_min, n.z_min), t.z_max = std::max(t.z_max, n.z_max);
    t.x0 = std::min(t.x0, n.x0), t.y0 = std::min(t.y0, n.y0);
    t.x1 = std::max(t.x1, n.x1), t.y1 = std::max(t.y1, n.y1);
    border_nodes += n.on_border;
  }
  const double area = std::max(1.0, t.area);
  const double bw = std::max(1, t.x1 - t.x0), bh = std::max(1, t.y1 - t.y0);
  double spread_h = 0, spread_v = 0, height = 0, bottom = 0;
  if (t.points > 0) {
    const double mx = t.x / t.points, my = t.y / t.points, mz = t.z / t.points;
    spread_h = std::sqrt(std::max(0.0, t.xx / t.points - mx * mx + t.yy / t.points - my * my));
    spread_v = std::sqrt(std::max(0.0, t.zz / t.points - mz * mz));
    height = t.z_max - t.z_min;
    if (layout.floor_found()) bottom = t.z_min - layout.floor_height();
  }
  const double scale = c.subframe >= 0 ? options.subframe_scales[c.subframe] : 0.0;
  return {static_cast<float>(std::log(area)),
          static_cast<float>(area / (static_cast<double>(w) * h)),
          static_cast<float>(c.cut / std::sqrt(area)),
          static_cast<float>(c.lambda),
          static_cast<float>(c.energy / area),
          static_cast<float>(scale),
          static_cast<float>(c.subframe < 0 && c.border == CpmcBorder::kNoBottom),
          static_cast<float>(bw / w),
          static_cast<float>(bh / h),
          static_cast<float>(area / (bw * bh)),
          static_cast<float>(t.points / area),
          static_cast<float>(spread_h),
          static_cast<float>(spread_v),
          static_cast<float>(height),
          static_cast<float>(bottom),
          static_cast<float>(t.depth / area),
          static_cast<float>(c.nodes.empty() ? 0.0 : static_cast<double>(border_nodes) / c.nodes.size()),
          static_cast<float>(t.boundary / area)};
}

struct Segment {
  cv::Mat mask;  // CV_8UC1
  RunLengthMask rle;
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  const CpmcSegment* cpmc = nullptr;
  int problem = 0;
};

}  // namespace

struct ProposalGrid::Impl {
  FrameScene scene;
  holiscene::RoomLayout layout;
};

StatusOr<ProposalGrid> ProposalGrid::Prepare(const holiscene::Frame& frame,
                                             const holiscene::RoomLayout& layout,
                                             const holiscene::BoundaryMaps& maps) {
  HS_ASSIGN_OR_RETURN(DecodedBoundaryMaps decoded, DecodeBoundaryMaps(maps, frame.id()));
  ProposalGrid grid;
  grid.impl_ = std::make_shared<Impl>();
  HS_ASSIGN_OR_RETURN(grid.impl_->scene, PrepareScene(frame, layout, decoded.rgbd));
  grid.impl_->layout = layout;
  return grid;
}

int ProposalGrid::width() const { return impl_->scene.rgb.cols; }
int ProposalGrid::height() const { return impl_->scene.rgb.rows; }

StatusOr<SegmentBox> ProposalGrid::FitBox(const cv::Mat& mask,
                                          const holiscene::ProposalsConfig& config) {
  if (mask.type() != CV_8UC1 || mask.cols != width() || mask.rows != height())
    return Status::InvalidArgument(fmt::format("mask: not a {}x{} CV_8UC1 image", width(), height()));
  return FitBoxOnGrid(impl_->scene, impl_->layout, mask, cv::boundingRect(mask), config);
}

const std::vector<std::string>& PrerankFeatureNames() {
  static const std::vector<std::string> names = {
      "log_area",        "area_fraction",   "cut_per_sqrt_area", "lambda",
      "energy_per_area", "subframe_scale",  "no_bottom",         "box_width",
      "box_height",      "box_fill",        "depth_fraction",    "horizontal_spread_m",
      "vertical_spread_m", "height_m",      "bottom_above_floor_m", "mean_depth_m",
      "border_nodes",    "mean_boundary"};
  return names;
}

double PrerankScore(const holiscene::PrerankModel& model, std::span<const float> features) {
  const int f = model.mean_size();
  double score = model.bias();
  for (int i = 0; i < f; ++i) {
    const double z = (features[i] - model.mean(i)) / model.scale(i);
    score += model.weights(i) * z + model.weights(f + i) * z * z;
  }
  return score;
}

StatusOr<holiscene::PrerankModel> FitPrerankModel(std::span<const float> features,
                                                  std::span<const float> targets, int frames,
                                                  double l2) {
  const int f = static_cast<int>(PrerankFeatureNames().size());
  const size_t n = targets.size();
  if (n < 10 || features.size() != n * f)
    return Status::FailedPrecondition(fmt::format(
        "prerank-model: {} segments with {} feature values; need at least 10 rows of {}", n,
        features.size(), f));
  holiscene::PrerankModel model;
  for (const std::string& name : PrerankFeatureNames()) model.add_feature_names(name);
  std::vector<double> mean(f, 0), scale(f, 0);
  for (size_t r = 0; r < n; ++r)
    for (int i = 0; i < f; ++i) mean[i] += features[r * f + i];
  for (int i = 0; i < f; ++i) mean[i] /= n;
  for (size_t r = 0; r < n; ++r)
    for (int i = 0; i < f; ++i) scale[i] += (features[r * f + i] - mean[i]) * (features[r * f + i] - mean[i]);
  for (int i = 0; i < f; ++i) {
    scale[i] = std::sqrt(scale[i] / n);
    if (!(scale[i] > 1e-9)) scale[i] = 1;  // a constant feature: weight ~0 under the ridge
    model.add_mean(mean[i]);
    model.add_scale(scale[i]);
  }
  // Ridge on [z, z^2] with centred targets and columns.
  const int d = 2 * f;
  Eigen::MatrixXd x(static_cast<Eigen::Index>(n), d);
  Eigen::VectorXd y(static_cast<Eigen::Index>(n));
  for (size_t r = 0; r < n; ++r) {
    for (int i = 0; i < f; ++i) {
      const double z = (features[r * f + i] - mean[i]) / scale[i];
      x(r, i) = z;
      x(r, f + i) = z * z;
    }
    y(r) = targets[r];
  }
  const Eigen::RowVectorXd column_mean = x.colwise().mean();
  const double y_mean = y.mean();
  Eigen::MatrixXd xc = x.rowwise() - column_mean;
  Eigen::MatrixXd gram = xc.transpose() * xc;
  gram.diagonal().array() += l2;
  const Eigen::VectorXd weights = gram.ldlt().solve(xc.transpose() * (y.array() - y_mean).matrix());
  if (!weights.allFinite())
    return Status::FailedPrecondition("prerank-model: the ridge regression has no finite solution");
  for (int i = 0; i < d; ++i) model.add_weights(weights(i));
  model.set_bias(y_mean - column_mean.dot(weights));
  const Eigen::VectorXd predicted = (x * weights).array() + model.bias();
  const double pm = predicted.mean();
  const double cov = ((predicted.array() - pm) * (y.array() - y_mean)).sum();
  const double vp = (predicted.array() - pm).square().sum(), vy = (y.array() - y_mean).square().sum();
  model.set_correlation(vp > 0 && vy > 0 ? cov / std::sqrt(vp * vy) : 0);
  model.set_train_frames(frames);
  model.set_train_rows(static_cast<int>(n));
  return model;
}

RunLengthMask ProposalMask(const holiscene::FrameProposals& proposals,
                           const holiscene::Proposal& proposal) {
  return RunLengthMask{proposals.width(), proposals.height(),
                       std::vector<int32_t>(proposal.mask_runs().begin(), proposal.mask_runs().end())};
}

StatusOr<const holiscene::Proposal*> CandidateProposal(const holiscene::FrameProposals& proposals,
                                                       int index, const std::string& where) {
  if (index < 0 || index >= proposals.proposals_size() || !proposals.proposals(index).has_cuboid())
    return Status::Corruption(
        fmt::format("{}: candidate {} is not a proposal with a cuboid", where, index));
  return &proposals.proposals(index);
}

std::vector<const holiscene::GroundTruthObject*> EvaluatedObjects(const holiscene::FrameTruth& truth) {
  std::vector<const holiscene::GroundTruthObject*> out;
  for (const holiscene::GroundTruthObject& o : truth.objects())
    if (o.has_cuboid() && !o.ignored() && !o.difficult()) out.push_back(&o);
  return out;
}

StatusOr<holiscene::FrameProposals> ComputeFrameProposals(
    const holiscene::Frame& frame, const holiscene::RoomLayout& layout,
    const holiscene::BoundaryMaps& maps, const holiscene::ExperimentConfig& experiment,
    ProposalTimings* timings, const ProposalOptions& options) {
  const holiscene::ProposalsConfig& config = experiment.proposals();
  ProposalTimings local;
  ProposalTimings& t = timings ? *timings : local;
  HS_ASSIGN_OR_RETURN(const CpmcOptions cpmc_options, CpmcOptionsFrom(config));

  auto t0 = Clock::now();
  HS_ASSIGN_OR_RETURN(DecodedBoundaryMaps decoded, DecodeBoundaryMaps(maps, frame.id()));
  HS_ASSIGN_OR_RETURN(FrameScene scene, PrepareScene(frame, layout, decoded.rgbd));
  const int w = scene.rgb.cols, h = scene.rgb.rows;
  t.prepare_ms += MsSince(t0);

  t0 = Clock::now();
  CpmcInput input{scene.rgb, scene.filled, decoded.rgbd, {}, 0};
  int num_superpixels = 0;
  if (config.superpixel_size() > 0) {
    SuperpixelOptions sp;
    sp.region_size = config.superpixel_size();
    HS_ASSIGN_OR_RETURN(Superpixels superpixels,
                        ComputeSuperpixels(scene.rgb, scene.filled, decoded.rgbd, sp));
    input.nodes = superpixels.labels;
    input.num_nodes = superpixels.count;
    num_superpixels = superpixels.count;
  }
  t.superpixels_ms += MsSince(t0);

  CpmcTimings cpmc_timings;
  HS_ASSIGN_OR_RETURN(std::vector<CpmcSegment> cpmc,
                      ComputeCpmcSegments(input, cpmc_options, &cpmc_timings));
  t.models_ms += cpmc_timings.models_ms;
  t.graph_ms += cpmc_timings.graph_ms;
  t.max_flow_ms += cpmc_timings.max_flow_ms + cpmc_timings.collect_ms;
  t.segments += static_cast<int64_t>(cpmc.size());

  // Masks, near-duplicates out, then the cap taken in turn from each problem's segments.
  t0 = Clock::now();
  std::vector<std::vector<int>> pixels_of;  // node -> pixels
  {
    const int n = input.nodes.empty() ? w * h : input.num_nodes;
    pixels_of.resize(n);
    for (int i = 0; i < w * h; ++i)
      pixels_of[input.nodes.empty() ? i : input.nodes.ptr<int>()[i]].push_back(i);
  }
  std::vector<Segment> segments;
  // Segments kept so far by area, for the near-duplicate test (which needs similar areas).
  std::multimap<int64_t, int> by_area;
  // A segment is a union of nodes, so its pixel IoU with another is the area-weighted overlap
  // of their node lists: no masks are needed until a segment is kept.
  auto node_iou = [&](const CpmcSegment& a, const CpmcSegment& b) {
    int64_t common = 0;
    size_t i = 0, j = 0;
    while (i < a.nodes.size() && j < b.nodes.size()) {
      if (a.nodes[i] < b.nodes[j]) ++i;
      else if (b.nodes[j] < a.nodes[i]) ++j;
      else common += static_cast<int64_t>(pixels_of[a.nodes[i]].size()), ++i, ++j;
    }
    return static_cast<double>(common) / static_cast<double>(a.area + b.area - common);
  };
  for (const CpmcSegment& c : cpmc) {
    // IoU >= t needs t <= area ratio <= 1 / t.
    const double t_dup = config.duplicate_overlap();
    bool duplicate = false;
    for (auto it = by_area.lower_bound(static_cast<int64_t>(std::floor(t_dup * c.area)));
         it != by_area.end() && it->first <= c.area / t_dup && !duplicate; ++it)
      duplicate = node_iou(*segments[it->second].cpmc, c) >= t_dup;
    if (duplicate) continue;
    Segment s;
    s.cpmc = &c;
    s.problem = c.subframe >= 0 ? -(c.seed * 64 + c.subframe + 1)
                                : c.seed * 16 + static_cast<int>(c.border) * 2 + (c.uniform ? 1 : 0);
    by_area.emplace(c.area, static_cast<int>(segments.size()));
    segments.push_back(std::move(s));
  }
  std::vector<int> chosen;
  const bool capped = !options.keep_all && config.max_proposals() > 0 &&
                      static_cast<int>(segments.size()) > config.max_proposals();
  std::vector<std::vector<float>> cheap;
  std::vector<double> prerank;
  if (options.prerank || options.cheap_features) {
    const std::vector<NodeSums> node_sums = SumNodes(scene, pixels_of);
    for (const Segment& seg : segments) {
      cheap.push_back(PrerankFeaturesOf(*seg.cpmc, node_sums, cpmc_options, scene, layout));
      if (options.prerank) prerank.push_back(PrerankScore(*options.prerank, cheap.back()));
    }
  }
  if (capped && options.prerank) {
    // The cap's segments: the highest pre-ranker scores (ties by problem order), each deferred
    // when it overlaps one already taken by more than prerank_overlap (region IoU); the deferred
    // fill what is left of the cap, best first.
    std::vector<int> order;
    for (size_t i = 0; i < segments.size(); ++i) order.push_back(static_cast<int>(i));
    std::stable_sort(order.begin(), order.end(),
                     [&](int a, int b) { return prerank[a] > prerank[b]; });
    const double t_div = config.prerank_overlap();
    std::vector<int> deferred;
    std::multimap<int64_t, int> taken;  // by area
    for (int i : order) {
      if (static_cast<int>(chosen.size()) >= config.max_proposals()) break;
      const CpmcSegment& c = *segments[i].cpmc;
      bool close = false;
      if (t_div < 1)
        for (auto it = taken.lower_bound(static_cast<int64_t>(std::floor(t_div * c.area)));
             it != taken.end() && it->first <= c.area / t_div && !close; ++it)
          close = node_iou(*segments[it->second].cpmc, c) > t_div;
      if (close) {
        deferred.push_back(i);
        continue;
      }
      chosen.push_back(i);
      taken.emplace(c.area, i);
    }
    for (size_t k = 0; k < deferred.size() && static_cast<int>(chosen.size()) < config.max_proposals(); ++k)
      chosen.push_back(deferred[k]);
    std::sort(chosen.begin(), chosen.end());
  } else if (capped) {
    std::vector<std::vector<int>> by_problem;
    std::vector<int> problem_ids;
    for (size_t i = 0; i < segments.size(); ++i) {
      auto it = std::find(problem_ids.begin(), problem_ids.end(), segments[i].problem);
      if (it == problem_ids.end()) {
        problem_ids.push_back(segments[i].problem);
        by_problem.emplace_back();
        it = problem_ids.end() - 1;
      }
      by_problem[it - problem_ids.begin()].push_back(static_cast<int>(i));
    }
    for (size_t round = 0; static_cast<int>(chosen.size()) < config.max_proposals(); ++round) {
      bool any = false;
      for (const std::vector<int>& list : by_problem)
        if (round < list.size() && static_cast<int>(chosen.size()) < config.max_proposals()) {
          chosen.push_back(list[round]);
          any = true;
        }
      if (!any) break;
    }
    std::sort(chosen.begin(), chosen.end());
  } else {
    for (size_t i = 0; i < segments.size(); ++i) chosen.push_back(static_cast<int>(i));
  }
  t.select_ms += MsSince(t0);

  holiscene::FrameProposals out;
  out.set_frame_id(frame.id());
  out.set_width(w);
  out.set_height(h);
  out.set_num_superpixels(num_superpixels);
  for (int index : chosen) {
    Segment& s = segments[index];
    t0 = Clock::now();
    s.mask = cv::Mat(h, w, CV_8UC1, cv::Scalar(0));
    uint8_t* m = s.mask.ptr<uint8_t>();
    s.x0 = w, s.y0 = h, s.x1 = 0, s.y1 = 0;
    for (int v : s.cpmc->nodes)
      for (int p : pixels_of[v]) {
        m[p] = 1;
        const int x = p % w, y = p / w;
        s.x0 = std::min(s.x0, x), s.y0 = std::min(s.y0, y);
        s.x1 = std::max(s.x1, x + 1), s.y1 = std::max(s.y1, y + 1);
      }
    s.rle = EncodeMask(m, w, h);
    HS_ASSIGN_OR_RETURN(const SegmentBox box,
                        FitBoxOnGrid(scene, layout, s.mask, cv::Rect(s.x0, s.y0, s.x1 - s.x0,
                                                                     s.y1 - s.y0), config));
    t.fitting_ms += MsSince(t0);

    t0 = Clock::now();
    const SegmentCut cut{s.cpmc->lambda, s.cpmc->energy, s.cpmc->cut};
    HS_ASSIGN_OR_RETURN(std::vector<float> features,
                        ComputeSegmentFeatures(scene.segment, s.mask, cut, box));
    holiscene::Proposal* p = out.add_proposals();
    for (int32_t r : s.rle.runs) p->add_mask_runs(r);
    p->set_x0(s.x0), p->set_y0(s.y0), p->set_x1(s.x1), p->set_y1(s.y1);
    if (box.has_cuboid) CuboidToProto(box.cuboid, p->mutable_cuboid());
    for (float f : features) p->add_features(f);
    p->set_seed(s.cpmc->seed);
    p->set_border(s.cpmc->subframe >= 0
                      ? fmt::format("subframe {:g}", cpmc_options.subframe_scales[s.cpmc->subframe])
                      : std::string(CpmcBorderName(s.cpmc->border)));
    p->set_lambda(s.cpmc->lambda);
    p->set_uniform(s.cpmc->uniform);
    p->set_area(static_cast<int32_t>(s.cpmc->area));
    if (options.prerank) p->set_prerank_score(static_cast<float>(prerank[index]));
    if (options.cheap_features) options.cheap_features->push_back(cheap[index]);
    s.mask.release();
    t.features_ms += MsSince(t0);
  }
  t.proposals += out.proposals_size();
  return out;
}

StatusOr<StageKey> ProposalsStageKey(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageDefinition def, ProposalsDefinition(context));
  return KeyOf(def);
}
StatusOr<StageKey> RankerStageKey(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageDefinition def, RankerDefinition(context));
  return KeyOf(def);
}
StatusOr<StageKey> CandidatesStageKey(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageDefinition def, CandidatesDefinition(context));
  return KeyOf(def);
}

namespace {

}  // namespace

std::vector<double> ProposalBestIoUs(const holiscene::FrameProposals& fp,
                                     const holiscene::FrameTruth& truth) {
  std::vector<Cuboid> gt;
  for (const auto* o : EvaluatedObjects(truth)) gt.push_back(CuboidFromProto(o->cuboid()));
  std::vector<double> best;
  for (const holiscene::Proposal& p : fp.proposals()) {
    double b = 0;
    if (p.has_cuboid())
      for (const Cuboid& g : gt) b = std::max(b, IoU3d(CuboidFromProto(p.cuboid()), g));
    best.push_back(b);
  }
  return best;
}

Status ReadProposalInputs(ArtifactStore& store, const StageKey& dataset, const StageKey& layout,
                          const StageKey& boundaries, const std::string& item,
                          ProposalInputs* out) {
  HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey(item), &out->frame));
  HS_RETURN_IF_ERROR(store.Get(layout.ItemKey(item), &out->layout));
  return store.Get(boundaries.ItemKey(item), &out->maps);
}

namespace {

// The pre-ranker this experiment's proposals use, learned first when it is this experiment's
// (its samples on an even subset of the training frames, then the model); nullopt without one.
StatusOr<std::optional<holiscene::PrerankModel>> EnsurePrerankModel(const StageContext& context) {
  const holiscene::ProposalsConfig& config = context.experiment->proposals();
  HS_ASSIGN_OR_RETURN(std::optional<StageKey> key, PrerankModelKey(context));
  if (!key) return std::optional<holiscene::PrerankModel>();
  ArtifactStore& store = *context.store;
  HS_ASSIGN_OR_RETURN(std::optional<StageRunSummary> hit, CacheHit(store, *key));
  if (!hit && !config.prerank_model_from().empty())
    return Status::FailedPrecondition(fmt::format(
        "proposals.prerank_model_from: the pre-ranker of {} ({}) is not in the store: run "
        "hs-extract proposals on that experiment first",
        config.prerank_model_from(), key->ToString()));
  if (!hit) {
    HS_ASSIGN_OR_RETURN(const StageDefinition samples_def, PrerankSamplesDefinition(context));
    const StageKey& dataset = samples_def.inputs[0];
    const StageKey& layout = samples_def.inputs[1];
    const StageKey& boundaries = samples_def.inputs[2];
    const StageKey& truth = samples_def.inputs[3];
    for (const StageKey& k : samples_def.inputs) HS_RETURN_IF_ERROR(RequireComplete(store, k));
    holiscene::Split split;
    HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey("@split"), &split));
    std::vector<std::string> train;
    const int n = split.train_size(), k = std::min(n, config.prerank_frames());
    for (int i = 0; i < k; ++i) train.push_back(split.train(static_cast<int>(static_cast<int64_t>(i) * n / k)));
    if (train.empty())
      return Status::FailedPrecondition(
          "proposals.prerank_frames: the dataset's @split has no training frames to learn the "
          "pre-ranker from (set proposals.prerank_model_from, or prerank_frames: 0)");
    holiscene::FeatureNames names;
    for (const std::string& name : PrerankFeatureNames()) names.add_names(name);
    const holiscene::ExperimentConfig& experiment = *context.experiment;
    HS_RETURN_IF_ERROR(RunPerFrameStage(
        store, samples_def, train,
        [&](const std::string& item) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
          ProposalInputs in;
          HS_RETURN_IF_ERROR(ReadProposalInputs(store, dataset, layout, boundaries, item, &in));
          holiscene::FrameTruth ft;
          HS_RETURN_IF_ERROR(store.Get(truth.ItemKey(item), &ft));
          std::vector<std::vector<float>> cheap;
          ProposalOptions all;
          all.keep_all = true;
          all.cheap_features = &cheap;
          HS_ASSIGN_OR_RETURN(holiscene::FrameProposals fp,
                              ComputeFrameProposals(in.frame, in.layout, in.maps, experiment,
                                                    nullptr, all));
          auto out = std::make_unique<holiscene::PrerankSamples>();
          out->set_num_features(static_cast<int>(PrerankFeatureNames().size()));
          const std::vector<double> best = ProposalBestIoUs(fp, ft);
          for (size_t i = 0; i < best.size(); ++i) {
            for (float v : cheap[i]) out->add_features(v);
            out->add_targets(static_cast<float>(best[i]));
          }
          return std::unique_ptr<google::protobuf::Message>(std::move(out));
        },
        context.runner, {{"@features", &names}}).status());
    HS_RETURN_IF_ERROR(RequireWholeStore(context.runner, "prerank-model",
                                         "hs-extract proposals --learn-only"));
    const StageKey samples_key = KeyOf(samples_def);
    std::vector<float> x, y;
    std::vector<size_t> frame_start;
    for (const std::string& item : train) {
      holiscene::PrerankSamples samples;
      HS_RETURN_IF_ERROR(store.Get(samples_key.ItemKey(item), &samples));
      if (samples.num_features() != static_cast<int>(PrerankFeatureNames().size()))
        return Status::Corruption(fmt::format("{}: {} features, the code has {}",
                                              samples_key.ItemKey(item), samples.num_features(),
                                              PrerankFeatureNames().size()));
      frame_start.push_back(y.size());
      x.insert(x.end(), samples.features().begin(), samples.features().end());
      y.insert(y.end(), samples.targets().begin(), samples.targets().end());
    }
    frame_start.push_back(y.size());
    HS_ASSIGN_OR_RETURN(holiscene::PrerankModel model,
                        FitPrerankModel(x, y, static_cast<int>(train.size()), config.prerank_l2()));
    // What the cap keeps of the good segments, frame by frame.
    const size_t f = PrerankFeatureNames().size();
    int64_t good = 0, kept = 0;
    for (size_t i = 0; i + 1 < frame_start.size(); ++i) {
      std::vector<std::pair<double, size_t>> order;
      for (size_t r = frame_start[i]; r < frame_start[i + 1]; ++r)
        order.emplace_back(-PrerankScore(model, std::span<const float>(&x[r * f], f)), r);
      std::stable_sort(order.begin(), order.end(),
                       [](const auto& a, const auto& b) { return a.first < b.first; });
      for (size_t k = 0; k < order.size(); ++k)
        if (y[order[k].second] > 0.5) {
          ++good;
          kept += config.max_proposals() == 0 || static_cast<int>(k) < config.max_proposals();
        }
    }
    model.set_kept_good(good ? static_cast<double>(kept) / good : 0);
    spdlog::info("prerank-model: {} segments of {} training frames; correlation {:.3f}; the cap "
                 "of {} keeps {:.3f} of the segments with 3D IoU > 0.5",
                 model.train_rows(), model.train_frames(), model.correlation(),
                 config.max_proposals(), model.kept_good());
    HS_ASSIGN_OR_RETURN(const StageDefinition model_def, PrerankModelDefinition(context));
    HS_RETURN_IF_ERROR(RunPerFrameStage(store, model_def, {}, nullptr, context.runner,
                                        {{"@model", &model}}).status());
  }
  holiscene::PrerankModel model;
  HS_RETURN_IF_ERROR(store.Get(key->ItemKey("@model"), &model));
  if (model.mean_size() != static_cast<int>(PrerankFeatureNames().size()) ||
      model.scale_size() != model.mean_size() || model.weights_size() != 2 * model.mean_size())
    return Status::Corruption(fmt::format("{}: a pre-ranker of {} features, the code has {}",
                                          key->ItemKey("@model"), model.mean_size(),
                                          PrerankFeatureNames().size()));
  return std::optional<holiscene::PrerankModel>(std::move(model));
}

}  // namespace

StatusOr<StageKey> PrerankSamplesStageKey(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageDefinition def, PrerankSamplesDefinition(context));
  return KeyOf(def);
}
StatusOr<std::optional<StageKey>> PrerankModelStageKey(const StageContext& context) {
  return PrerankModelKey(context);
}

StatusOr<StageRunSummary> RunProposalsStage(const StageContext& context) {
  ArtifactStore& store = *context.store;
  HS_ASSIGN_OR_RETURN(const StageDefinition def, ProposalsDefinition(context));
  const StageKey& dataset = def.inputs[0];
  const StageKey& layout = def.inputs[1];
  const StageKey& boundaries = def.inputs[2];
  HS_RETURN_IF_ERROR(CpmcOptionsFrom(context.experiment->proposals()).status());
  HS_ASSIGN_OR_RETURN(std::optional<StageRunSummary> hit, CacheHit(store, KeyOf(def)));
  if (hit) return *hit;
  HS_ASSIGN_OR_RETURN(const std::optional<holiscene::PrerankModel> prerank,
                      EnsurePrerankModel(context));
  if (context.learn_only) {
    HS_ASSIGN_OR_RETURN(std::optional<StageKey> prerank_key, PrerankModelKey(context));
    return LearnedModelSummary(store, prerank_key ? *prerank_key : KeyOf(def));
  }
  ProposalOptions proposal_options;
  if (prerank) proposal_options.prerank = &*prerank;
  for (const StageKey& key : def.inputs) HS_RETURN_IF_ERROR(RequireComplete(store, key));
  HS_ASSIGN_OR_RETURN(std::vector<std::string> items, ListStageItems(store, dataset));
  holiscene::FeatureNames names;
  for (const std::string& n : SegmentFeatureNames()) names.add_names(n);
  const holiscene::ExperimentConfig& experiment = *context.experiment;
  std::mutex mutex;
  ProposalTimings total;
  int64_t frames = 0;
  HS_ASSIGN_OR_RETURN(StageRunSummary summary, RunPerFrameStage(
      store, def, items,
      [&](const std::string& item) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
        ProposalInputs in;
        HS_RETURN_IF_ERROR(ReadProposalInputs(store, dataset, layout, boundaries, item, &in));
        ProposalTimings t;
        HS_ASSIGN_OR_RETURN(holiscene::FrameProposals proposals,
                            ComputeFrameProposals(in.frame, in.layout, in.maps, experiment, &t,
                                                  proposal_options));
        {
          std::lock_guard<std::mutex> lock(mutex);
          ++frames;
          total.prepare_ms += t.prepare_ms;
          total.superpixels_ms += t.superpixels_ms;
          total.models_ms += t.models_ms;
          total.graph_ms += t.graph_ms;
          total.max_flow_ms += t.max_flow_ms;
          total.select_ms += t.select_ms;
          total.fitting_ms += t.fitting_ms;
          total.features_ms += t.features_ms;
          total.segments += t.segments;
          total.proposals += t.proposals;
        }
        return std::unique_ptr<google::protobuf::Message>(
            std::make_unique<holiscene::FrameProposals>(std::move(proposals)));
      },
      context.runner, {{"@features", &names}}));
  if (frames > 0) {
    const double n = static_cast<double>(frames);
    spdlog::info(
        "proposals: per frame {:.0f} segments, {:.0f} kept; ms {:.0f}: prepare {:.1f}, superpixels "
        "{:.1f}, k-means and unaries {:.1f}, graph {:.1f}, max-flow {:.1f}, selection {:.1f}, "
        "cuboids {:.1f}, features {:.1f}",
        total.segments / n, total.proposals / n,
        (total.prepare_ms + total.superpixels_ms + total.models_ms + total.graph_ms +
         total.max_flow_ms + total.select_ms + total.fitting_ms + total.features_ms) / n,
        total.prepare_ms / n, total.superpixels_ms / n,
        total.models_ms / n, total.graph_ms / n, total.max_flow_ms / n, total.select_ms / n,
        total.fitting_ms / n, total.features_ms / n);
  }
  return summary;
}

namespace {

// One training row: a proposal's features and its best 3D IoU with its frame's truth.
struct RankerRows {
  std::vector<double> features;  // row-major
  std::vector<double> targets;
  std::vector<int> frame;        // index of the row's frame (the cross-validation's groups)
  int num_features = 0;
  int frames = 0;
};

StatusOr<RankerRows> CollectRankerRows(ArtifactStore& store, const StageKey& proposals,
                                       const StageKey& truth,
                                       const std::vector<std::string>& frames) {
  RankerRows rows;
  rows.num_features = static_cast<int>(SegmentFeatureNames().size());
  for (const std::string& item : frames) {
    holiscene::FrameProposals fp;
    HS_RETURN_IF_ERROR(store.Get(proposals.ItemKey(item), &fp));
    holiscene::FrameTruth ft;
    HS_RETURN_IF_ERROR(store.Get(truth.ItemKey(item), &ft));
    const std::vector<double> best = ProposalBestIoUs(fp, ft);
    ++rows.frames;
    for (int i = 0; i < fp.proposals_size(); ++i) {
      const holiscene::Proposal& p = fp.proposals(i);
      if (p.features_size() != rows.num_features)
        return Status::Corruption(fmt::format(
            "{}: proposal {} has {} features, the code has {}: rerun hs-extract proposals",
            proposals.ItemKey(item), i, p.features_size(), rows.num_features));
      rows.features.insert(rows.features.end(), p.features().begin(), p.features().end());
      rows.targets.push_back(best[i]);
      rows.frame.push_back(rows.frames - 1);
    }
  }
  return rows;
}

// An even subset of `n` rows of at most `k`.
std::vector<size_t> EvenSubset(size_t n, size_t k) {
  std::vector<size_t> out;
  if (n <= k) {
    for (size_t i = 0; i < n; ++i) out.push_back(i);
    return out;
  }
  for (size_t i = 0; i < k; ++i) out.push_back(i * n / k);
  return out;
}

void TakeRows(const RankerRows& rows, const std::vector<size_t>& subset, std::vector<double>* x,
              std::vector<double>* y, std::vector<int>* groups = nullptr) {
  x->clear();
  y->clear();
  if (groups) groups->clear();
  for (size_t r : subset) {
    if (groups) groups->push_back(rows.frame[r]);
    x->insert(x->end(), rows.features.begin() + r * rows.num_features,
              rows.features.begin() + (r + 1) * rows.num_features);
    y->push_back(rows.targets[r]);
  }
}

}  // namespace

std::string RankerFoldItem(int fold) { return fmt::format("@fold-{}", fold); }

StatusOr<StageRunSummary> RunRankerStage(const StageContext& context) {
  ArtifactStore& store = *context.store;
  const holiscene::RankerConfig& config = context.experiment->ranker();
  HS_ASSIGN_OR_RETURN(const StageDefinition def, RankerDefinition(context));
  const StageKey& proposals = def.inputs[0];
  const StageKey& truth = def.inputs[1];
  HS_ASSIGN_OR_RETURN(std::optional<StageRunSummary> hit, CacheHit(store, KeyOf(def)));
  if (hit) return *hit;
  HS_RETURN_IF_ERROR(RequireComplete(store, proposals));
  if (!config.model_from().empty() && !RequireComplete(store, truth).ok())
    return Status::FailedPrecondition(fmt::format(
        "ranker.model_from: the ranker of {} ({}) is not in the store: run hs-train-ranker on "
        "that experiment first", config.model_from(), truth.ToString()));
  HS_RETURN_IF_ERROR(RequireComplete(store, truth));
  if (!config.model_from().empty()) {
    // inputs[1] is the other experiment's ranker: its model, as it is.
    holiscene::RankerModel model;
    HS_RETURN_IF_ERROR(store.Get(truth.ItemKey("@model"), &model));
    spdlog::info("ranker: the model of {} (from {})", truth.ToString(), config.model_from());
    return RunPerFrameStage(store, def, {}, nullptr, context.runner, {{"@model", &model}});
  }
  HS_ASSIGN_OR_RETURN(StageKey dataset,
                      DatasetStageKey(*context.experiment, context.experiment_dir));
  holiscene::Split split;
  HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey("@split"), &split));
  std::vector<std::string> train(split.train().begin(), split.train().end());
  if (train.empty())
    return Status::FailedPrecondition(
        "ranker: the dataset's @split has no training frames to learn the ranker from");
  HS_ASSIGN_OR_RETURN(RankerRows rows, CollectRankerRows(store, proposals, truth, train));
  if (rows.targets.size() < 10)
    return Status::FailedPrecondition(fmt::format(
        "ranker: {} training proposals in {} frames; need at least 10", rows.targets.size(),
        rows.frames));

  std::vector<double> c_values(config.c_values().begin(), config.c_values().end());
  std::vector<double> gamma_values(config.gamma_values().begin(), config.gamma_values().end());
  if (c_values.empty()) c_values = {0.5, 2, 8};
  if (gamma_values.empty()) gamma_values = {0.03, 0.1, 0.3};
  SvmOptions options;
  options.type = SvmType::kEpsilonSvr;
  options.epsilon = config.epsilon();
  options.seed = context.experiment->seed();
  const size_t n = rows.targets.size();
  const std::vector<size_t> train_rows = EvenSubset(n, config.max_samples());
  // The cross-validation rows: an even subset of the training rows.
  std::vector<size_t> cv_rows;
  for (size_t i : EvenSubset(train_rows.size(), config.cv_samples())) cv_rows.push_back(train_rows[i]);
  std::vector<double> x, y;
  std::vector<int> groups;
  TakeRows(rows, cv_rows, &x, &y, &groups);
  spdlog::info("ranker: {} proposals in {} training frames; cross-validating {} x {} cells on {} "
               "rows, {} folds by frame",
               n, rows.frames, c_values.size(), gamma_values.size(), cv_rows.size(),
               config.cv_folds());
  HS_ASSIGN_OR_RETURN(SvmGridSearchResult grid,
                      GridSearchSvm(x, rows.num_features, y, options, c_values, gamma_values,
                                    config.cv_folds(), groups));
  const SvmGridCell& best = grid.best();
  options.c = best.c;
  options.gamma = best.gamma;
  TakeRows(rows, train_rows, &x, &y);
  spdlog::info("ranker: C {} gamma {} (cross-validated correlation {:.3f}); training on {} rows",
               best.c, best.gamma, best.correlation, train_rows.size());
  HS_ASSIGN_OR_RETURN(holiscene::SvmModel svm, TrainSvm(x, rows.num_features, y, options));

  holiscene::RankerModel model;
  *model.mutable_svm() = std::move(svm);
  for (const std::string& name : SegmentFeatureNames()) model.add_feature_names(name);
  model.set_train_samples(static_cast<int>(train_rows.size()));
  model.set_train_frames(rows.frames);
  model.set_c(best.c);
  model.set_gamma(best.gamma);
  model.set_cv_correlation(best.correlation);
  model.set_cv_mse(best.mean_squared_error);
  model.set_cv_samples(static_cast<int>(cv_rows.size()));
  model.set_cv_folds(config.cv_folds());
  for (const SvmGridCell& cell : grid.cells) {
    holiscene::RankerCvCell* c = model.add_cv_grid();
    c->set_c(cell.c);
    c->set_gamma(cell.gamma);
    c->set_correlation(cell.correlation);
    c->set_mse(cell.mean_squared_error);
  }
  double mean = 0;
  for (double v : y) mean += v;
  model.set_mean_target(y.empty() ? 0 : mean / y.size());

  // The out-of-fold models, each trained as the whole split's (its C and gamma, an even subset
  // of at most max_samples rows) on the training frames outside one fold.
  const int folds = std::min<int>(config.folds(), static_cast<int>(train.size()));
  const holiscene::FoldAssignment assignment =
      AssignFrameFolds(train, folds, context.experiment->seed(), "ranker-folds");
  std::vector<holiscene::RankerModel> fold_models(folds);
  std::vector<std::string> fold_items;
  for (int fold = 0; fold < folds; ++fold) {
    std::vector<size_t> outside, subset;
    for (size_t r = 0; r < n; ++r)
      if (assignment.fold_of_frame().at(train[rows.frame[r]]) != fold) outside.push_back(r);
    for (size_t i : EvenSubset(outside.size(), config.max_samples())) subset.push_back(outside[i]);
    TakeRows(rows, subset, &x, &y);
    HS_ASSIGN_OR_RETURN(*fold_models[fold].mutable_svm(),
                        TrainSvm(x, rows.num_features, y, options));
    fold_models[fold].set_c(best.c);
    fold_models[fold].set_gamma(best.gamma);
    fold_models[fold].set_train_samples(static_cast<int>(subset.size()));
    fold_models[fold].set_train_frames(static_cast<int>(std::count_if(
        train.begin(), train.end(),
        [&](const std::string& f) { return assignment.fold_of_frame().at(f) != fold; })));
    fold_items.push_back(RankerFoldItem(fold));
  }
  spdlog::info("ranker: {} out-of-fold models", folds);
  std::vector<StageLevelItem> items = {{"@model", &model}, {"@folds", &assignment}};
  for (int fold = 0; fold < folds; ++fold) items.push_back({fold_items[fold], &fold_models[fold]});
  return RunPerFrameStage(store, def, {}, nullptr, context.runner, items);
}

StatusOr<NmsOptions> CandidatesNmsOptions(const holiscene::CandidatesConfig& config) {
  NmsOptions nms;
  if (config.overlap() == "region") nms.overlap = NmsOverlap::kRegionIoU;
  else if (config.overlap() == "iou3d") nms.overlap = NmsOverlap::kCuboidIoU3d;
  else
    return Status::InvalidArgument(fmt::format(
        "candidates.overlap: \"{}\" is neither \"region\" nor \"iou3d\"", config.overlap()));
  nms.threshold = config.nms_overlap();
  nms.max_keep = config.max_candidates();
  HS_RETURN_IF_ERROR(nms.Check().WithContext("candidates"));
  return nms;
}

StatusOr<StageRunSummary> RunCandidatesStage(const StageContext& context) {
  ArtifactStore& store = *context.store;
  const holiscene::CandidatesConfig& config = context.experiment->candidates();
  HS_ASSIGN_OR_RETURN(const StageDefinition def, CandidatesDefinition(context));
  const StageKey& proposals = def.inputs[0];
  const StageKey& ranker = def.inputs[1];
  HS_ASSIGN_OR_RETURN(const NmsOptions nms, CandidatesNmsOptions(config));
  HS_ASSIGN_OR_RETURN(std::optional<StageRunSummary> hit, CacheHit(store, KeyOf(def)));
  if (hit) return *hit;
  HS_RETURN_IF_ERROR(RequireComplete(store, proposals));
  HS_RETURN_IF_ERROR(RequireComplete(store, ranker));
  holiscene::RankerModel model;
  HS_RETURN_IF_ERROR(store.Get(ranker.ItemKey("@model"), &model));
  HS_ASSIGN_OR_RETURN(SvmPredictor whole, SvmPredictor::Create(model.svm()));
  // The out-of-fold models (none when the ranker is another experiment's: every frame here is
  // then scored by its whole split's model).
  holiscene::FoldAssignment folds;
  if (const Status s = store.Get(ranker.ItemKey("@folds"), &folds); !s.ok() && !s.IsNotFound())
    return s;
  std::vector<SvmPredictor> fold_predictors;
  for (int fold = 0; fold < folds.folds(); ++fold) {
    holiscene::RankerModel m;
    HS_RETURN_IF_ERROR(store.Get(ranker.ItemKey(RankerFoldItem(fold)), &m));
    HS_ASSIGN_OR_RETURN(SvmPredictor p, SvmPredictor::Create(m.svm()));
    if (p.num_features() != whole.num_features())
      return Status::Corruption(fmt::format("{}: {} features, \"@model\" takes {}",
                                            ranker.ItemKey(RankerFoldItem(fold)),
                                            p.num_features(), whole.num_features()));
    fold_predictors.push_back(std::move(p));
  }
  for (const auto& [frame, fold] : folds.fold_of_frame())
    if (fold < 0 || fold >= folds.folds())
      return Status::Corruption(fmt::format("{}: frame {} in fold {} of {}",
                                            ranker.ItemKey("@folds"), frame, fold, folds.folds()));
  HS_ASSIGN_OR_RETURN(std::vector<std::string> items, ListStageItems(store, proposals));
  return RunPerFrameStage(
      store, def, items,
      [&](const std::string& item) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
        holiscene::FrameProposals fp;
        HS_RETURN_IF_ERROR(store.Get(proposals.ItemKey(item), &fp));
        const auto in_fold = folds.fold_of_frame().find(item);
        const SvmPredictor& predictor =
            in_fold == folds.fold_of_frame().end() ? whole : fold_predictors[in_fold->second];
        std::vector<int> index;
        std::vector<double> scores;
        std::vector<RunLengthMask> masks;
        std::vector<Cuboid> cuboids;
        for (int i = 0; i < fp.proposals_size(); ++i) {
          const holiscene::Proposal& p = fp.proposals(i);
          if (!p.has_cuboid()) continue;
          if (p.features_size() != predictor.num_features())
            return Status::Corruption(fmt::format(
                "{}: proposal {} has {} features, the ranker takes {}: rerun the proposals and "
                "the ranker", proposals.ItemKey(item), i, p.features_size(),
                predictor.num_features()));
          std::vector<double> row(p.features().begin(), p.features().end());
          const double score = predictor.Predict(row);
          index.push_back(i);
          scores.push_back(score);
          masks.push_back(ProposalMask(fp, p));
          cuboids.push_back(CuboidFromProto(p.cuboid()));
        }
        auto out = std::make_unique<holiscene::FrameCandidates>();
        out->set_frame_id(item);
        std::vector<int> order(index.size());
        for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
        std::stable_sort(order.begin(), order.end(),
                         [&](int a, int b) { return scores[a] > scores[b]; });
        for (int o : order) {
          out->add_ranked(index[o]);
          out->add_scores(static_cast<float>(scores[o]));
        }
        HS_ASSIGN_OR_RETURN(std::vector<int> kept,
                            NonMaximumSuppression(scores, NmsCandidates{masks, {}, cuboids}, nms));
        for (int k : kept) out->add_kept(index[k]);
        return std::unique_ptr<google::protobuf::Message>(std::move(out));
      },
      context.runner);
}

}  // namespace hs
