// The holistic CRF of one scene (Lin et al. 2013, Sec. 4) as a log-linear model: every potential
// is a weighted sum of feature tables, one weight per potential type,
//   score(s, y; w) = sum_t w_t Phi_t(s, y),   p(s, y) proportional to exp(score).
// Variables: the scene s in [0, S) and one label y_i in [0, L) per object i in [0, K).
// Regions: the scene node; each object node; the star factor (s, y_i) of every object (one
// table shared by all i); and pair factors (y_i, y_j), i < j, each of a "kind" whose table is
// shared by every pair of that kind (pairs differ only by which relations hold between them).
// This file knows nothing of what the potentials mean (lib/crf/potentials.h builds graphs from
// the unaries); inference (map_inference.h) and learning (learning.h) work on it alone.
//
// Table layouts (column-major, as Eigen maps them):
//   scene features     T x S
//   object features    T x L               (per object)
//   star features      T x (S * L)         column s + l * S   (0 columns: no star factors)
//   pair-kind features T x (L * L)         column a + b * L for y_i = a, y_j = b
// Thread-safety: value types; the functions are pure.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "lib/core/status.h"

namespace hs::crf {

struct PairFactor {
  int i = 0, j = 0;  // objects, i < j
  int kind = 0;      // index into SceneGraph::pair_kinds
};

struct SceneGraph {
  int weights = 0;       // T
  int scene_labels = 1;  // S (1 when the configuration has no scene variable)
  int labels = 0;        // L
  Eigen::MatrixXd scene;                  // T x S
  std::vector<Eigen::MatrixXd> objects;   // K tables, T x L
  Eigen::MatrixXd star;                   // T x (S * L), or T x 0
  std::vector<Eigen::MatrixXd> pair_kinds;  // T x (L * L) each
  std::vector<PairFactor> pairs;

  int num_objects() const { return static_cast<int>(objects.size()); }
  bool has_star() const { return star.cols() > 0; }
};

// A labelling of one scene.
struct Labeling {
  int scene = 0;
  std::vector<int> objects;
  friend bool operator==(const Labeling&, const Labeling&) = default;
};

// The score tables of a scene for fixed weights: what MAP inference maximises.
struct ScenePotentials {
  int scene_labels = 1;             // S
  int labels = 0;                   // L
  Eigen::VectorXd scene;            // S
  Eigen::MatrixXd objects;          // L x K: column i is object i's unary
  Eigen::MatrixXd star;             // S x L, or 0 x 0 for none; shared by every object
  std::vector<Eigen::MatrixXd> pair_kinds;  // L x L: (a, b) for y_i = a, y_j = b
  std::vector<PairFactor> pairs;

  int num_objects() const { return static_cast<int>(objects.cols()); }
  bool has_star() const { return star.size() > 0; }
};

// InvalidArgument naming the part when shapes disagree (T, S, L, pair indices, kinds).
Status ValidateGraph(const SceneGraph& graph);

// score tables = w^T features, region by region. `w` has graph.weights entries.
ScenePotentials PotentialsOf(const SceneGraph& graph, const Eigen::VectorXd& w);

// The score of a labelling (double precision, summed region by region in a fixed order).
double ScoreOf(const ScenePotentials& potentials, const Labeling& labeling);

// Phi(s, y): the features of a labelling, length T, so that ScoreOf(PotentialsOf(g, w), x) ==
// w . FeaturesOf(g, x).
Eigen::VectorXd FeaturesOf(const SceneGraph& graph, const Labeling& labeling);

}  // namespace hs::crf
