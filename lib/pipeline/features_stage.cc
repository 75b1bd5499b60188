// The features stage. See features_stage.h.
#include "lib/pipeline/features_stage.h"

#include <chrono>
#include <cmath>
#include <mutex>
#include <unordered_map>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "lib/core/stopwatch.h"
#include "lib/features/geometry_features.h"
#include "lib/geometry/iou3d.h"
#include "lib/pipeline/class_map.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/descriptor_stage.h"
#include "lib/pipeline/frame_data.h"
#include "lib/pipeline/gt_cuboids_stage.h"
#include "lib/pipeline/layout_stage.h"
#include "lib/pipeline/proposal_stage.h"
#include "lib/pipeline/superpixel_stage.h"
#include "lib/pipeline/unary_models_stage.h"
#include "schemas/dataset.pb.h"
#include "schemas/proposals.pb.h"

namespace hs {
namespace {

using Clock = SteadyClock;

StatusOr<StageDefinition> FeaturesDefinition(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageKey dataset,
                      DatasetStageKey(*context.experiment, context.experiment_dir));
  HS_ASSIGN_OR_RETURN(StageKey layout, LayoutStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey superpixels, SuperpixelsStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey descriptors, DescriptorsStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey proposals, ProposalsStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey candidates, CandidatesStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey truth, GtCuboidsStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey models, UnaryModelsStageKey(context));
  return StageDefinition{"features", kFeaturesCodeVersion, &context.experiment->features(),
                         {dataset, layout, superpixels, descriptors, proposals, candidates, truth,
                          models}};
}

float Sigmoid(float t) { return 1.0f / (1.0f + std::exp(-t)); }

}  // namespace

StatusOr<StageKey> FeaturesStageKey(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageDefinition def, FeaturesDefinition(context));
  return KeyOf(def);
}

StatusOr<StageRunSummary> RunFeaturesStage(const StageContext& context) {
  ArtifactStore& store = *context.store;
  const holiscene::FeaturesConfig& config = context.experiment->features();
  HS_ASSIGN_OR_RETURN(const StageDefinition def, FeaturesDefinition(context));
  const StageKey& dataset = def.inputs[0];
  const StageKey& layout = def.inputs[1];
  const StageKey& superpixels = def.inputs[2];
  const StageKey& descriptors = def.inputs[3];
  const StageKey& proposals = def.inputs[4];
  const StageKey& candidates = def.inputs[5];
  const StageKey& truth = def.inputs[6];
  const StageKey& models = def.inputs[7];
  if (!(config.match_iou() > 0 && config.match_iou() <= 1))
    return Status::InvalidArgument(
        fmt::format("features.match_iou: {} is not in (0, 1]", config.match_iou()));
  if (config.max_candidates() < 0)
    return Status::InvalidArgument(
        fmt::format("features.max_candidates: {} is negative", config.max_candidates()));
  HS_ASSIGN_OR_RETURN(std::optional<StageRunSummary> hit, CacheHit(store, KeyOf(def)));
  if (hit) return *hit;
  for (int i = 0; i < 8; ++i) HS_RETURN_IF_ERROR(RequireComplete(store, def.inputs[i]));
  HS_ASSIGN_OR_RETURN(std::unique_ptr<UnaryScorer> scorer, UnaryScorer::Load(store, models));
  HS_ASSIGN_OR_RETURN(ClassMapIndex class_map,
                      ClassMapIndex::Load(ResolveExperimentPath(
                          context, context.experiment->gt_cuboids().class_map())));
  if (class_map.num_classes() != scorer->num_objects())
    return Status::InvalidArgument(fmt::format(
        "gt_cuboids.class_map: {} classes, the unary models have {}", class_map.num_classes(),
        scorer->num_objects()));
  holiscene::LabelNames label_names;
  HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey("@labels"), &label_names));
  const SegmentationClasses seg_classes = MakeSegmentationClasses(class_map, label_names);
  holiscene::Split split;
  HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey("@split"), &split));
  std::unordered_map<std::string, std::string> split_of;
  for (const std::string& f : split.train()) split_of[f] = "train";
  for (const std::string& f : split.test()) split_of[f] = "test";
  const int max_candidates = config.max_candidates();
  const double match_iou = config.match_iou();
  const int num_objects = scorer->num_objects(), k = scorer->num_segmentation();
  HS_ASSIGN_OR_RETURN(std::vector<std::string> items, ListStageItems(store, dataset));

  std::mutex mutex;
  double total_ms = 0, segmentation_ms = 0;
  int64_t frames_done = 0;
  HS_ASSIGN_OR_RETURN(StageRunSummary summary, RunPerFrameStage(
      store, def, items,
      [&](const std::string& item) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
        const auto t_start = Clock::now();
        holiscene::Frame frame;
        HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey(item), &frame));
        holiscene::RoomLayout room;
        HS_RETURN_IF_ERROR(store.Get(layout.ItemKey(item), &room));
        holiscene::FrameSuperpixels sp;
        HS_RETURN_IF_ERROR(store.Get(superpixels.ItemKey(item), &sp));
        HS_ASSIGN_OR_RETURN(cv::Mat labels, DecodeSuperpixels(sp, superpixels.ItemKey(item)));
        holiscene::FrameDescriptors desc;
        HS_RETURN_IF_ERROR(store.Get(descriptors.ItemKey(item), &desc));
        if (desc.count() != sp.count())
          return Status::Corruption(fmt::format("{}: {} superpixels, the superpixels stage has {}",
                                                descriptors.ItemKey(item), desc.count(), sp.count()));
        holiscene::FrameProposals fp;
        HS_RETURN_IF_ERROR(store.Get(proposals.ItemKey(item), &fp));
        holiscene::FrameCandidates fc;
        HS_RETURN_IF_ERROR(store.Get(candidates.ItemKey(item), &fc));
        holiscene::FrameTruth ft;
        HS_RETURN_IF_ERROR(store.Get(truth.ItemKey(item), &ft));
        const int fold = scorer->FoldOf(item);

        // Superpixel probabilities (the part the stage's budget leaves out).
        const auto t_seg = Clock::now();
        HS_ASSIGN_OR_RETURN(std::vector<float> rows,
                            DecodeDescriptorValues(desc, descriptors.ItemKey(item)));
        std::vector<float> probabilities;
        HS_RETURN_IF_ERROR(scorer->SegmentationProbabilities(fold, rows, desc.count(), &probabilities)
                               .WithContext(descriptors.ItemKey(item)));
        const double seg_ms = MsSince(t_seg);

        auto out = std::make_unique<holiscene::FrameUnaries>();
        out->set_frame_id(item);
        out->set_split(split_of.count(item) ? split_of.at(item) : "");
        // Superpixel pixel accuracy against the grid's labels.
        HS_ASSIGN_OR_RETURN(cv::Mat grid_truth,
                            SegmentationLabelsOnGrid(frame, seg_classes, sp.width(), sp.height()));
        if (!grid_truth.empty()) {
          std::vector<int> argmax(desc.count());
          for (int s = 0; s < desc.count(); ++s) {
            const float* p = &probabilities[static_cast<size_t>(s) * k];
            argmax[s] = static_cast<int>(std::max_element(p, p + k) - p) + 1;
          }
          int64_t correct = 0, labelled = 0;
          for (int y = 0; y < labels.rows; ++y)
            for (int x = 0; x < labels.cols; ++x) {
              const int t = grid_truth.at<uint16_t>(y, x);
              if (t == 0) continue;
              ++labelled;
              correct += argmax[labels.at<int32_t>(y, x)] == t;
            }
          out->set_correct_pixels(correct);
          out->set_labelled_pixels(labelled);
        }

        // Per-cuboid unaries.
        const Eigen::Matrix3d camera_from_room = ToMatrix(room.room_from_camera()).transpose();
        const Intrinsics frame_camera = IntrinsicsOf(frame);
        const int factor = frame.width() / sp.width();
        const Intrinsics grid_camera{frame_camera.fx / factor, frame_camera.fy / factor,
                                     (frame_camera.cx + 0.5) / factor - 0.5,
                                     (frame_camera.cy + 0.5) / factor - 0.5, sp.width(), sp.height()};
        const RoomPlanes planes = RoomPlanesOf(room);
        const auto objects = EvaluatedObjects(ft);
        std::vector<Cuboid> gt;
        for (const auto* o : objects) gt.push_back(CuboidFromProto(o->cuboid()));
        auto fill = [&](const Cuboid& c, holiscene::CuboidUnaries* u) -> Status {
          CuboidToProto(c, u->mutable_cuboid());
          const cv::Mat hull = ProjectedHullMask(c, camera_from_room, grid_camera);
          HS_ASSIGN_OR_RETURN(std::vector<double> avg,
                              AverageOverMask(labels, sp.count(), probabilities, k, hull));
          double background = 0;
          for (int c2 = num_objects; c2 < k; ++c2) background += avg[c2];
          u->add_segmentation(static_cast<float>(background));
          for (int l = 0; l < num_objects; ++l) u->add_segmentation(static_cast<float>(avg[l]));
          const GeometryFeatures g = CuboidGeometryFeatures(c, planes);
          for (double v : g) u->add_geometry_features(static_cast<float>(v));
          for (float v : scorer->GeometryScores(fold, g)) u->add_geometry(v);
          return Status::OK();
        };
        std::unordered_map<int, float> score_of;
        for (int i = 0; i < fc.ranked_size() && i < fc.scores_size(); ++i)
          score_of[fc.ranked(i)] = fc.scores(i);
        const int take = max_candidates > 0 ? std::min(max_candidates, fc.kept_size()) : fc.kept_size();
        for (int i = 0; i < take; ++i) {
          HS_ASSIGN_OR_RETURN(const holiscene::Proposal* p,
                              CandidateProposal(fp, fc.kept(i), candidates.ItemKey(item)));
          holiscene::CuboidUnaries* u = out->add_candidates();
          const Cuboid c = CuboidFromProto(p->cuboid());
          HS_RETURN_IF_ERROR(fill(c, u));
          u->set_proposal(fc.kept(i));
          // The score that chose it: on a training frame the ranker of the folds without it.
          u->set_ranking(score_of.count(fc.kept(i)) ? score_of.at(fc.kept(i)) : 0.0f);
          double best = 0;
          int label = 0;
          for (size_t j = 0; j < gt.size(); ++j) {
            const double iou = IoU3d(c, gt[j]);
            if (iou > best) best = iou, label = iou >= match_iou ? objects[j]->class_id() : 0;
          }
          u->set_best_iou(static_cast<float>(best));
          u->set_true_class(label);
        }
        for (size_t j = 0; j < gt.size(); ++j) {
          holiscene::CuboidUnaries* u = out->add_truth();
          HS_RETURN_IF_ERROR(fill(gt[j], u));
          for (int o = 0; o < ft.objects_size(); ++o)
            if (&ft.objects(o) == objects[j]) u->set_object(o);
          u->set_best_iou(1.0f);
          u->set_true_class(objects[j]->class_id());
        }

        // Scene.
        for (float t : scorer->SceneScores(fold, std::span<const float>(desc.scene().data(), desc.scene_size()))) {
          out->add_scene_scores(t);
          out->add_scene_potential(Sigmoid(t));
        }
        // A type never seen in training is one of "other"'s, when there is an "other".
        const holiscene::UnaryClasses& uc = scorer->classes();
        auto type = uc.scene_index().find(frame.scene_type());
        int true_scene = type == uc.scene_index().end() ? -1 : type->second;
        if (true_scene < 0 && uc.scenes_size() > 0 && uc.scenes(uc.scenes_size() - 1) == "other" &&
            !frame.scene_type().empty())
          true_scene = uc.scenes_size() - 1;
        out->set_true_scene(true_scene);
        {
          std::lock_guard<std::mutex> lock(mutex);
          ++frames_done;
          total_ms += MsSince(t_start);
          segmentation_ms += seg_ms;
        }
        return std::unique_ptr<google::protobuf::Message>(std::move(out));
      },
      context.runner, {{"@classes", &scorer->classes()}}));
  if (frames_done > 0)
    spdlog::info("features: per frame {:.1f} ms, of which superpixel scores {:.1f} ms",
                 total_ms / frames_done, segmentation_ms / frames_done);
  return summary;
}

StatusOr<std::vector<holiscene::FrameUnaries>> ReadFeatureFrames(ArtifactStore& store,
                                                                 const StageKey& features) {
  HS_RETURN_IF_ERROR(RequireComplete(store, features));
  HS_ASSIGN_OR_RETURN(std::vector<std::string> items, ListStageItems(store, features));
  std::vector<holiscene::FrameUnaries> out(items.size());
  for (size_t i = 0; i < items.size(); ++i)
    HS_RETURN_IF_ERROR(store.Get(features.ItemKey(items[i]), &out[i]));
  return out;
}

std::vector<const holiscene::FrameUnaries*> EvalFrames(
    const std::vector<holiscene::FrameUnaries>& frames, const std::string& split) {
  std::vector<const holiscene::FrameUnaries*> out;
  for (const holiscene::FrameUnaries& f : frames)
    if (InEvalSplit(split, f.split())) out.push_back(&f);
  return out;
}

Status CheckCuboidUnaries(const holiscene::CuboidUnaries& u, int classes, const std::string& where) {
  if (u.segmentation_size() != classes + 1 || u.geometry_size() != classes)
    return Status::Corruption(fmt::format("{}: a cuboid has {} segmentation and {} geometry "
                                          "scores, want {} and {}", where, u.segmentation_size(),
                                          u.geometry_size(), classes + 1, classes));
  return Status::OK();
}

}  // namespace hs
