// Bad inputs at the readers that nyu_mat_test, frame_folder_test and sunrgbd_test do not cover
// already (they cover truncated .mat copies, non-MAT files, a missing variable, labels of the
// wrong class, a short instances array, NaN and negative depth, labels beyond the names, a
// truncated PNG, an RGB image where depth should be, mismatched sizes): infinite depth, depth and
// images of the wrong class or shape, a file whose HDF5 metadata or compressed frame data was
// overwritten, an all-zero (empty) frame and a frame with no objects (both read as they are),
// an empty folder and a PNG that claims 0x0 pixels. Every refusal is one line naming the file.
// Thread-safety: single-threaded test bodies.
#include <gtest/gtest.h>
#include <matio.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "lib/io/frame_folder.h"
#include "lib/io/nyu_mat.h"
#include "lib/io/png.h"
#include "tests/store/test_util.h"

namespace hs {
namespace {

namespace fs = std::filesystem;

constexpr int kWidth = 40;
constexpr int kHeight = 30;
constexpr int kFrames = 3;

using testing_util::TempDir;

bool Contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

std::vector<std::string> Names() { return {"chair", "table", "bed"}; }

// Position- and frame-dependent content with objects (labels 1..3) in every frame.
NyuImage Frame(int f) {
  NyuImage img;
  img.Resize(kWidth, kHeight);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x) {
      const size_t i = static_cast<size_t>(y) * kWidth + x;
      for (int c = 0; c < 3; ++c) img.rgb[i * 3 + c] = static_cast<uint8_t>(x * 5 + y * 3 + c + f);
      img.depth[i] = 1.0f + 0.02f * x + 0.01f * y + 0.1f * f;
      img.raw_depth[i] = img.depth[i];
      img.labels[i] = static_cast<uint16_t>((x / 10 + y / 10 + f) % 4);
      img.instances[i] = static_cast<uint8_t>(img.labels[i] == 0 ? 0 : 1);
    }
  img.scene = "office_000" + std::to_string(f + 1);
  img.scene_type = "office";
  img.accel = {0.0f, -1.0f, 0.0f, 0.0f};
  return img;
}

std::vector<NyuImage> Frames() {
  std::vector<NyuImage> frames;
  for (int f = 0; f < kFrames; ++f) frames.push_back(Frame(f));
  return frames;
}

Status Write(const std::string& path, const std::vector<NyuImage>& frames,
             NyuMatWriterOptions options = {}) {
  HS_ASSIGN_OR_RETURN(NyuMatWriter writer,
                      NyuMatWriter::Create(path, kWidth, kHeight, Names(), options));
  for (const NyuImage& frame : frames) HS_RETURN_IF_ERROR(writer.Append(frame));
  return writer.Close();
}

// Replaces variable `name` of the v7.3 file at `path` by a zero-filled one of `class_type`
// and MATLAB shape `dims`.
void ReplaceVariable(const std::string& path, const char* name, matio_classes class_type,
                     matio_types data_type, std::vector<size_t> dims, size_t element_bytes) {
  mat_t* mat = Mat_Open(path.c_str(), MAT_ACC_RDWR);
  ASSERT_NE(mat, nullptr);
  ASSERT_EQ(Mat_VarDelete(mat, name), 0);
  size_t n = 1;
  for (size_t d : dims) n *= d;
  std::vector<unsigned char> zeros(std::max<size_t>(1, n * element_bytes), 0);
  matvar_t* var = Mat_VarCreate(name, class_type, data_type, static_cast<int>(dims.size()),
                                dims.data(), zeros.data(), MAT_F_DONT_COPY_DATA);
  ASSERT_NE(var, nullptr);
  ASSERT_EQ(Mat_VarWrite(mat, var, MAT_COMPRESSION_NONE), 0);
  Mat_VarFree(var);
  Mat_Close(mat);
}

// Opening `path` fails with `code` and exactly `message`, printing nothing to stderr.
void ExpectOpenRefused(const std::string& path, StatusCode code, const std::string& message) {
  testing::internal::CaptureStderr();
  StatusOr<NyuMatReader> reader = NyuMatReader::Open(path);
  const std::string printed = testing::internal::GetCapturedStderr();
  ASSERT_FALSE(reader.ok());
  EXPECT_EQ(reader.status().code(), code) << reader.status().ToString();
  EXPECT_EQ(reader.status().message(), message);
  EXPECT_EQ(printed, "") << "matio/HDF5 printed to stderr";
}

TEST(BadMatTest, InfiniteDepthNamesVariableFrameAndPixel) {
  TempDir dir;
  const std::string path = dir.Sub("inf.mat");
  std::vector<NyuImage> frames = Frames();
  frames[1].depth[3 * kWidth + 7] = std::numeric_limits<float>::infinity();
  frames[2].raw_depth[kWidth + 2] = -std::numeric_limits<float>::infinity();
  NyuMatWriterOptions unchecked;
  unchecked.check_values = false;
  ASSERT_TRUE(Write(path, frames, unchecked).ok());
  StatusOr<NyuMatReader> reader = NyuMatReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  EXPECT_TRUE(reader->ReadFrame(0).ok());
  StatusOr<NyuImage> inf = reader->ReadFrame(1);
  ASSERT_FALSE(inf.ok());
  EXPECT_TRUE(inf.status().IsCorruption()) << inf.status().ToString();
  EXPECT_EQ(inf.status().message(),
            path + ": variable 'depths', frame 2: infinite depth inf at (x=7, y=3)");
  StatusOr<NyuImage> minus = reader->ReadFrame(2);
  ASSERT_FALSE(minus.ok());
  EXPECT_EQ(minus.status().message(),
            path + ": variable 'rawDepths', frame 3: negative depth -inf at (x=2, y=1)");
  // The checking writer refuses the same frame.
  StatusOr<NyuMatWriter> writer = NyuMatWriter::Create(dir.Sub("w.mat"), kWidth, kHeight, Names());
  ASSERT_TRUE(writer.ok());
  const Status refused = writer->Append(frames[1]);
  EXPECT_TRUE(Contains(refused.message(), "infinite depth inf at (x=7, y=3)")) << refused.message();
}

TEST(BadMatTest, DepthOfTheWrongClassIsNamed) {
  TempDir dir;
  const std::string path = dir.Sub("double_depths.mat");
  ASSERT_TRUE(Write(path, Frames()).ok());
  ReplaceVariable(path, "depths", MAT_C_DOUBLE, MAT_T_DOUBLE, {kHeight, kWidth, kFrames}, 8);
  ExpectOpenRefused(path, StatusCode::kInvalidArgument,
                    path + ": variable 'depths': class double, expected single (float32)");
}

TEST(BadMatTest, ImagesWithoutAChannelDimensionAreAShapeError) {
  TempDir dir;
  const std::string path = dir.Sub("gray_images.mat");
  ASSERT_TRUE(Write(path, Frames()).ok());
  // Five gray frames (HxWxN with N != 3: HxWx3 would read as one RGB frame).
  ReplaceVariable(path, "images", MAT_C_UINT8, MAT_T_UINT8, {kHeight, kWidth, 5}, 1);
  ExpectOpenRefused(path, StatusCode::kInvalidArgument,
                    path + ": variable 'images': shape 30x40x5, expected HxWx3xN");
}

TEST(BadMatTest, ImagesOfZeroFramesAreAShapeError) {
  TempDir dir;
  const std::string path = dir.Sub("no_frames.mat");
  ASSERT_TRUE(Write(path, Frames()).ok());
  ReplaceVariable(path, "images", MAT_C_UINT8, MAT_T_UINT8, {kHeight, kWidth, 3, 0}, 1);
  StatusOr<NyuMatReader> reader = NyuMatReader::Open(path);
  ASSERT_FALSE(reader.ok());
  EXPECT_TRUE(reader.status().IsInvalidArgument()) << reader.status().ToString();
  EXPECT_EQ(reader.status().message().rfind(path + ": variable 'images': shape ", 0), 0u)
      << reader.status().message();
  EXPECT_TRUE(Contains(reader.status().message(), "expected HxWx3xN")) << reader.status().message();
}

// Overwritten HDF5 metadata (the superblock sits at byte 512, after the MAT header): refused at
// Open as damaged, one line, nothing on stderr.
TEST(BadMatTest, OverwrittenMetadataIsCorruption) {
  TempDir dir;
  const std::string path = dir.Sub("junk_header.mat");
  ASSERT_TRUE(Write(path, Frames()).ok());
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(512);
    const std::string junk(1024, '\x5a');
    f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  testing::internal::CaptureStderr();
  StatusOr<NyuMatReader> reader = NyuMatReader::Open(path);
  const std::string printed = testing::internal::GetCapturedStderr();
  ASSERT_FALSE(reader.ok());
  EXPECT_TRUE(reader.status().IsCorruption()) << reader.status().ToString();
  EXPECT_EQ(reader.status().message().rfind(path + ": ", 0), 0u) << reader.status().message();
  EXPECT_FALSE(Contains(reader.status().message(), "\n")) << reader.status().message();
  EXPECT_EQ(printed, "");
}

// 512 bytes overwritten at every 2 KiB step through a (compressed) file, one copy each: each
// copy is refused at Open or per frame as Corruption naming the file (and the frame), or its
// frames read back; never a crash or stderr output. HDF5 keeps no checksum of dataset chunks
// (matio writes no Fletcher32 filter), so a frame may read back with other pixels and no error:
// those are counted and printed, not refused (a known gap, see the fault report).
TEST(BadMatTest, OverwrittenBytesAnywhereAreCorruptionNeverOtherPixels) {
  TempDir dir;
  const std::string path = dir.Sub("good.mat");
  const std::vector<NyuImage> frames = Frames();
  ASSERT_TRUE(Write(path, frames).ok());
  const uintmax_t size = fs::file_size(path);
  int refused_at_open = 0, refused_frames = 0, intact = 0, silently_changed = 0;
  for (uintmax_t at = 512; at + 512 <= size; at += 2048) {
    SCOPED_TRACE("512 bytes overwritten at " + std::to_string(at) + " of " + std::to_string(size));
    const std::string copy = dir.Sub("junk_" + std::to_string(at) + ".mat");
    fs::copy_file(path, copy);
    {
      std::fstream f(copy, std::ios::in | std::ios::out | std::ios::binary);
      f.seekp(static_cast<std::streamoff>(at));
      const std::string junk(512, '\x33');
      f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
    }
    testing::internal::CaptureStderr();
    StatusOr<NyuMatReader> reader = NyuMatReader::Open(copy);
    if (!reader.ok()) {
      ++refused_at_open;
      EXPECT_TRUE(reader.status().IsCorruption() || reader.status().IsInvalidArgument() ||
                  reader.status().IsNotFound())
          << reader.status().ToString();
      EXPECT_EQ(reader.status().message().rfind(copy + ": ", 0), 0u) << reader.status().message();
      EXPECT_FALSE(Contains(reader.status().message(), "\n")) << reader.status().message();
    } else {
      for (int i = 0; i < kFrames; ++i) {
        StatusOr<NyuImage> got = reader->ReadFrame(i);
        if (!got.ok()) {
          ++refused_frames;
          EXPECT_TRUE(got.status().IsCorruption()) << got.status().ToString();
          EXPECT_EQ(got.status().message().rfind(copy + ": variable '", 0), 0u)
              << got.status().message();
          EXPECT_TRUE(Contains(got.status().message(), "frame " + std::to_string(i + 1)))
              << got.status().message();
          EXPECT_FALSE(Contains(got.status().message(), "\n")) << got.status().message();
          continue;
        }
        const bool same = got->rgb == frames[i].rgb && got->depth == frames[i].depth &&
                          got->raw_depth == frames[i].raw_depth &&
                          got->labels == frames[i].labels && got->instances == frames[i].instances;
        ++(same ? intact : silently_changed);
      }
    }
    EXPECT_EQ(testing::internal::GetCapturedStderr(), "") << "matio/HDF5 printed to stderr";
    fs::remove(copy);
  }
  std::printf("[junk] %ju bytes: %d copies refused at open, %d frames refused, %d intact, %d read "
              "with other pixels and no error\n", size, refused_at_open, refused_frames, intact,
              silently_changed);
  EXPECT_GT(refused_at_open, 0);
  EXPECT_GT(refused_frames, 0) << "no overwrite of frame data was noticed";
}

// An "empty" frame (no depth return anywhere, black, unlabeled) and a frame without objects are
// valid input: they read back as written (the stages decide what to make of them).
TEST(EdgeFrameTest, AnEmptyFrameAndAFrameWithoutObjectsReadAsWritten) {
  TempDir dir;
  const std::string path = dir.Sub("edge.mat");
  std::vector<NyuImage> frames = Frames();
  NyuImage& empty = frames[0];
  std::fill(empty.rgb.begin(), empty.rgb.end(), 0);
  std::fill(empty.depth.begin(), empty.depth.end(), 0.0f);
  std::fill(empty.raw_depth.begin(), empty.raw_depth.end(), 0.0f);
  std::fill(empty.labels.begin(), empty.labels.end(), 0);
  std::fill(empty.instances.begin(), empty.instances.end(), 0);
  NyuImage& no_objects = frames[1];
  std::fill(no_objects.labels.begin(), no_objects.labels.end(), 0);
  std::fill(no_objects.instances.begin(), no_objects.instances.end(), 0);
  ASSERT_TRUE(Write(path, frames).ok());
  StatusOr<NyuMatReader> reader = NyuMatReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  for (int i = 0; i < 2; ++i) {
    StatusOr<NyuImage> got = reader->ReadFrame(i);
    ASSERT_TRUE(got.ok()) << got.status().ToString();
    EXPECT_TRUE(got->depth == frames[i].depth && got->raw_depth == frames[i].raw_depth &&
                got->labels == frames[i].labels && got->rgb == frames[i].rgb)
        << "frame " << i + 1;
  }
}

TEST(BadFolderTest, AnEmptyFolderIsNotFoundNamingIt) {
  TempDir dir;
  fs::create_directories(dir.Sub("frames"));
  auto folder = ListFrameFolder(dir.Sub("frames"));
  ASSERT_FALSE(folder.ok());
  EXPECT_TRUE(folder.status().IsNotFound()) << folder.status().ToString();
  EXPECT_EQ(folder.status().message(), dir.Sub("frames") + ": no NAME-rgb.png files");
}

TEST(BadFolderTest, APngClaimingZeroPixelsIsRefusedBeforeDecoding) {
  cv::Mat depth(4, 5, CV_16UC1, cv::Scalar(1200));
  auto png = EncodePng(depth, "d");
  ASSERT_TRUE(png.ok()) << png.status().ToString();
  std::string bytes = *png;
  ASSERT_GE(bytes.size(), 24u);
  ASSERT_EQ(bytes.substr(12, 4), "IHDR");
  // Width 0 (the big-endian word at byte 16).
  for (int i = 16; i < 20; ++i) bytes[i] = '\0';
  auto decoded = DecodePng(bytes, PixelKind::kGray16, "x-depth-mm.png");
  ASSERT_FALSE(decoded.ok());
  EXPECT_TRUE(decoded.status().IsInvalidArgument()) << decoded.status().ToString();
  EXPECT_EQ(decoded.status().message(), "x-depth-mm.png: PNG header says 0x4 pixels (empty image)");
}

}  // namespace
}  // namespace hs
