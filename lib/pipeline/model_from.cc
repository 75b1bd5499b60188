// See model_from.h.
#include "lib/pipeline/model_from.h"

#include <filesystem>

#include <fmt/format.h>

#include "lib/pipeline/experiment.h"

namespace hs {

StatusOr<std::unique_ptr<OtherExperiment>> LoadOtherExperiment(const StageContext& context,
                                                               const std::string& field,
                                                               const std::string& path) {
  const std::string resolved = ResolveExperimentPath(context, path);
  auto other = std::make_unique<OtherExperiment>();
  auto loaded = LoadExperiment(resolved);
  if (!loaded.ok()) return loaded.status().WithContext(field);
  other->experiment = std::move(*loaded);
  other->context = context;
  other->context.experiment = &other->experiment;
  const std::string dir = std::filesystem::path(resolved).parent_path().string();
  other->context.experiment_dir = dir.empty() ? "." : dir;
  return other;
}

}  // namespace hs
