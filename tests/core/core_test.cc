// Tests for lib/core: Status, hashing, seeded randomness, ParallelFor, progress formatting.
#include <atomic>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "lib/core/hash.h"
#include "lib/core/progress.h"
#include "lib/core/rng.h"
#include "lib/core/status.h"
#include "lib/core/thread_pool.h"

namespace hs {
namespace {

StatusOr<int> Half(int x) {
  if (x % 2 != 0) return Status::InvalidArgument("field 'x': odd");
  return x / 2;
}

Status Quarter(int x, int* out) {
  HS_ASSIGN_OR_RETURN(int h, Half(x));
  HS_ASSIGN_OR_RETURN(int q, Half(h));
  *out = q;
  return Status::OK();
}

TEST(StatusTest, CodesMessagesAndMacros) {
  EXPECT_TRUE(Status::OK().ok());
  EXPECT_EQ(Status::OK().ToString(), "OK");
  const Status s = Status::Corruption("key 'a/b': checksum mismatch");
  EXPECT_TRUE(s.IsCorruption());
  EXPECT_EQ(s.ToString(), "Corruption: key 'a/b': checksum mismatch");
  EXPECT_EQ(s.WithContext("cache").message(), "cache: key 'a/b': checksum mismatch");
  int q = 0;
  EXPECT_TRUE(Quarter(8, &q).ok());
  EXPECT_EQ(q, 2);
  const Status bad = Quarter(6, &q);
  EXPECT_TRUE(bad.IsInvalidArgument());
  EXPECT_EQ(bad.message(), "field 'x': odd");
}

TEST(HashTest, HexRoundTripAndFraming) {
  const Hash128 h = HashBytes128("holiscene");
  const std::string hex = h.ToHex();
  ASSERT_EQ(hex.size(), 32u);
  Hash128 back;
  ASSERT_TRUE(Hash128::FromHex(hex, &back));
  EXPECT_EQ(back, h);
  EXPECT_FALSE(Hash128::FromHex("XYZ", &back));
  EXPECT_FALSE(Hash128::FromHex(std::string(32, 'G'), &back));
  // Length framing: ("ab","c") and ("a","bc") must differ.
  Hasher a, b;
  a.AddString("ab").AddString("c");
  b.AddString("a").AddString("bc");
  EXPECT_NE(a.Finish(), b.Finish());
  // The streaming hasher over raw bytes equals the one-shot hash.
  Hasher raw;
  raw.AddRaw("holiscene", 9);
  EXPECT_EQ(raw.Finish(), h);
  EXPECT_NE(HashParts64({"ab", "c"}), HashParts64({"a", "bc"}));
}

// XXH3-128 of the empty input (seed 0), as xxHash publishes it: if the library or our hex
// form changed, every stage key would move silently.
TEST(HashTest, KnownAnswer) {
  EXPECT_EQ(HashBytes128("").ToHex(), "99aa06d3014798d86001c324468d497f");
}

TEST(RngTest, DeterministicPerItemAndWellSpread) {
  Rng a = FrameRng(1, "synth", "000012");
  Rng b = FrameRng(1, "synth", "000012");
  Rng c = FrameRng(1, "synth", "000013");
  Rng d = FrameRng(2, "synth", "000012");
  for (int i = 0; i < 100; ++i) {
    const uint64_t x = a.NextU64();
    EXPECT_EQ(x, b.NextU64());
    EXPECT_NE(x, c.NextU64());
    EXPECT_NE(x, d.NextU64());
  }
  Rng r(42);
  double sum = 0, sum2 = 0, usum = 0;
  const int n = 200000;
  std::vector<int> counts(10, 0);
  for (int i = 0; i < n; ++i) {
    const double z = r.Normal();
    sum += z;
    sum2 += z * z;
    const double u = r.Uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    usum += u;
    counts[r.UniformInt(10)]++;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.01);
  EXPECT_NEAR(sum2 / n, 1.0, 0.02);
  EXPECT_NEAR(usum / n, 0.5, 0.005);
  for (int c10 : counts) EXPECT_NEAR(c10, n / 10, n / 100);
}

TEST(ThreadPoolTest, VisitsEveryIndexOnceAndReportsLowestError) {
  for (int threads : {1, 2, 7}) {
    std::vector<std::atomic<int>> hits(1000);
    ASSERT_TRUE(ParallelFor(1000, threads, [&](int64_t i) {
                  hits[i]++;
                  return Status::OK();
                }).ok());
    for (auto& h : hits) EXPECT_EQ(h.load(), 1);
  }
  const Status s = ParallelFor(100, 1, [](int64_t i) {
    return i >= 40 ? Status::InvalidArgument("item " + std::to_string(i)) : Status::OK();
  });
  EXPECT_EQ(s.message(), "item 40");
  EXPECT_EQ(ResolveThreads(3), 3);
  EXPECT_GE(ResolveThreads(0), 1);
}

TEST(ProgressTest, FormatsCountsRateAndTimeLeft) {
  EXPECT_EQ(FormatProgress("layout", 50, 200, 10.0, "frames"),
            "layout 50/200 (25.0%)  5 frames/s  0:30 left");
  EXPECT_EQ(FormatProgress("layout", 0, 200, 0.0, "frames"), "layout 0/200 (0.0%)");
  EXPECT_EQ(FormatDuration(3725), "1:02:05");
  EXPECT_EQ(FormatDuration(65), "1:05");
  EXPECT_EQ(FormatDuration(-1), "?");
  Progress p("x", 10, "items", Progress::Mode::kSilent);
  p.Advance(3);
  p.Advance(4);
  EXPECT_EQ(p.done(), 7);
}

}  // namespace
}  // namespace hs
