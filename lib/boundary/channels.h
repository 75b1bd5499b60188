// The quantised channels whose oriented histogram gradients make gPb's local cue, for colour
// and for depth: CIELab L, a, b and textons from an RGB image; log-depth and surface-normal
// direction from a depth image. Each is a BinnedChannel (see oriented_gradient.h), computed at
// whatever resolution it is given (the boundary stage works at 320x240, half of 640x480).
//
// Image conventions: RGB images are CV_8UC3 in R, G, B channel order (not OpenCV's usual BGR),
// sRGB-encoded. Depth images are CV_32FC1 in metres along the optical axis; a pixel is missing
// when its depth is 0, negative or not finite. Pixel (x, y) is column x of row y, x right,
// y down; camera coordinates are x right, y down, z forward (the optical axis).
//
// Missing depth is never filled in: a missing pixel gets valid = 0 in both depth channels (and
// so does a pixel whose normal cannot be estimated), and the oriented gradient leaves it out of
// both half-discs. A hole in an otherwise uniform surface therefore makes no edge at its border.
//
// Colour:
//  * Lab: OpenCV's 8-bit sRGB -> CIELab (D65) conversion, then uniform bins over L* in
//    [0, 100] and a*, b* over the sRGB gamut (a* in [-86, 98], b* in [-108, 95]). gPb's 25 bins
//    per channel and its histogram smoothing (0.1 of the range for L, 0.05 for a and b, i.e.
//    2.5 and 1.25 bins) are the defaults: the oriented gradient's cost grows with the bins that
//    occur together in a neighbourhood, and smooth colour regions occupy few of them.
//  * Textons: a filter bank on the grey image at two scales, its responses contrast-normalised
//    (Malik et al. 2001: F <- F log(1 + |F| / c) / |F|), clustered by k-means on a seeded
//    random sample of pixels, each pixel labelled by its nearest centre. The bank, per scale
//    sigma: Gaussian first derivatives at 4 orientations (0, 45, 90, 135 degrees), second
//    derivatives at the same 4 orientations, and the Laplacian of Gaussian (centre-surround),
//    all scale-normalised (sigma^k for order k). Steered filters are linear in the derivative
//    basis, so the bank's Euclidean distances are computed exactly from 6 numbers per scale
//    (sqrt2 Gx, sqrt2 Gy, Gxx, Gyy, sqrt2 Gxy, sqrt1.5 (Gxx + Gyy)), not 9: same clusters,
//    less work. Textons are learned per image: gPb's release assigns pixels to a universal
//    dictionary of 64 textons learned offline on BSDS (with a bank of elongated even and odd
//    filters); a per-image dictionary needs no training data and adapts to the scene, at the
//    cost of labels that are only comparable within one image (all the oriented gradient
//    needs). Default k = 32.
//
// Depth:
//  * Log-depth: bins uniform in ln z over [min_depth_m, max_depth_m] (depths outside are put in
//    the end bins), so a fixed bin width is a fixed RELATIVE depth step near and far (40 bins
//    over [0.4, 8] m: 7.8% per bin), the scale on which occlusion steps of indoor scenes are
//    alike; a depth camera's noise (~0.2% at 1 m, ~0.7% at 4 m for a structured-light sensor)
//    stays well inside a bin. Smoothed by 1 bin, so a step of under a bin still registers.
//  * Normals: the depth is smoothed by normalised convolution over valid pixels only (a
//    Gaussian of normal_smoothing_px; holes do not leak in), back-projected with the given
//    intrinsics, and the normal is the cross product of central differences normal_step_px
//    apart, turned to face the camera (n . p < 0). It is missing where any of the five raw
//    depths used is missing or where it is more than max_incidence_deg from the viewing ray
//    (grazing surfaces, and the slopes that smoothing makes across depth discontinuities).
//    Directions are quantised to the nearest of num_bins fixed directions spread evenly
//    (a Fibonacci lattice) over the hemisphere facing the camera (n_z < 0); normals of the
//    other hemisphere, which grazing views at the image periphery can give, go to the
//    nearest rim direction. The directions are fixed in the camera frame, so a plane keeps
//    one bin across the image.
//
// Cost at 320x240 on one core of the project's VM: Lab 0.4 ms, textons 15 ms (mostly the
// k-means distances: 10 Lloyd iterations on 4096 samples, then every pixel against 32
// centres), log-depth 0.3 ms, normals 3.3 ms (channels_test prints them).
//
// Thread-safety: all functions are reentrant (per-call scratch only); safe to call
// concurrently. Deterministic: the same input and options give bit-identical output.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "lib/boundary/oriented_gradient.h"
#include "lib/core/status.h"

namespace hs {

struct LabChannelOptions {
  // Bins of L* over [0, 100]. Count, in [2, 255]. Default 25 (gPb).
  int l_bins = 25;
  // Bins of a* over [-86, 98] and of b* over [-108, 95] (the sRGB gamut). Count, in [2, 255].
  // Default 25 each (gPb).
  int a_bins = 25;
  int b_bins = 25;
  // Histogram smoothing the channels ask for (BinnedChannel::smoothing_sigma_bins). Bins,
  // >= 0. Defaults 2.5 for L and 1.25 for a and b (gPb: 0.1 and 0.05 of 25 bins).
  double l_smoothing_sigma_bins = 2.5;
  double ab_smoothing_sigma_bins = 1.25;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

struct LabChannels {
  BinnedChannel l;
  BinnedChannel a;
  BinnedChannel b;
};

// Errors (InvalidArgument): rgb empty or not CV_8UC3; options out of range.
StatusOr<LabChannels> ComputeLabChannels(const cv::Mat& rgb, const LabChannelOptions& options = {});

struct TextonChannelOptions {
  // Number of textons k (bins of the channel). Count, in [2, 255]. Default 32.
  int num_textons = 32;
  // Gaussian scales of the filter bank. Pixels of the given image, each in [0.5, 20],
  // sigma_small < sigma_large. Defaults 1.4 and 2.0: gPb's 2 and 2 sqrt2 on 481x321 images,
  // scaled to 320x240 (x0.69).
  double sigma_small = 1.4;
  double sigma_large = 2.0;
  // Contrast normalisation constant c, in units of grey level in [0, 1] per scale-normalised
  // response. > 0. Default 0.03 (Malik et al. 2001).
  double contrast_constant = 0.03;
  // Pixels sampled (uniformly, with the seed) to learn the centres; at most the pixel count
  // is used. Count, in [k, 1e6]. Default 4096: 128 per centre at k = 32.
  int num_samples = 4096;
  // Lloyd iterations after the k-means++ seeding (it also stops when no sample changes
  // centre). Count, in [0, 100]. Default 10.
  int kmeans_iterations = 10;
  // Seed of the sample and of the k-means++ seeding. Default 0x7e47.
  uint64_t seed = 0x7e47;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

// Texton labels of `rgb` (CV_8UC3, R, G, B). All pixels valid; no histogram smoothing (labels
// are unordered). Errors (InvalidArgument): rgb empty, not CV_8UC3, or with fewer pixels than
// num_textons; options out of range.
StatusOr<BinnedChannel> ComputeTextonChannel(const cv::Mat& rgb,
                                             const TextonChannelOptions& options = {});

struct DepthChannelOptions {
  // Bins of ln z. Count, in [2, 255]. Default 40.
  int num_bins = 40;
  // Depth range of the bins; nearer depths go to bin 0, farther to the last bin. Metres,
  // 0 < min_depth_m < max_depth_m. Defaults 0.4 and 8 (a structured-light or time-of-flight
  // camera's indoor range).
  double min_depth_m = 0.4;
  double max_depth_m = 8.0;
  // Histogram smoothing the channel asks for. Bins, >= 0. Default 1.
  double smoothing_sigma_bins = 1.0;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

// Log-depth bins of `depth_m` (CV_32FC1, metres; 0, negative, non-finite = missing -> valid 0).
// Errors (InvalidArgument): depth empty or not CV_32FC1; options out of range.
StatusOr<BinnedChannel> ComputeDepthChannel(const cv::Mat& depth_m,
                                            const DepthChannelOptions& options = {});

// The depth residual: the relative difference r = (z - z_s) / z_s between the depth and its
// Gaussian-smoothed self (a normalised convolution over valid pixels only, so holes do not pull
// it), quantised uniformly over [-range, range] (beyond goes to the end bins). A plane, however
// slanted, has r ~ 0 everywhere (a linear ramp survives the smoothing), so the floor and walls
// make no edges, while at an occlusion the near side dips below its smoothed depth and the far
// side rises above it, which the oriented gradient sees. Log-depth bins (ComputeDepthChannel)
// instead cut every slanted plane into bands at their bin boundaries, each band edge a false
// boundary; the residual is what the boundary stage uses.
struct DepthResidualChannelOptions {
  // Bins over [-range, range]. Count, in [2, 255]. Default 16.
  int num_bins = 16;
  // Relative residual covered by the bins. Unitless, in (0, 1]. Default 0.08 (1% a bin: a
  // structured-light camera's noise at 4 m is ~1%).
  double range = 0.08;
  // Gaussian sigma of the smoothing. Pixels of the image given, in [0.5, 50]. Default 4.
  double smoothing_px = 4.0;
  // Histogram smoothing the channel asks for. Bins, >= 0. Default 1.
  double smoothing_sigma_bins = 1.0;
  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

StatusOr<BinnedChannel> ComputeDepthResidualChannel(
    const cv::Mat& depth_m, const DepthResidualChannelOptions& options = {});

struct NormalChannelOptions {
  // Pinhole intrinsics of the depth image GIVEN (scale them with the image). Pixels; fx, fy
  // > 0, cx, cy finite. No defaults: 0 (an error) until set.
  double fx = 0.0;
  double fy = 0.0;
  double cx = 0.0;
  double cy = 0.0;
  // Number of normal directions over the hemisphere facing the camera. Count, in [2, 255].
  // Default 24 (neighbouring directions ~30 degrees apart: a box's faces, a wall and the
  // floor all differ, while a depth camera's normal noise mostly stays within one bin).
  int num_bins = 24;
  // Gaussian sigma of the normalised-convolution smoothing of depth before differencing.
  // Pixels, in [0, 10]; 0 = none. Default 1.5: at 320x240 and 3 m, raw 2-px differences of
  // structured-light depth would give ~30 degrees of normal noise, smoothed ~10.
  double normal_smoothing_px = 1.5;
  // Half-distance of the central differences. Pixels, in [1, 10]. Default 2.
  int normal_step_px = 2;
  // Normals further than this from the viewing ray are missing. Degrees, in (0, 90].
  // Default 80.
  double max_incidence_deg = 80.0;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

// Surface-normal direction bins of `depth_m` (see the file comment). Errors (InvalidArgument):
// depth empty or not CV_32FC1; options out of range (including unset intrinsics).
StatusOr<BinnedChannel> ComputeNormalChannel(const cv::Mat& depth_m,
                                             const NormalChannelOptions& options);

// The fixed normal directions of ComputeNormalChannel's bins (unit vectors in camera
// coordinates, n_z < 0), num_bins of them, bin i = element i.
std::vector<cv::Vec3f> NormalBinDirections(int num_bins);

}  // namespace hs
