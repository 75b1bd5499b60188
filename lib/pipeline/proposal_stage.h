// The proposal stages, in order:
//   "prerank-samples" and "prerank-model" (hs-extract proposals, first; when
//     proposals.prerank_frames > 0): on an even subset of the training frames every segment's
//     cheap features and its cuboid's best 3D IoU (holiscene.PrerankSamples), then "@model"
//     (holiscene.PrerankModel), the ridge regression that picks the segments the proposals fit.
//     Reads: dataset, layout, boundaries, gt-cuboids.
//   "proposals" (hs-extract proposals): per frame, CPMC-RGBD segments (lib/segment/cpmc.h) on
//     the boundary maps' grid, on a superpixel-contracted graph, each with the cuboid fitted
//     around its points as the ground truth is fitted (lib/geometry/cuboid_fit.h, then the
//     completion of lib/pipeline/box_completion.h) and its ranking features
//     (lib/segment/segment_features.h). holiscene.FrameProposals; "@features" names the features.
//     Reads: dataset, layout, boundaries (and the pre-ranker).
//   "ranker" (hs-train-ranker): "@model" (holiscene.RankerModel), an RBF SVR from a proposal's
//     features to its best 3D IoU with a ground-truth cuboid of its frame, trained on the
//     training split; C and gamma by cross-validation. With them, one model per fold of the
//     training frames ("@fold-K", ranker.folds; "@folds" the assignment), trained on the other
//     folds. Reads: proposals, gt-cuboids.
//   "candidates" (hs-extract candidates): per frame, every proposal with a cuboid scored by the
//     ranker, best first, and the ones left by non-maximum suppression
//     (holiscene.FrameCandidates). A training frame is scored by its fold's model, any other
//     frame by "@model": the candidates the CRF learns from are chosen as a test frame's are, by
//     a ranker that never saw them. Reads: proposals, ranker.
// Thread-safety: as RunPerFrameStage.
#pragma once

#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "lib/pipeline/stage_context.h"
#include "lib/segment/nms.h"
#include "lib/segment/segment_features.h"
#include "schemas/boundary.pb.h"
#include "schemas/dataset.pb.h"
#include "schemas/geometry.pb.h"
#include "schemas/proposals.pb.h"

namespace hs {

// Code versions, one per stage: bump a stage's when its algorithm changes.
inline constexpr int kProposalsCodeVersion = 2;  // 2: subframes, the pre-ranker
inline constexpr int kRankerCodeVersion = 3;  // 3: out-of-fold models
inline constexpr int kCandidatesCodeVersion = 2;  // 2: training frames by out-of-fold rankers

StatusOr<StageKey> PrerankSamplesStageKey(const StageContext& context);
// The pre-ranker model the proposals read (this experiment's, or proposals.prerank_model_from's);
// nullopt when proposals.prerank_frames is 0 and nothing is named.
StatusOr<std::optional<StageKey>> PrerankModelStageKey(const StageContext& context);
StatusOr<StageKey> ProposalsStageKey(const StageContext& context);
StatusOr<StageKey> RankerStageKey(const StageContext& context);
StatusOr<StageKey> CandidatesStageKey(const StageContext& context);

// The candidates stage's suppression from its config; InvalidArgument naming the field.
StatusOr<NmsOptions> CandidatesNmsOptions(const holiscene::CandidatesConfig& config);

// Each runs its stage (and none before it: the inputs must be complete); a cache hit when done.
StatusOr<StageRunSummary> RunProposalsStage(const StageContext& context);
StatusOr<StageRunSummary> RunRankerStage(const StageContext& context);
StatusOr<StageRunSummary> RunCandidatesStage(const StageContext& context);

// The ranker stage's item of the model that never saw fold `fold` of the training frames
// ("@fold-<fold>"; "@folds" says which frame is in which fold).
std::string RankerFoldItem(int fold);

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

struct ProposalOptions {
  // The pre-ranker: the cap (proposals.max_proposals) keeps the segments it scores highest;
  // null = the cap takes segments in turn from each CPMC problem.
  const holiscene::PrerankModel* prerank = nullptr;
  // No cap: every distinct segment gets its cuboid (the pre-ranker's training frames).
  bool keep_all = false;
  // When set, each output proposal's pre-ranker features are appended (PrerankFeatureNames).
  std::vector<std::vector<float>>* cheap_features = nullptr;
};

// The proposals of one frame (what the proposals stage stores for it).
StatusOr<holiscene::FrameProposals> ComputeFrameProposals(
    const holiscene::Frame& frame, const holiscene::RoomLayout& layout,
    const holiscene::BoundaryMaps& maps, const holiscene::ExperimentConfig& experiment,
    ProposalTimings* timings = nullptr, const ProposalOptions& options = {});

// What ComputeFrameProposals reads of one frame, read from the dataset, layout and
// boundaries stages.
struct ProposalInputs {
  holiscene::Frame frame;
  holiscene::RoomLayout layout;
  holiscene::BoundaryMaps maps;
};
Status ReadProposalInputs(ArtifactStore& store, const StageKey& dataset, const StageKey& layout,
                          const StageKey& boundaries, const std::string& item,
                          ProposalInputs* out);

// Every proposal's best 3D IoU with an evaluated truth of its frame (EvaluatedObjects; 0
// without a cuboid): the ranker's and the pre-ranker's target.
std::vector<double> ProposalBestIoUs(const holiscene::FrameProposals& fp,
                                     const holiscene::FrameTruth& truth);

// The pre-ranker's cheap features of a segment, from sums over its superpixels (no mask, no
// cuboid): their names, in order.
const std::vector<std::string>& PrerankFeatureNames();
// The pre-ranker's predicted 3D IoU of a segment from its features (PrerankFeatureNames order).
double PrerankScore(const holiscene::PrerankModel& model, std::span<const float> features);
// The ridge regression of the "prerank-model" stage over row-major `features` (one row of
// PrerankFeatureNames().size() per target) from `frames` frames. FailedPrecondition when there
// are fewer than 10 rows.
StatusOr<holiscene::PrerankModel> FitPrerankModel(std::span<const float> features,
                                                  std::span<const float> targets, int frames,
                                                  double l2);

// One frame on the proposal grid (the frame shrunk to the boundary maps' size, its measured
// points and normals in the room frame), for fitting boxes to masks as the proposals stage fits
// a segment's: e.g. to the ground-truth masks, the box a perfect segment would give.
class ProposalGrid {
 public:
  static StatusOr<ProposalGrid> Prepare(const holiscene::Frame& frame,
                                        const holiscene::RoomLayout& layout,
                                        const holiscene::BoundaryMaps& maps);
  int width() const;
  int height() const;
  // The box of `mask` (CV_8UC1, width() x height(), nonzero = inside); has_cuboid is false
  // when too few of its pixels have depth. Not thread-safe (one grid per thread).
  StatusOr<SegmentBox> FitBox(const cv::Mat& mask, const holiscene::ProposalsConfig& config);

 private:
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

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
