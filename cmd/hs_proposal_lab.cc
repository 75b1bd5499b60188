// hs-proposal-lab: proposal settings tried on a validation part of the training split, nothing
// stored. For choosing proposals / ranker / candidates settings without touching the test split.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include <fmt/format.h>

#include "cmd/common.h"
#include "lib/core/logging.h"
#include "lib/core/proto_text.h"
#include "lib/core/stopwatch.h"
#include "lib/eval/recall.h"
#include "lib/geometry/iou3d.h"
#include "lib/learn/svm.h"
#include "lib/pipeline/boundary_stage.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/evaluate.h"
#include "lib/pipeline/frame_data.h"
#include "lib/pipeline/gt_cuboids_stage.h"
#include "lib/pipeline/layout_stage.h"
#include "lib/pipeline/proposal_stage.h"
#include "schemas/proposals.pb.h"

namespace {

using hs::Status;
using hs::StatusOr;

struct FrameResult {
  holiscene::FrameTruth truth;
  holiscene::FrameProposals proposals;
  std::vector<hs::ObjectProposalOutcome> outcomes;
  std::vector<double> oracle_iou;  // per outcome: the box of the true mask on the grid
  std::vector<uint8_t> seeded;     // per outcome: a grid seed's centre falls on its mask
  hs::ProposalTimings timings;
  double ms = 0;
};

// Every `every`-th of `frames` starting at `offset`, at most `limit` (0 = all).
std::vector<std::string> Every(const std::vector<std::string>& frames, int every, int offset,
                               int limit) {
  std::vector<std::string> out;
  for (size_t i = offset; i < frames.size(); i += every) {
    if (limit > 0 && static_cast<int>(out.size()) >= limit) break;
    out.push_back(frames[i]);
  }
  return out;
}

Status ComputeFrames(const hs::StageContext& context, const holiscene::ExperimentConfig& trial,
                     const std::vector<std::string>& items, bool measure, int threads,
                     std::vector<FrameResult>* results, const hs::ProposalOptions& options = {},
                     std::vector<std::vector<std::vector<float>>>* cheap = nullptr) {
  hs::ArtifactStore& store = *context.store;
  HS_ASSIGN_OR_RETURN(hs::StageKey dataset,
                      hs::DatasetStageKey(*context.experiment, context.experiment_dir));
  HS_ASSIGN_OR_RETURN(hs::StageKey layout, hs::LayoutStageKey(context));
  HS_ASSIGN_OR_RETURN(hs::StageKey boundaries, hs::BoundariesStageKey(context));
  HS_ASSIGN_OR_RETURN(hs::StageKey truth, hs::GtCuboidsStageKey(context));
  for (const hs::StageKey& key : {dataset, layout, boundaries, truth})
    HS_RETURN_IF_ERROR(hs::RequireComplete(store, key));
  results->assign(items.size(), {});
  if (cheap) cheap->assign(items.size(), {});
  std::atomic<size_t> next{0};
  std::mutex mutex;
  Status failure;
  auto work = [&] {
    for (size_t i = next++; i < items.size(); i = next++) {
      auto one = [&]() -> Status {
        const std::string& item = items[i];
        FrameResult& r = (*results)[i];
        hs::ProposalInputs in;
        HS_RETURN_IF_ERROR(hs::ReadProposalInputs(store, dataset, layout, boundaries, item, &in));
        const holiscene::Frame& frame = in.frame;
        const holiscene::RoomLayout& room = in.layout;
        const holiscene::BoundaryMaps& maps = in.maps;
        HS_RETURN_IF_ERROR(store.Get(truth.ItemKey(item), &r.truth));
        const auto t0 = hs::SteadyClock::now();
        HS_ASSIGN_OR_RETURN(r.proposals,
                            hs::ComputeFrameProposals(frame, room, maps, trial, &r.timings,
                                                      [&] {
                                                        hs::ProposalOptions o = options;
                                                        if (cheap) o.cheap_features = &(*cheap)[i];
                                                        return o;
                                                      }()));
        r.ms = hs::MsSince(t0);
        if (!measure) return Status::OK();
        HS_ASSIGN_OR_RETURN(r.outcomes,
                            hs::MeasureFrameProposals(frame, r.proposals, r.truth, item));
        HS_ASSIGN_OR_RETURN(hs::ProposalGrid grid, hs::ProposalGrid::Prepare(frame, room, maps));
        HS_ASSIGN_OR_RETURN(cv::Mat labels, hs::LabelsOf(frame));
        HS_ASSIGN_OR_RETURN(cv::Mat instances, hs::InstancesOf(frame));
        for (const hs::ObjectProposalOutcome& o : r.outcomes) {
          const cv::Mat m =
              hs::ObjectMaskOnGrid(labels, instances, *o.object, grid.width(), grid.height());
          HS_ASSIGN_OR_RETURN(hs::SegmentBox box, grid.FitBox(m, trial.proposals()));
          bool seeded = false;
          const int g = trial.proposals().grid();
          for (int j = 0; j < g && !seeded; ++j)
            for (int i = 0; i < g && !seeded; ++i) {
              const int cx = static_cast<int>(std::lround((i + 1.0) * m.cols / (g + 1.0)));
              const int cy = static_cast<int>(std::lround((j + 1.0) * m.rows / (g + 1.0)));
              seeded = m.at<uint8_t>(std::min(cy, m.rows - 1), std::min(cx, m.cols - 1)) != 0;
            }
          r.seeded.push_back(seeded);
          r.oracle_iou.push_back(
              box.has_cuboid ? hs::IoU3d(box.cuboid, hs::CuboidFromProto(o.object->cuboid())) : 0);
        }
        return Status::OK();
      };
      Status s = one();
      if (!s.ok()) {
        std::lock_guard<std::mutex> lock(mutex);
        if (failure.ok()) failure = s.WithContext(items[i]);
        return;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(work);
  for (std::thread& t : pool) t.join();
  return failure;
}

// Rows of the ranker's regression: every proposal with its best 3D IoU.
void AddRankerRows(const FrameResult& r, std::vector<double>* x, std::vector<double>* y) {
  for (const holiscene::Proposal& p : r.proposals.proposals())
    x->insert(x->end(), p.features().begin(), p.features().end());
  const std::vector<double> best = hs::ProposalBestIoUs(r.proposals, r.truth);
  y->insert(y->end(), best.begin(), best.end());
}

Status Run(const hs::StageContext& context, const std::string& set, int every, int offset,
           int limit, int ranker_offset, int ranker_limit, int prerank_offset, int prerank_limit,
           double c, double gamma, int threads, bool by_class, bool per_frame_targets) {
  holiscene::ExperimentConfig trial = *context.experiment;
  if (!set.empty()) {
    holiscene::ExperimentConfig overrides;
    HS_RETURN_IF_ERROR(hs::ParseTextProto(set, "--set", &overrides));
    trial.MergeFrom(overrides);
  }
  hs::ArtifactStore& store = *context.store;
  HS_ASSIGN_OR_RETURN(hs::StageKey dataset,
                      hs::DatasetStageKey(*context.experiment, context.experiment_dir));
  holiscene::Split split;
  HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey("@split"), &split));
  const std::vector<std::string> train(split.train().begin(), split.train().end());
  const std::vector<std::string> validation = Every(train, every, offset, limit);
  if (validation.empty()) return Status::FailedPrecondition("no training frames to validate on");

  // The pre-ranker, as the prerank-model stage learns it, on other training frames.
  std::optional<holiscene::PrerankModel> prerank;
  hs::ProposalOptions options;
  if (prerank_limit > 0) {
    const std::vector<std::string> frames = Every(train, every, prerank_offset, prerank_limit);
    std::vector<FrameResult> all;
    std::vector<std::vector<std::vector<float>>> cheap;
    hs::ProposalOptions keep_all;
    keep_all.keep_all = true;
    HS_RETURN_IF_ERROR(ComputeFrames(context, trial, frames, false, threads, &all, keep_all, &cheap));
    std::vector<float> x, y;
    for (size_t f = 0; f < all.size(); ++f) {
      std::vector<double> rx, ry;
      AddRankerRows(all[f], &rx, &ry);
      for (size_t i = 0; i < ry.size(); ++i) {
        x.insert(x.end(), cheap[f][i].begin(), cheap[f][i].end());
        y.push_back(static_cast<float>(ry[i]));
      }
    }
    HS_ASSIGN_OR_RETURN(prerank, hs::FitPrerankModel(x, y, static_cast<int>(all.size()),
                                                     trial.proposals().prerank_l2()));
    options.prerank = &*prerank;
    std::printf("pre-ranker: %d segments of %d frames, correlation %.3f\n", prerank->train_rows(),
                prerank->train_frames(), prerank->correlation());
  }
  std::vector<FrameResult> val;
  auto t0 = hs::SteadyClock::now();
  HS_RETURN_IF_ERROR(ComputeFrames(context, trial, validation, true, threads, &val, options));
  const double wall = hs::MsSince(t0) / 1000;
  std::vector<hs::ObjectProposalOutcome> outcomes;
  std::vector<double> oracle;
  std::vector<uint8_t> seeded;
  hs::ProposalTimings total;
  double ms = 0, proposals = 0;
  for (const FrameResult& r : val) {
    outcomes.insert(outcomes.end(), r.outcomes.begin(), r.outcomes.end());
    oracle.insert(oracle.end(), r.oracle_iou.begin(), r.oracle_iou.end());
    seeded.insert(seeded.end(), r.seeded.begin(), r.seeded.end());
    ms += r.ms;
    proposals += r.proposals.proposals_size();
    total.superpixels_ms += r.timings.superpixels_ms;
    total.models_ms += r.timings.models_ms;
    total.max_flow_ms += r.timings.max_flow_ms;
    total.fitting_ms += r.timings.fitting_ms;
    total.features_ms += r.timings.features_ms;
    total.segments += r.timings.segments;
  }
  const double n = static_cast<double>(val.size());
  const hs::ProposalEvaluation e = hs::SummarizeProposalOutcomes(outcomes);
  int oracle_ok = 0;
  for (double v : oracle) oracle_ok += v > 0.5;
  std::printf("validation: %zu training frames (every %d from %d), %d objects, %.1f proposals "
              "(%.0f segments) per frame\n",
              val.size(), every, offset, e.objects, proposals / n, total.segments / n);
  std::printf("  ms per frame %.0f (superpixels %.0f, models %.0f, max-flow %.0f, cuboids %.0f, "
              "features %.0f); wall %.1f s\n",
              ms / n, total.superpixels_ms / n, total.models_ms / n, total.max_flow_ms / n,
              total.fitting_ms / n, total.features_ms / n, wall);
  std::printf("  all proposals: 3D IoU > 0.5 for %.3f; region IoU > 0.5 for %.3f, > 0.7 for %.3f; "
              "good segment -> good box %.3f\n",
              e.cuboid_recall_50, e.region_recall_50, e.region_recall_70, e.cuboid_given_region_70);
  std::printf("  the true mask's own box: 3D IoU > 0.5 for %.3f\n",
              oracle.empty() ? 0.0 : static_cast<double>(oracle_ok) / oracle.size());
  {
    int with_seed = 0, with_seed_found = 0, without_found = 0;
    for (size_t i = 0; i < outcomes.size(); ++i) {
      const bool found = outcomes[i].best_region_iou > 0.5;
      if (seeded[i]) ++with_seed, with_seed_found += found;
      else without_found += found;
    }
    const int without = static_cast<int>(outcomes.size()) - with_seed;
    std::printf("  a grid seed on the object: %.3f of them; region IoU > 0.5 for %.3f of those, "
                "%.3f of the others\n",
                outcomes.empty() ? 0.0 : static_cast<double>(with_seed) / outcomes.size(),
                with_seed ? static_cast<double>(with_seed_found) / with_seed : 0.0,
                without ? static_cast<double>(without_found) / without : 0.0);
  }
  for (const auto* part : {&e.by_size, by_class ? &e.by_class : nullptr}) {
    if (!part) continue;
    for (const auto& [name, b] : *part)
      std::printf("    %-14s %5d objects: region > .5 %.3f, 3D > .5 %.3f, fit failures %d\n",
                  name.c_str(), b.objects, static_cast<double>(b.region_50) / b.objects,
                  static_cast<double>(b.cuboid_50) / b.objects, b.fit_failures);
  }
  if (ranker_limit <= 0) return Status::OK();

  // The ranker: an SVR at the given C and gamma on other training frames, as hs-train-ranker
  // trains one (without its cross-validation).
  const std::vector<std::string> ranker_frames = Every(train, every, ranker_offset, ranker_limit);
  std::vector<FrameResult> fit_frames;
  HS_RETURN_IF_ERROR(ComputeFrames(context, trial, ranker_frames, false, threads, &fit_frames, options));
  std::vector<double> x, y;
  for (const FrameResult& r : fit_frames) {
    const size_t first = y.size();
    AddRankerRows(r, &x, &y);
    if (per_frame_targets) {  // the frame's best proposal 1, the others relative to it
      double best = 0;
      for (size_t i = first; i < y.size(); ++i) best = std::max(best, y[i]);
      for (size_t i = first; i < y.size() && best > 0; ++i) y[i] /= best;
    }
  }
  const int features = static_cast<int>(hs::SegmentFeatureNames().size());
  std::vector<double> xs, ys;
  const size_t rows = y.size(), keep = std::min<size_t>(rows, trial.ranker().max_samples());
  for (size_t i = 0; i < keep; ++i) {
    const size_t r = i * rows / keep;
    xs.insert(xs.end(), x.begin() + r * features, x.begin() + (r + 1) * features);
    ys.push_back(y[r]);
  }
  hs::SvmOptions svm_options;
  svm_options.type = hs::SvmType::kEpsilonSvr;
  svm_options.epsilon = trial.ranker().epsilon();
  svm_options.seed = trial.seed();
  svm_options.c = c;
  svm_options.gamma = gamma;
  HS_ASSIGN_OR_RETURN(holiscene::SvmModel model, hs::TrainSvm(xs, features, ys, svm_options));
  HS_ASSIGN_OR_RETURN(hs::SvmPredictor predictor, hs::SvmPredictor::Create(model));

  HS_ASSIGN_OR_RETURN(const hs::NmsOptions nms, hs::CandidatesNmsOptions(trial.candidates()));
  std::vector<hs::RecallFrame> ranked(val.size()), suppressed(val.size());
  const std::vector<double> extra_nms = {0.3, 0.4, 0.6};
  std::vector<std::vector<hs::RecallFrame>> extra(extra_nms.size(), std::vector<hs::RecallFrame>(val.size()));
  for (size_t f = 0; f < val.size(); ++f) {
    const FrameResult& r = val[f];
    std::vector<double> scores;
    std::vector<hs::RunLengthMask> masks;
    std::vector<hs::Cuboid> boxes;
    for (const holiscene::Proposal& p : r.proposals.proposals()) {
      if (!p.has_cuboid()) continue;
      scores.push_back(predictor.Predict(std::vector<double>(p.features().begin(), p.features().end())));
      masks.push_back(hs::ProposalMask(r.proposals, p));
      boxes.push_back(hs::CuboidFromProto(p.cuboid()));
    }
    for (const auto* o : hs::EvaluatedObjects(r.truth)) {
      ranked[f].truth.push_back(hs::CuboidFromProto(o->cuboid()));
      suppressed[f].truth.push_back(ranked[f].truth.back());
    }
    std::vector<int> order(scores.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return scores[a] > scores[b]; });
    for (int o : order) ranked[f].ranked_candidates.push_back(boxes[o]);
    HS_ASSIGN_OR_RETURN(std::vector<int> kept,
                        hs::NonMaximumSuppression(scores, hs::NmsCandidates{masks, {}, boxes}, nms));
    for (int k : kept) suppressed[f].ranked_candidates.push_back(boxes[k]);
    for (size_t t = 0; t < extra_nms.size(); ++t) {
      hs::NmsOptions other = nms;
      other.threshold = extra_nms[t];
      HS_ASSIGN_OR_RETURN(std::vector<int> kept2,
                          hs::NonMaximumSuppression(scores, hs::NmsCandidates{masks, {}, boxes}, other));
      extra[t][f].truth = suppressed[f].truth;
      for (int k : kept2) extra[t][f].ranked_candidates.push_back(boxes[k]);
    }
  }
  hs::RecallOptions recall_options;
  HS_ASSIGN_OR_RETURN(hs::RecallCurve a, hs::ComputeBaseRecall(ranked, recall_options));
  HS_ASSIGN_OR_RETURN(hs::RecallCurve b, hs::ComputeBaseRecall(suppressed, recall_options));
  std::printf("  ranker: %zu rows of %zu frames (C %g, gamma %g)\n", ys.size(), fit_frames.size(),
              c, gamma);
  std::vector<hs::RecallCurve> others;
  for (const auto& frames : extra) {
    HS_ASSIGN_OR_RETURN(hs::RecallCurve o, hs::ComputeBaseRecall(frames, recall_options));
    others.push_back(std::move(o));
  }
  for (int k : {8, 15, 30, 50}) {
    std::printf("    K = %2d: ranked %.3f, with NMS %.3f", k, a.recall[k - 1], b.recall[k - 1]);
    for (size_t t = 0; t < others.size(); ++t)
      std::printf("; NMS at %.1f %.3f", extra_nms[t], others[t].recall[k - 1]);
    std::printf("\n");
  }
  return Status::OK();
}

}  // namespace

int main(int argc, char** argv) {
  constexpr char kProgram[] = "hs-proposal-lab";
  CLI::App app{
      "hs-proposal-lab: proposals computed with changed settings on a validation part of the\n"
      "training split (every N-th training frame), measured against the ground-truth cuboids\n"
      "and masks, nothing stored: the pool's recall (3D IoU > 0.5), region IoU, the box the true\n"
      "mask itself gives, by visible size (and class), time per frame; with --ranker-frames, an\n"
      "SVR ranker fitted on other training frames and the ranked recall at K = 8, 15, 30, 50.\n"
      "Reads: dataset, layout, boundaries, gt-cuboids of the experiment.\n"
      "Example:\n"
      "  hs-proposal-lab --experiment experiments/nyu-like/experiment.pbtxt \\\n"
      "    --set 'proposals { grid: 11 }' --every 10 --ranker-frames 80",
      "hs-proposal-lab"};
  hs::cmd::CommonFlags flags;
  hs::cmd::AddCommonFlags(app, &flags);
  std::string experiment_path, set;
  int every = 10, offset = 0, limit = 0, ranker_offset = 5, ranker_limit = 0, threads = 0;
  int prerank_offset = 3, prerank_limit = 0;
  double c = 2, gamma = 0.1;
  bool by_class = false, per_frame_targets = false;
  app.add_option("--experiment", experiment_path, "experiment.pbtxt")->required();
  app.add_option("--set", set, "experiment fields to change, protobuf text (e.g. 'proposals { grid: 11 }')");
  app.add_option("--every", every, "validate on every N-th training frame (default 10)")->check(CLI::Range(1, 100000));
  app.add_option("--offset", offset, "starting at this one (default 0)")->check(CLI::Range(0, 100000));
  app.add_option("--frames", limit, "at most this many validation frames (default all)");
  app.add_option("--ranker-frames", ranker_limit, "frames to fit the ranker on (every N-th from --ranker-offset); 0 = no ranking");
  app.add_option("--ranker-offset", ranker_offset, "(default 5)")->check(CLI::Range(0, 100000));
  app.add_option("--prerank-frames", prerank_limit, "fit a pre-ranker on this many frames (every N-th from --prerank-offset) and let it choose the capped segments; 0 = none");
  app.add_option("--prerank-offset", prerank_offset, "(default 3)")->check(CLI::Range(0, 100000));
  app.add_option("--c", c, "the ranker's C (default 2)");
  app.add_option("--gamma", gamma, "the ranker's gamma (default 0.1)");
  app.add_option("--threads", threads, "worker threads (default all cores)");
  app.add_flag("--by-class", by_class, "the per-class breakdown too");
  app.add_flag("--per-frame-targets", per_frame_targets,
               "the ranker learns each proposal's IoU over its frame's best (the order within a frame)");
  CLI11_PARSE(app, argc, argv);
  hs::InitLogging(flags.verbosity);
  if (offset == ranker_offset && ranker_limit > 0)
    return hs::cmd::Report(kProgram, Status::InvalidArgument(
        "--ranker-offset: equals --offset (the ranker would fit on the validation frames)"));
  auto session = hs::cmd::OpenExperiment(app, flags, experiment_path, /*create=*/false, threads);
  if (!session.ok()) return hs::cmd::Report(kProgram, session.status());
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  return hs::cmd::Report(kProgram, Run((*session)->context, set, every, offset, limit,
                                       ranker_offset, ranker_limit, prerank_offset,
                                       prerank_limit, c, gamma, threads, by_class,
                                       per_frame_targets));
}
