// Tests for lib/store/stage_key: what moves a key and what must not.
#include <gtest/gtest.h>

#include "lib/core/proto_text.h"
#include "lib/store/stage_key.h"
#include "schemas/config.pb.h"
#include "tests/fixtures/fixture.pb.h"

namespace hs {
namespace {

using holiscene::test::FixtureStageConfig;

FixtureStageConfig Parse(const std::string& text) {
  FixtureStageConfig c;
  const Status s = ParseTextProto(text, "test", &c);
  EXPECT_TRUE(s.ok()) << s.ToString();
  return c;
}

TEST(StageKeyTest, StableUnderFieldOrderAndThreads) {
  const auto a = Parse("seed: 5\nscale: 0.25\nsub { a: 9 label: \"z\" }\nthreads: 1\n");
  const auto b = Parse("threads: 16\nsub { label: \"z\" a: 9 out_path: \"/elsewhere\" }\n"
                       "scale: 0.25\nseed: 5\ndelay_ms: 30\n");
  EXPECT_EQ(ComputeStageKey("fx", 1, a, {}), ComputeStageKey("fx", 1, b, {}));
}

TEST(StageKeyTest, MovesWithResultsFieldsVersionNameAndInputs) {
  const auto base = Parse("seed: 5\n");
  const StageKey k = ComputeStageKey("fx", 1, base, {});
  EXPECT_NE(k, ComputeStageKey("fx", 1, Parse("seed: 6\n"), {}));
  EXPECT_NE(k, ComputeStageKey("fx", 1, Parse("seed: 5\nsub { a: 4 }\n"), {}));
  EXPECT_NE(k, ComputeStageKey("fx", 1, Parse("seed: 5\nratio: 0.2\n"), {}));
  EXPECT_NE(k, ComputeStageKey("fx", 1, Parse("seed: 5\nnames: \"n\"\n"), {}));
  EXPECT_NE(k, ComputeStageKey("fx", 2, base, {}));
  EXPECT_NE(k, ComputeStageKey("fy", 1, base, {}));
  const StageKey in1 = ComputeStageKey("up", 1, Parse("seed: 1\n"), {});
  const StageKey in2 = ComputeStageKey("up", 1, Parse("seed: 2\n"), {});
  const StageKey with1 = ComputeStageKey("fx", 1, base, {in1});
  EXPECT_NE(k, with1);
  EXPECT_NE(with1, ComputeStageKey("fx", 1, base, {in2}));
  EXPECT_EQ(with1, ComputeStageKey("fx", 1, base, {in1}));
}

// The key of a fixed config is part of the store's contract: existing caches must stay valid
// across builds. If this changes on purpose, say so (it invalidates every store).
TEST(StageKeyTest, KeyDerivationIsPinned) {
  std::string text;
  const StageKey k = ComputeStageKey("fx", 1, FixtureStageConfig(), {}, &text);
  EXPECT_EQ(text.substr(0, 8), "seed: 7\n");
  EXPECT_EQ(k.ToString(), "fx/" + k.hex());
  EXPECT_EQ(k.hex(), "fab9fb1550daa1152a378f89df1ed757");
}

TEST(StageKeyTest, RealSchemaLeavesRuntimeOutOfTheKey) {
  holiscene::ExperimentConfig a, b;
  b.mutable_runtime()->set_threads(12);
  b.mutable_runtime()->set_batch_frames(3);
  b.set_name("other");
  b.mutable_store()->set_map_size_gib(2);
  EXPECT_EQ(ComputeStageKey("exp", 1, a, {}), ComputeStageKey("exp", 1, b, {}));
  b.set_seed(99);
  EXPECT_NE(ComputeStageKey("exp", 1, a, {}), ComputeStageKey("exp", 1, b, {}));
}

TEST(StageKeyTest, ParsesKeysAndValidatesNames) {
  auto p = ParseStoreKey("layout/0123456789abcdef0123456789abcdef/000012");
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->stage, "layout");
  EXPECT_EQ(p->item, "000012");
  EXPECT_FALSE(ParseStoreKey("layout/nothex/1").ok());
  EXPECT_FALSE(ParseStoreKey("layout").ok());
  EXPECT_TRUE(ValidateStageName("gt-cuboids_2").ok());
  EXPECT_FALSE(ValidateStageName("Layout").ok());
  EXPECT_FALSE(ValidateStageName("a/b").ok());
  EXPECT_FALSE(ValidateItemName("a/b").ok());
  EXPECT_FALSE(ValidateItemName("").ok());
}

}  // namespace
}  // namespace hs
