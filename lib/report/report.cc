// Building the report's document from the stored metrics, and writing its files; see report.h.
#include "lib/report/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "lib/eval/svg_plot.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/metrics_stage.h"
#include "lib/pipeline/show.h"
#include "lib/report/charts.h"
#include "lib/report/html.h"
#include "lib/report/markdown.h"
#include "lib/report/paper_figures.h"
#include "schemas/dataset.pb.h"

#ifndef HS_VERSION
#define HS_VERSION "dev"
#endif

namespace hs::report {
namespace {

using Json = nlohmann::ordered_json;

// ---------------------------------------------------------------------------------------------
// What one experiment has stored.

struct StoredEvaluation {
  StoredMetrics stored;
  Json json;
};

struct Experiment {
  const ExperimentInput* input = nullptr;
  size_t index = 0;
  std::string name, file, description, dataset, dataset_key, split;
  std::set<std::string> applicable;
  std::map<std::string, StoredEvaluation> metrics;
  std::map<std::string, Status> unread;  // evaluation -> why it could not be read

  const Json* Get(const std::string& evaluation) const {
    auto it = metrics.find(evaluation);
    return it == metrics.end() ? nullptr : &it->second.json;
  }
  std::string Command(const std::string& evaluation) const {
    std::string c = "hs-eval " + evaluation + " --experiment " + file;
    if (!input->cache_flag.empty()) c += " --cache " + input->cache_flag;
    return c;
  }
};

// "demo (synthetic, NYUv2 layout)": the dataset's folder name and what kind of data it is.
std::string DatasetLabel(const holiscene::ExperimentConfig& x) {
  const std::filesystem::path path(x.dataset().path());
  std::string name = path.has_extension() ? path.parent_path().filename().string()
                                          : path.filename().string();
  if (name == "." || name == "..") name.clear();
  std::string kind;
  switch (x.dataset().source()) {
    case holiscene::DatasetConfig::NYUV2: kind = "NYUv2 layout"; break;
    case holiscene::DatasetConfig::SUNRGBD: kind = "SUN RGB-D"; break;
    default: kind = "frame folder"; break;
  }
  if (!x.eval().synth_truth().empty()) kind = "synthetic, " + kind;
  return name.empty() ? kind : name + " (" + kind + ")";
}

StatusOr<Experiment> LoadExperiment(const ExperimentInput& in, size_t index) {
  if (in.context == nullptr || in.context->store == nullptr || in.context->experiment == nullptr)
    return Status::InvalidArgument("report: experiment " + in.file + " has no store or config");
  const StageContext& context = *in.context;
  const holiscene::ExperimentConfig& x = *context.experiment;
  Experiment e;
  e.input = &in;
  e.index = index;
  e.file = in.file;
  e.name = x.name();
  if (e.name.empty())
    e.name = std::filesystem::path(in.file).parent_path().filename().string();
  if (e.name.empty()) e.name = in.file;
  e.description = x.description();
  e.dataset = DatasetLabel(x);
  // Every stored figure is found by keys derived from the dataset's files: without them there
  // is nothing to find, and saying so once beats a page of "not evaluated".
  auto dataset_key = DatasetStageKey(x, context.experiment_dir);
  if (!dataset_key.ok())
    return dataset_key.status().WithContext("experiment " + in.file + ": the dataset's key");
  e.dataset_key = dataset_key->ToString();
  auto split = EvalSplit(context);
  e.split = split.ok() ? *split : "?";
  for (const std::string& name : ApplicableEvaluations(context)) e.applicable.insert(name);
  for (const std::string& name : EvaluationNames()) {
    if (e.applicable.count(name) == 0) continue;
    auto stored = ReadStoredMetrics(context, name);
    if (!stored.ok()) {
      // Damaged bytes or a store that cannot be read are errors; anything else (not stored,
      // or its inputs' keys not computable) is said in the report.
      const StatusCode code = stored.status().code();
      if (code == StatusCode::kCorruption || code == StatusCode::kIOError)
        return stored.status().WithContext("experiment " + in.file);
      e.unread.emplace(name, stored.status());
      continue;
    }
    Json json = Json::parse(stored->metrics.json(), nullptr, /*allow_exceptions=*/false);
    if (json.is_discarded() || !json.is_object())
      return Status::Corruption(stored->key.ItemKey(kMetricsItem) +
                                ": the stored figures are not a JSON object");
    e.metrics.emplace(name, StoredEvaluation{std::move(*stored), std::move(json)});
  }
  return e;
}

// ---------------------------------------------------------------------------------------------
// JSON access, defensively: an absent or null field is nullopt / nullptr.

const Json* At(const Json* j, std::string_view key) {
  if (j == nullptr || !j->is_object()) return nullptr;
  auto it = j->find(std::string(key));
  return it == j->end() ? nullptr : &*it;
}
template <typename... Keys>
const Json* At(const Json* j, std::string_view key, Keys... rest) {
  return At(At(j, key), rest...);
}
std::optional<double> Number(const Json* j) {
  if (j == nullptr || !j->is_number()) return std::nullopt;
  const double v = j->get<double>();
  return std::isfinite(v) ? std::optional<double>(v) : std::nullopt;
}
std::string String(const Json* j, std::string fallback = "") {
  return j != nullptr && j->is_string() ? j->get<std::string>() : fallback;
}
std::vector<std::string> Strings(const Json* j) {
  std::vector<std::string> out;
  if (j == nullptr || !j->is_array()) return out;
  for (const Json& v : *j)
    if (v.is_string()) out.push_back(v.get<std::string>());
  return out;
}
std::vector<std::string> Keys(const Json* j) {
  std::vector<std::string> out;
  if (j == nullptr || !j->is_object()) return out;
  for (auto it = j->begin(); it != j->end(); ++it) out.push_back(it.key());
  return out;
}
std::vector<double> Numbers(const Json* j) {
  std::vector<double> out;
  if (j == nullptr || !j->is_array()) return out;
  for (const Json& v : *j) out.push_back(v.is_number() ? v.get<double>() : std::nan(""));
  return out;
}
// Appends the names of `more` not yet in `into`, keeping the first-seen order.
void Union(std::vector<std::string>* into, const std::vector<std::string>& more) {
  for (const std::string& s : more)
    if (std::find(into->begin(), into->end(), s) == into->end()) into->push_back(s);
}

// ---------------------------------------------------------------------------------------------
// Cells.

Cell TextCell(std::string text) { return {std::move(text), Cell::Kind::kText}; }
Cell MissingCell() { return {"-", Cell::Kind::kMissing}; }
Cell NumberCell(std::optional<double> v, int decimals, double scale = 1) {
  if (!v) return MissingCell();
  return {fmt::format("{:.{}f}", *v * scale, decimals), Cell::Kind::kNumber};
}
// A fraction shown in percent with one decimal.
Cell Percent(std::optional<double> v) { return NumberCell(v, 1, 100); }
// A published figure; "-" (still in the paper's column) when the paper gives none. `decimals`:
// as many as the paper prints.
Cell PaperPercent(std::optional<double> v, int decimals = 1) {
  Cell c = NumberCell(v, decimals, 100);
  c.kind = Cell::Kind::kPaper;
  return c;
}
Cell PaperCount(std::optional<double> v) {
  Cell c = NumberCell(v, 0);
  c.kind = Cell::Kind::kPaper;
  return c;
}
Cell CountCell(std::optional<double> v) { return NumberCell(v, 0); }
// Any JSON leaf, as it reads best.
Cell ValueCell(const Json* j) {
  if (j == nullptr || j->is_null()) return MissingCell();
  if (j->is_boolean()) return TextCell(j->get<bool>() ? "yes" : "no");
  if (j->is_number_integer()) return {std::to_string(j->get<long long>()), Cell::Kind::kNumber};
  if (j->is_number()) {
    const double v = j->get<double>();
    if (!std::isfinite(v)) return MissingCell();
    return {fmt::format("{:.4g}", v), Cell::Kind::kNumber};
  }
  if (j->is_string()) return TextCell(j->get<std::string>());
  if (j->is_array()) {
    std::string text;
    for (const Json& v : *j)
      text += (text.empty() ? "" : "; ") + (v.is_string() ? v.get<std::string>() : v.dump());
    return TextCell(text);
  }
  return TextCell(j->dump());
}

// Marks the largest number of column `column` over the rows [begin, end) bold.
void MarkMax(Table* table, size_t column, size_t begin, size_t end) {
  double best = -1e300;
  for (size_t r = begin; r < end && r < table->rows.size(); ++r) {
    const Row& row = table->rows[r];
    if (!row.group.empty() || column >= row.cells.size()) continue;
    if (row.cells[column].kind != Cell::Kind::kNumber) continue;
    best = std::max(best, std::strtod(row.cells[column].text.c_str(), nullptr));
  }
  if (best <= 0) return;  // nothing, or every figure 0: nothing stands out
  for (size_t r = begin; r < end && r < table->rows.size(); ++r) {
    Row& row = table->rows[r];
    if (!row.group.empty() || column >= row.cells.size()) continue;
    if (row.cells[column].kind == Cell::Kind::kNumber &&
        std::strtod(row.cells[column].text.c_str(), nullptr) == best)
      row.cells[column].strong = true;
  }
}

// ---------------------------------------------------------------------------------------------
// Tables with one column group per experiment (and one for the paper).

struct ColumnLayout {
  std::vector<std::string> labels;                   // the leading label columns
  std::vector<std::vector<std::string>> per_experiment;  // sub-columns of each experiment
  std::vector<std::string> paper;                    // sub-columns of "paper (NYUv2)"; empty = none
};

Table GroupedTable(std::string id, std::string title, std::string caption,
                   const std::vector<const Experiment*>& experiments, const ColumnLayout& layout) {
  Table t;
  t.id = std::move(id);
  t.title = std::move(title);
  t.caption = std::move(caption);
  std::vector<HeaderCell> top, bottom;
  for (const std::string& l : layout.labels) {
    top.push_back({"", 1});
    bottom.push_back({l, 1});
  }
  for (size_t i = 0; i < experiments.size(); ++i) {
    const auto& subs = layout.per_experiment[i];
    top.push_back({experiments[i]->name, static_cast<int>(subs.size()), false,
                   experiments[i]->dataset});
    for (const std::string& s : subs) bottom.push_back({s, 1});
  }
  if (!layout.paper.empty()) {
    top.push_back({"paper (NYUv2)", static_cast<int>(layout.paper.size()), true});
    for (const std::string& s : layout.paper) bottom.push_back({s, 1, true});
  }
  t.header = {top, bottom};
  return t;
}

// Every experiment with the same sub-columns.
ColumnLayout SameColumns(std::vector<std::string> labels, size_t experiments,
                         const std::vector<std::string>& subs, std::vector<std::string> paper = {}) {
  return {std::move(labels), std::vector<std::vector<std::string>>(experiments, subs),
          std::move(paper)};
}

// One column per experiment, no sub-columns: a single header row.
Table SimpleTable(std::string id, std::string title, std::string caption, std::string label,
                  const std::vector<const Experiment*>& experiments) {
  Table t;
  t.id = std::move(id);
  t.title = std::move(title);
  t.caption = std::move(caption);
  std::vector<HeaderCell> header = {{std::move(label), 1}};
  for (const Experiment* e : experiments) header.push_back({e->name, 1, false, e->dataset});
  t.header = {header};
  return t;
}

// ---------------------------------------------------------------------------------------------
// Sections' shared parts.

// The experiments that stored `evaluation`; a note for each of the others.
std::vector<const Experiment*> Having(const std::vector<Experiment>& experiments,
                                      const std::string& evaluation, Section* section) {
  std::vector<const Experiment*> out;
  for (const Experiment& e : experiments) {
    if (e.metrics.count(evaluation) > 0) {
      out.push_back(&e);
      continue;
    }
    Note note;
    if (e.applicable.count(evaluation) == 0) {
      note.kind = Note::Kind::kInfo;
      note.text = e.name + ": " + evaluation +
                  " does not apply to this experiment (its config lacks the sections it needs).";
    } else {
      const Status& why = e.unread.at(evaluation);
      note.kind = why.IsNotFound() ? Note::Kind::kNotEvaluated : Note::Kind::kWarning;
      note.text = e.name + ": " + evaluation + ": not evaluated: run";
      note.command = e.Command(evaluation);
      if (!why.IsNotFound() || why.message().find("not evaluated") == std::string::npos)
        note.text = e.name + ": " + evaluation + ": " + why.message() + "; not evaluated: run";
    }
    section->blocks.push_back(std::move(note));
  }
  return out;
}

void AddProvenance(const std::vector<const Experiment*>& experiments,
                   const std::vector<std::string>& evaluations, Section* section) {
  Provenance p;
  for (const Experiment* e : experiments)
    for (const std::string& name : evaluations) {
      auto it = e->metrics.find(name);
      if (it == e->metrics.end()) continue;
      const StoredMetrics& s = it->second.stored;
      ProvenanceEntry entry;
      entry.experiment = e->name;
      entry.experiment_file = e->file;
      entry.evaluation = name;
      entry.key = s.key.ToString();
      entry.input_keys.assign(s.manifest.input_keys().begin(), s.manifest.input_keys().end());
      entry.config_text = s.manifest.config_text();
      entry.dataset_key = e->dataset_key;
      entry.updated_unix = s.manifest.updated_unix();
      entry.tool_version = s.manifest.tool_version();
      entry.wall_seconds = s.manifest.wall_seconds();
      p.entries.push_back(std::move(entry));
    }
  if (!p.entries.empty()) section->blocks.push_back(std::move(p));
}

std::string FigureId(std::string_view stem, size_t experiment, std::string_view what = "") {
  std::string id = std::string(stem) + "-" + std::to_string(experiment);
  if (!what.empty()) id += "-" + std::string(what);
  for (char& c : id)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_') c = '_';
  return id;
}

void AddSvgOrWarning(StatusOr<std::string> svg, Figure figure, std::vector<Block>* blocks) {
  if (!svg.ok()) {
    blocks->push_back(Note{Note::Kind::kWarning,
                           figure.title + ": cannot draw: " + svg.status().message(), ""});
    return;
  }
  figure.svg = std::move(*svg);
  blocks->push_back(std::move(figure));
}

void AddSvgToGrid(StatusOr<std::string> svg, Figure figure, FigureGrid* grid,
                  std::vector<Block>* warnings) {
  if (!svg.ok()) {
    warnings->push_back(Note{Note::Kind::kWarning,
                             figure.title + ": cannot draw: " + svg.status().message(), ""});
    return;
  }
  figure.svg = std::move(*svg);
  grid->figures.push_back(std::move(figure));
}

// The configurations of the detection evaluations, in their order ("baseline" first).
std::vector<std::string> ConfigurationOrder(const Experiment& e) {
  std::vector<std::string> order;
  for (const char* evaluation : {"detect", "per-class"})
    Union(&order, Strings(At(e.Get(evaluation), "configurations")));
  Union(&order, Keys(At(e.Get("ap"), "configurations")));
  return order;
}

// The object classes, in the order the evaluations list them.
std::vector<std::string> ClassOrder(const Experiment& e) {
  std::vector<std::string> order;
  if (const Json* classes = At(e.Get("per-class"), "classes"); classes && classes->is_array())
    for (const Json& c : *classes) Union(&order, {String(At(&c, "name"))});
  Union(&order, Strings(At(e.Get("table1"), "classes")));
  Union(&order, Strings(At(e.Get("unaries"), "classes")));
  order.erase(std::remove(order.begin(), order.end(), std::string()), order.end());
  return order;
}

// ---------------------------------------------------------------------------------------------
// The sections.

Section OverviewSection(const std::vector<Experiment>& experiments) {
  Section s;
  s.id = "experiments";
  s.title = "Experiments";
  s.intro =
      "Every figure below is read from the artifact store, where hs-eval stored it (stage "
      "eval-NAME, keyed by the stages it reads); nothing is recomputed. Each section ends with "
      "the provenance of its figures: the metrics key, its input keys and config, the date and "
      "the version of the tool that computed them. Percentages are of the evaluated split.";
  std::vector<const Experiment*> all;
  for (const Experiment& e : experiments) all.push_back(&e);
  Table t = SimpleTable("experiments-table", "", "", "", all);
  auto row = [&](const std::string& label, auto value_of) {
    Row r;
    r.cells.push_back(TextCell(label));
    for (const Experiment* e : all) r.cells.push_back(TextCell(value_of(*e)));
    t.rows.push_back(std::move(r));
  };
  row("experiment file", [](const Experiment& e) { return e.file; });
  row("description", [](const Experiment& e) { return e.description.empty() ? "-" : e.description; });
  row("dataset", [](const Experiment& e) { return e.dataset; });
  row("dataset key", [](const Experiment& e) { return e.dataset_key; });
  row("evaluated split", [](const Experiment& e) { return e.split; });
  row("store", [](const Experiment& e) { return e.input->context->store->dir(); });
  row("evaluations stored", [](const Experiment& e) {
    std::string text;
    for (const std::string& name : EvaluationNames())
      if (e.metrics.count(name) > 0) text += (text.empty() ? "" : ", ") + name;
    return text.empty() ? std::string("none") : text;
  });
  row("not stored", [](const Experiment& e) {
    std::string text;
    for (const std::string& name : EvaluationNames())
      if (e.unread.count(name) > 0) text += (text.empty() ? "" : ", ") + name;
    return text.empty() ? std::string("-") : text;
  });
  row("evaluated", [](const Experiment& e) {
    int64_t first = 0, last = 0;
    for (const auto& [name, m] : e.metrics) {
      const int64_t t = m.stored.manifest.updated_unix();
      if (t <= 0) continue;
      first = first == 0 ? t : std::min(first, t);
      last = std::max(last, t);
    }
    if (first == 0) return std::string("-");
    return first == last ? FormatUnixTime(first)
                         : FormatUnixTime(first) + " to " + FormatUnixTime(last);
  });
  row("tool versions", [](const Experiment& e) {
    std::set<std::string> versions;
    for (const auto& [name, m] : e.metrics)
      versions.insert(m.stored.manifest.tool_version().empty() ? "?" : m.stored.manifest.tool_version());
    std::string text;
    for (const std::string& v : versions) text += (text.empty() ? "" : ", ") + v;
    return text.empty() ? std::string("-") : text;
  });
  s.blocks.push_back(std::move(t));
  for (const Experiment& e : experiments)
    if (!e.unread.empty())
      s.blocks.push_back(Note{Note::Kind::kNotEvaluated,
                              e.name + ": some evaluations are not stored; to store every one that "
                                       "applies, run",
                              "hs-eval all --experiment " + e.file +
                                  (e.input->cache_flag.empty() ? "" : " --cache " + e.input->cache_flag)});
  return s;
}

// "gravity_error_deg" -> "gravity error (deg)".
std::string Humanize(std::string_view segment) {
  std::string s(segment);
  for (const auto& [suffix, unit] : {std::pair<std::string_view, std::string_view>{"_deg", "deg"},
                                     {"_m", "m"}, {"_s", "s"}, {"_px", "px"}})
    if (s.size() > suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0) {
      s = s.substr(0, s.size() - suffix.size()) + " (" + std::string(unit) + ")";
      break;
    }
  std::replace(s.begin(), s.end(), '_', ' ');
  return s;
}

// Every scalar leaf of `j` (and short lists of names) as a labelled cell, in the JSON's order.
void Flatten(const Json& j, const std::string& prefix, const std::set<std::string>& skip,
             std::vector<std::pair<std::string, Cell>>* out) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (prefix.empty() && skip.count(it.key()) > 0) continue;
    const std::string label = prefix.empty() ? Humanize(it.key()) : prefix + ": " + Humanize(it.key());
    if (it->is_object()) {
      Flatten(*it, label, {}, out);
    } else if (it->is_array()) {
      const bool names = std::all_of(it->begin(), it->end(), [](const Json& v) { return v.is_string(); });
      if (names && !it->empty() && it->size() <= 12) out->push_back({label, ValueCell(&*it)});
    } else {
      out->push_back({label, ValueCell(&*it)});
    }
  }
}

// Every scalar figure of an evaluation, one row each, one column per experiment.
Table PlainTable(const std::string& id, const std::string& title, const std::string& caption,
                 const std::vector<const Experiment*>& experiments, const std::string& evaluation,
                 const std::set<std::string>& skip = {}) {
  Table t = SimpleTable(id, title, caption, "figure", experiments);
  std::vector<std::string> labels;
  std::vector<std::map<std::string, Cell>> cells(experiments.size());
  for (size_t i = 0; i < experiments.size(); ++i) {
    std::vector<std::pair<std::string, Cell>> flat;
    Flatten(*experiments[i]->Get(evaluation), "", skip, &flat);
    for (auto& [label, cell] : flat) {
      Union(&labels, {label});
      cells[i].emplace(label, std::move(cell));
    }
  }
  for (const std::string& label : labels) {
    Row r;
    r.cells.push_back(TextCell(label));
    for (size_t i = 0; i < experiments.size(); ++i) {
      auto it = cells[i].find(label);
      r.cells.push_back(it == cells[i].end() ? MissingCell() : it->second);
    }
    t.rows.push_back(std::move(r));
  }
  return t;
}

Section PlainSection(const std::vector<Experiment>& experiments, const std::string& evaluation,
                     const std::string& id, const std::string& title, const std::string& intro) {
  Section s;
  s.id = id;
  s.title = title;
  s.intro = intro;
  const auto have = Having(experiments, evaluation, &s);
  // The split is in the overview.
  if (!have.empty()) s.blocks.push_back(PlainTable(id + "-table", "", "", have, evaluation, {"split"}));
  AddProvenance(have, {evaluation}, &s);
  return s;
}

Section BoundariesSection(const std::vector<Experiment>& experiments) {
  Section s;
  s.id = "boundaries";
  s.title = "Boundaries";
  s.intro = "BSDS-style boundary benchmark of gPb on colour, on depth and combined "
            "(gPb_rgbd = 0.3 gPb_rgb + 0.7 gPb_depth), beside two baselines: F-measure at the "
            "optimal dataset scale (ODS), average precision, and precision and recall at ODS.";
  const auto have = Having(experiments, "boundaries", &s);
  if (!have.empty()) {
    const std::vector<std::string> subs = {"ODS F", "AP", "P", "R", "threshold"};
    Table t = GroupedTable("boundaries-table", "", "", have, SameColumns({"detector"}, have.size(), subs));
    std::vector<std::string> methods;
    for (const Experiment* e : have) Union(&methods, Keys(At(e->Get("boundaries"), "ods_f")));
    for (const std::string& m : methods) {
      Row r;
      r.cells.push_back(TextCell(m));
      for (const Experiment* e : have) {
        const Json* j = e->Get("boundaries");
        for (const char* field : {"ods_f", "ap", "ods_precision", "ods_recall", "ods_threshold"})
          r.cells.push_back(NumberCell(Number(At(j, field, m)), 3));
      }
      t.rows.push_back(std::move(r));
    }
    for (size_t i = 0; i < have.size(); ++i) MarkMax(&t, 1 + 5 * i, 0, t.rows.size());
    for (const Experiment* e : have) {
      const Json* j = e->Get("boundaries");
      t.notes.push_back(fmt::format("{}: {} frames of the {} split; truth: {}.", e->name,
                                    Number(At(j, "frames")).value_or(0), String(At(j, "split"), "?"),
                                    String(At(j, "truth"), "?")));
    }
    s.blocks.push_back(std::move(t));
  }
  AddProvenance(have, {"boundaries"}, &s);
  return s;
}

// The proposals' figures, then the objects by visible size and by class: how many have a
// segment of region IoU > 0.5, a cuboid of 3D IoU > 0.5, and a good segment with a bad cuboid.
Section ProposalsSection(const std::vector<Experiment>& experiments) {
  Section s;
  s.id = "proposals";
  s.title = "Proposals";
  s.intro = "Per object, the best proposal's region IoU with its mask and 3D IoU of its cuboid; "
            "then the same by the object's visible area (share of the image) and by class, with "
            "the fit failures (a segment of region IoU > 0.7 whose cuboid has 3D IoU <= 0.5).";
  const auto have = Having(experiments, "proposals", &s);
  if (have.empty()) return s;
  s.blocks.push_back(PlainTable("proposals-table", "", "", have, "proposals", {"split"}));
  for (const auto& [part, title] : {std::pair<std::string, std::string>{"by_size", "visible area"},
                                    {"by_class", "class"}}) {
    const std::vector<std::string> subs = {"objects", "region > 0.5", "3D IoU > 0.5", "fit failures"};
    Table t = GroupedTable("proposals-" + part, "Objects by " + title, "", have,
                           SameColumns({title}, have.size(), subs));
    std::vector<std::string> names;
    for (const Experiment* e : have) {
      const Json* rows = At(e->Get("proposals"), part);
      if (rows && rows->is_array())
        for (const Json& row : *rows) Union(&names, {String(At(&row, "name"), "?")});
    }
    for (const std::string& name : names) {
      Row r;
      r.cells.push_back(TextCell(name));
      for (const Experiment* e : have) {
        const Json* found = nullptr;
        const Json* rows = At(e->Get("proposals"), part);
        if (rows && rows->is_array())
          for (const Json& row : *rows)
            if (String(At(&row, "name"), "") == name) found = &row;
        r.cells.push_back(NumberCell(found ? Number(At(found, "objects")) : std::nullopt, 0));
        r.cells.push_back(NumberCell(found ? Number(At(found, "region_recall_50")) : std::nullopt, 3));
        r.cells.push_back(NumberCell(found ? Number(At(found, "cuboid_recall_50")) : std::nullopt, 3));
        r.cells.push_back(NumberCell(found ? Number(At(found, "fit_failures")) : std::nullopt, 0));
      }
      t.rows.push_back(std::move(r));
    }
    if (!t.rows.empty()) s.blocks.push_back(std::move(t));
  }
  AddProvenance(have, {"proposals"}, &s);
  return s;
}

Section RecallSection(const std::vector<Experiment>& experiments) {
  Section s;
  s.id = "recall";
  s.title = "Fig. 4: base recall against K";
  s.intro = "Base recall: the fraction of evaluated ground-truth cuboids matched (3D IoU > 0.5) by "
            "one of the first K candidates of their frame, ranked by the ranker's predicted "
            "overlap, with and without non-maximum suppression.";
  const auto have = Having(experiments, "recall", &s);
  if (!have.empty()) {
    LinePlot plot;
    plot.title = "Fig. 4. Base recall against K";
    plot.x_label = "candidates per frame (K)";
    plot.y_label = "base recall (3D IoU > 0.5)";
    plot.y_min = 0;
    plot.y_max = 1;
    plot.x_min = 0;
    plot.id = "fig4-plot";
    double k_max = 0;
    for (const Experiment* e : have) {
      const Json* j = e->Get("recall");
      const std::vector<double> k = Numbers(At(j, "k"));
      for (double v : k)
        if (std::isfinite(v)) k_max = std::max(k_max, v);
      const std::string prefix = have.size() > 1 ? e->name + ": " : "";
      // The palette without its green, which marks the paper's figures.
      static constexpr const char* kColours[] = {"#1f77b4", "#ff7f0e", "#9467bd", "#d62728",
                                                 "#8c564b", "#e377c2", "#17becf", "#7f7f7f"};
      const std::string colour = kColours[e->index % 8];
      const std::vector<double> nms = Numbers(At(j, "recall", "ranked_nms"));
      const std::vector<double> ranked = Numbers(At(j, "recall", "ranked"));
      if (nms.size() == k.size() && !k.empty())
        plot.series.push_back({prefix + "ranked, with NMS", k, nms, colour, false, false, false});
      if (ranked.size() == k.size() && !k.empty())
        plot.series.push_back({prefix + "ranked, no NMS", k, ranked, colour, true, false, false});
    }
    plot.x_max = k_max > 0 ? k_max : 50;
    plot.series.push_back({"paper (NYUv2, NMS)", {8, 50},
                           {*PaperRecallNms(8), *PaperRecallNms(50)}, "#2ca02c", false, true, true});
    Figure f;
    f.id = "fig4";
    f.title = "Fig. 4. Base recall against K";
    f.caption = "solid: ranked with NMS; dashed: ranked without; green circles: the paper's "
                "figures on NYUv2 (with NMS)";
    AddSvgOrWarning(RenderSvg(plot, 680, 420), f, &s.blocks);

    Table t = GroupedTable("recall-table", "Base recall at the paper's K (%)", "", have,
                           SameColumns({"K"}, have.size(), {"no NMS", "with NMS"}, {"with NMS"}));
    for (int k : {1, 8, 15, 30, 50}) {
      Row r;
      r.cells.push_back({std::to_string(k), Cell::Kind::kNumber});
      bool any = false;
      for (const Experiment* e : have) {
        const Json* j = e->Get("recall");
        const std::vector<double> ks = Numbers(At(j, "k"));
        const auto at = std::find(ks.begin(), ks.end(), static_cast<double>(k));
        const size_t i = static_cast<size_t>(at - ks.begin());
        auto value = [&](const char* which) -> std::optional<double> {
          const std::vector<double> v = Numbers(At(j, "recall", which));
          if (at == ks.end() || i >= v.size() || !std::isfinite(v[i])) return std::nullopt;
          return v[i];
        };
        const auto ranked = value("ranked"), nms = value("ranked_nms");
        any = any || ranked || nms;
        r.cells.push_back(Percent(ranked));
        r.cells.push_back(Percent(nms));
      }
      r.cells.push_back(PaperPercent(PaperRecallNms(k)));
      if (any) t.rows.push_back(std::move(r));
    }
    s.blocks.push_back(std::move(t));
    s.blocks.push_back(PlainTable("recall-figures", "The candidate pool", "", have, "recall",
                                  {"k", "recall", "split"}));
  }
  AddProvenance(have, {"recall"}, &s);
  return s;
}

// A confusion matrix of `j` ({"classes", "predicted"?, "matrix"} or a bare matrix with labels).
void AddHeatMap(const std::string& id, const std::string& title, const Json* matrix,
                const std::vector<std::string>& rows, const std::vector<std::string>& columns,
                FigureGrid* grid, std::vector<Block>* warnings) {
  if (matrix == nullptr || !matrix->is_array() || matrix->empty()) return;
  HeatMap map;
  map.title = title;
  map.id = id;
  map.row_labels = rows;
  map.column_labels = columns;
  for (const Json& row : *matrix) map.counts.push_back(Numbers(&row));
  for (auto& row : map.counts)
    for (double& v : row)
      if (!std::isfinite(v)) v = 0;
  Figure f;
  f.id = id;
  f.title = title;
  AddSvgToGrid(RenderHeatMapSvg(map), f, grid, warnings);
}

Section UnariesSection(const std::vector<Experiment>& experiments) {
  Section s;
  s.id = "unaries";
  s.title = "Unaries";
  s.intro = "Accuracy of each unary potential alone on the evaluated ground-truth cuboids (argmax "
            "over the object classes), of the scene classifier, and of the superpixel classifier "
            "per labelled pixel.";
  const auto have = Having(experiments, "unaries", &s);
  if (!have.empty()) {
    Table t = GroupedTable("unaries-table", "Unary accuracy (%)", "", have,
                           SameColumns({"unary"}, have.size(), {"accuracy"}, {"accuracy"}));
    const Json* paper = nullptr;
    for (const Experiment* e : have)
      if (paper == nullptr) paper = At(e->Get("unaries"), "paper");
    struct Line {
      const char* label;
      std::vector<const char*> path;
      const char* paper_field;
    };
    const std::vector<Line> lines = {
        {"segmentation only", {"objects", "segmentation"}, "segmentation"},
        {"geometry only", {"objects", "geometry"}, "geometry"},
        {"segmentation + geometry (learned combination)", {"objects", "seg_geo"}, "seg_geo"},
        {"scene", {"scene"}, "scene"},
        {"superpixel pixel accuracy", {"superpixel_pixel_accuracy"}, nullptr}};
    for (const Line& line : lines) {
      Row r;
      r.cells.push_back(TextCell(line.label));
      for (const Experiment* e : have) {
        const Json* j = e->Get("unaries");
        const Json* v = line.path.size() == 2 ? At(j, line.path[0], line.path[1]) : At(j, line.path[0]);
        r.cells.push_back(Percent(Number(v)));
      }
      r.cells.push_back(PaperPercent(line.paper_field ? Number(At(paper, line.paper_field))
                                                      : std::nullopt));
      t.rows.push_back(std::move(r));
    }
    for (const Experiment* e : have) {
      const Json* j = e->Get("unaries");
      t.notes.push_back(fmt::format("{}: {} ground-truth cuboids and {} scenes of {} {} frames.",
                                    e->name, Number(At(j, "num_objects")).value_or(0),
                                    Number(At(j, "scene_frames")).value_or(0),
                                    Number(At(j, "frames")).value_or(0), String(At(j, "split"), "?")));
    }
    s.blocks.push_back(std::move(t));

    Table pc = GroupedTable("unaries-per-class", "Unary accuracy per class (%)",
                            "m: the class's evaluated ground-truth cuboids.", have,
                            SameColumns({"class"}, have.size(), {"m", "seg.", "geo.", "seg. + geo."}));
    std::vector<std::string> classes;
    for (const Experiment* e : have) Union(&classes, Strings(At(e->Get("unaries"), "classes")));
    for (const std::string& c : classes) {
      Row r;
      r.cells.push_back(TextCell(c));
      for (const Experiment* e : have) {
        const Json* pcj = At(e->Get("unaries"), "per_class", c);
        r.cells.push_back(CountCell(Number(At(pcj, "count"))));
        for (const char* f : {"segmentation", "geometry", "seg_geo"}) r.cells.push_back(Percent(Number(At(pcj, f))));
      }
      pc.rows.push_back(std::move(r));
    }
    s.blocks.push_back(std::move(pc));

    for (const Experiment* e : have) {
      const Json* j = e->Get("unaries");
      const std::vector<std::string> cls = Strings(At(j, "classes"));
      const std::vector<std::string> scenes = Strings(At(j, "scenes"));
      FigureGrid grid;
      grid.id = FigureId("unaries-confusion", e->index);
      grid.title = e->name + ": confusion matrices of the unaries";
      grid.caption = "Rows: the true class; columns: the predicted one; colour: the fraction of the "
                     "row; the diagonal framed in red.";
      std::vector<Block> warnings;
      const std::vector<std::pair<const char*, const char*>> parts = {
          {"segmentation", "segmentation only"}, {"geometry", "geometry only"},
          {"seg_geo", "segmentation + geometry"}};
      for (const auto& [field, label] : parts)
        AddHeatMap(FigureId("unaries-confusion", e->index, field), std::string(label), At(j, "confusion", field),
                   cls, cls, &grid, &warnings);
      AddHeatMap(FigureId("unaries-confusion", e->index, "scene"), "scene", At(j, "confusion", "scene"),
                 scenes, scenes, &grid, &warnings);
      if (!grid.figures.empty()) s.blocks.push_back(std::move(grid));
      for (Block& w : warnings) s.blocks.push_back(std::move(w));
    }
  }
  AddProvenance(have, {"unaries"}, &s);
  return s;
}

Section Table1Section(const std::vector<Experiment>& experiments) {
  Section s;
  s.id = "table1";
  s.title = "Table 1: labelling ground-truth cuboids";
  s.intro = "Object and scene accuracy of every CRF configuration on the evaluated ground-truth "
            "cuboids (labels 1..C), beside the paper's figures on NYUv2 where it gives them.";
  const auto have = Having(experiments, "table1", &s);
  if (!have.empty()) {
    Table t = GroupedTable("table1-table", "Table 1. Label accuracy on ground-truth cuboids (%)", "",
                           have, SameColumns({"configuration"}, have.size(), {"objects", "scenes"},
                                             {"objects", "scenes"}));
    std::vector<std::string> names;
    for (const Experiment* e : have)
      if (const Json* configs = At(e->Get("table1"), "configs"); configs && configs->is_array())
        for (const Json& c : *configs) Union(&names, {String(At(&c, "name"))});
    auto row_of = [](const Experiment* e, const std::string& name) -> const Json* {
      const Json* configs = At(e->Get("table1"), "configs");
      if (configs == nullptr || !configs->is_array()) return nullptr;
      for (const Json& c : *configs)
        if (String(At(&c, "name")) == name) return &c;
      return nullptr;
    };
    for (const std::string& name : names) {
      Row r;
      r.cells.push_back(TextCell(name));
      std::optional<double> paper_objects, paper_scenes;
      for (const Experiment* e : have) {
        const Json* c = row_of(e, name);
        r.cells.push_back(Percent(Number(At(c, "objects"))));
        r.cells.push_back(Percent(Number(At(c, "scenes"))));
        if (!paper_objects) paper_objects = Number(At(c, "paper", "objects"));
        if (!paper_scenes) paper_scenes = Number(At(c, "paper", "scenes"));
      }
      r.cells.push_back(PaperPercent(paper_objects));
      r.cells.push_back(PaperPercent(paper_scenes));
      t.rows.push_back(std::move(r));
    }
    for (size_t i = 0; i < 2 * have.size(); ++i) MarkMax(&t, 1 + i, 0, t.rows.size());
    t.notes.push_back("The best of each column in bold. A configuration without object (scene) "
                      "variables has no object (scene) figure.");
    s.blocks.push_back(std::move(t));
    for (const Experiment* e : have) {
      const Json* confusion = At(e->Get("table1"), "confusion");
      if (confusion == nullptr) {
        s.blocks.push_back(Note{Note::Kind::kInfo,
                                e->name + ": the stored Table 1 holds no confusion matrices.", ""});
        continue;
      }
      FigureGrid grid;
      grid.id = FigureId("table1-confusion", e->index);
      grid.title = e->name + ": confusion matrices of \"" +
                   String(At(confusion, "configuration"), "all combined") + "\"";
      grid.caption = "Rows: the true class; columns: the CRF's label (objects: background first); "
                     "colour: the fraction of the row.";
      std::vector<Block> warnings;
      for (const char* part : {"objects", "scenes"}) {
        const Json* p = At(confusion, part);
        std::vector<std::string> rows = Strings(At(p, "classes"));
        std::vector<std::string> cols = Strings(At(p, "predicted"));
        if (cols.empty()) cols = rows;
        AddHeatMap(FigureId("table1-confusion", e->index, part), part, At(p, "matrix"), rows, cols,
                   &grid, &warnings);
      }
      if (!grid.figures.empty()) s.blocks.push_back(std::move(grid));
      for (Block& w : warnings) s.blocks.push_back(std::move(w));
    }
  }
  AddProvenance(have, {"table1"}, &s);
  return s;
}

Section LearningSection(const std::vector<Experiment>& experiments) {
  Section s;
  s.id = "learning";
  s.title = "CRF learning";
  s.intro = "Primal-dual structured learning of every CRF configuration: the C and epsilon chosen "
            "on the held-out training frames, and the final run's objective and duality gap at "
            "each outer iteration.";
  const auto have = Having(experiments, "learning", &s);
  if (!have.empty()) {
    Table t = GroupedTable("learning-table", "Learning per configuration", "", have,
                           SameColumns({"configuration"}, have.size(),
                                       {"on", "C", "epsilon", "iterations", "converged", "objective",
                                        "duality gap"}));
    std::vector<std::string> names;
    for (const Experiment* e : have) Union(&names, Keys(At(e->Get("learning"), "configurations")));
    // Keep Table 1's order where the experiments have it.
    std::vector<std::string> ordered;
    for (const Experiment* e : have)
      if (const Json* configs = At(e->Get("table1"), "configs"); configs && configs->is_array())
        for (const Json& c : *configs) {
          const std::string n = String(At(&c, "name"));
          if (std::find(names.begin(), names.end(), n) != names.end()) Union(&ordered, {n});
        }
    Union(&ordered, names);
    auto last = [](const Json* curve, std::initializer_list<const char*> fields) -> std::optional<double> {
      if (curve == nullptr || !curve->is_array() || curve->empty()) return std::nullopt;
      for (const char* f : fields)
        if (auto v = Number(At(&curve->back(), f))) return v;
      return std::nullopt;
    };
    for (const std::string& name : ordered) {
      Row r;
      r.cells.push_back(TextCell(name));
      for (const Experiment* e : have) {
        const Json* c = At(e->Get("learning"), "configurations", name);
        const Json* curve = At(c, "curve");
        r.cells.push_back(c ? TextCell(String(At(c, "on"), "-")) : MissingCell());
        r.cells.push_back(ValueCell(At(c, "c")));
        r.cells.push_back(ValueCell(At(c, "epsilon")));
        r.cells.push_back(curve && curve->is_array() ? Cell{std::to_string(curve->size()), Cell::Kind::kNumber}
                                                     : MissingCell());
        r.cells.push_back(ValueCell(At(c, "converged")));
        const auto objective = last(curve, {"objective", "primal"});
        const auto gap = last(curve, {"duality_gap", "dual_gap"});
        r.cells.push_back(objective ? Cell{fmt::format("{:.4g}", *objective), Cell::Kind::kNumber} : MissingCell());
        r.cells.push_back(gap ? Cell{fmt::format("{:.3g}", *gap), Cell::Kind::kNumber} : MissingCell());
      }
      t.rows.push_back(std::move(r));
    }
    t.notes.push_back("objective and duality gap: at the last outer iteration of the final run.");
    s.blocks.push_back(std::move(t));

    for (const Experiment* e : have) {
      FigureGrid grid;
      grid.id = FigureId("learning-curves", e->index);
      grid.title = e->name + ": learning curves";
      grid.caption = "Per configuration, the primal objective (solid) and the duality gap (dashed) "
                     "at each outer iteration of the final run.";
      std::vector<Block> warnings;
      const Json* configs = At(e->Get("learning"), "configurations");
      size_t n = 0;
      for (const std::string& name : ordered) {
        const Json* curve = At(configs, name, "curve");
        if (curve == nullptr || !curve->is_array() || curve->empty()) continue;
        std::vector<double> x, objective, gap;
        for (const Json& point : *curve) {
          x.push_back(Number(At(&point, "iteration")).value_or(static_cast<double>(x.size())));
          auto o = Number(At(&point, "objective"));
          if (!o) o = Number(At(&point, "primal"));
          auto g = Number(At(&point, "duality_gap"));
          if (!g) g = Number(At(&point, "dual_gap"));
          objective.push_back(o.value_or(std::nan("")));
          gap.push_back(g.value_or(std::nan("")));
        }
        LinePlot plot;
        plot.title = name;
        plot.x_label = "outer iteration";
        plot.id = FigureId("learning", e->index, std::to_string(n++));
        plot.legend = LegendPlace::kTopRight;
        plot.series.push_back({"objective", x, objective, "#1f77b4", false, x.size() < 3, false});
        plot.series.push_back({"duality gap", x, gap, "#d62728", true, x.size() < 3, false});
        if (x.size() == 1) {
          plot.x_min = x[0] - 1;
          plot.x_max = x[0] + 1;
        }
        Figure f;
        f.id = plot.id;
        f.title = name;
        AddSvgToGrid(RenderSvg(plot, 340, 240), f, &grid, &warnings);
      }
      if (!grid.figures.empty()) s.blocks.push_back(std::move(grid));
      for (Block& w : warnings) s.blocks.push_back(std::move(w));
    }
  }
  AddProvenance(have, {"learning"}, &s);
  return s;
}

std::vector<int> SortedKs(const std::vector<const Experiment*>& have, const char* field) {
  std::set<int> ks;
  for (const Experiment* e : have)
    for (const std::string& k : Keys(At(e->Get("detect"), field))) ks.insert(std::atoi(k.c_str()));
  return {ks.begin(), ks.end()};
}

// The label of Table 2's DPM row: the paper's, not ours.
constexpr char kPaperDpmRow[] = "DPM (paper's context-free reference)";

// Table 2's layout: a row group per K, a row per configuration, P R F1 per experiment; with
// `paper`, the paper's figures beside ours, its DPM row in each K it gives and its MILP row last
// (paper cells only).
Table DetectionTable(const std::string& id, const std::string& title, const std::string& caption,
                     const std::vector<const Experiment*>& have, const std::vector<int>& ks,
                     std::initializer_list<const char*> path, bool paper) {
  Table t = GroupedTable(id, title, caption, have,
                         SameColumns({"configuration"}, have.size(), {"P", "R", "F1"},
                                     paper ? std::vector<std::string>{"P", "R", "F1"}
                                           : std::vector<std::string>{}));
  std::vector<std::string> configurations;
  for (const Experiment* e : have) Union(&configurations, ConfigurationOrder(*e));
  auto figures_of = [&](const Experiment* e, int k) {
    const Json* j = e->Get("detect");
    for (const char* p : path) j = At(j, p);
    return At(j, std::to_string(k));
  };
  // The paper's P, R, F1 cells (two decimals, as it prints them).
  auto add_paper = [](Row* r, const PaperDetection& p) {
    for (std::optional<double> v : {p.precision, p.recall, p.f1}) r->cells.push_back(PaperPercent(v, 2));
  };
  // A row of the paper's figures alone.
  auto paper_row = [&](const std::string& label, const PaperDetection& p) {
    Row r;
    r.cells.push_back(TextCell(label));
    for (size_t i = 0; i < 3 * have.size(); ++i) r.cells.push_back(MissingCell());
    add_paper(&r, p);
    return r;
  };
  for (int k : ks) {
    std::string group = "K = " + std::to_string(k);
    std::string base;
    for (const Experiment* e : have)
      if (auto b = Number(At(e->Get("detect"), "base_recall", std::to_string(k))))
        base += (base.empty() ? "" : ", ") + (have.size() > 1 ? e->name + " " : "") +
                fmt::format("{:.1f}%", 100 * *b);
    if (!base.empty()) group += " (base recall " + base + ")";
    t.rows.push_back(Row{{}, group});
    const size_t begin = t.rows.size();
    if (paper && PaperTable2(kPaperDpm, k).f1)
      t.rows.push_back(paper_row(kPaperDpmRow, PaperTable2(kPaperDpm, k)));
    for (const std::string& c : configurations) {
      Row r;
      r.cells.push_back(TextCell(c));
      bool any = false;
      for (const Experiment* e : have) {
        const Json* f = At(figures_of(e, k), c);
        any = any || f != nullptr;
        for (const char* field : {"precision", "recall", "f1"}) r.cells.push_back(Percent(Number(At(f, field))));
      }
      if (paper) add_paper(&r, PaperTable2(c, k));
      if (any) t.rows.push_back(std::move(r));
    }
    for (size_t i = 0; i < have.size(); ++i) MarkMax(&t, 3 + 3 * i, begin, t.rows.size());
  }
  if (paper) {
    t.rows.push_back(Row{{}, "MILP (the paper's row without K; not run here)"});
    for (std::string_view c : PaperConfigurations())
      t.rows.push_back(paper_row(std::string(c), PaperTable2Milp(c)));
    t.notes.push_back(
        "paper (NYUv2): the paper's Table 2 on the NYUv2 test split (654 frames), as it prints it "
        "(it gives recall / precision / F1; here in the order P, R, F1). Its K = 8, 15, 30 and 50 "
        "sit beside ours; a K it does not report shows \"-\".");
    t.notes.push_back(std::string(kPaperDpmRow) +
                      ": the paper's figures alone (DPM run per class, its detections sorted by "
                      "score across classes and the top K kept); not a row of ours. Our "
                      "context-free rows are \"baseline\" and \"baseline, threshold\".");
  }
  t.notes.push_back("The best F1 of each K and experiment in bold.");
  return t;
}

// Of `have`, the experiments whose detect JSON holds a table by K at `outer`.`inner`, and the
// union of their Ks, ascending.
std::pair<std::vector<const Experiment*>, std::vector<int>> DetectHaving(
    const std::vector<const Experiment*>& have, std::string_view outer, std::string_view inner) {
  std::vector<const Experiment*> with;
  std::set<int> ks;
  for (const Experiment* e : have) {
    const Json* table = At(e->Get("detect"), outer, inner);
    if (table == nullptr) continue;
    with.push_back(e);
    for (const std::string& k : Keys(table)) ks.insert(std::atoi(k.c_str()));
  }
  return {with, {ks.begin(), ks.end()}};
}

// Per experiment, a precision-recall plot per K of the release's curves (detect's "pr_curve"):
// "all" and the baseline solid, the other configurations dashed, each configuration's operating
// point a circle of its colour, the paper's "all" at that K a green circle.
void AddPrCurvesByK(const std::vector<const Experiment*>& have, Section* s) {
  for (const Experiment* e : have) {
    const Json* curves = At(e->Get("detect"), "pr_curve");
    if (curves == nullptr || !curves->is_object()) {
      s->blocks.push_back(Note{Note::Kind::kInfo,
                               e->name + ": the stored detect figures hold no precision-recall "
                                         "curves; run hs-eval detect again to store them.", ""});
      continue;
    }
    std::vector<int> ks;
    for (const std::string& k : Keys(curves)) ks.push_back(std::atoi(k.c_str()));
    std::sort(ks.begin(), ks.end());
    const std::vector<std::string> configurations = ConfigurationOrder(*e);
    // Blue and orange for "all" and the baseline (as the AP curves), green for the paper; the
    // rest of the palette for the others.
    static constexpr const char* kOthers[] = {"#9467bd", "#8c564b", "#e377c2", "#17becf",
                                              "#7f7f7f", "#bcbd22", "#d62728"};
    std::map<std::string, std::string> colour;
    size_t next = 0;
    for (const std::string& c : configurations)
      colour[c] = c == "all" ? "#1f77b4"
                  : c.rfind("baseline", 0) == 0 ? "#ff7f0e"
                                                : kOthers[next++ % 7];
    FigureGrid grid;
    grid.id = FigureId("table2-pr", e->index);
    grid.title = e->name + ": precision-recall at each K (the release's computation)";
    grid.caption =
        "Each configuration's candidates labelled their best class when its score (the CRF's "
        "max-marginal margin over background; the baseline's softmax probability) reaches a "
        "threshold swept over the scores; recall multiplied by the base recall at K, as in Table "
        "2. Solid: \"all\" (blue) and the baseline (orange); dashed: the other configurations. "
        "Circles: each configuration's operating point, its decision rule's figures in Table 2 "
        "(the baseline's argmax labels every candidate: the end of its curve; \"baseline, "
        "threshold\" lies on the same curve). Green: the paper's \"all\" at that K (NYUv2).";
    grid.columns = 2;
    std::vector<Block> warnings;
    for (int k : ks) {
      const Json* at_k = At(curves, std::to_string(k));
      LinePlot plot;
      plot.title = "K = " + std::to_string(k);
      plot.x_label = "recall";
      plot.y_label = "precision";
      plot.x_min = 0;
      plot.y_min = 0;
      plot.legend = LegendPlace::kTopRight;
      plot.id = FigureId("table2-pr", e->index, std::to_string(k));
      std::vector<LinePlot::Series> points;
      for (const std::string& c : configurations) {
        const Json* curve = At(at_k, c);
        if (curve == nullptr) continue;
        const bool main = c == "all" || c == "baseline";
        const std::vector<double> r = Numbers(At(curve, "recall")),
                                  p = Numbers(At(curve, "precision"));
        if (c != "baseline, threshold" && !r.empty() && r.size() == p.size())
          plot.series.push_back({c, r, p, colour[c], !main, false, false});
        const auto pr = Number(At(curve, "operating_point", "precision")),
                   rr = Number(At(curve, "operating_point", "recall"));
        if (pr && rr) points.push_back({"", {*rr}, {*pr}, colour[c], false, true, true});
      }
      for (LinePlot::Series& p : points) plot.series.push_back(std::move(p));
      const PaperDetection paper = PaperTable2("all", k);
      if (paper.precision && paper.recall)
        plot.series.push_back({"paper all (NYUv2)", {*paper.recall}, {*paper.precision},
                               "#2ca02c", false, true, true});
      if (plot.series.empty()) continue;
      Figure f;
      f.id = plot.id;
      f.title = e->name + ": precision-recall at K = " + std::to_string(k);
      AddSvgToGrid(RenderSvg(plot, 460, 340), f, &grid, &warnings);
    }
    if (!grid.figures.empty()) s->blocks.push_back(std::move(grid));
    for (Block& w : warnings) s->blocks.push_back(std::move(w));
  }
}

Section Table2Section(const std::vector<Experiment>& experiments) {
  Section s;
  s.id = "table2";
  s.title = "Table 2: detection";
  s.intro = "Precision, recall and F1 (%) of the CRF's labelled detections among the first K "
            "candidates of each test frame, for every candidates configuration and a context-free "
            "baseline (every candidate labelled by the unaries' argmax). Each configuration labels "
            "by its decision rule, chosen on the validation frames: its MAP labels, or a threshold "
            "on the max-marginal margin of its best class over background.";
  const auto have = Having(experiments, "detect", &s);
  if (!have.empty()) {
    // Each experiment's decision rules, in one line.
    for (const Experiment* e : have) {
      const Json* decisions = At(e->Get("detect"), "decision");
      if (decisions == nullptr || !decisions->is_object()) continue;
      std::string text;
      for (const auto& [name, d] : decisions->items()) {
        const std::string rule = d.value("rule", std::string());
        if (rule.empty() || rule == "argmax") continue;
        text += fmt::format("{}{}: {}", text.empty() ? "" : "; ", name,
                            rule == "threshold"
                                ? fmt::format("threshold {:.3g}", d.value("threshold", 0.0))
                                : std::string("MAP labels"));
      }
      if (!text.empty())
        s.blocks.push_back(Note{Note::Kind::kInfo,
                                fmt::format("{}: decision rules (chosen on the validation frames) "
                                            "— {}.", e->name, text)});
    }
    s.blocks.push_back(DetectionTable(
        "table2-table", "Table 2. Precision, recall and F1 at K (%)",
        "By the authors' release: a candidate takes the label of a ground-truth cuboid it overlaps "
        "with 3D IoU >= 0.5 (else background); recall is multiplied by the base recall at K.",
        have, SortedKs(have, "K"), {"K"}, true));
    AddPrCurvesByK(have, &s);
    s.blocks.push_back(DetectionTable(
        "table2-one-to-one", "Table 2 by one-to-one matching (%)",
        "As the paper's text defines it: within a frame, detections in decreasing score each take "
        "the best unmatched ground-truth cuboid of their class with 3D IoU >= 0.5.",
        have, SortedKs(have, "one_to_one"), {"one_to_one"}, false));
    if (const auto [with_map, ks] = DetectHaving(have, "map", "K"); !with_map.empty())
      s.blocks.push_back(DetectionTable(
          "table2-map", "Table 2 by MAP labels, whatever the decision rule (%)",
          "The release's computation, as above, of every configuration's MAP labels.", with_map,
          ks, {"map", "K"}, true));
    if (const auto [amodal, ks] = DetectHaving(have, "amodal", "one_to_one"); !amodal.empty())
      s.blocks.push_back(DetectionTable(
          "table2-amodal", "One-to-one against the whole (amodal) synthetic boxes (%)",
          "The same detections against the generator's true, whole boxes rather than the boxes "
          "fitted to the visible points.",
          amodal, ks, {"amodal", "one_to_one"}, false));
  }
  AddProvenance(have, {"detect"}, &s);
  return s;
}

Section Table3Section(const std::vector<Experiment>& experiments) {
  Section s;
  s.id = "table3";
  s.title = "Table 3: per-class F1";
  s.intro = "Per class, F1 (%) of the labelled detections at the per-class K by the release's "
            "per-class counts, and F1 reweighted by the class's frequency (F1 * m / m_max, m the "
            "class's test ground-truth cuboids); the last row pools every class's counts.";
  const auto have = Having(experiments, "per-class", &s);
  if (!have.empty()) {
    std::vector<std::vector<std::string>> subs;
    std::vector<std::vector<std::string>> configs_of;
    for (const Experiment* e : have) {
      configs_of.push_back(Strings(At(e->Get("per-class"), "configurations")));
      std::vector<std::string> cols = {"m"};
      cols.insert(cols.end(), configs_of.back().begin(), configs_of.back().end());
      subs.push_back(cols);
    }
    std::vector<std::string> classes;
    for (const Experiment* e : have) Union(&classes, ClassOrder(*e));
    auto class_of = [](const Experiment* e, const std::string& name) -> const Json* {
      const Json* classes = At(e->Get("per-class"), "classes");
      if (classes == nullptr || !classes->is_array()) return nullptr;
      for (const Json& c : *classes)
        if (String(At(&c, "name")) == name) return &c;
      return nullptr;
    };
    // The paper's column group (reweighted F1 only: the paper prints no plain per-class F1).
    std::vector<std::string> paper_columns = {"m"};
    for (std::string_view c : PaperConfigurations()) paper_columns.emplace_back(c);
    std::optional<double> our_k;
    for (const Experiment* e : have)
      if (auto k = Number(At(e->Get("per-class"), "K"))) our_k = k;
    for (const char* measure : {"f1", "reweighted_f1"}) {
      const bool reweighted = std::string(measure) == "reweighted_f1";
      const std::string k_text = our_k ? fmt::format("K = {}. ", *our_k) : "";
      Table t = GroupedTable(
          reweighted ? "table3-reweighted" : "table3-table",
          reweighted ? "Table 3. Reweighted F1 per class (%)" : "Table 3. F1 per class (%)",
          k_text + std::string(reweighted ? "F1 * m / m_max."
                                          : "m: test ground-truth cuboids of the class."),
          have,
          ColumnLayout{{"class"}, subs, reweighted ? paper_columns : std::vector<std::string>{}});
      for (const std::string& c : classes) {
        Row r;
        r.cells.push_back(TextCell(c));
        for (size_t i = 0; i < have.size(); ++i) {
          const Json* cj = class_of(have[i], c);
          r.cells.push_back(CountCell(Number(At(cj, "count"))));
          for (const std::string& config : configs_of[i])
            r.cells.push_back(Percent(Number(At(cj, measure, config))));
        }
        if (reweighted) {
          const std::optional<int> m = PaperTable3(c, "all").count;
          r.cells.push_back(PaperCount(m ? std::optional<double>(*m) : std::nullopt));
          for (std::string_view config : PaperConfigurations())
            r.cells.push_back(PaperPercent(PaperTable3(c, config).reweighted_f1));
        }
        t.rows.push_back(std::move(r));
      }
      // The mean over the classes with test ground truth.
      Row mean;
      mean.cells.push_back(TextCell("mean (classes with m > 0)"));
      for (size_t i = 0; i < have.size(); ++i) {
        mean.cells.push_back(MissingCell());
        for (const std::string& config : configs_of[i]) {
          double sum = 0;
          int n = 0;
          for (const std::string& c : classes) {
            const Json* cj = class_of(have[i], c);
            if (Number(At(cj, "count")).value_or(0) <= 0) continue;
            sum += Number(At(cj, measure, config)).value_or(0);
            ++n;
          }
          mean.cells.push_back(n > 0 ? Percent(sum / n) : MissingCell());
        }
      }
      if (reweighted)
        for (size_t i = 0; i < paper_columns.size(); ++i)
          mean.cells.push_back(PaperPercent(std::nullopt));
      for (Cell& c : mean.cells) c.strong = c.kind == Cell::Kind::kNumber;
      t.rows.push_back(std::move(mean));
      // Every class pooled: the F1 of the summed counts (the same in both tables: not reweighted).
      Row overall;
      overall.cells.push_back(TextCell("overall (every class pooled)"));
      bool any_overall = false;
      for (size_t i = 0; i < have.size(); ++i) {
        const Json* o = At(have[i]->Get("per-class"), "overall");
        any_overall = any_overall || o != nullptr;
        overall.cells.push_back(CountCell(Number(At(o, "count"))));
        for (const std::string& config : configs_of[i]) {
          overall.cells.push_back(Percent(Number(At(o, "f1", config))));
          overall.cells.back().strong = overall.cells.back().kind == Cell::Kind::kNumber;
        }
      }
      if (reweighted) {
        overall.cells.push_back(PaperCount(kPaperTable3OverallCount));
        for (std::string_view config : PaperConfigurations())
          overall.cells.push_back(PaperPercent(PaperTable3Overall(config), 2));
      }
      t.rows.push_back(std::move(overall));
      t.notes.push_back(
          "overall: the F1 of every class's counts pooled (tp, fp and fn summed over the classes, "
          "recall times the base recall as in Table 2), neither the sum nor the mean of the "
          "column; not reweighted." +
          std::string(any_overall ? ""
                                  : " Not in the stored figures: run hs-eval per-class again."));
      if (reweighted) {
        t.notes.push_back(fmt::format(
            "paper (NYUv2): the paper's Table 3 (CPMC-nms candidates at K = {}, NYUv2 test split), "
            "as it prints it; m its test samples per class.{}",
            kPaperTable3K,
            our_k && *our_k != kPaperTable3K ? fmt::format(" Ours are at K = {}.", *our_k) : ""));
      } else {
        t.notes.push_back("The paper prints no plain per-class F1; its reweighted figures stand "
                          "beside ours in the next table.");
      }
      s.blocks.push_back(std::move(t));
    }
    for (size_t i = 0; i < have.size(); ++i) {
      const Experiment* e = have[i];
      BarChart chart;
      chart.title = e->name + ": F1 per class";
      chart.value_label = "F1";
      chart.id = FigureId("table3-bars", e->index);
      chart.width_px = 760;
      for (const std::string& c : classes)
        if (class_of(e, c) != nullptr) chart.categories.push_back(c);
      for (size_t k = 0; k < configs_of[i].size(); ++k) {
        BarChart::Series series;
        series.name = configs_of[i][k];
        for (const std::string& c : chart.categories)
          series.values.push_back(Number(At(class_of(e, c), "f1", configs_of[i][k])).value_or(std::nan("")));
        chart.series.push_back(std::move(series));
      }
      Figure f;
      f.id = chart.id;
      f.title = chart.title;
      f.caption = "One bar per configuration, in the table's order; classes without test ground "
                  "truth have F1 0.";
      if (!chart.categories.empty()) AddSvgOrWarning(RenderBarChartSvg(chart), f, &s.blocks);
    }
  }
  AddProvenance(have, {"per-class"}, &s);
  return s;
}

Section ApSection(const std::vector<Experiment>& experiments) {
  Section s;
  s.id = "ap";
  s.title = "Average precision";
  s.intro = "Average precision per class at 3D IoU 0.25 (the SUN RGB-D protocol of later work) and "
            "0.5, every candidate of the largest K a hypothesis of its best class ranked by "
            "max-marginal; the mean over classes with test ground truth. The paper reports no AP.";
  const auto have = Having(experiments, "ap", &s);
  if (!have.empty()) {
    // Summary: mAP per configuration.
    std::vector<std::vector<std::string>> subs;
    std::vector<std::vector<std::pair<std::string, std::vector<const char*>>>> columns(have.size());
    for (size_t i = 0; i < have.size(); ++i) {
      const Json* j = have[i]->Get("ap");
      columns[i].push_back({"IoU 0.25", {"iou_0.25"}});
      columns[i].push_back({"IoU 0.5", {"iou_0.5"}});
      if (At(j, "amodal") != nullptr) {
        columns[i].push_back({"amodal 0.25", {"amodal", "iou_0.25"}});
        columns[i].push_back({"amodal 0.5", {"amodal", "iou_0.5"}});
      }
      if (At(j, "sun10") != nullptr) {
        columns[i].push_back({"SUN 10 0.25", {"sun10", "iou_0.25"}});
        columns[i].push_back({"SUN 10 0.5", {"sun10", "iou_0.5"}});
      }
      std::vector<std::string> names;
      for (const auto& c : columns[i]) names.push_back(c.first);
      subs.push_back(names);
    }
    std::string caption;
    bool amodal = false, sun10 = false;
    for (const Experiment* e : have) {
      if (auto k = Number(At(e->Get("ap"), "K"))) caption = fmt::format("K = {}.", *k);
      amodal = amodal || At(e->Get("ap"), "amodal") != nullptr;
      sun10 = sun10 || At(e->Get("ap"), "sun10") != nullptr;
    }
    if (amodal) caption += " amodal: against the generator's whole boxes (synthetic data).";
    if (sun10) caption += " SUN 10: over the 10 classes later work reports on SUN RGB-D.";
    Table summary = GroupedTable("ap-summary", "Mean average precision (%)", caption, have,
                                 ColumnLayout{{"configuration"}, subs, {}});
    std::vector<std::string> configurations;
    for (const Experiment* e : have) Union(&configurations, ConfigurationOrder(*e));
    for (const std::string& c : configurations) {
      Row r;
      r.cells.push_back(TextCell(c));
      for (size_t i = 0; i < have.size(); ++i) {
        const Json* config = At(have[i]->Get("ap"), "configurations", c);
        for (const auto& [label, path] : columns[i]) {
          const Json* v = config;
          for (const char* p : path) v = At(v, p);
          r.cells.push_back(Percent(Number(At(v, "mAP"))));
        }
      }
      summary.rows.push_back(std::move(r));
    }
    size_t column = 1;
    for (size_t i = 0; i < have.size(); ++i)
      for (size_t c = 0; c < columns[i].size(); ++c) MarkMax(&summary, column++, 0, summary.rows.size());
    s.blocks.push_back(std::move(summary));

    // Per class, per IoU.
    for (const char* iou : {"iou_0.25", "iou_0.5"}) {
      const std::string threshold = std::string(iou).substr(4);
      std::vector<std::vector<std::string>> per_subs;
      std::vector<std::vector<std::string>> configs_of;
      std::vector<std::string> classes;
      for (const Experiment* e : have) {
        std::vector<std::string> order;
        for (const std::string& c : ConfigurationOrder(*e))
          if (At(e->Get("ap"), "configurations", c) != nullptr) order.push_back(c);
        configs_of.push_back(order);
        per_subs.push_back(order);
        Union(&classes, ClassOrder(*e));
        for (const std::string& c : order)
          Union(&classes, Keys(At(e->Get("ap"), "configurations", c, iou, "per_class")));
      }
      Table t = GroupedTable(std::string("ap-per-class-") + (threshold == "0.25" ? "25" : "50"),
                             "AP per class at 3D IoU " + threshold + " (%)", "", have,
                             ColumnLayout{{"class"}, per_subs, {}});
      for (const std::string& cls : classes) {
        Row r;
        r.cells.push_back(TextCell(cls));
        bool any = false;
        for (size_t i = 0; i < have.size(); ++i)
          for (const std::string& c : configs_of[i]) {
            const auto v = Number(At(have[i]->Get("ap"), "configurations", c, iou, "per_class", cls));
            any = any || v;
            r.cells.push_back(Percent(v));
          }
        if (any) t.rows.push_back(std::move(r));
      }
      Row mean;
      mean.cells.push_back(TextCell("mAP"));
      for (size_t i = 0; i < have.size(); ++i)
        for (const std::string& c : configs_of[i]) {
          Cell cell = Percent(Number(At(have[i]->Get("ap"), "configurations", c, iou, "mAP")));
          cell.strong = cell.kind == Cell::Kind::kNumber;
          mean.cells.push_back(cell);
        }
      t.rows.push_back(std::move(mean));
      t.notes.push_back("Classes without test ground truth have no AP (\"-\").");
      s.blocks.push_back(std::move(t));
    }

    // Precision-recall curves per class: the fullest configuration against the baseline.
    for (const Experiment* e : have) {
      const Json* j = e->Get("ap");
      const Json* curves = At(j, "curves");
      if (curves == nullptr) {
        s.blocks.push_back(Note{Note::Kind::kInfo,
                                e->name + ": the stored AP figures hold no precision-recall curves.", ""});
        continue;
      }
      const std::string main = String(At(j, "configuration"), "all");
      std::vector<std::string> shown;
      for (const std::string& c : {main, std::string("baseline")})
        if (At(curves, c) != nullptr) Union(&shown, {c});
      std::vector<std::string> classes = ClassOrder(*e);
      for (const std::string& c : shown)
        for (const char* iou : {"iou_0.25", "iou_0.5"}) Union(&classes, Keys(At(curves, c, iou)));
      FigureGrid grid;
      grid.id = FigureId("pr-curves", e->index);
      grid.title = e->name + ": precision-recall per class";
      grid.caption = "Solid: 3D IoU 0.25; dashed: 0.5. Blue: \"" + main +
                     "\"; orange: the context-free baseline. AP in the title (IoU 0.25 / 0.5, " +
                     main + ").";
      std::vector<Block> warnings;
      size_t n = 0;
      for (const std::string& cls : classes) {
        LinePlot plot;
        plot.x_label = "recall";
        plot.y_label = "precision";
        plot.x_min = 0;
        plot.x_max = 1;
        plot.y_min = 0;
        plot.y_max = 1;
        plot.legend = LegendPlace::kTopRight;
        plot.id = FigureId("pr", e->index, std::to_string(n));
        for (size_t c = 0; c < shown.size(); ++c)
          for (const char* iou : {"iou_0.25", "iou_0.5"}) {
            const Json* curve = At(curves, shown[c], iou, cls);
            std::vector<double> r = Numbers(At(curve, "recall")), p = Numbers(At(curve, "precision"));
            if (r.empty() || r.size() != p.size()) continue;
            const bool half = std::string(iou) == "iou_0.5";
            plot.series.push_back({shown[c] + (half ? " @0.5" : " @0.25"), r, p,
                                   c == 0 ? "#1f77b4" : "#ff7f0e", half, r.size() == 1, false});
          }
        if (plot.series.empty()) continue;
        const auto ap25 = Number(At(j, "configurations", main, "iou_0.25", "per_class", cls));
        const auto ap50 = Number(At(j, "configurations", main, "iou_0.5", "per_class", cls));
        plot.title = cls + (ap25 ? fmt::format("  (AP {:.1f} / {:.1f})", 100 * *ap25, 100 * ap50.value_or(0)) : "");
        Figure f;
        f.id = plot.id;
        f.title = cls;
        ++n;
        AddSvgToGrid(RenderSvg(plot, 300, 240), f, &grid, &warnings);
      }
      if (!grid.figures.empty()) {
        s.blocks.push_back(std::move(grid));
      } else if (warnings.empty()) {
        s.blocks.push_back(Note{Note::Kind::kInfo,
                                e->name + ": no detection of \"" + main + "\" or the baseline "
                                "matches a ground-truth cuboid of its class: no precision-recall "
                                "curve to draw.", ""});
      }
      for (Block& w : warnings) s.blocks.push_back(std::move(w));
    }
  }
  AddProvenance(have, {"ap"}, &s);
  return s;
}

// ---------------------------------------------------------------------------------------------
// The gallery.

struct Pick {
  const Experiment* experiment = nullptr;
  std::string frame = {};
  std::string label = {};  // "best 1", "worst 2", "frame 3"
  std::optional<double> f1 = {};
  int tp = 0, fp = 0, fn = 0;
  bool detections = false;  // draw the detections (else the frame with its truth)
  std::string configuration = {};
  int k = 15;
};

StatusOr<std::string> EncodePng(const cv::Mat& image) {
  std::vector<uchar> bytes;
  if (!cv::imencode(".png", image, bytes, {cv::IMWRITE_PNG_COMPRESSION, 9}))
    return Status::Internal("cv::imencode(.png) failed");
  return std::string(bytes.begin(), bytes.end());
}

cv::Mat ShrinkTo(const cv::Mat& image, double scale) {
  if (scale >= 1) return image;
  cv::Mat out;
  cv::resize(image, out, cv::Size(), scale, scale, cv::INTER_AREA);
  return out;
}

Section GallerySection(const std::vector<Experiment>& experiments, const ReportOptions& options) {
  Section s;
  s.id = "gallery";
  s.title = "Gallery";
  s.intro = "The best and worst test frames by F1 of the labelled detections (one-to-one, the "
            "fullest configuration at the per-class K): ground truth and detections drawn on the "
            "frame, each named by its class.";
  if (!options.gallery) {
    s.blocks.push_back(Note{Note::Kind::kInfo, "The gallery was not drawn for this report.", ""});
    return s;
  }
  std::vector<std::vector<Pick>> picks(experiments.size());
  for (const Experiment& e : experiments) {
    std::vector<Pick>& out = picks[e.index];
    const Json* detect = e.Get("detect");
    // "per_frame" (and its configuration and K); "frames" as the field was first announced.
    const Json* frames = At(detect, "per_frame");
    if (frames == nullptr || !frames->is_array()) frames = At(detect, "frames");
    const std::string configuration =
        String(At(detect, "per_frame_configuration"), String(At(detect, "frames_configuration"), "all"));
    auto k = Number(At(detect, "per_frame_k"));
    if (!k) k = Number(At(detect, "frames_k"));
    if (!k) k = Number(At(e.Get("per-class"), "K"));
    if (frames != nullptr && frames->is_array() && !frames->empty()) {
      std::vector<Pick> scored;
      for (const Json& f : *frames) {
        Pick p{&e, String(At(&f, "frame")), "", Number(At(&f, "f1")),
               static_cast<int>(Number(At(&f, "tp")).value_or(0)),
               static_cast<int>(Number(At(&f, "fp")).value_or(0)),
               static_cast<int>(Number(At(&f, "fn")).value_or(0)), true, configuration,
               static_cast<int>(k.value_or(15))};
        if (p.frame.empty() || p.tp + p.fp + p.fn == 0) continue;  // nothing to see or count
        scored.push_back(std::move(p));
      }
      std::stable_sort(scored.begin(), scored.end(), [](const Pick& a, const Pick& b) {
        const double fa = a.f1.value_or(0), fb = b.f1.value_or(0);
        if (fa != fb) return fa > fb;
        return a.tp - a.fp - a.fn > b.tp - b.fp - b.fn;
      });
      const size_t n = std::min<size_t>(static_cast<size_t>(std::max(0, options.gallery_frames)), scored.size());
      for (size_t i = 0; i < n; ++i) {
        out.push_back(scored[i]);
        out.back().label = "best " + std::to_string(i + 1);
      }
      const size_t worst = std::min(n, scored.size() - n);
      for (size_t i = 0; i < worst; ++i) {
        out.push_back(scored[scored.size() - 1 - i]);
        out.back().label = "worst " + std::to_string(i + 1);
      }
    } else {
      // No per-frame figures: the first frames of the eval split, with their truth.
      auto dataset = DatasetStageKey(*e.input->context->experiment, e.input->context->experiment_dir);
      holiscene::Split split;
      if (!dataset.ok() || !e.input->context->store->Get(dataset->ItemKey("@split"), &split).ok()) {
        s.blocks.push_back(Note{Note::Kind::kWarning,
                                e.name + ": no per-frame detection figures and no dataset split to "
                                         "pick frames from; no gallery.", ""});
        continue;
      }
      std::vector<std::string> ids;
      if (e.split != "train") ids.insert(ids.end(), split.test().begin(), split.test().end());
      if (e.split != "test") ids.insert(ids.end(), split.train().begin(), split.train().end());
      const size_t n = std::min<size_t>(2 * static_cast<size_t>(std::max(0, options.gallery_frames)), ids.size());
      for (size_t i = 0; i < n; ++i) out.push_back(Pick{&e, ids[i], "frame " + std::to_string(i + 1)});
      s.blocks.push_back(Note{Note::Kind::kInfo,
                              e.name + ": " +
                                  (detect == nullptr ? std::string("detect is not stored")
                                                     : "the stored detect figures hold no per-frame figures") +
                                  ", so these are the first frames of the " + e.split +
                                  " split with their ground truth, not the best and worst by F1.",
                              ""});
    }
  }
  size_t total = 0;
  for (const auto& p : picks) total += p.size();
  if (total == 0) return s;
  const size_t per_image = std::max<size_t>(20000, options.gallery_budget_bytes / total);

  for (const Experiment& e : experiments) {
    if (picks[e.index].empty()) continue;
    FigureGrid grid;
    grid.id = FigureId("gallery", e.index);
    grid.title = e.name;
    std::string fallback_reason;
    size_t n = 0;
    for (const Pick& p : picks[e.index]) {
      StatusOr<cv::Mat> image = Status::NotFound("");
      bool drew_detections = false;
      if (p.detections) {
        image = RenderDetectionView(*e.input->context, p.frame, p.configuration, p.k);
        drew_detections = image.ok();
        if (!image.ok() && fallback_reason.empty()) fallback_reason = image.status().message();
      }
      if (!image.ok()) image = RenderFrameView(*e.input->context, p.frame);
      if (!image.ok() || image->empty()) {
        s.blocks.push_back(Note{Note::Kind::kWarning,
                                e.name + ": frame " + p.frame + ": cannot draw: " +
                                    image.status().message(), ""});
        continue;
      }
      double scale = std::min(1.0, static_cast<double>(options.gallery_max_width_px) / image->cols);
      StatusOr<std::string> png = Status::NotFound("");
      cv::Mat shown;
      for (int attempt = 0; attempt < 4; ++attempt) {
        shown = ShrinkTo(*image, scale);
        png = EncodePng(shown);
        if (!png.ok() || png->size() <= per_image) break;
        scale *= 0.92 * std::sqrt(static_cast<double>(per_image) / png->size());
      }
      if (!png.ok()) {
        s.blocks.push_back(Note{Note::Kind::kWarning, e.name + ": frame " + p.frame + ": " +
                                                          png.status().message(), ""});
        continue;
      }
      Figure f;
      f.id = FigureId("gallery", e.index, std::to_string(n++));
      f.title = p.f1 ? p.label + ": frame " + p.frame : "frame " + p.frame;
      if (p.f1)
        f.caption = fmt::format("F1 {:.1f}% (tp {}, fp {}, fn {}), \"{}\" at K = {}", 100 * *p.f1,
                                p.tp, p.fp, p.fn, p.configuration, p.k);
      if (!drew_detections)
        f.caption += std::string(f.caption.empty() ? "" : "; ") + "ground truth only";
      f.png = std::move(*png);
      f.width_px = shown.cols;
      f.height_px = shown.rows;
      grid.figures.push_back(std::move(f));
    }
    if (!fallback_reason.empty())
      s.blocks.push_back(Note{Note::Kind::kWarning,
                              e.name + ": the detections could not be drawn (" + fallback_reason +
                                  "); the pictures show the frames with their ground truth.", ""});
    // Two a row when the pictures are a single frame wide, one a row for hs-show's wide view.
    grid.columns = 1;
    if (!grid.figures.empty() &&
        std::all_of(grid.figures.begin(), grid.figures.end(), [](const Figure& f) { return f.width_px <= 720; }))
      grid.columns = 2;
    if (!grid.figures.empty()) s.blocks.push_back(std::move(grid));
  }
  std::vector<const Experiment*> all;
  for (const Experiment& e : experiments) all.push_back(&e);
  AddProvenance(all, {"detect"}, &s);
  return s;
}

Status WriteFile(const std::filesystem::path& path, std::string_view bytes) {
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return Status::IOError(tmp.string() + ": cannot open for writing");
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) return Status::IOError(tmp.string() + ": cannot write");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return Status::IOError(path.string() + ": cannot rename into place: " + ec.message());
  return Status::OK();
}

void CollectFigures(const Document& document, std::vector<const Figure*>* out) {
  for (const Section& s : document.sections)
    for (const Block& b : s.blocks) {
      if (const auto* f = std::get_if<Figure>(&b)) out->push_back(f);
      if (const auto* g = std::get_if<FigureGrid>(&b))
        for (const Figure& f : g->figures) out->push_back(&f);
    }
}

}  // namespace

StatusOr<Document> BuildReport(const std::vector<ExperimentInput>& inputs,
                               const ReportOptions& options) {
  if (inputs.empty()) return Status::InvalidArgument("report: no experiment given");
  std::vector<Experiment> experiments;
  for (size_t i = 0; i < inputs.size(); ++i) {
    HS_ASSIGN_OR_RETURN(Experiment e, LoadExperiment(inputs[i], i));
    experiments.push_back(std::move(e));
  }
  Document d;
  d.title = options.title;
  std::string names;
  for (const Experiment& e : experiments) names += (names.empty() ? "" : ", ") + e.name;
  d.subtitle = "Experiments: " + names + ". Written " +
               FormatUnixTime(static_cast<int64_t>(std::time(nullptr))) + " by hs-report " +
               HS_VERSION + ".";
  d.sections.push_back(OverviewSection(experiments));
  d.sections.push_back(PlainSection(experiments, "layout", "layout", "Room layout",
                                    "Gravity direction and floor height against the truth."));
  d.sections.push_back(PlainSection(experiments, "gt-fit", "gt-fit", "Ground-truth cuboid fit",
                                    "3D IoU of the cuboids fitted to the annotated objects' points "
                                    "against the generator's true boxes."));
  d.sections.push_back(BoundariesSection(experiments));
  d.sections.push_back(ProposalsSection(experiments));
  d.sections.push_back(RecallSection(experiments));
  d.sections.push_back(UnariesSection(experiments));
  d.sections.push_back(Table1Section(experiments));
  d.sections.push_back(LearningSection(experiments));
  d.sections.push_back(Table2Section(experiments));
  d.sections.push_back(Table3Section(experiments));
  d.sections.push_back(ApSection(experiments));
  d.sections.push_back(GallerySection(experiments, options));
  return d;
}

Status WriteReport(const Document& document, const std::string& dir) {
  const std::filesystem::path root(dir);
  std::error_code ec;
  std::filesystem::create_directories(root / "figures", ec);
  if (ec) return Status::IOError(dir + ": cannot create: " + ec.message());
  HS_RETURN_IF_ERROR(WriteFile(root / "report.html", RenderHtml(document)));
  HS_RETURN_IF_ERROR(WriteFile(root / "report.md", RenderMarkdown(document, "figures")));
  std::vector<const Figure*> figures;
  CollectFigures(document, &figures);
  for (const Figure* f : figures)
    HS_RETURN_IF_ERROR(WriteFile(root / "figures" / FigureFileName(*f), f->svg.empty() ? f->png : f->svg));
  return Status::OK();
}

}  // namespace hs::report
