// Base recall versus K; see recall.h.
#include "lib/eval/recall.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>

#include "lib/geometry/iou3d.h"

namespace hs {

Status RecallOptions::Check() const {
  if (!(iou_threshold >= 0.0 && iou_threshold <= 1.0)) {
    return Status::InvalidArgument("RecallOptions.iou_threshold is " +
                                   std::to_string(iou_threshold) + ", want [0, 1]");
  }
  if (max_k < 1) {
    return Status::InvalidArgument("RecallOptions.max_k is " + std::to_string(max_k) +
                                   ", want >= 1");
  }
  return Status::OK();
}

StatusOr<RecallCurve> ComputeBaseRecall(std::span<const RecallFrame> frames,
                                        const RecallOptions& options) {
  HS_RETURN_IF_ERROR(options.Check());
  RecallCurve curve;
  curve.frames = static_cast<int>(frames.size());

  // first_recalled_at[r - 1]: objects first recalled at rank r, for r <= max_k.
  std::vector<int> first_recalled_at(options.max_k, 0);
  int recalled_anywhere = 0;
  int64_t total_candidates = 0, total_capped = 0;
  std::vector<RoomBox> candidate_boxes;

  for (size_t f = 0; f < frames.size(); ++f) {
    const RecallFrame& frame = frames[f];
    const std::string prefix = "frames[" + std::to_string(f) + "]";
    candidate_boxes.clear();
    for (size_t c = 0; c < frame.ranked_candidates.size(); ++c) {
      HS_RETURN_IF_ERROR(ValidateCuboid(frame.ranked_candidates[c],
                                        prefix + ".ranked_candidates[" + std::to_string(c) + "]"));
      candidate_boxes.push_back(BoundingRoomBox(frame.ranked_candidates[c]));
    }
    const int64_t num_candidates = static_cast<int64_t>(frame.ranked_candidates.size());
    total_candidates += num_candidates;
    total_capped += std::min<int64_t>(num_candidates, options.max_k);

    for (size_t t = 0; t < frame.truth.size(); ++t) {
      const Cuboid& truth = frame.truth[t];
      HS_RETURN_IF_ERROR(ValidateCuboid(truth, prefix + ".truth[" + std::to_string(t) + "]"));
      const RoomBox truth_box = BoundingRoomBox(truth);
      ObjectRecall object;
      object.frame = static_cast<int>(f);
      object.index = static_cast<int>(t);
      for (size_t c = 0; c < frame.ranked_candidates.size(); ++c) {
        const int rank = static_cast<int>(c) + 1;
        if (object.best_rank < 0) object.best_rank = rank;  // IoU 0 until something beats it
        if (Disjoint(truth_box, candidate_boxes[c])) continue;
        const double iou = IoU3d(truth, frame.ranked_candidates[c]);
        if (iou > object.best_iou) {
          object.best_iou = iou;
          object.best_rank = rank;
        }
        if (object.first_recalled_rank < 0 && iou > options.iou_threshold) {
          object.first_recalled_rank = rank;
        }
      }
      if (object.first_recalled_rank > 0) {
        ++recalled_anywhere;
        if (object.first_recalled_rank <= options.max_k) {
          ++first_recalled_at[object.first_recalled_rank - 1];
        }
      }
      curve.per_object.push_back(object);
    }
  }

  curve.objects = static_cast<int>(curve.per_object.size());
  curve.no_objects = curve.objects == 0;
  curve.k.resize(options.max_k);
  curve.recalled.resize(options.max_k);
  curve.recall.resize(options.max_k);
  int cumulative = 0;
  for (int k = 1; k <= options.max_k; ++k) {
    cumulative += first_recalled_at[k - 1];
    curve.k[k - 1] = k;
    curve.recalled[k - 1] = cumulative;
    curve.recall[k - 1] = curve.no_objects ? 0.0 : static_cast<double>(cumulative) / curve.objects;
  }
  curve.recall_all_candidates =
      curve.no_objects ? 0.0 : static_cast<double>(recalled_anywhere) / curve.objects;
  if (curve.frames > 0) {
    curve.mean_candidates_per_frame = static_cast<double>(total_candidates) / curve.frames;
    curve.mean_candidates_per_frame_capped = static_cast<double>(total_capped) / curve.frames;
  }
  return curve;
}

}  // namespace hs
