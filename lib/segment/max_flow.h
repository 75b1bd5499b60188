// Max-flow / min-cut on sparse graphs (Boykov-Kolmogorov) and parametric min-cuts for
// CPMC-style region proposals.
//
// MaxFlowGraph implements the augmenting-path algorithm of Y. Boykov and V. Kolmogorov, "An
// experimental comparison of min-cut/max-flow algorithms for energy minimization in vision",
// PAMI 2004: two search trees, one grown from the source and one from the sink, are extended
// until they touch, the path found is augmented, and the nodes cut off from their tree
// (orphans) are re-adopted or freed. It is written from the paper; no code of the authors'
// library is used.
//
// Conventions:
//   - Nodes are 0..num_nodes-1. Capacities are doubles, finite and >= 0.
//   - A cut is a partition (S, T) with the source in S. Its capacity is
//       sum_{u in T} source_cap(u) + sum_{u in S} sink_cap(u) + sum_{u in S, v in T} cap(u->v).
//   - After Solve(), InSourceSide(u) is true exactly for the nodes reachable from the source
//     in the residual graph: the smallest source side among all minimum cuts. This choice is
//     unique, so results are deterministic, and it is nested in lambda for parametric problems.
//   - Terminal capacities may be changed after Solve() (SetTerminalCapacities); the next Solve()
//     starts from the previous flow and search trees (see max_flow.cc for the argument).
//   - Bad input returns InvalidArgument naming the field; nothing exits or throws.
//
// Thread-safety: a MaxFlowGraph is a mutable value; use one per thread. The free functions are
// reentrant (each call owns its graphs).
#pragma once

#include <cstdint>
#include <deque>
#include <span>
#include <vector>

#include "lib/core/status.h"

namespace hs {

namespace internal {
class ParametricDriver;
}  // namespace internal

class MaxFlowGraph {
 public:
  // num_nodes < 0 is reported by every later call as InvalidArgument("num_nodes: ...").
  explicit MaxFlowGraph(int num_nodes);

  int num_nodes() const { return num_nodes_; }
  int num_edges() const { return static_cast<int>(arc_head_.size() / 2); }

  // Adds the pair of arcs u->v (capacity cap_uv) and v->u (capacity cap_vu); u != v. Parallel
  // edges are allowed. Edges must be added before the first Solve() (FailedPrecondition after).
  Status AddEdge(int u, int v, double cap_uv, double cap_vu);

  // Sets (replaces) the capacities of source->u and u->sink. May be called before or after
  // Solve(); after Solve() the next Solve() reuses the flow and the search trees.
  Status SetTerminalCapacities(int u, double source_cap, double sink_cap);

  // Computes the maximum flow and returns its value (== the minimum cut capacity).
  StatusOr<double> Solve();

  // After Solve(): whether u is on the source side of the minimum cut (see the file comment).
  // Out-of-range u returns false.
  bool InSourceSide(int u) const;

  // After Solve(): 1 for source-side nodes, 0 for sink-side nodes.
  std::vector<uint8_t> SourceSide() const;

  // The capacity of the cut given by `source_side` (size num_nodes, nonzero = in S), computed
  // from the capacities as set (not from the flow). Wrong size returns InvalidArgument.
  StatusOr<double> CutCapacity(std::span<const uint8_t> source_side) const;

 private:
  friend class internal::ParametricDriver;

  static constexpr int kNoParent = -1;
  static constexpr int kTerminal = -2;
  static constexpr int kOrphan = -3;

  Status CheckNode(int u, const char* field) const;
  // Sets terminal capacities of any sign (used by the parametric solver; a negative capacity
  // is handled exactly through the shift invariance described in max_flow.cc).
  void SetTerminalUnchecked(int u, double source_cap, double sink_cap);
  void InitTrees();
  void SetActive(int u);
  void ReuseTrees();
  bool InSourceTree(int u) const;
  bool InSinkTree(int u) const;
  int NextActive();
  void Augment(int arc_s_to_t);
  void AdoptOrphans();
  void ProcessOrphan(int u);
  void FreeNode(int u);

  int num_nodes_ = 0;
  Status construct_status_;
  bool solved_once_ = false;

  // Per node.
  std::vector<double> source_cap_;  // as set
  std::vector<double> sink_cap_;    // as set
  std::vector<double> tr_cap_;      // residual(source->u) - residual(u->sink)
  std::vector<int> first_arc_;
  std::vector<int> parent_;         // arc index from u to its parent, or kNoParent/kTerminal/kOrphan
  std::vector<uint8_t> in_sink_tree_;
  std::vector<uint8_t> is_active_;
  std::vector<int64_t> timestamp_;
  std::vector<int> dist_;
  std::vector<uint8_t> changed_;    // terminal capacities changed since the last Solve()
  std::vector<int> changed_list_;

  // Per arc; arc a and a^1 are sisters (u->v and v->u).
  std::vector<int> arc_head_;
  std::vector<int> arc_next_;
  std::vector<double> arc_rcap_;  // residual capacity
  std::vector<double> arc_cap_;   // capacity as added

  std::deque<int> active_queue_;  // FIFO of active nodes (may hold stale entries)
  std::deque<int> orphans_;       // FIFO of orphans (may hold stale entries)
  int64_t time_ = 0;
  double flow_ = 0;  // see the invariant in max_flow.cc
};

// A parametric min-cut problem: terminal capacities
//   source_cap(u, lambda) = source_a[u] + lambda * source_b[u],   source_b[u] >= 0,
//   sink_cap(u, lambda)   = sink_a[u]   + lambda * sink_b[u],     sink_b[u]   <= 0,
// and constant pairwise capacities. Terminal capacities may be negative at some lambda: a
// negative value is equivalent to adding the same constant to both terminal capacities of the
// node, which shifts every cut by that constant, and the reported values are the cut
// capacities of the formula in the file comment evaluated with the signed capacities.
struct ParametricProblem {
  struct Edge {
    int u = 0;          // node in [0, num_nodes)
    int v = 0;          // node in [0, num_nodes), != u
    double cap_uv = 0;  // capacity of u->v, finite, >= 0
    double cap_vu = 0;  // capacity of v->u, finite, >= 0
  };
  int num_nodes = 0;               // number of nodes, >= 0
  std::vector<double> source_a;    // size num_nodes, finite
  std::vector<double> source_b;    // size num_nodes, finite, >= 0 (source caps grow with lambda)
  std::vector<double> sink_a;      // size num_nodes, finite
  std::vector<double> sink_b;      // size num_nodes, finite, <= 0 (sink caps shrink with lambda)
  std::vector<Edge> edges;

  Status Check() const;
};

struct ParametricCut {
  double lambda = 0;
  double value = 0;                  // minimum cut capacity at lambda
  std::vector<uint8_t> source_side;  // size num_nodes; 1 = source side (smallest min-cut S)
};

// Solves at each of `lambdas` (strictly increasing, finite), reusing the flow and search trees
// of one graph between consecutive values. Source sides are nested: result[i].source_side is a
// subset of result[j].source_side for i < j.
StatusOr<std::vector<ParametricCut>> ParametricMinCuts(const ParametricProblem& problem,
                                                       std::span<const double> lambdas);

// The distinct minimum cuts for lambda in [lambda_lo, lambda_hi], in increasing lambda, found
// by bisection: an interval whose end cuts differ is split until it is shorter than
// `tolerance`, and the cut at its right end is reported with that lambda (so each reported
// lambda is within `tolerance` above the true breakpoint). The first element is the cut at
// lambda_lo. At most `max_breakpoints` cuts are returned (the ones with the smallest lambdas).
// lambda_lo <= lambda_hi finite, max_breakpoints >= 1, tolerance > 0 finite. One graph is
// reused for all evaluations (terminal changes in either direction keep the flow valid), so a
// search costs about log2((hi - lo) / tolerance) warm-started solves per reported cut.
StatusOr<std::vector<ParametricCut>> ParametricBreakpoints(const ParametricProblem& problem,
                                                           double lambda_lo, double lambda_hi,
                                                           int max_breakpoints, double tolerance);

}  // namespace hs
