// Stage "gt-cuboids" (hs-extract gt-cuboids): a ground-truth cuboid for every annotated object
// of every frame (holiscene.FrameTruth), in the frame's estimated room frame.
//
// Objects are the pairs (label, instance) of a frame's label and instance maps (a label map
// without instances, like NYU's label13 files, gives one object per 8-connected component of a
// label); raw names become classes through the class map, and layout names (floor, wall,
// ceiling) and unmapped names are not objects. Each object's pixels with a measured depth (the
// raw depth where the source has one) go to 3D in the room frame and lib/geometry/cuboid_fit
// fits the box; objects touching the image border are flagged `truncated`. A box whose bottom
// is near the floor is extended to it, and one whose side is near and square to a wall is
// extended to the wall (gt_cuboids.floor_snap_m, wall_snap_m): the hidden parts of furniture are
// most often the lowest and the back. Too small or badly fitted objects are kept
// but marked `ignored`, as the paper did. Sources that give 3D boxes (SUN RGB-D) keep them,
// moved from the source's upright frame into the estimated room frame.
// Reads: dataset, layout. Thread-safety: as RunPerFrameStage.
#pragma once

#include "lib/pipeline/stage_context.h"

namespace hs {

inline constexpr int kGtCuboidsCodeVersion = 5;

StatusOr<StageKey> GtCuboidsStageKey(const StageContext& context);
StatusOr<StageRunSummary> RunGtCuboidsStage(const StageContext& context);

}  // namespace hs
