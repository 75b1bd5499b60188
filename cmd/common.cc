#include "cmd/common.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <fmt/format.h>

#include "lib/crf/potentials.h"
#include "lib/pipeline/experiment.h"

namespace hs::cmd {

void AddCommonFlags(CLI::App& app, CommonFlags* flags) {
  app.add_option("--cache", flags->cache,
                 "artifact store directory (default: $HS_CACHE, else ./cache)");
  app.add_option("--map-size", flags->map_size_gib,
                 "store map size in GiB, a sparse upper bound (default 64)")
      ->check(CLI::Range(0.001, 16384.0));
  app.add_flag_callback("-v,--verbose", [flags] { flags->verbosity = 2; }, "debug logging");
  app.add_flag_callback("-q,--quiet", [flags] { flags->verbosity = 0; }, "warnings only");
}

void AddShardFlag(CLI::App& app, CommonFlags* flags) {
  app.add_option("--shard", flags->shard,
                 "I/N: compute only the frames dealt to shard I of N (by a hash of the frame's "
                 "name), into a store of the shard's own; merge the shards with hs-cache merge");
}

int ReportShard(const std::string& program, const CommonFlags& flags, const Status& status) {
  if (!flags.shard.empty() && status.IsUnavailable()) {
    std::printf("%s: shard done: %s\n", program.c_str(), status.message().c_str());
    return 0;
  }
  return Report(program, status);
}

int ExitCodeFor(const Status& status) {
  if (status.ok()) return 0;
  if (status.code() == StatusCode::kInvalidArgument) return 2;
  return 1;
}

int Report(const std::string& program, const Status& status) {
  if (status.ok()) return 0;
  std::fprintf(stderr, "%s: error: %s\n", program.c_str(), status.message().c_str());
  return ExitCodeFor(status);
}

StatusOr<std::unique_ptr<ExperimentSession>> OpenExperiment(const CLI::App& app,
                                                            const CommonFlags& flags,
                                                            const std::string& experiment_path,
                                                            bool create, int threads) {
  auto session = std::make_unique<ExperimentSession>();
  HS_ASSIGN_OR_RETURN(session->experiment, LoadExperiment(experiment_path));
  EnvironmentOptions options = StoreOptionsFrom(session->experiment);
  options.create = create;
  if (app.count("--map-size") > 0)
    options.map_size = static_cast<uint64_t>(std::llround(flags.map_size_gib * 1073741824.0));
  HS_ASSIGN_OR_RETURN(session->store, ArtifactStore::Open(ResolveCacheDir(flags.cache), options));
  StageContext& c = session->context;
  c.store = session->store.get();
  c.experiment = &session->experiment;
  const std::string dir = std::filesystem::path(experiment_path).parent_path().string();
  c.experiment_dir = dir.empty() ? "." : dir;
  c.runner = RunnerOptionsFrom(session->experiment);
  if (threads >= 0) c.runner.threads = threads;
  if (!flags.shard.empty()) HS_RETURN_IF_ERROR(ParseShard(flags.shard, "--shard", &c.runner));
  if (flags.check_shard) HS_RETURN_IF_ERROR(CheckStoreShard(*session->store, c.runner));
  return session;
}

int PrintCrfConfigurations(const std::string& program, const std::string& experiment_path) {
  auto experiment = LoadExperiment(experiment_path);
  if (!experiment.ok()) return Report(program, experiment.status());
  auto configurations = crf::ConfigurationsOf(experiment->crf());
  if (!configurations.ok()) return Report(program, configurations.status());
  for (const crf::Configuration& c : *configurations) std::printf("%s\n", c.name.c_str());
  return 0;
}

Status CrfConfigurationsAt(const StageContext& context, const std::vector<int>& indices,
                           std::vector<std::string>* names) {
  if (indices.empty()) return Status::OK();
  HS_ASSIGN_OR_RETURN(const std::vector<crf::Configuration> configurations,
                      crf::ConfigurationsOf(context.experiment->crf()));
  const int n = static_cast<int>(configurations.size());
  for (int i : indices) {
    if (i < 1 || i > n)
      return Status::InvalidArgument(
          fmt::format("--index {}: the experiment has configurations 1 to {} (see --list)", i, n));
    names->push_back(configurations[i - 1].name);
  }
  return Status::OK();
}

void PrintStageSummary(const StageRunSummary& summary, const char* unit) {
  if (summary.cache_hit)
    std::printf("%s: cache hit (%lld %s)\n", summary.key.ToString().c_str(),
                static_cast<long long>(summary.skipped), unit);
  else
    std::printf("%s: %lld %s computed, %lld already there, %.2f s\n",
                summary.key.ToString().c_str(), static_cast<long long>(summary.computed), unit,
                static_cast<long long>(summary.skipped), summary.seconds);
}

}  // namespace hs::cmd
