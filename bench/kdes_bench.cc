// Benchmarks of the dense RGB-D kernel descriptors pooled per superpixel on one synthetic
// NYU-like frame at the working size (320x240, half of 640x480), on one core (OpenCV's own
// threads off while they run), against the budget of 300 ms a frame. The model is learned once,
// outside the timing, from three other frames of the same config; superpixels are a regular grid
// of 10x10-pixel cells (768 of them, the size ComputeSuperpixels' default makes; hs_bench does
// not link the segmentation library). Counters give the per-phase split (ms per frame) from
// KdesTimings, the feature dimension and the patch count.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "lib/core/proto_text.h"
#include "lib/features/kernel_descriptors.h"
#include "lib/synth/generator.h"

namespace {

constexpr int kCell = 10;

hs::KdesFrame WorkingFrame(const holiscene::SynthConfig& config, int index) {
  auto data = hs::GenerateFrame(config, index);
  if (!data.ok()) std::abort();
  hs::KdesFrame f;
  const cv::Size half(data->width / 2, data->height / 2);
  cv::Mat rgb(data->height, data->width, CV_8UC3, data->rgb.data());
  cv::resize(rgb, f.rgb, half, 0, 0, cv::INTER_AREA);
  cv::Mat depth(data->height, data->width, CV_32FC1, data->depth.data());
  cv::resize(depth, f.depth, half, 0, 0, cv::INTER_NEAREST);
  cv::Mat raw(data->height, data->width, CV_32FC1, data->raw_depth.data());
  cv::Mat raw_half;
  cv::resize(raw, raw_half, half, 0, 0, cv::INTER_NEAREST);
  f.measured = raw_half > 0.0f;
  const holiscene::SynthCamera& camera = data->truth.camera();
  const auto& k = camera.intrinsics();
  // Pixel centres at integer coordinates on both grids: c_half = (c + 0.5) / 2 - 0.5.
  f.camera = {k.fx() / 2, k.fy() / 2, (k.cx() + 0.5) / 2 - 0.5, (k.cy() + 0.5) / 2 - 0.5,
              half.width, half.height};
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) f.room_from_camera(r, c) = camera.room_from_camera().m(3 * r + c);
  }
  // The room frame's origin is the camera here: the floor sits at -(camera height).
  f.floor_height = data->truth.floor_height() - camera.position().z();
  return f;
}

const holiscene::SynthConfig& Config() {
  static const holiscene::SynthConfig config = [] {
    holiscene::SynthConfig c;
    if (!hs::ParseTextProtoFile(std::string(HS_SOURCE_DIR) + "/configs/synth/nyu-like.pbtxt", &c)
             .ok())
      std::abort();
    return c;
  }();
  return config;
}

const hs::KdesFrame& Frame() {
  static const hs::KdesFrame frame = WorkingFrame(Config(), 7);
  return frame;
}

// The model for a stride (learned once per stride, on frames 1-3).
const holiscene::KernelDescriptorModel& Model(int stride) {
  static std::map<int, holiscene::KernelDescriptorModel> models;
  auto it = models.find(stride);
  if (it == models.end()) {
    std::vector<hs::KdesFrame> frames;
    for (int i = 1; i <= 3; ++i) frames.push_back(WorkingFrame(Config(), i));
    hs::KdesOptions options;
    options.stride = stride;
    auto model = hs::LearnKdesModel(frames, options, 2013);
    if (!model.ok()) std::abort();
    it = models.emplace(stride, *model).first;
  }
  return it->second;
}

const cv::Mat& GridLabels(int* count) {
  static int cells = 0;
  static const cv::Mat labels = [] {
    const cv::Size size = Frame().rgb.size();
    const int cols = size.width / kCell;
    const int rows = size.height / kCell;
    cv::Mat l(size, CV_32SC1);
    for (int y = 0; y < size.height; ++y) {
      for (int x = 0; x < size.width; ++x) {
        l.at<int32_t>(y, x) = std::min(y / kCell, rows - 1) * cols + std::min(x / kCell, cols - 1);
      }
    }
    cells = cols * rows;
    return l;
  }();
  *count = cells;
  return labels;
}

void Run(benchmark::State& state, int stride) {
  const holiscene::KernelDescriptorModel& model = Model(stride);
  int count = 0;
  const cv::Mat& labels = GridLabels(&count);
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  hs::KdesTimings t;
  // Warm-up: the thread's scratch buffers grow to their size here.
  auto warm = hs::ComputeSuperpixelFeatures(model, Frame(), labels, count);
  if (!warm.ok()) {
    state.SkipWithError(warm.status().ToString().c_str());
    cv::setNumThreads(threads);
    return;
  }
  for (auto _ : state) {
    benchmark::DoNotOptimize(hs::ComputeSuperpixelFeatures(model, Frame(), labels, count, &t));
  }
  cv::setNumThreads(threads);
  const double n = static_cast<double>(state.iterations());
  state.counters["check_ms"] = t.check_ms / n;
  state.counters["maps_ms"] = t.maps_ms / n;
  state.counters["project_ms"] = t.project_ms / n;
  state.counters["pool_ms"] = t.pool_ms / n;
  state.counters["stats_ms"] = t.stats_ms / n;
  for (int i = 0; i < hs::kNumKdesTypes; ++i) {
    state.counters[std::string(hs::KdesTypeName(hs::kAllKdesTypes[i])) + "_ms"] = t.type_ms[i] / n;
  }
  state.counters["dims"] = warm->dims;
  state.counters["superpixels"] = count;
  state.counters["patches"] =
      hs::MakeKdesPatchGrid(Frame().rgb.cols, Frame().rgb.rows, model.patch_side(), stride).size();
}

// The defaults.
void BM_KdesSuperpixelFeatures(benchmark::State& state) { Run(state, hs::KdesOptions{}.stride); }
BENCHMARK(BM_KdesSuperpixelFeatures)->Unit(benchmark::kMillisecond)->MinTime(3.0);

// The same at other strides (the lever the default was chosen by).
void BM_KdesStride(benchmark::State& state) { Run(state, static_cast<int>(state.range(0))); }
BENCHMARK(BM_KdesStride)->ArgName("stride")->Arg(2)->Arg(3)->Arg(4)->Unit(benchmark::kMillisecond);

}  // namespace
