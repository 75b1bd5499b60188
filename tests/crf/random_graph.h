// Random scene graphs for the CRF tests: brute-forceable sizes, seeded.
#pragma once

#include <cstdint>
#include <functional>

#include "lib/crf/scene_graph.h"

namespace hs::crf::testing {

struct RandomGraphSpec {
  int weights = 4;       // T
  int scene_labels = 3;  // S
  int labels = 4;        // L
  int objects = 4;       // K
  int pair_kinds = 2;
  double pair_density = 0.7;  // chance that a pair (i, j) has a factor
  bool star = true;
  double scale = 1.0;    // feature magnitudes
};

// Features uniform in [-scale, scale]; sparse pairs by `pair_density`; seeded, deterministic.
SceneGraph RandomGraph(const RandomGraphSpec& spec, uint64_t seed);

// Every labelling of the graph, scene fastest, calls `visit` for each (S * L^K of them).
void ForEachLabeling(int scene_labels, int labels, int objects,
                     const std::function<void(const Labeling&)>& visit);

}  // namespace hs::crf::testing
