// Benchmarks of the global scene descriptor on one synthetic NYU-like frame at full resolution
// (640x480), on one core (OpenCV's own threads off while they run): the whole descriptor, and
// each block alone. The layout (gravity, floor, walls) comes from hs::EstimateLayout on the
// frame's depth, once, outside the timing.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "lib/core/proto_text.h"
#include "lib/features/scene_descriptors.h"
#include "lib/geometry/layout.h"
#include "lib/synth/generator.h"

namespace {

const hs::SceneInput& Frame() {
  static const hs::SceneInput frame = [] {
    holiscene::SynthConfig config;
    if (!hs::ParseTextProtoFile(std::string(HS_SOURCE_DIR) + "/configs/synth/nyu-like.pbtxt",
                                &config)
             .ok())
      std::abort();
    auto data = hs::GenerateFrame(config, 7);
    if (!data.ok()) std::abort();
    hs::SceneInput in;
    in.rgb = cv::Mat(data->height, data->width, CV_8UC3, data->rgb.data()).clone();
    in.depth = cv::Mat(data->height, data->width, CV_32FC1, data->depth.data()).clone();
    const auto& k = data->truth.camera().intrinsics();
    in.camera = {k.fx(), k.fy(), k.cx(), k.cy(), k.width(), k.height()};
    hs::DepthImage depth{data->width, data->height, data->depth};
    auto layout = hs::EstimateLayout(depth, in.camera, hs::LayoutOptions{}, std::nullopt);
    if (!layout.ok()) std::abort();
    in.room_from_camera = layout->room_from_camera;
    in.floor_height = layout->floor_height;
    in.floor_found = layout->floor_found;
    for (const hs::WallPlane& wall : layout->walls) in.walls.emplace_back(wall.normal, wall.offset);
    return in;
  }();
  return frame;
}

void Run(benchmark::State& state, const hs::SceneDescriptorOptions& options) {
  const hs::SceneInput& in = Frame();
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  if (!hs::ComputeSceneDescriptor(in, options).ok()) {  // also builds the Gabor bank
    state.SkipWithError("descriptor failed");
    cv::setNumThreads(threads);
    return;
  }
  for (auto _ : state) benchmark::DoNotOptimize(hs::ComputeSceneDescriptor(in, options));
  cv::setNumThreads(threads);
  state.counters["values"] = static_cast<double>(hs::SceneDescriptorNames(options).size());
}

void BM_SceneDescriptor(benchmark::State& state) { Run(state, {}); }
BENCHMARK(BM_SceneDescriptor)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// One block alone: 0 gist, 1 hog (grey), 2 hog (depth), 3 colour, 4 depth + room.
void BM_SceneDescriptorBlock(benchmark::State& state) {
  hs::SceneDescriptorOptions o;
  const int block = static_cast<int>(state.range(0));
  o.gist = block == 0;
  o.hog_rgb = block == 1;
  o.hog_depth = block == 2;
  o.colour = block == 3;
  o.depth_histogram = o.room = block == 4;
  static const char* const kNames[] = {"gist", "hog_rgb", "hog_depth", "colour", "depth_room"};
  state.SetLabel(kNames[block]);
  Run(state, o);
}
BENCHMARK(BM_SceneDescriptorBlock)->DenseRange(0, 4)->Unit(benchmark::kMillisecond);

}  // namespace
