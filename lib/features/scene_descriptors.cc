// The global scene descriptor. See scene_descriptors.h for the blocks and their conventions.
#include "lib/features/scene_descriptors.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <mutex>
#include <numbers>
#include <span>
#include <string>
#include <tuple>

#include <Eigen/LU>
#include <opencv2/imgproc.hpp>

namespace hs {
namespace {

constexpr double kPi = std::numbers::pi;

// The percentiles of the horizontal distances, and the one missing walls fall back to.
constexpr std::array<int, 5> kDistancePercentiles = {5, 25, 50, 75, 95};
constexpr int kWallFallbackPercentile = 4;  // index of 95 in kDistancePercentiles

std::string Num(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.17g", v);
  return buffer;
}

std::string SizeText(const cv::Mat& m) {
  return std::to_string(m.cols) + "x" + std::to_string(m.rows);
}

Status CheckRange(const char* field, int value, int lo, int hi) {
  if (value < lo || value > hi)
    return Status::InvalidArgument(std::string(field) + ": " + std::to_string(value) +
                                   ", want a value in [" + std::to_string(lo) + ", " +
                                   std::to_string(hi) + "]");
  return Status::OK();
}

// Linear soft binning: position t in bin units over [0, bins) (bin b's centre at b + 0.5),
// clamped at both ends. The two bins and their weights (the second may be the first).
struct SoftBin {
  int b0 = 0, b1 = 0;
  double w0 = 1.0, w1 = 0.0;
};

inline SoftBin Bin(double t, int bins) {
  t -= 0.5;
  SoftBin s;
  if (!(t > 0.0)) return s;  // also NaN, which cannot occur for finite inputs
  if (t >= bins - 1) {
    s.b0 = s.b1 = bins - 1;
    return s;
  }
  s.b0 = static_cast<int>(t);
  s.b1 = s.b0 + 1;
  s.w1 = t - s.b0;
  s.w0 = 1.0 - s.w1;
  return s;
}

inline void AddSoft(double t, int bins, double weight, double* hist) {
  const SoftBin s = Bin(t, bins);
  hist[s.b0] += weight * s.w0;
  hist[s.b1] += weight * s.w1;
}

int GistSize(const SceneDescriptorOptions& o) {
  return o.gist ? o.gist_scales * o.gist_orientations * o.gist_grid * o.gist_grid : 0;
}
int HogLevelRegions(const SceneDescriptorOptions& o) {
  int regions = 0;
  for (int l = 0; l < o.hog_levels; ++l) regions += (1 << l) * (1 << l);
  return regions;
}
int HogSize(const SceneDescriptorOptions& o) { return o.hog_bins * HogLevelRegions(o); }
int ColourSize(const SceneDescriptorOptions& o) {
  return o.colour ? 3 * o.colour_marginal_bins +
                        o.colour_joint_l_bins * o.colour_joint_ab_bins * o.colour_joint_ab_bins
                  : 0;
}
int DepthSize(const SceneDescriptorOptions& o) { return o.depth_histogram ? o.depth_bins + 1 : 0; }
int RoomSize(const SceneDescriptorOptions& o) {
  return o.room ? 5 + o.wall_slots + static_cast<int>(kDistancePercentiles.size()) + o.height_bins
                : 0;
}

// --- gist -------------------------------------------------------------------------------------

// LMgist's Gabor bank on the padded image's spectrum, in cv::dft's (unshifted) layout: filter
// (s, o) is G(f) = exp(-3.5 (|f| / f_s - 1)^2 - 2 pi a dtheta^2), |f| in cycles per pixel,
// f_s = 0.3 / 1.85^s, a = orientations^2 / 64, dtheta the angle between f and -theta_o wrapped
// to [-pi, pi], and G(0) = 0; stored pre-divided by padded^2 (the inverse DFT's normalisation).
//
// A filter's response is the inverse DFT of spectrum x G, done as two passes of 1-D transforms.
// G is a lobe on one side of the origin, so most rows (or most columns) of the product are zero
// (values of G below kGaborZero, far below float resolution, are set to 0): the first pass runs
// only over the nonzero lines along the sparser axis, and the second only over the lines the
// unpadded image needs.
constexpr double kGaborZero = 1e-9;

struct GaborFilter {
  // true: the first pass runs along columns (the transfer is stored transposed, to run on the
  // transposed spectrum); false: along rows.
  bool transposed = false;
  cv::Mat transfer;        // padded x padded, CV_32FC2 with G in both channels
  std::vector<int> lines;  // the rows of `transfer` with a nonzero value
};

struct GaborBank {
  int image_size = 0, boundary = 0, padded = 0, scales = 0, orientations = 0, grid = 0;
  std::vector<GaborFilter> filters;  // scale-major
};

// The signed frequency of DFT index k of an n-point transform.
inline int Frequency(int k, int n) { return k < n / 2 ? k : k - n; }

std::shared_ptr<const GaborBank> BuildGaborBank(const SceneDescriptorOptions& o) {
  auto bank = std::make_shared<GaborBank>();
  GaborBank& b = *bank;
  b.image_size = o.gist_image_size;
  b.boundary = o.gist_boundary_px;
  b.padded = o.gist_image_size + 2 * o.gist_boundary_px;
  b.scales = o.gist_scales;
  b.orientations = o.gist_orientations;
  b.grid = o.gist_grid;
  const int n = b.padded;
  const double a = static_cast<double>(b.orientations) * b.orientations / 64.0;
  const double inverse_area = 1.0 / (static_cast<double>(n) * n);
  // Radius (cycles per pixel) and angle of every frequency, shared by all filters.
  std::vector<double> radius(static_cast<size_t>(n) * n), angle(radius.size());
  for (int ky = 0; ky < n; ++ky)
    for (int kx = 0; kx < n; ++kx) {
      const int fx = Frequency(kx, n), fy = Frequency(ky, n);
      radius[static_cast<size_t>(ky) * n + kx] = std::hypot(fx, fy) / n;
      angle[static_cast<size_t>(ky) * n + kx] =
          std::atan2(static_cast<double>(fy), static_cast<double>(fx));
    }
  for (int s = 0; s < b.scales; ++s) {
    const double f0 = 0.3 / std::pow(1.85, s);
    for (int k = 0; k < b.orientations; ++k) {
      const double theta = kPi * k / b.orientations;
      cv::Mat t(n, n, CV_32FC2);
      std::vector<uint8_t> row_used(n, 0), column_used(n, 0);
      for (int ky = 0; ky < n; ++ky) {
        cv::Vec2f* row = t.ptr<cv::Vec2f>(ky);
        for (int kx = 0; kx < n; ++kx) {
          const size_t i = static_cast<size_t>(ky) * n + kx;
          double dtheta = angle[i] + theta;
          if (dtheta < -kPi) dtheta += 2 * kPi;
          if (dtheta > kPi) dtheta -= 2 * kPi;
          const double radial = radius[i] / f0 - 1.0;
          double g = std::exp(-3.5 * radial * radial - 2.0 * a * kPi * dtheta * dtheta);
          if (i == 0 || g < kGaborZero) g = 0.0;
          const float value = static_cast<float>(g * inverse_area);
          row[kx] = cv::Vec2f(value, value);
          if (value != 0.0f) row_used[ky] = column_used[kx] = 1;
        }
      }
      GaborFilter filter;
      const auto count = [](const std::vector<uint8_t>& used) {
        return std::count(used.begin(), used.end(), 1);
      };
      filter.transposed = count(column_used) < count(row_used);
      if (filter.transposed) {
        cv::transpose(t, filter.transfer);
      } else {
        filter.transfer = t;
      }
      const std::vector<uint8_t>& used = filter.transposed ? column_used : row_used;
      for (int i = 0; i < n; ++i)
        if (used[i]) filter.lines.push_back(i);
      b.filters.push_back(std::move(filter));
    }
  }
  return bank;
}

// One bank per GIST geometry for the process; built on first use, immutable afterwards.
std::shared_ptr<const GaborBank> GetGaborBank(const SceneDescriptorOptions& o) {
  using Key = std::tuple<int, int, int, int, int>;
  static std::mutex mutex;
  static std::map<Key, std::shared_ptr<const GaborBank>> banks;
  const Key key{o.gist_image_size, o.gist_boundary_px, o.gist_scales, o.gist_orientations,
                o.gist_grid};
  std::lock_guard<std::mutex> lock(mutex);
  auto& bank = banks[key];
  if (bank == nullptr) bank = BuildGaborBank(o);
  return bank;
}

// `grey`: CV_32FC1 in [0, 255], the frame at any resolution. Writes GistSize(o) values.
void ComputeGist(const cv::Mat& grey, const SceneDescriptorOptions& o, float* out) {
  const std::shared_ptr<const GaborBank> bank = GetGaborBank(o);
  const int size = bank->image_size, boundary = bank->boundary;
  cv::Mat image;
  cv::resize(grey, image, cv::Size(size, size), 0, 0, cv::INTER_AREA);
  double lo = 0, hi = 0;
  cv::minMaxLoc(image, &lo, &hi);
  if (hi > lo) {
    image.convertTo(image, CV_32F, 255.0 / (hi - lo), -lo * 255.0 / (hi - lo));
  } else {
    image.setTo(0.0f);
  }
  cv::log(image + 1.0f, image);
  // The prefilter's Gaussian removes the mean anyway; subtracting it exactly first makes a
  // blank image exactly 0 from here on.
  image -= cv::mean(image)[0];

  // LMgist's prefilter, its frequency-domain Gaussian exp(-f^2 / s1^2) (f in cycles per image,
  // s1 = fc / sqrt(ln 2)) applied as the spatial Gaussian it is.
  const double sigma =
      size * std::sqrt(std::log(2.0)) / (std::sqrt(2.0) * kPi * o.gist_prefilter_cycles);
  const int ksize = 2 * static_cast<int>(std::ceil(3.0 * sigma)) + 1;
  cv::Mat low, whitened, energy;
  cv::GaussianBlur(image, low, cv::Size(ksize, ksize), sigma, sigma, cv::BORDER_REFLECT);
  whitened = image - low;
  cv::GaussianBlur(whitened.mul(whitened), energy, cv::Size(ksize, ksize), sigma, sigma,
                   cv::BORDER_REFLECT);
  cv::sqrt(cv::abs(energy), energy);
  whitened /= energy + 0.2f;

  cv::Mat padded, spectrum;
  cv::copyMakeBorder(whitened, padded, boundary, boundary, boundary, boundary, cv::BORDER_REFLECT);
  cv::dft(padded, spectrum, cv::DFT_COMPLEX_OUTPUT);

  cv::Mat spectrum_t;
  cv::transpose(spectrum, spectrum_t);

  const int n = bank->padded, grid = bank->grid, cells = grid * grid;
  cv::Mat first, second, planes[2], magnitude, means;
  for (size_t f = 0; f < bank->filters.size(); ++f) {
    const GaborFilter& filter = bank->filters[f];
    const cv::Mat& source = filter.transposed ? spectrum_t : spectrum;
    const int lines = static_cast<int>(filter.lines.size());
    // First pass: the product's nonzero lines, transformed along their length.
    first.create(std::max(lines, 1), n, CV_32FC2);
    first.setTo(0.0f);
    for (int j = 0; j < lines; ++j)
      cv::multiply(source.row(filter.lines[j]), filter.transfer.row(filter.lines[j]), first.row(j));
    if (lines > 0) cv::dft(first, first, cv::DFT_INVERSE | cv::DFT_ROWS);
    // Second pass, across: only the positions of the unpadded image along the first pass's
    // axis, each a line of the other axis that is zero outside the nonzero lines.
    second.create(size, n, CV_32FC2);
    second.setTo(0.0f);
    for (int j = 0; j < lines; ++j) {
      const cv::Vec2f* from = first.ptr<cv::Vec2f>(j) + boundary;
      const int to = filter.lines[j];
      for (int i = 0; i < size; ++i) second.ptr<cv::Vec2f>(i)[to] = from[i];
    }
    cv::dft(second, second, cv::DFT_INVERSE | cv::DFT_ROWS);
    // second(i, p) is the (complex) response at position p along the second axis and
    // boundary + i along the first: transposed unless the first pass ran along columns.
    cv::split(second.colRange(boundary, boundary + size), planes);
    cv::magnitude(planes[0], planes[1], magnitude);
    // An integer shrink: INTER_AREA gives the exact cell means.
    cv::resize(magnitude, means, cv::Size(grid, grid), 0, 0, cv::INTER_AREA);
    float* values = out + f * cells;
    for (int r = 0; r < grid; ++r)
      for (int c = 0; c < grid; ++c)
        values[filter.transposed ? r * grid + c : c * grid + r] = means.at<float>(r, c);
  }
}

// --- hog --------------------------------------------------------------------------------------

// `image`: CV_32FC1; `valid`: CV_8UC1 (nonzero = usable) or empty for all usable. Writes
// HogSize(o) values.
void ComputeHog(const cv::Mat& image, const cv::Mat& valid, double floor_per_pixel,
                const SceneDescriptorOptions& o, float* out) {
  const int w = image.cols, h = image.rows, bins = o.hog_bins, cells = o.hog_cells;
  cv::Mat gx = cv::Mat::zeros(h, w, CV_32FC1), gy = cv::Mat::zeros(h, w, CV_32FC1);
  for (int y = 1; y + 1 < h; ++y) {
    const float* up = image.ptr<float>(y - 1);
    const float* row = image.ptr<float>(y);
    const float* down = image.ptr<float>(y + 1);
    float* dx = gx.ptr<float>(y);
    float* dy = gy.ptr<float>(y);
    if (valid.empty()) {
      for (int x = 1; x + 1 < w; ++x) {
        dx[x] = row[x + 1] - row[x - 1];
        dy[x] = down[x] - up[x];
      }
    } else {
      // Across a hole the difference means nothing: no gradient.
      const uint8_t* vu = valid.ptr<uint8_t>(y - 1);
      const uint8_t* vr = valid.ptr<uint8_t>(y);
      const uint8_t* vd = valid.ptr<uint8_t>(y + 1);
      for (int x = 1; x + 1 < w; ++x) {
        if (!(vr[x - 1] && vr[x + 1] && vu[x] && vd[x])) continue;
        dx[x] = row[x + 1] - row[x - 1];
        dy[x] = down[x] - up[x];
      }
    }
  }
  cv::Mat magnitude, angle;
  cv::cartToPolar(gx, gy, magnitude, angle);  // radians in [0, 2 pi)

  std::vector<int> cell_x(w), cell_y(h), cell_pixels(cells * cells, 0);
  for (int x = 0; x < w; ++x) cell_x[x] = x * cells / w;
  for (int y = 0; y < h; ++y) cell_y[y] = y * cells / h;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) ++cell_pixels[cell_y[y] * cells + cell_x[x]];
  std::vector<double> hist(static_cast<size_t>(cells) * cells * bins, 0.0);
  const double bins_per_radian = bins / kPi;
  for (int y = 0; y < h; ++y) {
    const float* m = magnitude.ptr<float>(y);
    const float* a = angle.ptr<float>(y);
    double* cell_row = hist.data() + static_cast<size_t>(cell_y[y]) * cells * bins;
    for (int x = 0; x < w; ++x) {
      if (m[x] == 0.0f) continue;
      double theta = a[x];
      if (theta >= kPi) theta -= kPi;
      const double t = std::max(0.0, theta * bins_per_radian);
      int b0 = static_cast<int>(t);
      const double f = t - b0;
      b0 %= bins;
      const int b1 = (b0 + 1) % bins;
      double* hc = cell_row + static_cast<size_t>(cell_x[x]) * bins;
      hc[b0] += m[x] * (1.0 - f);
      hc[b1] += m[x] * f;
    }
  }

  // Blocks of 2x2 cells (one block of the single cell when cells == 1), normalised with the
  // floor and clipped; each cell averages its share of every block that holds it.
  std::vector<double> normalised(hist.size(), 0.0);
  std::vector<int> blocks_of_cell(cells * cells, 0);
  const int span = cells > 1 ? 2 : 1, blocks = cells - span + 1;
  for (int by = 0; by < blocks; ++by)
    for (int bx = 0; bx < blocks; ++bx) {
      double sum_squares = 0.0;
      int pixels = 0;
      for (int cy = by; cy < by + span; ++cy)
        for (int cx = bx; cx < bx + span; ++cx) {
          const int c = cy * cells + cx;
          pixels += cell_pixels[c];
          for (int b = 0; b < bins; ++b) sum_squares += hist[c * bins + b] * hist[c * bins + b];
        }
      const double floor = floor_per_pixel * pixels;
      const double norm = std::sqrt(sum_squares + floor * floor);
      for (int cy = by; cy < by + span; ++cy)
        for (int cx = bx; cx < bx + span; ++cx) {
          const int c = cy * cells + cx;
          ++blocks_of_cell[c];
          if (norm == 0.0) continue;
          for (int b = 0; b < bins; ++b)
            normalised[c * bins + b] += std::min(hist[c * bins + b] / norm, o.hog_clip);
        }
    }
  for (int c = 0; c < cells * cells; ++c)
    for (int b = 0; b < bins; ++b) normalised[c * bins + b] /= blocks_of_cell[c];

  float* value = out;
  for (int l = 0; l < o.hog_levels; ++l) {
    const int g = 1 << l, per = cells / g;
    for (int ry = 0; ry < g; ++ry)
      for (int rx = 0; rx < g; ++rx) {
        for (int b = 0; b < bins; ++b) {
          double sum = 0.0;
          for (int cy = ry * per; cy < (ry + 1) * per; ++cy)
            for (int cx = rx * per; cx < (rx + 1) * per; ++cx)
              sum += normalised[(cy * cells + cx) * bins + b];
          value[b] = static_cast<float>(sum / (per * per));
        }
        value += bins;
      }
  }
}

// --- colour -----------------------------------------------------------------------------------

void ComputeColour(const cv::Mat& rgb, const SceneDescriptorOptions& o, float* out) {
  cv::Mat small, lab;
  const int ds = o.colour_downsample;
  cv::resize(rgb, small, cv::Size(std::max(1, rgb.cols / ds), std::max(1, rgb.rows / ds)), 0, 0,
             cv::INTER_AREA);
  small.convertTo(small, CV_32FC3, 1.0 / 255.0);
  cv::cvtColor(small, lab, cv::COLOR_RGB2Lab);  // L* in [0, 100], a*, b* about +-127

  const int mb = o.colour_marginal_bins, lb = o.colour_joint_l_bins, ab = o.colour_joint_ab_bins;
  const double range = o.colour_ab_range;
  std::vector<double> marginal(3 * mb, 0.0), joint(static_cast<size_t>(lb) * ab * ab, 0.0);
  for (int y = 0; y < lab.rows; ++y) {
    const cv::Vec3f* p = lab.ptr<cv::Vec3f>(y);
    for (int x = 0; x < lab.cols; ++x) {
      const double l = p[x][0] / 100.0, a = (p[x][1] + range) / (2 * range),
                   b = (p[x][2] + range) / (2 * range);  // in [0, 1] inside the ranges
      AddSoft(l * mb, mb, 1.0, marginal.data());
      AddSoft(a * mb, mb, 1.0, marginal.data() + mb);
      AddSoft(b * mb, mb, 1.0, marginal.data() + 2 * mb);
      const SoftBin sl = Bin(l * lb, lb), sa = Bin(a * ab, ab), sb = Bin(b * ab, ab);
      for (const auto& [il, wl] : {std::pair{sl.b0, sl.w0}, std::pair{sl.b1, sl.w1}})
        for (const auto& [ia, wa] : {std::pair{sa.b0, sa.w0}, std::pair{sa.b1, sa.w1}})
          for (const auto& [ib, wb] : {std::pair{sb.b0, sb.w0}, std::pair{sb.b1, sb.w1}})
            joint[(static_cast<size_t>(il) * ab + ia) * ab + ib] += wl * wa * wb;
    }
  }
  const double pixels = static_cast<double>(lab.rows) * lab.cols;
  for (size_t i = 0; i < marginal.size(); ++i) *out++ = static_cast<float>(marginal[i] / pixels);
  for (size_t i = 0; i < joint.size(); ++i) *out++ = static_cast<float>(joint[i] / pixels);
}

// --- depth and room ---------------------------------------------------------------------------

// Nearest-rank percentiles (ascending q in percent) of `values`, reordering it; 0 when empty.
std::vector<double> Percentiles(std::vector<float>* values, std::span<const int> q) {
  std::vector<double> result(q.size(), 0.0);
  const size_t n = values->size();
  if (n == 0) return result;
  auto begin = values->begin();
  for (size_t i = 0; i < q.size(); ++i) {
    const size_t k = static_cast<size_t>(std::floor(q[i] / 100.0 * (n - 1) + 0.5));
    auto nth = values->begin() + k;
    std::nth_element(begin, nth, values->end());
    result[i] = *nth;
    begin = nth;  // later (larger) percentiles are at or after it
  }
  return result;
}

void ComputeDepthAndRoom(const SceneInput& input, const SceneDescriptorOptions& o, float* depth_out,
                         float* room_out) {
  const cv::Mat& depth = input.depth;
  const int stride = o.depth_stride;
  const double log_min = std::log(o.min_depth_m), log_range = std::log(o.max_depth_m) - log_min;
  const double camera_height = input.floor_found ? -input.floor_height : o.fallback_camera_height_m;
  const double floor_z = -camera_height;
  const Eigen::Matrix3d& r = input.room_from_camera;

  std::vector<double> depth_hist(o.depth_bins, 0.0), height_hist(o.height_bins, 0.0);
  std::vector<float> horizontal;
  if (room_out != nullptr)
    horizontal.reserve(static_cast<size_t>(depth.rows / stride + 1) * (depth.cols / stride + 1));
  int64_t samples = 0, missing = 0;
  for (int v = stride / 2; v < depth.rows; v += stride) {
    const float* row = depth.ptr<float>(v);
    for (int u = stride / 2; u < depth.cols; u += stride) {
      ++samples;
      const float z = row[u];
      if (!IsValidDepth(z)) {
        ++missing;
        continue;
      }
      if (depth_out != nullptr)
        AddSoft((std::log(z) - log_min) / log_range * o.depth_bins, o.depth_bins, 1.0,
                depth_hist.data());
      if (room_out != nullptr) {
        const Eigen::Vector3d p = r * BackProjectPixel(input.camera, u, v, z);
        horizontal.push_back(static_cast<float>(std::hypot(p.x(), p.y())));
        AddSoft((p.z() - floor_z) / o.height_bin_m, o.height_bins, 1.0, height_hist.data());
      }
    }
  }
  const int64_t valid = samples - missing;

  if (depth_out != nullptr) {
    for (int b = 0; b < o.depth_bins; ++b)
      *depth_out++ = static_cast<float>(depth_hist[b] / samples);
    *depth_out++ = static_cast<float>(static_cast<double>(missing) / samples);
  }
  if (room_out == nullptr) return;

  // The camera's forward (z), right (x) and down (y) axes, in the room frame.
  const Eigen::Vector3d forward = r.col(2), right = r.col(0), down = r.col(1);
  *room_out++ = input.floor_found ? 1.0f : 0.0f;
  *room_out++ = static_cast<float>(camera_height);
  *room_out++ = static_cast<float>(std::asin(std::clamp(forward.z(), -1.0, 1.0)));
  *room_out++ = static_cast<float>(std::atan2(right.z(), -down.z()));
  *room_out++ = static_cast<float>(input.walls.size());
  const std::vector<double> percentiles = Percentiles(&horizontal, kDistancePercentiles);
  std::vector<double> walls;
  for (const auto& [normal, offset] : input.walls) walls.push_back(-offset);
  std::sort(walls.begin(), walls.end());
  for (int k = 0; k < o.wall_slots; ++k)
    *room_out++ = static_cast<float>(
        k < static_cast<int>(walls.size()) ? walls[k] : percentiles[kWallFallbackPercentile]);
  for (const double p : percentiles) *room_out++ = static_cast<float>(p);
  for (int b = 0; b < o.height_bins; ++b)
    *room_out++ = valid > 0 ? static_cast<float>(height_hist[b] / valid) : 0.0f;
}

// --- input ------------------------------------------------------------------------------------

Status CheckInput(const SceneInput& input) {
  const cv::Mat& rgb = input.rgb;
  if (rgb.empty() || rgb.type() != CV_8UC3)
    return Status::InvalidArgument(
        "rgb: " + (rgb.empty() ? std::string("empty") : "type " + cv::typeToString(rgb.type())) +
        ", want a CV_8UC3 image");
  if (rgb.cols < 16 || rgb.rows < 16)
    return Status::InvalidArgument("rgb: " + SizeText(rgb) + " pixels, want at least 16x16");
  const cv::Mat& depth = input.depth;
  if (depth.type() != CV_32FC1)
    return Status::InvalidArgument("depth: type " + cv::typeToString(depth.type()) +
                                   ", want CV_32FC1 (metres)");
  if (depth.size() != rgb.size())
    return Status::InvalidArgument("depth: " + SizeText(depth) + ", want the rgb image's size " +
                                   SizeText(rgb));
  HS_RETURN_IF_ERROR(ValidateIntrinsics(input.camera).WithContext("camera"));
  if (input.camera.width != rgb.cols || input.camera.height != rgb.rows)
    return Status::InvalidArgument("camera: intrinsics for " + std::to_string(input.camera.width) +
                                   "x" + std::to_string(input.camera.height) +
                                   ", want the images' size " + SizeText(rgb));
  const Eigen::Matrix3d& r = input.room_from_camera;
  if (!r.allFinite() ||
      (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
      r.determinant() <= 0.0)
    return Status::InvalidArgument(
        "room_from_camera: not a rotation (want orthonormal with determinant +1, to 1e-6)");
  if (input.floor_found && !(std::isfinite(input.floor_height) && input.floor_height < 0.0))
    return Status::InvalidArgument("floor_height: " + Num(input.floor_height) +
                                   " with floor_found, want a finite value < 0 (the camera is "
                                   "above the floor)");
  for (size_t i = 0; i < input.walls.size(); ++i) {
    const auto& [normal, offset] = input.walls[i];
    const std::string field = "walls[" + std::to_string(i) + "]";
    if (!normal.allFinite() || std::abs(normal.norm() - 1.0) > 1e-6 || std::abs(normal.z()) > 1e-6)
      return Status::InvalidArgument(field + ".normal: (" + Num(normal.x()) + ", " +
                                     Num(normal.y()) + ", " + Num(normal.z()) +
                                     "), want a unit horizontal vector (to 1e-6)");
    if (!(std::isfinite(offset) && offset < 0.0))
      return Status::InvalidArgument(field + ".offset: " + Num(offset) +
                                     ", want a finite value < 0 (minus the camera's distance)");
  }
  return Status::OK();
}

}  // namespace

Status SceneDescriptorOptions::Check() const {
  HS_RETURN_IF_ERROR(CheckRange("gist_image_size", gist_image_size, 32, 512));
  HS_RETURN_IF_ERROR(CheckRange("gist_boundary_px", gist_boundary_px, 0, gist_image_size / 2));
  HS_RETURN_IF_ERROR(CheckRange("gist_scales", gist_scales, 1, 6));
  HS_RETURN_IF_ERROR(CheckRange("gist_orientations", gist_orientations, 1, 16));
  HS_RETURN_IF_ERROR(CheckRange("gist_grid", gist_grid, 1, 16));
  if (gist_image_size % gist_grid != 0)
    return Status::InvalidArgument("gist_grid: " + std::to_string(gist_grid) +
                                   " does not divide gist_image_size " +
                                   std::to_string(gist_image_size));
  if (!(gist_prefilter_cycles >= 1.0 && gist_prefilter_cycles <= 64.0))
    return Status::InvalidArgument("gist_prefilter_cycles: " + Num(gist_prefilter_cycles) +
                                   ", want a value in [1, 64]");
  HS_RETURN_IF_ERROR(CheckRange("hog_downsample", hog_downsample, 1, 8));
  HS_RETURN_IF_ERROR(CheckRange("hog_bins", hog_bins, 2, 36));
  HS_RETURN_IF_ERROR(CheckRange("hog_levels", hog_levels, 1, 5));
  HS_RETURN_IF_ERROR(CheckRange("hog_cells", hog_cells, 1, 64));
  if (hog_cells % (1 << (hog_levels - 1)) != 0)
    return Status::InvalidArgument(
        "hog_cells: " + std::to_string(hog_cells) +
        ", want a multiple of 2^(hog_levels - 1) = " + std::to_string(1 << (hog_levels - 1)));
  if (!(hog_clip > 0.0 && hog_clip <= 1.0))
    return Status::InvalidArgument("hog_clip: " + Num(hog_clip) + ", want a value in (0, 1]");
  if (!(hog_grey_floor >= 0.0 && std::isfinite(hog_grey_floor)))
    return Status::InvalidArgument("hog_grey_floor: " + Num(hog_grey_floor) +
                                   ", want a finite value >= 0");
  if (!(hog_depth_floor >= 0.0 && std::isfinite(hog_depth_floor)))
    return Status::InvalidArgument("hog_depth_floor: " + Num(hog_depth_floor) +
                                   ", want a finite value >= 0");
  HS_RETURN_IF_ERROR(CheckRange("colour_downsample", colour_downsample, 1, 16));
  HS_RETURN_IF_ERROR(CheckRange("colour_marginal_bins", colour_marginal_bins, 1, 64));
  HS_RETURN_IF_ERROR(CheckRange("colour_joint_l_bins", colour_joint_l_bins, 1, 16));
  HS_RETURN_IF_ERROR(CheckRange("colour_joint_ab_bins", colour_joint_ab_bins, 1, 16));
  if (!(colour_ab_range > 0.0 && colour_ab_range <= 128.0))
    return Status::InvalidArgument("colour_ab_range: " + Num(colour_ab_range) +
                                   ", want a value in (0, 128]");
  HS_RETURN_IF_ERROR(CheckRange("depth_stride", depth_stride, 1, 16));
  HS_RETURN_IF_ERROR(CheckRange("depth_bins", depth_bins, 1, 64));
  if (!(min_depth_m > 0.0 && std::isfinite(min_depth_m)))
    return Status::InvalidArgument("min_depth_m: " + Num(min_depth_m) +
                                   ", want a finite value > 0");
  if (!(max_depth_m > min_depth_m && std::isfinite(max_depth_m)))
    return Status::InvalidArgument("max_depth_m: " + Num(max_depth_m) +
                                   ", want a finite value > min_depth_m " + Num(min_depth_m));
  if (!(fallback_camera_height_m > 0.0 && std::isfinite(fallback_camera_height_m)))
    return Status::InvalidArgument("fallback_camera_height_m: " + Num(fallback_camera_height_m) +
                                   ", want a finite value > 0");
  HS_RETURN_IF_ERROR(CheckRange("wall_slots", wall_slots, 0, 16));
  HS_RETURN_IF_ERROR(CheckRange("height_bins", height_bins, 1, 64));
  if (!(height_bin_m > 0.0 && std::isfinite(height_bin_m)))
    return Status::InvalidArgument("height_bin_m: " + Num(height_bin_m) +
                                   ", want a finite value > 0");
  return Status::OK();
}

std::vector<std::string> SceneDescriptorNames(const SceneDescriptorOptions& o) {
  std::vector<std::string> names;
  const auto add = [&](std::string name) { names.push_back(std::move(name)); };
  const auto str = [](int i) { return std::to_string(i); };
  if (o.gist)
    for (int s = 0; s < o.gist_scales; ++s)
      for (int k = 0; k < o.gist_orientations; ++k)
        for (int c = 0; c < o.gist_grid * o.gist_grid; ++c)
          add("gist.s" + str(s) + ".o" + str(k) + ".c" + str(c));
  for (const auto& [on, image] : {std::pair{o.hog_rgb, "rgb"}, std::pair{o.hog_depth, "depth"}}) {
    if (!on) continue;
    for (int l = 0; l < o.hog_levels; ++l)
      for (int c = 0; c < (1 << l) * (1 << l); ++c)
        for (int b = 0; b < o.hog_bins; ++b)
          add(std::string("hog.") + image + ".l" + str(l) + ".c" + str(c) + ".o" + str(b));
  }
  if (o.colour) {
    for (const char* channel : {"l", "a", "b"})
      for (int b = 0; b < o.colour_marginal_bins; ++b)
        add(std::string("colour.") + channel + "." + str(b));
    for (int l = 0; l < o.colour_joint_l_bins; ++l)
      for (int a = 0; a < o.colour_joint_ab_bins; ++a)
        for (int b = 0; b < o.colour_joint_ab_bins; ++b)
          add("colour.lab." + str(l) + "." + str(a) + "." + str(b));
  }
  if (o.depth_histogram) {
    for (int b = 0; b < o.depth_bins; ++b) add("depth.log." + str(b));
    add("depth.missing");
  }
  if (o.room) {
    for (const char* name : {"room.floor_found", "room.camera_height", "room.camera_pitch",
                             "room.camera_roll", "room.num_walls"})
      add(name);
    for (int k = 0; k < o.wall_slots; ++k) add("room.wall_distance." + str(k));
    for (const int q : kDistancePercentiles) add("room.horizontal_distance.p" + str(q));
    for (int b = 0; b < o.height_bins; ++b) add("room.height." + str(b));
  }
  return names;
}

StatusOr<std::vector<float>> ComputeSceneDescriptor(const SceneInput& input,
                                                    const SceneDescriptorOptions& options) {
  const SceneDescriptorOptions& o = options;
  HS_RETURN_IF_ERROR(o.Check());
  HS_RETURN_IF_ERROR(CheckInput(input));

  const int gist = GistSize(o), hog = HogSize(o), colour = ColourSize(o), depth = DepthSize(o),
            room = RoomSize(o);
  std::vector<float> values(static_cast<size_t>(gist) + (o.hog_rgb ? hog : 0) +
                                (o.hog_depth ? hog : 0) + colour + depth + room,
                            0.0f);
  float* out = values.data();

  const cv::Size hog_size(std::max(1, input.rgb.cols / o.hog_downsample),
                          std::max(1, input.rgb.rows / o.hog_downsample));
  const cv::Size half_size(input.rgb.cols / 2, input.rgb.rows / 2);
  // The grey image's 2x2 means, when HOG works at half size or GIST's image is at most half
  // the frame's: area averaging from there costs less than from the full frame (OpenCV's
  // non-integer INTER_AREA is slow) for near enough the same image.
  const bool gist_from_half =
      o.gist && half_size.width >= o.gist_image_size && half_size.height >= o.gist_image_size;
  cv::Mat grey, grey_half;
  if (o.gist || o.hog_rgb) {
    cv::Mat grey8;
    cv::cvtColor(input.rgb, grey8, cv::COLOR_RGB2GRAY);
    grey8.convertTo(grey, CV_32F);
    if (gist_from_half || (o.hog_rgb && hog_size == half_size))
      cv::resize(grey, grey_half, half_size, 0, 0, cv::INTER_AREA);
  }
  if (o.gist) {
    ComputeGist(gist_from_half ? grey_half : grey, o, out);
    out += gist;
  }
  if (o.hog_rgb) {
    cv::Mat small;
    if (hog_size == half_size) {
      small = grey_half * (1.0 / 255.0);
    } else {
      cv::resize(grey, small, hog_size, 0, 0, cv::INTER_AREA);
      small *= 1.0 / 255.0;
    }
    ComputeHog(small, cv::Mat(), o.hog_grey_floor, o, out);
    out += hog;
  }
  if (o.hog_depth) {
    // Log of the mean of the valid depths of each hog_downsample^2 block, valid when at least
    // half of the block is.
    const int ds = o.hog_downsample;
    cv::Mat mean(hog_size, CV_32FC1), valid(hog_size, CV_8UC1), log_depth;
    for (int y = 0; y < hog_size.height; ++y) {
      float* m = mean.ptr<float>(y);
      uint8_t* v = valid.ptr<uint8_t>(y);
      for (int x = 0; x < hog_size.width; ++x) {
        double sum = 0.0;
        int count = 0;
        for (int dy = 0; dy < ds; ++dy) {
          const float* d = input.depth.ptr<float>(y * ds + dy) + x * ds;
          for (int dx = 0; dx < ds; ++dx)
            if (IsValidDepth(d[dx])) {
              sum += d[dx];
              ++count;
            }
        }
        v[x] = 2 * count >= ds * ds ? 1 : 0;
        m[x] = v[x] ? static_cast<float>(sum / count) : 1.0f;
      }
    }
    cv::log(mean, log_depth);
    ComputeHog(log_depth, valid, o.hog_depth_floor, o, out);
    out += hog;
  }
  if (o.colour) {
    ComputeColour(input.rgb, o, out);
    out += colour;
  }
  if (o.depth_histogram || o.room) {
    ComputeDepthAndRoom(input, o, o.depth_histogram ? out : nullptr,
                        o.room ? out + depth : nullptr);
    out += depth + room;
  }
  return values;
}

}  // namespace hs
