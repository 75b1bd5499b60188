// Loading an experiment: experiments/<name>/experiment.pbtxt, parsed against
// schemas/config.proto, with the schema's defaults for every field it does not set.
//
// Errors are one line, "FILE:LINE:COL: what", for unknown fields, type errors and values
// outside the (min_value)/(max_value) the schema declares. Thread-safety: pure functions.
#pragma once

#include <string>

#include "lib/core/status.h"
#include "lib/store/lmdb_env.h"
#include "lib/store/stage_runner.h"
#include "schemas/config.pb.h"

namespace hs {

StatusOr<holiscene::ExperimentConfig> LoadExperiment(const std::string& path);

// What the runtime and store sections mean for the runner and the store.
RunnerOptions RunnerOptionsFrom(const holiscene::ExperimentConfig& experiment);
EnvironmentOptions StoreOptionsFrom(const holiscene::ExperimentConfig& experiment);

}  // namespace hs
