// hs-show: draw one frame with what the store knows of it, to a PNG.
#include <cstdio>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>

#include "cmd/common.h"
#include "lib/core/logging.h"
#include "lib/pipeline/show.h"

int main(int argc, char** argv) {
  constexpr char kProgram[] = "hs-show";
  CLI::App app{
      "hs-show: draw a frame: the RGB with its ground-truth cuboids (projected wireframes,\n"
      "coloured and named by class), the depth as a colour map, and a top-down view of the room.\n"
      "Reads: the dataset, layout and gt-cuboids stages (whatever has run). Writes: a PNG.\n"
      "With --boundaries: the frame beside its gPb_rgb, gPb_depth and gPb_rgbd maps instead\n"
      "(reads the boundaries stage).\n"
      "With --candidates K: the first K candidates as wireframes, named by rank and 3D IoU with\n"
      "the nearest truth (white), beside their segments (reads the candidates stage).\n"
      "Example:\n"
      "  hs-show --experiment experiments/demo/experiment.pbtxt --frame 000001 --out x.png",
      "hs-show"};
  hs::cmd::CommonFlags flags;
  hs::cmd::AddCommonFlags(app, &flags);
  std::string experiment_path, frame, out;
  app.add_option("--experiment", experiment_path, "experiment.pbtxt")->required();
  app.add_option("--frame", frame, "frame id, e.g. 000001 or nyu0001")->required();
  app.add_option("--out", out, "PNG to write")->required();
  bool boundaries = false;
  app.add_flag("--boundaries", boundaries, "draw the boundary maps");
  int candidates = 0;
  app.add_option("--candidates", candidates, "draw the first K candidates and their segments");
  CLI11_PARSE(app, argc, argv);
  hs::InitLogging(flags.verbosity);

  auto session = hs::cmd::OpenExperiment(app, flags, experiment_path, /*create=*/false);
  if (!session.ok()) return hs::cmd::Report(kProgram, session.status());
  const hs::StageContext& context = (*session)->context;
  auto image = boundaries       ? hs::RenderBoundaryView(context, frame)
               : candidates > 0 ? hs::RenderCandidateView(context, frame, candidates)
                                : hs::RenderFrameView(context, frame);
  if (!image.ok()) return hs::cmd::Report(kProgram, image.status());
  const auto parent = std::filesystem::path(out).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent);
  if (!cv::imwrite(out, *image))
    return hs::cmd::Report(kProgram, hs::Status::IOError(out + ": cannot write the PNG"));
  std::printf("%s\n", out.c_str());
  return 0;
}
