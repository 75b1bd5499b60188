// What every stage function gets: the store, the experiment, where it lives, how to run.
#pragma once

#include <string>

#include "lib/store/artifact_store.h"
#include "lib/store/stage_runner.h"
#include "schemas/config.pb.h"

namespace hs {

struct StageContext {
  ArtifactStore* store = nullptr;
  const holiscene::ExperimentConfig* experiment = nullptr;
  // Relative paths in the experiment are relative to this directory (the experiment file's).
  std::string experiment_dir = ".";
  RunnerOptions runner;
  // Stages that learn a model on training frames before their per-frame work (boundaries,
  // proposals, descriptors) stop once the model is stored (hs-extract --learn-only: the step a
  // sharded run does on the merged store between two arrays of shards). Default false.
  bool learn_only = false;
};

// The experiment's root seed as a stage input: stages whose results depend on it (textons,
// cross-validation folds) list it among their inputs, so a new seed is a new key.
StageKey SeedKey(uint64_t seed);

// `path` as given when absolute, else joined to `base` (lexically normalised).
std::string ResolvePath(const std::string& path, const std::string& base);
// `path` resolved against the experiment's directory.
std::string ResolveExperimentPath(const StageContext& context, const std::string& path);

// eval.split ("test", "train" or "all"), or InvalidArgument naming the field.
StatusOr<std::string> EvalSplit(const StageContext& context);
// Whether a frame of split `frame_split` is evaluated under `eval_split`.
inline bool InEvalSplit(const std::string& eval_split, const std::string& frame_split) {
  return eval_split == "all" || frame_split == eval_split;
}

}  // namespace hs
