// The holistic CRF's stages (Lin et al. 2013, Sec. 4), all over the features stage:
//   "crf-tables"  (hs-train-crf): item "tables", the context tables (holiscene.ContextTables)
//                 counted on the training split's evaluated ground-truth cuboids;
//   "crf-model"   (hs-train-crf): one stage key per configuration (crf.configurations, or the
//                 built-in Table 1 and 2 rows): item "model" (holiscene.CrfModel), the weights
//                 learned by primal-dual structured prediction (lib/crf/learning.h), with C and
//                 epsilon chosen on a validation part of the training split (by frame), and the
//                 convergence curve. While learning runs, "@checkpoint" (holiscene.CrfCheckpoint)
//                 holds where it is, every crf.learning.checkpoint_every outer iterations; a run
//                 killed at any point continues from it and ends at the same weights, bit for bit;
//   "crf-scores"  (hs-score): one stage key per configuration, per frame (every split) a
//                 holiscene.FrameLabels: MAP labels (lib/crf/map_inference.h) of the frame's
//                 ground-truth cuboids ("truth" configurations) or of its first K candidates for
//                 every K of crf.inference.k ("candidates"), and the scene label.
// Training scenes: "truth" configurations use every training frame's evaluated ground-truth
// cuboids (label = its class); "candidates" configurations its first crf.learning.train_k
// candidates (label = features' true_class: the class of a ground-truth cuboid with 3D IoU >=
// features.match_iou, else 0). The loss added to the unaries in learning only: 0-1 on the scene
// and 0-1 per cuboid against that label. C and epsilon are chosen on the validation frames by
// object accuracy on truth and by release F1 on candidates, where the model also keeps its
// decision rule (CrfModel.decision: MAP labels, or a threshold on the max-marginal margin, the
// one of the better F1 there). Training frames' unaries are out-of-fold (the features
// stage), never from a model that saw the frame. Frames of unknown scene type are left out of
// configurations with a scene variable.
// With crf.model_from, the tables and weights are another experiment's (same store).
// Thread-safety: as RunPerFrameStage.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "lib/crf/potentials.h"
#include "lib/pipeline/stage_context.h"
#include "schemas/crf.pb.h"
#include "schemas/unaries.pb.h"

namespace hs {

inline constexpr int kCrfTablesCodeVersion = 1;
inline constexpr int kCrfModelCodeVersion = 3;
inline constexpr int kCrfScoresCodeVersion = 3;

// The experiment's CRF configurations, each with its model and scores keys.
struct CrfStageKeys {
  StageKey features;
  StageKey tables;
  struct Entry {
    crf::Configuration configuration;
    StageKey model;
    StageKey scores;
  };
  std::vector<Entry> configurations;
};
StatusOr<CrfStageKeys> CrfKeys(const StageContext& context);

struct CrfTrainingOptions {
  // Train only the configurations of these names (an unknown name is InvalidArgument).
  std::vector<std::string> only;
  // Called after every checkpoint is committed, with how many this run has written (tests use
  // it to kill the process there).
  std::function<void(int)> after_checkpoint;
  // Measure instead: one learning run per configuration on the whole training split, with the C
  // and epsilon its stored model chose (else the grids' first), reading and writing no model or
  // checkpoint (the tables stage runs as usual); the models go to `measured`.
  bool measure = false;
  std::vector<holiscene::CrfModel>* measured = nullptr;
};

// hs-train-crf: the tables, then the model of every configuration (or of those named). One
// summary per stage run.
StatusOr<std::vector<StageRunSummary>> RunCrfTrainingStages(const StageContext& context,
                                                            const CrfTrainingOptions& options = {});

// hs-score: the scores of every configuration (or of those named).
StatusOr<std::vector<StageRunSummary>> RunCrfScoresStages(const StageContext& context,
                                                          const std::vector<std::string>& only = {});

// Of a frame's evaluated ground-truth cuboids (classes 1..classes), how many (*objects) and how
// many one of its first k candidates overlaps with 3D IoU >= match_iou (*covered): the base
// recall's counts.
void CoveredTruth(const holiscene::FrameUnaries& frame, int k, double match_iou, int classes,
                  int64_t* covered, int64_t* objects);

// The configurations' candidate counts (crf.inference.k or {8, 15, 30, 50}).
std::vector<int> CrfScoreKs(const holiscene::CrfConfig& crf);

}  // namespace hs
