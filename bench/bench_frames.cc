// Synthetic working frames for the comparison tools. See bench_frames.h.
#include "bench/bench_frames.h"

#include <opencv2/imgproc.hpp>

#include "lib/boundary/gpb.h"
#include "lib/core/proto_text.h"
#include "lib/pipeline/boundary_stage.h"
#include "lib/synth/generator.h"

namespace hs::bench {

StatusOr<WorkingFrame> MakeWorkingFrame(int index, bool with_gpb) {
  holiscene::SynthConfig config;
  HS_RETURN_IF_ERROR(
      ParseTextProtoFile(std::string(HS_SOURCE_DIR) + "/configs/synth/nyu-like.pbtxt", &config));
  HS_ASSIGN_OR_RETURN(SynthFrameData data, GenerateFrame(config, index));
  constexpr int kFactor = 2;  // boundaries.downsample's default
  WorkingFrame f;
  const cv::Mat rgb(data.height, data.width, CV_8UC3, data.rgb.data());
  cv::resize(rgb, f.rgb, cv::Size(data.width / kFactor, data.height / kFactor), 0, 0,
             cv::INTER_AREA);
  f.filled = ShrinkDepth(DepthImage{data.width, data.height, data.depth}, kFactor);
  f.measured = ShrinkDepth(DepthImage{data.width, data.height, data.raw_depth}, kFactor);
  {
    cv::Mat grey, gx, gy, mag;
    cv::cvtColor(f.rgb, grey, cv::COLOR_RGB2GRAY);
    grey.convertTo(grey, CV_32FC1, 1.0 / 255.0);
    cv::Sobel(grey, gx, CV_32F, 1, 0);
    cv::Sobel(grey, gy, CV_32F, 0, 1);
    cv::magnitude(gx, gy, mag);
    double max = 0;
    cv::minMaxLoc(mag, nullptr, &max);
    f.grey_edges = mag / (max > 0 ? max : 1.0);
  }
  if (!with_gpb) return f;
  const holiscene::SynthFrameTruth& truth = data.truth;
  const auto& k = truth.camera().intrinsics();
  const GpbCamera camera{k.fx() / kFactor, k.fy() / kFactor, (k.cx() + 0.5) / kFactor - 0.5,
                         (k.cy() + 0.5) / kFactor - 0.5};
  GpbOptions options;
  HS_ASSIGN_OR_RETURN(BoundaryCues rgb_cues, ComputeRgbCues(f.rgb, options));
  HS_ASSIGN_OR_RETURN(BoundaryCues depth_cues, ComputeDepthCues(f.measured, camera, options));
  const cv::Mat orientation = DominantOrientation({&rgb_cues, &depth_cues});
  std::vector<double> w;
  double b = 0;
  DefaultCueWeights(static_cast<int>(rgb_cues.names.size()), &w, &b);
  HS_ASSIGN_OR_RETURN(cv::Mat p_rgb, CombineCues(rgb_cues, orientation, w, b));
  DefaultCueWeights(static_cast<int>(depth_cues.names.size()), &w, &b);
  HS_ASSIGN_OR_RETURN(cv::Mat p_depth, CombineCues(depth_cues, orientation, w, b));
  f.rgbd = 0.3 * p_rgb + 0.7 * p_depth;
  return f;
}

}  // namespace hs::bench
