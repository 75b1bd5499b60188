// Stage "superpixels" (hs-extract superpixels): per frame, SLIC superpixels on colour, log depth
// and position (lib/segment/superpixels.h) on the boundary maps' grid, their seeds placed on
// gPb_rgbd minima (holiscene.FrameSuperpixels). They are the units the segmentation unary
// classifies; the proposals contract their min-cut graph onto a finer set of their own
// (proposals.superpixel_size), computed by the same function.
// Reads: dataset, boundaries. Thread-safety: as RunPerFrameStage.
//
// Also here, what the unary stages share about a frame on that grid: its colour, depth and
// camera, and its pixels' ground-truth segmentation classes.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "lib/geometry/point_cloud.h"
#include "lib/pipeline/class_map.h"
#include "lib/pipeline/stage_context.h"
#include "schemas/dataset.pb.h"
#include "schemas/unaries.pb.h"

namespace hs {

inline constexpr int kSuperpixelsCodeVersion = 1;

StatusOr<StageKey> SuperpixelsStageKey(const StageContext& context);
StatusOr<StageRunSummary> RunSuperpixelsStage(const StageContext& context);

// A stored frame's superpixel labels: CV_32SC1 width x height, values in [0, count). Corruption
// naming `where` when the PNG or its values do not match the message's size and count.
StatusOr<cv::Mat> DecodeSuperpixels(const holiscene::FrameSuperpixels& superpixels,
                                    const std::string& where);

// A frame shrunk to a grid `factor` times smaller: the colour by area averaging, the filled
// depth by ShrinkDepth (lib/pipeline/boundary_stage.h), `measured` where the sensor measured the
// depth at the block's centre pixel, and the camera of the grid.
struct GridFrame {
  int factor = 1;
  cv::Mat rgb;       // CV_8UC3, R, G, B
  cv::Mat depth;     // CV_32FC1 metres, 0 = missing
  cv::Mat measured;  // CV_8UC1, 1 = measured
  Intrinsics camera;
};
StatusOr<GridFrame> ShrinkFrame(const holiscene::Frame& frame, int width, int height);

// The segmentation classes of the unaries (holiscene.UnaryClasses.segmentation): 1..C the
// class map's objects, then floor, wall, ceiling and other; 0 = unlabeled.
struct SegmentationClasses {
  int num_objects = 0;
  int floor() const { return num_objects + 1; }
  int wall() const { return num_objects + 2; }
  int ceiling() const { return num_objects + 3; }
  int other() const { return num_objects + 4; }
  int count() const { return num_objects + 4; }  // classes, unlabeled excluded
  std::vector<std::string> names;                // count() names, class k is names[k - 1]
  std::vector<int> of_label;                     // source label id -> class (0 = unlabeled)
};
// From the class map and the dataset's @labels: an object class for names the map maps, floor /
// wall / ceiling for its layout names (by name; another layout name is "other"), "other" for
// every other name.
SegmentationClasses MakeSegmentationClasses(const ClassMapIndex& class_map,
                                            const holiscene::LabelNames& labels);

// Per grid pixel, the segmentation class of the block's centre pixel; an empty Mat when the
// frame has no labels. CV_16UC1.
StatusOr<cv::Mat> SegmentationLabelsOnGrid(const holiscene::Frame& frame,
                                           const SegmentationClasses& classes, int width,
                                           int height);

}  // namespace hs
