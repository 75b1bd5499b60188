#include "lib/pipeline/stage_context.h"

#include <filesystem>
#include <string>

#include "lib/core/hash.h"

namespace hs {

std::string ResolvePath(const std::string& path, const std::string& base) {
  std::filesystem::path p(path);
  if (p.is_relative()) p = std::filesystem::path(base) / p;
  return p.lexically_normal().string();
}

std::string ResolveExperimentPath(const StageContext& context, const std::string& path) {
  return ResolvePath(path, context.experiment_dir);
}

StageKey SeedKey(uint64_t seed) {
  return StageKey{"seed", HashBytes128(std::to_string(seed))};
}

StatusOr<std::string> EvalSplit(const StageContext& context) {
  const std::string& split = context.experiment->eval().split();
  if (split != "test" && split != "train" && split != "all")
    return Status::InvalidArgument(
        "eval.split: '" + split + "' (expected \"test\", \"train\" or \"all\")");
  return split;
}

}  // namespace hs
