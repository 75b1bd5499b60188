// The descriptor stages. See descriptor_stage.h.
#include "lib/pipeline/descriptor_stage.h"

#include <chrono>
#include <mutex>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "lib/core/stopwatch.h"
#include "lib/pipeline/class_map.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/frame_data.h"
#include "lib/pipeline/layout_stage.h"
#include "lib/pipeline/model_from.h"
#include "lib/pipeline/superpixel_stage.h"
#include "schemas/dataset.pb.h"
#include "schemas/geometry.pb.h"

namespace hs {
namespace {

using Clock = SteadyClock;

StatusOr<StageDefinition> ModelDefinition(const StageContext& context) {
  const holiscene::DescriptorsConfig& config = context.experiment->descriptors();
  if (!config.model_from().empty()) {
    HS_ASSIGN_OR_RETURN(std::unique_ptr<OtherExperiment> other,
                        LoadLender(context, "descriptors.model_from", config.model_from(), "model",
                                   [](const holiscene::ExperimentConfig& x) {
                                     return !x.descriptors().model_from().empty();
                                   }));
    HS_ASSIGN_OR_RETURN(StageDefinition from, ModelDefinition(other->context));
    return StageDefinition{"descriptor-model", kDescriptorModelCodeVersion, &config, {KeyOf(from)}};
  }
  HS_ASSIGN_OR_RETURN(StageKey dataset,
                      DatasetStageKey(*context.experiment, context.experiment_dir));
  HS_ASSIGN_OR_RETURN(StageKey layout, LayoutStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey superpixels, SuperpixelsStageKey(context));
  return StageDefinition{"descriptor-model", kDescriptorModelCodeVersion, &config,
                         {dataset, layout, superpixels, SeedKey(context.experiment->seed())}};
}

StatusOr<StageDefinition> DescriptorsDefinition(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageKey dataset,
                      DatasetStageKey(*context.experiment, context.experiment_dir));
  HS_ASSIGN_OR_RETURN(StageKey layout, LayoutStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey superpixels, SuperpixelsStageKey(context));
  HS_ASSIGN_OR_RETURN(StageDefinition model, ModelDefinition(context));
  HS_ASSIGN_OR_RETURN(StageKey class_map, ClassMapKey(context));
  return StageDefinition{"descriptors", kDescriptorsCodeVersion, &context.experiment->descriptors(),
                         {dataset, layout, superpixels, KeyOf(model), class_map}};
}

KdesFrame KdesFrameOf(const GridFrame& grid, const holiscene::RoomLayout& layout) {
  KdesFrame k;
  k.rgb = grid.rgb;
  k.depth = grid.depth;
  k.measured = grid.measured;
  k.camera = grid.camera;
  k.room_from_camera = ToMatrix(layout.room_from_camera());
  k.floor_height = layout.floor_height();
  return k;
}

SceneInput SceneInputOf(const holiscene::Frame& frame, const cv::Mat& rgb, const DepthImage& depth,
                        const holiscene::RoomLayout& layout) {
  SceneInput s;
  s.rgb = rgb;
  s.depth = cv::Mat(depth.height, depth.width, CV_32FC1, const_cast<float*>(depth.depth.data()));
  s.camera = IntrinsicsOf(frame);
  s.room_from_camera = ToMatrix(layout.room_from_camera());
  s.floor_height = layout.floor_height();
  s.floor_found = layout.floor_found();
  for (const holiscene::WallPlane& w : layout.walls())
    s.walls.emplace_back(Eigen::Vector3d(w.normal().x(), w.normal().y(), w.normal().z()),
                         w.offset());
  return s;
}

}  // namespace

StatusOr<StageKey> ClassMapKey(const StageContext& context) {
  const std::string& path = context.experiment->gt_cuboids().class_map();
  if (path.empty())
    return Status::InvalidArgument("gt_cuboids.class_map: not set (e.g. configs/classes/nyu21.pbtxt)");
  HS_ASSIGN_OR_RETURN(ClassMapIndex map, ClassMapIndex::Load(ResolveExperimentPath(context, path)));
  return StageKey{"classmap", map.fingerprint()};
}

StatusOr<StageKey> DescriptorModelStageKey(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageDefinition def, ModelDefinition(context));
  return KeyOf(def);
}
StatusOr<StageKey> DescriptorsStageKey(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageDefinition def, DescriptorsDefinition(context));
  return KeyOf(def);
}

StatusOr<std::vector<float>> DecodeDescriptorValues(const holiscene::FrameDescriptors& d,
                                                    const std::string& where) {
  const size_t n = static_cast<size_t>(d.count()) * static_cast<size_t>(d.dims());
  if (d.count() < 0 || d.dims() < 0 || d.values_f16().size() != 2 * n)
    return Status::Corruption(fmt::format("{}: {} bytes of half-precision values for {} x {}",
                                          where, d.values_f16().size(), d.count(), d.dims()));
  cv::Mat half(d.count(), d.dims(), CV_16F, const_cast<char*>(d.values_f16().data()));
  cv::Mat full;
  half.convertTo(full, CV_32F);
  return std::vector<float>(full.ptr<float>(), full.ptr<float>() + n);
}

StatusOr<StageRunSummary> RunDescriptorStages(const StageContext& context) {
  ArtifactStore& store = *context.store;
  const holiscene::DescriptorsConfig& config = context.experiment->descriptors();
  // The descriptors complete means the model was: nothing to read.
  HS_ASSIGN_OR_RETURN(const StageDefinition def, DescriptorsDefinition(context));
  HS_ASSIGN_OR_RETURN(std::optional<StageRunSummary> hit, CacheHit(store, KeyOf(def)));
  if (hit) return *hit;

  // 1. The model.
  HS_ASSIGN_OR_RETURN(const StageDefinition model_def, ModelDefinition(context));
  const StageKey model_key = KeyOf(model_def);
  for (const StageKey& key : model_def.inputs)
    if (key.stage != "seed") {
      if (!config.model_from().empty() && !RequireComplete(store, key).ok())
        return Status::FailedPrecondition(fmt::format(
            "descriptors.model_from: the descriptor model of {} ({}) is not in the store: run "
            "hs-extract descriptors on that experiment first", config.model_from(), key.ToString()));
      HS_RETURN_IF_ERROR(RequireComplete(store, key));
    }
  const KdesOptions kdes_options;
  HS_RETURN_IF_ERROR(kdes_options.Check().WithContext("descriptors"));
  holiscene::KernelDescriptorModel model;
  if (auto m = ReadManifest(store, model_key); !(m.ok() && m->complete())) {
    HS_RETURN_IF_ERROR(RequireWholeStore(context.runner, "descriptor-model",
                                         "hs-extract descriptors --learn-only"));
    if (!config.model_from().empty()) {
      HS_RETURN_IF_ERROR(store.Get(model_def.inputs[0].ItemKey("@model"), &model));
    } else {
      const StageKey& dataset = model_def.inputs[0];
      const StageKey& layout = model_def.inputs[1];
      const StageKey& superpixels = model_def.inputs[2];
      holiscene::Split split;
      HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey("@split"), &split));
      std::vector<std::string> pool(split.train().begin(), split.train().end());
      if (pool.empty())
        return Status::FailedPrecondition(
            "descriptors: the dataset's @split has no training frames to learn the descriptor "
            "model from (set descriptors.model_from to use another experiment's)");
      std::vector<std::string> chosen;
      const size_t k = std::min<size_t>(pool.size(), config.train_frames());
      for (size_t i = 0; i < k; ++i) chosen.push_back(pool[i * pool.size() / k]);
      std::vector<KdesFrame> frames;
      for (const std::string& item : chosen) {
        holiscene::Frame frame;
        HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey(item), &frame));
        holiscene::RoomLayout room;
        HS_RETURN_IF_ERROR(store.Get(layout.ItemKey(item), &room));
        holiscene::FrameSuperpixels sp;
        HS_RETURN_IF_ERROR(store.Get(superpixels.ItemKey(item), &sp));
        HS_ASSIGN_OR_RETURN(GridFrame grid, ShrinkFrame(frame, sp.width(), sp.height()));
        frames.push_back(KdesFrameOf(grid, room));
      }
      spdlog::info("descriptor-model: learning the projections on {} training frames", frames.size());
      const auto t0 = Clock::now();
      HS_ASSIGN_OR_RETURN(model, LearnKdesModel(frames, kdes_options, context.experiment->seed()));
      spdlog::info("descriptor-model: learned in {:.1f} s", MsSince(t0) / 1000.0);
    }
    HS_RETURN_IF_ERROR(
        RunPerFrameStage(store, model_def, {}, nullptr, context.runner, {{"@model", &model}}).status());
  } else {
    HS_RETURN_IF_ERROR(store.Get(model_key.ItemKey("@model"), &model));
  }
  HS_RETURN_IF_ERROR(ValidateKdesModel(model).WithContext(model_key.ItemKey("@model")));
  if (context.learn_only) return LearnedModelSummary(store, model_key);

  // 2. Per frame.
  const StageKey& dataset = def.inputs[0];
  const StageKey& layout = def.inputs[1];
  const StageKey& superpixels = def.inputs[2];
  for (int i = 0; i < 3; ++i) HS_RETURN_IF_ERROR(RequireComplete(store, def.inputs[i]));
  HS_ASSIGN_OR_RETURN(ClassMapIndex class_map,
                      ClassMapIndex::Load(ResolveExperimentPath(
                          context, context.experiment->gt_cuboids().class_map())));
  holiscene::LabelNames label_names;
  HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey("@labels"), &label_names));
  const SegmentationClasses classes = MakeSegmentationClasses(class_map, label_names);
  const SceneDescriptorOptions scene_options;
  HS_RETURN_IF_ERROR(scene_options.Check().WithContext("descriptors"));
  holiscene::DescriptorNames names;
  for (const std::string& n : SuperpixelFeatureNames(model)) names.add_superpixel(n);
  for (const std::string& n : SceneDescriptorNames(scene_options)) names.add_scene(n);
  HS_ASSIGN_OR_RETURN(std::vector<std::string> items, ListStageItems(store, dataset));

  std::mutex mutex;
  DescriptorTimings total;
  int64_t frames_done = 0;
  HS_ASSIGN_OR_RETURN(StageRunSummary summary, RunPerFrameStage(
      store, def, items,
      [&](const std::string& item) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
        DescriptorTimings t;
        auto t0 = Clock::now();
        holiscene::Frame frame;
        HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey(item), &frame));
        holiscene::RoomLayout room;
        HS_RETURN_IF_ERROR(store.Get(layout.ItemKey(item), &room));
        holiscene::FrameSuperpixels sp;
        HS_RETURN_IF_ERROR(store.Get(superpixels.ItemKey(item), &sp));
        HS_ASSIGN_OR_RETURN(cv::Mat labels, DecodeSuperpixels(sp, superpixels.ItemKey(item)));
        HS_ASSIGN_OR_RETURN(GridFrame grid, ShrinkFrame(frame, sp.width(), sp.height()));
        HS_ASSIGN_OR_RETURN(cv::Mat truth,
                            SegmentationLabelsOnGrid(frame, classes, sp.width(), sp.height()));
        t.prepare_ms += MsSince(t0);

        HS_ASSIGN_OR_RETURN(SuperpixelFeatures features,
                            ComputeSuperpixelFeatures(model, KdesFrameOf(grid, room), labels,
                                                      sp.count(), &t.kdes));
        auto out = std::make_unique<holiscene::FrameDescriptors>();
        out->set_frame_id(item);
        out->set_count(features.count);
        out->set_dims(features.dims);
        cv::Mat full(features.count, features.dims, CV_32F, features.values.data());
        cv::Mat half;
        full.convertTo(half, CV_16F);
        out->set_values_f16(std::string(reinterpret_cast<const char*>(half.data),
                                        half.total() * half.elemSize()));
        // Per superpixel: pixels, and the majority of its labelled pixels' classes.
        const int n = sp.count(), k = classes.count() + 1;
        std::vector<int> pixels(n, 0), votes(static_cast<size_t>(n) * k, 0);
        for (int y = 0; y < labels.rows; ++y)
          for (int x = 0; x < labels.cols; ++x) {
            const int s = labels.at<int32_t>(y, x);
            ++pixels[s];
            if (!truth.empty()) ++votes[static_cast<size_t>(s) * k + truth.at<uint16_t>(y, x)];
          }
        for (int s = 0; s < n; ++s) {
          out->add_pixels(pixels[s]);
          const int* v = &votes[static_cast<size_t>(s) * k];
          int best = 0, best_votes = 0;  // class 0 (unlabeled) never wins
          for (int c = 1; c < k; ++c)
            if (v[c] > best_votes) best = c, best_votes = v[c];
          out->add_label(best);
          out->add_purity(pixels[s] > 0 ? static_cast<float>(best_votes) / pixels[s] : 0.0f);
        }

        t0 = Clock::now();
        HS_ASSIGN_OR_RETURN(cv::Mat rgb, RgbOf(frame));
        HS_ASSIGN_OR_RETURN(DepthImage depth, DepthOf(frame));
        HS_ASSIGN_OR_RETURN(std::vector<float> scene,
                            ComputeSceneDescriptor(SceneInputOf(frame, rgb, depth, room), scene_options));
        for (float v : scene) out->add_scene(v);
        out->set_scene_type(frame.scene_type());
        t.scene_ms += MsSince(t0);
        {
          std::lock_guard<std::mutex> lock(mutex);
          ++frames_done;
          total.prepare_ms += t.prepare_ms;
          total.kdes.maps_ms += t.kdes.maps_ms;
          total.kdes.project_ms += t.kdes.project_ms;
          total.kdes.pool_ms += t.kdes.pool_ms;
          total.kdes.stats_ms += t.kdes.stats_ms;
          total.scene_ms += t.scene_ms;
        }
        return std::unique_ptr<google::protobuf::Message>(std::move(out));
      },
      context.runner, {{"@names", &names}}));
  if (frames_done > 0) {
    const double f = static_cast<double>(frames_done);
    spdlog::info("descriptors: per frame ms: prepare {:.1f}, kernel maps {:.1f}, projections "
                 "{:.1f}, pooling {:.1f}, region statistics {:.1f}, scene {:.1f}",
                 total.prepare_ms / f, total.kdes.maps_ms / f, total.kdes.project_ms / f,
                 total.kdes.pool_ms / f, total.kdes.stats_ms / f, total.scene_ms / f);
  }
  return summary;
}

}  // namespace hs
