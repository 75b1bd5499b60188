// The potentials of the holistic CRF (Lin et al. 2013, Sec. 4.2) and the scene graphs built from
// them: which potential types a configuration turns on, the context tables counted on training
// cuboids, the geometric relations between two cuboids, and one frame's SceneGraph.
//
// Labels. Object classes are 1..C and scene types 0..S-1 (UnaryClasses). On "candidates" a
// cuboid's label is y in {0 = false positive, 1..C}, so the graph has L = C + 1 labels with
// label index = class; on "truth" (ground-truth cuboids, the paper's Table 1) it is y in 1..C,
// L = C, label index = class - 1. Without a scene potential the graph has one scene label.
//
// The potential types, each with one weight (its row of the graph's feature tables):
//   scene          scene node: sigma(t_k), the scene SVM's calibrated score for type k;
//   segmentation   object node: the superpixel classifier's probabilities averaged over the
//                  cuboid's projected hull, entry l for class l and entry 0 (floor + wall +
//                  ceiling + other) for the background label;
//   geometry       object node: the class-l geometry SVM's decision value r_l; 0 for background;
//   ranking        object node (candidates only): the ranker's predicted overlap f_i for every
//                  class, and for background a constant threshold (crf.learning.
//                  ranking_threshold), so the weight trades f_i against it;
//   background     object node (candidates only, added whenever an object potential is on):
//                  1 for the background label, 0 otherwise: the false-positive bias (one weight,
//                  shared by every potential type);
//   scene-object   star factor (s, y_i): scene_object(s, class), 0 for background;
//   object-object  every pair: object_object(class_i, class_j), 0 when either is background;
//   close-to       pairs where one lies within close_to_m of the other (directed, both ways
//                  counted): close_to(class_i, class_j) when i lies within reach of j, plus
//                  close_to(class_j, class_i) when j lies within reach of i;
//   on-top-of      pairs where one is on top of the other: on_top_of(lower, upper);
//   class-bias     object node: 1 for the label of class l, with a weight of its own per class
//                  (C weights after the others'; off unless listed): the per-class prior that
//                  the single weights of the unaries cannot express.
// Background entries of every context table are 0: the context only speaks of objects. The
// pair potentials (object-object, close-to, on-top-of) of a scene of K objects are divided by
// K - 1, an average over the other objects rather than the paper's sum, so that an object's
// context does not grow with K and one set of weights (learned at crf.learning.train_k) holds
// for every K scored (8 to 50); the scene-object star is a sum, as the paper's.
//
// The context tables (CountContextTables), from the training split's evaluated ground-truth
// cuboids with the additive smoothing a (crf.context.smoothing):
//   scene_object(k, l) = (n_kl + a) / (n_k + a C): per object instance in a frame of type k,
//                        the frequency of class l (frames of unknown type are not counted);
//   object_object(l, l') = (m_ll' + a) / (F + 2a): m_ll' frames holding both an l and an l'
//                        object (for l = l', two of them), a pair counted once per frame, F frames;
//   close_to(l, l')    = (c_ll' + a p_c) / (n_ll' + a): of the n_ll' ordered pairs (an l-object,
//                        another l'-object of the same frame), c_ll' where the l-object lies
//                        within close_to_m of the l'-object; p_c the rate over all pairs, so an
//                        unseen pair gets the average;
//   on_top_of(l, l')   = (t_ll' + a p_t) / (n_ll' + a): likewise, t_ll' pairs where the
//                        l'-object is on top of the l-object.
//
// Relations between two solid cuboids A and B:
//   LiesWithin(A, B, d): the directed Hausdorff distance h(A, B) = max over points a of A of the
//     distance from a to the solid B is <= d. The distance to a convex solid is a convex
//     function, so its maximum over the box A is reached at one of A's 8 corners: h is exact,
//     the largest of 8 point-to-box distances (each a clamp in B's own frame).
//   OnTopOf(upper, lower, f): upper is higher (its bottom at or above the lower's mid-height)
//     and at least the fraction f of its ground projection (footprint) lies inside the
//     lower's footprint.
// Thread-safety: pure functions over value types.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "lib/core/status.h"
#include "lib/crf/scene_graph.h"
#include "lib/geometry/cuboid.h"
#include "schemas/config.pb.h"
#include "schemas/crf.pb.h"

namespace hs::crf {

enum class Potential {
  kScene,
  kSegmentation,
  kGeometry,
  kRanking,
  kBackground,
  kSceneObject,
  kObjectObject,
  kCloseTo,
  kOnTopOf,
  kClassBias,
  kClassUnaries,
};
inline constexpr int kNumPotentials = 11;

// "scene", "segmentation", ..., "background".
const char* PotentialName(Potential p);
StatusOr<Potential> PotentialFromName(const std::string& name);

// What one configuration turns on, in weight order (the order of the enum).
struct Configuration {
  std::string name;
  bool on_candidates = false;           // "candidates"; else "truth"
  std::vector<Potential> potentials;    // weight order
  Eigen::VectorXd initial_weights;      // one per potential
  // "class-bias" on: one more weight per object class, after the potentials' (not in
  // `potentials`, whose weights are one each).
  bool class_bias = false;
  // "class-unaries" on: the segmentation and geometry potentials (those on) have a weight per
  // class besides their shared one (segmentation also the background's), after the class
  // biases; they start at 0, so the L2 term pulls each class toward the shared weight.
  bool class_unaries = false;
  bool Has(Potential p) const;
  int WeightOf(Potential p) const;      // index into the weights, -1 when off
  bool HasSceneVariable() const;        // scene or scene-object on
  bool HasObjectVariables() const;      // any object potential on
  // The weights over `classes` object classes: the potentials', then the class biases.
  int NumWeights(int classes) const;
  int ClassBiasWeight(int cls) const;   // the weight of class cls (1..C), -1 when off
  // The per-class segmentation weight of class cls (0..C, 0 = background) and geometry weight
  // (1..C), over `classes` classes; -1 when off.
  int ClassSegmentationWeight(int cls, int classes) const;
  int ClassGeometryWeight(int cls, int classes) const;
  Eigen::VectorXd InitialWeights(int classes) const;  // the biases start at 0
  // "segmentation", ..., then "class-bias:<name>" per class when on, then
  // "segmentation:<name>" (background first) and "geometry:<name>" when class-unaries are on.
  std::vector<std::string> WeightNames(const std::vector<std::string>& class_names = {}) const;
};

// Validates `config` (field names the path, e.g. "crf.configurations[3].potentials[1]"): a
// known `on`, known and unrepeated potential names, ranking only on candidates, initial weights
// only for potentials that are on.
StatusOr<Configuration> ParseConfiguration(const holiscene::CrfConfiguration& config,
                                           double default_initial_weight, const std::string& field);

// The built-in set: the paper's Table 1 rows (on ground truth, named exactly as the paper) and
// Table 2 rows (on candidates, each with "class-bias" and "class-unaries" too).
std::vector<holiscene::CrfConfiguration> BuiltInConfigurations();
// The configurations of a CRF section: its own, or the built-in set when it names none; names
// must be unique.
StatusOr<std::vector<Configuration>> ConfigurationsOf(const holiscene::CrfConfig& crf);

// Directed Hausdorff distance h(a, b) (metres) between solid boxes; see above.
double DirectedHausdorff(const Cuboid& a, const Cuboid& b);
inline bool LiesWithin(const Cuboid& a, const Cuboid& b, double distance) {
  return DirectedHausdorff(a, b) <= distance;
}
bool OnTopOf(const Cuboid& upper, const Cuboid& lower, double fraction);

// One training frame's ground truth for the tables.
struct TruthFrame {
  int scene = -1;               // scene type, -1 unknown
  std::vector<Cuboid> cuboids;
  std::vector<int> classes;     // 1..C per cuboid
};
StatusOr<holiscene::ContextTables> CountContextTables(const std::vector<TruthFrame>& frames,
                                                      int classes, int scenes,
                                                      const holiscene::CrfContextConfig& config);

// One cuboid's unaries as the features stage stores them.
struct CuboidInput {
  Cuboid cuboid;
  std::vector<float> segmentation;  // C + 1
  std::vector<float> geometry;      // C
  float ranking = 0;
};
struct SceneInput {
  std::vector<float> scene_potential;  // S: sigma(t_k)
  std::vector<CuboidInput> objects;
};

// Label index <-> class for the configuration's label space.
inline int ClassOfLabel(const Configuration& c, int label) { return c.on_candidates ? label : label + 1; }
inline int LabelOfClass(const Configuration& c, int cls) { return c.on_candidates ? cls : cls - 1; }

// The frame's scene graph under `config`. InvalidArgument naming the part when the input's
// sizes disagree with the tables.
StatusOr<SceneGraph> BuildSceneGraph(const Configuration& config,
                                     const holiscene::ContextTables& tables,
                                     const holiscene::CrfContextConfig& context,
                                     double ranking_threshold, const SceneInput& input);

}  // namespace hs::crf
