// Reading frames of a many-frame NYUv2 labeled file (MATLAB v7.3): writes a file of NYU's shape
// (640 x 480, 1449 frames by default) with NyuMatWriter, the layout hs-synth and MATLAB write,
// then times NyuMatReader::Open, the first frame read (which reads every array's chunk index) and
// frames at the start, the middle and the end of the file. The cost of a frame must not depend
// on its index (HDF5 1.10's own chunk lookup made it O(index)): the JSON's last_over_first is the
// ratio of the median read time of the last frames to the first's (goal <= 1.2).
// Usage: hs_bench_nyu_read [--frames N] [--reads R] [--dir DIR]; JSON on stdout.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "lib/io/nyu_mat.h"

namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// A frame with some texture (so that zlib has work, as on real frames) that differs per frame.
hs::NyuImage Frame(int f, int width, int height) {
  hs::NyuImage img;
  img.Resize(width, height);
  uint32_t h = 2166136261u ^ static_cast<uint32_t>(f);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      h = h * 16777619u ^ static_cast<uint32_t>(x + 31 * y);
      const size_t i = static_cast<size_t>(y) * width + x;
      for (int c = 0; c < 3; ++c)
        img.rgb[i * 3 + c] = static_cast<uint8_t>((x + 2 * y + 40 * c + f) / 3 + (h >> 29));
      img.depth[i] = 1.0f + 0.004f * y + 0.001f * ((x + f) % 97);
      img.raw_depth[i] = (h >> 27) == 0 ? 0.0f : img.depth[i];
      img.labels[i] = static_cast<uint16_t>(((x / 80) + (y / 60) + f) % 5);
      img.instances[i] = static_cast<uint8_t>(1 + (x / 160));
    }
  }
  img.scene = "bedroom_" + std::to_string(f / 10);
  img.scene_type = "bedroom";
  img.accel = {0.0f, -1.0f, 0.0f, 0.0f};
  return img;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  int frames = 1449, reads = 10;
  std::string dir = std::filesystem::temp_directory_path().string();
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--frames") frames = std::atoi(argv[i + 1]);
    else if (flag == "--reads") reads = std::atoi(argv[i + 1]);
    else if (flag == "--dir") dir = argv[i + 1];
  }
  if (frames < 3 * reads || reads < 1) {
    std::fprintf(stderr, "hs_bench_nyu_read: --frames must be at least 3 x --reads\n");
    return 2;
  }
  constexpr int kWidth = 640, kHeight = 480;
  const std::string path = dir + "/hs_bench_nyu_read_" + std::to_string(frames) + ".mat";
  const auto write_start = std::chrono::steady_clock::now();
  {
    auto writer = hs::NyuMatWriter::Create(path, kWidth, kHeight,
                                           {"bed", "chair", "table", "wall", "floor"});
    if (!writer.ok()) {
      std::fprintf(stderr, "%s\n", writer.status().ToString().c_str());
      return 1;
    }
    for (int f = 0; f < frames; ++f) {
      const hs::Status s = writer->Append(Frame(f, kWidth, kHeight));
      if (!s.ok()) {
        std::fprintf(stderr, "%s\n", s.ToString().c_str());
        return 1;
      }
    }
    const hs::Status s = writer->Close();
    if (!s.ok()) {
      std::fprintf(stderr, "%s\n", s.ToString().c_str());
      return 1;
    }
  }
  const double write_s = Seconds(write_start);
  const double file_mb = std::filesystem::file_size(path) / 1e6;

  const auto open_start = std::chrono::steady_clock::now();
  auto reader = hs::NyuMatReader::Open(path);
  const double open_s = Seconds(open_start);
  if (!reader.ok()) {
    std::fprintf(stderr, "%s\n", reader.status().ToString().c_str());
    return 1;
  }
  hs::NyuImage img;
  const auto first_start = std::chrono::steady_clock::now();
  hs::Status s = reader->ReadFrameInto(0, &img);  // reads the chunk indexes
  const double first_read_s = Seconds(first_start);
  const hs::NyuMatReader::ReadStats after_first = reader->read_stats();
  // Each place read in turn, `reads` frames each, twice over, keeping the second pass's times
  // (the first warms the page cache for all three alike).
  const int places[3] = {0, frames / 2 - reads / 2, frames - reads};
  std::vector<double> times[3];
  for (int pass = 0; pass < 2 && s.ok(); ++pass) {
    for (int p = 0; p < 3 && s.ok(); ++p) {
      for (int r = 0; r < reads && s.ok(); ++r) {
        const auto t = std::chrono::steady_clock::now();
        s = reader->ReadFrameInto(places[p] + r, &img);
        if (pass == 1) times[p].push_back(Seconds(t));
      }
    }
  }
  if (!s.ok()) {
    std::fprintf(stderr, "%s\n", s.ToString().c_str());
    return 1;
  }
  const hs::NyuMatReader::ReadStats stats = reader->read_stats();
  std::filesystem::remove(path);
  const double first = Median(times[0]), middle = Median(times[1]), last = Median(times[2]);
  std::printf(
      "{\"frames\": %d, \"width\": %d, \"height\": %d, \"file_mb\": %.1f, \"write_s\": %.2f, "
      "\"open_ms\": %.2f, \"first_read_ms\": %.2f, \"index_nodes\": %llu, "
      "\"chunks_per_frame\": %llu, \"hdf5_lookups\": %llu, \"reads_per_place\": %d, "
      "\"first_ms\": %.3f, \"middle_ms\": %.3f, \"last_ms\": %.3f, \"last_over_first\": %.3f}\n",
      frames, kWidth, kHeight, file_mb, write_s, 1e3 * open_s, 1e3 * first_read_s,
      static_cast<unsigned long long>(after_first.index_nodes),
      static_cast<unsigned long long>(after_first.chunks),
      static_cast<unsigned long long>(stats.hdf5_lookups), reads, 1e3 * first, 1e3 * middle,
      1e3 * last, first > 0 ? last / first : 0.0);
  return 0;
}
