// Stages of the descriptors (hs-extract descriptors), in order:
//   "descriptor-model": one stage-level item @model (holiscene.KernelDescriptorModel), the
//     projections and random Fourier features of the six RGB-D kernel descriptors
//     (lib/features/kernel_descriptors.h), learned once on descriptors.train_frames training
//     frames (or another experiment's, descriptors.model_from);
//   "descriptors": per frame (holiscene.FrameDescriptors), every superpixel's pooled kernel
//     descriptors and region statistics (half precision) with its ground-truth segmentation
//     class, and the frame's global scene descriptor (lib/features/scene_descriptors.h).
// Reads: dataset, layout, superpixels (and the class map of gt_cuboids.class_map for the
// labels). Thread-safety: as RunPerFrameStage.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "lib/features/kernel_descriptors.h"
#include "lib/features/scene_descriptors.h"
#include "lib/pipeline/stage_context.h"
#include "schemas/unaries.pb.h"

namespace hs {

inline constexpr int kDescriptorModelCodeVersion = 2;  // 2: stride 3, per-type dimensions
inline constexpr int kDescriptorsCodeVersion = 2;

StatusOr<StageKey> DescriptorModelStageKey(const StageContext& context);
StatusOr<StageKey> DescriptorsStageKey(const StageContext& context);

// Runs both stages in order (each a cache hit when complete); returns the last's summary.
StatusOr<StageRunSummary> RunDescriptorStages(const StageContext& context);

// The superpixel rows of a stored FrameDescriptors, as float (count x dims). Corruption naming
// `where` when the sizes disagree.
StatusOr<std::vector<float>> DecodeDescriptorValues(const holiscene::FrameDescriptors& d,
                                                    const std::string& where);

// The key of the class map named by gt_cuboids.class_map (its content's fingerprint).
StatusOr<StageKey> ClassMapKey(const StageContext& context);

// Where one frame's descriptor time went, milliseconds.
struct DescriptorTimings {
  double prepare_ms = 0;
  KdesTimings kdes;
  double scene_ms = 0;
};

}  // namespace hs
