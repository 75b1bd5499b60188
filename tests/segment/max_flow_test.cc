// Tests of lib/segment/max_flow: BK max-flow against brute-force min-cuts, flow == cut on grid
// graphs, reuse of flow and trees after terminal changes, parametric nesting and agreement
// with fresh solves, breakpoints, input validation and determinism.
// Tolerances: values agree within 1e-9 relative (to max(1, |value|)).
#include "lib/segment/max_flow.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "lib/core/rng.h"

namespace hs {
namespace {

constexpr double kRelTol = 1e-9;

double Tol(double value) { return kRelTol * std::max(1.0, std::abs(value)); }

struct Edge {
  int u, v;
  double cap_uv, cap_vu;
};

struct Instance {
  int n = 0;
  std::vector<double> source, sink;
  std::vector<Edge> edges;
};

Instance RandomInstance(Rng& rng, int n) {
  Instance inst;
  inst.n = n;
  for (int u = 0; u < n; ++u) {
    // Some zeros so that free nodes and ties occur.
    inst.source.push_back(rng.Bernoulli(0.3) ? 0.0 : rng.Uniform(0, 10));
    inst.sink.push_back(rng.Bernoulli(0.3) ? 0.0 : rng.Uniform(0, 10));
  }
  for (int u = 0; u < n; ++u) {
    for (int v = u + 1; v < n; ++v) {
      if (rng.Bernoulli(0.4)) {
        inst.edges.push_back({u, v, rng.Bernoulli(0.2) ? 0.0 : rng.Uniform(0, 8),
                              rng.Bernoulli(0.2) ? 0.0 : rng.Uniform(0, 8)});
      }
    }
  }
  // An occasional parallel edge.
  if (n >= 2 && rng.Bernoulli(0.5)) inst.edges.push_back({0, 1, rng.Uniform(0, 5), 0.0});
  return inst;
}

double CutOf(const Instance& inst, const std::vector<uint8_t>& s) {
  double total = 0;
  for (int u = 0; u < inst.n; ++u) total += s[u] ? inst.sink[u] : inst.source[u];
  for (const Edge& e : inst.edges) {
    if (s[e.u] && !s[e.v]) total += e.cap_uv;
    if (s[e.v] && !s[e.u]) total += e.cap_vu;
  }
  return total;
}

double BruteForceMinCut(const Instance& inst) {
  double best = std::numeric_limits<double>::infinity();
  std::vector<uint8_t> s(inst.n);
  for (uint32_t mask = 0; mask < (1u << inst.n); ++mask) {
    for (int u = 0; u < inst.n; ++u) s[u] = (mask >> u) & 1u;
    best = std::min(best, CutOf(inst, s));
  }
  return best;
}

MaxFlowGraph Build(const Instance& inst) {
  MaxFlowGraph g(inst.n);
  for (const Edge& e : inst.edges) EXPECT_TRUE(g.AddEdge(e.u, e.v, e.cap_uv, e.cap_vu).ok());
  for (int u = 0; u < inst.n; ++u) {
    EXPECT_TRUE(g.SetTerminalCapacities(u, inst.source[u], inst.sink[u]).ok());
  }
  return g;
}

TEST(MaxFlowTest, EqualsBruteForceOnSmallRandomGraphs) {
  Rng rng(12345);
  for (int trial = 0; trial < 400; ++trial) {
    const int n = 1 + static_cast<int>(rng.UniformInt(12));
    const Instance inst = RandomInstance(rng, n);
    MaxFlowGraph g = Build(inst);
    StatusOr<double> flow = g.Solve();
    ASSERT_TRUE(flow.ok()) << flow.status().ToString();
    const double brute = BruteForceMinCut(inst);
    EXPECT_NEAR(*flow, brute, Tol(brute)) << "trial " << trial;
    const std::vector<uint8_t> side = g.SourceSide();
    EXPECT_NEAR(CutOf(inst, side), brute, Tol(brute)) << "trial " << trial;
    StatusOr<double> cap = g.CutCapacity(side);
    ASSERT_TRUE(cap.ok());
    EXPECT_NEAR(*cap, brute, Tol(brute));
  }
}

Instance GridInstance(Rng& rng, int w, int h, bool eight) {
  Instance inst;
  inst.n = w * h;
  for (int i = 0; i < inst.n; ++i) {
    inst.source.push_back(rng.Bernoulli(0.5) ? rng.Uniform(0, 3) : 0.0);
    inst.sink.push_back(rng.Bernoulli(0.5) ? rng.Uniform(0, 3) : 0.0);
  }
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const int u = y * w + x;
      if (x + 1 < w) inst.edges.push_back({u, u + 1, rng.Uniform(0, 2), rng.Uniform(0, 2)});
      if (y + 1 < h) inst.edges.push_back({u, u + w, rng.Uniform(0, 2), rng.Uniform(0, 2)});
      if (eight && x + 1 < w && y + 1 < h) {
        inst.edges.push_back({u, u + w + 1, rng.Uniform(0, 1), rng.Uniform(0, 1)});
      }
      if (eight && x > 0 && y + 1 < h) {
        inst.edges.push_back({u, u + w - 1, rng.Uniform(0, 1), rng.Uniform(0, 1)});
      }
    }
  }
  return inst;
}

TEST(MaxFlowTest, GridFlowEqualsCutOfReturnedPartition) {
  Rng rng(777);
  for (bool eight : {false, true}) {
    const Instance inst = GridInstance(rng, 64, 48, eight);
    MaxFlowGraph g = Build(inst);
    StatusOr<double> flow = g.Solve();
    ASSERT_TRUE(flow.ok());
    const double cut = CutOf(inst, g.SourceSide());
    EXPECT_NEAR(*flow, cut, Tol(cut));
    EXPECT_GT(cut, 0.0);
  }
}

TEST(MaxFlowTest, ResolveAfterArbitraryTerminalChangesEqualsFreshSolve) {
  Rng rng(99);
  for (int trial = 0; trial < 200; ++trial) {
    const bool grid = trial % 10 == 0;
    Instance inst = grid ? GridInstance(rng, 20, 15, trial % 20 == 0)
                         : RandomInstance(rng, 1 + static_cast<int>(rng.UniformInt(12)));
    MaxFlowGraph g = Build(inst);
    ASSERT_TRUE(g.Solve().ok());
    for (int round = 0; round < 4; ++round) {
      // Change some terminal capacities up or down.
      for (int u = 0; u < inst.n; ++u) {
        if (!rng.Bernoulli(0.3)) continue;
        inst.source[u] = rng.Bernoulli(0.3) ? 0.0 : rng.Uniform(0, 10);
        inst.sink[u] = rng.Bernoulli(0.3) ? 0.0 : rng.Uniform(0, 10);
        ASSERT_TRUE(g.SetTerminalCapacities(u, inst.source[u], inst.sink[u]).ok());
      }
      StatusOr<double> reused = g.Solve();
      ASSERT_TRUE(reused.ok());
      MaxFlowGraph fresh = Build(inst);
      StatusOr<double> fresh_flow = fresh.Solve();
      ASSERT_TRUE(fresh_flow.ok());
      EXPECT_NEAR(*reused, *fresh_flow, Tol(*fresh_flow)) << "trial " << trial;
      EXPECT_NEAR(CutOf(inst, g.SourceSide()), *fresh_flow, Tol(*fresh_flow));
      EXPECT_EQ(g.SourceSide(), fresh.SourceSide()) << "trial " << trial;
      if (!grid) {
        const double brute = BruteForceMinCut(inst);
        EXPECT_NEAR(*reused, brute, Tol(brute));
      }
    }
  }
}

// Parametric problem on an instance: source = a + lambda * b_s, sink = a_t + lambda * b_t with
// capacities non-negative for lambda in [0, 1].
ParametricProblem MakeParametric(Rng& rng, const Instance& inst) {
  ParametricProblem p;
  p.num_nodes = inst.n;
  for (int u = 0; u < inst.n; ++u) {
    p.source_a.push_back(inst.source[u]);
    p.source_b.push_back(rng.Bernoulli(0.3) ? 0.0 : rng.Uniform(0, 10));
    // -r * sink with r < 1 keeps sink_a + lambda * sink_b >= 0 for lambda in [0, 1].
    const double slope = rng.Bernoulli(0.3) ? 0.0 : -rng.Uniform() * inst.sink[u];
    p.sink_a.push_back(inst.sink[u]);
    p.sink_b.push_back(slope);
  }
  for (const Edge& e : inst.edges) p.edges.push_back({e.u, e.v, e.cap_uv, e.cap_vu});
  return p;
}

bool Subset(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b) {
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i] && !b[i]) return false;
  }
  return true;
}

Instance AtLambda(const ParametricProblem& p, double lambda) {
  Instance inst;
  inst.n = p.num_nodes;
  for (int u = 0; u < p.num_nodes; ++u) {
    inst.source.push_back(std::max(0.0, p.source_a[u] + lambda * p.source_b[u]));
    inst.sink.push_back(std::max(0.0, p.sink_a[u] + lambda * p.sink_b[u]));
  }
  for (const auto& e : p.edges) inst.edges.push_back({e.u, e.v, e.cap_uv, e.cap_vu});
  return inst;
}

TEST(ParametricTest, NestedAndEqualToFreshSolves) {
  Rng rng(4242);
  std::vector<double> lambdas;
  for (int i = 0; i < 20; ++i) lambdas.push_back(i / 19.0);
  for (int trial = 0; trial < 60; ++trial) {
    const bool grid = trial % 6 == 0;
    const Instance inst = grid ? GridInstance(rng, 30, 20, trial % 12 == 0)
                               : RandomInstance(rng, 1 + static_cast<int>(rng.UniformInt(12)));
    const ParametricProblem p = MakeParametric(rng, inst);
    StatusOr<std::vector<ParametricCut>> cuts = ParametricMinCuts(p, lambdas);
    ASSERT_TRUE(cuts.ok()) << cuts.status().ToString();
    ASSERT_EQ(cuts->size(), lambdas.size());
    for (size_t i = 0; i < cuts->size(); ++i) {
      const ParametricCut& c = (*cuts)[i];
      EXPECT_EQ(c.lambda, lambdas[i]);
      if (i > 0) {
        EXPECT_TRUE(Subset((*cuts)[i - 1].source_side, c.source_side)) << trial;
      }
      const Instance at = AtLambda(p, c.lambda);
      MaxFlowGraph fresh = Build(at);
      StatusOr<double> fresh_flow = fresh.Solve();
      ASSERT_TRUE(fresh_flow.ok());
      EXPECT_NEAR(c.value, *fresh_flow, Tol(*fresh_flow)) << "trial " << trial << " i " << i;
      EXPECT_NEAR(CutOf(at, c.source_side), *fresh_flow, Tol(*fresh_flow));
      // The smallest minimum source side is unique, so the reused and fresh sides agree.
      EXPECT_EQ(c.source_side, fresh.SourceSide()) << "trial " << trial << " i " << i;
    }
  }
}

TEST(ParametricTest, NegativeTerminalCapacitiesShiftCuts) {
  // Node 0 with unary -1 + lambda toward the source: source_a = -1 (negative), sink = 0.
  ParametricProblem p;
  p.num_nodes = 2;
  p.source_a = {-1.0, 5.0};
  p.source_b = {1.0, 0.0};
  p.sink_a = {0.0, 0.0};
  p.sink_b = {0.0, 0.0};
  p.edges = {{0, 1, 0.5, 0.5}};
  const std::vector<double> lambdas = {0.0, 0.4, 0.6, 2.0};
  StatusOr<std::vector<ParametricCut>> cuts = ParametricMinCuts(p, lambdas);
  ASSERT_TRUE(cuts.ok()) << cuts.status().ToString();
  // Node 1 is always source side (cost 5 otherwise). Node 0 in S costs 0; in T it costs
  // (lambda - 1) + 0.5 (its source arc plus the edge 1->0), which is lower while lambda < 0.5.
  const std::vector<double> expected_values = {-0.5, -0.1, 0.0, 0.0};
  const std::vector<uint8_t> expected_node0 = {0, 0, 1, 1};
  for (size_t i = 0; i < lambdas.size(); ++i) {
    EXPECT_NEAR((*cuts)[i].value, expected_values[i], 1e-12) << i;
    EXPECT_EQ((*cuts)[i].source_side[0], expected_node0[i]) << i;
    EXPECT_EQ((*cuts)[i].source_side[1], 1) << i;
  }
}

TEST(ParametricTest, BreakpointsDistinctNestedAndCapped) {
  Rng rng(31337);
  for (int trial = 0; trial < 30; ++trial) {
    const bool grid = trial % 5 == 0;
    const Instance inst = grid ? GridInstance(rng, 16, 12, false)
                               : RandomInstance(rng, 2 + static_cast<int>(rng.UniformInt(11)));
    const ParametricProblem p = MakeParametric(rng, inst);
    const int cap = grid ? 6 : 100;
    StatusOr<std::vector<ParametricCut>> bps = ParametricBreakpoints(p, 0.0, 1.0, cap, 1e-6);
    ASSERT_TRUE(bps.ok()) << bps.status().ToString();
    ASSERT_GE(bps->size(), 1u);
    EXPECT_LE(static_cast<int>(bps->size()), cap);
    EXPECT_EQ((*bps)[0].lambda, 0.0);
    for (size_t i = 0; i < bps->size(); ++i) {
      const ParametricCut& c = (*bps)[i];
      const Instance at = AtLambda(p, c.lambda);
      MaxFlowGraph fresh = Build(at);
      StatusOr<double> fresh_flow = fresh.Solve();
      ASSERT_TRUE(fresh_flow.ok());
      EXPECT_NEAR(c.value, *fresh_flow, Tol(*fresh_flow));
      if (i == 0) continue;
      const ParametricCut& prev = (*bps)[i - 1];
      EXPECT_GT(c.lambda, prev.lambda);
      EXPECT_NE(c.source_side, prev.source_side);
      EXPECT_TRUE(Subset(prev.source_side, c.source_side));
      // The cut just below the reported lambda (by more than the tolerance) is the previous one.
      const double below = c.lambda - 2e-6;
      if (below > prev.lambda) {
        const double probe[] = {below};
        StatusOr<std::vector<ParametricCut>> at_below = ParametricMinCuts(p, probe);
        ASSERT_TRUE(at_below.ok());
        EXPECT_EQ((*at_below)[0].source_side, prev.source_side);
      }
    }
    if (!grid) {
      // Uncapped: the last cut is the one at lambda_hi.
      const double hi[] = {1.0};
      StatusOr<std::vector<ParametricCut>> at_hi = ParametricMinCuts(p, hi);
      ASSERT_TRUE(at_hi.ok());
      EXPECT_EQ(bps->back().source_side, (*at_hi)[0].source_side);
    }
  }
}

bool MentionsField(const Status& s, const std::string& field) {
  return s.IsInvalidArgument() && s.message().find(field) != std::string::npos;
}

TEST(MaxFlowTest, BadInputsAreInvalidArgument) {
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  MaxFlowGraph g(3);
  EXPECT_TRUE(MentionsField(g.AddEdge(-1, 1, 1, 1), "u"));
  EXPECT_TRUE(MentionsField(g.AddEdge(0, 3, 1, 1), "v"));
  EXPECT_TRUE(MentionsField(g.AddEdge(0, 0, 1, 1), "v"));
  EXPECT_TRUE(MentionsField(g.AddEdge(0, 1, -1, 1), "cap_uv"));
  EXPECT_TRUE(MentionsField(g.AddEdge(0, 1, 1, nan), "cap_vu"));
  EXPECT_TRUE(MentionsField(g.AddEdge(0, 1, inf, 1), "cap_uv"));
  EXPECT_TRUE(MentionsField(g.SetTerminalCapacities(5, 1, 1), "u"));
  EXPECT_TRUE(MentionsField(g.SetTerminalCapacities(0, -2, 1), "source_cap"));
  EXPECT_TRUE(MentionsField(g.SetTerminalCapacities(0, 1, inf), "sink_cap"));
  EXPECT_TRUE(MentionsField(g.CutCapacity(std::vector<uint8_t>(2)).status(), "source_side"));
  EXPECT_FALSE(g.InSourceSide(-1));
  EXPECT_FALSE(g.InSourceSide(3));

  MaxFlowGraph bad(-4);
  EXPECT_TRUE(MentionsField(bad.Solve().status(), "num_nodes"));
  EXPECT_TRUE(MentionsField(bad.AddEdge(0, 1, 1, 1), "num_nodes"));

  ParametricProblem p;
  p.num_nodes = 2;
  p.source_a = {1, 1};
  p.source_b = {0, 0};
  p.sink_a = {1, 1};
  p.sink_b = {0, 0};
  p.edges = {{0, 1, 1, 1}};
  ASSERT_TRUE(p.Check().ok());
  const std::vector<double> lambdas = {0.0, 1.0};
  {
    ParametricProblem q = p;
    q.source_b[1] = -1;
    EXPECT_TRUE(MentionsField(ParametricMinCuts(q, lambdas).status(), "source_b"));
  }
  {
    ParametricProblem q = p;
    q.sink_b[0] = 0.5;
    EXPECT_TRUE(MentionsField(ParametricMinCuts(q, lambdas).status(), "sink_b"));
  }
  {
    ParametricProblem q = p;
    q.sink_a.pop_back();
    EXPECT_TRUE(MentionsField(ParametricMinCuts(q, lambdas).status(), "sink_a"));
  }
  {
    ParametricProblem q = p;
    q.source_a[0] = nan;
    EXPECT_TRUE(MentionsField(ParametricMinCuts(q, lambdas).status(), "source_a"));
  }
  {
    ParametricProblem q = p;
    q.edges[0].v = 7;
    EXPECT_TRUE(MentionsField(ParametricMinCuts(q, lambdas).status(), "edges[0]"));
  }
  {
    ParametricProblem q = p;
    q.edges[0].cap_vu = -1;
    EXPECT_TRUE(MentionsField(ParametricMinCuts(q, lambdas).status(), "edges[0]"));
  }
  {
    ParametricProblem q = p;
    q.num_nodes = -1;
    EXPECT_TRUE(MentionsField(q.Check(), "num_nodes"));
  }
  const std::vector<double> not_increasing = {0.0, 1.0, 1.0};
  EXPECT_TRUE(MentionsField(ParametricMinCuts(p, not_increasing).status(), "lambdas[2]"));
  const std::vector<double> not_finite = {0.0, inf};
  EXPECT_TRUE(MentionsField(ParametricMinCuts(p, not_finite).status(), "lambdas[1]"));
  EXPECT_TRUE(MentionsField(ParametricBreakpoints(p, nan, 1, 5, 1e-3).status(), "lambda_lo"));
  EXPECT_TRUE(MentionsField(ParametricBreakpoints(p, 1, 0, 5, 1e-3).status(), "lambda_hi"));
  EXPECT_TRUE(
      MentionsField(ParametricBreakpoints(p, 0, 1, 0, 1e-3).status(), "max_breakpoints"));
  EXPECT_TRUE(MentionsField(ParametricBreakpoints(p, 0, 1, 5, 0).status(), "tolerance"));
}

TEST(MaxFlowTest, EmptyAndTrivialGraphs) {
  MaxFlowGraph empty(0);
  StatusOr<double> f = empty.Solve();
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(*f, 0.0);
  MaxFlowGraph one(1);
  ASSERT_TRUE(one.SetTerminalCapacities(0, 3, 2).ok());
  f = one.Solve();
  ASSERT_TRUE(f.ok());
  EXPECT_NEAR(*f, 2.0, 1e-12);
  EXPECT_TRUE(one.InSourceSide(0));
}

TEST(MaxFlowTest, Deterministic) {
  Rng rng(2024);
  const Instance inst = GridInstance(rng, 40, 30, true);
  Rng prng(5);
  const ParametricProblem p = MakeParametric(prng, inst);
  std::vector<double> lambdas;
  for (int i = 0; i < 10; ++i) lambdas.push_back(0.1 * i);
  MaxFlowGraph g1 = Build(inst);
  MaxFlowGraph g2 = Build(inst);
  StatusOr<double> f1 = g1.Solve();
  StatusOr<double> f2 = g2.Solve();
  ASSERT_TRUE(f1.ok() && f2.ok());
  EXPECT_EQ(*f1, *f2);
  EXPECT_EQ(g1.SourceSide(), g2.SourceSide());
  StatusOr<std::vector<ParametricCut>> c1 = ParametricMinCuts(p, lambdas);
  StatusOr<std::vector<ParametricCut>> c2 = ParametricMinCuts(p, lambdas);
  ASSERT_TRUE(c1.ok() && c2.ok());
  for (size_t i = 0; i < lambdas.size(); ++i) {
    EXPECT_EQ((*c1)[i].value, (*c2)[i].value);
    EXPECT_EQ((*c1)[i].source_side, (*c2)[i].source_side);
  }
}

}  // namespace
}  // namespace hs
