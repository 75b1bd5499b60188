#include "lib/pipeline/crf_evaluation.h"

#include <map>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "lib/pipeline/crf_stage.h"
#include "lib/pipeline/features_stage.h"
#include "lib/pipeline/frame_data.h"

namespace hs {
namespace {

// The paper's Table 1 (NYUv2, ground-truth cuboids): objects / scenes, where it gives a figure.
// Rows without a scene variable have no scene figure; those with scene appearance but no
// scene-object potential print scene appearance only's 55.20 (nothing else touches the scene).
struct PaperRow {
  std::optional<double> objects, scenes;
};
const PaperRow* PaperTable1(const std::string& name) {
  static const std::map<std::string, PaperRow> figures = {
      {"scene appearance only", {std::nullopt, 0.5520}},
      {"segmentation only", {0.5446, std::nullopt}},
      {"geometry only", {0.4285, std::nullopt}},
      {"seg. + geo.", {0.5902, std::nullopt}},
      {"app. + scene-obj", {0.5587, 0.5749}},
      {"app. + obj-obj", {0.5449, 0.5520}},
      {"app. + obj-spa", {0.5561, 0.5520}},
      {"unaries + scene-obj", {0.6000, 0.5765}},
      {"unaries + obj-obj", {0.5892, 0.5520}},
      {"unaries + obj-spa", {0.5941, 0.5520}},
      {"unaries + scene-obj + obj-obj", {0.6013, 0.5856}},
      {"unaries + scene-obj + obj-spa", {0.6033, 0.5810}},
      {"unaries + obj-obj + obj-spa", {0.5928, 0.5520}},
      {"all combined", {0.6049, 0.5872}}};
  auto it = figures.find(name);
  return it == figures.end() ? nullptr : &it->second;
}

std::optional<double> PaperObjects(const std::string& name) {
  const PaperRow* row = PaperTable1(name);
  return row ? row->objects : std::nullopt;
}

std::optional<double> PaperScenes(const std::string& name) {
  const PaperRow* row = PaperTable1(name);
  return row ? row->scenes : std::nullopt;
}

}  // namespace

StatusOr<Table1> EvaluateTable1(const StageContext& context) {
  ArtifactStore& store = *context.store;
  Table1 table;
  HS_ASSIGN_OR_RETURN(table.split, EvalSplit(context));
  HS_ASSIGN_OR_RETURN(const CrfStageKeys keys, CrfKeys(context));
  HS_ASSIGN_OR_RETURN(std::vector<holiscene::FrameUnaries> frames,
                      ReadFeatureFrames(store, keys.features));
  const std::vector<const holiscene::FrameUnaries*> eval = EvalFrames(frames, table.split);
  table.frames = static_cast<int>(eval.size());
  holiscene::UnaryClasses classes;
  HS_RETURN_IF_ERROR(store.Get(keys.features.ItemKey("@classes"), &classes));
  table.classes.assign(classes.objects().begin(), classes.objects().end());
  table.scenes.assign(classes.scenes().begin(), classes.scenes().end());
  const int n_classes = classes.objects_size(), n_scenes = classes.scenes_size();
  for (const CrfStageKeys::Entry& e : keys.configurations) {
    const crf::Configuration& config = e.configuration;
    if (config.on_candidates) continue;
    if (!RequireComplete(store, e.scores).ok())
      return Status::FailedPrecondition(fmt::format(
          "crf-scores \"{}\" ({}) is not complete: run hs-train-crf and hs-score first", config.name,
          e.scores.ToString()));
    holiscene::CrfModel model;
    HS_RETURN_IF_ERROR(store.Get(e.model.ItemKey("model"), &model));
    Table1Row row;
    row.name = config.name;
    row.paper_objects = PaperObjects(config.name);
    row.paper_scenes = PaperScenes(config.name);
    row.weight_names.assign(model.weight_names().begin(), model.weight_names().end());
    row.weights.assign(model.weights().begin(), model.weights().end());
    row.c = model.c();
    row.epsilon = model.epsilon();
    row.iterations = model.curve_size();
    row.converged = model.converged();
    int correct = 0, scenes_right = 0;
    if (config.HasObjectVariables())
      row.object_confusion.assign(n_classes + 1, std::vector<int>(n_classes + 1, 0));
    if (config.HasSceneVariable())
      row.scene_confusion.assign(n_scenes, std::vector<int>(n_scenes, 0));
    for (const holiscene::FrameUnaries* f : eval) {
      holiscene::FrameLabels labels;
      const std::string key = e.scores.ItemKey(f->frame_id());
      HS_RETURN_IF_ERROR(store.Get(key, &labels));
      if (labels.results_size() != 1)
        return Status::Corruption(fmt::format("{}: {} results for a truth configuration", key,
                                              labels.results_size()));
      const holiscene::LabelsAtK& r = labels.results(0);
      if (r.labels_size() != r.objects_size())
        return Status::Corruption(key + ": labels and objects of different counts");
      ++row.scenes_solved;
      row.certified += r.certified();
      for (int i = 0; i < r.labels_size(); ++i) {
        if (r.objects(i) < 0 || r.objects(i) >= f->truth_size())
          return Status::Corruption(fmt::format("{}: object {} is not a ground-truth cuboid", key,
                                                r.objects(i)));
        ++row.cuboids;
        const int truth = f->truth(r.objects(i)).true_class();
        correct += r.labels(i) == truth;
        if (!row.object_confusion.empty() && truth >= 0 && truth <= n_classes &&
            r.labels(i) >= 0 && r.labels(i) <= n_classes)
          ++row.object_confusion[truth][r.labels(i)];
      }
      if (config.HasSceneVariable() && f->true_scene() >= 0) {
        ++row.scene_frames;
        scenes_right += r.scene() == f->true_scene();
        if (f->true_scene() < n_scenes && r.scene() >= 0 && r.scene() < n_scenes)
          ++row.scene_confusion[f->true_scene()][r.scene()];
      }
    }
    if (config.HasObjectVariables() && row.cuboids > 0) row.objects = double(correct) / row.cuboids;
    if (config.HasSceneVariable() && row.scene_frames > 0)
      row.scenes = double(scenes_right) / row.scene_frames;
    table.rows.push_back(std::move(row));
  }
  if (table.rows.empty())
    return Status::InvalidArgument("crf: the experiment has no configuration on \"truth\"");
  return table;
}

std::string ToJson(const Table1& table) {
  using nlohmann::json;
  auto optional = [](const std::optional<double>& v) { return v ? json(*v) : json(nullptr); };
  json rows = json::array();
  for (const Table1Row& r : table.rows) {
    json weights = json::object();
    for (size_t i = 0; i < r.weights.size() && i < r.weight_names.size(); ++i)
      weights[r.weight_names[i]] = r.weights[i];
    rows.push_back({{"name", r.name},
                    {"objects", optional(r.objects)},
                    {"scenes", optional(r.scenes)},
                    {"paper", {{"objects", optional(r.paper_objects)},
                               {"scenes", optional(r.paper_scenes)}}},
                    {"cuboids", r.cuboids},
                    {"scene_frames", r.scene_frames},
                    {"certified", r.scenes_solved > 0 ? double(r.certified) / r.scenes_solved : 0.0},
                    {"weights", weights},
                    {"c", r.c},
                    {"epsilon", r.epsilon},
                    {"iterations", r.iterations},
                    {"converged", r.converged}});
  }
  json j = {{"split", table.split}, {"frames", table.frames}, {"configs", rows},
            {"classes", table.classes}, {"scenes", table.scenes}};
  // The confusion matrices of the fullest row.
  const Table1Row* full = table.rows.empty() ? nullptr : &table.rows.back();
  for (const Table1Row& r : table.rows)
    if (r.name == "all combined") full = &r;
  if (full != nullptr) {
    json confusion = {{"configuration", full->name}};
    if (!full->object_confusion.empty()) {
      // Rows: the true classes 1..C; columns: background, then the classes.
      json matrix = json::array();
      for (size_t t = 1; t < full->object_confusion.size(); ++t) matrix.push_back(full->object_confusion[t]);
      std::vector<std::string> predicted = {"background"};
      predicted.insert(predicted.end(), table.classes.begin(), table.classes.end());
      confusion["objects"] = {{"classes", table.classes}, {"predicted", predicted}, {"matrix", matrix}};
    }
    if (!full->scene_confusion.empty())
      confusion["scenes"] = {{"classes", table.scenes}, {"predicted", table.scenes},
                             {"matrix", full->scene_confusion}};
    j["confusion"] = confusion;
  }
  return j.dump(2);
}

}  // namespace hs
