// hs-cache: inspect and maintain the artifact store.
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <set>

#include <fmt/format.h>

#include "cmd/common.h"
#include "lib/core/logging.h"
#include "lib/pipeline/cache_admin.h"
#include "lib/pipeline/experiment_status.h"
#include "lib/pipeline/experiment.h"
#include "lib/store/artifact_store.h"
#include "lib/store/merge.h"
#include "lib/store/stage_runner.h"

namespace {

constexpr char kProgram[] = "hs-cache";

std::string StateOf(const hs::StageListing& l) {
  if (!l.has_manifest) return "no-manifest";
  return l.manifest.complete() ? "complete" : "incomplete";
}

int Ls(hs::ArtifactStore& store, const std::string& prefix) {
  auto listing = hs::ListStages(store, prefix);
  if (!listing.ok()) return hs::cmd::Report(kProgram, listing.status());
  std::printf("%-14s %-32s %8s %10s %-11s %9s\n", "STAGE", "KEY", "ITEMS", "SIZE", "STATE",
              "WALL_S");
  for (const hs::StageListing& l : *listing) {
    const std::string items =
        l.has_manifest ? fmt::format("{}/{}", l.items, l.manifest.items_expected())
                       : std::to_string(l.items);
    std::printf("%-14s %-32s %8s %10s %-11s %9.2f\n", l.stage.c_str(), l.hex.c_str(),
                items.c_str(), hs::FormatBytes(l.bytes).c_str(), StateOf(l).c_str(),
                l.has_manifest ? l.manifest.wall_seconds() : 0.0);
  }
  if (listing->empty()) std::printf("(no stages%s)\n", prefix.empty() ? "" : " under that prefix");
  return 0;
}

int Verify(hs::ArtifactStore& store) {
  auto report = hs::VerifyStore(store);
  if (!report.ok()) return hs::cmd::Report(kProgram, report.status());
  for (const std::string& bad : report->bad) std::printf("BAD %s\n", bad.c_str());
  std::printf("%lld values (%s) in %lld stages: %s\n", static_cast<long long>(report->values),
              hs::FormatBytes(report->bytes).c_str(), static_cast<long long>(report->stages),
              report->bad.empty() ? "all good" : fmt::format("{} bad", report->bad.size()).c_str());
  return report->bad.empty() ? 0 : 1;
}

// Every stage of the experiment with its key and state; exit 0 when all are complete, 3 when
// some are not (so a script can ask "is there anything to run?").
int Status(const CLI::App& app, const hs::cmd::CommonFlags& flags, const std::string& path) {
  auto session = hs::cmd::OpenExperiment(app, flags, path, /*create=*/false);
  if (!session.ok()) return hs::cmd::Report(kProgram, session.status());
  auto rows = hs::ExperimentStatus((*session)->context);
  if (!rows.ok()) return hs::cmd::Report(kProgram, rows.status());
  std::printf("%-16s %-32s %-9s %13s %9s  %s\n", "STAGE", "KEY", "STATE", "ITEMS", "WALL_S",
              "MADE BY");
  int incomplete = 0;
  for (const hs::StageStatus& r : *rows) {
    const bool complete = r.state == hs::StageStatus::State::kComplete;
    incomplete += !complete;
    const std::string hex = r.key.empty() ? "-" : r.key.substr(r.key.find('/') + 1);
    const std::string items =
        r.state == hs::StageStatus::State::kMissing
            ? "-" : fmt::format("{}/{}", r.items_done, r.items_expected);
    std::printf("%-16s %-32s %-9s %13s %9.1f  %s\n", r.stage.c_str(), hex.c_str(),
                hs::StateName(r.state), items.c_str(), r.wall_seconds, r.command.c_str());
    if (!r.error.empty()) std::printf("  (key not known yet: %s)\n", r.error.c_str());
  }
  std::printf("%s: %zu stages, %d to run\n", (*session)->experiment.name().c_str(), rows->size(),
              incomplete);
  return incomplete > 0 ? 3 : 0;
}

void PrintMerge(const hs::MergeSummary& m, const std::string& into) {
  int complete = 0;
  for (const hs::MergedStage& st : m.stages) {
    complete += st.complete;
    if (st.shard_count > 1 && !st.complete)
      std::printf("  %s: %d of %d shards, incomplete\n", st.key.c_str(), st.shards_present,
                  st.shard_count);
  }
  std::printf("%s: %lld values written, %lld already there; %zu stages, %d complete\n",
              into.c_str(), static_cast<long long>(m.values_written),
              static_cast<long long>(m.values_same), m.stages.size(), complete);
}

hs::StatusOr<std::unique_ptr<hs::ArtifactStore>> OpenStore(const std::string& dir,
                                                           const hs::cmd::CommonFlags& flags,
                                                           bool create, bool read_only) {
  hs::EnvironmentOptions options;
  options.create = create;
  options.read_only = read_only;
  options.map_size = static_cast<uint64_t>(std::llround(flags.map_size_gib * 1073741824.0));
  return hs::ArtifactStore::Open(dir, options);
}

// hs-cache merge SRC... --into DST
int Merge(const hs::cmd::CommonFlags& flags, const std::vector<std::string>& sources,
          const std::string& into) {
  std::vector<std::unique_ptr<hs::ArtifactStore>> stores;
  std::vector<hs::MergeSource> merge_sources;
  for (const std::string& dir : sources) {
    auto store = OpenStore(dir, flags, /*create=*/false, /*read_only=*/true);
    if (!store.ok()) return hs::cmd::Report(kProgram, store.status());
    stores.push_back(std::move(store).value());
    merge_sources.push_back(hs::StoreSource(*stores.back()));
  }
  auto dst = OpenStore(into, flags, /*create=*/true, /*read_only=*/false);
  if (!dst.ok()) return hs::cmd::Report(kProgram, dst.status());
  auto merged = hs::MergeInto(**dst, merge_sources);
  if (!merged.ok()) return hs::cmd::Report(kProgram, merged.status());
  PrintMerge(*merged, into);
  return 0;
}

// hs-cache diff A B: exit 0 when the stores hold the same, 1 when not.
int Diff(const hs::cmd::CommonFlags& flags, const std::vector<std::string>& dirs) {
  if (dirs.size() != 2)
    return hs::cmd::Report(kProgram, hs::Status::InvalidArgument("diff: give two stores"));
  std::vector<std::unique_ptr<hs::ArtifactStore>> stores;
  for (const std::string& dir : dirs) {
    auto store = OpenStore(dir, flags, /*create=*/false, /*read_only=*/true);
    if (!store.ok()) return hs::cmd::Report(kProgram, store.status());
    stores.push_back(std::move(store).value());
  }
  auto diff = hs::CompareSources(hs::StoreSource(*stores[0]), hs::StoreSource(*stores[1]));
  if (!diff.ok()) return hs::cmd::Report(kProgram, diff.status());
  for (const std::string& line : diff->examples) std::printf("  %s\n", line.c_str());
  std::printf("%s\n", fmt::format("{} and {}: {} values byte-equal, {} manifests equal; {} only in "
                                  "the first, {} only in the second, {} differ: {}",
                                  dirs[0], dirs[1], diff->values_equal, diff->manifests_equal,
                                  diff->only_a, diff->only_b, diff->differ,
                                  diff->same() ? "the same" : "DIFFERENT").c_str());
  return diff->same() ? 0 : 1;
}

// hs-cache export [PREFIX...] --to DIR: one bundle per stage key.
// A stage whose bundle file is already in one of `skip_in` is left out.
int Export(hs::ArtifactStore& store, const std::vector<std::string>& prefixes,
           const std::string& to, const std::vector<std::string>& skip_in) {
  std::error_code ec;
  std::filesystem::create_directories(to, ec);
  if (ec) return hs::cmd::Report(kProgram, hs::Status::IOError(fmt::format("{}: {}", to, ec.message())));
  std::vector<std::string> wanted = prefixes.empty() ? std::vector<std::string>{""} : prefixes;
  int64_t stages = 0, entries = 0, skipped = 0;
  std::set<std::string> done;
  for (const std::string& prefix : wanted) {
    auto listing = hs::ListStages(store, prefix);
    if (!listing.ok()) return hs::cmd::Report(kProgram, listing.status());
    if (listing->empty())
      return hs::cmd::Report(kProgram, hs::Status::NotFound(fmt::format(
          "{}: nothing stored under '{}'", store.dir(), prefix)));
    for (const hs::StageListing& l : *listing) {
      if (l.stage == "store-shard" || l.stage == "?" || !done.insert(l.stage + "/" + l.hex).second)
        continue;
      const std::string file = fmt::format("{}-{}.hsb", l.stage, l.hex);
      bool present = false;
      for (const std::string& dir : skip_in)
        present = present || std::filesystem::exists(std::filesystem::path(dir) / file, ec);
      if (present) {
        ++skipped;
        continue;
      }
      auto n = hs::WriteBundle(store, l.stage + "/" + l.hex + "/", to + "/" + file);
      if (!n.ok()) return hs::cmd::Report(kProgram, n.status());
      ++stages;
      entries += *n;
    }
  }
  std::printf("%s: %lld stages, %lld values exported%s\n", to.c_str(),
              static_cast<long long>(stages), static_cast<long long>(entries),
              skipped ? fmt::format(" ({} stages already there, skipped)", skipped).c_str() : "");
  return 0;
}

// hs-cache import PATH... [--shard I/N]
int Import(hs::ArtifactStore& store, const std::vector<std::string>& paths,
           const std::string& shard) {
  hs::RunnerOptions runner;
  if (!shard.empty())
    if (auto s = hs::ParseShard(shard, "--shard", &runner); !s.ok()) return hs::cmd::Report(kProgram, s);
  std::vector<hs::MergeSource> sources;
  for (const std::string& path : paths) {
    auto files = hs::BundleFiles(path);
    if (!files.ok()) return hs::cmd::Report(kProgram, files.status());
    for (const std::string& f : *files) sources.push_back(hs::BundleSource(f));
  }
  hs::MergeOptions options;
  options.shard_index = runner.shard_index;
  options.shard_count = runner.shard_count;
  auto merged = hs::MergeInto(store, sources, options);
  if (!merged.ok()) return hs::cmd::Report(kProgram, merged.status());
  PrintMerge(*merged, store.dir());
  return 0;
}

// hs-cache gc --keep EXPERIMENT...: drops every stage none of them uses.
int Gc(hs::ArtifactStore& store, const std::vector<std::string>& keep, bool dry_run) {
  std::set<std::string> kept;
  for (const std::string& path : keep) {
    auto experiment = hs::LoadExperiment(path);
    if (!experiment.ok()) return hs::cmd::Report(kProgram, experiment.status());
    hs::StageContext context;
    context.store = &store;
    context.experiment = &*experiment;
    const std::string dir = std::filesystem::path(path).parent_path().string();
    context.experiment_dir = dir.empty() ? "." : dir;
    context.runner = hs::RunnerOptionsFrom(*experiment);
    auto rows = hs::ExperimentStatus(context);
    if (!rows.ok()) return hs::cmd::Report(kProgram, rows.status().WithContext(path));
    for (const hs::StageStatus& r : *rows)
      if (!r.key.empty()) kept.insert(r.key);
  }
  auto listing = hs::ListStages(store, "");
  if (!listing.ok()) return hs::cmd::Report(kProgram, listing.status());
  int64_t dropped = 0, bytes = 0, stages = 0;
  for (const hs::StageListing& l : *listing) {
    const std::string key = l.stage + "/" + l.hex;
    if (l.stage == "store-shard" || l.stage == "?" || kept.count(key)) continue;
    std::printf("%s %-16s %s %10s\n", dry_run ? "would drop" : "drop", l.stage.c_str(),
                l.hex.c_str(), hs::FormatBytes(l.bytes).c_str());
    ++stages;
    bytes += l.bytes;
    if (dry_run) continue;
    auto removed = hs::RemovePrefix(store, key + "/");
    if (!removed.ok()) return hs::cmd::Report(kProgram, removed.status());
    dropped += *removed;
  }
  std::printf("%s %lld stages (%s) that none of the %zu experiments uses; kept %zu\n",
              dry_run ? "would drop" : "dropped", static_cast<long long>(stages),
              hs::FormatBytes(bytes).c_str(), keep.size(), kept.size());
  (void)dropped;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "hs-cache: inspect and maintain the holiscene artifact store (an LMDB directory).\n"
      "Keys are <stage>/<32 hex>/<item>; each stage's manifest is <stage>/<hex>/@manifest.\n"
      "Examples:\n"
      "  hs-cache ls                      stages, keys, item counts, complete or not, size\n"
      "  hs-cache show layout/<hex>       a stage's manifest (config text, inputs, counts)\n"
      "  hs-cache show layout/<hex>/000001  one value as text\n"
      "  hs-cache verify                  check every value's envelope; exit 1 if any is bad\n"
      "  hs-cache rm layout/              delete everything under a prefix\n"
      "  hs-cache stats                   map size, usage, entries\n"
      "  hs-cache status --experiment experiments/demo/experiment.pbtxt\n"
      "                                   the experiment's stages: complete, partial, missing\n"
      "  hs-cache merge shard-0 shard-1 --into merged\n"
      "                                   union shard stores; a stage is complete once every\n"
      "                                   shard's frames are there; differing bytes: an error\n"
      "  hs-cache diff local-store merged-store\n"
      "                                   the same values, byte for byte? (exit 1 when not)\n"
      "  hs-cache export crf-model/ --to DIR   one bundle file per stage (<stage>-<hex>.hsb)\n"
      "  hs-cache import DIR [--shard I/N]     bundles in, every value verified (--shard: only\n"
      "                                   that shard's frames, into the shard's own store)\n"
      "  hs-cache gc --keep experiments/demo/experiment.pbtxt [--dry-run]\n"
      "                                   drop the stages none of the named experiments uses",
      "hs-cache"};
  app.require_subcommand(1);
  app.fallthrough();  // global flags may follow the subcommand
  hs::cmd::CommonFlags flags;
  hs::cmd::AddCommonFlags(app, &flags);

  std::string prefix, key;
  auto* ls = app.add_subcommand("ls", "list stages (optionally under a key prefix)");
  ls->add_option("prefix", prefix, "key prefix, e.g. layout/");
  auto* show = app.add_subcommand("show", "print a stage's manifest or one value as text");
  show->add_option("key", key, "<stage>/<hex> or <stage>/<hex>/<item>")->required();
  auto* verify = app.add_subcommand("verify", "read every value and check it; exit 1 if any is bad");
  auto* rm = app.add_subcommand("rm", "delete every key under a prefix");
  rm->add_option("prefix", prefix, "key prefix (non-empty), e.g. layout/ or layout/<hex>")
      ->required();
  auto* stats = app.add_subcommand("stats", "store size, usage and counts");
  std::string experiment;
  auto* status = app.add_subcommand(
      "status", "every stage of an experiment: key, complete / partial / missing, the command "
                "that makes it (what make would run); exit 3 when something is left to run");
  status->add_option("--experiment", experiment, "experiment.pbtxt")->required();

  std::vector<std::string> sources, prefixes, paths, keep;
  std::string into, to, shard;
  bool dry_run = false;
  auto* merge = app.add_subcommand("merge", "union shard stores into one (DST made if missing)");
  merge->add_option("sources", sources, "the shard stores (directories)")->required();
  merge->add_option("--into", into, "the merged store")->required();
  std::vector<std::string> diff_dirs;
  auto* diff = app.add_subcommand(
      "diff", "compare two stores: values byte for byte, manifests by what they say (exit 1: differ)");
  diff->add_option("stores", diff_dirs, "two store directories")->required()->expected(2);
  auto* exp = app.add_subcommand("export", "write stages as bundle files (one per stage key)");
  exp->add_option("prefix", prefixes, "key prefixes, e.g. crf-model/ (default: every stage)");
  exp->add_option("--to", to, "the directory of the bundles")->required();
  std::vector<std::string> skip_in;
  exp->add_option("--skip-in", skip_in,
                  "leave out the stages whose bundle is already in this directory (repeatable)");
  auto* imp = app.add_subcommand("import", "read bundles into the store, every value verified");
  imp->add_option("paths", paths, "bundle files or directories of *.hsb")->required();
  imp->add_option("--shard", shard, "I/N: only the frames of shard I, into a shard's store");
  auto* gc = app.add_subcommand("gc", "drop the stages that none of the named experiments uses");
  gc->add_option("--keep", keep, "experiment.pbtxt files")->required();
  gc->add_flag("--dry-run", dry_run, "say what would be dropped, drop nothing");

  CLI11_PARSE(app, argc, argv);
  hs::InitLogging(flags.verbosity);
  if (*merge) return Merge(flags, sources, into);
  if (*diff) return Diff(flags, diff_dirs);

  if (*status) {
    flags.check_shard = false;  // a shard store's status is worth seeing too
    return Status(app, flags, experiment);
  }

  // Inspecting never makes an empty store, and reads a store it may not write (another
  // user's, a read-only mount); an import may start one.
  const bool writes = *imp || *gc || *rm;
  auto store = OpenStore(hs::ResolveCacheDir(flags.cache), flags, /*create=*/bool(*imp),
                         /*read_only=*/!writes);
  if (!store.ok()) return hs::cmd::Report(kProgram, store.status());
  if (*exp) return Export(**store, prefixes, to, skip_in);
  if (*imp) return Import(**store, paths, shard);
  if (*gc) return Gc(**store, keep, dry_run);

  if (*ls) return Ls(**store, prefix);
  if (*verify) return Verify(**store);
  if (*show) {
    auto text = hs::ShowKey(**store, key);
    if (!text.ok()) return hs::cmd::Report(kProgram, text.status());
    std::fputs(text->c_str(), stdout);
    return 0;
  }
  if (*rm) {
    auto removed = hs::RemovePrefix(**store, prefix);
    if (!removed.ok()) return hs::cmd::Report(kProgram, removed.status());
    std::printf("removed %lld keys under '%s'\n", static_cast<long long>(*removed), prefix.c_str());
    return 0;
  }
  if (*stats) {
    auto text = hs::StoreStats(**store);
    if (!text.ok()) return hs::cmd::Report(kProgram, text.status());
    std::fputs(text->c_str(), stdout);
    return 0;
  }
  return 2;
}
