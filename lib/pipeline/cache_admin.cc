#include "lib/pipeline/cache_admin.h"

#include <map>

#include <fmt/format.h>
#include <google/protobuf/text_format.h>
#include <google/protobuf/unknown_field_set.h>

#include "lib/core/proto_text.h"
#include "lib/store/stage_key.h"

namespace hs {

std::string FormatBytes(int64_t bytes) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  double v = static_cast<double>(bytes);
  int u = 0;
  while (v >= 1024 && u < 4) {
    v /= 1024;
    ++u;
  }
  return u == 0 ? fmt::format("{} B", bytes) : fmt::format("{:.1f} {}", v, units[u]);
}

StatusOr<std::vector<StageListing>> ListStages(ArtifactStore& store, const std::string& prefix) {
  std::vector<StageListing> out;
  HS_ASSIGN_OR_RETURN(auto txn, store.env().BeginRead());
  Status inner;
  HS_RETURN_IF_ERROR(ScanPrefix(*txn, prefix, [&](std::string_view key, std::string_view value) {
    auto parsed = ParseStoreKey(key);
    std::string stage = parsed.ok() ? parsed->stage : "?";
    std::string hex = parsed.ok() ? parsed->hex : std::string(key);
    if (out.empty() || out.back().stage != stage || out.back().hex != hex) {
      StageListing l;
      l.stage = stage;
      l.hex = hex;
      out.push_back(std::move(l));
    }
    StageListing& l = out.back();
    l.bytes += static_cast<int64_t>(key.size() + value.size());
    if (parsed.ok() && parsed->item == kManifestItem) {
      const Status s = DecodeEnvelope(value, key, &l.manifest);
      if (!s.ok()) {
        inner = s;
        return false;
      }
      l.has_manifest = true;
    } else if (!parsed.ok() || !IsStageLevelItem(parsed->item)) {
      l.items++;
    }
    return true;
  }));
  HS_RETURN_IF_ERROR(inner);
  return out;
}

StatusOr<VerifyReport> VerifyStore(ArtifactStore& store) {
  VerifyReport report;
  HS_ASSIGN_OR_RETURN(auto txn, store.env().BeginRead());
  struct Counts {
    int64_t items = 0;
    bool complete = false;
    int64_t expected = 0;
    bool has_manifest = false;
  };
  std::map<std::string, Counts> stages;
  HS_RETURN_IF_ERROR(ScanPrefix(*txn, "", [&](std::string_view key, std::string_view value) {
    report.values++;
    report.bytes += static_cast<int64_t>(value.size());
    const Status s = VerifyEnvelope(value, key, nullptr);
    if (!s.ok()) report.bad.push_back(s.message());
    auto parsed = ParseStoreKey(key);
    if (!parsed.ok()) {
      report.bad.push_back(fmt::format("key '{}': not a stage key", key));
      return true;
    }
    Counts& c = stages[parsed->stage + "/" + parsed->hex];
    if (parsed->item == kManifestItem) {
      holiscene::Manifest m;
      if (s.ok() && DecodeEnvelope(value, key, &m).ok()) {
        c.has_manifest = true;
        c.complete = m.complete();
        c.expected = m.items_expected();
      }
    } else if (!IsStageLevelItem(parsed->item)) {
      c.items++;
    }
    return true;
  }));
  report.stages = static_cast<int64_t>(stages.size());
  for (const auto& [stage, c] : stages) {
    if (c.has_manifest && c.complete && c.items != c.expected)
      report.bad.push_back(fmt::format("stage '{}': manifest says complete with {} items, {} stored",
                                       stage, c.expected, c.items));
  }
  return report;
}

StatusOr<int64_t> RemovePrefix(ArtifactStore& store, const std::string& prefix) {
  if (prefix.empty())
    return Status::InvalidArgument("rm: an empty prefix would delete everything; name a prefix");
  int64_t removed = 0;
  constexpr int kPerTransaction = 4096;
  while (true) {
    std::vector<std::string> keys;
    {
      HS_ASSIGN_OR_RETURN(auto read, store.env().BeginRead());
      HS_RETURN_IF_ERROR(ScanPrefix(*read, prefix, [&](std::string_view key, std::string_view) {
        keys.emplace_back(key);
        return keys.size() < kPerTransaction;
      }));
    }
    if (keys.empty()) break;
    HS_ASSIGN_OR_RETURN(auto txn, store.env().BeginWrite());
    for (const std::string& k : keys) {
      const Status s = txn->Delete(k);
      if (!s.ok() && !s.IsNotFound()) return s;
    }
    HS_RETURN_IF_ERROR(txn->Commit());
    removed += static_cast<int64_t>(keys.size());
  }
  return removed;
}

StatusOr<std::string> ShowKey(ArtifactStore& store, const std::string& key) {
  HS_ASSIGN_OR_RETURN(auto txn, store.env().BeginRead());
  std::string_view bytes;
  const Status s = txn->Get(key, &bytes);
  if (s.ok()) {
    std::string schema;
    HS_RETURN_IF_ERROR(VerifyEnvelope(bytes, key, &schema));
    auto message = DecodeAnyEnvelope(bytes, key);
    const std::string size = FormatBytes(static_cast<int64_t>(bytes.size()));
    if (message.ok()) return fmt::format("# {} ({})\n{}", schema, size, ToTextFormat(**message));
    if (!message.status().IsNotFound()) return message.status();
    // A schema this build does not link: show the fields by number rather than nothing.
    holiscene::Envelope envelope;
    envelope.ParseFromArray(bytes.data(), static_cast<int>(bytes.size()));
    google::protobuf::UnknownFieldSet fields;
    fields.ParseFromString(envelope.payload());
    std::string text;
    google::protobuf::TextFormat::PrintUnknownFieldsToString(fields, &text);
    return fmt::format("# {} ({}; schema not known to this build, fields by number)\n{}", schema,
                       size, text);
  }
  if (!s.IsNotFound()) return s;
  // Not a value: a stage, "<stage>/<hex>" with or without the trailing '/'.
  std::string stage = key;
  while (!stage.empty() && stage.back() == '/') stage.pop_back();
  auto as_key = ParseStoreKey(stage);
  auto parsed = ParseStageKey(stage);
  if (!parsed.ok() || !as_key->item.empty())
    return Status::NotFound(fmt::format("{}: no key '{}' (see hs-cache ls)", store.dir(), key));
  holiscene::Manifest manifest;
  int64_t items = 0;
  const std::string prefix = parsed->Prefix();
  HS_RETURN_IF_ERROR(ScanPrefix(*txn, prefix, [&](std::string_view k, std::string_view) {
    if (!IsStageLevelItem(k.substr(prefix.size()))) items++;
    return true;
  }));
  const Status ms = GetMessage(*txn, parsed->ManifestKey(), &manifest);
  if (ms.IsNotFound() && items == 0)
    return Status::NotFound(fmt::format("{}: no stage '{}' (see hs-cache ls)", store.dir(), stage));
  if (!ms.ok() && !ms.IsNotFound()) return ms;
  std::string out = fmt::format("# stage {}: {} items stored\n", stage, items);
  if (ms.ok()) out += ToTextFormat(manifest);
  else out += "# no manifest\n";
  return out;
}

StatusOr<std::string> StoreStats(ArtifactStore& store) {
  HS_ASSIGN_OR_RETURN(EnvironmentStats s, store.env().Stats());
  return fmt::format(
      "store: {}\nmap size: {}\nused: {}\nfile: {}\nentries: {}\nbtree depth: {}\n"
      "page size: {}\nreaders: {}/{}\n",
      store.dir(), FormatBytes(static_cast<int64_t>(s.map_size)),
      FormatBytes(static_cast<int64_t>(s.used_bytes)),
      FormatBytes(static_cast<int64_t>(s.file_bytes)), s.entries, s.depth, s.page_size,
      s.readers_used, s.max_readers);
}

}  // namespace hs
