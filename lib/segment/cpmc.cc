// CPMC-RGBD segments. See cpmc.h.
#include "lib/segment/cpmc.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <unordered_map>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "lib/core/stopwatch.h"
#include "lib/segment/cpmc_unary.h"
#include "lib/segment/max_flow.h"
#include "lib/segment/superpixels.h"

namespace hs {
namespace {

using Clock = SteadyClock;

using cpmc_detail::BoundaryPairWeights;
using cpmc_detail::Centre;
using cpmc_detail::Distance;
using cpmc_detail::FeaturesOf;
using cpmc_detail::KMeansModel;
using cpmc_detail::NearestCentreDistance;
using cpmc_detail::OnBorder;
using cpmc_detail::PixelFeatures;

Status CheckImage(const cv::Mat& m, int type, const cv::Size& size, const char* field) {
  if (m.empty()) return Status::InvalidArgument(fmt::format("{}: empty image", field));
  if (m.type() != type)
    return Status::InvalidArgument(fmt::format("{}: wrong pixel type {}", field, m.type()));
  if (m.size() != size)
    return Status::InvalidArgument(fmt::format("{}: size {}x{} differs from the rgb's {}x{}",
                                               field, m.cols, m.rows, size.width, size.height));
  return Status::OK();
}

}  // namespace

StatusOr<CpmcBorder> ParseCpmcBorder(const std::string& name) {
  for (CpmcBorder b : {CpmcBorder::kAll, CpmcBorder::kNoBottom, CpmcBorder::kNoTop,
                       CpmcBorder::kNoLeft, CpmcBorder::kNoRight})
    if (name == CpmcBorderName(b)) return b;
  return Status::InvalidArgument(fmt::format(
      "borders: unknown background variant \"{}\" (all, no_bottom, no_top, no_left, no_right)",
      name));
}

const char* CpmcBorderName(CpmcBorder border) {
  switch (border) {
    case CpmcBorder::kAll: return "all";
    case CpmcBorder::kNoBottom: return "no_bottom";
    case CpmcBorder::kNoTop: return "no_top";
    case CpmcBorder::kNoLeft: return "no_left";
    case CpmcBorder::kNoRight: return "no_right";
  }
  return "?";
}

std::vector<double> CpmcOptions::DefaultCpmcLambdas() {
  std::vector<double> l(14);
  for (int i = 0; i < 14; ++i) l[i] = -3.0 + 8.0 * (i / 13.0) * (i / 13.0);
  return l;
}

Status CpmcOptions::Check() const {
  auto bad = [](const char* field, const std::string& what) {
    return Status::InvalidArgument(fmt::format("{}: {}", field, what));
  };
  if (grid < 1) return bad("grid", fmt::format("{} is below 1", grid));
  if (seed_size < 1) return bad("seed_size", fmt::format("{} is below 1", seed_size));
  if (borders.empty()) return bad("borders", "no background variant");
  if (border_width < 1) return bad("border_width", fmt::format("{} is below 1", border_width));
  if (!(alpha >= 0 && alpha <= 1)) return bad("alpha", fmt::format("{} is outside [0, 1]", alpha));
  if (!(gamma > 0) || !std::isfinite(gamma)) return bad("gamma", fmt::format("{} is not > 0", gamma));
  if (kmeans_k < 1) return bad("kmeans_k", fmt::format("{} is below 1", kmeans_k));
  if (kmeans_iterations < 1)
    return bad("kmeans_iterations", fmt::format("{} is below 1", kmeans_iterations));
  if (kmeans_max_points < 1)
    return bad("kmeans_max_points", fmt::format("{} is below 1", kmeans_max_points));
  if (!(sigma_sq > 0) || !std::isfinite(sigma_sq))
    return bad("sigma_sq", fmt::format("{} is not > 0", sigma_sq));
  if (!(pairwise_weight >= 0) || !std::isfinite(pairwise_weight))
    return bad("pairwise_weight", fmt::format("{} is not >= 0", pairwise_weight));
  if (lambdas.empty() && uniform_lambdas.empty())
    return bad("lambdas", "empty schedule (and no uniform_lambdas)");
  for (const auto* list : {&lambdas, &uniform_lambdas}) {
    const char* name = list == &lambdas ? "lambdas" : "uniform_lambdas";
    for (size_t i = 0; i < list->size(); ++i) {
      const double l = (*list)[i];
      if (!std::isfinite(l)) return bad(name, fmt::format("[{}] is not finite", i));
      if (list == &uniform_lambdas && !(l > 0)) return bad(name, fmt::format("[{}] is not > 0", i));
      if (i > 0 && !(l > (*list)[i - 1]))
        return bad(name, fmt::format("[{}] = {} is not above [{}]", i, l, i - 1));
    }
  }
  for (size_t i = 0; i < subframe_scales.size(); ++i) {
    const double v = subframe_scales[i];
    if (!(v > 0 && v <= 1)) return bad("subframe_scales", fmt::format("[{}] = {} is outside (0, 1]", i, v));
    if (i > 0 && !(v > subframe_scales[i - 1]))
      return bad("subframe_scales", fmt::format("[{}] = {} is not above [{}]", i, v, i - 1));
  }
  if (subframe_grid < 1) return bad("subframe_grid", fmt::format("{} is below 1", subframe_grid));
  if (!subframe_scales.empty() && lambdas.empty())
    return bad("subframe_scales", "subframes need the colour-depth lambda schedule");
  if (min_area < 1) return bad("min_area", fmt::format("{} is below 1", min_area));
  if (!(max_area_fraction > 0 && max_area_fraction <= 1))
    return bad("max_area_fraction", fmt::format("{} is outside (0, 1]", max_area_fraction));
  return Status::OK();
}

StatusOr<std::vector<CpmcSegment>> ComputeCpmcSegments(const CpmcInput& input,
                                                       const CpmcOptions& options,
                                                       CpmcTimings* timings) {
  HS_RETURN_IF_ERROR(options.Check());
  if (input.rgb.empty() || input.rgb.type() != CV_8UC3)
    return Status::InvalidArgument("rgb: expected a non-empty CV_8UC3 image");
  const cv::Size size = input.rgb.size();
  HS_RETURN_IF_ERROR(CheckImage(input.depth, CV_32FC1, size, "depth"));
  HS_RETURN_IF_ERROR(CheckImage(input.boundary, CV_32FC1, size, "boundary"));
  const int width = size.width, height = size.height;
  const int num_pixels = width * height;

  cv::Mat nodes = input.nodes;
  int num_nodes = input.num_nodes;
  if (nodes.empty()) {
    nodes.create(size, CV_32SC1);
    for (int i = 0; i < num_pixels; ++i) nodes.ptr<int>()[i] = i;
    num_nodes = num_pixels;
  } else {
    HS_RETURN_IF_ERROR(CheckImage(nodes, CV_32SC1, size, "nodes"));
    if (num_nodes < 1) return Status::InvalidArgument("num_nodes: must be >= 1");
    for (int i = 0; i < num_pixels; ++i) {
      const int v = nodes.ptr<int>()[i];
      if (v < 0 || v >= num_nodes)
        return Status::InvalidArgument(
            fmt::format("nodes: pixel {} has node {} outside [0, {})", i, v, num_nodes));
    }
  }
  if (!nodes.isContinuous()) nodes = nodes.clone();
  const int* node_of = nodes.ptr<int>();
  CpmcTimings local;
  CpmcTimings& t = timings ? *timings : local;

  // The graph: node areas, pixels per node and contracted pairwise capacities.
  auto t0 = Clock::now();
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
                                                  BoundaryPairWeights(input.boundary, options)));
  }
  t.graph_ms += MsSince(t0);

  // The models: the border's per variant, the seed's per seed.
  t0 = Clock::now();
  const PixelFeatures features = FeaturesOf(input.rgb, input.depth);
  const float alpha = static_cast<float>(options.alpha);
  const int num_borders = static_cast<int>(options.borders.size());
  std::vector<std::vector<double>> border_sum(num_borders);  // sum of d_b per node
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
  std::vector<double> centre_x(num_nodes, 0), centre_y(num_nodes, 0);
  if (!options.subframe_scales.empty())
    for (int v = 0; v < num_nodes; ++v) {
      for (int k = node_start[v]; k < node_start[v + 1]; ++k)
        centre_x[v] += node_pixels[k] % width, centre_y[v] += node_pixels[k] / width;
      if (area[v] > 0) centre_x[v] /= area[v], centre_y[v] /= area[v];
    }
  struct Seed {
    std::vector<int> nodes;
    std::vector<double> sum;  // sum of d_f per node
    int cx = 0, cy = 0;       // centre pixel
  };
  // A subframe's unaries take each node at its mean colour and depth: its area times the mean's
  // distance to the nearest centre (a frame problem sums the pixels' own distances). A
  // subframe is solved on few nodes, so this is where its models' time would go.
  PixelFeatures node_means;
  if (!options.subframe_scales.empty()) {
    node_means.width = num_nodes;
    node_means.height = 1;
    node_means.lab.assign(3 * static_cast<size_t>(num_nodes), 0.0f);
    node_means.depth.assign(num_nodes, 0.0f);
    for (int v = 0; v < num_nodes; ++v) {
      double lab[3] = {0, 0, 0}, depth = 0;
      int with_depth = 0;
      for (int k = node_start[v]; k < node_start[v + 1]; ++k) {
        const int p = node_pixels[k];
        for (int c = 0; c < 3; ++c) lab[c] += features.lab[3 * static_cast<size_t>(p) + c];
        if (features.depth[p] > 0) depth += features.depth[p], ++with_depth;
      }
      const double n = std::max<int64_t>(1, area[v]);
      for (int c = 0; c < 3; ++c) node_means.lab[3 * static_cast<size_t>(v) + c] = static_cast<float>(lab[c] / n);
      node_means.depth[v] = with_depth ? static_cast<float>(depth / with_depth) : 0.0f;
    }
  }
  auto node_distance = [&](int v, const std::vector<Centre>& model) {
    if (model.empty()) return 0.0;
    float best = std::numeric_limits<float>::max();
    for (const Centre& c : model) best = std::min(best, Distance(node_means, v, c, alpha));
    return static_cast<double>(best) * area[v];
  };
  // `within`: only the nodes whose centre lies in this rectangle get their sum (the others 0),
  // from their means (node_distance).
  auto make_seed = [&](int i, int j, int g,
                       std::optional<cv::Rect> within = std::nullopt) -> StatusOr<Seed> {
    Seed s;
    s.cx = static_cast<int>(std::lround((i + 1.0) * width / (g + 1.0)));
    s.cy = static_cast<int>(std::lround((j + 1.0) * height / (g + 1.0)));
    const int x0 = std::clamp(s.cx - options.seed_size / 2, 0, width - 1);
    const int y0 = std::clamp(s.cy - options.seed_size / 2, 0, height - 1);
    for (int y = y0; y < std::min(height, y0 + options.seed_size); ++y)
      for (int x = x0; x < std::min(width, x0 + options.seed_size); ++x)
        s.nodes.push_back(node_of[y * width + x]);
    std::sort(s.nodes.begin(), s.nodes.end());
    s.nodes.erase(std::unique(s.nodes.begin(), s.nodes.end()), s.nodes.end());
    std::vector<int> region;
    for (int v : s.nodes)
      region.insert(region.end(), node_pixels.begin() + node_start[v],
                    node_pixels.begin() + node_start[v + 1]);
    const std::vector<Centre> model = KMeansModel(features, region, options);
    if (!within) {
      const cv::Mat d = NearestCentreDistance(features, model, alpha);
      HS_ASSIGN_OR_RETURN(s.sum, SumPerLabel(nodes, num_nodes, d));
      return s;
    }
    s.sum.assign(num_nodes, 0.0);
    for (int v = 0; v < num_nodes; ++v) {
      if (!within->contains(cv::Point(static_cast<int>(centre_x[v]), static_cast<int>(centre_y[v]))))
        continue;
      s.sum[v] = node_distance(v, model);
    }
    return s;
  };
  // The subframe rectangle of scale `scale` around a seed centre, clipped to the image.
  auto subframe_rect = [&](int cx, int cy, double scale) {
    const int rw = std::max(1, static_cast<int>(std::lround(scale * width)));
    const int rh = std::max(1, static_cast<int>(std::lround(scale * height)));
    return cv::Rect(cx - rw / 2, cy - rh / 2, rw, rh) & cv::Rect(0, 0, width, height);
  };
  const int num_seeds = options.grid * options.grid;
  std::vector<Seed> seeds;
  for (int j = 0; j < options.grid; ++j)
    for (int i = 0; i < options.grid; ++i) {
      HS_ASSIGN_OR_RETURN(Seed seed, make_seed(i, j, options.grid));
      seeds.push_back(std::move(seed));
    }
  const int num_sub_seeds = options.subframe_scales.empty() ? 0 : options.subframe_grid * options.subframe_grid;
  std::vector<Seed> sub_seeds;
  if (num_sub_seeds > 0)
    for (int j = 0; j < options.subframe_grid; ++j)
      for (int i = 0; i < options.subframe_grid; ++i) {
        const int g = options.subframe_grid;
        const cv::Rect largest = subframe_rect(
            static_cast<int>(std::lround((i + 1.0) * width / (g + 1.0))),
            static_cast<int>(std::lround((j + 1.0) * height / (g + 1.0))),
            options.subframe_scales.back());
        HS_ASSIGN_OR_RETURN(Seed seed, make_seed(i, j, g, largest));
        sub_seeds.push_back(std::move(seed));
      }
  t.models_ms += MsSince(t0);

  // The problems.
  ParametricProblem problem;
  problem.num_nodes = num_nodes;
  problem.edges.reserve(edges.size());
  double edge_total = 0;
  for (const SuperpixelEdge& e : edges) {
    problem.edges.push_back({e.a, e.b, e.weight, e.weight});
    edge_total += 2 * e.weight;
  }
  double lambda_max_abs = 0;
  for (const auto* list : {&options.lambdas, &options.uniform_lambdas})
    if (!list->empty())
      lambda_max_abs = std::max({lambda_max_abs, std::abs(list->front()), std::abs(list->back())});
  // Node adjacency, for the connected part of a figure that holds its seed.
  std::vector<int> adjacency_start(num_nodes + 1, 0), adjacency;
  {
    for (const SuperpixelEdge& e : edges) ++adjacency_start[e.a + 1], ++adjacency_start[e.b + 1];
    for (int v = 0; v < num_nodes; ++v) adjacency_start[v + 1] += adjacency_start[v];
    adjacency.resize(adjacency_start[num_nodes]);
    std::vector<int> fill(adjacency_start.begin(), adjacency_start.end() - 1);
    for (const SuperpixelEdge& e : edges) adjacency[fill[e.a]++] = e.b, adjacency[fill[e.b]++] = e.a;
  }
  std::vector<uint8_t> component(num_nodes);
  std::vector<uint8_t> figure(num_nodes);
  std::vector<int> stack;
  std::vector<CpmcSegment> segments;
  std::unordered_map<uint64_t, std::vector<int>> seen;  // hash of node set -> segment indices
  const int64_t max_area =
      static_cast<int64_t>(std::floor(options.max_area_fraction * num_pixels));
  // Every new distinct cut of a problem becomes a segment: `cuts` over the problem's nodes,
  // `global` mapping them to the graph's (empty = the identity).
  auto collect = [&](const std::vector<ParametricCut>& cuts, const std::vector<int>& global,
                     const Seed& seed, CpmcSegment proto) {
    const std::vector<uint8_t>* previous = nullptr;
    for (const ParametricCut& cut : cuts) {
      if (previous && *previous == cut.source_side) continue;
      previous = &cut.source_side;
      ++t.cuts;
      if (global.empty()) {
        std::copy(cut.source_side.begin(), cut.source_side.end(), figure.begin());
      } else {
        std::fill(figure.begin(), figure.end(), 0);
        for (size_t i = 0; i < global.size(); ++i) figure[global[i]] = cut.source_side[i];
      }
      // The connected part of the figure that holds the seed.
      std::fill(component.begin(), component.end(), 0);
      stack.assign(seed.nodes.begin(), seed.nodes.end());
      for (int v : seed.nodes) component[v] = 1;
      while (!stack.empty()) {
        const int v = stack.back();
        stack.pop_back();
        for (int i = adjacency_start[v]; i < adjacency_start[v + 1]; ++i) {
          const int u = adjacency[i];
          if (figure[u] && !component[u]) component[u] = 1, stack.push_back(u);
        }
      }
      CpmcSegment s = proto;
      uint64_t h = 1469598103934665603ull;
      for (int v = 0; v < num_nodes; ++v)
        if (component[v]) {
          s.nodes.push_back(v);
          s.area += area[v];
          h = (h ^ static_cast<uint64_t>(v)) * 1099511628211ull;
        }
      if (s.area < options.min_area || s.area > max_area) continue;
      std::vector<int>& bucket = seen[h];
      bool duplicate = false;
      for (int other : bucket) duplicate = duplicate || segments[other].nodes == s.nodes;
      if (duplicate) continue;
      s.lambda = cut.lambda;
      s.energy = cut.value;
      for (const SuperpixelEdge& e : edges)
        if (component[e.a] != component[e.b]) s.cut += e.weight;
      bucket.push_back(static_cast<int>(segments.size()));
      segments.push_back(std::move(s));
    }
  };
  for (int si = 0; si < num_seeds; ++si) {
    const Seed& seed = seeds[si];
    for (int problem_index = 0; problem_index < 2 * num_borders; ++problem_index) {
      const int bi = problem_index % num_borders;
      const bool uniform = problem_index >= num_borders;
      const std::vector<double>& lambdas = uniform ? options.uniform_lambdas : options.lambdas;
      if (lambdas.empty()) continue;
      bool clash = false;
      for (int v : seed.nodes) clash = clash || is_background[bi][v];
      if (clash) continue;
      t0 = Clock::now();
      problem.source_a.assign(num_nodes, 0.0);
      problem.source_b.assign(num_nodes, 0.0);
      problem.sink_a.assign(num_nodes, 0.0);
      problem.sink_b.assign(num_nodes, 0.0);
      double total = edge_total + 1;
      for (int v = 0; v < num_nodes; ++v) {
        problem.source_a[v] = uniform ? 0.0 : options.gamma * (border_sum[bi][v] - seed.sum[v]);
        problem.source_b[v] = static_cast<double>(area[v]);
        total += std::abs(problem.source_a[v]) + lambda_max_abs * area[v];
      }
      // "Infinite" = more than every finite capacity together: no minimum cut pays it.
      for (int v = 0; v < num_nodes; ++v)
        if (is_background[bi][v]) problem.sink_a[v] = total;
      for (int v : seed.nodes) {
        problem.source_a[v] = total;
        problem.source_b[v] = 0;
      }
      HS_ASSIGN_OR_RETURN(std::vector<ParametricCut> cuts,
                          ParametricMinCuts(problem, lambdas));
      ++t.problems;
      t.max_flow_ms += MsSince(t0);

      t0 = Clock::now();
      CpmcSegment proto;
      proto.seed = si;
      proto.border = options.borders[bi];
      proto.uniform = uniform;
      collect(cuts, {}, seed, std::move(proto));
      t.collect_ms += MsSince(t0);
    }
  }

  // The subframes.
  std::vector<int> local_of(num_nodes, -1);
  for (int si = 0; si < num_sub_seeds; ++si) {
    const Seed& seed = sub_seeds[si];
    for (int fi = 0; fi < static_cast<int>(options.subframe_scales.size()); ++fi) {
      t0 = Clock::now();
      const cv::Rect rect = subframe_rect(seed.cx, seed.cy, options.subframe_scales[fi]);
      const int band = options.border_width;
      const double inner_x0 = rect.x + band, inner_y0 = rect.y + band;
      const double inner_x1 = rect.x + rect.width - band, inner_y1 = rect.y + rect.height - band;
      std::vector<int> global;
      for (int v = 0; v < num_nodes; ++v) {
        local_of[v] = -1;
        if (centre_x[v] >= inner_x0 && centre_x[v] < inner_x1 && centre_y[v] >= inner_y0 &&
            centre_y[v] < inner_y1) {
          local_of[v] = static_cast<int>(global.size());
          global.push_back(v);
        }
      }
      bool seeded = !seed.nodes.empty();
      for (int v : seed.nodes) seeded = seeded && local_of[v] >= 0;
      if (!seeded || global.size() == seed.nodes.size()) {
        t.models_ms += MsSince(t0);
        continue;
      }
      // The background model: the rectangle's band.
      std::vector<int> band_pixels;
      const int outer = 2 * band;
      for (int y = rect.y; y < rect.y + rect.height; ++y)
        for (int x = rect.x; x < rect.x + rect.width; ++x)
          if (x < rect.x + outer || y < rect.y + outer || x >= rect.x + rect.width - outer ||
              y >= rect.y + rect.height - outer)
            band_pixels.push_back(y * width + x);
      // The band's model from at most 400 of its pixels (a subframe's band is small).
      CpmcOptions band_options = options;
      band_options.kmeans_max_points = std::min(options.kmeans_max_points, 400);
      const std::vector<Centre> model = KMeansModel(features, band_pixels, band_options);
      const int n = static_cast<int>(global.size());
      ParametricProblem local;
      local.num_nodes = n;
      local.source_a.assign(n, 0.0);
      local.source_b.assign(n, 0.0);
      local.sink_a.assign(n, 0.0);
      local.sink_b.assign(n, 0.0);
      for (int i = 0; i < n; ++i) {
        const int v = global[i];
        local.source_a[i] = options.gamma * (node_distance(v, model) - seed.sum[v]);
        local.source_b[i] = static_cast<double>(area[v]);
      }
      t.models_ms += MsSince(t0);
      t0 = Clock::now();
      double total = 1;
      for (const SuperpixelEdge& e : edges) {
        const int a = local_of[e.a], b = local_of[e.b];
        if (a >= 0 && b >= 0) {
          local.edges.push_back({a, b, e.weight, e.weight});
          total += 2 * e.weight;
        } else if (a >= 0) {
          local.sink_a[a] += e.weight;  // the outside is background: a figure node pays the edge
          total += e.weight;
        } else if (b >= 0) {
          local.sink_a[b] += e.weight;
          total += e.weight;
        }
      }
      for (int i = 0; i < n; ++i) total += std::abs(local.source_a[i]) + lambda_max_abs * local.source_b[i];
      for (int v : seed.nodes) {
        local.source_a[local_of[v]] = total;
        local.source_b[local_of[v]] = 0;
      }
      HS_ASSIGN_OR_RETURN(std::vector<ParametricCut> cuts, ParametricMinCuts(local, options.lambdas));
      ++t.problems;
      t.max_flow_ms += MsSince(t0);
      t0 = Clock::now();
      CpmcSegment proto;
      proto.seed = si;
      proto.subframe = fi;
      collect(cuts, global, seed, std::move(proto));
      t.collect_ms += MsSince(t0);
    }
  }
  return segments;
}

}  // namespace hs
