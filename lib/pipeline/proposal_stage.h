// The proposal stages, in order:
//   "proposals" (hs-extract proposals): per frame, CPMC-RGBD segments (lib/segment/cpmc.h) on
//     the boundary maps' grid, on a superpixel-contracted graph, each with the cuboid fitted
//     around its points as the ground truth is fitted (lib/geometry/cuboid_fit.h, then the
//     completion of lib/pipeline/box_completion.h) and its ranking features
//     (lib/segment/segment_features.h). holiscene.FrameProposals; "@features" names the features.
//     Reads: dataset, layout, boundaries.
//   "ranker" (hs-train-ranker): "@model" (holiscene.RankerModel), an RBF SVR from a proposal's
//     features to its best 3D IoU with a ground-truth cuboid of its frame, trained on the
//     training split; C and gamma by cross-validation. Reads: proposals, gt-cuboids.
//   "candidates" (hs-extract candidates): per frame, every proposal with a cuboid scored by the
//     ranker, best first, and the ones left by non-maximum suppression
//     (holiscene.FrameCandidates). Reads: proposals, ranker.
// Thread-safety: as RunPerFrameStage.
#pragma once

#include "lib/pipeline/stage_context.h"
#include "lib/segment/nms.h"
#include "schemas/boundary.pb.h"
#include "schemas/dataset.pb.h"
#include "schemas/geometry.pb.h"
#include "schemas/proposals.pb.h"

namespace hs {

// Code versions, one per stage: bump a stage's when its algorithm changes.
inline constexpr int kProposalsCodeVersion = 1;
inline constexpr int kRankerCodeVersion = 2;  // 2: folds by whole frames, the C and gamma grid
inline constexpr int kCandidatesCodeVersion = 1;

StatusOr<StageKey> ProposalsStageKey(const StageContext& context);
StatusOr<StageKey> RankerStageKey(const StageContext& context);
StatusOr<StageKey> CandidatesStageKey(const StageContext& context);

// Each runs its stage (and none before it: the inputs must be complete); a cache hit when done.
StatusOr<StageRunSummary> RunProposalsStage(const StageContext& context);
StatusOr<StageRunSummary> RunRankerStage(const StageContext& context);
StatusOr<StageRunSummary> RunCandidatesStage(const StageContext& context);

// The ranker's SVR trained as the ranker stage trains it (the same rows, sampled the same way)
// but on `frames` only and with the given C and gamma: the ranker of one fold of the training
// frames, for out-of-fold ranking scores. The proposals and gt-cuboids stages must be complete.
// FailedPrecondition when the ranker comes from another experiment (ranker.model_from).
StatusOr<holiscene::SvmModel> TrainRankerOn(const StageContext& context,
                                            const std::vector<std::string>& frames, double c,
                                            double gamma);

// Where one frame's proposal time went, in milliseconds.
struct ProposalTimings {
  double prepare_ms = 0;      // decoding, shrinking, points and normals
  double superpixels_ms = 0;
  double models_ms = 0;       // CPMC: colour-depth k-means models and unaries
  double graph_ms = 0;        // CPMC: pairwise weights and their contraction
  double max_flow_ms = 0;     // CPMC: parametric min-cuts
  double select_ms = 0;       // deduplication and the per-frame cap
  double fitting_ms = 0;      // cuboid fits and completion
  double features_ms = 0;
  int64_t segments = 0;       // distinct CPMC segments before the cap
  int64_t proposals = 0;      // kept
};

// The proposals of one frame (what the proposals stage stores for it).
StatusOr<holiscene::FrameProposals> ComputeFrameProposals(
    const holiscene::Frame& frame, const holiscene::RoomLayout& layout,
    const holiscene::BoundaryMaps& maps, const holiscene::ExperimentConfig& experiment,
    ProposalTimings* timings = nullptr);

// A stored proposal's run-length mask on its frame's proposal grid.
RunLengthMask ProposalMask(const holiscene::FrameProposals& proposals,
                           const holiscene::Proposal& proposal);

// The proposal a stored candidate index names, checked: Corruption naming `where` (the
// candidates' key) when the index is out of range or the proposal has no cuboid.
StatusOr<const holiscene::Proposal*> CandidateProposal(const holiscene::FrameProposals& proposals,
                                                       int index, const std::string& where);

// The ground-truth cuboids a frame's candidates are measured against: objects with a cuboid that
// are neither ignored nor difficult.
std::vector<const holiscene::GroundTruthObject*> EvaluatedObjects(const holiscene::FrameTruth& truth);

}  // namespace hs
