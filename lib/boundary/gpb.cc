#include "lib/boundary/gpb.h"

#include <chrono>
#include <algorithm>
#include <cmath>
#include <numbers>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "lib/core/stopwatch.h"
#include "lib/boundary/channels.h"
#include "lib/boundary/oriented_gradient.h"
#include "lib/boundary/spectral.h"

namespace hs {
namespace {

using Clock = SteadyClock;

OrientedGradientOptions GradientOptions(const GpbOptions& options) {
  OrientedGradientOptions o;
  o.num_orientations = options.num_orientations;
  if (!options.radii.empty()) o.radii = options.radii;
  return o;
}

std::vector<std::string> LocalCueNames(const std::vector<std::string>& channels,
                                       const GpbOptions& options) {
  std::vector<std::string> names;
  for (const std::string& c : channels)
    for (int r : GradientOptions(options).radii) names.push_back(fmt::format("{} r{}", c, r));
  if (options.num_eigenvectors > 0) names.push_back("spectral");
  return names;
}

const std::vector<std::string> kRgbChannels = {"L", "a", "b", "texton"};
const std::vector<std::string> kDepthChannels = {"depth", "normal"};

}  // namespace

struct GpbWorkspace {
  OrientedGradientWorkspace gradients;
  OrientedGradients scratch;
  SpectralWorkspace spectral;  // both modalities' grids have one size: one workspace serves
  SpectralBoundaries spectral_out;
  cv::Mat mean, best, grid;
};

namespace {

// Writes each channel's oriented gradients at every radius into `cues` from cue `first` on,
// reusing the images there.
Status AddLocalCues(const std::vector<const BinnedChannel*>& channels,
                    const std::vector<std::string>& names, const GpbOptions& options,
                    GpbWorkspace& ws, BoundaryCues* cues, GpbTimings* timings) {
  const Clock::time_point start = Clock::now();
  const OrientedGradientOptions gradient_options = GradientOptions(options);
  size_t k = 0;
  for (size_t c = 0; c < channels.size(); ++c) {
    HS_RETURN_IF_ERROR(
        ComputeOrientedGradients(*channels[c], gradient_options, ws.gradients, &ws.scratch)
            .WithContext(names[c]));
    for (size_t s = 0; s < ws.scratch.responses.size(); ++s, ++k) {
      if (cues->names.size() <= k) cues->names.resize(k + 1);
      if (cues->responses.size() <= k) cues->responses.resize(k + 1);
      cues->names[k] = fmt::format("{} r{}", names[c], ws.scratch.radii[s]);
      auto& per_orientation = cues->responses[k];
      per_orientation.resize(ws.scratch.responses[s].size());
      for (size_t o = 0; o < per_orientation.size(); ++o)
        ws.scratch.responses[s][o].copyTo(per_orientation[o]);
    }
  }
  cues->names.resize(k);
  cues->responses.resize(k);
  if (timings) timings->gradients_ms += MsSince(start);
  return Status::OK();
}

// The spectral cue from the mean of the local cues, on a grid shrunk by spectral_downsample,
// brought back to the cues' size.
Status AddSpectralCue(const GpbOptions& options, GpbWorkspace& ws, BoundaryCues* cues,
                      GpbTimings* timings) {
  if (options.num_eigenvectors == 0) return Status::OK();
  const Clock::time_point start = Clock::now();
  const cv::Size full = cues->responses[0][0].size();
  cv::Mat& mean = ws.mean;
  mean.create(full, CV_32FC1);
  mean.setTo(0);
  const size_t local = cues->responses.size();
  for (const auto& cue : cues->responses) {
    cue[0].copyTo(ws.best);
    for (size_t o = 1; o < cue.size(); ++o) cv::max(ws.best, cue[o], ws.best);
    mean += ws.best;
  }
  mean /= static_cast<double>(local);
  const int f = options.spectral_downsample;
  cv::Mat grid;
  if (f > 1) {
    cv::resize(mean, ws.grid, cv::Size(full.width / f, full.height / f), 0, 0, cv::INTER_AREA);
    grid = ws.grid;
  } else {
    grid = mean;
  }
  SpectralOptions spectral;
  spectral.num_vectors = options.num_eigenvectors;
  spectral.num_orientations = options.num_orientations;
  HS_RETURN_IF_ERROR(ComputeSpectralBoundaries(grid, spectral, ws.spectral, &ws.spectral_out));
  const SpectralBoundaries& result = ws.spectral_out;
  cues->names.push_back("spectral");
  cues->responses.emplace_back();
  std::vector<cv::Mat>& per_orientation = cues->responses.back();
  per_orientation.resize(result.responses.size());
  for (size_t o = 0; o < result.responses.size(); ++o) {
    if (f > 1) cv::resize(result.responses[o], per_orientation[o], full, 0, 0, cv::INTER_LINEAR);
    else result.responses[o].copyTo(per_orientation[o]);
  }
  if (timings) timings->spectral_ms += MsSince(start);
  return Status::OK();
}

double Sigmoid(double t) { return 1.0 / (1.0 + std::exp(-t)); }

}  // namespace

Status GpbOptions::Check() const {
  if (num_orientations < 2 || num_orientations > 32)
    return Status::InvalidArgument(
        fmt::format("num_orientations: {}, want a count in [2, 32]", num_orientations));
  for (int r : radii)
    if (r < 1 || r > 180)
      return Status::InvalidArgument(fmt::format("radii: {}, want pixels in [1, 180]", r));
  if (num_eigenvectors < 0 || num_eigenvectors > 64)
    return Status::InvalidArgument(
        fmt::format("num_eigenvectors: {}, want a count in [0, 64]", num_eigenvectors));
  if (spectral_downsample < 1 || spectral_downsample > 8)
    return Status::InvalidArgument(
        fmt::format("spectral_downsample: {}, want a factor in [1, 8]", spectral_downsample));
  return Status::OK();
}

std::vector<std::string> RgbCueNames(const GpbOptions& options) {
  return LocalCueNames(kRgbChannels, options);
}
std::vector<std::string> DepthCueNames(const GpbOptions& options) {
  return LocalCueNames(kDepthChannels, options);
}

std::unique_ptr<GpbWorkspace, void (*)(GpbWorkspace*)> NewGpbWorkspace() {
  return {new GpbWorkspace, [](GpbWorkspace* w) { delete w; }};
}

Status ComputeRgbCues(const cv::Mat& rgb, const GpbOptions& options, GpbWorkspace& workspace,
                      BoundaryCues* cues, GpbTimings* timings) {
  HS_RETURN_IF_ERROR(options.Check());
  const Clock::time_point start = Clock::now();
  HS_ASSIGN_OR_RETURN(LabChannels lab, ComputeLabChannels(rgb));
  TextonChannelOptions texton_options;
  texton_options.seed = options.seed;
  HS_ASSIGN_OR_RETURN(BinnedChannel textons, ComputeTextonChannel(rgb, texton_options));
  if (timings) timings->channels_ms += MsSince(start);
  HS_RETURN_IF_ERROR(AddLocalCues({&lab.l, &lab.a, &lab.b, &textons}, kRgbChannels, options,
                                  workspace, cues, timings));
  return AddSpectralCue(options, workspace, cues, timings).WithContext("rgb spectral cue");
}

Status ComputeDepthCues(const cv::Mat& depth, const GpbCamera& camera, const GpbOptions& options,
                        GpbWorkspace& workspace, BoundaryCues* cues, GpbTimings* timings) {
  HS_RETURN_IF_ERROR(options.Check());
  const Clock::time_point start = Clock::now();
  HS_ASSIGN_OR_RETURN(BinnedChannel residual, ComputeDepthResidualChannel(depth));
  NormalChannelOptions normal_options;
  normal_options.fx = camera.fx;
  normal_options.fy = camera.fy;
  normal_options.cx = camera.cx;
  normal_options.cy = camera.cy;
  HS_ASSIGN_OR_RETURN(BinnedChannel normals, ComputeNormalChannel(depth, normal_options));
  if (timings) timings->channels_ms += MsSince(start);
  HS_RETURN_IF_ERROR(AddLocalCues({&residual, &normals}, kDepthChannels, options, workspace,
                                  cues, timings));
  return AddSpectralCue(options, workspace, cues, timings).WithContext("depth spectral cue");
}

StatusOr<BoundaryCues> ComputeRgbCues(const cv::Mat& rgb, const GpbOptions& options,
                                      GpbTimings* timings) {
  GpbWorkspace workspace;
  BoundaryCues cues;
  HS_RETURN_IF_ERROR(ComputeRgbCues(rgb, options, workspace, &cues, timings));
  return cues;
}

StatusOr<BoundaryCues> ComputeDepthCues(const cv::Mat& depth, const GpbCamera& camera,
                                        const GpbOptions& options, GpbTimings* timings) {
  GpbWorkspace workspace;
  BoundaryCues cues;
  HS_RETURN_IF_ERROR(ComputeDepthCues(depth, camera, options, workspace, &cues, timings));
  return cues;
}

cv::Mat DominantOrientation(const std::vector<const BoundaryCues*>& modalities) {
  const cv::Size size = modalities.front()->responses.front().front().size();
  const int num_orientations = static_cast<int>(modalities.front()->responses.front().size());
  cv::Mat best(size, CV_32FC1, cv::Scalar(-1));
  cv::Mat orientation(size, CV_8UC1, cv::Scalar(0));
  cv::Mat sum(size, CV_32FC1);
  for (int o = 0; o < num_orientations; ++o) {
    sum.setTo(0);
    for (const BoundaryCues* m : modalities)
      for (const auto& cue : m->responses) sum += cue[o];
    for (int y = 0; y < size.height; ++y) {
      const float* s = sum.ptr<float>(y);
      float* b = best.ptr<float>(y);
      uint8_t* out = orientation.ptr<uint8_t>(y);
      for (int x = 0; x < size.width; ++x)
        if (s[x] > b[x]) b[x] = s[x], out[x] = static_cast<uint8_t>(o);
    }
  }
  return orientation;
}

StatusOr<cv::Mat> CombineCues(const BoundaryCues& cues, const cv::Mat& orientation,
                              const std::vector<double>& weights, double bias) {
  if (weights.size() != cues.responses.size())
    return Status::InvalidArgument(fmt::format("weights: {} for {} cues", weights.size(),
                                               cues.responses.size()));
  cv::Mat p(orientation.size(), CV_32FC1);
  for (int y = 0; y < p.rows; ++y) {
    const uint8_t* o = orientation.ptr<uint8_t>(y);
    float* out = p.ptr<float>(y);
    for (int x = 0; x < p.cols; ++x) {
      double t = bias;
      for (size_t c = 0; c < weights.size(); ++c)
        t += weights[c] * cues.responses[c][o[x]].ptr<float>(y)[x];
      out[x] = static_cast<float>(Sigmoid(t));
    }
  }
  return p;
}

void DefaultCueWeights(int num_cues, std::vector<double>* weights, double* bias) {
  // p(0) = sigmoid(bias) = 0.05; p(all 0.3) = 0.5.
  *bias = std::log(0.05 / 0.95);
  weights->assign(static_cast<size_t>(num_cues), -*bias / (0.3 * std::max(1, num_cues)));
}

void CueVector(const BoundaryCues& cues, const cv::Mat& orientation, int x, int y,
               std::vector<float>* out) {
  out->clear();
  const int o = orientation.at<uint8_t>(y, x);
  for (const auto& cue : cues.responses) out->push_back(cue[o].at<float>(y, x));
}

cv::Mat NonMaxSuppressed(const cv::Mat& probability, const cv::Mat& orientation,
                         int num_orientations) {
  cv::Mat out(probability.size(), CV_32FC1, cv::Scalar(0));
  const int w = probability.cols, h = probability.rows;
  auto at = [&](double x, double y) {
    x = std::clamp(x, 0.0, w - 1.0);
    y = std::clamp(y, 0.0, h - 1.0);
    const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
    const int x1 = std::min(x0 + 1, w - 1), y1 = std::min(y0 + 1, h - 1);
    const double fx = x - x0, fy = y - y0;
    return (1 - fy) * ((1 - fx) * probability.at<float>(y0, x0) + fx * probability.at<float>(y0, x1)) +
           fy * ((1 - fx) * probability.at<float>(y1, x0) + fx * probability.at<float>(y1, x1));
  };
  std::vector<double> nx(num_orientations), ny(num_orientations);
  for (int o = 0; o < num_orientations; ++o) {
    const double t = o * std::numbers::pi / num_orientations;
    nx[o] = std::sin(t);
    ny[o] = std::cos(t);
  }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int o = orientation.at<uint8_t>(y, x);
      const float v = probability.at<float>(y, x);
      if (v >= at(x + nx[o], y + ny[o]) && v >= at(x - nx[o], y - ny[o]))
        out.at<float>(y, x) = v;
    }
  return out;
}

}  // namespace hs
