// Stored metrics: every hs-eval evaluation is an artifact keyed like a stage, so a report reads
// figures and never recomputes them, and an evaluation reruns only when what it reads changed.
//   stage "eval-<evaluation>", item "metrics" (holiscene.Metrics: the JSON hs-eval --json
//   prints), with a manifest like any stage's (config text, input keys, wall time, date).
// Key: XXH3-128 of the stage name, the evaluation's code version, holiscene.MetricsKeyConfig
// (eval.split and the fingerprint of the truth file it reads) and the keys of the stages it
// reads. Evaluations: layout, gt-fit, boundaries, recall, proposals, unaries, table1, detect,
// per-class, ap, learning (the CRF learning curves of every configuration).
// Beyond the printed tables the JSON carries what a report draws: detect's "per_frame" (one-to-one
// figures per eval frame of "per_frame_configuration" at "per_frame_k"), ap's "curves"
// (configuration -> "iou_0.25"/"iou_0.5" -> class -> {"recall": [...], "precision": [...]}) and
// "sun10" (SUN RGB-D data), table1's "confusion" ({"configuration", "objects": {"classes",
// "predicted", "matrix" [true][predicted]}, "scenes": {...}}), learning's "configurations" ->
// name -> {"on", "c", "epsilon", "converged", "weights", "validation": [...], "curve":
// [{"iteration", "objective", "duality_gap", "gradient_norm", "lbfgs_iterations"}]}.
// Thread-safety: each call uses its own transactions.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "lib/pipeline/stage_context.h"
#include "schemas/metrics.pb.h"
#include "schemas/store.pb.h"

namespace hs {

inline constexpr std::string_view kMetricsItem = "metrics";

// Every evaluation's name, in the order a report lays them out.
const std::vector<std::string>& EvaluationNames();

// The evaluations that apply to an experiment, by its sections (gt-fit needs eval.synth_truth,
// recall the candidates section, table1 / detect / per-class / ap / learning the crf section, ...).
std::vector<std::string> ApplicableEvaluations(const StageContext& context);

// The evaluation's key, "eval-<evaluation>/<hex>". InvalidArgument for an unknown name.
StatusOr<StageKey> MetricsKey(const StageContext& context, std::string_view evaluation);

struct StoredMetrics {
  StageKey key;
  holiscene::Metrics metrics;    // .json() holds the figures
  holiscene::Manifest manifest;  // config text, input keys, updated_unix (the date), wall time
  bool computed = false;         // computed by this call (false: read from the store)
  double seconds = 0;            // when computed: how long the evaluation took
};

// The stored figures of `evaluation`; computed from the store's stages and stored first when
// absent. Fails like the evaluation does when a stage it reads is missing.
StatusOr<StoredMetrics> EvaluateAndStore(const StageContext& context, std::string_view evaluation);

// The stored figures, or NotFound naming the evaluation ("run hs-eval EVALUATION").
StatusOr<StoredMetrics> ReadStoredMetrics(const StageContext& context, std::string_view evaluation);

}  // namespace hs
