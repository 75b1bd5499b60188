// The synthetic NYU-like frame generator: one call turns (config, frame index) into the
// buffers NYU Depth v2 provides for a labeled frame plus the frame's true 3D ground truth.
//
// A frame is a pure function of the config and its 1-based index: the scene draws from
// hs::FrameRng(seed, "synth-scene", id), the scene type from "synth-scene-type", the render
// from "synth-render", the split (when shuffled) from "synth-split" — so frames can be made in
// any order, on any thread, with identical bytes.
//
// Split: frames 1..train_frames are train and the rest test; with shuffle_split, a
// Fisher–Yates permutation of 1..frames seeded by (seed, "synth-split") is taken and its first
// train_frames entries are train. Either way the split depends only on seed, frames,
// train_frames and shuffle_split (not on the scene table), so adding scene types keeps it.
//
// Labels: label i is SynthLabelNames()[i - 1] (declared in lib/synth/scene.h): room structure,
// then the NYU raw names of the 21 classes, then clutter, all in NYU's spelling. The truth
// lists every object of the 21 classes with at least one visible pixel.
// Thread-safety: all functions are pure and may run concurrently.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "lib/core/status.h"
#include "lib/synth/scene.h"
#include "schemas/synth.pb.h"

namespace hs {

// Buffers are row-major [y][x]; see lib/synth/render.h for their exact meaning.
struct SynthFrameData {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;         // RGB8, 3 bytes a pixel
  std::vector<float> depth;         // metres, filled, no zeros (NYU `depths`)
  std::vector<float> raw_depth;     // metres, 0 = missing (NYU `rawDepths`)
  std::vector<float> true_depth;    // metres, noise-free, for checks and diagnostics
  std::vector<uint16_t> labels;     // 0 = unlabeled, else 1-based into SynthLabelNames()
  std::vector<uint8_t> instances;   // per label within the frame, from 1 (NYU `instances`)
  std::array<float, 4> accel{};     // up vector in the camera frame (3) + pitch in degrees
  holiscene::SynthFrameTruth truth;
};

// The frame: InvalidArgument naming the field for a bad config, or for an index outside
// 1..frames.
StatusOr<SynthFrameData> GenerateFrame(const holiscene::SynthConfig& config, int frame_index_1based);

// The same into *data, reusing its buffers' memory (for loops over many frames on one thread:
// fresh multi-megabyte buffers every frame cost more in page faults than rendering them).
// The bytes written do not depend on what *data held before.
Status GenerateFrameInto(const holiscene::SynthConfig& config, int frame_index_1based,
                         SynthFrameData* data);

// Whether a frame is in the train split (see the file comment).
StatusOr<bool> IsSynthTrainFrame(const holiscene::SynthConfig& config, int frame_index_1based);

// The whole split, each list ascending.
struct SynthSplit {
  std::vector<int> train;
  std::vector<int> test;
};
StatusOr<SynthSplit> SynthSplitFrames(const holiscene::SynthConfig& config);

}  // namespace hs
