// Stage "dataset" (hs-import): frames and the split into the store.
//
// Items: one holiscene.Frame per frame (id = its name), plus "@split" (holiscene.Split) written
// with the last frame. The key covers the dataset section and a fingerprint of the source
// files' contents, so moving the folder keeps the cache and editing a file invalidates it.
// Built so far: the FOLDER source. NYUV2 and SUNRGBD return FailedPrecondition saying so.
#pragma once

#include <string>

#include "lib/core/status.h"
#include "lib/store/artifact_store.h"
#include "lib/store/stage_runner.h"
#include "schemas/config.pb.h"

namespace hs {

inline constexpr int kDatasetCodeVersion = 1;

// `experiment_dir` resolves a relative dataset.path.
StatusOr<StageRunSummary> RunDatasetStage(ArtifactStore& store,
                                          const holiscene::ExperimentConfig& experiment,
                                          const std::string& experiment_dir,
                                          const RunnerOptions& options);

// The dataset stage's key without running it (for stages that read it).
StatusOr<StageKey> DatasetStageKey(const holiscene::ExperimentConfig& experiment,
                                   const std::string& experiment_dir);

}  // namespace hs
