// hs_fuzz_seeds: writes the seed corpora of the fuzz targets, one folder per target, from the
// real files in shared/data/real (copied when small, cut down when not) and small files made
// with the project's own writers. Also writes the libFuzzer dictionaries config_text.dict (the
// experiment schema's field and enum names) and png.dict (the signature and chunk names).
//
//   hs_fuzz_seeds SHARED_DIR SOURCE_DIR OUT_DIR
// SHARED_DIR is /work/shared (data/real below it), SOURCE_DIR the repository (for experiments/).
#include <matio.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include <google/protobuf/descriptor.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "lib/core/proto_text.h"
#include "lib/io/nyu_mat.h"
#include "lib/io/png.h"
#include "lib/store/artifact_store.h"
#include "schemas/config.pb.h"
#include "schemas/dataset.pb.h"

namespace fs = std::filesystem;

namespace {

int g_failures = 0;

void Fail(const std::string& what) {
  std::fprintf(stderr, "hs_fuzz_seeds: %s\n", what.c_str());
  ++g_failures;
}

void Check(const hs::Status& s) {
  if (!s.ok()) Fail(s.ToString());
}

void WriteBytes(const fs::path& path, const std::string& bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

// A copy that a rerun can replace: the shared files are read-only, and so would be their
// copies (copy_file keeps the mode), which a second run could not overwrite.
void CopyTo(const fs::path& from, const fs::path& to) {
  std::error_code ec;
  fs::create_directories(to.parent_path());
  fs::remove(to, ec);
  fs::copy_file(from, to, ec);
  if (!ec)
    fs::permissions(to, fs::perms::owner_read | fs::perms::owner_write, fs::perm_options::add,
                    ec);
  if (ec) Fail(from.string() + ": " + ec.message());
}

void CopyInto(const fs::path& from, const fs::path& dir) { CopyTo(from, dir / from.filename()); }

// A tiny labeled file: frames of w x h with every variable the reader wants.
void WriteLabeled(const fs::path& path, int w, int h, int frames, bool compress) {
  hs::NyuMatWriterOptions options;
  options.compress = compress;
  fs::create_directories(path.parent_path());
  auto writer = hs::NyuMatWriter::Create(path.string(), w, h, {"bed", "chair", "wall"}, options);
  if (!writer.ok()) return Check(writer.status());
  for (int f = 0; f < frames; ++f) {
    hs::NyuImage img;
    img.Resize(w, h);
    const size_t n = static_cast<size_t>(w) * h;
    for (size_t i = 0; i < n; ++i) {
      for (int c = 0; c < 3; ++c) img.rgb[i * 3 + c] = static_cast<uint8_t>(i * 7 + c * 40 + f);
      img.depth[i] = 1.0f + 0.01f * static_cast<float>(i);
      img.raw_depth[i] = i % 3 == 0 ? 0.0f : img.depth[i];
      img.labels[i] = static_cast<uint16_t>(i % 4);
      img.instances[i] = static_cast<uint8_t>(i % 2);
    }
    img.scene = "bedroom_000" + std::to_string(f + 1);
    img.scene_type = "bedroom";
    img.accel = {0.0f, -9.8f, 0.1f, 1.0f};
    Check(writer->Append(img));
  }
  Check(writer->Close());
}

// The first `points` rows of a SUN RGB-D point cloud as a small MAT v5 `instance` (single).
void WriteSmallCloud(const hs::NumericMatrix& cloud, int64_t points, const fs::path& path,
                     bool compress) {
  points = std::min(points, cloud.rows);
  std::vector<float> column_major(static_cast<size_t>(points) * 6);
  for (int64_t r = 0; r < points; ++r)
    for (int c = 0; c < 6; ++c)
      column_major[c * points + r] = static_cast<float>(cloud.values[r * 6 + c]);
  fs::create_directories(path.parent_path());
  mat_t* mat = Mat_CreateVer(path.c_str(), nullptr, MAT_FT_MAT5);
  if (mat == nullptr) return Fail(path.string() + ": cannot create");
  size_t dims[2] = {static_cast<size_t>(points), 6};
  matvar_t* var = Mat_VarCreate("instance", MAT_C_SINGLE, MAT_T_SINGLE, 2, dims,
                                column_major.data(), MAT_F_DONT_COPY_DATA);
  if (var == nullptr || Mat_VarWrite(mat, var, compress ? MAT_COMPRESSION_ZLIB
                                                        : MAT_COMPRESSION_NONE) != 0)
    Fail(path.string() + ": cannot write");
  if (var != nullptr) Mat_VarFree(var);
  Mat_Close(mat);
}

void WritePng(const cv::Mat& image, const fs::path& path) {
  auto bytes = hs::EncodePng(image, path.string());
  if (!bytes.ok()) return Check(bytes.status());
  WriteBytes(path, *bytes);
}

void WriteEncoded(const cv::Mat& bgr_or_gray, const fs::path& path) {
  std::vector<uchar> buf;
  if (!cv::imencode(".png", bgr_or_gray, buf)) return Fail(path.string() + ": cannot encode");
  WriteBytes(path, std::string(buf.begin(), buf.end()));
}

void CollectNames(const google::protobuf::Descriptor* d, std::set<std::string>* names,
                  std::set<const google::protobuf::Descriptor*>* seen) {
  if (!seen->insert(d).second) return;
  for (int i = 0; i < d->field_count(); ++i) {
    const google::protobuf::FieldDescriptor* f = d->field(i);
    names->insert(f->name());
    if (f->enum_type() != nullptr)
      for (int v = 0; v < f->enum_type()->value_count(); ++v)
        names->insert(f->enum_type()->value(v)->name());
    if (f->message_type() != nullptr) CollectNames(f->message_type(), names, seen);
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: hs_fuzz_seeds SHARED_DIR SOURCE_DIR OUT_DIR\n");
    return 2;
  }
  const fs::path real = fs::path(argv[1]) / "data" / "real";
  const fs::path source = argv[2];
  const fs::path out = argv[3];
  fs::create_directories(out);

  // NYU v7.3 labeled files (the real one is 2.8 GB; these have the same layout).
  WriteLabeled(out / "nyu_mat73" / "labeled-8x6x2.mat", 8, 6, 2, false);
  WriteLabeled(out / "nyu_mat73" / "labeled-4x3x1-zlib.mat", 4, 3, 1, true);

  // MAT v5: the real split and class maps, a small written split, small SUN clouds.
  for (const char* name : {"splits.mat", "classMapping40.mat", "class13Mapping.mat"})
    CopyInto(real / "nyuv2-meta" / name, out / "nyu_mat5");
  Check(hs::WriteNyuSplits((out / "nyu_mat5" / "splits-small.mat").string(),
                           hs::NyuSplits{{1, 3, 4}, {2, 5}}));
  auto cloud = hs::ReadNumericMatrix((real / "sunrgbd-frames/depth/000001.mat").string(),
                                     "instance");
  if (cloud.ok()) {
    WriteSmallCloud(*cloud, 48, out / "nyu_mat5" / "instance-48.mat", true);
    // Every 2000th point, so the 64x48 frame of the depth target gets points all over it.
    hs::NumericMatrix sparse;
    sparse.cols = 6;
    for (int64_t r = 0; r < cloud->rows; r += 2000, ++sparse.rows)
      sparse.values.insert(sparse.values.end(), cloud->values.begin() + r * 6,
                           cloud->values.begin() + r * 6 + 6);
    WriteSmallCloud(sparse, sparse.rows, out / "sunrgbd_depth" / "instance-sparse-zlib.mat", true);
    WriteSmallCloud(sparse, 64, out / "sunrgbd_depth" / "instance-64.mat", false);
  } else {
    Check(cloud.status());
  }

  // SUN RGB-D text files, as they are.
  for (const char* sub : {"calib", "label", "label_v1"}) {
    const std::string target = std::string(sub) == "calib" ? "sunrgbd_calib" : "sunrgbd_labels";
    for (const auto& e : fs::directory_iterator(real / "sunrgbd-frames" / sub)) {
      CopyTo(e.path(), out / target / (std::string(sub) + "-" + e.path().filename().string()));
    }
  }

  // Experiment configs, and the canonical text of the default one (every field spelled out).
  for (const auto& e : fs::directory_iterator(source / "experiments")) {
    const fs::path config = e.path() / "experiment.pbtxt";
    if (fs::exists(config))
      CopyTo(config, out / "config_text" / (e.path().filename().string() + ".pbtxt"));
  }
  WriteBytes(out / "config_text" / "canonical-default.pbtxt",
             hs::CanonicalText(holiscene::ExperimentConfig()));
  {
    std::set<std::string> names;
    std::set<const google::protobuf::Descriptor*> seen;
    CollectNames(holiscene::ExperimentConfig::descriptor(), &names, &seen);
    std::string dict;
    for (const std::string& n : names) dict += "\"" + n + "\"\n";
    for (const char* token : {"{", "}", ":", "[", "]", "<", ">", "#", "\"", "inf", "nan", "-",
                              "1e308", "true", "false", "0x"})
      dict += "\"" + std::string(token) + "\"\n";
    WriteBytes(out / "config_text.dict", dict);
  }
  // libpng (inside OpenCV) is not instrumented, so the PNG target sees little coverage to steer
  // by: the chunk names and the signature give its mutations the file's structure.
  WriteBytes(out / "png.dict",
             "\"\\x89PNG\\x0d\\x0a\\x1a\\x0a\"\n\"IHDR\"\n\"PLTE\"\n\"IDAT\"\n\"IEND\"\n"
             "\"tRNS\"\n\"gAMA\"\n\"sBIT\"\n\"bKGD\"\n\"iCCP\"\n\"zTXt\"\n\"\\x00\\x00\\x00\\x0d\"\n");

  // PNGs: crops of the real frames (RGB8, depth uint16, labels uint8) and other layouts.
  auto rgb = hs::ReadPng((real / "nyuv2-frames/nyu0001-rgb.png").string(), hs::PixelKind::kRgb8);
  auto depth =
      hs::ReadPng((real / "nyuv2-frames/nyu0001-depth-mm.png").string(), hs::PixelKind::kGray16);
  auto label = cv::imread((real / "nyuv2-frames/nyu0001-label13.png").string(),
                          cv::IMREAD_UNCHANGED);
  const cv::Rect crop(300, 200, 24, 16);
  holiscene::Frame frame;
  frame.set_id("nyu0001");
  frame.set_source("folder");
  frame.set_width(crop.width);
  frame.set_height(crop.height);
  if (rgb.ok() && depth.ok() && !label.empty()) {
    WritePng((*rgb)(crop).clone(), out / "png" / "rgb8.png");
    WritePng((*depth)(crop).clone(), out / "png" / "depth16.png");
    WritePng(label(crop).clone(), out / "png" / "label8.png");
    cv::Mat rgb16, rgba, gray;
    (*rgb)(crop).convertTo(rgb16, CV_16U, 257);
    cv::cvtColor((*rgb)(crop), rgba, cv::COLOR_RGB2BGRA);
    cv::cvtColor((*rgb)(crop), gray, cv::COLOR_RGB2GRAY);
    WriteEncoded(rgb16, out / "png" / "rgb16.png");
    WriteEncoded(rgba, out / "png" / "rgba8.png");
    WriteEncoded(gray, out / "png" / "gray8.png");
    WriteEncoded(cv::Mat(1, 1, CV_8UC3, cv::Scalar(1, 2, 3)), out / "png" / "1x1.png");
    auto e1 = hs::EncodePng((*rgb)(crop).clone(), "rgb");
    auto e2 = hs::EncodePng((*depth)(crop).clone(), "depth");
    auto e3 = hs::EncodePng(label(crop).clone(), "label");
    if (e1.ok() && e2.ok() && e3.ok()) {
      frame.set_rgb_png(*e1);
      frame.set_depth_png(*e2);
      frame.set_labels_png(*e3);
      frame.set_label_set("label13");
    }
  } else {
    Fail("cannot read the nyu0001 PNGs");
  }
  CopyInto(real / "nyuv2-frames" / "nyu0002-label13.png", out / "png");

  // Store envelopes: a frame, an experiment config, an empty message of another schema.
  frame.mutable_intrinsics()->set_fx(518.8579);
  frame.mutable_intrinsics()->set_fy(519.4696);
  for (const auto& [name, message] :
       std::vector<std::pair<std::string, const google::protobuf::Message*>>{
           {"frame", &frame}, {"empty-frame", &holiscene::Frame::default_instance()},
           {"intrinsics", &frame.intrinsics()}}) {
    auto bytes = hs::EncodeEnvelope(*message);
    if (!bytes.ok()) {
      Check(bytes.status());
      continue;
    }
    WriteBytes(out / "envelope" / (name + ".env"), *bytes);
  }
  {
    holiscene::ExperimentConfig config;
    std::string text;
    if (hs::ReadFileToString((source / "experiments/demo/experiment.pbtxt").string(), &text).ok() &&
        hs::ParseTextProto(text, "demo", &config).ok()) {
      auto bytes = hs::EncodeEnvelope(config);
      if (bytes.ok()) WriteBytes(out / "envelope" / "experiment.env", *bytes);
    }
  }

  // intrinsics.txt
  WriteBytes(out / "intrinsics" / "nyu.txt",
             "# NYU RGB camera, 0-based\n518.8579 519.4696 324.5824 252.7362\n");
  WriteBytes(out / "intrinsics" / "sun.txt", "529.5 529.5 365 265 # Kinect v2\n");

  if (g_failures > 0) return 1;
  std::printf("hs_fuzz_seeds: wrote %s\n", out.c_str());
  return 0;
}
