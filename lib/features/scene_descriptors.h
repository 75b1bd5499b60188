// The global scene descriptor: one fixed-length vector per RGB-D frame, the input of the
// scene-appearance unary (Lin et al. 2013, Sec. 4.1), after Xiao et al.'s SUN baseline (GIST,
// spatial-pyramid HOG, colour histograms) plus what depth and the room layout add. Blocks, in
// this order (each can be switched off; the defaults give 1251 values):
//
//  gist   GIST (Oliva & Torralba): the grey image resized to gist_image_size^2 (aspect not
//         kept, so the whole frame is seen), its range stretched to [0, 255], log(1 + I),
//         whitened and locally contrast-normalised (LMgist's prefilter: I - G*I divided by
//         0.2 + sqrt(G*(I - G*I)^2), G a Gaussian of gist_prefilter_cycles cycles per image),
//         then LMgist's Gabor bank (gist_scales x gist_orientations filters, peak frequency
//         0.3 / 1.85^s cycles per pixel, orientation o at o * 180 / gist_orientations degrees,
//         o0 = horizontal frequency = vertical stripes, angles counter-clockwise on screen) on
//         the mirror-padded image; the mean response magnitude over a gist_grid^2 grid of
//         cells. The filters have no DC response, so a blank image gives exactly 0. Values
//         are magnitudes of contrast-normalised responses, typically 0.002 to 0.2. Defaults:
//         4 x 8 x 16 = 512 values, "gist.s<scale>.o<orientation>.c<cell>", cells row-major.
//  hog    Histograms of oriented gradients on a spatial pyramid, on the grey image ("rgb",
//         grey in [0, 1]) and on log depth ("depth": the log of the mean valid depth of each
//         block, valid when half the block is; no gradient next to an invalid pixel), both at
//         1 / hog_downsample of the frame:
//         central-difference gradients, hog_bins unsigned orientation bins (bin b centred at
//         b * 180 / hog_bins degrees, b0 = horizontal gradient = vertical edges; votes are the
//         magnitude, shared linearly between the two nearest bins) summed on a hog_cells^2
//         grid; every 2x2 block of cells L2-normalised (with a floor against amplifying
//         noise) and clipped at hog_clip, a cell's value the mean over the blocks that hold
//         it (Felzenszwalb-style); pyramid level l (1x1, 2x2, 4x4, ...) averages the cells of
//         each of its regions. Values in [0, hog_clip]. Defaults: 12 x (1 + 4 + 16) = 252
//         values per image, "hog.<rgb|depth>.l<level>.c<region>.o<bin>".
//  colour CIE L*a*b* histograms of the frame averaged over colour_downsample^2 blocks: the
//         three marginals (L* over [0, 100], a* and b* over +-colour_ab_range, values
//         outside clamped; colour_marginal_bins each, linear soft binning) and a coarse joint
//         histogram (colour_joint_l_bins x colour_joint_ab_bins^2, trilinear soft binning).
//         Each histogram sums to 1. Defaults: 3 x 16 + 4 x 6 x 6 = 192 values,
//         "colour.<l|a|b>.<bin>", "colour.lab.<l>.<a>.<b>".
//  depth  Histogram of log depth over [min_depth_m, max_depth_m] (outside clamped; linear soft
//         binning) of the pixels sampled every depth_stride pixels, as fractions of all
//         sampled pixels, then the fraction with no depth: the block sums to 1. Defaults: 16 + 1
//         values, "depth.log.<bin>", "depth.missing".
//  room   Layout statistics, in the room frame, from the same sampled pixels (metres, radians,
//         counts, fractions; unnormalised, the learner standardises):
//           room.floor_found          1 when the floor was found, else 0
//           room.camera_height        -floor_height; fallback_camera_height_m without a floor
//           room.camera_pitch         camera forward axis above the horizontal, radians
//           room.camera_roll          camera x axis above the horizontal, radians
//           room.num_walls            walls given
//           room.wall_distance.<k>    the wall_slots nearest walls' distances, ascending; a
//                                     missing wall takes the 95th percentile of the points'
//                                     horizontal distance (the room reaches at least that
//                                     far), 0 with no depth
//           room.horizontal_distance.p<q>  percentiles q = 5, 25, 50, 75, 95 of the points'
//                                     horizontal distance from the camera; 0 with no depth
//           room.height.<bin>         histogram of the points' heights above the floor (the
//                                     fallback floor without one), height_bins bins of
//                                     height_bin_m from 0 (outside clamped; linear soft
//                                     binning), fractions summing to 1; 0 with no depth
//         Defaults: 5 + 4 + 5 + 12 = 26 values.
//
// Every value is finite for any valid input, including a frame with no depth at all (the
// depth-derived values are then 0, depth.missing is 1 and the camera height is the fallback).
// Deterministic: no randomness; the same input gives bit-identical output.
// Thread-safety: ComputeSceneDescriptor is reentrant. The first call with given GIST options
// builds that Gabor filter bank (about 10 ms) and caches it for the process (behind a mutex,
// immutable once built); calls may run concurrently.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "lib/core/status.h"
#include "lib/geometry/point_cloud.h"

namespace hs {

// One frame and its room layout (lib/geometry/layout.h's conventions: the room frame has +z up
// and the camera centre at its origin).
struct SceneInput {
  cv::Mat rgb;        // CV_8UC3, R, G, B order, full resolution (640 x 480 for NYU)
  cv::Mat depth;      // CV_32FC1, metres, hole-filled; 0 (or NaN, or < 0) = missing; same size
  Intrinsics camera;  // of the depth image; its size must be the images' size
  // Rotation taking camera-frame vectors to the room frame (p_room = R * p_cam).
  Eigen::Matrix3d room_from_camera = Eigen::Matrix3d::Identity();
  // The floor is the room-frame plane z = floor_height (< 0 when found); not read without it.
  double floor_height = 0.0;
  bool floor_found = false;
  // Walls n . p = offset: n a unit horizontal normal pointing into the room, -offset > 0 the
  // camera's distance to the wall, metres.
  std::vector<std::pair<Eigen::Vector3d, double>> walls;
};

struct SceneDescriptorOptions {
  // --- gist
  bool gist = true;  // compute the GIST block. Default true.
  // Side of the square grey image the filters run on. Pixels, in [32, 512], a multiple of
  // gist_grid. Default 128.
  int gist_image_size = 128;
  // Mirror padding on each side against the FFT's wrap-around. Pixels, in
  // [0, gist_image_size / 2]. Default 16.
  int gist_boundary_px = 16;
  // Gabor scales (peak 0.3 / 1.85^s cycles per pixel) and orientations per scale. Counts, in
  // [1, 6] and [1, 16]. Defaults 4 and 8.
  int gist_scales = 4;
  int gist_orientations = 8;
  // Cells per side of the averaging grid. Count, in [1, 16]. Default 4.
  int gist_grid = 4;
  // Cut-off of the prefilter's Gaussian (LMgist's fc_prefilt). Cycles per image, in [1, 64].
  // Default 4.
  double gist_prefilter_cycles = 4.0;

  // --- hog
  bool hog_rgb = true;    // HOG of the grey image. Default true.
  bool hog_depth = true;  // HOG of log depth. Default true.
  // Both images are averaged down by this factor per side first. Pixels, in [1, 8]. Default 2.
  int hog_downsample = 2;
  // Unsigned orientation bins over [0, 180) degrees. Count, in [2, 36]. Default 12 (90 degrees,
  // the vertical gradient, is bin 6).
  int hog_bins = 12;
  // Pyramid levels: level l has 2^l x 2^l regions. Count, in [1, 5]. Default 3 (1, 4, 16).
  int hog_levels = 3;
  // Cells per side of the normalisation grid, a multiple of 2^(hog_levels - 1). Count, in
  // [1, 64]. Default 8.
  int hog_cells = 8;
  // Clipping of the normalised block values. Unitless, in (0, 1]. Default 0.2.
  double hog_clip = 0.2;
  // Floor of a block's norm, per pixel of the block: blocks with a mean gradient magnitude
  // well below it are damped rather than normalised. Grey levels in [0, 1] per pixel, and
  // log-depth units per pixel; finite, >= 0. Defaults 0.01 and 0.002.
  double hog_grey_floor = 0.01;
  double hog_depth_floor = 0.002;

  // --- colour
  bool colour = true;  // compute the colour block. Default true.
  // The frame is averaged over blocks of this many pixels per side first. Pixels, in [1, 16].
  // Default 4.
  int colour_downsample = 4;
  // Bins of each marginal histogram. Count, in [1, 64]. Default 16.
  int colour_marginal_bins = 16;
  // Bins of the joint histogram along L* and along each of a*, b*. Counts, in [1, 16].
  // Defaults 4 and 6.
  int colour_joint_l_bins = 4;
  int colour_joint_ab_bins = 6;
  // a* and b* are histogrammed over [-colour_ab_range, colour_ab_range]. CIELAB units, in
  // (0, 128]. Default 64.
  double colour_ab_range = 64.0;

  // --- depth and room
  bool depth_histogram = true;  // compute the depth block. Default true.
  bool room = true;             // compute the room block. Default true.
  // The depth and room blocks read every depth_stride-th pixel along both axes (the centre of
  // each depth_stride^2 block). Pixels, in [1, 16]. Default 4 (19200 samples at 640 x 480).
  int depth_stride = 4;
  // Bins of the log-depth histogram, and its range. Count, in [1, 64]; metres,
  // 0 < min < max, finite. Defaults 16, 0.5 and 10.
  int depth_bins = 16;
  double min_depth_m = 0.5;
  double max_depth_m = 10.0;
  // Camera height reported, and floor assumed for the height histogram, without a floor.
  // Metres, finite, > 0. Default 1.3 (a hand-held or tripod Kinect).
  double fallback_camera_height_m = 1.3;
  // Wall distances reported. Count, in [0, 16]. Default 4.
  int wall_slots = 4;
  // Height histogram: bins and bin size from the floor up. Count, in [1, 64]; metres, finite,
  // > 0. Defaults 12 and 0.25 (0 to 3 m).
  int height_bins = 12;
  double height_bin_m = 0.25;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

// The descriptor of one frame, SceneDescriptorNames(options).size() values. InvalidArgument
// naming the field for bad options, an image of the wrong type or size ("rgb", "depth"),
// intrinsics that are invalid or not for the images' size ("camera"), a room_from_camera that
// is not a rotation, a non-finite or non-negative floor_height with floor_found, or a wall
// whose normal is not unit and horizontal or whose offset is not finite and < 0
// ("walls[i].normal", "walls[i].offset").
StatusOr<std::vector<float>> ComputeSceneDescriptor(const SceneInput& input,
                                                    const SceneDescriptorOptions& options = {});

// The name of every value ComputeSceneDescriptor returns, in order (see the file comment), e.g.
// "gist.s0.o3.c5". Meaningful only for options that pass Check().
std::vector<std::string> SceneDescriptorNames(const SceneDescriptorOptions& options = {});

}  // namespace hs
