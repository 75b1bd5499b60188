// Dense RGB-D kernel descriptors pooled per superpixel. See kernel_descriptors.h.
// Thread-safety: reentrant; scratch is thread_local.
#include "lib/features/kernel_descriptors.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <numeric>
#include <optional>
#include <string>
#include <utility>

#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>

#include "lib/core/rng.h"

namespace hs {

namespace {

using MatrixRf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MapRf = Eigen::Map<MatrixRf>;
using ConstMapRf = Eigen::Map<const MatrixRf>;
using MapVf = Eigen::Map<Eigen::VectorXf>;
using ConstMapVf = Eigen::Map<const Eigen::VectorXf>;
using ConstMapRowf = Eigen::Map<const Eigen::RowVectorXf>;

constexpr int kModelVersion = 1;
constexpr double kPi = 3.14159265358979323846;
constexpr int kLbpPatterns = 256;
// The region statistics' names (kernel_descriptors.h documents them).
constexpr std::array<std::string_view, kNumKdesRegionStats> kRegionStatNames = {
    "area_fraction", "centroid_x", "centroid_y", "x_min",          "x_max",
    "y_min",         "y_max",      "depth_mean", "depth_std",      "missing_depth_fraction",
    "height_mean",   "height_min", "height_max", "normal_up_mean", "normal_up_std"};

std::string Num(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.17g", value);
  return buffer;
}

std::string Int(int64_t value) { return std::to_string(value); }

class Stopwatch {
 public:
  Stopwatch() : last_(std::chrono::steady_clock::now()) {}
  // Milliseconds since construction or the previous Lap.
  double Lap() {
    const auto now = std::chrono::steady_clock::now();
    const double ms = std::chrono::duration<double, std::milli>(now - last_).count();
    last_ = now;
    return ms;
  }

 private:
  std::chrono::steady_clock::time_point last_;
};

// ---------------------------------------------------------------------------------------------
// Types and bases.

int TypeIndex(KdesType type) { return static_cast<int>(type); }

holiscene::KdesTypeModel::Type ProtoType(KdesType type) {
  return static_cast<holiscene::KdesTypeModel::Type>(TypeIndex(type) + 1);
}

std::optional<KdesType> FromProtoType(int value) {
  if (value < 1 || value > kNumKdesTypes) return std::nullopt;
  return static_cast<KdesType>(value - 1);
}

bool IsGradientType(KdesType type) {
  return type == KdesType::kGradient || type == KdesType::kDepthGradient;
}

bool UsesWeightFloor(KdesType type) { return IsGradientType(type) || type == KdesType::kLbp; }

int AttributeDim(KdesType type) {
  switch (type) {
    case KdesType::kGradient:
    case KdesType::kDepthGradient:
      return 2;
    case KdesType::kColour:
    case KdesType::kNormal:
      return 3;
    case KdesType::kLbp:
      return 0;
    case KdesType::kDepthShape:
      return 1;
  }
  return 0;
}

// Columns of the attribute map for an options' attribute_size.
int AttributeColumns(KdesType type, int attribute_size) {
  switch (type) {
    case KdesType::kColour:
      return attribute_size * attribute_size * attribute_size;
    case KdesType::kNormal:
      return 3 * attribute_size + 2;
    default:
      return attribute_size;
  }
}

// Allowed range of KdesTypeOptions::attribute_size.
std::pair<int, int> AttributeSizeRange(KdesType type) {
  switch (type) {
    case KdesType::kGradient:
    case KdesType::kDepthGradient:
      return {2, 64};
    case KdesType::kColour:
      return {2, 8};
    case KdesType::kLbp:
      return {1, kLbpPatterns};
    case KdesType::kNormal:
      return {1, 32};
    case KdesType::kDepthShape:
      return {2, 64};
  }
  return {1, 1};
}

// The attribute basis, AttributeColumns x AttributeDim, row-major (empty for LBP).
std::vector<float> AttributeBasis(KdesType type, int attribute_size) {
  std::vector<float> basis;
  const int n = attribute_size;
  switch (type) {
    case KdesType::kGradient:
    case KdesType::kDepthGradient:
      for (int c = 0; c < n; ++c) {
        const double angle = 2.0 * kPi * c / n;
        basis.push_back(static_cast<float>(std::cos(angle)));
        basis.push_back(static_cast<float>(std::sin(angle)));
      }
      break;
    case KdesType::kColour:
      for (int r = 0; r < n; ++r) {
        for (int g = 0; g < n; ++g) {
          for (int b = 0; b < n; ++b) {
            basis.push_back(static_cast<float>(r) / static_cast<float>(n - 1));
            basis.push_back(static_cast<float>(g) / static_cast<float>(n - 1));
            basis.push_back(static_cast<float>(b) / static_cast<float>(n - 1));
          }
        }
      }
      break;
    case KdesType::kLbp:
      break;
    case KdesType::kNormal: {
      auto add = [&basis](double elevation, double azimuth) {
        basis.push_back(static_cast<float>(std::cos(elevation) * std::cos(azimuth)));
        basis.push_back(static_cast<float>(std::cos(elevation) * std::sin(azimuth)));
        basis.push_back(static_cast<float>(std::sin(elevation)));
      };
      add(kPi / 2, 0.0);
      for (const double elevation : {kPi / 4, 0.0, -kPi / 4}) {
        for (int m = 0; m < n; ++m) add(elevation, 2.0 * kPi * m / n);
      }
      add(-kPi / 2, 0.0);
      break;
    }
    case KdesType::kDepthShape:
      for (int c = 0; c < n; ++c) {
        basis.push_back(static_cast<float>(-1.0 + 2.0 * c / (n - 1)));
      }
      break;
  }
  return basis;
}

// The 1-D position kernel g[j * side + d] = exp(-gamma ((d + 0.5) / side - (j + 0.5) / ps)^2).
std::vector<float> PositionKernel1d(int position_side, double gamma, int side) {
  std::vector<float> g(static_cast<size_t>(position_side) * side);
  for (int j = 0; j < position_side; ++j) {
    const double x = (j + 0.5) / position_side;
    for (int d = 0; d < side; ++d) {
      const double z = (d + 0.5) / side;
      g[static_cast<size_t>(j) * side + d] =
          static_cast<float>(std::exp(-gamma * (z - x) * (z - x)));
    }
  }
  return g;
}

// Symmetric inverse square root with eigenvalues floored at floor * the largest.
Eigen::MatrixXd InverseSqrt(const Eigen::MatrixXd& gram, double floor) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(gram);
  const Eigen::VectorXd& values = solver.eigenvalues();
  const double lowest = std::max(floor * values.maxCoeff(), 1e-300);
  Eigen::VectorXd scale(values.size());
  for (int i = 0; i < values.size(); ++i) scale[i] = 1.0 / std::sqrt(std::max(values[i], lowest));
  return solver.eigenvectors() * scale.asDiagonal() * solver.eigenvectors().transpose();
}

// Gaussian Gram matrix of row-major points (n x dim).
Eigen::MatrixXd GaussianGram(const std::vector<float>& points, int dim, double gamma) {
  const int n = static_cast<int>(points.size()) / std::max(dim, 1);
  Eigen::MatrixXd gram(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      double d2 = 0.0;
      for (int k = 0; k < dim; ++k) {
        const double d = static_cast<double>(points[i * dim + k]) - points[j * dim + k];
        d2 += d * d;
      }
      gram(i, j) = std::exp(-gamma * d2);
    }
  }
  return gram;
}

// The eigenvectors of `matrix` for its `count` largest eigenvalues, by decreasing eigenvalue,
// each signed so that its largest-magnitude entry (the first of equals) is positive.
Eigen::MatrixXd TopEigenvectors(const Eigen::MatrixXd& matrix, int count, Eigen::VectorXd* values) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(matrix);
  const int n = static_cast<int>(matrix.rows());
  Eigen::MatrixXd top(n, count);
  if (values != nullptr) values->resize(count);
  for (int k = 0; k < count; ++k) {
    Eigen::VectorXd v = solver.eigenvectors().col(n - 1 - k);
    int arg = 0;
    for (int i = 1; i < n; ++i) {
      if (std::abs(v[i]) > std::abs(v[arg])) arg = i;
    }
    if (v[arg] < 0) v = -v;
    top.col(k) = v;
    if (values != nullptr) (*values)[k] = solver.eigenvalues()[n - 1 - k];
  }
  return top;
}

// ---------------------------------------------------------------------------------------------
// Options.

Status CheckTypeOptions(KdesType type, const KdesTypeOptions& o) {
  const auto [lo, hi] = AttributeSizeRange(type);
  if (o.attribute_size < lo || o.attribute_size > hi) {
    return Status::InvalidArgument("attribute_size: " + Int(o.attribute_size) + " is not in [" +
                                   Int(lo) + ", " + Int(hi) + "]");
  }
  if (!(std::isfinite(o.attribute_gamma) && o.attribute_gamma > 0.0 && o.attribute_gamma <= 1e6)) {
    return Status::InvalidArgument("attribute_gamma: " + Num(o.attribute_gamma) +
                                   " is not in (0, 1e6]");
  }
  if (o.position_side < 1 || o.position_side > 8) {
    return Status::InvalidArgument("position_side: " + Int(o.position_side) + " is not in [1, 8]");
  }
  if (!(std::isfinite(o.position_gamma) && o.position_gamma > 0.0 && o.position_gamma <= 1e6)) {
    return Status::InvalidArgument("position_gamma: " + Num(o.position_gamma) +
                                   " is not in (0, 1e6]");
  }
  if (UsesWeightFloor(type) &&
      !(std::isfinite(o.weight_floor) && o.weight_floor > 0.0 && o.weight_floor <= 1e6)) {
    return Status::InvalidArgument("weight_floor: " + Num(o.weight_floor) + " is not in (0, 1e6]");
  }
  const int finite_dims =
      o.position_side * o.position_side * AttributeColumns(type, o.attribute_size);
  if (o.projected_dims < 1 || o.projected_dims > finite_dims) {
    return Status::InvalidArgument("projected_dims: " + Int(o.projected_dims) + " is not in [1, " +
                                   Int(finite_dims) + "] (the finite map's length)");
  }
  if (o.rff_dims < 1 || o.rff_dims > 4096) {
    return Status::InvalidArgument("rff_dims: " + Int(o.rff_dims) + " is not in [1, 4096]");
  }
  if (!(std::isfinite(o.rff_gamma_scale) && o.rff_gamma_scale > 0.0 && o.rff_gamma_scale <= 1e6)) {
    return Status::InvalidArgument("rff_gamma_scale: " + Num(o.rff_gamma_scale) +
                                   " is not in (0, 1e6]");
  }
  return Status::OK();
}

// ---------------------------------------------------------------------------------------------
// Frames and labels.

Status CheckFrame(const KdesFrame& frame, int patch_side) {
  if (frame.rgb.empty()) return Status::InvalidArgument("rgb: empty");
  if (frame.rgb.type() != CV_8UC3) {
    return Status::InvalidArgument("rgb: must be CV_8UC3 (R, G, B)");
  }
  const cv::Size size = frame.rgb.size();
  auto size_text = [](const cv::Size& s) { return Int(s.width) + "x" + Int(s.height); };
  if (frame.depth.type() != CV_32FC1 || frame.depth.empty()) {
    return Status::InvalidArgument("depth: must be CV_32FC1 (metres)");
  }
  if (frame.depth.size() != size) {
    return Status::InvalidArgument("depth: size " + size_text(frame.depth.size()) +
                                   " differs from rgb's " + size_text(size));
  }
  if (!frame.measured.empty()) {
    if (frame.measured.type() != CV_8UC1) {
      return Status::InvalidArgument("measured: must be CV_8UC1 or empty");
    }
    if (frame.measured.size() != size) {
      return Status::InvalidArgument("measured: size " + size_text(frame.measured.size()) +
                                     " differs from rgb's " + size_text(size));
    }
  }
  HS_RETURN_IF_ERROR(ValidateIntrinsics(frame.camera).WithContext("camera"));
  if (frame.camera.width != size.width || frame.camera.height != size.height) {
    return Status::InvalidArgument("camera: size " + Int(frame.camera.width) + "x" +
                                   Int(frame.camera.height) + " differs from the images' " +
                                   size_text(size));
  }
  const Eigen::Matrix3d& r = frame.room_from_camera;
  if (!r.allFinite() ||
      (r * r.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-3 ||
      r.determinant() <= 0.0) {
    return Status::InvalidArgument("room_from_camera: not a rotation");
  }
  if (!std::isfinite(frame.floor_height)) {
    return Status::InvalidArgument("floor_height: " + Num(frame.floor_height) + " is not finite");
  }
  if (size.width < patch_side || size.height < patch_side) {
    return Status::InvalidArgument("rgb: size " + size_text(size) + " is smaller than one patch (" +
                                   Int(patch_side) + " px)");
  }
  return Status::OK();
}

Status CheckLabels(const cv::Mat& labels, int count, const cv::Size& size) {
  if (count < 1) return Status::InvalidArgument("count: " + Int(count) + " is < 1");
  if (static_cast<int64_t>(count) > static_cast<int64_t>(size.width) * size.height) {
    return Status::InvalidArgument("count: " + Int(count) + " exceeds the frame's " +
                                   Int(static_cast<int64_t>(size.width) * size.height) +
                                   " pixels");
  }
  if (labels.empty()) return Status::InvalidArgument("labels: empty");
  if (labels.type() != CV_32SC1) return Status::InvalidArgument("labels: must be CV_32SC1");
  if (labels.size() != size) {
    return Status::InvalidArgument("labels: size " + Int(labels.cols) + "x" + Int(labels.rows) +
                                   " differs from the frame's " + Int(size.width) + "x" +
                                   Int(size.height));
  }
  for (int y = 0; y < labels.rows; ++y) {
    const int32_t* row = labels.ptr<int32_t>(y);
    for (int x = 0; x < labels.cols; ++x) {
      if (static_cast<uint32_t>(row[x]) >= static_cast<uint32_t>(count)) {
        return Status::InvalidArgument("labels: value " + Int(row[x]) + " at (" + Int(x) + ", " +
                                       Int(y) + ") is not in [0, " + Int(count) + ")");
      }
    }
  }
  return Status::OK();
}

// ---------------------------------------------------------------------------------------------
// The model, prepared: pointers into the proto's arrays plus derived kernels.

struct PreparedType {
  KdesType type = KdesType::kGradient;
  int position_side = 0;
  int attribute_size = 0;  // columns of the attribute map
  int attribute_dim = 0;
  int finite_dims = 0;
  int projected_dims = 0;
  int rff_dims = 0;
  float attribute_gamma = 0;
  float weight_floor = 0;
  const float* basis = nullptr;        // attribute_size x attribute_dim
  const float* table = nullptr;        // LBP: 256 x attribute_size
  const float* projection = nullptr;   // projected_dims x finite_dims
  const float* offset = nullptr;       // projected_dims
  const float* rff_weights = nullptr;  // rff_dims x projected_dims
  const float* rff_phases = nullptr;   // rff_dims
  std::vector<float> position_1d;      // position_side x patch_side
};

bool AllFinite(const google::protobuf::RepeatedField<float>& values) {
  for (const float v : values) {
    if (!std::isfinite(v)) return false;
  }
  return true;
}

Status PrepareType(const holiscene::KdesTypeModel& t, int patch_side, bool with_projection,
                   PreparedType* out) {
  const std::optional<KdesType> type = FromProtoType(t.type());
  if (!type) return Status::InvalidArgument("type: " + Int(t.type()) + " is not a known type");
  PreparedType p;
  p.type = *type;
  if (t.position_side() < 1 || t.position_side() > 8) {
    return Status::InvalidArgument("position_side: " + Int(t.position_side()) +
                                   " is not in [1, 8]");
  }
  if (!(std::isfinite(t.position_gamma()) && t.position_gamma() > 0.0)) {
    return Status::InvalidArgument("position_gamma: " + Num(t.position_gamma()) + " is not > 0");
  }
  p.position_side = t.position_side();
  if (t.attribute_size() < 1 || t.attribute_size() > 4096) {
    return Status::InvalidArgument("attribute_size: " + Int(t.attribute_size()) +
                                   " is not in [1, 4096]");
  }
  p.attribute_size = t.attribute_size();
  if (t.attribute_dim() != AttributeDim(p.type)) {
    return Status::InvalidArgument("attribute_dim: " + Int(t.attribute_dim()) + " is not " +
                                   Int(AttributeDim(p.type)) + " for this type");
  }
  p.attribute_dim = t.attribute_dim();
  if (t.attribute_basis_size() != p.attribute_size * p.attribute_dim ||
      !AllFinite(t.attribute_basis())) {
    return Status::InvalidArgument("attribute_basis: " + Int(t.attribute_basis_size()) +
                                   " values, not " + Int(p.attribute_size * p.attribute_dim) +
                                   " finite ones");
  }
  p.basis = t.attribute_basis().data();
  if (p.type == KdesType::kColour) {
    // The colour map is computed per channel: the basis must be the levels^3 grid.
    const int levels = static_cast<int>(std::lround(std::cbrt(p.attribute_size)));
    if (levels < 2 || levels > 8 || levels * levels * levels != p.attribute_size ||
        !std::equal(t.attribute_basis().begin(), t.attribute_basis().end(),
                    AttributeBasis(p.type, levels).begin())) {
      return Status::InvalidArgument(
          "attribute_basis: not a levels^3 grid on [0, 1]^3 with "
          "levels in [2, 8]");
    }
  }
  if (!(std::isfinite(t.attribute_gamma()) && t.attribute_gamma() > 0.0)) {
    return Status::InvalidArgument("attribute_gamma: " + Num(t.attribute_gamma()) + " is not > 0");
  }
  p.attribute_gamma = static_cast<float>(t.attribute_gamma());
  const int table_size = p.type == KdesType::kLbp ? kLbpPatterns * p.attribute_size : 0;
  if (t.attribute_table_size() != table_size || !AllFinite(t.attribute_table())) {
    return Status::InvalidArgument("attribute_table: " + Int(t.attribute_table_size()) +
                                   " values, not " + Int(table_size) + " finite ones");
  }
  p.table = t.attribute_table().data();
  if (UsesWeightFloor(p.type) && !(std::isfinite(t.weight_floor()) && t.weight_floor() > 0.0)) {
    return Status::InvalidArgument("weight_floor: " + Num(t.weight_floor()) + " is not > 0");
  }
  p.weight_floor = static_cast<float>(t.weight_floor());
  p.finite_dims = p.position_side * p.position_side * p.attribute_size;
  if (t.finite_dims() != p.finite_dims) {
    return Status::InvalidArgument("finite_dims: " + Int(t.finite_dims()) + " is not " +
                                   Int(p.finite_dims) + " (position_side^2 * attribute_size)");
  }
  p.position_1d = PositionKernel1d(p.position_side, t.position_gamma(), patch_side);
  if (with_projection) {
    p.projected_dims = t.projected_dims();
    if (p.projected_dims < 1 || p.projected_dims > p.finite_dims) {
      return Status::InvalidArgument("projected_dims: " + Int(t.projected_dims()) +
                                     " is not in [1, " + Int(p.finite_dims) + "]");
    }
    if (t.projection_size() != p.projected_dims * p.finite_dims || !AllFinite(t.projection())) {
      return Status::InvalidArgument("projection: " + Int(t.projection_size()) + " values, not " +
                                     Int(p.projected_dims * p.finite_dims) + " finite ones");
    }
    if (t.projection_offset_size() != p.projected_dims || !AllFinite(t.projection_offset())) {
      return Status::InvalidArgument("projection_offset: " + Int(t.projection_offset_size()) +
                                     " values, not " + Int(p.projected_dims) + " finite ones");
    }
    p.projection = t.projection().data();
    p.offset = t.projection_offset().data();
    p.rff_dims = t.rff_dims();
    if (p.rff_dims < 1 || p.rff_dims > 4096) {
      return Status::InvalidArgument("rff_dims: " + Int(t.rff_dims()) + " is not in [1, 4096]");
    }
    if (!(std::isfinite(t.rff_gamma()) && t.rff_gamma() > 0.0)) {
      return Status::InvalidArgument("rff_gamma: " + Num(t.rff_gamma()) + " is not > 0");
    }
    if (t.rff_weights_size() != p.rff_dims * p.projected_dims || !AllFinite(t.rff_weights())) {
      return Status::InvalidArgument("rff_weights: " + Int(t.rff_weights_size()) + " values, not " +
                                     Int(p.rff_dims * p.projected_dims) + " finite ones");
    }
    if (t.rff_phases_size() != p.rff_dims || !AllFinite(t.rff_phases())) {
      return Status::InvalidArgument("rff_phases: " + Int(t.rff_phases_size()) + " values, not " +
                                     Int(p.rff_dims) + " finite ones");
    }
    p.rff_weights = t.rff_weights().data();
    p.rff_phases = t.rff_phases().data();
  }
  *out = std::move(p);
  return Status::OK();
}

Status PrepareModel(const holiscene::KernelDescriptorModel& model, bool with_projection,
                    std::vector<PreparedType>* types) {
  if (model.version() != kModelVersion) {
    return Status::InvalidArgument("version: " + Int(model.version()) + " is not " +
                                   Int(kModelVersion));
  }
  if (model.patch_side() < 2 || model.patch_side() > 64) {
    return Status::InvalidArgument("patch_side: " + Int(model.patch_side()) + " is not in [2, 64]");
  }
  if (model.stride() < 1 || model.stride() > model.patch_side()) {
    return Status::InvalidArgument("stride: " + Int(model.stride()) + " is not in [1, " +
                                   Int(model.patch_side()) + "]");
  }
  if (model.types_size() == 0) return Status::InvalidArgument("types: empty");
  types->clear();
  bool seen[kNumKdesTypes] = {};
  for (int i = 0; i < model.types_size(); ++i) {
    PreparedType p;
    HS_RETURN_IF_ERROR(PrepareType(model.types(i), model.patch_side(), with_projection, &p)
                           .WithContext("types[" + Int(i) + "]"));
    if (seen[TypeIndex(p.type)]) {
      return Status::InvalidArgument(
          "types[" + Int(i) + "].type: " + std::string(KdesTypeName(p.type)) + " appears twice");
    }
    seen[TypeIndex(p.type)] = true;
    types->push_back(std::move(p));
  }
  return Status::OK();
}

// ---------------------------------------------------------------------------------------------
// Scratch.

template <typename T>
class Buffer {
 public:
  // At least n elements; contents unspecified. Grows only.
  T* Get(size_t n) {
    if (data_.size() < n) data_.resize(n);
    return data_.data();
  }

 private:
  std::vector<T> data_;
};

struct Scratch {
  // Per-pixel planes.
  Buffer<float> grey, gx, gy, dgx, dgy, depth, zu, zv, normals, lbp_weight, weight, unit;
  Buffer<uint8_t> depth_valid, normal_valid, lbp_pattern, erode_tmp;
  // Per type.
  Buffer<float> attribute_rows, channel_rows, colour_pair, vertical, transposed, horizontal, finite,
      projected, features, norms, column_sums, position_2d, patch_delta, chunk, chunk_out;
  Buffer<uint8_t> chunk_missing;
  // Pooling and statistics.
  Buffer<int> patch_label, patch_count;
  Buffer<double> region;
};

Scratch& ThreadScratch() {
  thread_local Scratch scratch;
  return scratch;
}

// ---------------------------------------------------------------------------------------------
// Per-pixel planes shared by the types.

struct Needs {
  bool grey_gradient = false;
  bool lbp = false;
  bool depth_gradient = false;
  bool normals = false;
};

Needs NeedsOf(const std::vector<PreparedType>& types, bool region_stats) {
  Needs needs;
  needs.normals = region_stats;
  for (const PreparedType& t : types) {
    needs.grey_gradient |= t.type == KdesType::kGradient;
    needs.lbp |= t.type == KdesType::kLbp;
    needs.depth_gradient |= t.type == KdesType::kDepthGradient;
    needs.normals |= t.type == KdesType::kNormal;
  }
  return needs;
}

struct Planes {
  int width = 0;
  int height = 0;
  const uint8_t* rgb = nullptr;  // interleaved, width * 3 per row (continuous copy or view)
  size_t rgb_step = 0;
  const float* grey = nullptr;
  const float* gx = nullptr;
  const float* gy = nullptr;
  const float* dgx = nullptr;
  const float* dgy = nullptr;
  const float* depth = nullptr;  // 0 where missing
  const uint8_t* depth_valid = nullptr;
  const float* normals = nullptr;  // 3 planes (x, y, z), heading frame, unit (0 where invalid)
  const uint8_t* normal_valid = nullptr;
  const uint8_t* lbp_pattern = nullptr;
  const float* lbp_weight = nullptr;
};

// The heading frame's axes as rows (x: horizontal view direction, y: up x x, z: up) times
// room_from_camera: heading_from_camera.
Eigen::Matrix3d HeadingFromCamera(const Eigen::Matrix3d& room_from_camera) {
  Eigen::Vector3d view = room_from_camera * Eigen::Vector3d(0, 0, 1);
  Eigen::Vector2d horizontal(view.x(), view.y());
  if (horizontal.norm() < 0.1) {
    const Eigen::Vector3d image_up = room_from_camera * Eigen::Vector3d(0, -1, 0);
    horizontal = Eigen::Vector2d(image_up.x(), image_up.y());
  }
  horizontal.normalize();
  Eigen::Matrix3d heading_from_room;
  heading_from_room << horizontal.x(), horizontal.y(), 0.0,  //
      -horizontal.y(), horizontal.x(), 0.0,                  //
      0.0, 0.0, 1.0;
  return heading_from_room * room_from_camera;
}

void ComputePlanes(const KdesFrame& frame, const Needs& needs, Scratch& s, Planes* planes) {
  const int w = frame.rgb.cols;
  const int h = frame.rgb.rows;
  const size_t n = static_cast<size_t>(w) * h;
  Planes& p = *planes;
  p.width = w;
  p.height = h;
  p.rgb = frame.rgb.ptr<uint8_t>(0);
  p.rgb_step = frame.rgb.step[0];

  // Depth with missing values as 0, and its validity.
  float* depth = s.depth.Get(n);
  uint8_t* valid = s.depth_valid.Get(n);
  for (int y = 0; y < h; ++y) {
    const float* src = frame.depth.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      const float z = src[x];
      const bool ok = IsValidDepth(z);
      depth[static_cast<size_t>(y) * w + x] = ok ? z : 0.0f;
      valid[static_cast<size_t>(y) * w + x] = ok ? 1 : 0;
    }
  }
  p.depth = depth;
  p.depth_valid = valid;
  const cv::Mat depth_mat(h, w, CV_32FC1, depth);
  const cv::Mat valid_mat(h, w, CV_8UC1, valid);

  if (needs.grey_gradient || needs.lbp) {
    float* grey = s.grey.Get(n);
    for (int y = 0; y < h; ++y) {
      const uint8_t* src = frame.rgb.ptr<uint8_t>(y);
      float* dst = grey + static_cast<size_t>(y) * w;
      for (int x = 0; x < w; ++x) {
        dst[x] = (0.299f * src[3 * x] + 0.587f * src[3 * x + 1] + 0.114f * src[3 * x + 2]) *
                 (1.0f / 255.0f);
      }
    }
    p.grey = grey;
  }
  if (needs.grey_gradient) {
    const cv::Mat grey_mat(h, w, CV_32FC1, const_cast<float*>(p.grey));
    cv::Mat gx(h, w, CV_32FC1, s.gx.Get(n));
    cv::Mat gy(h, w, CV_32FC1, s.gy.Get(n));
    cv::Sobel(grey_mat, gx, CV_32F, 1, 0, 3, 1.0 / 8.0, 0.0, cv::BORDER_REPLICATE);
    cv::Sobel(grey_mat, gy, CV_32F, 0, 1, 3, 1.0 / 8.0, 0.0, cv::BORDER_REPLICATE);
    p.gx = gx.ptr<float>(0);
    p.gy = gy.ptr<float>(0);
  }
  if (needs.depth_gradient) {
    cv::Mat gx(h, w, CV_32FC1, s.dgx.Get(n));
    cv::Mat gy(h, w, CV_32FC1, s.dgy.Get(n));
    cv::Sobel(depth_mat, gx, CV_32F, 1, 0, 3, 1.0 / 8.0, 0.0, cv::BORDER_REPLICATE);
    cv::Sobel(depth_mat, gy, CV_32F, 0, 1, 3, 1.0 / 8.0, 0.0, cv::BORDER_REPLICATE);
    cv::Mat eroded(h, w, CV_8UC1, s.erode_tmp.Get(n));
    cv::erode(valid_mat, eroded, cv::Mat::ones(3, 3, CV_8UC1), cv::Point(-1, -1), 1,
              cv::BORDER_REPLICATE);
    float* gxp = gx.ptr<float>(0);
    float* gyp = gy.ptr<float>(0);
    const uint8_t* ok = eroded.ptr<uint8_t>(0);
    for (size_t i = 0; i < n; ++i) {
      if (!ok[i]) gxp[i] = gyp[i] = 0.0f;
    }
    p.dgx = gxp;
    p.dgy = gyp;
  }
  if (needs.normals) {
    // z_u, z_v by 5x5 Sobel / 128 (metres per pixel); the normal of that plane (header).
    cv::Mat zu(h, w, CV_32FC1, s.zu.Get(n));
    cv::Mat zv(h, w, CV_32FC1, s.zv.Get(n));
    cv::Sobel(depth_mat, zu, CV_32F, 1, 0, 5, 1.0 / 128.0, 0.0, cv::BORDER_REPLICATE);
    cv::Sobel(depth_mat, zv, CV_32F, 0, 1, 5, 1.0 / 128.0, 0.0, cv::BORDER_REPLICATE);
    uint8_t* nvalid = s.normal_valid.Get(n);
    cv::Mat nvalid_mat(h, w, CV_8UC1, nvalid);
    cv::erode(valid_mat, nvalid_mat, cv::Mat::ones(5, 5, CV_8UC1), cv::Point(-1, -1), 1,
              cv::BORDER_REPLICATE);
    const Eigen::Matrix3f r = HeadingFromCamera(frame.room_from_camera).cast<float>();
    const float fx = static_cast<float>(frame.camera.fx);
    const float fy = static_cast<float>(frame.camera.fy);
    const float cx = static_cast<float>(frame.camera.cx);
    const float cy = static_cast<float>(frame.camera.cy);
    float* normals = s.normals.Get(3 * n);
    for (int y = 0; y < h; ++y) {
      const float* zu_row = zu.ptr<float>(y);
      const float* zv_row = zv.ptr<float>(y);
      for (int x = 0; x < w; ++x) {
        const size_t i = static_cast<size_t>(y) * w + x;
        if (!nvalid[i]) {
          normals[i] = normals[n + i] = normals[2 * n + i] = 0.0f;
          continue;
        }
        const float du = zu_row[x];
        const float dv = zv_row[x];
        const Eigen::Vector3f nc(
            fx * du, fy * dv,
            -(depth[i] + (static_cast<float>(x) - cx) * du + (static_cast<float>(y) - cy) * dv));
        const float len = nc.norm();
        if (!(len > 0.0f) || !std::isfinite(len)) {
          nvalid[i] = 0;
          normals[i] = normals[n + i] = normals[2 * n + i] = 0.0f;
          continue;
        }
        const Eigen::Vector3f nh = r * (nc / len);
        normals[i] = nh.x();
        normals[n + i] = nh.y();
        normals[2 * n + i] = nh.z();
      }
    }
    p.normals = normals;
    p.normal_valid = nvalid;
  }
  if (needs.lbp) {
    uint8_t* pattern = s.lbp_pattern.Get(n);
    float* weight = s.lbp_weight.Get(n);
    const float* g = p.grey;
    std::memset(pattern, 0, n);
    std::fill(weight, weight + n, 0.0f);
    for (int y = 1; y + 1 < h; ++y) {
      const float* up_row = g + static_cast<size_t>(y - 1) * w;
      const float* row = g + static_cast<size_t>(y) * w;
      const float* down_row = g + static_cast<size_t>(y + 1) * w;
      for (int x = 1; x + 1 < w; ++x) {
        const float c = row[x];
        const float v[8] = {up_row[x - 1],   up_row[x],   up_row[x + 1],   row[x + 1],
                            down_row[x + 1], down_row[x], down_row[x - 1], row[x - 1]};
        int bits = 0;
        float sum = c;
        float sum2 = c * c;
        for (int k = 0; k < 8; ++k) {
          bits |= (v[k] >= c ? 1 : 0) << k;
          sum += v[k];
          sum2 += v[k] * v[k];
        }
        const float mean = sum * (1.0f / 9.0f);
        const float var = std::max(sum2 * (1.0f / 9.0f) - mean * mean, 0.0f);
        const size_t i = static_cast<size_t>(y) * w + x;
        pattern[i] = static_cast<uint8_t>(bits);
        weight[i] = std::sqrt(var);
      }
    }
    p.lbp_pattern = pattern;
    p.lbp_weight = weight;
  }
}

// ---------------------------------------------------------------------------------------------
// Finite kernel maps.
//
// The attribute maps are computed row by row: each image row's attribute rows (`width` values
// per attribute column, weight included) once, by vectorised array expressions, into a ring of
// the last patch_side rows. At each patch row the vertical position pass sums the ring's rows
// (in L1-sized pieces), its result is transposed to pixel-major, and the horizontal pass at the
// patch columns writes that row of patches into F. Only a few rows of attributes are live
// (L2-sized), whatever the image size.

using ArrayMapf = Eigen::Map<Eigen::ArrayXf>;
using ConstArrayMapf = Eigen::Map<const Eigen::ArrayXf>;

// What one type's attribute rows are computed from.
struct AttributeSource {
  const PreparedType* type = nullptr;
  const Planes* planes = nullptr;
  // Unit-vector types (gradients, normal): the weight plane and unit_dim unit-vector planes.
  const float* weight = nullptr;
  const float* units[3] = {nullptr, nullptr, nullptr};
  int unit_dim = 0;
  // Colour: per channel and level the kernel of each 8-bit value (the weight folded into red).
  int levels = 0;
  float colour_table[3][8][256];
};

// The attribute rows of image row y: attribute_size rows of `width` values.
void AttributeRow(const AttributeSource& src, int y, Scratch& s, float* out) {
  const PreparedType& t = *src.type;
  const Planes& planes = *src.planes;
  const int w = planes.width;
  const size_t offset = static_cast<size_t>(y) * w;
  const int na = t.attribute_size;
  if (src.unit_dim > 0) {
    // weight * exp(-gamma |u - b_c|^2) = weight * exp(2 gamma (u . b_c - 1)) for unit u, b_c.
    const float two_gamma = 2.0f * t.attribute_gamma;
    const ConstArrayMapf weight(src.weight + offset, w);
    const ConstArrayMapf ux(src.units[0] + offset, w), uy(src.units[1] + offset, w);
    for (int c = 0; c < na; ++c) {
      const float* b = t.basis + c * src.unit_dim;
      ArrayMapf row(out + static_cast<size_t>(c) * w, w);
      if (src.unit_dim == 2) {
        row = ((ux * (two_gamma * b[0]) + uy * (two_gamma * b[1])) - two_gamma).exp() * weight;
      } else {
        const ConstArrayMapf uz(src.units[2] + offset, w);
        row = ((ux * (two_gamma * b[0]) + uy * (two_gamma * b[1]) + uz * (two_gamma * b[2])) -
               two_gamma)
                  .exp() *
              weight;
      }
    }
  } else if (t.type == KdesType::kColour) {
    // exp(-gamma |rgb - b|^2) is a product over the channels: a row per channel and level by
    // table, then the products.
    const int levels = src.levels;
    float* channel = s.channel_rows.Get(static_cast<size_t>(3) * levels * w);
    const uint8_t* rgb = planes.rgb + y * planes.rgb_step;
    for (int ch = 0; ch < 3; ++ch) {
      for (int l = 0; l < levels; ++l) {
        const float* lut = src.colour_table[ch][l];
        float* row = channel + static_cast<size_t>(ch * levels + l) * w;
        for (int x = 0; x < w; ++x) row[x] = lut[rgb[3 * x + ch]];
      }
    }
    ArrayMapf rg(s.colour_pair.Get(w), w);
    for (int r = 0; r < levels; ++r) {
      for (int g = 0; g < levels; ++g) {
        rg = ConstArrayMapf(channel + static_cast<size_t>(r) * w, w) *
             ConstArrayMapf(channel + static_cast<size_t>(levels + g) * w, w);
        for (int b = 0; b < levels; ++b) {
          ArrayMapf(out + static_cast<size_t>((r * levels + g) * levels + b) * w, w) =
              rg * ConstArrayMapf(channel + static_cast<size_t>(2 * levels + b) * w, w);
        }
      }
    }
  } else if (t.type == KdesType::kLbp) {
    const uint8_t* pattern = planes.lbp_pattern + offset;
    const float* weight = planes.lbp_weight + offset;
    for (int c = 0; c < na; ++c) {
      float* row = out + static_cast<size_t>(c) * w;
      for (int x = 0; x < w; ++x) row[x] = weight[x] * t.table[pattern[x] * na + c];
    }
  }
}

// dst (cols x rows) = src (rows x cols)^T, both row-major, in 8x8 tiles (a plain strided copy
// misses the cache on every read once a row is a few hundred floats long).
void TransposeTiled(const float* src, int rows, int cols, float* dst) {
  constexpr int kTile = 8;
  for (int r0 = 0; r0 < rows; r0 += kTile) {
    const int r1 = std::min(r0 + kTile, rows);
    for (int c0 = 0; c0 < cols; c0 += kTile) {
      const int c1 = std::min(c0 + kTile, cols);
      for (int c = c0; c < c1; ++c) {
        for (int r = r0; r < r1; ++r) {
          dst[static_cast<size_t>(c) * rows + r] = src[static_cast<size_t>(r) * cols + c];
        }
      }
    }
  }
}

// F[patch] (finite_dims) = sum over the patch of g[py][dy] g[px][dx] A_c(pixel) (see above).
void PoolAttributeRows(const AttributeSource& src, const KdesPatchGrid& grid, Scratch& s,
                       float* finite) {
  const PreparedType& t = *src.type;
  const int w = src.planes->width;
  const int na = t.attribute_size;
  const int ps = t.position_side;
  const int p = grid.side;
  const size_t block = static_cast<size_t>(na) * w;  // one image row's attribute rows
  const float* g = t.position_1d.data();
  // The attribute rows of the last p image rows, image row y in slot y % p.
  float* ring = s.attribute_rows.Get(static_cast<size_t>(p) * block);
  float* vertical = s.vertical.Get(static_cast<size_t>(ps) * block);
  float* transposed = s.transposed.Get(static_cast<size_t>(ps) * block);
  float* horizontal = s.horizontal.Get(static_cast<size_t>(grid.cols) * na);
  using StridedMap = Eigen::Map<MatrixRf, 0, Eigen::OuterStride<>>;
  using ConstStridedMap = Eigen::Map<const MatrixRf, 0, Eigen::OuterStride<>>;
  // Vertical sums in pieces of kPiece values, so that the ps partial sums stay in L1 while the
  // p input rows stream past once.
  constexpr size_t kPiece = 1024;
  int next_row = grid.origin_y;  // the first image row not yet in the ring
  for (int j = 0; j < grid.rows; ++j) {
    const int y0 = grid.origin_y + j * grid.stride;
    for (; next_row < y0 + p; ++next_row) {
      AttributeRow(src, next_row, s, ring + static_cast<size_t>(next_row % p) * block);
    }
    for (size_t start = 0; start < block; start += kPiece) {
      const Eigen::Index len = static_cast<Eigen::Index>(std::min(kPiece, block - start));
      for (int dy = 0; dy < p; ++dy) {
        const ConstMapVf in(ring + static_cast<size_t>((y0 + dy) % p) * block + start, len);
        for (int py = 0; py < ps; ++py) {
          MapVf v(vertical + py * block + start, len);
          if (dy == 0) {
            v = g[py * p] * in;
          } else {
            v += g[py * p + dy] * in;
          }
        }
      }
    }
    // na x w -> w x na, then the horizontal pass for all the row's patches at once: position
    // (py, px) of every patch (rows of F, finite_dims apart) is the sum over dx of g[px][dx]
    // times the transposed row at x0 + dx (stride * na apart), summed in a contiguous cols x na
    // buffer (L1-sized) and written into F once.
    for (int py = 0; py < ps; ++py) {
      TransposeTiled(vertical + py * block, na, w, transposed + py * block);
    }
    float* out_first = finite + static_cast<size_t>(j) * grid.cols * t.finite_dims;
    MapRf sum(horizontal, grid.cols, na);
    for (int py = 0; py < ps; ++py) {
      for (int px = 0; px < ps; ++px) {
        const float* gx = g + px * p;
        for (int dx = 0; dx < p; ++dx) {
          const ConstStridedMap in(
              transposed + py * block + static_cast<size_t>(grid.origin_x + dx) * na, grid.cols, na,
              Eigen::OuterStride<>(static_cast<Eigen::Index>(grid.stride) * na));
          if (dx == 0) {
            sum = gx[0] * in;
          } else {
            sum += gx[dx] * in;
          }
        }
        StridedMap(out_first + static_cast<size_t>(py * ps + px) * na, grid.cols, na,
                   Eigen::OuterStride<>(t.finite_dims)) = sum;
      }
    }
  }
}

// Per patch 1 / max(sqrt(sum of weight^2 over the patch), floor), into s.norms.
const float* PatchWeightScales(const float* weight, int width, const KdesPatchGrid& grid,
                               float floor, Scratch& s) {
  float* scales = s.norms.Get(grid.size());
  float* column = s.column_sums.Get(width);
  const int p = grid.side;
  MapVf columns(column, width);
  for (int j = 0; j < grid.rows; ++j) {
    const int y0 = grid.origin_y + j * grid.stride;
    columns.setZero();
    for (int dy = 0; dy < p; ++dy) {
      columns += ConstMapVf(weight + static_cast<size_t>(y0 + dy) * width, width).cwiseAbs2();
    }
    for (int i = 0; i < grid.cols; ++i) {
      const int x0 = grid.origin_x + i * grid.stride;
      float sum = 0.0f;
      for (int dx = 0; dx < p; ++dx) sum += column[x0 + dx];
      scales[j * grid.cols + i] = 1.0f / std::max(std::sqrt(sum), floor);
    }
  }
  return scales;
}

void ScaleRows(const float* scales, int rows, int cols, float* values) {
  MapRf m(values, rows, cols);
  m = ConstMapVf(scales, rows).asDiagonal() * m;
}

// The depth-shape maps, in chunks of patches: A ((chunk * na) x p^2, row (k, c) the kernel of
// patch k's pixels against basis point c, one vectorised expression over the pixels), then
// A * Kp^T (Kp the ps^2 x p^2 2-D position kernel / p^2), rearranged into F's layout.
void DepthShapeMaps(const Planes& planes, const KdesPatchGrid& grid, const PreparedType& t,
                    double fx, Scratch& s, float* finite) {
  const int p = grid.side;
  const int pp = p * p;
  const int ps = t.position_side;
  const int ps2 = ps * ps;
  const int na = t.attribute_size;
  constexpr int kChunk = 128;
  const float* g = t.position_1d.data();
  const float inv_pixels = 1.0f / static_cast<float>(pp);
  MapRf kp(s.position_2d.Get(static_cast<size_t>(ps2) * pp), ps2, pp);
  for (int jy = 0; jy < ps; ++jy) {
    for (int jx = 0; jx < ps; ++jx) {
      for (int dy = 0; dy < p; ++dy) {
        for (int dx = 0; dx < p; ++dx) {
          kp(jy * ps + jx, dy * p + dx) = g[jy * p + dy] * g[jx * p + dx] * inv_pixels;
        }
      }
    }
  }
  const int w = planes.width;
  float* chunk = s.chunk.Get(static_cast<size_t>(kChunk) * na * pp);
  float* chunk_out = s.chunk_out.Get(static_cast<size_t>(kChunk) * na * ps2);
  float* delta = s.patch_delta.Get(pp);
  uint8_t* missing = s.chunk_missing.Get(static_cast<size_t>(kChunk) * pp);
  const float minus_gamma = -t.attribute_gamma;
  // Central pixels: the 2x2 around the centre for even p, the centre for odd p.
  const int c0 = (p - 1) / 2;
  const int c1 = p / 2;
  const ConstArrayMapf delta_row(delta, pp);
  for (int first = 0; first < grid.size(); first += kChunk) {
    const int count = std::min(kChunk, grid.size() - first);
    bool any_missing = false;
    for (int k = 0; k < count; ++k) {
      const int index = first + k;
      const int x0 = grid.origin_x + (index % grid.cols) * grid.stride;
      const int y0 = grid.origin_y + (index / grid.cols) * grid.stride;
      float zc_sum = 0.0f;
      int zc_count = 0;
      for (int dy = c0; dy <= c1; ++dy) {
        for (int dx = c0; dx <= c1; ++dx) {
          const size_t i = static_cast<size_t>(y0 + dy) * w + x0 + dx;
          if (planes.depth_valid[i]) {
            zc_sum += planes.depth[i];
            ++zc_count;
          }
        }
      }
      // A centre without depth: every pixel counts as missing (the patch's map is 0).
      const float zc = zc_count > 0 ? zc_sum / static_cast<float>(zc_count) : 0.0f;
      const float inv_width =
          zc_count > 0 ? static_cast<float>(fx) / (zc * static_cast<float>(p)) : 0.0f;
      uint8_t* patch_missing = missing + static_cast<size_t>(k) * pp;
      for (int dy = 0; dy < p; ++dy) {
        const size_t row = static_cast<size_t>(y0 + dy) * w + x0;
        for (int dx = 0; dx < p; ++dx) {
          const bool valid = zc_count > 0 && planes.depth_valid[row + dx];
          patch_missing[dy * p + dx] = valid ? 0 : 1;
          any_missing |= !valid;
          delta[dy * p + dx] =
              valid ? std::clamp((planes.depth[row + dx] - zc) * inv_width, -1.0f, 1.0f) : 0.0f;
        }
      }
      for (int c = 0; c < na; ++c) {
        ArrayMapf(chunk + static_cast<size_t>(k * na + c) * pp, pp) =
            (delta_row - t.basis[c]).square() * minus_gamma;
      }
    }
    ArrayMapf all(chunk, static_cast<Eigen::Index>(count) * na * pp);
    all = all.exp();
    if (any_missing) {
      for (int k = 0; k < count; ++k) {
        for (int d = 0; d < pp; ++d) {
          if (!missing[static_cast<size_t>(k) * pp + d]) continue;
          for (int c = 0; c < na; ++c) chunk[static_cast<size_t>(k * na + c) * pp + d] = 0.0f;
        }
      }
    }
    MapRf out(chunk_out, count * na, ps2);
    out.noalias() = ConstMapRf(chunk, count * na, pp) * kp.transpose();
    for (int k = 0; k < count; ++k) {
      float* f = finite + static_cast<size_t>(first + k) * t.finite_dims;
      const float* o = chunk_out + static_cast<size_t>(k) * na * ps2;
      for (int c = 0; c < na; ++c) {
        for (int j = 0; j < ps2; ++j) f[j * na + c] = o[c * ps2 + j];
      }
    }
  }
}

// The finite maps of all patches of one type, grid.size() x finite_dims, into `finite`.
void FiniteMaps(const PreparedType& t, const Planes& planes, const KdesFrame& frame,
                const KdesPatchGrid& grid, Scratch& s, float* finite) {
  if (t.type == KdesType::kDepthShape) {
    DepthShapeMaps(planes, grid, t, frame.camera.fx, s, finite);
    return;
  }
  const int w = planes.width;
  const size_t n = static_cast<size_t>(w) * planes.height;
  const Eigen::Index en = static_cast<Eigen::Index>(n);
  const float inv_pixels = 1.0f / static_cast<float>(grid.side * grid.side);
  AttributeSource src;
  src.type = &t;
  src.planes = &planes;
  const float* floor_weight = nullptr;  // the weight whose patch norm is floored
  switch (t.type) {
    case KdesType::kGradient:
    case KdesType::kDepthGradient: {
      const bool grey = t.type == KdesType::kGradient;
      const ConstArrayMapf gx(grey ? planes.gx : planes.dgx, en);
      const ConstArrayMapf gy(grey ? planes.gy : planes.dgy, en);
      ArrayMapf weight(s.weight.Get(n), en);
      float* unit = s.unit.Get(2 * n);
      ArrayMapf ux(unit, en), uy(unit + n, en);
      weight = (gx.square() + gy.square()).sqrt();
      // Dividing by max(m, tiny) keeps m = 0 finite: u = 0 there, and the weight is 0 anyway.
      ux = gx / weight.max(1e-30f);
      uy = gy / weight.max(1e-30f);
      src.weight = weight.data();
      src.units[0] = unit;
      src.units[1] = unit + n;
      src.unit_dim = 2;
      floor_weight = weight.data();
      break;
    }
    case KdesType::kColour: {
      src.levels = static_cast<int>(std::lround(std::cbrt(static_cast<double>(t.attribute_size))));
      for (int ch = 0; ch < 3; ++ch) {
        for (int l = 0; l < src.levels; ++l) {
          const float level = static_cast<float>(l) / static_cast<float>(src.levels - 1);
          for (int v = 0; v < 256; ++v) {
            const float d = static_cast<float>(v) / 255.0f - level;
            src.colour_table[ch][l][v] =
                std::exp(-t.attribute_gamma * d * d) * (ch == 0 ? inv_pixels : 1.0f);
          }
        }
      }
      break;
    }
    case KdesType::kLbp:
      floor_weight = planes.lbp_weight;
      break;
    case KdesType::kNormal: {
      float* weight = s.weight.Get(n);
      for (size_t i = 0; i < n; ++i) weight[i] = planes.normal_valid[i] ? inv_pixels : 0.0f;
      src.weight = weight;
      src.units[0] = planes.normals;
      src.units[1] = planes.normals + n;
      src.units[2] = planes.normals + 2 * n;
      src.unit_dim = 3;
      break;
    }
    case KdesType::kDepthShape:
      break;
  }
  PoolAttributeRows(src, grid, s, finite);
  if (floor_weight != nullptr) {
    const float* scales = PatchWeightScales(floor_weight, w, grid, t.weight_floor, s);
    ScaleRows(scales, grid.size(), t.finite_dims, finite);
  }
}

// y = F projection^T - offset (patches x D), then phi = sqrt(2 / R) cos(y Omega^T + b).
void ProjectMaps(const PreparedType& t, const float* finite, int patches, Scratch& s,
                 float** projected_out, float** features_out) {
  float* projected = s.projected.Get(static_cast<size_t>(patches) * t.projected_dims);
  float* features = s.features.Get(static_cast<size_t>(patches) * t.rff_dims);
  const ConstMapRf f(finite, patches, t.finite_dims);
  const ConstMapRf proj(t.projection, t.projected_dims, t.finite_dims);
  MapRf y(projected, patches, t.projected_dims);
  y.noalias() = f * proj.transpose();
  y.rowwise() -= ConstMapRowf(t.offset, t.projected_dims);
  const ConstMapRf omega(t.rff_weights, t.rff_dims, t.projected_dims);
  MapRf z(features, patches, t.rff_dims);
  z.noalias() = y * omega.transpose();
  z.rowwise() += ConstMapRowf(t.rff_phases, t.rff_dims);
  const float scale = std::sqrt(2.0f / static_cast<float>(t.rff_dims));
  z.array() = z.array().cos() * scale;
  *projected_out = projected;
  *features_out = features;
}

// ---------------------------------------------------------------------------------------------
// Learning helpers.

// The model's fixed part of one type: bases, gammas, sizes (no table, projection or rff).
holiscene::KdesTypeModel BasisTypeModel(KdesType type, const KdesTypeOptions& o) {
  holiscene::KdesTypeModel m;
  m.set_type(ProtoType(type));
  m.set_position_side(o.position_side);
  m.set_position_gamma(o.position_gamma);
  const int columns = AttributeColumns(type, o.attribute_size);
  m.set_attribute_size(columns);
  m.set_attribute_dim(AttributeDim(type));
  for (const float v : AttributeBasis(type, o.attribute_size)) m.add_attribute_basis(v);
  m.set_attribute_gamma(o.attribute_gamma);
  m.set_weight_floor(UsesWeightFloor(type) ? o.weight_floor : 0.0);
  m.set_finite_dims(o.position_side * o.position_side * columns);
  return m;
}

// LBP's table: the kernel PCA of exp(-gamma * hamming) under the pattern distribution
// `frequency` (weights^2, any scale; uniform when all zero).
void LbpTable(const std::vector<double>& frequency, double gamma, int columns,
              holiscene::KdesTypeModel* m) {
  Eigen::MatrixXd gram(kLbpPatterns, kLbpPatterns);
  for (int i = 0; i < kLbpPatterns; ++i) {
    for (int j = 0; j < kLbpPatterns; ++j) {
      gram(i, j) = std::exp(-gamma * __builtin_popcount(static_cast<unsigned>(i ^ j)));
    }
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(gram);
  const Eigen::VectorXd root_values = solver.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  const Eigen::MatrixXd root =
      solver.eigenvectors() * root_values.asDiagonal() * solver.eigenvectors().transpose();
  const double total = std::accumulate(frequency.begin(), frequency.end(), 0.0);
  Eigen::VectorXd p(kLbpPatterns);
  for (int b = 0; b < kLbpPatterns; ++b) {
    p[b] = total > 0.0 ? frequency[b] / total : 1.0 / kLbpPatterns;
  }
  const Eigen::MatrixXd moment = root * p.asDiagonal() * root;
  const Eigen::MatrixXd axes = TopEigenvectors(moment, columns, nullptr);
  const Eigen::MatrixXd table = root * axes;  // 256 x columns: pattern b's map is row b
  m->clear_attribute_table();
  for (int b = 0; b < kLbpPatterns; ++b) {
    for (int c = 0; c < columns; ++c) m->add_attribute_table(static_cast<float>(table(b, c)));
  }
}

// The whitening (K_p^-1/2 (x) K_a^-1/2) of one type's finite map, L x L.
Eigen::MatrixXd Whitening(const PreparedType& t, const holiscene::KdesTypeModel& m, double floor) {
  const int ps = t.position_side;
  std::vector<float> positions;
  for (int jy = 0; jy < ps; ++jy) {
    for (int jx = 0; jx < ps; ++jx) {
      positions.push_back(static_cast<float>((jx + 0.5) / ps));
      positions.push_back(static_cast<float>((jy + 0.5) / ps));
    }
  }
  const Eigen::MatrixXd wp = InverseSqrt(GaussianGram(positions, 2, m.position_gamma()), floor);
  Eigen::MatrixXd wa;
  if (t.type == KdesType::kLbp) {
    wa = Eigen::MatrixXd::Identity(t.attribute_size, t.attribute_size);
  } else {
    const std::vector<float> basis(t.basis, t.basis + t.attribute_size * t.attribute_dim);
    wa = InverseSqrt(GaussianGram(basis, t.attribute_dim, m.attribute_gamma()), floor);
  }
  const int na = t.attribute_size;
  Eigen::MatrixXd w(t.finite_dims, t.finite_dims);
  for (int j = 0; j < ps * ps; ++j) {
    for (int k = 0; k < ps * ps; ++k) w.block(j * na, k * na, na, na) = wp(j, k) * wa;
  }
  return w;
}

struct TypeAccumulator {
  Eigen::VectorXd sum;
  Eigen::MatrixXd moment;  // sum of F F^T
  int64_t rows = 0;
  std::vector<float> gamma_rows;  // raw finite maps kept for the median heuristic
};

}  // namespace

// ---------------------------------------------------------------------------------------------
// Public functions.

std::string_view KdesTypeName(KdesType type) {
  switch (type) {
    case KdesType::kGradient:
      return "gradient";
    case KdesType::kColour:
      return "colour";
    case KdesType::kLbp:
      return "lbp";
    case KdesType::kDepthGradient:
      return "depth_gradient";
    case KdesType::kNormal:
      return "normal";
    case KdesType::kDepthShape:
      return "depth_shape";
  }
  return "unknown";
}

const KdesTypeOptions& KdesOptions::ForType(KdesType type) const {
  switch (type) {
    case KdesType::kGradient:
      return gradient;
    case KdesType::kColour:
      return colour;
    case KdesType::kLbp:
      return lbp;
    case KdesType::kDepthGradient:
      return depth_gradient;
    case KdesType::kNormal:
      return normal;
    case KdesType::kDepthShape:
      return depth_shape;
  }
  return gradient;
}

KdesTypeOptions& KdesOptions::ForType(KdesType type) {
  return const_cast<KdesTypeOptions&>(static_cast<const KdesOptions*>(this)->ForType(type));
}

Status KdesOptions::Check() const {
  if (patch_side < 2 || patch_side > 64) {
    return Status::InvalidArgument("patch_side: " + Int(patch_side) + " is not in [2, 64]");
  }
  if (stride < 1 || stride > patch_side) {
    return Status::InvalidArgument("stride: " + Int(stride) +
                                   " is not in [1, patch_side = " + Int(patch_side) + "]");
  }
  bool any = false;
  for (const KdesType type : kAllKdesTypes) {
    const KdesTypeOptions& o = ForType(type);
    if (!o.enabled) continue;
    any = true;
    HS_RETURN_IF_ERROR(CheckTypeOptions(type, o).WithContext(std::string(KdesTypeName(type))));
  }
  if (!any) return Status::InvalidArgument("enabled: no descriptor type is enabled");
  if (training_patches_per_frame < 1 || training_patches_per_frame > 1000000) {
    return Status::InvalidArgument("training_patches_per_frame: " +
                                   Int(training_patches_per_frame) + " is not in [1, 1000000]");
  }
  if (gamma_pairs < 1 || gamma_pairs > 1000000) {
    return Status::InvalidArgument("gamma_pairs: " + Int(gamma_pairs) + " is not in [1, 1000000]");
  }
  if (!(std::isfinite(basis_whitening_floor) && basis_whitening_floor > 0.0 &&
        basis_whitening_floor <= 1.0)) {
    return Status::InvalidArgument("basis_whitening_floor: " + Num(basis_whitening_floor) +
                                   " is not in (0, 1]");
  }
  return Status::OK();
}

KdesPatchGrid MakeKdesPatchGrid(int width, int height, int side, int stride) {
  KdesPatchGrid grid;
  grid.side = side;
  grid.stride = stride;
  if (side < 1 || stride < 1 || width < side || height < side) return grid;
  grid.cols = (width - side) / stride + 1;
  grid.rows = (height - side) / stride + 1;
  grid.origin_x = (width - side - (grid.cols - 1) * stride) / 2;
  grid.origin_y = (height - side - (grid.rows - 1) * stride) / 2;
  return grid;
}

Status ValidateKdesModel(const holiscene::KernelDescriptorModel& model) {
  std::vector<PreparedType> types;
  return PrepareModel(model, true, &types).WithContext("model");
}

StatusOr<holiscene::KernelDescriptorModel> LearnKdesModel(std::span<const KdesFrame> frames,
                                                          const KdesOptions& options,
                                                          uint64_t seed) {
  HS_RETURN_IF_ERROR(options.Check().WithContext("options"));
  if (frames.empty()) return Status::InvalidArgument("frames: empty");
  for (size_t f = 0; f < frames.size(); ++f) {
    HS_RETURN_IF_ERROR(
        CheckFrame(frames[f], options.patch_side).WithContext("frames[" + Int(f) + "]"));
  }
  holiscene::KernelDescriptorModel model;
  model.set_version(kModelVersion);
  model.set_patch_side(options.patch_side);
  model.set_stride(options.stride);
  model.set_seed(seed);
  model.set_training_frames(static_cast<int>(frames.size()));
  for (const KdesType type : kAllKdesTypes) {
    if (options.ForType(type).enabled) {
      *model.add_types() = BasisTypeModel(type, options.ForType(type));
    }
  }
  Scratch& s = ThreadScratch();

  // LBP's table first: the finite maps need it.
  for (holiscene::KdesTypeModel& m : *model.mutable_types()) {
    if (m.type() != holiscene::KdesTypeModel::LBP) continue;
    std::vector<double> frequency(kLbpPatterns, 0.0);
    Needs needs;
    needs.lbp = true;
    for (const KdesFrame& frame : frames) {
      Planes planes;
      ComputePlanes(frame, needs, s, &planes);
      const size_t n = static_cast<size_t>(planes.width) * planes.height;
      for (size_t i = 0; i < n; ++i) {
        frequency[planes.lbp_pattern[i]] +=
            static_cast<double>(planes.lbp_weight[i]) * planes.lbp_weight[i];
      }
    }
    LbpTable(frequency, m.attribute_gamma(), m.attribute_size(), &m);
  }

  std::vector<PreparedType> types;
  HS_RETURN_IF_ERROR(PrepareModel(model, false, &types).WithContext("model"));
  const Needs needs = NeedsOf(types, false);
  std::vector<TypeAccumulator> accumulators(types.size());
  for (size_t k = 0; k < types.size(); ++k) {
    accumulators[k].sum = Eigen::VectorXd::Zero(types[k].finite_dims);
    accumulators[k].moment = Eigen::MatrixXd::Zero(types[k].finite_dims, types[k].finite_dims);
  }
  const int gamma_rows_per_frame = static_cast<int>(
      (2 * static_cast<int64_t>(options.gamma_pairs) + frames.size() - 1) / frames.size());
  std::vector<int> order;
  MatrixRf sample;
  for (size_t f = 0; f < frames.size(); ++f) {
    const KdesFrame& frame = frames[f];
    Planes planes;
    ComputePlanes(frame, needs, s, &planes);
    const KdesPatchGrid grid =
        MakeKdesPatchGrid(planes.width, planes.height, options.patch_side, options.stride);
    const int patches = grid.size();
    for (size_t k = 0; k < types.size(); ++k) {
      const PreparedType& t = types[k];
      float* finite = s.finite.Get(static_cast<size_t>(patches) * t.finite_dims);
      FiniteMaps(t, planes, frame, grid, s, finite);
      // A partial Fisher-Yates shuffle drawn from this frame's and type's own generator.
      Rng rng = FrameRng(seed, "kdes-patches",
                         Int(static_cast<int64_t>(f)) + "/" + std::string(KdesTypeName(t.type)));
      const int take = std::min(patches, options.training_patches_per_frame);
      order.resize(patches);
      std::iota(order.begin(), order.end(), 0);
      for (int i = 0; i < take; ++i) {
        const int j = i + static_cast<int>(rng.UniformInt(static_cast<uint64_t>(patches - i)));
        std::swap(order[i], order[j]);
      }
      sample.resize(take, t.finite_dims);
      for (int i = 0; i < take; ++i) {
        sample.row(i) =
            ConstMapRowf(finite + static_cast<size_t>(order[i]) * t.finite_dims, t.finite_dims);
      }
      TypeAccumulator& acc = accumulators[k];
      acc.sum += sample.colwise().sum().transpose().cast<double>();
      const Eigen::MatrixXf moment = sample.transpose() * sample;
      acc.moment += moment.cast<double>();
      acc.rows += take;
      const int keep = std::min(take, gamma_rows_per_frame);
      acc.gamma_rows.insert(acc.gamma_rows.end(), sample.data(),
                            sample.data() + static_cast<size_t>(keep) * t.finite_dims);
    }
  }

  for (size_t k = 0; k < types.size(); ++k) {
    const PreparedType& t = types[k];
    const KdesTypeOptions& o = options.ForType(t.type);
    holiscene::KdesTypeModel& m = *model.mutable_types(static_cast<int>(k));
    TypeAccumulator& acc = accumulators[k];
    const double rows = static_cast<double>(acc.rows);
    const Eigen::VectorXd mean = acc.sum / rows;
    const Eigen::MatrixXd covariance = acc.moment / rows - mean * mean.transpose();
    const Eigen::MatrixXd whitening = Whitening(t, m, options.basis_whitening_floor);
    const Eigen::MatrixXd white_covariance = whitening * covariance * whitening;
    const Eigen::VectorXd white_mean = whitening * mean;
    Eigen::VectorXd values;
    const int d = o.projected_dims;
    const Eigen::MatrixXd axes = TopEigenvectors(white_covariance, d, &values);
    const double total = white_covariance.trace();
    m.set_explained_variance(total > 0.0 ? std::clamp(values.cwiseMax(0.0).sum() / total, 0.0, 1.0)
                                         : 1.0);
    const Eigen::MatrixXd projection = axes.transpose() * whitening;  // D x L
    const Eigen::VectorXd offset = axes.transpose() * white_mean;
    m.set_projected_dims(d);
    m.clear_projection();
    for (int i = 0; i < d; ++i) {
      for (int j = 0; j < t.finite_dims; ++j) {
        m.add_projection(static_cast<float>(projection(i, j)));
      }
    }
    m.clear_projection_offset();
    for (int i = 0; i < d; ++i) m.add_projection_offset(static_cast<float>(offset[i]));
    m.set_training_patches(static_cast<int>(acc.rows));

    // gamma: the median squared distance of random pairs of projected training descriptors.
    const int stored = static_cast<int>(acc.gamma_rows.size() / t.finite_dims);
    const ConstMapRf raw(acc.gamma_rows.data(), stored, t.finite_dims);
    const ConstMapRf proj(m.projection().data(), d, t.finite_dims);
    MatrixRf y = raw * proj.transpose();
    y.rowwise() -= ConstMapRowf(m.projection_offset().data(), d);
    Rng gamma_rng = FrameRng(seed, "kdes-gamma", KdesTypeName(t.type));
    std::vector<double> distances;
    if (stored >= 2) {
      for (int i = 0; i < options.gamma_pairs; ++i) {
        const int a = static_cast<int>(gamma_rng.UniformInt(stored));
        int b = static_cast<int>(gamma_rng.UniformInt(stored - 1));
        if (b >= a) ++b;
        distances.push_back((y.row(a) - y.row(b)).cast<double>().squaredNorm());
      }
    }
    double median = 0.0;
    if (!distances.empty()) {
      const auto mid = distances.begin() + distances.size() / 2;
      std::nth_element(distances.begin(), mid, distances.end());
      median = *mid;
    }
    // All descriptors alike (a degenerate training set): gamma in units of the descriptors.
    const double gamma = o.rff_gamma_scale / (median > 1e-12 ? median : 1.0);
    m.set_rff_dims(o.rff_dims);
    m.set_rff_gamma(gamma);
    Rng rff_rng = FrameRng(seed, "kdes-rff", KdesTypeName(t.type));
    const double sigma = std::sqrt(2.0 * gamma);
    m.clear_rff_weights();
    for (int i = 0; i < o.rff_dims * d; ++i) {
      m.add_rff_weights(static_cast<float>(rff_rng.Normal(0.0, sigma)));
    }
    m.clear_rff_phases();
    for (int i = 0; i < o.rff_dims; ++i) {
      m.add_rff_phases(static_cast<float>(rff_rng.Uniform(0.0, 2.0 * kPi)));
    }
  }
  HS_RETURN_IF_ERROR(ValidateKdesModel(model));
  return model;
}

StatusOr<DenseKernelDescriptors> ComputeDenseKernelDescriptors(
    const holiscene::KernelDescriptorModel& model, KdesType type, const KdesFrame& frame,
    KdesStage stage) {
  std::vector<PreparedType> types;
  HS_RETURN_IF_ERROR(PrepareModel(model, true, &types).WithContext("model"));
  const PreparedType* t = nullptr;
  for (const PreparedType& candidate : types) {
    if (candidate.type == type) t = &candidate;
  }
  if (t == nullptr) {
    return Status::InvalidArgument("type: the model has no " + std::string(KdesTypeName(type)) +
                                   " descriptor");
  }
  HS_RETURN_IF_ERROR(CheckFrame(frame, model.patch_side()));
  Scratch& s = ThreadScratch();
  Planes planes;
  ComputePlanes(frame, NeedsOf({*t}, false), s, &planes);
  DenseKernelDescriptors out;
  out.grid = MakeKdesPatchGrid(planes.width, planes.height, model.patch_side(), model.stride());
  const int patches = out.grid.size();
  float* finite = s.finite.Get(static_cast<size_t>(patches) * t->finite_dims);
  FiniteMaps(*t, planes, frame, out.grid, s, finite);
  const float* values = finite;
  out.dims = t->finite_dims;
  if (stage != KdesStage::kFiniteMap) {
    float* projected = nullptr;
    float* features = nullptr;
    ProjectMaps(*t, finite, patches, s, &projected, &features);
    values = stage == KdesStage::kProjected ? projected : features;
    out.dims = stage == KdesStage::kProjected ? t->projected_dims : t->rff_dims;
  }
  out.values.assign(values, values + static_cast<size_t>(patches) * out.dims);
  return out;
}

const std::array<std::string_view, kNumKdesRegionStats>& KdesRegionStatNames() {
  return kRegionStatNames;
}

std::vector<std::string> SuperpixelFeatureNames(const holiscene::KernelDescriptorModel& model) {
  std::vector<std::string> names;
  for (const holiscene::KdesTypeModel& t : model.types()) {
    const std::optional<KdesType> type = FromProtoType(t.type());
    const std::string prefix = type ? std::string(KdesTypeName(*type)) : "unknown";
    for (int i = 0; i < t.rff_dims(); ++i) names.push_back(prefix + "." + Int(i));
  }
  for (const std::string_view stat : kRegionStatNames) {
    names.push_back("region." + std::string(stat));
  }
  return names;
}

StatusOr<SuperpixelFeatures> ComputeSuperpixelFeatures(
    const holiscene::KernelDescriptorModel& model, const KdesFrame& frame, const cv::Mat& labels,
    int count, KdesTimings* timings) {
  Stopwatch clock;
  KdesTimings local;
  std::vector<PreparedType> types;
  HS_RETURN_IF_ERROR(PrepareModel(model, true, &types).WithContext("model"));
  HS_RETURN_IF_ERROR(CheckFrame(frame, model.patch_side()));
  HS_RETURN_IF_ERROR(CheckLabels(labels, count, frame.rgb.size()));
  int kdes_dims = 0;
  for (const PreparedType& t : types) kdes_dims += t.rff_dims;
  const int dims = kdes_dims + kNumKdesRegionStats;
  local.check_ms += clock.Lap();

  Scratch& s = ThreadScratch();
  Planes planes;
  ComputePlanes(frame, NeedsOf(types, true), s, &planes);
  const int w = planes.width;
  const int h = planes.height;
  const KdesPatchGrid grid = MakeKdesPatchGrid(w, h, model.patch_side(), model.stride());
  const int patches = grid.size();
  local.maps_ms += clock.Lap();

  // Region statistics (also the centroids of superpixels without a patch centre).
  enum : int {
    kPixels,
    kSumX,
    kSumY,
    kMinX,
    kMaxX,
    kMinY,
    kMaxY,
    kDepthCount,
    kSumZ,
    kSumZ2,
    kMissing,
    kSumH,
    kMinH,
    kMaxH,
    kNormalCount,
    kSumUp,
    kSumUp2,
    kSums
  };
  double* region = s.region.Get(static_cast<size_t>(count) * kSums);
  for (int c = 0; c < count; ++c) {
    double* r = region + static_cast<size_t>(c) * kSums;
    std::fill(r, r + kSums, 0.0);
    r[kMinX] = r[kMinY] = r[kMinH] = std::numeric_limits<double>::infinity();
    r[kMaxX] = r[kMaxY] = r[kMaxH] = -std::numeric_limits<double>::infinity();
  }
  const Eigen::Vector3d up_row = frame.room_from_camera.row(2).transpose();
  const double fx = frame.camera.fx, fy = frame.camera.fy;
  const double cx = frame.camera.cx, cy = frame.camera.cy;
  std::vector<double> ray_x(w);
  for (int x = 0; x < w; ++x) ray_x[x] = up_row.x() * (x - cx) / fx;
  for (int y = 0; y < h; ++y) {
    const int32_t* label_row = labels.ptr<int32_t>(y);
    const uint8_t* measured_row = frame.measured.empty() ? nullptr : frame.measured.ptr<uint8_t>(y);
    const double ray_y = up_row.y() * (y - cy) / fy + up_row.z();
    for (int x = 0; x < w; ++x) {
      const size_t i = static_cast<size_t>(y) * w + x;
      double* r = region + static_cast<size_t>(label_row[x]) * kSums;
      r[kPixels] += 1.0;
      r[kSumX] += x;
      r[kSumY] += y;
      r[kMinX] = std::min<double>(r[kMinX], x);
      r[kMaxX] = std::max<double>(r[kMaxX], x);
      r[kMinY] = std::min<double>(r[kMinY], y);
      r[kMaxY] = std::max<double>(r[kMaxY], y);
      const bool has_depth = planes.depth_valid[i] != 0;
      const bool measured = measured_row ? measured_row[x] != 0 : has_depth;
      if (!measured) r[kMissing] += 1.0;
      if (has_depth) {
        const double z = planes.depth[i];
        r[kDepthCount] += 1.0;
        r[kSumZ] += z;
        r[kSumZ2] += z * z;
        const double height = z * (ray_x[x] + ray_y) - frame.floor_height;
        r[kSumH] += height;
        r[kMinH] = std::min(r[kMinH], height);
        r[kMaxH] = std::max(r[kMaxH], height);
      }
      if (planes.normal_valid[i]) {
        const double up = planes.normals[2 * static_cast<size_t>(w) * h + i];
        r[kNormalCount] += 1.0;
        r[kSumUp] += up;
        r[kSumUp2] += up * up;
      }
    }
  }
  SuperpixelFeatures out;
  out.count = count;
  out.dims = dims;
  out.values.assign(static_cast<size_t>(count) * dims, 0.0f);
  for (int c = 0; c < count; ++c) {
    const double* r = region + static_cast<size_t>(c) * kSums;
    float* o = out.values.data() + static_cast<size_t>(c) * dims + kdes_dims;
    if (r[kPixels] == 0.0) continue;  // an unused label: all zero
    const double n = r[kPixels];
    o[0] = static_cast<float>(n / (static_cast<double>(w) * h));
    o[1] = static_cast<float>((r[kSumX] / n + 0.5) / w);
    o[2] = static_cast<float>((r[kSumY] / n + 0.5) / h);
    o[3] = static_cast<float>((r[kMinX] + 0.5) / w);
    o[4] = static_cast<float>((r[kMaxX] + 0.5) / w);
    o[5] = static_cast<float>((r[kMinY] + 0.5) / h);
    o[6] = static_cast<float>((r[kMaxY] + 0.5) / h);
    if (r[kDepthCount] > 0.0) {
      const double mean = r[kSumZ] / r[kDepthCount];
      o[7] = static_cast<float>(mean);
      o[8] = static_cast<float>(std::sqrt(std::max(r[kSumZ2] / r[kDepthCount] - mean * mean, 0.0)));
      o[10] = static_cast<float>(r[kSumH] / r[kDepthCount]);
      o[11] = static_cast<float>(r[kMinH]);
      o[12] = static_cast<float>(r[kMaxH]);
    }
    o[9] = static_cast<float>(r[kMissing] / n);
    if (r[kNormalCount] > 0.0) {
      const double mean = r[kSumUp] / r[kNormalCount];
      o[13] = static_cast<float>(mean);
      o[14] =
          static_cast<float>(std::sqrt(std::max(r[kSumUp2] / r[kNormalCount] - mean * mean, 0.0)));
    }
  }

  // Patch centres' superpixels; superpixels without one take the patch nearest their centroid.
  int* patch_label = s.patch_label.Get(patches);
  int* patch_count = s.patch_count.Get(count);
  std::fill(patch_count, patch_count + count, 0);
  for (int k = 0; k < patches; ++k) {
    const cv::Point c = grid.CentrePixel(k);
    patch_label[k] = labels.at<int32_t>(c.y, c.x);
    ++patch_count[patch_label[k]];
  }
  auto nearest_patch = [&](int label) {
    const double* r = region + static_cast<size_t>(label) * kSums;
    const double n = std::max(r[kPixels], 1.0);
    const int col = std::clamp(
        static_cast<int>(std::lround((r[kSumX] / n - grid.origin_x - grid.side / 2) / grid.stride)),
        0, grid.cols - 1);
    const int row = std::clamp(
        static_cast<int>(std::lround((r[kSumY] / n - grid.origin_y - grid.side / 2) / grid.stride)),
        0, grid.rows - 1);
    return row * grid.cols + col;
  };
  local.stats_ms += clock.Lap();

  int column = 0;
  for (size_t k = 0; k < types.size(); ++k) {
    const PreparedType& t = types[k];
    Stopwatch type_clock;
    float* finite = s.finite.Get(static_cast<size_t>(patches) * t.finite_dims);
    FiniteMaps(t, planes, frame, grid, s, finite);
    local.maps_ms += clock.Lap();
    float* projected = nullptr;
    float* features = nullptr;
    ProjectMaps(t, finite, patches, s, &projected, &features);
    local.project_ms += clock.Lap();
    // EMK means, in patch order.
    const int r_dims = t.rff_dims;
    for (int p = 0; p < patches; ++p) {
      float* o = out.values.data() + static_cast<size_t>(patch_label[p]) * dims + column;
      MapVf(o, r_dims) += ConstMapVf(features + static_cast<size_t>(p) * r_dims, r_dims);
    }
    for (int c = 0; c < count; ++c) {
      float* o = out.values.data() + static_cast<size_t>(c) * dims + column;
      if (patch_count[c] > 0) {
        MapVf(o, r_dims) *= 1.0f / static_cast<float>(patch_count[c]);
      } else if (region[static_cast<size_t>(c) * kSums + kPixels] > 0.0) {
        const int p = nearest_patch(c);
        std::memcpy(o, features + static_cast<size_t>(p) * r_dims, sizeof(float) * r_dims);
      }
    }
    column += r_dims;
    local.pool_ms += clock.Lap();
    local.type_ms[TypeIndex(t.type)] += type_clock.Lap();
  }

  if (timings != nullptr) {
    timings->check_ms += local.check_ms;
    timings->maps_ms += local.maps_ms;
    timings->project_ms += local.project_ms;
    timings->pool_ms += local.pool_ms;
    timings->stats_ms += local.stats_ms;
    for (int i = 0; i < kNumKdesTypes; ++i) timings->type_ms[i] += local.type_ms[i];
  }
  return out;
}

}  // namespace hs
