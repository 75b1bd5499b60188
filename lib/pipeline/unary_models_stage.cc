// The unary-models stage. See unary_models_stage.h.
#include "lib/pipeline/unary_models_stage.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "lib/core/stopwatch.h"
#include "lib/core/rng.h"
#include "lib/geometry/iou3d.h"
#include "lib/pipeline/class_map.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/descriptor_stage.h"
#include "lib/pipeline/frame_data.h"
#include "lib/pipeline/gt_cuboids_stage.h"
#include "lib/pipeline/layout_stage.h"
#include "lib/pipeline/model_from.h"
#include "lib/pipeline/proposal_stage.h"
#include "schemas/dataset.pb.h"
#include "schemas/proposals.pb.h"

namespace hs {
namespace {

using Clock = SteadyClock;

StatusOr<StageDefinition> UnaryModelsDefinition(const StageContext& context) {
  const holiscene::UnaryModelsConfig& config = context.experiment->unary_models();
  if (!config.model_from().empty()) {
    HS_ASSIGN_OR_RETURN(std::unique_ptr<OtherExperiment> other,
                        LoadLender(context, "unary_models.model_from", config.model_from(),
                                   "models", [](const holiscene::ExperimentConfig& x) {
                                     return !x.unary_models().model_from().empty();
                                   }));
    HS_ASSIGN_OR_RETURN(StageDefinition from, UnaryModelsDefinition(other->context));
    HS_ASSIGN_OR_RETURN(StageKey class_map, ClassMapKey(context));
    return StageDefinition{"unary-models", kUnaryModelsCodeVersion, &config,
                           {KeyOf(from), class_map}};
  }
  HS_ASSIGN_OR_RETURN(StageKey descriptors, DescriptorsStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey candidates, CandidatesStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey proposals, ProposalsStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey truth, GtCuboidsStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey layout, LayoutStageKey(context));
  HS_ASSIGN_OR_RETURN(StageKey dataset,
                      DatasetStageKey(*context.experiment, context.experiment_dir));
  return StageDefinition{"unary-models", kUnaryModelsCodeVersion, &config,
                         {descriptors, candidates, proposals, truth, layout, dataset,
                          SeedKey(context.experiment->seed())}};
}

// Training rows of one family: features (row-major), a label and the frame of each row.
struct Rows {
  int dims = 0;
  std::vector<float> x;
  std::vector<int> label;
  std::vector<int> frame;  // index into the training frames
  size_t size() const { return label.size(); }
};

// Everything the models learn from, collected once before training.
struct TrainingData {
  std::vector<std::string> frames;  // the training split
  std::vector<int> fold;            // fold of each training frame
  holiscene::UnaryClasses classes;
  Rows segmentation, geometry, scene;
};

// The rows of `rows` whose frame is not in `fold` (all rows for fold -1), at most `max_rows`
// of them, evenly spaced.
std::vector<size_t> RowsOutsideFold(const Rows& rows, const std::vector<int>& fold_of_frame,
                                    int fold, size_t max_rows) {
  std::vector<size_t> in;
  for (size_t i = 0; i < rows.size(); ++i)
    if (fold < 0 || fold_of_frame[rows.frame[i]] != fold) in.push_back(i);
  if (in.size() <= max_rows) return in;
  std::vector<size_t> out;
  for (size_t k = 0; k < max_rows; ++k) out.push_back(in[k * in.size() / max_rows]);
  return out;
}

// The softmax temperature maximising the mean log-probability of the true classes.
double FitTemperature(const std::vector<float>& scores, int classes, const std::vector<int>& truth) {
  const size_t n = truth.size();
  double best_t = 1.0, best_ll = -std::numeric_limits<double>::infinity();
  for (double t = 0.125; t <= 64.0; t *= std::sqrt(2.0)) {
    double ll = 0;
    for (size_t i = 0; i < n; ++i) {
      const float* s = &scores[i * classes];
      double m = -std::numeric_limits<double>::infinity();
      for (int c = 0; c < classes; ++c) m = std::max(m, t * s[c]);
      double z = 0;
      for (int c = 0; c < classes; ++c) z += std::exp(t * s[c] - m);
      ll += t * s[truth[i]] - m - std::log(z);
    }
    if (ll > best_ll) best_ll = ll, best_t = t;
  }
  return best_t;
}

StatusOr<holiscene::UnaryModel> TrainSegmentation(const TrainingData& data, int fold,
                                                  const holiscene::UnaryModelsConfig& config,
                                                  uint64_t seed) {
  const Rows& rows = data.segmentation;
  const std::vector<size_t> use = RowsOutsideFold(rows, data.fold, fold, rows.size());
  std::vector<float> x;
  std::vector<int> y;
  x.reserve(use.size() * rows.dims);
  for (size_t r : use) {
    x.insert(x.end(), rows.x.begin() + r * rows.dims, rows.x.begin() + (r + 1) * rows.dims);
    y.push_back(rows.label[r]);
  }
  LinearSvmOptions options;
  options.c = config.segmentation_c();
  options.balance_classes = true;
  options.dual = config.segmentation_solver() == "dual";
  options.tolerance = options.dual ? 0.1 : 0.01;  // liblinear's defaults for -s 1 and -s 2
  // Raw features: the pooled descriptors share one scale, and standardising the nearly
  // constant ones blows them up (on the demo, 6000 rows: accuracy 0.50 against 0.56, and 46 s
  // against 13 s to train).
  options.standardise = false;
  options.seed = seed;
  HS_ASSIGN_OR_RETURN(holiscene::LinearModel linear, TrainLinearSvm(x, rows.dims, y, options));
  HS_ASSIGN_OR_RETURN(LinearPredictor predictor, LinearPredictor::Create(linear));
  // Calibration on (an even subset of) the training rows, columns in class order.
  const size_t n = std::min<size_t>(use.size(), 20000);
  const int k = data.classes.segmentation_size();
  std::vector<float> rows_sub, scores(n * k, 0.0f);
  std::vector<int> truth(n);
  for (size_t i = 0; i < n; ++i) {
    const size_t r = i * use.size() / n;
    rows_sub.insert(rows_sub.end(), x.begin() + r * rows.dims, x.begin() + (r + 1) * rows.dims);
    truth[i] = y[r] - 1;
  }
  std::vector<float> values(n * predictor.num_classes());
  HS_RETURN_IF_ERROR(predictor.DecisionValues(rows_sub, values));
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < predictor.num_classes(); ++c)
      scores[i * k + predictor.labels()[c] - 1] = values[i * predictor.num_classes() + c];
  // A class without training rows has no column: it keeps a very low score.
  std::vector<uint8_t> present(k, 0);
  for (int label : predictor.labels()) present[label - 1] = 1;
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < k; ++c)
      if (!present[c]) scores[i * k + c] = -10.0f;
  holiscene::UnaryModel model;
  model.set_family("segmentation");
  model.set_fold(fold);
  *model.mutable_linear() = std::move(linear);
  model.mutable_calibration()->set_temperature(FitTemperature(scores, k, truth));
  model.set_train_rows(static_cast<int>(use.size()));
  model.set_c(options.c);
  int correct = 0;
  for (size_t i = 0; i < n; ++i)
    correct += std::max_element(&scores[i * k], &scores[i * k] + k) - &scores[i * k] == truth[i];
  model.set_cv_accuracy(n ? static_cast<double>(correct) / n : 0.0);  // training accuracy
  return model;
}

// A two-class RBF SVM: rows of class `positive` against the rest, C and gamma by grouped
// cross-validation (AUC) on an even subset of its rows.
StatusOr<holiscene::UnaryModel> TrainOneVsRest(const std::string& family, const Rows& rows,
                                               const TrainingData& data, int positive, int fold,
                                               std::span<const double> c_values,
                                               std::span<const double> gamma_values,
                                               const holiscene::UnaryModelsConfig& config,
                                               uint64_t seed) {
  const std::vector<size_t> use =
      RowsOutsideFold(rows, data.fold, fold, static_cast<size_t>(config.max_rows()));
  std::vector<double> x, y;
  std::vector<int> groups;
  int positives = 0;
  for (size_t r : use) {
    for (int j = 0; j < rows.dims; ++j) x.push_back(rows.x[r * rows.dims + j]);
    y.push_back(rows.label[r] == positive ? 1.0 : -1.0);
    positives += rows.label[r] == positive;
    groups.push_back(rows.frame[r]);
  }
  holiscene::UnaryModel model;
  model.set_family(family);
  model.set_class_id(positive);
  model.set_fold(fold);
  model.set_train_rows(static_cast<int>(use.size()));
  if (positives == 0 || positives == static_cast<int>(use.size())) {
    // Nothing to separate: no model; the scorer gives such a class a constant low score.
    spdlog::warn("{} {}: {} of {} rows are positive; no model", family, positive, positives,
                 use.size());
    return model;
  }
  SvmOptions options;
  options.type = SvmType::kCSvc;
  options.balance_classes = true;
  options.seed = seed;
  // Cross-validation rows: an even subset, whole frames kept together by the groups.
  const size_t cv_n = std::min<size_t>(use.size(), config.cv_rows());
  std::vector<double> cx, cy;
  std::vector<int> cg;
  for (size_t k = 0; k < cv_n; ++k) {
    const size_t i = k * use.size() / cv_n;
    cx.insert(cx.end(), x.begin() + i * rows.dims, x.begin() + (i + 1) * rows.dims);
    cy.push_back(y[i]);
    cg.push_back(groups[i]);
  }
  int cv_positives = 0;
  for (double v : cy) cv_positives += v > 0;
  double c = c_values[c_values.size() / 2], gamma = gamma_values[gamma_values.size() / 2];
  if (cv_positives >= 2 && cv_positives + 2 <= static_cast<int>(cv_n)) {
    auto grid = GridSearchSvm(cx, rows.dims, cy, options, c_values, gamma_values,
                              config.cv_folds(), cg);
    if (grid.ok()) {
      c = grid->best().c;
      gamma = grid->best().gamma;
      model.set_cv_auc(grid->best().auc);
      model.set_cv_accuracy(grid->best().accuracy);
    } else {
      spdlog::warn("{} {} fold {}: cross-validation failed ({}); the grid's middle cell is used",
                   family, positive, fold, grid.status().ToString());
    }
  }
  options.c = c;
  options.gamma = gamma;
  HS_ASSIGN_OR_RETURN(holiscene::SvmModel svm, TrainSvm(x, rows.dims, y, options));
  *model.mutable_svm() = std::move(svm);
  model.set_c(c);
  model.set_gamma(gamma);
  return model;
}

StatusOr<TrainingData> CollectTrainingData(const StageContext& context, const StageDefinition& def) {
  ArtifactStore& store = *context.store;
  const holiscene::UnaryModelsConfig& config = context.experiment->unary_models();
  const StageKey& descriptors = def.inputs[0];
  const StageKey& candidates = def.inputs[1];
  const StageKey& proposals = def.inputs[2];
  const StageKey& truth = def.inputs[3];
  const StageKey& layout = def.inputs[4];
  const StageKey& dataset = def.inputs[5];
  TrainingData data;
  holiscene::Split split;
  HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey("@split"), &split));
  data.frames.assign(split.train().begin(), split.train().end());
  if (data.frames.size() < 2)
    return Status::FailedPrecondition(fmt::format(
        "unary-models: {} training frames; need at least 2 (or set unary_models.model_from)",
        data.frames.size()));
  const int folds = std::min<int>(config.folds(), static_cast<int>(data.frames.size()));
  const holiscene::FoldAssignment assignment =
      AssignFrameFolds(data.frames, folds, context.experiment->seed(), "unary-folds");
  for (const std::string& f : data.frames) data.fold.push_back(assignment.fold_of_frame().at(f));

  // Label spaces.
  HS_ASSIGN_OR_RETURN(ClassMapIndex class_map,
                      ClassMapIndex::Load(ResolveExperimentPath(
                          context, context.experiment->gt_cuboids().class_map())));
  for (int l = 1; l <= class_map.num_classes(); ++l) data.classes.add_objects(class_map.ClassName(l));
  for (const std::string& n : data.classes.objects()) data.classes.add_segmentation(n);
  for (const char* n : {"floor", "wall", "ceiling", "other"}) data.classes.add_segmentation(n);
  const int num_objects = class_map.num_classes();
  const int num_segmentation = data.classes.segmentation_size();

  // Pass 1 over the training frames' descriptors: superpixel weights, scene types.
  struct Labelled {
    int frame, superpixel;
    double pixels;
  };
  std::vector<Labelled> labelled;
  std::map<std::string, int> type_count;
  std::vector<std::string> type_of_frame(data.frames.size());
  std::vector<std::vector<float>> scene_rows(data.frames.size());
  for (size_t f = 0; f < data.frames.size(); ++f) {
    holiscene::FrameDescriptors d;
    HS_RETURN_IF_ERROR(store.Get(descriptors.ItemKey(data.frames[f]), &d));
    if (d.pixels_size() != d.count() || d.label_size() != d.count())
      return Status::Corruption(descriptors.ItemKey(data.frames[f]) + ": per-superpixel sizes disagree");
    for (int s = 0; s < d.count(); ++s)
      if (d.label(s) > 0) labelled.push_back({static_cast<int>(f), s, static_cast<double>(d.pixels(s))});
    type_of_frame[f] = d.scene_type();
    ++type_count[d.scene_type()];
    scene_rows[f].assign(d.scene().begin(), d.scene().end());
    data.scene.dims = d.scene_size();
    data.segmentation.dims = d.dims();
  }
  if (labelled.empty())
    return Status::FailedPrecondition(
        "unary-models: no labelled superpixel in the training frames (the frames have no labels)");

  // Systematic sampling proportional to pixels: draws u0 + k W / N over the cumulative weights.
  {
    double total = 0;
    for (const Labelled& l : labelled) total += l.pixels;
    const int n = config.segmentation_samples();
    Rng rng = FrameRng(context.experiment->seed(), "segmentation-samples", "");
    const double step = total / n;
    double next = rng.Uniform() * step, acc = 0;
    std::vector<std::vector<int>> chosen(data.frames.size());  // per frame, superpixel draws
    for (const Labelled& l : labelled) {
      acc += l.pixels;
      while (next < acc) {
        chosen[l.frame].push_back(l.superpixel);
        next += step;
      }
    }
    Rows& rows = data.segmentation;
    for (size_t f = 0; f < data.frames.size(); ++f) {
      if (chosen[f].empty()) continue;
      holiscene::FrameDescriptors d;
      HS_RETURN_IF_ERROR(store.Get(descriptors.ItemKey(data.frames[f]), &d));
      if (d.dims() != rows.dims)
        return Status::Corruption(fmt::format("{}: {} values per superpixel, other frames have {}",
                                              descriptors.ItemKey(data.frames[f]), d.dims(), rows.dims));
      HS_ASSIGN_OR_RETURN(std::vector<float> values,
                          DecodeDescriptorValues(d, descriptors.ItemKey(data.frames[f])));
      for (int s : chosen[f]) {
        rows.x.insert(rows.x.end(), values.begin() + static_cast<size_t>(s) * rows.dims,
                      values.begin() + static_cast<size_t>(s + 1) * rows.dims);
        rows.label.push_back(d.label(s));
        rows.frame.push_back(static_cast<int>(f));
      }
    }
    (void)num_segmentation;
  }

  // Scene types: those with enough training frames, by count (then name), then "other".
  {
    std::vector<std::pair<int, std::string>> by_count;
    for (const auto& [type, count] : type_count) by_count.push_back({-count, type});
    std::sort(by_count.begin(), by_count.end());
    bool other = false;
    for (const auto& [neg, type] : by_count) {
      if (-neg >= config.min_scene_frames() && type != "other") {
        (*data.classes.mutable_scene_index())[type] = data.classes.scenes_size();
        data.classes.add_scenes(type);
      } else {
        other = true;
      }
    }
    if (other) {
      const int index = data.classes.scenes_size();
      data.classes.add_scenes("other");
      for (const auto& [neg, type] : by_count)
        if (!data.classes.scene_index().contains(type))
          (*data.classes.mutable_scene_index())[type] = index;
    }
    for (size_t f = 0; f < data.frames.size(); ++f) {
      data.scene.x.insert(data.scene.x.end(), scene_rows[f].begin(), scene_rows[f].end());
      data.scene.label.push_back(data.classes.scene_index().at(type_of_frame[f]));
      data.scene.frame.push_back(static_cast<int>(f));
    }
  }

  // Geometry rows: the evaluated truth, and candidates matched to it or not.
  {
    Rows& rows = data.geometry;
    rows.dims = kNumGeometryFeatures;
    const double match_iou = context.experiment->features().match_iou();
    for (size_t f = 0; f < data.frames.size(); ++f) {
      const std::string& item = data.frames[f];
      holiscene::FrameTruth ft;
      HS_RETURN_IF_ERROR(store.Get(truth.ItemKey(item), &ft));
      holiscene::RoomLayout room;
      HS_RETURN_IF_ERROR(store.Get(layout.ItemKey(item), &room));
      const RoomPlanes planes = RoomPlanesOf(room);
      std::vector<Cuboid> gt;
      std::vector<int> gt_class;
      for (const holiscene::GroundTruthObject* o : EvaluatedObjects(ft)) {
        if (o->class_id() < 1 || o->class_id() > num_objects) continue;
        gt.push_back(CuboidFromProto(o->cuboid()));
        gt_class.push_back(o->class_id());
      }
      auto add = [&](const Cuboid& c, int label) {
        const GeometryFeatures g = CuboidGeometryFeatures(c, planes);
        for (double v : g) rows.x.push_back(static_cast<float>(v));
        rows.label.push_back(label);
        rows.frame.push_back(static_cast<int>(f));
      };
      for (size_t i = 0; i < gt.size(); ++i) add(gt[i], gt_class[i]);
      if (config.candidates_per_frame() == 0) continue;
      holiscene::FrameCandidates fc;
      HS_RETURN_IF_ERROR(store.Get(candidates.ItemKey(item), &fc));
      holiscene::FrameProposals fp;
      HS_RETURN_IF_ERROR(store.Get(proposals.ItemKey(item), &fp));
      std::vector<std::pair<Cuboid, int>> matched, background;
      for (int index : fc.kept()) {
        HS_ASSIGN_OR_RETURN(const holiscene::Proposal* p,
                            CandidateProposal(fp, index, candidates.ItemKey(item)));
        const Cuboid c = CuboidFromProto(p->cuboid());
        double best = 0;
        int label = 0;
        for (size_t i = 0; i < gt.size(); ++i) {
          const double iou = IoU3d(c, gt[i]);
          if (iou > best) best = iou, label = iou >= match_iou ? gt_class[i] : 0;
        }
        (label > 0 ? matched : background).push_back({c, label});
      }
      const size_t want = config.candidates_per_frame();
      const size_t take_matched = std::min(matched.size(), (want + 1) / 2);
      const size_t take_background = std::min(background.size(), want - take_matched);
      for (size_t k = 0; k < take_matched; ++k) {
        const auto& [c, label] = matched[k * matched.size() / take_matched];
        add(c, label);
      }
      for (size_t k = 0; k < take_background; ++k) {
        const auto& [c, label] = background[k * background.size() / take_background];
        add(c, label);
      }
    }
  }

  spdlog::info("unary-models: {} training frames in {} folds; {} superpixel rows ({} dims), {} "
               "geometry rows, {} scene rows over {} types",
               data.frames.size(), folds, data.segmentation.size(), data.segmentation.dims,
               data.geometry.size(), data.scene.size(), data.classes.scenes_size());
  return data;
}

struct ModelSpec {
  std::string family;
  int class_id = 0;
  int fold = -1;
};

// "geometry-07-f2" -> {geometry, 7, 2}.
StatusOr<ModelSpec> ParseModelItem(const std::string& item) {
  ModelSpec spec;
  const size_t a = item.find('-'), b = item.rfind('-');
  if (a == std::string::npos || b == a)
    return Status::InvalidArgument("unary-models: bad model item " + item);
  spec.family = item.substr(0, a);
  spec.class_id = std::stoi(item.substr(a + 1, b - a - 1));
  const std::string fold = item.substr(b + 1);
  spec.fold = fold == "all" ? -1 : std::stoi(fold.substr(1));
  return spec;
}

}  // namespace

RoomPlanes RoomPlanesOf(const holiscene::RoomLayout& layout) {
  RoomPlanes room;
  room.floor_height = layout.floor_height();
  for (const holiscene::WallPlane& w : layout.walls())
    room.walls.emplace_back(Eigen::Vector3d(w.normal().x(), w.normal().y(), w.normal().z()),
                            w.offset());
  return room;
}

std::string UnaryModelItem(const std::string& family, int class_id, int fold) {
  return fmt::format("{}-{:02d}-{}", family, class_id, fold < 0 ? std::string("all") : fmt::format("f{}", fold));
}

StatusOr<StageKey> UnaryModelsStageKey(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageDefinition def, UnaryModelsDefinition(context));
  return KeyOf(def);
}

StatusOr<StageRunSummary> RunUnaryModelsStage(const StageContext& context) {
  ArtifactStore& store = *context.store;
  const holiscene::UnaryModelsConfig& config = context.experiment->unary_models();
  HS_ASSIGN_OR_RETURN(const StageDefinition def, UnaryModelsDefinition(context));
  HS_ASSIGN_OR_RETURN(std::optional<StageRunSummary> hit, CacheHit(store, KeyOf(def)));
  if (hit) return *hit;
  RunnerOptions runner = context.runner;
  runner.batch_items = 1;  // every model commits when trained

  if (!config.model_from().empty()) {
    const StageKey& from = def.inputs[0];
    if (!RequireComplete(store, from).ok())
      return Status::FailedPrecondition(fmt::format(
          "unary_models.model_from: the unary models of {} ({}) are not in the store: run "
          "hs-train-svm on that experiment first", config.model_from(), from.ToString()));
    holiscene::UnaryClasses classes;
    HS_RETURN_IF_ERROR(store.Get(from.ItemKey("@classes"), &classes));
    HS_ASSIGN_OR_RETURN(ClassMapIndex class_map,
                        ClassMapIndex::Load(ResolveExperimentPath(
                            context, context.experiment->gt_cuboids().class_map())));
    bool same = classes.objects_size() == class_map.num_classes();
    for (int l = 1; same && l <= class_map.num_classes(); ++l)
      same = classes.objects(l - 1) == class_map.ClassName(l);
    if (!same)
      return Status::InvalidArgument(fmt::format(
          "unary_models.model_from: {} was trained on other object classes than "
          "gt_cuboids.class_map's", config.model_from()));
    HS_ASSIGN_OR_RETURN(std::vector<std::string> items, ListStageItems(store, from));
    holiscene::FoldAssignment no_folds;
    spdlog::info("unary-models: the {} models of {} (from {})", items.size(), from.ToString(),
                 config.model_from());
    return RunPerFrameStage(
        store, def, items,
        [&](const std::string& item) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
          auto model = std::make_unique<holiscene::UnaryModel>();
          HS_RETURN_IF_ERROR(store.Get(from.ItemKey(item), model.get()));
          return std::unique_ptr<google::protobuf::Message>(std::move(model));
        },
        runner, {{"@classes", &classes}, {"@folds", &no_folds}});
  }

  if (config.segmentation_solver() != "dual" && config.segmentation_solver() != "primal")
    return Status::InvalidArgument(fmt::format(
        "unary_models.segmentation_solver: \"{}\" is neither \"dual\" nor \"primal\"",
        config.segmentation_solver()));
  // The grids, checked before anything runs.
  for (const auto* field : {&config.geometry_c_values(), &config.geometry_gamma_values(),
                            &config.scene_c_values(), &config.scene_gamma_values()})
    for (int i = 0; i < field->size(); ++i)
      if (!(field->Get(i) > 0 && std::isfinite(field->Get(i)))) {
        const char* name = field == &config.geometry_c_values()       ? "geometry_c_values"
                           : field == &config.geometry_gamma_values() ? "geometry_gamma_values"
                           : field == &config.scene_c_values()        ? "scene_c_values"
                                                                      : "scene_gamma_values";
        return Status::InvalidArgument(fmt::format("unary_models.{}[{}]: {} is not a finite value > 0",
                                                   name, i, field->Get(i)));
      }
  for (const StageKey& key : def.inputs)
    if (key.stage != "seed") HS_RETURN_IF_ERROR(RequireComplete(store, key));
  HS_ASSIGN_OR_RETURN(const TrainingData data, CollectTrainingData(context, def));
  std::vector<double> geometry_c(config.geometry_c_values().begin(), config.geometry_c_values().end());
  std::vector<double> geometry_gamma(config.geometry_gamma_values().begin(),
                                     config.geometry_gamma_values().end());
  std::vector<double> scene_c(config.scene_c_values().begin(), config.scene_c_values().end());
  std::vector<double> scene_gamma(config.scene_gamma_values().begin(), config.scene_gamma_values().end());
  if (geometry_c.empty()) geometry_c = {0.3, 1, 3};
  if (geometry_gamma.empty()) geometry_gamma = {0.03, 0.1, 0.3};
  if (scene_c.empty()) scene_c = {2};
  if (scene_gamma.empty()) scene_gamma = {0.0003, 0.001, 0.003};

  const int folds = *std::max_element(data.fold.begin(), data.fold.end()) + 1;
  std::vector<std::string> items;
  for (int fold = -1; fold < folds; ++fold) {
    items.push_back(UnaryModelItem("segmentation", 0, fold));
    for (int l = 1; l <= data.classes.objects_size(); ++l)
      items.push_back(UnaryModelItem("geometry", l, fold));
    for (int s = 0; s < data.classes.scenes_size(); ++s)
      items.push_back(UnaryModelItem("scene", s, fold));
  }
  holiscene::FoldAssignment assignment;
  assignment.set_folds(folds);
  for (size_t f = 0; f < data.frames.size(); ++f)
    (*assignment.mutable_fold_of_frame())[data.frames[f]] = data.fold[f];
  const uint64_t seed = context.experiment->seed();
  return RunPerFrameStage(
      store, def, items,
      [&](const std::string& item) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
        HS_ASSIGN_OR_RETURN(const ModelSpec spec, ParseModelItem(item));
        const auto t0 = Clock::now();
        holiscene::UnaryModel model;
        if (spec.family == "segmentation") {
          HS_ASSIGN_OR_RETURN(model, TrainSegmentation(data, spec.fold, config, seed));
        } else if (spec.family == "geometry") {
          HS_ASSIGN_OR_RETURN(model, TrainOneVsRest("geometry", data.geometry, data, spec.class_id,
                                                    spec.fold, geometry_c, geometry_gamma, config,
                                                    seed));
        } else if (spec.family == "scene") {
          HS_ASSIGN_OR_RETURN(model, TrainOneVsRest("scene", data.scene, data, spec.class_id,
                                                    spec.fold, scene_c, scene_gamma, config, seed));
        } else {
          return Status::InvalidArgument("unary-models: no family \"" + spec.family + "\"");
        }
        for (size_t f = 0; f < data.frames.size(); ++f)
          if (spec.fold < 0 || data.fold[f] != spec.fold) model.add_frames(data.frames[f]);
        model.set_train_frames(model.frames_size());
        spdlog::info("unary-models: {} trained in {:.1f} s", item, SecondsSince(t0));
        return std::unique_ptr<google::protobuf::Message>(
            std::make_unique<holiscene::UnaryModel>(std::move(model)));
      },
      runner, {{"@classes", &data.classes}, {"@folds", &assignment}});
}

StatusOr<LearnerComparison> CompareSegmentationLearners(const StageContext& context, int rows) {
  HS_ASSIGN_OR_RETURN(const StageDefinition def, UnaryModelsDefinition(context));
  if (!context.experiment->unary_models().model_from().empty())
    return Status::FailedPrecondition("unary_models.model_from: no training rows here");
  for (const StageKey& key : def.inputs)
    if (key.stage != "seed") HS_RETURN_IF_ERROR(RequireComplete(*context.store, key));
  HS_ASSIGN_OR_RETURN(const TrainingData data, CollectTrainingData(context, def));
  const Rows& all = data.segmentation;
  std::vector<size_t> train_rows, test_rows;
  for (size_t i = 0; i < all.size(); ++i)
    (data.fold[all.frame[i]] == 0 ? test_rows : train_rows).push_back(i);
  auto even = [](const std::vector<size_t>& v, size_t k) {
    if (v.size() <= k) return v;
    std::vector<size_t> out;
    for (size_t i = 0; i < k; ++i) out.push_back(v[i * v.size() / k]);
    return out;
  };
  train_rows = even(train_rows, rows);
  test_rows = even(test_rows, rows);
  LearnerComparison out;
  out.train_rows = static_cast<int>(train_rows.size());
  out.test_rows = static_cast<int>(test_rows.size());
  out.dims = all.dims;
  std::vector<float> xf, tf;
  std::vector<double> xd, td, yd;
  std::vector<int> yi;
  for (size_t r : train_rows) {
    xf.insert(xf.end(), all.x.begin() + r * all.dims, all.x.begin() + (r + 1) * all.dims);
    yi.push_back(all.label[r]);
    yd.push_back(all.label[r]);
  }
  for (size_t r : test_rows) tf.insert(tf.end(), all.x.begin() + r * all.dims, all.x.begin() + (r + 1) * all.dims);
  xd.assign(xf.begin(), xf.end());
  td.assign(tf.begin(), tf.end());

  auto t0 = Clock::now();
  LinearSvmOptions linear_options;
  linear_options.c = context.experiment->unary_models().segmentation_c();
  linear_options.dual = context.experiment->unary_models().segmentation_solver() == "dual";
  linear_options.tolerance = linear_options.dual ? 0.1 : 0.01;
  linear_options.standardise = false;
  linear_options.seed = context.experiment->seed();
  HS_ASSIGN_OR_RETURN(holiscene::LinearModel linear, TrainLinearSvm(xf, all.dims, yi, linear_options));
  out.liblinear_seconds = SecondsSince(t0);
  HS_ASSIGN_OR_RETURN(LinearPredictor lp, LinearPredictor::Create(linear));
  std::vector<float> values(test_rows.size() * lp.num_classes());
  t0 = Clock::now();
  HS_RETURN_IF_ERROR(lp.DecisionValues(tf, values));
  out.liblinear_predict_ms_per_row = 1000 * SecondsSince(t0) / std::max<size_t>(1, test_rows.size());
  int correct = 0;
  for (size_t i = 0; i < test_rows.size(); ++i) {
    const float* v = &values[i * lp.num_classes()];
    correct += lp.labels()[std::max_element(v, v + lp.num_classes()) - v] == all.label[test_rows[i]];
  }
  out.liblinear_accuracy = test_rows.empty() ? 0 : static_cast<double>(correct) / test_rows.size();

  SvmOptions svm_options;
  svm_options.type = SvmType::kCSvc;
  svm_options.balance_classes = true;
  t0 = Clock::now();
  HS_ASSIGN_OR_RETURN(holiscene::SvmModel svm, TrainSvm(xd, all.dims, yd, svm_options));
  out.libsvm_seconds = SecondsSince(t0);
  HS_ASSIGN_OR_RETURN(SvmPredictor sp, SvmPredictor::Create(svm));
  correct = 0;
  t0 = Clock::now();
  for (size_t i = 0; i < test_rows.size(); ++i)
    correct += sp.Predict(std::span<const double>(td).subspan(i * all.dims, all.dims)) ==
               all.label[test_rows[i]];
  out.libsvm_predict_ms_per_row = 1000 * SecondsSince(t0) / std::max<size_t>(1, test_rows.size());
  out.libsvm_accuracy = test_rows.empty() ? 0 : static_cast<double>(correct) / test_rows.size();
  return out;
}

// --- UnaryScorer ---

StatusOr<std::unique_ptr<UnaryScorer>> UnaryScorer::Load(ArtifactStore& store, const StageKey& models) {
  HS_RETURN_IF_ERROR(RequireComplete(store, models));
  std::unique_ptr<UnaryScorer> scorer(new UnaryScorer());
  HS_RETURN_IF_ERROR(store.Get(models.ItemKey("@classes"), &scorer->classes_));
  holiscene::FoldAssignment folds;
  HS_RETURN_IF_ERROR(store.Get(models.ItemKey("@folds"), &folds));
  for (const auto& [frame, fold] : folds.fold_of_frame()) scorer->fold_of_frame_[frame] = fold;
  HS_ASSIGN_OR_RETURN(std::vector<std::string> items, ListStageItems(store, models));
  const int objects = scorer->num_objects(), scenes = scorer->num_scenes();
  for (const std::string& item : items) {
    holiscene::UnaryModel m;
    HS_RETURN_IF_ERROR(store.Get(models.ItemKey(item), &m));
    const std::string where = models.ItemKey(item);
    std::unique_ptr<SvmPredictor> svm;
    if (m.has_svm()) {
      auto p = SvmPredictor::Create(m.svm());
      if (!p.ok()) return p.status().WithContext(where);
      svm = std::make_unique<SvmPredictor>(std::move(*p));
    }
    if (m.family() == "segmentation") {
      auto p = LinearPredictor::Create(m.linear());
      if (!p.ok()) return p.status().WithContext(where);
      Segmentation& s = scorer->segmentation_[m.fold()];
      s.predictor = std::make_unique<LinearPredictor>(std::move(*p));
      s.column_of_class.assign(scorer->num_segmentation() + 1, -1);
      for (int c = 0; c < s.predictor->num_classes(); ++c) {
        const int label = s.predictor->labels()[c];
        if (label < 1 || label > scorer->num_segmentation())
          return Status::Corruption(fmt::format("{}: class {} is not a segmentation class", where, label));
        s.column_of_class[label] = c;
      }
      s.temperature = m.calibration().temperature();
      if (!(s.temperature > 0))
        return Status::Corruption(where + ": calibration.temperature is not > 0");
    } else if (m.family() == "geometry" || m.family() == "scene") {
      const bool geometry = m.family() == "geometry";
      auto& table = geometry ? scorer->geometry_[m.fold()] : scorer->scene_[m.fold()];
      table.resize(geometry ? objects : scenes);
      const int index = geometry ? m.class_id() - 1 : m.class_id();
      if (index < 0 || index >= static_cast<int>(table.size()))
        return Status::Corruption(fmt::format("{}: class {} is out of range", where, m.class_id()));
      table[index] = std::move(svm);
    } else {
      return Status::Corruption(fmt::format("{}: unknown family \"{}\"", where, m.family()));
    }
  }
  if (!scorer->segmentation_.count(-1))
    return Status::Corruption(models.ToString() + ": no segmentation model of the whole split");
  return scorer;
}

int UnaryScorer::FoldOf(const std::string& frame) const {
  auto it = fold_of_frame_.find(frame);
  return it == fold_of_frame_.end() ? -1 : it->second;
}

Status UnaryScorer::SegmentationProbabilities(int fold, std::span<const float> rows, int count,
                                              std::vector<float>* probabilities) const {
  auto it = segmentation_.find(fold);
  if (it == segmentation_.end()) it = segmentation_.find(-1);
  const Segmentation& s = it->second;
  const int k = num_segmentation(), m = s.predictor->num_classes();
  std::vector<float> values(static_cast<size_t>(count) * m);
  HS_RETURN_IF_ERROR(s.predictor->DecisionValues(rows, values));
  probabilities->assign(static_cast<size_t>(count) * k, 0.0f);
  std::vector<double> z(k);
  for (int i = 0; i < count; ++i) {
    double top = -std::numeric_limits<double>::infinity();
    for (int c = 0; c < k; ++c) {
      const int col = s.column_of_class[c + 1];
      z[c] = s.temperature * (col >= 0 ? values[static_cast<size_t>(i) * m + col] : -10.0);
      top = std::max(top, z[c]);
    }
    double sum = 0;
    for (int c = 0; c < k; ++c) sum += (z[c] = std::exp(z[c] - top));
    for (int c = 0; c < k; ++c) (*probabilities)[static_cast<size_t>(i) * k + c] = static_cast<float>(z[c] / sum);
  }
  return Status::OK();
}

namespace {
// The models of `fold`, or of the whole split when the fold has none.
template <typename Table>
const typename Table::mapped_type* ForFold(const Table& table, int fold) {
  auto it = table.find(fold);
  if (it == table.end()) it = table.find(-1);
  return it == table.end() ? nullptr : &it->second;
}
// A class with no model (no positive training rows) scores this, below any real score.
constexpr float kNoModelScore = -10.0f;
}  // namespace

std::vector<float> UnaryScorer::GeometryScores(int fold, const GeometryFeatures& features) const {
  std::vector<float> out(num_objects(), kNoModelScore);
  const auto* models = ForFold(geometry_, fold);
  if (!models) return out;
  const std::span<const double> row(features.data(), features.size());
  for (size_t l = 0; l < models->size(); ++l)
    if ((*models)[l]) out[l] = static_cast<float>((*models)[l]->BinaryDecisionValue(row, 1));
  return out;
}

std::vector<float> UnaryScorer::SceneScores(int fold, std::span<const float> descriptor) const {
  std::vector<float> out(num_scenes(), kNoModelScore);
  const auto* models = ForFold(scene_, fold);
  if (!models) return out;
  const std::vector<double> row(descriptor.begin(), descriptor.end());
  for (size_t s = 0; s < models->size(); ++s)
    if ((*models)[s] && (*models)[s]->num_features() == static_cast<int>(row.size()))
      out[s] = static_cast<float>((*models)[s]->BinaryDecisionValue(row, 1));
  return out;
}

}  // namespace hs
