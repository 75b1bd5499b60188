// Linear support vector machines: one-vs-rest classification with liblinear's L2-regularised
// L2-loss SVM solved in the primal (liblinear -s 2, L2R_L2LOSS_SVC) or the dual (-s 1). liblinear's train does the
// training; the result is copied into a holiscene.LinearModel (schemas/learn.proto, which
// documents the prediction formula), which is all that prediction needs: LinearPredictor
// evaluates every class's decision value for a batch of rows as one matrix product, with no
// liblinear structures and no files. Callers pass raw features; training can standardise each
// feature to mean 0 / variance 1 over the training rows and stores that transform in the model.
//
// Multi-class problems are one-vs-rest exactly as liblinear does them: class c's problem weighs
// its own rows by c * w_c and all other rows by c (w_c = the class weight, 1 unless classes are
// balanced); a binary problem is a single problem, labels[0] (weighted w_0) against labels[1]
// (weighted w_1), and its one weight vector w is stored as the two rows +w and -w.
//
// Determinism: the primal trust-region Newton solver draws no random numbers; the dual
// coordinate-descent solver (LinearSvmOptions::dual, liblinear -s 1) draws its row order from
// rand(), so dual trainings are serialised process-wide with rand() seeded from the options. A
// model depends only on the rows, their order and the options, and training twice gives
// byte-identical models.
// Thread-safety: every function here is reentrant. liblinear's only process-wide state is its
// print hook, which TrainLinearSvm installs once (std::call_once) to route liblinear's output
// into spdlog at debug level; nothing else in the process may change it
// (set_print_string_function). A LinearPredictor is immutable after Create: share one between
// threads freely.
#pragma once

#include <span>
#include <vector>

#include <Eigen/Core>

#include "lib/core/status.h"
#include "schemas/learn.pb.h"

namespace hs {

struct LinearSvmOptions {
  // Cost of a margin violation (liblinear's -c), on the squared hinge loss. Unitless, finite,
  // > 0. Default 1.
  double c = 1.0;
  // Stopping tolerance of liblinear's primal solver (liblinear's -e): Newton steps stop once
  // |grad f(w)| <= tolerance * max(min(n+, n-), 1) / n * |grad f(0)| (n+ and n- the rows on
  // either side of the one-vs-rest problem). Unitless, finite, > 0. Default 0.01 (liblinear's
  // default for -s 2).
  double tolerance = 0.01;
  // Weight each class's rows by n / (k * n_class) (n rows, k classes, n_class rows of the
  // class; liblinear's -wi), so that every class carries the same total cost. Default true.
  bool balance_classes = true;
  // Value of liblinear's constant bias feature appended to every (standardised) row; its
  // weight is the intercept, regularised like the other weights. < 0 means no bias feature
  // (the decision functions pass through the origin). Unitless, finite. Default 1.
  double bias = 1.0;
  // Fit a per-feature mean and scale (population standard deviation; 1 for a constant
  // feature) on the training rows, train on the standardised rows and store the transform in
  // the model. Default true.
  bool standardise = true;

  // Solve the dual by coordinate descent (liblinear -s 1, L2R_L2LOSS_SVC_DUAL) instead of the
  // primal: the same problem, usually many times faster on dense rows with n >> d. The dual
  // solver visits rows in an order drawn from rand(); to keep training deterministic, dual
  // trainings are serialised process-wide and rand() is seeded with `seed` before each.
  // Default false.
  bool dual = false;
  // Seed of the dual solver's row order. Default 0.
  uint64_t seed = 0;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

// Trains on `features` (row-major, n rows of num_features raw values) and `labels` (n integer
// class labels, any values). InvalidArgument naming the field for bad options, num_features
// < 1, a size mismatch, n < 2, a non-finite feature, fewer than two classes, or a parameter
// liblinear's own check rejects. Memory: besides the caller's rows, liblinear's sparse copy of
// them, 16 bytes per nonzero (standardised) value plus 32 per row: about 1.3 GB for 100k rows
// of 815 dense features.
StatusOr<holiscene::LinearModel> TrainLinearSvm(std::span<const float> features, int num_features,
                                                std::span<const int> labels,
                                                const LinearSvmOptions& options = {});

// A model prepared for prediction: validated once, with the standardisation and the bias folded
// into raw-feature weights, f(x) = x W + b.
class LinearPredictor {
 public:
  // InvalidArgument naming the field when the model is inconsistent (sizes, repeated labels, a
  // non-finite value, a scale <= 0).
  static StatusOr<LinearPredictor> Create(const holiscene::LinearModel& model);

  int num_features() const { return static_cast<int>(weights_.rows()); }
  int num_classes() const { return static_cast<int>(labels_.size()); }
  // The class of each column of DecisionValues' output, the model's labels.
  const std::vector<int>& labels() const { return labels_; }

  // One-vs-rest decision values of n rows: `features` holds n x num_features() raw values,
  // row-major; `out` receives n x num_classes() values, row-major, out[i * k + c] being class
  // labels()[c]'s for row i. The argmax of a row (ties to the first) is liblinear's predicted
  // label, except that liblinear gives a binary model's exact 0 to labels()[1]. One matrix
  // product in double precision (the rows are converted once), rounded to float at the end.
  // InvalidArgument naming the argument on a size mismatch or a non-finite feature.
  Status DecisionValues(std::span<const float> features, std::span<float> out) const;

 private:
  LinearPredictor() = default;

  std::vector<int> labels_;
  Eigen::MatrixXd weights_;     // num_features x num_classes, raw-feature weights
  Eigen::RowVectorXd offsets_;  // num_classes, intercepts on raw features
};

// For tests: trains exactly as TrainLinearSvm does, then asks liblinear's own predict_values,
// on the model liblinear returned, for the decision values of `query` (raw rows of
// num_features values, standardised with the trained model's transform and given the bias
// feature as liblinear's predict does). Returns the model and n_query x num_classes values laid
// out as DecisionValues' (a binary model's single value v as v, -v). Errors as TrainLinearSvm's,
// plus InvalidArgument naming `query` when its size is not a multiple of num_features or a value
// is not finite.
struct LiblinearReference {
  holiscene::LinearModel model;
  std::vector<double> decision_values;
};
StatusOr<LiblinearReference> TrainAndPredictWithLiblinear(std::span<const float> features,
                                                          int num_features,
                                                          std::span<const int> labels,
                                                          const LinearSvmOptions& options,
                                                          std::span<const float> query);

}  // namespace hs
