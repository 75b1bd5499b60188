#include "tests/crf/random_graph.h"

#include <random>

namespace hs::crf::testing {

SceneGraph RandomGraph(const RandomGraphSpec& spec, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-spec.scale, spec.scale);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto fill = [&](int rows, int cols) {
    Eigen::MatrixXd m(rows, cols);
    for (int c = 0; c < cols; ++c)
      for (int r = 0; r < rows; ++r) m(r, c) = u(rng);
    return m;
  };
  SceneGraph g;
  g.weights = spec.weights;
  g.scene_labels = spec.scene_labels;
  g.labels = spec.labels;
  g.scene = fill(spec.weights, spec.scene_labels);
  for (int i = 0; i < spec.objects; ++i) g.objects.push_back(fill(spec.weights, spec.labels));
  g.star = spec.star ? fill(spec.weights, spec.scene_labels * spec.labels)
                     : Eigen::MatrixXd(spec.weights, 0);
  for (int k = 0; k < spec.pair_kinds; ++k)
    g.pair_kinds.push_back(fill(spec.weights, spec.labels * spec.labels));
  for (int i = 0; i < spec.objects; ++i)
    for (int j = i + 1; j < spec.objects; ++j)
      if (spec.pair_kinds > 0 && unit(rng) < spec.pair_density)
        g.pairs.push_back({i, j, static_cast<int>(rng() % spec.pair_kinds)});
  return g;
}

void ForEachLabeling(int scene_labels, int labels, int objects,
                     const std::function<void(const Labeling&)>& visit) {
  Labeling x;
  x.objects.assign(objects, 0);
  while (true) {
    for (x.scene = 0; x.scene < scene_labels; ++x.scene) visit(x);
    int i = 0;
    while (i < objects && ++x.objects[i] == labels) x.objects[i++] = 0;
    if (i == objects) return;
  }
}

}  // namespace hs::crf::testing
