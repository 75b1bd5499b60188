#include "lib/store/merge.h"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <unordered_set>

#include <fmt/format.h>
#include <xxhash.h>

#include "lib/store/stage_key.h"
#include "lib/store/stage_runner.h"
#include "schemas/store.pb.h"

namespace hs {
namespace {

namespace fs = std::filesystem;

// A bundle: "HSBUNDLE", a u32 version; records 'R' u32 key length, key, u64 value length,
// value; the end 'E' u64 record count, u64 XXH3-64 of every byte before the end record's
// checksum. Integers little-endian.
constexpr char kMagic[8] = {'H', 'S', 'B', 'U', 'N', 'D', 'L', 'E'};
constexpr uint32_t kBundleVersion = 1;
// No key is longer; a value this large is not a value (the store's own cap is far below).
constexpr uint64_t kMaxKey = 4096;
constexpr uint64_t kMaxValue = uint64_t{1} << 34;

template <typename T>
void PutLE(std::string* out, T v) {
  for (size_t i = 0; i < sizeof(T); ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

class BundleReader {
 public:
  explicit BundleReader(const std::string& path)
      : path_(path), in_(path, std::ios::binary), state_(XXH3_createState()) {
    XXH3_64bits_reset(state_);
  }
  ~BundleReader() { XXH3_freeState(state_); }

  Status Scan(const EntryVisitor& fn) {
    if (!in_) return Status::NotFound(fmt::format("{}: cannot open the bundle", path_));
    char magic[8];
    uint32_t version = 0;
    if (!Read(magic, 8) || std::memcmp(magic, kMagic, 8) != 0)
      return Status::Corruption(fmt::format("{}: not a holiscene bundle (no HSBUNDLE header)", path_));
    if (!ReadInt(&version)) return Truncated(0);
    if (version != kBundleVersion)
      return Status::FailedPrecondition(fmt::format(
          "{}: bundle format version {}, this build reads version {}{}", path_, version,
          kBundleVersion, version > kBundleVersion ? ": written by a newer holiscene" : ""));
    int64_t records = 0;
    std::string key, value;
    while (true) {
      char tag = 0;
      if (!Read(&tag, 1)) return Truncated(records);
      if (tag == 'E') break;
      if (tag != 'R')
        return Status::Corruption(fmt::format("{}: bad record tag after {} records", path_, records));
      uint32_t key_length = 0;
      uint64_t value_length = 0;
      if (!ReadInt(&key_length)) return Truncated(records);
      if (key_length == 0 || key_length > kMaxKey)
        return Status::Corruption(fmt::format("{}: record {}: key length {}", path_, records, key_length));
      key.resize(key_length);
      if (!Read(key.data(), key_length) || !ReadInt(&value_length)) return Truncated(records);
      if (value_length > kMaxValue)
        return Status::Corruption(fmt::format("{}: record {} ('{}'): value length {}", path_,
                                              records, key, value_length));
      value.resize(value_length);
      if (!Read(value.data(), value_length)) return Truncated(records);
      HS_RETURN_IF_ERROR(fn(key, value));
      ++records;
    }
    uint64_t count = 0, checksum = 0;
    if (!ReadInt(&count)) return Truncated(records);
    const uint64_t computed = XXH3_64bits_digest(state_);
    if (!ReadRaw(reinterpret_cast<char*>(&checksum), 8)) return Truncated(records);
    if (count != static_cast<uint64_t>(records) || checksum != computed)
      return Status::Corruption(fmt::format(
          "{}: the bundle's checksum or record count does not match its contents", path_));
    char extra;
    if (in_.read(&extra, 1).gcount() != 0)
      return Status::Corruption(fmt::format("{}: bytes after the bundle's end", path_));
    return Status::OK();
  }

 private:
  bool ReadRaw(char* p, size_t n) { return static_cast<size_t>(in_.read(p, n).gcount()) == n; }
  bool Read(char* p, size_t n) {
    if (!ReadRaw(p, n)) return false;
    XXH3_64bits_update(state_, p, n);
    return true;
  }
  template <typename T>
  bool ReadInt(T* v) {
    unsigned char b[sizeof(T)];
    if (!Read(reinterpret_cast<char*>(b), sizeof(T))) return false;
    *v = 0;
    for (size_t i = 0; i < sizeof(T); ++i) *v |= static_cast<T>(b[i]) << (8 * i);
    return true;
  }
  Status Truncated(int64_t records) const {
    return Status::Corruption(fmt::format("{}: the bundle is truncated (after {} records)", path_, records));
  }

  std::string path_;
  std::ifstream in_;
  XXH3_state_t* state_;
};

std::string ShardItem(int index, int count) {
  return fmt::format("@shard-{:05}-of-{:05}", index, count);
}
bool IsShardItem(std::string_view item) { return item.substr(0, 7) == "@shard-"; }

struct StageState {
  std::vector<holiscene::Manifest> whole;           // manifests of whole runs
  std::map<int, holiscene::Manifest> shards;         // by shard index
  int shard_count = 0;
  bool frame_items = false;  // holds items that are frames (for import --shard)
};

Status AddShard(StageState& st, const holiscene::Manifest& m, const std::string& stage,
                const std::string& where) {
  if (st.shard_count == 0) st.shard_count = m.shard_count();
  if (st.shard_count != m.shard_count())
    return Status::InvalidArgument(fmt::format(
        "{}: stage {}: a manifest of shard {}/{} beside shards of {}: merge the shards of one "
        "run (the same N)", where, stage, m.shard_index(), m.shard_count(), st.shard_count));
  if (m.shard_index() < 0 || m.shard_index() >= m.shard_count())
    return Status::Corruption(fmt::format("{}: stage {}: shard index {} of {}", where, stage,
                                          m.shard_index(), m.shard_count()));
  auto [it, inserted] = st.shards.emplace(m.shard_index(), m);
  if (!inserted) {
    const holiscene::Manifest& old = it->second;
    const bool better = (m.complete() && !old.complete()) ||
                        (m.complete() == old.complete() && m.items_done() > old.items_done());
    if (better) it->second = m;
  }
  return Status::OK();
}

}  // namespace

MergeSource StoreSource(ArtifactStore& store) {
  return {store.dir(), [&store](const EntryVisitor& fn) -> Status {
            HS_ASSIGN_OR_RETURN(auto txn, store.env().BeginRead());
            Status inner;
            HS_RETURN_IF_ERROR(ScanPrefix(*txn, "", [&](std::string_view k, std::string_view v) {
              inner = fn(k, v);
              return inner.ok();
            }));
            return inner;
          }};
}

MergeSource BundleSource(const std::string& path) {
  return {path, [path](const EntryVisitor& fn) { return BundleReader(path).Scan(fn); }};
}

StatusOr<std::vector<std::string>> BundleFiles(const std::string& path) {
  std::error_code ec;
  if (fs::is_regular_file(path, ec)) return std::vector<std::string>{path};
  if (!fs::is_directory(path, ec))
    return Status::NotFound(fmt::format("{}: no such bundle file or directory", path));
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(path, ec))
    if (e.is_regular_file() && e.path().extension() == ".hsb") out.push_back(e.path().string());
  if (ec) return Status::IOError(fmt::format("{}: {}", path, ec.message()));
  std::sort(out.begin(), out.end());
  if (out.empty()) return Status::NotFound(fmt::format("{}: no *.hsb bundles in the directory", path));
  return out;
}

StatusOr<int64_t> WriteBundle(ArtifactStore& store, const std::string& prefix,
                              const std::string& path) {
  const std::string tmp = path + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) return Status::IOError(fmt::format("{}: cannot write: {}", tmp, std::strerror(errno)));
  std::unique_ptr<XXH3_state_t, decltype(&XXH3_freeState)> state(XXH3_createState(), XXH3_freeState);
  XXH3_64bits_reset(state.get());
  bool write_ok = true;
  auto emit = [&](const std::string& bytes) {
    XXH3_64bits_update(state.get(), bytes.data(), bytes.size());
    write_ok = write_ok && std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  };
  std::string head(kMagic, 8);
  PutLE<uint32_t>(&head, kBundleVersion);
  emit(head);
  int64_t records = 0;
  Status scan = [&]() -> Status {
    HS_ASSIGN_OR_RETURN(auto txn, store.env().BeginRead());
    return ScanPrefix(*txn, prefix, [&](std::string_view k, std::string_view v) {
      std::string r(1, 'R');
      PutLE<uint32_t>(&r, static_cast<uint32_t>(k.size()));
      r.append(k);
      PutLE<uint64_t>(&r, v.size());
      emit(r);
      XXH3_64bits_update(state.get(), v.data(), v.size());
      write_ok = write_ok && std::fwrite(v.data(), 1, v.size(), f) == v.size();
      ++records;
      return write_ok;
    });
  }();
  std::string end(1, 'E');
  PutLE<uint64_t>(&end, static_cast<uint64_t>(records));
  emit(end);
  std::string sum;
  PutLE<uint64_t>(&sum, XXH3_64bits_digest(state.get()));
  write_ok = write_ok && std::fwrite(sum.data(), 1, sum.size(), f) == sum.size();
  write_ok = (std::fflush(f) == 0) && write_ok;
  write_ok = (std::fclose(f) == 0) && write_ok;
  if (!scan.ok() || !write_ok) {
    std::remove(tmp.c_str());
    HS_RETURN_IF_ERROR(scan);
    return Status::IOError(fmt::format("{}: write failed (disk full?)", tmp));
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) return Status::IOError(fmt::format("{}: {}", path, ec.message()));
  return records;
}

StatusOr<MergeSummary> MergeInto(ArtifactStore& dst, const std::vector<MergeSource>& sources,
                                 const MergeOptions& options) {
  const bool filtered = options.shard_count > 1;
  HS_ASSIGN_OR_RETURN(const auto dst_shard, StoreShard(dst));
  const bool dst_is_shard = dst_shard.second > 1;
  if (dst_is_shard && !(filtered && dst_shard == std::pair{options.shard_index, options.shard_count}))
    return Status::FailedPrecondition(fmt::format(
        "{}: a store of shard {}/{}: merge into a whole store (a new directory){}", dst.dir(),
        dst_shard.first, dst_shard.second,
        filtered ? "" : ", or import into it with its --shard"));

  // For a shard's import: the frames are the items of the dataset stages.
  std::unordered_set<std::string> frames;
  if (filtered)
    for (const MergeSource& src : sources)
      HS_RETURN_IF_ERROR(src.scan([&](std::string_view key, std::string_view) -> Status {
        auto parsed = ParseStoreKey(key);
        if (parsed.ok() && parsed->stage == "dataset" && !IsStageLevelItem(parsed->item))
          frames.insert(parsed->item);
        return Status::OK();
      }));

  MergeSummary summary;
  HS_ASSIGN_OR_RETURN(auto txn, dst.env().BeginWrite());
  if (filtered && !dst_is_shard) {
    HS_ASSIGN_OR_RETURN(auto cursor, txn->OpenCursor());
    HS_RETURN_IF_ERROR(cursor->SeekToFirst());
    if (cursor->Valid())
      return Status::FailedPrecondition(fmt::format(
          "{}: import --shard {}/{}: the store holds a whole run's stages; a shard's store is a "
          "directory of its own", dst.dir(), options.shard_index, options.shard_count));
    holiscene::Manifest marker;
    marker.set_stage("store-shard");
    marker.set_shard_index(options.shard_index);
    marker.set_shard_count(options.shard_count);
    HS_RETURN_IF_ERROR(PutMessage(*txn, kStoreShardKey, marker));
  }

  std::map<std::string, StageState> stages;
  for (const MergeSource& src : sources) {
    HS_RETURN_IF_ERROR(src.scan([&](std::string_view key, std::string_view value) -> Status {
      if (key == kStoreShardKey) return Status::OK();
      auto parsed = ParseStoreKey(key);
      if (!parsed.ok() || parsed->item.empty())
        return Status::Corruption(fmt::format("{}: key '{}' is not <stage>/<hex>/<item>", src.name, key));
      const std::string stage = parsed->stage + "/" + parsed->hex;
      HS_RETURN_IF_ERROR(VerifyEnvelope(value, key, nullptr).WithContext(src.name));
      StageState& st = stages[stage];
      const std::string& item = parsed->item;
      if (item == kManifestItem || IsShardItem(item)) {
        holiscene::Manifest m;
        HS_RETURN_IF_ERROR(DecodeEnvelope(value, key, &m).WithContext(src.name));
        if (m.shard_count() > 1) {
          if (!filtered) HS_RETURN_IF_ERROR(AddShard(st, m, stage, src.name));
        } else if (item == kManifestItem) {
          st.whole.push_back(std::move(m));
        }
        return Status::OK();
      }
      if (filtered && !IsStageLevelItem(item) && frames.count(item)) {
        st.frame_items = true;
        if (ShardOfItem(item, options.shard_count) != options.shard_index) return Status::OK();
      }
      std::string_view existing;
      const Status got = txn->Get(key, &existing);
      if (got.ok()) {
        if (existing != value)
          return Status::FailedPrecondition(fmt::format(
              "{}: key '{}' holds other bytes than the same key in {} (or an earlier source): "
              "nothing was merged", src.name, key, dst.dir()));
        summary.values_same++;
        return Status::OK();
      }
      if (!got.IsNotFound()) return got;
      HS_RETURN_IF_ERROR(txn->Put(key, value));
      summary.values_written++;
      return Status::OK();
    }));
  }

  for (auto& [stage, st] : stages) {
    const std::string prefix = stage + "/";
    const std::string manifest_key = prefix + std::string(kManifestItem);
    holiscene::Manifest existing;
    bool have_existing = false;
    {
      std::string_view bytes;
      const Status s = txn->Get(manifest_key, &bytes);
      if (s.ok()) {
        HS_RETURN_IF_ERROR(DecodeEnvelope(bytes, manifest_key, &existing));
        have_existing = true;
      } else if (!s.IsNotFound()) {
        return s;
      }
    }
    // What the destination holds: its frames, and the shard manifests of earlier merges.
    int64_t items = 0;
    std::vector<holiscene::Manifest> dst_shards;
    Status inner;
    HS_RETURN_IF_ERROR(ScanPrefix(*txn, prefix, [&](std::string_view k, std::string_view v) {
      const std::string_view item = k.substr(prefix.size());
      if (!IsStageLevelItem(item)) {
        ++items;
      } else if (IsShardItem(item)) {
        holiscene::Manifest m;
        inner = DecodeEnvelope(v, k, &m);
        dst_shards.push_back(std::move(m));
      }
      return inner.ok();
    }));
    HS_RETURN_IF_ERROR(inner);
    MergedStage out;
    out.key = stage;
    out.items = items;

    const holiscene::Manifest* whole_complete = nullptr;
    for (const holiscene::Manifest& m : st.whole)
      if (m.complete()) whole_complete = &m;
    if (have_existing && existing.complete() && existing.shard_count() <= 1) {
      out.complete = true;  // already whole here
    } else if (whole_complete != nullptr) {
      holiscene::Manifest m = *whole_complete;
      if (filtered && st.frame_items) {
        m.set_shard_index(options.shard_index);
        m.set_shard_count(options.shard_count);
        m.set_items_expected(items);
        m.set_items_done(items);
        out.shard_count = options.shard_count;
      }
      HS_RETURN_IF_ERROR(PutMessage(*txn, manifest_key, m));
      out.complete = true;
    } else if (!st.shards.empty() || !dst_shards.empty()) {
      for (const holiscene::Manifest& m : dst_shards)
        HS_RETURN_IF_ERROR(AddShard(st, m, stage, dst.dir()));
      const int n = st.shard_count;
      int64_t expected = 0, done = 0, runs = 0, updated = 0;
      double seconds = 0;
      bool all_complete = static_cast<int>(st.shards.size()) == n;
      for (const auto& [index, m] : st.shards) {
        HS_RETURN_IF_ERROR(PutMessage(*txn, prefix + ShardItem(index, n), m));
        expected += m.items_expected();
        done += m.items_done();
        runs += m.runs();
        seconds += m.wall_seconds();
        updated = std::max(updated, m.updated_unix());
        all_complete = all_complete && m.complete();
      }
      holiscene::Manifest merged = st.shards.begin()->second;
      merged.set_items_expected(expected);
      merged.set_items_done(done);
      merged.set_runs(static_cast<int32_t>(runs));
      merged.set_wall_seconds(seconds);
      merged.set_updated_unix(updated);
      merged.set_complete(all_complete);
      if (all_complete) {
        if (items != expected)
          return Status::Corruption(fmt::format(
              "stage {}: its {} shards' manifests count {} frames, {} are stored: nothing was "
              "merged", stage, n, expected, items));
        merged.clear_shard_index();
        merged.clear_shard_count();
      } else {
        merged.set_shard_index(0);
        merged.set_shard_count(n);
      }
      HS_RETURN_IF_ERROR(PutMessage(*txn, manifest_key, merged));
      out.complete = all_complete;
      out.shards_present = static_cast<int>(st.shards.size());
      out.shard_count = n;
    } else if (!have_existing && !st.whole.empty() && !filtered) {
      // An interrupted whole run: its manifest, so a rerun resumes here.
      const holiscene::Manifest* most = &st.whole.front();
      for (const holiscene::Manifest& m : st.whole)
        if (m.items_done() > most->items_done()) most = &m;
      HS_RETURN_IF_ERROR(PutMessage(*txn, manifest_key, *most));
    }
    summary.stages.push_back(out);
  }
  HS_RETURN_IF_ERROR(txn->Commit());
  return summary;
}

namespace {

// A manifest's fields that say what the stage is and holds (not when or how it was made).
std::string ManifestGist(const holiscene::Manifest& m) {
  holiscene::Manifest g;
  g.set_stage(m.stage());
  g.set_key_hex(m.key_hex());
  g.set_code_version(m.code_version());
  g.set_config_text(m.config_text());
  *g.mutable_input_keys() = m.input_keys();
  g.set_items_expected(m.items_expected());
  g.set_items_done(m.items_done());
  g.set_complete(m.complete());
  g.set_tool_version(m.tool_version());
  std::string out;
  g.SerializeToString(&out);
  return out;
}

// Key -> what is compared of its value: an XXH3-128 of the bytes, or a manifest's gist.
using Digests = std::map<std::string, std::string>;

Status Digest(const MergeSource& src, Digests* out) {
  return src.scan([&](std::string_view key, std::string_view value) -> Status {
    if (key == kStoreShardKey) return Status::OK();
    auto parsed = ParseStoreKey(key);
    if (parsed.ok() && IsShardItem(parsed->item)) return Status::OK();
    if (parsed.ok() && parsed->item == kManifestItem) {
      holiscene::Manifest m;
      HS_RETURN_IF_ERROR(DecodeEnvelope(value, key, &m).WithContext(src.name));
      (*out)[std::string(key)] = "M" + ManifestGist(m);
      return Status::OK();
    }
    const XXH128_hash_t h = XXH3_128bits(value.data(), value.size());
    (*out)[std::string(key)] = fmt::format("V{:016x}{:016x}", h.high64, h.low64);
    return Status::OK();
  });
}

}  // namespace

StatusOr<StoreDiff> CompareSources(const MergeSource& a, const MergeSource& b) {
  Digests da, db;
  HS_RETURN_IF_ERROR(Digest(a, &da));
  HS_RETURN_IF_ERROR(Digest(b, &db));
  StoreDiff diff;
  constexpr size_t kExamples = 12;
  auto note = [&](std::string line) {
    if (diff.examples.size() < kExamples) diff.examples.push_back(std::move(line));
  };
  auto ia = da.begin();
  auto ib = db.begin();
  while (ia != da.end() || ib != db.end()) {
    if (ib == db.end() || (ia != da.end() && ia->first < ib->first)) {
      ++diff.only_a;
      note(fmt::format("only in {}: {}", a.name, ia->first));
      ++ia;
    } else if (ia == da.end() || ib->first < ia->first) {
      ++diff.only_b;
      note(fmt::format("only in {}: {}", b.name, ib->first));
      ++ib;
    } else {
      const bool manifest = ia->second[0] == 'M';
      if (ia->second != ib->second) {
        ++diff.differ;
        note(fmt::format("{} differs: {}", manifest ? "manifest" : "value", ia->first));
      } else if (manifest) {
        ++diff.manifests_equal;
      } else {
        ++diff.values_equal;
      }
      ++ia;
      ++ib;
    }
  }
  return diff;
}

}  // namespace hs
