// hs_bench_maxflow: our parametric max-flow (lib/segment/max_flow.h) against Boost.Graph's
// boykov_kolmogorov_max_flow on the graphs CPMC-RGBD builds (lib/segment/cpmc.cc), for a few
// synthetic nyu-like frames at the proposal grid (320x240, as the proposals stage sees them).
//
// The problems are the frame problems of ComputeCpmcSegments with the stage's defaults
// (proposals.superpixel_size 8, grid 9, borders all + no_bottom, the 14-value colour-depth
// lambda schedule): graph, unaries and "infinite" seed capacities are built exactly as
// cpmc.cc builds them (its k-means models and helpers are copied below, verbatim, because they
// are internal to that file; keep them in step). The subframe problems (same kind, smaller
// graphs) are left out. Optionally a few seeds on the pixel graph (superpixel_size 0, 76,800
// nodes; MEASURED.md's instance) as a second size.
//
// Each problem is solved three ways at every lambda of the schedule:
//   ours warm  ParametricMinCuts: one graph, flow and trees reused across the schedule (what
//              the pipeline runs);
//   ours cold  a fresh MaxFlowGraph per lambda (construction included);
//   boost      boykov_kolmogorov_max_flow per lambda on one adjacency_list built once (only
//              the terminal capacities are reset; construction timed apart).
// Negative terminal capacities (lambda < 0) are made non-negative for the plain solvers by
// subtracting min(s, t) from both terminal capacities of the node (every cut moves by the same
// constant, added back to the flow), as max_flow.cc's shift invariance does. The check: every flow value agrees with ours warm to 1e-9 relative, and the
// source sides agree (boost's source tree, colour black, against our smallest source side).
// Prints one JSON object on stdout. Single-threaded.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <vector>

#include <boost/graph/adjacency_list.hpp>
#include <boost/graph/boykov_kolmogorov_max_flow.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "bench/bench_frames.h"
#include "lib/segment/cpmc.h"
#include "lib/segment/cpmc_unary.h"
#include "lib/segment/max_flow.h"
#include "lib/segment/superpixels.h"

namespace hs {
namespace {

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

using cpmc_detail::BoundaryPairWeights;
using cpmc_detail::Centre;
using cpmc_detail::FeaturesOf;
using cpmc_detail::KMeansModel;
using cpmc_detail::NearestCentreDistance;
using cpmc_detail::OnBorder;
using cpmc_detail::PixelFeatures;

// The frame problems of one frame, as ComputeCpmcSegments builds them (its frame-problem loop).
struct Problems {
  int num_nodes = 0;
  std::vector<ParametricProblem> problems;
};

StatusOr<Problems> BuildFrameProblems(const bench::WorkingFrame& frame, int superpixel_size,
                                      int max_problems, const CpmcOptions& options) {
  const cv::Size size = frame.rgb.size();
  const int width = size.width, height = size.height, num_pixels = width * height;
  cv::Mat nodes;
  int num_nodes = 0;
  if (superpixel_size > 0) {
    SuperpixelOptions sp;
    sp.region_size = superpixel_size;
    HS_ASSIGN_OR_RETURN(Superpixels s, ComputeSuperpixels(frame.rgb, frame.filled, frame.rgbd, sp));
    nodes = s.labels;
    num_nodes = s.count;
  } else {
    nodes.create(size, CV_32SC1);
    for (int i = 0; i < num_pixels; ++i) nodes.ptr<int>()[i] = i;
    num_nodes = num_pixels;
  }
  if (!nodes.isContinuous()) nodes = nodes.clone();
  const int* node_of = nodes.ptr<int>();
  std::vector<int64_t> area(num_nodes, 0);
  for (int i = 0; i < num_pixels; ++i) ++area[node_of[i]];
  std::vector<int> node_start(num_nodes + 1, 0), node_pixels(num_pixels);
  for (int v = 0; v < num_nodes; ++v) node_start[v + 1] = node_start[v] + static_cast<int>(area[v]);
  {
    std::vector<int> fill(node_start.begin(), node_start.end() - 1);
    for (int i = 0; i < num_pixels; ++i) node_pixels[fill[node_of[i]]++] = i;
  }
  std::vector<SuperpixelEdge> edges;
  {
    HS_ASSIGN_OR_RETURN(edges, ContractPixelEdges(nodes, num_nodes,
                                                  BoundaryPairWeights(frame.rgbd, options)));
  }
  const PixelFeatures features = FeaturesOf(frame.rgb, frame.filled);
  const float alpha = static_cast<float>(options.alpha);
  const int num_borders = static_cast<int>(options.borders.size());
  std::vector<std::vector<double>> border_sum(num_borders);
  std::vector<std::vector<uint8_t>> is_background(num_borders);
  for (int bi = 0; bi < num_borders; ++bi) {
    std::vector<int> pixels;
    is_background[bi].assign(num_nodes, 0);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x)
        if (OnBorder(options.borders[bi], x, y, width, height, options.border_width)) {
          pixels.push_back(y * width + x);
          is_background[bi][node_of[y * width + x]] = 1;
        }
    const cv::Mat d = NearestCentreDistance(features, KMeansModel(features, pixels, options), alpha);
    HS_ASSIGN_OR_RETURN(border_sum[bi], SumPerLabel(nodes, num_nodes, d));
  }
  double edge_total = 0;
  std::vector<ParametricProblem::Edge> problem_edges;
  for (const SuperpixelEdge& e : edges) {
    problem_edges.push_back({e.a, e.b, e.weight, e.weight});
    edge_total += 2 * e.weight;
  }
  const double lambda_max_abs =
      std::max(std::abs(options.lambdas.front()), std::abs(options.lambdas.back()));
  Problems out;
  out.num_nodes = num_nodes;
  for (int j = 0; j < options.grid; ++j)
    for (int i = 0; i < options.grid; ++i) {
      if (static_cast<int>(out.problems.size()) >= max_problems) return out;
      const int cx = static_cast<int>(std::lround((i + 1.0) * width / (options.grid + 1.0)));
      const int cy = static_cast<int>(std::lround((j + 1.0) * height / (options.grid + 1.0)));
      const int x0 = std::clamp(cx - options.seed_size / 2, 0, width - 1);
      const int y0 = std::clamp(cy - options.seed_size / 2, 0, height - 1);
      std::vector<int> seed;
      for (int y = y0; y < std::min(height, y0 + options.seed_size); ++y)
        for (int x = x0; x < std::min(width, x0 + options.seed_size); ++x)
          seed.push_back(node_of[y * width + x]);
      std::sort(seed.begin(), seed.end());
      seed.erase(std::unique(seed.begin(), seed.end()), seed.end());
      std::vector<int> region;
      for (int v : seed)
        region.insert(region.end(), node_pixels.begin() + node_start[v],
                      node_pixels.begin() + node_start[v + 1]);
      const cv::Mat d = NearestCentreDistance(features, KMeansModel(features, region, options), alpha);
      HS_ASSIGN_OR_RETURN(std::vector<double> seed_sum, SumPerLabel(nodes, num_nodes, d));
      for (int bi = 0; bi < num_borders; ++bi) {
        if (static_cast<int>(out.problems.size()) >= max_problems) return out;
        bool clash = false;
        for (int v : seed) clash = clash || is_background[bi][v];
        if (clash) continue;
        ParametricProblem p;
        p.num_nodes = num_nodes;
        p.edges = problem_edges;
        p.source_a.assign(num_nodes, 0.0);
        p.source_b.assign(num_nodes, 0.0);
        p.sink_a.assign(num_nodes, 0.0);
        p.sink_b.assign(num_nodes, 0.0);
        double total = edge_total + 1;
        for (int v = 0; v < num_nodes; ++v) {
          p.source_a[v] = options.gamma * (border_sum[bi][v] - seed_sum[v]);
          p.source_b[v] = static_cast<double>(area[v]);
          total += std::abs(p.source_a[v]) + lambda_max_abs * area[v];
        }
        for (int v = 0; v < num_nodes; ++v)
          if (is_background[bi][v]) p.sink_a[v] = total;
        for (int v : seed) {
          p.source_a[v] = total;
          p.source_b[v] = 0;
        }
        out.problems.push_back(std::move(p));
      }
    }
  return out;
}

// Boost.Graph's BK on one problem, built once; terminal capacities reset per lambda.
struct BoostEdge {
  double capacity = 0;
  double residual = 0;
  boost::adjacency_list_traits<boost::vecS, boost::vecS, boost::directedS>::edge_descriptor reverse;
};
using BoostGraph =
    boost::adjacency_list<boost::vecS, boost::vecS, boost::directedS, boost::no_property, BoostEdge>;
using BoostEdgeId = boost::graph_traits<BoostGraph>::edge_descriptor;

class BoostSolver {
 public:
  explicit BoostSolver(const ParametricProblem& p) : g_(p.num_nodes + 2) {
    const int n = p.num_nodes;
    source_ = n;
    sink_ = n + 1;
    for (const ParametricProblem::Edge& e : p.edges) AddPair(e.u, e.v, e.cap_uv, e.cap_vu);
    source_arc_.resize(n);
    sink_arc_.resize(n);
    for (int u = 0; u < n; ++u) {
      source_arc_[u] = AddPair(source_, u, 0, 0);
      sink_arc_[u] = AddPair(u, sink_, 0, 0);
    }
    color_.resize(n + 2);
    distance_.resize(n + 2);
    predecessor_.resize(n + 2);
  }

  // The min-cut value at lambda (the signed capacities' cut, as ParametricMinCuts reports).
  double Solve(const ParametricProblem& p, double lambda) {
    double constant = 0;
    for (int u = 0; u < p.num_nodes; ++u) {
      const double s = p.source_a[u] + lambda * p.source_b[u];
      const double t = p.sink_a[u] + lambda * p.sink_b[u];
      const double m = std::min(s, t);
      constant += m;
      g_[source_arc_[u]].capacity = s - m;
      g_[sink_arc_[u]].capacity = t - m;
    }
    const double flow = boost::boykov_kolmogorov_max_flow(
        g_, boost::get(&BoostEdge::capacity, g_), boost::get(&BoostEdge::residual, g_),
        boost::get(&BoostEdge::reverse, g_), predecessor_.data(), color_.data(),
        distance_.data(), boost::get(boost::vertex_index, g_), source_, sink_);
    return flow + constant;
  }
  // After Solve: u in the source tree.
  bool SourceSide(int u) const { return color_[u] == boost::black_color; }

 private:
  BoostEdgeId AddPair(int u, int v, double cap_uv, double cap_vu) {
    const BoostEdgeId a = boost::add_edge(u, v, g_).first;
    const BoostEdgeId b = boost::add_edge(v, u, g_).first;
    g_[a].capacity = cap_uv;
    g_[b].capacity = cap_vu;
    g_[a].reverse = b;
    g_[b].reverse = a;
    return a;
  }
  BoostGraph g_;
  int source_ = 0, sink_ = 0;
  std::vector<BoostEdgeId> source_arc_, sink_arc_;
  std::vector<boost::default_color_type> color_;
  std::vector<long> distance_;
  std::vector<BoostEdgeId> predecessor_;
};

struct Totals {
  int problems = 0, flows = 0, value_mismatches = 0, cut_mismatches = 0;
  int64_t nodes = 0, arcs = 0;
  double ours_warm_ms = 0, ours_cold_ms = 0, boost_ms = 0, boost_build_ms = 0;
  double max_relative_difference = 0;
};

Status Compare(const Problems& problems, const std::vector<double>& lambdas, Totals* t) {
  for (const ParametricProblem& p : problems.problems) {
    auto t0 = Clock::now();
    HS_ASSIGN_OR_RETURN(std::vector<ParametricCut> warm, ParametricMinCuts(p, lambdas));
    t->ours_warm_ms += MsSince(t0);
    t0 = Clock::now();
    BoostSolver boost_solver(p);
    t->boost_build_ms += MsSince(t0);
    t->problems++;
    t->nodes += p.num_nodes;
    t->arcs += 2 * static_cast<int64_t>(p.edges.size());
    for (size_t li = 0; li < lambdas.size(); ++li) {
      const double lambda = lambdas[li];
      // Ours, cold: a fresh graph with the same shifted capacities as boost's.
      t0 = Clock::now();
      MaxFlowGraph graph(p.num_nodes);
      double constant = 0;
      for (const ParametricProblem::Edge& e : p.edges)
        HS_RETURN_IF_ERROR(graph.AddEdge(e.u, e.v, e.cap_uv, e.cap_vu));
      for (int u = 0; u < p.num_nodes; ++u) {
        const double s = p.source_a[u] + lambda * p.source_b[u];
        const double tt = p.sink_a[u] + lambda * p.sink_b[u];
        const double m = std::min(s, tt);
        constant += m;
        HS_RETURN_IF_ERROR(graph.SetTerminalCapacities(u, s - m, tt - m));
      }
      HS_ASSIGN_OR_RETURN(const double cold_flow, graph.Solve());
      t->ours_cold_ms += MsSince(t0);
      t0 = Clock::now();
      const double boost_value = boost_solver.Solve(p, lambda);
      t->boost_ms += MsSince(t0);
      t->flows++;
      const double reference = warm[li].value;
      const double scale = std::max(1.0, std::abs(reference));
      const double d = std::max(std::abs(boost_value - reference), std::abs(cold_flow + constant - reference)) / scale;
      t->max_relative_difference = std::max(t->max_relative_difference, d);
      if (d > 1e-9) t->value_mismatches++;
      bool same = true;
      for (int u = 0; u < p.num_nodes && same; ++u)
        same = (warm[li].source_side[u] != 0) == boost_solver.SourceSide(u);
      if (!same) t->cut_mismatches++;
    }
  }
  return Status::OK();
}

nlohmann::ordered_json ToJson(const std::string& name, const Totals& t) {
  const double flows = std::max(1, t.flows);
  return {{"graph", name},
          {"problems", t.problems},
          {"flows", t.flows},
          {"mean_nodes", t.problems ? static_cast<double>(t.nodes) / t.problems : 0.0},
          {"mean_arcs", t.problems ? static_cast<double>(t.arcs) / t.problems : 0.0},
          {"ours_warm_ms_per_flow", t.ours_warm_ms / flows},
          {"ours_cold_ms_per_flow", t.ours_cold_ms / flows},
          {"boost_ms_per_flow", t.boost_ms / flows},
          {"boost_build_ms_per_problem", t.problems ? t.boost_build_ms / t.problems : 0.0},
          {"ours_warm_ms_total", t.ours_warm_ms},
          {"boost_ms_total", t.boost_ms},
          {"value_mismatches", t.value_mismatches},
          {"cut_mismatches", t.cut_mismatches},
          {"max_relative_difference", t.max_relative_difference},
          {"agree", t.value_mismatches == 0}};
}

int Main(int argc, char** argv) {
  int frames = 3, pixel_problems = 2;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--frames") frames = std::atoi(argv[i + 1]);
    else if (flag == "--pixel-problems") pixel_problems = std::atoi(argv[i + 1]);
    else {
      std::fprintf(stderr, "hs_bench_maxflow: unknown flag %s (--frames N --pixel-problems N)\n", argv[i]);
      return 2;
    }
  }
  const CpmcOptions options;  // the proposals stage's defaults (schemas/config.proto)
  Totals superpixel, pixel;
  for (int f = 1; f <= frames; ++f) {
    auto frame = bench::MakeWorkingFrame(f, /*with_gpb=*/true);
    if (!frame.ok()) return std::fprintf(stderr, "frame %d: %s\n", f, frame.status().ToString().c_str()), 1;
    auto sp = BuildFrameProblems(*frame, 8, 1 << 30, options);
    if (!sp.ok()) return std::fprintf(stderr, "%s\n", sp.status().ToString().c_str()), 1;
    Status s = Compare(*sp, options.lambdas, &superpixel);
    if (s.ok() && f == 1 && pixel_problems > 0) {
      auto px = BuildFrameProblems(*frame, 0, pixel_problems, options);
      if (!px.ok()) return std::fprintf(stderr, "%s\n", px.status().ToString().c_str()), 1;
      s = Compare(*px, options.lambdas, &pixel);
    }
    if (!s.ok()) return std::fprintf(stderr, "%s\n", s.ToString().c_str()), 1;
    std::fprintf(stderr, "hs_bench_maxflow: frame %d done\n", f);
  }
  nlohmann::ordered_json out = {{"frames", frames},
                                {"lambdas", options.lambdas.size()},
                                {"rows", nlohmann::ordered_json::array()}};
  out["rows"].push_back(ToJson("superpixels (size 8, 320x240)", superpixel));
  if (pixel.problems > 0) out["rows"].push_back(ToJson("pixels (320x240, frame 1)", pixel));
  std::printf("%s\n", out.dump(2).c_str());
  return superpixel.value_mismatches + pixel.value_mismatches == 0 ? 0 : 3;
}

}  // namespace
}  // namespace hs

int main(int argc, char** argv) { return hs::Main(argc, argv); }
