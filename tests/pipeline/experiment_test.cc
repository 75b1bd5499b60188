// Loading experiment files against schemas/config.proto.
#include <fstream>

#include <gtest/gtest.h>

#include "lib/pipeline/experiment.h"
#include "tests/store/test_util.h"

namespace hs {
namespace {

std::string Write(const testing_util::TempDir& dir, const std::string& text) {
  const std::string path = dir.Sub("experiment.pbtxt");
  std::ofstream(path) << text;
  return path;
}

TEST(ExperimentTest, LoadsWithDefaultsAndMapsRuntimeOptions) {
  testing_util::TempDir dir;
  auto e = LoadExperiment(Write(dir, "name: \"t\"\nruntime { threads: 3 batch_frames: 5 }\n"));
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  EXPECT_EQ(e->seed(), 1u);
  EXPECT_EQ(e->runtime().batch_megabytes(), 64);
  const RunnerOptions r = RunnerOptionsFrom(*e);
  EXPECT_EQ(r.threads, 3);
  EXPECT_EQ(r.batch_items, 5);
  EXPECT_EQ(StoreOptionsFrom(*e).map_size, uint64_t{64} << 30);
}

TEST(ExperimentTest, UnknownFieldFailsWithItsLineNumber) {
  testing_util::TempDir dir;
  const std::string path =
      Write(dir, "name: \"t\"\n# a comment\nruntime {\n  threads: 2\n  thread: 4\n}\n");
  auto e = LoadExperiment(path);
  ASSERT_TRUE(e.status().IsInvalidArgument());
  EXPECT_EQ(e.status().message().rfind(path + ":5:", 0), 0u) << e.status().message();
  EXPECT_NE(e.status().message().find("thread"), std::string::npos);
}

TEST(ExperimentTest, OutOfRangeValueFailsNamingTheField) {
  testing_util::TempDir dir;
  const std::string path = Write(dir, "runtime {\n  verbosity: 7\n}\n");
  auto e = LoadExperiment(path);
  ASSERT_TRUE(e.status().IsInvalidArgument());
  EXPECT_EQ(e.status().message(),
            path + ":2:3: field 'runtime.verbosity' = 7 is out of range [0, 2]");
}

}  // namespace
}  // namespace hs
