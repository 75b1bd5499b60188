#include "lib/pipeline/show.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <set>

#include <Eigen/Dense>
#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "lib/geometry/cuboid.h"
#include "lib/geometry/iou3d.h"
#include "lib/pipeline/boundary_stage.h"
#include "lib/pipeline/crf_stage.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/frame_data.h"
#include "lib/pipeline/gt_cuboids_stage.h"
#include "lib/pipeline/layout_stage.h"
#include "lib/pipeline/proposal_stage.h"
#include "lib/segment/nms.h"

namespace hs {
namespace {

// The 12 edges of Cuboid::Corners(): bottom ring, top ring, verticals.
constexpr int kEdges[12][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6},
                               {6, 7}, {7, 4}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};

// A cuboid's edges projected into the image (clipped at a near plane so boxes around the
// camera still draw), and where its name goes: the projected centre of its top face.
struct ProjectedBox {
  std::vector<std::pair<cv::Point2d, cv::Point2d>> edges;
  std::optional<cv::Point2d> top;
};

ProjectedBox Project(const Cuboid& cuboid, const Eigen::Matrix3d& camera_from_room,
                     const Intrinsics& k) {
  const auto corners = cuboid.Corners();
  std::array<Eigen::Vector3d, 8> cam;
  for (int i = 0; i < 8; ++i) cam[i] = camera_from_room * corners[i];
  auto project = [&](const Eigen::Vector3d& p) {
    return cv::Point2d(k.fx * p.x() / p.z() + k.cx, k.fy * p.y() / p.z() + k.cy);
  };
  constexpr double kNear = 0.05;  // metres
  ProjectedBox out;
  for (const auto& e : kEdges) {
    Eigen::Vector3d a = cam[e[0]], b = cam[e[1]];
    if (a.z() < kNear && b.z() < kNear) continue;
    if (a.z() < kNear) a = a + (b - a) * ((kNear - a.z()) / (b.z() - a.z()));
    if (b.z() < kNear) b = b + (a - b) * ((kNear - b.z()) / (a.z() - b.z()));
    out.edges.emplace_back(project(a), project(b));
  }
  const Eigen::Vector3d top =
      camera_from_room * (cuboid.centre + Eigen::Vector3d(0, 0, cuboid.size.z() / 2));
  if (top.z() > kNear) out.top = project(top);
  return out;
}

// A name in `color` with a black outline, at `at`.
void DrawName(cv::Mat& image, const std::string& name, const cv::Point2d& at,
              const cv::Scalar& color, double scale = 0.5) {
  cv::putText(image, name, at + cv::Point2d(1, 1), cv::FONT_HERSHEY_SIMPLEX, scale,
              cv::Scalar(0, 0, 0), 2, cv::LINE_AA);
  cv::putText(image, name, at, cv::FONT_HERSHEY_SIMPLEX, scale, color, 1, cv::LINE_AA);
}

void DrawWireframe(cv::Mat& image, const Cuboid& cuboid, const Eigen::Matrix3d& camera_from_room,
                   const Intrinsics& k, const cv::Scalar& color, const std::string& name) {
  const ProjectedBox box = Project(cuboid, camera_from_room, k);
  for (const auto& [a, b] : box.edges) cv::line(image, a, b, color, 2, cv::LINE_AA);
  if (box.top) DrawName(image, name, *box.top, color);
}

// A dashed line: dashes of kDash pixels every kPeriod pixels, clipped to the image first
// (an edge of a box beside the camera projects far outside it).
void DrawDashedLine(cv::Mat& image, const cv::Point2d& a, const cv::Point2d& b,
                    const cv::Scalar& color, int thickness) {
  constexpr double kDash = 7, kPeriod = 12;  // pixels
  if (!std::isfinite(a.x) || !std::isfinite(a.y) || !std::isfinite(b.x) || !std::isfinite(b.y))
    return;
  constexpr double kFar = 1e9;  // pixels: beyond any image, within int64
  auto bounded = [&](const cv::Point2d& p) {
    return cv::Point2l(static_cast<int64_t>(std::clamp(p.x, -kFar, kFar)),
                       static_cast<int64_t>(std::clamp(p.y, -kFar, kFar)));
  };
  cv::Point2l ia = bounded(a), ib = bounded(b);
  if (!cv::clipLine(cv::Size2l(image.cols, image.rows), ia, ib)) return;
  const cv::Point2d from(static_cast<double>(ia.x), static_cast<double>(ia.y));
  const cv::Point2d d = cv::Point2d(static_cast<double>(ib.x), static_cast<double>(ib.y)) - from;
  const double length = std::hypot(d.x, d.y);
  if (length < 1e-9) return;
  const cv::Point2d u = d / length;
  for (double t = 0; t < length; t += kPeriod)
    cv::line(image, from + u * t, from + u * std::min(length, t + kDash), color, thickness,
             cv::LINE_AA);
}

}  // namespace

cv::Scalar ClassColor(int class_id) {
  if (class_id <= 0) return cv::Scalar(160, 160, 160);
  // Golden-angle hues: neighbouring ids get distant colours.
  const double hue = std::fmod(class_id * 137.508, 360.0);
  cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(hue / 2, 220, 255)), bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  const cv::Vec3b c = bgr.at<cv::Vec3b>(0, 0);
  return cv::Scalar(c[0], c[1], c[2]);
}

namespace {

// The dataset's frame `frame_id`, or NotFound saying so.
Status GetFrame(ArtifactStore& store, const StageKey& dataset, const std::string& frame_id,
                holiscene::Frame* frame) {
  const Status got = store.Get(dataset.ItemKey(frame_id), frame);
  if (got.IsNotFound())
    return Status::NotFound(fmt::format("frame '{}' is not in the dataset stage {} (hs-import first?)",
                                        frame_id, dataset.ToString()));
  return got;
}

}  // namespace

StatusOr<cv::Mat> RenderFrameView(const StageContext& context, const std::string& frame_id) {
  ArtifactStore& store = *context.store;
  HS_ASSIGN_OR_RETURN(StageKey dataset, DatasetStageKey(*context.experiment, context.experiment_dir));
  holiscene::Frame frame;
  HS_RETURN_IF_ERROR(GetFrame(store, dataset, frame_id, &frame));
  HS_ASSIGN_OR_RETURN(cv::Mat rgb, RgbOf(frame));
  cv::Mat left;
  cv::cvtColor(rgb, left, cv::COLOR_RGB2BGR);
  const Intrinsics k = IntrinsicsOf(frame);

  // Depth as a colour map (0.5-8 m), holes black.
  HS_ASSIGN_OR_RETURN(DepthImage depth, DepthOf(frame));
  cv::Mat depth8(depth.height, depth.width, CV_8UC1);
  for (int v = 0; v < depth.height; ++v)
    for (int u = 0; u < depth.width; ++u) {
      const float z = depth.At(u, v);
      depth8.at<uint8_t>(v, u) =
          IsValidDepth(z) ? static_cast<uint8_t>(std::clamp((z - 0.5f) / 7.5f, 0.0f, 1.0f) * 254 + 1) : 0;
    }
  cv::Mat right;
  cv::applyColorMap(depth8, right, cv::COLORMAP_TURBO);
  right.setTo(cv::Scalar(0, 0, 0), depth8 == 0);

  // Top view canvas, same height as the images.
  const int side = left.rows;
  cv::Mat top(side, side, CV_8UC3, cv::Scalar(30, 30, 30));

  auto layout_key = LayoutStageKey(context);
  holiscene::RoomLayout layout;
  bool have_layout = false;
  if (layout_key.ok() && store.Get(layout_key->ItemKey(frame_id), &layout).ok()) have_layout = true;
  std::vector<holiscene::GroundTruthObject> objects;
  if (have_layout && !context.experiment->gt_cuboids().class_map().empty()) {
    auto gt_key = GtCuboidsStageKey(context);
    holiscene::FrameTruth truth;
    if (gt_key.ok() && store.Get(gt_key->ItemKey(frame_id), &truth).ok())
      objects.assign(truth.objects().begin(), truth.objects().end());
  }

  if (have_layout) {
    const Eigen::Matrix3d room_from_camera = ToMatrix(layout.room_from_camera());
    const Eigen::Matrix3d camera_from_room = room_from_camera.transpose();
    for (const auto& o : objects) {
      if (!o.has_cuboid()) continue;
      const std::string name = o.ignored() ? o.class_name() + " (ignored)" : o.class_name();
      DrawWireframe(left, CuboidFromProto(o.cuboid()), camera_from_room, k,
                    o.ignored() ? cv::Scalar(128, 128, 128) : ClassColor(o.class_id()), name);
    }
    // Top view: the points' footprint, walls, boxes, camera, at a scale fitting 8 m x 8 m.
    const double scale = side / 8.0;  // pixels per metre
    auto to_top = [&](double x, double y) {
      return cv::Point2d(side / 2.0 + x * scale, side - 20 - y * scale);
    };
    for (int v = 0; v < depth.height; v += 4)
      for (int u = 0; u < depth.width; u += 4) {
        const float z = depth.At(u, v);
        if (!IsValidDepth(z)) continue;
        const Eigen::Vector3d p = room_from_camera * BackProjectPixel(k, u, v, z);
        const cv::Point2d q = to_top(p.x(), p.y());
        if (q.x < 0 || q.y < 0 || q.x >= side || q.y >= side) continue;
        const double h = p.z() - layout.floor_height();
        top.at<cv::Vec3b>(static_cast<int>(q.y), static_cast<int>(q.x)) =
            h < 0.1 ? cv::Vec3b(70, 70, 70) : cv::Vec3b(110, 110, 110);
      }
    for (const auto& w : layout.walls()) {
      // n . p = d: the line through d * n along the wall's direction.
      const Eigen::Vector2d n(w.normal().x(), w.normal().y());
      const Eigen::Vector2d p0 = n * w.offset(), dir(-n.y(), n.x());
      cv::line(top, to_top((p0 - 10 * dir).x(), (p0 - 10 * dir).y()),
               to_top((p0 + 10 * dir).x(), (p0 + 10 * dir).y()), cv::Scalar(200, 200, 80), 2,
               cv::LINE_AA);
    }
    for (const auto& o : objects) {
      if (!o.has_cuboid()) continue;
      const auto footprint = CuboidFromProto(o.cuboid()).Footprint();
      std::vector<cv::Point> poly;
      for (const auto& c : footprint) poly.push_back(to_top(c.x(), c.y()));
      const cv::Scalar color = o.ignored() ? cv::Scalar(128, 128, 128) : ClassColor(o.class_id());
      cv::polylines(top, poly, true, color, 2, cv::LINE_AA);
      cv::putText(top, o.class_name(), poly[0], cv::FONT_HERSHEY_SIMPLEX, 0.4, color, 1, cv::LINE_AA);
    }
    // Camera and the edges of its field of view.
    const cv::Point2d cam = to_top(0, 0);
    for (double u : {0.0, static_cast<double>(k.width - 1)}) {
      const Eigen::Vector3d ray = room_from_camera * BackProjectPixel(k, u, k.cy, 1.0);
      Eigen::Vector2d d(ray.x(), ray.y());
      if (d.norm() < 1e-6) continue;
      d = d.normalized() * 1.5;
      cv::line(top, cam, to_top(d.x(), d.y()), cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    }
    cv::circle(top, cam, 5, cv::Scalar(255, 255, 255), cv::FILLED);
    cv::putText(top, fmt::format("top view, 1 m = {:.0f} px; floor {:.2f} m below camera", scale,
                                 -layout.floor_height()),
                {8, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  } else {
    cv::putText(top, "no layout yet (hs-extract layout)", {8, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5,
                cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  }
  cv::putText(left, fmt::format("{} ({})", frame_id, frame.scene_type().empty() ? frame.source() : frame.scene_type()),
              {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(255, 255, 255), 2, cv::LINE_AA);
  cv::Mat out;
  cv::hconcat(std::vector<cv::Mat>{left, right, top}, out);
  return out;
}

StatusOr<cv::Mat> RenderBoundaryView(const StageContext& context, const std::string& frame_id) {
  ArtifactStore& store = *context.store;
  HS_ASSIGN_OR_RETURN(StageKey dataset, DatasetStageKey(*context.experiment, context.experiment_dir));
  HS_ASSIGN_OR_RETURN(StageKey maps_key, BoundariesStageKey(context));
  holiscene::Frame frame;
  HS_RETURN_IF_ERROR(GetFrame(store, dataset, frame_id, &frame));
  holiscene::BoundaryMaps stored;
  const Status got = store.Get(maps_key.ItemKey(frame_id), &stored);
  if (got.IsNotFound())
    return Status::NotFound(fmt::format(
        "frame '{}' has no boundary maps in {} (hs-extract boundaries first?)", frame_id,
        maps_key.ToString()));
  HS_RETURN_IF_ERROR(got);
  HS_ASSIGN_OR_RETURN(DecodedBoundaryMaps maps, DecodeBoundaryMaps(stored, frame_id));
  HS_ASSIGN_OR_RETURN(cv::Mat rgb, RgbOf(frame));
  cv::Mat small;
  cv::resize(rgb, small, maps.rgb.size(), 0, 0, cv::INTER_AREA);
  cv::cvtColor(small, small, cv::COLOR_RGB2BGR);
  std::vector<cv::Mat> panels = {small};
  const std::pair<const cv::Mat*, const char*> named[] = {
      {&maps.rgb, "gPb_rgb"}, {&maps.depth, "gPb_depth"}, {&maps.rgbd, "gPb_rgbd"}};
  for (const auto& [map, name] : named) {
    cv::Mat grey, panel;
    map->convertTo(grey, CV_8UC1, 255.0);
    cv::cvtColor(grey, panel, cv::COLOR_GRAY2BGR);
    cv::putText(panel, name, {6, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {0, 200, 255}, 1,
                cv::LINE_AA);
    panels.push_back(panel);
  }
  cv::putText(panels[0], frame_id, {6, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {255, 255, 255}, 1,
              cv::LINE_AA);
  cv::Mat out;
  cv::hconcat(panels, out);
  return out;
}

StatusOr<cv::Mat> RenderCandidateView(const StageContext& context, const std::string& frame_id,
                                      int k) {
  if (k < 1) return Status::InvalidArgument(fmt::format("--candidates: {} is below 1", k));
  ArtifactStore& store = *context.store;
  HS_ASSIGN_OR_RETURN(StageKey dataset, DatasetStageKey(*context.experiment, context.experiment_dir));
  HS_ASSIGN_OR_RETURN(StageKey layout_key, LayoutStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey proposals_key, ProposalsStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey candidates_key, CandidatesStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey truth_key, GtCuboidsStageKey(context));
  holiscene::Frame frame;
  HS_RETURN_IF_ERROR(GetFrame(store, dataset, frame_id, &frame));
  holiscene::FrameCandidates candidates;
  const Status got = store.Get(candidates_key.ItemKey(frame_id), &candidates);
  if (got.IsNotFound())
    return Status::NotFound(fmt::format(
        "frame '{}' has no candidates in {} (hs-extract candidates first?)", frame_id,
        candidates_key.ToString()));
  HS_RETURN_IF_ERROR(got);
  holiscene::FrameProposals proposals;
  HS_RETURN_IF_ERROR(store.Get(proposals_key.ItemKey(frame_id), &proposals));
  holiscene::RoomLayout layout;
  HS_RETURN_IF_ERROR(store.Get(layout_key.ItemKey(frame_id), &layout));
  holiscene::FrameTruth truth;
  std::vector<Cuboid> truth_boxes;
  if (store.Get(truth_key.ItemKey(frame_id), &truth).ok())
    for (const auto* o : EvaluatedObjects(truth)) truth_boxes.push_back(CuboidFromProto(o->cuboid()));

  HS_ASSIGN_OR_RETURN(cv::Mat rgb, RgbOf(frame));
  cv::Mat left, right;
  cv::cvtColor(rgb, left, cv::COLOR_RGB2BGR);
  right = left * 0.5;
  const Intrinsics intrinsics = IntrinsicsOf(frame);
  const Eigen::Matrix3d camera_from_room = ToMatrix(layout.room_from_camera()).transpose();
  for (const Cuboid& t : truth_boxes)
    DrawWireframe(left, t, camera_from_room, intrinsics, cv::Scalar(255, 255, 255), "");
  const int w = proposals.width(), h = proposals.height();
  std::vector<uint8_t> mask(static_cast<size_t>(w) * h);
  const int shown = std::min(k, candidates.kept_size());
  for (int rank = shown - 1; rank >= 0; --rank) {  // the best drawn last, on top
    HS_ASSIGN_OR_RETURN(const holiscene::Proposal* candidate,
                        CandidateProposal(proposals, candidates.kept(rank),
                                          candidates_key.ItemKey(frame_id)));
    const holiscene::Proposal& p = *candidate;
    const Cuboid box = CuboidFromProto(p.cuboid());
    double best = 0;
    for (const Cuboid& t : truth_boxes) best = std::max(best, IoU3d(box, t));
    const cv::Scalar colour = ClassColor(rank + 1);
    DrawWireframe(left, box, camera_from_room, intrinsics, colour,
                  fmt::format("#{} {:.2f}", rank + 1, best));
    DecodeMask(ProposalMask(proposals, p), mask.data());
    for (int y = 0; y < right.rows; ++y)
      for (int x = 0; x < right.cols; ++x) {
        const int gx = x * w / right.cols, gy = y * h / right.rows;
        if (mask[static_cast<size_t>(gy) * w + gx]) {
          cv::Vec3b& c = right.at<cv::Vec3b>(y, x);
          for (int i = 0; i < 3; ++i) c[i] = static_cast<uint8_t>(c[i] / 2 + colour[i] / 2);
        }
      }
  }
  cv::putText(left, fmt::format("{}: {} of {} candidates (white: truth)", frame_id, shown,
                                candidates.kept_size()),
              {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.55, {255, 255, 255}, 1, cv::LINE_AA);
  cv::Mat out;
  cv::hconcat(std::vector<cv::Mat>{left, right}, out);
  return out;
}

StatusOr<cv::Mat> RenderDetectionView(const StageContext& context, const std::string& frame,
                                      const std::string& configuration, int k) {
  ArtifactStore& store = *context.store;
  HS_ASSIGN_OR_RETURN(const CrfStageKeys keys, CrfKeys(context));
  const CrfStageKeys::Entry* entry = nullptr;
  std::vector<std::string> known;  // the "candidates" configurations
  for (const CrfStageKeys::Entry& e : keys.configurations) {
    if (e.configuration.on_candidates) known.push_back("\"" + e.configuration.name + "\"");
    if (e.configuration.name == configuration) entry = &e;
  }
  const std::string known_list =
      known.empty() ? "none" : fmt::format("{}", fmt::join(known, ", "));
  if (entry == nullptr)
    return Status::InvalidArgument(fmt::format(
        "no CRF configuration is named \"{}\" (those on candidates: {})", configuration,
        known_list));
  if (!entry->configuration.on_candidates)
    return Status::InvalidArgument(fmt::format(
        "CRF configuration \"{}\" labels ground-truth cuboids, not candidates: it detects "
        "nothing (those on candidates: {})", configuration, known_list));
  holiscene::FrameLabels labels;
  const Status got = store.Get(entry->scores.ItemKey(frame), &labels);
  if (got.IsNotFound())
    return Status::NotFound(fmt::format(
        "frame '{}' has no CRF labels of \"{}\" in {} (hs-score first?)", frame, configuration,
        entry->scores.ToString()));
  HS_RETURN_IF_ERROR(got);
  const holiscene::LabelsAtK* at_k = nullptr;
  std::vector<int> ks;
  for (const holiscene::LabelsAtK& r : labels.results()) {
    ks.push_back(r.k());
    if (r.k() == k) at_k = &r;
  }
  if (at_k == nullptr)
    return Status::InvalidArgument(fmt::format(
        "K = {}: CRF configuration \"{}\" was scored at K = {} (crf.inference.k)", k,
        configuration, ks.empty() ? std::string("none") : fmt::format("{}", fmt::join(ks, ", "))));

  HS_ASSIGN_OR_RETURN(const StageKey dataset,
                      DatasetStageKey(*context.experiment, context.experiment_dir));
  HS_ASSIGN_OR_RETURN(const StageKey layout_key, LayoutStageKey(context));
  HS_ASSIGN_OR_RETURN(const StageKey truth_key, GtCuboidsStageKey(context));
  holiscene::Frame stored_frame;
  HS_RETURN_IF_ERROR(GetFrame(store, dataset, frame, &stored_frame));
  holiscene::RoomLayout layout;
  HS_RETURN_IF_ERROR(store.Get(layout_key.ItemKey(frame), &layout));
  holiscene::FrameTruth truth;
  HS_RETURN_IF_ERROR(store.Get(truth_key.ItemKey(frame), &truth));
  holiscene::UnaryClasses classes;
  HS_RETURN_IF_ERROR(store.Get(keys.features.ItemKey("@classes"), &classes));
  auto class_name = [&](int label) {
    return label >= 1 && label <= classes.objects_size() ? classes.objects(label - 1)
                                                         : fmt::format("class {}", label);
  };

  HS_ASSIGN_OR_RETURN(const cv::Mat rgb, RgbOf(stored_frame));
  cv::Mat out;
  cv::cvtColor(rgb, out, cv::COLOR_RGB2BGR);
  const Intrinsics intrinsics = IntrinsicsOf(stored_frame);
  const Eigen::Matrix3d camera_from_room = ToMatrix(layout.room_from_camera()).transpose();

  // The truth: every fitted cuboid as RenderFrameView draws it, thin, named small below its top.
  for (const holiscene::GroundTruthObject& o : truth.objects()) {
    if (!o.has_cuboid()) continue;
    const cv::Scalar color = o.ignored() ? cv::Scalar(128, 128, 128) : ClassColor(o.class_id());
    const ProjectedBox box = Project(CuboidFromProto(o.cuboid()), camera_from_room, intrinsics);
    for (const auto& [a, b] : box.edges) cv::line(out, a, b, color, 1, cv::LINE_AA);
    if (box.top) DrawName(out, o.class_name(), *box.top + cv::Point2d(0, 14), color, 0.35);
  }
  // The detections: a true positive overlaps an evaluated truth of its class by the features'
  // match_iou (0.5 by default, what hs-eval detect counts); the rest are false positives.
  const double match_iou = context.experiment->features().match_iou();
  const std::vector<const holiscene::GroundTruthObject*> evaluated = EvaluatedObjects(truth);
  struct Shown {
    ProjectedBox box;
    cv::Scalar color;
    std::string name;
    bool true_positive = false;
  };
  std::vector<Shown> shown;
  // The configuration's decision rule (CrfModel.decision): its MAP detections, or every
  // hypothesis whose max-marginal margin reaches the threshold (what hs-eval detect counts).
  holiscene::CrfModel model;
  HS_RETURN_IF_ERROR(store.Get(entry->model.ItemKey("model"), &model));
  const bool by_threshold = model.decision() == "threshold";
  const auto& drawn = by_threshold ? at_k->hypotheses() : at_k->detections();
  for (const holiscene::Detection& d : drawn) {
    if (d.label() < 1) continue;  // background: not a detection
    if (by_threshold && d.score() < model.decision_threshold()) continue;
    const Cuboid box = CuboidFromProto(d.cuboid());
    bool true_positive = false;
    for (const holiscene::GroundTruthObject* t : evaluated)
      if (t->class_id() == d.label() && IoU3d(box, CuboidFromProto(t->cuboid())) >= match_iou)
        true_positive = true;
    shown.push_back({Project(box, camera_from_room, intrinsics), ClassColor(d.label()),
                     class_name(d.label()), true_positive});
  }
  const cv::Scalar kTpTag(40, 160, 40), kFpTag(40, 40, 200);  // BGR: green, red
  int tp = 0;
  for (bool draw_true : {false, true})  // true positives last, on top
    for (const Shown& s : shown) {
      if (s.true_positive != draw_true) continue;
      tp += s.true_positive;
      for (const auto& [a, b] : s.box.edges) {
        if (s.true_positive) cv::line(out, a, b, s.color, 2, cv::LINE_AA);
        else DrawDashedLine(out, a, b, s.color, 2);
      }
      if (!s.box.top) continue;
      // The class name on a tag: green for a true positive, red for a false one.
      int baseline = 0;
      const cv::Size text = cv::getTextSize(s.name, cv::FONT_HERSHEY_SIMPLEX, 0.5, 1, &baseline);
      const cv::Point at(static_cast<int>(s.box.top->x) - text.width / 2,
                         static_cast<int>(s.box.top->y));
      cv::rectangle(out, at + cv::Point(-3, baseline + 2),
                    at + cv::Point(text.width + 3, -text.height - 3),
                    s.true_positive ? kTpTag : kFpTag, cv::FILLED);
      cv::putText(out, s.name, at, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(255, 255, 255), 1,
                  cv::LINE_AA);
    }
  const int fp = static_cast<int>(shown.size()) - tp;
  const std::string title = fmt::format("{}: \"{}\" at K = {}: {} TP, {} FP; {} evaluated truth",
                                        frame, configuration, k, tp, fp, evaluated.size());

  cv::putText(out, title, {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0), 3,
              cv::LINE_AA);
  cv::putText(out, title, {8, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(255, 255, 255), 1,
              cv::LINE_AA);
  // The legend, bottom left: a sample of each style.
  const int row = 16, width = 250, height = 3 * row + 8;  // pixels
  const cv::Rect area(6, std::max(0, out.rows - height - 6), std::min(width, out.cols - 12),
                      height);
  cv::Mat panel = out(area & cv::Rect(0, 0, out.cols, out.rows));
  panel *= 0.35;
  const cv::Scalar sample(200, 200, 200);
  auto legend_row = [&](int i, const std::string& text, const std::optional<cv::Scalar>& tag,
                        bool dashed, int thickness) {
    const int y = area.y + 4 + row * i + row / 2;
    const cv::Point2d a(area.x + 8, y), b(area.x + 40, y);
    if (dashed) DrawDashedLine(out, a, b, sample, thickness);
    else cv::line(out, a, b, sample, thickness, cv::LINE_AA);
    if (tag)
      cv::rectangle(out, cv::Point(area.x + 46, y - 5), cv::Point(area.x + 56, y + 5), *tag,
                    cv::FILLED);
    cv::putText(out, text, {area.x + 62, y + 5}, cv::FONT_HERSHEY_SIMPLEX, 0.42,
                cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  };
  legend_row(0, fmt::format("true positive (IoU >= {:g})", match_iou), kTpTag, false, 2);
  legend_row(1, "false positive", kFpTag, true, 2);
  legend_row(2, "ground truth (colour = class)", std::nullopt, false, 1);
  return out;
}

}  // namespace hs
