// The inputs the fuzz targets of fuzz/ found (committed under fuzz/corpus/NAME/, where every
// fuzz run reads them first), fed to the reader they broke: each is refused with one clean error
// naming the file and the field, or, where the input is legal, read without touching memory out
// of bounds. Under `make test-asan` a regression would also be a sanitizer report.
// What each did before its fix:
//   nyu_mat5/cell-char-short-data.mat     a char array of 1x10 holding 2 bytes: heap overread
//                                         (ASan heap-buffer-overflow in Mat5CharToString)
//   nyu_mat5/splits-shape-beyond-file.mat trainNdxs of 1000000x1 in a 304-byte file: read past
//                                         the variable (the next one's bytes, then nothing)
//   nyu_mat5/instance-zlib-truncated.mat  a compressed matrix cut short: read as OK, the rest
//                                         of its values uninitialised
//   png/ihdr-30000x30000.png              69 bytes claiming 30000x30000 pixels: 2.7 GB
//                                         allocated (libFuzzer's out-of-memory) before failing
//   png/signature-cut-dicom-at-128.png    "\x89PNG" then no PNG: OpenCV passed it to the
//                                         next decoder whose signature matched, GDCM's ("DICM"
//                                         at byte 128), which aborted the process (an assert)
//   sunrgbd_calib/rtilt-not-orthonormal.txt  Rtilt = diag(2, 0.5, 1): determinant 1, accepted
//   sunrgbd_depth/points-far-off-image.mat points at x = +-1e30: lround overflowed and the
//                                         points wrapped onto pixels of the depth map
//   nyu_mat73/heap-overread-in-H5Dread-images.mat  a chunked 'images' whose index claims
//                                         4274147429 bytes: HDF5 read 4 bytes past a buffer of
//                                         its own (ASan heap-buffer-overflow under H5Dread)
//   nyu_mat73/root-heap-free-list-loop.mat  the root group's local heap with a free list that
//                                         comes back to itself: HDF5 1.10 allocated list nodes
//                                         without end (8 GB in a minute, libFuzzer's OOM)
//   nyu_mat73/refs-heap-free-list-loop.mat  the same loop made by hand in the #refs# group's
//                                         heap (the cells' strings) of a writer-made file
//   nyu_mat73/attr-longer-than-message-{1,2,3}.mat  an attribute message (MATLAB_class) whose
//                                         dataspace is longer than the message: HDF5 decoded past
//                                         it (ASan heap-buffer-overflow and heap-use-after-free
//                                         in memcpy under H5Aexists)
//   nyu_mat73/message-not-a-multiple-of-8.mat  a stored base address that is not the superblock's
//                                         place (HDF5 uses the place; the walk followed the
//                                         stored one and checked nothing), and a 53-byte
//                                         attribute message: ASan heap-buffer-overflow, same path
//   nyu_mat73/chunk-larger-than-array.mat  rawDepths (1x4x3, zlib) in chunks of 1x4x16121858:
//                                         the chunk decodes to 48 bytes, HDF5 read its shape's
//                                         worth (ASan SEGV under H5D__select_read)
//   nyu_mat73/chunk-decodes-short.mat     made by hand: a writer-made file whose rawDepths chunk
//                                         shape says 1x4x3 where its chunks hold 1x4x2: HDF5
//                                         returned the missing 16 bytes as whatever its buffer
//                                         held, without an error (now refused as the chunk index
//                                         is read: its keys are off the stated grid)
//   nyu_mat73/group-heap-address-undefined.mat  47 bytes inserted before the root heap, the
//                                         root's symbol table message naming an undefined heap
//                                         address: HDF5 read it from nowhere (ASan SEGV in
//                                         H5F__accum_read under H5Lexists; CI's fuzz run, seed 1)
//   nyu_mat73/cell-element-attr-longer-than-message.mat  the same damage in the header of an
//                                         object a cell's reference points at (ASan overread
//                                         under H5Aexists from ReadCellStrings)
//   nyu_mat73/attr-value-longer-than-message.mat  a cell element's integer attribute whose value
//                                         (element size x dataspace) runs past its message
//                                         (ASan overread of 20 bytes under H5Aexists)
//   nyu_mat73/chunk-index-size-disagrees.mat  a damaged chunk index: H5Dread_chunk wrote more
//                                         bytes than H5Dget_chunk_storage_size had said (ASan
//                                         overflow of our buffer); chunks are now read by us, and
//                                         so is the index, whose damaged keys are refused
//   nyu_mat73/truncated-file-hdf5-opens.mat  30 bytes short of its stated end, which HDF5 opened
//                                         anyway; the walk skipped truncated files then (ASan
//                                         overread under H5Aexists)
//   nyu_mat73/frame-type-conversion.mat   a frame array whose datatype HDF5 converted through
//                                         its scatter-gather path (ASan overread in H5VM_memcpyvv)
//   nyu_mat73/attr-message-too-short.mat  an attribute message too short for its own header: the
//                                         reader's attribute lookup took a substring past its end
//                                         (std::out_of_range, uncaught: the process aborted)
//   nyu_mat73/char-element-compact-empty.mat  a names cell element (a char dataset) whose compact
//                                         layout holds 0 bytes for its 4 chars: HDF5 copied them
//                                         from a null buffer (ASan SEGV in H5VM_memcpyvv under
//                                         H5Dread; CI's fuzz run, seed 1)
// Thread-safety: single-threaded test bodies.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "lib/core/proto_text.h"
#include "lib/io/nyu_mat.h"
#include "lib/io/png.h"
#include "lib/io/sunrgbd.h"

namespace hs {
namespace {

namespace fs = std::filesystem;

std::string Input(const std::string& relative) {
  return (fs::path(HS_FUZZ_CORPUS_DIR) / relative).string();
}

bool Contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// Status text checks: one line, naming the file and the field.
void ExpectCleanError(const Status& s, const std::string& path, const std::string& field) {
  ASSERT_FALSE(s.ok()) << path;
  const std::string text = s.ToString();
  EXPECT_TRUE(Contains(text, path)) << text;
  EXPECT_TRUE(Contains(text, field)) << text;
  EXPECT_FALSE(Contains(text, "\n")) << text;
}

TEST(FuzzRegressionTest, Mat5CharArrayLongerThanItsData) {
  const std::string path = Input("nyu_mat5/cell-char-short-data.mat");
  auto names = ReadCellStrings(path, "allClassName");
  ExpectCleanError(names.status(), path, "allClassName");
  EXPECT_TRUE(Contains(names.status().ToString(), "holds only 2 bytes"))
      << names.status().ToString();
  auto mapping = ReadNyuClassMapping40(path);
  ExpectCleanError(mapping.status(), path, "allClassName");
}

TEST(FuzzRegressionTest, Mat5ShapeBeyondTheFile) {
  const std::string path = Input("nyu_mat5/splits-shape-beyond-file.mat");
  auto splits = ReadNyuSplits(path, 1449);
  ExpectCleanError(splits.status(), path, "trainNdxs");
  EXPECT_TRUE(splits.status().IsCorruption()) << splits.status().ToString();
  EXPECT_TRUE(Contains(splits.status().ToString(), "1000000x1")) << splits.status().ToString();
}

TEST(FuzzRegressionTest, Mat5CompressedMatrixCutShort) {
  const std::string path = Input("nyu_mat5/instance-zlib-truncated.mat");
  auto cloud = ReadNumericMatrix(path, "instance");
  ExpectCleanError(cloud.status(), path, "instance");
  EXPECT_TRUE(cloud.status().IsCorruption()) << cloud.status().ToString();
}

TEST(FuzzRegressionTest, PngHeaderClaimingGigabytes) {
  const std::string path = Input("png/ihdr-30000x30000.png");
  for (PixelKind kind : {PixelKind::kRgb8, PixelKind::kGray16, PixelKind::kLabel16}) {
    auto image = ReadPng(path, kind);
    ExpectCleanError(image.status(), path, "30000x30000");
    // Refused from the header, before OpenCV allocates the 2.7 GB (it then fails to decode).
    EXPECT_TRUE(Contains(image.status().ToString(), "limit")) << image.status().ToString();
    EXPECT_TRUE(image.status().IsInvalidArgument()) << image.status().ToString();
  }
}

TEST(FuzzRegressionTest, PngSignatureCutShortIsNotPassedToOtherDecoders) {
  const std::string path = Input("png/signature-cut-dicom-at-128.png");
  for (PixelKind kind : {PixelKind::kRgb8, PixelKind::kGray16, PixelKind::kLabel16}) {
    auto image = ReadPng(path, kind);
    ExpectCleanError(image.status(), path, "PNG signature");
    EXPECT_TRUE(image.status().IsInvalidArgument()) << image.status().ToString();
  }
}

TEST(FuzzRegressionTest, SunCalibShearIsNoRotation) {
  const std::string path = Input("sunrgbd_calib/rtilt-not-orthonormal.txt");
  Eigen::Matrix3d rtilt, k;
  const Status s = ReadSunCalib(path, &rtilt, &k);
  ExpectCleanError(s, path, "Rtilt");
  EXPECT_TRUE(s.IsInvalidArgument()) << s.ToString();
}

// A frame folder around the committed cloud: identity Rtilt, K of a 64x48 image. Of the four
// points, three are 1e30 m off the optical axis (dropped, not wrapped onto some pixel); the
// fourth, 2 m straight ahead, lands on the principal point.
TEST(FuzzRegressionTest, SunDepthPointsFarOffTheImage) {
  std::string dir = (fs::path(testing::TempDir()) / "fuzz_regression_XXXXXX").string();
  ASSERT_NE(mkdtemp(dir.data()), nullptr);
  for (const char* sub : {"image", "calib", "depth"}) fs::create_directories(fs::path(dir) / sub);
  ASSERT_TRUE(cv::imwrite(dir + "/image/f.jpg", cv::Mat(48, 64, CV_8UC3, cv::Scalar(1, 2, 3))));
  std::ofstream(dir + "/calib/f.txt") << "1 0 0 0 1 0 0 0 1\n46.4 0 0 0 46.4 0 32 23 1\n";
  fs::copy_file(Input("sunrgbd_depth/points-far-off-image.mat"), dir + "/depth/f.mat");
  auto frame = ReadSunFrame(dir, "f");
  ASSERT_TRUE(frame.ok()) << frame.status().ToString();
  EXPECT_EQ(frame->points, 4);
  EXPECT_EQ(frame->projected, 1);
  EXPECT_EQ(frame->depth_mm.at<uint16_t>(23, 32), 2000);
  EXPECT_EQ(cv::countNonZero(frame->depth_mm), 1);
  std::error_code ec;
  fs::remove_all(dir, ec);
}

TEST(FuzzRegressionTest, Mat73GroupHeapFreeListThatLoops) {
  for (const char* name : {"nyu_mat73/root-heap-free-list-loop.mat",
                           "nyu_mat73/refs-heap-free-list-loop.mat"}) {
    const std::string path = Input(name);
    auto reader = NyuMatReader::Open(path);
    ExpectCleanError(reader.status(), path, "free list that loops");
    EXPECT_TRUE(reader.status().IsCorruption()) << reader.status().ToString();
  }
}

TEST(FuzzRegressionTest, Mat73AttributeLongerThanItsMessage) {
  for (const char* name : {"nyu_mat73/attr-longer-than-message-1.mat",
                           "nyu_mat73/attr-longer-than-message-2.mat",
                           "nyu_mat73/attr-longer-than-message-3.mat"}) {
    const std::string path = Input(name);
    auto reader = NyuMatReader::Open(path);
    ExpectCleanError(reader.status(), path, "has an attribute whose name, datatype and dataspace");
    EXPECT_TRUE(reader.status().IsCorruption()) << reader.status().ToString();
    auto names = ReadCellStrings(path, "names");
    ExpectCleanError(names.status(), path, "attribute");
  }
}

TEST(FuzzRegressionTest, Mat73MessageNotPaddedToEightBytes) {
  const std::string path = Input("nyu_mat73/message-not-a-multiple-of-8.mat");
  auto reader = NyuMatReader::Open(path);
  ExpectCleanError(reader.status(), path, "not a multiple of 8");
  EXPECT_TRUE(reader.status().IsCorruption()) << reader.status().ToString();
}

TEST(FuzzRegressionTest, Mat73ChunkLargerThanTheArray) {
  const std::string path = Input("nyu_mat73/chunk-larger-than-array.mat");
  auto reader = NyuMatReader::Open(path);  // the layout is legal; the frame read must refuse
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  NyuImage frame;
  const Status s = reader->ReadFrameInto(0, &frame);
  ExpectCleanError(s, path, "rawDepths");
  EXPECT_TRUE(s.IsCorruption()) << s.ToString();
  EXPECT_NE(s.ToString().find("chunks of"), std::string::npos) << s.ToString();
}

TEST(FuzzRegressionTest, Mat73ChunkThatInflatesShortOfItsShape) {
  const std::string path = Input("nyu_mat73/chunk-decodes-short.mat");
  auto reader = NyuMatReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  NyuImage frame;
  const Status s = reader->ReadFrameInto(0, &frame);
  ExpectCleanError(s, path, "rawDepths");
  EXPECT_TRUE(s.IsCorruption()) << s.ToString();
  // Its chunk keys sit on the true 1x4x2 grid, not on the stated 1x4x3 one: the chunk index read
  // here refuses that before any chunk is inflated (NyuMatFailureTest.DamagedChunkIndexIsCorruption
  // covers a chunk that inflates short of its shape).
  EXPECT_NE(s.ToString().find("off the array's chunk grid"), std::string::npos) << s.ToString();
}

TEST(FuzzRegressionTest, Mat73GroupHeapOutsideTheFile) {
  const std::string path = Input("nyu_mat73/group-heap-address-undefined.mat");
  auto reader = NyuMatReader::Open(path);
  ExpectCleanError(reader.status(), path, "outside the file");
  EXPECT_TRUE(reader.status().IsCorruption()) << reader.status().ToString();
}

TEST(FuzzRegressionTest, Mat73CellElementWithAnAttributeLongerThanItsMessage) {
  const std::string path = Input("nyu_mat73/cell-element-attr-longer-than-message.mat");
  auto names = ReadCellStrings(path, "names");
  ExpectCleanError(names.status(), path, "has an attribute whose name, datatype and dataspace");
  EXPECT_TRUE(names.status().IsCorruption()) << names.status().ToString();
}

TEST(FuzzRegressionTest, Mat73AttributeValueLongerThanItsMessage) {
  const std::string path = Input("nyu_mat73/attr-value-longer-than-message.mat");
  auto reader = NyuMatReader::Open(path);
  ExpectCleanError(reader.status(), path, "(and value) take more than its");
  EXPECT_TRUE(reader.status().IsCorruption()) << reader.status().ToString();
}

TEST(FuzzRegressionTest, Mat73ChunkIndexPointingPastTheFile) {
  const std::string path = Input("nyu_mat73/chunk-index-size-disagrees.mat");
  auto reader = NyuMatReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  NyuImage frame;
  const Status first = reader->ReadFrameInto(0, &frame);
  ExpectCleanError(first, path, "images");
  // The damaged index's keys are refused as they are read (one names a chunk at a nonzero element
  // offset), before any chunk's place is used.
  EXPECT_TRUE(first.IsCorruption()) << first.ToString();
  EXPECT_NE(first.ToString().find("the chunk index's B-tree node"), std::string::npos)
      << first.ToString();
  const Status second = reader->ReadFrameInto(1, &frame);
  ExpectCleanError(second, path, "frame 2");
  EXPECT_TRUE(second.IsCorruption()) << second.ToString();
}

// Refused cleanly, on opening or on reading a frame.
void ExpectOpenOrFramesRefused(const std::string& path) {
  auto reader = NyuMatReader::Open(path);
  if (!reader.ok()) {
    ExpectCleanError(reader.status(), path, "");
    return;
  }
  NyuImage frame;
  Status s;
  for (int i = 0; i < reader->num_frames() && s.ok(); ++i) s = reader->ReadFrameInto(i, &frame);
  ExpectCleanError(s, path, "frame");
}

TEST(FuzzRegressionTest, Mat73TruncatedFileThatHdf5Opens) {
  ExpectOpenOrFramesRefused(Input("nyu_mat73/truncated-file-hdf5-opens.mat"));
}

TEST(FuzzRegressionTest, Mat73FrameTypeThatHdf5WouldConvert) {
  ExpectOpenOrFramesRefused(Input("nyu_mat73/frame-type-conversion.mat"));
}

TEST(FuzzRegressionTest, Mat73AttributeMessageTooShortForItsHeader) {
  ExpectOpenOrFramesRefused(Input("nyu_mat73/attr-message-too-short.mat"));
}

TEST(FuzzRegressionTest, Mat73FrameArrayWithADamagedChunkIndex) {
  const std::string path = Input("nyu_mat73/heap-overread-in-H5Dread-images.mat");
  auto reader = NyuMatReader::Open(path);
  if (!reader.ok()) {
    ExpectCleanError(reader.status(), path, "");
    return;
  }
  // Open accepts the layout; reading a frame must refuse the damaged data, naming it.
  bool refused = false;
  NyuImage frame;
  for (int i = 0; i < reader->num_frames() && i < 4; ++i) {
    const Status s = reader->ReadFrameInto(i, &frame);
    if (s.ok()) continue;
    ExpectCleanError(s, path, "images");
    refused = true;
  }
  EXPECT_TRUE(refused);
}

TEST(FuzzRegressionTest, Mat73CharElementStoredInFewerBytesThanItsShape) {
  const std::string path = Input("nyu_mat73/char-element-compact-empty.mat");
  auto reader = NyuMatReader::Open(path);
  ExpectCleanError(reader.status(), path, "compact data of 0 bytes, its shape needs 8");
  EXPECT_TRUE(reader.status().IsCorruption()) << reader.status().ToString();
  auto names = ReadCellStrings(path, "names");
  ExpectCleanError(names.status(), path, "compact data of 0 bytes");
}

}  // namespace
}  // namespace hs
