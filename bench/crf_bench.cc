// Benchmarks of certified MAP inference (lib/crf/map_inference.h) on realistic random scenes,
// one thread: L = 22 labels (21 classes + background 0), S = 13 scene labels, K objects with every
// pair present and 6 pair kinds, T = 9 weights. The star and pair tables are co-occurrence-like
// (values in [0, 1], cubed so most are small; zero on the background label). BM_SolveMap: unaries
// dominate (unary weight 2, pair-kind weights 0.05-0.5). BM_SolveMapStrongPairs: unary weight 1,
// pair-kind weights 0.1-1, where at K = 15 the pairs outweigh the unaries and the relaxation is
// rarely tight. BM_SolveMapAveragedPairs: BM_SolveMap's pair weights divided by K - 1, as the
// model averages its pair potentials over the other objects. Each iteration solves one scene (a
// seeded pool is cycled); counters give the certified fraction, root-relaxation tightness, sweeps
// and branch nodes per scene.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <random>
#include <vector>

#include "lib/crf/map_inference.h"

namespace {

using hs::crf::MapResult;
using hs::crf::ScenePotentials;
using hs::crf::SceneGraph;

constexpr int kLabels = 22, kSceneLabels = 13, kKinds = 6, kWeights = 9;

// Features: 0 object unary, 1 scene unary, 2 star co-occurrence, 3..8 one per pair kind.
ScenePotentials RealisticScene(int objects, uint64_t seed, double unary_weight,
                               double pair_scale) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, 1.0);
  SceneGraph g;
  g.weights = kWeights;
  g.scene_labels = kSceneLabels;
  g.labels = kLabels;
  const int true_scene = static_cast<int>(rng() % kSceneLabels);
  g.scene = Eigen::MatrixXd::Zero(kWeights, kSceneLabels);
  for (int s = 0; s < kSceneLabels; ++s) g.scene(1, s) = 0.5 * noise(rng) + (s == true_scene);
  for (int i = 0; i < objects; ++i) {
    // A detector-like unary: one likely class (background for a third of the candidates).
    const int true_class = rng() % 3 == 0 ? 0 : 1 + static_cast<int>(rng() % (kLabels - 1));
    Eigen::MatrixXd f = Eigen::MatrixXd::Zero(kWeights, kLabels);
    for (int l = 0; l < kLabels; ++l) f(0, l) = 0.6 * noise(rng) + 1.5 * (l == true_class);
    g.objects.push_back(f);
  }
  // Co-occurrence-like tables: sparse-ish values in [0, 1], background rows/columns zero.
  auto cooccurrence = [&](int rows, int cols, bool zero_first_row) {
    Eigen::MatrixXd m(rows, cols);
    for (int c = 0; c < cols; ++c)
      for (int r = 0; r < rows; ++r) {
        const double v = unit(rng);
        m(r, c) = (c == 0 || (zero_first_row && r == 0)) ? 0.0 : v * v * v;
      }
    return m;
  };
  const Eigen::MatrixXd star = cooccurrence(kSceneLabels, kLabels, false);
  g.star = Eigen::MatrixXd::Zero(kWeights, kSceneLabels * kLabels);
  for (int l = 0; l < kLabels; ++l)
    for (int s = 0; s < kSceneLabels; ++s) g.star(2, s + l * kSceneLabels) = star(s, l);
  for (int k = 0; k < kKinds; ++k) {
    const Eigen::MatrixXd table = cooccurrence(kLabels, kLabels, true);
    Eigen::MatrixXd f = Eigen::MatrixXd::Zero(kWeights, kLabels * kLabels);
    for (int b = 0; b < kLabels; ++b)
      for (int a = 0; a < kLabels; ++a) f(3 + k, a + b * kLabels) = table(a, b);
    g.pair_kinds.push_back(f);
  }
  for (int i = 0; i < objects; ++i)
    for (int j = i + 1; j < objects; ++j)
      g.pairs.push_back({i, j, static_cast<int>(rng() % kKinds)});
  Eigen::VectorXd w(kWeights);
  w << unary_weight, 1.0, 0.6, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0;
  w.tail(kKinds) *= pair_scale;
  return hs::crf::PotentialsOf(g, w);
}

void Solve(benchmark::State& state, double unary_weight, double pair_scale) {
  const int objects = static_cast<int>(state.range(0));
  std::vector<ScenePotentials> pool;
  for (uint64_t seed = 1; seed <= 64; ++seed)
    pool.push_back(RealisticScene(objects, seed, unary_weight, pair_scale));
  size_t next = 0;
  double certified = 0, root_tight = 0, sweeps = 0, branch_nodes = 0;
  for (auto _ : state) {
    const MapResult r = hs::crf::SolveMap(pool[next]);
    next = (next + 1) % pool.size();
    certified += r.certified;
    root_tight += r.root_certified;
    sweeps += r.sweeps;
    branch_nodes += r.branch_nodes;
    benchmark::DoNotOptimize(r.score);
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["certified"] = certified / n;
  state.counters["root_tight"] = root_tight / n;
  state.counters["sweeps"] = sweeps / n;
  state.counters["branch_nodes"] = branch_nodes / n;
}

void BM_SolveMap(benchmark::State& state) { Solve(state, 2.0, 0.5); }
BENCHMARK(BM_SolveMap)->Arg(8)->Arg(15)->Arg(30)->Arg(50)->Unit(benchmark::kMicrosecond);

void BM_SolveMapStrongPairs(benchmark::State& state) { Solve(state, 1.0, 1.0); }
BENCHMARK(BM_SolveMapStrongPairs)->Arg(8)->Arg(15)->Unit(benchmark::kMillisecond);

// As the model is built (lib/crf/potentials.h): the pair potentials averaged over the other
// objects, i.e. BM_SolveMap's pair weights divided by K - 1.
void BM_SolveMapAveragedPairs(benchmark::State& state) {
  Solve(state, 2.0, 0.5 / std::max<int64_t>(state.range(0) - 1, 1));
}
BENCHMARK(BM_SolveMapAveragedPairs)->Arg(8)->Arg(15)->Arg(30)->Arg(50)->Unit(benchmark::kMicrosecond);

}  // namespace
