// hs-synth's job end to end: synthetic frames written in NYU's layout, imported through the
// NYUv2 reader, layout and cuboids computed and evaluated against the synthetic truth.
#include <algorithm>
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "lib/core/proto_text.h"
#include "lib/io/nyu_mat.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/evaluate.h"
#include "lib/pipeline/gt_cuboids_stage.h"
#include "lib/pipeline/layout_stage.h"
#include "lib/pipeline/synth_job.h"
#include "lib/synth/generator.h"
#include "lib/synth/scene.h"
#include "tests/store/test_util.h"

namespace hs {
namespace {

const std::string kRepo = HS_SOURCE_DIR;

TEST(SynthPipelineTest, SyntheticFramesRunThroughTheNyuPathAndMeetTheLayoutTargets) {
  testing_util::TempDir dir;
  holiscene::SynthConfig synth;
  ASSERT_TRUE(ParseTextProtoFile(kRepo + "/configs/synth/demo.pbtxt", &synth).ok());
  synth.set_frames(6);
  synth.set_train_frames(3);
  const std::string data = dir.Sub("synth");
  SynthJobOptions options;
  options.threads = 2;
  auto written = WriteSynthDataset(synth, data, options);
  ASSERT_TRUE(written.ok()) << written.status().ToString();
  EXPECT_FALSE(written->up_to_date);
  EXPECT_EQ(written->train, 3);
  auto again = WriteSynthDataset(synth, data, options);
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE(again->up_to_date);

  // The file is NYU's layout: the NYU reader opens it and sees the generator's names.
  auto reader = NyuMatReader::Open(data + "/nyu_depth_v2_labeled.mat");
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  EXPECT_EQ(reader->num_frames(), 6);
  EXPECT_EQ(reader->width(), 640);
  EXPECT_EQ(reader->names(), SynthLabelNames());
  auto splits = ReadNyuSplits(data + "/splits.mat", 6);
  ASSERT_TRUE(splits.ok());
  EXPECT_EQ(splits->train.size(), 3u);
  EXPECT_EQ(splits->test.size(), 3u);

  holiscene::ExperimentConfig experiment;
  experiment.mutable_dataset()->set_source(holiscene::DatasetConfig::NYUV2);
  experiment.mutable_dataset()->set_path(data + "/nyu_depth_v2_labeled.mat");
  experiment.mutable_gt_cuboids()->set_class_map(kRepo + "/configs/classes/nyu21.pbtxt");
  experiment.mutable_eval()->set_synth_truth(data + "/truth.pb");
  experiment.mutable_eval()->set_split("all");
  auto store = ArtifactStore::Open(dir.Sub("cache"));
  ASSERT_TRUE(store.ok());
  StageContext context;
  context.store = store->get();
  context.experiment = &experiment;
  context.experiment_dir = "/";
  context.runner.progress = Progress::Mode::kSilent;
  ASSERT_TRUE(RunDatasetStage(**store, experiment, "/", context.runner).ok());
  auto layout = RunLayoutStage(context);
  ASSERT_TRUE(layout.ok()) << layout.status().ToString();
  auto gt = RunGtCuboidsStage(context);
  ASSERT_TRUE(gt.ok()) << gt.status().ToString();

  auto e = EvaluateLayout(context);
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  EXPECT_EQ(e->frames, 6);
  EXPECT_EQ(e->frames_with_floor, 6);
  // The project's layout targets (median gravity <= 2 degrees, floor <= 5 cm).
  EXPECT_LE(e->gravity_error_deg.median, 2.0);
  EXPECT_LE(e->floor_error_m.median, 0.05);

  auto fit = EvaluateGtFit(context);
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  EXPECT_GT(fit->objects, 5);
  EXPECT_GE(fit->iou.min, 0.0);
  EXPECT_LE(fit->iou.max, 1.0);
  EXPECT_GT(fit->iou.max, 0.5);  // some fits are good: the frames, layout and truth agree
}

}  // namespace
}  // namespace hs

namespace hs {
namespace {

// nyu-like frame 155 is a close-up of a wall with blinds and no floor in view: a slanted face
// once overrode the (correct) accelerometer prior by 42 degrees. The prior must stand.
TEST(SynthLayoutRegressionTest, NoFloorInViewKeepsTheAccelerometerPrior) {
  holiscene::SynthConfig synth;
  ASSERT_TRUE(ParseTextProtoFile(kRepo + "/configs/synth/nyu-like.pbtxt", &synth).ok());
  auto frame = GenerateFrame(synth, 155);
  ASSERT_TRUE(frame.ok()) << frame.status().ToString();
  DepthImage depth{frame->width, frame->height, frame->depth};
  const auto& k = frame->truth.camera().intrinsics();
  const Intrinsics intrinsics{k.fx(), k.fy(), k.cx(), k.cy(), frame->width, frame->height};
  const Eigen::Vector3d prior(frame->accel[0], frame->accel[1], frame->accel[2]);
  auto layout = EstimateLayout(depth, intrinsics, LayoutOptions{}, prior);
  ASSERT_TRUE(layout.ok()) << layout.status().ToString();
  Eigen::Matrix3d truth;
  for (int i = 0; i < 9; ++i) truth(i / 3, i % 3) = frame->truth.camera().room_from_camera().m(i);
  const double error =
      std::acos(std::clamp(layout->UpInCamera().dot(truth.row(2).transpose()), -1.0, 1.0)) *
      180.0 / M_PI;
  EXPECT_LT(error, 5.0) << "gravity source " << static_cast<int>(layout->gravity_source);
}

}  // namespace
}  // namespace hs
