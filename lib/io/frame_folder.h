// A plain folder of frames, how a user brings their own data:
//   NAME-rgb.png       RGB, 8 bits per channel
//   NAME-depth-mm.png  one 16-bit channel, millimetres, 0 = no depth
//   NAME-label*.png    optional, one 8- or 16-bit channel of label ids (e.g. NAME-label13.png)
//   intrinsics.txt     optional, one line "fx fy cx cy" (pixels, 0-based centres; # comments)
// Thread-safety: pure functions; ReadFolderFrame may run on many threads at once.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "lib/core/status.h"
#include "schemas/dataset.pb.h"
#include "schemas/geometry.pb.h"

namespace hs {

struct FolderFrameFiles {
  std::string name;        // NAME
  std::string rgb;         // paths
  std::string depth;
  std::string label;       // empty when there is none
  std::string label_set;   // "label13" for NAME-label13.png
};

struct FrameFolder {
  std::string dir;
  std::vector<FolderFrameFiles> frames;            // in name order
  std::optional<holiscene::CameraIntrinsics> intrinsics;  // from intrinsics.txt
};

// Lists the frames of `dir`. An RGB file without its depth file is an InvalidArgument naming
// it; a folder with no frames is NotFound.
StatusOr<FrameFolder> ListFrameFolder(const std::string& dir);

// Parses intrinsics.txt; errors name the file and line.
StatusOr<holiscene::CameraIntrinsics> ReadIntrinsicsFile(const std::string& path);

// Reads and checks one frame (decodable, right pixel types, RGB, depth and label sizes equal)
// into a Frame with id NAME. `intrinsics` applies when the folder has no intrinsics.txt.
StatusOr<holiscene::Frame> ReadFolderFrame(const FolderFrameFiles& files,
                                           const holiscene::CameraIntrinsics& intrinsics);



}  // namespace hs
