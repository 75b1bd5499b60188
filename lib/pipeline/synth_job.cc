#include "lib/pipeline/synth_job.h"

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <mutex>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "lib/core/hash.h"
#include "lib/core/progress.h"
#include "lib/core/proto_text.h"
#include "lib/core/thread_pool.h"
#include "lib/io/nyu_mat.h"
#include "lib/synth/generator.h"

namespace hs {
namespace {

namespace fs = std::filesystem;

// Bumped when the generator's output changes for the same config, so that old data is remade.
constexpr int kSynthCodeVersion = 1;

// The stamp: the canonical config and, on its first line, the hash the rerun check compares
// (config and generator version).
std::string Stamp(const holiscene::SynthConfig& config) {
  const std::string text = CanonicalText(config);
  Hasher h;
  h.AddString("holiscene-synth-v1").AddI64(kSynthCodeVersion).AddString(text);
  return fmt::format("# holiscene synth {}\n{}", h.Finish().ToHex(), text);
}

Status WriteFileAtomically(const std::string& path, const std::string& bytes) {
  const std::string tmp = path + ".partial";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out) return Status::IOError(fmt::format("{}: write failed", tmp));
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) return Status::IOError(fmt::format("{}: {}", path, ec.message()));
  return Status::OK();
}

}  // namespace

StatusOr<SynthJobSummary> WriteSynthDataset(const holiscene::SynthConfig& config,
                                            const std::string& out_dir,
                                            const SynthJobOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  SynthJobSummary summary;
  HS_ASSIGN_OR_RETURN(SynthSplit split, SynthSplitFrames(config));
  summary.frames = config.frames();
  summary.train = static_cast<int>(split.train.size());
  summary.test = static_cast<int>(split.test.size());

  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) return Status::IOError(fmt::format("{}: cannot create: {}", out_dir, ec.message()));
  const std::string mat_path = (fs::path(out_dir) / "nyu_depth_v2_labeled.mat").string();
  const std::string splits_path = (fs::path(out_dir) / "splits.mat").string();
  const std::string truth_path = (fs::path(out_dir) / "truth.pb").string();
  const std::string stamp_path = (fs::path(out_dir) / "synth-config.pbtxt").string();
  const std::string stamp = Stamp(config);
  if (!options.force && fs::exists(mat_path) && fs::exists(splits_path) && fs::exists(truth_path)) {
    std::string existing;
    if (ReadFileToString(stamp_path, &existing).ok() && existing == stamp) {
      summary.up_to_date = true;
      return summary;
    }
  }
  // A stale stamp must not vouch for half-rewritten files.
  fs::remove(stamp_path, ec);

  HS_ASSIGN_OR_RETURN(NyuMatWriter writer,
                      NyuMatWriter::Create(mat_path, config.width(), config.height(),
                                           SynthLabelNames(), {.compress = options.compress}));
  holiscene::SynthTruth truth;
  Progress progress("synth", config.frames(), "frames");
  const int threads = ResolveThreads(options.threads);
  const int chunk = std::max(2, 2 * threads);  // frames generated in parallel, then appended in order
  std::vector<SynthFrameData> frames(chunk);
  std::atomic<int64_t> generate_ns{0};
  for (int first = 1; first <= config.frames(); first += chunk) {
    const int count = std::min(chunk, config.frames() - first + 1);
    HS_RETURN_IF_ERROR(ParallelFor(count, threads, [&](int64_t i) -> Status {
      const auto t0 = std::chrono::steady_clock::now();
      // Into the slot's buffers from the last chunk: fresh 7 MB buffers a frame cost page faults.
      HS_RETURN_IF_ERROR(GenerateFrameInto(config, first + static_cast<int>(i), &frames[i]));
      generate_ns += std::chrono::duration_cast<std::chrono::nanoseconds>(
                         std::chrono::steady_clock::now() - t0)
                         .count();
      return Status::OK();
    }));
    for (int i = 0; i < count; ++i) {
      SynthFrameData& f = frames[i];
      NyuImage image;
      image.width = f.width;
      image.height = f.height;
      image.rgb = std::move(f.rgb);
      image.depth = std::move(f.depth);
      image.raw_depth = std::move(f.raw_depth);
      image.labels = std::move(f.labels);
      image.instances = std::move(f.instances);
      image.scene = fmt::format("{}_{:04}", f.truth.scene_type(), first + i);
      image.scene_type = f.truth.scene_type();
      image.accel = f.accel;
      HS_RETURN_IF_ERROR(writer.Append(image));
      *truth.add_frames() = f.truth;
      // Hand the buffers back to the slot for the next chunk.
      f.rgb = std::move(image.rgb);
      f.depth = std::move(image.depth);
      f.raw_depth = std::move(image.raw_depth);
      f.labels = std::move(image.labels);
      f.instances = std::move(image.instances);
      progress.Advance(1);
    }
  }
  HS_RETURN_IF_ERROR(writer.Close());
  progress.Finish();
  HS_RETURN_IF_ERROR(WriteNyuSplits(splits_path, {split.train, split.test}));
  HS_RETURN_IF_ERROR(WriteFileAtomically(truth_path, truth.SerializeAsString()));
  HS_RETURN_IF_ERROR(WriteFileAtomically(stamp_path, stamp));
  summary.generate_seconds = generate_ns.load() * 1e-9;
  summary.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace hs
