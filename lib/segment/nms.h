// Non-maximum suppression (NMS) over scored object candidates, and the run-length encoded
// pixel masks region overlap is measured on.
//
// NMS is the greedy pass CPMC (Carreira & Sminchisescu) and Lin et al. (ICCV 2013) run over
// their ranked candidates: visit the candidates by score, highest first (ties broken by the
// lower index, so the result does not depend on the sort), and keep one unless it overlaps an
// already kept candidate by MORE than `threshold`; stop once `max_keep` are kept. Two overlap
// measures are offered:
//   - kRegionIoU: intersection over union of the candidates' 2D segments (pixel masks);
//   - kCuboidIoU3d: IoU3d() of the candidates' gravity-aligned cuboids (lib/geometry/iou3d.h).
// Pairs whose bounding boxes (pixel boxes of the masks, axis-aligned room boxes of the
// cuboids) do not overlap have overlap 0 and are never compared in full.
//
// RunLengthMask: a binary W x H mask as alternating run lengths over the raster order
// (row-major, pixel (x, y) at position y * W + x), the first run counting 0s (possibly zero
// long), the next 1s, and so on. Intersections are computed on the runs directly, by merging
// the run boundaries of the two masks, in O(number of runs).
//
// Thread-safety: value types and pure functions, safe to call concurrently. An OverlapFn
// passed in is called from the calling thread only.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <string_view>
#include <vector>

#include "lib/core/status.h"
#include "lib/geometry/cuboid.h"

namespace hs {

struct RunLengthMask {
  int width = 0;   // pixels, >= 0
  int height = 0;  // pixels, >= 0
  // Alternating run lengths, 0s first; every run >= 0 and their sum == width * height.
  // EncodeMask() writes no zero-length run other than (possibly) the first, and no runs at all
  // for a 0-pixel mask; every function here also accepts non-canonical runs.
  std::vector<int32_t> runs;
};

// Encodes `data` (width * height bytes, row-major, nonzero = inside). width * height must be
// below 2^31; negative sizes give an empty 0 x 0 mask.
RunLengthMask EncodeMask(const uint8_t* data, int width, int height);

// Writes width * height bytes (1 inside, 0 outside) to `out`. The mask must be valid
// (ValidateMask); runs past width * height are ignored.
void DecodeMask(const RunLengthMask& mask, uint8_t* out);

// InvalidArgument unless the sizes are >= 0, width * height < 2^31, every run is >= 0 and the
// runs sum to width * height. `field` names the mask in the message ("masks[4]").
Status ValidateMask(const RunLengthMask& mask, std::string_view field);

// Number of pixels inside.
int64_t MaskArea(const RunLengthMask& mask);

// Number of pixels inside both. Meant for masks of the same size (NonMaximumSuppression checks
// that); otherwise it counts over the raster positions both masks cover.
int64_t MaskIntersection(const RunLengthMask& a, const RunLengthMask& b);

// Intersection over union in [0, 1]; 0 when both masks are empty.
double MaskIoU(const RunLengthMask& a, const RunLengthMask& b);

// Inclusive pixel bounding box of a mask's inside; empty (x_min > x_max) for an empty mask.
struct PixelBox {
  int x_min = 0, y_min = 0;    // pixels, inclusive
  int x_max = -1, y_max = -1;  // pixels, inclusive
  bool empty() const { return x_min > x_max || y_min > y_max; }
};

// The bounding box, from the runs (a run over a row end spans the full width).
PixelBox MaskBoundingBox(const RunLengthMask& mask);

enum class NmsOverlap {
  kRegionIoU = 0,     // MaskIoU of NmsCandidates::masks
  kCuboidIoU3d = 1,   // IoU3d of NmsCandidates::cuboids
};

struct NmsOptions {
  // Which overlap measure decides suppression. Default kRegionIoU.
  NmsOverlap overlap = NmsOverlap::kRegionIoU;

  // A candidate is dropped when its overlap with a kept candidate is strictly greater than
  // this. Unitless IoU, in [0, 1]; 1 keeps everything. Default 0.5.
  double threshold = 0.5;

  // Stop after this many candidates are kept. Count, >= 0; 0 = no limit. Default 0.
  int max_keep = 0;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

// Borrowed views of the candidates' shapes; only the one the overlap measure needs is read.
struct NmsCandidates {
  // kRegionIoU: one mask per score, all of the same width and height.
  std::span<const RunLengthMask> masks = {};
  // kRegionIoU, optional: MaskBoundingBox() of each mask, precomputed by the caller; empty =
  // computed here. Wrong boxes give wrong answers (they are trusted, not checked).
  std::span<const PixelBox> mask_boxes = {};
  // kCuboidIoU3d: one cuboid per score, each passing ValidateCuboid().
  std::span<const Cuboid> cuboids = {};
};

// The kept candidates' indices, in visiting order (score descending, ties by index ascending).
// InvalidArgument for: options failing Check(); a NaN score ("scores[7] is NaN"; infinite
// scores are allowed); a mask or cuboid span whose size differs from the scores'; masks of
// different sizes or invalid runs ("masks[3]: ..."); an invalid cuboid ("cuboids[2]: ...");
// mask_boxes neither empty nor one per mask.
StatusOr<std::vector<int>> NonMaximumSuppression(std::span<const double> scores,
                                                 const NmsCandidates& candidates,
                                                 const NmsOptions& options);

// The overlap of candidates i and j (any symmetric measure), for other overlap measures.
using OverlapFn = std::function<double(int i, int j)>;

// The same greedy pass with a caller-supplied overlap (options.overlap is ignored). Errors as
// above for the options and the scores.
StatusOr<std::vector<int>> NonMaximumSuppression(std::span<const double> scores,
                                                 const OverlapFn& overlap,
                                                 const NmsOptions& options);

}  // namespace hs
