// Cuboid fitting (kReleased normal-density yaw, kMinimalBox yaw search). See cuboid_fit.h.
// Thread-safety: reentrant; every buffer is local to the call.
#include "lib/geometry/cuboid_fit.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <unordered_map>
#include <vector>

namespace hs {

namespace {

constexpr double kQuarterTurn = 0.5 * std::numbers::pi;
constexpr double kDegree = std::numbers::pi / 180.0;

struct Interval {
  double lo = 0.0;
  double hi = 0.0;
};

// Type-7 order statistic `rank + frac` of the first `count` entries of `buffer`, where every
// entry above `rank` is a candidate for rank + 1. Reorders the buffer.
double InterpolatedOrderStat(std::vector<double>& buffer, size_t count, size_t rank,
                             double frac) {
  auto begin = buffer.begin();
  std::nth_element(begin, begin + rank, begin + count);
  const double a = buffer[rank];
  if (!(frac > 0.0) || rank + 1 >= count) return a;
  const double b = *std::min_element(begin + rank + 1, begin + count);
  return a + frac * (b - a);
}

// The [t, 1 - t] quantile interval (linearly interpolated order statistics) of value sets, for
// 0 <= t < 0.5, with scratch buffers reused across calls.
//
// std::nth_element costs ~8 ns per element here, nearly all branch mispredictions, and a plain
// implementation needs two full-array selections per interval. Instead a deterministic stride
// sample brackets each tail with a safety margin, one branch-free pass copies the two tails out,
// and the selections run on the tails alone (~t + margin of the points). The brackets are
// checked by count, so the answer is exactly the full-array one; an unlucky bracket falls back
// to selecting on the whole array.
class TrimmedRangeFinder {
 public:
  Interval Find(std::span<const double> values, double t) {
    const size_t n = values.size();
    if (n == 1) return {values[0], values[0]};
    if (t == 0.0) {
      const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
      return {*lo, *hi};
    }
    const double p_lo = t * static_cast<double>(n - 1);
    const double p_hi = (1.0 - t) * static_cast<double>(n - 1);
    const size_t k_lo = static_cast<size_t>(p_lo);
    const size_t k_hi = std::min(static_cast<size_t>(p_hi), n - 1);
    const double f_lo = p_lo - static_cast<double>(k_lo);
    const double f_hi = p_hi - static_cast<double>(k_hi);

    if (n >= kMinBracketed && Bracket(values, t, k_lo, k_hi)) {
      Interval out;
      out.lo = InterpolatedOrderStat(low_, low_count_, k_lo, f_lo);
      // high_ holds the top high_count_ ranks, so global rank r is local r - (n - high_count_).
      out.hi = InterpolatedOrderStat(high_, high_count_, k_hi - (n - high_count_), f_hi);
      return out;
    }
    low_.assign(values.begin(), values.end());
    Interval out;
    out.lo = InterpolatedOrderStat(low_, n, k_lo, f_lo);
    // Selecting at k_lo left everything above it in [k_lo + 1, n); k_hi >= k_lo.
    if (k_hi == k_lo) {
      out.hi = InterpolatedOrderStat(low_, n, k_hi, f_hi);
    } else {
      std::vector<double>& rest = high_;
      rest.assign(low_.begin() + static_cast<std::ptrdiff_t>(k_lo) + 1, low_.end());
      out.hi = InterpolatedOrderStat(rest, rest.size(), k_hi - k_lo - 1, f_hi);
    }
    return out;
  }

 private:
  // Below this the sample would be a large share of the data and saves nothing.
  static constexpr size_t kMinBracketed = 2048;
  static constexpr size_t kMaxSampleSize = 512;

  // Fills low_ with every value <= a and high_ with every value >= b, where a and b are sample
  // quantiles safely past ranks k_lo + 1 and k_hi. False when a bracket missed its rank or a tail
  // outgrew its buffer.
  bool Bracket(std::span<const double> values, double t, size_t k_lo, size_t k_hi) {
    const size_t n = values.size();
    const size_t s = std::min(n / 8, kMaxSampleSize);
    // Four binomial standard deviations of the sample quantile, plus a couple of ranks.
    const double margin =
        4.0 * std::sqrt(t * (1.0 - t) / static_cast<double>(s)) + 2.0 / static_cast<double>(s);
    const double t_bracket = t + margin;
    if (t_bracket >= 0.3) return false;
    sample_.resize(s);
    for (size_t i = 0; i < s; ++i) sample_[i] = values[(i * n) / s];
    const auto sample_rank_lo = static_cast<size_t>(std::ceil(t_bracket * (s - 1)));
    const auto sample_rank_hi = static_cast<size_t>(std::floor((1.0 - t_bracket) * (s - 1)));
    std::nth_element(sample_.begin(), sample_.begin() + sample_rank_lo, sample_.end());
    const double a = sample_[sample_rank_lo];
    std::nth_element(sample_.begin() + sample_rank_lo, sample_.begin() + sample_rank_hi,
                     sample_.end());
    const double b = sample_[sample_rank_hi];

    // Room for twice the expected tail; the last slot absorbs writes past it, so the copy loop
    // needs no branch, and an overflowing count means a failed bracket.
    const size_t capacity = std::min(n, 2 * static_cast<size_t>(t_bracket * n) + 64);
    low_.resize(capacity + 1);
    high_.resize(capacity + 1);
    size_t nl = 0, nh = 0;
    double* low = low_.data();
    double* high = high_.data();
    for (size_t i = 0; i < n; ++i) {
      const double x = values[i];
      low[std::min(nl, capacity)] = x;
      nl += static_cast<size_t>(x <= a);
      high[std::min(nh, capacity)] = x;
      nh += static_cast<size_t>(x >= b);
    }
    if (nl > capacity || nh > capacity) return false;
    low_count_ = nl;
    high_count_ = nh;
    // low_ must hold ranks 0 .. k_lo + 1 (the +1 for interpolation), high_ ranks k_hi .. n - 1.
    return nl >= std::min(n, k_lo + 2) && nh >= n - k_hi;
  }

  std::vector<double> sample_, low_, high_;
  size_t low_count_ = 0;
  size_t high_count_ = 0;
};

// atan2(y, x) for x, y >= 0 (not both 0), to within 1e-7 radians (Abramowitz & Stegun
// 4.4.49): libm's atan2 is ~15 ns here, and the orientation histogram only needs 0.5-degree bins.
double FirstQuadrantAngle(double x, double y) {
  const bool steep = y > x;
  const double r = std::min(x, y) / std::max(x, y);  // in [0, 1]
  const double r2 = r * r;
  const double atan_r =
      r * (0.9999993329 +
           r2 * (-0.3332985605 +
                 r2 * (0.1994653599 +
                       r2 * (-0.1390853351 +
                             r2 * (0.0964200441 +
                                   r2 * (-0.0559098861 +
                                         r2 * (0.0218612288 + r2 * -0.0040540580)))))));
  return steep ? kQuarterTurn - atan_r : atan_r;
}

double WrapQuarter(double yaw) {
  double wrapped = std::fmod(yaw, kQuarterTurn);
  if (wrapped < 0.0) wrapped += kQuarterTurn;
  if (wrapped >= kQuarterTurn) wrapped = 0.0;
  return wrapped;
}

// Footprint area of the `trim`-trimmed box at each candidate yaw, over a point subset.
class YawSearch {
 public:
  YawSearch(std::span<const Eigen::Vector3d> points, const Eigen::Vector2d& origin,
            int max_points, double trim)
      : trim_(trim) {
    const size_t n = points.size();
    const size_t m =
        (max_points > 0 && n > static_cast<size_t>(max_points)) ? static_cast<size_t>(max_points)
                                                                : n;
    x_.resize(m);
    y_.resize(m);
    for (size_t i = 0; i < m; ++i) {
      // Even stride; i * n fits easily in 64 bits for any point count we could hold.
      const size_t index = (i * n) / m;
      x_[i] = points[index].x() - origin.x();
      y_[i] = points[index].y() - origin.y();
    }
    u_.resize(m);
    v_.resize(m);
  }

  double Area(double yaw) {
    const double c = std::cos(yaw);
    const double s = std::sin(yaw);
    const size_t m = x_.size();
    for (size_t i = 0; i < m; ++i) {
      u_[i] = c * x_[i] + s * y_[i];
      v_[i] = -s * x_[i] + c * y_[i];
    }
    const Interval u = finder_.Find(u_, trim_);
    const Interval v = finder_.Find(v_, trim_);
    return (u.hi - u.lo) * (v.hi - v.lo);
  }

  // Grid over [0, 90) degrees, then the optional finer grid around the winner. The first strict
  // minimum wins, which keeps ties deterministic.
  double BestYaw(double step_deg, bool refine) {
    const double step = step_deg * kDegree;
    const int cells = std::max(1, static_cast<int>(std::ceil(90.0 / step_deg - 1e-9)));
    double best_yaw = 0.0;
    double best_area = Area(0.0);
    for (int i = 1; i < cells; ++i) {
      const double yaw = i * step;
      const double area = Area(yaw);
      if (area < best_area) {
        best_area = area;
        best_yaw = yaw;
      }
    }
    if (refine) {
      const double centre = best_yaw;
      const double fine = step / 10.0;
      for (int j = -10; j <= 10; ++j) {
        if (j == 0) continue;
        const double yaw = centre + j * fine;
        const double area = Area(yaw);
        if (area < best_area) {
          best_area = area;
          best_yaw = yaw;
        }
      }
    }
    return WrapQuarter(best_yaw);
  }

 private:
  double trim_;
  std::vector<double> x_, y_, u_, v_;
  TrimmedRangeFinder finder_;
};

// The kReleased orientation density mode, or a negative value when the normals carry too little
// horizontal weight to decide.
double YawFromNormals(std::span<const Eigen::Vector3d> normals, const CuboidFitOptions& options) {
  const int bins = options.num_yaw_bins;
  const double bin_width = kQuarterTurn / bins;
  const double inv_bin_width = bins / kQuarterTurn;
  std::vector<double> histogram(bins, 0.0);
  double total_weight = 0.0;
  for (const Eigen::Vector3d& n : normals) {
    const double x = n.x();
    const double y = n.y();
    const double horizontal = x * x + y * y;
    const double length = horizontal + n.z() * n.z();
    if (!(horizontal > 0.0) || !std::isfinite(length)) continue;
    const double weight = horizontal / length;
    // Quarter turns map quadrants 2, 3, 4 onto 1: (x, y) -> (|x|, |y|) when x and y share a
    // sign, (|y|, |x|) otherwise. So theta below is atan2(n_y, n_x) modulo 90 degrees, found
    // without branches (random normal signs would defeat the predictor).
    const bool same_sign = x * y >= 0.0;
    const double ax = std::abs(x), ay = std::abs(y);
    const double theta = FirstQuadrantAngle(same_sign ? ax : ay, same_sign ? ay : ax);
    // Linear binning against bin centres at (i + 0.5) * bin_width, wrapping around 90 degrees.
    // position >= -0.5, so truncating position + 1 is the floor (std::floor is a libm call
    // without SSE4.1); theta in [0, pi/2] puts `lower` in [-1, bins - 1].
    const double position = theta * inv_bin_width - 0.5;
    const int lower = static_cast<int>(position + 1.0) - 1;
    const double frac = position - lower;
    const int i0 = lower < 0 ? bins - 1 : std::min(lower, bins - 1);
    const int i1 = i0 + 1 == bins ? 0 : i0 + 1;
    histogram[i0] += weight * (1.0 - frac);
    histogram[i1] += weight * frac;
    total_weight += weight;
  }
  if (normals.empty() ||
      total_weight < options.min_mean_normal_weight * static_cast<double>(normals.size()) ||
      !(total_weight > 0.0)) {
    return -1.0;
  }

  const double sigma_bins = options.kernel_bandwidth_deg * kDegree / bin_width;
  const int radius = std::min(bins / 2, static_cast<int>(std::ceil(4.0 * sigma_bins)));
  std::vector<double> kernel(2 * radius + 1);
  for (int d = -radius; d <= radius; ++d) {
    kernel[d + radius] = std::exp(-0.5 * (d * d) / (sigma_bins * sigma_bins));
  }
  std::vector<double> density(bins, 0.0);
  for (int i = 0; i < bins; ++i) {
    double sum = 0.0;
    for (int d = -radius; d <= radius; ++d) {
      sum += kernel[d + radius] * histogram[((i + d) % bins + bins) % bins];
    }
    density[i] = sum;
  }
  const int best = static_cast<int>(std::max_element(density.begin(), density.end()) -
                                    density.begin());
  const double left = density[(best + bins - 1) % bins];
  const double centre = density[best];
  const double right = density[(best + 1) % bins];
  const double curvature = left - 2.0 * centre + right;
  double offset = 0.0;
  if (curvature < 0.0) offset = std::clamp(0.5 * (left - right) / curvature, -0.5, 0.5);
  return WrapQuarter((best + 0.5 + offset) * bin_width);
}

std::string FieldError(const char* field, double value, const char* want) {
  return "CuboidFitOptions." + std::string(field) + " is " + std::to_string(value) + ", want " +
         want;
}

}  // namespace

Status CuboidFitOptions::Check() const {
  if (method != CuboidFitMethod::kReleased && method != CuboidFitMethod::kMinimalBox) {
    return Status::InvalidArgument("CuboidFitOptions.method is not a CuboidFitMethod");
  }
  if (!(quantile >= 0.0 && quantile < 0.5)) {
    return Status::InvalidArgument(FieldError("quantile", quantile, "[0, 0.5)"));
  }
  if (!(coverage > 0.0 && coverage <= 1.0)) {
    return Status::InvalidArgument(FieldError("coverage", coverage, "(0, 1]"));
  }
  if (!(yaw_step_deg > 0.0 && yaw_step_deg <= 90.0)) {
    return Status::InvalidArgument(FieldError("yaw_step_deg", yaw_step_deg, "(0, 90]"));
  }
  if (max_search_points < 0) {
    return Status::InvalidArgument(FieldError("max_search_points", max_search_points, ">= 0"));
  }
  if (num_yaw_bins < 4) {
    return Status::InvalidArgument(FieldError("num_yaw_bins", num_yaw_bins, ">= 4"));
  }
  if (!(kernel_bandwidth_deg > 0.0 && std::isfinite(kernel_bandwidth_deg))) {
    return Status::InvalidArgument(
        FieldError("kernel_bandwidth_deg", kernel_bandwidth_deg, "a finite value > 0"));
  }
  if (!(min_mean_normal_weight >= 0.0 && min_mean_normal_weight <= 1.0)) {
    return Status::InvalidArgument(
        FieldError("min_mean_normal_weight", min_mean_normal_weight, "[0, 1]"));
  }
  if (!(outlier_cell_m >= 0.0 && std::isfinite(outlier_cell_m))) {
    return Status::InvalidArgument(
        FieldError("outlier_cell_m", outlier_cell_m, "a finite value >= 0"));
  }
  if (!(outlier_min_density >= 0.0 && outlier_min_density <= 1.0)) {
    return Status::InvalidArgument(
        FieldError("outlier_min_density", outlier_min_density, "[0, 1]"));
  }
  if (min_points < 1) {
    return Status::InvalidArgument(FieldError("min_points", min_points, ">= 1"));
  }
  return Status::OK();
}

namespace {

// Which points survive the outlier removal (CuboidFitOptions::outlier_cell_m): 1 = kept.
std::vector<char> DenseMask(std::span<const Eigen::Vector3d> points, double cell,
                            double min_density) {
  const size_t n = points.size();
  auto key_of = [](int64_t x, int64_t y, int64_t z) {
    constexpr int64_t kBias = int64_t{1} << 20, kMask = (int64_t{1} << 21) - 1;
    return (((x + kBias) & kMask) << 42) | (((y + kBias) & kMask) << 21) | ((z + kBias) & kMask);
  };
  std::vector<Eigen::Matrix<int64_t, 3, 1>> cells(n);
  std::unordered_map<int64_t, int> count;
  count.reserve(n / 4 + 16);
  for (size_t i = 0; i < n; ++i) {
    cells[i] = (points[i] / cell).array().floor().cast<int64_t>();
    ++count[key_of(cells[i].x(), cells[i].y(), cells[i].z())];
  }
  // Neighbourhood sums once per occupied cell, not per point.
  std::unordered_map<int64_t, int> around;
  around.reserve(count.size());
  std::vector<int> density(n);
  for (size_t i = 0; i < n; ++i) {
    const auto& c = cells[i];
    const int64_t key = key_of(c.x(), c.y(), c.z());
    auto [it, fresh] = around.try_emplace(key, 0);
    if (fresh) {
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz)
            if (auto f = count.find(key_of(c.x() + dx, c.y() + dy, c.z() + dz)); f != count.end())
              it->second += f->second;
    }
    density[i] = it->second;
  }
  std::vector<int> sorted = density;
  std::nth_element(sorted.begin(), sorted.begin() + n / 2, sorted.end());
  const double threshold = min_density * sorted[n / 2];
  std::vector<char> keep(n);
  for (size_t i = 0; i < n; ++i) keep[i] = density[i] >= threshold;
  return keep;
}

// FitCuboid on validated input; `mean` is the points' mean.
CuboidFitResult FitChecked(std::span<const Eigen::Vector3d> points,
                           std::span<const Eigen::Vector3d> normals, const Eigen::Vector3d& mean,
                           const CuboidFitOptions& options) {
  const size_t n = points.size();
  const bool released = options.method == CuboidFitMethod::kReleased;
  const double trim = released ? options.quantile : 0.5 * (1.0 - options.coverage);

  CuboidFitResult result;
  result.num_points = static_cast<int64_t>(n);
  double yaw = released ? YawFromNormals(normals, options) : -1.0;
  result.yaw_from_normals = yaw >= 0.0;
  if (!result.yaw_from_normals) {
    YawSearch search(points, mean.head<2>(), options.max_search_points, trim);
    yaw = search.BestYaw(options.yaw_step_deg, options.refine_yaw);
  }

  const double c = std::cos(yaw);
  const double s = std::sin(yaw);
  // One coordinate buffer, refilled per axis: at tens of thousands of points the allocations
  // and page faults cost as much as the selections.
  std::vector<double> coordinate(n);
  TrimmedRangeFinder finder;
  for (size_t i = 0; i < n; ++i) {
    const double dx = points[i].x() - mean.x();
    const double dy = points[i].y() - mean.y();
    coordinate[i] = c * dx + s * dy;
  }
  const Interval ru = finder.Find(coordinate, trim);
  for (size_t i = 0; i < n; ++i) {
    const double dx = points[i].x() - mean.x();
    const double dy = points[i].y() - mean.y();
    coordinate[i] = -s * dx + c * dy;
  }
  const Interval rv = finder.Find(coordinate, trim);
  for (size_t i = 0; i < n; ++i) coordinate[i] = points[i].z() - mean.z();
  const Interval rz = finder.Find(coordinate, trim);
  const double mid_u = 0.5 * (ru.lo + ru.hi);
  const double mid_v = 0.5 * (rv.lo + rv.hi);
  const double mid_z = 0.5 * (rz.lo + rz.hi);

  Cuboid& box = result.cuboid;
  box.yaw = yaw;
  box.size = Eigen::Vector3d(ru.hi - ru.lo, rv.hi - rv.lo, rz.hi - rz.lo);
  box.centre = mean + Eigen::Vector3d(c * mid_u - s * mid_v, s * mid_u + c * mid_v, mid_z);

  // Counted against the quantile intervals with the coordinates computed exactly as above, so a
  // point sitting on a quantile is inside rather than lost to rounding through room coordinates.
  size_t inside = 0;
  for (size_t i = 0; i < n; ++i) {
    const double dx = points[i].x() - mean.x();
    const double dy = points[i].y() - mean.y();
    const double pu = c * dx + s * dy;
    const double pv = -s * dx + c * dy;
    const double pz = points[i].z() - mean.z();
    inside += static_cast<size_t>(pu >= ru.lo && pu <= ru.hi && pv >= rv.lo && pv <= rv.hi &&
                                  pz >= rz.lo && pz <= rz.hi);
  }
  result.inside_fraction = static_cast<double>(inside) / static_cast<double>(n);
  return result;
}

}  // namespace

StatusOr<CuboidFitResult> FitCuboid(std::span<const Eigen::Vector3d> points,
                                    std::span<const Eigen::Vector3d> normals,
                                    const CuboidFitOptions& options) {
  HS_RETURN_IF_ERROR(options.Check());
  const size_t n = points.size();
  if (n < static_cast<size_t>(options.min_points)) {
    return Status::InvalidArgument("points: " + std::to_string(n) +
                                   " given, CuboidFitOptions.min_points is " +
                                   std::to_string(options.min_points));
  }
  if (!normals.empty() && normals.size() != n) {
    return Status::InvalidArgument("normals: " + std::to_string(normals.size()) +
                                   " given for " + std::to_string(n) +
                                   " points, want 0 or one per point");
  }
  for (size_t i = 0; i < n; ++i) {
    if (!points[i].allFinite()) {
      return Status::InvalidArgument("points[" + std::to_string(i) + "] is not finite");
    }
  }
  std::vector<Eigen::Vector3d> kept_points, kept_normals;
  std::span<const Eigen::Vector3d> use_points = points, use_normals = normals;
  if (options.outlier_cell_m > 0.0) {
    const std::vector<char> keep =
        DenseMask(points, options.outlier_cell_m, options.outlier_min_density);
    const size_t kept = static_cast<size_t>(std::count(keep.begin(), keep.end(), 1));
    if (kept < n && kept >= static_cast<size_t>(options.min_points)) {
      kept_points.reserve(kept);
      if (!normals.empty()) kept_normals.reserve(kept);
      for (size_t i = 0; i < n; ++i) {
        if (!keep[i]) continue;
        kept_points.push_back(points[i]);
        if (!normals.empty()) kept_normals.push_back(normals[i]);
      }
      use_points = kept_points;
      use_normals = kept_normals;
    }
  }
  // Centring on the mean keeps the rotated coordinates well-conditioned far from the origin.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : use_points) mean += p;
  mean /= static_cast<double>(use_points.size());
  CuboidFitResult result = FitChecked(use_points, use_normals, mean, options);
  result.num_outliers = static_cast<int64_t>(n - use_points.size());
  result.inside_fraction *= static_cast<double>(use_points.size()) / static_cast<double>(n);
  result.num_points = static_cast<int64_t>(n);
  return result;
}

}  // namespace hs
