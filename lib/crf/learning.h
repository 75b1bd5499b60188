// Learning the CRF's weights by the primal-dual structured prediction of Hazan & Urtasun (NIPS
// 2010): block-coordinate descent on their approximated primal, jointly convex in the weights w
// and the messages lambda, with the weight block solved by Ceres' L-BFGS.
//
// Objective (every scene n a SceneGraph, its loss added to its node potentials; lse_eps[f] :=
// eps * ln sum_x exp(f(x) / eps); counting numbers c_r = 1 for every region, which makes it convex):
//   F(w, lambda) = (1/N) sum_n F_n(w, lambda_n) - w . d + (c / 2) |w|^2,
//   F_n = lse_eps[theta_s + S_n - sum_i lambda_{s->(s,i)}] + sum_i lse_eps[theta_i + L_n,i - sum_{a∋i} lambda_{i->a}]
//       + sum_{factors a} lse_eps[theta_a + sum_{v in a} lambda_{v->a}],
// theta_r = w^T (features of region r), d = (1/N) sum_n FeaturesOf(graph_n, truth_n). Factors are
// the star factors (s, y_i) of every object when graph.has_star() and the pair factors. For fixed w
// the minimum over lambda is the relaxed loss-augmented log-partition function (a convex free
// energy on the local polytope), which upper-bounds the exact lse_eps over labellings of
// score + loss: c_r = 1 over-counts entropy. eps = 1 with zero loss is a (relaxed) CRF log-loss,
// eps -> 0 the structured hinge with margin rescaling.
//
// One outer iteration ("Scheme A"): `sweeps` passes over every scene of exact block minimisation
// of F over one node's outgoing messages at fixed w (scene node, then objects 0..K-1):
//   mu_{a->v}(x_v) = lse_eps over x_a \ x_v of [theta_a + lambda_{u->a}(x_u)]   (u the other end)
//   lambda_{v->a} = (theta_v + loss_v + sum_{b∋v} mu_{b->v}) / (1 + deg v) - mu_{a->v},
// each message then shifted so that its maximum is 0 (F does not change); then the weight block:
// F(., lambda) for frozen lambda minimised by ceres::GradientProblemSolver (LBFGS, Wolfe line
// search), keeping the old w if Ceres does not improve on it. Every step is a descent step, so
// the objective of the curve never increases.
//
// Duality gap (IterationRecord::duality_gap): F(w, lambda) - D~(b), b a locally consistent
// stand-in for the beliefs that lambda implies. Node beliefs are the implied ones, b_v ∝
// exp((theta_v + loss_v - sum_a lambda_{v->a}) / eps). Each factor's implied Gibbs belief
// B ∝ exp((theta_a + sum_v lambda_{v->a}) / eps) is brought toward its node beliefs p, q by two
// Sinkhorn steps (B' = diag(x) B diag(y), still of Gibbs form, so H(B') needs no per-entry
// logarithm), then mixed with a product: B'' = (1 - t) B' + t p_y q_y^T, with t = 1 - min(min
// p / pb, min q / qb) (pb, qb the marginals of B') the smallest weight for which p_y = (p - (1 - t)
// pb) / t and q_y are distributions, so that B'' has marginals exactly p and q. D is the
// Hazan-Urtasun dual of the relaxation with w eliminated,
//   D(b) = (1/N) sum_n [loss_n . b_n + eps H(b_n)] - |(1/N) sum_n Phi(b_n) - d|^2 / (2 c),
// H the entropy summed over every region (c_r = 1), Phi(b) the expected features; D~ replaces
// each H(B'') by its concavity lower bound (1 - t) H(B') + t (H(p_y) + H(q_y)). By weak duality
// F(w, lambda) >= min F >= D(b) >= D~(b) for any w and lambda, so the gap is >= 0 (up to
// rounding) and bounds how far F is from its minimum; at the joint optimum the implied beliefs
// are consistent (t = 0) and w = -(Phi - d) / c, so it goes to 0. (Where a scaling vector leaves
// the range of doubles, at tiny eps, that factor uses B itself and logarithms instead.)
//
// Numerics: double precision. Factor terms use the cost trick: exp tables exp((theta_a -
// max theta_a) / eps) once per weight vector for every distinct factor table (identical star or
// pair-kind tables of different scenes, like the context tables, are computed once), messages
// exponentiated max-shifted, u = exp((lambda - max lambda) / eps), so a factor's lse is the log of
// a bilinear form (and a message's mu the log of a mat-vec); where such a sum underflows (<
// 1e-280) the entry is computed by a direct log-sum-exp instead. Feature tables are used through
// their nonzero rows only.
//
// Determinism: scenes are processed in parallel (ParallelFor over scenes) and their partial sums
// reduced in scene order, so results are bit-identical for any thread count; L-BFGS restarts
// every outer iteration, so (iteration, weights, messages, curve, converged) is the whole state
// and a resumed run matches an uninterrupted one bit for bit.
// Memory: messages take K (S + L) + 2 P L doubles per scene (K objects, P pairs; 41 KB at K = 15,
// P = 105, S = 13, L = 22), held twice during a run (the state and their exponentials).
// Thread-safety: the functions are reentrant; they run their own worker threads.
#pragma once

#include <functional>
#include <vector>

#include <Eigen/Core>

#include "lib/core/status.h"
#include "lib/crf/scene_graph.h"

namespace hs::crf {

struct TrainingScene {
  SceneGraph graph;
  Labeling truth;               // y*: its features give the empirical term d
  Eigen::VectorXd scene_loss;   // S: loss of each scene label, added to the scene node in learning only (empty: 0)
  Eigen::MatrixXd object_loss;  // L x K: loss of each label of each object, likewise (empty: 0)
};

struct LearningOptions {
  // Temperature eps, > 0: 1 gives the CRF log-loss, -> 0 the structured hinge. Default 1.
  double epsilon = 1.0;
  // L2 weight c, > 0: objective = mean over scenes of F_n - w . d + (c / 2) |w|^2. Default 1.
  double c = 1.0;
  // Total number of outer iterations (counting those of a resumed state), >= 0. Default 40.
  int outer_iterations = 40;
  // Message sweeps over every scene per outer iteration, >= 0. Default 2.
  int sweeps = 2;
  // Maximum L-BFGS iterations of one weight step, >= 0 (0: the weights never move). Default 30.
  int lbfgs_max_iterations = 30;
  // Ceres' function_tolerance for the weight step: L-BFGS stops when one step changes F by less
  // than this times |F|. F holds large w-independent entropy terms (about 800 per scene at
  // K = 15), so Ceres' 1e-6 would stop far too early. >= 0. Default 1e-9.
  double lbfgs_function_tolerance = 1e-9;
  // Converged when an outer iteration lowers the objective by less than tolerance * max(1,
  // |previous objective|), >= 0. Default 1e-7.
  double tolerance = 1e-7;
  // Worker threads, 0 = one per core; results are identical for any value. Default 1.
  int threads = 1;
  // Outer iterations between checkpoint calls (0: only at the end), >= 0. Default 5.
  int checkpoint_every = 5;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

struct IterationRecord {
  int iteration = 0;          // 1-based outer iteration
  double objective = 0;       // F(w, lambda) after the weight step
  double gradient_norm = 0;   // |dF/dw|_2 at the end of the iteration
  double duality_gap = 0;     // F(w, lambda) - D(consistent beliefs of lambda), see the top
  int lbfgs_iterations = 0;   // L-BFGS iterations of the weight step
  friend bool operator==(const IterationRecord&, const IterationRecord&) = default;
};

struct LearningState {
  int iteration = 0;                          // outer iterations done
  Eigen::VectorXd weights;                    // T (empty: zeros)
  std::vector<std::vector<double>> messages;  // per scene, all its messages flat (empty = zeros)
  std::vector<IterationRecord> curve;         // one record per outer iteration done
  bool converged = false;
};

// Message layout of one scene's flat vector, in order: when graph.has_star(), for every object i,
// lambda_{s->(s,i)} (S values) then lambda_{i->(s,i)} (L values); then for every pair p = (i, j),
// lambda_{i->p} (L) then lambda_{j->p} (L). Returns the number of doubles.
int MessageCount(const SceneGraph& graph);

using CheckpointFn = std::function<Status(const LearningState&)>;

// Runs outer iterations from `state` (fresh: iteration 0, weights of size T or empty, messages
// empty) until converged or options.outer_iterations in total; calls `checkpoint` (when set)
// after every checkpoint_every-th iteration and at the end, returning its error if it fails.
// A run resumed from any checkpointed state ends with the same weights, bit for bit, as an
// uninterrupted run, for any thread count. InvalidArgument naming the field for bad options,
// no scenes, an invalid graph, scenes that disagree on T, a truth, loss or message vector of the
// wrong size, or weights of the wrong size; Internal if the objective is not finite.
StatusOr<LearningState> LearnWeights(const std::vector<TrainingScene>& scenes,
                                     const LearningOptions& options, LearningState state,
                                     const CheckpointFn& checkpoint = {});

// The approximated primal F(w, messages) (mean over scenes, minus w . d, plus the regulariser)
// and, when `gradient` is not null, its gradient in w. `messages` is empty (all zeros) or has
// one vector per scene, each empty (zeros) or of MessageCount(graph) values. Precondition (not
// checked beyond asserts): the scenes and sizes are valid as LearnWeights checks them.
double PrimalObjective(const std::vector<TrainingScene>& scenes, const LearningOptions& options,
                       const Eigen::VectorXd& w, const std::vector<std::vector<double>>& messages,
                       Eigen::VectorXd* gradient);

// The duality gap F(w, messages) - D(b) described at the top, for the same arguments.
double DualityGap(const std::vector<TrainingScene>& scenes, const LearningOptions& options,
                  const Eigen::VectorXd& w, const std::vector<std::vector<double>>& messages);

// `sweeps` block-update sweeps (scene node, then objects) of one scene's messages at fixed w,
// in place; `messages` empty means zeros and is resized. Exposed for tests (monotonicity).
void SweepMessages(const TrainingScene& scene, const LearningOptions& options,
                   const Eigen::VectorXd& w, int sweeps, std::vector<double>* messages);

}  // namespace hs::crf
