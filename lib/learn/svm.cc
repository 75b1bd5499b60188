#include "lib/learn/svm.h"
#include "lib/learn/solver_log.h"

#include <algorithm>
#include <unordered_map>
#include <chrono>
#include <map>
#include <set>
#include <climits>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <mutex>
#include <numeric>
#include <string>
#include <string_view>
#include <utility>

#include <libsvm/svm.h>
#include <spdlog/spdlog.h>

#include "lib/core/rng.h"

namespace hs {
namespace {

std::string Num(double v) { return RoundTripNumber(v); }

// --- libsvm adapters -------------------------------------------------------------------------

// libsvm's print hook, into spdlog. libsvm prints fragments ("." every 1000 iterations, "*" on
// unshrinking) and full lines; fragments are gathered per thread and logged a line at a time.
// Only the iteration cap is worth a warning; libsvm's other WARNING ("using -h 0 may be faster")
// is a speed hint that would repeat for every fold of a grid search.
void LibsvmPrint(const char* text) {
  thread_local std::string line;
  LogSolverText(text, &line, "libsvm", "max number of iterations");
}

// The hook is process-wide state in libsvm; set it exactly once.
void InstallLibsvmPrintHook() {
  static std::once_flag once;
  std::call_once(once, [] { svm_set_print_string_function(&LibsvmPrint); });
}

// The one adapter for libsvm's error reporting: svm_check_parameter returns nullptr or a
// message in libsvm's terms ("C <= 0"), which we map to the SvmOptions field it concerns.
Status LibsvmParameterStatus(const char* message) {
  if (message == nullptr) return Status::OK();
  const std::string_view m(message);
  struct Name {
    std::string_view libsvm, ours;
  };
  static constexpr Name kNames[] = {
      {"C ", "c"},           {"gamma", "gamma"},        {"p ", "epsilon"},
      {"eps", "tolerance"},  {"cache_size", "cache_mb"}, {"shrinking", "shrinking"},
      {"unknown svm type", "type"},
  };
  for (const Name& name : kNames) {
    if (m.substr(0, name.libsvm.size()) == name.libsvm)
      return Status::InvalidArgument(std::string(name.ours) + ": libsvm's parameter check says '" +
                                     std::string(m) + "'");
  }
  return Status::InvalidArgument("libsvm's parameter check says '" + std::string(m) + "'");
}

struct LibsvmModelDeleter {
  void operator()(svm_model* model) const { svm_free_and_destroy_model(&model); }
};
using LibsvmModelPtr = std::unique_ptr<svm_model, LibsvmModelDeleter>;

// --- validation and standardisation ----------------------------------------------------------

// Validates the training data; returns the number of rows.
StatusOr<int> CheckData(std::span<const double> features, int num_features,
                        std::span<const double> targets, SvmType type) {
  if (num_features < 1)
    return Status::InvalidArgument("num_features: " + std::to_string(num_features) +
                                   ", want >= 1");
  const size_t d = static_cast<size_t>(num_features);
  if (features.size() > static_cast<size_t>(INT_MAX))
    return Status::InvalidArgument("features: " + std::to_string(features.size()) +
                                   " values, a model holds at most " + std::to_string(INT_MAX));
  if (features.size() % d != 0)
    return Status::InvalidArgument("features: " + std::to_string(features.size()) +
                                   " values is not a multiple of num_features " +
                                   std::to_string(num_features));
  const size_t n = features.size() / d;
  if (n < 2) return Status::InvalidArgument("features: " + std::to_string(n) + " rows, want >= 2");
  if (targets.size() != n)
    return Status::InvalidArgument("targets: " + std::to_string(targets.size()) + " values for " +
                                   std::to_string(n) + " rows");
  for (size_t i = 0; i < features.size(); ++i) {
    if (!std::isfinite(features[i]))
      return Status::InvalidArgument("features: row " + std::to_string(i / d) + ", feature " +
                                     std::to_string(i % d) + " is " + Num(features[i]) +
                                     ", want a finite value");
  }
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(targets[i]))
      return Status::InvalidArgument("targets: row " + std::to_string(i) + " is " +
                                     Num(targets[i]) + ", want a finite value");
  }
  if (type == SvmType::kCSvc) {
    for (size_t i = 0; i < n; ++i) {
      const double y = targets[i];
      if (y != std::round(y) || y < INT_MIN || y > INT_MAX)
        return Status::InvalidArgument("targets: row " + std::to_string(i) + " is " + Num(y) +
                                       ", want an integer class label");
    }
    const bool one_class = std::all_of(targets.begin(), targets.end(),
                                       [&](double y) { return y == targets[0]; });
    if (one_class)
      return Status::InvalidArgument("targets: every row is of class " + Num(targets[0]) +
                                     ", C-SVC needs at least two classes");
  }
  return static_cast<int>(n);
}

// Mean and population standard deviation per feature; a (numerically) constant feature gets
// scale 1 so it standardises to 0 instead of amplifying rounding noise.
void FitStandardisation(std::span<const double> features, int n, int d, std::vector<double>* mean,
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

// The transform the model documents: z = (x - mean) / scale. Training and prediction share it,
// so a training row reaches the kernel with the same bits either way.
inline double Standardise(double x, double mean, double scale) { return (x - mean) / scale; }

// --- metrics and folds -----------------------------------------------------------------------

// Pearson correlation; 0 when either side is constant.
double Correlation(std::span<const double> a, std::span<const double> b) {
  const size_t n = a.size();
  if (n == 0) return 0.0;
  double mean_a = 0, mean_b = 0;
  for (size_t i = 0; i < n; ++i) {
    mean_a += a[i];
    mean_b += b[i];
  }
  mean_a /= n;
  mean_b /= n;
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < n; ++i) {
    const double da = a[i] - mean_a, db = b[i] - mean_b;
    sab += da * db;
    saa += da * da;
    sbb += db * db;
  }
  if (!(saa > 0) || !(sbb > 0)) return 0.0;
  return sab / std::sqrt(saa * sbb);
}

// Fold of each row: shuffled with the seed (Fisher-Yates on hs::Rng, identical on every standard
// library), then for C-SVC stably grouped by class, then dealt round-robin.
std::vector<int> AssignFolds(std::span<const double> targets, SvmType type, int folds,
                             uint64_t seed) {
  const int n = static_cast<int>(targets.size());
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  Rng rng(seed);
  for (int i = n - 1; i > 0; --i) {
    const int j = static_cast<int>(rng.UniformInt(static_cast<uint64_t>(i) + 1));
    std::swap(order[i], order[j]);
  }
  if (type == SvmType::kCSvc)
    std::stable_sort(order.begin(), order.end(),
                     [&](int a, int b) { return targets[a] < targets[b]; });
  std::vector<int> fold_of_row(n);
  for (int k = 0; k < n; ++k) fold_of_row[order[k]] = k % folds;
  return fold_of_row;
}

// Fold of each row when rows come in groups: the distinct group ids, sorted then shuffled with
// the seed, dealt round-robin; every row takes its group's fold.
std::vector<int> AssignGroupFolds(std::span<const int> groups, int folds, uint64_t seed) {
  std::vector<int> ids(groups.begin(), groups.end());
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  Rng rng(seed);
  for (int i = static_cast<int>(ids.size()) - 1; i > 0; --i) {
    const int j = static_cast<int>(rng.UniformInt(static_cast<uint64_t>(i) + 1));
    std::swap(ids[i], ids[j]);
  }
  std::unordered_map<int, int> fold_of_group;
  for (size_t k = 0; k < ids.size(); ++k) fold_of_group[ids[k]] = static_cast<int>(k % folds);
  std::vector<int> fold_of_row(groups.size());
  for (size_t i = 0; i < groups.size(); ++i) fold_of_row[i] = fold_of_group[groups[i]];
  return fold_of_row;
}

}  // namespace

double AreaUnderRoc(std::span<const double> scores, std::span<const uint8_t> positive) {
  const size_t n = std::min(scores.size(), positive.size());
  std::vector<size_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return scores[a] < scores[b]; });
  // Mann-Whitney: the mean rank of the positives, ties sharing their mean rank.
  double rank_sum = 0.0;
  int64_t positives = 0;
  for (size_t i = 0; i < n;) {
    size_t j = i;
    while (j < n && scores[order[j]] == scores[order[i]]) ++j;
    const double rank = 0.5 * static_cast<double>(i + j + 1);  // 1-based mean rank of [i, j)
    for (size_t k = i; k < j; ++k)
      if (positive[order[k]]) rank_sum += rank, ++positives;
    i = j;
  }
  const int64_t negatives = static_cast<int64_t>(n) - positives;
  if (positives == 0 || negatives == 0) return 0.5;
  return (rank_sum - 0.5 * static_cast<double>(positives) * (positives + 1)) /
         (static_cast<double>(positives) * static_cast<double>(negatives));
}

namespace {

int CountDistinct(std::span<const int> groups) {
  std::vector<int> ids(groups.begin(), groups.end());
  std::sort(ids.begin(), ids.end());
  return static_cast<int>(std::unique(ids.begin(), ids.end()) - ids.begin());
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

}  // namespace

Status SvmOptions::Check() const {
  if (type != SvmType::kEpsilonSvr && type != SvmType::kCSvc)
    return Status::InvalidArgument("type: " + std::to_string(static_cast<int>(type)) +
                                   ", want kEpsilonSvr or kCSvc");
  if (!(c > 0.0 && std::isfinite(c)))
    return Status::InvalidArgument("c: " + Num(c) + ", want a finite value > 0");
  if (!(gamma >= 0.0 && std::isfinite(gamma)))
    return Status::InvalidArgument("gamma: " + Num(gamma) +
                                   ", want a finite value >= 0 (0 = 1 / num_features)");
  if (!(epsilon >= 0.0 && std::isfinite(epsilon)))
    return Status::InvalidArgument("epsilon: " + Num(epsilon) + ", want a finite value >= 0");
  if (!(tolerance > 0.0 && std::isfinite(tolerance)))
    return Status::InvalidArgument("tolerance: " + Num(tolerance) + ", want a finite value > 0");
  if (!(cache_mb > 0.0 && std::isfinite(cache_mb)))
    return Status::InvalidArgument("cache_mb: " + Num(cache_mb) + ", want a finite value > 0");
  return Status::OK();
}

StatusOr<holiscene::SvmModel> TrainSvm(std::span<const double> features, int num_features,
                                       std::span<const double> targets,
                                       const SvmOptions& options) {
  HS_RETURN_IF_ERROR(options.Check());
  HS_ASSIGN_OR_RETURN(const int n, CheckData(features, num_features, targets, options.type));
  const int d = num_features;
  const auto start_time = std::chrono::steady_clock::now();

  std::vector<double> mean, scale;
  FitStandardisation(features, n, d, &mean, &scale);

  // Every feature is stored, zeros included (libsvm's format is sparse, but the kernel is the
  // same either way and a dense row keeps the copy-out simple).
  std::vector<svm_node> nodes(static_cast<size_t>(n) * (d + 1));
  std::vector<svm_node*> rows(n);
  std::vector<double> y(targets.begin(), targets.end());
  for (int i = 0; i < n; ++i) {
    svm_node* row = &nodes[static_cast<size_t>(i) * (d + 1)];
    for (int j = 0; j < d; ++j) {
      row[j].index = j + 1;
      row[j].value = Standardise(features[static_cast<size_t>(i) * d + j], mean[j], scale[j]);
    }
    row[d].index = -1;
    row[d].value = 0.0;
    rows[i] = row;
  }
  svm_problem problem{};
  problem.l = n;
  problem.y = y.data();
  problem.x = rows.data();

  svm_parameter param{};
  param.svm_type = options.type == SvmType::kCSvc ? C_SVC : EPSILON_SVR;
  param.kernel_type = RBF;
  param.degree = 3;
  param.gamma = options.gamma > 0.0 ? options.gamma : 1.0 / d;
  param.coef0 = 0.0;
  param.cache_size = options.cache_mb;
  param.eps = options.tolerance;
  param.C = options.c;
  // Class balancing: class k's C is scaled by n / (classes * n_k), so every class weighs the same
  // in the hinge loss however many rows it has.
  std::vector<int> weight_label;
  std::vector<double> weight;
  if (options.type == SvmType::kCSvc && options.balance_classes) {
    std::map<int, int> counts;
    for (double t : targets) ++counts[static_cast<int>(t)];
    for (const auto& [label, k] : counts) {
      weight_label.push_back(label);
      weight.push_back(static_cast<double>(n) / (static_cast<double>(counts.size()) * k));
    }
  }
  param.nr_weight = static_cast<int>(weight.size());
  param.weight_label = weight_label.empty() ? nullptr : weight_label.data();
  param.weight = weight.empty() ? nullptr : weight.data();
  param.nu = 0.5;
  param.p = options.epsilon;
  param.shrinking = options.shrinking ? 1 : 0;
  param.probability = 0;  // on, svm_train would draw from rand() (and cross-validate inside)
  HS_RETURN_IF_ERROR(LibsvmParameterStatus(svm_check_parameter(&problem, &param)));

  InstallLibsvmPrintHook();
  // The model's SV pointers point into `nodes` (free_sv == 0), so `nodes` outlives it.
  LibsvmModelPtr trained(svm_train(&problem, &param));
  if (trained == nullptr) return Status::Internal("libsvm: svm_train returned no model");
  const svm_model& m = *trained;

  holiscene::SvmModel model;
  model.set_type(options.type == SvmType::kCSvc ? holiscene::SvmModel::C_SVC
                                                : holiscene::SvmModel::EPSILON_SVR);
  model.set_num_features(d);
  for (int j = 0; j < d; ++j) {
    model.add_feature_mean(mean[j]);
    model.add_feature_scale(scale[j]);
  }
  model.set_gamma(param.gamma);
  model.set_c(param.C);
  model.set_epsilon(param.p);
  model.set_tolerance(param.eps);
  model.set_shrinking(options.shrinking);
  model.set_num_training_rows(n);

  const int l = m.l;
  const int coef_rows = m.nr_class - 1;
  if (l < 0 || m.nr_class < 2 || (l > 0 && (m.SV == nullptr || m.sv_coef == nullptr)))
    return Status::Internal("libsvm: svm_train returned an inconsistent model (l " +
                            std::to_string(l) + ", nr_class " + std::to_string(m.nr_class) + ")");
  model.set_num_support_vectors(l);
  model.mutable_support_vectors()->Resize(l * d, 0.0);
  double* sv = model.mutable_support_vectors()->mutable_data();
  for (int s = 0; s < l; ++s) {
    for (const svm_node* node = m.SV[s]; node->index != -1; ++node) {
      if (node->index >= 1 && node->index <= d)
        sv[static_cast<size_t>(s) * d + node->index - 1] = node->value;
    }
  }
  model.mutable_sv_coef()->Reserve(coef_rows * l);
  for (int k = 0; k < coef_rows; ++k)
    for (int s = 0; s < l; ++s) model.add_sv_coef(m.sv_coef[k][s]);
  const int num_rho = m.nr_class * (m.nr_class - 1) / 2;
  for (int p = 0; p < num_rho; ++p) model.add_rho(m.rho[p]);
  if (options.type == SvmType::kCSvc) {
    if (m.label == nullptr || m.nSV == nullptr)
      return Status::Internal("libsvm: svm_train returned a C-SVC model without labels");
    model.set_num_classes(m.nr_class);
    for (int k = 0; k < m.nr_class; ++k) {
      model.add_labels(m.label[k]);
      model.add_class_sv_counts(m.nSV[k]);
    }
  }

  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time).count();
  spdlog::debug("svm: trained {} on {} rows x {} features: {} support vectors, gamma {}, {:.3f} s",
                options.type == SvmType::kCSvc ? "C-SVC" : "epsilon-SVR", n, d, l, param.gamma,
                seconds);
  return model;
}

StatusOr<SvmPredictor> SvmPredictor::Create(const holiscene::SvmModel& model) {
  SvmPredictor p;
  if (model.type() == holiscene::SvmModel::C_SVC) {
    p.classification_ = true;
  } else if (model.type() != holiscene::SvmModel::EPSILON_SVR) {
    return Status::InvalidArgument("type: " + std::to_string(model.type()) +
                                   ", want EPSILON_SVR or C_SVC");
  }
  const int d = model.num_features();
  if (d < 1) return Status::InvalidArgument("num_features: " + std::to_string(d) + ", want >= 1");
  if (model.feature_mean_size() != d)
    return Status::InvalidArgument("feature_mean: " + std::to_string(model.feature_mean_size()) +
                                   " values, want num_features " + std::to_string(d));
  if (model.feature_scale_size() != d)
    return Status::InvalidArgument("feature_scale: " +
                                   std::to_string(model.feature_scale_size()) +
                                   " values, want num_features " + std::to_string(d));
  HS_RETURN_IF_ERROR(CheckFinite("feature_mean", Values(model.feature_mean())));
  for (int j = 0; j < d; ++j)
    if (!(model.feature_scale(j) > 0.0 && std::isfinite(model.feature_scale(j))))
      return Status::InvalidArgument("feature_scale[" + std::to_string(j) + "] is " +
                                     Num(model.feature_scale(j)) + ", want a finite value > 0");
  if (!(model.gamma() > 0.0 && std::isfinite(model.gamma())))
    return Status::InvalidArgument("gamma: " + Num(model.gamma()) + ", want a finite value > 0");
  const int l = model.num_support_vectors();
  if (l < 0)
    return Status::InvalidArgument("num_support_vectors: " + std::to_string(l) + ", want >= 0");
  const int64_t sv_values = static_cast<int64_t>(l) * d;
  if (model.support_vectors_size() != sv_values)
    return Status::InvalidArgument(
        "support_vectors: " + std::to_string(model.support_vectors_size()) +
        " values, want num_support_vectors " + std::to_string(l) + " x num_features " +
        std::to_string(d) + " = " + std::to_string(sv_values));
  HS_RETURN_IF_ERROR(CheckFinite("support_vectors", Values(model.support_vectors())));

  int64_t coef_rows = 1, num_rho = 1;
  if (p.classification_) {
    const int k = model.num_classes();
    if (k < 2) return Status::InvalidArgument("num_classes: " + std::to_string(k) + ", want >= 2");
    if (model.labels_size() != k)
      return Status::InvalidArgument("labels: " + std::to_string(model.labels_size()) +
                                     " values, want num_classes " + std::to_string(k));
    if (model.class_sv_counts_size() != k)
      return Status::InvalidArgument("class_sv_counts: " +
                                     std::to_string(model.class_sv_counts_size()) +
                                     " values, want num_classes " + std::to_string(k));
    std::vector<int> sorted(model.labels().begin(), model.labels().end());
    std::sort(sorted.begin(), sorted.end());
    if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end())
      return Status::InvalidArgument("labels: a class label appears twice");
    int64_t total = 0;
    for (int i = 0; i < k; ++i) {
      if (model.class_sv_counts(i) < 0)
        return Status::InvalidArgument("class_sv_counts[" + std::to_string(i) + "]: " +
                                       std::to_string(model.class_sv_counts(i)) + ", want >= 0");
      total += model.class_sv_counts(i);
    }
    if (total != l)
      return Status::InvalidArgument("class_sv_counts: sum " + std::to_string(total) +
                                     ", want num_support_vectors " + std::to_string(l));
    coef_rows = k - 1;
    num_rho = static_cast<int64_t>(k) * (k - 1) / 2;
  } else if (model.num_classes() != 0 || model.labels_size() != 0 ||
             model.class_sv_counts_size() != 0) {
    return Status::InvalidArgument(
        "num_classes / labels / class_sv_counts: set in an EPSILON_SVR model, want them unset");
  }
  if (model.sv_coef_size() != coef_rows * l)
    return Status::InvalidArgument("sv_coef: " + std::to_string(model.sv_coef_size()) +
                                   " values, want " + std::to_string(coef_rows) + " x " +
                                   std::to_string(l) + " (num_classes - 1 rows of " +
                                   "num_support_vectors)");
  if (model.rho_size() != num_rho)
    return Status::InvalidArgument("rho: " + std::to_string(model.rho_size()) + " values, want " +
                                   std::to_string(num_rho));
  HS_RETURN_IF_ERROR(CheckFinite("sv_coef", Values(model.sv_coef())));
  HS_RETURN_IF_ERROR(CheckFinite("rho", Values(model.rho())));

  p.num_features_ = d;
  p.num_support_vectors_ = l;
  p.gamma_ = model.gamma();
  p.mean_.assign(model.feature_mean().begin(), model.feature_mean().end());
  p.scale_.assign(model.feature_scale().begin(), model.feature_scale().end());
  p.support_vectors_by_feature_.resize(static_cast<size_t>(sv_values));
  for (int s = 0; s < l; ++s)
    for (int j = 0; j < d; ++j)
      p.support_vectors_by_feature_[static_cast<size_t>(j) * l + s] =
          model.support_vectors(s * d + j);
  p.sv_coef_.assign(model.sv_coef().begin(), model.sv_coef().end());
  p.rho_.assign(model.rho().begin(), model.rho().end());
  if (p.classification_) {
    p.num_classes_ = model.num_classes();
    p.labels_.assign(model.labels().begin(), model.labels().end());
    p.class_start_.assign(p.num_classes_ + 1, 0);
    for (int i = 0; i < p.num_classes_; ++i)
      p.class_start_[i + 1] = p.class_start_[i] + model.class_sv_counts(i);
  }
  return p;
}

double SvmPredictor::Predict(std::span<const double> features) const {
  return Evaluate(features, /*decision_of_first_pair=*/false);
}

double SvmPredictor::BinaryDecisionValue(std::span<const double> features, int positive) const {
  if (!classification_ || num_classes_ != 2) return std::numeric_limits<double>::quiet_NaN();
  const double v = Evaluate(features, /*decision_of_first_pair=*/true);
  return static_cast<int>(labels_[0]) == positive ? v : -v;
}

double SvmPredictor::Evaluate(std::span<const double> features, bool decision_of_first_pair) const {
  const int d = num_features_, l = num_support_vectors_;
  if (features.size() != static_cast<size_t>(d)) return std::numeric_limits<double>::quiet_NaN();
  // Scratch: the standardised row, then one kernel value per support vector.
  thread_local std::vector<double> scratch;
  const size_t need = static_cast<size_t>(d) + l;
  if (scratch.size() < need) scratch.resize(need);
  double* z = scratch.data();
  double* kvalue = z + d;
  for (int j = 0; j < d; ++j) z[j] = Standardise(features[j], mean_[j], scale_[j]);
  // Squared distances to every SV, feature by feature over the feature-major SVs: the inner loop
  // runs over SVs (vectorisable, no reduction), and each distance is summed in feature order,
  // the same order as libsvm's k_function, so the kernel values match libsvm's bit for bit.
  // SVs go in blocks so that a block's partial sums stay in L1 across the features.
  constexpr int kBlock = 256;
  for (int s0 = 0; s0 < l; s0 += kBlock) {
    const int count = std::min(kBlock, l - s0);
    double* block = kvalue + s0;
    std::fill(block, block + count, 0.0);
    for (int j = 0; j < d; ++j) {
      const double zj = z[j];
      const double* column =
          support_vectors_by_feature_.data() + static_cast<size_t>(j) * l + s0;
      for (int s = 0; s < count; ++s) {
        const double t = zj - column[s];
        block[s] += t * t;
      }
    }
  }
  for (int s = 0; s < l; ++s) kvalue[s] = std::exp(-gamma_ * kvalue[s]);

  if (!classification_ || decision_of_first_pair) {
    if (classification_) {
      // The decision function of the pair (labels[0], labels[1]): positive for labels[0].
      const double* coef_0 = sv_coef_.data();  // row 0 holds both classes' SVs of this pair
      double sum = 0.0;
      for (int s = class_start_[0]; s < class_start_[2]; ++s) sum += coef_0[s] * kvalue[s];
      return sum - rho_[0];
    }
    const double* coef = sv_coef_.data();
    double sum = 0.0;
    for (int s = 0; s < l; ++s) sum += coef[s] * kvalue[s];
    return sum - rho_[0];
  }

  // One-vs-one voting in libsvm's order and with its tie rule (a decision value of exactly 0
  // votes for the second class; equal votes go to the class listed first).
  constexpr int kStackClasses = 64;
  int stack_votes[kStackClasses];
  std::vector<int> heap_votes;
  int* votes = stack_votes;
  if (num_classes_ > kStackClasses) {
    heap_votes.resize(num_classes_);
    votes = heap_votes.data();
  }
  std::fill(votes, votes + num_classes_, 0);
  int pair = 0;
  for (int i = 0; i < num_classes_; ++i) {
    for (int j = i + 1; j < num_classes_; ++j, ++pair) {
      const double* coef_i = sv_coef_.data() + static_cast<size_t>(j - 1) * l;  // SVs of class i
      const double* coef_j = sv_coef_.data() + static_cast<size_t>(i) * l;      // SVs of class j
      double sum = 0.0;
      for (int s = class_start_[i]; s < class_start_[i + 1]; ++s) sum += coef_i[s] * kvalue[s];
      for (int s = class_start_[j]; s < class_start_[j + 1]; ++s) sum += coef_j[s] * kvalue[s];
      sum -= rho_[pair];
      ++votes[sum > 0 ? i : j];
    }
  }
  int best = 0;
  for (int i = 1; i < num_classes_; ++i)
    if (votes[i] > votes[best]) best = i;
  return labels_[best];
}

Status SvmPredictor::PredictBatch(std::span<const double> features,
                                  std::span<double> predictions) const {
  const size_t d = static_cast<size_t>(num_features_);
  if (features.size() % d != 0)
    return Status::InvalidArgument("features: " + std::to_string(features.size()) +
                                   " values is not a multiple of the model's num_features " +
                                   std::to_string(num_features_));
  const size_t n = features.size() / d;
  if (predictions.size() != n)
    return Status::InvalidArgument("predictions: room for " + std::to_string(predictions.size()) +
                                   ", want one per row (" + std::to_string(n) + ")");
  HS_RETURN_IF_ERROR(CheckFinite("features", features));
  for (size_t i = 0; i < n; ++i) predictions[i] = Predict(features.subspan(i * d, d));
  return Status::OK();
}

StatusOr<double> PredictSvm(const holiscene::SvmModel& model, std::span<const double> features) {
  HS_ASSIGN_OR_RETURN(const SvmPredictor predictor, SvmPredictor::Create(model));
  if (features.size() != static_cast<size_t>(predictor.num_features()))
    return Status::InvalidArgument("features: " + std::to_string(features.size()) +
                                   " values, want the model's num_features " +
                                   std::to_string(predictor.num_features()));
  HS_RETURN_IF_ERROR(CheckFinite("features", features));
  return predictor.Predict(features);
}

StatusOr<std::vector<double>> PredictSvmBatch(const holiscene::SvmModel& model,
                                              std::span<const double> features) {
  HS_ASSIGN_OR_RETURN(const SvmPredictor predictor, SvmPredictor::Create(model));
  std::vector<double> predictions(features.size() / predictor.num_features());
  HS_RETURN_IF_ERROR(predictor.PredictBatch(features, predictions));
  return predictions;
}

StatusOr<SvmCrossValidation> CrossValidateSvm(std::span<const double> features, int num_features,
                                              std::span<const double> targets,
                                              const SvmOptions& options, int folds,
                                              std::span<const int> groups) {
  HS_RETURN_IF_ERROR(options.Check());
  if (folds < 2) return Status::InvalidArgument("folds: " + std::to_string(folds) + ", want >= 2");
  HS_ASSIGN_OR_RETURN(const int n, CheckData(features, num_features, targets, options.type));
  const size_t d = static_cast<size_t>(num_features);
  if (!groups.empty() && static_cast<int>(groups.size()) != n)
    return Status::InvalidArgument("groups: " + std::to_string(groups.size()) + " ids for " +
                                   std::to_string(n) + " rows");

  SvmCrossValidation cv;
  if (groups.empty()) {
    cv.folds = std::min(folds, n);
    cv.fold_of_row = AssignFolds(targets, options.type, cv.folds, options.seed);
  } else {
    cv.folds = std::min(folds, CountDistinct(groups));
    if (cv.folds < 2)
      return Status::InvalidArgument("groups: a single group cannot be cross-validated");
    cv.fold_of_row = AssignGroupFolds(groups, cv.folds, options.seed);
  }
  cv.predictions.assign(n, 0.0);
  // Two classes: the decision values too, positive for the larger label.
  std::set<int> labels;
  if (options.type == SvmType::kCSvc)
    for (double t : targets) labels.insert(static_cast<int>(t));
  const bool binary = labels.size() == 2;
  const int positive_label = binary ? *labels.rbegin() : 0;
  if (binary) cv.decision_values.assign(n, 0.0);
  std::vector<double> train_features, train_targets;
  for (int fold = 0; fold < cv.folds; ++fold) {
    train_features.clear();
    train_targets.clear();
    for (int i = 0; i < n; ++i) {
      if (cv.fold_of_row[i] == fold) continue;
      train_features.insert(train_features.end(), features.begin() + i * d,
                            features.begin() + (i + 1) * d);
      train_targets.push_back(targets[i]);
    }
    const std::string context =
        "cross-validation fold " + std::to_string(fold) + " of " + std::to_string(cv.folds);
    auto model = TrainSvm(train_features, num_features, train_targets, options);
    if (!model.ok()) return model.status().WithContext(context);
    auto predictor = SvmPredictor::Create(*model);
    if (!predictor.ok()) return predictor.status().WithContext(context);
    for (int i = 0; i < n; ++i)
      if (cv.fold_of_row[i] == fold) {
        cv.predictions[i] = predictor->Predict(features.subspan(i * d, d));
        if (binary)
          cv.decision_values[i] =
              predictor->BinaryDecisionValue(features.subspan(i * d, d), positive_label);
      }
  }
  if (binary) {
    std::vector<uint8_t> positive(n);
    for (int i = 0; i < n; ++i) positive[i] = static_cast<int>(targets[i]) == positive_label;
    cv.auc = AreaUnderRoc(cv.decision_values, positive);
  }

  if (options.type == SvmType::kCSvc) {
    int correct = 0;
    for (int i = 0; i < n; ++i) correct += cv.predictions[i] == targets[i];
    cv.accuracy = static_cast<double>(correct) / n;
  } else {
    double sum = 0;
    for (int i = 0; i < n; ++i) {
      const double e = cv.predictions[i] - targets[i];
      sum += e * e;
    }
    cv.mean_squared_error = sum / n;
    cv.correlation = Correlation(cv.predictions, targets);
  }
  return cv;
}

StatusOr<SvmGridSearchResult> GridSearchSvm(std::span<const double> features, int num_features,
                                            std::span<const double> targets,
                                            const SvmOptions& options,
                                            std::span<const double> c_values,
                                            std::span<const double> gamma_values, int folds,
                                            std::span<const int> groups) {
  if (c_values.empty()) return Status::InvalidArgument("c_values: empty, want at least one C");
  if (gamma_values.empty())
    return Status::InvalidArgument("gamma_values: empty, want at least one gamma");
  for (size_t i = 0; i < c_values.size(); ++i) {
    SvmOptions o = options;
    o.c = c_values[i];
    const Status s = o.Check();
    if (!s.ok()) return s.WithContext("c_values[" + std::to_string(i) + "]");
  }
  for (size_t i = 0; i < gamma_values.size(); ++i) {
    SvmOptions o = options;
    o.gamma = gamma_values[i];
    const Status s = o.Check();
    if (!s.ok()) return s.WithContext("gamma_values[" + std::to_string(i) + "]");
  }

  SvmGridSearchResult result;
  result.cells.reserve(c_values.size() * gamma_values.size());
  for (const double c : c_values) {
    for (const double gamma : gamma_values) {
      SvmOptions o = options;
      o.c = c;
      o.gamma = gamma;
      HS_ASSIGN_OR_RETURN(const SvmCrossValidation cv,
                          CrossValidateSvm(features, num_features, targets, o, folds, groups));
      SvmGridCell cell;
      cell.c = c;
      cell.gamma = gamma;
      cell.mean_squared_error = cv.mean_squared_error;
      cell.correlation = cv.correlation;
      cell.accuracy = cv.accuracy;
      cell.auc = cv.auc;
      spdlog::debug("svm grid: C {} gamma {}: mse {:.6g} correlation {:.6f} accuracy {:.4f}", c,
                    gamma, cell.mean_squared_error, cell.correlation, cell.accuracy);
      result.cells.push_back(cell);
    }
  }
  const auto better = [&](const SvmGridCell& a, const SvmGridCell& b) {
    if (options.type == SvmType::kCSvc) {
      if (a.auc != b.auc) return a.auc > b.auc;  // 0 for both unless two classes
      return a.accuracy > b.accuracy;
    }
    if (a.correlation != b.correlation) return a.correlation > b.correlation;
    return a.mean_squared_error < b.mean_squared_error;
  };
  result.best_index = 0;
  for (size_t i = 1; i < result.cells.size(); ++i)
    if (better(result.cells[i], result.cells[result.best_index]))
      result.best_index = static_cast<int>(i);
  return result;
}

}  // namespace hs
