// The plain-folder reader on the real NYUv2 frames in shared/data/real/nyuv2-frames, whose
// values below were read with an independent PNG decoder.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "lib/io/frame_folder.h"
#include "lib/io/png.h"

namespace hs {
namespace {

const std::string kFrames = std::string(HS_SHARED_DIR) + "/data/real/nyuv2-frames";

holiscene::CameraIntrinsics Nyu() {
  holiscene::CameraIntrinsics k;
  k.set_fx(518.8579);
  k.set_fy(519.4696);
  k.set_cx(324.5824);
  k.set_cy(252.7362);
  return k;
}

TEST(FrameFolderTest, ListsTheRealFrames) {
  auto folder = ListFrameFolder(kFrames);
  ASSERT_TRUE(folder.ok()) << folder.status().ToString();
  ASSERT_EQ(folder->frames.size(), 5u);
  EXPECT_EQ(folder->frames[0].name, "nyu0001");
  EXPECT_EQ(folder->frames[4].name, "nyu0015");
  EXPECT_EQ(folder->frames[2].label_set, "label13");
  EXPECT_FALSE(folder->intrinsics.has_value());
}

TEST(FrameFolderTest, ReadsPixelsDepthAndLabelsOfNyu0001) {
  auto folder = ListFrameFolder(kFrames);
  ASSERT_TRUE(folder.ok());
  auto frame = ReadFolderFrame(folder->frames[0], Nyu());
  ASSERT_TRUE(frame.ok()) << frame.status().ToString();
  EXPECT_EQ(frame->id(), "nyu0001");
  EXPECT_EQ(frame->width(), 640);
  EXPECT_EQ(frame->height(), 480);
  EXPECT_DOUBLE_EQ(frame->intrinsics().fx(), 518.8579);
  EXPECT_EQ(frame->label_set(), "label13");

  auto rgb = DecodePng(frame->rgb_png(), PixelKind::kRgb8, "rgb");
  ASSERT_TRUE(rgb.ok());
  EXPECT_EQ(rgb->at<cv::Vec3b>(240, 320), cv::Vec3b(198, 207, 188));  // R, G, B
  EXPECT_EQ(rgb->at<cv::Vec3b>(400, 100), cv::Vec3b(12, 9, 8));
  EXPECT_EQ(rgb->at<cv::Vec3b>(0, 0), cv::Vec3b(255, 255, 255));

  auto depth = DecodePng(frame->depth_png(), PixelKind::kGray16, "depth");
  ASSERT_TRUE(depth.ok());
  EXPECT_EQ(depth->at<uint16_t>(0, 0), 2752);
  EXPECT_EQ(depth->at<uint16_t>(240, 320), 3361);
  EXPECT_EQ(depth->at<uint16_t>(479, 639), 2081);
  double lo, hi;
  cv::minMaxLoc(*depth, &lo, &hi);
  EXPECT_EQ(lo, 1798);  // the filled `depths` field: no holes
  EXPECT_EQ(hi, 3615);

  auto labels = DecodePng(frame->labels_png(), PixelKind::kLabel16, "labels");
  ASSERT_TRUE(labels.ok());
  EXPECT_EQ(labels->type(), CV_16UC1);
  EXPECT_EQ(labels->at<uint16_t>(240, 320), 12);  // wall
  EXPECT_EQ(labels->at<uint16_t>(400, 100), 6);   // furniture
  cv::minMaxLoc(*labels, &lo, &hi);
  EXPECT_EQ(hi, 12);
  EXPECT_EQ(cv::countNonZero(*labels == 0), 21804);
}

class BrokenFolderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "hs_broken_folder_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  void Copy(const std::string& from, const std::string& to) {
    std::filesystem::copy_file(kFrames + "/" + from, dir_ + "/" + to);
  }
  std::string dir_;
};

TEST_F(BrokenFolderTest, RgbWithoutDepthNamesTheFile) {
  Copy("nyu0001-rgb.png", "a-rgb.png");
  auto folder = ListFrameFolder(dir_);
  ASSERT_TRUE(folder.status().IsInvalidArgument());
  EXPECT_NE(folder.status().message().find("a-depth-mm.png"), std::string::npos);
}

TEST_F(BrokenFolderTest, SizeMismatchAndSwappedFilesAreOneLineErrors) {
  Copy("nyu0001-rgb.png", "a-rgb.png");
  Copy("nyu0001-rgb.png", "a-depth-mm.png");  // an RGB image where depth should be
  cv::Mat small(240, 320, CV_16UC1, cv::Scalar(1000));
  auto png = EncodePng(small, "small");
  ASSERT_TRUE(png.ok());
  Copy("nyu0002-rgb.png", "b-rgb.png");
  std::ofstream(dir_ + "/b-depth-mm.png", std::ios::binary) << *png;
  auto folder = ListFrameFolder(dir_);
  ASSERT_TRUE(folder.ok());
  auto a = ReadFolderFrame(folder->frames[0], Nyu());
  ASSERT_TRUE(a.status().IsInvalidArgument());
  EXPECT_NE(a.status().message().find("a-depth-mm.png: expected one 16-bit channel"),
            std::string::npos)
      << a.status().message();
  auto b = ReadFolderFrame(folder->frames[1], Nyu());
  ASSERT_TRUE(b.status().IsInvalidArgument());
  EXPECT_NE(b.status().message().find("depth is 320x240 but the RGB image is 640x480"),
            std::string::npos)
      << b.status().message();
  EXPECT_NE(b.status().message().find("frame 'b'"), std::string::npos);
}

TEST_F(BrokenFolderTest, TruncatedPngFailsCleanly) {
  std::string bytes;
  {
    std::ifstream in(kFrames + "/nyu0001-rgb.png", std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  auto m = DecodePng(std::string_view(bytes).substr(0, bytes.size() / 3), PixelKind::kRgb8, "cut.png");
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.status().message().find("cut.png"), std::string::npos);
}

TEST_F(BrokenFolderTest, IntrinsicsFileIsReadAndCheckedByLine) {
  std::ofstream(dir_ + "/intrinsics.txt") << "# fx fy cx cy\n500 501 319.5 239.5\n";
  auto k = ReadIntrinsicsFile(dir_ + "/intrinsics.txt");
  ASSERT_TRUE(k.ok());
  EXPECT_EQ(k->fy(), 501);
  EXPECT_EQ(k->cy(), 239.5);
  std::ofstream(dir_ + "/bad.txt") << "\n500 501 oops\n";
  auto bad = ReadIntrinsicsFile(dir_ + "/bad.txt");
  ASSERT_TRUE(bad.status().IsInvalidArgument());
  EXPECT_NE(bad.status().message().find("bad.txt:2:"), std::string::npos);
}

}  // namespace
}  // namespace hs
