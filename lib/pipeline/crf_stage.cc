#include "lib/pipeline/crf_stage.h"

#include <cmath>
#include <cstring>
#include <map>
#include <mutex>
#include <set>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "lib/core/rng.h"
#include "lib/core/stopwatch.h"
#include "lib/core/thread_pool.h"
#include "lib/crf/learning.h"
#include "lib/crf/map_inference.h"
#include "lib/eval/detection.h"
#include "lib/geometry/iou3d.h"
#include "lib/pipeline/features_stage.h"
#include "lib/pipeline/frame_data.h"
#include "lib/pipeline/model_from.h"

namespace hs {
namespace {

using crf::Configuration;

// The configurations as written (or built in), index-aligned with ConfigurationsOf.
std::vector<holiscene::CrfConfiguration> RawConfigurations(const holiscene::CrfConfig& crf) {
  if (crf.configurations_size() == 0) return crf::BuiltInConfigurations();
  return {crf.configurations().begin(), crf.configurations().end()};
}

holiscene::CrfConfig ModelStageConfig(const holiscene::CrfConfig& crf,
                                      const holiscene::CrfConfiguration& configuration) {
  holiscene::CrfConfig m;
  *m.mutable_learning() = crf.learning();
  *m.add_configurations() = configuration;
  return m;
}

holiscene::CrfConfig ScoresStageConfig(const holiscene::CrfConfig& crf) {
  holiscene::CrfConfig m;
  *m.mutable_inference() = crf.inference();
  m.mutable_inference()->clear_k();
  for (int k : CrfScoreKs(crf)) m.mutable_inference()->add_k(k);
  return m;
}

std::vector<double> GridOr(const google::protobuf::RepeatedField<double>& given,
                           std::vector<double> fallback) {
  if (given.empty()) return fallback;
  return {given.begin(), given.end()};
}

Status CheckGrid(const std::vector<double>& values, const char* field) {
  for (size_t i = 0; i < values.size(); ++i)
    if (!(values[i] > 0) || !std::isfinite(values[i]))
      return Status::InvalidArgument(
          fmt::format("crf.learning.{}[{}]: {} is not a finite value > 0", field, i, values[i]));
  return Status::OK();
}

std::vector<double> CValues(const holiscene::CrfLearningConfig& lc) {
  return GridOr(lc.c_values(), {0.001, 0.01});
}
std::vector<double> EpsilonValues(const holiscene::CrfLearningConfig& lc) {
  return GridOr(lc.epsilon_values(), {1, 0.1});
}

crf::LearningOptions OptionsOf(const holiscene::CrfLearningConfig& config, double c, double epsilon,
                               int threads) {
  crf::LearningOptions o;
  o.epsilon = epsilon;
  o.c = c;
  o.outer_iterations = config.outer_iterations();
  o.sweeps = config.sweeps();
  o.lbfgs_max_iterations = config.lbfgs_iterations();
  o.tolerance = config.tolerance();
  o.threads = threads;
  o.checkpoint_every = config.checkpoint_every();
  return o;
}

crf::MapOptions MapOptionsOf(const holiscene::CrfInferenceConfig& config) {
  crf::MapOptions o;
  o.max_sweeps = config.max_sweeps();
  o.gap_tolerance = config.gap_tolerance();
  return o;
}

// One frame's scene for a configuration: the input, which cuboids it holds and their labels.
struct FrameScene {
  crf::SceneInput input;
  std::vector<int> index;   // into FrameUnaries.truth or .candidates
  std::vector<int> labels;  // graph label index of each (from true_class)
};

StatusOr<FrameScene> SceneOf(const Configuration& config, const holiscene::FrameUnaries& frame,
                             int classes, int k, const std::string& where) {
  FrameScene scene;
  scene.input.scene_potential.assign(frame.scene_potential().begin(), frame.scene_potential().end());
  auto add = [&](const holiscene::CuboidUnaries& u, int index) -> Status {
    HS_RETURN_IF_ERROR(CheckCuboidUnaries(u, classes, where));
    crf::CuboidInput in;
    in.cuboid = CuboidFromProto(u.cuboid());
    in.segmentation.assign(u.segmentation().begin(), u.segmentation().end());
    in.geometry.assign(u.geometry().begin(), u.geometry().end());
    in.ranking = u.ranking();
    scene.input.objects.push_back(std::move(in));
    scene.index.push_back(index);
    scene.labels.push_back(crf::LabelOfClass(config, std::clamp(u.true_class(), 0, classes)));
    return Status::OK();
  };
  if (config.HasObjectVariables()) {
    if (config.on_candidates) {
      const int n = std::min(k, frame.candidates_size());
      for (int i = 0; i < n; ++i) HS_RETURN_IF_ERROR(add(frame.candidates(i), i));
    } else {
      for (int i = 0; i < frame.truth_size(); ++i)
        if (frame.truth(i).true_class() >= 1 && frame.truth(i).true_class() <= classes)
          HS_RETURN_IF_ERROR(add(frame.truth(i), i));
    }
  }
  return scene;
}

// What learning and validation need of the training frames.
struct TrainingSet {
  std::vector<crf::TrainingScene> scenes;
  std::vector<std::string> frames;
  // Per scene, its evaluated truth and how much of it the scene's candidates cover (the base
  // recall's counts; candidates configurations only).
  std::vector<int64_t> objects, covered;
  int nodes = 0;
  void Add(const TrainingSet& from, size_t n) {
    scenes.push_back(from.scenes[n]);
    frames.push_back(from.frames[n]);
    objects.push_back(from.objects[n]);
    covered.push_back(from.covered[n]);
    nodes += from.scenes[n].graph.num_objects();
  }
};

StatusOr<TrainingSet> TrainingScenes(const Configuration& config,
                                     const holiscene::ContextTables& tables,
                                     const holiscene::CrfConfig& crf,
                                     const std::vector<const holiscene::FrameUnaries*>& frames,
                                     const StageKey& features, double match_iou) {
  TrainingSet set;
  const int C = tables.classes();
  for (const holiscene::FrameUnaries* f : frames) {
    const bool scene_known = f->true_scene() >= 0 && f->true_scene() < tables.scenes();
    if (config.HasSceneVariable() && !scene_known) continue;
    HS_ASSIGN_OR_RETURN(FrameScene scene, SceneOf(config, *f, C, crf.learning().train_k(),
                                                  features.ItemKey(f->frame_id())));
    if (!config.HasSceneVariable() && scene.labels.empty()) continue;
    HS_ASSIGN_OR_RETURN(crf::SceneGraph graph,
                        crf::BuildSceneGraph(config, tables, crf.context(),
                                             crf.learning().ranking_threshold(), scene.input));
    crf::TrainingScene t;
    t.truth.scene = config.HasSceneVariable() ? f->true_scene() : 0;
    t.truth.objects = scene.labels;
    t.scene_loss = Eigen::VectorXd::Ones(graph.scene_labels);
    t.scene_loss(t.truth.scene) = 0;
    if (!config.HasSceneVariable()) t.scene_loss.setZero();
    t.object_loss = Eigen::MatrixXd::Ones(graph.labels, graph.num_objects());
    for (int i = 0; i < graph.num_objects(); ++i) t.object_loss(scene.labels[i], i) = 0;
    t.graph = std::move(graph);
    set.nodes += t.graph.num_objects();
    set.scenes.push_back(std::move(t));
    set.frames.push_back(f->frame_id());
    int64_t covered = 0, objects = 0;
    if (config.on_candidates)
      CoveredTruth(*f, crf.learning().train_k(), match_iou, C, &covered, &objects);
    set.covered.push_back(covered);
    set.objects.push_back(objects);
  }
  return set;
}

// Accuracy of MAP labels against the scenes' truth; on candidates also the release F1 of the MAP
// labels and of the best threshold on the max-marginal margin (lib/eval/detection.h), recall
// times the scenes' base recall. The loss is what the grid's choice minimises: 1 - object
// accuracy on truth, 1 - the better F1 on candidates, plus 1 - scene accuracy with a scene.
holiscene::CrfValidationCell Validate(const TrainingSet& set, const Eigen::VectorXd& w,
                                      const Configuration& config,
                                      const crf::MapOptions& map_options, int threads) {
  const std::vector<crf::TrainingScene>& scenes = set.scenes;
  std::vector<crf::MapResult> results(scenes.size());
  (void)ParallelFor(static_cast<int64_t>(scenes.size()), threads, [&](int64_t n) {
    results[n] = crf::SolveMap(crf::PotentialsOf(scenes[n].graph, w), map_options);
    return Status::OK();
  });
  int64_t nodes = 0, correct = 0, scenes_right = 0, objects = 0, covered = 0;
  std::vector<int> truth, map_labels, hypotheses;
  std::vector<double> margins;
  for (size_t n = 0; n < scenes.size(); ++n) {
    const crf::Labeling& t = scenes[n].truth;
    const crf::MapResult& r = results[n];
    for (size_t i = 0; i < t.objects.size(); ++i) {
      ++nodes;
      correct += r.labeling.objects[i] == t.objects[i];
      if (!config.on_candidates) continue;
      truth.push_back(t.objects[i]);
      map_labels.push_back(r.labeling.objects[i]);
      const auto& mm = r.object_max_marginals;
      int best = 1;  // the best object label by max-marginal, as hs-score's hypotheses
      for (int l = 2; l < mm.rows(); ++l)
        if (mm(l, i) > mm(best, i)) best = l;
      hypotheses.push_back(best);
      margins.push_back(mm.rows() > 1 ? mm(best, i) - mm(0, i) : -INFINITY);
    }
    scenes_right += r.labeling.scene == t.scene;
    objects += set.objects[n];
    covered += set.covered[n];
  }
  holiscene::CrfValidationCell cell;
  const double accuracy = nodes > 0 ? double(correct) / nodes : 1.0;
  const double scene = scenes.empty() ? 1.0 : double(scenes_right) / scenes.size();
  cell.set_object_accuracy(config.HasObjectVariables() ? accuracy : -1);
  cell.set_scene_accuracy(config.HasSceneVariable() ? scene : -1);
  double object_loss = config.HasObjectVariables() ? 1 - accuracy : 0;
  if (config.on_candidates) {
    const double base_recall = objects > 0 ? double(covered) / objects : 0.0;
    const PrecisionRecall map = ReleaseCounts(truth, map_labels, base_recall);
    const ThresholdChoice by_threshold =
        BestReleaseThreshold(truth, hypotheses, margins, base_recall);
    cell.set_map_f1(map.f1);
    cell.set_threshold(by_threshold.threshold);
    cell.set_threshold_f1(by_threshold.figures.f1);
    object_loss = 1 - std::max(map.f1, by_threshold.figures.f1);
  }
  cell.set_loss(object_loss + (config.HasSceneVariable() ? 1 - scene : 0));
  return cell;
}

std::string MessagesBytes(const std::vector<double>& m) {
  std::string bytes(m.size() * sizeof(double), '\0');
  if (!m.empty()) std::memcpy(bytes.data(), m.data(), bytes.size());  // little-endian hosts only
  return bytes;
}

StatusOr<std::vector<double>> MessagesFromBytes(const std::string& bytes, const std::string& where) {
  if (bytes.size() % sizeof(double) != 0)
    return Status::Corruption(where + ": a scene's messages are not whole doubles");
  std::vector<double> m(bytes.size() / sizeof(double));
  if (!m.empty()) std::memcpy(m.data(), bytes.data(), bytes.size());
  return m;
}

void CurveToProto(const std::vector<crf::IterationRecord>& curve,
                  google::protobuf::RepeatedPtrField<holiscene::CrfIteration>* out) {
  out->Clear();
  for (const crf::IterationRecord& r : curve) {
    holiscene::CrfIteration* it = out->Add();
    it->set_iteration(r.iteration);
    it->set_objective(r.objective);
    it->set_gradient_norm(r.gradient_norm);
    it->set_duality_gap(r.duality_gap);
    it->set_lbfgs_iterations(r.lbfgs_iterations);
  }
}

std::vector<crf::IterationRecord> CurveFromProto(
    const google::protobuf::RepeatedPtrField<holiscene::CrfIteration>& curve) {
  std::vector<crf::IterationRecord> out;
  for (const holiscene::CrfIteration& it : curve)
    out.push_back({it.iteration(), it.objective(), it.gradient_norm(), it.duality_gap(),
                   it.lbfgs_iterations()});
  return out;
}

// Learning with checkpoints: the validation grid cells in order, then the final run; the
// checkpoint says which cells are done and the state of the run in progress.
class CheckpointedLearning {
 public:
  // `store` null: nothing is read or written (measuring).
  CheckpointedLearning(ArtifactStore* store, const StageKey& key, std::string name,
                       std::function<void(int)> after_checkpoint = {})
      : store_(store), key_(key.ItemKey("@checkpoint")), name_(std::move(name)),
        after_checkpoint_(std::move(after_checkpoint)) {}

  Status Load() {
    if (!store_) return Status::OK();
    const Status s = store_->Get(key_, &checkpoint_);
    if (s.IsNotFound()) {
      checkpoint_.Clear();
      return Status::OK();
    }
    if (s.ok())
      spdlog::info("crf-model \"{}\": resuming from the checkpoint ({} grid cells done, iteration "
                   "{})", name_, checkpoint_.cells_done_size(), checkpoint_.iteration());
    return s;
  }
  int cells_done() const { return checkpoint_.cells_done_size(); }
  const holiscene::CrfValidationCell& cell(int i) const { return checkpoint_.cells_done(i); }

  // Runs (or resumes) the learning of cell `cell_index`.
  StatusOr<crf::LearningState> Learn(const std::vector<crf::TrainingScene>& scenes,
                                     const crf::LearningOptions& options,
                                     const Eigen::VectorXd& initial) {
    crf::LearningState state;
    state.weights = initial;
    if (checkpoint_.iteration() > 0) {
      state.iteration = checkpoint_.iteration();
      state.weights = Eigen::Map<const Eigen::VectorXd>(checkpoint_.weights().data(),
                                                        checkpoint_.weights_size());
      if (state.weights.size() != initial.size())
        return Status::Corruption(key_ + ": the checkpoint's weights do not fit the configuration");
      if (checkpoint_.messages_size() != static_cast<int>(scenes.size()))
        return Status::Corruption(key_ + ": the checkpoint's messages do not fit the scenes");
      for (const std::string& bytes : checkpoint_.messages()) {
        HS_ASSIGN_OR_RETURN(std::vector<double> m, MessagesFromBytes(bytes, key_));
        state.messages.push_back(std::move(m));
      }
      state.curve = CurveFromProto(checkpoint_.curve());
      state.converged = checkpoint_.converged();
    }
    size_t logged = state.curve.size();
    // Every iteration at debug level, the run's last at info; logged after the save, so a
    // logged iteration is one a rerun continues from.
    HS_ASSIGN_OR_RETURN(
        crf::LearningState learned,
        crf::LearnWeights(scenes, options, std::move(state), [&](const crf::LearningState& s) {
          HS_RETURN_IF_ERROR(Save(s));
          for (; logged < s.curve.size(); ++logged) {
            const crf::IterationRecord& r = s.curve[logged];
            spdlog::debug("crf-model \"{}\": iteration {} objective {:.8g} |gradient| {:.3g} "
                          "gap {:.3g}", name_, r.iteration, r.objective, r.gradient_norm,
                          r.duality_gap);
          }
          return Status::OK();
        }));
    if (!learned.curve.empty()) {
      const crf::IterationRecord& r = learned.curve.back();
      spdlog::info("crf-model \"{}\": C {} epsilon {}: {} iterations{}, objective {:.8g} "
                   "|gradient| {:.3g} gap {:.3g}", name_, options.c, options.epsilon, r.iteration,
                   learned.converged ? " (converged)" : "", r.objective, r.gradient_norm,
                   r.duality_gap);
    }
    return learned;
  }

  Status CellDone(const holiscene::CrfValidationCell& cell) {
    *checkpoint_.add_cells_done() = cell;
    checkpoint_.set_iteration(0);
    checkpoint_.clear_weights();
    checkpoint_.clear_messages();
    checkpoint_.clear_curve();
    checkpoint_.set_converged(false);
    if (!store_) return Status::OK();
    HS_RETURN_IF_ERROR(store_->Put(key_, checkpoint_));
    if (after_checkpoint_) after_checkpoint_(++saved_);
    return Status::OK();
  }

  Status Remove() {
    if (!store_) return Status::OK();
    HS_ASSIGN_OR_RETURN(auto txn, store_->env().BeginWrite());
    const Status s = txn->Delete(key_);
    if (!s.ok() && !s.IsNotFound()) return s;
    return txn->Commit();
  }

 private:
  Status Save(const crf::LearningState& s) {
    if (!store_) return Status::OK();
    HS_RETURN_IF_ERROR(Write(s));
    if (after_checkpoint_) after_checkpoint_(++saved_);
    return Status::OK();
  }
  Status Write(const crf::LearningState& s) {
    checkpoint_.set_iteration(s.iteration);
    checkpoint_.clear_weights();
    for (double w : s.weights) checkpoint_.add_weights(w);
    checkpoint_.clear_messages();
    for (const std::vector<double>& m : s.messages) checkpoint_.add_messages(MessagesBytes(m));
    CurveToProto(s.curve, checkpoint_.mutable_curve());
    checkpoint_.set_converged(s.converged);
    return store_->Put(key_, checkpoint_);
  }

  ArtifactStore* store_;
  std::string key_;
  std::string name_;
  holiscene::CrfCheckpoint checkpoint_;
  std::function<void(int)> after_checkpoint_;
  int saved_ = 0;
};

StatusOr<holiscene::UnaryClasses> ReadClasses(ArtifactStore& store, const StageKey& features) {
  holiscene::UnaryClasses classes;
  HS_RETURN_IF_ERROR(store.Get(features.ItemKey("@classes"), &classes));
  return classes;
}

bool InValidation(uint64_t seed, const std::string& frame, double fraction) {
  return FrameRng(seed, "crf-validation", frame).Uniform() < fraction;
}

StatusOr<std::unique_ptr<holiscene::CrfModel>> LearnModel(
    const StageContext& context, const CrfStageKeys::Entry& entry,
    const holiscene::ContextTables& tables,
    const std::vector<const holiscene::FrameUnaries*>& train, const StageKey& features,
    const std::function<void(int)>& after_checkpoint,
    const holiscene::CrfModel* measure_like = nullptr) {
  const holiscene::CrfConfig& crf = context.experiment->crf();
  const holiscene::CrfLearningConfig& lc = crf.learning();
  const Configuration& config = entry.configuration;
  const int threads = ResolveThreads(context.runner.threads);
  const double match_iou = context.experiment->features().match_iou();
  HS_ASSIGN_OR_RETURN(TrainingSet all,
                      TrainingScenes(config, tables, crf, train, features, match_iou));
  if (all.scenes.empty())
    return Status::FailedPrecondition(fmt::format(
        "crf-model \"{}\": no training frame has what it needs (ground-truth cuboids, or a known "
        "scene type)", config.name));
  // Measuring: one run on the whole split with the C and epsilon a stored model chose (or the
  // grids' first), nothing read or written.
  const std::vector<double> cs =
      measure_like ? std::vector<double>{measure_like->c() > 0 ? measure_like->c() : CValues(lc)[0]}
                   : CValues(lc);
  const std::vector<double> epsilons =
      measure_like ? std::vector<double>{measure_like->epsilon() > 0 ? measure_like->epsilon()
                                                                     : EpsilonValues(lc)[0]}
                   : EpsilonValues(lc);
  const crf::MapOptions map_options = MapOptionsOf(crf.inference());
  const Eigen::VectorXd initial = config.InitialWeights(tables.classes());

  CheckpointedLearning learning(measure_like ? nullptr : context.store, entry.model, config.name,
                                after_checkpoint);
  HS_RETURN_IF_ERROR(learning.Load());
  auto model = std::make_unique<holiscene::CrfModel>();
  double best_c = cs[0], best_epsilon = epsilons[0];
  holiscene::CrfValidationCell best_cell;
  TrainingSet fit, held;
  const int cells = static_cast<int>(cs.size() * epsilons.size());
  if (cells > 1) {
    for (size_t n = 0; n < all.scenes.size(); ++n) {
      TrainingSet& to = InValidation(context.experiment->seed(), all.frames[n],
                                     lc.validation_fraction()) ? held : fit;
      to.Add(all, n);
    }
    if (fit.scenes.empty() || held.scenes.empty())
      return Status::FailedPrecondition(fmt::format(
          "crf-model \"{}\": {} training scenes do not split into a fitting and a validation "
          "part (crf.learning.validation_fraction {})", config.name, all.scenes.size(),
          lc.validation_fraction()));
    double best_loss = INFINITY;
    int cell = 0;
    for (double c : cs)
      for (double epsilon : epsilons) {
        holiscene::CrfValidationCell v;
        if (cell < learning.cells_done()) {
          v = learning.cell(cell);
        } else {
          HS_ASSIGN_OR_RETURN(crf::LearningState s,
                              learning.Learn(fit.scenes, OptionsOf(lc, c, epsilon, threads),
                                             initial));
          v = Validate(held, s.weights, config, map_options, threads);
          v.set_c(c);
          v.set_epsilon(epsilon);
          v.set_iterations(s.iteration);
          spdlog::info("crf-model \"{}\": C {} epsilon {}: validation objects {:.4f} scenes "
                       "{:.4f}{}", config.name, c, epsilon, v.object_accuracy(),
                       v.scene_accuracy(),
                       config.on_candidates
                           ? fmt::format(" F1 {:.4f} (MAP) {:.4f} (threshold {:.4g})", v.map_f1(),
                                         v.threshold_f1(), v.threshold())
                           : std::string());
          HS_RETURN_IF_ERROR(learning.CellDone(v));
        }
        *model->add_validation() = v;
        if (v.loss() < best_loss) {
          best_loss = v.loss();
          best_c = c;
          best_epsilon = epsilon;
          best_cell = v;
        }
        ++cell;
      }
  }
  HS_ASSIGN_OR_RETURN(crf::LearningState final_state,
                      learning.Learn(all.scenes, OptionsOf(lc, best_c, best_epsilon, threads),
                                     initial));
  model->set_configuration(config.name);
  model->set_on(config.on_candidates ? "candidates" : "truth");
  std::vector<std::string> class_names;
  if (config.class_bias || config.class_unaries) {
    HS_ASSIGN_OR_RETURN(holiscene::UnaryClasses classes,
                        ReadClasses(*context.store, features));
    class_names.assign(classes.objects().begin(), classes.objects().end());
  }
  for (const std::string& name : config.WeightNames(class_names)) model->add_weight_names(name);
  for (double w : final_state.weights) model->add_weights(w);
  model->set_c(best_c);
  model->set_epsilon(best_epsilon);
  CurveToProto(final_state.curve, model->mutable_curve());
  model->set_converged(final_state.converged);
  model->set_train_frames(static_cast<int>(all.scenes.size()));
  model->set_train_nodes(all.nodes);
  model->set_validation_frames(static_cast<int>(held.scenes.size()));
  if (config.on_candidates) {
    // The threshold of the chosen cell (learned on the fitting part, chosen on the validation
    // part) decides when it beat the MAP labels there; without a grid there is no validation.
    const bool threshold = cells > 1 && best_cell.threshold_f1() > best_cell.map_f1();
    model->set_decision(threshold ? "threshold" : "map");
    if (threshold) model->set_decision_threshold(best_cell.threshold());
  }
  return model;
}


StatusOr<std::vector<const CrfStageKeys::Entry*>> Selected(const CrfStageKeys& keys,
                                                           const std::vector<std::string>& only) {
  std::vector<const CrfStageKeys::Entry*> out;
  const std::set<std::string> wanted(only.begin(), only.end());
  std::set<std::string> missing = wanted;
  for (const auto& e : keys.configurations)
    if (wanted.empty() || wanted.count(e.configuration.name)) {
      out.push_back(&e);
      missing.erase(e.configuration.name);
    }
  if (!missing.empty())
    return Status::InvalidArgument(fmt::format("no CRF configuration is named \"{}\"", *missing.begin()));
  return out;
}

Status RequireModelFrom(ArtifactStore& store, const StageKey& key, const std::string& from) {
  if (RequireComplete(store, key).ok()) return Status::OK();
  return Status::FailedPrecondition(fmt::format(
      "crf.model_from: {} is not in the store: run hs-train-crf on {} first", key.ToString(), from));
}

}  // namespace

void CoveredTruth(const holiscene::FrameUnaries& frame, int k, double match_iou, int classes,
                  int64_t* covered, int64_t* objects) {
  const int n = std::min(k, frame.candidates_size());
  std::vector<Cuboid> candidates;
  for (int i = 0; i < n; ++i) candidates.push_back(CuboidFromProto(frame.candidates(i).cuboid()));
  *covered = *objects = 0;
  for (const holiscene::CuboidUnaries& t : frame.truth()) {
    if (t.true_class() < 1 || t.true_class() > classes) continue;
    ++*objects;
    const Cuboid truth = CuboidFromProto(t.cuboid());
    *covered += std::any_of(candidates.begin(), candidates.end(),
                            [&](const Cuboid& c) { return IoU3d(c, truth) >= match_iou; });
  }
}

std::vector<int> CrfScoreKs(const holiscene::CrfConfig& crf) {
  if (crf.inference().k_size() == 0) return {8, 15, 30, 50};
  return {crf.inference().k().begin(), crf.inference().k().end()};
}

StatusOr<CrfStageKeys> CrfKeys(const StageContext& context) {
  const holiscene::CrfConfig& crf = context.experiment->crf();
  for (int i = 0; i < crf.inference().k_size(); ++i)
    if (crf.inference().k(i) < 1)
      return Status::InvalidArgument(fmt::format("crf.inference.k[{}]: {} is not >= 1", i,
                                                 crf.inference().k(i)));
  CrfStageKeys keys;
  HS_ASSIGN_OR_RETURN(keys.features, FeaturesStageKey(context));
  HS_ASSIGN_OR_RETURN(std::vector<Configuration> parsed, crf::ConfigurationsOf(crf));
  const std::vector<holiscene::CrfConfiguration> raw = RawConfigurations(crf);
  const holiscene::CrfConfig scores_config = ScoresStageConfig(crf);

  std::map<std::string, StageKey> model_from;  // configuration -> the other experiment's model
  if (!crf.model_from().empty()) {
    HS_ASSIGN_OR_RETURN(auto other, LoadLender(context, "crf.model_from", crf.model_from(), "CRF",
                                               [](const holiscene::ExperimentConfig& x) {
                                                 return !x.crf().model_from().empty();
                                               }));
    HS_ASSIGN_OR_RETURN(CrfStageKeys theirs, CrfKeys(other->context));
    keys.tables = theirs.tables;
    for (const auto& e : theirs.configurations) model_from.emplace(e.configuration.name, e.model);
  } else {
    keys.tables = KeyOf(StageDefinition{"crf-tables", kCrfTablesCodeVersion, &crf.context(),
                                        {keys.features}});
  }
  for (size_t i = 0; i < parsed.size(); ++i) {
    CrfStageKeys::Entry e;
    e.configuration = parsed[i];
    if (!crf.model_from().empty()) {
      auto it = model_from.find(e.configuration.name);
      if (it == model_from.end())
        return Status::InvalidArgument(fmt::format(
            "crf.configurations[{}].name: \"{}\" is not a configuration of {} (crf.model_from)", i,
            e.configuration.name, crf.model_from()));
      e.model = it->second;
    } else {
      const holiscene::CrfConfig model_config = ModelStageConfig(crf, raw[i]);
      e.model = KeyOf(StageDefinition{"crf-model", kCrfModelCodeVersion, &model_config,
                                      {keys.features, keys.tables}});
    }
    e.scores = KeyOf(StageDefinition{"crf-scores", kCrfScoresCodeVersion, &scores_config,
                                     {keys.features, e.model}});
    keys.configurations.push_back(std::move(e));
  }
  return keys;
}

StatusOr<std::vector<StageRunSummary>> RunCrfTrainingStages(const StageContext& context,
                                                            const CrfTrainingOptions& options) {
  ArtifactStore& store = *context.store;
  const holiscene::CrfConfig& crf = context.experiment->crf();
  HS_ASSIGN_OR_RETURN(const CrfStageKeys keys, CrfKeys(context));
  HS_ASSIGN_OR_RETURN(std::vector<const CrfStageKeys::Entry*> selected,
                      Selected(keys, options.only));
  std::vector<StageRunSummary> summaries;
  if (!crf.model_from().empty()) {
    HS_RETURN_IF_ERROR(RequireModelFrom(store, keys.tables, crf.model_from()));
    for (const auto* e : selected) {
      HS_RETURN_IF_ERROR(RequireModelFrom(store, e->model, crf.model_from()));
      StageRunSummary hit;
      hit.key = e->model;
      hit.cache_hit = true;
      summaries.push_back(hit);
    }
    return summaries;
  }
  HS_RETURN_IF_ERROR(CheckGrid(CValues(crf.learning()), "c_values"));
  HS_RETURN_IF_ERROR(CheckGrid(EpsilonValues(crf.learning()), "epsilon_values"));
  if (!options.measure) {
    // Everything complete: the hits, from the manifests alone.
    std::vector<StageRunSummary> hits;
    HS_ASSIGN_OR_RETURN(std::optional<StageRunSummary> tables_hit, CacheHit(store, keys.tables));
    if (tables_hit) {
      hits.push_back(*tables_hit);
      for (const CrfStageKeys::Entry* e : selected) {
        HS_ASSIGN_OR_RETURN(std::optional<StageRunSummary> hit, CacheHit(store, e->model));
        if (!hit) break;
        hits.push_back(*hit);
      }
    }
    if (hits.size() == selected.size() + 1) return hits;
  }
  HS_RETURN_IF_ERROR(RequireComplete(store, keys.features));
  // Read the features once, and only when something is to be learned.
  std::vector<holiscene::FrameUnaries> frames;
  bool read = false;
  auto frames_read = [&]() -> Status {
    if (read) return Status::OK();
    HS_ASSIGN_OR_RETURN(frames, ReadFeatureFrames(store, keys.features));
    read = true;
    return Status::OK();
  };
  std::vector<const holiscene::FrameUnaries*> train;
  auto training_frames = [&]() -> StatusOr<std::vector<const holiscene::FrameUnaries*>> {
    HS_RETURN_IF_ERROR(frames_read());
    std::vector<const holiscene::FrameUnaries*> out;
    for (const auto& f : frames)
      if (f.split() == "train") out.push_back(&f);
    if (out.empty())
      return Status::FailedPrecondition(
          "crf: the experiment has no training frames (set crf.model_from to take the CRF from "
          "an experiment that has)");
    return out;
  };

  // The tables.
  const StageDefinition tables_def{"crf-tables", kCrfTablesCodeVersion, &crf.context(),
                                   {keys.features}};
  HS_ASSIGN_OR_RETURN(
      StageRunSummary tables_summary,
      RunPerFrameStage(
          store, tables_def, {"tables"},
          [&](const std::string&) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
            HS_ASSIGN_OR_RETURN(train, training_frames());
            HS_ASSIGN_OR_RETURN(holiscene::UnaryClasses classes, ReadClasses(store, keys.features));
            std::vector<crf::TruthFrame> truth;
            for (const holiscene::FrameUnaries* f : train) {
              crf::TruthFrame t;
              t.scene = f->true_scene();
              for (const holiscene::CuboidUnaries& u : f->truth()) {
                if (u.true_class() < 1 || u.true_class() > classes.objects_size()) continue;
                t.cuboids.push_back(CuboidFromProto(u.cuboid()));
                t.classes.push_back(u.true_class());
              }
              truth.push_back(std::move(t));
            }
            HS_ASSIGN_OR_RETURN(holiscene::ContextTables tables,
                                crf::CountContextTables(truth, classes.objects_size(),
                                                        classes.scenes_size(), crf.context()));
            return std::unique_ptr<google::protobuf::Message>(
                std::make_unique<holiscene::ContextTables>(std::move(tables)));
          },
          context.runner));
  summaries.push_back(tables_summary);
  holiscene::ContextTables tables;
  HS_RETURN_IF_ERROR(store.Get(keys.tables.ItemKey("tables"), &tables));

  RunnerOptions runner = context.runner;
  runner.batch_items = 1;
  if (options.measure) {
    for (const CrfStageKeys::Entry* e : selected) {
      holiscene::CrfModel stored;
      (void)store.Get(e->model.ItemKey("model"), &stored);
      HS_ASSIGN_OR_RETURN(train, training_frames());
      const auto t0 = std::chrono::steady_clock::now();
      HS_ASSIGN_OR_RETURN(std::unique_ptr<holiscene::CrfModel> model,
                          LearnModel(context, *e, tables, train, keys.features, {}, &stored));
      StageRunSummary summary;
      summary.key = e->model;
      summary.computed = 1;
      summary.seconds = SecondsSince(t0);
      summaries.push_back(summary);
      if (options.measured) options.measured->push_back(std::move(*model));
    }
    return summaries;
  }
  for (const CrfStageKeys::Entry* e : selected) {
    const holiscene::CrfConfig model_config =
        ModelStageConfig(crf, RawConfigurations(crf)[e - keys.configurations.data()]);
    const StageDefinition def{"crf-model", kCrfModelCodeVersion, &model_config,
                              {keys.features, keys.tables}};
    HS_ASSIGN_OR_RETURN(
        StageRunSummary summary,
        RunPerFrameStage(
            store, def, {"model"},
            [&](const std::string&) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
              HS_ASSIGN_OR_RETURN(train, training_frames());
              HS_ASSIGN_OR_RETURN(std::unique_ptr<holiscene::CrfModel> model,
                                  LearnModel(context, *e, tables, train, keys.features,
                                             options.after_checkpoint));
              return std::unique_ptr<google::protobuf::Message>(std::move(model));
            },
            runner));
    if (!summary.cache_hit)
      HS_RETURN_IF_ERROR(CheckpointedLearning(&store, e->model, e->configuration.name).Remove());
    summaries.push_back(summary);
  }
  return summaries;
}

StatusOr<std::vector<StageRunSummary>> RunCrfScoresStages(const StageContext& context,
                                                          const std::vector<std::string>& only) {
  ArtifactStore& store = *context.store;
  const holiscene::CrfConfig& crf = context.experiment->crf();
  HS_ASSIGN_OR_RETURN(const CrfStageKeys keys, CrfKeys(context));
  HS_ASSIGN_OR_RETURN(std::vector<const CrfStageKeys::Entry*> selected, Selected(keys, only));
  {
    // Every configuration scored: the hits, from the manifests alone.
    std::vector<StageRunSummary> hits;
    for (const CrfStageKeys::Entry* e : selected) {
      HS_ASSIGN_OR_RETURN(std::optional<StageRunSummary> hit, CacheHit(store, e->scores));
      if (!hit) break;
      hits.push_back(*hit);
    }
    if (hits.size() == selected.size()) return hits;
  }
  HS_RETURN_IF_ERROR(RequireComplete(store, keys.features));
  const std::string needs = crf.model_from().empty() ? "run hs-train-crf first"
                                                     : "run hs-train-crf on " + crf.model_from();
  if (!RequireComplete(store, keys.tables).ok())
    return Status::FailedPrecondition(fmt::format("crf-tables {} is not complete: {}",
                                                  keys.tables.ToString(), needs));
  holiscene::ContextTables tables;
  HS_RETURN_IF_ERROR(store.Get(keys.tables.ItemKey("tables"), &tables));
  HS_ASSIGN_OR_RETURN(holiscene::UnaryClasses classes, ReadClasses(store, keys.features));
  if (classes.objects_size() != tables.classes() || classes.scenes_size() != tables.scenes())
    return Status::InvalidArgument(fmt::format(
        "crf: the tables are over {} classes and {} scene types, the features over {} and {}",
        tables.classes(), tables.scenes(), classes.objects_size(), classes.scenes_size()));
  HS_ASSIGN_OR_RETURN(std::vector<std::string> items, ListStageItems(store, keys.features));
  const holiscene::CrfConfig scores_config = ScoresStageConfig(crf);
  const std::vector<int> ks = CrfScoreKs(crf);
  const crf::MapOptions map_options = MapOptionsOf(crf.inference());
  std::vector<StageRunSummary> summaries;
  for (const CrfStageKeys::Entry* e : selected) {
    if (!RequireComplete(store, e->model).ok())
      return Status::FailedPrecondition(fmt::format("crf-model \"{}\" ({}) is not complete: {}",
                                                    e->configuration.name, e->model.ToString(), needs));
    holiscene::CrfModel model;
    HS_RETURN_IF_ERROR(store.Get(e->model.ItemKey("model"), &model));
    const Configuration& config = e->configuration;
    if (model.weights_size() != config.NumWeights(tables.classes()))
      return Status::Corruption(fmt::format("{}: {} weights where the configuration has {}",
                                            e->model.ItemKey("model"), model.weights_size(),
                                            config.NumWeights(tables.classes())));
    const Eigen::VectorXd w =
        Eigen::Map<const Eigen::VectorXd>(model.weights().data(), model.weights_size());
    const StageDefinition def{"crf-scores", kCrfScoresCodeVersion, &scores_config,
                              {keys.features, e->model}};
    // Per K: scenes solved, certified, milliseconds of inference (for the log only).
    struct KTally {
      int64_t scenes = 0, certified = 0;
      double ms = 0;
    };
    std::map<int, KTally> tally;
    std::mutex tally_mutex;
    HS_ASSIGN_OR_RETURN(
        StageRunSummary summary,
        RunPerFrameStage(
            store, def, items,
            [&](const std::string& item) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
              holiscene::FrameUnaries frame;
              HS_RETURN_IF_ERROR(store.Get(keys.features.ItemKey(item), &frame));
              auto out = std::make_unique<holiscene::FrameLabels>();
              out->set_frame_id(frame.frame_id());
              out->set_configuration(config.name);
              const std::vector<int> frame_ks =
                  config.on_candidates ? ks : std::vector<int>{frame.truth_size()};
              for (int k : frame_ks) {
                HS_ASSIGN_OR_RETURN(FrameScene scene, SceneOf(config, frame, tables.classes(), k,
                                                              keys.features.ItemKey(item)));
                HS_ASSIGN_OR_RETURN(crf::SceneGraph graph,
                                    crf::BuildSceneGraph(config, tables, crf.context(),
                                                         crf.learning().ranking_threshold(),
                                                         scene.input));
                const auto t0 = SteadyClock::now();
                const crf::MapResult map = crf::SolveMap(crf::PotentialsOf(graph, w), map_options);
                {
                  std::lock_guard<std::mutex> lock(tally_mutex);
                  KTally& t = tally[config.on_candidates ? k : 0];
                  ++t.scenes;
                  t.certified += map.certified;
                  t.ms += MsSince(t0);
                }
                holiscene::LabelsAtK* r = out->add_results();
                r->set_k(k);
                r->set_scene(config.HasSceneVariable() ? map.labeling.scene : -1);
                r->set_certified(map.certified);
                r->set_gap(map.bound - map.score);
                r->set_sweeps(map.sweeps);
                for (int i = 0; i < graph.num_objects(); ++i) {
                  const int label = crf::ClassOfLabel(config, map.labeling.objects[i]);
                  r->add_labels(label);
                  r->add_objects(scene.index[i]);
                  if (!config.on_candidates) continue;
                  int best = 1;  // the best object label by max-marginal
                  for (int l = 2; l < graph.labels; ++l)
                    if (map.object_max_marginals(l, i) > map.object_max_marginals(best, i)) best = l;
                  holiscene::Detection* h = r->add_hypotheses();
                  h->set_candidate(scene.index[i]);
                  h->set_label(best);
                  h->set_score(map.object_max_marginals(best, i) - map.object_max_marginals(0, i));
                  *h->mutable_cuboid() = frame.candidates(scene.index[i]).cuboid();
                  if (label == 0) continue;
                  holiscene::Detection* d = r->add_detections();
                  d->set_candidate(scene.index[i]);
                  d->set_label(label);
                  d->set_score(map.object_max_marginals(map.labeling.objects[i], i) -
                               map.object_max_marginals(0, i));
                  *d->mutable_cuboid() = frame.candidates(scene.index[i]).cuboid();
                }
              }
              return std::unique_ptr<google::protobuf::Message>(std::move(out));
            },
            context.runner));
    for (const auto& [k, t] : tally)
      spdlog::info("crf-scores \"{}\"{}: {} scenes, {:.1f}% certified, {:.3f} ms a scene",
                   config.name, k > 0 ? fmt::format(" K = {}", k) : std::string(), t.scenes,
                   100.0 * t.certified / std::max<int64_t>(t.scenes, 1),
                   t.ms / std::max<int64_t>(t.scenes, 1));
    summaries.push_back(summary);
  }
  return summaries;
}

}  // namespace hs
