// The SUN RGB-D reader on the two real frames in shared/data/real/sunrgbd-frames.
#include <cmath>
#include <filesystem>
#include <fstream>

#include <Eigen/Dense>

#include <gtest/gtest.h>

#include "lib/io/sunrgbd.h"

namespace hs {
namespace {

const std::string kSun = std::string(HS_SHARED_DIR) + "/data/real/sunrgbd-frames";

TEST(SunRgbdTest, ListsAndReadsCalibrationAndBoxes) {
  auto names = ListSunFrames(kSun);
  ASSERT_TRUE(names.ok()) << names.status().ToString();
  EXPECT_EQ(*names, (std::vector<std::string>{"000001", "000002"}));
  Eigen::Matrix3d rtilt, k;
  ASSERT_TRUE(ReadSunCalib(kSun + "/calib/000001.txt", &rtilt, &k).ok());
  // Column-major in the file: the second value is Rtilt(1, 0).
  EXPECT_DOUBLE_EQ(rtilt(1, 0), 0.012593);
  EXPECT_DOUBLE_EQ(rtilt(0, 2), -0.20061);
  EXPECT_DOUBLE_EQ(k(0, 0), 529.5);
  EXPECT_DOUBLE_EQ(k(0, 2), 365);
  EXPECT_DOUBLE_EQ(k(1, 2), 265);
  auto boxes = ReadSunLabels(kSun + "/label/000001.txt");
  ASSERT_TRUE(boxes.ok());
  ASSERT_EQ(boxes->size(), 6u);
  EXPECT_EQ((*boxes)[1].class_name, "night_stand");
  EXPECT_DOUBLE_EQ((*boxes)[0].centre.y(), 4.168696);
  EXPECT_DOUBLE_EQ((*boxes)[0].size.z(), 2 * 0.984807);
  EXPECT_NEAR((*boxes)[0].yaw, std::atan2(-0.992216, -0.124529), 1e-12);
  auto two = ReadSunLabels(kSun + "/label/000002.txt");
  ASSERT_TRUE(two.ok());
  EXPECT_EQ(two->size(), 2u);
}

TEST(SunRgbdTest, ProjectsTheCloudBackToOnePointPerPixel) {
  auto f = ReadSunFrame(kSun, "000001");
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_EQ(f->rgb.cols, 730);
  EXPECT_EQ(f->rgb.rows, 530);
  EXPECT_EQ(f->points, 280961);
  // The cloud came from this camera's pixels: with the right conventions nearly every point
  // lands in the image and no two share a pixel.
  EXPECT_GT(f->projected, 0.995 * f->points);
  EXPECT_EQ(cv::countNonZero(f->depth_mm), f->projected);
  double lo, hi;
  cv::minMaxLoc(f->depth_mm, &lo, &hi, nullptr, nullptr, f->depth_mm > 0);
  EXPECT_EQ(lo, 1190);
  EXPECT_EQ(hi, 8000);
  // Down in the camera (+y) is down in the room (-z), give or take the tilt.
  EXPECT_LT(f->room_from_camera(2, 1), -0.95);
  EXPECT_NEAR(f->room_from_camera.determinant(), 1.0, 1e-3);
}

TEST(SunRgbdTest, MissingPiecesAreNamed) {
  EXPECT_TRUE(ListSunFrames("/nonexistent").status().IsNotFound());
  auto f = ReadSunFrame(kSun, "000003");
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.status().message().find("000003"), std::string::npos);
}

// An image that is no JPEG (here the bytes of a corrupt DICOM that made GDCM abort the process
// when OpenCV chose its decoder by signature) is refused naming the file; nothing else is read.
TEST(SunRgbdTest, AnImageThatIsNoJpegIsRefusedNamingIt) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(::testing::TempDir()) / "sun-not-jpeg";
  fs::remove_all(dir);
  for (const char* sub : {"image", "calib", "depth"}) fs::create_directories(dir / sub);
  fs::copy_file(fs::path(kSun) / "calib" / "000001.txt", dir / "calib" / "000001.txt");
  fs::copy_file(fs::path(kSun) / "depth" / "000001.mat", dir / "depth" / "000001.mat");
  std::string dicom(128, '\0');
  dicom += "DICM";
  dicom += std::string(64, '\x01');
  std::ofstream(dir / "image" / "000001.jpg", std::ios::binary) << dicom;
  auto f = ReadSunFrame(dir.string(), "000001");
  ASSERT_FALSE(f.ok());
  EXPECT_TRUE(f.status().IsInvalidArgument()) << f.status().ToString();
  EXPECT_NE(f.status().message().find((dir / "image" / "000001.jpg").string()), std::string::npos)
      << f.status().ToString();
  EXPECT_NE(f.status().message().find("not a JPEG"), std::string::npos) << f.status().ToString();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace hs
