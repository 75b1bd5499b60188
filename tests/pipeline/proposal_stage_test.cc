// The proposal stages end to end on 12 synthetic frames (6 train): dataset, layout, gt-cuboids
// and boundaries once per process, then proposals, ranker and candidates in a temporary store
// holding a copy of their results. Checked: cache hits on a rerun; stored proposals consistent
// (masks, boxes, areas, features); proposals byte-identical with 1 and 2 threads; candidate
// sets that obey their suppression (no two kept candidates overlapping above nms_overlap, by
// region IoU and by 3D IoU, at
// most max_candidates, scores descending, every index a proposal with a cuboid); a ranker whose
// cross-validated correlation is above 0.3 (and, on the test frames it never saw, too); the
// recall and proposal evaluations; bad config values rejected, naming the field, before the
// stage writes anything. The upstream stages and the proposals are configured cheaply (no
// spectral cue, a 3x3 seed grid, 8 + 4 lambdas, 80 proposals a frame): ctest runs each test in
// a process of its own, so there are two tests, each checking much.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <span>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "lib/core/proto_text.h"
#include "lib/core/rng.h"
#include "lib/geometry/iou3d.h"
#include "lib/learn/svm.h"
#include "lib/pipeline/boundary_stage.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/evaluate.h"
#include "lib/pipeline/frame_data.h"
#include "lib/pipeline/gt_cuboids_stage.h"
#include "lib/pipeline/layout_stage.h"
#include "lib/pipeline/proposal_stage.h"
#include "lib/pipeline/synth_job.h"
#include "lib/segment/nms.h"
#include "lib/segment/segment_features.h"
#include "lib/store/lmdb_env.h"
#include "tests/pipeline/stage_test_util.h"
#include "tests/store/test_util.h"

namespace hs {
namespace {

const std::string kRepo = HS_SOURCE_DIR;
constexpr int kFrames = 12;
constexpr int kTrainFrames = 6;

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

StageContext ContextFor(ArtifactStore& store, const holiscene::ExperimentConfig& e,
                        int threads = 2) {
  return testing_util::ContextFor(store, e, threads);
}
using testing_util::CopyStore;
using testing_util::CountKeys;

// The synthetic frames and the upstream stages, once per process.
class ProposalStageTest : public testing::Test {
 protected:
  static holiscene::ExperimentConfig Experiment() {
    holiscene::ExperimentConfig e;
    e.mutable_dataset()->set_source(holiscene::DatasetConfig::NYUV2);
    e.mutable_dataset()->set_path(dir_->Sub("synth") + "/nyu_depth_v2_labeled.mat");
    e.mutable_gt_cuboids()->set_class_map(kRepo + "/configs/classes/nyu21.pbtxt");
    holiscene::BoundaryConfig& b = *e.mutable_boundaries();
    b.set_num_eigenvectors(0);
    b.set_train_frames(2);
    b.set_samples_per_frame(400);
    holiscene::ProposalsConfig& p = *e.mutable_proposals();
    p.set_grid(3);
    p.set_num_lambdas(8);
    p.set_num_uniform_lambdas(4);
    p.set_max_proposals(80);
    p.set_subframe_grid(4);    // 16 subframe seeds at the two default scales
    p.set_prerank_frames(3);   // the pre-ranker on 3 of the 6 training frames
    e.mutable_eval()->set_split("test");
    return e;
  }

  static void SetUpTestSuite() {
    dir_ = new testing_util::TempDir;
    experiment_ = new holiscene::ExperimentConfig;
    setup_error_ = new std::string;
    const Status s = RunUpstream();
    if (!s.ok()) *setup_error_ = s.ToString();
  }
  static void TearDownTestSuite() {
    upstream_.reset();
    delete experiment_;
    delete setup_error_;
    delete dir_;
  }
  void SetUp() override {
    if (!setup_error_->empty()) FAIL() << "the upstream stages did not run: " << *setup_error_;
  }

  static Status RunUpstream() {
    auto t0 = Clock::now();
    HS_RETURN_IF_ERROR(testing_util::WriteSmallDemoDataset(kRepo, dir_->Sub("synth"), kFrames,
                                                           kTrainFrames));
    std::printf("[timing] synthetic frames: %.1f s\n", SecondsSince(t0));

    *experiment_ = Experiment();
    HS_ASSIGN_OR_RETURN(upstream_, ArtifactStore::Open(dir_->Sub("upstream")));
    const StageContext context = ContextFor(*upstream_, *experiment_);
    t0 = Clock::now();
    HS_RETURN_IF_ERROR(RunDatasetStage(*upstream_, *experiment_, "/", context.runner).status());
    HS_RETURN_IF_ERROR(RunLayoutStage(context).status());
    HS_RETURN_IF_ERROR(RunGtCuboidsStage(context).status());
    HS_RETURN_IF_ERROR(RunBoundaryStages(context).status());
    std::printf("[timing] dataset, layout, gt-cuboids, boundaries: %.1f s\n", SecondsSince(t0));
    return Status::OK();
  }

  // A fresh store holding the upstream stages' results.
  static StatusOr<std::unique_ptr<ArtifactStore>> StoreWithUpstream(const std::string& name) {
    HS_ASSIGN_OR_RETURN(std::unique_ptr<ArtifactStore> store, ArtifactStore::Open(dir_->Sub(name)));
    HS_RETURN_IF_ERROR(CopyStore(*upstream_, *store));
    return store;
  }

  static testing_util::TempDir* dir_;
  static holiscene::ExperimentConfig* experiment_;
  static std::string* setup_error_;
  static std::unique_ptr<ArtifactStore> upstream_;
};
testing_util::TempDir* ProposalStageTest::dir_ = nullptr;
holiscene::ExperimentConfig* ProposalStageTest::experiment_ = nullptr;
std::string* ProposalStageTest::setup_error_ = nullptr;
std::unique_ptr<ArtifactStore> ProposalStageTest::upstream_;

RunLengthMask MaskOf(const holiscene::FrameProposals& fp, const holiscene::Proposal& p) {
  return ProposalMask(fp, p);
}

// Masks, boxes and features of every stored proposal agree with each other and the config.
void CheckProposals(ArtifactStore& store, const StageKey& key,
                    const holiscene::ExperimentConfig& e) {
  holiscene::FeatureNames names;
  ASSERT_TRUE(store.Get(key.ItemKey("@features"), &names).ok());
  ASSERT_EQ(names.names_size(), static_cast<int>(SegmentFeatureNames().size()));
  auto items = ListStageItems(store, key);
  ASSERT_TRUE(items.ok());
  ASSERT_EQ(items->size(), static_cast<size_t>(kFrames));
  int64_t total = 0, with_cuboid = 0;
  for (const std::string& item : *items) {
    SCOPED_TRACE(item);
    holiscene::FrameProposals fp;
    ASSERT_TRUE(store.Get(key.ItemKey(item), &fp).ok());
    EXPECT_EQ(fp.frame_id(), item);
    EXPECT_EQ(fp.width(), 320);
    EXPECT_EQ(fp.height(), 240);
    EXPECT_GT(fp.num_superpixels(), 0);
    EXPECT_GT(fp.proposals_size(), 0);
    EXPECT_LE(fp.proposals_size(), e.proposals().max_proposals());
    for (int i = 0; i < fp.proposals_size(); ++i) {
      const holiscene::Proposal& p = fp.proposals(i);
      const RunLengthMask mask = MaskOf(fp, p);
      ASSERT_TRUE(ValidateMask(mask, "mask").ok()) << i;
      EXPECT_EQ(MaskArea(mask), p.area()) << i;
      EXPECT_GE(p.area(), e.proposals().min_area()) << i;
      const PixelBox box = MaskBoundingBox(mask);
      EXPECT_EQ(box.x_min, p.x0()) << i;
      EXPECT_EQ(box.y_min, p.y0()) << i;
      EXPECT_EQ(box.x_max + 1, p.x1()) << i;
      EXPECT_EQ(box.y_max + 1, p.y1()) << i;
      EXPECT_EQ(p.features_size(), names.names_size()) << i;
      ++total;
      with_cuboid += p.has_cuboid();
    }
  }
  std::printf("proposals: %.1f a frame, %.0f%% with a cuboid\n",
              static_cast<double>(total) / kFrames,
              100.0 * with_cuboid / std::max<int64_t>(1, total));
  EXPECT_GT(with_cuboid, total / 2);
}

// Every candidate set ranks the proposals with a cuboid by score and keeps a suppressed subset.
void CheckCandidates(ArtifactStore& store, const StageKey& proposals, const StageKey& candidates,
                     const holiscene::CandidatesConfig& config) {
  auto items = ListStageItems(store, candidates);
  ASSERT_TRUE(items.ok());
  ASSERT_EQ(items->size(), static_cast<size_t>(kFrames));
  int64_t kept_total = 0;
  for (const std::string& item : *items) {
    SCOPED_TRACE(item);
    holiscene::FrameProposals fp;
    ASSERT_TRUE(store.Get(proposals.ItemKey(item), &fp).ok());
    holiscene::FrameCandidates fc;
    ASSERT_TRUE(store.Get(candidates.ItemKey(item), &fc).ok());
    EXPECT_EQ(fc.frame_id(), item);
    ASSERT_EQ(fc.ranked_size(), fc.scores_size());
    int with_cuboid = 0;
    for (const holiscene::Proposal& p : fp.proposals()) with_cuboid += p.has_cuboid();
    EXPECT_EQ(fc.ranked_size(), with_cuboid);  // every proposal with a cuboid, once
    std::vector<int> ranked(fc.ranked().begin(), fc.ranked().end());
    std::sort(ranked.begin(), ranked.end());
    EXPECT_TRUE(std::adjacent_find(ranked.begin(), ranked.end()) == ranked.end());
    for (int i = 0; i < fc.ranked_size(); ++i) {
      const int index = fc.ranked(i);
      ASSERT_GE(index, 0);
      ASSERT_LT(index, fp.proposals_size());
      EXPECT_TRUE(fp.proposals(index).has_cuboid()) << index;
      if (i > 0) {
        EXPECT_GE(fc.scores(i - 1), fc.scores(i)) << i;
      }
    }
    EXPECT_GT(fc.kept_size(), 0);
    EXPECT_LE(fc.kept_size(), config.max_candidates());
    kept_total += fc.kept_size();
    std::vector<RunLengthMask> kept;
    std::vector<Cuboid> kept_boxes;
    for (int index : fc.kept()) {
      ASSERT_GE(index, 0);
      ASSERT_LT(index, fp.proposals_size());
      ASSERT_TRUE(fp.proposals(index).has_cuboid()) << index;
      kept.push_back(MaskOf(fp, fp.proposals(index)));
      kept_boxes.push_back(CuboidFromProto(fp.proposals(index).cuboid()));
    }
    // The overlap the configuration suppresses by: region IoU or 3D IoU.
    const bool region = config.overlap() == "region";
    for (size_t a = 0; a < kept.size(); ++a)
      for (size_t b = a + 1; b < kept.size(); ++b)
        EXPECT_LE(region ? MaskIoU(kept[a], kept[b]) : IoU3d(kept_boxes[a], kept_boxes[b]),
                  config.nms_overlap())
            << config.overlap() << ": kept " << fc.kept(a) << " and " << fc.kept(b);
  }
  std::printf("candidates: %.1f kept a frame (at most %d)\n",
              static_cast<double>(kept_total) / kFrames, config.max_candidates());
}

void CheckRanker(ArtifactStore& store, const StageKey& ranker,
                 const holiscene::ExperimentConfig& e) {
  holiscene::RankerModel model;
  ASSERT_TRUE(store.Get(ranker.ItemKey("@model"), &model).ok());
  std::printf("ranker: %d rows of %d frames, C %g, gamma %g, cross-validated correlation %.3f, "
              "mse %.4f, mean target %.3f\n",
              model.train_samples(), model.train_frames(), model.c(), model.gamma(),
              model.cv_correlation(), model.cv_mse(), model.mean_target());
  for (const holiscene::RankerCvCell& cell : model.cv_grid())
    std::printf("  C %g gamma %g: correlation %.3f, mse %.4f\n", cell.c(), cell.gamma(),
                cell.correlation(), cell.mse());
  EXPECT_GT(model.train_samples(), 0);
  EXPECT_EQ(model.train_frames(), kTrainFrames);
  EXPECT_GT(model.cv_samples(), 0);
  EXPECT_LE(model.cv_samples(), model.train_samples());
  EXPECT_EQ(model.cv_folds(), e.ranker().cv_folds());
  // The default grid (config.proto): three values of C by three of gamma.
  EXPECT_EQ(model.cv_grid_size(), 3 * 3);
  EXPECT_EQ(model.feature_names_size(), static_cast<int>(SegmentFeatureNames().size()));
  // The figure: the features predict the best 3D IoU with correlation above 0.3.
  EXPECT_GT(model.cv_correlation(), 0.3);
  double best = -1;
  for (const holiscene::RankerCvCell& cell : model.cv_grid())
    best = std::max(best, cell.correlation());
  EXPECT_EQ(model.cv_correlation(), best);  // the chosen cell is a best one
  EXPECT_GE(model.mean_target(), 0.0);
  EXPECT_LE(model.mean_target(), 1.0);
}

double Pearson(const std::vector<double>& x, const std::vector<double>& y) {
  const double n = static_cast<double>(x.size());
  double mx = 0, my = 0;
  for (size_t i = 0; i < x.size(); ++i) mx += x[i] / n, my += y[i] / n;
  double sxy = 0, sxx = 0, syy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
    syy += (y[i] - my) * (y[i] - my);
  }
  return sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : 0.0;
}

// The ranker's scores on the test frames (which it never saw) against the proposals' best 3D
// IoU with the truth: the held-out counterpart of the cross-validated correlation, whose folds
// are drawn over rows and so share frames (and near-duplicate proposals) with their training
// folds.
void CheckHeldOutRanking(const StageContext& context, const StageKey& proposals,
                         const StageKey& candidates) {
  ArtifactStore& store = *context.store;
  auto dataset = DatasetStageKey(*context.experiment, context.experiment_dir);
  ASSERT_TRUE(dataset.ok());
  auto truth = GtCuboidsStageKey(context);
  ASSERT_TRUE(truth.ok());
  holiscene::Split split;
  ASSERT_TRUE(store.Get(dataset->ItemKey("@split"), &split).ok());
  ASSERT_EQ(split.test_size(), kFrames - kTrainFrames);
  std::vector<double> scores, targets;
  for (const std::string& item : split.test()) {
    holiscene::FrameProposals fp;
    ASSERT_TRUE(store.Get(proposals.ItemKey(item), &fp).ok()) << item;
    holiscene::FrameCandidates fc;
    ASSERT_TRUE(store.Get(candidates.ItemKey(item), &fc).ok()) << item;
    holiscene::FrameTruth ft;
    ASSERT_TRUE(store.Get(truth->ItemKey(item), &ft).ok()) << item;
    std::vector<Cuboid> objects;
    for (const auto* o : EvaluatedObjects(ft)) objects.push_back(CuboidFromProto(o->cuboid()));
    for (int i = 0; i < fc.ranked_size(); ++i) {
      const Cuboid c = CuboidFromProto(fp.proposals(fc.ranked(i)).cuboid());
      double best = 0;
      for (const Cuboid& o : objects) best = std::max(best, IoU3d(c, o));
      scores.push_back(fc.scores(i));
      targets.push_back(best);
    }
  }
  const double r = Pearson(scores, targets);
  std::printf("ranker on the test frames: correlation %.3f over %zu proposals\n", r,
              scores.size());
  EXPECT_GT(r, 0.3);  // measured 0.43 (the cross-validated figure is 0.90)
}

// A training frame's candidates are scored by the ranker of the folds without it, a test
// frame's by the whole split's: the scores stored are those models' predictions.
void CheckOutOfFoldScores(const StageContext& context, const StageKey& ranker,
                          const StageKey& proposals, const StageKey& candidates) {
  ArtifactStore& store = *context.store;
  auto dataset = DatasetStageKey(*context.experiment, context.experiment_dir);
  ASSERT_TRUE(dataset.ok());
  holiscene::Split split;
  ASSERT_TRUE(store.Get(dataset->ItemKey("@split"), &split).ok());
  holiscene::FoldAssignment folds;
  ASSERT_TRUE(store.Get(ranker.ItemKey("@folds"), &folds).ok());
  EXPECT_EQ(folds.folds(), std::min(kTrainFrames, context.experiment->ranker().folds()));
  ASSERT_EQ(folds.fold_of_frame_size(), split.train_size());  // the training frames, each once
  auto predictor_of = [&](const std::string& item) -> StatusOr<SvmPredictor> {
    holiscene::RankerModel m;
    const auto it = folds.fold_of_frame().find(item);
    HS_RETURN_IF_ERROR(store.Get(
        ranker.ItemKey(it == folds.fold_of_frame().end() ? "@model" : RankerFoldItem(it->second)),
        &m));
    if (it != folds.fold_of_frame().end()) {
      // Trained on the frames of the other folds only.
      int outside = 0;
      for (const auto& [frame, fold] : folds.fold_of_frame()) outside += fold != it->second;
      EXPECT_EQ(m.train_frames(), outside) << item;
    }
    return SvmPredictor::Create(m.svm());
  };
  holiscene::RankerModel whole_model;
  ASSERT_TRUE(store.Get(ranker.ItemKey("@model"), &whole_model).ok());
  auto whole = SvmPredictor::Create(whole_model.svm());
  ASSERT_TRUE(whole.ok());
  int frames = 0;
  double largest_difference = 0;  // between a training frame's scores and @model's
  for (const std::string& item : split.train()) ASSERT_TRUE(folds.fold_of_frame().count(item)) << item;
  for (const auto* list : {&split.train(), &split.test()})
    for (const std::string& item : *list) {
      SCOPED_TRACE(item);
      holiscene::FrameProposals fp;
      ASSERT_TRUE(store.Get(proposals.ItemKey(item), &fp).ok());
      holiscene::FrameCandidates fc;
      ASSERT_TRUE(store.Get(candidates.ItemKey(item), &fc).ok());
      auto predictor = predictor_of(item);
      ASSERT_TRUE(predictor.ok()) << predictor.status().ToString();
      for (int i = 0; i < fc.ranked_size(); ++i) {
        const holiscene::Proposal& p = fp.proposals(fc.ranked(i));
        const std::vector<double> row(p.features().begin(), p.features().end());
        EXPECT_NEAR(fc.scores(i), predictor->Predict(row), 1e-5) << i;  // stored as float
        if (list == &split.train())
          largest_difference =
              std::max(largest_difference, std::abs(whole->Predict(row) - fc.scores(i)));
      }
      ++frames;
    }
  EXPECT_EQ(frames, kFrames);
  // The fold models are other models than the whole split's: somewhere they score otherwise.
  EXPECT_GT(largest_difference, 1e-3);
}

void CheckEvaluations(const StageContext& context) {
  auto recall = EvaluateRecall(context);
  ASSERT_TRUE(recall.ok()) << recall.status().ToString();
  EXPECT_EQ(recall->frames, kFrames - kTrainFrames);
  EXPECT_GT(recall->objects, 0);
  ASSERT_EQ(recall->k.size(), 50u);
  ASSERT_EQ(recall->ranked.size(), 50u);
  ASSERT_EQ(recall->ranked_nms.size(), 50u);
  for (size_t i = 0; i < 50; ++i) {
    EXPECT_EQ(recall->k[i], static_cast<int>(i) + 1);
    for (const std::vector<double>* curve : {&recall->ranked, &recall->ranked_nms}) {
      EXPECT_GE((*curve)[i], 0.0) << i;
      EXPECT_LE((*curve)[i], 1.0) << i;
      if (i > 0) {
        EXPECT_GE((*curve)[i], (*curve)[i - 1]) << i;
      }
    }
  }
  EXPECT_LE(recall->ranked.back(), recall->recall_all_proposals);
  EXPECT_LE(recall->ranked_nms.back(), recall->recall_all_proposals);
  EXPECT_LE(recall->candidates_per_frame, context.experiment->candidates().max_candidates());
  std::printf("recall: %d objects in %d frames; at K = 8: %.3f (%.3f suppressed), K = 50: %.3f "
              "(%.3f), all proposals %.3f, median best IoU %.3f\n",
              recall->objects, recall->frames, recall->ranked[7], recall->ranked_nms[7],
              recall->ranked[49], recall->ranked_nms[49], recall->recall_all_proposals,
              recall->median_best_iou);

  auto proposals = EvaluateProposals(context);
  ASSERT_TRUE(proposals.ok()) << proposals.status().ToString();
  EXPECT_GT(proposals->objects, 0);
  EXPECT_GT(proposals->frames, 0);
  EXPECT_GE(proposals->region_recall_50, proposals->region_recall_70);
  std::printf("proposal quality: %d objects, best region IoU median %.3f, region recall@0.5 "
              "%.3f, @0.7 %.3f, cuboid recall@0.5 %.3f\n",
              proposals->objects, proposals->best_region_iou.median, proposals->region_recall_50,
              proposals->region_recall_70, proposals->cuboid_recall_50);
}

// A bad value fails the stage with InvalidArgument naming the field, before it writes anything.
void CheckBadConfigs(ArtifactStore& store, const holiscene::ExperimentConfig& good) {
  {
    holiscene::ExperimentConfig e = good;
    e.mutable_proposals()->set_borders("all,sideways");
    const StageContext context = ContextFor(store, e);
    auto key = ProposalsStageKey(context);
    ASSERT_TRUE(key.ok());
    auto run = RunProposalsStage(context);
    ASSERT_FALSE(run.ok());
    const std::string& m = run.status().message();
    EXPECT_TRUE(run.status().IsInvalidArgument()) << run.status().ToString();
    EXPECT_EQ(m.rfind("proposals", 0), 0u) << m;
    EXPECT_NE(m.find("borders"), std::string::npos) << m;
    EXPECT_NE(m.find("sideways"), std::string::npos) << m;
    EXPECT_EQ(CountKeys(store, key->Prefix()), 0);
  }
  {
    holiscene::ExperimentConfig e = good;
    e.mutable_proposals()->set_lambda_max(-3);  // below lambda_min
    const StageContext context = ContextFor(store, e);
    auto key = ProposalsStageKey(context);
    ASSERT_TRUE(key.ok());
    auto run = RunProposalsStage(context);
    ASSERT_FALSE(run.ok());
    EXPECT_TRUE(run.status().IsInvalidArgument()) << run.status().ToString();
    EXPECT_NE(run.status().message().find("proposals.lambda_max"), std::string::npos)
        << run.status().message();
    EXPECT_EQ(CountKeys(store, key->Prefix()), 0);
  }
  {
    holiscene::ExperimentConfig e = good;
    e.mutable_candidates()->set_overlap("area");
    const StageContext context = ContextFor(store, e);
    auto key = CandidatesStageKey(context);
    ASSERT_TRUE(key.ok());
    auto run = RunCandidatesStage(context);
    ASSERT_FALSE(run.ok());
    EXPECT_TRUE(run.status().IsInvalidArgument()) << run.status().ToString();
    EXPECT_NE(run.status().message().find("candidates.overlap"), std::string::npos)
        << run.status().message();
    EXPECT_NE(run.status().message().find("area"), std::string::npos);
    EXPECT_EQ(CountKeys(store, key->Prefix()), 0);
  }
  // Only the good runs' stages are in the store.
  EXPECT_EQ(CountKeys(store, "proposals/"), kFrames + 2);   // frames, @features, @manifest
  // @model, @folds, a model per fold, @manifest
  EXPECT_EQ(CountKeys(store, "ranker/"),
            3 + std::min(kTrainFrames, good.ranker().folds()));
  // frames and @manifest of the two candidate stages (3D IoU and region overlap)
  EXPECT_EQ(CountKeys(store, "candidates/"), 2 * (kFrames + 1));
}

TEST_F(ProposalStageTest, StagesRunCacheAndMeetTheirContracts) {
  auto store = StoreWithUpstream("chain");
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  const StageContext context = ContextFor(**store, *experiment_);
  auto t0 = Clock::now();
  auto proposals = RunProposalsStage(context);
  ASSERT_TRUE(proposals.ok()) << proposals.status().ToString();
  std::printf("[timing] proposals (2 threads): %.1f s\n", SecondsSince(t0));
  EXPECT_FALSE(proposals->cache_hit);
  EXPECT_EQ(proposals->computed, kFrames);
  t0 = Clock::now();
  auto ranker = RunRankerStage(context);
  ASSERT_TRUE(ranker.ok()) << ranker.status().ToString();
  std::printf("[timing] ranker: %.1f s\n", SecondsSince(t0));
  EXPECT_FALSE(ranker->cache_hit);
  t0 = Clock::now();
  auto candidates = RunCandidatesStage(context);
  ASSERT_TRUE(candidates.ok()) << candidates.status().ToString();
  std::printf("[timing] candidates: %.1f s\n", SecondsSince(t0));
  EXPECT_FALSE(candidates->cache_hit);
  EXPECT_EQ(candidates->computed, kFrames);

  // A rerun of each is a cache hit of the same key.
  auto proposals_again = RunProposalsStage(context);
  ASSERT_TRUE(proposals_again.ok()) << proposals_again.status().ToString();
  EXPECT_TRUE(proposals_again->cache_hit);
  EXPECT_EQ(proposals_again->computed, 0);
  EXPECT_EQ(proposals_again->key, proposals->key);
  auto ranker_again = RunRankerStage(context);
  ASSERT_TRUE(ranker_again.ok()) << ranker_again.status().ToString();
  EXPECT_TRUE(ranker_again->cache_hit);
  EXPECT_EQ(ranker_again->key, ranker->key);
  auto candidates_again = RunCandidatesStage(context);
  ASSERT_TRUE(candidates_again.ok()) << candidates_again.status().ToString();
  EXPECT_TRUE(candidates_again->cache_hit);
  EXPECT_EQ(candidates_again->computed, 0);
  EXPECT_EQ(candidates_again->key, candidates->key);

  {
    SCOPED_TRACE("proposals");
    CheckProposals(**store, proposals->key, *experiment_);
  }
  {
    SCOPED_TRACE("candidates");
    CheckCandidates(**store, proposals->key, candidates->key, experiment_->candidates());
  }
  {
    // The other overlap measure: a stage of its own (a new key), obeying its suppression.
    SCOPED_TRACE("candidates by region overlap");
    holiscene::ExperimentConfig other = *experiment_;
    other.mutable_candidates()->set_overlap(
        experiment_->candidates().overlap() == "region" ? "iou3d" : "region");
    const StageContext other_context = ContextFor(**store, other);
    auto other_candidates = RunCandidatesStage(other_context);
    ASSERT_TRUE(other_candidates.ok()) << other_candidates.status().ToString();
    EXPECT_NE(other_candidates->key, candidates->key);
    CheckCandidates(**store, proposals->key, other_candidates->key, other.candidates());
  }
  {
    SCOPED_TRACE("ranker");
    CheckRanker(**store, ranker->key, *experiment_);
  }
  {
    SCOPED_TRACE("held-out ranking");
    CheckHeldOutRanking(context, proposals->key, candidates->key);
  }
  {
    SCOPED_TRACE("out-of-fold scores");
    CheckOutOfFoldScores(context, ranker->key, proposals->key, candidates->key);
  }
  {
    SCOPED_TRACE("evaluations");
    CheckEvaluations(context);
  }
  {
    SCOPED_TRACE("pre-ranker");
    // Its model is a complete stage of its own with one weight per feature and its square; every
    // proposal carries its score, and the frame's capped segments are the best scored.
    auto model_key = PrerankModelStageKey(context);
    ASSERT_TRUE(model_key.ok() && model_key->has_value());
    EXPECT_TRUE(RequireComplete(**store, **model_key).ok());
    holiscene::PrerankModel model;
    ASSERT_TRUE((*store)->Get((*model_key)->ItemKey("@model"), &model).ok());
    const int f = static_cast<int>(PrerankFeatureNames().size());
    EXPECT_EQ(model.mean_size(), f);
    EXPECT_EQ(model.weights_size(), 2 * f);
    EXPECT_EQ(model.train_frames(), 3);
    EXPECT_GT(model.train_rows(), 100);
    EXPECT_GT(model.correlation(), 0.2);  // cheap features do carry the cuboid's overlap
    EXPECT_GE(model.kept_good(), 0.0);
    EXPECT_LE(model.kept_good(), 1.0);
    auto samples_key = PrerankSamplesStageKey(context);
    ASSERT_TRUE(samples_key.ok());
    EXPECT_EQ(CountKeys(**store, samples_key->Prefix()), 3 + 2);  // frames, @features, @manifest
    holiscene::FrameProposals fp;
    auto items = ListStageItems(**store, proposals->key);
    ASSERT_TRUE(items.ok() && !items->empty());
    ASSERT_TRUE((*store)->Get(proposals->key.ItemKey(items->front()), &fp).ok());
    for (const holiscene::Proposal& p : fp.proposals()) EXPECT_TRUE(p.has_prerank_score());
    // Another experiment's pre-ranker: its key, not a new one; one without a pre-ranker of its
    // own is refused by name.
    const std::string other_path = dir_->Sub("other.pbtxt");
    std::ofstream(other_path) << ToTextFormat(*experiment_);
    holiscene::ExperimentConfig borrowing = *experiment_;
    borrowing.mutable_proposals()->set_prerank_model_from(other_path);
    auto borrowed = PrerankModelStageKey(ContextFor(**store, borrowing));
    ASSERT_TRUE(borrowed.ok()) << borrowed.status().ToString();
    ASSERT_TRUE(borrowed->has_value());
    EXPECT_EQ((*borrowed)->ToString(), (*model_key)->ToString());
    holiscene::ExperimentConfig without = *experiment_;
    without.mutable_proposals()->set_prerank_frames(0);
    std::ofstream(other_path) << ToTextFormat(without);
    auto refused = PrerankModelStageKey(ContextFor(**store, borrowing));
    ASSERT_FALSE(refused.ok());
    EXPECT_NE(refused.status().message().find("proposals.prerank_model_from"), std::string::npos)
        << refused.status().message();
    // No pre-ranker: no such stage, and another proposals key.
    auto none = PrerankModelStageKey(ContextFor(**store, without));
    ASSERT_TRUE(none.ok());
    EXPECT_FALSE(none->has_value());
    auto none_key = ProposalsStageKey(ContextFor(**store, without));
    ASSERT_TRUE(none_key.ok());
    EXPECT_NE(none_key->ToString(), proposals->key.ToString());
  }
  {
    SCOPED_TRACE("bad configs");
    CheckBadConfigs(**store, *experiment_);
  }
}

TEST(PrerankModelTest, RidgeRecoversALinearAndSquaredTarget) {
  // Targets made from feature 0 and the square of feature 1 (standardised), plus little noise:
  // the fit's predictions follow them, and too few rows is a clear error.
  const int f = static_cast<int>(PrerankFeatureNames().size());
  Rng rng(3);
  std::vector<float> x, y;
  for (int r = 0; r < 2000; ++r) {
    std::vector<float> row(f);
    for (float& v : row) v = static_cast<float>(rng.Normal());
    x.insert(x.end(), row.begin(), row.end());
    y.push_back(static_cast<float>(0.3 + 0.1 * row[0] + 0.05 * row[1] * row[1] + 0.005 * rng.Normal()));
  }
  auto model = FitPrerankModel(x, y, 10, 1.0);
  ASSERT_TRUE(model.ok()) << model.status().ToString();
  EXPECT_GT(model->correlation(), 0.99);
  double worst = 0;
  for (int r = 0; r < 2000; ++r)
    worst = std::max(worst, std::abs(PrerankScore(*model, std::span<const float>(&x[r * f], f)) - y[r]));
  EXPECT_LT(worst, 0.05);
  auto few = FitPrerankModel(std::span<const float>(x.data(), 5 * f), std::span<const float>(y.data(), 5), 1, 1.0);
  ASSERT_FALSE(few.ok());
  EXPECT_NE(few.status().message().find("prerank-model"), std::string::npos);
}

TEST_F(ProposalStageTest, ProposalsDoNotDependOnTheThreadCount) {
  auto one = StoreWithUpstream("one");
  auto two = StoreWithUpstream("two");
  ASSERT_TRUE(one.ok() && two.ok());
  auto t0 = Clock::now();
  auto run_one = RunProposalsStage(ContextFor(**one, *experiment_, 1));
  ASSERT_TRUE(run_one.ok()) << run_one.status().ToString();
  std::printf("[timing] proposals (1 thread): %.1f s\n", SecondsSince(t0));
  t0 = Clock::now();
  auto run_two = RunProposalsStage(ContextFor(**two, *experiment_, 2));
  ASSERT_TRUE(run_two.ok()) << run_two.status().ToString();
  std::printf("[timing] proposals (2 threads): %.1f s\n", SecondsSince(t0));
  EXPECT_FALSE(run_one->cache_hit);
  EXPECT_FALSE(run_two->cache_hit);
  ASSERT_EQ(run_one->key, run_two->key);
  auto items = ListStageItems(**two, run_two->key);
  ASSERT_TRUE(items.ok());
  ASSERT_EQ(items->size(), static_cast<size_t>(kFrames));
  for (const std::string& item : *items) {
    holiscene::FrameProposals a, b;
    ASSERT_TRUE((*one)->Get(run_one->key.ItemKey(item), &a).ok()) << item;
    ASSERT_TRUE((*two)->Get(run_two->key.ItemKey(item), &b).ok()) << item;
    EXPECT_GT(a.proposals_size(), 0) << item;
    EXPECT_EQ(a.SerializeAsString(), b.SerializeAsString()) << item;
  }
}

}  // namespace
}  // namespace hs
