#include "lib/crf/map_inference.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "tests/crf/random_graph.h"

namespace hs::crf {
namespace {

double Tolerance(double score) { return 1e-9 * std::max(1.0, std::abs(score)); }

// A brute-forceable random scene: sizes, pair density, feature scale, pair strength and star vary
// with the seed; a quarter of the scenes have anti-Potts ("neighbours differ") pair tables, which
// are frustrated on every odd cycle and far from submodular.
ScenePotentials RandomScene(uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto pick = [&](std::initializer_list<double> values) {
    return *(values.begin() + rng() % values.size());
  };
  testing::RandomGraphSpec spec;
  spec.scene_labels = static_cast<int>(pick({1, 2, 3, 4}));
  spec.labels = static_cast<int>(pick({2, 3, 4, 5}));
  spec.objects = static_cast<int>(rng() % 7);
  while (spec.objects > 0 &&
         spec.scene_labels * std::pow(spec.labels, spec.objects) > 20000)
    --spec.objects;
  spec.weights = static_cast<int>(pick({1, 3, 5}));
  spec.pair_kinds = static_cast<int>(pick({1, 2, 3}));
  spec.pair_density = pick({0.3, 0.6, 1.0});
  spec.star = rng() % 4 != 0;
  spec.scale = pick({0.1, 1.0, 10.0});
  const SceneGraph graph = testing::RandomGraph(spec, seed * 7919 + 13);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::VectorXd w(graph.weights);
  for (int t = 0; t < graph.weights; ++t) w(t) = u(rng);
  ScenePotentials p = PotentialsOf(graph, w);
  const double strength = pick({0.2, 1.0, 4.0});
  const bool frustrated = rng() % 4 == 0;
  for (Eigen::MatrixXd& kind : p.pair_kinds) {
    if (frustrated) {
      for (int b = 0; b < kind.cols(); ++b)
        for (int a = 0; a < kind.rows(); ++a)
          kind(a, b) = (a == b ? -1.0 : 0.0) * spec.scale + 0.1 * spec.scale * u(rng);
    }
    kind *= strength;
  }
  return p;
}

TEST(MapInference, MatchesBruteForceOnRandomScenes) {
  constexpr int kCases = 600;
  int certified = 0, root_tight = 0, branched = 0, max_nodes = 0;
  long total_sweeps = 0;
  for (uint64_t seed = 1; seed <= kCases; ++seed) {
    SCOPED_TRACE(::testing::Message() << "seed " << seed);
    const ScenePotentials p = RandomScene(seed);
    const MapResult exact = BruteForceMap(p);
    const double tol = Tolerance(exact.score);

    const MapResult r = SolveMap(p);
    EXPECT_GE(r.bound, exact.score - tol);
    EXPECT_GE(r.root_bound, exact.score - tol);
    EXPECT_EQ(r.score, ScoreOf(p, r.labeling));
    EXPECT_LE(r.score, exact.score + tol);
    if (r.certified) {
      ++certified;
      EXPECT_NEAR(r.score, exact.score, tol);
    }
    if (r.branch_nodes > 0) ++branched;
    max_nodes = std::max(max_nodes, r.branch_nodes);
    total_sweeps += r.sweeps;

    MapOptions root_only;
    root_only.branch = false;
    const MapResult root = SolveMap(p, root_only);
    EXPECT_GE(root.bound, exact.score - tol);
    EXPECT_EQ(root.branch_nodes, 0);
    EXPECT_EQ(root.certified, root.root_certified);
    if (root.certified) {
      ++root_tight;
      EXPECT_NEAR(root.score, exact.score, tol);
    }
  }
  std::printf("random scenes: %d; root relaxation certified (branch=false): %.1f%%; certified "
              "after branching: %.1f%%; branched %d, max branch nodes %d, mean sweeps %.1f\n",
              kCases, 100.0 * root_tight / kCases, 100.0 * certified / kCases, branched, max_nodes,
              static_cast<double>(total_sweeps) / kCases);
  EXPECT_GE(static_cast<double>(certified) / kCases, 0.95);
}

// Three objects, two labels, "neighbours differ" on every edge: at most two of the three edges
// can be satisfied, while the relaxation satisfies all three with half-integral beliefs.
ScenePotentials FrustratedTriangle() {
  ScenePotentials p;
  p.scene_labels = 1;
  p.labels = 2;
  p.scene = Eigen::VectorXd::Zero(1);
  p.objects.resize(2, 3);
  p.objects << 0.01, 0.02, 0.0, 0.0, 0.0, 0.03;
  p.pair_kinds = {(Eigen::MatrixXd(2, 2) << 0.0, 1.0, 1.0, 0.0).finished()};
  p.pairs = {{0, 1, 0}, {0, 2, 0}, {1, 2, 0}};
  return p;
}

TEST(MapInference, BranchingClosesAFrustratedCycle) {
  const ScenePotentials p = FrustratedTriangle();
  const MapResult exact = BruteForceMap(p);
  MapOptions root_only;
  root_only.branch = false;
  const MapResult root = SolveMap(p, root_only);
  EXPECT_FALSE(root.certified);
  EXPECT_GE(root.bound, 3.0 - 1e-9);  // the LP optimum: every edge satisfied
  const MapResult r = SolveMap(p);
  EXPECT_TRUE(r.certified);
  EXPECT_GT(r.branch_nodes, 0);
  EXPECT_NEAR(r.score, exact.score, 1e-12);
  EXPECT_EQ(r.labeling, exact.labeling);
  EXPECT_LE(r.bound - r.score, 1e-6 * std::max(1.0, std::abs(r.score)));
}

TEST(MapInference, NodeCapReturnsBestFoundUncertifiedWithAValidBound) {
  const ScenePotentials p = FrustratedTriangle();
  MapOptions capped;
  capped.max_branch_nodes = 0;
  const MapResult r = SolveMap(p, capped);
  EXPECT_FALSE(r.certified);
  EXPECT_EQ(r.branch_nodes, 0);
  EXPECT_GE(r.bound, BruteForceMap(p).score);
  EXPECT_EQ(r.score, ScoreOf(p, r.labeling));
}

TEST(MapInference, NoObjects) {
  ScenePotentials p;
  p.scene_labels = 3;
  p.labels = 4;
  p.scene = Eigen::Vector3d(1.0, 5.0, 2.0);
  p.objects.resize(4, 0);
  p.star = Eigen::MatrixXd::Ones(3, 4);
  const MapResult r = SolveMap(p);
  EXPECT_TRUE(r.certified);
  EXPECT_EQ(r.labeling.scene, 1);
  EXPECT_TRUE(r.labeling.objects.empty());
  EXPECT_EQ(r.score, 5.0);
  EXPECT_NEAR(r.bound, 5.0, 1e-12);
  EXPECT_LE(r.sweeps, 1);
  EXPECT_EQ(r.branch_nodes, 0);
  EXPECT_EQ(r.object_max_marginals.cols(), 0);
  ASSERT_EQ(r.scene_max_marginals.size(), 3);
  EXPECT_EQ(r.scene_max_marginals(1), 5.0);
}

TEST(MapInference, NoSceneVariable) {
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    testing::RandomGraphSpec spec;
    spec.scene_labels = 1;
    spec.objects = 5;
    spec.labels = 4;
    const ScenePotentials p =
        PotentialsOf(testing::RandomGraph(spec, seed), Eigen::VectorXd::Ones(spec.weights));
    const MapResult exact = BruteForceMap(p);
    const MapResult r = SolveMap(p);
    EXPECT_TRUE(r.certified) << "seed " << seed;
    EXPECT_EQ(r.labeling.scene, 0);
    EXPECT_NEAR(r.score, exact.score, Tolerance(exact.score)) << "seed " << seed;
  }
}

// Without pairs the graph is a star tree (or no factors at all): exact after one sweep, and with
// the star the scene's max-marginals are the exact ones.
TEST(MapInference, NoPairsIsExactInOneSweep) {
  for (bool star : {true, false})
    for (uint64_t seed = 1; seed <= 20; ++seed) {
      testing::RandomGraphSpec spec;
      spec.scene_labels = 4;
      spec.labels = 5;
      spec.objects = 6;
      spec.pair_density = 0.0;
      spec.star = star;
      const ScenePotentials p =
          PotentialsOf(testing::RandomGraph(spec, seed), Eigen::VectorXd::Ones(spec.weights));
      const MapResult exact = BruteForceMap(p);
      const MapResult r = SolveMap(p);
      SCOPED_TRACE(::testing::Message() << "seed " << seed << " star " << star);
      EXPECT_TRUE(r.certified);
      EXPECT_TRUE(r.root_certified);
      EXPECT_EQ(r.sweeps, 1);
      EXPECT_EQ(r.branch_nodes, 0);
      EXPECT_EQ(r.labeling, exact.labeling);
      for (int s = 0; star && s < p.scene_labels; ++s)  // float messages: ~1e-7 relative
        EXPECT_NEAR(r.scene_max_marginals(s), exact.scene_max_marginals(s),
                    1e-5 * std::max(1.0, std::abs(exact.score)));
    }
}

TEST(MapInference, Deterministic) {
  for (uint64_t seed : {3u, 17u, 40u, 77u}) {
    const ScenePotentials p = RandomScene(seed);
    const MapResult a = SolveMap(p), b = SolveMap(p);
    EXPECT_EQ(a.labeling, b.labeling);
    EXPECT_EQ(a.score, b.score);
    EXPECT_EQ(a.bound, b.bound);
    EXPECT_EQ(a.sweeps, b.sweeps);
    EXPECT_EQ(a.branch_nodes, b.branch_nodes);
    EXPECT_EQ(a.object_max_marginals, b.object_max_marginals);
    EXPECT_EQ(a.scene_max_marginals, b.scene_max_marginals);
  }
}

TEST(MapInference, MaxMarginalShapesAndBruteForceConsistency) {
  const ScenePotentials p = RandomScene(5);
  const MapResult r = SolveMap(p);
  EXPECT_EQ(r.object_max_marginals.rows(), p.labels);
  EXPECT_EQ(r.object_max_marginals.cols(), p.num_objects());
  EXPECT_EQ(r.scene_max_marginals.size(), p.scene_labels);
  const MapResult exact = BruteForceMap(p);
  EXPECT_EQ(exact.score, ScoreOf(p, exact.labeling));
  EXPECT_EQ(exact.scene_max_marginals.maxCoeff(), exact.score);
  for (int i = 0; i < p.num_objects(); ++i)
    EXPECT_EQ(exact.object_max_marginals.col(i).maxCoeff(), exact.score);
}

}  // namespace
}  // namespace hs::crf
