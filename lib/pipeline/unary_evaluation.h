// hs-eval unaries: how well each unary alone labels things (Lin et al. 2013, Table 1's unary
// rows), from the features stage:
//   - on the evaluated ground-truth cuboids of the eval split: accuracy of the argmax over the
//     object classes of the segmentation potential, of the geometry scores, and of a learned
//     linear combination of the two (a softmax over classes of a * seg_l + b * geo_l + c_l, fit
//     on the training frames' out-of-fold scores; with unary_models.model_from, on the training
//     frames of the experiment the models come from), per class and as confusion matrices;
//   - scene accuracy of the argmax of the scene scores, with its confusion matrix;
//   - superpixel pixel accuracy (pixels of the boundary grid whose superpixel's argmax class is
//     their ground-truth class, over labelled pixels).
// Thread-safety: reads the store in its own transactions.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "lib/pipeline/stage_context.h"

namespace hs {

struct UnaryAccuracy {
  double segmentation = 0, geometry = 0, seg_geo = 0;  // fractions in [0, 1]
};

struct UnaryEvaluation {
  std::string split;
  int frames = 0;
  int objects = 0;           // evaluated ground-truth cuboids
  UnaryAccuracy accuracy;    // over `objects`
  std::vector<std::string> classes;
  std::vector<int> class_count;
  std::vector<UnaryAccuracy> per_class;
  // Confusion matrices, [true class - 1][predicted class - 1].
  std::vector<std::vector<int>> confusion_segmentation, confusion_geometry, confusion_seg_geo;
  // The combination: weights of the segmentation and geometry scores, the per-class biases, and
  // the ground-truth rows it was fit on.
  double weight_segmentation = 0, weight_geometry = 0;
  std::vector<double> bias;
  int combination_rows = 0;
  std::string combination_source;  // the features stage the rows came from
  // The context-free detection baseline's threshold (hs-eval detect's "baseline, threshold"): a
  // candidate is labelled the combination's argmax class when that class's softmax probability
  // is >= baseline_threshold, else background; the threshold of the best release F1 over the
  // first crf.learning.train_k candidates of the same training frames (+infinity: none).
  double baseline_threshold = INFINITY;
  double baseline_threshold_f1 = 0;
  // Scene.
  int scene_frames = 0;  // frames with a known scene type
  double scene_accuracy = 0;
  std::vector<std::string> scenes;
  std::vector<std::vector<int>> confusion_scene;
  // Superpixels.
  int64_t labelled_pixels = 0;
  double superpixel_pixel_accuracy = 0;
};

StatusOr<UnaryEvaluation> EvaluateUnaries(const StageContext& context);
std::string ToJson(const UnaryEvaluation& e);

// The combination's fit, exposed for tests: softmax regression over `classes` classes of
// score_l = a * seg[i][l] + b * geo[i][l] + bias[l] on rows with labels in [0, classes),
// by full-batch gradient descent from a = b = 1, bias = 0 (deterministic), L2 1e-4 on all.
struct ScoreCombination {
  double a = 1, b = 1;
  std::vector<double> bias;
  int Predict(const float* seg, const float* geo) const;
  // The argmax class (0-based) and its softmax probability.
  int PredictWithProbability(const float* seg, const float* geo, double* probability) const;
};
ScoreCombination FitScoreCombination(const std::vector<std::vector<float>>& seg,
                                     const std::vector<std::vector<float>>& geo,
                                     const std::vector<int>& labels, int classes);

}  // namespace hs
