#include "lib/pipeline/metrics_stage.h"

#include <filesystem>
#include <functional>
#include <map>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "lib/core/stopwatch.h"
#include "lib/io/fingerprint.h"
#include "lib/pipeline/boundary_stage.h"
#include "lib/pipeline/crf_evaluation.h"
#include "lib/pipeline/crf_stage.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/detection_evaluation.h"
#include "lib/pipeline/evaluate.h"
#include "lib/pipeline/features_stage.h"
#include "lib/pipeline/gt_cuboids_stage.h"
#include "lib/pipeline/layout_stage.h"
#include "lib/pipeline/model_from.h"
#include "lib/pipeline/proposal_stage.h"
#include "lib/pipeline/unary_evaluation.h"
#include "schemas/crf.pb.h"

namespace hs {
namespace {

// Bump an evaluation's version when what it computes or prints changes.
const std::map<std::string, int>& CodeVersions() {
  static const std::map<std::string, int> versions = {
      {"layout", 2},  {"gt-fit", 1}, {"boundaries", 1}, {"proposals", 3},
      {"recall", 1},  {"unaries", 2}, {"table1", 2},    {"detect", 3},
      {"per-class", 4}, {"ap", 2},   {"learning", 2}};
  return versions;
}

bool IsCrfEvaluation(std::string_view e) {
  return e == "table1" || e == "detect" || e == "per-class" || e == "ap" || e == "learning";
}

// The truth file an evaluation reads besides the store: "" when none.
std::string TruthFile(const StageContext& context, std::string_view evaluation) {
  const holiscene::EvalConfig& eval = context.experiment->eval();
  if (evaluation == "layout")
    return !eval.synth_truth().empty() ? eval.synth_truth() : eval.nyu_rotations();
  if (evaluation == "gt-fit" || evaluation == "detect" || evaluation == "per-class" ||
      evaluation == "ap")
    return eval.synth_truth();
  return "";
}

// The keys of the stages an evaluation reads (their keys cover everything upstream).
StatusOr<std::vector<StageKey>> InputKeys(const StageContext& context, std::string_view e) {
  std::vector<StageKey> keys;
  const holiscene::ExperimentConfig& x = *context.experiment;
  auto add = [&](StatusOr<StageKey> key) -> Status {
    HS_RETURN_IF_ERROR(key.status());
    keys.push_back(*key);
    return Status::OK();
  };
  if (e == "layout" || e == "gt-fit" || e == "boundaries" || e == "proposals" || e == "recall")
    HS_RETURN_IF_ERROR(add(DatasetStageKey(x, context.experiment_dir)));
  if (e == "layout" || e == "gt-fit") HS_RETURN_IF_ERROR(add(LayoutStageKey(context)));
  if (e == "gt-fit" || e == "proposals" || e == "recall" || e == "unaries" || IsCrfEvaluation(e))
    HS_RETURN_IF_ERROR(add(GtCuboidsStageKey(context)));
  if (e == "boundaries") HS_RETURN_IF_ERROR(add(BoundariesStageKey(context)));
  if (e == "proposals" || e == "recall") HS_RETURN_IF_ERROR(add(ProposalsStageKey(context)));
  if (e == "recall") HS_RETURN_IF_ERROR(add(CandidatesStageKey(context)));
  if (e == "unaries" || IsCrfEvaluation(e)) {
    HS_RETURN_IF_ERROR(add(FeaturesStageKey(context)));
    // The score combination (unaries, and the detections' baseline) is fitted on the model
    // source's training frames when this experiment has none.
    const std::string& from = x.unary_models().model_from();
    if (!from.empty()) {
      HS_ASSIGN_OR_RETURN(std::unique_ptr<OtherExperiment> other,
                          LoadOtherExperiment(context, "unary_models.model_from", from));
      HS_RETURN_IF_ERROR(add(FeaturesStageKey(other->context)));
    }
  }
  if (IsCrfEvaluation(e)) {
    HS_ASSIGN_OR_RETURN(const CrfStageKeys crf, CrfKeys(context));
    keys.push_back(crf.tables);
    for (const CrfStageKeys::Entry& entry : crf.configurations) {
      keys.push_back(entry.model);
      if (e != "learning") keys.push_back(entry.scores);
    }
  }
  return keys;
}

StatusOr<StageDefinition> Definition(const StageContext& context, std::string_view evaluation,
                                     holiscene::MetricsKeyConfig* config) {
  auto version = CodeVersions().find(std::string(evaluation));
  if (version == CodeVersions().end())
    return Status::InvalidArgument(fmt::format("unknown evaluation \"{}\" (one of: {})",
                                               evaluation, fmt::join(EvaluationNames(), ", ")));
  config->set_evaluation(std::string(evaluation));
  HS_ASSIGN_OR_RETURN(const std::string split, EvalSplit(context));
  config->set_split(split);
  const std::string truth = TruthFile(context, evaluation);
  if (!truth.empty()) {
    const std::string path = ResolveExperimentPath(context, truth);
    auto fingerprint = FingerprintFiles({path});
    if (!fingerprint.ok())
      return fingerprint.status().WithContext(fmt::format("eval: truth file {}", path));
    config->set_truth_fingerprint(fingerprint->ToHex());
  }
  StageDefinition def;
  def.stage = "eval-" + std::string(evaluation);
  def.code_version = version->second;
  def.config = config;
  HS_ASSIGN_OR_RETURN(def.inputs, InputKeys(context, evaluation));
  return def;
}

// The CRF learning of every configuration: its choice of C and epsilon, the validation grid
// and the final run's convergence curve (from the stored models).
StatusOr<std::string> LearningJson(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(const CrfStageKeys keys, CrfKeys(context));
  nlohmann::ordered_json configs = nlohmann::ordered_json::object();
  for (const CrfStageKeys::Entry& entry : keys.configurations) {
    holiscene::CrfModel m;
    Status s = context.store->Get(entry.model.ItemKey("model"), &m);
    if (!s.ok())
      return s.WithContext(fmt::format("crf-model \"{}\": run hs-train-crf first",
                                       entry.configuration.name));
    nlohmann::ordered_json curve = nlohmann::ordered_json::array(), grid = curve;
    for (const holiscene::CrfIteration& it : m.curve())
      curve.push_back({{"iteration", it.iteration()}, {"objective", it.objective()},
                       {"duality_gap", it.duality_gap()}, {"gradient_norm", it.gradient_norm()},
                       {"lbfgs_iterations", it.lbfgs_iterations()}});
    const bool candidates = m.on() == "candidates";
    for (const holiscene::CrfValidationCell& v : m.validation()) {
      nlohmann::ordered_json cell = {{"c", v.c()}, {"epsilon", v.epsilon()},
                                     {"object_accuracy", v.object_accuracy()},
                                     {"scene_accuracy", v.scene_accuracy()}, {"loss", v.loss()},
                                     {"iterations", v.iterations()}};
      if (candidates) {
        cell["map_f1"] = v.map_f1();
        cell["threshold"] = v.threshold();
        cell["threshold_f1"] = v.threshold_f1();
      }
      grid.push_back(cell);
    }
    nlohmann::ordered_json weights = nlohmann::ordered_json::object();
    for (int i = 0; i < m.weights_size() && i < m.weight_names_size(); ++i)
      weights[m.weight_names(i)] = m.weights(i);
    configs[entry.configuration.name] = {
        {"on", m.on()},           {"c", m.c()},
        {"epsilon", m.epsilon()}, {"converged", m.converged()},
        {"train_frames", m.train_frames()}, {"validation_frames", m.validation_frames()},
        {"weights", weights},     {"validation", grid},
        {"curve", curve}};
    if (candidates) {
      configs[entry.configuration.name]["decision"] = m.decision();
      if (m.decision() == "threshold")
        configs[entry.configuration.name]["decision_threshold"] = m.decision_threshold();
    }
  }
  nlohmann::ordered_json j = {{"configurations", configs}};
  return j.dump(2);
}

template <typename T>
StatusOr<std::string> Json(StatusOr<T> e) {
  HS_RETURN_IF_ERROR(e.status());
  return ToJson(*e);
}

StatusOr<std::string> Compute(const StageContext& context, std::string_view evaluation) {
  if (evaluation == "layout") return Json(EvaluateLayout(context));
  if (evaluation == "gt-fit") return Json(EvaluateGtFit(context));
  if (evaluation == "boundaries") return Json(EvaluateBoundaries(context));
  if (evaluation == "proposals") return Json(EvaluateProposals(context));
  if (evaluation == "recall") return Json(EvaluateRecall(context));
  if (evaluation == "unaries") return Json(EvaluateUnaries(context));
  if (evaluation == "table1") return Json(EvaluateTable1(context));
  if (evaluation == "learning") return LearningJson(context);
  HS_ASSIGN_OR_RETURN(const DetectionEvaluation e, EvaluateDetections(context));
  if (evaluation == "detect") return DetectJson(e);
  if (evaluation == "per-class") return PerClassJson(e);
  return ApJson(e);
}

StatusOr<StoredMetrics> Read(const StageContext& context, const StageKey& key) {
  StoredMetrics out;
  out.key = key;
  HS_ASSIGN_OR_RETURN(out.manifest, ReadManifest(*context.store, key));
  if (!out.manifest.complete())
    return Status::NotFound(key.ToString() + ": not complete");
  HS_RETURN_IF_ERROR(context.store->Get(key.ItemKey(kMetricsItem), &out.metrics));
  return out;
}

}  // namespace

const std::vector<std::string>& EvaluationNames() {
  static const std::vector<std::string> names = {
      "layout", "gt-fit", "boundaries", "proposals", "recall", "unaries",
      "table1", "learning", "detect",   "per-class", "ap"};
  return names;
}

std::vector<std::string> ApplicableEvaluations(const StageContext& context) {
  const holiscene::ExperimentConfig& x = *context.experiment;
  std::vector<std::string> out;
  for (const std::string& e : EvaluationNames()) {
    const bool applies =
        e == "layout" ? true
        : e == "gt-fit" ? x.has_gt_cuboids() && !x.eval().synth_truth().empty()
        : e == "boundaries" ? x.has_boundaries()
        : e == "proposals" ? x.has_proposals() && x.has_gt_cuboids()
        : e == "recall" ? x.has_candidates() && x.has_gt_cuboids()
        : e == "unaries" ? x.has_features()
                         : x.has_features() && x.has_crf();
    if (applies) out.push_back(e);
  }
  return out;
}

StatusOr<StageKey> MetricsKey(const StageContext& context, std::string_view evaluation) {
  holiscene::MetricsKeyConfig config;
  HS_ASSIGN_OR_RETURN(const StageDefinition def, Definition(context, evaluation, &config));
  return KeyOf(def);
}

StatusOr<StoredMetrics> ReadStoredMetrics(const StageContext& context,
                                          std::string_view evaluation) {
  HS_ASSIGN_OR_RETURN(const StageKey key, MetricsKey(context, evaluation));
  auto stored = Read(context, key);
  if (stored.status().code() == StatusCode::kNotFound)
    return Status::NotFound(fmt::format("{}: not evaluated: run hs-eval {}", key.ToString(),
                                        evaluation));
  return stored;
}

StatusOr<StoredMetrics> EvaluateAndStore(const StageContext& context,
                                         std::string_view evaluation) {
  holiscene::MetricsKeyConfig config;
  HS_ASSIGN_OR_RETURN(const StageDefinition def, Definition(context, evaluation, &config));
  const StageKey key = KeyOf(def);
  auto stored = Read(context, key);
  if (stored.ok() || stored.status().code() != StatusCode::kNotFound) return stored;
  // Computed before the runner sees it, so a failed evaluation leaves nothing (no partial
  // manifest) in the store.
  const auto start = SteadyClock::now();
  const std::string name(evaluation);
  HS_ASSIGN_OR_RETURN(std::string json, Compute(context, name));
  holiscene::Metrics computed;
  computed.set_evaluation(name);
  computed.set_json(std::move(json));
  computed.set_experiment(context.experiment->name());
  const double seconds = SecondsSince(start);
  RunnerOptions options = context.runner;
  options.threads = 1;
  options.progress = Progress::Mode::kSilent;
  auto summary = RunPerFrameStage(
      *context.store, def, {std::string(kMetricsItem)},
      [&](const std::string&) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
        return std::unique_ptr<google::protobuf::Message>(
            std::make_unique<holiscene::Metrics>(computed));
      },
      options);
  HS_RETURN_IF_ERROR(summary.status());
  HS_ASSIGN_OR_RETURN(StoredMetrics out, Read(context, key));
  out.computed = true;
  out.seconds = seconds;
  return out;
}

}  // namespace hs
