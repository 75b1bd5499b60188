#include "lib/pipeline/experiment.h"

#include <cmath>

#include "lib/core/proto_text.h"

namespace hs {

StatusOr<holiscene::ExperimentConfig> LoadExperiment(const std::string& path) {
  holiscene::ExperimentConfig config;
  HS_RETURN_IF_ERROR(ParseTextProtoFile(path, &config));
  return config;
}

RunnerOptions RunnerOptionsFrom(const holiscene::ExperimentConfig& experiment) {
  RunnerOptions o;
  o.threads = experiment.runtime().threads();
  o.batch_items = experiment.runtime().batch_frames();
  o.batch_bytes = int64_t{experiment.runtime().batch_megabytes()} << 20;
  return o;
}

EnvironmentOptions StoreOptionsFrom(const holiscene::ExperimentConfig& experiment) {
  EnvironmentOptions o;
  o.map_size = static_cast<uint64_t>(std::llround(experiment.store().map_size_gib() * 1073741824.0));
  return o;
}

}  // namespace hs
