// hs-cache end to end over a store written by the fixture stage: ls, show, verify, rm, stats,
// and how it finds the store (--cache, HS_CACHE).
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>

#include "tests/store/test_util.h"

namespace hs {
namespace {

using testing_util::RunProcess;
using testing_util::TempDir;

TEST(HsCacheTest, ListsShowsVerifiesAndRemoves) {
  TempDir dir;
  const std::string cache = dir.Sub("cache");
  const auto made =
      RunProcess({HS_STAGE_CHILD_BIN, cache, "fixture", "7", "300", "0", "1", "2"});
  ASSERT_EQ(made.exit_code, 0) << made.err;
  const std::string key = testing_util::StageKeyFromChildOutput(made.out);
  const std::string hex = key.substr(key.find('/') + 1);

  auto ls = RunProcess({HS_CACHE_BIN, "--cache", cache, "ls"});
  ASSERT_EQ(ls.exit_code, 0) << ls.err;
  EXPECT_NE(ls.out.find("fixture"), std::string::npos) << ls.out;
  EXPECT_NE(ls.out.find(hex), std::string::npos) << ls.out;
  EXPECT_NE(ls.out.find("7/7"), std::string::npos) << ls.out;
  EXPECT_NE(ls.out.find("complete"), std::string::npos) << ls.out;

  auto show = RunProcess({HS_CACHE_BIN, "--cache", cache, "show", key});
  ASSERT_EQ(show.exit_code, 0) << show.err;
  EXPECT_NE(show.out.find("7 items stored"), std::string::npos) << show.out;
  EXPECT_NE(show.out.find("payload_bytes: 300"), std::string::npos) << show.out;
  EXPECT_NE(show.out.find("complete: true"), std::string::npos) << show.out;

  auto value = RunProcess({HS_CACHE_BIN, "--cache", cache, "show", key + "/000003"});
  ASSERT_EQ(value.exit_code, 0) << value.err;
  EXPECT_NE(value.out.find("holiscene.test.FixturePayload"), std::string::npos) << value.out;
  EXPECT_NE(value.out.find("fields by number"), std::string::npos) << value.out;
  // A schema hs-cache links is shown by field name.
  auto manifest = RunProcess({HS_CACHE_BIN, "--cache", cache, "show", key + "/@manifest"});
  ASSERT_EQ(manifest.exit_code, 0) << manifest.err;
  EXPECT_NE(manifest.out.find("# holiscene.Manifest"), std::string::npos) << manifest.out;
  EXPECT_NE(manifest.out.find("stage: \"fixture\""), std::string::npos) << manifest.out;

  auto missing = RunProcess({HS_CACHE_BIN, "--cache", cache, "show", key + "/999999"});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("999999"), std::string::npos) << missing.err;

  auto verify = RunProcess({HS_CACHE_BIN, "--cache", cache, "verify"});
  EXPECT_EQ(verify.exit_code, 0) << verify.out << verify.err;
  EXPECT_NE(verify.out.find("8 values"), std::string::npos) << verify.out;
  EXPECT_NE(verify.out.find("all good"), std::string::npos) << verify.out;

  auto stats = RunProcess({HS_CACHE_BIN, "--cache", cache, "stats"});
  EXPECT_EQ(stats.exit_code, 0);
  EXPECT_NE(stats.out.find("entries: 8"), std::string::npos) << stats.out;

  auto empty_rm = RunProcess({HS_CACHE_BIN, "--cache", cache, "rm", ""});
  EXPECT_EQ(empty_rm.exit_code, 2) << empty_rm.out << empty_rm.err;

  auto rm = RunProcess({HS_CACHE_BIN, "--cache", cache, "rm", "fixture/"});
  ASSERT_EQ(rm.exit_code, 0) << rm.err;
  EXPECT_NE(rm.out.find("removed 8 keys"), std::string::npos) << rm.out;
  ls = RunProcess({HS_CACHE_BIN, "--cache", cache, "ls"});
  EXPECT_NE(ls.out.find("(no stages)"), std::string::npos) << ls.out;
}

TEST(HsCacheTest, FindsTheStoreThroughHsCacheAndRefusesToInventOne) {
  TempDir dir;
  const std::string cache = dir.Sub("via_env");
  ASSERT_EQ(RunProcess({HS_STAGE_CHILD_BIN, cache, "fixture", "2", "10", "0", "1", "1"}).exit_code,
            0);
  setenv("HS_CACHE", cache.c_str(), 1);
  auto ls = RunProcess({HS_CACHE_BIN, "ls"});
  unsetenv("HS_CACHE");
  EXPECT_EQ(ls.exit_code, 0) << ls.err;
  EXPECT_NE(ls.out.find("fixture"), std::string::npos) << ls.out;

  auto none = RunProcess({HS_CACHE_BIN, "--cache", dir.Sub("absent"), "ls"});
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_NE(none.err.find("absent"), std::string::npos) << none.err;
  EXPECT_EQ(none.err.find('\n'), none.err.size() - 1) << "one line: " << none.err;
  EXPECT_NE(none.err.find("no store here"), std::string::npos) << none.err;

  // An existing folder that holds no store (mktemp -d) gets the same line, and stays empty.
  const std::string empty = dir.Sub("empty");
  std::filesystem::create_directories(empty);
  auto in_empty = RunProcess({HS_CACHE_BIN, "--cache", empty, "ls"});
  EXPECT_EQ(in_empty.exit_code, 1);
  EXPECT_NE(in_empty.err.find(empty + ": no store here"), std::string::npos) << in_empty.err;
  EXPECT_EQ(in_empty.err.find('\n'), in_empty.err.size() - 1) << "one line: " << in_empty.err;
  EXPECT_TRUE(std::filesystem::is_empty(empty));

  auto usage = RunProcess({HS_CACHE_BIN, "--cache", cache, "frobnicate"});
  EXPECT_NE(usage.exit_code, 0);
}

}  // namespace
}  // namespace hs
