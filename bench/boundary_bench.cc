// Benchmarks of the boundary detector on one synthetic NYU-like frame at the stage's working
// size (320x240, half of 640x480), one thread: each modality's local cues, the spectral cue, and
// the whole frame (both modalities with their spectral cues, the orientation map and the
// combination). Counters give the per-phase split (ms per frame) from GpbTimings.
#include <benchmark/benchmark.h>

#include <opencv2/imgproc.hpp>

#include "lib/boundary/gpb.h"
#include "lib/core/proto_text.h"
#include "lib/synth/generator.h"

namespace {

struct WorkingFrame {
  cv::Mat rgb, depth;
  hs::GpbCamera camera;
};

const WorkingFrame& Frame() {
  static const WorkingFrame frame = [] {
    holiscene::SynthConfig config;
    if (!hs::ParseTextProtoFile(std::string(HS_SOURCE_DIR) + "/configs/synth/nyu-like.pbtxt",
                                &config)
             .ok())
      std::abort();
    auto data = hs::GenerateFrame(config, 7);
    if (!data.ok()) std::abort();
    WorkingFrame f;
    cv::Mat rgb(data->height, data->width, CV_8UC3, data->rgb.data());
    cv::resize(rgb, f.rgb, cv::Size(data->width / 2, data->height / 2), 0, 0, cv::INTER_AREA);
    cv::Mat raw(data->height, data->width, CV_32FC1, data->raw_depth.data());
    cv::resize(raw, f.depth, f.rgb.size(), 0, 0, cv::INTER_NEAREST);
    f.camera = {518.86 / 2, 519.47 / 2, (325.58 + 0.5) / 2 - 0.5, (253.74 + 0.5) / 2 - 0.5};
    return f;
  }();
  return frame;
}

void Report(benchmark::State& state, const hs::GpbTimings& t) {
  const double n = static_cast<double>(state.iterations());
  state.counters["channels_ms"] = t.channels_ms / n;
  state.counters["gradients_ms"] = t.gradients_ms / n;
  state.counters["spectral_ms"] = t.spectral_ms / n;
}

// One modality's local cues (no spectral cue), memory reused between iterations.
template <bool kDepth>
void BM_LocalCues(benchmark::State& state) {
  hs::GpbOptions options;
  options.num_eigenvectors = 0;
  hs::GpbTimings t;
  auto ws = hs::NewGpbWorkspace();
  hs::BoundaryCues cues;
  for (auto _ : state) {
    const hs::Status s =
        kDepth ? hs::ComputeDepthCues(Frame().depth, Frame().camera, options, *ws, &cues, &t)
               : hs::ComputeRgbCues(Frame().rgb, options, *ws, &cues, &t);
    benchmark::DoNotOptimize(s);
  }
  Report(state, t);
}
BENCHMARK(BM_LocalCues<false>)->Name("BM_RgbLocalCues")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_LocalCues<true>)->Name("BM_DepthLocalCues")->Unit(benchmark::kMillisecond);

void BM_WholeFrame(benchmark::State& state) {
  hs::GpbOptions options;
  hs::GpbTimings t;
  auto ws = hs::NewGpbWorkspace();
  hs::BoundaryCues rgb_cues, depth_cues;
  const hs::BoundaryCues* rgb = &rgb_cues;
  const hs::BoundaryCues* depth = &depth_cues;
  for (auto _ : state) {
    if (!hs::ComputeRgbCues(Frame().rgb, options, *ws, &rgb_cues, &t).ok() ||
        !hs::ComputeDepthCues(Frame().depth, Frame().camera, options, *ws, &depth_cues, &t).ok()) {
      state.SkipWithError("cues failed");
      return;
    }
    const cv::Mat orientation = hs::DominantOrientation({rgb, depth});
    std::vector<double> w;
    double b;
    hs::DefaultCueWeights(static_cast<int>(rgb->names.size()), &w, &b);
    benchmark::DoNotOptimize(hs::CombineCues(*rgb, orientation, w, b));
    hs::DefaultCueWeights(static_cast<int>(depth->names.size()), &w, &b);
    benchmark::DoNotOptimize(hs::CombineCues(*depth, orientation, w, b));
  }
  Report(state, t);
}
BENCHMARK(BM_WholeFrame)->Unit(benchmark::kMillisecond)->MinTime(3.0);

}  // namespace
