#include "lib/crf/scene_graph.h"

#include <gtest/gtest.h>

#include "tests/crf/random_graph.h"

namespace hs::crf {
namespace {

TEST(SceneGraph, ScoreIsWeightsDotFeatures) {
  testing::RandomGraphSpec spec;
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    const SceneGraph g = testing::RandomGraph(spec, seed);
    ASSERT_TRUE(ValidateGraph(g).ok());
    Eigen::VectorXd w = Eigen::VectorXd::LinSpaced(g.weights, -1.0, 2.0);
    const ScenePotentials p = PotentialsOf(g, w);
    int visited = 0;
    testing::ForEachLabeling(g.scene_labels, g.labels, g.num_objects(), [&](const Labeling& x) {
      EXPECT_NEAR(ScoreOf(p, x), w.dot(FeaturesOf(g, x)), 1e-9);
      ++visited;
    });
    EXPECT_EQ(visited, 3 * 4 * 4 * 4 * 4);
  }
}

TEST(SceneGraph, PairTablesAreOrientedByObjectOrder) {
  SceneGraph g;
  g.weights = 1;
  g.scene_labels = 1;
  g.labels = 2;
  g.scene = Eigen::MatrixXd::Zero(1, 1);
  g.objects = {Eigen::MatrixXd::Zero(1, 2), Eigen::MatrixXd::Zero(1, 2)};
  g.star = Eigen::MatrixXd(1, 0);
  Eigen::MatrixXd kind = Eigen::MatrixXd::Zero(1, 4);
  kind(0, 1 + 0 * 2) = 5.0;  // y_0 = 1, y_1 = 0
  g.pair_kinds = {kind};
  g.pairs = {{0, 1, 0}};
  const ScenePotentials p = PotentialsOf(g, Eigen::VectorXd::Ones(1));
  EXPECT_EQ(ScoreOf(p, Labeling{0, {1, 0}}), 5.0);
  EXPECT_EQ(ScoreOf(p, Labeling{0, {0, 1}}), 0.0);
}

TEST(SceneGraph, ValidateNamesTheBadPart) {
  SceneGraph g = testing::RandomGraph({}, 3);
  g.pairs.push_back({2, 1, 0});
  const Status s = ValidateGraph(g);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("pairs["), std::string::npos) << s.message();
}

}  // namespace
}  // namespace hs::crf
