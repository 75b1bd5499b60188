// Tests for lib/store/lmdb_env: round trips, prefix scans, map size, one open per process.
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "lib/store/lmdb_env.h"
#include "tests/store/test_util.h"

namespace hs {
namespace {

using testing_util::TempDir;

TEST(LmdbEnvTest, PutGetDeleteCommitAndAbort) {
  TempDir dir;
  auto env = Environment::Open(dir.Sub("store"), {});
  ASSERT_TRUE(env.ok()) << env.status().ToString();
  {
    auto txn = (*env)->BeginWrite();
    ASSERT_TRUE(txn.ok());
    ASSERT_TRUE((*txn)->Put("a/1", "one").ok());
    ASSERT_TRUE((*txn)->Put("a/2", std::string(100000, 'x')).ok());
    ASSERT_TRUE((*txn)->Commit().ok());
  }
  {  // Destroyed without Commit: aborted.
    auto txn = (*env)->BeginWrite();
    ASSERT_TRUE((*txn)->Put("a/3", "three").ok());
  }
  {
    auto txn = (*env)->BeginWrite();
    ASSERT_TRUE((*txn)->Put("a/4", "four").ok());
    (*txn)->Abort();
    EXPECT_FALSE((*txn)->Put("a/5", "x").ok());
  }
  auto read = (*env)->BeginRead();
  ASSERT_TRUE(read.ok());
  std::string_view v;
  ASSERT_TRUE((*read)->Get("a/1", &v).ok());
  EXPECT_EQ(v, "one");
  ASSERT_TRUE((*read)->Get("a/2", &v).ok());
  EXPECT_EQ(v.size(), 100000u);
  EXPECT_TRUE((*read)->Get("a/3", &v).IsNotFound());
  EXPECT_TRUE((*read)->Get("a/4", &v).IsNotFound());
  const Status missing = (*read)->Get("zzz", &v);
  EXPECT_TRUE(missing.IsNotFound());
  EXPECT_NE(missing.message().find("'zzz'"), std::string::npos);
  read->reset();

  auto del = (*env)->BeginWrite();
  ASSERT_TRUE((*del)->Delete("a/1").ok());
  EXPECT_TRUE((*del)->Delete("a/1").IsNotFound());
  ASSERT_TRUE((*del)->Commit().ok());
  auto again = (*env)->BeginRead();
  EXPECT_TRUE((*again)->Get("a/1", &v).IsNotFound());
}

TEST(LmdbEnvTest, PrefixScanVisitsExactlyThePrefixInOrder) {
  TempDir dir;
  auto env = Environment::Open(dir.Sub("store"), {});
  ASSERT_TRUE(env.ok());
  auto txn = (*env)->BeginWrite();
  for (const char* k : {"b/1", "a/2", "ab/1", "a/1", "a", "a/10", "c"})
    ASSERT_TRUE((*txn)->Put(k, k).ok());
  ASSERT_TRUE((*txn)->Commit().ok());
  auto read = (*env)->BeginRead();
  std::vector<std::string> seen;
  ASSERT_TRUE(ScanPrefix(**read, "a/", [&](std::string_view k, std::string_view v) {
                EXPECT_EQ(k, v);
                seen.emplace_back(k);
                return true;
              }).ok());
  EXPECT_EQ(seen, (std::vector<std::string>{"a/1", "a/10", "a/2"}));
  seen.clear();
  ASSERT_TRUE(ScanPrefix(**read, "", [&](std::string_view k, std::string_view) {
                seen.emplace_back(k);
                return seen.size() < 3;  // stops early
              }).ok());
  EXPECT_EQ(seen, (std::vector<std::string>{"a", "a/1", "a/10"}));
  seen.clear();
  ASSERT_TRUE(ScanPrefix(**read, "zz", [&](std::string_view k, std::string_view) {
                seen.emplace_back(k);
                return true;
              }).ok());
  EXPECT_TRUE(seen.empty());
}

TEST(LmdbEnvTest, MapSizeIsRespected) {
  TempDir dir;
  EnvironmentOptions options;
  options.map_size = 1 << 20;  // 1 MiB
  auto env = Environment::Open(dir.Sub("store"), options);
  ASSERT_TRUE(env.ok());
  auto stats = (*env)->Stats();
  ASSERT_TRUE(stats.ok());
  EXPECT_EQ(stats->map_size, uint64_t{1} << 20);
  // 64 KiB values: the 1 MiB map fills before 20 of them fit.
  const std::string value(64 << 10, 'v');
  int committed = 0;
  Status last;
  for (int i = 0; i < 20; ++i) {
    auto txn = (*env)->BeginWrite();
    ASSERT_TRUE(txn.ok());
    last = (*txn)->Put("k/" + std::to_string(i), value);
    if (!last.ok()) break;
    last = (*txn)->Commit();
    if (!last.ok()) break;
    ++committed;
  }
  EXPECT_EQ(last.code(), StatusCode::kFailedPrecondition) << last.ToString();
  EXPECT_NE(last.message().find("map size"), std::string::npos) << last.message();
  EXPECT_GT(committed, 5);
  EXPECT_LT(committed, 16);
  // What was committed before the map filled is intact.
  auto read = (*env)->BeginRead();
  std::string_view v;
  ASSERT_TRUE((*read)->Get("k/0", &v).ok());
  EXPECT_EQ(v, value);
}

TEST(LmdbEnvTest, OneEnvironmentPerDirectoryPerProcess) {
  TempDir dir;
  auto first = Environment::Open(dir.Sub("store"), {});
  ASSERT_TRUE(first.ok());
  auto second = Environment::Open(dir.Sub("store") + "/.", {});
  EXPECT_EQ(second.status().code(), StatusCode::kFailedPrecondition);
  first->reset();
  auto third = Environment::Open(dir.Sub("store"), {});
  EXPECT_TRUE(third.ok()) << third.status().ToString();
}

TEST(LmdbEnvTest, MissingStoreWithoutCreateIsNotFound) {
  TempDir dir;
  EnvironmentOptions options;
  options.create = false;
  auto env = Environment::Open(dir.Sub("nothing"), options);
  EXPECT_TRUE(env.status().IsNotFound());
  EXPECT_NE(env.status().message().find("nothing"), std::string::npos);
}

}  // namespace
}  // namespace hs
