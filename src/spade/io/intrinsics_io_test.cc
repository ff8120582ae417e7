#include "spade/io/intrinsics_io.h"
#include "spade/config.h"

#include <gtest/gtest.h>

#include <fstream>

#include "spade/testing/testing.h"
#include "spade/util/check.h"

namespace spade {
namespace {

using testing::WriteRaw;

void ExpectError(const std::string& path, const std::string& problem) {
  testing::ExpectErrorContaining([&] { ReadIntrinsics(path); }, {path, problem});
}

void ExpectCamera(const Intrinsics& k, ImageSize size, size_t num_distortion) {
  EXPECT_DOUBLE_EQ(k.fx, 525.5);
  EXPECT_DOUBLE_EQ(k.fy, 524.25);
  EXPECT_DOUBLE_EQ(k.cx, 319.75);
  EXPECT_DOUBLE_EQ(k.cy, 239.5);
  EXPECT_EQ(k.size, size);
  EXPECT_EQ(k.distortion.size(), num_distortion);
}

TEST(IntrinsicsIo, OpenCvYaml) {
  const std::string path = testing::TempDir() + "/calib.yaml";
  WriteRaw(path,
           "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\ncamera_matrix: !!opencv-matrix\n   rows: 3\n"
           "   cols: 3\n   dt: d\n   data: [ 525.5, 0., 319.75, 0., 524.25, 239.5, 0., 0., 1. ]\n"
           "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
           "   data: [ -0.1, 0.01, 0., 0., 0.001 ]\n");
  const Intrinsics k = ReadIntrinsics(path);
  ExpectCamera(k, {480, 640}, 5);
  EXPECT_DOUBLE_EQ(k.distortion[0], -0.1);
}

TEST(IntrinsicsIo, RosCameraInfoYamlBothForms) {
  const std::string dir = testing::TempDir();
  WriteRaw(dir + "/ros.yaml",
           "image_width: 640\nimage_height: 480\ncamera_name: cam\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
           "  data: [525.5, 0, 319.75, 0, 524.25, 239.5, 0, 0, 1]\ndistortion_model: plumb_bob\n"
           "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n");
  ExpectCamera(ReadIntrinsics(dir + "/ros.yaml"), {480, 640}, 5);
  WriteRaw(dir + "/msg.yml",
           "height: 480\nwidth: 640\ndistortion_model: plumb_bob\nD: [0.1, 0.2, 0.0, 0.0]\n"
           "K: [525.5, 0.0, 319.75, 0.0, 524.25, 239.5, 0.0, 0.0, 1.0]\n");
  ExpectCamera(ReadIntrinsics(dir + "/msg.yml"), {480, 640}, 4);
  WriteRaw(dir + "/plain.json", "{\"fx\": 525.5, \"fy\": 524.25, \"cx\": 319.75, \"cy\": 239.5}");
  ExpectCamera(ReadIntrinsics(dir + "/plain.json"), {0, 0}, 0);
}

#ifdef SPADE_HAVE_OPENCV
TEST(IntrinsicsIo, OpenCvXml) {
  const std::string path = testing::TempDir() + "/calib.xml";
  WriteRaw(path,
           "<?xml version=\"1.0\"?>\n<opencv_storage>\n<image_width>640</image_width>\n"
           "<image_height>480</image_height>\n<camera_matrix type_id=\"opencv-matrix\">\n  <rows>3</rows>\n"
           "  <cols>3</cols>\n  <dt>d</dt>\n  <data>525.5 0. 319.75 0. 524.25 239.5 0. 0. 1.</data></camera_matrix>\n"
           "<distortion_coefficients type_id=\"opencv-matrix\">\n  <rows>5</rows>\n  <cols>1</cols>\n  <dt>d</dt>\n"
           "  <data>0. 0. 0. 0. 0.</data></distortion_coefficients>\n</opencv_storage>\n");
  ExpectCamera(ReadIntrinsics(path), {480, 640}, 5);
}
#endif

TEST(IntrinsicsIo, KTxtWithOptionalSize) {
  const std::string dir = testing::TempDir();
  WriteRaw(dir + "/K.txt", "525.5 0 319.75\n0 524.25 239.5\n0 0 1\n");
  ExpectCamera(ReadIntrinsics(dir + "/K.txt"), {0, 0}, 0);
  WriteRaw(dir + "/K_size.txt", "# camera\n525.5, 0, 319.75\r\n0, 524.25, 239.5\r\n0, 0, 1\r\n640 480\r\n");
  ExpectCamera(ReadIntrinsics(dir + "/K_size.txt"), {480, 640}, 0);
}

// One line "fx fy cx cy" (what docs/reproduce.md suggests for flsea_K.txt), with or without the size.
TEST(IntrinsicsIo, KTxtWithFourValues) {
  const std::string dir = testing::TempDir();
  WriteRaw(dir + "/k4.txt", "# fx fy cx cy\n525.5 524.25 319.75 239.5\n968 608\n");
  ExpectCamera(ReadIntrinsics(dir + "/k4.txt"), ImageSize{608, 968}, 0);
  WriteRaw(dir + "/k4b.txt", "700, 700, 483.5, 303.5\n");
  EXPECT_EQ(ReadIntrinsics(dir + "/k4b.txt").size, (ImageSize{}));
  // A 3x4 projection matrix is not four intrinsics: the matrix reader's message.
  WriteRaw(dir + "/p34.txt", "700 0 483.5 0\n0 700 303.5 0\n0 0 1 0\n");
  ExpectError(dir + "/p34.txt", "needs 9 values, got 12");
}

TEST(IntrinsicsIo, YamlRoundTrip) {
  const std::string path = testing::TempDir() + "/out.yaml";
  Intrinsics k;
  k.fx = 525.5;
  k.fy = 524.25;
  k.cx = 319.75;
  k.cy = 239.5;
  k.size = {480, 640};
  k.distortion = {0.125, -0.5};
  WriteIntrinsicsYaml(path, k);
  const Intrinsics back = ReadIntrinsics(path);
  ExpectCamera(back, {480, 640}, 2);
  EXPECT_EQ(back.distortion, k.distortion);
}

TEST(IntrinsicsIo, RejectsBadFilesNamingFileAndField) {
  const std::string dir = testing::TempDir();
  ExpectError(dir + "/missing.yaml", "cannot open");
  WriteRaw(dir + "/empty.yaml", "");
  ExpectError(dir + "/empty.yaml", "empty file");
  WriteRaw(dir + "/empty.txt", "\n");
  ExpectError(dir + "/empty.txt", "empty file");
  WriteRaw(dir + "/short.txt", "525 0 320\n0 525 240\n");
  ExpectError(dir + "/short.txt", "needs 9 values, got 6");
  WriteRaw(dir + "/nan.txt", "nan 0 320\n0 525 240\n0 0 1\n");
  ExpectError(dir + "/nan.txt", "non-finite");
  WriteRaw(dir + "/word.txt", "525 0 abc\n0 525 240\n0 0 1\n");
  ExpectError(dir + "/word.txt", "line 1: 'abc' is not a number");
  WriteRaw(dir + "/skew.txt", "525 1 320\n0 525 240\n0 0 1\n");
  ExpectError(dir + "/skew.txt", "skew");
  WriteRaw(dir + "/negative.txt", "-525 0 320\n0 525 240\n0 0 1\n");
  ExpectError(dir + "/negative.txt", "fx must be a positive");
  WriteRaw(dir + "/nokey.yaml", "foo: 1\n");
  ExpectError(dir + "/nokey.yaml", "no camera_matrix, K or fx field");
  WriteRaw(dir + "/bad.yaml", "K: [1, 2\n");
  ExpectError(dir + "/bad.yaml", "malformed YAML");
  WriteRaw(dir + "/text_k.yaml", "K: [a, 0, 1, 0, 1, 1, 0, 0, 1]\n");
  ExpectError(dir + "/text_k.yaml", "field 'K'");
  WriteRaw(dir + "/rows.yaml", "camera_matrix: {rows: 3, cols: 3, data: [1, 0, 1, 0, 1, 1, 0, 0]}\n");
  ExpectError(dir + "/rows.yaml", "field 'camera_matrix': rows x cols = 9 but data has 8 values");
  WriteRaw(dir + "/twice.yaml", "K: [525, 0, 320, 0, 525, 240, 0, 0, 1]\nK: [700, 0, 320, 0, 700, 240, 0, 0, 1]\n");
  ExpectError(dir + "/twice.yaml", "field 'K' is given twice");
  WriteRaw(dir + "/half_size.yaml", "width: 640\nK: [525.5, 0, 319.75, 0, 524.25, 239.5, 0, 0, 1]\n");
  ExpectError(dir + "/half_size.yaml", "both image width and height");
  // A size past int: named as written, not as the overflowed -2147483648.
  WriteRaw(dir + "/huge.txt", "525 0 320\n0 525 240\n0 0 1\n99999999999 99999999999\n");
  ExpectError(dir + "/huge.txt", "huge.txt: height 1e+11 must be a whole number of pixels, at most 2147483647");
}

TEST(IntrinsicsIo, MiddleburyCalibTxtGivesTheLeftCamera) {
  // The calib.txt `spade stereo --calib` takes (Middlebury 2014 Motorcycle, full size).
  const std::string dir = testing::TempDir();
  const std::string calib = "cam0=[3979.911 0 1244.772; 0 3979.911 1019.507; 0 0 1]\n"
                            "cam1=[3979.911 0 1369.115; 0 3979.911 1019.507; 0 0 1]\n"
                            "doffs=124.343\nbaseline=193.001\nwidth=2964\nheight=1988\nndisp=270\nisint=0\n"
                            "vmin=23\nvmax=229\ndyavg=0\ndymax=0\n";
  WriteRaw(dir + "/calib.txt", calib);
  const Intrinsics k = ReadIntrinsics(dir + "/calib.txt");
  EXPECT_DOUBLE_EQ(k.fx, 3979.911);
  EXPECT_DOUBLE_EQ(k.fy, 3979.911);
  EXPECT_DOUBLE_EQ(k.cx, 1244.772);
  EXPECT_DOUBLE_EQ(k.cy, 1019.507);
  EXPECT_EQ(k.size, (ImageSize{1988, 2964}));
  EXPECT_TRUE(k.distortion.empty());
  const MiddleburyCalibration m = ReadMiddleburyCalibration(dir + "/calib.txt");
  EXPECT_DOUBLE_EQ(m.cam1[2], 1369.115);
  EXPECT_DOUBLE_EQ(m.doffs_px, 124.343);
  EXPECT_DOUBLE_EQ(m.baseline_mm, 193.001);
  // Without `doffs` it is the difference of the principal points.
  WriteRaw(dir + "/no_doffs.txt", "cam0=[10 0 4; 0 10 3; 0 0 1]\ncam1=[10 0 6.5; 0 10 3; 0 0 1]\nbaseline=50\n"
                                  "width=8\nheight=6\n");
  EXPECT_DOUBLE_EQ(ReadMiddleburyCalibration(dir + "/no_doffs.txt").doffs_px, 2.5);
  EXPECT_FALSE(IsMiddleburyCalibrationText("525.5 0 319.75\n0 524.25 239.5\n0 0 1\n"));
  EXPECT_TRUE(IsMiddleburyCalibrationText(" cam0 = [1 0 0; 0 1 0; 0 0 1]\n"));
  // Errors name the file and the key.
  WriteRaw(dir + "/no_width.txt", "cam0=[10 0 4; 0 10 3; 0 0 1]\ncam1=[10 0 4; 0 10 3; 0 0 1]\nbaseline=50\n"
                                  "height=6\n");
  ExpectError(dir + "/no_width.txt", "Middlebury calibration without `width`");
  WriteRaw(dir + "/short_cam0.txt", "cam0=[10 0 4; 0 10 3]\ncam1=[10 0 4; 0 10 3; 0 0 1]\nbaseline=50\n"
                                    "width=8\nheight=6\n");
  ExpectError(dir + "/short_cam0.txt", "`cam0` must be a 3x3 matrix, got 6 numbers");
  WriteRaw(dir + "/half_width.txt", "cam0=[10 0 4; 0 10 3; 0 0 1]\ncam1=[10 0 4; 0 10 3; 0 0 1]\nbaseline=50\n"
                                    "width=8.5\nheight=6\n");
  ExpectError(dir + "/half_width.txt", "`width` must be a positive integer, got 8.5");
  WriteRaw(dir + "/skew.txt", "cam0=[10 1 4; 0 10 3; 0 0 1]\ncam1=[10 0 4; 0 10 3; 0 0 1]\nbaseline=50\n"
                              "width=8\nheight=6\n");
  ExpectError(dir + "/skew.txt", "`cam0`: camera matrix skew");
  // What would have been read silently wrong: a field given twice (the last won), a doffs that contradicts the
  // principal points (every depth off), cameras that are not a rectified pair.
  const std::string cams = "cam0=[10 0 4; 0 10 3; 0 0 1]\ncam1=[10 0 6.5; 0 10 3; 0 0 1]\n";
  WriteRaw(dir + "/twice.txt", cams + "baseline=50\nwidth=8\nheight=6\nbaseline=200\n");
  ExpectError(dir + "/twice.txt", "Middlebury calibration gives `baseline` twice");
  WriteRaw(dir + "/doffs.txt", cams + "doffs=30\nbaseline=50\nwidth=8\nheight=6\n");
  ExpectError(dir + "/doffs.txt", "`doffs` 30 contradicts cam1's cx − cam0's = 2.5 px");
  WriteRaw(dir + "/fy.txt", "cam0=[10 0 4; 0 5 3; 0 0 1]\ncam1=[10 0 6.5; 0 10 3; 0 0 1]\nbaseline=50\nwidth=8\n"
                            "height=6\n");
  ExpectError(dir + "/fy.txt", "`cam0` has fx 10 and fy 5: a rectified Middlebury camera has one focal length");
  WriteRaw(dir + "/cy.txt", "cam0=[10 0 4; 0 10 3; 0 0 1]\ncam1=[10 0 6.5; 0 10 4; 0 0 1]\nbaseline=50\nwidth=8\n"
                            "height=6\n");
  ExpectError(dir + "/cy.txt", "cam0 and cam1 differ in focal length (10, 10) or cy (3, 4): not a rectified pair");
  WriteRaw(dir + "/doffs_ok.txt", cams + "doffs=2.5\nbaseline=50\nwidth=8\nheight=6\n");
  EXPECT_DOUBLE_EQ(ReadMiddleburyCalibration(dir + "/doffs_ok.txt").doffs_px, 2.5);
}

}  // namespace
}  // namespace spade
