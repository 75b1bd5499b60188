// Logistic regression: p(y = 1 | x) = 1 / (1 + exp(-(bias + w . x))), fitted by L2-regularised
// maximum likelihood with Newton's method (iteratively reweighted least squares). It learns the
// weights that turn the boundary detector's cues into a probability of boundary, and is small
// and exact enough to be a general tool: the objective is strictly convex (the L2 term), so the
// optimum is unique and Newton reaches it in a few iterations from zero.
//
// Determinism: no randomness; the result depends only on the samples and their order.
// Thread-safety: FitLogisticRegression is reentrant; a LogisticModel is a value type.
#pragma once

#include <span>
#include <vector>

#include <Eigen/Core>

#include "lib/core/status.h"

namespace hs {

struct LogisticRegressionOptions {
  // Weight of the L2 penalty 0.5 * l2 * |w|^2 on the weights (not the bias), relative to the
  // mean log-loss over the samples. Unitless, >= 0. Default 1e-4.
  double l2 = 1e-4;
  // Newton iterations at most. Count, >= 1. Default 50.
  int max_iterations = 50;
  // Stop when the Newton step's largest component is below this. Unitless, > 0. Default 1e-9.
  double tolerance = 1e-9;
  // Weight of each positive sample relative to a negative one (class balance). Unitless, > 0.
  // Default 1.
  double positive_weight = 1.0;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

struct LogisticModel {
  std::vector<double> weights;  // one per feature
  double bias = 0.0;

  // The probability of y = 1 for one sample (features.size() == weights.size()).
  double Probability(std::span<const double> features) const;
};

struct LogisticFitSummary {
  int iterations = 0;
  bool converged = false;
  double mean_log_loss = 0.0;  // at the optimum, without the penalty
};

// Fits the model to `features` (one row per sample) and `labels` (0 or 1, one per row).
// InvalidArgument for bad options, a size mismatch, no samples, labels other than 0/1, or a
// non-finite feature; FailedPrecondition when all labels are equal (there is nothing to learn:
// the unpenalised bias would diverge).
StatusOr<LogisticModel> FitLogisticRegression(const Eigen::MatrixXd& features,
                                              std::span<const int> labels,
                                              const LogisticRegressionOptions& options = {},
                                              LogisticFitSummary* summary = nullptr);

}  // namespace hs
