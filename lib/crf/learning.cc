#include "lib/crf/learning.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>

#include <ceres/first_order_function.h>
#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>

#include "lib/core/thread_pool.h"

namespace hs::crf {
namespace {

using Eigen::ArrayXd;
using Eigen::MatrixXd;
using Eigen::VectorXd;

// Below this a sum of max-shifted exponentials may have lost its dominant terms to underflow;
// such entries are recomputed by a direct log-sum-exp.
constexpr double kTiny = 1e-280;

// Scaling vectors above this are treated as out of range (their products could overflow).
constexpr double kHuge = 1e150;

// Sinkhorn steps that bring a factor's Gibbs belief toward its node beliefs for the duality gap.
constexpr int kSinkhornSteps = 2;

// --- sparse feature tables --------------------------------------------------------------------

// The rows of a T x n feature table that hold a nonzero, stored transposed and compact (n x
// rows) so that potentials and expectations are dense, vectorised products over them only.
struct SparseRows {
  std::vector<int> rows;
  MatrixXd values;  // n x rows.size(): column k is row rows[k] of the table

  explicit SparseRows(const MatrixXd& table) {
    for (int t = 0; t < table.rows(); ++t)
      if ((table.row(t).array() != 0.0).any()) rows.push_back(t);
    values.resize(table.cols(), static_cast<int>(rows.size()));
    for (size_t k = 0; k < rows.size(); ++k) values.col(k) = table.row(rows[k]).transpose();
  }

  // out[c] = sum_t w_t table(t, c).
  void Project(const VectorXd& w, double* out) const {
    Eigen::Map<VectorXd> o(out, values.rows());
    o.setZero();
    for (size_t k = 0; k < rows.size(); ++k) o += w[rows[k]] * values.col(k);
  }

  // out_t += sum_c table(t, c) b[c].
  void AddExpected(const double* b, VectorXd* out) const {
    Eigen::Map<const VectorXd> bv(b, values.rows());
    for (size_t k = 0; k < rows.size(); ++k) (*out)[rows[k]] += values.col(k).dot(bv);
  }
};

// --- message layout ---------------------------------------------------------------------------

// One end of a factor as seen from a node: the node's own message into the factor and the
// message of the factor's other end. Factor tables have the star's scene or the pair's first
// object as rows.
struct Incidence {
  int own = 0;      // message id
  int other = 0;    // message id
  int kind = -1;    // pair kind, or -1 for the star factor
  bool own_is_row = true;
};

// Where a scene's messages live in its flat vector and which factors touch which node. Message
// ids: star factor i has 2i (scene side, S values) and 2i + 1 (object side, L); pair p has
// 2 Ks + 2p (first object) and 2 Ks + 2p + 1 (second), Ks = K when there is a star, else 0.
struct SceneIndex {
  int S = 1, L = 0, K = 0, P = 0, Ks = 0;
  int count = 0;                   // doubles in the flat vector
  std::vector<int> offset, length; // per message id
  std::vector<Incidence> scene_incidences;
  std::vector<std::vector<Incidence>> object_incidences;
  std::vector<std::vector<int>> kind_pairs;  // the pairs of each kind
  std::vector<SparseRows> scene_rows;   // 0 or 1 entry: the scene table
  std::vector<SparseRows> object_rows;  // per object
  int star_table = -1;          // SharedTables id of the star table, -1 for none
  std::vector<int> kind_table;  // per pair kind, -1 when no pair uses it

  int messages() const { return static_cast<int>(offset.size()); }
};

SceneIndex BuildIndex(const SceneGraph& g) {
  SceneIndex ix;
  ix.S = g.scene_labels;
  ix.L = g.labels;
  ix.K = g.num_objects();
  ix.P = static_cast<int>(g.pairs.size());
  ix.Ks = g.has_star() ? ix.K : 0;
  auto add = [&](int len) {
    ix.offset.push_back(ix.count);
    ix.length.push_back(len);
    ix.count += len;
  };
  for (int i = 0; i < ix.Ks; ++i) {
    add(ix.S);
    add(ix.L);
  }
  for (int p = 0; p < ix.P; ++p) {
    add(ix.L);
    add(ix.L);
  }
  ix.object_incidences.resize(ix.K);
  for (int i = 0; i < ix.Ks; ++i) {
    ix.scene_incidences.push_back({2 * i, 2 * i + 1, -1, true});
    ix.object_incidences[i].push_back({2 * i + 1, 2 * i, -1, false});
  }
  ix.kind_pairs.resize(g.pair_kinds.size());
  for (int p = 0; p < ix.P; ++p) {
    const PairFactor& f = g.pairs[p];
    const int a = 2 * ix.Ks + 2 * p;
    ix.object_incidences[f.i].push_back({a, a + 1, f.kind, true});
    ix.object_incidences[f.j].push_back({a + 1, a, f.kind, false});
    ix.kind_pairs[f.kind].push_back(p);
  }
  ix.scene_rows.emplace_back(g.scene);
  for (const MatrixXd& o : g.objects) ix.object_rows.emplace_back(o);
  return ix;
}

// --- potentials for one weight vector ---------------------------------------------------------

// A factor's score table and its exponentials exp((theta - max) / eps).
struct FactorTable {
  MatrixXd theta, exp;
  MatrixXd exp_theta;  // exp ⊙ (theta - max), for the dual only
  double max = 0;
};

// The distinct factor feature tables of a set of scenes (star tables and the pair-kind tables
// that some pair uses), shared by every scene that holds an identical copy (the context tables
// usually are the same in every scene), and their score and exp tables for one weight vector.
class SharedTables {
 public:
  // Registers a table; returns its id (that of an identical table registered before, if any).
  int Add(const MatrixXd& features, int R, int C) {
    const std::string_view bytes(reinterpret_cast<const char*>(features.data()),
                                 features.size() * sizeof(double));
    const size_t h = std::hash<std::string_view>()(bytes) ^ (static_cast<size_t>(R) * 1000003u + C);
    std::vector<int>& ids = by_hash_[h];
    for (int id : ids)
      if (entries_[id].R == R && entries_[id].C == C && *entries_[id].features == features) return id;
    entries_.push_back({&features, SparseRows(features), R, C});
    ids.push_back(static_cast<int>(entries_.size()) - 1);
    return ids.back();
  }

  // theta = w^T features, max and exp((theta - max) / eps) of every table.
  // With `dual`, also exp ⊙ (theta - max).
  void Compute(const VectorXd& w, double inv_eps, bool dual, int threads) {
    values_.resize(entries_.size());
    const Status s = ParallelFor(static_cast<int64_t>(entries_.size()), threads, [&](int64_t id) {
      const Entry& e = entries_[id];
      FactorTable& f = values_[id];
      f.theta.resize(e.R, e.C);
      e.rows.Project(w, f.theta.data());
      f.max = f.theta.maxCoeff();
      f.exp = ((f.theta.array() - f.max) * inv_eps).exp().matrix();
      if (dual) f.exp_theta = f.exp.cwiseProduct((f.theta.array() - f.max).matrix());
      return Status::OK();
    });
    assert(s.ok());
    (void)s;
  }

  const FactorTable& table(int id) const { return values_[id]; }
  const SparseRows& rows(int id) const { return entries_[id].rows; }

 private:
  struct Entry {
    const MatrixXd* features;  // for finding copies while tables are added
    SparseRows rows;
    int R, C;
  };
  std::vector<Entry> entries_;
  std::unordered_map<size_t, std::vector<int>> by_hash_;
  std::vector<FactorTable> values_;
};

// Registers a scene's factor tables and records their ids in its index.
void RegisterTables(const SceneGraph& g, SceneIndex* ix, SharedTables* shared) {
  ix->star_table = ix->Ks > 0 ? shared->Add(g.star, ix->S, ix->L) : -1;
  ix->kind_table.assign(g.pair_kinds.size(), -1);
  for (size_t k = 0; k < g.pair_kinds.size(); ++k)
    if (!ix->kind_pairs[k].empty()) ix->kind_table[k] = shared->Add(g.pair_kinds[k], ix->L, ix->L);
}

// One scene's potentials for one weight vector: its own node tables, the shared factor tables.
struct SceneTables {
  VectorXd scene;    // S: theta_s + scene loss
  MatrixXd objects;  // L x K: theta_i + object loss
  const SharedTables* shared = nullptr;
  const SceneIndex* index = nullptr;

  int id(int kind) const { return kind < 0 ? index->star_table : index->kind_table[kind]; }
  const FactorTable& factor(int kind) const { return shared->table(id(kind)); }
};

SceneTables MakeTables(const TrainingScene& scene, const SceneIndex& ix, const VectorXd& w,
                       const SharedTables& shared) {
  SceneTables tb;
  tb.shared = &shared;
  tb.index = &ix;
  tb.scene.resize(ix.S);
  ix.scene_rows[0].Project(w, tb.scene.data());
  if (scene.scene_loss.size() > 0) tb.scene += scene.scene_loss;
  tb.objects.resize(ix.L, ix.K);
  for (int i = 0; i < ix.K; ++i) ix.object_rows[i].Project(w, tb.objects.col(i).data());
  if (scene.object_loss.size() > 0) tb.objects += scene.object_loss;
  return tb;
}

// --- log-sum-exp helpers ----------------------------------------------------------------------

// u = exp((lambda - max lambda) / eps); returns the shift max lambda.
double ExpMessage(const double* lambda, int n, double inv_eps, double* u) {
  Eigen::Map<const ArrayXd> l(lambda, n);
  const double shift = l.maxCoeff();
  Eigen::Map<ArrayXd>(u, n) = ((l - shift) * inv_eps).exp();
  return shift;
}

// eps * ln sum_x exp(v(x) / eps) and, when b is not null, the softmax b; the entropy of b in *h.
double NodeLse(const ArrayXd& v, double eps, double inv_eps, ArrayXd* b, double* h) {
  const ArrayXd s = v * inv_eps;
  const double m = s.maxCoeff();
  const ArrayXd e = (s - m).exp();
  const double z = e.sum();
  if (b != nullptr) {
    *b = e / z;
    if (h != nullptr) *h = std::log(z) - (*b * (s - m)).sum();
  }
  return eps * (m + std::log(z));
}

// Direct eps * lse over the other end x_o of (theta(x, x_o) + lambda_o(x_o)) / eps for the own
// label x (x the row when own_is_row).
double DirectMu(const MatrixXd& theta, bool own_is_row, int x, const double* lambda_other,
                double eps, double inv_eps) {
  const int n = static_cast<int>(own_is_row ? theta.cols() : theta.rows());
  double m = -std::numeric_limits<double>::infinity();
  for (int o = 0; o < n; ++o)
    m = std::max(m, ((own_is_row ? theta(x, o) : theta(o, x)) + lambda_other[o]) * inv_eps);
  double z = 0;
  for (int o = 0; o < n; ++o)
    z += std::exp(((own_is_row ? theta(x, o) : theta(o, x)) + lambda_other[o]) * inv_eps - m);
  return eps * (m + std::log(z));
}

// Direct eps * lse over (r, c) of (theta(r, c) + lr(r) + lc(c)) / eps; the belief into *belief
// when not null.
double DirectFactor(const MatrixXd& theta, const double* lr, const double* lc, double eps,
                    double inv_eps, MatrixXd* belief) {
  const int R = static_cast<int>(theta.rows()), C = static_cast<int>(theta.cols());
  ArrayXd s(R * C);
  for (int c = 0; c < C; ++c)
    for (int r = 0; r < R; ++r) s(r + c * R) = (theta(r, c) + lr[r] + lc[c]) * inv_eps;
  const double m = s.maxCoeff();
  const ArrayXd e = (s - m).exp();
  const double z = e.sum();
  if (belief != nullptr) *belief = Eigen::Map<const MatrixXd>(e.data(), R, C) / z;
  return eps * (m + std::log(z));
}

// --- exponentiated messages ------------------------------------------------------------------

// One scene's messages exponentiated, u = exp((lambda - max lambda) / eps), laid out per factor
// table for the bilinear forms, and the sums the node terms need. InitExp builds it from lambda;
// the sweeps keep it up to date (u is always ExpMessage of the current lambda, so it does not
// depend on the history); FinishExp recomputes the sums.
struct SceneExp {
  MatrixXd star_us, star_uy;               // S x Ks, L x Ks
  std::vector<MatrixXd> kind_ui, kind_uj;  // L x (pairs of the kind)
  std::vector<double*> u;                  // per message id, into the matrices above
  std::vector<double> shift;               // per message id: max lambda
  VectorXd scene_sum;                      // S: sum_i lambda_{s->(s,i)}
  MatrixXd object_sum;                     // L x K: sum_{a∋i} lambda_{i->a}
  VectorXd star_shift;                     // Ks: the two shifts of each star factor
  std::vector<VectorXd> kind_shift;        // likewise per pair of each kind
  const double* lambda = nullptr;          // the flat messages, for the direct fallbacks

  SceneExp() = default;
  SceneExp(const SceneExp&) = delete;  // u points into the members
  SceneExp& operator=(const SceneExp&) = delete;
};

void FinishExp(const SceneIndex& ix, const double* lambda, SceneExp* x) {
  x->lambda = lambda;
  x->scene_sum = VectorXd::Zero(ix.S);
  x->object_sum = MatrixXd::Zero(ix.L, ix.K);
  for (int i = 0; i < ix.K; ++i)
    for (const Incidence& e : ix.object_incidences[i])
      x->object_sum.col(i) += Eigen::Map<const VectorXd>(lambda + ix.offset[e.own], ix.L);
  x->star_shift.resize(ix.Ks);
  for (int i = 0; i < ix.Ks; ++i) {
    x->scene_sum += Eigen::Map<const VectorXd>(lambda + ix.offset[2 * i], ix.S);
    x->star_shift[i] = x->shift[2 * i] + x->shift[2 * i + 1];
  }
  for (size_t k = 0; k < ix.kind_pairs.size(); ++k)
    for (size_t q = 0; q < ix.kind_pairs[k].size(); ++q) {
      const int a = 2 * ix.Ks + 2 * ix.kind_pairs[k][q];
      x->kind_shift[k][q] = x->shift[a] + x->shift[a + 1];
    }
}

void InitExp(const SceneIndex& ix, const double* lambda, double inv_eps, SceneExp* x) {
  x->u.assign(ix.messages(), nullptr);
  x->shift.assign(ix.messages(), 0.0);
  x->star_us.resize(ix.S, ix.Ks);
  x->star_uy.resize(ix.L, ix.Ks);
  for (int i = 0; i < ix.Ks; ++i) {
    x->u[2 * i] = x->star_us.col(i).data();
    x->u[2 * i + 1] = x->star_uy.col(i).data();
  }
  const size_t kinds = ix.kind_pairs.size();
  x->kind_ui.resize(kinds);
  x->kind_uj.resize(kinds);
  x->kind_shift.resize(kinds);
  for (size_t k = 0; k < kinds; ++k) {
    const int n = static_cast<int>(ix.kind_pairs[k].size());
    x->kind_ui[k].resize(ix.L, n);
    x->kind_uj[k].resize(ix.L, n);
    x->kind_shift[k].resize(n);
    for (int q = 0; q < n; ++q) {
      const int a = 2 * ix.Ks + 2 * ix.kind_pairs[k][q];
      x->u[a] = x->kind_ui[k].col(q).data();
      x->u[a + 1] = x->kind_uj[k].col(q).data();
    }
  }
  for (int m = 0; m < ix.messages(); ++m)
    x->shift[m] = ExpMessage(lambda + ix.offset[m], ix.length[m], inv_eps, x->u[m]);
  FinishExp(ix, lambda, x);
}

// --- message sweeps ---------------------------------------------------------------------------

struct SweepScratch {
  MatrixXd mu;  // own length x degree
  VectorXd v, a;
};

// Exact minimisation of F over the outgoing messages of one node (closed form, c_r = 1).
void UpdateNode(const SceneIndex& ix, const SceneTables& tb, const std::vector<Incidence>& inc,
                const double* potential, int n, double eps, double inv_eps, double* lambda,
                SceneExp* x, SweepScratch* ws) {
  const int deg = static_cast<int>(inc.size());
  if (deg == 0) return;
  ws->mu.resize(n, deg);
  ws->a = Eigen::Map<const VectorXd>(potential, n);
  for (int j = 0; j < deg; ++j) {
    const Incidence& e = inc[j];
    const FactorTable& f = tb.factor(e.kind);
    const int m = ix.length[e.other];
    Eigen::Map<const VectorXd> uo(x->u[e.other], m);
    if (e.own_is_row)
      ws->v.noalias() = f.exp * uo;
    else
      ws->v.noalias() = f.exp.transpose() * uo;
    const double base = f.max + x->shift[e.other];
    auto mu = ws->mu.col(j);
    mu = (base + eps * ws->v.array().log()).matrix();
    for (int x = 0; x < n; ++x)
      if (!(ws->v[x] >= kTiny))
        mu[x] = DirectMu(f.theta, e.own_is_row, x, lambda + ix.offset[e.other], eps, inv_eps);
    ws->a += mu;
  }
  ws->a /= (1.0 + deg);
  for (int j = 0; j < deg; ++j) {
    const int own = inc[j].own;
    Eigen::Map<VectorXd> l(lambda + ix.offset[own], n);
    l = ws->a - ws->mu.col(j);
    l.array() -= l.maxCoeff();
    x->shift[own] = ExpMessage(l.data(), n, inv_eps, x->u[own]);
  }
}

// `shared` holds the factor tables for `weights`; `x` is kept up to date with lambda.
void SweepScene(const TrainingScene& scene, const SceneIndex& ix, const VectorXd& weights,
                const SharedTables& shared, double eps, int sweeps, double* lambda, SceneExp* x) {
  if (sweeps <= 0 || ix.messages() == 0) return;
  const double inv_eps = 1.0 / eps;
  const SceneTables tb = MakeTables(scene, ix, weights, shared);
  SweepScratch ws;
  for (int sweep = 0; sweep < sweeps; ++sweep) {
    UpdateNode(ix, tb, ix.scene_incidences, tb.scene.data(), ix.S, eps, inv_eps, lambda, x, &ws);
    for (int i = 0; i < ix.K; ++i)
      UpdateNode(ix, tb, ix.object_incidences[i], tb.objects.col(i).data(), ix.L, eps, inv_eps,
                 lambda, x, &ws);
  }
  FinishExp(ix, lambda, x);
}

// --- the objective at frozen messages ---------------------------------------------------------

// -sum p log p (0 log 0 = 0).
double Entropy(const ArrayXd& p) {
  return -(p * p.max(std::numeric_limits<double>::min()).log()).sum();
}

// The consistent stand-in for a factor belief B with marginals pb, qb, given the node beliefs
// p, q: B'' = (1 - t) B + t p_y q_y^T with the smallest t in [0, 1] for which p_y = (p - (1 - t)
// pb) / t and q_y likewise are non-negative (t = 1 - min(p / pb, q / qb)), so that B'' has
// marginals p and q. Returns t and fills p_y, q_y (zero when t = 0).
double MixingWeight(const VectorXd& p, const VectorXd& q, const VectorXd& pb, const VectorXd& qb,
                    VectorXd* py, VectorXd* qy) {
  double ratio = 1.0;
  for (int a = 0; a < p.size(); ++a)
    if (pb[a] > 0) ratio = std::min(ratio, p[a] / pb[a]);
  for (int c = 0; c < q.size(); ++c)
    if (qb[c] > 0) ratio = std::min(ratio, q[c] / qb[c]);
  const double t = std::clamp(1.0 - ratio, 0.0, 1.0);
  if (t > 0) {
    *py = ((p - (1.0 - t) * pb) / t).cwiseMax(0.0);
    *qy = ((q - (1.0 - t) * qb) / t).cwiseMax(0.0);
  } else {
    *py = VectorXd::Zero(p.size());
    *qy = VectorXd::Zero(q.size());
  }
  return t;
}

// One scene's part of F and what its gradient and the dual need.
struct SceneValue {
  double f = 0;       // F_n
  VectorXd grad;      // d F_n / d w: expected features under the implied beliefs
  double dual = 0;    // loss . b + eps H(b) for the consistent beliefs b
  VectorXd dual_features;  // Phi(b) for the consistent beliefs
};

void EvaluateScene(const TrainingScene& scene, const SceneIndex& ix, const SceneTables& tb,
                   const SceneExp& fz, double eps, bool want_grad, bool want_dual,
                   SceneValue* out) {
  const SceneGraph& g = scene.graph;
  const int T = g.weights;
  const double inv_eps = 1.0 / eps;
  const bool beliefs = want_grad || want_dual;
  out->f = 0;
  out->dual = 0;
  if (want_grad) out->grad = VectorXd::Zero(T);
  if (want_dual) out->dual_features = VectorXd::Zero(T);
  double entropy = 0;

  // Nodes.
  ArrayXd b_scene;
  double h = 0;
  out->f += NodeLse((tb.scene - fz.scene_sum).array(), eps, inv_eps, beliefs ? &b_scene : nullptr, &h);
  if (beliefs) {
    if (want_grad) ix.scene_rows[0].AddExpected(b_scene.data(), &out->grad);
    if (want_dual) {
      ix.scene_rows[0].AddExpected(b_scene.data(), &out->dual_features);
      entropy += h;
      if (scene.scene_loss.size() > 0) out->dual += (scene.scene_loss.array() * b_scene).sum();
    }
  }
  MatrixXd b_objects(beliefs ? ix.L : 0, beliefs ? ix.K : 0);
  ArrayXd b;
  for (int i = 0; i < ix.K; ++i) {
    out->f += NodeLse((tb.objects.col(i) - fz.object_sum.col(i)).array(), eps, inv_eps,
                      beliefs ? &b : nullptr, &h);
    if (!beliefs) continue;
    b_objects.col(i) = b.matrix();
    if (want_grad) ix.object_rows[i].AddExpected(b.data(), &out->grad);
    if (want_dual) {
      ix.object_rows[i].AddExpected(b.data(), &out->dual_features);
      entropy += h;
      if (scene.object_loss.size() > 0) out->dual += (scene.object_loss.col(i).array() * b).sum();
    }
  }

  // Factors of one table: F terms by the bilinear form u_r^T E u_c, beliefs E ⊙ (u_r u_c^T) / z.
  // `lr(q)` / `lc(q)` give factor q's raw row / column messages for the direct fallbacks, and
  // `pr(q)` / `pc(q)` its row / column node beliefs for the dual.
  MatrixXd M, W, A, B, Y, P, Q, X, Yv, EY, EtX, Pm, Qm, PY, QY, direct, belief;
  VectorXd inv_z, pb, qb, py, qy, scale;
  auto factors = [&](int id, const MatrixXd& ur, const MatrixXd& uc, const VectorXd& shift, auto lr,
                     auto lc, auto pr, auto pc) {
    const int n = static_cast<int>(ur.cols());
    if (n == 0) return;
    const FactorTable& f = tb.shared->table(id);
    const SparseRows& rows = tb.shared->rows(id);
    M.noalias() = f.exp * uc;
    inv_z.resize(n);
    bool any_direct = false;
    for (int q = 0; q < n; ++q) {
      const double z = ur.col(q).dot(M.col(q));
      if (z >= kTiny) {
        out->f += f.max + shift[q] + eps * std::log(z);
        inv_z[q] = 1.0 / z;
      } else {
        if (want_grad && !any_direct) direct = MatrixXd::Zero(f.theta.rows(), f.theta.cols());
        out->f += DirectFactor(f.theta, lr(q), lc(q), eps, inv_eps, want_grad ? &belief : nullptr);
        if (want_grad) direct += belief;
        any_direct = true;
        inv_z[q] = 0;
      }
    }
    if (want_grad) {
      A.noalias() = (ur * inv_z.asDiagonal()) * uc.transpose();
      B = f.exp.cwiseProduct(A);
      if (any_direct) B += direct;
      rows.AddExpected(B.data(), &out->grad);
    }
    if (want_dual) {
      // The consistent stand-in of every factor (see the header): the Gibbs belief
      // E ⊙ (u_r u_c^T) / z scaled by kSinkhornSteps Sinkhorn steps toward the node beliefs,
      // B' = E ⊙ (x y^T) / m with x, y > 0 where the beliefs are, then mixed with a product.
      // H(B') = -[sum B' (theta - max)] / eps - pb . ln(x / m) - qb . ln y, no per-entry log.
      const int R = static_cast<int>(f.theta.rows()), C = static_cast<int>(f.theta.cols());
      P.resize(R, n);
      Q.resize(C, n);
      for (int q = 0; q < n; ++q) {
        P.col(q) = pr(q);
        Q.col(q) = pc(q);
      }
      EY = M;
      Yv = uc;
      for (int step = 0;; ++step) {
        X = (EY.array() >= kTiny).select(P.array() / EY.array(), 0.0).matrix();
        EtX.noalias() = f.exp.transpose() * X;
        if (step == kSinkhornSteps) break;
        Yv = (EtX.array() >= kTiny).select(Q.array() / EtX.array(), 0.0).matrix();
        EY.noalias() = f.exp * Yv;
      }
      Pm = X.cwiseProduct(EY);
      Qm = Yv.cwiseProduct(EtX);
      W.noalias() = f.exp_theta * Yv;
      Y = MatrixXd::Zero(R, C);  // the direct beliefs, then + sum t p_y q_y^T
      PY.resize(R, n);
      QY.resize(C, n);
      scale.resize(n);
      for (int q = 0; q < n; ++q) {
        double hb = 0, m = 0;
        if (inv_z[q] > 0 && X.col(q).allFinite() && Yv.col(q).allFinite() &&
            X.col(q).maxCoeff() < kHuge && Yv.col(q).maxCoeff() < kHuge)
          m = Pm.col(q).sum();
        if (m > 0 && std::isfinite(m)) {
          pb = Pm.col(q) / m;
          qb = Qm.col(q) / m;
          hb = -X.col(q).dot(W.col(q)) / m * inv_eps;
          for (int r = 0; r < R; ++r)
            if (pb[r] > 0) hb -= pb[r] * std::log(X(r, q) / m);
          for (int c = 0; c < C; ++c)
            if (qb[c] > 0) hb -= qb[c] * std::log(Yv(c, q));
          if (!std::isfinite(hb)) m = 0;
        } else {
          m = 0;
        }
        if (m == 0) {
          // Scaling vectors out of range (tables of a huge dynamic range at small eps): the
          // explicit Gibbs belief and its entropy by logarithms instead.
          X.col(q).setZero();
          Yv.col(q).setZero();
          DirectFactor(f.theta, lr(q), lc(q), eps, inv_eps, &belief);
          pb = belief.rowwise().sum();
          qb = belief.colwise().sum().transpose();
          hb = Entropy(Eigen::Map<const ArrayXd>(belief.data(), belief.size()));
        }
        const double t = MixingWeight(P.col(q), Q.col(q), pb, qb, &py, &qy);
        entropy += (1.0 - t) * hb;
        PY.col(q) = t * py;
        QY.col(q) = qy;
        if (t > 0) entropy += t * (Entropy(py.array()) + Entropy(qy.array()));
        if (m > 0) {
          scale[q] = (1.0 - t) / m;
        } else {
          scale[q] = 0;
          Y += (1.0 - t) * belief;
        }
      }
      A.noalias() = (X * scale.asDiagonal()) * Yv.transpose();
      Y.noalias() += PY * QY.transpose();
      B = f.exp.cwiseProduct(A) + Y;
      rows.AddExpected(B.data(), &out->dual_features);
    }
  };

  const VectorXd b_scene_vec = beliefs ? VectorXd(b_scene.matrix()) : VectorXd();
  if (ix.Ks > 0) {
    factors(
        ix.star_table, fz.star_us, fz.star_uy, fz.star_shift,
        [&](int q) { return fz.lambda + ix.offset[2 * q]; },
        [&](int q) { return fz.lambda + ix.offset[2 * q + 1]; },
        [&](int) { return b_scene_vec; }, [&](int q) { return VectorXd(b_objects.col(q)); });
  }
  for (size_t k = 0; k < ix.kind_pairs.size(); ++k) {
    const std::vector<int>& pairs = ix.kind_pairs[k];
    if (pairs.empty()) continue;
    factors(
        ix.kind_table[k], fz.kind_ui[k], fz.kind_uj[k],
        fz.kind_shift[k],
        [&](int q) { return fz.lambda + ix.offset[2 * ix.Ks + 2 * pairs[q]]; },
        [&](int q) { return fz.lambda + ix.offset[2 * ix.Ks + 2 * pairs[q] + 1]; },
        [&](int q) { return VectorXd(b_objects.col(g.pairs[pairs[q]].i)); },
        [&](int q) { return VectorXd(b_objects.col(g.pairs[pairs[q]].j)); });
  }
  if (want_dual) out->dual += eps * entropy;
}

// --- the whole problem ------------------------------------------------------------------------

class Problem {
 public:
  Problem(const std::vector<TrainingScene>& scenes, const LearningOptions& options)
      : scenes_(scenes), options_(options), eps_(options.epsilon), exp_(scenes.size()) {
    const int N = static_cast<int>(scenes.size());
    index_.reserve(N);
    for (const TrainingScene& s : scenes) {
      index_.push_back(BuildIndex(s.graph));
      RegisterTables(s.graph, &index_.back(), &shared_);
    }
    const int T = scenes.front().graph.weights;
    d_ = VectorXd::Zero(T);
    for (const TrainingScene& s : scenes) d_ += FeaturesOf(s.graph, s.truth);
    d_ /= N;
    values_.resize(N);
  }

  // Exponentiates these messages for the sweeps and evaluations that follow; they must outlive
  // them and change only through Sweep.
  Status Attach(std::vector<std::vector<double>>* messages) {
    return ParallelFor(static_cast<int64_t>(scenes_.size()), options_.threads, [&](int64_t n) {
      InitExp(index_[n], (*messages)[n].data(), 1.0 / eps_, &exp_[n]);
      return Status::OK();
    });
  }

  // options.sweeps sweeps of every scene's attached messages at w.
  Status Sweep(const VectorXd& w, std::vector<std::vector<double>>* messages) {
    shared_.Compute(w, 1.0 / eps_, false, options_.threads);
    return ParallelFor(static_cast<int64_t>(scenes_.size()), options_.threads, [&](int64_t n) {
      SweepScene(scenes_[n], index_[n], w, shared_, eps_, options_.sweeps, (*messages)[n].data(),
                 &exp_[n]);
      return Status::OK();
    });
  }

  // F(w, frozen lambda); its gradient when `grad` is set; the dual D(b) of the consistent
  // beliefs when `dual` is set. Per-scene parts are summed in scene order.
  double Evaluate(const VectorXd& w, VectorXd* grad, double* dual) {
    const int N = static_cast<int>(scenes_.size());
    shared_.Compute(w, 1.0 / eps_, dual != nullptr, options_.threads);
    const Status s = ParallelFor(N, options_.threads, [&](int64_t n) {
      const SceneTables tb = MakeTables(scenes_[n], index_[n], w, shared_);
      EvaluateScene(scenes_[n], index_[n], tb, exp_[n], eps_, grad != nullptr, dual != nullptr,
                    &values_[n]);
      return Status::OK();
    });
    assert(s.ok());
    (void)s;
    double f = 0;
    for (int n = 0; n < N; ++n) f += values_[n].f;
    const double reg = 0.5 * options_.c * w.squaredNorm();
    const double primal = f / N - w.dot(d_) + reg;
    if (grad != nullptr) {
      VectorXd g = VectorXd::Zero(w.size());
      for (int n = 0; n < N; ++n) g += values_[n].grad;
      *grad = g / N - d_ + options_.c * w;
    }
    if (dual != nullptr) {
      double h = 0;
      VectorXd phi = VectorXd::Zero(w.size());
      for (int n = 0; n < N; ++n) {
        h += values_[n].dual;
        phi += values_[n].dual_features;
      }
      *dual = h / N - (phi / N - d_).squaredNorm() / (2.0 * options_.c);
    }
    return primal;
  }

 private:
  const std::vector<TrainingScene>& scenes_;
  const LearningOptions& options_;
  const double eps_;
  std::vector<SceneIndex> index_;
  SharedTables shared_;
  VectorXd d_;
  std::vector<SceneExp> exp_;
  std::vector<SceneValue> values_;
};

class WeightFunction : public ceres::FirstOrderFunction {
 public:
  WeightFunction(Problem* problem, int T) : problem_(problem), T_(T) {}
  bool Evaluate(const double* parameters, double* cost, double* gradient) const override {
    const VectorXd w = Eigen::Map<const VectorXd>(parameters, T_);
    VectorXd g;
    *cost = problem_->Evaluate(w, gradient != nullptr ? &g : nullptr, nullptr);
    if (!std::isfinite(*cost)) return false;
    if (gradient != nullptr) {
      if (!g.allFinite()) return false;
      Eigen::Map<VectorXd>(gradient, T_) = g;
    }
    return true;
  }
  int NumParameters() const override { return T_; }

 private:
  Problem* problem_;
  int T_;
};

Status CheckScenes(const std::vector<TrainingScene>& scenes) {
  if (scenes.empty()) return Status::InvalidArgument("scenes: none to learn from");
  const int T = scenes.front().graph.weights;
  for (size_t n = 0; n < scenes.size(); ++n) {
    const std::string where = "scenes[" + std::to_string(n) + "]";
    const TrainingScene& s = scenes[n];
    const SceneGraph& g = s.graph;
    HS_RETURN_IF_ERROR(ValidateGraph(g).WithContext(where));
    if (g.weights != T)
      return Status::InvalidArgument(where + ".graph: " + std::to_string(g.weights) +
                                     " weights, scenes[0] has " + std::to_string(T));
    if (s.truth.scene < 0 || s.truth.scene >= g.scene_labels)
      return Status::InvalidArgument(where + ".truth.scene: " + std::to_string(s.truth.scene) +
                                     " is not in [0, " + std::to_string(g.scene_labels) + ")");
    if (static_cast<int>(s.truth.objects.size()) != g.num_objects())
      return Status::InvalidArgument(where + ".truth.objects: " +
                                     std::to_string(s.truth.objects.size()) + " labels for " +
                                     std::to_string(g.num_objects()) + " objects");
    for (size_t i = 0; i < s.truth.objects.size(); ++i)
      if (s.truth.objects[i] < 0 || s.truth.objects[i] >= g.labels)
        return Status::InvalidArgument(where + ".truth.objects[" + std::to_string(i) + "]: " +
                                       std::to_string(s.truth.objects[i]) + " is not in [0, " +
                                       std::to_string(g.labels) + ")");
    if (s.scene_loss.size() != 0 && (s.scene_loss.size() != g.scene_labels || !s.scene_loss.allFinite()))
      return Status::InvalidArgument(where + ".scene_loss: want empty or S = " +
                                     std::to_string(g.scene_labels) + " finite values");
    if (s.object_loss.size() != 0 &&
        (s.object_loss.rows() != g.labels || s.object_loss.cols() != g.num_objects() ||
         !s.object_loss.allFinite()))
      return Status::InvalidArgument(where + ".object_loss: want empty or L x K = " +
                                     std::to_string(g.labels) + " x " +
                                     std::to_string(g.num_objects()) + " finite values");
  }
  return Status::OK();
}

// Messages for every scene: empty -> zeros.
std::vector<std::vector<double>> FullMessages(const std::vector<TrainingScene>& scenes,
                                              const std::vector<std::vector<double>>& messages) {
  std::vector<std::vector<double>> full(scenes.size());
  for (size_t n = 0; n < scenes.size(); ++n) {
    const size_t count = MessageCount(scenes[n].graph);
    if (n < messages.size() && !messages[n].empty()) {
      assert(messages[n].size() == count);
      full[n] = messages[n];
    } else {
      full[n].assign(count, 0.0);
    }
  }
  return full;
}

}  // namespace

Status LearningOptions::Check() const {
  if (!(epsilon > 0) || !std::isfinite(epsilon))
    return Status::InvalidArgument("epsilon: " + std::to_string(epsilon) + ", want finite > 0");
  if (!(c > 0) || !std::isfinite(c))
    return Status::InvalidArgument("c: " + std::to_string(c) + ", want finite > 0");
  if (outer_iterations < 0) return Status::InvalidArgument("outer_iterations: want >= 0");
  if (sweeps < 0) return Status::InvalidArgument("sweeps: want >= 0");
  if (lbfgs_max_iterations < 0) return Status::InvalidArgument("lbfgs_max_iterations: want >= 0");
  if (!(lbfgs_function_tolerance >= 0))
    return Status::InvalidArgument("lbfgs_function_tolerance: want >= 0");
  if (!(tolerance >= 0)) return Status::InvalidArgument("tolerance: want >= 0");
  if (threads < 0) return Status::InvalidArgument("threads: want >= 0");
  if (checkpoint_every < 0) return Status::InvalidArgument("checkpoint_every: want >= 0");
  return Status::OK();
}

int MessageCount(const SceneGraph& graph) {
  const int star = graph.has_star() ? graph.num_objects() * (graph.scene_labels + graph.labels) : 0;
  return star + 2 * static_cast<int>(graph.pairs.size()) * graph.labels;
}

StatusOr<LearningState> LearnWeights(const std::vector<TrainingScene>& scenes,
                                     const LearningOptions& options, LearningState state,
                                     const CheckpointFn& checkpoint) {
  HS_RETURN_IF_ERROR(options.Check());
  HS_RETURN_IF_ERROR(CheckScenes(scenes));
  const int T = scenes.front().graph.weights;
  const int N = static_cast<int>(scenes.size());
  if (state.weights.size() == 0) state.weights = VectorXd::Zero(T);
  if (state.weights.size() != T || !state.weights.allFinite())
    return Status::InvalidArgument("state.weights: " + std::to_string(state.weights.size()) +
                                   " values, want T = " + std::to_string(T) + " finite");
  if (state.iteration < 0) return Status::InvalidArgument("state.iteration: want >= 0");
  if (!state.messages.empty() && static_cast<int>(state.messages.size()) != N)
    return Status::InvalidArgument("state.messages: " + std::to_string(state.messages.size()) +
                                   " scenes, want " + std::to_string(N) + " or none");
  state.messages.resize(N);
  for (int n = 0; n < N; ++n) {
    const size_t count = MessageCount(scenes[n].graph);
    std::vector<double>& m = state.messages[n];
    if (m.empty()) m.assign(count, 0.0);
    if (m.size() != count)
      return Status::InvalidArgument("state.messages[" + std::to_string(n) + "]: " +
                                     std::to_string(m.size()) + " values, want " +
                                     std::to_string(count));
  }

  Problem problem(scenes, options);
  HS_RETURN_IF_ERROR(problem.Attach(&state.messages));
  // The objective before the next iteration, for the convergence test.
  double previous = state.curve.empty() ? problem.Evaluate(state.weights, nullptr, nullptr)
                                        : state.curve.back().objective;

  ceres::GradientProblemSolver::Options solver_options;
  solver_options.line_search_direction_type = ceres::LBFGS;
  solver_options.line_search_type = ceres::WOLFE;
  solver_options.max_num_iterations = options.lbfgs_max_iterations;
  solver_options.function_tolerance = options.lbfgs_function_tolerance;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;

  int checkpointed = -1;
  while (state.iteration < options.outer_iterations && !state.converged) {
    HS_RETURN_IF_ERROR(problem.Sweep(state.weights, &state.messages));
    VectorXd w = state.weights;
    IterationRecord record;
    record.iteration = state.iteration + 1;
    double before = std::numeric_limits<double>::infinity();
    if (options.lbfgs_max_iterations > 0) {
      ceres::GradientProblem weight_problem(new WeightFunction(&problem, T));
      ceres::GradientProblemSolver::Summary summary;
      ceres::Solve(solver_options, weight_problem, w.data(), &summary);
      record.lbfgs_iterations =
          summary.iterations.empty() ? 0 : static_cast<int>(summary.iterations.size()) - 1;
      before = summary.initial_cost;
    }
    VectorXd gradient;
    double dual = 0;
    double f = problem.Evaluate(w, &gradient, &dual);
    if (!(f <= before) && w != state.weights) {
      w = state.weights;
      f = problem.Evaluate(w, &gradient, &dual);
    }
    if (!std::isfinite(f))
      return Status::Internal("crf learning: objective " + std::to_string(f) + " at iteration " +
                              std::to_string(record.iteration));
    state.weights = w;
    record.objective = f;
    record.gradient_norm = gradient.norm();
    record.duality_gap = f - dual;
    state.curve.push_back(record);
    state.iteration = record.iteration;
    state.converged = previous - f < options.tolerance * std::max(1.0, std::abs(previous));
    previous = f;
    if (checkpoint && options.checkpoint_every > 0 && state.iteration % options.checkpoint_every == 0) {
      HS_RETURN_IF_ERROR(checkpoint(state));
      checkpointed = state.iteration;
    }
  }
  if (checkpoint && checkpointed != state.iteration) HS_RETURN_IF_ERROR(checkpoint(state));
  return state;
}

double PrimalObjective(const std::vector<TrainingScene>& scenes, const LearningOptions& options,
                       const Eigen::VectorXd& w, const std::vector<std::vector<double>>& messages,
                       Eigen::VectorXd* gradient) {
  std::vector<std::vector<double>> full = FullMessages(scenes, messages);
  Problem problem(scenes, options);
  const Status s = problem.Attach(&full);
  assert(s.ok());
  (void)s;
  return problem.Evaluate(w, gradient, nullptr);
}

double DualityGap(const std::vector<TrainingScene>& scenes, const LearningOptions& options,
                  const Eigen::VectorXd& w, const std::vector<std::vector<double>>& messages) {
  std::vector<std::vector<double>> full = FullMessages(scenes, messages);
  Problem problem(scenes, options);
  const Status s = problem.Attach(&full);
  assert(s.ok());
  (void)s;
  double dual = 0;
  const double f = problem.Evaluate(w, nullptr, &dual);
  return f - dual;
}

void SweepMessages(const TrainingScene& scene, const LearningOptions& options,
                   const Eigen::VectorXd& w, int sweeps, std::vector<double>* messages) {
  SceneIndex ix = BuildIndex(scene.graph);
  SharedTables shared;
  RegisterTables(scene.graph, &ix, &shared);
  shared.Compute(w, 1.0 / options.epsilon, false, 1);
  if (messages->empty()) messages->assign(ix.count, 0.0);
  assert(static_cast<int>(messages->size()) == ix.count);
  SceneExp x;
  InitExp(ix, messages->data(), 1.0 / options.epsilon, &x);
  SweepScene(scene, ix, w, shared, options.epsilon, sweeps, messages->data(), &x);
}

}  // namespace hs::crf
