// hs_bench_boundary_peer: our stored boundary maps beside the peer gPb port's maps
// (../shared/data/peer/gpb_<frame>.png, MEASURED.md: max over orientations of the non-thinned
// gPb x 255, 640x480, RGB only), both scored by our boundary benchmark
// (lib/eval/boundary_benchmark.h) against the same truth on the same frames, as `hs-eval
// boundaries` scores ours (lib/pipeline/evaluate.cc, EvaluateBoundaries): the truth and the
// evaluated mask of PrepareBoundaryFrame at the boundaries' working size, our maps thinned
// across their edges (NonMaxSuppressed). The peer maps come without orientations, so they are
// area-resized to the working size and given as they are: the benchmark thins every
// thresholded map (BSDS's thinpb), as it does for the Sobel baseline. Canny on the same frames is
// a third reference. Reads the experiment's dataset and boundaries stages (complete) from the
// store; writes nothing. Prints one JSON object on stdout.
#include <cstdio>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cmd/common.h"
#include "lib/boundary/baselines.h"
#include "lib/eval/boundary_benchmark.h"
#include "lib/pipeline/boundary_stage.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/stage_context.h"

namespace hs {
namespace {

StatusOr<nlohmann::ordered_json> Run(const StageContext& context, const std::string& peer_dir,
                                     const std::vector<std::string>& items) {
  ArtifactStore& store = *context.store;
  const holiscene::BoundaryConfig& config = context.experiment->boundaries();
  HS_ASSIGN_OR_RETURN(StageKey dataset, DatasetStageKey(*context.experiment, context.experiment_dir));
  HS_ASSIGN_OR_RETURN(StageKey maps_key, BoundariesStageKey(context));
  HS_RETURN_IF_ERROR(RequireComplete(store, maps_key));
  const std::vector<std::string> names = {"ours gPb_rgb", "ours gPb_depth", "ours gPb_rgbd",
                                          "peer gPb (RGB)", "Canny"};
  std::vector<BoundaryCounts> counts(names.size());
  BoundaryBenchmarkOptions options;
  std::string truth_kind;
  for (const std::string& item : items) {
    holiscene::Frame frame;
    HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey(item), &frame));
    HS_ASSIGN_OR_RETURN(BoundaryFrame f, PrepareBoundaryFrame(frame, config));
    if (f.truth.empty()) return Status::FailedPrecondition("frame " + item + ": no labels (no truth)");
    truth_kind = f.truth_complete ? "instances+depth" : "labels (partial)";
    holiscene::BoundaryMaps stored;
    HS_RETURN_IF_ERROR(store.Get(maps_key.ItemKey(item), &stored));
    HS_ASSIGN_OR_RETURN(DecodedBoundaryMaps maps, DecodeBoundaryMaps(stored, item));
    const int n = stored.num_orientations();
    const std::string peer_path = peer_dir + "/gpb_" + item + ".png";
    const cv::Mat peer8 = cv::imread(peer_path, cv::IMREAD_GRAYSCALE);
    if (peer8.empty()) return Status::NotFound(peer_path + ": cannot read the peer's map");
    cv::Mat peer;
    peer8.convertTo(peer, CV_32FC1, 1.0 / 255.0);
    cv::resize(peer, peer, f.truth.size(), 0, 0, cv::INTER_AREA);
    cv::min(cv::max(peer, 0.0), 1.0, peer);
    HS_ASSIGN_OR_RETURN(cv::Mat canny, CannyBoundaries(f.rgb, {}));
    const cv::Mat evaluated = f.truth_complete ? cv::Mat() : f.labelled;
    const cv::Mat predictions[] = {NonMaxSuppressed(maps.rgb, maps.orientation, n),
                                   NonMaxSuppressed(maps.depth, maps.orientation, n),
                                   NonMaxSuppressed(maps.rgbd, maps.orientation, n), peer, canny};
    for (size_t i = 0; i < names.size(); ++i)
      HS_RETURN_IF_ERROR(counts[i].Accumulate(predictions[i], f.truth, evaluated, options)
                             .WithContext(fmt::format("frame {}, {}", item, names[i])));
  }
  nlohmann::ordered_json out = {{"frames", items},
                                {"truth", truth_kind},
                                {"max_dist", options.max_dist},
                                {"rows", nlohmann::ordered_json::array()}};
  for (size_t i = 0; i < names.size(); ++i) {
    const BoundaryScores s = ScoreBoundaries(counts[i]);
    out["rows"].push_back({{"map", names[i]},
                           {"ods_f", s.ods_f},
                           {"ods_threshold", s.ods_threshold},
                           {"ois_f", s.ois_f},
                           {"ap", s.ap}});
  }
  return out;
}

}  // namespace
}  // namespace hs

int main(int argc, char** argv) {
  constexpr char kProgram[] = "hs_bench_boundary_peer";
  CLI::App app{"hs_bench_boundary_peer: our stored boundary maps and the peer gPb's maps, scored "
               "against the same truth (JSON on stdout)", kProgram};
  hs::cmd::CommonFlags flags;
  hs::cmd::AddCommonFlags(app, &flags);
  std::string experiment_path, peer_dir;
  std::vector<std::string> frames = {"nyu0001", "nyu0002"};
  app.add_option("--experiment", experiment_path, "experiment.pbtxt")->required();
  app.add_option("--peer", peer_dir, "folder of gpb_<frame>.png")->required();
  app.add_option("--frames", frames, "frame items (default nyu0001 nyu0002)");
  CLI11_PARSE(app, argc, argv);
  auto session = hs::cmd::OpenExperiment(app, flags, experiment_path, /*create=*/false);
  if (!session.ok()) return hs::cmd::Report(kProgram, session.status());
  auto out = hs::Run((*session)->context, peer_dir, frames);
  if (!out.ok()) return hs::cmd::Report(kProgram, out.status());
  std::printf("%s\n", out->dump(2).c_str());
  return 0;
}
