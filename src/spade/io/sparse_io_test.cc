#include "spade/io/sparse_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>

#include "spade/io/npy.h"
#include "spade/testing/testing.h"
#include "spade/util/check.h"

namespace spade {
namespace {

using testing::WriteRaw;

void ExpectReadError(const std::string& path, ImageSize frame, const std::string& problem) {
  testing::ExpectErrorContaining([&] { ReadSparsePoints(path, frame); }, {path, problem});
}

constexpr ImageSize kFrame{240, 320};

TEST(SparseIo, CsvRowColumnDepthMapsToUV) {
  const std::string path = testing::TempDir() + "/p.csv";
  WriteRaw(path, "row,column,depth\n25.5,71.25,1.5\n100,300.75,7.8125\n");
  SparseReadReport report;
  const SparsePoints p = ReadSparsePoints(path, kFrame, {}, nullptr, &report);
  EXPECT_EQ(p.frame, kFrame);
  ASSERT_EQ(p.size(), 2u);
  EXPECT_FLOAT_EQ(p.points[0].v, 25.5f);
  EXPECT_FLOAT_EQ(p.points[0].u, 71.25f);
  EXPECT_FLOAT_EQ(p.points[0].depth_m, 1.5f);
  EXPECT_FLOAT_EQ(p.points[1].u, 300.75f);
  EXPECT_EQ(report.format, "csv with header");
  EXPECT_EQ(report.rows, 2);
  EXPECT_EQ(report.kept, 2);
}

TEST(SparseIo, HeaderVariantsSpacesAndCrlf) {
  const std::string dir = testing::TempDir();
  // u (column) first, spaces around fields, CRLF, a comment and a blank line.
  WriteRaw(dir + "/uv.csv", "# exported\r\n U , V , Depth_m \r\n\r\n10.5 , 20.25 , 3\r\n");
  SparsePoints p = ReadSparsePoints(dir + "/uv.csv", kFrame);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_FLOAT_EQ(p.points[0].u, 10.5f);
  EXPECT_FLOAT_EQ(p.points[0].v, 20.25f);
  EXPECT_FLOAT_EQ(p.points[0].depth_m, 3.0f);

  WriteRaw(dir + "/col.csv", "depth,col,row,extra\n2,5,6,x\n");
  p = ReadSparsePoints(dir + "/col.csv", kFrame);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_FLOAT_EQ(p.points[0].u, 5.0f);
  EXPECT_FLOAT_EQ(p.points[0].v, 6.0f);
  EXPECT_FLOAT_EQ(p.points[0].depth_m, 2.0f);
}

TEST(SparseIo, WhitespaceTextWithAndWithoutHeader) {
  const std::string dir = testing::TempDir();
  SparseReadReport report;
  WriteRaw(dir + "/tartanair.txt", "row column depth\n1.5\t2.5  4.0\n3 4 5\n");
  SparsePoints p = ReadSparsePoints(dir + "/tartanair.txt", kFrame, {}, nullptr, &report);
  ASSERT_EQ(p.size(), 2u);
  EXPECT_FLOAT_EQ(p.points[0].v, 1.5f);
  EXPECT_FLOAT_EQ(p.points[0].u, 2.5f);
  EXPECT_EQ(report.format, "whitespace text with header");

  WriteRaw(dir + "/bare.txt", "7 8 9\n10 11 12\n");
  p = ReadSparsePoints(dir + "/bare.txt", kFrame, {}, nullptr, &report);
  ASSERT_EQ(p.size(), 2u);
  EXPECT_FLOAT_EQ(p.points[1].v, 10.0f);
  EXPECT_FLOAT_EQ(p.points[1].u, 11.0f);
  EXPECT_FLOAT_EQ(p.points[1].depth_m, 12.0f);
  EXPECT_EQ(report.format, "whitespace text without header");
}

TEST(SparseIo, BadRowsAreCountedAndDropped) {
  const std::string path = testing::TempDir() + "/bad.csv";
  WriteRaw(path,
           "row,column,depth\n"
           "1,1,2\n"        // kept
           "1,1,2\n"        // duplicate
           "nan,1,2\n"      // non-finite
           "2,2,-1\n"       // non-positive
           "2,2,0\n"        // non-positive
           "240,5,1\n"      // outside (row == height)
           "5,-0.1,1\n"     // outside
           "abc,1,2\n"      // unparsable
           "1,2\n"          // unparsable (too few fields)
           "3,3,4\n");      // kept
  SparseRejections rejections;
  SparseReadReport report;
  const SparsePoints p = ReadSparsePoints(path, kFrame, {}, &rejections, &report);
  EXPECT_EQ(p.size(), 2u);
  EXPECT_EQ(rejections.duplicates, 1);
  EXPECT_EQ(rejections.non_finite, 1);
  EXPECT_EQ(rejections.non_positive, 2);
  EXPECT_EQ(rejections.outside_frame, 2);
  EXPECT_EQ(report.unparsable, 2);
  EXPECT_EQ(report.rows, 10);
  EXPECT_EQ(report.kept, 2);
}

TEST(SparseIo, DepthScaleConvertsUnits) {
  const std::string path = testing::TempDir() + "/mm.csv";
  WriteRaw(path, "row,column,depth\n1,1,2500\n");
  SparseReadOptions options;
  options.depth_scale = 0.001f;
  EXPECT_FLOAT_EQ(ReadSparsePoints(path, kFrame, options).points[0].depth_m, 2.5f);
  options.depth_scale = 0;
  EXPECT_THROW(ReadSparsePoints(path, kFrame, options), Error);
}

TEST(SparseIo, CsvRoundTripIsExact) {
  const std::string path = testing::TempDir() + "/out.csv";
  SparsePoints p;
  p.frame = kFrame;
  p.points = {{71.3880615234375f, 25.057723999023438f, 1.6712236404418945f}, {0.1f, 239.9f, 18.25f}};
  WriteSparsePointsCsv(path, p);
  const SparsePoints back = ReadSparsePoints(path, kFrame);
  ASSERT_EQ(back.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back.points[i].u, p.points[i].u);
    EXPECT_EQ(back.points[i].v, p.points[i].v);
    EXPECT_EQ(back.points[i].depth_m, p.points[i].depth_m);
  }
}

TEST(SparseIo, SparseDepthImageUsesPixelCentresInItsOwnFrame) {
  const std::string path = testing::TempDir() + "/sparse.npy";
  std::vector<float> values(4 * 5, 0.0f);
  values[1 * 5 + 3] = 2.5f;  // row 1, column 3
  values[3 * 5 + 0] = 4.0f;
  values[2 * 5 + 2] = std::numeric_limits<float>::quiet_NaN();
  WriteNpy(path, MakeNpyFloat32({1, 1, 4, 5}, values));
  SparseRejections rejections;
  SparseReadReport report;
  const SparsePoints p = ReadSparsePoints(path, {}, {}, &rejections, &report);
  EXPECT_EQ(p.frame, (ImageSize{4, 5}));
  ASSERT_EQ(p.size(), 2u);
  EXPECT_FLOAT_EQ(p.points[0].u, 3.5f);
  EXPECT_FLOAT_EQ(p.points[0].v, 1.5f);
  EXPECT_FLOAT_EQ(p.points[0].depth_m, 2.5f);
  EXPECT_EQ(rejections.non_finite, 1);
  EXPECT_EQ(report.rows, 3);
  EXPECT_EQ(report.kept, 2);
}

TEST(SparseIo, RejectsBadFilesNamingFileAndProblem) {
  const std::string dir = testing::TempDir();
  ExpectReadError(dir + "/missing.csv", kFrame, "cannot open");
  WriteRaw(dir + "/empty.csv", "");
  ExpectReadError(dir + "/empty.csv", kFrame, "empty file");
  WriteRaw(dir + "/header_only.csv", "row,column,depth\n");
  ExpectReadError(dir + "/header_only.csv", kFrame, "no valid sparse point");
  WriteRaw(dir + "/all_nan.csv", "row,column,depth\nnan,1,1\n1,1,nan\n");
  ExpectReadError(dir + "/all_nan.csv", kFrame, "2 NaN/inf");
  WriteRaw(dir + "/truncated.csv", "row,column,depth\n1,2");
  ExpectReadError(dir + "/truncated.csv", kFrame, "1 unparsable");
  WriteRaw(dir + "/names.csv", "a,b,c\n1,2,3\n");
  ExpectReadError(dir + "/names.csv", kFrame, "must name a row");
  WriteRaw(dir + "/image.csv", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16));
  ExpectReadError(dir + "/image.csv", kFrame, "binary file");
  WriteRaw(dir + "/ok.csv", "row,column,depth\n1,1,1\n");
  ExpectReadError(dir + "/ok.csv", {}, "need the pixel frame");
}

}  // namespace
}  // namespace spade
