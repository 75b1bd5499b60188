#include "lib/learn/linear_svm.h"
#include "lib/learn/solver_log.h"

#include <algorithm>
#include <chrono>
#include <climits>
#include <cstdlib>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <utility>

#include <linear.h>
#include <spdlog/spdlog.h>

namespace hs {
namespace {

std::string Num(double v) { return RoundTripNumber(v); }

// --- liblinear adapters ----------------------------------------------------------------------

// liblinear's print hook, into spdlog. The primal solver prints one line per Newton iteration
// ("iter  3 act ... |g| ... CG 2"), sometimes in fragments; they are gathered per thread and
// logged a line at a time. Only the Newton iteration cap ("reaching max number of Newton
// iterations") is worth a warning; the CG step cap of one Newton step is routine on small
// problems.
void LiblinearPrint(const char* text) {
  thread_local std::string line;
  LogSolverText(text, &line, "liblinear", "max number of");
}

// The hook is process-wide state in liblinear; set it exactly once.
void InstallLiblinearPrintHook() {
  static std::once_flag once;
  std::call_once(once, [] { set_print_string_function(&LiblinearPrint); });
}

// The one adapter for liblinear's error reporting: check_parameter returns nullptr or a message
// in liblinear's terms ("C <= 0"), which we map to the LinearSvmOptions field it concerns.
// Fields we set ourselves (solver, p, init_sol) map to no option: a message about them is a bug
// here, reported as Internal.
Status LiblinearParameterStatus(const char* message) {
  if (message == nullptr) return Status::OK();
  const std::string_view m(message);
  struct Name {
    std::string_view liblinear, ours;
  };
  static constexpr Name kNames[] = {{"C ", "c"}, {"eps", "tolerance"}};
  for (const Name& name : kNames) {
    if (m.substr(0, name.liblinear.size()) == name.liblinear)
      return Status::InvalidArgument(std::string(name.ours) +
                                     ": liblinear's parameter check says '" + std::string(m) + "'");
  }
  return Status::Internal("liblinear's parameter check says '" + std::string(m) +
                          "' about a parameter the wrapper sets itself");
}

struct ModelDeleter {
  void operator()(model* m) const { free_and_destroy_model(&m); }
};
using LiblinearModelPtr = std::unique_ptr<model, ModelDeleter>;

// --- validation and standardisation ----------------------------------------------------------

// Validates the training data; returns the number of rows.
StatusOr<int> CheckData(std::span<const float> features, int num_features,
                        std::span<const int> labels) {
  if (num_features < 1)
    return Status::InvalidArgument("num_features: " + std::to_string(num_features) + ", want >= 1");
  if (num_features >= INT_MAX)
    return Status::InvalidArgument("num_features: " + std::to_string(num_features) + ", want < " +
                                   std::to_string(INT_MAX));
  const size_t d = static_cast<size_t>(num_features);
  if (features.size() % d != 0)
    return Status::InvalidArgument("features: " + std::to_string(features.size()) +
                                   " values is not a multiple of num_features " +
                                   std::to_string(num_features));
  const size_t n = features.size() / d;
  if (n < 2) return Status::InvalidArgument("features: " + std::to_string(n) + " rows, want >= 2");
  if (n > static_cast<size_t>(INT_MAX))
    return Status::InvalidArgument("features: " + std::to_string(n) +
                                   " rows, liblinear takes at most " + std::to_string(INT_MAX));
  if (labels.size() != n)
    return Status::InvalidArgument("labels: " + std::to_string(labels.size()) + " values for " +
                                   std::to_string(n) + " rows");
  for (size_t i = 0; i < features.size(); ++i) {
    if (!std::isfinite(features[i]))
      return Status::InvalidArgument("features: row " + std::to_string(i / d) + ", feature " +
                                     std::to_string(i % d) + " is " + Num(features[i]) +
                                     ", want a finite value");
  }
  if (std::all_of(labels.begin(), labels.end(), [&](int y) { return y == labels[0]; }))
    return Status::InvalidArgument("labels: every row is of class " + std::to_string(labels[0]) +
                                   ", want at least two classes");
  return static_cast<int>(n);
}

// Mean and population standard deviation per feature, in double; a (numerically) constant
// feature gets scale 1 so it standardises to 0 instead of amplifying rounding noise.
void FitStandardisation(std::span<const float> features, int n, int d, std::vector<double>* mean,
                        std::vector<double>* scale) {
  mean->assign(d, 0.0);
  scale->assign(d, 0.0);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < d; ++j) (*mean)[j] += features[static_cast<size_t>(i) * d + j];
  for (int j = 0; j < d; ++j) (*mean)[j] /= n;
  std::vector<double> sum_squares(d, 0.0);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < d; ++j) {
      const double t = features[static_cast<size_t>(i) * d + j] - (*mean)[j];
      sum_squares[j] += t * t;
    }
  for (int j = 0; j < d; ++j) {
    const double sd = std::sqrt(sum_squares[j] / n);
    (*scale)[j] = sd > 1e-12 * std::max(1.0, std::abs((*mean)[j])) ? sd : 1.0;
  }
}

// The transform the model documents: z = (x - mean) / scale, shared by training and the
// liblinear reference.
inline double Standardise(double x, double mean, double scale) { return (x - mean) / scale; }

// liblinear's sparse rows for `rows` raw rows of d values: every row's nodes in one buffer (the
// nonzero standardised values, index j + 1 for feature j; exact zeros are skipped, as liblinear
// expects), then the bias node (index d + 1) when bias >= 0, then the terminator (index -1).
struct SparseRows {
  std::vector<feature_node> nodes;
  std::vector<feature_node*> rows;
};

SparseRows MakeSparseRows(std::span<const float> features, int d, const std::vector<double>& mean,
                          const std::vector<double>& scale, double bias) {
  const size_t n = features.size() / static_cast<size_t>(d);
  const size_t extra = bias >= 0 ? 2 : 1;
  size_t count = 0;
  for (size_t i = 0; i < n; ++i) {
    const float* x = features.data() + i * d;
    for (int j = 0; j < d; ++j) count += Standardise(x[j], mean[j], scale[j]) != 0.0;
  }
  SparseRows sparse;
  sparse.nodes.resize(count + n * extra);
  sparse.rows.resize(n);
  feature_node* node = sparse.nodes.data();
  for (size_t i = 0; i < n; ++i) {
    sparse.rows[i] = node;
    const float* x = features.data() + i * d;
    for (int j = 0; j < d; ++j) {
      const double z = Standardise(x[j], mean[j], scale[j]);
      if (z == 0.0) continue;
      node->index = j + 1;
      node->value = z;
      ++node;
    }
    if (bias >= 0) {
      node->index = d + 1;
      node->value = bias;
      ++node;
    }
    node->index = -1;
    node->value = 0.0;
    ++node;
  }
  return sparse;
}

struct Trained {
  holiscene::LinearModel model;
  LiblinearModelPtr liblinear;
};

StatusOr<Trained> Train(std::span<const float> features, int num_features,
                        std::span<const int> labels, const LinearSvmOptions& options) {
  HS_RETURN_IF_ERROR(options.Check());
  HS_ASSIGN_OR_RETURN(const int n, CheckData(features, num_features, labels));
  const int d = num_features;
  const auto start_time = std::chrono::steady_clock::now();

  std::vector<double> mean, scale;
  if (options.standardise) {
    FitStandardisation(features, n, d, &mean, &scale);
  } else {
    mean.assign(d, 0.0);
    scale.assign(d, 1.0);
  }
  SparseRows sparse = MakeSparseRows(features, d, mean, scale, options.bias);
  std::vector<double> y(labels.begin(), labels.end());

  problem prob{};
  prob.l = n;
  prob.n = options.bias >= 0 ? d + 1 : d;
  prob.y = y.data();
  prob.x = sparse.rows.data();
  prob.bias = options.bias;

  // Rows per class (std::map: a fixed order whatever the labels), and the balancing weights.
  std::map<int, int> class_count;
  for (const int label : labels) ++class_count[label];
  const int k = static_cast<int>(class_count.size());
  std::vector<int> weight_label;
  std::vector<double> weight;
  for (const auto& [label, count] : class_count) {
    weight_label.push_back(label);
    weight.push_back(options.balance_classes ? static_cast<double>(n) / (k * count) : 1.0);
  }

  parameter param{};
  // The primal solver draws no random numbers; the dual one draws its row order from rand().
  param.solver_type = options.dual ? L2R_L2LOSS_SVC_DUAL : L2R_L2LOSS_SVC;
  param.eps = options.tolerance;
  param.C = options.c;
  param.nr_weight = options.balance_classes ? k : 0;
  param.weight_label = options.balance_classes ? weight_label.data() : nullptr;
  param.weight = options.balance_classes ? weight.data() : nullptr;
  param.p = 0.1;  // SVR's epsilon, unused by -s 2 (check_parameter wants it >= 0)
  param.init_sol = nullptr;
  HS_RETURN_IF_ERROR(LiblinearParameterStatus(check_parameter(&prob, &param)));

  InstallLiblinearPrintHook();
  Trained trained;
  if (options.dual) {
    static std::mutex dual_mutex;
    std::lock_guard<std::mutex> lock(dual_mutex);
    std::srand(static_cast<unsigned>(options.seed ^ (options.seed >> 32)));
    trained.liblinear.reset(train(&prob, &param));
  } else {
    trained.liblinear.reset(train(&prob, &param));
  }
  if (trained.liblinear == nullptr) return Status::Internal("liblinear's train returned no model");
  const model& m = *trained.liblinear;
  if (m.nr_class != k || m.nr_feature != d)
    return Status::Internal("liblinear's model has " + std::to_string(m.nr_class) +
                            " classes and " + std::to_string(m.nr_feature) + " features, want " +
                            std::to_string(k) + " and " + std::to_string(d));

  holiscene::LinearModel& out = trained.model;
  out.set_num_features(d);
  for (int c = 0; c < k; ++c) out.add_labels(m.label[c]);
  for (int j = 0; j < d; ++j) {
    out.add_feature_mean(mean[j]);
    out.add_feature_scale(scale[j]);
  }
  out.set_bias(options.bias);
  // liblinear's w is feature-major: w[j * nr_w + c], nr_w = 1 for a binary problem.
  const int nr_w = k == 2 ? 1 : k;
  const auto weight_of = [&](int j, int c) {
    if (k != 2) return m.w[static_cast<size_t>(j) * nr_w + c];
    const double w = m.w[j];
    return c == 0 ? w : (w == 0.0 ? 0.0 : -w);  // no "-0" in the stored model
  };
  out.mutable_weights()->Reserve(k * d);
  for (int c = 0; c < k; ++c)
    for (int j = 0; j < d; ++j) out.add_weights(weight_of(j, c));
  for (int c = 0; c < k; ++c) out.add_bias_weights(options.bias >= 0 ? weight_of(d, c) : 0.0);

  out.set_c(options.c);
  out.set_tolerance(options.tolerance);
  out.set_balance_classes(options.balance_classes);
  for (int c = 0; c < k; ++c) {
    const int count = class_count.at(m.label[c]);
    out.add_class_weights(options.balance_classes ? static_cast<double>(n) / (k * count) : 1.0);
    out.add_class_counts(count);
  }
  out.set_num_training_rows(n);
  out.set_standardise(options.standardise);

  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time).count();
  spdlog::debug("linear svm: {} rows x {} features, {} classes, C {}, {:.3f} s", n, d, k, options.c,
                seconds);
  return trained;
}

Status CheckFinite(std::string_view field, std::span<const double> values) {
  for (size_t i = 0; i < values.size(); ++i)
    if (!std::isfinite(values[i]))
      return Status::InvalidArgument(std::string(field) + "[" + std::to_string(i) + "] is " +
                                     Num(values[i]) + ", want a finite value");
  return Status::OK();
}

std::span<const double> Values(const google::protobuf::RepeatedField<double>& field) {
  return {field.data(), static_cast<size_t>(field.size())};
}

// Rows, row-major with `d` values each, all finite; the number of rows.
StatusOr<size_t> CheckRows(std::string_view field, std::span<const float> features, int d) {
  if (features.size() % static_cast<size_t>(d) != 0)
    return Status::InvalidArgument(std::string(field) + ": " + std::to_string(features.size()) +
                                   " values is not a multiple of the model's num_features " +
                                   std::to_string(d));
  for (size_t i = 0; i < features.size(); ++i)
    if (!std::isfinite(features[i]))
      return Status::InvalidArgument(std::string(field) + ": row " + std::to_string(i / d) +
                                     ", feature " + std::to_string(i % d) + " is " +
                                     Num(features[i]) + ", want a finite value");
  return features.size() / d;
}

}  // namespace

Status LinearSvmOptions::Check() const {
  if (!(c > 0.0 && std::isfinite(c)))
    return Status::InvalidArgument("c: " + Num(c) + ", want a finite value > 0");
  if (!(tolerance > 0.0 && std::isfinite(tolerance)))
    return Status::InvalidArgument("tolerance: " + Num(tolerance) + ", want a finite value > 0");
  if (!std::isfinite(bias))
    return Status::InvalidArgument("bias: " + Num(bias) + ", want a finite value (< 0 = none)");
  return Status::OK();
}

StatusOr<holiscene::LinearModel> TrainLinearSvm(std::span<const float> features, int num_features,
                                                std::span<const int> labels,
                                                const LinearSvmOptions& options) {
  HS_ASSIGN_OR_RETURN(Trained trained, Train(features, num_features, labels, options));
  return std::move(trained.model);
}

StatusOr<LinearPredictor> LinearPredictor::Create(const holiscene::LinearModel& model) {
  const int d = model.num_features();
  if (d < 1) return Status::InvalidArgument("num_features: " + std::to_string(d) + ", want >= 1");
  const int k = model.labels_size();
  if (k < 2) return Status::InvalidArgument("labels: " + std::to_string(k) + " classes, want >= 2");
  std::vector<int> sorted(model.labels().begin(), model.labels().end());
  std::sort(sorted.begin(), sorted.end());
  if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end())
    return Status::InvalidArgument("labels: a class label appears twice");
  if (model.feature_mean_size() != d)
    return Status::InvalidArgument("feature_mean: " + std::to_string(model.feature_mean_size()) +
                                   " values, want num_features " + std::to_string(d));
  if (model.feature_scale_size() != d)
    return Status::InvalidArgument("feature_scale: " + std::to_string(model.feature_scale_size()) +
                                   " values, want num_features " + std::to_string(d));
  HS_RETURN_IF_ERROR(CheckFinite("feature_mean", Values(model.feature_mean())));
  for (int j = 0; j < d; ++j)
    if (!(model.feature_scale(j) > 0.0 && std::isfinite(model.feature_scale(j))))
      return Status::InvalidArgument("feature_scale[" + std::to_string(j) + "] is " +
                                     Num(model.feature_scale(j)) + ", want a finite value > 0");
  if (!std::isfinite(model.bias()))
    return Status::InvalidArgument("bias: " + Num(model.bias()) + ", want a finite value");
  const int64_t num_weights = static_cast<int64_t>(k) * d;
  if (model.weights_size() != num_weights)
    return Status::InvalidArgument("weights: " + std::to_string(model.weights_size()) +
                                   " values, want num_classes " + std::to_string(k) +
                                   " x num_features " + std::to_string(d) + " = " +
                                   std::to_string(num_weights));
  if (model.bias_weights_size() != k)
    return Status::InvalidArgument("bias_weights: " + std::to_string(model.bias_weights_size()) +
                                   " values, want num_classes " + std::to_string(k));
  HS_RETURN_IF_ERROR(CheckFinite("weights", Values(model.weights())));
  HS_RETURN_IF_ERROR(CheckFinite("bias_weights", Values(model.bias_weights())));

  // f_c(x) = sum_j w_cj (x_j - m_j) / s_j + bw_c * bias
  //        = sum_j (w_cj / s_j) x_j + (bw_c * bias - sum_j w_cj m_j / s_j).
  LinearPredictor p;
  p.labels_.assign(model.labels().begin(), model.labels().end());
  p.weights_.resize(d, k);
  p.offsets_.resize(k);
  for (int c = 0; c < k; ++c) {
    double offset = model.bias() >= 0 ? model.bias_weights(c) * model.bias() : 0.0;
    for (int j = 0; j < d; ++j) {
      const double w = model.weights(c * d + j) / model.feature_scale(j);
      p.weights_(j, c) = w;
      offset -= w * model.feature_mean(j);
    }
    p.offsets_(c) = offset;
  }
  if (!p.weights_.allFinite() || !p.offsets_.allFinite())
    return Status::InvalidArgument(
        "weights / feature_scale: the folded raw-feature weights overflow");
  return p;
}

Status LinearPredictor::DecisionValues(std::span<const float> features,
                                       std::span<float> out) const {
  const int d = num_features(), k = num_classes();
  HS_ASSIGN_OR_RETURN(const size_t n, CheckRows("features", features, d));
  if (out.size() != n * k)
    return Status::InvalidArgument("out: room for " + std::to_string(out.size()) +
                                   " values, want rows " + std::to_string(n) + " x num_classes " +
                                   std::to_string(k));
  using RowMajorF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  // Rows go in blocks of about 8 MB of doubles, so that a large batch does not need a double
  // copy of all its rows at once; a typical frame's superpixels are a single block, one GEMM.
  const size_t block = std::max<size_t>(1, (size_t{1} << 20) / static_cast<size_t>(d));
  for (size_t r0 = 0; r0 < n; r0 += block) {
    const Eigen::Index rows = static_cast<Eigen::Index>(std::min(block, n - r0));
    const Eigen::Map<const RowMajorF> x(features.data() + r0 * d, rows, d);
    Eigen::Map<RowMajorF> y(out.data() + r0 * k, rows, k);
    const Eigen::MatrixXd values = x.cast<double>() * weights_;
    y = (values.rowwise() + offsets_).cast<float>();
  }
  return Status::OK();
}

StatusOr<LiblinearReference> TrainAndPredictWithLiblinear(std::span<const float> features,
                                                          int num_features,
                                                          std::span<const int> labels,
                                                          const LinearSvmOptions& options,
                                                          std::span<const float> query) {
  HS_ASSIGN_OR_RETURN(Trained trained, Train(features, num_features, labels, options));
  const int d = num_features;
  HS_ASSIGN_OR_RETURN(const size_t n, CheckRows("query", query, d));
  const holiscene::LinearModel& m = trained.model;
  const std::vector<double> mean(m.feature_mean().begin(), m.feature_mean().end());
  const std::vector<double> scale(m.feature_scale().begin(), m.feature_scale().end());
  const SparseRows sparse = MakeSparseRows(query, d, mean, scale, m.bias());
  const int k = m.labels_size();
  LiblinearReference reference;
  reference.decision_values.resize(n * k);
  std::vector<double> values(k);
  for (size_t i = 0; i < n; ++i) {
    predict_values(trained.liblinear.get(), sparse.rows[i], values.data());
    double* row = reference.decision_values.data() + i * k;
    if (k == 2) {
      row[0] = values[0];
      row[1] = -values[0];
    } else {
      std::copy(values.begin(), values.end(), row);
    }
  }
  reference.model = std::move(trained.model);
  return reference;
}

}  // namespace hs
