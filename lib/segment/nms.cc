// Greedy non-maximum suppression and run-length mask arithmetic; see nms.h.
#include "lib/segment/nms.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "lib/geometry/iou3d.h"

namespace hs {
namespace {

constexpr int64_t kMaxPixels = int64_t{1} << 31;

std::string Num(double value) {
  if (std::isnan(value)) return "NaN";
  return std::to_string(value);
}

bool MayOverlap(const PixelBox& a, const PixelBox& b) {
  if (a.empty() || b.empty()) return false;
  return !(a.x_max < b.x_min || b.x_max < a.x_min || a.y_max < b.y_min || b.y_max < a.y_min);
}

Status CheckScores(std::span<const double> scores) {
  for (size_t i = 0; i < scores.size(); ++i) {
    if (std::isnan(scores[i])) {
      return Status::InvalidArgument("NonMaximumSuppression: scores[" + std::to_string(i) +
                                     "] is NaN");
    }
  }
  return Status::OK();
}

// The greedy pass; `overlap(i, kept)` is the overlap of candidate i with kept candidate `kept`.
template <typename Overlap>
std::vector<int> GreedySuppress(std::span<const double> scores, const NmsOptions& options,
                                Overlap&& overlap) {
  std::vector<int> order(scores.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    if (scores[a] != scores[b]) return scores[a] > scores[b];
    return a < b;
  });
  std::vector<int> kept;
  for (int candidate : order) {
    if (options.max_keep > 0 && static_cast<int>(kept.size()) >= options.max_keep) break;
    bool suppressed = false;
    for (int other : kept) {
      if (overlap(candidate, other) > options.threshold) {
        suppressed = true;
        break;
      }
    }
    if (!suppressed) kept.push_back(candidate);
  }
  return kept;
}

}  // namespace

RunLengthMask EncodeMask(const uint8_t* data, int width, int height) {
  RunLengthMask mask;
  if (width < 0 || height < 0) return mask;
  mask.width = width;
  mask.height = height;
  const int64_t n = int64_t{width} * height;
  if (n == 0) return mask;
  uint8_t value = 0;
  int32_t run = 0;
  for (int64_t p = 0; p < n; ++p) {
    const uint8_t inside = data[p] != 0 ? 1 : 0;
    if (inside != value) {
      mask.runs.push_back(run);
      run = 0;
      value = inside;
    }
    ++run;
  }
  mask.runs.push_back(run);
  return mask;
}

void DecodeMask(const RunLengthMask& mask, uint8_t* out) {
  const int64_t n = int64_t{mask.width} * mask.height;
  int64_t p = 0;
  uint8_t value = 0;
  for (int32_t run : mask.runs) {
    const int64_t end = std::min<int64_t>(n, p + std::max(run, 0));
    std::fill(out + p, out + end, value);
    p = end;
    value ^= 1;
  }
  std::fill(out + p, out + n, uint8_t{0});
}

Status ValidateMask(const RunLengthMask& mask, std::string_view field) {
  const std::string where(field);
  if (mask.width < 0 || mask.height < 0) {
    return Status::InvalidArgument(where + ": size " + std::to_string(mask.width) + " x " +
                                   std::to_string(mask.height) + " is negative");
  }
  const int64_t n = int64_t{mask.width} * mask.height;
  if (n >= kMaxPixels) {
    return Status::InvalidArgument(where + ": " + std::to_string(n) +
                                   " pixels, want fewer than 2^31");
  }
  int64_t sum = 0;
  for (size_t i = 0; i < mask.runs.size(); ++i) {
    if (mask.runs[i] < 0) {
      return Status::InvalidArgument(where + ": runs[" + std::to_string(i) + "] is " +
                                     std::to_string(mask.runs[i]) + ", want >= 0");
    }
    sum += mask.runs[i];
  }
  if (sum != n) {
    return Status::InvalidArgument(where + ": runs sum to " + std::to_string(sum) + ", want " +
                                   std::to_string(mask.width) + " x " +
                                   std::to_string(mask.height) + " = " + std::to_string(n));
  }
  return Status::OK();
}

int64_t MaskArea(const RunLengthMask& mask) {
  int64_t area = 0;
  for (size_t i = 1; i < mask.runs.size(); i += 2) area += mask.runs[i];
  return area;
}

int64_t MaskIntersection(const RunLengthMask& a, const RunLengthMask& b) {
  const size_t na = a.runs.size(), nb = b.runs.size();
  size_t ia = 0, ib = 0;
  if (na == 0 || nb == 0) return 0;
  // Pixels left in the current run of each mask; run i counts 1s when i is odd.
  int64_t left_a = a.runs[0], left_b = b.runs[0];
  int64_t intersection = 0;
  while (ia < na && ib < nb) {
    const int64_t step = std::min(left_a, left_b);
    if ((ia & 1) && (ib & 1)) intersection += step;
    left_a -= step;
    left_b -= step;
    if (left_a == 0 && ++ia < na) left_a = a.runs[ia];
    if (left_b == 0 && ++ib < nb) left_b = b.runs[ib];
  }
  return intersection;
}

double MaskIoU(const RunLengthMask& a, const RunLengthMask& b) {
  const int64_t intersection = MaskIntersection(a, b);
  const int64_t union_area = MaskArea(a) + MaskArea(b) - intersection;
  if (union_area <= 0) return 0.0;
  return static_cast<double>(intersection) / static_cast<double>(union_area);
}

PixelBox MaskBoundingBox(const RunLengthMask& mask) {
  PixelBox box;
  if (mask.width <= 0) return box;
  box.x_min = mask.width;
  box.y_min = mask.height;
  int64_t p = 0;
  for (size_t i = 0; i < mask.runs.size(); ++i) {
    const int64_t run = std::max(mask.runs[i], 0);
    if ((i & 1) && run > 0) {
      const int64_t last = p + run - 1;
      const int first_row = static_cast<int>(p / mask.width);
      const int last_row = static_cast<int>(last / mask.width);
      box.y_min = std::min(box.y_min, first_row);
      box.y_max = std::max(box.y_max, last_row);
      if (first_row != last_row) {
        // Covers the end of one row and the start of the next.
        box.x_min = 0;
        box.x_max = mask.width - 1;
      } else {
        box.x_min = std::min(box.x_min, static_cast<int>(p % mask.width));
        box.x_max = std::max(box.x_max, static_cast<int>(last % mask.width));
      }
    }
    p += run;
  }
  if (box.y_max < 0) return PixelBox{};
  return box;
}

Status NmsOptions::Check() const {
  if (overlap != NmsOverlap::kRegionIoU && overlap != NmsOverlap::kCuboidIoU3d) {
    return Status::InvalidArgument("NmsOptions.overlap is " +
                                   std::to_string(static_cast<int>(overlap)) +
                                   ", not an NmsOverlap");
  }
  if (!(threshold >= 0.0 && threshold <= 1.0)) {
    return Status::InvalidArgument("NmsOptions.threshold is " + Num(threshold) +
                                   ", want [0, 1]");
  }
  if (max_keep < 0) {
    return Status::InvalidArgument("NmsOptions.max_keep is " + std::to_string(max_keep) +
                                   ", want >= 0 (0 = no limit)");
  }
  return Status::OK();
}

StatusOr<std::vector<int>> NonMaximumSuppression(std::span<const double> scores,
                                                 const OverlapFn& overlap,
                                                 const NmsOptions& options) {
  HS_RETURN_IF_ERROR(options.Check());
  HS_RETURN_IF_ERROR(CheckScores(scores));
  if (!overlap) return Status::InvalidArgument("NonMaximumSuppression: overlap is empty");
  return GreedySuppress(scores, options, [&](int i, int j) { return overlap(i, j); });
}

StatusOr<std::vector<int>> NonMaximumSuppression(std::span<const double> scores,
                                                 const NmsCandidates& candidates,
                                                 const NmsOptions& options) {
  HS_RETURN_IF_ERROR(options.Check());
  HS_RETURN_IF_ERROR(CheckScores(scores));
  const size_t n = scores.size();

  if (options.overlap == NmsOverlap::kRegionIoU) {
    const auto& masks = candidates.masks;
    if (masks.size() != n) {
      return Status::InvalidArgument("NonMaximumSuppression: " + std::to_string(masks.size()) +
                                     " masks for " + std::to_string(n) +
                                     " scores (region overlap needs one mask per score)");
    }
    for (size_t i = 0; i < n; ++i) {
      const std::string field = "masks[" + std::to_string(i) + "]";
      HS_RETURN_IF_ERROR(ValidateMask(masks[i], field).WithContext("NonMaximumSuppression"));
      if (masks[i].width != masks[0].width || masks[i].height != masks[0].height) {
        return Status::InvalidArgument(
            "NonMaximumSuppression: " + field + " is " + std::to_string(masks[i].width) + " x " +
            std::to_string(masks[i].height) + " but masks[0] is " +
            std::to_string(masks[0].width) + " x " + std::to_string(masks[0].height));
      }
    }
    std::vector<PixelBox> computed_boxes;
    std::span<const PixelBox> boxes = candidates.mask_boxes;
    if (boxes.empty()) {
      computed_boxes.reserve(n);
      for (const RunLengthMask& mask : masks) computed_boxes.push_back(MaskBoundingBox(mask));
      boxes = computed_boxes;
    } else if (boxes.size() != n) {
      return Status::InvalidArgument("NonMaximumSuppression: " + std::to_string(boxes.size()) +
                                     " mask_boxes for " + std::to_string(n) +
                                     " masks (want one per mask, or none)");
    }
    std::vector<int64_t> areas(n);
    for (size_t i = 0; i < n; ++i) areas[i] = MaskArea(masks[i]);
    return GreedySuppress(scores, options, [&](int i, int j) {
      if (!MayOverlap(boxes[i], boxes[j])) return 0.0;
      const int64_t intersection = MaskIntersection(masks[i], masks[j]);
      const int64_t union_area = areas[i] + areas[j] - intersection;
      return union_area > 0 ? static_cast<double>(intersection) / union_area : 0.0;
    });
  }

  const auto& cuboids = candidates.cuboids;
  if (cuboids.size() != n) {
    return Status::InvalidArgument("NonMaximumSuppression: " + std::to_string(cuboids.size()) +
                                   " cuboids for " + std::to_string(n) +
                                   " scores (3D overlap needs one cuboid per score)");
  }
  std::vector<RoomBox> boxes;
  boxes.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    HS_RETURN_IF_ERROR(ValidateCuboid(cuboids[i], "cuboids[" + std::to_string(i) + "]")
                           .WithContext("NonMaximumSuppression"));
    boxes.push_back(BoundingRoomBox(cuboids[i]));
  }
  return GreedySuppress(scores, options, [&](int i, int j) {
    if (Disjoint(boxes[i], boxes[j])) return 0.0;
    return IoU3d(cuboids[i], cuboids[j]);
  });
}

}  // namespace hs
