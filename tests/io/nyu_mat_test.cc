// Tests for lib/io/nyu_mat: the real NYU split and class-map files from ../shared, and round
// trips and failure modes of synthetic labeled files written to a temp directory.
// Thread-safety: single-threaded test bodies.
#include "lib/io/nyu_mat.h"

#include <gtest/gtest.h>
#include <matio.h>

#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace hs {
namespace {

namespace fs = std::filesystem;

std::string SharedDir() {
  const char* env = std::getenv("HS_SHARED_DIR");
  return env != nullptr && *env != '\0' ? std::string(env) : std::string(HS_SHARED_DIR);
}

std::string MetaDir() { return SharedDir() + "/data/real/nyuv2-meta"; }

std::vector<int> ReadIntLines(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::vector<int> out;
  for (int v; in >> v;) out.push_back(v);
  return out;
}

std::vector<std::string> SplitCsvLine(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream ss(line);
  for (std::string field; std::getline(ss, field, ',');) fields.push_back(field);
  return fields;
}

// Rows of a header-first CSV without quoting (the derived/ files have none).
std::vector<std::vector<std::string>> ReadCsv(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::vector<std::vector<std::string>> rows;
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!line.empty()) rows.push_back(SplitCsvLine(line));
  }
  return rows;
}

class TempDir {
 public:
  TempDir() {
    std::string pattern = (fs::path(testing::TempDir()) / "nyu_mat_test_XXXXXX").string();
    std::vector<char> buf(pattern.begin(), pattern.end());
    buf.push_back('\0');
    const char* made = mkdtemp(buf.data());
    EXPECT_NE(made, nullptr);
    path_ = made != nullptr ? made : testing::TempDir();
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string File(const std::string& name) const { return (fs::path(path_) / name).string(); }

 private:
  std::string path_;
};

constexpr int kWidth = 64;
constexpr int kHeight = 48;
constexpr int kFrames = 3;

std::vector<std::string> SyntheticNames() {
  return {"book", "bottle", "cabinet", "air conditioner", "café table"};
}

// Deterministic, position- and frame-dependent content so that any transposition, channel or
// frame mix-up changes values.
NyuImage SyntheticFrame(int f) {
  NyuImage img;
  img.Resize(kWidth, kHeight);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const size_t i = static_cast<size_t>(y) * kWidth + x;
      for (int c = 0; c < 3; ++c)
        img.rgb[i * 3 + c] = static_cast<uint8_t>(x * 3 + y * 7 + c * 50 + f * 11);
      img.depth[i] = 0.5f + 0.01f * x + 0.001f * y + 0.25f * f;
      img.raw_depth[i] = (x + y + f) % 5 == 0 ? 0.0f : img.depth[i] + 1e-4f;
      img.labels[i] = static_cast<uint16_t>((x / 8 + y / 8 + f) % 6);  // 0..5, 5 names
      img.instances[i] = static_cast<uint8_t>((x * y + f) % 7);
    }
  }
  img.scene = "bedroom_" + std::to_string(1000 + f);
  img.scene_type = f == 1 ? "excercise_room" : "bedroom";
  img.accel = {0.1f * f, -1.0f + f, 9.81f, static_cast<float>(f)};
  return img;
}

template <typename T>
bool SameBits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

void ExpectSameFrame(const NyuImage& got, const NyuImage& want) {
  EXPECT_EQ(got.width, want.width);
  EXPECT_EQ(got.height, want.height);
  EXPECT_TRUE(SameBits(got.rgb, want.rgb));
  EXPECT_TRUE(SameBits(got.depth, want.depth));
  EXPECT_TRUE(SameBits(got.raw_depth, want.raw_depth));
  EXPECT_TRUE(SameBits(got.labels, want.labels));
  EXPECT_TRUE(SameBits(got.instances, want.instances));
  EXPECT_EQ(got.scene, want.scene);
  EXPECT_EQ(got.scene_type, want.scene_type);
  EXPECT_EQ(std::memcmp(got.accel.data(), want.accel.data(), sizeof(got.accel)), 0);
}

Status WriteSynthetic(const std::string& path, const std::vector<NyuImage>& frames,
                      NyuMatWriterOptions options = {}) {
  HS_ASSIGN_OR_RETURN(NyuMatWriter writer,
                      NyuMatWriter::Create(path, kWidth, kHeight, SyntheticNames(), options));
  for (const NyuImage& frame : frames) HS_RETURN_IF_ERROR(writer.Append(frame));
  return writer.Close();
}

std::vector<NyuImage> SyntheticFrames() {
  std::vector<NyuImage> frames;
  for (int f = 0; f < kFrames; ++f) frames.push_back(SyntheticFrame(f));
  return frames;
}

bool Contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

// ---------------------------------------------------------------------------------------------
// Real files.

TEST(NyuSplitsTest, RealSplitsMatchDerivedLists) {
  const std::string path = MetaDir() + "/splits.mat";
  StatusOr<NyuSplits> splits = ReadNyuSplits(path, 1449);
  ASSERT_TRUE(splits.ok()) << splits.status().ToString();
  ASSERT_EQ(splits->train.size(), 795u);
  ASSERT_EQ(splits->test.size(), 654u);

  const std::vector<int> train_txt = ReadIntLines(MetaDir() + "/derived/train_ndxs_1based.txt");
  const std::vector<int> test_txt = ReadIntLines(MetaDir() + "/derived/test_ndxs_1based.txt");
  ASSERT_GE(train_txt.size(), 5u);
  ASSERT_GE(test_txt.size(), 5u);
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(splits->train[i], train_txt[i]) << i;
    EXPECT_EQ(splits->test[i], test_txt[i]) << i;
  }
  EXPECT_EQ(splits->train, train_txt);
  EXPECT_EQ(splits->test, test_txt);
  EXPECT_EQ(splits->test[0], 1);  // nyu0001 is a test frame (see nyuv2-frames/)

  std::set<int> all;
  for (int v : splits->train) {
    EXPECT_GE(v, 1);
    EXPECT_LE(v, 1449);
    all.insert(v);
  }
  for (int v : splits->test) {
    EXPECT_GE(v, 1);
    EXPECT_LE(v, 1449);
    EXPECT_EQ(all.count(v), 0u) << v << " in both splits";
    all.insert(v);
  }
  EXPECT_EQ(all.size(), 1449u);  // disjoint and covering
}

TEST(NyuSplitsTest, RejectsIndexBeyondFrameCount) {
  StatusOr<NyuSplits> splits = ReadNyuSplits(MetaDir() + "/splits.mat", 1000);
  ASSERT_FALSE(splits.ok());
  EXPECT_TRUE(Contains(splits.status().message(), "splits.mat: variable '"))
      << splits.status().message();
  EXPECT_TRUE(Contains(splits.status().message(), "> 1000 frames")) << splits.status().message();
}

TEST(NyuClassMappingTest, RealMapping40MatchesCsv) {
  const std::string path = MetaDir() + "/classMapping40.mat";
  StatusOr<NyuClassMapping40> mapping = ReadNyuClassMapping40(path);
  ASSERT_TRUE(mapping.ok()) << mapping.status().ToString();

  const auto rows894 = ReadCsv(MetaDir() + "/derived/classes894.csv");
  ASSERT_EQ(rows894.size(), 894u);
  ASSERT_EQ(mapping->raw_names.size(), 894u);
  ASSERT_EQ(mapping->map_class.size(), 894u);
  for (size_t i = 0; i < rows894.size(); ++i) {
    ASSERT_EQ(rows894[i].size(), 6u) << "csv row " << i + 1;
    EXPECT_EQ(std::stoi(rows894[i][0]), static_cast<int>(i) + 1);
    EXPECT_EQ(mapping->raw_names[i], rows894[i][1]) << "raw id " << i + 1;
    EXPECT_EQ(mapping->map_class[i], std::stoi(rows894[i][2])) << "raw id " << i + 1;
    EXPECT_GE(mapping->map_class[i], 1);
    EXPECT_LE(mapping->map_class[i], 40);
  }
  EXPECT_EQ(mapping->raw_names[0], "book");
  EXPECT_EQ(mapping->raw_names[3], "ceiling");

  const auto rows40 = ReadCsv(MetaDir() + "/derived/classes40.csv");
  ASSERT_EQ(rows40.size(), 40u);
  ASSERT_EQ(mapping->class_names.size(), 40u);
  for (size_t i = 0; i < rows40.size(); ++i) {
    EXPECT_EQ(mapping->class_names[i], rows40[i][1]) << "class40 id " << i + 1;
  }
}

TEST(NyuClassMappingTest, GenericReaders) {
  const std::string path = MetaDir() + "/classMapping40.mat";
  StatusOr<std::vector<std::string>> names = ReadCellStrings(path, "className");
  ASSERT_TRUE(names.ok()) << names.status().ToString();
  ASSERT_EQ(names->size(), 40u);
  EXPECT_EQ((*names)[0], "wall");

  StatusOr<std::vector<double>> map = ReadNumericVector(path, "mapClass");
  ASSERT_TRUE(map.ok()) << map.status().ToString();
  EXPECT_EQ(map->size(), 894u);

  StatusOr<std::vector<std::string>> missing = ReadCellStrings(path, "noSuchVariable");
  ASSERT_FALSE(missing.ok());
  EXPECT_TRUE(missing.status().IsNotFound());
  EXPECT_TRUE(Contains(missing.status().message(), "classMapping40.mat: variable 'noSuchVariable'"))
      << missing.status().message();

  StatusOr<std::vector<std::string>> not_cell = ReadCellStrings(path, "mapClass");
  ASSERT_FALSE(not_cell.ok());
  EXPECT_TRUE(
      Contains(not_cell.status().message(), "variable 'mapClass': class double, expected cell"))
      << not_cell.status().message();

  StatusOr<std::vector<double>> not_numeric = ReadNumericVector(path, "className");
  ASSERT_FALSE(not_numeric.ok());
  EXPECT_TRUE(Contains(not_numeric.status().message(), "variable 'className'"));
}

TEST(NyuMatFileTest, MissingFileIsNotFound) {
  TempDir dir;
  StatusOr<NyuMatReader> reader = NyuMatReader::Open(dir.File("nope.mat"));
  ASSERT_FALSE(reader.ok());
  EXPECT_TRUE(reader.status().IsNotFound());
  EXPECT_TRUE(Contains(reader.status().message(), "nope.mat: no such file"));
}

// ---------------------------------------------------------------------------------------------
// Splits round trip.

TEST(NyuSplitsTest, WriteReadRoundTripAsDouble) {
  TempDir dir;
  const std::string path = dir.File("splits.mat");
  NyuSplits splits{{3, 4, 5, 1449}, {1, 2, 9}};
  ASSERT_TRUE(WriteNyuSplits(path, splits).ok());
  EXPECT_FALSE(fs::exists(path + ".partial"));

  StatusOr<NyuSplits> back = ReadNyuSplits(path, 1449);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->train, splits.train);
  EXPECT_EQ(back->test, splits.test);

  // Stored as MATLAB's original: v5, class double, column vectors.
  mat_t* mat = Mat_Open(path.c_str(), MAT_ACC_RDONLY);
  ASSERT_NE(mat, nullptr);
  EXPECT_EQ(Mat_GetVersion(mat), MAT_FT_MAT5);
  matvar_t* var = Mat_VarReadInfo(mat, "trainNdxs");
  ASSERT_NE(var, nullptr);
  EXPECT_EQ(var->class_type, MAT_C_DOUBLE);
  ASSERT_EQ(var->rank, 2);
  EXPECT_EQ(var->dims[0], 4u);
  EXPECT_EQ(var->dims[1], 1u);
  Mat_VarFree(var);
  Mat_Close(mat);
}

TEST(NyuSplitsTest, RejectsOverlapAndNonIndices) {
  TempDir dir;
  const std::string overlap = dir.File("overlap.mat");
  ASSERT_TRUE(WriteNyuSplits(overlap, NyuSplits{{1, 2, 3}, {3, 4}}).ok());
  StatusOr<NyuSplits> a = ReadNyuSplits(overlap);
  ASSERT_FALSE(a.ok());
  EXPECT_TRUE(Contains(a.status().message(), "overlap.mat: variable 'testNdxs'"))
      << a.status().message();
  EXPECT_TRUE(Contains(a.status().message(), "index 3 is also in 'trainNdxs'"));

  const std::string zero = dir.File("zero.mat");
  ASSERT_TRUE(WriteNyuSplits(zero, NyuSplits{{0, 2}, {4}}).ok());
  StatusOr<NyuSplits> b = ReadNyuSplits(zero);
  ASSERT_FALSE(b.ok());
  EXPECT_TRUE(Contains(b.status().message(), "variable 'trainNdxs': element 1"))
      << b.status().message();
}

// ---------------------------------------------------------------------------------------------
// Labeled file round trip.

class NyuMatRoundTripTest : public testing::TestWithParam<bool> {};

TEST_P(NyuMatRoundTripTest, WriteThenReadIsBitIdentical) {
  TempDir dir;
  const std::string path = dir.File("labeled.mat");
  const std::vector<NyuImage> frames = SyntheticFrames();
  NyuMatWriterOptions options;
  options.compress = GetParam();
  ASSERT_TRUE(WriteSynthetic(path, frames, options).ok());
  EXPECT_FALSE(fs::exists(path + ".partial"));

  StatusOr<NyuMatReader> reader = NyuMatReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  EXPECT_EQ(reader->num_frames(), kFrames);
  EXPECT_EQ(reader->width(), kWidth);
  EXPECT_EQ(reader->height(), kHeight);
  EXPECT_EQ(reader->names(), SyntheticNames());
  ASSERT_EQ(reader->scenes().size(), static_cast<size_t>(kFrames));
  EXPECT_EQ(reader->scene_types()[1], "excercise_room");
  for (int f = 0; f < kFrames; ++f) {
    StatusOr<NyuImage> got = reader->ReadFrame(f);
    ASSERT_TRUE(got.ok()) << got.status().ToString();
    SCOPED_TRACE("frame " + std::to_string(f + 1));
    ExpectSameFrame(*got, frames[f]);
  }
  // Reading out of order and into a reused buffer gives the same frames.
  NyuImage reused;
  for (int f : {2, 0, 1}) {
    ASSERT_TRUE(reader->ReadFrameInto(f, &reused).ok());
    ExpectSameFrame(reused, frames[f]);
  }

  StatusOr<NyuImage> past_end = reader->ReadFrame(kFrames);
  ASSERT_FALSE(past_end.ok());
  EXPECT_TRUE(Contains(past_end.status().message(), "frame 4 out of range 1..3"));
}

// The header's contract: one reader may serve concurrent ReadFrame calls, and distinct readers
// may be used from different threads.
TEST(NyuMatReaderTest, ConcurrentReadsAreCorrect) {
  TempDir dir;
  const std::string path = dir.File("labeled.mat");
  const std::vector<NyuImage> frames = SyntheticFrames();
  ASSERT_TRUE(WriteSynthetic(path, frames).ok());
  StatusOr<NyuMatReader> shared = NyuMatReader::Open(path);
  ASSERT_TRUE(shared.ok()) << shared.status().ToString();

  std::atomic<int> mismatches{0};
  auto read_all = [&](const NyuMatReader& reader, int seed) {
    NyuImage img;
    for (int round = 0; round < 20; ++round) {
      for (int k = 0; k < kFrames; ++k) {
        const int f = (k + seed + round) % kFrames;
        if (!reader.ReadFrameInto(f, &img).ok() || !SameBits(img.rgb, frames[f].rgb) ||
            !SameBits(img.depth, frames[f].depth) || !SameBits(img.labels, frames[f].labels)) {
          ++mismatches;
        }
      }
    }
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) threads.emplace_back([&, t] { read_all(*shared, t); });
  threads.emplace_back([&] {
    StatusOr<NyuMatReader> own = NyuMatReader::Open(path);
    if (!own.ok()) {
      ++mismatches;
      return;
    }
    read_all(*own, 7);
  });
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(mismatches.load(), 0);
}

// Reading a frame costs the same whatever its index: each array's chunk index (a B-tree) is read
// once, in one pass, and no chunk is looked up through HDF5's own index, which walks the tree from
// its first chunk on every lookup (reading frame i cost O(i), a 1449-frame import O(N^2): hours).
// Counted in B-tree nodes read and HDF5 lookups, not in seconds.
TEST(NyuMatReaderTest, FrameReadsCostTheSameAtAnyIndex) {
  TempDir dir;
  const std::string path = dir.File("many.mat");
  constexpr int kMany = 300;  // a chunk tree of several levels (HDF5's nodes hold 64 chunks)
  std::vector<NyuImage> frames;
  for (int f = 0; f < kMany; ++f) frames.push_back(SyntheticFrame(f % 5));
  ASSERT_TRUE(WriteSynthetic(path, frames).ok());

  auto cost_of = [&](const std::vector<int>& order) {
    StatusOr<NyuMatReader> reader = NyuMatReader::Open(path);
    EXPECT_TRUE(reader.ok()) << reader.status().ToString();
    std::vector<NyuMatReader::ReadStats> after;
    NyuImage img;
    for (int f : order) {
      const Status s = reader->ReadFrameInto(f, &img);
      EXPECT_TRUE(s.ok()) << s.ToString();
      ExpectSameFrame(img, frames[f]);
      after.push_back(reader->read_stats());
    }
    return after;
  };
  const auto first = cost_of({0});
  const auto last = cost_of({kMany - 1});
  ASSERT_EQ(first.size(), 1u);
  ASSERT_EQ(last.size(), 1u);
  EXPECT_EQ(first[0].hdf5_lookups, 0u);
  EXPECT_EQ(last[0].hdf5_lookups, 0u);
  // The first read builds the five arrays' indexes, whichever frame it is.
  EXPECT_EQ(last[0].index_nodes, first[0].index_nodes);
  EXPECT_EQ(last[0].chunks, first[0].chunks);
  EXPECT_GT(first[0].index_nodes, 5u);  // more than one node an array: the trees have levels
  // Every frame read after that reads no node and the same number of chunks.
  std::vector<int> all;
  for (int f = 0; f < kMany; f += 7) all.push_back(f);
  all.push_back(kMany - 1);
  const auto sweep = cost_of(all);
  for (size_t i = 1; i < sweep.size(); ++i) {
    SCOPED_TRACE("frame " + std::to_string(all[i] + 1));
    EXPECT_EQ(sweep[i].index_nodes, sweep[0].index_nodes);
    EXPECT_EQ(sweep[i].chunks - sweep[i - 1].chunks, first[0].chunks);
    EXPECT_EQ(sweep[i].hdf5_lookups, 0u);
  }
}

// The chunk index is read from the file by this reader, so a damaged one is its error to report:
// a node without its signature, or naming a chunk off the array's grid, is Corruption naming the
// array and the node, never a frame of wrong values; so are a chunk whose place runs past the
// file, one whose stored bytes do not inflate to its shape, and an index claiming more bytes than
// the file holds (the direct chunk reads' own checks, after the index).
TEST(NyuMatFailureTest, DamagedChunkIndexIsCorruption) {
  TempDir dir;
  const std::string path = dir.File("labeled.mat");
  std::vector<NyuImage> frames;
  for (int f = 0; f < 100; ++f) frames.push_back(SyntheticFrame(f % 5));
  ASSERT_TRUE(WriteSynthetic(path, frames).ok());
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string tree("TREE\x01\x00", 6);  // a chunk B-tree leaf
  const size_t at = bytes.find(tree);
  ASSERT_NE(at, std::string::npos);
  // The leftmost leaf (the first in the file): its first key holds the chunk at the origin, so
  // its rank + 1 offsets are zero and the child address after them is not.
  const size_t key_at = at + 24;  // after signature, type, level, count, two sibling addresses
  const bool rank4 = bytes.substr(key_at + 8 + 8 * 4, 8) == std::string(8, '\0');
  const size_t child_at = key_at + 8 + 8 * (rank4 ? 5 : 4);
  struct Damage {
    const char* name;
    size_t at;
    std::string value;
    const char* expected;
  };
  for (const Damage& d : {
           Damage{"signature", at + 3, "X", "is not a chunk B-tree node"},
           // The first offset's top byte: a chunk far past the array.
           Damage{"offset", key_at + 8 + 7, "\x40", "off the array's chunk grid"},
           // The chunk's address: far past the end of the file.
           Damage{"address", child_at + 4, "\x10", "runs past the end of the file"},
           // Its stored size: 5 bytes of its deflated stream.
           Damage{"size", key_at, std::string("\x05\x00\x00\x00", 4),
                  "does not inflate to its shape"},
           // Its stored size: more than the file.
           Damage{"stored", key_at + 3, "\x7f", "the index claims"}}) {
    SCOPED_TRACE(d.name);
    std::string damaged = bytes;
    damaged.replace(d.at, d.value.size(), d.value);
    const std::string bad = dir.File(std::string("bad_") + d.name + ".mat");
    std::ofstream(bad, std::ios::binary).write(damaged.data(),
                                               static_cast<std::streamsize>(damaged.size()));
    StatusOr<NyuMatReader> reader = NyuMatReader::Open(bad);
    ASSERT_TRUE(reader.ok()) << reader.status().ToString();
    Status s;
    NyuImage img;
    for (int f = 0; f < reader->num_frames() && s.ok(); ++f) s = reader->ReadFrameInto(f, &img);
    ASSERT_FALSE(s.ok());
    EXPECT_TRUE(s.IsCorruption()) << s.ToString();
    EXPECT_TRUE(Contains(s.message(), bad + ": variable '")) << s.message();
    EXPECT_TRUE(Contains(s.message(), d.expected)) << s.message();
    EXPECT_EQ(s.message().find('\n'), std::string::npos) << s.message();
  }
}

INSTANTIATE_TEST_SUITE_P(Compression, NyuMatRoundTripTest, testing::Bool(),
                         [](const testing::TestParamInfo<bool>& info) {
                           return info.param ? std::string("Zlib") : std::string("None");
                         });

// The file must have NYU's MATLAB layout, checked through matio directly rather than through our
// own reader, so that a transposition mistake made symmetrically in both directions still fails.
TEST(NyuMatLayoutTest, MatchesMatlabShapesAndColumnMajorOrder) {
  TempDir dir;
  const std::string path = dir.File("labeled.mat");
  const std::vector<NyuImage> frames = SyntheticFrames();
  ASSERT_TRUE(WriteSynthetic(path, frames).ok());

  mat_t* mat = Mat_Open(path.c_str(), MAT_ACC_RDONLY);
  ASSERT_NE(mat, nullptr);
  EXPECT_EQ(Mat_GetVersion(mat), MAT_FT_MAT73);
  auto expect_shape = [&](const char* name, matio_classes cls, std::vector<size_t> dims) {
    matvar_t* var = Mat_VarReadInfo(mat, name);
    ASSERT_NE(var, nullptr) << name;
    EXPECT_EQ(var->class_type, cls) << name;
    ASSERT_EQ(var->rank, static_cast<int>(dims.size())) << name;
    for (size_t k = 0; k < dims.size(); ++k)
      EXPECT_EQ(var->dims[k], dims[k]) << name << " dim " << k;
    Mat_VarFree(var);
  };
  expect_shape("images", MAT_C_UINT8, {kHeight, kWidth, 3, kFrames});
  expect_shape("depths", MAT_C_SINGLE, {kHeight, kWidth, kFrames});
  expect_shape("rawDepths", MAT_C_SINGLE, {kHeight, kWidth, kFrames});
  expect_shape("labels", MAT_C_UINT16, {kHeight, kWidth, kFrames});
  expect_shape("instances", MAT_C_UINT8, {kHeight, kWidth, kFrames});
  expect_shape("accelData", MAT_C_SINGLE, {kFrames, 4});
  expect_shape("names", MAT_C_CELL, {1, 5});
  expect_shape("scenes", MAT_C_CELL, {1, kFrames});
  expect_shape("sceneTypes", MAT_C_CELL, {1, kFrames});

  // MATLAB's images(y+1, x+1, c+1, i+1) is rgb[(y*W + x)*3 + c] of frame i: every channel, and
  // points off the diagonal so that swapping x and y shows.
  matvar_t* images = Mat_VarReadInfo(mat, "images");
  ASSERT_NE(images, nullptr);
  for (const auto& [y, x, c, i] : std::vector<std::array<int, 4>>{{4, 6, 0, 1},
                                                                  {4, 6, 1, 1},
                                                                  {4, 6, 2, 1},
                                                                  {47, 0, 0, 0},
                                                                  {0, 63, 2, 2},
                                                                  {30, 50, 1, 0}}) {
    int start[4] = {y, x, c, i}, stride[4] = {1, 1, 1, 1}, edge[4] = {1, 1, 1, 1};
    uint8_t value = 0;
    ASSERT_EQ(Mat_VarReadData(mat, images, &value, start, stride, edge), 0);
    EXPECT_EQ(value, frames[i].rgb[(static_cast<size_t>(y) * kWidth + x) * 3 + c])
        << "y=" << y << " x=" << x << " c=" << c << " i=" << i;
  }
  Mat_VarFree(images);

  matvar_t* depths = Mat_VarReadInfo(mat, "depths");
  ASSERT_NE(depths, nullptr);
  int dstart[3] = {40, 3, 2}, dstride[3] = {1, 1, 1}, dedge[3] = {1, 1, 1};
  float depth = 0;
  ASSERT_EQ(Mat_VarReadData(mat, depths, &depth, dstart, dstride, dedge), 0);
  EXPECT_EQ(depth, frames[2].depth[40 * kWidth + 3]);
  Mat_VarFree(depths);

  matvar_t* accel = Mat_VarRead(mat, "accelData");
  ASSERT_NE(accel, nullptr);
  const float* a = static_cast<const float*>(accel->data);
  EXPECT_EQ(a[2 + kFrames * 1], frames[2].accel[1]);  // accelData(3, 2)
  Mat_VarFree(accel);

  // Names are MATLAB char (UTF-16 code units): "café table" has 10 of them.
  matvar_t* names = Mat_VarRead(mat, "names");
  ASSERT_NE(names, nullptr);
  matvar_t* cafe = Mat_VarGetCell(names, 4);
  ASSERT_NE(cafe, nullptr);
  EXPECT_EQ(cafe->class_type, MAT_C_CHAR);
  EXPECT_EQ(cafe->dims[0] * cafe->dims[1], 10u);
  EXPECT_EQ(static_cast<const uint16_t*>(cafe->data)[3], 0xE9);
  Mat_VarFree(names);
  Mat_Close(mat);
}

// The generic readers on both MAT versions, with files written by matio itself (v5 char as
// UTF-16 code units, as MATLAB stores non-ASCII text).
void WriteGenericFile(const std::string& path, mat_ft version) {
  mat_t* mat = Mat_CreateVer(path.c_str(), nullptr, version);
  ASSERT_NE(mat, nullptr);
  size_t cell_dims[2] = {1, 3};
  matvar_t* cell = Mat_VarCreate("words", MAT_C_CELL, MAT_T_CELL, 2, cell_dims, nullptr, 0);
  ASSERT_NE(cell, nullptr);
  const std::vector<std::vector<uint16_t>> words = {
      {'w', 'a', 'l', 'l'}, {'c', 'a', 'f', 0xE9}, {}};
  for (size_t i = 0; i < words.size(); ++i) {
    size_t dims[2] = {1, words[i].size()};
    matvar_t* chars =
        Mat_VarCreate(nullptr, MAT_C_CHAR, MAT_T_UINT16, 2, dims,
                      words[i].empty() ? nullptr : const_cast<uint16_t*>(words[i].data()), 0);
    ASSERT_NE(chars, nullptr);
    Mat_VarSetCell(cell, static_cast<int>(i), chars);
  }
  ASSERT_EQ(Mat_VarWrite(mat, cell, MAT_COMPRESSION_NONE), 0);
  Mat_VarFree(cell);
  uint16_t values[5] = {3, 1, 4, 1, 5};
  size_t dims[2] = {5, 1};
  matvar_t* vec =
      Mat_VarCreate("digits", MAT_C_UINT16, MAT_T_UINT16, 2, dims, values, MAT_F_DONT_COPY_DATA);
  ASSERT_NE(vec, nullptr);
  ASSERT_EQ(Mat_VarWrite(mat, vec, MAT_COMPRESSION_NONE), 0);
  Mat_VarFree(vec);
  Mat_Close(mat);
}

TEST(NyuMatGenericTest, CellStringsAndVectorsInV5AndV73) {
  TempDir dir;
  for (mat_ft version : {MAT_FT_MAT5, MAT_FT_MAT73}) {
    const std::string path = dir.File(version == MAT_FT_MAT5 ? "v5.mat" : "v73.mat");
    SCOPED_TRACE(path);
    WriteGenericFile(path, version);
    StatusOr<std::vector<std::string>> words = ReadCellStrings(path, "words");
    ASSERT_TRUE(words.ok()) << words.status().ToString();
    EXPECT_EQ(*words, (std::vector<std::string>{"wall", "caf\xc3\xa9", ""}));
    StatusOr<std::vector<double>> digits = ReadNumericVector(path, "digits");
    ASSERT_TRUE(digits.ok()) << digits.status().ToString();
    EXPECT_EQ(*digits, (std::vector<double>{3, 1, 4, 1, 5}));
    StatusOr<std::vector<std::string>> wrong = ReadCellStrings(path, "digits");
    ASSERT_FALSE(wrong.ok());
    EXPECT_EQ(wrong.status().message(), path + ": variable 'digits': class uint16, expected cell");
    StatusOr<std::vector<double>> missing = ReadNumericVector(path, "nope");
    ASSERT_FALSE(missing.ok());
    EXPECT_EQ(missing.status().message(), path + ": variable 'nope': missing");
  }

  // The labeled file's cells are readable generically too.
  const std::string labeled = dir.File("labeled.mat");
  ASSERT_TRUE(WriteSynthetic(labeled, SyntheticFrames()).ok());
  StatusOr<std::vector<std::string>> names = ReadCellStrings(labeled, "names");
  ASSERT_TRUE(names.ok()) << names.status().ToString();
  EXPECT_EQ(*names, SyntheticNames());
}

TEST(NyuMatFileTest, NonMatAndV5FilesAreRejected) {
  TempDir dir;
  const std::string zeros = dir.File("zeros.mat");
  std::ofstream(zeros, std::ios::binary) << std::string(4096, '\0');
  StatusOr<NyuMatReader> a = NyuMatReader::Open(zeros);
  ASSERT_FALSE(a.ok());
  EXPECT_TRUE(a.status().IsCorruption());
  EXPECT_EQ(a.status().message(), zeros + ": no MAT v5/v7.3 header (truncated or corrupt?)");

  const std::string png = SharedDir() + "/data/real/nyuv2-frames/nyu0001-rgb.png";
  StatusOr<std::vector<std::string>> b = ReadCellStrings(png, "names");
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.status().message(), png + ": no MAT v5/v7.3 header (truncated or corrupt?)");

  const std::string v5 = MetaDir() + "/splits.mat";
  StatusOr<NyuMatReader> c = NyuMatReader::Open(v5);
  ASSERT_FALSE(c.ok());
  EXPECT_TRUE(c.status().IsInvalidArgument());
  EXPECT_TRUE(Contains(c.status().message(), "splits.mat: MAT v5 file")) << c.status().message();
}

// ---------------------------------------------------------------------------------------------
// Failure modes.

TEST(NyuMatFailureTest, TruncatedCopyFailsCleanly) {
  TempDir dir;
  const std::string path = dir.File("labeled.mat");
  ASSERT_TRUE(WriteSynthetic(path, SyntheticFrames()).ok());
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 4096u);

  for (size_t keep : {size_t{0}, size_t{100}, size_t{600}, bytes.size() / 2, bytes.size() - 1}) {
    SCOPED_TRACE("kept " + std::to_string(keep) + " of " + std::to_string(bytes.size()));
    const std::string cut = dir.File("cut_" + std::to_string(keep) + ".mat");
    std::ofstream(cut, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(keep));

    testing::internal::CaptureStderr();
    StatusOr<NyuMatReader> reader = NyuMatReader::Open(cut);
    const std::string stderr_text = testing::internal::GetCapturedStderr();
    ASSERT_FALSE(reader.ok());
    const std::string& message = reader.status().message();
    EXPECT_TRUE(Contains(message, cut + ": ")) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    EXPECT_TRUE(reader.status().IsCorruption()) << reader.status().ToString();
    // A damaged file is reported as such, not as a problem with whichever variable came first.
    EXPECT_FALSE(Contains(message, "variable '")) << message;
    EXPECT_EQ(stderr_text, "") << "matio/HDF5 printed to stderr";
  }
}

int g_hook_lines = 0;
void CountingHook(int, const char*) { ++g_hook_lines; }

TEST(NyuMatFailureTest, LogHookSeesMatioMessages) {
  TempDir dir;
  const std::string path = dir.File("labeled.mat");
  ASSERT_TRUE(WriteSynthetic(path, SyntheticFrames()).ok());
  fs::resize_file(path, fs::file_size(path) / 2);
  g_hook_lines = 0;
  SetMatioLogHook(&CountingHook);
  StatusOr<NyuMatReader> reader = NyuMatReader::Open(path);
  SetMatioLogHook(nullptr);
  EXPECT_FALSE(reader.ok());
  EXPECT_GT(g_hook_lines, 0);
}

TEST(NyuMatFailureTest, MissingDepthsIsNamed) {
  TempDir dir;
  const std::string path = dir.File("no_depths.mat");
  ASSERT_TRUE(WriteSynthetic(path, SyntheticFrames()).ok());
  mat_t* mat = Mat_Open(path.c_str(), MAT_ACC_RDWR);
  ASSERT_NE(mat, nullptr);
  ASSERT_EQ(Mat_VarDelete(mat, "depths"), 0);
  Mat_Close(mat);

  StatusOr<NyuMatReader> reader = NyuMatReader::Open(path);
  ASSERT_FALSE(reader.ok());
  EXPECT_TRUE(reader.status().IsNotFound()) << reader.status().ToString();
  EXPECT_EQ(reader.status().message(), path + ": variable 'depths': missing");
}

TEST(NyuMatFailureTest, WrongClassIsNamed) {
  TempDir dir;
  const std::string path = dir.File("float_labels.mat");
  ASSERT_TRUE(WriteSynthetic(path, SyntheticFrames()).ok());
  mat_t* mat = Mat_Open(path.c_str(), MAT_ACC_RDWR);
  ASSERT_NE(mat, nullptr);
  ASSERT_EQ(Mat_VarDelete(mat, "labels"), 0);
  std::vector<float> zeros(static_cast<size_t>(kWidth) * kHeight * kFrames, 0.0f);
  size_t dims[3] = {kHeight, kWidth, kFrames};
  matvar_t* var = Mat_VarCreate("labels", MAT_C_SINGLE, MAT_T_SINGLE, 3, dims, zeros.data(),
                                MAT_F_DONT_COPY_DATA);
  ASSERT_NE(var, nullptr);
  ASSERT_EQ(Mat_VarWrite(mat, var, MAT_COMPRESSION_NONE), 0);
  Mat_VarFree(var);
  Mat_Close(mat);

  StatusOr<NyuMatReader> reader = NyuMatReader::Open(path);
  ASSERT_FALSE(reader.ok());
  EXPECT_TRUE(reader.status().IsInvalidArgument()) << reader.status().ToString();
  EXPECT_EQ(reader.status().message(), path + ": variable 'labels': class single, expected uint16");
}

TEST(NyuMatFailureTest, WrongShapeIsNamed) {
  TempDir dir;
  const std::string path = dir.File("short_instances.mat");
  ASSERT_TRUE(WriteSynthetic(path, SyntheticFrames()).ok());
  mat_t* mat = Mat_Open(path.c_str(), MAT_ACC_RDWR);
  ASSERT_NE(mat, nullptr);
  ASSERT_EQ(Mat_VarDelete(mat, "instances"), 0);
  std::vector<uint8_t> zeros(static_cast<size_t>(kWidth) * kHeight * 2, 0);
  size_t dims[3] = {kHeight, kWidth, 2};
  matvar_t* var = Mat_VarCreate("instances", MAT_C_UINT8, MAT_T_UINT8, 3, dims, zeros.data(),
                                MAT_F_DONT_COPY_DATA);
  ASSERT_NE(var, nullptr);
  ASSERT_EQ(Mat_VarWrite(mat, var, MAT_COMPRESSION_NONE), 0);
  Mat_VarFree(var);
  Mat_Close(mat);

  StatusOr<NyuMatReader> reader = NyuMatReader::Open(path);
  ASSERT_FALSE(reader.ok());
  EXPECT_EQ(reader.status().message(),
            path + ": variable 'instances': shape 48x64x2, expected 48x64x3 (HxWxN of 'images')");
}

TEST(NyuMatFailureTest, LabelBeyondNamesNamesVariableAndFrame) {
  TempDir dir;
  const std::string path = dir.File("bad_label.mat");
  std::vector<NyuImage> frames = SyntheticFrames();
  frames[1].labels[2 * kWidth + 9] = 7;  // (x=9, y=2) of frame 2; only 5 names
  NyuMatWriterOptions unchecked;
  unchecked.check_values = false;
  ASSERT_TRUE(WriteSynthetic(path, frames, unchecked).ok());

  StatusOr<NyuMatReader> reader = NyuMatReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  EXPECT_TRUE(reader->ReadFrame(0).ok());
  StatusOr<NyuImage> bad = reader->ReadFrame(1);
  ASSERT_FALSE(bad.ok());
  EXPECT_TRUE(bad.status().IsCorruption());
  EXPECT_EQ(bad.status().message(),
            path + ": variable 'labels', frame 2: label 7 > 5 names at (x=9, y=2)");
  EXPECT_TRUE(reader->ReadFrame(2).ok());

  // The checking writer refuses the same frame, with the same words.
  StatusOr<NyuMatWriter> writer =
      NyuMatWriter::Create(dir.File("checked.mat"), kWidth, kHeight, SyntheticNames());
  ASSERT_TRUE(writer.ok());
  ASSERT_TRUE(writer->Append(frames[0]).ok());
  Status refused = writer->Append(frames[1]);
  ASSERT_FALSE(refused.ok());
  EXPECT_TRUE(Contains(refused.message(), "variable 'labels', frame 2: label 7 > 5 names"))
      << refused.message();
}

TEST(NyuMatFailureTest, NanAndNegativeDepthNameTheFrame) {
  TempDir dir;
  const std::string path = dir.File("bad_depth.mat");
  std::vector<NyuImage> frames = SyntheticFrames();
  frames[2].depth[10 * kWidth + 20] = std::numeric_limits<float>::quiet_NaN();
  frames[0].raw_depth[5] = -0.25f;
  NyuMatWriterOptions unchecked;
  unchecked.check_values = false;
  ASSERT_TRUE(WriteSynthetic(path, frames, unchecked).ok());

  StatusOr<NyuMatReader> reader = NyuMatReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  StatusOr<NyuImage> nan = reader->ReadFrame(2);
  ASSERT_FALSE(nan.ok());
  EXPECT_EQ(nan.status().message(),
            path + ": variable 'depths', frame 3: NaN depth at (x=20, y=10)");
  StatusOr<NyuImage> negative = reader->ReadFrame(0);
  ASSERT_FALSE(negative.ok());
  EXPECT_EQ(negative.status().message(),
            path + ": variable 'rawDepths', frame 1: negative depth -0.25 at (x=5, y=0)");
  EXPECT_TRUE(reader->ReadFrame(1).ok());
}

TEST(NyuMatWriterTest, RejectsMisshapenFramesAndEmptyFiles) {
  TempDir dir;
  const std::string path = dir.File("w.mat");
  {
    StatusOr<NyuMatWriter> writer = NyuMatWriter::Create(path, kWidth, kHeight, SyntheticNames());
    ASSERT_TRUE(writer.ok()) << writer.status().ToString();
    NyuImage frame = SyntheticFrame(0);
    frame.depth.pop_back();
    Status s = writer->Append(frame);
    ASSERT_FALSE(s.ok());
    EXPECT_EQ(s.message(), path + ": frame 1: depth has 3071 values, expected 3072 (64x48)");
    NyuImage wrong_size = SyntheticFrame(0);
    wrong_size.width = 32;
    EXPECT_FALSE(writer->Append(wrong_size).ok());
    EXPECT_EQ(writer->num_frames(), 0);
    Status closed = writer->Close();
    EXPECT_FALSE(closed.ok());
    EXPECT_TRUE(Contains(closed.message(), "no frames appended"));
  }
  EXPECT_FALSE(fs::exists(path));
  EXPECT_FALSE(fs::exists(path + ".partial"));

  // A writer dropped before Close leaves nothing behind.
  {
    StatusOr<NyuMatWriter> writer = NyuMatWriter::Create(path, kWidth, kHeight, SyntheticNames());
    ASSERT_TRUE(writer.ok());
    ASSERT_TRUE(writer->Append(SyntheticFrame(0)).ok());
    EXPECT_TRUE(fs::exists(path + ".partial"));
  }
  EXPECT_FALSE(fs::exists(path));
  EXPECT_FALSE(fs::exists(path + ".partial"));
}

}  // namespace
}  // namespace hs
