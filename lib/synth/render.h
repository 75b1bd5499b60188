// Renders a SynthScene to NYU-like buffers: RGB, Kinect-like raw depth, filled depth, labels,
// instances and an accelerometer reading.
//
// Geometry is rasterised, not ray-traced: every part is a box, its camera-facing faces are
// clipped at a near plane, projected with the pinhole model (0-based pixel centres,
// u = fx * x / z + cx) and scan-converted into a z-buffer holding 1/z, which is exact
// (affine in the image) for planar faces. Per pixel the winner's material is evaluated
// (procedural texture in the face's own metric coordinates) and shaded Lambertian from the
// scene's point lights plus ambient light; no shadows, no inter-reflection. The frame is then
// auto-exposed (a random key), white-balanced slightly warm, vignetted, gamma-encoded (1/2.2),
// softened by a 3x3 binomial blur and given per-channel sensor noise (triangular, of standard
// deviation rgb_noise_sigma). Per-pixel noise draws are sums of uniforms taken from hs::Rng,
// not <random> distributions; textures are hashed value noise seeded from the scene's draws.
//
// Raw depth (NYU rawDepths) simulates a Kinect v1: disparity d = f b / z at the sensor's own
// focal length (580 px at 640 wide) and baseline (7.5 cm), per-pixel disparity noise (so depth
// noise grows with z^2), quantisation to 1/8 pixel, and holes where a Kinect has them: beyond
// max range or nearer than min range, on IR-absorbing glass and mirrors, on very dark surfaces
// (in blotches), at grazing incidence, on discontinuity pixels (mixed returns), and in the
// projector's shadow beside nearer surfaces (the projector sits to the camera's right, so the
// band lies to the left of a foreground object, as wide as its disparity jump).
//
// Filled depth (NYU depths): raw where valid; each hole run bounded on both sides along a row
// (and, separately, a column) is filled by linear interpolation when its two ends agree within
// 3%, else with the farther end (a Kinect hole at an edge is background the projector could not
// reach); where both passes filled a pixel their values are averaged if they agree, else the
// farther is kept; what is left (holes touching the image border) takes the nearest filled
// value along its row, and rows with none copy the nearest filled row above (below, at the
// top). A frame with no valid raw pixel is filled with
// kinect.max_range_m. The result has no zeros.
//
// Accelerometer (4 floats, NYU accelData has 4 values): [0..2] the unit "up" vector (opposite
// to gravity) in the camera frame (x right, y down, z forward), perturbed by accel_noise_deg;
// [3] the camera pitch in degrees derived from it, asin(up.z): negative when looking down.
//
// All randomness comes from hs::FrameRng(seed, "synth-render", frame id), consumed in a fixed
// order, so the bytes depend only on (config, frame index). Thread-safety: RenderScene is a
// pure function; run any number concurrently.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "lib/core/status.h"
#include "lib/synth/scene.h"
#include "schemas/synth.pb.h"

namespace hs {

struct SynthImages {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;         // [y][x][3], sRGB-like 8-bit
  std::vector<float> depth;         // [y][x] metres along the optical axis, filled: no zeros
  std::vector<float> raw_depth;     // [y][x] metres, 0 = missing
  std::vector<float> true_depth;    // [y][x] metres, noise-free (the rasterised z)
  std::vector<uint16_t> labels;     // [y][x] 0 = unlabeled, else 1-based into SynthLabelNames()
  std::vector<uint8_t> instances;   // [y][x] per label within the frame, from 1; 0 with label 0
  std::array<float, 4> accel{};     // see the file comment
  // Per scene object (index into SynthScene::objects): visible pixels, and the instance number
  // it was given (0 = not visible or unlabeled).
  std::vector<int> object_pixels;
  std::vector<int> object_instance;
};

// InvalidArgument when the scene's camera has no pixels; Internal when a pixel sees nothing
// (the camera stood outside the room).
StatusOr<SynthImages> RenderScene(const SynthScene& scene, const holiscene::SynthConfig& config);

// The same into *images, reusing its buffers' memory: for loops over many frames, where fresh
// multi-megabyte buffers per frame cost more in page faults than the rendering. The result
// does not depend on what *images held before.
Status RenderSceneInto(const SynthScene& scene, const holiscene::SynthConfig& config,
                       SynthImages* images);

}  // namespace hs
