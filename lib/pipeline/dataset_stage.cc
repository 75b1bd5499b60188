#include "lib/pipeline/dataset_stage.h"

#include <filesystem>
#include <map>

#include <fmt/format.h>

#include "lib/io/frame_folder.h"
#include "schemas/dataset.pb.h"

namespace hs {
namespace {

struct Source {
  FrameFolder folder;
  StageKey fingerprint;  // stands in the key for the files read
};

StatusOr<Source> OpenSource(const holiscene::DatasetConfig& config,
                            const std::string& experiment_dir) {
  if (config.path().empty())
    return Status::InvalidArgument("dataset.path: not set (the folder or file to import)");
  std::filesystem::path path(config.path());
  if (path.is_relative()) path = std::filesystem::path(experiment_dir) / path;
  if (config.source() != holiscene::DatasetConfig::FOLDER)
    return Status::FailedPrecondition(fmt::format(
        "dataset.source {}: this importer is not built yet (only FOLDER is)",
        holiscene::DatasetConfig::Source_Name(config.source())));
  Source source;
  HS_ASSIGN_OR_RETURN(source.folder, ListFrameFolder(path.lexically_normal().string()));
  if (config.max_frames() > 0 &&
      static_cast<int>(source.folder.frames.size()) > config.max_frames())
    source.folder.frames.resize(config.max_frames());
  std::vector<std::string> files;
  for (const FolderFrameFiles& f : source.folder.frames) {
    files.push_back(f.rgb);
    files.push_back(f.depth);
    if (!f.label.empty()) files.push_back(f.label);
  }
  if (source.folder.intrinsics) files.push_back(source.folder.dir + "/intrinsics.txt");
  HS_ASSIGN_OR_RETURN(Hash128 h, FingerprintFiles(files));
  source.fingerprint = StageKey{"files", h};
  return source;
}

}  // namespace

StatusOr<StageKey> DatasetStageKey(const holiscene::ExperimentConfig& experiment,
                                   const std::string& experiment_dir) {
  HS_ASSIGN_OR_RETURN(Source source, OpenSource(experiment.dataset(), experiment_dir));
  return KeyOf({"dataset", kDatasetCodeVersion, &experiment.dataset(), {source.fingerprint}});
}

StatusOr<StageRunSummary> RunDatasetStage(ArtifactStore& store,
                                          const holiscene::ExperimentConfig& experiment,
                                          const std::string& experiment_dir,
                                          const RunnerOptions& options) {
  const holiscene::DatasetConfig& config = experiment.dataset();
  const std::string& split_name = config.folder_split();
  if (split_name != "train" && split_name != "test")
    return Status::InvalidArgument(
        fmt::format("dataset.folder_split: '{}' (expected \"train\" or \"test\")", split_name));
  HS_ASSIGN_OR_RETURN(Source source, OpenSource(config, experiment_dir));

  holiscene::CameraIntrinsics intrinsics;
  if (source.folder.intrinsics) {
    intrinsics = *source.folder.intrinsics;
  } else {
    intrinsics.set_fx(config.intrinsics().fx());
    intrinsics.set_fy(config.intrinsics().fy());
    intrinsics.set_cx(config.intrinsics().cx());
    intrinsics.set_cy(config.intrinsics().cy());
  }
  std::vector<std::string> items;
  std::map<std::string, const FolderFrameFiles*> by_name;
  holiscene::Split split;
  for (const FolderFrameFiles& f : source.folder.frames) {
    HS_RETURN_IF_ERROR(ValidateItemName(f.name).WithContext(f.rgb));
    items.push_back(f.name);
    by_name[f.name] = &f;
    (split_name == "train" ? split.add_train() : split.add_test())->assign(f.name);
  }
  const StageDefinition def{"dataset", kDatasetCodeVersion, &config, {source.fingerprint}};
  return RunPerFrameStage(
      store, def, items,
      [&](const std::string& item) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
        HS_ASSIGN_OR_RETURN(holiscene::Frame frame, ReadFolderFrame(*by_name.at(item), intrinsics));
        return std::unique_ptr<google::protobuf::Message>(
            std::make_unique<holiscene::Frame>(std::move(frame)));
      },
      options, {{"@split", &split}});
}

}  // namespace hs
