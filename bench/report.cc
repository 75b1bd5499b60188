// hs_bench_report: out/bench/bench.md and bench.json from the raw files bench/run.sh leaves in
// RAW_DIR: each stage's ms per frame with 1 and with 2 threads, peak RSS and store bytes per
// frame, beside its budget from DESIGN.md ("Performance") and marked met or not met; then the
// comparison rows (max-flow, Cholesky, SVM learners, boundary quality against the peer gPb).
// A missing raw file leaves its section out with a note; nothing here measures anything.
//
// Raw files (tab-separated unless .json):
//   env.tsv        key, value (date, commit, cores, load averages, frames, note)
//   stages.tsv     id, label, threads, items, wall_s, rss_kb, store stage names (comma list)
//   store-1.tsv    hs_bench_store_bytes of the 1-thread run's store: stage, hex, items, bytes, complete
//   micro.json     Google Benchmark's output
//   crf_nyu.tsv    wall_s, rss_kb of the CRF learning run on nyu-like (when it ran)
//   maxflow.json, cholesky.json, svm.json, boundary_peer.json, boundary_peer_learned.json
//   nyu_read.json  hs_bench_nyu_read: frame reads at the start, middle and end of a 1449-frame file
// Usage: hs_bench_report RAW_DIR OUT_DIR
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace {

using Json = nlohmann::ordered_json;

std::vector<std::vector<std::string>> ReadTsv(const std::string& path) {
  std::vector<std::vector<std::string>> rows;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::vector<std::string> cells;
    std::stringstream s(line);
    std::string cell;
    while (std::getline(s, cell, '\t')) cells.push_back(cell);
    rows.push_back(cells);
  }
  return rows;
}

std::optional<Json> ReadJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  try {
    return Json::parse(in);
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

double Num(const std::string& s) { return s.empty() ? NAN : std::atof(s.c_str()); }
std::string F(double v, int digits = 1) {
  return std::isfinite(v) ? fmt::format("{:.{}f}", v, digits) : "—";
}

// The design's budgets (DESIGN.md, "Performance"): per 640x480 frame on one core.
struct Budget {
  double ms_per_frame = NAN;  // NAN = none
  std::string text;
};
const std::map<std::string, Budget>& Budgets() {
  static const std::map<std::string, Budget> b = {
      {"boundaries", {500, "≤ 500 ms/frame (both modalities)"}},
      {"superpixels", {50, "≤ 50 ms/frame"}},
      {"proposals", {800, "≤ 800 ms/frame (proposals + cuboids)"}},
      {"features-design", {200, "≤ 200 ms/frame (ranking, NMS, top-K, unary features)"}},
  };
  return b;
}
constexpr double kMemoryBudgetMb = 2048;  // peak memory <= 2 GiB per process

struct StageRow {
  std::string id, label, stores;
  std::map<int, double> wall_s, rss_mb;  // by threads
  double items = 0;
};

std::string Met(bool met) { return met ? "met" : "**not met**"; }

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: hs_bench_report RAW_DIR OUT_DIR\n");
    return 2;
  }
  const std::string raw = argv[1], out_dir = argv[2];
  std::map<std::string, std::string> env;
  for (const auto& r : ReadTsv(raw + "/env.tsv"))
    if (r.size() >= 2) env[r[0]] = r[1];
  const double frames = Num(env["frames"]);

  // Stage rows, in order of first appearance.
  std::vector<StageRow> rows;
  std::map<std::string, size_t> index;
  for (const auto& r : ReadTsv(raw + "/stages.tsv")) {
    if (r.size() < 6) continue;
    auto [it, fresh] = index.emplace(r[0], rows.size());
    if (fresh) {
      StageRow s;
      s.id = r[0];
      s.label = r[1];
      s.stores = r.size() > 6 ? r[6] : "";
      rows.push_back(std::move(s));
    }
    StageRow& s = rows[it->second];
    const int threads = std::atoi(r[2].c_str());
    s.items = Num(r[3]);
    s.wall_s[threads] = Num(r[4]);
    s.rss_mb[threads] = Num(r[5]) / 1024.0;
  }
  std::map<std::string, double> stage_bytes;
  for (const auto& r : ReadTsv(raw + "/store-1.tsv"))
    if (r.size() >= 4) stage_bytes[r[0]] += Num(r[3]);

  Json json = Json::object();
  json["meta"] = Json::object();
  for (const auto& [k, v] : env) json["meta"][k] = v;
  std::string md;
  md += "# holiscene bench\n\n";
  md += fmt::format("{} · commit {} · {} cores · {} synthetic 640x480 nyu-like frames "
                    "(BENCH_FRAMES)\n\n",
                    env["date"], env["commit"], env["cores"], env["frames"]);
  if (!env["wall_s"].empty())
    md += fmt::format("The whole bench (bench/run.sh, up to this report) took {} min.\n\n",
                      F(Num(env["wall_s"]) / 60, 1));
  const double load = std::max(Num(env["load_start"]), Num(env["load_end"]));
  const bool busy = (std::isfinite(load) && load > 0.7) || !env["note"].empty();
  json["meta"]["busy"] = busy;
  if (busy)
    md += fmt::format("> **The machine was busy during this run** (1-min load average {} at the "
                      "start, {} at the end, on {} cores){}. Timings are disturbed (too high, "
                      "and the 2-thread figures most); a run on a quiet machine gives the clean "
                      "figures.\n\n",
                      env["load_start"], env["load_end"], env["cores"],
                      env["note"].empty() ? "" : ": " + env["note"]);

  // --- Stages ---
  md += "## Stages\n\n";
  md += "Whole processes (`/usr/bin/time`), one stage at a time on a fresh store per thread "
        "count: 1 thread pinned to one core, 2 threads on two. ms/frame = wall / frames (start-up "
        "and model loading included). Store bytes = the stage's keys and values in the store "
        "(hs_bench_store_bytes, the 1-thread run) / frames. Budgets: DESIGN.md, per frame on "
        "one core, so they are read against the 1-thread column; memory: ≤ 2 GiB per process.\n\n";
  md += "| stage | ms/frame, 1 thread | ms/frame, 2 threads | peak RSS MB (1 / 2 thr.) | store "
        "bytes/frame | budget | time | memory |\n";
  md += "| --- | ---: | ---: | ---: | ---: | --- | --- | --- |\n";
  json["stages"] = Json::array();
  auto ms_of = [&](const StageRow& s, int threads) {
    auto it = s.wall_s.find(threads);
    return it == s.wall_s.end() || !(s.items > 0) ? NAN : 1000 * it->second / s.items;
  };
  auto bytes_of = [&](const StageRow& s) -> double {
    if (s.stores.empty() || !(frames > 0)) return NAN;
    double sum = 0;
    std::stringstream in(s.stores);
    std::string name;
    bool any = false;
    while (std::getline(in, name, ',')) {
      auto it = stage_bytes.find(name);
      if (it != stage_bytes.end()) sum += it->second, any = true;
    }
    return any ? sum / frames : NAN;
  };
  auto add_row = [&](const std::string& id, const std::string& label, double ms1, double ms2,
                     double rss1, double rss2, double bytes) {
    auto b = Budgets().find(id);
    const bool has_budget = b != Budgets().end();
    const double rss = std::max(std::isfinite(rss1) ? rss1 : 0.0, std::isfinite(rss2) ? rss2 : 0.0);
    const std::string time_met =
        has_budget && std::isfinite(ms1) ? Met(ms1 <= b->second.ms_per_frame) : "—";
    const std::string memory_met = rss > 0 ? Met(rss <= kMemoryBudgetMb) : "—";
    md += fmt::format("| {} | {} | {} | {} / {} | {} | {} | {} | {} |\n", label, F(ms1), F(ms2),
                      F(rss1, 0), F(rss2, 0), std::isfinite(bytes) ? F(bytes, 0) : "—",
                      has_budget ? b->second.text : "—", time_met, memory_met);
    Json j = {{"id", id}, {"stage", label}};
    j["ms_per_frame_1_thread"] = std::isfinite(ms1) ? Json(ms1) : Json(nullptr);
    j["ms_per_frame_2_threads"] = std::isfinite(ms2) ? Json(ms2) : Json(nullptr);
    j["peak_rss_mb_1_thread"] = std::isfinite(rss1) ? Json(rss1) : Json(nullptr);
    j["peak_rss_mb_2_threads"] = std::isfinite(rss2) ? Json(rss2) : Json(nullptr);
    j["store_bytes_per_frame"] = std::isfinite(bytes) ? Json(bytes) : Json(nullptr);
    j["budget_ms_per_frame"] = has_budget ? Json(b->second.ms_per_frame) : Json(nullptr);
    j["budget"] = has_budget ? b->second.text : "";
    j["time_budget_met"] = has_budget && std::isfinite(ms1) ? Json(ms1 <= b->second.ms_per_frame) : Json(nullptr);
    j["memory_budget_met"] = rss > 0 ? Json(rss <= kMemoryBudgetMb) : Json(nullptr);
    json["stages"].push_back(j);
  };
  double sum2 = 0, sum1 = 0;
  std::map<std::string, const StageRow*> by_id;
  for (const StageRow& s : rows) {
    by_id[s.id] = &s;
    if (s.id.rfind("runner", 0) == 0) continue;
    const double ms1 = ms_of(s, 1), ms2 = ms_of(s, 2);
    auto rss = [&](int t) { auto it = s.rss_mb.find(t); return it == s.rss_mb.end() ? NAN : it->second; };
    add_row(s.id, s.label, ms1, ms2, rss(1), rss(2), bytes_of(s));
    if (s.id != "synth" && s.id != "layout-hit") {
      if (std::isfinite(ms2)) sum2 += ms2;
      if (std::isfinite(ms1)) sum1 += ms1;
    }
  }
  // The design's "features" stage: ranking, NMS, top-K (candidates) and the unary features.
  if (by_id.count("candidates") && by_id.count("features")) {
    const StageRow& a = *by_id["candidates"];
    const StageRow& b = *by_id["features"];
    auto rss = [](const StageRow& s, int t) { auto it = s.rss_mb.find(t); return it == s.rss_mb.end() ? NAN : it->second; };
    add_row("features-design", "candidates + features (the design's `features` stage)",
            ms_of(a, 1) + ms_of(b, 1), ms_of(a, 2) + ms_of(b, 2),
            std::max(rss(a, 1), rss(b, 1)), std::max(rss(a, 2), rss(b, 2)), bytes_of(a) + bytes_of(b));
  }
  md += "\n";
  // The stages' own per-frame figures (inside the process, model loading and learning left out),
  // from their logs: what the whole-process rows above cost beyond start-up and learning.
  {
    std::string lines;
    Json inner = Json::object();
    for (int threads : {1, 2}) {
      std::ifstream in(fmt::format("{}/chain-{}.log", raw, threads));
      std::string line;
      while (std::getline(in, line)) {
        for (const char* stage : {"proposals: per frame", "descriptors: per frame", "features: per frame"}) {
          const size_t at = line.find(stage);
          if (at == std::string::npos) continue;
          const std::string text = line.substr(at);
          lines += fmt::format("- {} thread{}: `{}`\n", threads, threads == 1 ? "" : "s", text);
          inner[fmt::format("{}_threads_{}", std::string(stage).substr(0, std::string(stage).find(':')), threads)] = text;
        }
      }
    }
    if (!lines.empty()) {
      md += "The stages' own per-frame figures (their logs: inside the process, start-up, model "
            "loading and learning left out; a frame's time on its own thread, so 2 threads do not halve it):\n\n" +
            lines + "\n";
      json["stage_logs"] = inner;
    }
  }
  // Whole experiment, extrapolated.
  if (sum2 > 0) {
    const double minutes = sum2 * 1449 / 1000 / 60;
    md += fmt::format("Whole chain (import to score, every row above but hs-synth and the cache "
                      "hit): {} ms/frame with 1 thread, {} ms/frame with 2; linearly to the paper "
                      "experiment's 1449 frames on 2 cores: **{} min** against the budget of ≤ 60 "
                      "min cold: {} (a rough extrapolation: the learning stages do not grow "
                      "linearly with the frames).\n\n",
                      F(sum1, 0), F(sum2, 0), F(minutes, 1), Met(minutes <= 60));
    json["whole_experiment_estimate"] = {{"ms_per_frame_1_thread", sum1},
                                         {"ms_per_frame_2_threads", sum2},
                                         {"minutes_1449_frames_2_cores", minutes},
                                         {"budget_minutes", 60},
                                         {"met", minutes <= 60}};
  }
  // The stage runner alone.
  bool runner_header = false;
  for (const StageRow& s : rows) {
    if (s.id.rfind("runner", 0) != 0) continue;
    if (!runner_header) {
      md += "The per-frame stage runner alone (fixture items):\n\n| run | items/s | peak RSS MB |\n| --- | ---: | ---: |\n";
      runner_header = true;
    }
    for (const auto& [t, w] : s.wall_s)
      md += fmt::format("| {} | {} | {} |\n", s.label, F(s.items / w, 0), F(s.rss_mb.at(t), 0));
  }
  if (runner_header) md += "\n";

  // Reading a many-frame NYUv2 file: the cost of a frame against its index.
  if (auto nyu = ReadJson(raw + "/nyu_read.json")) {
    const Json& r = *nyu;
    const double ratio = r.value("last_over_first", NAN);
    md += fmt::format(
        "## Reading a {}-frame NYUv2 file\n\n`hs_bench_nyu_read`: a {}x{} labeled file of {} "
        "frames ({} MB, written by NyuMatWriter in {} s, the layout hs-synth writes), read on one "
        "core. Open {} ms; the first frame read, which reads every array's chunk index ({} "
        "B-tree nodes), {} ms; {} chunks a frame, {} looked up through HDF5's own index.\n\n"
        "| frames read | median ms/frame |\n| --- | ---: |\n"
        "| first {} | {} |\n| middle {} | {} |\n| last {} | {} |\n\n"
        "Last / first: **{}** (goal ≤ 1.2: {}); at {} ms a frame the reader alone gives {} "
        "frames a second (the import's goal is ≥ 10 over the whole run, PNG encoding and the "
        "store included: its own rate is the stage table's hs-import row).\n\n",
        r.value("frames", 0), r.value("width", 0), r.value("height", 0), r.value("frames", 0),
        F(r.value("file_mb", NAN), 0), F(r.value("write_s", NAN), 0),
        F(r.value("open_ms", NAN), 1), r.value("index_nodes", 0),
        F(r.value("first_read_ms", NAN), 1), r.value("chunks_per_frame", 0),
        r.value("hdf5_lookups", 0), r.value("reads_per_place", 0),
        F(r.value("first_ms", NAN), 2), r.value("reads_per_place", 0),
        F(r.value("middle_ms", NAN), 2), r.value("reads_per_place", 0),
        F(r.value("last_ms", NAN), 2), F(ratio, 3), Met(ratio <= 1.2),
        F(r.value("last_ms", NAN), 1), F(1000.0 / r.value("last_ms", NAN), 0));
    json["nyu_read"] = r;
    json["nyu_read"]["goal_last_over_first"] = 1.2;
    json["nyu_read"]["met"] = ratio <= 1.2;
  }

  // CRF inference and learning.
  md += "## CRF\n\n| measure | figure | budget | met |\n| --- | ---: | --- | --- |\n";
  json["crf"] = Json::object();
  if (auto micro = ReadJson(raw + "/micro.json")) {
    for (const char* name : {"BM_SolveMap/15", "BM_SolveMapAveragedPairs/15", "BM_SolveMapStrongPairs/15"}) {
      for (const auto& b : (*micro)["benchmarks"]) {
        if (b.value("name", "") != name) continue;
        double t = b.value("real_time", 0.0);
        const std::string unit = b.value("time_unit", "ns");
        const double ms = unit == "ns" ? t / 1e6 : unit == "us" ? t / 1e3 : unit == "ms" ? t : t * 1e3;
        md += fmt::format("| MAP inference, one scene, K = 15 ({}, micro-benchmark) | {} ms | ≤ 1 ms | {} |\n",
                          name, F(ms, 3), Met(ms <= 1));
        json["crf"][name] = {{"ms_per_scene", ms}, {"budget_ms", 1}, {"met", ms <= 1}};
      }
    }
  }
  const auto crf = ReadTsv(raw + "/crf_nyu.tsv");
  if (!crf.empty() && crf[0].size() >= 2) {
    const double wall = Num(crf[0][0]);
    md += fmt::format("| CRF learning, nyu-like's 795 training scenes, 2 cores (whole process, "
                      "K = 15, `all` + `all combined`) | {} s, {} MB | ≤ 30 s | {} |\n",
                      F(wall, 1), F(Num(crf[0][1]) / 1024, 0), Met(wall <= 30));
    json["crf"]["learning_nyu_like"] = {{"wall_s", wall}, {"peak_rss_mb", Num(crf[0][1]) / 1024},
                                        {"budget_s", 30}, {"met", wall <= 30}};
  } else {
    md += "| CRF learning on nyu-like | not run (no nyu-like features in the cache: `make nyu-like` first) | ≤ 30 s | — |\n";
  }
  md += "\nNot measured by this run: a re-run after changing only the CRF section (≤ 1 min) and "
        "the paper experiment itself (≤ 60 min cold, extrapolated above); both need `make "
        "nyu-like` / `make paper`.\n\n";

  // --- Comparisons ---
  md += "## Comparisons (same run)\n\n";
  json["comparisons"] = Json::object();
  if (auto mf = ReadJson(raw + "/maxflow.json")) {
    json["comparisons"]["maxflow"] = *mf;
    md += fmt::format("### Max-flow: ours (lib/segment) against Boost.Graph boykov_kolmogorov_max_flow\n\n"
                      "CPMC-RGBD's frame problems as lib/segment/cpmc.cc builds them (stage defaults: "
                      "9x9 seeds, borders all + no_bottom, {} lambdas), {} synthetic frames, one core. "
                      "Every flow is solved by each; values must agree to 1e-9 relative.\n\n",
                      (*mf)["lambdas"].get<int>(), (*mf)["frames"].get<int>());
    md += "| graph | problems | flows | nodes | arcs | ours warm (pipeline) ms/flow | ours cold ms/flow | Boost BK ms/flow | Boost build ms/problem | values agree | same cuts |\n";
    md += "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: |\n";
    for (const auto& r : (*mf)["rows"])
      md += fmt::format("| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} (max rel. diff {:.1e}) | {}/{} |\n",
                        r["graph"].get<std::string>(), r["problems"].get<int>(), r["flows"].get<int>(),
                        F(r["mean_nodes"].get<double>(), 0), F(r["mean_arcs"].get<double>(), 0),
                        F(r["ours_warm_ms_per_flow"].get<double>(), 3),
                        F(r["ours_cold_ms_per_flow"].get<double>(), 3),
                        F(r["boost_ms_per_flow"].get<double>(), 3),
                        F(r["boost_build_ms_per_problem"].get<double>(), 2),
                        r["agree"].get<bool>() ? "yes" : "**NO**",
                        r["max_relative_difference"].get<double>(),
                        r["flows"].get<int>() - r["cut_mismatches"].get<int>(), r["flows"].get<int>());
    md += "\n";
    for (const auto& r : (*mf)["rows"]) {
      const double ours = r["ours_warm_ms_per_flow"].get<double>(), cold = r["ours_cold_ms_per_flow"].get<double>();
      const double bk = r["boost_ms_per_flow"].get<double>();
      auto ratio = [](double a, double b) {
        return a <= b ? fmt::format("{}x faster", F(b / a, 2)) : fmt::format("{}x slower", F(a / b, 2));
      };
      md += fmt::format("- {}: ours warm (the pipeline's parametric sweep) {} than Boost BK per "
                        "flow; ours cold (a fresh graph per lambda, build included) {}.\n",
                        r["graph"].get<std::string>(), ratio(ours, bk), ratio(cold, bk));
    }
    md += "\n";
  } else {
    md += "### Max-flow against Boost.Graph\n\nNot run: hs_bench_maxflow is not built (install libboost-graph-dev: `make bench-deps`).\n\n";
  }
  if (auto ch = ReadJson(raw + "/cholesky.json")) {
    json["comparisons"]["cholesky"] = *ch;
    md += fmt::format(
        "### Sparse Cholesky: CHOLMOD against Eigen's SimplicialLLT (lib/boundary/spectral.cc)\n\n"
        "S = L_sym + 1e-8 I of the spectral cue's affinity on synthetic frames, one core "
        "(BLAS for CHOLMOD's supernodes: {}, single-threaded). Eigen: the pipeline's call "
        "(nested-dissection order, upper, simplicial). CHOLMOD supernodal, with the same order "
        "and with its own. Medians over the frames' runs; solve = ms per right-hand side (Eigen "
        "one at a time, CHOLMOD in blocks of 2).\n\n",
        env["blas"].empty() ? std::string("?") : env["blas"]);
    md += "| case | nodes | factor entries (Eigen) | Eigen analyse / factor / solve ms | CHOLMOD same order: analyse / factor / solve ms | CHOLMOD own order: ordering, entries, analyse / factor / solve ms | factor speed-up (same order) | max rel. residual |\n";
    md += "| --- | ---: | ---: | --- | --- | --- | ---: | ---: |\n";
    std::string verdicts;
    json["comparisons"]["cholesky_verdict"] = Json::array();
    for (const auto& r : (*ch)["rows"]) {
      const Json& e = r["eigen"];
      const Json& g = r["cholmod_same_order"];
      const Json& a = r["cholmod_own_order"];
      md += fmt::format("| {} | {} | {} | {} / {} / {} | {} / {} / {} | {}, {}, {} / {} / {} | {}x | {:.1e} |\n",
                        r["case"].get<std::string>(), r["nodes"].get<int64_t>(),
                        F(e["factor_nonzeros"].get<double>(), 0), F(e["analyze_ms"].get<double>()),
                        F(e["factor_ms"].get<double>()), F(e["solve_ms_per_vector"].get<double>(), 2),
                        F(g["analyze_ms"].get<double>()), F(g["factor_ms"].get<double>()),
                        F(g["solve_ms_per_vector"].get<double>(), 2),
                        a["ordering"].get<std::string>(), F(a["factor_nonzeros"].get<double>(), 0),
                        F(a["analyze_ms"].get<double>()), F(a["factor_ms"].get<double>()),
                        F(a["solve_ms_per_vector"].get<double>(), 2),
                        F(e["factor_ms"].get<double>() / g["factor_ms"].get<double>(), 2),
                        r["max_relative_residual"].get<double>());
      // Per frame the spectral cue factors once (the analysis is kept while the grid stays) and
      // applies the inverse ~40 times (Lanczos): factor + 40 solves decides.
      auto per_frame = [](const Json& x) {
        return x["factor_ms"].get<double>() + 40 * x["solve_ms_per_vector"].get<double>();
      };
      const double eigen_ms = per_frame(e), given_ms = per_frame(g), own_ms = per_frame(a);
      const bool own_best = own_ms < given_ms;
      const double cholmod_ms = own_best ? own_ms : given_ms;
      const bool cholmod_faster = cholmod_ms < eigen_ms;
      verdicts += fmt::format(
          "- {}: factor + 40 solves: Eigen {} ms, CHOLMOD {} ms ({}): **{} faster, {}x**.\n",
          r["case"].get<std::string>(), F(eigen_ms, 0), F(cholmod_ms, 0),
          own_best ? "its own ordering, " + a["ordering"].get<std::string>() : std::string("the same ordering"),
          cholmod_faster ? "CHOLMOD" : "Eigen",
          F(cholmod_faster ? eigen_ms / cholmod_ms : cholmod_ms / eigen_ms, 2));
      json["comparisons"]["cholesky_verdict"].push_back(
          {{"case", r["case"]}, {"eigen_factor_plus_40_solves_ms", eigen_ms},
           {"cholmod_factor_plus_40_solves_ms", cholmod_ms},
           {"cholmod_ordering", own_best ? a["ordering"].get<std::string>() : "same as Eigen's"},
           {"faster", cholmod_faster ? "CHOLMOD" : "Eigen"}});
    }
    md += "\nWhich is faster, per frame (one factorisation, ~40 solves):\n\n" + verdicts +
          "\nThe pipeline (lib/boundary/spectral.cc) factors with Eigen and solves with its own "
          "row-run triangular solves (~1.5x faster than Eigen's solve, so its solve figure above is "
          "an upper bound); it is not changed by the bench.\n\n";
  } else {
    md += "### CHOLMOD against Eigen\n\nNot run: hs_bench_cholesky is not built (install libsuitesparse-dev: `make bench-deps`).\n\n";
  }
  if (auto svm = ReadJson(raw + "/svm.json")) {
    json["comparisons"]["svm"] = *svm;
    md += fmt::format("### Superpixel classifier: libsvm (RBF C-SVC) against liblinear (linear SVM)\n\n"
                      "`hs-train-svm --compare-learners {}` on {}: the unary-models stage's own "
                      "superpixel rows (drawn by pixel count over the training split), trained on "
                      "folds 1-4 and tested on fold 0 (held-out frames); pixel accuracy of "
                      "superpixel labels.\n\n",
                      svm->value("rows", 0), svm->value("source", std::string("?")));
    md += fmt::format("{} training rows, {} held-out rows, {} features.\n\n",
                      svm->value("train_rows", 0), svm->value("test_rows", 0), svm->value("dims", 0));
    md += "| learner | training s | held-out accuracy | predict ms/row |\n| --- | ---: | ---: | ---: |\n";
    md += fmt::format("| liblinear ({}) | {} | {} | {} |\n", svm->value("liblinear_solver", std::string("")),
                      F(svm->value("liblinear_s", NAN), 2), F(svm->value("liblinear_accuracy", NAN), 4),
                      F(svm->value("liblinear_predict_ms", NAN), 4));
    md += fmt::format("| libsvm (RBF C-SVC) | {} | {} | {} |\n\n", F(svm->value("libsvm_s", NAN), 2),
                      F(svm->value("libsvm_accuracy", NAN), 4), F(svm->value("libsvm_predict_ms", NAN), 4));
    {
      const double ls = svm->value("liblinear_s", NAN), ss = svm->value("libsvm_s", NAN);
      const double lp = svm->value("liblinear_predict_ms", NAN), sp = svm->value("libsvm_predict_ms", NAN);
      const double la = svm->value("liblinear_accuracy", NAN), sa = svm->value("libsvm_accuracy", NAN);
      md += fmt::format("libsvm against liblinear: training {}x the time, prediction {}x, held-out "
                        "accuracy {} points {} (the stage trains liblinear).\n\n",
                        F(ss / ls, 1), F(sp / std::max(lp, 1e-4), 0), F(100 * std::abs(sa - la), 1),
                        sa >= la ? "higher" : "lower");
    }
  } else {
    md += "### libsvm against liblinear\n\nNot run (see the run's log).\n\n";
  }
  bool any_peer = false;
  for (const char* file : {"boundary_peer.json", "boundary_peer_learned.json"}) {
    auto bp = ReadJson(raw + "/" + file);
    if (!bp) continue;
    if (!any_peer) {
      md += "### Boundary quality beside the peer gPb port\n\n"
            "Scored by lib/eval/boundary_benchmark against the same truth as our maps (the "
            "real NYU frames of ../shared/data/real, as the real-frames experiment sees them; "
            "NYU's 13-class labels, so partial truth: only predictions on labelled pixels "
            "count), at the boundaries' working size 320x240. Peer maps: MEASURED.md's output "
            "of hoel-bagard/gPb-GSoC (RGB only), area-resized; its time is MEASURED.md's.\n\n";
      any_peer = true;
    }
    const std::string weights = bp->value("weights", std::string(""));
    json["comparisons"][std::string(file) == "boundary_peer.json" ? "boundary_peer" : "boundary_peer_learned"] = *bp;
    std::string names;
    for (const auto& f : (*bp)["frames"]) names += (names.empty() ? "" : ", ") + f.get<std::string>();
    md += fmt::format("Frames {}; our maps with {}; truth {}.\n\n", names, weights,
                      (*bp)["truth"].get<std::string>());
    md += "| map | ODS F | OIS F | AP | time per frame |\n| --- | ---: | ---: | ---: | --- |\n";
    for (const auto& r : (*bp)["rows"]) {
      const std::string map = r["map"].get<std::string>();
      std::string time = "—";
      if (map.rfind("ours", 0) == 0 && bp->contains("ours_ms_per_frame"))
        time = fmt::format("{} ms (both modalities, this run, 1 core)", F((*bp)["ours_ms_per_frame"].get<double>(), 0));
      if (map.rfind("peer", 0) == 0) time = "445-454 s, RGB only (MEASURED.md, 1 core)";
      md += fmt::format("| {} | {:.3f} | {:.3f} | {:.3f} | {} |\n", map, r["ods_f"].get<double>(),
                        r["ois_f"].get<double>(), r["ap"].get<double>(), time);
    }
    md += "\n";
  }
  if (!any_peer) md += "### Boundary quality beside the peer gPb\n\nNot run (see the run's log).\n\n";

  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  std::ofstream md_out(out_dir + "/bench.md"), json_out(out_dir + "/bench.json");
  md_out << md;
  json_out << json.dump(2) << "\n";
  if (!md_out.flush() || !json_out.flush()) {
    std::fprintf(stderr, "hs_bench_report: cannot write %s/bench.md or bench.json\n", out_dir.c_str());
    return 1;
  }
  std::printf("%s", md.c_str());
  return 0;
}
