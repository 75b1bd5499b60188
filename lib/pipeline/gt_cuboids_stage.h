// Stage "gt-cuboids" (hs-extract gt-cuboids): a ground-truth cuboid for every annotated object
// of every frame (holiscene.FrameTruth), in the frame's estimated room frame.
//
// Objects are the pairs (label, instance) of a frame's label and instance maps (a label map
// without instances, like NYU's label13 files, gives one object per 8-connected component of a
// label); raw names become classes through the class map, and layout names (floor, wall,
// ceiling) and unmapped names are not objects. Each object's pixels with a measured depth (the
// raw depth where the source has one) go to 3D in the room frame and lib/geometry/cuboid_fit
// fits the box; objects touching the image border are flagged `truncated`.
//
// What the camera cannot see is completed only where the depth allows it: a box whose bottom
// is above the floor is extended down to it unless something else is seen under it (it stands
// on that) or the space between is seen empty, and a box whose side is near and square to a wall
// is extended to the wall unless the gap is seen empty (gt_cuboids.floor_snap_m, wall_snap_m,
// max_free_fraction). "Seen empty" means sample points of the gap lie in front of the depth the
// sensor measured along their rays. Each object also gets `occluded_fraction`, the part of its
// mask's outline cut off by a nearer surface or the image border; above
// gt_cuboids.max_occluded_fraction it is `difficult`. Too small or badly fitted objects are
// kept but marked `ignored`; ignored and difficult objects are left out of evaluation, as the
// authors' release left out its difficult and badly annotated ones. Sources that give 3D boxes
// (SUN RGB-D) keep them, moved from the source's upright frame into the estimated room frame.
// Reads: dataset, layout. Thread-safety: as RunPerFrameStage.
#pragma once

#include "lib/pipeline/stage_context.h"

namespace hs {

inline constexpr int kGtCuboidsCodeVersion = 5;

StatusOr<StageKey> GtCuboidsStageKey(const StageContext& context);
StatusOr<StageRunSummary> RunGtCuboidsStage(const StageContext& context);

}  // namespace hs
