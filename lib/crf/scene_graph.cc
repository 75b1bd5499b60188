#include "lib/crf/scene_graph.h"

#include <string>

namespace hs::crf {

Status ValidateGraph(const SceneGraph& g) {
  const int T = g.weights, S = g.scene_labels, L = g.labels, K = g.num_objects();
  if (T < 0 || S < 1 || L < 1)
    return Status::InvalidArgument("crf graph: weights " + std::to_string(T) + ", scene labels " +
                           std::to_string(S) + ", labels " + std::to_string(L));
  if (g.scene.rows() != T || g.scene.cols() != S)
    return Status::InvalidArgument("crf graph: scene features are not T x S");
  for (int i = 0; i < K; ++i)
    if (g.objects[i].rows() != T || g.objects[i].cols() != L)
      return Status::InvalidArgument("crf graph: objects[" + std::to_string(i) + "] features are not T x L");
  if (g.star.cols() != 0 && (g.star.rows() != T || g.star.cols() != S * L))
    return Status::InvalidArgument("crf graph: star features are not T x (S * L)");
  for (size_t k = 0; k < g.pair_kinds.size(); ++k)
    if (g.pair_kinds[k].rows() != T || g.pair_kinds[k].cols() != L * L)
      return Status::InvalidArgument("crf graph: pair_kinds[" + std::to_string(k) +
                             "] features are not T x (L * L)");
  for (size_t p = 0; p < g.pairs.size(); ++p) {
    const PairFactor& f = g.pairs[p];
    if (f.i < 0 || f.j <= f.i || f.j >= K || f.kind < 0 ||
        f.kind >= static_cast<int>(g.pair_kinds.size()))
      return Status::InvalidArgument("crf graph: pairs[" + std::to_string(p) + "] is (" +
                             std::to_string(f.i) + ", " + std::to_string(f.j) + ", kind " +
                             std::to_string(f.kind) + ")");
  }
  return Status::OK();
}

ScenePotentials PotentialsOf(const SceneGraph& g, const Eigen::VectorXd& w) {
  ScenePotentials p;
  const int S = g.scene_labels, L = g.labels, K = g.num_objects();
  p.scene_labels = S;
  p.labels = L;
  p.scene = g.scene.transpose() * w;
  p.objects.resize(L, K);
  for (int i = 0; i < K; ++i) p.objects.col(i) = g.objects[i].transpose() * w;
  if (g.has_star()) {
    Eigen::VectorXd flat = g.star.transpose() * w;
    p.star = Eigen::Map<const Eigen::MatrixXd>(flat.data(), S, L);
  }
  p.pair_kinds.reserve(g.pair_kinds.size());
  for (const Eigen::MatrixXd& kind : g.pair_kinds) {
    Eigen::VectorXd flat = kind.transpose() * w;
    p.pair_kinds.push_back(Eigen::Map<const Eigen::MatrixXd>(flat.data(), L, L));
  }
  p.pairs = g.pairs;
  return p;
}

double ScoreOf(const ScenePotentials& p, const Labeling& x) {
  double score = p.scene(x.scene);
  for (int i = 0; i < p.num_objects(); ++i) {
    score += p.objects(x.objects[i], i);
    if (p.has_star()) score += p.star(x.scene, x.objects[i]);
  }
  for (const PairFactor& f : p.pairs) score += p.pair_kinds[f.kind](x.objects[f.i], x.objects[f.j]);
  return score;
}

Eigen::VectorXd FeaturesOf(const SceneGraph& g, const Labeling& x) {
  const int S = g.scene_labels, L = g.labels;
  Eigen::VectorXd phi = g.scene.col(x.scene);
  for (int i = 0; i < g.num_objects(); ++i) {
    phi += g.objects[i].col(x.objects[i]);
    if (g.has_star()) phi += g.star.col(x.scene + x.objects[i] * S);
  }
  for (const PairFactor& f : g.pairs)
    phi += g.pair_kinds[f.kind].col(x.objects[f.i] + x.objects[f.j] * L);
  return phi;
}

}  // namespace hs::crf
