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

// Fraction of sample points of `region` seen empty: in front of the depth measured at the pixel
// they project to (by more than the sensor's noise). Points out of view, or whose pixel has no
// measurement, are unknown and not counted; 0 when none is in view.
double SeenEmptyFraction(const Cuboid& region, const Eigen::Matrix3d& camera_from_room,
                         const Intrinsics& k, const DepthImage& measured) {
  constexpr int kSamples = 6;
  int in_view = 0, empty = 0;
  for (int i = 0; i < kSamples; ++i)
    for (int j = 0; j < kSamples; ++j)
      for (int l = 0; l < kSamples; ++l) {
        const Eigen::Vector3d f((i + 0.5) / kSamples - 0.5, (j + 0.5) / kSamples - 0.5,
                                (l + 0.5) / kSamples - 0.5);
        const Eigen::Vector3d p = camera_from_room * region.FromLocal(f.cwiseProduct(region.size));
        if (p.z() <= 0.1) continue;
        const int u = static_cast<int>(std::lround(k.fx * p.x() / p.z() + k.cx));
        const int v = static_cast<int>(std::lround(k.fy * p.y() / p.z() + k.cy));
        if (u < 0 || v < 0 || u >= measured.width || v >= measured.height) continue;
        const float z = measured.At(u, v);
        if (!IsValidDepth(z)) continue;
        ++in_view;
        if (z > p.z() + 0.03 + 0.02 * p.z()) ++empty;
      }
  return in_view == 0 ? 0.0 : static_cast<double>(empty) / in_view;
}

// Extends `box` to each wall one of its side faces is within `snap` metres of and square to
// (within 10 degrees), unless the gap between them is seen empty (more than `max_free` of it):
// what stands against a wall is seen from the front only, and the camera cannot see behind it.
void ExtendToWalls(const holiscene::RoomLayout& layout, double snap, double max_free,
                   const Eigen::Matrix3d& camera_from_room, const Intrinsics& k,
                   const DepthImage& measured, Cuboid* box) {
  const double cos_square = std::cos(10.0 * std::numbers::pi / 180.0);
  for (const holiscene::WallPlane& wall : layout.walls()) {
    Eigen::Vector3d n(wall.normal().x(), wall.normal().y(), 0);
    if (n.norm() < 0.5) continue;
    n.normalize();
    double nearest = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& c : box->Corners()) nearest = std::min(nearest, n.dot(c));
    const double gap = nearest - wall.offset();  // the room side of a wall has n . p > offset
    if (!(gap > 0 && gap <= snap)) continue;
    const Eigen::Vector3d ax(std::cos(box->yaw), std::sin(box->yaw), 0);
    const Eigen::Vector3d ay(-std::sin(box->yaw), std::cos(box->yaw), 0);
    int axis;
    Eigen::Vector3d towards;  // the box axis that points at the wall
    if (std::abs(ax.dot(n)) >= cos_square) axis = 0, towards = ax.dot(n) < 0 ? ax : -ax;
    else if (std::abs(ay.dot(n)) >= cos_square) axis = 1, towards = ay.dot(n) < 0 ? ay : -ay;
    else continue;
    const double along = gap / -towards.dot(n);  // the gap measured along the box's axis
    Cuboid between = *box;
    between.size[axis] = along;
    between.centre = box->centre + towards * ((box->size[axis] + along) / 2);
    if (SeenEmptyFraction(between, camera_from_room, k, measured) > max_free) continue;
    box->size[axis] += along;
    box->centre += towards * (along / 2);
  }
}

struct ScenePoints {
  std::vector<Eigen::Vector3d> points;  // room frame
  std::vector<int> object;              // index of the object each was seen on, or -1
};

// Extends `box` down to the floor when its bottom is at most `snap` above it, nothing of the
// scene is seen between them (the object does not stand on something else) and the space
// between them is not seen empty (more than `max_free` of it): furniture stands on the floor,
// and its lowest part is the part most often hidden.
void ExtendToFloor(double floor_height, double snap, double max_free,
                   const Eigen::Matrix3d& camera_from_room, const Intrinsics& k,
                   const DepthImage& measured, const ScenePoints& scene, int self, Cuboid* box) {
  const double gap = box->ZMin() - floor_height;
  if (!(gap > 0 && gap <= snap)) return;
  if (gap > 0.05) {
    Cuboid below = *box;
    below.size.z() = gap;
    below.centre.z() = floor_height + gap / 2;
    // Whatever is seen under the box, above floor level, other than the object itself, holds
    // it up (a monitor on a desk, a microwave on a counter).
    Cuboid support = below;
    support.size.x() *= 0.8;
    support.size.y() *= 0.8;
    support.size.z() = gap - 0.05;
    support.centre.z() = floor_height + 0.05 + support.size.z() / 2;
    int under = 0;
    for (size_t i = 0; i < scene.points.size(); ++i)
      if (scene.object[i] != self && support.Contains(scene.points[i])) ++under;
    if (under >= 10) return;
    if (SeenEmptyFraction(below, camera_from_room, k, measured) > max_free) return;
  }
  box->size.z() += gap;
  box->centre.z() -= gap / 2;
}

// Fraction of the outline of object `id`'s mask (in `ids`) that is cut off from view: outline
// pixels on the image border, or next to a pixel whose (filled) depth is nearer by more than the
// sensor's noise.
double OccludedFraction(const std::vector<Eigen::Vector2i>& pixels, const cv::Mat& ids, int id,
                        const DepthImage& depth) {
  int outline = 0, cut = 0;
  const int w = ids.cols, h = ids.rows;
  static constexpr int kDu[4] = {1, -1, 0, 0}, kDv[4] = {0, 0, 1, -1};
  for (const Eigen::Vector2i& px : pixels) {
    const int u = px.x(), v = px.y();
    bool on_outline = false, is_cut = false;
    if (u == 0 || v == 0 || u == w - 1 || v == h - 1) on_outline = is_cut = true;
    const float z = depth.At(u, v);
    for (int d = 0; d < 4 && !is_cut; ++d) {
      const int nu = u + kDu[d], nv = v + kDv[d];
      if (nu < 0 || nv < 0 || nu >= w || nv >= h || ids.at<int>(nv, nu) == id) continue;
      on_outline = true;
      const float zn = depth.At(nu, nv);
      if (IsValidDepth(z) && IsValidDepth(zn) && zn < z - (0.03f + 0.02f * z)) is_cut = true;
    }
    outline += on_outline;
    cut += is_cut;
  }
  return outline == 0 ? 0.0 : static_cast<double>(cut) / outline;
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
  fit.outlier_cell_m = config.outlier_cell_m();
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

        const DepthImage& seen = measured ? *measured : depth;
        const Eigen::Matrix3d camera_from_room = room_from_camera.transpose();
        const std::vector<ObjectPixels> objects = GroupObjects(labels, instances);
        cv::Mat ids(labels.rows, labels.cols, CV_32S, cv::Scalar(-1));
        for (size_t i = 0; i < objects.size(); ++i)
          for (const Eigen::Vector2i& px : objects[i].pixels)
            ids.at<int>(px.y(), px.x()) = static_cast<int>(i);
        // The scene's points (the normals' stride grid) in the room frame, each with its object.
        ScenePoints scene;
        for (const Eigen::Vector3d& p : oriented.all.points)
          scene.points.push_back(room_from_camera * p);
        for (const Eigen::Vector2i& px : oriented.all.pixels)
          scene.object.push_back(ids.at<int>(px.y(), px.x()));

        for (size_t object_index = 0; object_index < objects.size(); ++object_index) {
          const ObjectPixels& object = objects[object_index];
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
          const double occluded =
              OccludedFraction(object.pixels, ids, static_cast<int>(object_index), depth);
          o->set_occluded_fraction(static_cast<float>(occluded));
          o->set_difficult(occluded > config.max_occluded_fraction());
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
          if (layout.floor_found() && config.floor_snap_m() > 0)
            ExtendToFloor(layout.floor_height(), config.floor_snap_m(),
                          config.max_free_fraction(), camera_from_room, k, seen, scene,
                          static_cast<int>(object_index), &box);
          if (config.wall_snap_m() > 0)
            ExtendToWalls(layout, config.wall_snap_m(), config.max_free_fraction(),
                          camera_from_room, k, seen, &box);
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
