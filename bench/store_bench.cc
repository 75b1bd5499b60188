// Benchmarks of the foundation: store put/get of 300 KB values, envelopes, stage-key hashing.
// Run through `make bench`; figures are per operation on this machine.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <string>

#include <fmt/format.h>

#include "lib/core/hash.h"
#include "lib/core/rng.h"
#include "lib/store/artifact_store.h"
#include "lib/store/stage_key.h"
#include "schemas/config.pb.h"
#include "schemas/dataset.pb.h"

namespace {

constexpr size_t kValueBytes = 300 * 1000;

holiscene::Frame MakeFrame(int i) {
  holiscene::Frame f;
  f.set_id(fmt::format("{:06}", i));
  hs::Rng rng(static_cast<uint64_t>(i));
  std::string* png = f.mutable_rgb_png();
  png->resize(kValueBytes);
  for (char& c : *png) c = static_cast<char>(rng.NextU64());
  return f;
}

std::string BenchDir(const std::string& name) {
  const std::string dir =
      (std::filesystem::temp_directory_path() / ("hs_bench_" + name)).string();
  std::filesystem::remove_all(dir);
  return dir;
}

// Puts of 300 KB values, 16 per transaction (the stage runner's default batch).
void BM_StorePut300KB(benchmark::State& state) {
  const bool durable = state.range(0) != 0;
  const std::string dir = BenchDir(durable ? "put_durable" : "put_nosync");
  hs::EnvironmentOptions options;
  options.durable = durable;
  auto store = hs::ArtifactStore::Open(dir, options);
  if (!store.ok()) {
    state.SkipWithError(store.status().ToString().c_str());
    return;
  }
  const holiscene::Frame frame = MakeFrame(1);
  int64_t n = 0;
  for (auto _ : state) {
    auto txn = (*store)->env().BeginWrite();
    for (int i = 0; i < 16; ++i, ++n) {
      const hs::Status s = hs::PutMessage(**txn, fmt::format("bench/{:032}/{:08}", 0, n), frame);
      if (!s.ok()) state.SkipWithError(s.ToString().c_str());
    }
    if (!(*txn)->Commit().ok()) state.SkipWithError("commit failed");
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * 16 * kValueBytes);
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * 16);
  store->reset();
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_StorePut300KB)->Arg(1)->Arg(0)->ArgName("durable")->UseRealTime();

// Gets of 300 KB values with full envelope checks and payload parse.
void BM_StoreGet300KB(benchmark::State& state) {
  const std::string dir = BenchDir("get");
  auto store = hs::ArtifactStore::Open(dir);
  constexpr int kValues = 256;
  {
    auto txn = (*store)->env().BeginWrite();
    for (int i = 0; i < kValues; ++i)
      (void)hs::PutMessage(**txn, fmt::format("bench/{:032}/{:08}", 0, i), MakeFrame(i));
    (void)(*txn)->Commit();
  }
  auto txn = (*store)->env().BeginRead();
  holiscene::Frame out;
  int i = 0;
  for (auto _ : state) {
    const hs::Status s =
        hs::GetMessage(**txn, fmt::format("bench/{:032}/{:08}", 0, i++ % kValues), &out);
    if (!s.ok()) state.SkipWithError(s.ToString().c_str());
    benchmark::DoNotOptimize(out.rgb_png().data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * kValueBytes);
  txn->reset();
  store->reset();
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_StoreGet300KB)->UseRealTime();

void BM_EnvelopeEncode300KB(benchmark::State& state) {
  const holiscene::Frame frame = MakeFrame(1);
  for (auto _ : state) benchmark::DoNotOptimize(hs::EncodeEnvelope(frame));
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * kValueBytes);
}
BENCHMARK(BM_EnvelopeEncode300KB);

// The key of a stage: canonical text of its config section plus XXH3-128 over it and inputs.
void BM_StageKey(benchmark::State& state) {
  holiscene::ExperimentConfig config;
  config.set_seed(17);
  const hs::StageKey input = hs::ComputeStageKey("dataset", 1, config, {});
  for (auto _ : state) benchmark::DoNotOptimize(hs::ComputeStageKey("layout", 3, config, {input}));
}
BENCHMARK(BM_StageKey);

void BM_Hash128_300KB(benchmark::State& state) {
  const std::string bytes = MakeFrame(3).rgb_png();
  for (auto _ : state) benchmark::DoNotOptimize(hs::HashBytes128(bytes));
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * kValueBytes);
}
BENCHMARK(BM_Hash128_300KB);

}  // namespace

BENCHMARK_MAIN();
