// Support vector machines with an RBF kernel: epsilon-SVR (regression) and C-SVC
// (classification, one-vs-one over every pair of classes). libsvm's svm_train does the training;
// the result is copied into a holiscene.SvmModel (schemas/learn.proto), which is all that
// prediction needs: SvmPredictor evaluates the stored kernel expansion itself, with no libsvm
// structures and no files. Callers pass raw features; training standardises each feature to
// mean 0 / variance 1 over the training rows and stores that transform in the model.
//
// Cross-validation and a (C, gamma) grid search use our own fold assignment, seeded from
// SvmOptions::seed (libsvm's svm_cross_validation draws from rand(), so we do not use it).
//
// Determinism: libsvm's svm_train for epsilon-SVR and C-SVC draws no random numbers as long as
// probability estimates are off, and we never turn them on; a model depends only on the rows,
// their order and the options. Cross-validation folds depend only on the targets, the number of
// rows, the fold count and the seed.
// Thread-safety: every function here is reentrant. libsvm's only process-wide state is its print
// hook, which TrainSvm installs once (std::call_once) to route libsvm's output into spdlog at debug
// level; nothing else in the process may change it (svm_set_print_string_function). An
// SvmPredictor is an immutable value: share one between threads freely.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "lib/core/status.h"
#include "schemas/learn.pb.h"

namespace hs {

enum class SvmType {
  kEpsilonSvr,  // regression: targets are real values
  kCSvc,        // classification: targets are integer class labels
};

struct SvmOptions {
  // Regression or classification. Default kEpsilonSvr.
  SvmType type = SvmType::kEpsilonSvr;
  // Cost of a margin violation (libsvm's -c). Unitless, finite, > 0. Default 1.
  double c = 1.0;
  // RBF width in exp(-gamma * |u - v|^2) over standardised features, units^-2; 0 means
  // 1 / num_features (libsvm's usual default). Finite, >= 0. Default 0.
  double gamma = 0.0;
  // Half-width of the epsilon-SVR tube inside which errors cost nothing (libsvm's -p), in target
  // units; unused by C-SVC. Finite, >= 0. Default 0.1.
  double epsilon = 0.1;
  // Stopping tolerance of libsvm's solver on the KKT conditions (libsvm's -e). Finite, > 0.
  // Default 1e-3.
  double tolerance = 1e-3;
  // libsvm's kernel cache (libsvm's -m). Megabytes, finite, > 0. Default 100.
  double cache_mb = 100.0;
  // libsvm's shrinking heuristic (libsvm's -h); same optimum either way, usually faster.
  // Default true.
  bool shrinking = true;
  // C-SVC: scale each class's C by n / (classes * rows of the class), so a rare class weighs as
  // much as a common one (libsvm's -wi). Default false.
  bool balance_classes = false;
  // Seed of the cross-validation fold assignment (training itself draws no random numbers).
  // Default 0.
  uint64_t seed = 0;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

// Trains on `features` (row-major, n rows of num_features raw values) and `targets` (n values:
// regression targets, or integer class labels for C-SVC). InvalidArgument naming the field for
// bad options, a size mismatch, n < 2, a non-finite value, a non-integer class label, fewer than
// two classes (C-SVC), or a parameter libsvm's own check rejects.
StatusOr<holiscene::SvmModel> TrainSvm(std::span<const double> features, int num_features,
                                       std::span<const double> targets,
                                       const SvmOptions& options = {});

// A model prepared for fast prediction: validated once, laid out flat, no per-call allocation
// after a thread's first call (scratch space is thread-local).
class SvmPredictor {
 public:
  // InvalidArgument naming the field when the model is inconsistent (sizes, counts, a
  // non-finite or out-of-range value).
  static StatusOr<SvmPredictor> Create(const holiscene::SvmModel& model);

  int num_features() const { return num_features_; }
  int num_support_vectors() const { return num_support_vectors_; }

  // The SVR value, or the C-SVC class label (one-vs-one voting; a tie goes to the class that
  // comes first in the model's labels, as in libsvm). The kernel sums run in libsvm's order, so
  // the result equals libsvm's svm_predict on the same model (bit for bit with this toolchain).
  // `features` is one raw row of num_features() values; a row of another size gives NaN (use
  // PredictSvm for a checked call). Cost: about num_support_vectors x num_features
  // subtract-multiply-adds plus num_support_vectors exp().
  double Predict(std::span<const double> features) const;

  // A two-class C-SVC's decision value, signed so that it is positive for the class labelled
  // `positive` (libsvm's decision value of the pair, negated when `positive` is the model's
  // second label): the score of a one-vs-rest classifier. NaN for a model that is not a
  // two-class C-SVC, or for a row of another size.
  double BinaryDecisionValue(std::span<const double> features, int positive) const;

  // Predictions for row-major rows of num_features() values each, into `predictions` (one per
  // row). InvalidArgument naming the argument on a size mismatch or a non-finite feature.
  Status PredictBatch(std::span<const double> features, std::span<double> predictions) const;

 private:
  SvmPredictor() = default;
  // Predict's body; with decision_of_first_pair, a C-SVC returns the decision value of the pair
  // (labels[0], labels[1]) instead of the vote.
  double Evaluate(std::span<const double> features, bool decision_of_first_pair) const;

  bool classification_ = false;
  int num_features_ = 0;
  int num_support_vectors_ = 0;
  int num_classes_ = 0;
  double gamma_ = 0.0;
  std::vector<double> mean_;             // num_features_
  std::vector<double> scale_;            // num_features_
  // Transposed for the kernel loop: num_features_ x num_support_vectors_.
  std::vector<double> support_vectors_by_feature_;
  std::vector<double> sv_coef_;          // (max(num_classes_, 2) - 1) x num_support_vectors_
  std::vector<double> rho_;
  std::vector<double> labels_;           // C-SVC: num_classes_
  std::vector<int> class_start_;         // C-SVC: first SV of each class, num_classes_ + 1
};

// One checked prediction: Create + Predict, with the row's size and finiteness checked.
StatusOr<double> PredictSvm(const holiscene::SvmModel& model, std::span<const double> features);
// Predictions for row-major rows of model.num_features() values each.
StatusOr<std::vector<double>> PredictSvmBatch(const holiscene::SvmModel& model,
                                              std::span<const double> features);

struct SvmCrossValidation {
  int folds = 0;                    // as used: min(requested, rows)
  std::vector<int> fold_of_row;     // the fold in which each row was held out, in [0, folds)
  std::vector<double> predictions;  // out-of-fold prediction of each row
  // epsilon-SVR: mean squared error of the predictions (target units^2) and their Pearson
  // correlation with the targets (0 when either is constant). 0 for C-SVC.
  double mean_squared_error = 0.0;
  double correlation = 0.0;
  // C-SVC: fraction of rows predicted correctly, in [0, 1]. 0 for epsilon-SVR.
  double accuracy = 0.0;
  // Two-class C-SVC: the out-of-fold decision values (SvmPredictor::BinaryDecisionValue,
  // positive for the larger label) and their area under the ROC curve for that label, in
  // [0, 1]. Empty and 0 otherwise.
  std::vector<double> decision_values;
  double auc = 0.0;
};

// k-fold cross-validation with k = min(folds, rows) (leave-one-out when rows < folds), folds
// >= 2. Rows are shuffled with options.seed and dealt to folds round-robin; for C-SVC the
// shuffled rows are dealt class by class, so every fold gets its share of each class. Each fold's
// model is trained (and standardised) on the other folds only. Errors as TrainSvm's, plus
// InvalidArgument for folds < 2; a fold that cannot be trained says which fold.
// `groups`, when not empty, holds one group id per row: whole groups are dealt to folds (the
// distinct ids shuffled with options.seed), so rows that are alike because they share a group
// (the proposals of one frame) are never on both sides of a fold; k = min(folds, groups), and
// the C-SVC class balancing is not applied. InvalidArgument when its size is not the rows'.
StatusOr<SvmCrossValidation> CrossValidateSvm(std::span<const double> features, int num_features,
                                              std::span<const double> targets,
                                              const SvmOptions& options, int folds,
                                              std::span<const int> groups = {});

// Area under the ROC curve of `scores` for the rows where `positive` is nonzero (the
// Mann-Whitney statistic, ties counted half), in [0, 1]; 0.5 when either side is empty.
double AreaUnderRoc(std::span<const double> scores, std::span<const uint8_t> positive);

struct SvmGridCell {
  double c = 0.0;
  double gamma = 0.0;  // as given (0 = 1 / num_features)
  double mean_squared_error = 0.0;  // epsilon-SVR
  double correlation = 0.0;         // epsilon-SVR
  double accuracy = 0.0;            // C-SVC
  double auc = 0.0;                 // two-class C-SVC
};

struct SvmGridSearchResult {
  // Every (C, gamma) tried, C-major: cells[i * gamma_values.size() + j] is (c_values[i],
  // gamma_values[j]).
  std::vector<SvmGridCell> cells;
  int best_index = -1;  // into cells
  const SvmGridCell& best() const { return cells[best_index]; }
};

// Cross-validates every (C, gamma) of the grid on the same folds (options.seed, and `groups` as
// CrossValidateSvm's) and picks the
// best: epsilon-SVR by highest correlation, ties to the lower mean squared error; two-class
// C-SVC by highest AUC, then accuracy; other C-SVC by highest accuracy; remaining ties to the
// first cell tried. options.c and options.gamma are
// replaced by the grid's values. InvalidArgument naming c_values / gamma_values when one is empty
// or holds a value out of range, plus CrossValidateSvm's errors.
StatusOr<SvmGridSearchResult> GridSearchSvm(std::span<const double> features, int num_features,
                                            std::span<const double> targets,
                                            const SvmOptions& options,
                                            std::span<const double> c_values,
                                            std::span<const double> gamma_values, int folds,
                                            std::span<const int> groups = {});

}  // namespace hs
