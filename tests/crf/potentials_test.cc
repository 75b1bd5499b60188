#include "lib/crf/potentials.h"

#include <cmath>

#include <gtest/gtest.h>

namespace hs::crf {
namespace {

Cuboid Box(double x, double y, double z, double sx, double sy, double sz, double yaw = 0) {
  Cuboid c;
  c.centre = {x, y, z};
  c.size = {sx, sy, sz};
  c.yaw = yaw;
  return c;
}

TEST(Relations, DirectedHausdorffIsTheFarthestCornerToTheSolid) {
  const Cuboid big = Box(0, 0, 0.5, 2, 2, 1);
  // Inside: every point of the small box is in the big one.
  EXPECT_DOUBLE_EQ(DirectedHausdorff(Box(0, 0, 0.5, 0.5, 0.5, 0.5), big), 0.0);
  // A 0.4 m cube touching the big box's +x face: its far corners are 0.4 m out along x.
  const Cuboid beside = Box(1.2, 0, 0.5, 0.4, 0.4, 0.4);
  EXPECT_NEAR(DirectedHausdorff(beside, big), 0.4, 1e-12);
  // The other way round, the big box's far corners (x = -1) are 2 m from the small one, and
  // 0.8 m off in y, 0.3 m in z (corner (-1, -1, 0) against [1, 1.4] x [-0.2, 0.2] x [0.3, 0.7]).
  EXPECT_NEAR(DirectedHausdorff(big, beside), std::sqrt(2.0 * 2.0 + 0.8 * 0.8 + 0.3 * 0.3), 1e-12);
  EXPECT_TRUE(LiesWithin(beside, big, 0.5));
  EXPECT_FALSE(LiesWithin(big, beside, 0.5));
  // A corner off diagonally: distance by all three axes.
  EXPECT_NEAR(DirectedHausdorff(Box(1.5, 1.5, 1.5, 0, 0, 0), big), std::sqrt(0.25 * 3), 1e-12);
  // Yaw: a box turned 45 degrees sticks its corners out of the same box unturned.
  const Cuboid turned = Box(0, 0, 0.5, 2, 2, 1, M_PI / 4);
  EXPECT_NEAR(DirectedHausdorff(turned, big), std::sqrt(2.0) - 1.0, 1e-12);
}

TEST(Relations, OnTopOfNeedsHeightAndMostOfTheFootprint) {
  const Cuboid table = Box(0, 0, 0.4, 1.2, 0.8, 0.8);          // top at 0.8
  const Cuboid lamp = Box(0.2, 0, 1.0, 0.3, 0.3, 0.4);          // sits on it
  EXPECT_TRUE(OnTopOf(lamp, table, 0.8));
  EXPECT_FALSE(OnTopOf(table, lamp, 0.8));                      // asymmetric
  // Hanging half over the edge: 50% of its footprint inside.
  const Cuboid overhang = Box(0.6, 0, 1.0, 0.3, 0.3, 0.4);
  EXPECT_FALSE(OnTopOf(overhang, table, 0.8));
  EXPECT_TRUE(OnTopOf(overhang, table, 0.45));
  // Beside the table on the floor: not higher.
  EXPECT_FALSE(OnTopOf(Box(0, 0, 0.2, 0.3, 0.3, 0.4), table, 0.8));
}

TEST(ContextTables, HandMadeCountsAreExact) {
  // Classes 1..3, scenes 0..1. Frame A (scene 0): a table (1) with a lamp (2) on top and a
  // chair (3) beside it. Frame B (scene 0): two chairs apart. Frame C (scene 1): a lamp alone.
  const Cuboid table = Box(0, 0, 0.4, 1.2, 0.8, 0.8);
  const Cuboid lamp = Box(0.2, 0, 1.0, 0.3, 0.3, 0.4);
  const Cuboid chair = Box(0.9, 0, 0.45, 0.4, 0.4, 0.9);
  std::vector<TruthFrame> frames = {
      {0, {table, lamp, chair}, {1, 2, 3}},
      {0, {Box(0, 0, 0.45, 0.4, 0.4, 0.9), Box(5, 0, 0.45, 0.4, 0.4, 0.9)}, {3, 3}},
      {1, {lamp}, {2}},
  };
  holiscene::CrfContextConfig config;  // smoothing 1, 0.5 m, 0.8
  auto t = CountContextTables(frames, 3, 2, config);
  ASSERT_TRUE(t.ok()) << t.status().message();
  const int N = 4;
  auto at = [&](const auto& v, int l, int m) { return v.Get(l * N + m); };
  EXPECT_EQ(t->frames(), 3);
  EXPECT_EQ(t->objects(), 6);
  // Scene-object counts: scene 0 holds 1 table, 1 lamp, 3 chairs; scene 1 one lamp.
  EXPECT_EQ(at(t->scene_object_count(), 0, 1), 1);
  EXPECT_EQ(at(t->scene_object_count(), 0, 3), 3);
  EXPECT_EQ(at(t->scene_object_count(), 1, 2), 1);
  EXPECT_DOUBLE_EQ(at(t->scene_object(), 0, 3), (3 + 1.0) / (5 + 3.0));
  EXPECT_DOUBLE_EQ(at(t->scene_object(), 1, 1), (0 + 1.0) / (1 + 3.0));
  EXPECT_DOUBLE_EQ(at(t->scene_object(), 0, 0), 0.0);  // background
  // Object-object: (1, 2), (1, 3), (2, 3) in frame A only; (3, 3) in frame B (two chairs).
  EXPECT_EQ(at(t->object_object_count(), 1, 2), 1);
  EXPECT_EQ(at(t->object_object_count(), 2, 1), 1);
  EXPECT_EQ(at(t->object_object_count(), 3, 3), 1);
  EXPECT_EQ(at(t->object_object_count(), 1, 1), 0);
  EXPECT_EQ(at(t->object_object_count(), 2, 2), 0);  // two lamps never in one frame
  EXPECT_DOUBLE_EQ(at(t->object_object(), 3, 3), (1 + 1.0) / (3 + 2.0));
  // Ordered pairs: A gives 6, B gives 2 ((3,3) twice).
  EXPECT_EQ(at(t->pair_count(), 1, 2), 1);
  EXPECT_EQ(at(t->pair_count(), 3, 3), 2);
  // Close: the lamp lies within 0.5 m of the table (inside its reach: the lamp's top corners are
  // 0.4 m above the table), the table does not lie within 0.5 m of the lamp; the chair lies
  // within 0.5 m of the table? its far corners are 0.5 m beyond x = 0.6, and 0.1 m above: no.
  EXPECT_EQ(at(t->close_to_count(), 2, 1), 1);
  EXPECT_EQ(at(t->close_to_count(), 1, 2), 0);
  EXPECT_EQ(at(t->close_to_count(), 3, 1), 0);
  EXPECT_EQ(at(t->close_to_count(), 3, 3), 0);
  // On top: the lamp (2) on the table (1), counted as on_top_of(1, 2).
  EXPECT_EQ(at(t->on_top_of_count(), 1, 2), 1);
  EXPECT_EQ(at(t->on_top_of_count(), 2, 1), 0);
  // Smoothing toward the average rate: 1 close and 1 on-top pair of 8.
  EXPECT_DOUBLE_EQ(at(t->on_top_of(), 1, 2), (1 + 1.0 / 8) / (1 + 1.0));
  EXPECT_DOUBLE_EQ(at(t->on_top_of(), 2, 1), (0 + 1.0 / 8) / (1 + 1.0));
  EXPECT_DOUBLE_EQ(at(t->close_to(), 1, 1), (0 + 1.0 / 8) / (0 + 1.0));  // never seen: average
  EXPECT_DOUBLE_EQ(at(t->close_to(), 0, 2), 0.0);
}

TEST(ContextTables, RejectsClassesOutOfRange) {
  auto t = CountContextTables({{0, {Box(0, 0, 0, 1, 1, 1)}, {4}}}, 3, 1, {});
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.status().message().find("class 4"), std::string::npos) << t.status().message();
}

holiscene::CrfConfiguration Config(const std::string& on, std::vector<std::string> potentials) {
  holiscene::CrfConfiguration c;
  c.set_name("test");
  c.set_on(on);
  for (const auto& p : potentials) c.add_potentials(p);
  return c;
}

TEST(Configurations, BadConfigsNameTheField) {
  auto unknown = ParseConfiguration(Config("truth", {"segmentation", "colour"}), 1, "crf.configurations[2]");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("crf.configurations[2].potentials[1]"), std::string::npos)
      << unknown.status().message();
  EXPECT_NE(unknown.status().message().find("colour"), std::string::npos);

  holiscene::CrfConfiguration off = Config("truth", {"segmentation"});
  auto* w = off.add_initial_weights();
  w->set_potential("geometry");
  w->set_value(2);
  auto weight_off = ParseConfiguration(off, 1, "crf.configurations[0]");
  ASSERT_FALSE(weight_off.ok());
  EXPECT_NE(weight_off.status().message().find("crf.configurations[0].initial_weights[0].potential"),
            std::string::npos)
      << weight_off.status().message();

  auto rank_on_truth = ParseConfiguration(Config("truth", {"ranking"}), 1, "c");
  ASSERT_FALSE(rank_on_truth.ok());
  EXPECT_NE(rank_on_truth.status().message().find("c.potentials[0]"), std::string::npos);
  auto bad_on = ParseConfiguration(Config("boxes", {"geometry"}), 1, "c");
  ASSERT_FALSE(bad_on.ok());
  EXPECT_NE(bad_on.status().message().find("c.on"), std::string::npos);
}

TEST(Configurations, BuiltInSetHasThePapersRows) {
  holiscene::CrfConfig crf;
  auto all = ConfigurationsOf(crf);
  ASSERT_TRUE(all.ok()) << all.status().message();
  ASSERT_EQ(all->size(), 19u);
  int truth = 0;
  for (const Configuration& c : *all) truth += !c.on_candidates;
  EXPECT_EQ(truth, 14);
  EXPECT_EQ((*all)[0].name, "scene appearance only");
  EXPECT_FALSE((*all)[0].HasObjectVariables());
  EXPECT_EQ((*all)[13].name, "all combined");
  EXPECT_EQ((*all)[13].potentials.size(), 7u);  // scene, seg, geo, so, oo, close, top
  EXPECT_FALSE((*all)[3].HasSceneVariable());   // seg. + geo.
  // On candidates the background bias comes with the object potentials, and every row has a
  // bias per class; the truth rows (the paper's Table 1) have none.
  EXPECT_TRUE((*all)[14].Has(Potential::kBackground));
  for (const Configuration& c : *all) {
    EXPECT_EQ(c.class_bias, c.on_candidates) << c.name;
    EXPECT_EQ(c.class_unaries, c.on_candidates) << c.name;
  }
  // The paper's row names: "app." = segmentation + scene appearance, "unaries" all three.
  EXPECT_TRUE((*all)[4].Has(Potential::kScene));  // app. + scene-obj
  EXPECT_TRUE((*all)[4].Has(Potential::kSegmentation));
  EXPECT_FALSE((*all)[4].Has(Potential::kGeometry));
  EXPECT_TRUE((*all)[7].Has(Potential::kGeometry));  // unaries + scene-obj
}

TEST(SceneGraphBuilder, RankingThresholdAndBackgroundEntries) {
  holiscene::CrfContextConfig context;
  const Cuboid table = Box(0, 0, 0.4, 1.2, 0.8, 0.8);
  const Cuboid lamp = Box(0.2, 0, 1.0, 0.3, 0.3, 0.4);
  auto tables = CountContextTables({{0, {table, lamp}, {1, 2}}}, 2, 1, context);
  ASSERT_TRUE(tables.ok());
  auto config = ParseConfiguration(
      Config("candidates", {"ranking", "segmentation", "geometry", "scene-object", "on-top-of"}), 1, "c");
  ASSERT_TRUE(config.ok()) << config.status().message();
  SceneInput input;
  input.scene_potential = {0.7};
  input.objects = {{table, {0.2f, 0.5f, 0.3f}, {1.5f, -1.0f}, 0.9f},
                   {lamp, {0.1f, 0.1f, 0.8f}, {-0.5f, 2.0f}, 0.4f}};
  auto g = BuildSceneGraph(*config, *tables, context, 0.5, input);
  ASSERT_TRUE(g.ok()) << g.status().message();
  EXPECT_EQ(g->labels, 3);
  EXPECT_EQ(g->scene_labels, 1);
  const int rank = config->WeightOf(Potential::kRanking), bg = config->WeightOf(Potential::kBackground),
            geo = config->WeightOf(Potential::kGeometry), top = config->WeightOf(Potential::kOnTopOf);
  EXPECT_DOUBLE_EQ(g->objects[0](rank, 0), 0.5);              // background: the threshold
  EXPECT_FLOAT_EQ(g->objects[0](rank, 2), 0.9f);              // a class: the predicted overlap
  EXPECT_DOUBLE_EQ(g->objects[0](bg, 0), 1.0);
  EXPECT_DOUBLE_EQ(g->objects[0](bg, 1), 0.0);
  EXPECT_DOUBLE_EQ(g->objects[1](geo, 0), 0.0);
  EXPECT_FLOAT_EQ(g->objects[1](geo, 2), 2.0f);
  ASSERT_EQ(g->pairs.size(), 1u);                             // the lamp is on the table
  const Eigen::MatrixXd& kind = g->pair_kinds[g->pairs[0].kind];
  const int L = 3, N = 3;
  EXPECT_DOUBLE_EQ(kind(top, 1 + 2 * L), tables->on_top_of(1 * N + 2));  // table 1 under lamp 2
  EXPECT_DOUBLE_EQ(kind(top, 2 + 1 * L), tables->on_top_of(2 * N + 1));  // labels swapped
  EXPECT_DOUBLE_EQ(kind(top, 0 + 2 * L), 0.0);                // background has no context
}

// "class-bias": one weight per class after the potentials', a 1 on its class's label of every
// object node and nothing on background; on candidates it brings the background bias too.
TEST(SceneGraphBuilder, ClassBiasIsOneWeightPerClassAfterThePotentials) {
  holiscene::CrfContextConfig context;
  auto tables = CountContextTables({{0, {Box(0, 0, 0.4, 1, 1, 1)}, {1}}}, 3, 1, context);
  ASSERT_TRUE(tables.ok());
  auto config =
      ParseConfiguration(Config("candidates", {"segmentation", "class-bias"}), 1, "c");
  ASSERT_TRUE(config.ok()) << config.status().message();
  EXPECT_TRUE(config->class_bias);
  EXPECT_TRUE(config->Has(Potential::kBackground));
  EXPECT_FALSE(config->Has(Potential::kClassBias));  // not among the one-weight potentials
  ASSERT_EQ(config->potentials.size(), 2u);          // segmentation, background
  EXPECT_EQ(config->NumWeights(3), 5);
  EXPECT_EQ(config->ClassBiasWeight(0), -1);
  EXPECT_EQ(config->ClassBiasWeight(1), 2);
  EXPECT_EQ(config->ClassBiasWeight(3), 4);
  const Eigen::VectorXd w0 = config->InitialWeights(3);
  EXPECT_EQ(w0.size(), 5);
  EXPECT_DOUBLE_EQ(w0(0), 1.0);
  EXPECT_DOUBLE_EQ(w0(4), 0.0);
  EXPECT_EQ(config->WeightNames({"a", "b", "c"}),
            (std::vector<std::string>{"segmentation", "background", "class-bias:a",
                                      "class-bias:b", "class-bias:c"}));
  SceneInput input;
  input.scene_potential = {0.5};
  input.objects = {{Box(0, 0, 0.4, 1, 1, 1), {0.1f, 0.2f, 0.3f, 0.4f}, {0, 0, 0}, 0.5f}};
  auto g = BuildSceneGraph(*config, *tables, context, 0.5, input);
  ASSERT_TRUE(g.ok()) << g.status().message();
  EXPECT_EQ(g->weights, 5);
  const Eigen::MatrixXd& f = g->objects[0];  // T x L, L = 4 (background, 3 classes)
  for (int l = 0; l < 4; ++l)
    for (int c = 1; c <= 3; ++c)
      EXPECT_DOUBLE_EQ(f(config->ClassBiasWeight(c), l), l == c ? 1.0 : 0.0) << l << " " << c;
  // Listed twice, or given an initial weight: the field is named.
  auto twice = ParseConfiguration(Config("truth", {"geometry", "class-bias", "class-bias"}), 1,
                                  "crf.configurations[2]");
  ASSERT_FALSE(twice.ok());
  EXPECT_NE(twice.status().message().find("crf.configurations[2].potentials[2]"),
            std::string::npos) << twice.status().message();
  holiscene::CrfConfiguration with_initial = Config("truth", {"geometry", "class-bias"});
  auto* iw = with_initial.add_initial_weights();
  iw->set_potential("class-bias");
  iw->set_value(1);
  EXPECT_FALSE(ParseConfiguration(with_initial, 1, "c").ok());
}

// "class-unaries": a weight per class for each of segmentation (background first) and geometry,
// after the class biases, each carrying its class's own score on its label.
TEST(SceneGraphBuilder, ClassUnariesWeighEachClassScore) {
  holiscene::CrfContextConfig context;
  auto tables = CountContextTables({{0, {Box(0, 0, 0.4, 1, 1, 1)}, {1}}}, 2, 1, context);
  ASSERT_TRUE(tables.ok());
  auto config = ParseConfiguration(
      Config("candidates", {"segmentation", "geometry", "class-bias", "class-unaries"}), 1, "c");
  ASSERT_TRUE(config.ok()) << config.status().message();
  EXPECT_TRUE(config->class_unaries);
  ASSERT_EQ(config->potentials.size(), 3u);  // segmentation, geometry, background
  // 3 potentials, 2 biases, 3 segmentation (background, a, b), 2 geometry.
  EXPECT_EQ(config->NumWeights(2), 10);
  EXPECT_EQ(config->ClassSegmentationWeight(0, 2), 5);
  EXPECT_EQ(config->ClassSegmentationWeight(2, 2), 7);
  EXPECT_EQ(config->ClassSegmentationWeight(3, 2), -1);
  EXPECT_EQ(config->ClassGeometryWeight(0, 2), -1);
  EXPECT_EQ(config->ClassGeometryWeight(1, 2), 8);
  EXPECT_EQ(config->ClassGeometryWeight(2, 2), 9);
  EXPECT_EQ(config->InitialWeights(2).tail(7).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(config->WeightNames({"a", "b"}),
            (std::vector<std::string>{"segmentation", "geometry", "background", "class-bias:a",
                                      "class-bias:b", "segmentation:background", "segmentation:a",
                                      "segmentation:b", "geometry:a", "geometry:b"}));
  SceneInput input;
  input.scene_potential = {0.5};
  input.objects = {{Box(0, 0, 0.4, 1, 1, 1), {0.1f, 0.2f, 0.7f}, {1.5f, -0.5f}, 0.5f}};
  auto g = BuildSceneGraph(*config, *tables, context, 0.5, input);
  ASSERT_TRUE(g.ok()) << g.status().message();
  const Eigen::MatrixXd& f = g->objects[0];  // T x L, L = 3 (background, a, b)
  const float seg[] = {0.1f, 0.2f, 0.7f}, geo[] = {1.5f, -0.5f};
  for (int l = 0; l < 3; ++l) {
    for (int c = 0; c <= 2; ++c)
      EXPECT_FLOAT_EQ(f(config->ClassSegmentationWeight(c, 2), l), l == c ? seg[c] : 0.0f)
          << l << " " << c;
    for (int c = 1; c <= 2; ++c)
      EXPECT_FLOAT_EQ(f(config->ClassGeometryWeight(c, 2), l), l == c ? geo[c - 1] : 0.0f)
          << l << " " << c;
  }
  // Without a unary to weigh, it is an error naming the field.
  auto alone = ParseConfiguration(Config("candidates", {"ranking", "class-unaries"}), 1,
                                  "crf.configurations[4]");
  ASSERT_FALSE(alone.ok());
  EXPECT_NE(alone.status().message().find("crf.configurations[4].potentials"), std::string::npos)
      << alone.status().message();
}

}  // namespace
}  // namespace hs::crf
