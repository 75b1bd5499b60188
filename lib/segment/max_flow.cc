// Boykov-Kolmogorov max-flow and parametric min-cuts; see max_flow.h.
//
// Representation. Each node u keeps one number for its two terminal arcs,
//   tr_cap(u) = residual(source->u) - residual(u->sink),
// read as a residual source arc of max(tr_cap, 0) and a residual sink arc of max(-tr_cap, 0).
// Pairwise arcs keep their residual capacities rcap. flow_ is a running total F such that the
//
//   INVARIANT  for every cut (S, T):  cap(S) = F + res(S),
//
// where cap(S) is the cut capacity under the capacities as set (the formula in max_flow.h) and
// res(S) = sum_{u in T} max(tr_cap(u), 0) + sum_{u in S} max(-tr_cap(u), 0)
//        + sum_{u in S, v in T} rcap(u->v).
// Because res(S) >= 0, F <= cap(S) for every S; when no residual source-to-sink path exists the
// set S* reachable from the source has res(S*) = 0, so F = cap(S*) is the minimum cut.
//
// Why the invariant holds:
//   * Start: all capacities zero, tr_cap = 0, rcap = cap, F = 0: both sides equal the pairwise
//     part of cap(S).
//   * Augmenting delta along a path s -> ... -> t: F grows by delta; the path leaves S one more
//     time than it enters it, and each crossing changes res(S) by -delta (forward) or +delta
//     (backward), so res(S) drops by exactly delta.
//   * Changing the terminal capacities of u from (cs, ct) to (cs', ct'), any signs: set
//     tr' = tr + (cs' - cs) - (ct' - ct) and
//       F' = F - [ (ct - ct') + max(-tr', 0) - max(-tr, 0) ].
//     Proof: write the node term of res(S) as max(-tr, 0) + [u in T] tr (check both cases of
//     [u in T]). The change of cap(S) caused by u is [u in T](cs' - cs) + [u in S](ct' - ct)
//     = [u in T]((cs' - cs) - (ct' - ct)) + (ct' - ct) = [u in T](tr' - tr) + (ct' - ct).
//     The change of res(S) is max(-tr', 0) - max(-tr, 0) + [u in T](tr' - tr). Subtracting,
//     F must change by (ct' - ct) - max(-tr', 0) + max(-tr, 0), which is the formula. The
//     [u in T] parts cancel, so the update is the same for every cut: no path, arc or other
//     node changes.
//   This is how parametric solving (and any SetTerminalCapacities after Solve) restores a
//   valid state: the previous residual graph stays as it is, only tr_cap and F change. A sink
//   arc whose flow exceeds its new, smaller capacity is not cut back explicitly: its excess
//   shows up as a larger tr_cap (more residual source capacity at u), i.e. the excess is
//   re-expressed as flow that entered u from the source, which the cut-shift identity
//   cap(S; cs + c, ct + c) = cap(S; cs, ct) + c makes exact. The same identity makes negative
//   terminal capacities harmless.
//
// Search trees (the BK invariants). parent_[u] is the arc from u to its parent, kTerminal for
// a child of the terminal, kNoParent for a free node, kOrphan during adoption. At the end of
// Solve(): source-tree nodes have tr_cap >= 0 and a residual path from the source along the
// tree; sink-tree nodes have tr_cap <= 0 and a residual path to the sink; nodes with
// tr_cap > 0 (< 0) are children of the source (sink) terminal; free nodes have tr_cap = 0; and
// no residual arc leaves the source tree for a node outside it (such an arc would be scanned
// while its tail was active). Hence the source tree is exactly the set reachable from the
// source in the residual graph.
//
// Reusing trees after terminal changes (ReuseTrees): for each node u whose tr_cap changed,
//   - tr' > 0: if u is in the sink tree it is freed as a BK orphan is freed (its sink-tree
//     children become orphans and the sink-tree neighbours with a residual arc into u become
//     active, so that the arcs between the two trees are scanned again); then u becomes an
//     active child of the source terminal.
//   - tr' < 0: the mirror image.
//   - tr' = 0: if u was a child of a terminal it becomes an orphan of its tree.
// Orphans are then adopted as in BK (a new parent in the same tree whose path reaches the
// terminal, else freed with their children orphaned and tree neighbours made active). Every
// invariant above is restored for the changed nodes and untouched elsewhere, and the main loop
// then proceeds as in BK, so the result equals that of a fresh solve (the reachable set is
// unique).
//
// Thread-safety: see max_flow.h.
#include "lib/segment/max_flow.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace hs {
namespace {

constexpr int kInfiniteDist = std::numeric_limits<int>::max();

bool FiniteNonNegative(double x) { return std::isfinite(x) && x >= 0; }

}  // namespace

MaxFlowGraph::MaxFlowGraph(int num_nodes) {
  if (num_nodes < 0) {
    construct_status_ =
        Status::InvalidArgument("num_nodes: must be >= 0, got " + std::to_string(num_nodes));
    num_nodes = 0;
  }
  num_nodes_ = num_nodes;
  const size_t n = static_cast<size_t>(num_nodes);
  source_cap_.assign(n, 0.0);
  sink_cap_.assign(n, 0.0);
  tr_cap_.assign(n, 0.0);
  first_arc_.assign(n, -1);
  parent_.assign(n, kNoParent);
  in_sink_tree_.assign(n, 0);
  is_active_.assign(n, 0);
  timestamp_.assign(n, 0);
  dist_.assign(n, 0);
  changed_.assign(n, 0);
}

Status MaxFlowGraph::CheckNode(int u, const char* field) const {
  if (u < 0 || u >= num_nodes_) {
    return Status::InvalidArgument(std::string(field) + ": node " + std::to_string(u) +
                                   " out of range [0, " + std::to_string(num_nodes_) + ")");
  }
  return Status::OK();
}

Status MaxFlowGraph::AddEdge(int u, int v, double cap_uv, double cap_vu) {
  HS_RETURN_IF_ERROR(construct_status_);
  HS_RETURN_IF_ERROR(CheckNode(u, "u"));
  HS_RETURN_IF_ERROR(CheckNode(v, "v"));
  if (u == v) return Status::InvalidArgument("v: self-loop at node " + std::to_string(u));
  if (!FiniteNonNegative(cap_uv)) {
    return Status::InvalidArgument("cap_uv: must be finite and >= 0, got " +
                                   std::to_string(cap_uv));
  }
  if (!FiniteNonNegative(cap_vu)) {
    return Status::InvalidArgument("cap_vu: must be finite and >= 0, got " +
                                   std::to_string(cap_vu));
  }
  if (solved_once_) {
    return Status::FailedPrecondition("AddEdge: edges must be added before the first Solve()");
  }
  const int a = static_cast<int>(arc_head_.size());
  arc_head_.push_back(v);
  arc_next_.push_back(first_arc_[u]);
  arc_rcap_.push_back(cap_uv);
  arc_cap_.push_back(cap_uv);
  first_arc_[u] = a;
  arc_head_.push_back(u);
  arc_next_.push_back(first_arc_[v]);
  arc_rcap_.push_back(cap_vu);
  arc_cap_.push_back(cap_vu);
  first_arc_[v] = a + 1;
  return Status::OK();
}

Status MaxFlowGraph::SetTerminalCapacities(int u, double source_cap, double sink_cap) {
  HS_RETURN_IF_ERROR(construct_status_);
  HS_RETURN_IF_ERROR(CheckNode(u, "u"));
  if (!FiniteNonNegative(source_cap)) {
    return Status::InvalidArgument("source_cap: must be finite and >= 0, got " +
                                   std::to_string(source_cap));
  }
  if (!FiniteNonNegative(sink_cap)) {
    return Status::InvalidArgument("sink_cap: must be finite and >= 0, got " +
                                   std::to_string(sink_cap));
  }
  SetTerminalUnchecked(u, source_cap, sink_cap);
  return Status::OK();
}

void MaxFlowGraph::SetTerminalUnchecked(int u, double source_cap, double sink_cap) {
  const double old_tr = tr_cap_[u];
  const double new_tr = old_tr + (source_cap - source_cap_[u]) - (sink_cap - sink_cap_[u]);
  // F' = F - [(ct - ct') + max(-tr', 0) - max(-tr, 0)]; see the file comment.
  flow_ -= (sink_cap_[u] - sink_cap) + std::max(-new_tr, 0.0) - std::max(-old_tr, 0.0);
  tr_cap_[u] = new_tr;
  source_cap_[u] = source_cap;
  sink_cap_[u] = sink_cap;
  if (solved_once_ && !changed_[u]) {
    changed_[u] = 1;
    changed_list_.push_back(u);
  }
}

bool MaxFlowGraph::InSourceTree(int u) const {
  return parent_[u] != kNoParent && !in_sink_tree_[u];
}
bool MaxFlowGraph::InSinkTree(int u) const { return parent_[u] != kNoParent && in_sink_tree_[u]; }

void MaxFlowGraph::SetActive(int u) {
  if (!is_active_[u]) {
    is_active_[u] = 1;
    active_queue_.push_back(u);
  }
}

int MaxFlowGraph::NextActive() {
  while (!active_queue_.empty()) {
    const int u = active_queue_.front();
    active_queue_.pop_front();
    is_active_[u] = 0;
    if (parent_[u] != kNoParent) return u;
  }
  return -1;
}

void MaxFlowGraph::InitTrees() {
  active_queue_.clear();
  orphans_.clear();
  time_ = 0;
  for (int u = 0; u < num_nodes_; ++u) {
    is_active_[u] = 0;
    timestamp_[u] = 0;
    dist_[u] = 1;
    if (tr_cap_[u] > 0) {
      parent_[u] = kTerminal;
      in_sink_tree_[u] = 0;
      SetActive(u);
    } else if (tr_cap_[u] < 0) {
      parent_[u] = kTerminal;
      in_sink_tree_[u] = 1;
      SetActive(u);
    } else {
      parent_[u] = kNoParent;
    }
  }
}

void MaxFlowGraph::FreeNode(int u) {
  // As in BK: tree neighbours that could grow back into u become active, children of u become
  // orphans, and u leaves its tree.
  const bool sink = in_sink_tree_[u];
  for (int a = first_arc_[u]; a >= 0; a = arc_next_[a]) {
    const int v = arc_head_[a];
    if (parent_[v] == kNoParent || static_cast<bool>(in_sink_tree_[v]) != sink) continue;
    if ((sink ? arc_rcap_[a] : arc_rcap_[a ^ 1]) > 0) SetActive(v);
    if (parent_[v] >= 0 && arc_head_[parent_[v]] == u) {
      parent_[v] = kOrphan;
      orphans_.push_back(v);
    }
  }
  parent_[u] = kNoParent;
}

void MaxFlowGraph::ReuseTrees() {
  ++time_;
  // Pass 1: free nodes that must switch trees; orphan terminal children that lost their arc.
  for (int u : changed_list_) {
    const double tr = tr_cap_[u];
    if (parent_[u] == kNoParent) continue;
    const bool sink = in_sink_tree_[u];
    if ((tr > 0 && sink) || (tr < 0 && !sink)) {
      FreeNode(u);
    } else if (tr == 0 && parent_[u] == kTerminal) {
      parent_[u] = kOrphan;
      orphans_.push_back(u);
    }
  }
  // Pass 2: nodes with terminal residual become active children of that terminal.
  for (int u : changed_list_) {
    const double tr = tr_cap_[u];
    if (tr != 0) {
      parent_[u] = kTerminal;
      in_sink_tree_[u] = tr < 0 ? 1 : 0;
      timestamp_[u] = time_;
      dist_[u] = 1;
      SetActive(u);
    }
    changed_[u] = 0;
  }
  changed_list_.clear();
  AdoptOrphans();
}

void MaxFlowGraph::Augment(int mid) {
  // mid: arc p->q with p in the source tree and q in the sink tree.
  const int p = arc_head_[mid ^ 1];
  const int q = arc_head_[mid];
  double delta = arc_rcap_[mid];
  int i = p;
  while (parent_[i] != kTerminal) {
    const int b = parent_[i];
    delta = std::min(delta, arc_rcap_[b ^ 1]);
    i = arc_head_[b];
  }
  delta = std::min(delta, tr_cap_[i]);
  i = q;
  while (parent_[i] != kTerminal) {
    const int b = parent_[i];
    delta = std::min(delta, arc_rcap_[b]);
    i = arc_head_[b];
  }
  delta = std::min(delta, -tr_cap_[i]);

  arc_rcap_[mid] -= delta;
  arc_rcap_[mid ^ 1] += delta;
  i = p;
  while (parent_[i] != kTerminal) {
    const int b = parent_[i];
    const int next = arc_head_[b];
    arc_rcap_[b] += delta;
    arc_rcap_[b ^ 1] -= delta;
    if (arc_rcap_[b ^ 1] <= 0) {
      arc_rcap_[b ^ 1] = 0;
      parent_[i] = kOrphan;
      orphans_.push_back(i);
    }
    i = next;
  }
  tr_cap_[i] -= delta;
  if (tr_cap_[i] <= 0) {
    tr_cap_[i] = 0;
    parent_[i] = kOrphan;
    orphans_.push_back(i);
  }
  i = q;
  while (parent_[i] != kTerminal) {
    const int b = parent_[i];
    const int next = arc_head_[b];
    arc_rcap_[b ^ 1] += delta;
    arc_rcap_[b] -= delta;
    if (arc_rcap_[b] <= 0) {
      arc_rcap_[b] = 0;
      parent_[i] = kOrphan;
      orphans_.push_back(i);
    }
    i = next;
  }
  tr_cap_[i] += delta;
  if (tr_cap_[i] >= 0) {
    tr_cap_[i] = 0;
    parent_[i] = kOrphan;
    orphans_.push_back(i);
  }
  flow_ += delta;
}

void MaxFlowGraph::ProcessOrphan(int u) {
  const bool sink = in_sink_tree_[u];
  int best_arc = -1;
  int best_dist = kInfiniteDist;
  for (int a = first_arc_[u]; a >= 0; a = arc_next_[a]) {
    // A source-tree parent v needs residual v->u (arc a^1); a sink-tree parent needs u->v (a).
    if ((sink ? arc_rcap_[a] : arc_rcap_[a ^ 1]) <= 0) continue;
    const int v = arc_head_[a];
    if (parent_[v] == kNoParent || static_cast<bool>(in_sink_tree_[v]) != sink) continue;
    // Does v's path reach the terminal?
    int j = v;
    int d = 0;
    while (true) {
      if (timestamp_[j] == time_) {
        d += dist_[j];
        break;
      }
      const int pa = parent_[j];
      ++d;
      if (pa == kTerminal) {
        timestamp_[j] = time_;
        dist_[j] = 1;
        break;
      }
      if (pa == kOrphan) {
        d = kInfiniteDist;
        break;
      }
      j = arc_head_[pa];
    }
    if (d == kInfiniteDist) continue;
    if (d < best_dist) {
      best_arc = a;
      best_dist = d;
    }
    for (j = v; timestamp_[j] != time_; j = arc_head_[parent_[j]]) {
      timestamp_[j] = time_;
      dist_[j] = d--;
    }
  }
  if (best_arc >= 0) {
    parent_[u] = best_arc;
    timestamp_[u] = time_;
    dist_[u] = best_dist + 1;
    return;
  }
  FreeNode(u);
}

void MaxFlowGraph::AdoptOrphans() {
  while (!orphans_.empty()) {
    const int u = orphans_.front();
    orphans_.pop_front();
    if (parent_[u] == kOrphan) ProcessOrphan(u);
  }
}

StatusOr<double> MaxFlowGraph::Solve() {
  HS_RETURN_IF_ERROR(construct_status_);
  if (!solved_once_) {
    InitTrees();
    solved_once_ = true;
    changed_list_.clear();
  } else {
    ReuseTrees();
  }
  while (true) {
    const int u = NextActive();
    if (u < 0) break;
    int meet = -1;
    if (!in_sink_tree_[u]) {
      for (int a = first_arc_[u]; a >= 0; a = arc_next_[a]) {
        if (arc_rcap_[a] <= 0) continue;
        const int v = arc_head_[a];
        if (parent_[v] == kNoParent) {
          parent_[v] = a ^ 1;
          in_sink_tree_[v] = 0;
          timestamp_[v] = timestamp_[u];
          dist_[v] = dist_[u] + 1;
          SetActive(v);
        } else if (in_sink_tree_[v]) {
          meet = a;
          break;
        } else if (timestamp_[v] <= timestamp_[u] && dist_[v] > dist_[u]) {
          parent_[v] = a ^ 1;
          timestamp_[v] = timestamp_[u];
          dist_[v] = dist_[u] + 1;
        }
      }
    } else {
      for (int a = first_arc_[u]; a >= 0; a = arc_next_[a]) {
        if (arc_rcap_[a ^ 1] <= 0) continue;
        const int v = arc_head_[a];
        if (parent_[v] == kNoParent) {
          parent_[v] = a ^ 1;
          in_sink_tree_[v] = 1;
          timestamp_[v] = timestamp_[u];
          dist_[v] = dist_[u] + 1;
          SetActive(v);
        } else if (!in_sink_tree_[v]) {
          meet = a ^ 1;
          break;
        } else if (timestamp_[v] <= timestamp_[u] && dist_[v] > dist_[u]) {
          parent_[v] = a ^ 1;
          timestamp_[v] = timestamp_[u];
          dist_[v] = dist_[u] + 1;
        }
      }
    }
    if (meet >= 0) {
      // u may still have unexplored arcs: keep it first in line.
      if (!is_active_[u]) {
        is_active_[u] = 1;
        active_queue_.push_front(u);
      }
      ++time_;
      Augment(meet);
      AdoptOrphans();
    }
  }
  return flow_;
}

bool MaxFlowGraph::InSourceSide(int u) const {
  if (u < 0 || u >= num_nodes_ || !solved_once_) return false;
  return InSourceTree(u);
}

std::vector<uint8_t> MaxFlowGraph::SourceSide() const {
  std::vector<uint8_t> side(static_cast<size_t>(num_nodes_), 0);
  for (int u = 0; u < num_nodes_; ++u) side[u] = InSourceSide(u) ? 1 : 0;
  return side;
}

StatusOr<double> MaxFlowGraph::CutCapacity(std::span<const uint8_t> source_side) const {
  if (source_side.size() != static_cast<size_t>(num_nodes_)) {
    return Status::InvalidArgument("source_side: size " + std::to_string(source_side.size()) +
                                   " != num_nodes " + std::to_string(num_nodes_));
  }
  double total = 0;
  for (int u = 0; u < num_nodes_; ++u) {
    if (source_side[u]) {
      total += sink_cap_[u];
      for (int a = first_arc_[u]; a >= 0; a = arc_next_[a]) {
        if (!source_side[arc_head_[a]]) total += arc_cap_[a];
      }
    } else {
      total += source_cap_[u];
    }
  }
  return total;
}

// ---------------------------------------------------------------------------------------------
// Parametric min-cuts.

Status ParametricProblem::Check() const {
  if (num_nodes < 0) {
    return Status::InvalidArgument("num_nodes: must be >= 0, got " + std::to_string(num_nodes));
  }
  const size_t n = static_cast<size_t>(num_nodes);
  const auto check_vec = [n](const std::vector<double>& v, const char* name, int sign) -> Status {
    if (v.size() != n) {
      return Status::InvalidArgument(std::string(name) + ": size " + std::to_string(v.size()) +
                                     " != num_nodes " + std::to_string(n));
    }
    for (size_t i = 0; i < n; ++i) {
      if (!std::isfinite(v[i]) || (sign > 0 && v[i] < 0) || (sign < 0 && v[i] > 0)) {
        return Status::InvalidArgument(std::string(name) + "[" + std::to_string(i) +
                                       "]: must be finite" +
                                       (sign > 0 ? " and >= 0" : sign < 0 ? " and <= 0" : "") +
                                       ", got " + std::to_string(v[i]));
      }
    }
    return Status::OK();
  };
  HS_RETURN_IF_ERROR(check_vec(source_a, "source_a", 0));
  HS_RETURN_IF_ERROR(check_vec(source_b, "source_b", +1));
  HS_RETURN_IF_ERROR(check_vec(sink_a, "sink_a", 0));
  HS_RETURN_IF_ERROR(check_vec(sink_b, "sink_b", -1));
  for (size_t i = 0; i < edges.size(); ++i) {
    const Edge& e = edges[i];
    const std::string prefix = "edges[" + std::to_string(i) + "]";
    if (e.u < 0 || e.u >= num_nodes || e.v < 0 || e.v >= num_nodes || e.u == e.v) {
      return Status::InvalidArgument(prefix + ": nodes (" + std::to_string(e.u) + ", " +
                                     std::to_string(e.v) + ") invalid for num_nodes " +
                                     std::to_string(num_nodes));
    }
    if (!FiniteNonNegative(e.cap_uv) || !FiniteNonNegative(e.cap_vu)) {
      return Status::InvalidArgument(prefix + ": capacities must be finite and >= 0");
    }
  }
  return Status::OK();
}

namespace internal {

// Owns one graph for a problem and moves it between lambda values.
class ParametricDriver {
 public:
  explicit ParametricDriver(const ParametricProblem& problem)
      : problem_(problem), graph_(problem.num_nodes) {}

  Status Init() {
    for (const ParametricProblem::Edge& e : problem_.edges) {
      HS_RETURN_IF_ERROR(graph_.AddEdge(e.u, e.v, e.cap_uv, e.cap_vu));
    }
    return Status::OK();
  }

  StatusOr<ParametricCut> SolveAt(double lambda) {
    for (int u = 0; u < problem_.num_nodes; ++u) {
      const double cs = problem_.source_a[u] + lambda * problem_.source_b[u];
      const double ct = problem_.sink_a[u] + lambda * problem_.sink_b[u];
      if (!std::isfinite(cs) || !std::isfinite(ct)) {
        return Status::InvalidArgument("lambda: terminal capacity of node " + std::to_string(u) +
                                       " is not finite at lambda " + std::to_string(lambda));
      }
      if (cs != graph_.source_cap_[u] || ct != graph_.sink_cap_[u]) {
        graph_.SetTerminalUnchecked(u, cs, ct);
      }
    }
    HS_RETURN_IF_ERROR(graph_.Solve().status());
    ParametricCut cut;
    cut.lambda = lambda;
    cut.source_side = graph_.SourceSide();
    HS_ASSIGN_OR_RETURN(cut.value, graph_.CutCapacity(cut.source_side));
    return cut;
  }

 private:
  const ParametricProblem& problem_;
  MaxFlowGraph graph_;
};

}  // namespace internal

StatusOr<std::vector<ParametricCut>> ParametricMinCuts(const ParametricProblem& problem,
                                                       std::span<const double> lambdas) {
  HS_RETURN_IF_ERROR(problem.Check());
  for (size_t i = 0; i < lambdas.size(); ++i) {
    if (!std::isfinite(lambdas[i])) {
      return Status::InvalidArgument("lambdas[" + std::to_string(i) + "]: must be finite");
    }
    if (i > 0 && !(lambdas[i] > lambdas[i - 1])) {
      return Status::InvalidArgument("lambdas[" + std::to_string(i) +
                                     "]: must be strictly increasing");
    }
  }
  internal::ParametricDriver driver(problem);
  HS_RETURN_IF_ERROR(driver.Init());
  std::vector<ParametricCut> cuts;
  cuts.reserve(lambdas.size());
  for (double lambda : lambdas) {
    HS_ASSIGN_OR_RETURN(ParametricCut cut, driver.SolveAt(lambda));
    cuts.push_back(std::move(cut));
  }
  return cuts;
}

StatusOr<std::vector<ParametricCut>> ParametricBreakpoints(const ParametricProblem& problem,
                                                           double lambda_lo, double lambda_hi,
                                                           int max_breakpoints,
                                                           double tolerance) {
  HS_RETURN_IF_ERROR(problem.Check());
  if (!std::isfinite(lambda_lo)) return Status::InvalidArgument("lambda_lo: must be finite");
  if (!std::isfinite(lambda_hi) || lambda_hi < lambda_lo) {
    return Status::InvalidArgument("lambda_hi: must be finite and >= lambda_lo");
  }
  if (max_breakpoints < 1) return Status::InvalidArgument("max_breakpoints: must be >= 1");
  if (!std::isfinite(tolerance) || tolerance <= 0) {
    return Status::InvalidArgument("tolerance: must be finite and > 0");
  }
  // One graph serves every lambda: terminal changes of any direction keep the flow valid (see
  // the file comment), so the bisection order needs no fresh graphs.
  internal::ParametricDriver driver(problem);
  HS_RETURN_IF_ERROR(driver.Init());
  std::vector<ParametricCut> out;
  HS_ASSIGN_OR_RETURN(ParametricCut lo_cut, driver.SolveAt(lambda_lo));
  if (lambda_hi == lambda_lo) {
    out.push_back(std::move(lo_cut));
    return out;
  }
  HS_ASSIGN_OR_RETURN(ParametricCut hi_cut, driver.SolveAt(lambda_hi));
  out.push_back(lo_cut);
  // Depth-first, left interval first: cuts come out in increasing lambda. Each stack entry
  // is an interval (left cut, right cut) whose cuts differ.
  struct Interval {
    ParametricCut left;
    ParametricCut right;
  };
  std::vector<Interval> stack;
  if (lo_cut.source_side != hi_cut.source_side) {
    stack.push_back({std::move(lo_cut), std::move(hi_cut)});
  }
  while (!stack.empty() && static_cast<int>(out.size()) < max_breakpoints) {
    Interval iv = std::move(stack.back());
    stack.pop_back();
    if (iv.right.lambda - iv.left.lambda <= tolerance) {
      out.push_back(std::move(iv.right));
      continue;
    }
    const double mid = iv.left.lambda + 0.5 * (iv.right.lambda - iv.left.lambda);
    HS_ASSIGN_OR_RETURN(ParametricCut mid_cut, driver.SolveAt(mid));
    // Push the right half first so the left half is processed first.
    if (mid_cut.source_side != iv.right.source_side) {
      stack.push_back({mid_cut, std::move(iv.right)});
    }
    if (mid_cut.source_side != iv.left.source_side) {
      stack.push_back({std::move(iv.left), std::move(mid_cut)});
    }
  }
  return out;
}

}  // namespace hs
