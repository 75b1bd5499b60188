// Synthetic NYU-like frames at the pipeline's working sizes, shared by the comparison tools of
// `make bench`: hs-synth's generator (configs/synth/nyu-like.pbtxt), shrunk by 2 as the
// boundaries stage does (320x240), with a gPb_rgbd map from lib/boundary/gpb.h's built-in cue
// weights (the bench experiment's boundaries row: no training frames).
// Thread-safety: reentrant.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "lib/core/status.h"

namespace hs::bench {

struct WorkingFrame {
  cv::Mat rgb;       // CV_8UC3 R, G, B at 320x240
  cv::Mat filled;    // CV_32FC1 metres, the filled depth shrunk (lib/pipeline ShrinkDepth)
  cv::Mat measured;  // CV_32FC1 metres, 0 = missing (the raw depth shrunk)
  cv::Mat rgbd;      // CV_32FC1 gPb_rgbd in [0, 1] (0.3 rgb + 0.7 depth)
  cv::Mat grey_edges;  // CV_32FC1 in [0, 1]: Sobel magnitude of the grey image, max-normalised
};

// Frame `index` (1-based) of the nyu-like synthetic set. `with_gpb` false skips the boundary
// maps (rgbd stays empty), which cost ~1 s.
StatusOr<WorkingFrame> MakeWorkingFrame(int index, bool with_gpb);

}  // namespace hs::bench
