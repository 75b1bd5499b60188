// NYU Depth v2 .mat files: the labeled set (nyu_depth_v2_labeled.mat, MATLAB v7.3 = HDF5), its
// split file (splits.mat, MAT v5) and class maps (classMapping40.mat). matio writes v7.3 and reads
// and writes v5; v7.3 is read through HDF5 directly, because matio 1.5.23 needs ~3 minutes just to
// open a file with NYU's 1449 frames of scene strings (see nyu_mat.cc).
//
// The labeled layout, in MATLAB shapes (HDF5 shapes are these reversed):
//   images     H x W x 3 x N uint8     depths, rawDepths  H x W x N single (metres)
//   labels     H x W x N uint16 (0 = unlabeled, i = names{i})
//   instances  H x W x N uint8 (per-class instance number)      accelData  N x 4 single
//   names      1 x K cell of char       scenes, sceneTypes  1 x N cell of char
// MATLAB is column-major, so images(y, x, c, i) is what this file turns into the row-major,
// interleaved NyuImage::rgb[(y * width + x) * 3 + c].
//
// Frame indices in this API are 0-based; every message prints the 1-based MATLAB index (the one
// splits.mat and the nyuNNNN file names use), e.g.
//   "data/x.mat: variable 'labels', frame 12: label 901 > 894 names".
// Status codes: a missing file or variable is NotFound; a variable of the wrong class or shape is
// InvalidArgument; bytes HDF5/matio cannot decode (truncation) and out-of-range values (NaN or
// negative depth, a label beyond names) are Corruption; the OS refusing a write is IOError.
//
// Thread-safety: matio keeps process-wide state (its log callback) and is not re-entrant, so every
// call into matio or HDF5 made by this file holds one process-wide mutex. Distinct readers and
// writers may be used from different threads (their library work is serialized); one NyuMatReader
// may be shared for concurrent ReadFrame calls; one NyuMatWriter must be used by one thread at a
// time. Other code that calls matio or HDF5 directly is outside this lock.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "lib/core/status.h"

namespace hs {

// One labeled frame in row-major [y][x] order (rgb interleaved [y][x][c]).
struct NyuImage {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;         // width * height * 3
  std::vector<float> depth;         // width * height, metres, hole-filled
  std::vector<float> raw_depth;     // width * height, metres, 0 = no return
  std::vector<uint16_t> labels;     // width * height, 0 = unlabeled, i = names[i - 1]
  std::vector<uint8_t> instances;   // width * height; an object is the pair (label, instance)
  std::string scene;                // e.g. "bedroom_0001", UTF-8
  std::string scene_type;           // e.g. "bedroom", UTF-8
  std::array<float, 4> accel = {};  // accelData row of this frame

  // Sets width and height and sizes every plane for them (values kept where the size does not
  // change; new elements zero).
  void Resize(int w, int h);
};

// matio and HDF5 report problems through a log callback. This file always collects those lines
// into the returned Status message and never lets them reach stderr; a hook set here additionally
// receives every line (level is a MATIO_LOG_LEVEL_* bit). nullptr, the default, means quiet.
// The hook is called with this file's library mutex held: it must not call back into this file.
using MatioLogHook = void (*)(int level, const char* message);
void SetMatioLogHook(MatioLogHook hook);

// Reads an NYU labeled file (v7.3) frame by frame. Open validates the whole layout up front
// (every variable present, classes and shapes consistent) and loads only the small variables
// (names, scenes, sceneTypes, accelData); ReadFrame reads one frame's hyperslab of each big
// variable. Sizes are capped (frames up to 8192x8192 pixels, 4M frames, 16M cells) so that a
// corrupt size is an error, not an allocation.
class NyuMatReader {
 public:
  static StatusOr<NyuMatReader> Open(const std::string& path);

  NyuMatReader(NyuMatReader&&) noexcept;
  NyuMatReader& operator=(NyuMatReader&&) noexcept;
  ~NyuMatReader();

  const std::string& path() const;
  int num_frames() const;
  int width() const;
  int height() const;
  const std::vector<std::string>& names() const;  // label i is names()[i - 1]
  const std::vector<std::string>& scenes() const;
  const std::vector<std::string>& scene_types() const;

  // Reads frame `index` (0-based) and checks its values: finite, non-negative depths and
  // rawDepths, labels <= names().size().
  StatusOr<NyuImage> ReadFrame(int index) const;
  // The same into *out, reusing its buffers (for loops over all frames).
  Status ReadFrameInto(int index, NyuImage* out) const;

  // What this reader's frame reads have cost so far, for tests and benchmarks. A chunked array
  // in the layout MATLAB and matio write has its chunk index (a B-tree) read once, in one pass,
  // by the first frame read that needs it: index_nodes counts the nodes read, and every later
  // frame costs the same whatever its index. Other layouts (HDF5's version 4 indices) have each
  // chunk looked up through HDF5 (hdf5_lookups), whose lookup walks the index from its start.
  struct ReadStats {
    uint64_t index_nodes = 0;
    uint64_t chunks = 0;  // chunks read
    uint64_t hdf5_lookups = 0;
  };
  ReadStats read_stats() const;

 private:
  struct State;
  explicit NyuMatReader(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

struct NyuMatWriterOptions {
  // zlib (deflate) on the big variables, through HDF5's filter; matio fixes the level at 9 and
  // the chunk shape (at most 4096 elements, power-of-two sides, one frame deep). Measured at
  // 640x480 on real NYU frames: 1.5 MB a frame compressed against 7.1 MB uncompressed (the
  // uncompressed layout is 1.73x the raw 4.2 MB because edge chunks are stored whole), for
  // ~55 ms instead of ~20 ms to read a frame and ~155 ms instead of ~35 ms to write one.
  bool compress = true;
  // Reject frames the reader would reject (NaN/negative depth, label > names). Off only to
  // produce deliberately bad files, e.g. for tests of the reader.
  bool check_values = true;
};

// Writes the labeled layout as MATLAB v7.3, one frame at a time: matio 1.5.23 has no partial
// writes into an existing variable (Mat_VarWriteInfo/Mat_VarWriteData are deprecated stubs that
// refuse), but for v7.3 it can grow a variable along its last dimension (Mat_VarWriteAppend), so
// each Append extends images, depths, rawDepths, labels and instances by one frame. Memory: one
// frame of staging buffers (14 bytes a pixel, 4.3 MB at 640x480) plus 16 bytes and two strings a
// frame for accelData, scenes and sceneTypes, which are written by Close.
//
// The file is written to `path + ".partial"` and renamed to `path` by a successful Close, so an
// interrupted writer never leaves a plausible-looking file behind; destroying a writer that was
// not closed deletes the partial file.
class NyuMatWriter {
 public:
  static StatusOr<NyuMatWriter> Create(const std::string& path, int width, int height,
                                       std::vector<std::string> names,
                                       const NyuMatWriterOptions& options = {});

  NyuMatWriter(NyuMatWriter&&) noexcept;
  NyuMatWriter& operator=(NyuMatWriter&&) noexcept;
  ~NyuMatWriter();

  // Appends one frame; its width and height must match Create's.
  Status Append(const NyuImage& frame);
  int num_frames() const;
  // Writes accelData, names, scenes, sceneTypes, closes the file and moves it into place.
  // At least one frame is required. Calling anything but the destructor afterwards fails.
  Status Close();

 private:
  struct State;
  explicit NyuMatWriter(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

// splits.mat: trainNdxs and testNdxs, 1-based frame numbers.
struct NyuSplits {
  std::vector<int> train;
  std::vector<int> test;
};

// Reads both vectors; every entry must be a positive integer, unique, and in no more than one
// split. With num_frames > 0 entries must also be <= num_frames.
StatusOr<NyuSplits> ReadNyuSplits(const std::string& path, int num_frames = 0);
// Writes MAT v5 with both variables as class double column vectors, as the original file.
Status WriteNyuSplits(const std::string& path, const NyuSplits& splits);

// Any cell array of char row vectors (v5 or v7.3), e.g. classMapping40.mat 'allClassName'.
// Strings come back as UTF-8.
StatusOr<std::vector<std::string>> ReadCellStrings(const std::string& path,
                                                   const std::string& variable);
// Any real numeric vector (1xN or Nx1), converted to double.
StatusOr<std::vector<double>> ReadNumericVector(const std::string& path,
                                                const std::string& variable);

// A real numeric 2-D matrix of a MAT v5 file (e.g. SUN RGB-D's N x 6 `instance` point cloud),
// converted to double, row-major: values[r * cols + c].
struct NumericMatrix {
  int64_t rows = 0;
  int64_t cols = 0;
  std::vector<double> values;
};
StatusOr<NumericMatrix> ReadNumericMatrix(const std::string& path, const std::string& variable);

// classMapping40.mat: raw NYU label id i (1-based) -> class40 id map_class[i - 1].
struct NyuClassMapping40 {
  std::vector<std::string> raw_names;    // allClassName, in the labeled file's names order
  std::vector<int> map_class;            // mapClass, values in 1..class_names.size()
  std::vector<std::string> class_names;  // className, the 40 classes
};
StatusOr<NyuClassMapping40> ReadNyuClassMapping40(const std::string& path);

}  // namespace hs
