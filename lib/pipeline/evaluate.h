// hs-eval's measurements over a stage's stored results, against the truth an experiment names.
//   layout:  gravity angle error and floor height error per frame, against hs-synth's truth,
//            SUN RGB-D's Rtilt (gravity only) or NYU's camera_rotations_NYU.txt (gravity only).
//   gt-fit:  3D IoU of the fitted ground-truth cuboids against hs-synth's true cuboids, matched
//            by (label, instance), after moving the fitted boxes into the synthetic room frame
//            with the true camera pose.
// Thread-safety: each call reads the store in its own transactions.
#pragma once

#include <string>
#include <vector>

#include "lib/eval/boundary_benchmark.h"
#include "lib/eval/stats.h"
#include "lib/pipeline/stage_context.h"

namespace hs {

// Both measure the frames of the experiment's eval.split (default: the test split).
struct LayoutEvaluation {
  std::string split;            // the split measured
  int frames = 0;               // frames with a gravity truth
  int frames_with_floor = 0;    // of them, with a floor-height truth (synthetic)
  std::string truth;            // "synth", "rtilt", "nyu-rotations" or a mix joined by '+'
  SampleSummary gravity_error_deg;
  SampleSummary floor_error_m;  // |estimated - true| camera height above the floor
  std::vector<std::string> worst;  // the frames with the largest gravity errors, "id: 3.2 deg"
};

struct GtFitEvaluation {
  std::string split;
  int objects = 0;    // true objects matched to a fitted object neither ignored nor difficult
  int ignored = 0;    // fitted objects marked ignored (too small, badly fitted)
  int difficult = 0;  // fitted objects, not ignored, marked difficult (occluded, truncated)
  int unmatched = 0;  // true objects with no fitted object of the same (label, instance)
  SampleSummary iou;  // over `objects`
  SampleSummary iou_with_difficult;  // over `objects` and the difficult ones
  std::vector<std::string> worst;    // the worst fits among `objects`, "id class: IoU"
};

struct BoundaryEvaluation {
  std::string split;
  int frames = 0;     // frames with ground truth measured
  std::string truth;  // "instances+depth", "labels (partial)", or both joined by "+"
  // By detector: "rgb", "depth", "rgbd" (the stored gPb maps), "canny", "sobel" (baselines
  // computed in the same run on the same working-size frames).
  std::vector<std::pair<std::string, BoundaryScores>> scores;
};

StatusOr<LayoutEvaluation> EvaluateLayout(const StageContext& context);
StatusOr<GtFitEvaluation> EvaluateGtFit(const StageContext& context);

std::string ToJson(const LayoutEvaluation& e);
std::string ToJson(const GtFitEvaluation& e);
// BSDS-style boundary precision / recall of the boundaries stage (lib/eval/boundary_benchmark.h)
// over the eval split's frames with labels.
StatusOr<BoundaryEvaluation> EvaluateBoundaries(const StageContext& context);
std::string ToJson(const BoundaryEvaluation& e);

}  // namespace hs
