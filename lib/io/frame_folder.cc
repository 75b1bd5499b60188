#include "lib/io/frame_folder.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <sstream>

#include <fmt/format.h>

#include "lib/core/proto_text.h"
#include "lib/io/png.h"

namespace hs {
namespace {
namespace fs = std::filesystem;

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}
}  // namespace

StatusOr<holiscene::CameraIntrinsics> ReadIntrinsicsFile(const std::string& path) {
  std::string text;
  HS_RETURN_IF_ERROR(ReadFileToString(path, &text));
  std::istringstream lines(text);
  std::string line;
  int number = 0;
  while (std::getline(lines, line)) {
    ++number;
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream fields(line);
    fields.imbue(std::locale::classic());
    double v[4];
    for (double& x : v)
      if (!(fields >> x))
        return Status::InvalidArgument(
            fmt::format("{}:{}: expected four numbers \"fx fy cx cy\"", path, number));
    std::string extra;
    if (fields >> extra)
      return Status::InvalidArgument(
          fmt::format("{}:{}: unexpected '{}' after \"fx fy cx cy\"", path, number, extra));
    if (!(v[0] > 0) || !(v[1] > 0))
      return Status::InvalidArgument(
          fmt::format("{}:{}: focal lengths must be positive", path, number));
    holiscene::CameraIntrinsics k;
    k.set_fx(v[0]);
    k.set_fy(v[1]);
    k.set_cx(v[2]);
    k.set_cy(v[3]);
    return k;
  }
  return Status::InvalidArgument(fmt::format("{}: no \"fx fy cx cy\" line", path));
}

StatusOr<FrameFolder> ListFrameFolder(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    return Status::NotFound(fmt::format("{}: not a folder of frames", dir));
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir, ec)) names.push_back(entry.path().filename());
  if (ec) return Status::IOError(fmt::format("{}: {}", dir, ec.message()));
  std::sort(names.begin(), names.end());
  FrameFolder folder;
  folder.dir = dir;
  std::map<std::string, std::vector<std::string>> labels;  // NAME -> label file names
  for (const std::string& n : names) {
    const size_t at = n.find("-label");
    if (at != std::string::npos && EndsWith(n, ".png")) labels[n.substr(0, at)].push_back(n);
  }
  for (const std::string& n : names) {
    if (!EndsWith(n, "-rgb.png")) continue;
    FolderFrameFiles f;
    f.name = n.substr(0, n.size() - std::string("-rgb.png").size());
    f.rgb = (fs::path(dir) / n).string();
    f.depth = (fs::path(dir) / (f.name + "-depth-mm.png")).string();
    if (!fs::exists(f.depth, ec))
      return Status::InvalidArgument(
          fmt::format("{}: frame '{}' has no {}-depth-mm.png", f.rgb, f.name, f.name));
    if (auto it = labels.find(f.name); it != labels.end()) {
      const std::string& label = it->second.front();  // the first in name order
      f.label = (fs::path(dir) / label).string();
      f.label_set = label.substr(f.name.size() + 1, label.size() - f.name.size() - 5);
    }
    folder.frames.push_back(std::move(f));
  }
  if (folder.frames.empty())
    return Status::NotFound(fmt::format("{}: no NAME-rgb.png files", dir));
  const std::string intrinsics = (fs::path(dir) / "intrinsics.txt").string();
  if (fs::exists(intrinsics, ec)) {
    HS_ASSIGN_OR_RETURN(holiscene::CameraIntrinsics k, ReadIntrinsicsFile(intrinsics));
    folder.intrinsics = k;
  }
  return folder;
}

StatusOr<holiscene::Frame> ReadFolderFrame(const FolderFrameFiles& files,
                                           const holiscene::CameraIntrinsics& intrinsics) {
  holiscene::Frame frame;
  frame.set_id(files.name);
  frame.set_source("folder");
  frame.set_source_name(files.name);
  HS_RETURN_IF_ERROR(ReadFileToString(files.rgb, frame.mutable_rgb_png()));
  HS_ASSIGN_OR_RETURN(cv::Mat rgb, DecodePng(frame.rgb_png(), PixelKind::kRgb8, files.rgb));
  HS_RETURN_IF_ERROR(ReadFileToString(files.depth, frame.mutable_depth_png()));
  HS_ASSIGN_OR_RETURN(cv::Mat depth, DecodePng(frame.depth_png(), PixelKind::kGray16, files.depth));
  if (depth.size() != rgb.size())
    return Status::InvalidArgument(fmt::format(
        "{}: frame '{}': depth is {}x{} but the RGB image is {}x{}", files.depth, files.name,
        depth.cols, depth.rows, rgb.cols, rgb.rows));
  if (!files.label.empty()) {
    HS_ASSIGN_OR_RETURN(cv::Mat label, ReadPng(files.label, PixelKind::kLabel16));
    if (label.size() != rgb.size())
      return Status::InvalidArgument(fmt::format(
          "{}: frame '{}': labels are {}x{} but the RGB image is {}x{}", files.label, files.name,
          label.cols, label.rows, rgb.cols, rgb.rows));
    HS_ASSIGN_OR_RETURN(*frame.mutable_labels_png(), EncodePng(label, files.label));
    frame.set_label_set(files.label_set);
  }
  frame.set_width(rgb.cols);
  frame.set_height(rgb.rows);
  *frame.mutable_intrinsics() = intrinsics;
  frame.mutable_intrinsics()->set_width(rgb.cols);
  frame.mutable_intrinsics()->set_height(rgb.rows);
  return frame;
}

}  // namespace hs
