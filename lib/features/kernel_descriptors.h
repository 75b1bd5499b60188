// Dense RGB-D kernel descriptors (KDES) pooled per superpixel: the features of the segmentation
// unary's superpixel classifier (Lin et al. 2013, Sec. 4.1, after X. Ren, L. Bo and D. Fox,
// "RGB-(D) scene labeling: features and algorithms", CVPR 2012, and L. Bo, X. Ren and D. Fox,
// "Kernel descriptors for visual recognition", NIPS 2010).
//
// A kernel descriptor of a square patch P is the finite map of a match kernel
//
//   F(P) = sum_{z in P} w(z) [k_p(z, X_p) (x) k_a(a(z), X_a)]
//
// with a(z) a pixel attribute, w(z) a pixel weight, k_p(z, X_p) the Gaussian position kernel of
// z's normalised position against a position_side x position_side basis and k_a(a(z), X_a) the
// Gaussian attribute kernel against an attribute basis. Positions: pixel (dx, dy) of a patch of
// side p sits at ((dx + 0.5) / p, (dy + 0.5) / p), position basis point (jx, jy) at
// ((jx + 0.5) / s, (jy + 0.5) / s) (s = position_side), k_p = exp(-position_gamma * |z - x|^2).
// F is position-major: entry (jy * s + jx) * attribute_size + c. The six types:
//
//   gradient        grey g = (0.299 R + 0.587 G + 0.114 B) / 255 in [0, 1]; its 3x3 Sobel
//                   gradient / 8 (grey levels per pixel); attribute the unit gradient vector
//                   against attribute_size unit vectors at angles 2 pi c / n (from image +x
//                   towards +y, down); weight the magnitude, normalised per patch:
//                   w = m / max(|m|_2 over the patch, weight_floor).
//   colour          RGB / 255 against a levels^3 grid (levels = attribute_size per channel,
//                   linspace(0, 1), entry (ir * n + ig) * n + ib); weight 1 / p^2.
//   lbp             the 8 bits "neighbour >= centre" of the 3x3 window (bit k for the
//                   neighbour (-1,-1), (0,-1), (1,-1), (1,0), (1,1), (0,1), (-1,1), (-1,0));
//                   the kernel exp(-attribute_gamma * hamming) over all 256 patterns is replaced
//                   by its kernel PCA under the training frames' weighted pattern frequencies
//                   (a 256 x attribute_size table in the model); weight the 3x3 window's
//                   standard deviation of g, normalised per patch as the gradient's (image
//                   border pixels weigh 0).
//   depth_gradient  the gradient descriptor on the depth in metres (weights in metres per
//                   pixel); pixels whose 3x3 window lacks depth weigh 0.
//   normal          the surface normal in the HEADING frame (below) against a basis of
//                   directions: up, down and rings of attribute_size azimuths at elevations
//                   +45, 0 and -45 degrees (3 n + 2 directions; azimuth 2 pi m / n from the
//                   heading +x towards +y); weight 1 / p^2 where the normal is valid.
//   depth_shape     the depth relative to the patch centre in units of the patch's metric
//                   width, (z - z_c) / (z_c p / fx), clipped to [-1, 1], against
//                   attribute_size points linspace(-1, 1); z_c is the mean depth of the patch's
//                   central 2x2 (or 1x1) pixels; weight 1 / p^2 where the depth is valid; a
//                   patch whose centre has no depth is all zero.
//
// The six types as built here: gradient, colour, lbp and depth_gradient follow kdes_2.0's
// gradient, colour and LBP kernel descriptors (smaller bases, see KdesOptions; kdes_2.0 takes
// gradients by derivative-of-Gaussian filters of sigma 0.8 full-resolution pixels, the 3x3
// Sobel's smoothing is a little wider); Ren et al.'s released NYU code computes only gradient,
// colour, depth gradient and spin images. The spin-image descriptor (angles and distances of the
// neighbours' normals relative to the centre's) becomes `normal`, a gravity-aligned normal
// histogram, which tells floor from wall from table top directly. No kernel-PCA /
// self-similarity depth descriptor was found in published code (the one recalled, Bo et al.'s
// IROS 2011 depth KPCA descriptor, takes the eigenvalues of the Gram matrix of a patch's 3D
// points); `depth_shape` is a linearised stand-in: a position-binned soft histogram of the depth
// relief around the patch centre, scale-free (in patch widths), of the same match-kernel form as
// the other five so that it is pooled and projected like them.
//
// Normals: z_u, z_v are the 5x5 Sobel derivatives / 128 of the depth (metres per pixel); the
// normal of the plane with those derivatives at pixel (u, v) is
// n ~ (fx z_u, fy z_v, -(z + (u - cx) z_u + (v - cy) z_v)) (exact for a plane; it faces the
// camera), valid where the 5x5 window has depth. The HEADING frame is the room frame turned
// about its up axis so that +x is the horizontal part of the optical axis (of the image's up
// direction, -y, when the camera looks within ~6 degrees of straight up or down) and +z is up:
// the room frame's yaw is arbitrary (the layout stage ties it to the dominant wall), the
// normal's elevation and its azimuth relative to the view are not. Walls facing the camera have
// normals near azimuth 180 degrees.
//
// Projection: the finite map is whitened by (K_p^-1/2 (x) K_a^-1/2) (the basis Gram matrices,
// eigenvalues floored at basis_whitening_floor times the largest; LBP's table is already
// whitened), so that F(P) . F(Q) approximates the match kernel K(P, Q) (Nystrom); the top
// projected_dims principal axes of the whitened training maps (PCA, centred) give
// y = projection F - offset, one D x L matrix with the whitening folded in (kdes_2.0 projects
// onto the Gram matrix's kernel-PCA axes instead; here the axes follow the data).
//
// Pooling (EMK with random Fourier features instead of a k-means codebook): per superpixel the
// mean, over the patches whose centre pixel lies in it, of phi(y) = sqrt(2 / R) cos(Omega y + b),
// Omega ~ N(0, 2 gamma I), b ~ U[0, 2 pi): E[phi(y) . phi(y')] = exp(-gamma |y - y'|^2). gamma =
// rff_gamma_scale / median |y - y'|^2 over random pairs of training descriptors (rff_gamma_scale
// itself when that median is 0, every training descriptor alike). A superpixel
// without a patch centre takes the patch whose centre is nearest its centroid. Mean pooling is
// additive: merged superpixels' features are the patch-count-weighted means of theirs.
//
// Patches: the grid of patch_side squares fully inside the image, `stride` apart, centred
// (KdesPatchGrid); a patch's centre pixel is (x0 + p / 2, y0 + p / 2) (the lower right of the
// four central pixels for even p).
//
// Arithmetic is float32 (single-threaded, in a fixed order): attribute maps by vectorised array
// expressions a row at a time, position pooling as separable strided sums (k_p factors into
// its x and y parts), projection and random features as two matrix products over all patches
// at once; the same model and frame give bit-identical features. LearnKdesModel draws from
// hs::FrameRng(seed, ...) per frame and type, so a model depends only on the seed, the frames
// and their order.
//
// Thread-safety: every function is reentrant. Per-pixel and per-patch scratch is thread_local
// and reused between calls (about 20 MB per thread that ever called in at 320x240 with the
// defaults, kept until the thread ends); models are plain values, share them freely.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "lib/core/status.h"
#include "lib/geometry/point_cloud.h"
#include "schemas/kdes.pb.h"

namespace hs {

// One frame at the working resolution (the boundary maps' grid, 320x240 for NYU's 640x480).
struct KdesFrame {
  cv::Mat rgb;        // CV_8UC3, R, G, B order
  cv::Mat depth;      // CV_32FC1 metres, hole-filled; 0 (or non-finite) = missing
  cv::Mat measured;   // CV_8UC1, nonzero where the sensor measured depth (raw); empty = depth > 0
  Intrinsics camera;  // of this grid (width and height are the images')
  // p_room = room_from_camera p_cam, room +z up, the camera at the origin. A rotation
  // (orthonormal to 1e-3, determinant +1).
  Eigen::Matrix3d room_from_camera = Eigen::Matrix3d::Identity();
  // Room-frame z of the floor, metres (< 0 for a camera above the floor). Finite. Default 0.
  double floor_height = 0.0;
};

// The six descriptor types (see the file comment), in the order of their features.
enum class KdesType { kGradient, kColour, kLbp, kDepthGradient, kNormal, kDepthShape };
inline constexpr int kNumKdesTypes = 6;
inline constexpr std::array<KdesType, kNumKdesTypes> kAllKdesTypes = {
    KdesType::kGradient,      KdesType::kColour, KdesType::kLbp,
    KdesType::kDepthGradient, KdesType::kNormal, KdesType::kDepthShape};

// "gradient", "colour", "lbp", "depth_gradient", "normal", "depth_shape".
std::string_view KdesTypeName(KdesType type);

// The settings of one descriptor type. The member defaults are overridden per type in
// KdesOptions; the per-type defaults are listed as "gradient / colour / lbp / depth gradient /
// normal / depth shape".
struct KdesTypeOptions {
  // Whether the type is computed and pooled. Default true.
  bool enabled = true;
  // The attribute basis' resolution: gradient types, orientations on the circle ([2, 64]);
  // colour, levels per channel ([2, 8]); lbp, columns of the kernel-PCA table ([1, 256]);
  // normal, azimuths per elevation ring ([1, 32], 3 n + 2 directions); depth_shape, points on
  // [-1, 1] ([2, 64]). Count. Defaults 12 / 3 / 16 / 12 / 8 / 9: orientations 30 degrees apart
  // (neighbours' kernel 0.26; kdes_2.0's 10x10 grid on [-1, 1]^2 spends most of its points off
  // the unit circle), 27 colours (gamma 5's width 0.32 spans a third of [0, 1]; kdes_2.0 has
  // 125), 26 directions 45 degrees apart (neighbours' kernel 0.31).
  int attribute_size = 12;
  // attribute_gamma of k_a = exp(-gamma |a - x|^2): units^-2 of the attribute (unit vectors,
  // RGB in [0, 1], per differing LBP bit (exp(-gamma * hamming)), patch widths). Finite, > 0.
  // Defaults 5 / 5 / 3 / 5 / 2 / 8 (kdes_2.0's for the first four; depth shape's width 0.25 is
  // its basis spacing).
  double attribute_gamma = 5.0;
  // Position basis side s (s x s points) and gamma on positions normalised to [0, 1]. Count in
  // [1, 8] and unitless, finite, > 0. Defaults 3 and 3 (kdes_2.0's gamma; its 5x5 basis is
  // nearly redundant: 3 eigenvalues hold 99.4% of the trace of gamma 3's 1-D Gram matrix over
  // the 8 pixels of a patch side, so 3x3 holds >= 98.8% in 2-D).
  int position_side = 3;
  double position_gamma = 3.0;
  // Gradient, depth gradient and lbp: the floor of the per-patch weight norm, in the weight's
  // units (see the file comment). Finite, > 0 for those types; ignored by the others. Default
  // 0.6 (see KdesOptions).
  double weight_floor = 0.6;
  // Projected dimension D, in [1, L] (L = s^2 times the attribute columns). Count. Defaults
  // 32 / 16 / 50 / 32 / 32 / 25 (see KdesOptions).
  int projected_dims = 50;
  // Random Fourier features R of the EMK pooling: the type's pooled feature dimension. Count
  // in [1, 4096]. Default 100.
  int rff_dims = 100;
  // rff gamma = rff_gamma_scale / (median squared distance of training descriptors). Unitless,
  // finite, > 0. Default 1.
  double rff_gamma_scale = 1.0;
};

struct KdesOptions {
  // Square patch side, pixels of the working grid, in [2, 64]. Default 8 (16 at NYU's full
  // resolution, kdes_2.0's and Ren et al.'s patch).
  int patch_side = 8;
  // Spacing of the dense patch grid, pixels, in [1, patch_side]. Default 3 (6 at full
  // resolution, between kdes_2.0's default grid of 8 and Ren et al.'s 2): 8190 patches at
  // 320x240, ~10 per superpixel of 100 pixels. Measured with a linear SVM on superpixels of
  // synthetic NYU-like frames (30 train, 15 test, 18 classes; pixel / mean class accuracy):
  // stride 4 0.522 / 0.313, stride 3 0.534 / 0.325 (stride 2 with D = 50: no better than 3);
  // cost on one core (bench/kdes_bench.cc, Release, no -march; median of 5 on a shared
  // 2.45 GHz EPYC): stride 4 89 ms a frame, 3 126 ms, 2 246 ms, against the 300 ms budget.
  int stride = 3;

  // Per type (see the file comment for the attributes and weights). Weight floors: kdes_2.0's
  // 0.8 (gradient and LBP on grey in [0, 1], depth gradient in metres; 16x16 patches at
  // 640x480) moved to the working grid by matching the fraction of patches whose norm is
  // floored (a step edge's norm shrinks by 1/sqrt(2) at half resolution, a texture's or a
  // slope's stays): on the five real NYU frames of shared/data/real the matched floors are 0.57
  // (gradient), 0.66 (depth gradient) and 0.59 (lbp), on 20 synthetic NYU-like frames 0.61,
  // 0.58 and 0.63; 0.6 for all three.
  // Projected dimensions: the smallest of {10, 16, 25, 32, 50, 64} keeping >= 98% of the
  // whitened maps' variance on the five real NYU frames (gradient 0.980, colour 0.988, lbp
  // 0.974 (0.987 needs 64), depth gradient 0.982, normal 0.981, depth shape 0.990); against D =
  // 50 for every type, they measured better (stride 3: 0.534 / 0.325 against 0.513 / 0.311 in
  // the experiment above) at 60% of the projection's cost. rff_dims 100 everywhere (50 measured
  // 0.517 / 0.315) and rff_gamma_scale 1 (0.5: 0.528 / 0.337, 2: 0.521 / 0.295).
  KdesTypeOptions gradient = {
      .attribute_size = 12, .attribute_gamma = 5.0, .weight_floor = 0.6, .projected_dims = 32};
  KdesTypeOptions colour = {.attribute_size = 3, .attribute_gamma = 5.0, .projected_dims = 16};
  KdesTypeOptions lbp = {
      .attribute_size = 16, .attribute_gamma = 3.0, .weight_floor = 0.6, .projected_dims = 50};
  KdesTypeOptions depth_gradient = {
      .attribute_size = 12, .attribute_gamma = 5.0, .weight_floor = 0.6, .projected_dims = 32};
  KdesTypeOptions normal = {.attribute_size = 8, .attribute_gamma = 2.0, .projected_dims = 32};
  KdesTypeOptions depth_shape = {.attribute_size = 9, .attribute_gamma = 8.0, .projected_dims = 25};

  // Patches drawn per training frame and type (without replacement; all when the frame has
  // fewer). Count in [1, 1000000]. Default 1000.
  int training_patches_per_frame = 1000;
  // Random pairs of training descriptors whose median squared distance sets each rff gamma.
  // Count in [1, 1000000]. Default 5000.
  int gamma_pairs = 5000;
  // Eigenvalues of the basis Gram matrices below this fraction of the largest are raised to it
  // before the inverse square root (whitening). Unitless, in (0, 1]. Default 1e-3.
  double basis_whitening_floor = 1e-3;

  const KdesTypeOptions& ForType(KdesType type) const;
  KdesTypeOptions& ForType(KdesType type);

  // OK, or InvalidArgument naming the first field out of range ("lbp: projected_dims: ...").
  Status Check() const;
};

// Learns the model once from training frames: the bases, LBP's table, per type the projection
// (whitened PCA of the training patches' finite maps) and the random Fourier features (Omega,
// b drawn from `seed`, gamma by the median heuristic). Deterministic for a given seed and input
// order. Errors (InvalidArgument): bad options ("options: ..."), no frames, a bad frame
// ("frames[3]: depth: ..."), a frame too small for one patch.
StatusOr<holiscene::KernelDescriptorModel> LearnKdesModel(std::span<const KdesFrame> frames,
                                                          const KdesOptions& options,
                                                          uint64_t seed);

// InvalidArgument naming the field ("model: types[2]: projection: ...") when the model is
// inconsistent: a version other than 1, a bad patch geometry, a repeated or unknown type,
// sizes that disagree, a non-finite value.
Status ValidateKdesModel(const holiscene::KernelDescriptorModel& model);

// The dense patch grid of an image: patch (col, row) has its top-left pixel at (origin_x +
// col * stride, origin_y + row * stride), index row * cols + col.
struct KdesPatchGrid {
  int cols = 0;
  int rows = 0;
  int origin_x = 0;
  int origin_y = 0;
  int stride = 0;
  int side = 0;

  int size() const { return cols * rows; }
  // The patch's centre pixel (x0 + side / 2, y0 + side / 2).
  cv::Point CentrePixel(int index) const {
    return {origin_x + (index % cols) * stride + side / 2,
            origin_y + (index / cols) * stride + side / 2};
  }
};

// cols = (width - side) / stride + 1 (0 when width < side), likewise rows; the grid is centred:
// origin_x = (width - side - (cols - 1) * stride) / 2.
KdesPatchGrid MakeKdesPatchGrid(int width, int height, int side, int stride);

// What ComputeDenseKernelDescriptors returns of each patch.
enum class KdesStage {
  kFiniteMap,       // F, L values (before whitening and projection)
  kProjected,       // y = projection F - offset, D values
  kRandomFeatures,  // phi(y), R values
};

struct DenseKernelDescriptors {
  KdesPatchGrid grid;
  int dims = 0;               // values per patch
  std::vector<float> values;  // grid.size() x dims, row-major
};

// The dense descriptors of one type, for tests and inspection. InvalidArgument for an invalid
// model, a type the model lacks ("type: ..."), a bad frame, a frame smaller than one patch.
StatusOr<DenseKernelDescriptors> ComputeDenseKernelDescriptors(
    const holiscene::KernelDescriptorModel& model, KdesType type, const KdesFrame& frame,
    KdesStage stage);

struct SuperpixelFeatures {
  int count = 0;              // superpixels
  int dims = 0;               // values per superpixel (SuperpixelFeatureNames().size())
  std::vector<float> values;  // count x dims, row-major
};

// Milliseconds, added to (not reset) by each call, so that callers can sum over frames.
struct KdesTimings {
  double check_ms = 0;    // validating the model, frame and labels
  double maps_ms = 0;     // shared per-pixel planes (grey, gradients, normals, LBP) and the
                          // finite maps of all types
  double project_ms = 0;  // projection and random Fourier features of all types
  double pool_ms = 0;     // EMK means per superpixel
  double stats_ms = 0;    // region statistics
  // Per type (kAllKdesTypes order): its finite maps, projection and pooling.
  std::array<double, kNumKdesTypes> type_ms{};
};

// The region statistics appended after the pooled descriptors, in this order (x, y normalised
// by the image width and height, pixel centres at (x + 0.5) / width):
//   area_fraction           pixels / image pixels
//   centroid_x, centroid_y  mean normalised position
//   x_min, x_max, y_min, y_max  bounding box, normalised (the extreme pixel centres)
//   depth_mean, depth_std   of the (filled) depth over pixels with depth, metres
//   missing_depth_fraction  pixels not measured (KdesFrame::measured, or depth <= 0)
//   height_mean, height_min, height_max  room-frame height above the floor of pixels with
//                           depth, metres
//   normal_up_mean, normal_up_std  the up component of the valid normals
// Depth, height and normal statistics are 0 for a superpixel without such pixels.
inline constexpr int kNumKdesRegionStats = 15;
const std::array<std::string_view, kNumKdesRegionStats>& KdesRegionStatNames();

// Per superpixel the enabled types' EMK vectors (model order) followed by the region
// statistics. labels: CV_32SC1 of the frame's size, values in [0, count). Errors
// (InvalidArgument): an invalid model ("model: ..."), a bad frame ("rgb: ...", "depth: ...",
// "measured: ...", "camera: ...", "room_from_camera: ...", "floor_height: ..."), bad labels
// ("labels: ..."), count < 1 or above the pixel count ("count: ..."), a frame smaller than one
// patch.
StatusOr<SuperpixelFeatures> ComputeSuperpixelFeatures(
    const holiscene::KernelDescriptorModel& model, const KdesFrame& frame, const cv::Mat& labels,
    int count, KdesTimings* timings = nullptr);

// The names of ComputeSuperpixelFeatures' columns: "<type>.<index>" for the pooled features
// (e.g. "normal.17"), then "region.<stat>".
std::vector<std::string> SuperpixelFeatureNames(const holiscene::KernelDescriptorModel& model);

}  // namespace hs
