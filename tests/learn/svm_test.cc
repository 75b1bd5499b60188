#include "lib/learn/svm.h"

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <libsvm/svm.h>

#include "lib/core/rng.h"

namespace hs {
namespace {

struct Data {
  int num_features = 0;
  std::vector<double> x;  // row-major
  std::vector<double> y;
  int rows() const { return static_cast<int>(y.size()); }
  std::span<const double> Row(int i) const {
    return std::span<const double>(x).subspan(static_cast<size_t>(i) * num_features, num_features);
  }
};

// y = sin(x0) + 0.5 x1^2 + N(0, noise^2), x uniform in [-3, 3]^2.
Data SmoothRegression(int n, double noise, uint64_t seed) {
  Rng rng(seed);
  Data d;
  d.num_features = 2;
  for (int i = 0; i < n; ++i) {
    const double x0 = rng.Uniform(-3, 3), x1 = rng.Uniform(-3, 3);
    d.x.push_back(x0);
    d.x.push_back(x1);
    d.y.push_back(std::sin(x0) + 0.5 * x1 * x1 + noise * rng.Normal());
  }
  return d;
}

// Isotropic Gaussian blobs (sd `spread`) in 2-D, rows interleaved over the classes.
Data Blobs(const std::vector<std::pair<double, double>>& centres, const std::vector<int>& labels,
           int per_class, double spread, uint64_t seed) {
  Rng rng(seed);
  Data d;
  d.num_features = 2;
  for (int i = 0; i < per_class; ++i)
    for (size_t k = 0; k < centres.size(); ++k) {
      d.x.push_back(centres[k].first + spread * rng.Normal());
      d.x.push_back(centres[k].second + spread * rng.Normal());
      d.y.push_back(labels[k]);
    }
  return d;
}

Data ThreeBlobs(int per_class, uint64_t seed) {
  // Labels not in 0..k-1 and not sorted, to exercise libsvm's label order.
  return Blobs({{0, 0}, {4, 0}, {0, 4}}, {7, -2, 3}, per_class, 0.8, seed);
}

double Rmse(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(s / a.size());
}

double Pearson(const std::vector<double>& a, const std::vector<double>& b) {
  double ma = 0, mb = 0;
  for (size_t i = 0; i < a.size(); ++i) ma += a[i], mb += b[i];
  ma /= a.size();
  mb /= b.size();
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

double Accuracy(const std::vector<double>& predicted, const std::vector<double>& truth) {
  int correct = 0;
  for (size_t i = 0; i < truth.size(); ++i) correct += predicted[i] == truth[i];
  return static_cast<double>(correct) / truth.size();
}

std::vector<double> PredictAll(const holiscene::SvmModel& model, const Data& data) {
  auto predictions = PredictSvmBatch(model, data.x);
  EXPECT_TRUE(predictions.ok()) << predictions.status().ToString();
  return predictions.ok() ? *predictions : std::vector<double>();
}

// libsvm trained directly on the rows standardised with the model's own transform, and asked
// through svm_predict: the reference PredictSvm must reproduce.
class LibsvmReference {
 public:
  LibsvmReference(const holiscene::SvmModel& model, const Data& train) : model_(model) {
    const int n = train.rows(), d = train.num_features;
    nodes_.resize(static_cast<size_t>(n) * (d + 1));
    rows_.resize(n);
    y_ = train.y;
    for (int i = 0; i < n; ++i) {
      rows_[i] = Standardise(train.Row(i), &nodes_[static_cast<size_t>(i) * (d + 1)]);
    }
    problem_.l = n;
    problem_.y = y_.data();
    problem_.x = rows_.data();
    param_.svm_type = model.type() == holiscene::SvmModel::C_SVC ? C_SVC : EPSILON_SVR;
    param_.kernel_type = RBF;
    param_.degree = 3;
    param_.gamma = model.gamma();
    param_.cache_size = 100;
    param_.eps = model.tolerance();
    param_.C = model.c();
    param_.p = model.epsilon();
    param_.nu = 0.5;
    param_.shrinking = model.shrinking() ? 1 : 0;
    param_.probability = 0;
    EXPECT_EQ(svm_check_parameter(&problem_, &param_), nullptr);
    model_ptr_ = svm_train(&problem_, &param_);
  }
  ~LibsvmReference() { svm_free_and_destroy_model(&model_ptr_); }

  int num_support_vectors() const { return model_ptr_->l; }

  double Predict(std::span<const double> row) const {
    std::vector<svm_node> nodes(row.size() + 1);
    return svm_predict(model_ptr_, Standardise(row, nodes.data()));
  }
  // A two-class model's decision value, libsvm's sign (positive for its first label).
  double DecisionValue(std::span<const double> row) const {
    std::vector<svm_node> nodes(row.size() + 1);
    double value = 0;
    svm_predict_values(model_ptr_, Standardise(row, nodes.data()), &value);
    return value;
  }

 private:
  svm_node* Standardise(std::span<const double> row, svm_node* out) const {
    const int d = static_cast<int>(row.size());
    for (int j = 0; j < d; ++j) {
      out[j].index = j + 1;
      out[j].value = (row[j] - model_.feature_mean(j)) / model_.feature_scale(j);
    }
    out[d].index = -1;
    return out;
  }

  const holiscene::SvmModel& model_;
  std::vector<svm_node> nodes_;
  std::vector<svm_node*> rows_;
  std::vector<double> y_;
  svm_problem problem_{};
  svm_parameter param_{};
  svm_model* model_ptr_ = nullptr;
};

SvmOptions RegressionOptions() {
  SvmOptions o;
  o.type = SvmType::kEpsilonSvr;
  o.c = 10.0;
  o.epsilon = 0.05;
  return o;
}

SvmOptions ClassificationOptions() {
  SvmOptions o;
  o.type = SvmType::kCSvc;
  return o;
}

TEST(SvmTest, SvrFitsASmoothFunction) {
  const Data train = SmoothRegression(400, 0.05, 1), test = SmoothRegression(300, 0.0, 2);
  auto model = TrainSvm(train.x, train.num_features, train.y, RegressionOptions());
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ(model->num_features(), 2);
  EXPECT_EQ(model->num_training_rows(), 400);
  EXPECT_DOUBLE_EQ(model->gamma(), 0.5);  // the default, 1 / num_features
  EXPECT_GT(model->num_support_vectors(), 0);
  EXPECT_LT(model->num_support_vectors(), 400);
  const std::vector<double> predicted = PredictAll(*model, test);
  // Noise-free test targets span about [-1, 4.5]; the fit's error is a few hundredths.
  EXPECT_GT(Pearson(predicted, test.y), 0.99);
  EXPECT_LT(Rmse(predicted, test.y), 0.1);
}

TEST(SvmTest, SvrPredictionEqualsLibsvmPredict) {
  const Data train = SmoothRegression(300, 0.05, 3), test = SmoothRegression(200, 0.0, 4);
  auto model = TrainSvm(train.x, train.num_features, train.y, RegressionOptions());
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  const LibsvmReference reference(*model, train);
  EXPECT_EQ(reference.num_support_vectors(), model->num_support_vectors());
  auto predictor = SvmPredictor::Create(*model);
  ASSERT_TRUE(predictor.ok()) << predictor.status().ToString();
  for (const Data* data : {&train, &test})
    for (int i = 0; i < data->rows(); ++i)
      EXPECT_NEAR(predictor->Predict(data->Row(i)), reference.Predict(data->Row(i)), 1e-9)
          << "row " << i;
}

TEST(SvmTest, CsvcPredictionEqualsLibsvmPredictOnThreeClasses) {
  // Overlapping blobs, so the decision functions are far from trivial.
  const Data train = Blobs({{0, 0}, {2, 0}, {0, 2}}, {7, -2, 3}, 80, 1.0, 5);
  SvmOptions options = ClassificationOptions();
  options.c = 3.0;
  auto model = TrainSvm(train.x, train.num_features, train.y, options);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  ASSERT_EQ(model->num_classes(), 3);
  // libsvm's order: first appearance in the rows.
  EXPECT_EQ(model->labels(0), 7);
  EXPECT_EQ(model->labels(1), -2);
  EXPECT_EQ(model->labels(2), 3);
  EXPECT_EQ(model->rho_size(), 3);
  EXPECT_EQ(model->sv_coef_size(), 2 * model->num_support_vectors());
  const LibsvmReference reference(*model, train);
  EXPECT_EQ(reference.num_support_vectors(), model->num_support_vectors());
  auto predictor = SvmPredictor::Create(*model);
  ASSERT_TRUE(predictor.ok()) << predictor.status().ToString();
  // A dense grid over the region, boundaries included.
  int compared = 0;
  for (double a = -3; a <= 5; a += 0.1)
    for (double b = -3; b <= 5; b += 0.1) {
      const double row[2] = {a, b};
      ASSERT_EQ(predictor->Predict(row), reference.Predict(row)) << a << ", " << b;
      ++compared;
    }
  EXPECT_GT(compared, 6000);
}

TEST(SvmTest, CsvcSeparatesTwoBlobs) {
  const Data train = Blobs({{0, 0}, {3, 3}}, {-1, 1}, 100, 0.8, 6);
  const Data test = Blobs({{0, 0}, {3, 3}}, {-1, 1}, 200, 0.8, 7);
  auto model = TrainSvm(train.x, train.num_features, train.y, ClassificationOptions());
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_EQ(model->num_classes(), 2);
  EXPECT_EQ(model->labels(0), 1);  // libsvm puts +1 first in a -1/+1 problem
  // Centres 4.2 sd apart: the Bayes error is about 1.8%.
  EXPECT_GT(Accuracy(PredictAll(*model, test), test.y), 0.95);
}

TEST(SvmTest, BinaryDecisionValueEqualsLibsvmsAndIsSignedForTheGivenClass) {
  // Labels 0 and 1, with 0 first in the rows: libsvm's decision value is positive for 0.
  const Data train = Blobs({{0, 0}, {2, 1}}, {0, 1}, 60, 1.0, 21);
  auto model = TrainSvm(train.x, train.num_features, train.y, ClassificationOptions());
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  ASSERT_EQ(model->labels(0), 0);
  const LibsvmReference reference(*model, train);
  auto predictor = SvmPredictor::Create(*model);
  ASSERT_TRUE(predictor.ok());
  for (double a = -2; a <= 4; a += 0.25)
    for (double b = -2; b <= 3; b += 0.25) {
      const double row[2] = {a, b};
      const double libsvm = reference.DecisionValue(row);
      EXPECT_NEAR(predictor->BinaryDecisionValue(row, 0), libsvm, 1e-12 * (1 + std::abs(libsvm)));
      EXPECT_NEAR(predictor->BinaryDecisionValue(row, 1), -libsvm, 1e-12 * (1 + std::abs(libsvm)));
      // The sign agrees with the vote.
      if (std::abs(libsvm) > 1e-9)
        EXPECT_EQ(predictor->Predict(row), predictor->BinaryDecisionValue(row, 1) > 0 ? 1 : 0);
    }
  const Data three = ThreeBlobs(20, 3);
  auto multi = TrainSvm(three.x, three.num_features, three.y, ClassificationOptions());
  ASSERT_TRUE(multi.ok());
  const double row[2] = {0, 0};
  EXPECT_TRUE(std::isnan(SvmPredictor::Create(*multi)->BinaryDecisionValue(row, 7)));
}

TEST(SvmTest, BalancedClassesRaiseTheRareClassesRecallAndCrossValidationGivesAuc) {
  // 300 of class 0 against 30 of class 1, overlapping.
  Data train = Blobs({{0, 0}}, {0}, 300, 1.0, 31);
  const Data rare = Blobs({{1.5, 0}}, {1}, 30, 1.0, 32);
  train.x.insert(train.x.end(), rare.x.begin(), rare.x.end());
  train.y.insert(train.y.end(), rare.y.begin(), rare.y.end());
  const Data test = Blobs({{1.5, 0}}, {1}, 200, 1.0, 33);
  SvmOptions plain = ClassificationOptions();
  SvmOptions balanced = plain;
  balanced.balance_classes = true;
  auto a = TrainSvm(train.x, 2, train.y, plain);
  auto b = TrainSvm(train.x, 2, train.y, balanced);
  ASSERT_TRUE(a.ok() && b.ok());
  const double recall_plain = Accuracy(PredictAll(*a, test), test.y);
  const double recall_balanced = Accuracy(PredictAll(*b, test), test.y);
  EXPECT_GT(recall_balanced, recall_plain + 0.2) << recall_plain << " " << recall_balanced;
  auto cv = CrossValidateSvm(train.x, 2, train.y, balanced, 3);
  ASSERT_TRUE(cv.ok());
  ASSERT_EQ(cv->decision_values.size(), train.y.size());
  // Centres 1.5 sd apart: the best AUC is about Phi(1.5 / sqrt(2)) = 0.86.
  EXPECT_GT(cv->auc, 0.75);
  EXPECT_LT(cv->auc, 0.95);
}

TEST(SvmTest, AreaUnderRocCountsTiesHalf) {
  const std::vector<double> scores = {0.1, 0.4, 0.35, 0.8};
  const std::vector<uint8_t> positive = {0, 0, 1, 1};
  EXPECT_DOUBLE_EQ(AreaUnderRoc(scores, positive), 0.75);
  const std::vector<double> tied = {1, 1, 1, 1};
  EXPECT_DOUBLE_EQ(AreaUnderRoc(tied, positive), 0.5);
  const std::vector<uint8_t> none = {0, 0, 0, 0};
  EXPECT_DOUBLE_EQ(AreaUnderRoc(scores, none), 0.5);
}

TEST(SvmTest, CsvcSeparatesThreeBlobs) {
  const Data train = ThreeBlobs(100, 8), test = ThreeBlobs(200, 9);
  auto model = TrainSvm(train.x, train.num_features, train.y, ClassificationOptions());
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_GT(Accuracy(PredictAll(*model, test), test.y), 0.95);
}

TEST(SvmTest, ProtoRoundTripPredictsTheSame) {
  const Data train = SmoothRegression(200, 0.05, 10), test = SmoothRegression(100, 0.0, 11);
  const Data blobs = ThreeBlobs(50, 12), blobs_test = ThreeBlobs(50, 13);
  auto svr = TrainSvm(train.x, 2, train.y, RegressionOptions());
  auto svc = TrainSvm(blobs.x, 2, blobs.y, ClassificationOptions());
  ASSERT_TRUE(svr.ok() && svc.ok());
  for (const auto& [model, data] :
       {std::pair{&*svr, &test}, std::pair{&*svc, &blobs_test}}) {
    std::string bytes;
    ASSERT_TRUE(model->SerializeToString(&bytes));
    holiscene::SvmModel parsed;
    ASSERT_TRUE(parsed.ParseFromString(bytes));
    const std::vector<double> before = PredictAll(*model, *data), after = PredictAll(parsed, *data);
    ASSERT_EQ(before.size(), static_cast<size_t>(data->rows()));
    EXPECT_EQ(before, after);  // bit for bit
  }
}

TEST(SvmTest, PredictBatchEqualsPredict) {
  const Data train = SmoothRegression(200, 0.05, 14), test = SmoothRegression(50, 0.0, 15);
  auto model = TrainSvm(train.x, 2, train.y, RegressionOptions());
  ASSERT_TRUE(model.ok());
  auto predictor = SvmPredictor::Create(*model);
  ASSERT_TRUE(predictor.ok());
  const std::vector<double> batch = PredictAll(*model, test);
  ASSERT_EQ(batch.size(), 50u);
  for (int i = 0; i < test.rows(); ++i) {
    EXPECT_EQ(batch[i], predictor->Predict(test.Row(i)));
    auto single = PredictSvm(*model, test.Row(i));
    ASSERT_TRUE(single.ok());
    EXPECT_EQ(*single, batch[i]);
  }
}

TEST(SvmTest, StandardisationIsStoredAndConstantFeaturesGetScaleOne) {
  Data train = SmoothRegression(100, 0.05, 16);
  // Add a constant third feature and stretch the second by 1000.
  Data wide;
  wide.num_features = 3;
  wide.y = train.y;
  for (int i = 0; i < train.rows(); ++i) {
    wide.x.push_back(train.x[2 * i]);
    wide.x.push_back(1000.0 * train.x[2 * i + 1]);
    wide.x.push_back(0.1);
  }
  auto model = TrainSvm(wide.x, 3, wide.y, RegressionOptions());
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  ASSERT_EQ(model->feature_scale_size(), 3);
  EXPECT_NEAR(model->feature_scale(1) / model->feature_scale(0), 1000.0, 200.0);
  EXPECT_EQ(model->feature_scale(2), 1.0);
  EXPECT_NEAR(model->feature_mean(2), 0.1, 1e-15);
  // The stretched feature does not dominate: the fit is as good as on the original data.
  const std::vector<double> fitted = PredictAll(*model, wide);
  EXPECT_GT(Pearson(fitted, wide.y), 0.99);
}

TEST(SvmTest, TrainingIsDeterministic) {
  const Data train = SmoothRegression(300, 0.05, 17);
  const Data blobs = ThreeBlobs(60, 18);
  for (int run = 0; run < 2; ++run) {
    const Data& data = run == 0 ? train : blobs;
    const SvmOptions options = run == 0 ? RegressionOptions() : ClassificationOptions();
    auto a = TrainSvm(data.x, 2, data.y, options);
    auto b = TrainSvm(data.x, 2, data.y, options);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_EQ(a->SerializeAsString(), b->SerializeAsString());
  }
}

TEST(SvmTest, CrossValidationIsDeterministicFromTheSeed) {
  const Data data = SmoothRegression(120, 0.05, 19);
  SvmOptions options = RegressionOptions();
  options.seed = 42;
  auto a = CrossValidateSvm(data.x, 2, data.y, options, 5);
  auto b = CrossValidateSvm(data.x, 2, data.y, options, 5);
  options.seed = 43;
  auto c = CrossValidateSvm(data.x, 2, data.y, options, 5);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok()) << a.status().ToString();
  EXPECT_EQ(a->folds, 5);
  EXPECT_EQ(a->fold_of_row, b->fold_of_row);
  EXPECT_EQ(a->predictions, b->predictions);
  EXPECT_EQ(a->mean_squared_error, b->mean_squared_error);
  EXPECT_EQ(a->correlation, b->correlation);
  EXPECT_NE(a->fold_of_row, c->fold_of_row);
  // Folds are balanced (24 rows each), and the out-of-fold fit is good.
  std::vector<int> sizes(5, 0);
  for (int f : a->fold_of_row) ++sizes[f];
  EXPECT_EQ(sizes, std::vector<int>(5, 24));
  EXPECT_GT(a->correlation, 0.98);
  EXPECT_NEAR(a->mean_squared_error, Rmse(a->predictions, data.y) * Rmse(a->predictions, data.y),
              1e-12);
}

TEST(SvmTest, CrossValidationKeepsGroupsTogether) {
  const Data data = SmoothRegression(120, 0.05, 23);
  SvmOptions options = RegressionOptions();
  options.seed = 5;
  std::vector<int> groups(120);
  for (int i = 0; i < 120; ++i) groups[i] = (i * 7) % 10;  // 10 groups of 12 rows, interleaved
  auto cv = CrossValidateSvm(data.x, 2, data.y, options, 3, groups);
  ASSERT_TRUE(cv.ok()) << cv.status().ToString();
  EXPECT_EQ(cv->folds, 3);
  std::vector<int> fold_of_group(10, -1);
  std::vector<int> groups_per_fold(3, 0);
  for (int i = 0; i < 120; ++i) {
    if (fold_of_group[groups[i]] < 0) {
      fold_of_group[groups[i]] = cv->fold_of_row[i];
      ++groups_per_fold[cv->fold_of_row[i]];
    }
    EXPECT_EQ(cv->fold_of_row[i], fold_of_group[groups[i]]) << "row " << i;
  }
  // 10 groups dealt round-robin to 3 folds: 4, 3 and 3.
  std::sort(groups_per_fold.begin(), groups_per_fold.end());
  EXPECT_EQ(groups_per_fold, (std::vector<int>{3, 3, 4}));
  // Fewer groups than folds: one fold per group; one group or a wrong size is an error.
  std::vector<int> two(120);
  for (int i = 0; i < 120; ++i) two[i] = i % 2;
  auto cv2 = CrossValidateSvm(data.x, 2, data.y, options, 3, two);
  ASSERT_TRUE(cv2.ok());
  EXPECT_EQ(cv2->folds, 2);
  const std::vector<int> one(120, 4);
  EXPECT_EQ(CrossValidateSvm(data.x, 2, data.y, options, 3, one).status().code(),
            StatusCode::kInvalidArgument);
  const std::vector<int> short_groups(7, 0);
  const Status bad = CrossValidateSvm(data.x, 2, data.y, options, 3, short_groups).status();
  EXPECT_EQ(bad.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.message().find("groups"), std::string::npos) << bad.message();
}

TEST(SvmTest, CrossValidationStratifiesClassesAndFallsBackToLeaveOneOut) {
  const Data blobs = ThreeBlobs(20, 20);
  auto cv = CrossValidateSvm(blobs.x, 2, blobs.y, ClassificationOptions(), 4);
  ASSERT_TRUE(cv.ok()) << cv.status().ToString();
  // 20 rows per class over 4 folds: 5 of each class in every fold.
  for (int fold = 0; fold < 4; ++fold)
    for (int label : {7, -2, 3}) {
      int count = 0;
      for (int i = 0; i < blobs.rows(); ++i)
        count += cv->fold_of_row[i] == fold && blobs.y[i] == label;
      EXPECT_EQ(count, 5) << "fold " << fold << " label " << label;
    }
  EXPECT_GT(cv->accuracy, 0.95);

  const Data small = SmoothRegression(6, 0.05, 21);
  auto loo = CrossValidateSvm(small.x, 2, small.y, RegressionOptions(), 10);
  ASSERT_TRUE(loo.ok()) << loo.status().ToString();
  EXPECT_EQ(loo->folds, 6);
  std::vector<int> sorted = loo->fold_of_row;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(sorted, (std::vector<int>{0, 1, 2, 3, 4, 5}));
}

TEST(SvmTest, GridSearchAvoidsAnUnderfittingGamma) {
  // A wiggly target: a nearly linear kernel (tiny gamma) cannot follow it.
  Rng rng(22);
  Data data;
  data.num_features = 2;
  for (int i = 0; i < 200; ++i) {
    const double x0 = rng.Uniform(-3, 3), x1 = rng.Uniform(-3, 3);
    data.x.push_back(x0);
    data.x.push_back(x1);
    data.y.push_back(std::sin(3 * x0) + 0.3 * x1 + 0.05 * rng.Normal());
  }
  const std::vector<double> c_values = {1, 10};
  const std::vector<double> gamma_values = {1e-4, 0.5, 2};
  auto grid = GridSearchSvm(data.x, 2, data.y, RegressionOptions(), c_values, gamma_values, 5);
  ASSERT_TRUE(grid.ok()) << grid.status().ToString();
  ASSERT_EQ(grid->cells.size(), 6u);
  for (size_t i = 0; i < c_values.size(); ++i)
    for (size_t j = 0; j < gamma_values.size(); ++j) {
      EXPECT_EQ(grid->cells[i * 3 + j].c, c_values[i]);
      EXPECT_EQ(grid->cells[i * 3 + j].gamma, gamma_values[j]);
    }
  EXPECT_NE(grid->best().gamma, 1e-4);
  EXPECT_GT(grid->best().correlation, 0.9);
  for (const SvmGridCell& cell : grid->cells) {
    EXPECT_LE(cell.correlation, grid->best().correlation);
    if (cell.gamma == 1e-4) {
      EXPECT_LT(cell.correlation, 0.6);
    }
  }
}

void ExpectInvalid(const Status& status, const std::string& field) {
  EXPECT_TRUE(status.IsInvalidArgument()) << status.ToString();
  EXPECT_NE(status.message().find(field), std::string::npos)
      << "'" << status.message() << "' does not name " << field;
}

TEST(SvmTest, BadInputIsInvalidArgumentNamingTheField) {
  const Data data = SmoothRegression(20, 0.05, 23);
  const SvmOptions options = RegressionOptions();

  std::vector<double> odd = data.x;
  odd.pop_back();
  ExpectInvalid(TrainSvm(odd, 2, data.y, options).status(), "features");
  ExpectInvalid(TrainSvm(data.x, 2, std::span(data.y).first(19), options).status(), "targets");
  ExpectInvalid(TrainSvm(data.x, 0, data.y, options).status(), "num_features");
  ExpectInvalid(TrainSvm(data.Row(0), 2, std::span(data.y).first(1), options).status(),
                "features");

  std::vector<double> nan = data.x;
  nan[7] = std::nan("");
  ExpectInvalid(TrainSvm(nan, 2, data.y, options).status(), "features: row 3, feature 1");

  SvmOptions bad = options;
  bad.c = 0.0;
  ExpectInvalid(TrainSvm(data.x, 2, data.y, bad).status(), "c:");
  bad = options;
  bad.gamma = -1;
  ExpectInvalid(bad.Check(), "gamma");
  bad = options;
  bad.tolerance = 0;
  ExpectInvalid(bad.Check(), "tolerance");

  const std::vector<double> one_class(20, 4.0);
  ExpectInvalid(TrainSvm(data.x, 2, one_class, ClassificationOptions()).status(), "targets");
  std::vector<double> fractional(20, 0.0);
  fractional[0] = 1.5;
  ExpectInvalid(TrainSvm(data.x, 2, fractional, ClassificationOptions()).status(), "targets");

  ExpectInvalid(CrossValidateSvm(data.x, 2, data.y, options, 1).status(), "folds");
  const std::vector<double> none;
  const std::vector<double> gammas = {0.5};
  ExpectInvalid(GridSearchSvm(data.x, 2, data.y, options, none, gammas, 5).status(), "c_values");
  const std::vector<double> bad_c = {1, -1};
  ExpectInvalid(GridSearchSvm(data.x, 2, data.y, options, bad_c, gammas, 5).status(),
                "c_values[1]");
}

TEST(SvmTest, CorruptModelIsInvalidArgumentNamingTheField) {
  const Data blobs = ThreeBlobs(30, 24);
  auto trained = TrainSvm(blobs.x, 2, blobs.y, ClassificationOptions());
  ASSERT_TRUE(trained.ok());
  const double row[2] = {1, 1};
  ASSERT_TRUE(PredictSvm(*trained, row).ok());

  holiscene::SvmModel m = *trained;
  m.set_num_support_vectors(m.num_support_vectors() + 1);
  ExpectInvalid(PredictSvm(m, row).status(), "support_vectors");

  m = *trained;
  m.set_class_sv_counts(0, m.class_sv_counts(0) + 1);
  ExpectInvalid(PredictSvm(m, row).status(), "class_sv_counts");

  m = *trained;
  m.mutable_rho()->RemoveLast();
  ExpectInvalid(PredictSvm(m, row).status(), "rho");

  m = *trained;
  m.mutable_sv_coef()->RemoveLast();
  ExpectInvalid(PredictSvm(m, row).status(), "sv_coef");

  m = *trained;
  m.set_feature_scale(1, 0.0);
  ExpectInvalid(PredictSvm(m, row).status(), "feature_scale[1]");

  m = *trained;
  m.clear_type();
  ExpectInvalid(PredictSvm(m, row).status(), "type");

  const double short_row[1] = {1};
  ExpectInvalid(PredictSvm(*trained, short_row).status(), "features");
  const double nan_row[2] = {1, std::nan("")};
  ExpectInvalid(PredictSvm(*trained, nan_row).status(), "features[1]");
  auto predictor = SvmPredictor::Create(*trained);
  ASSERT_TRUE(predictor.ok());
  EXPECT_TRUE(std::isnan(predictor->Predict(short_row)));
}

}  // namespace
}  // namespace hs
