#include "lib/crf/learning.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "tests/crf/random_graph.h"

namespace hs::crf {
namespace {

using Eigen::VectorXd;

// A random scene with a random truth and, when `loss`, random losses in [0, 1).
TrainingScene RandomScene(const testing::RandomGraphSpec& spec, uint64_t seed, bool loss) {
  TrainingScene s;
  s.graph = testing::RandomGraph(spec, seed);
  std::mt19937_64 rng(seed * 7919 + 13);
  s.truth.scene = static_cast<int>(rng() % spec.scene_labels);
  for (int i = 0; i < spec.objects; ++i) s.truth.objects.push_back(static_cast<int>(rng() % spec.labels));
  if (loss) {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    s.scene_loss.resize(spec.scene_labels);
    for (int x = 0; x < spec.scene_labels; ++x) s.scene_loss[x] = u(rng);
    s.object_loss.resize(spec.labels, spec.objects);
    for (int i = 0; i < spec.objects; ++i)
      for (int l = 0; l < spec.labels; ++l) s.object_loss(l, i) = u(rng);
  }
  return s;
}

VectorXd RandomVector(int n, double scale, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-scale, scale);
  VectorXd v(n);
  for (int k = 0; k < n; ++k) v[k] = u(rng);
  return v;
}

std::vector<std::vector<double>> RandomMessages(const std::vector<TrainingScene>& scenes,
                                                double scale, uint64_t seed) {
  std::vector<std::vector<double>> m;
  for (size_t n = 0; n < scenes.size(); ++n) {
    const VectorXd v = RandomVector(MessageCount(scenes[n].graph), scale, seed + 101 * n);
    m.emplace_back(v.data(), v.data() + v.size());
  }
  return m;
}

// eps * ln sum over every labelling of exp((score + loss) / eps), by enumeration.
double ExactLse(const TrainingScene& s, const VectorXd& w, double eps) {
  const ScenePotentials p = PotentialsOf(s.graph, w);
  std::vector<double> v;
  testing::ForEachLabeling(s.graph.scene_labels, s.graph.labels, s.graph.num_objects(),
                           [&](const Labeling& x) {
                             double e = ScoreOf(p, x);
                             if (s.scene_loss.size() > 0) e += s.scene_loss[x.scene];
                             if (s.object_loss.size() > 0)
                               for (size_t i = 0; i < x.objects.size(); ++i)
                                 e += s.object_loss(x.objects[i], i);
                             v.push_back(e / eps);
                           });
  double m = -std::numeric_limits<double>::infinity();
  for (double e : v) m = std::max(m, e);
  double z = 0;
  for (double e : v) z += std::exp(e - m);
  return eps * (m + std::log(z));
}

// F_n alone: PrimalObjective of one scene minus its message-free terms -w.d + (c/2)|w|^2.
double SceneF(const TrainingScene& s, const LearningOptions& o, const VectorXd& w,
              const std::vector<double>& messages) {
  const double f = PrimalObjective({s}, o, w, {messages}, nullptr);
  return f + w.dot(FeaturesOf(s.graph, s.truth)) - 0.5 * o.c * w.squaredNorm();
}

Labeling BruteForceMap(const SceneGraph& g, const VectorXd& w) {
  const ScenePotentials p = PotentialsOf(g, w);
  Labeling best;
  double best_score = -std::numeric_limits<double>::infinity();
  testing::ForEachLabeling(g.scene_labels, g.labels, g.num_objects(), [&](const Labeling& x) {
    const double e = ScoreOf(p, x);
    if (e > best_score) {
      best_score = e;
      best = x;
    }
  });
  return best;
}

void ExpectNonIncreasing(const std::vector<IterationRecord>& curve) {
  for (size_t k = 1; k < curve.size(); ++k)
    EXPECT_LE(curve[k].objective, curve[k - 1].objective + 1e-12 * std::abs(curve[k - 1].objective))
        << "iteration " << curve[k].iteration;
}

// eps * ln sum exp(v / eps), directly.
double Lse(const std::vector<double>& v, double eps) {
  double m = -std::numeric_limits<double>::infinity();
  for (double e : v) m = std::max(m, e / eps);
  double z = 0;
  for (double e : v) z += std::exp(e / eps - m);
  return eps * (m + std::log(z));
}

// F(w, messages) term by term from the message layout of MessageCount, with a direct
// log-sum-exp per region (no exp tables, no shifts); `underflowing` counts the factors whose
// max-shifted bilinear form would be below 1e-280 (the library's direct fallback).
double NaiveF(const std::vector<TrainingScene>& scenes, const LearningOptions& o, const VectorXd& w,
              const std::vector<std::vector<double>>& messages, int* underflowing) {
  const double eps = o.epsilon;
  double total = 0;
  VectorXd d = VectorXd::Zero(w.size());
  for (size_t n = 0; n < scenes.size(); ++n) {
    const TrainingScene& s = scenes[n];
    const SceneGraph& g = s.graph;
    const ScenePotentials p = PotentialsOf(g, w);
    const int S = g.scene_labels, L = g.labels, K = g.num_objects();
    const double* m = messages[n].data();
    const int Ks = g.has_star() ? K : 0;
    auto star_s = [&](int i) { return m + i * (S + L); };
    auto star_y = [&](int i) { return m + i * (S + L) + S; };
    auto pair_i = [&](int q) { return m + Ks * (S + L) + 2 * q * L; };
    auto pair_j = [&](int q) { return pair_i(q) + L; };
    auto shifted_max = [&](const double* l, int len) {
      double mx = l[0];
      for (int k = 1; k < len; ++k) mx = std::max(mx, l[k]);
      return mx;
    };
    std::vector<double> v;
    for (int x = 0; x < S; ++x) {
      double e = p.scene[x] + (s.scene_loss.size() ? s.scene_loss[x] : 0.0);
      for (int i = 0; i < Ks; ++i) e -= star_s(i)[x];
      v.push_back(e);
    }
    total += Lse(v, eps);
    for (int i = 0; i < K; ++i) {
      v.clear();
      for (int l = 0; l < L; ++l) {
        double e = p.objects(l, i) + (s.object_loss.size() ? s.object_loss(l, i) : 0.0);
        if (i < Ks) e -= star_y(i)[l];
        for (size_t q = 0; q < g.pairs.size(); ++q) {
          if (g.pairs[q].i == i) e -= pair_i(q)[l];
          if (g.pairs[q].j == i) e -= pair_j(q)[l];
        }
        v.push_back(e);
      }
      total += Lse(v, eps);
    }
    auto factor = [&](const Eigen::MatrixXd& theta, const double* lr, const double* lc) {
      v.clear();
      double best = -std::numeric_limits<double>::infinity();
      const double shift = theta.maxCoeff() + shifted_max(lr, theta.rows()) + shifted_max(lc, theta.cols());
      for (int c = 0; c < theta.cols(); ++c)
        for (int r = 0; r < theta.rows(); ++r) {
          v.push_back(theta(r, c) + lr[r] + lc[c]);
          best = std::max(best, v.back());
        }
      if ((best - shift) / eps < std::log(1e-280) + 7) ++*underflowing;
      total += Lse(v, eps);
    };
    for (int i = 0; i < Ks; ++i) factor(p.star, star_s(i), star_y(i));
    for (size_t q = 0; q < g.pairs.size(); ++q) factor(p.pair_kinds[g.pairs[q].kind], pair_i(q), pair_j(q));
    d += FeaturesOf(g, s.truth);
  }
  const double N = static_cast<double>(scenes.size());
  return total / N - w.dot(d / N) + 0.5 * o.c * w.squaredNorm();
}

TEST(CrfLearning, ObjectiveMatchesDirectLogSumExpAlsoWhenProductsUnderflow) {
  testing::RandomGraphSpec spec;
  spec.objects = 4;
  spec.pair_density = 1.0;
  std::vector<TrainingScene> scenes;
  for (uint64_t n = 0; n < 3; ++n) scenes.push_back(RandomScene(spec, 300 + n, true));
  int underflowing = 0;
  for (double eps : {1.0, 0.1, 0.002}) {
    LearningOptions o;
    o.epsilon = eps;
    o.c = 0.3;
    const VectorXd w = RandomVector(spec.weights, 2.0, 17);
    const auto messages = RandomMessages(scenes, 3.0, 23);
    const double naive = NaiveF(scenes, o, w, messages, &underflowing);
    const double f = PrimalObjective(scenes, o, w, messages, nullptr);
    EXPECT_NEAR(f, naive, 1e-12 * std::max(1.0, std::abs(naive))) << "eps " << eps;
    EXPECT_GE(DualityGap(scenes, o, w, messages), -1e-9) << "eps " << eps;
    // The gradient by central differences, here with the smoothing at its smallest.
    VectorXd g;
    PrimalObjective(scenes, o, w, messages, &g);
    const double h = eps < 0.01 ? 1e-7 : 1e-5;
    for (int t = 0; t < spec.weights; ++t) {
      VectorXd wp = w, wm = w;
      wp[t] += h;
      wm[t] -= h;
      const double fd = (PrimalObjective(scenes, o, wp, messages, nullptr) -
                         PrimalObjective(scenes, o, wm, messages, nullptr)) / (2 * h);
      EXPECT_NEAR(g[t], fd, 1e-5 * std::max(1.0, std::abs(fd))) << "eps " << eps << " t " << t;
    }
    // Sweeps stay finite and monotone.
    std::vector<double> m = messages[0];
    double before = PrimalObjective({scenes[0]}, o, w, {m}, nullptr);
    for (int sweep = 0; sweep < 20; ++sweep) {
      SweepMessages(scenes[0], o, w, 1, &m);
      const double after = PrimalObjective({scenes[0]}, o, w, {m}, nullptr);
      ASSERT_TRUE(std::isfinite(after));
      EXPECT_LE(after, before + 1e-12 * std::abs(before)) << "eps " << eps << " sweep " << sweep;
      before = after;
    }
  }
  EXPECT_GT(underflowing, 0);  // the direct fallback was exercised (at eps = 0.002)
}

TEST(CrfLearning, GradientMatchesCentralDifferences) {
  for (double eps : {1.0, 0.1}) {
    for (bool star : {true, false}) {
      for (bool pairs : {true, false}) {
        testing::RandomGraphSpec spec;
        spec.objects = 3;
        spec.star = star;
        spec.pair_kinds = pairs ? 2 : 0;
        spec.pair_density = 1.0;
        std::vector<TrainingScene> scenes;
        for (uint64_t n = 0; n < 3; ++n) scenes.push_back(RandomScene(spec, 40 + n, true));
        LearningOptions o;
        o.epsilon = eps;
        o.c = 0.5;
        const VectorXd w = RandomVector(spec.weights, 1.0, 5);
        const auto messages = RandomMessages(scenes, 1.0, 9);
        VectorXd g;
        PrimalObjective(scenes, o, w, messages, &g);
        ASSERT_EQ(g.size(), spec.weights);
        const double h = 1e-5;
        for (int t = 0; t < spec.weights; ++t) {
          VectorXd wp = w, wm = w;
          wp[t] += h;
          wm[t] -= h;
          const double fd = (PrimalObjective(scenes, o, wp, messages, nullptr) -
                             PrimalObjective(scenes, o, wm, messages, nullptr)) /
                            (2 * h);
          EXPECT_NEAR(g[t], fd, 1e-5 * std::max(1.0, std::abs(fd)))
              << "eps " << eps << " star " << star << " pairs " << pairs << " t " << t;
        }
      }
    }
  }
}

// For fixed w, min over the messages of F_n is max over the local polytope of
// E_b[score + loss] + eps * sum_r H(b_r) with every counting number 1 (the Fenchel dual of the
// block of lse terms). Any distribution p over labellings has locally consistent marginals b,
// and sum_r H(b_r) >= sum_i H(b_i) >= H(p) (factor entropies are >= 0; subadditivity), so the
// relaxed maximum is >= max_p E_p[score + loss] + eps H(p) = eps ln sum_x exp((score + loss) / eps).
// Hence F_n >= the exact lse for every message vector (not only at the minimum), with equality
// when the scene has no factors (independent nodes). Block updates are exact minimisations,
// so F_n never increases along the sweeps.
TEST(CrfLearning, SweepsAreMonotoneAndUpperBoundTheExactLogPartition) {
  for (double eps : {1.0, 0.3}) {
    for (uint64_t seed = 1; seed <= 4; ++seed) {
      testing::RandomGraphSpec spec;
      spec.objects = 4;
      spec.scene_labels = 3;
      spec.labels = 3;
      spec.star = !(seed == 4 && eps != 1.0);  // seed 4 at eps 0.3: pairs only
      spec.pair_density = seed <= 2 ? 0.0 : 0.8;  // seeds 1-2: the star alone, a tree
      const TrainingScene s = RandomScene(spec, seed, /*loss=*/eps != 1.0);
      LearningOptions o;
      o.epsilon = eps;
      const VectorXd w = RandomVector(spec.weights, 1.5, seed + 3);
      const double exact = ExactLse(s, w, eps);
      std::vector<double> m = RandomMessages({s}, 1.0, seed)[0];
      double f = SceneF(s, o, w, m);
      EXPECT_GE(f, exact - 1e-9);
      for (int sweep = 0; sweep < 300; ++sweep) {
        SweepMessages(s, o, w, 1, &m);
        const double next = SceneF(s, o, w, m);
        EXPECT_LE(next, f + 1e-12 * std::abs(f)) << "seed " << seed << " sweep " << sweep;
        EXPECT_GE(next, exact - 1e-9);
        f = next;
      }
      // Converged: one more sweep changes nothing, and the bound is strict (c_r = 1 over-counts).
      std::vector<double> again = m;
      SweepMessages(s, o, w, 1, &again);
      EXPECT_NEAR(SceneF(s, o, w, again), f, 1e-10 * std::max(1.0, std::abs(f)));
      EXPECT_GT(f, exact + 1e-6) << "seed " << seed;
    }
  }
}

TEST(CrfLearning, NoFactorsGivesTheExactLogPartition) {
  testing::RandomGraphSpec spec;
  spec.star = false;
  spec.pair_kinds = 0;
  const TrainingScene s = RandomScene(spec, 3, true);
  for (double eps : {1.0, 0.2}) {
    LearningOptions o;
    o.epsilon = eps;
    const VectorXd w = RandomVector(spec.weights, 1.0, 4);
    EXPECT_NEAR(SceneF(s, o, w, {}), ExactLse(s, w, eps), 1e-10);
  }
}

TEST(CrfLearning, DualityGapIsNonNegative) {
  testing::RandomGraphSpec spec;
  std::vector<TrainingScene> scenes;
  for (uint64_t n = 0; n < 3; ++n) scenes.push_back(RandomScene(spec, 70 + n, true));
  for (double eps : {1.0, 0.1}) {
    LearningOptions o;
    o.epsilon = eps;
    for (uint64_t seed = 1; seed <= 5; ++seed) {
      const VectorXd w = RandomVector(spec.weights, 1.0, seed);
      EXPECT_GE(DualityGap(scenes, o, w, RandomMessages(scenes, 1.0, seed)), -1e-9);
      EXPECT_GE(DualityGap(scenes, o, w, {}), -1e-9);
    }
  }
}

// Scenes whose truth the unaries separate: feature row 0 of the scene and of every object is
// 1 at the true label and 0 elsewhere; the other rows, the star and the pairs are noise in
// [-0.25, 0.25]. Hamming loss, eps = 0.1 and c = 0.001, so that the (smoothed, relaxed) margin
// can grow past the noise: with c = 0.01 and noise 0.5 the regulariser wins on one scene.
TEST(CrfLearning, SeparableProblemReachesZeroTrainingLoss) {
  testing::RandomGraphSpec spec;
  spec.objects = 3;
  spec.scene_labels = 2;
  spec.labels = 3;
  spec.weights = 3;
  spec.scale = 0.25;
  std::vector<TrainingScene> scenes;
  for (uint64_t n = 0; n < 6; ++n) {
    TrainingScene s = RandomScene(spec, 100 + n, false);
    s.graph.scene.row(0).setZero();
    s.graph.scene(0, s.truth.scene) = 1.0;
    for (int i = 0; i < spec.objects; ++i) {
      s.graph.objects[i].row(0).setZero();
      s.graph.objects[i](0, s.truth.objects[i]) = 1.0;
    }
    s.scene_loss = VectorXd::Ones(spec.scene_labels);
    s.scene_loss[s.truth.scene] = 0;
    s.object_loss = Eigen::MatrixXd::Ones(spec.labels, spec.objects);
    for (int i = 0; i < spec.objects; ++i) s.object_loss(s.truth.objects[i], i) = 0;
    scenes.push_back(std::move(s));
  }
  LearningOptions o;
  o.epsilon = 0.1;
  o.c = 0.001;
  o.outer_iterations = 100;
  StatusOr<LearningState> r = LearnWeights(scenes, o, LearningState{});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ExpectNonIncreasing(r->curve);
  for (size_t n = 0; n < scenes.size(); ++n)
    EXPECT_EQ(BruteForceMap(scenes[n].graph, r->weights), scenes[n].truth) << "scene " << n;
  EXPECT_GT(r->weights[0], 0);
}

std::vector<TrainingScene> ResumeScenes(int count) {
  testing::RandomGraphSpec spec;
  spec.objects = 5;
  spec.pair_kinds = 3;
  std::vector<TrainingScene> scenes;
  for (int n = 0; n < count; ++n) scenes.push_back(RandomScene(spec, 200 + n, true));
  return scenes;
}

TEST(CrfLearning, ResumedRunMatchesUninterruptedBitForBit) {
  const std::vector<TrainingScene> scenes = ResumeScenes(4);
  LearningOptions o;
  o.epsilon = 0.5;
  o.c = 0.1;
  o.outer_iterations = 8;
  o.tolerance = 0;
  o.checkpoint_every = 0;
  StatusOr<LearningState> whole = LearnWeights(scenes, o, LearningState{});
  ASSERT_TRUE(whole.ok()) << whole.status().ToString();
  ASSERT_EQ(whole->iteration, 8);
  ExpectNonIncreasing(whole->curve);

  o.checkpoint_every = 2;
  std::vector<LearningState> saved;
  StatusOr<LearningState> with_checkpoints = LearnWeights(
      scenes, o, LearningState{}, [&](const LearningState& s) {
        saved.push_back(s);
        return Status::OK();
      });
  ASSERT_TRUE(with_checkpoints.ok());
  ASSERT_EQ(saved.size(), 4u);  // after 2, 4, 6, 8; the end coincides with 8
  EXPECT_EQ(saved[0].iteration, 2);
  for (int t = 0; t < whole->weights.size(); ++t)
    EXPECT_EQ(with_checkpoints->weights[t], whole->weights[t]);

  for (int k : {0, 1}) {
    StatusOr<LearningState> resumed = LearnWeights(scenes, o, saved[k]);
    ASSERT_TRUE(resumed.ok());
    EXPECT_EQ(resumed->iteration, 8);
    for (int t = 0; t < whole->weights.size(); ++t)
      EXPECT_EQ(resumed->weights[t], whole->weights[t]) << "resumed from " << saved[k].iteration;
    EXPECT_EQ(resumed->curve, whole->curve);
    EXPECT_EQ(resumed->messages, whole->messages);
  }
}

TEST(CrfLearning, ThreadCountDoesNotChangeTheResult) {
  const std::vector<TrainingScene> scenes = ResumeScenes(7);
  LearningOptions o;
  o.epsilon = 1.0;
  o.outer_iterations = 5;
  o.tolerance = 0;
  o.threads = 1;
  StatusOr<LearningState> one = LearnWeights(scenes, o, LearningState{});
  o.threads = 2;
  StatusOr<LearningState> two = LearnWeights(scenes, o, LearningState{});
  ASSERT_TRUE(one.ok() && two.ok());
  for (int t = 0; t < one->weights.size(); ++t) EXPECT_EQ(one->weights[t], two->weights[t]);
  EXPECT_EQ(one->curve, two->curve);
}

TEST(CrfLearning, ConvergesWithAVanishingGap) {
  const std::vector<TrainingScene> scenes = ResumeScenes(5);
  for (double eps : {1.0, 0.1}) {
    LearningOptions o;
    o.epsilon = eps;
    o.outer_iterations = 100;
    o.tolerance = 1e-10;
    StatusOr<LearningState> r = LearnWeights(scenes, o, LearningState{});
    ASSERT_TRUE(r.ok());
    ExpectNonIncreasing(r->curve);
    for (const IterationRecord& rec : r->curve) EXPECT_GE(rec.duality_gap, -1e-9);
    const IterationRecord& last = r->curve.back();
    EXPECT_LT(last.gradient_norm, 1e-4) << "eps " << eps;
    EXPECT_LT(last.duality_gap, 1e-4 * std::max(1.0, std::abs(last.objective))) << "eps " << eps;
    EXPECT_LT(r->curve.back().duality_gap, r->curve.front().duality_gap);
  }
}

TEST(CrfLearning, RejectsBadInput) {
  std::vector<TrainingScene> scenes = ResumeScenes(2);
  LearningOptions o;
  o.epsilon = 0;
  EXPECT_TRUE(LearnWeights(scenes, o, LearningState{}).status().IsInvalidArgument());
  o.epsilon = 1;
  scenes[1].truth.objects.pop_back();
  const Status s = LearnWeights(scenes, o, LearningState{}).status();
  EXPECT_TRUE(s.IsInvalidArgument());
  EXPECT_NE(s.message().find("scenes[1].truth"), std::string::npos) << s.message();
  scenes = ResumeScenes(2);
  LearningState bad;
  bad.messages = {{1.0}, {}};
  EXPECT_TRUE(LearnWeights(scenes, o, bad).status().IsInvalidArgument());
}

}  // namespace
}  // namespace hs::crf
