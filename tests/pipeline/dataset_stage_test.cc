// The dataset stage over a folder: import, cache hit, content-derived key, clean failure.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "lib/pipeline/dataset_stage.h"
#include "schemas/dataset.pb.h"
#include "tests/store/test_util.h"

namespace hs {
namespace {

namespace fs = std::filesystem;
const std::string kFrames = std::string(HS_SHARED_DIR) + "/data/real/nyuv2-frames";

holiscene::ExperimentConfig Folder(const std::string& path) {
  holiscene::ExperimentConfig e;
  e.mutable_dataset()->set_path(path);
  return e;
}

RunnerOptions Quiet() {
  RunnerOptions o;
  o.progress = Progress::Mode::kSilent;
  return o;
}

TEST(DatasetStageTest, ImportsTheRealFramesThenHitsTheCache) {
  testing_util::TempDir dir;
  auto store = ArtifactStore::Open(dir.Sub("cache"));
  ASSERT_TRUE(store.ok());
  const auto experiment = Folder(kFrames);
  auto first = RunDatasetStage(**store, experiment, "/", Quiet());
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  EXPECT_EQ(first->computed, 5);
  holiscene::Split split;
  ASSERT_TRUE((*store)->Get(first->key.ItemKey("@split"), &split).ok());
  EXPECT_EQ(split.test_size(), 5);
  EXPECT_EQ(split.train_size(), 0);
  holiscene::Frame frame;
  ASSERT_TRUE((*store)->Get(first->key.ItemKey("nyu0009"), &frame).ok());
  EXPECT_EQ(frame.width(), 640);
  auto second = RunDatasetStage(**store, experiment, "/", Quiet());
  ASSERT_TRUE(second.ok());
  EXPECT_TRUE(second->cache_hit);
  auto key = DatasetStageKey(experiment, "/");
  ASSERT_TRUE(key.ok());
  EXPECT_EQ(*key, first->key);
}

TEST(DatasetStageTest, KeyFollowsContentNotLocation) {
  testing_util::TempDir dir;
  fs::copy(kFrames, dir.Sub("copy"));
  auto original = DatasetStageKey(Folder(kFrames), "/");
  auto copied = DatasetStageKey(Folder("copy"), dir.path());  // relative to the experiment dir
  ASSERT_TRUE(original.ok() && copied.ok());
  EXPECT_EQ(*original, *copied);
  std::ofstream(dir.Sub("copy/nyu0002-depth-mm.png"), std::ios::app) << '\0';
  auto edited = DatasetStageKey(Folder("copy"), dir.path());
  ASSERT_TRUE(edited.ok());
  EXPECT_NE(*edited, *original);
  auto fewer = Folder(kFrames);
  fewer.mutable_dataset()->set_max_frames(2);
  EXPECT_NE(*DatasetStageKey(fewer, "/"), *original);
}

TEST(DatasetStageTest, ABadFrameLeavesNoCompleteStage) {
  testing_util::TempDir dir;
  fs::copy(kFrames, dir.Sub("frames"));
  fs::copy_file(kFrames + "/nyu0001-rgb.png", dir.Sub("frames/nyu0014-depth-mm.png"),
                fs::copy_options::overwrite_existing);
  auto store = ArtifactStore::Open(dir.Sub("cache"));
  const auto experiment = Folder(dir.Sub("frames"));
  auto run = RunDatasetStage(**store, experiment, "/", Quiet());
  ASSERT_FALSE(run.ok());
  EXPECT_NE(run.status().message().find("nyu0014-depth-mm.png"), std::string::npos)
      << run.status().message();
  auto key = DatasetStageKey(experiment, "/");
  ASSERT_TRUE(key.ok());
  EXPECT_FALSE(RequireComplete(**store, *key).ok());
  holiscene::Split split;
  EXPECT_TRUE((*store)->Get(key->ItemKey("@split"), &split).IsNotFound());
}

TEST(DatasetStageTest, ImportsTheRealSunRgbdFramesWithTheirBoxes) {
  testing_util::TempDir dir;
  auto store = ArtifactStore::Open(dir.Sub("cache"));
  auto experiment = Folder(std::string(HS_SHARED_DIR) + "/data/real/sunrgbd-frames");
  experiment.mutable_dataset()->set_source(holiscene::DatasetConfig::SUNRGBD);
  auto run = RunDatasetStage(**store, experiment, "/", Quiet());
  ASSERT_TRUE(run.ok()) << run.status().ToString();
  EXPECT_EQ(run->computed, 2);
  holiscene::Frame frame;
  ASSERT_TRUE((*store)->Get(run->key.ItemKey("000001"), &frame).ok());
  EXPECT_EQ(frame.width(), 730);
  EXPECT_EQ(frame.height(), 530);
  EXPECT_EQ(frame.intrinsics().fx(), 529.5);
  EXPECT_EQ(frame.intrinsics().cx(), 365);
  ASSERT_EQ(frame.given_objects_size(), 6);
  EXPECT_EQ(frame.given_objects(0).raw_name(), "bed");
  EXPECT_NEAR(frame.given_objects(0).cuboid().size().x(), 2 * 0.943792, 1e-9);
  EXPECT_EQ(frame.room_from_camera_prior().m_size(), 9);
}

TEST(DatasetStageTest, AMissingNyuFileIsNotFoundNamingIt) {
  testing_util::TempDir dir;
  auto store = ArtifactStore::Open(dir.Sub("cache"));
  auto experiment = Folder(dir.Sub("nyu_depth_v2_labeled.mat"));
  experiment.mutable_dataset()->set_source(holiscene::DatasetConfig::NYUV2);
  auto run = RunDatasetStage(**store, experiment, "/", Quiet());
  EXPECT_FALSE(run.ok());
  EXPECT_NE(run.status().message().find("nyu_depth_v2_labeled.mat"), std::string::npos)
      << run.status().message();
}

}  // namespace
}  // namespace hs
