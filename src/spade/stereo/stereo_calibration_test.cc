#include "spade/stereo/stereo_calibration.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include <fstream>
#include <string>

#include "spade/stereo/test_helpers.h"
#include "spade/testing/testing.h"

namespace spade {
namespace {

void WriteText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// A raw OpenCV stereo calibration file (what stereoCalibrate users write with cv::FileStorage).
void WriteRaw(const std::string& path, double tx, bool with_t = true, double r00 = 1) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  fs << "image_width" << 640 << "image_height" << 480;
  fs << "K1" << (cv::Mat_<double>(3, 3) << 500, 0, 319.5, 0, 500, 239.5, 0, 0, 1);
  fs << "D1" << cv::Mat::zeros(1, 5, CV_64F);
  fs << "K2" << (cv::Mat_<double>(3, 3) << 500, 0, 319.5, 0, 500, 239.5, 0, 0, 1);
  fs << "D2" << cv::Mat::zeros(1, 5, CV_64F);
  fs << "R" << (cv::Mat_<double>(3, 3) << r00, 0, 0, 0, 1, 0, 0, 0, 1);
  if (with_t) fs << "T" << (cv::Mat_<double>(3, 1) << tx, 0, 0);
}

TEST(StereoCalibration, RectifiedDefaultsAndScaling) {
  const StereoCalibration c = StereoCalibration::FromRectified({500, 741}, 994.978, 0.193001, -1, -1, 31.086);
  EXPECT_NO_THROW(c.Check());
  EXPECT_DOUBLE_EQ(c.cx, 370.0);
  EXPECT_DOUBLE_EQ(c.cy, 249.5);
  const StereoCalibration s = c.ScaledTo({250, 370});
  EXPECT_NEAR(s.focal_px, 994.978 * 370 / 741, 1e-9);
  EXPECT_NEAR(s.doffs_px, 31.086 * 370 / 741, 1e-9);
  EXPECT_NEAR(s.cx, (370.0 + 0.5) * 370 / 741 - 0.5, 1e-9);
  EXPECT_DOUBLE_EQ(s.baseline_m, 0.193001);
  const Intrinsics k = c.LeftIntrinsics();
  EXPECT_DOUBLE_EQ(k.fx, 994.978);
  EXPECT_EQ(k.size, c.size);
}

TEST(StereoCalibration, ReadsRawOpenCvYamlAndRectifies) {
  const std::string path = testing::TempDir() + "/stereo.yaml";
  WriteRaw(path, -120.0);  // calibrated in millimetres
  StereoCalibrationReadOptions o;
  o.translation_unit_m = 0.001;
  const StereoCalibration c = ReadStereoCalibration(path, o);
  EXPECT_FALSE(c.rectified);
  EXPECT_EQ(c.size, (ImageSize{480, 640}));
  EXPECT_NEAR(c.right_from_left_translation_m[0], -0.12, 1e-12);
  const StereoRectifier rig(c);
  EXPECT_TRUE(rig.needs_remap());
  const StereoCalibration& r = rig.rectified();
  EXPECT_TRUE(r.rectified);
  EXPECT_NEAR(r.baseline_m, 0.12, 1e-9);
  EXPECT_NEAR(r.doffs_px, 0.0, 1e-9);  // CALIB_ZERO_DISPARITY
  // Identical undistorted cameras with R = I: rectification is (nearly) the identity.
  EXPECT_NEAR(r.focal_px, 500, 1.0);
  EXPECT_NEAR(r.cx, 319.5, 1.0);
  const ImageU8 img = stereo_testing::ToRgb(stereo_testing::RandomTexture(480, 640, 3));
  ImageU8 lo, ro;
  rig.Rectify(img, img, &lo, &ro);
  double diff = 0;
  long long n = 0;
  for (int y = 40; y < 440; ++y)
    for (int x = 40; x < 600; ++x, ++n) diff += std::abs(lo.at(y, x) - img.at(y, x));
  EXPECT_LT(diff / n, 2.0);
  // XML works the same way.
  const std::string xml = testing::TempDir() + "/stereo.xml";
  WriteRaw(xml, -0.12);
  EXPECT_NEAR(StereoRectifier(ReadStereoCalibration(xml)).rectified().baseline_m, 0.12, 1e-9);
}

TEST(StereoCalibration, ReadsRectifiedYamlAndMiddleburyTxt) {
  const std::string yaml = testing::TempDir() + "/rect.yaml";
  WriteText(yaml, "%YAML:1.0\n---\nfocal: 700.5\nbaseline: 0.08\ncx: 300.0\ncy: 200.0\ndoffs: 2.5\n"
                  "image_size: [600, 400]\n");
  const StereoCalibration r = ReadStereoCalibration(yaml);
  EXPECT_TRUE(r.rectified);
  EXPECT_EQ(r.size, (ImageSize{400, 600}));
  EXPECT_DOUBLE_EQ(r.focal_px, 700.5);
  EXPECT_DOUBLE_EQ(r.doffs_px, 2.5);
  const std::string txt = testing::TempDir() + "/calib.txt";
  WriteText(txt, "cam0=[3979.911 0 1244.772; 0 3979.911 1019.507; 0 0 1]\n"
                 "cam1=[3979.911 0 1369.115; 0 3979.911 1019.507; 0 0 1]\n"
                 "doffs=124.343\nbaseline=193.001\nwidth=2964\nheight=1988\nndisp=270\n");
  const StereoCalibration m = ReadStereoCalibration(txt);
  EXPECT_DOUBLE_EQ(m.focal_px, 3979.911);
  EXPECT_NEAR(m.baseline_m, 0.193001, 1e-12);
  EXPECT_DOUBLE_EQ(m.doffs_px, 124.343);
  EXPECT_DOUBLE_EQ(m.cx, 1244.772);
  EXPECT_EQ(m.size, (ImageSize{1988, 2964}));
  EXPECT_EQ(StereoRectifier(m).needs_remap(), false);
}

TEST(StereoCalibration, BadInputNamesTheProblem) {
  const std::string dir = testing::TempDir();
  EXPECT_NE(ErrorOf([&] { ReadStereoCalibration(dir + "/missing.yaml"); }).find("not found"), std::string::npos);
  WriteRaw(dir + "/no_t.yaml", -0.1, false);
  EXPECT_NE(ErrorOf([&] { ReadStereoCalibration(dir + "/no_t.yaml"); }).find("T"), std::string::npos);
  WriteRaw(dir + "/bad_r.yaml", -0.1, true, 1.5);
  EXPECT_NE(ErrorOf([&] { ReadStereoCalibration(dir + "/bad_r.yaml"); }).find("R is not a rotation"),
            std::string::npos);
  WriteRaw(dir + "/swapped.yaml", 0.1);  // right camera to the left
  const StereoCalibration swapped = ReadStereoCalibration(dir + "/swapped.yaml");
  EXPECT_NE(ErrorOf([&] { StereoRectifier{swapped}; }).find("swap"), std::string::npos);
  WriteText(dir + "/calib.json", "{}");
  EXPECT_NE(ErrorOf([&] { ReadStereoCalibration(dir + "/calib.json"); }).find("unknown"), std::string::npos);
  WriteText(dir + "/bad.txt", "cam0=[1 0 0; 0 1 0]\n");
  EXPECT_NE(ErrorOf([&] { ReadStereoCalibration(dir + "/bad.txt"); }).find("cam0"), std::string::npos);

  StereoCalibration c = StereoCalibration::FromRectified({100, 100}, 0, 0.1);
  EXPECT_NE(ErrorOf([&] { c.Check(); }).find("focal_px"), std::string::npos);
  c = StereoCalibration::FromRectified({100, 100}, 100, -0.1);
  EXPECT_NE(ErrorOf([&] { c.Check(); }).find("baseline_m"), std::string::npos);
  c = StereoCalibration::FromRectified({0, 100}, 100, 0.1);
  EXPECT_NE(ErrorOf([&] { c.Check(); }).find("size"), std::string::npos);
  c.rectified = false;
  c.size = {100, 100};
  c.k_left = {0, 0, 50, 0, 100, 50, 0, 0, 1};
  EXPECT_NE(ErrorOf([&] { c.Check(); }).find("K1"), std::string::npos);
}

}  // namespace
}  // namespace spade
