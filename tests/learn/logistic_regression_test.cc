// Tests for FitLogisticRegression: recovery of known weights, optimality, class weights,
// separable data, errors. Thread-safety: single-threaded.
#include "lib/learn/logistic_regression.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace hs {
namespace {

struct Data {
  Eigen::MatrixXd x;
  std::vector<int> y;
};

// Samples from p(y = 1 | x) = sigmoid(bias + w . x), x ~ N(0, I).
Data Sample(const std::vector<double>& w, double bias, int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Data d{Eigen::MatrixXd(n, static_cast<Eigen::Index>(w.size())), std::vector<int>(n)};
  for (int i = 0; i < n; ++i) {
    double t = bias;
    for (size_t k = 0; k < w.size(); ++k) {
      d.x(i, static_cast<Eigen::Index>(k)) = g(rng);
      t += w[k] * d.x(i, static_cast<Eigen::Index>(k));
    }
    d.y[i] = u(rng) < 1.0 / (1.0 + std::exp(-t)) ? 1 : 0;
  }
  return d;
}

TEST(LogisticRegressionTest, RecoversKnownWeights) {
  const std::vector<double> w = {1.5, -0.8, 0.0, 2.5};
  const Data d = Sample(w, -0.7, 40000, 11);
  LogisticFitSummary summary;
  LogisticRegressionOptions options;
  options.l2 = 0;
  const auto model = FitLogisticRegression(d.x, d.y, options, &summary);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_TRUE(summary.converged);
  EXPECT_LE(summary.iterations, 12);  // Newton from zero on a well-conditioned problem
  // The maximum-likelihood estimate's standard error at n = 40000 is ~0.02 per weight; 0.08 is
  // four of them.
  for (size_t k = 0; k < w.size(); ++k) EXPECT_NEAR(model->weights[k], w[k], 0.08) << k;
  EXPECT_NEAR(model->bias, -0.7, 0.08);
}

TEST(LogisticRegressionTest, GradientVanishesAtTheOptimum) {
  const Data d = Sample({0.9, -1.1}, 0.3, 5000, 3);
  LogisticRegressionOptions options;
  options.l2 = 0.01;
  const auto model = FitLogisticRegression(d.x, d.y, options);
  ASSERT_TRUE(model.ok());
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < d.x.rows(); ++i) {
    const double features[2] = {d.x(i, 0), d.x(i, 1)};
    const double p = model->Probability(features);
    const double r = (p - d.y[i]) / d.x.rows();
    gradient += Eigen::Vector3d(r * d.x(i, 0), r * d.x(i, 1), r);
  }
  gradient.x() += options.l2 * model->weights[0];
  gradient.y() += options.l2 * model->weights[1];
  EXPECT_LT(gradient.norm(), 1e-9);
}

TEST(LogisticRegressionTest, PositiveWeightShiftsOnlyTheBias) {
  // Weighting one class by c changes the optimum's bias by log(c) and leaves the weights (for a
  // correctly specified model, up to sampling noise).
  const Data d = Sample({1.2}, -1.0, 40000, 5);
  LogisticRegressionOptions plain, weighted;
  plain.l2 = weighted.l2 = 0;
  weighted.positive_weight = 4.0;
  const auto a = FitLogisticRegression(d.x, d.y, plain);
  const auto b = FitLogisticRegression(d.x, d.y, weighted);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_NEAR(b->bias - a->bias, std::log(4.0), 0.05);
  EXPECT_NEAR(b->weights[0], a->weights[0], 0.06);
}

TEST(LogisticRegressionTest, SeparableDataStaysFiniteWithThePenalty) {
  Eigen::MatrixXd x(200, 1);
  std::vector<int> y(200);
  for (int i = 0; i < 200; ++i) {
    x(i, 0) = i < 100 ? -1.0 - i * 0.01 : 1.0 + i * 0.01;
    y[i] = i < 100 ? 0 : 1;
  }
  LogisticRegressionOptions options;
  options.l2 = 1e-3;
  const auto model = FitLogisticRegression(x, y, options);
  ASSERT_TRUE(model.ok());
  EXPECT_TRUE(std::isfinite(model->weights[0]));
  EXPECT_GT(model->weights[0], 1.0);
  const double on_positive = 1.5, on_negative = -1.5;
  EXPECT_GT(model->Probability({&on_positive, 1}), 0.9);
  EXPECT_LT(model->Probability({&on_negative, 1}), 0.1);
}

TEST(LogisticRegressionTest, DeterministicAcrossCalls) {
  const Data d = Sample({0.5, 0.5, -0.5}, 0.1, 3000, 9);
  const auto a = FitLogisticRegression(d.x, d.y);
  const auto b = FitLogisticRegression(d.x, d.y);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->weights, b->weights);
  EXPECT_EQ(a->bias, b->bias);
}

TEST(LogisticRegressionTest, BadInputsAreErrors) {
  Eigen::MatrixXd x(3, 1);
  x << 1, 2, 3;
  EXPECT_TRUE(FitLogisticRegression(x, std::vector<int>{0, 1}).status().IsInvalidArgument());
  EXPECT_TRUE(FitLogisticRegression(x, std::vector<int>{0, 1, 2}).status().IsInvalidArgument());
  EXPECT_EQ(FitLogisticRegression(x, std::vector<int>{1, 1, 1}).status().code(),
            StatusCode::kFailedPrecondition);
  x(1, 0) = std::nan("");
  EXPECT_TRUE(FitLogisticRegression(x, std::vector<int>{0, 1, 0}).status().IsInvalidArgument());
  LogisticRegressionOptions bad;
  bad.l2 = -1;
  const auto s = FitLogisticRegression(Eigen::MatrixXd::Ones(2, 1), std::vector<int>{0, 1}, bad);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("l2"), std::string::npos);
}

}  // namespace
}  // namespace hs
