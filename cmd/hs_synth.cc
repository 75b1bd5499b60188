// hs-synth: write a synthetic NYU-like dataset (the built-in data every experiment can run on).
#include <cmath>
#include <cstdio>

#include "cmd/common.h"
#include "lib/core/logging.h"
#include "lib/core/proto_text.h"
#include "lib/pipeline/synth_job.h"

int main(int argc, char** argv) {
  constexpr char kProgram[] = "hs-synth";
  CLI::App app{
      "hs-synth: generate indoor RGB-D scenes in NYU Depth v2's file layout.\n"
      "Reads: a synth config (schemas/synth.proto), e.g. configs/synth/demo.pbtxt.\n"
      "Writes: OUT/nyu_depth_v2_labeled.mat (v7.3), OUT/splits.mat, OUT/truth.pb (the exact\n"
      "cuboids and cameras, for checking only) and OUT/synth-config.pbtxt. A rerun with the same\n"
      "config does nothing.\n"
      "Example:\n"
      "  hs-synth --config configs/synth/demo.pbtxt --out data/synth/demo",
      "hs-synth"};
  std::string config_path, out;
  int verbosity = 1;
  hs::SynthJobOptions options;
  bool no_compress = false;
  app.add_option("--config", config_path, "synth config (.pbtxt)")->required();
  app.add_option("--out", out, "output directory")->required();
  app.add_option("--threads", options.threads, "threads (default 0 = one per core)");
  app.add_flag("--no-compress", no_compress, "store the .mat uncompressed (faster, 5x larger)");
  app.add_flag("--force", options.force, "rewrite even if the directory is up to date");
  int frames = 0;
  app.add_option("--frames", frames,
                 "make only this many frames, keeping the config's train fraction (for benches)")
      ->check(CLI::PositiveNumber);
  app.add_flag_callback("-q,--quiet", [&] { verbosity = 0; }, "warnings only");
  CLI11_PARSE(app, argc, argv);
  hs::InitLogging(verbosity);
  options.compress = !no_compress;

  holiscene::SynthConfig config;
  if (auto s = hs::ParseTextProtoFile(config_path, &config); !s.ok()) return hs::cmd::Report(kProgram, s);
  if (frames > 0) {
    const double train_fraction = static_cast<double>(config.train_frames()) / config.frames();
    config.set_frames(frames);
    config.set_train_frames(static_cast<int>(std::lround(train_fraction * frames)));
  }
  auto summary = hs::WriteSynthDataset(config, out, options);
  if (!summary.ok()) return hs::cmd::Report(kProgram, summary.status());
  if (summary->up_to_date) {
    std::printf("%s: up to date (%d frames)\n", out.c_str(), summary->frames);
  } else {
    std::printf("%s: %d frames (%d train, %d test) in %.1f s; generating %.1f frames/s per thread\n",
                out.c_str(), summary->frames, summary->train, summary->test, summary->seconds,
                summary->frames / std::max(1e-9, summary->generate_seconds));
  }
  return 0;
}
