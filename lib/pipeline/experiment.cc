#include "lib/pipeline/experiment.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <string_view>

#include <fmt/format.h>
#include <google/protobuf/descriptor.h>
#include <google/protobuf/text_format.h>

#include "lib/core/proto_text.h"

namespace hs {
namespace {

namespace pb = google::protobuf;

// "FILE:LINE:COL" of the value at `names` (a path of field names from the top) and, for a
// repeated last field, `index`; just FILE when the parser did not see it (a default).
std::string Where(const std::string& path, const pb::TextFormat::ParseInfoTree* tree,
                  const pb::Descriptor* d, std::initializer_list<std::string_view> names,
                  int index = -1) {
  const pb::FieldDescriptor* f = nullptr;
  size_t depth = 0;
  for (std::string_view name : names) {
    f = d == nullptr ? nullptr : d->FindFieldByName(std::string(name));
    if (f == nullptr || tree == nullptr) return path;
    if (++depth == names.size()) break;
    tree = tree->GetTreeForNested(f, -1);
    d = f->message_type();
  }
  const pb::TextFormat::ParseLocation loc = tree->GetLocation(f, f->is_repeated() ? index : -1);
  if (loc.line < 0) return path;
  return fmt::format("{}:{}:{}", path, loc.line + 1, loc.column + 1);
}

// Every float and double the file sets is finite: the schema's ranges let an "inf" through a
// field bounded on one side only, and no stage means anything by it.
Status CheckFinite(const pb::Message& m, const pb::TextFormat::ParseInfoTree* tree,
                   const std::string& source, const std::string& prefix) {
  const pb::Reflection* r = m.GetReflection();
  std::vector<const pb::FieldDescriptor*> fields;
  r->ListFields(m, &fields);
  for (const pb::FieldDescriptor* f : fields) {
    const std::string name = prefix.empty() ? f->name() : prefix + "." + f->name();
    const int n = f->is_repeated() ? r->FieldSize(m, f) : 1;
    for (int i = 0; i < n; ++i) {
      const int at = f->is_repeated() ? i : -1;
      if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE) {
        HS_RETURN_IF_ERROR(CheckFinite(
            f->is_repeated() ? r->GetRepeatedMessage(m, f, i) : r->GetMessage(m, f),
            tree ? tree->GetTreeForNested(f, at) : nullptr, source,
            f->is_repeated() ? fmt::format("{}[{}]", name, i) : name));
        continue;
      }
      double v = 0;
      if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_DOUBLE)
        v = f->is_repeated() ? r->GetRepeatedDouble(m, f, i) : r->GetDouble(m, f);
      else if (f->cpp_type() == pb::FieldDescriptor::CPPTYPE_FLOAT)
        v = f->is_repeated() ? r->GetRepeatedFloat(m, f, i) : r->GetFloat(m, f);
      else
        continue;
      if (std::isfinite(v)) continue;
      std::string where = source;
      if (tree != nullptr) {
        const pb::TextFormat::ParseLocation loc = tree->GetLocation(f, at);
        if (loc.line >= 0) where = fmt::format("{}:{}:{}", source, loc.line + 1, loc.column + 1);
      }
      return Status::InvalidArgument(fmt::format(
          "{}: field '{}' = {} is not a finite number", where,
          f->is_repeated() ? fmt::format("{}[{}]", name, i) : name, FormatDoubleRoundTrip(v)));
    }
  }
  return Status::OK();
}

// What a single field's (min_value)/(max_value) cannot say: the grids of values (repeated
// fields carry no bounds in the schema) and the pairs that must be ordered.
Status CheckExperiment(const holiscene::ExperimentConfig& e,
                       const pb::TextFormat::ParseInfoTree* tree, const std::string& path) {
  const pb::Descriptor* d = holiscene::ExperimentConfig::descriptor();
  auto positive_grid = [&](const auto& values, std::string_view section, std::string_view sub,
                           std::string_view field) -> Status {
    for (int i = 0; i < values.size(); ++i) {
      if (values.Get(i) > 0) continue;
      const std::string where =
          sub.empty() ? Where(path, tree, d, {section, field}, i)
                      : Where(path, tree, d, {section, sub, field}, i);
      const std::string name = sub.empty() ? fmt::format("{}.{}", section, field)
                                           : fmt::format("{}.{}.{}", section, sub, field);
      return Status::InvalidArgument(fmt::format("{}: field '{}[{}]' = {} must be > 0", where,
                                                 name, i, FormatDoubleRoundTrip(values.Get(i))));
    }
    return Status::OK();
  };
  HS_RETURN_IF_ERROR(positive_grid(e.ranker().c_values(), "ranker", "", "c_values"));
  HS_RETURN_IF_ERROR(positive_grid(e.ranker().gamma_values(), "ranker", "", "gamma_values"));
  const holiscene::UnaryModelsConfig& u = e.unary_models();
  HS_RETURN_IF_ERROR(positive_grid(u.geometry_c_values(), "unary_models", "", "geometry_c_values"));
  HS_RETURN_IF_ERROR(
      positive_grid(u.geometry_gamma_values(), "unary_models", "", "geometry_gamma_values"));
  HS_RETURN_IF_ERROR(positive_grid(u.scene_c_values(), "unary_models", "", "scene_c_values"));
  HS_RETURN_IF_ERROR(positive_grid(u.scene_gamma_values(), "unary_models", "", "scene_gamma_values"));
  HS_RETURN_IF_ERROR(positive_grid(e.crf().learning().c_values(), "crf", "learning", "c_values"));
  HS_RETURN_IF_ERROR(
      positive_grid(e.crf().learning().epsilon_values(), "crf", "learning", "epsilon_values"));
  for (int i = 0; i < e.crf().inference().k_size(); ++i)
    if (e.crf().inference().k(i) < 1)
      return Status::InvalidArgument(fmt::format(
          "{}: field 'crf.inference.k[{}]' = {} must be >= 1",
          Where(path, tree, d, {"crf", "inference", "k"}, i), i, e.crf().inference().k(i)));
  // Subframes are rectangles of that fraction of the image.
  const auto& scales = e.proposals().subframe_scales();
  for (int i = 0; i < scales.size(); ++i)
    if (!(scales.Get(i) > 0 && scales.Get(i) <= 1))
      return Status::InvalidArgument(fmt::format(
          "{}: field 'proposals.subframe_scales[{}]' = {} is out of range (0, 1]",
          Where(path, tree, d, {"proposals", "subframe_scales"}, i), i,
          FormatDoubleRoundTrip(scales.Get(i))));
  if (e.has_layout() && !(e.layout().min_depth_m() < e.layout().max_depth_m()))
    return Status::InvalidArgument(fmt::format(
        "{}: field 'layout.max_depth_m' = {} is not above layout.min_depth_m = {}",
        Where(path, tree, d, {"layout", e.layout().has_max_depth_m() ? "max_depth_m" : "min_depth_m"}),
        FormatDoubleRoundTrip(e.layout().max_depth_m()),
        FormatDoubleRoundTrip(e.layout().min_depth_m())));
  return Status::OK();
}

// The parser's type errors ("FILE:L:C: Expected integer, got: \"two\"") do not say which field:
// the name before the ':' that precedes column C on line L does.
std::string NameTheField(const std::string& message, const std::string& text,
                         const std::string& path) {
  if (message.rfind(path + ":", 0) != 0 || message.find("field") != std::string::npos)
    return message;
  int line = 0, column = 0;
  if (std::sscanf(message.c_str() + path.size(), ":%d:%d:", &line, &column) != 2 || line < 1 ||
      column < 1)
    return message;
  size_t start = 0;
  for (int l = 1; l < line && start != std::string::npos; ++l) {
    start = text.find('\n', start);
    if (start != std::string::npos) ++start;
  }
  if (start == std::string::npos) return message;
  const std::string before =
      text.substr(start, std::min<size_t>(static_cast<size_t>(column - 1), text.size() - start));
  const size_t colon = before.rfind(':');
  if (colon == std::string::npos) return message;
  size_t end = colon;
  while (end > 0 && before[end - 1] == ' ') --end;
  size_t begin = end;
  while (begin > 0 && (std::isalnum(static_cast<unsigned char>(before[begin - 1])) ||
                       before[begin - 1] == '_'))
    --begin;
  if (begin == end) return message;
  return fmt::format("{} (field '{}')", message, before.substr(begin, end - begin));
}

}  // namespace

StatusOr<holiscene::ExperimentConfig> LoadExperiment(const std::string& path) {
  holiscene::ExperimentConfig config;
  std::string text;
  HS_RETURN_IF_ERROR(ReadFileToString(path, &text));
  // Unknown fields, type errors and the schema's ranges, with the first one's position.
  const Status parsed = ParseTextProto(text, path, &config);
  if (!parsed.ok()) return Status(parsed.code(), NameTheField(parsed.message(), text, path));
  // Parsed again only for the positions of what the checks below refuse (the text parsed).
  holiscene::ExperimentConfig located;
  pb::TextFormat::Parser parser;
  pb::TextFormat::ParseInfoTree tree;
  parser.WriteLocationsTo(&tree);
  const bool have_tree = parser.ParseFromString(text, &located);
  HS_RETURN_IF_ERROR(CheckFinite(config, have_tree ? &tree : nullptr, path, ""));
  HS_RETURN_IF_ERROR(CheckExperiment(config, have_tree ? &tree : nullptr, path));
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
