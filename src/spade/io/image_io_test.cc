#include "spade/io/image_io.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <fstream>
#include <utility>
#include <vector>

#include "spade/testing/testing.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

using testing::WriteRaw;

void ExpectReadError(const std::string& path, const std::string& problem) {
  testing::ExpectErrorContaining([&] { ReadRgbImage(path); }, {path, problem});
}

ImageU8 Gradient(ImageSize size) {
  ImageU8 image(size, 3);
  for (int r = 0; r < size.height; ++r)
    for (int c = 0; c < size.width; ++c) {
      image.at(r, c, 0) = static_cast<uint8_t>(r * 7);
      image.at(r, c, 1) = static_cast<uint8_t>(c * 5);
      image.at(r, c, 2) = static_cast<uint8_t>(200 - r - c);
    }
  return image;
}

TEST(ImageIo, LosslessRoundTripsKeepRgbOrder) {
  const ImageU8 image = Gradient({13, 17});
  const std::string dir = testing::TempDir();
  for (const char* ext : {".png", ".tif", ".tiff"}) {
    const std::string path = dir + "/g" + ext;
    WriteRgbImage(path, image);
    const ImageU8 back = ReadRgbImage(path);
    EXPECT_EQ(back.size, image.size) << ext;
    EXPECT_EQ(back.channels, 3);
    EXPECT_EQ(back.data, image.data) << ext;
  }
  // The file on disk is BGR, as OpenCV expects: red channel of pixel (1, 0) is 7.
  const cv::Mat bgr = cv::imread(dir + "/g.png", cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(bgr.empty());
  EXPECT_EQ(bgr.at<cv::Vec3b>(1, 0)[2], 7);
  EXPECT_EQ(bgr.at<cv::Vec3b>(1, 0)[0], 199);
}

TEST(ImageIo, JpegRoundTripIsClose) {
  ImageU8 flat({16, 16}, 3);
  for (int i = 0; i < 16 * 16; ++i) { flat.data[3 * i] = 200; flat.data[3 * i + 1] = 40; flat.data[3 * i + 2] = 90; }
  const std::string path = testing::TempDir() + "/f.jpg";
  WriteRgbImage(path, flat, 98);
  const ImageU8 back = ReadRgbImage(path);
  ASSERT_EQ(back.size, flat.size);
  for (size_t i = 0; i < back.data.size(); ++i) EXPECT_NEAR(back.data[i], flat.data[i], 3) << i;
}

TEST(ImageIo, GreyAlphaAnd16BitAreConverted) {
  const std::string dir = testing::TempDir();
  cv::Mat grey(2, 3, CV_8UC1, cv::Scalar(77));
  cv::imwrite(dir + "/grey.png", grey);
  ImageU8 g = ReadRgbImage(dir + "/grey.png");
  EXPECT_EQ(g.channels, 3);
  EXPECT_EQ(g.at(1, 2, 0), 77);
  EXPECT_EQ(g.at(1, 2, 2), 77);

  cv::Mat bgra(2, 2, CV_8UC4, cv::Scalar(10, 20, 30, 0));  // B G R A, fully transparent
  cv::imwrite(dir + "/alpha.png", bgra);
  ImageU8 a = ReadRgbImage(dir + "/alpha.png");
  EXPECT_EQ(a.channels, 3);
  EXPECT_EQ(a.at(0, 0, 0), 30);
  EXPECT_EQ(a.at(0, 0, 2), 10);

  cv::Mat deep(1, 3, CV_16UC3, cv::Scalar(0, 32896, 65535));
  cv::imwrite(dir + "/deep.png", deep);
  ImageU8 d = ReadRgbImage(dir + "/deep.png");
  EXPECT_EQ(d.at(0, 0, 0), 255);  // R = 65535
  EXPECT_EQ(d.at(0, 0, 1), 128);  // 32896 · 255 / 65535 = 128
  EXPECT_EQ(d.at(0, 0, 2), 0);
}

// Binary PGM / PPM are read by io/pnm.h in every build (with or without OpenCV's codecs), so a stereo pair
// converted to PPM gives the same points on either build. It decodes what OpenCV decodes for maxval 255 and 65535,
// and scales other maxvals to full range, which OpenCV does not for binary files.
TEST(ImageIo, PgmAndPpmAreDecodedAsOpenCvDoesAndScaledByMaxval) {
  const std::string dir = testing::TempDir();
  cv::Mat bgr(5, 7, CV_8UC3), grey(4, 6, CV_8UC1), deep(3, 5, CV_16UC1);
  cv::randu(bgr, 0, 256);
  cv::randu(grey, 0, 256);
  cv::randu(deep, 0, 65536);
  const std::vector<std::pair<std::string, cv::Mat>> cases = {
      {"/c.ppm", bgr}, {"/g.pgm", grey}, {"/d.pgm", deep}};
  for (const auto& [name, mat] : cases) {
    ASSERT_TRUE(cv::imwrite(dir + name, mat)) << name;
    cv::Mat expected = cv::imread(dir + name, cv::IMREAD_UNCHANGED);
    if (expected.depth() == CV_16U) expected.convertTo(expected, CV_8U, 255.0 / 65535.0);
    cv::cvtColor(expected, expected, expected.channels() == 1 ? cv::COLOR_GRAY2RGB : cv::COLOR_BGR2RGB);
    const ImageU8 image = ReadRgbImage(dir + name);
    ASSERT_EQ(image.size, (ImageSize{expected.rows, expected.cols})) << name;
    EXPECT_EQ(image.data, std::vector<uint8_t>(expected.data, expected.data + expected.total() * 3)) << name;
  }
  // 12-bit data in a PGM with maxval 4095: 4095 is white (OpenCV would give 4095·255/65535 = 16).
  testing::WriteRaw(dir + "/twelve.pgm", std::string("P5\n2 1\n4095\n") + std::string("\x0f\xff\x08\x00", 4));
  EXPECT_EQ(ReadRgbImage(dir + "/twelve.pgm").data, (std::vector<uint8_t>{255, 255, 255, 128, 128, 128}));
  // Written as PPM / PGM, and OpenCV reads it back.
  const ImageU8 image = Gradient({6, 9});
  WriteRgbImage(dir + "/e.ppm", image);
  cv::Mat back = cv::imread(dir + "/e.ppm", cv::IMREAD_COLOR);
  cv::cvtColor(back, back, cv::COLOR_BGR2RGB);
  EXPECT_EQ(std::vector<uint8_t>(back.data, back.data + back.total() * 3), image.data);
  testing::ExpectErrorContaining([&] { WriteRgbImage(dir + "/e.pgm", image); },
                                 {dir + "/e.pgm", "a .pgm file holds 1 channel (grey), the image has 3"});
}

TEST(ImageIo, ReadsFlseaLzwTiff) {
  SPADE_REQUIRE_SHARED();
  const ImageU8 image = ReadRgbImage(testing::FlseaDir() + "/rgb/16233044541765633.tiff");
  EXPECT_EQ(image.size, (ImageSize{608, 968}));
  EXPECT_EQ(image.channels, 3);
  // Same pixels as OpenCV's own decoder, channel order swapped.
  const cv::Mat bgr = cv::imread(testing::FlseaDir() + "/rgb/16233044541765633.tiff", cv::IMREAD_COLOR);
  for (int r : {0, 300, 607})
    for (int c : {0, 500, 967}) {
      EXPECT_EQ(image.at(r, c, 0), bgr.at<cv::Vec3b>(r, c)[2]);
      EXPECT_EQ(image.at(r, c, 2), bgr.at<cv::Vec3b>(r, c)[0]);
    }
}

TEST(ImageIo, RejectsBadFilesNamingFileAndProblem) {
  const std::string dir = testing::TempDir();
  ExpectReadError(dir + "/missing.png", "cannot open");
  WriteRaw(dir + "/empty.png", "");
  ExpectReadError(dir + "/empty.png", "empty file");
  WriteRaw(dir + "/text.png", "row,column,depth\n1,2,3\n");
  ExpectReadError(dir + "/text.png", "not a readable image");

  const ImageU8 image = Gradient({40, 40});
  WriteRgbImage(dir + "/whole.png", image);
  const std::string png = ReadFileToString(dir + "/whole.png");
  WriteRaw(dir + "/cut.png", png.substr(0, png.size() / 2));
  // Caught before libpng, which printed "libpng error: ..." on stderr beside the one-line error.
  ::testing::internal::CaptureStderr();
  ExpectReadError(dir + "/cut.png", "not a readable image (truncated PNG: its IDAT chunk at byte");
  std::string corrupt = png;
  const size_t idat = corrupt.find("IDAT");
  ASSERT_NE(idat, std::string::npos);
  corrupt[idat + 10] = static_cast<char>(corrupt[idat + 10] ^ 0x40);  // one bit of the compressed pixels
  WriteRaw(dir + "/flipped.png", corrupt);
  ExpectReadError(dir + "/flipped.png", "corrupt PNG: the CRC of its IDAT chunk at byte " + std::to_string(idat - 4));
  WriteRaw(dir + "/no_end.png", png.substr(0, png.size() - 12));  // without IEND
  ExpectReadError(dir + "/no_end.png", "before its IEND chunk");
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  WriteRaw(dir + "/trailing.png", png + "padding");  // bytes after IEND: read as before
  EXPECT_EQ(ReadRgbImage(dir + "/trailing.png").data, image.data);

  WriteRgbImage(dir + "/whole.jpg", image);
  const std::string jpg = ReadFileToString(dir + "/whole.jpg");
  WriteRaw(dir + "/cut.jpg", jpg.substr(0, jpg.size() / 2));
  ExpectReadError(dir + "/cut.jpg", "truncated JPEG");

  cv::Mat depth(4, 4, CV_32FC1, cv::Scalar(std::nanf("")));  // a float (NaN) depth map is not a colour image
  cv::imwrite(dir + "/depth.tiff", depth);
  ExpectReadError(dir + "/depth.tiff", "float image");
}

TEST(ImageIo, WriteRejectsBadArguments) {
  const std::string dir = testing::TempDir();
  const ImageU8 image = Gradient({4, 4});
  EXPECT_THROW(WriteRgbImage(dir + "/x.bmpx", image), Error);
  EXPECT_THROW(WriteRgbImage(dir + "/no_such_folder/x.png", image), Error);
  ImageU8 two({2, 2}, 2);
  EXPECT_THROW(WriteRgbImage(dir + "/two.png", two), Error);
  EXPECT_THROW(WriteRgbImage(dir + "/q.jpg", image, 101), Error);
}

}  // namespace
}  // namespace spade

namespace spade {
namespace {

// The header check sits in front of every decoder: files OpenCV writes in each format pass it and decode; the
// size limit is an option; the header's size is what is checked (and what the message names).
TEST(ImageIo, HeaderCheckPassesGenuineFilesAndAppliesTheLimit) {
  const std::string dir = testing::TempDir();
  cv::Mat bgr(80, 100, CV_8UC3);
  cv::randu(bgr, 0, 255);
  for (const std::string ext : {".png", ".jpg", ".tiff", ".bmp", ".ppm", ".webp"}) {
    const std::string path = dir + "/genuine" + ext;
    std::vector<uint8_t> bytes;
    ASSERT_TRUE(cv::imencode(ext, bgr, bytes)) << ext;
    testing::WriteRaw(path, std::string(bytes.begin(), bytes.end()));
    const ImageU8 image = ReadRgbImage(path);
    EXPECT_EQ(image.size, (ImageSize{80, 100})) << ext;
    ImageReadOptions small;
    small.max_pixels = 7999;  // one pixel short
    testing::ExpectErrorContaining([&] { ReadRgbImage(path, small); },
                                   {path, "declares 100x80", "above the", "--max-image-pixels"});
    small.max_pixels = 8000;
    EXPECT_EQ(ReadRgbImage(path, small).size, (ImageSize{80, 100})) << ext;
  }
  // A float depth map given as a colour image says which flag it belongs to.
  const std::string pfm = dir + "/depth.pfm";
  testing::WriteRaw(pfm, "Pf\n2 1\n-1\n" + std::string(8, '\0'));
  testing::ExpectErrorContaining([&] { ReadRgbImage(pfm); }, {pfm, "float PFM", "sparse depth input"});
  testing::ExpectErrorContaining([&] { ReadRgbImage(dir); }, {dir, "is a folder, not a file"});
}

}  // namespace
}  // namespace spade
