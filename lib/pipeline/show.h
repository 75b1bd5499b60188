// hs-show's picture of one frame: the RGB with the ground-truth cuboids drawn as projected
// wireframes coloured by class and named, the depth as a colour map, and a top-down view of the
// room (walls, floor extent of the points, cuboid footprints, the camera and its field of view).
// Draws what the store has: the cuboids and the top view need the layout and gt-cuboids stages.
// Thread-safety: pure over the store.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "lib/pipeline/stage_context.h"

namespace hs {

StatusOr<cv::Mat> RenderFrameView(const StageContext& context, const std::string& frame_id);

// hs-show --boundaries: the frame's RGB at the boundaries' working size beside gPb_rgb,
// gPb_depth and gPb_rgbd (white = boundary probability 1), each named. Needs the boundaries
// stage.
StatusOr<cv::Mat> RenderBoundaryView(const StageContext& context, const std::string& frame_id);

// hs-show --candidates K: the frame with its first K candidates (after suppression) as
// wireframes, each named by its rank and its 3D IoU with the best-matching evaluated
// ground-truth cuboid (drawn in white), beside their segments. Needs the candidates stage.
StatusOr<cv::Mat> RenderCandidateView(const StageContext& context, const std::string& frame_id,
                                      int k);

// hs-show --detections CONFIG --k K (and hs-report's gallery): the frame's RGB (BGR, the
// frame's size) with its ground-truth cuboids (those RenderFrameView draws, thin, in their class
// colours) and the CRF's labeled detections of the "candidates" configuration `configuration`
// at K = `k` (crf-scores: the LabelsAtK whose k is `k`), by the configuration's decision rule
// (CrfModel.decision: its MAP detections, or its hypotheses whose max-marginal margin reaches the
// model's threshold, as hs-eval detect counts them). Each detection is a wireframe in its
// class colour with its class name on a tag: solid on a green tag when a true positive (3D IoU
// >= features.match_iou, 0.5 by default, with an evaluated ground-truth cuboid of its class, as
// hs-eval detect counts), dashed on a red tag when a false positive; a legend sits bottom left
// and the TP / FP counts on top. Background-labeled candidates are not drawn.
// InvalidArgument for an unknown or "truth" configuration (naming those on candidates) or a K
// the scores do not hold (naming those they do); NotFound when the frame was not scored.
StatusOr<cv::Mat> RenderDetectionView(const StageContext& context, const std::string& frame,
                                      const std::string& configuration, int k);

// A fixed, distinct colour per class id (BGR), so pictures of different frames agree.
cv::Scalar ClassColor(int class_id);

}  // namespace hs
