// hs-synth's job: a synthetic dataset written in NYU Depth v2's own file layout, so the one NYU
// import path serves real and synthetic data.
//   DIR/nyu_depth_v2_labeled.mat   MATLAB v7.3, NYU's variables, shapes and dtypes
//   DIR/splits.mat                 MAT v5, trainNdxs / testNdxs (1-based)
//   DIR/truth.pb                   holiscene.SynthTruth: the exact cuboid of every object and the
//                                  true camera (for checking the fitter and the layout only;
//                                  the pipeline never reads it)
//   DIR/synth-config.pbtxt         the canonical config that produced them, and its hash
// Frames are generated on `threads` threads and appended in order; a rerun with the same config
// finds the stamp and does nothing. Thread-safety: one job per directory at a time.
#pragma once

#include <string>

#include "lib/core/status.h"
#include "schemas/synth.pb.h"

namespace hs {

struct SynthJobOptions {
  int threads = 0;        // 0 = one per core
  bool compress = true;   // zlib inside the .mat (5x smaller, about 3x slower to write and read)
  bool force = false;     // rewrite even when the stamp matches
};

struct SynthJobSummary {
  bool up_to_date = false;  // nothing was written: the directory already holds this config
  int frames = 0;
  int train = 0, test = 0;
  double seconds = 0;
  double generate_seconds = 0;  // summed over threads
};

StatusOr<SynthJobSummary> WriteSynthDataset(const holiscene::SynthConfig& config,
                                            const std::string& out_dir,
                                            const SynthJobOptions& options);

}  // namespace hs
