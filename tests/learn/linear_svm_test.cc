#include "lib/learn/linear_svm.h"

#include <cmath>
#include <cstdio>
#include <ostream>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "lib/core/rng.h"

namespace hs {
namespace {

struct Data {
  int num_features = 0;
  std::vector<float> x;  // row-major
  std::vector<int> y;
  int rows() const { return static_cast<int>(y.size()); }
};

struct Blob {
  std::vector<double> centre;
  int label = 0;
  int count = 0;
};

// Isotropic Gaussian blobs (sd `spread`), rows interleaved over the blobs while each has rows
// left; `noise_features` extra N(0, 1) features carry no signal.
Data Blobs(const std::vector<Blob>& blobs, double spread, int noise_features, uint64_t seed) {
  Rng rng(seed);
  Data d;
  d.num_features = static_cast<int>(blobs[0].centre.size()) + noise_features;
  std::vector<int> left;
  for (const Blob& b : blobs) left.push_back(b.count);
  for (bool any = true; any;) {
    any = false;
    for (size_t k = 0; k < blobs.size(); ++k) {
      if (left[k] == 0) continue;
      --left[k];
      any = true;
      for (const double c : blobs[k].centre)
        d.x.push_back(static_cast<float>(c + spread * rng.Normal()));
      for (int j = 0; j < noise_features; ++j) d.x.push_back(static_cast<float>(rng.Normal()));
      d.y.push_back(blobs[k].label);
    }
  }
  return d;
}

// Labels not in 0..k-1 and not sorted, to exercise liblinear's label order.
Data ThreeBlobs(int per_class, uint64_t seed) {
  return Blobs({{{0, 0}, 7, per_class}, {{4, 0}, -2, per_class}, {{0, 4}, 3, per_class}}, 0.8, 2,
               seed);
}

std::vector<float> Decide(const LinearPredictor& predictor, std::span<const float> x) {
  std::vector<float> out(x.size() / predictor.num_features() * predictor.num_classes());
  const Status s = predictor.DecisionValues(x, out);
  EXPECT_TRUE(s.ok()) << s.ToString();
  return out;
}

std::vector<int> Classify(const LinearPredictor& predictor, const Data& data) {
  const std::vector<float> values = Decide(predictor, data.x);
  const int k = predictor.num_classes();
  std::vector<int> labels;
  for (int i = 0; i < data.rows(); ++i) {
    int best = 0;
    for (int c = 1; c < k; ++c)
      if (values[static_cast<size_t>(i) * k + c] > values[static_cast<size_t>(i) * k + best])
        best = c;
    labels.push_back(predictor.labels()[best]);
  }
  return labels;
}

double Accuracy(const std::vector<int>& predicted, const std::vector<int>& truth) {
  int correct = 0;
  for (size_t i = 0; i < truth.size(); ++i) correct += predicted[i] == truth[i];
  return static_cast<double>(correct) / truth.size();
}

double Recall(const std::vector<int>& predicted, const std::vector<int>& truth, int label) {
  int hits = 0, total = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    if (truth[i] != label) continue;
    ++total;
    hits += predicted[i] == label;
  }
  return static_cast<double>(hits) / total;
}

LinearPredictor MustCreate(const holiscene::LinearModel& model) {
  auto predictor = LinearPredictor::Create(model);
  EXPECT_TRUE(predictor.ok()) << predictor.status().ToString();
  return std::move(predictor).value();
}

holiscene::LinearModel MustTrain(const Data& data, const LinearSvmOptions& options = {}) {
  auto model = TrainLinearSvm(data.x, data.num_features, data.y, options);
  EXPECT_TRUE(model.ok()) << model.status().ToString();
  return model.ok() ? *model : holiscene::LinearModel();
}

// True when `status` is InvalidArgument and its message starts with `field`.
::testing::AssertionResult NamesField(const Status& status, const std::string& field) {
  if (status.code() != StatusCode::kInvalidArgument)
    return ::testing::AssertionFailure() << "want InvalidArgument, got " << status.ToString();
  if (status.message().rfind(field, 0) != 0)
    return ::testing::AssertionFailure()
           << "want a message starting '" << field << "', got '" << status.message() << "'";
  return ::testing::AssertionSuccess();
}

TEST(LinearSvmTest, SeparatesThreeBlobsOnHeldOutPoints) {
  const Data train = ThreeBlobs(200, 1), test = ThreeBlobs(200, 2);
  const holiscene::LinearModel model = MustTrain(train);
  ASSERT_EQ(model.labels_size(), 3);
  EXPECT_EQ(model.labels(0), 7);  // first appearance
  EXPECT_EQ(model.labels(1), -2);
  EXPECT_EQ(model.labels(2), 3);
  EXPECT_EQ(model.num_training_rows(), 600);
  const LinearPredictor predictor = MustCreate(model);
  EXPECT_EQ(predictor.num_features(), 4);
  EXPECT_EQ(predictor.num_classes(), 3);
  EXPECT_GT(Accuracy(Classify(predictor, test), test.y), 0.95);
}

struct ReferenceCase {
  const char* name;
  bool binary;
  LinearSvmOptions options;
  double offset;         // added to every feature (standardisation and the folded intercept)
  double zero_fraction;  // features set to exactly 0 (sparse rows)
};

void PrintTo(const ReferenceCase& c, std::ostream* os) { *os << c.name; }

class LiblinearReferenceTest : public ::testing::TestWithParam<ReferenceCase> {};

// Our DecisionValues against liblinear's own predict_values on the model liblinear trained,
// within 1e-6 relative (the floor of 1 covers values near 0, where our float output's absolute
// rounding is all that is left).
TEST_P(LiblinearReferenceTest, DecisionValuesMatchPredictValues) {
  const ReferenceCase& param = GetParam();
  Data train =
      param.binary
          ? Blobs({{{0, 0, 1}, -1, 150}, {{2, 1, 0}, 1, 120}}, 1.2, 3, 11)
          : Blobs({{{0, 0, 0}, 5, 100}, {{2, 0, 1}, 2, 80}, {{0, 2, 2}, 9, 60}, {{2, 2, 0}, 4, 40}},
                  1.0, 5, 12);
  Data query =
      param.binary
          ? Blobs({{{0, 0, 1}, -1, 50}, {{2, 1, 0}, 1, 50}}, 1.5, 3, 13)
          : Blobs({{{0, 0, 0}, 5, 30}, {{2, 0, 1}, 2, 30}, {{0, 2, 2}, 9, 30}, {{2, 2, 0}, 4, 30}},
                  1.3, 5, 14);
  Rng rng(15);
  for (Data* data : {&train, &query})
    for (float& v : data->x) {
      v = static_cast<float>(v + param.offset);
      if (rng.Uniform() < param.zero_fraction) v = 0.0f;
    }

  auto reference =
      TrainAndPredictWithLiblinear(train.x, train.num_features, train.y, param.options, query.x);
  ASSERT_TRUE(reference.ok()) << reference.status().ToString();
  // The reference trains exactly as TrainLinearSvm does.
  const holiscene::LinearModel model = MustTrain(train, param.options);
  EXPECT_EQ(reference->model.SerializeAsString(), model.SerializeAsString());

  const LinearPredictor predictor = MustCreate(model);
  const std::vector<float> ours = Decide(predictor, query.x);
  ASSERT_EQ(ours.size(), reference->decision_values.size());
  double worst = 0;
  for (size_t i = 0; i < ours.size(); ++i) {
    const double want = reference->decision_values[i];
    worst = std::max(worst, std::abs(ours[i] - want) / std::max(1.0, std::abs(want)));
  }
  char worst_text[32];
  std::snprintf(worst_text, sizeof worst_text, "%.3g", worst);
  RecordProperty("worst_relative_difference", worst_text);
  EXPECT_LE(worst, 1e-6) << param.name;
  if (param.binary) {
    EXPECT_EQ(model.labels(0), 1);  // liblinear puts +1 first of a -1/+1 problem
    for (int j = 0; j < model.num_features(); ++j)
      EXPECT_EQ(model.weights(model.num_features() + j), -model.weights(j));
    EXPECT_EQ(model.bias_weights(1), -model.bias_weights(0));
  }
}

LinearSvmOptions Options(double bias, bool standardise, bool balance) {
  LinearSvmOptions o;
  o.bias = bias;
  o.standardise = standardise;
  o.balance_classes = balance;
  return o;
}

INSTANTIATE_TEST_SUITE_P(
    Cases, LiblinearReferenceTest,
    ::testing::Values(ReferenceCase{"multiclass", false, Options(1, true, true), 0, 0},
                      ReferenceCase{"binary", true, Options(1, true, true), 0, 0},
                      ReferenceCase{"multiclass_no_bias", false, Options(-1, true, false), 0, 0},
                      ReferenceCase{"binary_bias_2", true, Options(2, true, false), 0, 0},
                      ReferenceCase{"offset_features", false, Options(1, true, true), 1000, 0},
                      ReferenceCase{"sparse_raw", false, Options(1, false, true), 0, 0.6},
                      ReferenceCase{"sparse_standardised", true, Options(1, true, true), 0, 0.5}),
    [](const ::testing::TestParamInfo<ReferenceCase>& info) {
      return std::string(info.param.name);
    });

TEST(LinearSvmTest, TrainingTwiceGivesByteIdenticalModels) {
  const Data train = ThreeBlobs(150, 3);
  const std::string a = MustTrain(train).SerializeAsString();
  const std::string b = MustTrain(train).SerializeAsString();
  EXPECT_FALSE(a.empty());
  EXPECT_EQ(a, b);
}

TEST(LinearSvmTest, BalancedClassesRaiseTheMinorityRecall) {
  // Overlapping classes, 20:1 and 40:40:1; unbalanced, the minority is all but given up.
  // Balanced, the binary problem weighs both sides; the three-class one-vs-rest problems weigh
  // only their positive side (liblinear's scheme), so the minority gains less there.
  struct Case {
    std::vector<Blob> train, test;
    int minority;
    double min_balanced_recall;
  };
  const Case cases[] = {
      {{{{0, 0}, 0, 600}, {{1.5, 0}, 1, 30}}, {{{0, 0}, 0, 600}, {{1.5, 0}, 1, 300}}, 1, 0.6},
      {{{{0, 0}, 0, 500}, {{3, 0}, 1, 500}, {{1.5, 1.5}, 2, 25}},
       {{{0, 0}, 0, 300}, {{3, 0}, 1, 300}, {{1.5, 1.5}, 2, 300}},
       2,
       0.2},
  };
  for (const Case& c : cases) {
    const Data train = Blobs(c.train, 1.0, 0, 4), test = Blobs(c.test, 1.0, 0, 5);
    const double unbalanced = Recall(
        Classify(MustCreate(MustTrain(train, Options(1, true, false))), test), test.y, c.minority);
    const holiscene::LinearModel model = MustTrain(train, Options(1, true, true));
    const double balanced = Recall(Classify(MustCreate(model), test), test.y, c.minority);
    EXPECT_LT(unbalanced, 0.1) << "minority " << c.minority;
    EXPECT_GT(balanced, unbalanced + 0.15) << "minority " << c.minority;
    EXPECT_GT(balanced, c.min_balanced_recall) << "minority " << c.minority;
    // The recorded weights: n / (k * n_class).
    const int k = model.labels_size();
    for (int i = 0; i < k; ++i)
      EXPECT_DOUBLE_EQ(model.class_weights(i),
                       static_cast<double>(train.rows()) / (k * model.class_counts(i)));
  }
}

TEST(LinearSvmTest, SerializedModelPredictsIdentically) {
  const Data train = ThreeBlobs(100, 6), test = ThreeBlobs(50, 7);
  const holiscene::LinearModel model = MustTrain(train);
  holiscene::LinearModel parsed;
  ASSERT_TRUE(parsed.ParseFromString(model.SerializeAsString()));
  const std::vector<float> a = Decide(MustCreate(model), test.x);
  const std::vector<float> b = Decide(MustCreate(parsed), test.x);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a[i], b[i]) << i;
}

TEST(LinearSvmTest, EmptyBatchIsFine) {
  const LinearPredictor predictor = MustCreate(MustTrain(ThreeBlobs(20, 8)));
  EXPECT_TRUE(predictor.DecisionValues({}, {}).ok());
}

TEST(LinearSvmTest, BadOptionsNameTheField) {
  const Data train = ThreeBlobs(10, 9);
  const auto status = [&](LinearSvmOptions o) {
    return TrainLinearSvm(train.x, train.num_features, train.y, o).status();
  };
  LinearSvmOptions o;
  o.c = 0;
  EXPECT_TRUE(NamesField(status(o), "c:"));
  o.c = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(NamesField(status(o), "c:"));
  o = {};
  o.tolerance = -1;
  EXPECT_TRUE(NamesField(status(o), "tolerance:"));
  o = {};
  o.bias = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(NamesField(status(o), "bias:"));
  EXPECT_TRUE(LinearSvmOptions{}.Check().ok());
}

TEST(LinearSvmTest, BadInputNamesTheField) {
  const Data train = ThreeBlobs(10, 10);
  const int d = train.num_features;
  EXPECT_TRUE(NamesField(TrainLinearSvm(train.x, 0, train.y).status(), "num_features:"));
  EXPECT_TRUE(
      NamesField(TrainLinearSvm(std::span(train.x).first(train.x.size() - 1), d, train.y).status(),
                 "features:"));
  EXPECT_TRUE(NamesField(
      TrainLinearSvm(std::span(train.x).first(d), d, std::span(train.y).first(1)).status(),
      "features: 1 rows"));
  EXPECT_TRUE(
      NamesField(TrainLinearSvm(train.x, d, std::span(train.y).first(train.y.size() - 1)).status(),
                 "labels:"));
  const std::vector<int> one_class(train.y.size(), 4);
  EXPECT_TRUE(NamesField(TrainLinearSvm(train.x, d, one_class).status(), "labels:"));
  std::vector<float> bad = train.x;
  bad[d + 2] = std::numeric_limits<float>::quiet_NaN();
  const Status nan = TrainLinearSvm(bad, d, train.y).status();
  EXPECT_TRUE(NamesField(nan, "features: row 1, feature 2"));
}

TEST(LinearSvmTest, PredictorRejectsInconsistentModelsAndBatches) {
  const Data train = ThreeBlobs(20, 11);
  const holiscene::LinearModel good = MustTrain(train);
  const auto create = [](const holiscene::LinearModel& m) {
    return LinearPredictor::Create(m).status();
  };
  holiscene::LinearModel m = good;
  m.set_num_features(0);
  EXPECT_TRUE(NamesField(create(m), "num_features:"));
  m = good;
  m.set_labels(1, m.labels(0));
  EXPECT_TRUE(NamesField(create(m), "labels:"));
  m = good;
  m.mutable_labels()->Truncate(1);
  EXPECT_TRUE(NamesField(create(m), "labels:"));
  m = good;
  m.add_weights(0.0);
  EXPECT_TRUE(NamesField(create(m), "weights:"));
  m = good;
  m.set_weights(3, std::numeric_limits<double>::infinity());
  EXPECT_TRUE(NamesField(create(m), "weights[3]"));
  m = good;
  m.set_feature_scale(1, 0.0);
  EXPECT_TRUE(NamesField(create(m), "feature_scale[1]"));
  m = good;
  m.mutable_feature_mean()->RemoveLast();
  EXPECT_TRUE(NamesField(create(m), "feature_mean:"));
  m = good;
  m.mutable_bias_weights()->RemoveLast();
  EXPECT_TRUE(NamesField(create(m), "bias_weights:"));

  const LinearPredictor predictor = MustCreate(good);
  const int d = predictor.num_features(), k = predictor.num_classes();
  std::vector<float> x(train.x.begin(), train.x.begin() + 2 * d), out(2 * k);
  EXPECT_TRUE(predictor.DecisionValues(x, out).ok());
  EXPECT_TRUE(NamesField(predictor.DecisionValues(std::span(x).first(d + 1), out), "features:"));
  EXPECT_TRUE(NamesField(predictor.DecisionValues(x, std::span(out).first(k)), "out:"));
  x[d] = std::numeric_limits<float>::infinity();
  EXPECT_TRUE(NamesField(predictor.DecisionValues(x, out), "features: row 1, feature 0"));
}

}  // namespace
}  // namespace hs
