// Stage "features" (hs-extract features): per frame (holiscene.FrameUnaries), every unary the
// CRF reads, for each kept candidate (at most features.max_candidates, in the candidates' order)
// and for each evaluated ground-truth cuboid:
//   ranking       the ranker's predicted overlap, the score the candidates stage chose it by (on
//                 a training frame, of the ranker that never saw it); candidates only;
//   segmentation  the superpixel classifier's calibrated probabilities averaged over the
//                 cuboid's projected hull, weighted by each superpixel's pixels inside it (C + 1:
//                 entry 0 the background = floor + wall + ceiling + other, then the classes);
//   geometry      the per-class geometry SVMs' decision values on its 10 geometry features;
//   best_iou, true_class  against the frame's evaluated ground truth (features.match_iou);
// and per frame the scene SVMs' decision values t_u and sigma(t_u), and the superpixel pixel
// accuracy counts. Training frames are scored by the models of their own fold (never by a model
// that saw them: lib/pipeline/unary_models_stage.h), other frames by the whole split's. "@classes"
// names the columns.
// Reads: dataset, layout, superpixels, descriptors, proposals, candidates, gt-cuboids,
// unary-models. Thread-safety: as RunPerFrameStage.
#pragma once

#include <vector>

#include "lib/pipeline/stage_context.h"
#include "schemas/unaries.pb.h"

namespace hs {

inline constexpr int kFeaturesCodeVersion = 2;  // 2: ranking = the candidates' scores

StatusOr<StageKey> FeaturesStageKey(const StageContext& context);
StatusOr<StageRunSummary> RunFeaturesStage(const StageContext& context);

// Every frame of a complete features stage, in item order.
StatusOr<std::vector<holiscene::FrameUnaries>> ReadFeatureFrames(ArtifactStore& store,
                                                                 const StageKey& features);
// Corruption naming `where` unless the cuboid has C + 1 segmentation and C geometry scores.
Status CheckCuboidUnaries(const holiscene::CuboidUnaries& u, int classes, const std::string& where);

// The frames of `frames` that eval split `split` evaluates (InEvalSplit), in order.
std::vector<const holiscene::FrameUnaries*> EvalFrames(
    const std::vector<holiscene::FrameUnaries>& frames, const std::string& split);

}  // namespace hs
