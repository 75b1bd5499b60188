#include "lib/pipeline/gt_cuboids_stage.h"

#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <optional>

#include <Eigen/Dense>
#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "lib/geometry/cuboid_fit.h"
#include "lib/pipeline/class_map.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/frame_data.h"
#include "lib/pipeline/layout_stage.h"
#include "schemas/dataset.pb.h"

namespace hs {
namespace {

struct Inputs {
  StageKey dataset, layout, class_map_key;
  std::shared_ptr<ClassMapIndex> class_map;
};

StatusOr<Inputs> ResolveInputs(const StageContext& context) {
  const holiscene::GtCuboidsConfig& config = context.experiment->gt_cuboids();
  if (config.class_map().empty())
    return Status::InvalidArgument("gt_cuboids.class_map: not set (e.g. configs/classes/nyu21.pbtxt)");
  Inputs in;
  HS_ASSIGN_OR_RETURN(ClassMapIndex map,
                      ClassMapIndex::Load(ResolveExperimentPath(context, config.class_map())));
  in.class_map = std::make_shared<ClassMapIndex>(std::move(map));
  in.class_map_key = StageKey{"classmap", in.class_map->fingerprint()};
  HS_ASSIGN_OR_RETURN(in.dataset, DatasetStageKey(*context.experiment, context.experiment_dir));
  HS_ASSIGN_OR_RETURN(in.layout, LayoutStageKey(context));
  return in;
}

// Extends `box` to each wall its side faces within `snap` metres, when the side is square to
// the wall: what stands against a wall is seen from the front only.
void ExtendToWalls(const holiscene::RoomLayout& layout, double snap, Cuboid* box) {
  const double cos_square = std::cos(10.0 * std::numbers::pi / 180.0);
  for (const holiscene::WallPlane& wall : layout.walls()) {
    const Eigen::Vector3d n(wall.normal().x(), wall.normal().y(), 0);
    if (n.norm() < 0.5) continue;
    double nearest = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& c : box->Corners()) nearest = std::min(nearest, n.dot(c));
    const double gap = nearest - wall.offset();  // the room side of a wall has n . p > offset
    if (!(gap > 0 && gap <= snap)) continue;
    const Eigen::Vector3d ax(std::cos(box->yaw), std::sin(box->yaw), 0);
    const Eigen::Vector3d ay(-std::sin(box->yaw), std::cos(box->yaw), 0);
    if (std::abs(ax.dot(n)) >= cos_square) box->size.x() += gap;
    else if (std::abs(ay.dot(n)) >= cos_square) box->size.y() += gap;
    else continue;
    box->centre -= n.normalized() * (gap / 2);
  }
}

struct ObjectPixels {
  int label = 0;
  int instance = 0;
  std::vector<Eigen::Vector2i> pixels;
};

// Groups labelled pixels into objects: by (label, instance), or by connected components of each
// label when there are no instances.
std::vector<ObjectPixels> GroupObjects(const cv::Mat& labels, const cv::Mat& instances) {
  std::map<std::pair<int, int>, ObjectPixels> objects;
  if (!instances.empty()) {
    for (int v = 0; v < labels.rows; ++v)
      for (int u = 0; u < labels.cols; ++u) {
        const int l = labels.at<uint16_t>(v, u);
        if (l == 0) continue;
        ObjectPixels& o = objects[{l, instances.at<uint16_t>(v, u)}];
        o.label = l;
        o.instance = instances.at<uint16_t>(v, u);
        o.pixels.emplace_back(u, v);
      }
  } else {
    double max_label = 0;
    cv::minMaxLoc(labels, nullptr, &max_label);
    for (int l = 1; l <= static_cast<int>(max_label); ++l) {
      const cv::Mat mask = labels == l;
      if (cv::countNonZero(mask) == 0) continue;
      cv::Mat components;
      cv::connectedComponents(mask, components, 8, CV_32S);
      for (int v = 0; v < labels.rows; ++v)
        for (int u = 0; u < labels.cols; ++u) {
          const int c = components.at<int>(v, u);
          if (c == 0) continue;
          ObjectPixels& o = objects[{l, c}];
          o.label = l;
          o.instance = c;
          o.pixels.emplace_back(u, v);
        }
    }
  }
  std::vector<ObjectPixels> out;
  for (auto& [key, o] : objects) out.push_back(std::move(o));
  return out;
}

}  // namespace

StatusOr<StageKey> GtCuboidsStageKey(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(Inputs in, ResolveInputs(context));
  return KeyOf({"gt-cuboids", kGtCuboidsCodeVersion, &context.experiment->gt_cuboids(),
                {in.dataset, in.layout, in.class_map_key}});
}

StatusOr<StageRunSummary> RunGtCuboidsStage(const StageContext& context) {
  const holiscene::GtCuboidsConfig& config = context.experiment->gt_cuboids();
  HS_ASSIGN_OR_RETURN(Inputs in, ResolveInputs(context));
  ArtifactStore& store = *context.store;
  HS_RETURN_IF_ERROR(RequireComplete(store, in.dataset));
  HS_RETURN_IF_ERROR(RequireComplete(store, in.layout));
  holiscene::LabelNames names;
  HS_RETURN_IF_ERROR(store.Get(in.dataset.ItemKey("@labels"), &names));
  HS_ASSIGN_OR_RETURN(std::vector<std::string> items, ListStageItems(store, in.dataset));

  CuboidFitOptions fit;
  fit.method = config.fit_method() == holiscene::GtCuboidsConfig::MINIMAL_BOX
                   ? CuboidFitMethod::kMinimalBox
                   : CuboidFitMethod::kReleased;
  fit.quantile = config.quantile();
  fit.coverage = config.coverage();
  HS_RETURN_IF_ERROR(fit.Check().WithContext("gt_cuboids"));
  NormalOptions normal_options;
  normal_options.stride = config.normal_stride();
  const ClassMapIndex& class_map = *in.class_map;

  const StageDefinition def{"gt-cuboids", kGtCuboidsCodeVersion, &config,
                            {in.dataset, in.layout, in.class_map_key}};
  return RunPerFrameStage(
      store, def, items,
      [&](const std::string& item) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
        holiscene::Frame frame;
        HS_RETURN_IF_ERROR(store.Get(in.dataset.ItemKey(item), &frame));
        holiscene::RoomLayout layout;
        HS_RETURN_IF_ERROR(store.Get(in.layout.ItemKey(item), &layout));
        const Eigen::Matrix3d room_from_camera = ToMatrix(layout.room_from_camera());
        auto truth = std::make_unique<holiscene::FrameTruth>();
        truth->set_frame_id(item);

        if (frame.given_objects_size() > 0) {
          const Eigen::Matrix3d room_from_source =
              room_from_camera * ToMatrix(frame.room_from_camera_prior()).transpose();
          for (const holiscene::GroundTruthObject& given : frame.given_objects()) {
            const int id = class_map.ClassOf(given.raw_name());
            if (id == 0) continue;
            holiscene::GroundTruthObject* o = truth->add_objects();
            *o = given;
            o->set_class_id(id);
            o->set_class_name(class_map.ClassName(id));
            CuboidToProto(MovedBy(CuboidFromProto(given.cuboid()), room_from_source),
                          o->mutable_cuboid());
            o->set_fit_inliers(1);
          }
          return std::unique_ptr<google::protobuf::Message>(std::move(truth));
        }

        HS_ASSIGN_OR_RETURN(cv::Mat labels, LabelsOf(frame));
        if (labels.empty()) return std::unique_ptr<google::protobuf::Message>(std::move(truth));
        HS_ASSIGN_OR_RETURN(cv::Mat instances, InstancesOf(frame));
        HS_ASSIGN_OR_RETURN(DepthImage depth, DepthOf(frame));
        // Points come only from pixels the sensor measured (the raw depth, where the source has
        // one): filled depth smears thin objects into what is behind them.
        HS_ASSIGN_OR_RETURN(std::optional<DepthImage> measured, RawDepthOf(frame));
        const Intrinsics k = IntrinsicsOf(frame);
        HS_ASSIGN_OR_RETURN(OrientedPointCloud oriented,
                            ComputeOrientedPoints(depth, k, normal_options));
        // Normals on the stride grid, looked up by each pixel's nearest grid sample.
        const int s = normal_options.stride;
        const int gw = (k.width + s - 1) / s + 1, gh = (k.height + s - 1) / s + 1;
        std::vector<int> grid(static_cast<size_t>(gw) * gh, -1);
        for (size_t i = 0; i < oriented.pixels.size(); ++i)
          grid[static_cast<size_t>(oriented.pixels[i].y() / s) * gw + oriented.pixels[i].x() / s] =
              static_cast<int>(i);

        for (const ObjectPixels& object : GroupObjects(labels, instances)) {
          if (object.label > names.names_size())
            return Status::Corruption(fmt::format("frame {}: label {} beyond the {} label names",
                                                  item, object.label, names.names_size()));
          const std::string& raw = names.names(object.label - 1);
          const int id = class_map.ClassOf(raw);
          if (id == 0) continue;  // layout and unmapped names are not objects
          holiscene::GroundTruthObject* o = truth->add_objects();
          o->set_class_id(id);
          o->set_class_name(class_map.ClassName(id));
          o->set_raw_name(raw);
          o->set_label(object.label);
          o->set_instance(object.instance);
          std::vector<Eigen::Vector3d> points, normals;
          const int self_label = object.label, self_instance = object.instance;
          bool truncated = false;
          for (const Eigen::Vector2i& px : object.pixels) {
            if (px.x() == 0 || px.y() == 0 || px.x() == k.width - 1 || px.y() == k.height - 1)
              truncated = true;
            if (measured && !IsValidDepth(measured->At(px.x(), px.y()))) continue;
            const float z = depth.At(px.x(), px.y());
            if (!IsValidDepth(z)) continue;
            points.push_back(room_from_camera * BackProjectPixel(k, px.x(), px.y(), z));
            const int gu = (px.x() + s / 2) / s, gv = (px.y() + s / 2) / s;
            const int idx = grid[static_cast<size_t>(gv) * gw + gu];
            Eigen::Vector3d n = Eigen::Vector3d::Zero();
            if (idx >= 0) {
              const Eigen::Vector2i& sp = oriented.pixels[idx];
              const bool same = labels.at<uint16_t>(sp.y(), sp.x()) == self_label &&
                                (instances.empty() ||
                                 instances.at<uint16_t>(sp.y(), sp.x()) == self_instance);
              if (same) n = room_from_camera * oriented.normals[idx];
            }
            normals.push_back(n);
          }
          o->set_pixel_count(static_cast<int>(points.size()));
          o->set_truncated(truncated);
          if (static_cast<int>(points.size()) < config.min_pixels()) {
            o->set_ignored(true);
            continue;
          }
          auto fitted = FitCuboid(points, normals, fit);
          if (!fitted.ok()) {
            o->set_ignored(true);
            continue;
          }
          Cuboid box = fitted->cuboid;
          if (layout.floor_found() && config.floor_snap_m() > 0) {
            const double bottom = box.centre.z() - box.size.z() / 2;
            const double gap = bottom - layout.floor_height();
            if (gap > 0 && gap <= config.floor_snap_m()) {
              box.size.z() += gap;
              box.centre.z() -= gap / 2;
            }
          }
          if (config.wall_snap_m() > 0) ExtendToWalls(layout, config.wall_snap_m(), &box);
          CuboidToProto(box, o->mutable_cuboid());
          o->set_fit_inliers(static_cast<float>(fitted->inside_fraction));
          if (fitted->inside_fraction < config.min_inside_fraction() ||
              fitted->cuboid.size.maxCoeff() > config.max_side_m())
            o->set_ignored(true);
        }
        return std::unique_ptr<google::protobuf::Message>(std::move(truth));
      },
      context.runner);
}

}  // namespace hs
