// Ranking features of a figure-ground segment, in the spirit of CPMC's (Carreira and
// Sminchisescu, PAMI 2012: graph, region and Gestalt properties), plus 3D ones from the depth and
// the room layout, after Lin et al. (ICCV 2013). The ranker (an SVR) learns from them how well a
// segment's cuboid will overlap an object.
//
// Thread-safety: pure functions; a SegmentScene is read-only once built.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "lib/core/status.h"
#include "lib/geometry/cuboid.h"

namespace hs {

// One frame on the proposal grid.
struct SegmentScene {
  cv::Mat boundary;  // CV_32FC1 gPb_rgbd in [0, 1]
  cv::Mat depth;     // CV_32FC1 metres (filled), 0 = none
  // CV_32FC3 room-frame point of each pixel with a measured depth; NaN elsewhere.
  cv::Mat points;
  // CV_32FC3 room-frame unit normal of each pixel; zero where there is none.
  cv::Mat normals;
  bool floor_found = false;
  double floor_height = 0;  // room frame, metres
  // Walls as n . p = offset, n horizontal, pointing into the room.
  std::vector<std::pair<Eigen::Vector3d, double>> walls;
};

// What the cuboid fit of a segment gave (see the proposals stage).
struct SegmentBox {
  bool has_cuboid = false;
  Cuboid cuboid;
  double inside_fraction = 0;  // of the fitted points
  int64_t num_points = 0;      // pixels with a measured depth
};

// What CPMC says about the segment.
struct SegmentCut {
  double lambda = 0;
  double energy = 0;
  double cut = 0;  // pairwise part of the energy
};

// The feature names, in the order ComputeSegmentFeatures writes them.
const std::vector<std::string>& SegmentFeatureNames();

// The features of the segment `mask` (CV_8UC1 on the scene's grid, nonzero = inside, at least
// one pixel). Errors: a mask of the wrong size or type, an empty mask.
StatusOr<std::vector<float>> ComputeSegmentFeatures(const SegmentScene& scene, const cv::Mat& mask,
                                                    const SegmentCut& cut, const SegmentBox& box);

}  // namespace hs
