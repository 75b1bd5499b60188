// Moving artifacts between stores: the union of shard stores (hs-cache merge), and bundles —
// plain files holding a stage's keys and values — to carry artifacts where LMDB cannot go
// (a shared filesystem between cluster nodes, another user's store): hs-cache export / import.
//
// Every value is checked on the way in (its envelope: structure, length, checksum, and the
// payload parses when the schema is one this build knows). Keys are content-derived, so two
// stores that hold the same key hold the same bytes; a value that differs is an error naming
// the key, and nothing is written (the whole merge is one transaction). Manifests merge by
// their shards: the destination keeps each shard's manifest as the stage-level item
// "@shard-IIIII-of-NNNNN", and the stage's manifest says complete only once every shard's
// manifest is there and complete and the frames stored are the frames they count.
// Thread-safety: as ArtifactStore; the destination's writers are serialised by LMDB.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "lib/core/status.h"
#include "lib/store/artifact_store.h"

namespace hs {

// Calls `fn` with each key and value, in key order; returns the first error.
using EntryVisitor = std::function<Status(std::string_view key, std::string_view value)>;

struct MergeSource {
  std::string name;  // names the source in errors: a store directory or a bundle file
  std::function<Status(const EntryVisitor&)> scan;
};

// Every key and value of an open store.
MergeSource StoreSource(ArtifactStore& store);
// The entries of bundle files (see WriteBundle). A file whose framing or checksum is wrong is
// Corruption naming it.
MergeSource BundleSource(const std::string& path);

struct MergeOptions {
  // import --shard I/N: frame items (the items of any "dataset" stage among the sources, and
  // the same names in every stage) dealt to other shards are left out, and a complete
  // per-frame stage becomes this shard's manifest. Default 0 of 1: everything.
  int shard_index = 0;
  int shard_count = 1;
};

struct MergedStage {
  std::string key;         // "<stage>/<hex>"
  bool complete = false;
  int shards_present = 0;  // shard manifests merged so far (0: a whole run's manifest)
  int shard_count = 1;
  int64_t items = 0;       // frame items stored in the destination
};

struct MergeSummary {
  int64_t values_written = 0;  // new in the destination
  int64_t values_same = 0;     // already there, byte-equal
  std::vector<MergedStage> stages;
};

// Unions `sources` into `dst` in one write transaction.
StatusOr<MergeSummary> MergeInto(ArtifactStore& dst, const std::vector<MergeSource>& sources,
                                 const MergeOptions& options = {});

// Writes every key under `prefix` ("<stage>/<hex>/") of `store` into the bundle file `path`
// (through a temporary file and a rename: a reader never sees half a bundle). Returns the
// number of entries written.
StatusOr<int64_t> WriteBundle(ArtifactStore& store, const std::string& prefix,
                              const std::string& path);

// The bundle files of `path`: itself when it is a file, else the *.hsb files in the directory,
// sorted. NotFound naming it when there is nothing.
StatusOr<std::vector<std::string>> BundleFiles(const std::string& path);

// What two stores (or sets of bundles) hold, compared (hs-cache diff): every value byte for
// byte; manifests by what they say of the stage (stage, key, code version, config, inputs,
// items, complete, tool version), not by when or in how many runs or shards it was made.
// The store's shard marker and the shards' own manifests are left out.
struct StoreDiff {
  int64_t values_equal = 0;
  int64_t manifests_equal = 0;
  int64_t only_a = 0, only_b = 0, differ = 0;
  std::vector<std::string> examples;  // the first few differences, one line each
  bool same() const { return only_a == 0 && only_b == 0 && differ == 0; }
};
StatusOr<StoreDiff> CompareSources(const MergeSource& a, const MergeSource& b);

}  // namespace hs
