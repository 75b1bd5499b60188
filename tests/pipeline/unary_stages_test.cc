// The unary stages end to end on 12 synthetic frames (6 train): the upstream stages once per
// process (dataset, layout, gt-cuboids, boundaries, cheap proposals, ranker, candidates), then
// superpixels, descriptors, unary-models and features in temporary stores holding a copy of
// them. Checked: a superpixel map covers every pixel exactly once; cache hits on a rerun; every
// fold model never saw its own fold's frames (by construction: its recorded frames, and the
// rows it was trained on), and the features of a training frame are its fold's models' scores;
// a stored model read back predicts what the features stage stored; models are identical when
// trained twice, with 1 and with 2 threads; the unary evaluation's figures are fractions; a bad
// config fails naming the field and writes nothing. Then the CRF stages over those features:
// tables, models and scores cache on a rerun, Table 1 reads them back, a training process killed
// with SIGKILL after a checkpoint resumes to the same weights, bit for bit, as an uninterrupted
// run, and bad CRF configs fail naming the field; hs-show's detection view draws the scores and
// names what there is for a bad configuration or K. Everything upstream is configured cheaply.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <csignal>
#include <set>
#include <string>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "lib/core/proto_text.h"
#include "lib/features/geometry_features.h"
#include "lib/geometry/iou3d.h"
#include "lib/pipeline/boundary_stage.h"
#include "lib/pipeline/crf_evaluation.h"
#include "lib/pipeline/crf_stage.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/descriptor_stage.h"
#include "lib/pipeline/detection_evaluation.h"
#include "lib/pipeline/evaluate.h"
#include "lib/pipeline/features_stage.h"
#include "lib/pipeline/frame_data.h"
#include "lib/pipeline/gt_cuboids_stage.h"
#include "lib/pipeline/layout_stage.h"
#include "lib/pipeline/proposal_stage.h"
#include "lib/pipeline/show.h"
#include "lib/pipeline/superpixel_stage.h"
#include "lib/pipeline/synth_job.h"
#include "lib/pipeline/unary_evaluation.h"
#include "lib/pipeline/unary_models_stage.h"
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

StageContext ContextFor(ArtifactStore& store, const holiscene::ExperimentConfig& e, int threads = 2) {
  return testing_util::ContextFor(store, e, threads);
}
using testing_util::CopyStore;

// Every key and raw value under `prefix`.
std::vector<std::pair<std::string, std::string>> Values(ArtifactStore& store, const std::string& prefix) {
  std::vector<std::pair<std::string, std::string>> out;
  auto txn = store.env().BeginRead();
  if (!txn.ok()) return out;
  (void)ScanPrefix(**txn, prefix, [&](std::string_view k, std::string_view v) {
    out.emplace_back(std::string(k), std::string(v));
    return true;
  });
  return out;
}

class UnaryStagesTest : public testing::Test {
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
    p.set_max_proposals(80);
    e.mutable_ranker()->set_max_samples(400);
    e.mutable_ranker()->set_cv_samples(200);
    e.mutable_descriptors()->set_train_frames(3);
    holiscene::UnaryModelsConfig& u = *e.mutable_unary_models();
    u.set_folds(3);
    u.set_segmentation_samples(3000);
    u.set_max_rows(600);
    u.set_cv_rows(300);
    u.set_min_scene_frames(2);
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
    *experiment_ = Experiment();
    HS_ASSIGN_OR_RETURN(upstream_, ArtifactStore::Open(dir_->Sub("upstream")));
    const StageContext context = ContextFor(*upstream_, *experiment_);
    HS_RETURN_IF_ERROR(RunDatasetStage(*upstream_, *experiment_, "/", context.runner).status());
    HS_RETURN_IF_ERROR(RunLayoutStage(context).status());
    HS_RETURN_IF_ERROR(RunGtCuboidsStage(context).status());
    HS_RETURN_IF_ERROR(RunBoundaryStages(context).status());
    HS_RETURN_IF_ERROR(RunProposalsStage(context).status());
    HS_RETURN_IF_ERROR(RunRankerStage(context).status());
    HS_RETURN_IF_ERROR(RunCandidatesStage(context).status());
    std::printf("[timing] upstream stages: %.1f s\n", SecondsSince(t0));
    return Status::OK();
  }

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
testing_util::TempDir* UnaryStagesTest::dir_ = nullptr;
holiscene::ExperimentConfig* UnaryStagesTest::experiment_ = nullptr;
std::string* UnaryStagesTest::setup_error_ = nullptr;
std::unique_ptr<ArtifactStore> UnaryStagesTest::upstream_;

Status RunUnaryStages(const StageContext& context) {
  HS_RETURN_IF_ERROR(RunSuperpixelsStage(context).status());
  HS_RETURN_IF_ERROR(RunDescriptorStages(context).status());
  HS_RETURN_IF_ERROR(RunUnaryModelsStage(context).status());
  return RunFeaturesStage(context).status();
}

TEST_F(UnaryStagesTest, StagesRunCacheAndKeepTheirFoldsApart) {
  auto store = StoreWithUpstream("chain");
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  const StageContext context = ContextFor(**store, *experiment_);
  auto t0 = Clock::now();
  auto superpixels = RunSuperpixelsStage(context);
  ASSERT_TRUE(superpixels.ok()) << superpixels.status().ToString();
  EXPECT_EQ(superpixels->computed, kFrames);
  auto descriptors = RunDescriptorStages(context);
  ASSERT_TRUE(descriptors.ok()) << descriptors.status().ToString();
  std::printf("[timing] superpixels and descriptors: %.1f s\n", SecondsSince(t0));
  t0 = Clock::now();
  auto models = RunUnaryModelsStage(context);
  ASSERT_TRUE(models.ok()) << models.status().ToString();
  std::printf("[timing] unary models: %.1f s\n", SecondsSince(t0));
  t0 = Clock::now();
  auto features = RunFeaturesStage(context);
  ASSERT_TRUE(features.ok()) << features.status().ToString();
  std::printf("[timing] features: %.1f s\n", SecondsSince(t0));
  EXPECT_EQ(features->computed, kFrames);

  // Reruns are cache hits.
  for (auto run : {RunSuperpixelsStage, RunDescriptorStages, RunUnaryModelsStage, RunFeaturesStage}) {
    auto again = run(context);
    ASSERT_TRUE(again.ok()) << again.status().ToString();
    EXPECT_TRUE(again->cache_hit);
    EXPECT_EQ(again->computed, 0);
  }

  // Superpixels: every pixel labelled exactly once, by a label in range; every label used.
  auto items = ListStageItems(**store, superpixels->key);
  ASSERT_TRUE(items.ok());
  ASSERT_EQ(items->size(), static_cast<size_t>(kFrames));
  for (const std::string& item : *items) {
    holiscene::FrameSuperpixels sp;
    ASSERT_TRUE((*store)->Get(superpixels->key.ItemKey(item), &sp).ok());
    auto labels = DecodeSuperpixels(sp, item);
    ASSERT_TRUE(labels.ok()) << labels.status().ToString();
    EXPECT_EQ(labels->cols, 320);
    EXPECT_EQ(labels->rows, 240);
    EXPECT_GE(sp.count(), 500);   // region_size 10 at 320x240: about 780
    EXPECT_LE(sp.count(), 1000);
    std::vector<int> pixels(sp.count(), 0);
    for (int y = 0; y < labels->rows; ++y)
      for (int x = 0; x < labels->cols; ++x) ++pixels[labels->at<int32_t>(y, x)];
    int64_t total = 0;
    for (int n : pixels) {
      EXPECT_GT(n, 0);
      total += n;
    }
    EXPECT_EQ(total, 320 * 240);
  }

  // Out of fold, by construction: a fold's model lists the frames it was trained on, and none of
  // them is in its fold; the whole split's models saw every training frame.
  holiscene::FoldAssignment folds;
  ASSERT_TRUE((*store)->Get(models->key.ItemKey("@folds"), &folds).ok());
  EXPECT_EQ(folds.fold_of_frame_size(), kTrainFrames);
  EXPECT_EQ(folds.folds(), 3);
  auto model_items = ListStageItems(**store, models->key);
  ASSERT_TRUE(model_items.ok());
  int fold_models = 0;
  for (const std::string& item : *model_items) {
    SCOPED_TRACE(item);
    holiscene::UnaryModel m;
    ASSERT_TRUE((*store)->Get(models->key.ItemKey(item), &m).ok());
    if (m.fold() < 0) {
      EXPECT_EQ(m.frames_size(), kTrainFrames);
      continue;
    }
    ++fold_models;
    EXPECT_GT(m.frames_size(), 0);
    for (const std::string& f : m.frames()) {
      ASSERT_TRUE(folds.fold_of_frame().contains(f)) << f << " is not a training frame";
      EXPECT_NE(folds.fold_of_frame().at(f), m.fold()) << f << " is in the model's own fold";
    }
    EXPECT_EQ(m.frames_size() + [&] {
      int n = 0;
      for (const auto& [f, k] : folds.fold_of_frame()) n += k == m.fold();
      return n;
    }(), kTrainFrames);
  }
  EXPECT_GT(fold_models, 3 * 2);  // segmentation, rankers and more, per fold

  // The features of each frame are the scores of its own fold's models, read back from the store.
  auto scorer = UnaryScorer::Load(**store, models->key);
  ASSERT_TRUE(scorer.ok()) << scorer.status().ToString();
  auto feature_items = ListStageItems(**store, features->key);
  ASSERT_TRUE(feature_items.ok());
  int checked = 0, train_frames = 0;
  for (const std::string& item : *feature_items) {
    holiscene::FrameUnaries fu;
    ASSERT_TRUE((*store)->Get(features->key.ItemKey(item), &fu).ok());
    const int fold = (*scorer)->FoldOf(item);
    EXPECT_EQ(fold >= 0, fu.split() == "train") << item;
    train_frames += fold >= 0;
    EXPECT_EQ(fu.scene_scores_size(), (*scorer)->num_scenes());
    for (const auto* list : {&fu.candidates(), &fu.truth()})
      for (const holiscene::CuboidUnaries& u : *list) {
        ASSERT_EQ(u.segmentation_size(), (*scorer)->num_objects() + 1);
        ASSERT_EQ(u.geometry_size(), (*scorer)->num_objects());
        double sum = 0;
        for (float p : u.segmentation()) {
          EXPECT_GE(p, 0.0f);
          sum += p;
        }
        // The hull average of probabilities sums to 1 (0 for a box out of view).
        EXPECT_TRUE(std::abs(sum - 1.0) < 1e-4 || sum == 0.0) << sum;
        GeometryFeatures g;
        ASSERT_EQ(u.geometry_features_size(), kNumGeometryFeatures);
        for (int i = 0; i < kNumGeometryFeatures; ++i) g[i] = u.geometry_features(i);
        // Stored as float: recompute from the stored (float) features, so compare loosely.
        const std::vector<float> again = (*scorer)->GeometryScores(fold, g);
        for (int l = 0; l < (*scorer)->num_objects(); ++l)
          EXPECT_NEAR(again[l], u.geometry(l), 1e-3 * (1 + std::abs(again[l])));
        ++checked;
      }
  }
  EXPECT_EQ(train_frames, kTrainFrames);
  EXPECT_GT(checked, kFrames);

  // The evaluation's figures are fractions.
  auto e = EvaluateUnaries(context);
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  EXPECT_EQ(e->frames, kFrames - kTrainFrames);
  EXPECT_GT(e->objects, 0);
  for (double v : {e->accuracy.segmentation, e->accuracy.geometry, e->accuracy.seg_geo,
                   e->scene_accuracy, e->superpixel_pixel_accuracy}) {
    EXPECT_GE(v, 0.0);
    EXPECT_LE(v, 1.0);
  }
  // Far better than chance (1 / 25 classes) on these easy frames.
  EXPECT_GT(e->superpixel_pixel_accuracy, 0.3);
  EXPECT_GT(e->combination_rows, 0);
  std::printf("[figures] pixel accuracy %.3f; objects: segmentation %.3f, geometry %.3f, both %.3f; "
              "scene %.3f\n", e->superpixel_pixel_accuracy, e->accuracy.segmentation,
              e->accuracy.geometry, e->accuracy.seg_geo, e->scene_accuracy);
}

TEST_F(UnaryStagesTest, ModelsAreIdenticalTwiceAndWithOneOrTwoThreads) {
  std::vector<std::vector<std::pair<std::string, std::string>>> runs;
  for (int threads : {1, 2}) {
    auto store = StoreWithUpstream("threads-" + std::to_string(threads));
    ASSERT_TRUE(store.ok()) << store.status().ToString();
    const StageContext context = ContextFor(**store, *experiment_, threads);
    const Status s = RunUnaryStages(context);
    ASSERT_TRUE(s.ok()) << s.ToString();
    // Every unary stage's values (manifests hold timings: left out).
    std::vector<std::pair<std::string, std::string>> values;
    for (const char* stage : {"superpixels/", "descriptors/", "descriptor-model/", "unary-models/", "features/"})
      for (auto& kv : Values(**store, stage))
        if (kv.first.find("@manifest") == std::string::npos) values.push_back(std::move(kv));
    runs.push_back(std::move(values));
  }
  ASSERT_EQ(runs[0].size(), runs[1].size());
  EXPECT_GT(runs[0].size(), static_cast<size_t>(4 * kFrames));
  for (size_t i = 0; i < runs[0].size(); ++i) {
    EXPECT_EQ(runs[0][i].first, runs[1][i].first);
    EXPECT_TRUE(runs[0][i].second == runs[1][i].second) << runs[0][i].first << " differs";
  }
}

TEST_F(UnaryStagesTest, BadConfigFailsNamingTheFieldAndWritesNothing) {
  auto store = StoreWithUpstream("bad");
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  {
    holiscene::ExperimentConfig e = *experiment_;
    e.mutable_superpixels()->set_region_size(0);
    const StageContext context = ContextFor(**store, e);
    auto run = RunSuperpixelsStage(context);
    ASSERT_FALSE(run.ok());
    EXPECT_TRUE(run.status().IsInvalidArgument()) << run.status().ToString();
    EXPECT_NE(run.status().message().find("superpixels"), std::string::npos);
    EXPECT_NE(run.status().message().find("region_size"), std::string::npos);
    EXPECT_TRUE(Values(**store, "superpixels/").empty());
  }
  const StageContext good = ContextFor(**store, *experiment_);
  ASSERT_TRUE(RunSuperpixelsStage(good).ok());
  ASSERT_TRUE(RunDescriptorStages(good).ok());
  {
    holiscene::ExperimentConfig e = *experiment_;
    e.mutable_unary_models()->add_geometry_c_values(-1);
    const StageContext context = ContextFor(**store, e);
    auto run = RunUnaryModelsStage(context);
    ASSERT_FALSE(run.ok());
    EXPECT_TRUE(run.status().IsInvalidArgument()) << run.status().ToString();
    EXPECT_NE(run.status().message().find("unary_models.geometry_c_values[0]"), std::string::npos)
        << run.status().message();
    EXPECT_TRUE(Values(**store, "unary-models/").empty());
  }
  ASSERT_TRUE(RunUnaryModelsStage(good).ok());
  {
    holiscene::ExperimentConfig e = *experiment_;
    e.mutable_features()->set_match_iou(1.5);
    const StageContext context = ContextFor(**store, e);
    auto run = RunFeaturesStage(context);
    ASSERT_FALSE(run.ok());
    EXPECT_NE(run.status().message().find("features.match_iou"), std::string::npos)
        << run.status().message();
    EXPECT_TRUE(Values(**store, "features/").empty());
  }
}

// A small CRF section: two ground-truth configurations and one on candidates.
holiscene::CrfConfig SmallCrf() {
  holiscene::CrfConfig crf;
  auto add = [&](const std::string& name, const std::string& on, std::vector<std::string> p) {
    holiscene::CrfConfiguration* c = crf.add_configurations();
    c->set_name(name);
    c->set_on(on);
    for (const auto& x : p) c->add_potentials(x);
  };
  add("seg. + geo.", "truth", {"segmentation", "geometry"});
  add("all combined", "truth", {"scene", "segmentation", "geometry", "scene-object",
                                "object-object", "close-to", "on-top-of"});
  add("candidates", "candidates", {"segmentation", "geometry", "ranking", "scene",
                                   "scene-object", "object-object"});
  holiscene::CrfLearningConfig& l = *crf.mutable_learning();
  l.set_train_k(6);
  l.add_c_values(0.01);
  l.add_c_values(0.1);
  l.add_epsilon_values(1);
  l.set_validation_fraction(0.5);
  l.set_outer_iterations(12);
  l.set_tolerance(0);
  l.set_checkpoint_every(2);
  crf.mutable_inference()->add_k(3);
  crf.mutable_inference()->add_k(6);
  return crf;
}

TEST_F(UnaryStagesTest, CrfStagesLearnScoreCacheAndReadBack) {
  auto store = StoreWithUpstream("crf");
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  holiscene::ExperimentConfig e = *experiment_;
  *e.mutable_crf() = SmallCrf();
  const StageContext context = ContextFor(**store, e);
  ASSERT_TRUE(RunUnaryStages(context).ok());
  auto t0 = Clock::now();
  auto trained = RunCrfTrainingStages(context);
  ASSERT_TRUE(trained.ok()) << trained.status().ToString();
  std::printf("[timing] crf training: %.1f s\n", SecondsSince(t0));
  ASSERT_EQ(trained->size(), 4u);  // the tables and three models
  for (const StageRunSummary& s : *trained) EXPECT_FALSE(s.cache_hit) << s.key.ToString();
  auto scored = RunCrfScoresStages(context);
  ASSERT_TRUE(scored.ok()) << scored.status().ToString();
  ASSERT_EQ(scored->size(), 3u);
  for (const StageRunSummary& s : *scored) EXPECT_EQ(s.computed, kFrames);
  // Reruns are cache hits, and the checkpoints are gone.
  auto again = RunCrfTrainingStages(context);
  ASSERT_TRUE(again.ok());
  for (const StageRunSummary& s : *again) EXPECT_TRUE(s.cache_hit) << s.key.ToString();
  auto scored_again = RunCrfScoresStages(context);
  ASSERT_TRUE(scored_again.ok());
  for (const StageRunSummary& s : *scored_again) EXPECT_TRUE(s.cache_hit);
  auto keys = CrfKeys(context);
  ASSERT_TRUE(keys.ok());
  for (const auto& entry : keys->configurations) {
    EXPECT_FALSE(*(*store)->Contains(entry.model.ItemKey("@checkpoint"))) << entry.configuration.name;
    holiscene::CrfModel model;
    ASSERT_TRUE((*store)->Get(entry.model.ItemKey("model"), &model).ok());
    EXPECT_EQ(model.weights_size(), static_cast<int>(entry.configuration.potentials.size()));
    EXPECT_EQ(model.validation_size(), 2);  // the grid's two cells
    if (entry.configuration.on_candidates) {
      // The decision rule is the one of the better release F1 on the chosen cell, and each
      // cell's loss is 1 minus its better F1 plus the scene's error (this one has a scene).
      EXPECT_TRUE(model.decision() == "map" || model.decision() == "threshold")
          << model.decision();
      for (const holiscene::CrfValidationCell& v : model.validation()) {
        EXPECT_GE(v.threshold_f1(), 0.0);
        EXPECT_LE(v.threshold_f1(), 1.0);
        EXPECT_NEAR(v.loss(), 1 - std::max(v.map_f1(), v.threshold_f1()) + 1 - v.scene_accuracy(),
                    1e-12);
        if (v.c() == model.c() && v.epsilon() == model.epsilon())
          EXPECT_EQ(model.decision(), v.threshold_f1() > v.map_f1() ? "threshold" : "map");
      }
    } else {
      EXPECT_EQ(model.decision(), "");
    }
    EXPECT_GT(model.curve_size(), 0);
    for (int i = 1; i < model.curve_size(); ++i)
      EXPECT_LE(model.curve(i).objective(), model.curve(i - 1).objective() + 1e-9);
  }
  // The candidates' labels: one result per K, at most K labels, detections are objects.
  const auto& candidates = keys->configurations[2];
  holiscene::FrameUnaries frame;
  ASSERT_TRUE((*store)->Get(keys->features.ItemKey("000001"), &frame).ok());
  holiscene::FrameLabels labels;
  ASSERT_TRUE((*store)->Get(candidates.scores.ItemKey("000001"), &labels).ok());
  ASSERT_EQ(labels.results_size(), 2);
  for (const holiscene::LabelsAtK& r : labels.results()) {
    EXPECT_EQ(r.labels_size(), std::min(r.k(), frame.candidates_size()));
    EXPECT_GE(r.scene(), 0);
    for (const holiscene::Detection& d : r.detections()) {
      EXPECT_GE(d.label(), 1);
      EXPECT_EQ(r.labels(d.candidate()), d.label());
    }
  }
  // Table 1 over the two ground-truth configurations.
  auto table = EvaluateTable1(context);
  ASSERT_TRUE(table.ok()) << table.status().ToString();
  ASSERT_EQ(table->rows.size(), 2u);
  EXPECT_EQ(table->rows[0].name, "seg. + geo.");
  ASSERT_TRUE(table->rows[0].objects.has_value());
  EXPECT_GE(*table->rows[0].objects, 0.0);
  EXPECT_LE(*table->rows[0].objects, 1.0);
  EXPECT_FALSE(table->rows[0].scenes.has_value());  // no scene variable
  ASSERT_TRUE(table->rows[1].scenes.has_value());
  EXPECT_GT(table->rows[1].cuboids, 0);
  EXPECT_NE(ToJson(*table).find("\"configs\""), std::string::npos);
  // Detection figures over the candidate configuration and the baseline, at K = 3 and 6.
  auto detections = EvaluateDetections(context);
  ASSERT_TRUE(detections.ok()) << detections.status().ToString();
  ASSERT_EQ(detections->configurations.size(), 3u);
  EXPECT_EQ(detections->configurations[0], "baseline");
  EXPECT_EQ(detections->configurations[2], "baseline, threshold");
  ASSERT_EQ(detections->decisions.size(), 3u);
  EXPECT_EQ(detections->decisions[0].rule, "argmax");
  EXPECT_EQ(detections->decisions[2].rule, "threshold");
  // Labelled by MAP, a configuration's figures are its MAP labels' (and the baseline's are its
  // argmax's); by threshold, the thresholded baseline labels no more than the baseline does.
  for (size_t k = 0; k < detections->ks.size(); ++k) {
    for (int c : {0, 1})
      if (detections->decisions[c].rule != "threshold")
        EXPECT_EQ(detections->release[k][c].f1, detections->release_map[k][c].f1);
    EXPECT_LE(detections->release[k][2].tp + detections->release[k][2].fp,
              detections->release[k][0].tp + detections->release[k][0].fp);
  }
  ASSERT_EQ(detections->ks, (std::vector<int>{3, 6}));
  EXPECT_LE(detections->base_recall[0], detections->base_recall[1]);
  for (const auto& row : detections->release)
    for (const PrecisionRecall& r : row) {
      EXPECT_GE(r.recall, 0.0);
      EXPECT_LE(r.recall, 1.0);
      EXPECT_GE(r.precision, 0.0);
      EXPECT_LE(r.precision, 1.0);
    }
  ASSERT_EQ(detections->ap_25.size(), 3u);
  for (const auto* ap : {&detections->ap_25, &detections->ap_50})
    for (const AveragePrecision& a : *ap) {
      EXPECT_GE(a.mean, 0.0);
      EXPECT_LE(a.mean, 1.0);
    }
  // The precision-recall curves (release figures over the swept scores): the baseline's argmax
  // labels every candidate, so its figures are its curve's last point (1e-12); a threshold
  // rule's operating point lies between the curve points on either side of its threshold
  // (recall rises as the threshold falls).
  ASSERT_EQ(detections->release_curves.size(), detections->ks.size());
  for (size_t k = 0; k < detections->ks.size(); ++k) {
    ASSERT_EQ(detections->release_curves[k].size(), 3u);
    const ReleaseCurve& baseline = detections->release_curves[k][0];
    ASSERT_FALSE(baseline.recall.empty());
    EXPECT_NEAR(baseline.recall.back(), detections->release[k][0].recall, 1e-12);
    EXPECT_NEAR(baseline.precision.back(), detections->release[k][0].precision, 1e-12);
    for (size_t c = 0; c < 3; ++c) {
      if (detections->decisions[c].rule != "threshold") continue;
      const ReleaseCurve& curve = detections->release_curves[k][c];
      const double t = detections->decisions[c].threshold, r = detections->release[k][c].recall;
      double below = 0, above = 1;  // recall at the nearest points labelling less / more
      for (size_t i = 0; i < curve.threshold.size(); ++i)
        if (curve.threshold[i] >= t) {
          below = curve.recall[i];
        } else {
          above = std::min(above, curve.recall[i]);
        }
      EXPECT_LE(below, r + 1e-12) << "K index " << k << ", " << detections->configurations[c];
      EXPECT_GE(above + 1e-12, r) << "K index " << k << ", " << detections->configurations[c];
    }
  }
  // Table 3's overall: every class pooled has the release's tp and fn, and at least its fp.
  const size_t per_class_k = static_cast<size_t>(
      std::find(detections->ks.begin(), detections->ks.end(), detections->per_class_k) -
      detections->ks.begin());
  ASSERT_LT(per_class_k, detections->ks.size());
  ASSERT_EQ(detections->per_class_pooled.size(), 3u);
  for (size_t c = 0; c < 3; ++c) {
    const PrecisionRecall& pooled = detections->per_class_pooled[c];
    const PrecisionRecall& release = detections->release[per_class_k][c];
    EXPECT_EQ(pooled.tp, release.tp) << c;
    EXPECT_EQ(pooled.fn, release.fn) << c;
    EXPECT_GE(pooled.fp, release.fp) << c;
    EXPECT_NEAR(pooled.recall, release.recall, 1e-12) << c;
  }
  const std::string detect_json = DetectJson(*detections);
  EXPECT_NE(detect_json.find("\"one_to_one\""), std::string::npos);
  EXPECT_NE(detect_json.find("\"pr_curve\""), std::string::npos);
  EXPECT_NE(detect_json.find("\"operating_point\""), std::string::npos);
  EXPECT_NE(PerClassJson(*detections).find("\"overall\""), std::string::npos);
  EXPECT_NE(ApJson(*detections).find("\"iou_0.25\""), std::string::npos);
  EXPECT_NE(PerClassJson(*detections).find("\"reweighted_f1\""), std::string::npos);
  EXPECT_FALSE(detections->amodal);  // no eval.synth_truth
  // With the generator's truth: the same objects' whole boxes, in our room frame (a wrong
  // transform would put them metres off their fitted boxes).
  holiscene::ExperimentConfig with_truth = e;
  with_truth.mutable_eval()->set_synth_truth(dir_->Sub("synth") + "/truth.pb");
  const StageContext truth_context = ContextFor(**store, with_truth);
  auto amodal = AmodalBoxes(truth_context);
  ASSERT_TRUE(amodal.ok()) << amodal.status().ToString();
  std::vector<double> ious;
  for (const auto& [item, boxes] : *amodal) {
    holiscene::FrameUnaries f;
    ASSERT_TRUE((*store)->Get(keys->features.ItemKey(item), &f).ok());
    for (const holiscene::CuboidUnaries& t : f.truth())
      if (t.object() >= 0 && t.object() < static_cast<int>(boxes.size()) && boxes[t.object()])
        ious.push_back(IoU3d(CuboidFromProto(t.cuboid()), *boxes[t.object()]));
  }
  ASSERT_GT(ious.size(), 10u);
  std::sort(ious.begin(), ious.end());
  EXPECT_GT(ious[ious.size() / 2], 0.2) << "median IoU of fitted and whole boxes";
  auto with_amodal = EvaluateDetections(truth_context);
  ASSERT_TRUE(with_amodal.ok()) << with_amodal.status().ToString();
  EXPECT_TRUE(with_amodal->amodal);
  EXPECT_GT(with_amodal->amodal_objects, 0);
  EXPECT_LE(with_amodal->amodal_objects, with_amodal->objects);
  EXPECT_NE(DetectJson(*with_amodal).find("\"amodal\""), std::string::npos);
}

TEST_F(UnaryStagesTest, CrfTrainingKilledAfterACheckpointResumesToTheSameWeights) {
  holiscene::ExperimentConfig e = *experiment_;
  *e.mutable_crf() = SmallCrf();
  const std::vector<std::string> only = {"all combined"};
  // Uninterrupted.
  std::string reference;
  int reference_checkpoints = 0;
  {
    auto store = StoreWithUpstream("crf-reference");
    ASSERT_TRUE(store.ok());
    const StageContext context = ContextFor(**store, e);
    ASSERT_TRUE(RunUnaryStages(context).ok());
    ASSERT_TRUE(RunCrfTrainingStages(context, {only, [&](int) { ++reference_checkpoints; }}).ok());
    auto keys = CrfKeys(context);
    ASSERT_TRUE(keys.ok());
    holiscene::CrfModel model;
    ASSERT_TRUE((*store)->Get(keys->configurations[1].model.ItemKey("model"), &model).ok());
    reference = model.SerializeAsString();
  }
  // Killed: a child process trains and is killed with SIGKILL right after its 9th checkpoint
  // (inside the second grid cell's run: the first cell checkpoints every 2 of its 12 outer
  // iterations, then once when it is done).
  constexpr int kKilledAt = 9;
  const std::string dir = dir_->Sub("crf-killed");
  {
    auto store = StoreWithUpstream("crf-killed");
    ASSERT_TRUE(store.ok());
    ASSERT_TRUE(RunUnaryStages(ContextFor(**store, e)).ok());
  }
  std::fflush(nullptr);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    auto store = ArtifactStore::Open(dir);
    if (!store.ok()) _exit(3);
    CrfTrainingOptions options{only, [](int saved) {
                                 if (saved == kKilledAt) raise(SIGKILL);
                               }};
    (void)RunCrfTrainingStages(ContextFor(**store, e), options);
    _exit(4);  // not reached when the kill lands
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "child status " << status;
  auto store = ArtifactStore::Open(dir);
  ASSERT_TRUE(store.ok());
  const StageContext context = ContextFor(**store, e);
  auto keys = CrfKeys(context);
  ASSERT_TRUE(keys.ok());
  const StageKey model_key = keys->configurations[1].model;
  holiscene::CrfCheckpoint checkpoint;
  ASSERT_TRUE((*store)->Get(model_key.ItemKey("@checkpoint"), &checkpoint).ok());
  EXPECT_EQ(checkpoint.cells_done_size(), 1);
  EXPECT_GT(checkpoint.iteration(), 0);
  EXPECT_FALSE(*(*store)->Contains(model_key.ItemKey("model")));
  int resumed_checkpoints = 0;
  ASSERT_TRUE(RunCrfTrainingStages(context, {only, [&](int) { ++resumed_checkpoints; }}).ok());
  // It went on from where it was killed: exactly the checkpoints after the 9th were written.
  EXPECT_EQ(resumed_checkpoints + kKilledAt, reference_checkpoints);
  holiscene::CrfModel model;
  ASSERT_TRUE((*store)->Get(model_key.ItemKey("model"), &model).ok());
  EXPECT_TRUE(model.SerializeAsString() == reference) << "the resumed model differs";
}

TEST_F(UnaryStagesTest, BadCrfConfigFailsNamingTheField) {
  auto store = StoreWithUpstream("crf-bad");
  ASSERT_TRUE(store.ok());
  holiscene::ExperimentConfig e = *experiment_;
  *e.mutable_crf() = SmallCrf();
  {
    holiscene::ExperimentConfig bad = e;
    bad.mutable_crf()->mutable_configurations(1)->set_potentials(2, "shape");
    auto run = RunCrfTrainingStages(ContextFor(**store, bad));
    ASSERT_FALSE(run.ok());
    EXPECT_NE(run.status().message().find("crf.configurations[1].potentials[2]"), std::string::npos)
        << run.status().message();
  }
  {
    holiscene::ExperimentConfig bad = e;
    auto* w = bad.mutable_crf()->mutable_configurations(0)->add_initial_weights();
    w->set_potential("scene-object");
    w->set_value(1);
    auto run = RunCrfTrainingStages(ContextFor(**store, bad));
    ASSERT_FALSE(run.ok());
    EXPECT_NE(run.status().message().find("crf.configurations[0].initial_weights[0].potential"),
              std::string::npos)
        << run.status().message();
  }
  {
    holiscene::ExperimentConfig bad = e;
    bad.mutable_crf()->mutable_learning()->add_epsilon_values(-1);
    ASSERT_TRUE(RunUnaryStages(ContextFor(**store, bad)).ok());
    auto run = RunCrfTrainingStages(ContextFor(**store, bad));
    ASSERT_FALSE(run.ok());
    EXPECT_NE(run.status().message().find("crf.learning.epsilon_values[1]"), std::string::npos)
        << run.status().message();
    EXPECT_TRUE(Values(**store, "crf-model/").empty());
  }
}


// hs-show --detections (and hs-report's gallery): the CRF's detections over the frame, its size;
// tagged true and false positives where there are detections; unknown or truth configurations
// and unscored Ks are InvalidArgument naming what there is.
TEST_F(UnaryStagesTest, DetectionViewDrawsTheCrfDetectionsAndNamesWhatIsThere) {
  auto store = StoreWithUpstream("show");
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  holiscene::ExperimentConfig e = *experiment_;
  *e.mutable_crf() = SmallCrf();
  e.mutable_crf()->mutable_configurations()->DeleteSubrange(1, 1);  // "seg. + geo.", "candidates"
  const StageContext context = ContextFor(**store, e);
  ASSERT_TRUE(RunUnaryStages(context).ok());
  ASSERT_TRUE(RunCrfTrainingStages(context).ok());
  ASSERT_TRUE(RunCrfScoresStages(context).ok());
  auto keys = CrfKeys(context);
  ASSERT_TRUE(keys.ok());
  ASSERT_EQ(keys->configurations.size(), 2u);
  const CrfStageKeys::Entry& candidates = keys->configurations[1];
  ASSERT_EQ(candidates.configuration.name, "candidates");
  auto dataset = DatasetStageKey(e, context.experiment_dir);
  ASSERT_TRUE(dataset.ok());

  // Every scored frame renders at its own size.
  for (int i = 1; i <= kFrames; ++i) {
    const std::string id = fmt::format("{:06}", i);
    auto view = RenderDetectionView(context, id, "candidates", 6);
    ASSERT_TRUE(view.ok()) << id << ": " << view.status().ToString();
    holiscene::Frame frame;
    ASSERT_TRUE((*store)->Get(dataset->ItemKey(id), &frame).ok());
    EXPECT_EQ(view->cols, frame.width()) << id;
    EXPECT_EQ(view->rows, frame.height()) << id;
    EXPECT_EQ(view->type(), CV_8UC3) << id;
  }
  // A tiny CRF may label every candidate background, so a frame's labels at K = 6 are made to
  // hold one true positive (a truth cuboid, its class), one false positive (that box shrunk to a
  // third: IoU 1/27) and a background-labelled candidate, for a truth cuboid whose names land in
  // view above the legend.
  auto truth_key = GtCuboidsStageKey(context);
  auto layout_key = LayoutStageKey(context);
  ASSERT_TRUE(truth_key.ok() && layout_key.ok());
  auto in_view = [](const holiscene::Frame& f, const holiscene::RoomLayout& layout,
                    const Eigen::Vector3d& room) {
    const Eigen::Vector3d p = ToMatrix(layout.room_from_camera()).transpose() * room;
    if (p.z() < 0.1) return false;
    const double u = f.intrinsics().fx() * p.x() / p.z() + f.intrinsics().cx();
    const double v = f.intrinsics().fy() * p.y() / p.z() + f.intrinsics().cy();
    return u > 40 && u < f.width() - 40 && v > 30 && v < f.height() - 90;
  };
  std::string id;
  holiscene::GroundTruthObject object;
  bool found = false;
  for (int i = 1; i <= kFrames && !found; ++i) {
    id = fmt::format("{:06}", i);
    holiscene::FrameTruth truth;
    holiscene::RoomLayout layout;
    holiscene::Frame frame;
    ASSERT_TRUE((*store)->Get(truth_key->ItemKey(id), &truth).ok());
    ASSERT_TRUE((*store)->Get(layout_key->ItemKey(id), &layout).ok());
    ASSERT_TRUE((*store)->Get(dataset->ItemKey(id), &frame).ok());
    for (const holiscene::GroundTruthObject* o : EvaluatedObjects(truth)) {
      const Cuboid c = CuboidFromProto(o->cuboid());
      const Eigen::Vector3d top(0, 0, c.size.z() / 2);  // the tags' anchors: box, shrunk box
      if (o->class_id() >= 1 && in_view(frame, layout, c.centre + top) &&
          in_view(frame, layout, c.centre + top / 3)) {
        object = *o;
        found = true;
        break;
      }
    }
  }
  ASSERT_TRUE(found) << "no frame has an evaluated ground-truth cuboid in view";
  holiscene::FrameLabels labels;
  ASSERT_TRUE((*store)->Get(candidates.scores.ItemKey(id), &labels).ok());
  holiscene::LabelsAtK* at6 = nullptr;
  for (holiscene::LabelsAtK& r : *labels.mutable_results())
    if (r.k() == 6) at6 = &r;
  ASSERT_NE(at6, nullptr);
  // The view draws the model's decision (its MAP detections, or the hypotheses at or above its
  // threshold): the same three go into both lists, scored above any threshold.
  holiscene::Detection tp;
  tp.set_label(object.class_id());
  tp.set_score(1e9);
  *tp.mutable_cuboid() = object.cuboid();
  holiscene::Detection fp = tp;
  holiscene::Vec3* size = fp.mutable_cuboid()->mutable_size();
  size->set_x(size->x() / 3);
  size->set_y(size->y() / 3);
  size->set_z(size->z() / 3);
  holiscene::Detection background = tp;
  background.set_label(0);
  at6->clear_detections();
  at6->clear_hypotheses();
  for (const holiscene::Detection* d : {&tp, &fp, &background}) {
    *at6->add_detections() = *d;
    *at6->add_hypotheses() = *d;
  }
  ASSERT_TRUE((*store)->Put(candidates.scores.ItemKey(id), labels).ok());
  auto view = RenderDetectionView(context, id, "candidates", 6);
  ASSERT_TRUE(view.ok()) << view.status().ToString();
  // Not the plain frame view's picture, and above the legend (the bottom 70 rows) both tags
  // show: filled green (the true positive) and red (the false one).
  auto plain = RenderFrameView(context, id);
  ASSERT_TRUE(plain.ok()) << plain.status().ToString();
  const cv::Mat left = (*plain)(cv::Rect(0, 0, view->cols, view->rows));
  EXPECT_GT(cv::norm(*view, left, cv::NORM_L1), 0.0);
  int green = 0, red = 0;
  for (int y = 0; y < view->rows - 70; ++y)
    for (int x = 0; x < view->cols; ++x) {
      const cv::Vec3b c = view->at<cv::Vec3b>(y, x);
      green += c == cv::Vec3b(40, 160, 40);
      red += c == cv::Vec3b(40, 40, 200);
    }
  EXPECT_GT(green, 0) << id << ": no true-positive tag";
  EXPECT_GT(red, 0) << id << ": no false-positive tag";
  // Without the detections (and hypotheses), neither tag.
  at6->clear_detections();
  at6->clear_hypotheses();
  ASSERT_TRUE((*store)->Put(candidates.scores.ItemKey(id), labels).ok());
  auto none = RenderDetectionView(context, id, "candidates", 6);
  ASSERT_TRUE(none.ok()) << none.status().ToString();
  int tags = 0;
  for (int y = 0; y < none->rows - 70; ++y)
    for (int x = 0; x < none->cols; ++x) {
      const cv::Vec3b c = none->at<cv::Vec3b>(y, x);
      tags += c == cv::Vec3b(40, 160, 40) || c == cv::Vec3b(40, 40, 200);
    }
  EXPECT_EQ(tags, 0);
  EXPECT_GT(cv::norm(*view, *none, cv::NORM_L1), 0.0);

  auto unknown = RenderDetectionView(context, "000001", "no such", 6);
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(unknown.status().message().find("\"candidates\""), std::string::npos)
      << unknown.status().message();
  auto truth = RenderDetectionView(context, "000001", "seg. + geo.", 6);
  ASSERT_FALSE(truth.ok());
  EXPECT_EQ(truth.status().code(), StatusCode::kInvalidArgument);
  auto bad_k = RenderDetectionView(context, "000001", "candidates", 15);
  ASSERT_FALSE(bad_k.ok());
  EXPECT_EQ(bad_k.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad_k.status().message().find("3, 6"), std::string::npos) << bad_k.status().message();
  auto missing = RenderDetectionView(context, "999999", "candidates", 6);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound) << missing.status().ToString();
}

}  // namespace
}  // namespace hs
