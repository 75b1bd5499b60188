#include "lib/learn/logistic_regression.h"

#include <cmath>
#include <string>

#include <Eigen/Cholesky>

namespace hs {
namespace {

// log(1 + exp(t)) without overflow.
double Softplus(double t) { return t > 0 ? t + std::log1p(std::exp(-t)) : std::log1p(std::exp(t)); }
double Sigmoid(double t) {
  if (t >= 0) return 1.0 / (1.0 + std::exp(-t));
  const double e = std::exp(t);
  return e / (1.0 + e);
}

}  // namespace

Status LogisticRegressionOptions::Check() const {
  if (!(l2 >= 0.0 && std::isfinite(l2)))
    return Status::InvalidArgument("l2: " + std::to_string(l2) + ", want a finite value >= 0");
  if (max_iterations < 1)
    return Status::InvalidArgument("max_iterations: " + std::to_string(max_iterations) +
                                   ", want >= 1");
  if (!(tolerance > 0.0))
    return Status::InvalidArgument("tolerance: " + std::to_string(tolerance) + ", want > 0");
  if (!(positive_weight > 0.0 && std::isfinite(positive_weight)))
    return Status::InvalidArgument("positive_weight: " + std::to_string(positive_weight) +
                                   ", want a finite value > 0");
  return Status::OK();
}

double LogisticModel::Probability(std::span<const double> features) const {
  double t = bias;
  for (size_t i = 0; i < weights.size() && i < features.size(); ++i) t += weights[i] * features[i];
  return Sigmoid(t);
}

StatusOr<LogisticModel> FitLogisticRegression(const Eigen::MatrixXd& features,
                                              std::span<const int> labels,
                                              const LogisticRegressionOptions& options,
                                              LogisticFitSummary* summary) {
  HS_RETURN_IF_ERROR(options.Check());
  const Eigen::Index n = features.rows(), d = features.cols();
  if (n == 0) return Status::InvalidArgument("features: no samples");
  if (static_cast<Eigen::Index>(labels.size()) != n)
    return Status::InvalidArgument("labels: " + std::to_string(labels.size()) + " for " +
                                   std::to_string(n) + " samples");
  if (!features.allFinite()) return Status::InvalidArgument("features: a value is not finite");
  int positives = 0;
  for (int y : labels) {
    if (y != 0 && y != 1)
      return Status::InvalidArgument("labels: " + std::to_string(y) + ", want 0 or 1");
    positives += y;
  }
  if (positives == 0 || positives == n)
    return Status::FailedPrecondition("labels: all samples are of one class");

  // Parameters theta = (w, bias); the design matrix gets a column of ones.
  Eigen::MatrixXd x(n, d + 1);
  x.leftCols(d) = features;
  x.col(d).setOnes();
  Eigen::VectorXd sample_weight(n);
  double total_weight = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    sample_weight(i) = labels[i] ? options.positive_weight : 1.0;
    total_weight += sample_weight(i);
  }
  sample_weight /= total_weight;  // the loss is a weighted mean
  Eigen::VectorXd penalty = Eigen::VectorXd::Constant(d + 1, options.l2);
  penalty(d) = 0.0;

  Eigen::VectorXd theta = Eigen::VectorXd::Zero(d + 1);
  LogisticFitSummary s;
  for (int it = 0; it < options.max_iterations; ++it) {
    const Eigen::VectorXd t = x * theta;
    Eigen::VectorXd gradient = penalty.cwiseProduct(theta);
    Eigen::VectorXd curvature(n);
    for (Eigen::Index i = 0; i < n; ++i) {
      const double p = Sigmoid(t(i));
      gradient += sample_weight(i) * (p - labels[i]) * x.row(i).transpose();
      curvature(i) = sample_weight(i) * std::max(p * (1 - p), 1e-12);
    }
    Eigen::MatrixXd hessian = x.transpose() * curvature.asDiagonal() * x;
    hessian.diagonal() += penalty;
    hessian.diagonal().array() += 1e-12;  // keeps a separable, unpenalised bias solvable
    const Eigen::VectorXd step = hessian.ldlt().solve(gradient);
    if (!step.allFinite()) return Status::Internal("logistic regression: Newton step not finite");
    theta -= step;
    s.iterations = it + 1;
    if (step.cwiseAbs().maxCoeff() < options.tolerance) {
      s.converged = true;
      break;
    }
  }
  const Eigen::VectorXd t = x * theta;
  double loss = 0;
  for (Eigen::Index i = 0; i < n; ++i)
    loss += sample_weight(i) * (Softplus(t(i)) - labels[i] * t(i));
  s.mean_log_loss = loss;
  if (summary) *summary = s;
  LogisticModel model;
  model.weights.assign(theta.data(), theta.data() + d);
  model.bias = theta(d);
  return model;
}

}  // namespace hs
