// Stage "unary-models" (hs-train-svm): the learned unaries of Lin et al. (2013, Sec. 4.1), each
// for the whole training split and for each of unary_models.folds folds of it, one stored item
// per model:
//   "segmentation-00-<f>"  the superpixel classifier: liblinear one-vs-rest over the
//       segmentation classes (objects, floor, wall, ceiling, other), classes balanced, on
//       superpixels drawn with probability proportional to their pixel count (liblinear has no
//       sample weights; drawing by pixels weighs them so), its scores calibrated by a softmax
//       temperature fitted on its own training rows;
//   "geometry-LL-<f>"      per object class LL, an RBF C-SVC (libsvm), class LL against every
//       other class and the background, on the 10 geometry features of the training frames'
//       ground-truth cuboids and some of their candidates (unary_models.candidates_per_frame),
//       C and gamma by cross-validation (AUC, folds by frame) on its own rows;
//   "scene-SS-<f>"         per scene type SS, an RBF C-SVC on the scene descriptor, likewise.
// (The ranker's out-of-fold models are the ranker stage's: it chooses the training frames'
// candidates with them, and their scores are the candidates' ranking unaries.)
// <f> is "all" (the model of the whole training split, which scores test frames) or "fK" (the
// model that never saw fold K's frames, which scores them). Folds deal whole training frames
// (shuffled by the experiment's seed) round-robin; "@folds" records them and "@classes" the
// label spaces. Each model is its own item, committed when trained, so a run killed midway keeps
// the finished models and trains only the rest; models train in parallel on the runner's
// threads, each depending only on its own rows, so results do not depend on the thread count.
// With unary_models.model_from the models (and @classes) are another experiment's, copied.
// Reads: descriptors, candidates, proposals, gt-cuboids, layout (and the dataset's split). Thread-safety: as RunPerFrameStage.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "lib/features/geometry_features.h"
#include "lib/learn/linear_svm.h"
#include "lib/learn/svm.h"
#include "lib/pipeline/stage_context.h"
#include "schemas/geometry.pb.h"
#include "schemas/unaries.pb.h"

namespace hs {

inline constexpr int kUnaryModelsCodeVersion = 2;  // 2: no ranker models (the ranker stage's)

StatusOr<StageKey> UnaryModelsStageKey(const StageContext& context);
StatusOr<StageRunSummary> RunUnaryModelsStage(const StageContext& context);

// The superpixel classifier's two candidate learners measured on one subsample: liblinear's
// linear SVM (what the stage trains) and libsvm's RBF C-SVC (one-vs-one over the classes),
// each trained on `rows` superpixel rows of the folds other than fold 0 (an even subset) and
// tested on up to `rows` rows of fold 0. Rows are drawn by pixels, so accuracies are pixel
// accuracies of superpixel labels. The inputs of the stage must be complete.
struct LearnerComparison {
  int train_rows = 0, test_rows = 0, dims = 0;
  double liblinear_seconds = 0, liblinear_accuracy = 0;
  double libsvm_seconds = 0, libsvm_accuracy = 0;
  double libsvm_predict_ms_per_row = 0, liblinear_predict_ms_per_row = 0;
};
StatusOr<LearnerComparison> CompareSegmentationLearners(const StageContext& context, int rows);

// A layout's floor and walls, as the geometry features take them.
RoomPlanes RoomPlanesOf(const holiscene::RoomLayout& layout);

// The item name of a model: family, class, fold (-1 = all).
std::string UnaryModelItem(const std::string& family, int class_id, int fold);

// Every model of a complete unary-models stage, loaded for scoring. Immutable: share freely.
class UnaryScorer {
 public:
  static StatusOr<std::unique_ptr<UnaryScorer>> Load(ArtifactStore& store, const StageKey& models);

  const holiscene::UnaryClasses& classes() const { return classes_; }
  int num_objects() const { return classes_.objects_size(); }
  int num_segmentation() const { return classes_.segmentation_size(); }
  int num_scenes() const { return classes_.scenes_size(); }
  // The fold of a training frame, or -1 (the models of the whole split) for any other frame.
  int FoldOf(const std::string& frame) const;

  // Calibrated probabilities (count x num_segmentation(), row-major) of `count` superpixel rows.
  Status SegmentationProbabilities(int fold, std::span<const float> rows, int count,
                                   std::vector<float>* probabilities) const;
  // The C geometry decision values r_l (entry l - 1 for class l).
  std::vector<float> GeometryScores(int fold, const GeometryFeatures& features) const;
  // The scene decision values t_u, one per scene type.
  std::vector<float> SceneScores(int fold, std::span<const float> descriptor) const;

 private:
  UnaryScorer() = default;
  struct Segmentation {
    std::unique_ptr<LinearPredictor> predictor;
    std::vector<int> column_of_class;  // segmentation class (1-based) -> predictor column, or -1
    double temperature = 1.0;
  };
  holiscene::UnaryClasses classes_;
  std::map<std::string, int> fold_of_frame_;
  std::map<int, Segmentation> segmentation_;                       // by fold
  std::map<int, std::vector<std::unique_ptr<SvmPredictor>>> geometry_;  // by fold, by class - 1
  std::map<int, std::vector<std::unique_ptr<SvmPredictor>>> scene_;     // by fold, by type
};

}  // namespace hs
