// MPLP dual block-coordinate descent, decoding + ICM, and best-first branch and bound. See
// map_inference.h. Thread-safety: pure, deterministic.
#include "lib/crf/map_inference.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <queue>
#include <utility>
#include <vector>

#if defined(__x86_64__) && defined(__SSE2__)
#include <immintrin.h>
#endif

namespace hs::crf {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Label vectors are padded to a multiple of this so the max-plus kernels run on whole vectors;
// padded entries are never read by a maximum over labels.
constexpr int kLanes = 8;
int Padded(int n) { return (n + kLanes - 1) / kLanes * kLanes; }

// The shape of the factor graph, shared by the float and double engines.
struct Shape {
  int S = 1, L = 0, K = 0, P = 0, Sp = 0, Lp = 0;
  bool star = false;
  std::vector<int> pair_i, pair_j, pair_kind;
  std::vector<int> adj_begin;           // K + 1 offsets into adj_pair / adj_side
  std::vector<int> adj_pair;            // pairs at each object, in pair order
  std::vector<unsigned char> adj_side;  // 0: the object is pair_i, 1: it is pair_j
  std::vector<int> degree;              // factors at each object (star + pairs)
  std::vector<int> closing;             // factors whose last update in a sweep is at the object
  int mu_size = 0;                      // scratch for one node's incoming max-marginals
};

Shape ShapeOf(const ScenePotentials& p) {
  Shape g;
  g.S = p.scene_labels;
  g.L = p.labels;
  g.K = p.num_objects();
  g.P = static_cast<int>(p.pairs.size());
  g.Sp = Padded(g.S);
  g.Lp = Padded(g.L);
  g.star = p.has_star();
  g.degree.assign(g.K, g.star ? 1 : 0);
  g.closing.assign(g.K, 0);
  std::vector<int> count(g.K, 0);
  for (const PairFactor& f : p.pairs) {
    g.pair_i.push_back(f.i);
    g.pair_j.push_back(f.j);
    g.pair_kind.push_back(f.kind);
    ++count[f.i];
    ++count[f.j];
    ++g.closing[f.j];  // objects are swept in index order, so j > i updates the pair last
  }
  g.adj_begin.assign(g.K + 1, 0);
  for (int i = 0; i < g.K; ++i) {
    g.adj_begin[i + 1] = g.adj_begin[i] + count[i];
    g.degree[i] += count[i];
  }
  g.adj_pair.resize(g.adj_begin[g.K]);
  g.adj_side.resize(g.adj_begin[g.K]);
  std::vector<int> fill(g.adj_begin.begin(), g.adj_begin.end() - 1);
  for (int q = 0; q < g.P; ++q) {
    g.adj_pair[fill[g.pair_i[q]]] = q;
    g.adj_side[fill[g.pair_i[q]]++] = 0;
    g.adj_pair[fill[g.pair_j[q]]] = q;
    g.adj_side[fill[g.pair_j[q]]++] = 1;
  }
  int max_degree = 0;
  for (int d : g.degree) max_degree = std::max(max_degree, d);
  g.mu_size = std::max(max_degree * g.Lp, g.K * g.Sp);
  return g;
}

// Score tables in the engine's layouts (zero padding).
template <typename T>
struct Tables {
  std::vector<T> theta_s;    // Sp
  std::vector<T> theta;      // K columns of Lp: object unaries
  std::vector<T> star_by_l;  // L columns of Sp: star(., l)
  std::vector<T> star_by_s;  // S columns of Lp: star(s, .)
  std::vector<T> kind_by_b;  // per kind, L columns of Lp: table(., b)
  std::vector<T> kind_by_a;  // per kind, L columns of Lp: table(a, .)
};

template <typename T>
Tables<T> TablesOf(const ScenePotentials& p, const Shape& g) {
  const int S = g.S, L = g.L, K = g.K, Sp = g.Sp, Lp = g.Lp;
  Tables<T> t;
  t.theta_s.assign(Sp, T(0));
  for (int s = 0; s < S; ++s) t.theta_s[s] = static_cast<T>(p.scene(s));
  t.theta.assign(static_cast<size_t>(K) * Lp, T(0));
  for (int i = 0; i < K; ++i)
    for (int l = 0; l < L; ++l) t.theta[i * Lp + l] = static_cast<T>(p.objects(l, i));
  if (g.star) {
    t.star_by_l.assign(static_cast<size_t>(L) * Sp, T(0));
    t.star_by_s.assign(static_cast<size_t>(S) * Lp, T(0));
    for (int l = 0; l < L; ++l)
      for (int s = 0; s < S; ++s) {
        t.star_by_l[l * Sp + s] = static_cast<T>(p.star(s, l));
        t.star_by_s[s * Lp + l] = static_cast<T>(p.star(s, l));
      }
  }
  const size_t kind_size = static_cast<size_t>(L) * Lp;
  t.kind_by_b.assign(p.pair_kinds.size() * kind_size, T(0));
  t.kind_by_a.assign(p.pair_kinds.size() * kind_size, T(0));
  for (size_t k = 0; k < p.pair_kinds.size(); ++k)
    for (int b = 0; b < L; ++b)
      for (int a = 0; a < L; ++a) {
        t.kind_by_b[k * kind_size + b * Lp + a] = static_cast<T>(p.pair_kinds[k](a, b));
        t.kind_by_a[k * kind_size + a * Lp + b] = static_cast<T>(p.pair_kinds[k](a, b));
      }
  return t;
}

// The dual variables d_{a->v}: the factor's reparameterised table is theta_a - sum_v d_{a->v},
// the node's is theta_v + sum_a d_{a->v}.
template <typename T>
struct Messages {
  std::vector<T> star_to_s;    // K columns of Sp
  std::vector<T> star_to_obj;  // K columns of Lp
  std::vector<T> pair_to_i;    // P columns of Lp
  std::vector<T> pair_to_j;    // P columns of Lp
};

template <typename T>
Messages<T> ZeroMessages(const Shape& g) {
  Messages<T> m;
  m.star_to_s.assign(static_cast<size_t>(g.K) * g.Sp, T(0));
  m.star_to_obj.assign(static_cast<size_t>(g.K) * g.Lp, T(0));
  m.pair_to_i.assign(static_cast<size_t>(g.P) * g.Lp, T(0));
  m.pair_to_j.assign(static_cast<size_t>(g.P) * g.Lp, T(0));
  return m;
}

template <typename To, typename From>
Messages<To> Convert(const Messages<From>& m) {
  auto cast = [](const std::vector<From>& v) { return std::vector<To>(v.begin(), v.end()); };
  return {cast(m.star_to_s), cast(m.star_to_obj), cast(m.pair_to_i), cast(m.pair_to_j)};
}

// The labels each variable may still take (all of them at the root; restricted in branches).
struct Domains {
  std::vector<int> scene;
  std::vector<std::vector<int>> objects;
};

Domains FullDomains(const Shape& g) {
  Domains d;
  for (int s = 0; s < g.S; ++s) d.scene.push_back(s);
  std::vector<int> all;
  for (int l = 0; l < g.L; ++l) all.push_back(l);
  d.objects.assign(g.K, all);
  return d;
}

// 16 bytes of T as one GCC/Clang vector (SSE2 on every x86-64; NEON on arm64).
// The max-plus kernel, the inner loop of every sweep and bound:
//   out[a] = max over k in `rows` of columns[k * len + a] - msg[k],  a in [0, len),
// len a multiple of kLanes. Vectorised over a with up to 32 outputs held in registers across
// the rows. Only subtraction and maximum are used, lane by lane, so every variant (AVX2, SSE2,
// scalar) returns bit-identical results.
template <typename T>
void MaxPlusScalar(const T* columns, int len, const std::vector<int>& rows, const T* msg, T* out) {
  for (int a = 0; a < len; ++a) out[a] = columns[static_cast<size_t>(rows[0]) * len + a] - msg[rows[0]];
  for (size_t r = 1; r < rows.size(); ++r) {
    const T* c = columns + static_cast<size_t>(rows[r]) * len;
    const T d = msg[rows[r]];
    for (int a = 0; a < len; ++a) out[a] = out[a] > c[a] - d ? out[a] : c[a] - d;
  }
}

#if defined(__x86_64__) && defined(__SSE2__)
#define HS_CRF_X86_KERNELS 1

template <int kBlocks>
__attribute__((target("avx2"))) void MaxPlusAvx2Chunk(const float* columns, int len,
                                                      const std::vector<int>& rows,
                                                      const float* msg, float* out) {
  __m256 acc[kBlocks];
  const float* c = columns + static_cast<size_t>(rows[0]) * len;
  __m256 d = _mm256_set1_ps(msg[rows[0]]);
  for (int b = 0; b < kBlocks; ++b) acc[b] = _mm256_sub_ps(_mm256_loadu_ps(c + 8 * b), d);
  for (size_t r = 1; r < rows.size(); ++r) {
    c = columns + static_cast<size_t>(rows[r]) * len;
    d = _mm256_set1_ps(msg[rows[r]]);
    for (int b = 0; b < kBlocks; ++b)
      acc[b] = _mm256_max_ps(acc[b], _mm256_sub_ps(_mm256_loadu_ps(c + 8 * b), d));
  }
  for (int b = 0; b < kBlocks; ++b) _mm256_storeu_ps(out + 8 * b, acc[b]);
}

__attribute__((target("avx2"))) void MaxPlusAvx2(const float* columns, int len,
                                                 const std::vector<int>& rows, const float* msg,
                                                 float* out) {
  for (int a0 = 0; a0 < len; a0 += 32) {
    switch (std::min(4, (len - a0) / 8)) {
      case 1: MaxPlusAvx2Chunk<1>(columns + a0, len, rows, msg, out + a0); break;
      case 2: MaxPlusAvx2Chunk<2>(columns + a0, len, rows, msg, out + a0); break;
      case 3: MaxPlusAvx2Chunk<3>(columns + a0, len, rows, msg, out + a0); break;
      default: MaxPlusAvx2Chunk<4>(columns + a0, len, rows, msg, out + a0); break;
    }
  }
}

// SSE2: 4 floats or 2 doubles per register, up to 8 registers of outputs per pass over the rows.
inline __m128 Sub(__m128 a, __m128 b) { return _mm_sub_ps(a, b); }
inline __m128d Sub(__m128d a, __m128d b) { return _mm_sub_pd(a, b); }
inline __m128 Max(__m128 a, __m128 b) { return _mm_max_ps(a, b); }
inline __m128d Max(__m128d a, __m128d b) { return _mm_max_pd(a, b); }
inline __m128 Load(const float* p) { return _mm_loadu_ps(p); }
inline __m128d Load(const double* p) { return _mm_loadu_pd(p); }
inline void Store(float* p, __m128 v) { _mm_storeu_ps(p, v); }
inline void Store(double* p, __m128d v) { _mm_storeu_pd(p, v); }
inline __m128 Broadcast(float x) { return _mm_set1_ps(x); }
inline __m128d Broadcast(double x) { return _mm_set1_pd(x); }

template <int kBlocks, typename T>
void MaxPlusSse2Chunk(const T* columns, int len, const std::vector<int>& rows, const T* msg,
                      T* out) {
  constexpr int kWidth = 16 / sizeof(T);
  decltype(Load(columns)) acc[kBlocks];
  const T* c = columns + static_cast<size_t>(rows[0]) * len;
  auto d = Broadcast(msg[rows[0]]);
  for (int b = 0; b < kBlocks; ++b) acc[b] = Sub(Load(c + kWidth * b), d);
  for (size_t r = 1; r < rows.size(); ++r) {
    c = columns + static_cast<size_t>(rows[r]) * len;
    d = Broadcast(msg[rows[r]]);
    for (int b = 0; b < kBlocks; ++b) acc[b] = Max(acc[b], Sub(Load(c + kWidth * b), d));
  }
  for (int b = 0; b < kBlocks; ++b) Store(out + kWidth * b, acc[b]);
}

template <typename T>
void MaxPlusSse2(const T* columns, int len, const std::vector<int>& rows, const T* msg, T* out) {
  constexpr int kWidth = 16 / sizeof(T);
  static_assert(kLanes % (2 * kWidth) == 0);
  for (int a0 = 0; a0 < len; a0 += 8 * kWidth) {
    switch (std::min(4, (len - a0) / (2 * kWidth))) {
      case 1: MaxPlusSse2Chunk<2>(columns + a0, len, rows, msg, out + a0); break;
      case 2: MaxPlusSse2Chunk<4>(columns + a0, len, rows, msg, out + a0); break;
      case 3: MaxPlusSse2Chunk<6>(columns + a0, len, rows, msg, out + a0); break;
      default: MaxPlusSse2Chunk<8>(columns + a0, len, rows, msg, out + a0); break;
    }
  }
}
#endif

void MaxPlus(const float* columns, int len, const std::vector<int>& rows, const float* msg,
             float* out) {
#if HS_CRF_X86_KERNELS
  static const bool avx2 = __builtin_cpu_supports("avx2");
  if (avx2) return MaxPlusAvx2(columns, len, rows, msg, out);
  return MaxPlusSse2(columns, len, rows, msg, out);
#else
  return MaxPlusScalar(columns, len, rows, msg, out);
#endif
}

void MaxPlus(const double* columns, int len, const std::vector<int>& rows, const double* msg,
             double* out) {
#if HS_CRF_X86_KERNELS
  return MaxPlusSse2(columns, len, rows, msg, out);
#else
  return MaxPlusScalar(columns, len, rows, msg, out);
#endif
}

template <typename T>
T MaxOver(const T* values, const std::vector<int>& labels) {
  T best = values[labels[0]];
  for (int l : labels) best = std::max(best, values[l]);
  return best;
}

template <typename T>
int ArgmaxOver(const T* values, const std::vector<int>& labels) {
  int best = labels[0];
  for (int l : labels)
    if (values[l] > values[best]) best = l;
  return best;
}

// Node beliefs of the last sweep: theta_v + sum of the max-marginals of the factors at v.
template <typename T>
struct Beliefs {
  std::vector<T> objects;  // K columns of Lp
  std::vector<T> scene;    // Sp
  std::vector<T> mu;       // scratch
};

template <typename T>
Beliefs<T> BeliefsFor(const Shape& g) {
  Beliefs<T> b;
  b.objects.assign(static_cast<size_t>(g.K) * g.Lp, T(0));
  b.scene.assign(g.Sp, T(0));
  b.mu.assign(std::max(g.mu_size, 1), T(0));
  return b;
}

// One MPLP sweep, y_0 .. y_{K-1} then s: at each node, the max-marginals of its factors are
// computed, summed with its unary into the belief, and (with `update`) every factor's message is
// reset so that its max-marginal becomes belief / degree. Returns the dual value the updated
// messages give, as the engine's arithmetic sees it: after a node's update its own term is 0 and
// every factor it updated last has max = max(belief) / degree. Without `update`, only the beliefs
// are computed (from the current messages, for every node).
template <typename T>
double Sweep(const Shape& g, const Tables<T>& t, const Domains& d, bool update, Messages<T>& m,
             Beliefs<T>& b) {
  const int Lp = g.Lp, Sp = g.Sp, L = g.L;
  const size_t kind_size = static_cast<size_t>(L) * Lp;
  double estimate = 0;
  T* mu = b.mu.data();
  for (int i = 0; i < g.K; ++i) {
    T* node = &b.objects[static_cast<size_t>(i) * Lp];
    const T* theta = &t.theta[static_cast<size_t>(i) * Lp];
    std::copy(theta, theta + Lp, node);
    const int degree = g.degree[i];
    if (degree == 0) {
      estimate += MaxOver(node, d.objects[i]);
      continue;
    }
    int k = 0;
    if (g.star) MaxPlus(t.star_by_s.data(), Lp, d.scene, &m.star_to_s[i * Sp], mu + Lp * k++);
    for (int e = g.adj_begin[i]; e < g.adj_begin[i + 1]; ++e, ++k) {
      const int q = g.adj_pair[e];
      const size_t kind = static_cast<size_t>(g.pair_kind[q]) * kind_size;
      if (g.adj_side[e] == 0)
        MaxPlus(&t.kind_by_b[kind], Lp, d.objects[g.pair_j[q]], &m.pair_to_j[q * Lp], mu + Lp * k);
      else
        MaxPlus(&t.kind_by_a[kind], Lp, d.objects[g.pair_i[q]], &m.pair_to_i[q * Lp], mu + Lp * k);
    }
    for (int f = 0; f < degree; ++f)
      for (int a = 0; a < Lp; ++a) node[a] += mu[f * Lp + a];
    if (update) {
      const T share = T(1) / static_cast<T>(degree);
      auto reset = [&](const T* in, T* out) {
        for (int a = 0; a < Lp; ++a) out[a] = in[a] - node[a] * share;
      };
      k = 0;
      if (g.star) reset(mu + Lp * k++, &m.star_to_obj[i * Lp]);
      for (int e = g.adj_begin[i]; e < g.adj_begin[i + 1]; ++e, ++k) {
        const int q = g.adj_pair[e];
        reset(mu + Lp * k, g.adj_side[e] == 0 ? &m.pair_to_i[q * Lp] : &m.pair_to_j[q * Lp]);
      }
      estimate += static_cast<double>(MaxOver(node, d.objects[i])) * g.closing[i] / degree;
    }
  }
  T* node = b.scene.data();
  std::copy(t.theta_s.begin(), t.theta_s.end(), node);
  if (g.star && g.K > 0) {
    for (int i = 0; i < g.K; ++i)
      MaxPlus(t.star_by_l.data(), Sp, d.objects[i], &m.star_to_obj[i * Lp], mu + Sp * i);
    for (int i = 0; i < g.K; ++i)
      for (int s = 0; s < Sp; ++s) node[s] += mu[Sp * i + s];
    if (update) {
      const T share = T(1) / static_cast<T>(g.K);
      for (int i = 0; i < g.K; ++i)
        for (int s = 0; s < Sp; ++s) m.star_to_s[i * Sp + s] = mu[Sp * i + s] - node[s] * share;
    }
  }
  estimate += MaxOver(node, d.scene);
  return estimate;
}

// The dual bound D of the messages over the domains, in double from the double tables: a valid
// upper bound on the maximum score over the domains for any messages.
double DualBound(const Shape& g, const Tables<double>& t, const Domains& d,
                 const Messages<double>& m, std::vector<double>& scratch) {
  const int Lp = g.Lp, Sp = g.Sp;
  const size_t kind_size = static_cast<size_t>(g.L) * Lp;
  double bound = 0;
  double* v = scratch.data();
  for (int i = 0; i < g.K; ++i) {
    const double* theta = &t.theta[static_cast<size_t>(i) * Lp];
    std::copy(theta, theta + Lp, v);
    if (g.star)
      for (int a = 0; a < Lp; ++a) v[a] += m.star_to_obj[i * Lp + a];
    for (int e = g.adj_begin[i]; e < g.adj_begin[i + 1]; ++e) {
      const int q = g.adj_pair[e];
      const double* in = g.adj_side[e] == 0 ? &m.pair_to_i[q * Lp] : &m.pair_to_j[q * Lp];
      for (int a = 0; a < Lp; ++a) v[a] += in[a];
    }
    bound += MaxOver(v, d.objects[i]);
  }
  std::copy(t.theta_s.begin(), t.theta_s.end(), v);
  if (g.star)
    for (int i = 0; i < g.K; ++i)
      for (int s = 0; s < Sp; ++s) v[s] += m.star_to_s[i * Sp + s];
  bound += MaxOver(v, d.scene);
  if (g.star)
    for (int i = 0; i < g.K; ++i) {
      MaxPlus(t.star_by_s.data(), Lp, d.scene, &m.star_to_s[i * Sp], v);
      for (int a = 0; a < Lp; ++a) v[a] -= m.star_to_obj[i * Lp + a];
      bound += MaxOver(v, d.objects[i]);
    }
  for (int q = 0; q < g.P; ++q) {
    const size_t kind = static_cast<size_t>(g.pair_kind[q]) * kind_size;
    MaxPlus(&t.kind_by_b[kind], Lp, d.objects[g.pair_j[q]], &m.pair_to_j[q * Lp], v);
    for (int a = 0; a < Lp; ++a) v[a] -= m.pair_to_i[q * Lp + a];
    bound += MaxOver(v, d.objects[g.pair_i[q]]);
  }
  return bound;
}

// ICM on the exact score: each object, then the scene, moves to its best label given the rest
// (strict improvements only), for up to `passes` passes or until nothing moves. The gains of all
// labels of a variable are summed as columns of the double tables.
void LocalSearch(const Shape& g, const Tables<double>& t, int passes, Labeling& x,
                 std::vector<double>& gain) {
  const int Lp = g.Lp, Sp = g.Sp;
  const size_t kind_size = static_cast<size_t>(g.L) * Lp;
  auto add = [&](const double* column, int len) {
    for (int a = 0; a < len; ++a) gain[a] += column[a];
  };
  auto move = [&](int size, int* label) {
    int best = *label;
    for (int l = 0; l < size; ++l)
      if (gain[l] > gain[best]) best = l;
    const bool moved = best != *label;
    *label = best;
    return moved;
  };
  for (int pass = 0; pass < passes; ++pass) {
    bool moved = false;
    for (int i = 0; i < g.K; ++i) {
      std::copy_n(&t.theta[static_cast<size_t>(i) * Lp], Lp, gain.begin());
      if (g.star) add(&t.star_by_s[static_cast<size_t>(x.scene) * Lp], Lp);
      for (int e = g.adj_begin[i]; e < g.adj_begin[i + 1]; ++e) {
        const int q = g.adj_pair[e];
        const size_t kind = static_cast<size_t>(g.pair_kind[q]) * kind_size;
        if (g.adj_side[e] == 0)
          add(&t.kind_by_b[kind + static_cast<size_t>(x.objects[g.pair_j[q]]) * Lp], Lp);
        else
          add(&t.kind_by_a[kind + static_cast<size_t>(x.objects[g.pair_i[q]]) * Lp], Lp);
      }
      moved |= move(g.L, &x.objects[i]);
    }
    std::copy_n(t.theta_s.begin(), Sp, gain.begin());
    if (g.star)
      for (int i = 0; i < g.K; ++i) add(&t.star_by_l[static_cast<size_t>(x.objects[i]) * Sp], Sp);
    moved |= move(g.S, &x.scene);
    if (!moved) break;
  }
}

// The outcome of solving one branch (or the root).
struct NodeSolve {
  double bound = kInf;          // valid upper bound on the score over the branch's domains
  bool closed = false;          // bound - best score <= tolerance
  Messages<double> messages;    // the final messages (warm start for children)
  Beliefs<double> beliefs;      // node beliefs of the last sweep
};

class Solver {
 public:
  Solver(const ScenePotentials& p, const MapOptions& options)
      : p_(p),
        options_(options),
        g_(ShapeOf(p)),
        float_tables_(TablesOf<float>(p, g_)),
        double_tables_(TablesOf<double>(p, g_)),
        float_beliefs_(BeliefsFor<float>(g_)),
        scratch_(std::max(std::max(g_.Lp, g_.Sp), 1), 0.0) {}

  MapResult Solve();

 private:
  // The certificate's absolute tolerance at the best score so far (nothing closes before a score).
  double Tolerance() const { return options_.gap_tolerance * std::max(1.0, std::abs(best_score_)); }
  bool Closes(double bound) const {
    return best_score_ > -kInf && bound - best_score_ <= Tolerance();
  }

  double Bound(const Domains& d, const Messages<double>& m) {
    return DualBound(g_, double_tables_, d, m, scratch_);
  }

  template <typename T>
  void Decode(const Domains& d, const Beliefs<T>& b) {
    Labeling x;
    x.scene = ArgmaxOver(b.scene.data(), d.scene);
    x.objects.resize(g_.K);
    for (int i = 0; i < g_.K; ++i)
      x.objects[i] = ArgmaxOver(&b.objects[static_cast<size_t>(i) * g_.Lp], d.objects[i]);
    LocalSearch(g_, double_tables_, options_.local_search_passes, x, scratch_);
    const double score = ScoreOf(p_, x);
    if (score > best_score_) best_score_ = score, best_ = std::move(x);
  }

  // Sweeps until the engine's own dual estimate is within `slack` * max(1, |best score|) of
  // closing (returns true), the dual plateaus, or `budget` sweeps are spent. Decodes on the first
  // sweep and every decode_every after it, and on the last.
  template <typename T>
  bool SweepUntil(const Tables<T>& t, const Domains& d, int budget, double slack, Messages<T>& m,
                  Beliefs<T>& b, int* used) {
    const int every = std::max(1, options_.decode_every);
    const int plateau = std::max(1, options_.plateau_sweeps);
    std::vector<double> history;
    bool decoded = false;
    for (int sweep = 0; sweep < budget; ++sweep) {
      const double estimate = Sweep(g_, t, d, /*update=*/true, m, b);
      ++sweeps_;
      ++*used;
      decoded = sweep % every == 0;
      if (decoded) Decode(d, b);
      if (decoded && estimate - best_score_ <=
                         Tolerance() + slack * std::max(1.0, std::abs(best_score_)))
        return true;
      history.push_back(estimate);
      const int n = static_cast<int>(history.size());
      if (n > plateau) {
        const double drop = history[n - 1 - plateau] - estimate;
        if (drop < options_.plateau_tolerance * std::max(1.0, std::abs(estimate)) ||
            drop < options_.stall_fraction * (estimate - best_score_))
          break;
      }
    }
    if (*used > 0 && !decoded) Decode(d, b);
    return false;
  }

  NodeSolve SolveNode(const Domains& d, Messages<double> start, double inherited);
  std::vector<Domains> Branch(const Domains& d, const Beliefs<double>& b) const;

  const ScenePotentials& p_;
  const MapOptions& options_;
  const Shape g_;
  const Tables<float> float_tables_;
  const Tables<double> double_tables_;
  Beliefs<float> float_beliefs_;
  std::vector<double> scratch_;
  Labeling best_;
  double best_score_ = -kInf;
  int sweeps_ = 0;
};

// Float sweeps until the float dual says the branch is about to close (or stalls); then double
// sweeps, whose bound is exact enough to certify at gap_tolerance; the bound is evaluated in
// double from whichever messages were reached.
NodeSolve Solver::SolveNode(const Domains& d, Messages<double> start, double inherited) {
  NodeSolve out;
  out.bound = inherited;
  out.beliefs = BeliefsFor<double>(g_);
  int used = 0;
  const int budget = std::max(0, options_.max_sweeps);
  // Float arithmetic leaves noise of about deg * 2^-24 * |belief| in each node's term.
  constexpr double kFloatSlack = 1e-5;
  Messages<float> fm = Convert<float>(start);
  const bool near = SweepUntil(float_tables_, d, budget, kFloatSlack, fm, float_beliefs_, &used);
  out.messages = Convert<double>(fm);
  out.beliefs.objects.assign(float_beliefs_.objects.begin(), float_beliefs_.objects.end());
  out.beliefs.scene.assign(float_beliefs_.scene.begin(), float_beliefs_.scene.end());
  out.bound = std::min(out.bound, Bound(d, out.messages));
  if (!Closes(out.bound) && near) {
    SweepUntil(double_tables_, d, budget - used, 0.0, out.messages, out.beliefs, &used);
    out.bound = std::min(out.bound, Bound(d, out.messages));
  }
  if (used == 0) {
    Sweep(g_, double_tables_, d, /*update=*/false, out.messages, out.beliefs);
    Decode(d, out.beliefs);
  }
  out.closed = Closes(out.bound);
  return out;
}

// Children of an open branch: one per scene label (best belief first) while the scene is free
// and tied to the objects; else the object with the smallest top-two belief gap, split into
// {its best label} and {the others}. Empty when no variable is left to split.
std::vector<Domains> Solver::Branch(const Domains& d, const Beliefs<double>& b) const {
  std::vector<Domains> children;
  if (g_.star && g_.K > 0 && d.scene.size() > 1) {
    std::vector<int> order = d.scene;
    std::stable_sort(order.begin(), order.end(),
                     [&](int u, int v) { return b.scene[u] > b.scene[v]; });
    for (int s : order) {
      children.push_back(d);
      children.back().scene = {s};
    }
    return children;
  }
  int chosen = -1;
  double chosen_gap = kInf;
  for (int i = 0; i < g_.K; ++i) {
    if (d.objects[i].size() < 2 || g_.degree[i] == 0) continue;
    const double* belief = &b.objects[static_cast<size_t>(i) * g_.Lp];
    const int top = ArgmaxOver(belief, d.objects[i]);
    double second = -kInf;
    for (int l : d.objects[i])
      if (l != top) second = std::max(second, belief[l]);
    if (belief[top] - second < chosen_gap) chosen_gap = belief[top] - second, chosen = i;
  }
  if (chosen < 0) return children;
  const double* belief = &b.objects[static_cast<size_t>(chosen) * g_.Lp];
  const int top = ArgmaxOver(belief, d.objects[chosen]);
  children.push_back(d);
  children.back().objects[chosen] = {top};
  children.push_back(d);
  std::vector<int>& rest = children.back().objects[chosen];
  rest.erase(std::find(rest.begin(), rest.end(), top));
  return children;
}

MapResult Solver::Solve() {
  MapResult result;
  const Domains full = FullDomains(g_);
  NodeSolve root = SolveNode(full, ZeroMessages<double>(g_), kInf);
  result.root_bound = root.bound;
  result.root_certified = root.closed;
  {
    Beliefs<double> exact = BeliefsFor<double>(g_);
    Sweep(g_, double_tables_, full, /*update=*/false, root.messages, exact);
    result.object_max_marginals.resize(g_.L, g_.K);
    for (int i = 0; i < g_.K; ++i)
      for (int l = 0; l < g_.L; ++l)
        result.object_max_marginals(l, i) = exact.objects[static_cast<size_t>(i) * g_.Lp + l];
    result.scene_max_marginals.resize(g_.S);
    for (int s = 0; s < g_.S; ++s) result.scene_max_marginals(s) = exact.scene[s];
  }

  double bound = root.bound;
  if (!root.closed && options_.branch) {
    // Best-first: the open branch with the highest bound next (ties: the earliest created).
    struct Open {
      double bound;
      int id;
      Domains domains;
      Messages<double> messages;
    };
    auto lower = [](const Open& u, const Open& v) {
      return u.bound != v.bound ? u.bound < v.bound : u.id > v.id;
    };
    std::priority_queue<Open, std::vector<Open>, decltype(lower)> open(lower);
    double closed_max = -kInf;  // max bound over the closed leaves
    int next_id = 0;
    auto expand = [&](const Domains& d, const NodeSolve& node) {
      std::vector<Domains> children = Branch(d, node.beliefs);
      if (children.empty() ||
          result.branch_nodes + static_cast<int>(children.size()) > options_.max_branch_nodes)
        return false;
      for (Domains& child : children) {
        ++result.branch_nodes;
        const double child_bound = std::min(node.bound, Bound(child, node.messages));
        if (Closes(child_bound))
          closed_max = std::max(closed_max, child_bound);
        else
          open.push({child_bound, next_id++, std::move(child), node.messages});
      }
      return true;
    };
    double stuck = -kInf;  // bound of a branch the node cap kept from splitting
    if (!expand(full, root)) stuck = root.bound;
    while (!open.empty() && stuck == -kInf) {
      Open top = open.top();
      open.pop();
      if (Closes(top.bound)) {
        closed_max = std::max(closed_max, top.bound);
        continue;
      }
      NodeSolve node = SolveNode(top.domains, std::move(top.messages), top.bound);
      if (node.closed)
        closed_max = std::max(closed_max, node.bound);
      else if (!expand(top.domains, node))
        stuck = node.bound;
    }
    bound = std::max(closed_max, stuck);
    while (!open.empty()) {
      bound = std::max(bound, open.top().bound);
      open.pop();
    }
  }
  result.labeling = best_;
  result.score = ScoreOf(p_, best_);
  result.bound = bound;
  result.certified = result.bound - result.score <=
                     options_.gap_tolerance * std::max(1.0, std::abs(result.score));
  result.sweeps = sweeps_;
  return result;
}

}  // namespace

MapResult SolveMap(const ScenePotentials& potentials, const MapOptions& options) {
  return Solver(potentials, options).Solve();
}

MapResult BruteForceMap(const ScenePotentials& potentials) {
  const int S = potentials.scene_labels, L = potentials.labels, K = potentials.num_objects();
  MapResult result;
  result.object_max_marginals = Eigen::MatrixXd::Constant(L, K, -kInf);
  result.scene_max_marginals = Eigen::VectorXd::Constant(S, -kInf);
  result.score = -kInf;
  Labeling x;
  x.objects.assign(K, 0);
  while (true) {
    for (x.scene = 0; x.scene < S; ++x.scene) {
      const double score = ScoreOf(potentials, x);
      if (score > result.score) result.score = score, result.labeling = x;
      result.scene_max_marginals(x.scene) = std::max(result.scene_max_marginals(x.scene), score);
      for (int i = 0; i < K; ++i)
        result.object_max_marginals(x.objects[i], i) =
            std::max(result.object_max_marginals(x.objects[i], i), score);
    }
    int i = 0;
    while (i < K && ++x.objects[i] == L) x.objects[i++] = 0;
    if (i == K) break;
  }
  result.bound = result.score;
  result.certified = true;
  result.root_bound = result.score;
  result.root_certified = true;
  return result;
}

}  // namespace hs::crf
