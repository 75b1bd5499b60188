#include "lib/crf/potentials.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>

#include "lib/geometry/iou3d.h"

namespace hs::crf {
namespace {

constexpr std::array<const char*, kNumPotentials> kNames = {
    "scene", "segmentation", "geometry", "ranking", "background",
    "scene-object", "object-object", "close-to", "on-top-of", "class-bias", "class-unaries"};

bool IsObjectPotential(Potential p) {
  return p != Potential::kScene;
}

holiscene::CrfConfiguration Make(const std::string& name, const std::string& on,
                                 std::vector<std::string> potentials) {
  holiscene::CrfConfiguration c;
  c.set_name(name);
  c.set_on(on);
  for (const std::string& p : potentials) c.add_potentials(p);
  return c;
}

}  // namespace

const char* PotentialName(Potential p) { return kNames[static_cast<int>(p)]; }

StatusOr<Potential> PotentialFromName(const std::string& name) {
  for (int i = 0; i < kNumPotentials; ++i)
    if (name == kNames[i]) return static_cast<Potential>(i);
  std::string known;
  for (const char* n : kNames) known += std::string(known.empty() ? "" : ", ") + n;
  return Status::InvalidArgument("unknown potential \"" + name + "\" (known: " + known + ")");
}

bool Configuration::Has(Potential p) const { return WeightOf(p) >= 0; }

int Configuration::WeightOf(Potential p) const {
  for (size_t i = 0; i < potentials.size(); ++i)
    if (potentials[i] == p) return static_cast<int>(i);
  return -1;
}

bool Configuration::HasSceneVariable() const {
  return Has(Potential::kScene) || Has(Potential::kSceneObject);
}

bool Configuration::HasObjectVariables() const {
  return class_bias || std::any_of(potentials.begin(), potentials.end(), IsObjectPotential);
}

int Configuration::NumWeights(int classes) const {
  int n = static_cast<int>(potentials.size()) + (class_bias ? classes : 0);
  if (class_unaries && Has(Potential::kSegmentation)) n += classes + 1;
  if (class_unaries && Has(Potential::kGeometry)) n += classes;
  return n;
}

int Configuration::ClassSegmentationWeight(int cls, int classes) const {
  if (!class_unaries || !Has(Potential::kSegmentation) || cls < 0 || cls > classes) return -1;
  return static_cast<int>(potentials.size()) + (class_bias ? classes : 0) + cls;
}

int Configuration::ClassGeometryWeight(int cls, int classes) const {
  if (!class_unaries || !Has(Potential::kGeometry) || cls < 1 || cls > classes) return -1;
  return static_cast<int>(potentials.size()) + (class_bias ? classes : 0) +
         (Has(Potential::kSegmentation) ? classes + 1 : 0) + cls - 1;
}

int Configuration::ClassBiasWeight(int cls) const {
  return class_bias && cls >= 1 ? static_cast<int>(potentials.size()) + cls - 1 : -1;
}

Eigen::VectorXd Configuration::InitialWeights(int classes) const {
  Eigen::VectorXd w = Eigen::VectorXd::Zero(NumWeights(classes));
  w.head(initial_weights.size()) = initial_weights;
  return w;
}

std::vector<std::string> Configuration::WeightNames(
    const std::vector<std::string>& class_names) const {
  std::vector<std::string> names;
  for (Potential p : potentials) names.push_back(PotentialName(p));
  if (class_bias)
    for (const std::string& c : class_names) names.push_back("class-bias:" + c);
  if (class_unaries && Has(Potential::kSegmentation)) {
    if (!class_names.empty()) names.push_back("segmentation:background");
    for (const std::string& c : class_names) names.push_back("segmentation:" + c);
  }
  if (class_unaries && Has(Potential::kGeometry))
    for (const std::string& c : class_names) names.push_back("geometry:" + c);
  return names;
}

StatusOr<Configuration> ParseConfiguration(const holiscene::CrfConfiguration& config,
                                           double default_initial_weight,
                                           const std::string& field) {
  Configuration c;
  c.name = config.name();
  if (c.name.empty()) return Status::InvalidArgument(field + ".name: missing");
  if (config.on() == "candidates") {
    c.on_candidates = true;
  } else if (config.on() != "truth") {
    return Status::InvalidArgument(field + ".on: \"" + config.on() +
                                   "\" is neither \"truth\" nor \"candidates\"");
  }
  std::set<Potential> on;
  for (int i = 0; i < config.potentials_size(); ++i) {
    const std::string where = field + ".potentials[" + std::to_string(i) + "]";
    auto p = PotentialFromName(config.potentials(i));
    if (!p.ok()) return Status::InvalidArgument(where + ": " + p.status().message());
    if (*p == Potential::kBackground)
      return Status::InvalidArgument(where + ": \"background\" is added by itself on candidates");
    if (*p == Potential::kRanking && !c.on_candidates)
      return Status::InvalidArgument(where + ": \"ranking\" needs on: \"candidates\" (ground-truth "
                                     "cuboids have no segment to rank)");
    if (*p == Potential::kClassBias || *p == Potential::kClassUnaries) {
      bool& flag = *p == Potential::kClassBias ? c.class_bias : c.class_unaries;
      if (flag)
        return Status::InvalidArgument(where + ": \"" + config.potentials(i) + "\" is listed twice");
      flag = true;
      continue;
    }
    if (!on.insert(*p).second)
      return Status::InvalidArgument(where + ": \"" + config.potentials(i) + "\" is listed twice");
  }
  if (on.empty() && !c.class_bias)
    return Status::InvalidArgument(field + ".potentials: none is on");
  if (c.class_unaries && !on.count(Potential::kSegmentation) && !on.count(Potential::kGeometry))
    return Status::InvalidArgument(field + ".potentials: \"class-unaries\" needs \"segmentation\" "
                                   "or \"geometry\"");
  if (c.class_bias && c.on_candidates) on.insert(Potential::kBackground);
  if (c.on_candidates && std::any_of(on.begin(), on.end(), IsObjectPotential))
    on.insert(Potential::kBackground);
  if (c.on_candidates && !std::any_of(on.begin(), on.end(), IsObjectPotential))
    return Status::InvalidArgument(field + ".potentials: a configuration on candidates needs an "
                                   "object potential");
  c.potentials.assign(on.begin(), on.end());  // enum order
  c.initial_weights = Eigen::VectorXd::Constant(c.potentials.size(), default_initial_weight);
  for (int i = 0; i < config.initial_weights_size(); ++i) {
    const std::string where = field + ".initial_weights[" + std::to_string(i) + "].potential";
    auto p = PotentialFromName(config.initial_weights(i).potential());
    if (!p.ok()) return Status::InvalidArgument(where + ": " + p.status().message());
    if (*p == Potential::kClassBias || *p == Potential::kClassUnaries)
      return Status::InvalidArgument(where + ": the per-class weights start at 0 (no initial "
                                     "weight)");
    const int w = c.WeightOf(*p);
    if (w < 0)
      return Status::InvalidArgument(where + ": \"" + config.initial_weights(i).potential() +
                                     "\" is not on in configuration \"" + c.name + "\"");
    if (!std::isfinite(config.initial_weights(i).value()))
      return Status::InvalidArgument(field + ".initial_weights[" + std::to_string(i) +
                                     "].value: not finite");
    c.initial_weights(w) = config.initial_weights(i).value();
  }
  return c;
}

std::vector<holiscene::CrfConfiguration> BuiltInConfigurations() {
  // The paper's Table 1 row names as its figures read them: "app." is the appearance unaries
  // (segmentation + scene appearance: its app. rows sit just above segmentation only and move
  // the scene figure), "unaries" all three.
  const std::vector<std::string> seg_geo = {"segmentation", "geometry"};
  const std::vector<std::string> app = {"scene", "segmentation"};
  const std::vector<std::string> unaries = {"scene", "segmentation", "geometry"};
  auto plus = [](std::vector<std::string> a, std::vector<std::string> b) {
    a.insert(a.end(), b.begin(), b.end());
    return a;
  };
  const std::vector<std::string> so = {"scene-object"}, oo = {"object-object"},
                                 spa = {"close-to", "on-top-of"},
                                 cb = {"class-bias", "class-unaries"};
  return {
      Make("scene appearance only", "truth", {"scene"}),
      Make("segmentation only", "truth", {"segmentation"}),
      Make("geometry only", "truth", {"geometry"}),
      Make("seg. + geo.", "truth", seg_geo),
      Make("app. + scene-obj", "truth", plus(app, so)),
      Make("app. + obj-obj", "truth", plus(app, oo)),
      Make("app. + obj-spa", "truth", plus(app, spa)),
      Make("unaries + scene-obj", "truth", plus(unaries, so)),
      Make("unaries + obj-obj", "truth", plus(unaries, oo)),
      Make("unaries + obj-spa", "truth", plus(unaries, spa)),
      Make("unaries + scene-obj + obj-obj", "truth", plus(plus(unaries, so), oo)),
      Make("unaries + scene-obj + obj-spa", "truth", plus(plus(unaries, so), spa)),
      Make("unaries + obj-obj + obj-spa", "truth", plus(plus(unaries, oo), spa)),
      Make("all combined", "truth", plus(plus(plus(unaries, so), oo), spa)),
      // On candidates every row has a bias per class (with the background's) and a weight per
      // class for its segmentation and geometry scores, each chosen on nyu-like's validation
      // frames, where each raised every row's release F1 (the bias: seg. 0.130 -> 0.146, all
      // 0.211 -> 0.227; the class unaries then: seg. 0.150 -> 0.170, all 0.235 -> 0.253).
      Make("seg.", "candidates", plus({"segmentation"}, cb)),
      Make("seg.+geo.", "candidates", plus(seg_geo, cb)),
      Make("seg.+geo.+rank", "candidates", plus(plus(seg_geo, {"ranking"}), cb)),
      Make("+scene-object", "candidates", plus(plus(plus(unaries, {"ranking"}), so), cb)),
      Make("all", "candidates",
           plus(plus(plus(plus(plus(unaries, {"ranking"}), so), oo), spa), cb)),
  };
}

StatusOr<std::vector<Configuration>> ConfigurationsOf(const holiscene::CrfConfig& crf) {
  const bool built_in = crf.configurations_size() == 0;
  const std::vector<holiscene::CrfConfiguration> given =
      built_in ? BuiltInConfigurations()
               : std::vector<holiscene::CrfConfiguration>(crf.configurations().begin(),
                                                          crf.configurations().end());
  std::vector<Configuration> out;
  std::set<std::string> names;
  for (size_t i = 0; i < given.size(); ++i) {
    const std::string field = "crf.configurations[" + std::to_string(i) + "]";
    HS_ASSIGN_OR_RETURN(Configuration c,
                        ParseConfiguration(given[i], crf.learning().initial_weight(), field));
    if (!names.insert(c.name).second)
      return Status::InvalidArgument(field + ".name: \"" + c.name + "\" is used twice");
    out.push_back(std::move(c));
  }
  return out;
}

double DirectedHausdorff(const Cuboid& a, const Cuboid& b) {
  const Eigen::Vector3d half = 0.5 * b.size;
  double worst = 0;
  for (const Eigen::Vector3d& corner : a.Corners()) {
    const Eigen::Vector3d local = b.ToLocal(corner);
    const Eigen::Vector3d outside = (local.cwiseAbs() - half).cwiseMax(0.0);
    worst = std::max(worst, outside.norm());
  }
  return worst;
}

bool OnTopOf(const Cuboid& upper, const Cuboid& lower, double fraction) {
  if (upper.ZMin() < lower.centre.z()) return false;
  const double area = upper.FootprintArea();
  if (!(area > 0)) return false;
  return FootprintIntersectionArea(upper, lower) >= fraction * area;
}

StatusOr<holiscene::ContextTables> CountContextTables(const std::vector<TruthFrame>& frames,
                                                      int classes, int scenes,
                                                      const holiscene::CrfContextConfig& config) {
  const int C = classes, N = C + 1;
  if (C < 1 || scenes < 0) return Status::InvalidArgument("context tables: no classes");
  std::vector<int> so(std::max(scenes, 0) * N, 0), oo(N * N, 0), pairs(N * N, 0), close(N * N, 0),
      top(N * N, 0), scene_frames(std::max(scenes, 0), 0);
  int objects = 0;
  for (size_t f = 0; f < frames.size(); ++f) {
    const TruthFrame& frame = frames[f];
    if (frame.cuboids.size() != frame.classes.size())
      return Status::InvalidArgument("context tables: frame " + std::to_string(f) +
                                     " has cuboids and classes of different counts");
    std::vector<int> present(N, 0);
    for (int l : frame.classes) {
      if (l < 1 || l > C)
        return Status::InvalidArgument("context tables: frame " + std::to_string(f) + " class " +
                                       std::to_string(l) + " is outside 1.." + std::to_string(C));
      ++present[l];
    }
    objects += static_cast<int>(frame.classes.size());
    if (frame.scene >= 0 && frame.scene < scenes) {
      ++scene_frames[frame.scene];
      for (int l : frame.classes) ++so[frame.scene * N + l];
    }
    for (int l = 1; l <= C; ++l)
      for (int m = 1; m <= C; ++m)
        if (present[l] > 0 && present[m] > 0 && (l != m || present[l] >= 2)) ++oo[l * N + m];
    const size_t n = frame.cuboids.size();
    for (size_t i = 0; i < n; ++i)
      for (size_t j = 0; j < n; ++j) {
        if (i == j) continue;
        const int cell = frame.classes[i] * N + frame.classes[j];
        ++pairs[cell];
        if (LiesWithin(frame.cuboids[i], frame.cuboids[j], config.close_to_m())) ++close[cell];
        if (OnTopOf(frame.cuboids[j], frame.cuboids[i], config.on_top_fraction())) ++top[cell];
      }
  }
  const double a = config.smoothing();
  holiscene::ContextTables t;
  t.set_classes(C);
  t.set_scenes(scenes);
  t.set_frames(static_cast<int>(frames.size()));
  t.set_objects(objects);
  for (int k = 0; k < scenes; ++k) {
    int n_k = 0;
    for (int l = 1; l <= C; ++l) n_k += so[k * N + l];
    for (int l = 0; l <= C; ++l) {
      const double denominator = n_k + a * C;
      t.add_scene_object(l == 0 || denominator <= 0 ? 0.0 : (so[k * N + l] + a) / denominator);
    }
  }
  int64_t all_pairs = 0, all_close = 0, all_top = 0;
  for (int c = 0; c < N * N; ++c) {
    all_pairs += pairs[c];
    all_close += close[c];
    all_top += top[c];
  }
  const double p_close = all_pairs > 0 ? double(all_close) / all_pairs : 0.0;
  const double p_top = all_pairs > 0 ? double(all_top) / all_pairs : 0.0;
  const double F = static_cast<double>(frames.size());
  for (int l = 0; l <= C; ++l)
    for (int m = 0; m <= C; ++m) {
      const int c = l * N + m;
      const bool background = l == 0 || m == 0;
      auto rate = [&](int hits, double prior) {
        const double denominator = pairs[c] + a;
        return background || denominator <= 0 ? 0.0 : (hits + a * prior) / denominator;
      };
      t.add_object_object(background || F + 2 * a <= 0 ? 0.0 : (oo[c] + a) / (F + 2 * a));
      t.add_close_to(rate(close[c], p_close));
      t.add_on_top_of(rate(top[c], p_top));
    }
  for (int v : so) t.add_scene_object_count(v);
  for (int c = 0; c < N * N; ++c) {
    t.add_object_object_count(oo[c]);
    t.add_pair_count(pairs[c]);
    t.add_close_to_count(close[c]);
    t.add_on_top_of_count(top[c]);
  }
  for (int v : scene_frames) t.add_scene_frames(v);
  return t;
}

StatusOr<SceneGraph> BuildSceneGraph(const Configuration& config,
                                     const holiscene::ContextTables& tables,
                                     const holiscene::CrfContextConfig& context,
                                     double ranking_threshold, const SceneInput& input) {
  const int C = tables.classes(), N = C + 1;
  const int T = config.NumWeights(C);
  SceneGraph g;
  g.weights = T;
  g.scene_labels = config.HasSceneVariable() ? tables.scenes() : 1;
  g.labels = config.on_candidates ? C + 1 : C;
  const int S = g.scene_labels, L = g.labels;
  if (S < 1) return Status::InvalidArgument("crf graph: the tables have no scene types");
  if (tables.object_object_size() != N * N || tables.close_to_size() != N * N ||
      tables.on_top_of_size() != N * N || tables.scene_object_size() != tables.scenes() * N)
    return Status::InvalidArgument("crf graph: the context tables' sizes disagree with their "
                                   "classes and scenes");
  g.scene = Eigen::MatrixXd::Zero(T, S);
  if (const int w = config.WeightOf(Potential::kScene); w >= 0) {
    if (static_cast<int>(input.scene_potential.size()) != S)
      return Status::InvalidArgument("crf graph: " + std::to_string(input.scene_potential.size()) +
                                     " scene scores for " + std::to_string(S) + " scene types");
    for (int k = 0; k < S; ++k) g.scene(w, k) = input.scene_potential[k];
  }
  const int K = config.HasObjectVariables() ? static_cast<int>(input.objects.size()) : 0;
  const int w_seg = config.WeightOf(Potential::kSegmentation);
  const int w_geo = config.WeightOf(Potential::kGeometry);
  const int w_rank = config.WeightOf(Potential::kRanking);
  const int w_bg = config.WeightOf(Potential::kBackground);
  for (int i = 0; i < K; ++i) {
    const CuboidInput& o = input.objects[i];
    if ((w_seg >= 0 && static_cast<int>(o.segmentation.size()) != N) ||
        (w_geo >= 0 && static_cast<int>(o.geometry.size()) != C))
      return Status::InvalidArgument("crf graph: object " + std::to_string(i) + " has " +
                                     std::to_string(o.segmentation.size()) + " segmentation and " +
                                     std::to_string(o.geometry.size()) + " geometry scores for " +
                                     std::to_string(C) + " classes");
    Eigen::MatrixXd f = Eigen::MatrixXd::Zero(T, L);
    for (int a = 0; a < L; ++a) {
      const int cls = ClassOfLabel(config, a);
      if (w_seg >= 0) f(w_seg, a) = o.segmentation[cls];
      if (w_geo >= 0 && cls >= 1) f(w_geo, a) = o.geometry[cls - 1];
      if (w_rank >= 0) f(w_rank, a) = cls >= 1 ? o.ranking : ranking_threshold;
      if (w_bg >= 0 && cls == 0) f(w_bg, a) = 1.0;
      if (const int w = config.ClassBiasWeight(cls); w >= 0) f(w, a) = 1.0;
      if (const int w = config.ClassSegmentationWeight(cls, C); w >= 0) f(w, a) = o.segmentation[cls];
      if (const int w = config.ClassGeometryWeight(cls, C); w >= 0) f(w, a) = o.geometry[cls - 1];
    }
    g.objects.push_back(std::move(f));
  }
  g.star = Eigen::MatrixXd(T, 0);
  if (const int w = config.WeightOf(Potential::kSceneObject); w >= 0 && K > 0) {
    g.star = Eigen::MatrixXd::Zero(T, S * L);
    for (int s = 0; s < S; ++s)
      for (int a = 0; a < L; ++a) g.star(w, s + a * S) = tables.scene_object(s * N + ClassOfLabel(config, a));
  }
  const int w_oo = config.WeightOf(Potential::kObjectObject);
  const int w_close = config.WeightOf(Potential::kCloseTo);
  const int w_top = config.WeightOf(Potential::kOnTopOf);
  // Pair features are averaged over the other objects (1 / (K - 1)), so an object's context
  // does not grow with the number of candidates: weights learned at one K hold at another.
  const double pair_scale = K > 1 ? 1.0 / (K - 1) : 1.0;
  std::map<int, int> kind_of_flags;
  for (int i = 0; i < K; ++i)
    for (int j = i + 1; j < K; ++j) {
      const Cuboid& ci = input.objects[i].cuboid;
      const Cuboid& cj = input.objects[j].cuboid;
      int flags = 0;
      if (w_oo >= 0) flags |= 1;
      if (w_close >= 0) {
        if (LiesWithin(ci, cj, context.close_to_m())) flags |= 2;
        if (LiesWithin(cj, ci, context.close_to_m())) flags |= 4;
      }
      if (w_top >= 0) {
        if (OnTopOf(cj, ci, context.on_top_fraction())) flags |= 8;
        if (OnTopOf(ci, cj, context.on_top_fraction())) flags |= 16;
      }
      if (flags == 0) continue;
      auto [it, inserted] = kind_of_flags.emplace(flags, static_cast<int>(g.pair_kinds.size()));
      if (inserted) {
        Eigen::MatrixXd f = Eigen::MatrixXd::Zero(T, L * L);
        for (int b = 0; b < L; ++b)
          for (int a = 0; a < L; ++a) {
            const int la = ClassOfLabel(config, a), lb = ClassOfLabel(config, b);
            const int ab = la * N + lb, ba = lb * N + la;
            const int col = a + b * L;
            if (flags & 1) f(w_oo, col) = tables.object_object(ab);
            if (flags & 2) f(w_close, col) += tables.close_to(ab);
            if (flags & 4) f(w_close, col) += tables.close_to(ba);
            if (flags & 8) f(w_top, col) += tables.on_top_of(ab);
            if (flags & 16) f(w_top, col) += tables.on_top_of(ba);
          }
        g.pair_kinds.push_back(f * pair_scale);
      }
      g.pairs.push_back({i, j, it->second});
    }
  HS_RETURN_IF_ERROR(ValidateGraph(g));
  return g;
}

}  // namespace hs::crf
