// Base recall versus K: the fraction of ground-truth objects that at least one of a frame's
// first K ranked candidates covers, as in Lin, Fidler and Urtasun, "Holistic Scene
// Understanding for 3D Object Detection with RGBD cameras" (ICCV 2013), Fig. 4.
//
// An object is recalled at K when one of its frame's first K candidates (in the given rank
// order, rank 1 first) has IoU3d() with it strictly greater than `iou_threshold`. Per object the
// first rank at which that happens is found once (scanning the candidates in order), so the
// curve for every K is a cumulative histogram of those ranks. Candidates are matched to
// objects independently: one candidate may recall several objects (this is recall of the
// candidate pool, not detection, which would match one-to-one).
//
// Thread-safety: pure functions over borrowed inputs; safe to call concurrently.
#pragma once

#include <span>
#include <vector>

#include "lib/core/status.h"
#include "lib/geometry/cuboid.h"

namespace hs {

// One frame: the objects to evaluate and the frame's candidates, best first.
struct RecallFrame {
  std::vector<Cuboid> truth;              // ground-truth cuboids to be recalled
  std::vector<Cuboid> ranked_candidates;  // candidates in rank order (index 0 = rank 1)
};

struct RecallOptions {
  // A candidate recalls an object when their IoU3d is strictly greater than this. Unitless, in
  // [0, 1] (1 recalls nothing). Default 0.5.
  double iou_threshold = 0.5;

  // The curve is computed for K = 1 .. max_k. Count, >= 1. Default 50.
  int max_k = 50;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

// One ground-truth object's outcome.
struct ObjectRecall {
  int frame = 0;  // index into the frames given
  int index = 0;  // index into that frame's truth
  // Highest IoU3d over all the frame's candidates (not only the first max_k); 0 when none.
  double best_iou = 0.0;
  // Rank (1-based) of the first candidate with the highest IoU; -1 when there is no candidate.
  int best_rank = -1;
  // Rank (1-based) of the first candidate with IoU > iou_threshold, searched over all
  // candidates, so it may exceed max_k; -1 when no candidate recalls the object.
  int first_recalled_rank = -1;
};

struct RecallCurve {
  int frames = 0;   // frames given
  int objects = 0;  // ground-truth objects over all frames
  // True when there are no objects: then recall is all 0 (not NaN) and means nothing.
  bool no_objects = true;

  std::vector<int> k;           // 1, 2, ..., max_k
  std::vector<int> recalled;    // recalled[k - 1]: objects recalled within the first k
  std::vector<double> recall;   // recall[k - 1] = recalled[k - 1] / objects, in [0, 1]
  // Fraction recalled by any candidate at all (K = infinity); 0 when there are no objects.
  double recall_all_candidates = 0.0;

  // Mean number of candidates per frame, of all given and of at most max_k per frame; 0 for
  // no frames.
  double mean_candidates_per_frame = 0.0;
  double mean_candidates_per_frame_capped = 0.0;

  // Every object, frame by frame in input order.
  std::vector<ObjectRecall> per_object;
};

// The recall curve of `frames`. InvalidArgument when options fail Check(), or a cuboid fails
// ValidateCuboid(), naming it ("frames[3].ranked_candidates[12]: size.x is nan").
StatusOr<RecallCurve> ComputeBaseRecall(std::span<const RecallFrame> frames,
                                        const RecallOptions& options);

}  // namespace hs
