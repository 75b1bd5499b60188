// What every executable shares: the --cache / --verbose flags and turning a Status into one
// line on stderr and an exit code. Only cmd/ exits; libraries return Status.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "lib/core/status.h"
#include "lib/pipeline/stage_context.h"

namespace hs::cmd {

struct CommonFlags {
  std::string cache;       // --cache DIR; empty = $HS_CACHE or ./cache
  int verbosity = 1;       // -v / -q
  double map_size_gib = 64;
  std::string shard;        // --shard I/N (per-frame executables); empty = the whole run
  bool check_shard = true;  // refuse a shard store unless --shard names its shard
};

// Adds --cache, --map-size, -v/--verbose and -q/--quiet to `app`.
void AddCommonFlags(CLI::App& app, CommonFlags* flags);

// Adds --shard I/N to a per-frame executable.
void AddShardFlag(CLI::App& app, CommonFlags* flags);

// Prints "PROGRAM: error: MESSAGE" and returns the exit code for the status (0 when OK).
int Report(const std::string& program, const Status& status);
// As Report, except that in a shard an Unavailable status (a step that learns from every
// shard's frames, which runs after the merge) is where the shard's work ends: it is printed as
// "PROGRAM: shard done: MESSAGE" on stdout and exits 0.
int ReportShard(const std::string& program, const CommonFlags& flags, const Status& status);

// Exit codes: 0 success, 1 failure of the work, 2 bad usage or config.
int ExitCodeFor(const Status& status);

// An experiment loaded and its store opened, ready for a stage or an evaluation.
struct ExperimentSession {
  holiscene::ExperimentConfig experiment;
  std::unique_ptr<ArtifactStore> store;
  StageContext context;  // points into this session: keep the session alive while using it
};

// Loads `experiment_path`, opens the store (--cache, --map-size over the experiment's store
// section; `create` = false for read-only tools, which then fail on a missing store) and fills
// the context (experiment directory, runner options; `threads` >= 0 overrides runtime.threads).
StatusOr<std::unique_ptr<ExperimentSession>> OpenExperiment(const CLI::App& app,
                                                            const CommonFlags& flags,
                                                            const std::string& experiment_path,
                                                            bool create, int threads = -1);

// `--list` of hs-train-crf and hs-score: the CRF configurations of the experiment file
// (crf.configurations, or the built-in rows), one name a line in index order, read from the
// experiment alone (no store is opened or made); returns the exit code. And the names of those
// at 1-based `indices` (in that order) appended to `names`. Make rules name a configuration by
// its index: names hold spaces and '+'.
int PrintCrfConfigurations(const std::string& program, const std::string& experiment_path);
Status CrfConfigurationsAt(const StageContext& context, const std::vector<int>& indices,
                           std::vector<std::string>* names);

// "layout/<key>: 120 frames computed, 0 already there, 3.10 s" or "...: cache hit (120 frames)".
void PrintStageSummary(const StageRunSummary& summary, const char* unit = "frames");

}  // namespace hs::cmd
