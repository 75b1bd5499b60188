// Certified MAP inference for the holistic CRF of one scene: argmax over (s, y) of
// ScoreOf(potentials, labeling), with an upper bound that certifies the answer.
//
// Engine: the LP relaxation over the local polytope, solved in its dual by MPLP-style block
// coordinate descent (the "star" update at every node: all factors at a node end with the same
// max-marginal, (theta_i + sum of incoming max-marginals) / deg(i)). Any messages give an upper
// bound on the maximum score,
//   D = sum_v max_{x_v} [theta_v + sum_a d_{a->v}] + sum_a max_{x_a} [theta_a - sum_{v in a} d_{a->v}],
// which is always evaluated in double from the double tables. Primal labellings are decoded from
// the node max-marginals and improved by ICM on the exact score; the best is kept. When
// bound - score <= gap_tolerance * max(1, |score|) the labelling is an exact MAP (certified).
// When the relaxation is not tight, a best-first branch and bound splits the label space (the
// scene label first, so the star factors become unaries; then the object whose max-marginal is
// least decisive, into {its best label} and {the rest}), warm-starting every branch from its
// parent's messages and pruning branches whose bound cannot beat the best score.
//
// Conventions: the potentials are shaped as ScenePotentials documents and finite. Messages are
// passed in float for speed (AVX2 when the CPU has it, else SSE2; results are identical), then in
// double for the last few sweeps once the float dual is about to certify, since float noise alone
// exceeds gap_tolerance at K ~ 15. Bounds, scores and the returned max-marginals are double. The
// sweep order is y_0 .. y_{K-1}, then s (the design note sweeps s first; objects first makes a
// scene without pairs, a tree, exact after one sweep).
//
// Thread-safety: pure functions, deterministic (no randomness, no threads), safe to call
// concurrently.
#pragma once

#include <Eigen/Core>

#include "lib/crf/scene_graph.h"

namespace hs::crf {

struct MapOptions {
  int max_sweeps = 200;          // block-coordinate sweeps of the dual (per branch node)
  double gap_tolerance = 1e-6;   // certified when bound - score <= gap_tolerance * max(1, |score|)
  int decode_every = 2;          // sweeps between primal decodes (the first sweep always decodes)
  int local_search_passes = 3;   // ICM passes on the exact score after each decode
  bool branch = true;            // exact branch when the relaxation is not tight
  int max_branch_nodes = 256;    // cap on branch nodes; beyond it, return best found, certified=false
  double plateau_tolerance = 1e-7;  // stop sweeping a node when the dual drops less than this
                                    // (relative) over plateau_sweeps sweeps
  int plateau_sweeps = 5;
  double stall_fraction = 0.01;  // ... or less than this fraction of the remaining gap (then branch)
};

struct MapResult {
  Labeling labeling;
  double score = 0;          // ScoreOf(potentials, labeling), double
  double bound = 0;          // an upper bound on max score (dual; after branching the max over open branches)
  bool certified = false;    // bound - score <= tolerance: labeling is an exact MAP
  int sweeps = 0;            // total sweeps, all branches
  int branch_nodes = 0;      // 0 when the root relaxation certified
  double root_bound = 0;     // the dual bound at the end of the root solve (before branching)
  bool root_certified = false;  // the root relaxation alone certified the labelling
  // The dual's reparameterised node max-marginals at the end of the root solve:
  // object_max_marginals(l, i) = theta_i(l) + sum over factors at i of their max-marginal message;
  // scene_max_marginals(s) likewise. Used as detection confidences.
  Eigen::MatrixXd object_max_marginals;  // L x K
  Eigen::VectorXd scene_max_marginals;   // S
};

MapResult SolveMap(const ScenePotentials& potentials, const MapOptions& options = {});

// Exhaustive MAP (S * L^K labelings), for tests and tiny scenes. Ties: the first in
// ForEachLabeling-like order (scene fastest, then y_0, y_1, ...). bound = score, certified, and
// the max-marginals are the exact ones (max of the score over labellings with that label).
MapResult BruteForceMap(const ScenePotentials& potentials);

}  // namespace hs::crf
