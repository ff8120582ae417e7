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

// A SLAM export with pixel and camera-frame columns: the pixel names win in either column order (x, y were
// read as pixels when they came last: points in a 3x3 corner, silently), and two columns of one rank are refused.
TEST(SparseIo, HeaderWithPixelAndCameraFrameColumnsTakesThePixels) {
  const std::string dir = testing::TempDir();
  for (const std::string& file : {std::string("u,v,depth,x,y,z\n40,30,2.5,-1.2,0.7,2.5\n"),
                                  std::string("x,y,z,u,v,depth\n-1.2,0.7,2.5,40,30,2.5\n")}) {
    WriteRaw(dir + "/slam.csv", file);
    const SparsePoints p = ReadSparsePoints(dir + "/slam.csv", kFrame);
    ASSERT_EQ(p.size(), 1u) << file;
    EXPECT_FLOAT_EQ(p.points[0].u, 40.0f) << file;
    EXPECT_FLOAT_EQ(p.points[0].v, 30.0f) << file;
    EXPECT_FLOAT_EQ(p.points[0].depth_m, 2.5f) << file;
  }
  WriteRaw(dir + "/disparity.csv", "u,v,d,x,y,z\n40,30,61.5,-1.2,0.7,2.5\n");  // d: a disparity, z: the depth
  EXPECT_FLOAT_EQ(ReadSparsePoints(dir + "/disparity.csv", kFrame).points[0].depth_m, 2.5f);
  WriteRaw(dir + "/xyz.csv", "x,y,z\n4,3,2\n");  // only the generic names: still read as column, row, depth
  EXPECT_FLOAT_EQ(ReadSparsePoints(dir + "/xyz.csv", kFrame).points[0].u, 4.0f);
  WriteRaw(dir + "/two.csv", "u,v,depth,U\n1,2,3,4\n");
  testing::ExpectErrorContaining([&] { ReadSparsePoints(dir + "/two.csv", kFrame); },
                                 {dir + "/two.csv", "names the column twice ('u' and 'U')"});
}

// Classic Mac OS text (CR line endings only) reads as its lines, not as one header line quoting the whole file.
TEST(SparseIo, CrOnlyLineEndingsAreLines) {
  const std::string dir = testing::TempDir();
  WriteRaw(dir + "/cr.csv", "row,column,depth\r10.5,20.5,1.5\r30.5,40.5,2\r");
  const SparsePoints p = ReadSparsePoints(dir + "/cr.csv", kFrame);
  ASSERT_EQ(p.size(), 2u);
  EXPECT_FLOAT_EQ(p.points[1].v, 30.5f);
  EXPECT_FLOAT_EQ(p.points[1].depth_m, 2.0f);
}

// Excel's "CSV UTF-8" starts with a byte-order mark: skipped, so the header parses (it used to be refused as
// "header '\ufeffrow,column,depth' must name a row").
TEST(SparseIo, Utf8ByteOrderMarkIsSkipped) {
  const std::string path = testing::TempDir() + "/excel.csv";
  WriteRaw(path, "\xEF\xBB\xBFrow,column,depth\r\n25.5,71.25,1.5\r\n");
  SparseReadReport report;
  const SparsePoints p = ReadSparsePoints(path, kFrame, {}, nullptr, &report);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_FLOAT_EQ(p.points[0].v, 25.5f);
  EXPECT_FLOAT_EQ(p.points[0].u, 71.25f);
  EXPECT_EQ(report.format, "csv with header");
  EXPECT_EQ(report.unparsable, 0);
}

// '#' after the fields starts a comment too: the point is read, not counted unparsable.
TEST(SparseIo, InlineCommentsAreIgnored) {
  const std::string dir = testing::TempDir();
  WriteRaw(dir + "/notes.csv", "row,column,depth  # metres\n120.5,200.25,3.1  # from the DVL\n# a full line\n"
                               "10,20,2#no space\n");
  SparseReadReport report;
  SparsePoints p = ReadSparsePoints(dir + "/notes.csv", kFrame, {}, nullptr, &report);
  ASSERT_EQ(p.size(), 2u);
  EXPECT_FLOAT_EQ(p.points[0].v, 120.5f);
  EXPECT_FLOAT_EQ(p.points[0].u, 200.25f);
  EXPECT_FLOAT_EQ(p.points[0].depth_m, 3.1f);
  EXPECT_FLOAT_EQ(p.points[1].depth_m, 2.0f);
  EXPECT_EQ(report.rows, 2);
  EXPECT_EQ(report.unparsable, 0);
  WriteRaw(dir + "/notes.txt", "7 8 9 # whitespace text\n");
  p = ReadSparsePoints(dir + "/notes.txt", kFrame);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_FLOAT_EQ(p.points[0].depth_m, 9.0f);
}

// Points at the same coordinates with another depth are kept (the raster keeps the last), but counted and said.
TEST(SparseIo, ConflictingDepthsAtTheSameCoordinatesAreCountedInTheSummary) {
  const std::string path = testing::TempDir() + "/conflicts.csv";
  WriteRaw(path,
           "row,column,depth\n"
           "1,1,2\n"
           "1,1,2\n"    // exact duplicate: dropped, not a conflict
           "1,1,3\n"    // conflicts with the first
           "1,1,4\n"    // conflicts again
           "1,1.5,4\n"  // other coordinates (same pixel, but not the same point)
           "5,5,1\n");
  SparseRejections rejections;
  SparseReadReport report;
  const SparsePoints p = ReadSparsePoints(path, kFrame, {}, &rejections, &report);
  EXPECT_EQ(p.size(), 5u);
  EXPECT_EQ(rejections.duplicates, 1);
  EXPECT_EQ(report.conflicting_depths, 2);
  EXPECT_EQ(SparseReadSummary(report, rejections),
            "6 rows read, 5 kept (1 dropped: 1 duplicates); 2 share their coordinates with an earlier point of "
            "another depth (the last one is used)");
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

TEST(SparseIo, EncodingConvertsTextDepthsAndTheSummaryCountsEveryRow) {
  const std::string dir = testing::TempDir();
  WriteRaw(dir + "/mm.csv", "row,column,depth\n1,1,2500\n1,1,2500\n2,2,-3\nx,1,1\n");
  SparseReadOptions mm;
  mm.image.encoding = DepthEncoding::kMillimetresU16;
  SparseRejections rejections;
  SparseReadReport report;
  const SparsePoints p = ReadSparsePoints(dir + "/mm.csv", kFrame, mm, &rejections, &report);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_FLOAT_EQ(p.points[0].depth_m, 2.5f);
  EXPECT_EQ(SparseReadSummary(report, rejections),
            "4 rows read, 1 kept (3 dropped: 1 with depth <= 0, 1 duplicates, 1 unparsable)");
  SparseReadOptions kitti;
  kitti.image.encoding = DepthEncoding::kKittiU16;
  EXPECT_FLOAT_EQ(ReadSparsePoints(dir + "/mm.csv", kFrame, kitti).points[0].depth_m, 2500.0f / 256.0f);
  WriteRaw(dir + "/clean.csv", "row,column,depth\n1,1,2\n");
  ReadSparsePoints(dir + "/clean.csv", kFrame, {}, &rejections, &report);
  EXPECT_EQ(SparseReadSummary(report, rejections), "1 rows read, 1 kept (none dropped)");
  EXPECT_TRUE(IsSparseDepthImagePath("a/b.PNG"));
  EXPECT_FALSE(IsSparseDepthImagePath("a/b.csv"));
}

TEST(SparseIo, SuggestedFrameIsTheSmallestUsualFrameOrTheImageHoldingThePoints) {
  EXPECT_EQ(SuggestSparseFrame(237.9f, 313.5f, {608, 968}), (ImageSize{240, 320}));
  EXPECT_EQ(SuggestSparseFrame(250.0f, 313.5f, {608, 968}), (ImageSize{480, 640}));
  EXPECT_EQ(SuggestSparseFrame(600.0f, 960.0f, {608, 968}), (ImageSize{608, 968}));
  EXPECT_EQ(SuggestSparseFrame(3000.0f, 4999.5f), (ImageSize{3008, 5008}));  // beyond the usual: rounded up to 16
  // A smaller frame than the one the points were read in: neither that frame nor a larger one.
  EXPECT_EQ(SuggestSparseFrame(19.5f, 29.5f, {48, 64}, {48, 64}), (ImageSize{32, 32}));
  EXPECT_EQ(SuggestSparseFrame(100.0f, 150.0f, {608, 968}, {608, 968}), (ImageSize{120, 160}));
}

// FLSea-like points: 40 rows on the diagonal of a rows x columns frame, the last at (rows, columns).
std::string SpreadPointsCsv(float rows, float columns) {
  std::string csv = "row,column,depth\n";
  for (int i = 1; i <= 40; ++i) csv += StrCat(rows * i / 40.0f, ",", columns * i / 40.0f, ",2\n");
  return csv;
}

TEST(SparseIo, FrameWarningNamesTheFrameThatFitsThePoints) {
  const std::string path = testing::TempDir() + "/points.csv";
  WriteRaw(path, SpreadPointsCsv(239.5f, 319.5f));
  SparseRejections rejections;
  SparseReadReport report;
  // Read against the image's 608x968: all in the top-left corner.
  ReadSparsePoints(path, {608, 968}, {}, &rejections, &report);
  std::string w = SparseFrameWarning(report, rejections, {608, 968});
  EXPECT_NE(w.find("all 40 points lie in the top-left 40% x 33% of the 608x968 frame"), std::string::npos) << w;
  EXPECT_NE(w.find("e.g. --sparse-frame 240x320"), std::string::npos) << w;
  // Read against their own frame: nothing to say.
  ReadSparsePoints(path, kFrame, {}, &rejections, &report);
  EXPECT_EQ(SparseFrameWarning(report, rejections, {608, 968}), "");
  // A frame too small for most of them.
  ReadSparsePoints(path, {60, 80}, {}, &rejections, &report);
  w = SparseFrameWarning(report, rejections, {608, 968});
  EXPECT_NE(w.find("30 of 40 points lie outside the 60x80 frame"), std::string::npos) << w;
  EXPECT_NE(w.find("e.g. --sparse-frame 240x320"), std::string::npos) << w;
  // When none fits, the read fails with the same advice.
  testing::ExpectErrorContaining([&] { ReadSparsePoints(path, {1, 1}); },
                                 {path, "no valid sparse point", "--sparse-frame 240x320"});
  // With the image's size known, a read where no point fits suggests the image's frame when it holds them (it
  // suggested the usual 600x800 for points of a 512x512 image).
  SparseReadOptions with_image;
  with_image.image_size = {512, 512};
  WriteRaw(path, "row,column,depth\n300,400,2\n500,500,2\n450,350,3\n");
  testing::ExpectErrorContaining([&] { ReadSparsePoints(path, kFrame, with_image); },
                                 {path, "no valid sparse point", "--sparse-frame 512x512"});
  // Coordinates measured from the image centre: no frame fits, and the advice says so.
  WriteRaw(path, "row,column,depth\n-100,-150,2\n-50,-20,2\n-10,-140,3\n");
  testing::ExpectErrorContaining([&] { ReadSparsePoints(path, kFrame); },
                                 {path, "smallest row -100, smallest column -150", "never negative",
                                  "add cy to rows and cx to columns"});
  // One stray negative among points of a larger frame: the frame advice, not the origin one.
  WriteRaw(path, "row,column,depth\n-0.3,5,2\n300,400,2\n350,450,2\n400,420,3\n");
  testing::ExpectErrorContaining([&] { ReadSparsePoints(path, kFrame); }, {path, "refer to a larger frame"});
  // A 1.5x smaller frame (points reach 67 % of each side): still a corner.
  WriteRaw(path, SpreadPointsCsv(239.5f, 319.5f));
  ReadSparsePoints(path, {360, 480}, {}, &rejections, &report);
  w = SparseFrameWarning(report, rejections, {360, 480});
  EXPECT_NE(w.find("all 40 points lie in the top-left 67% x 67% of the 360x480 frame"), std::string::npos) << w;
  // A few outside (here 4 of 40, 10 %): dropped, and said.
  WriteRaw(path, SpreadPointsCsv(263.0f, 300.0f));
  ReadSparsePoints(path, kFrame, {}, &rejections, &report);
  w = SparseFrameWarning(report, rejections, {240, 320});
  EXPECT_NE(w.find("4 of 40 points lie outside the 240x320 frame they were read in and are dropped (rows reach 263"),
            std::string::npos) << w;
  EXPECT_EQ(w.find("swapped"), std::string::npos) << w;
  // (column, row) order: rows past the height but within the width, columns within the height.
  WriteRaw(path, SpreadPointsCsv(319.5f, 239.5f));
  ReadSparsePoints(path, kFrame, {}, &rejections, &report);
  w = SparseFrameWarning(report, rejections, {240, 320});
  EXPECT_NE(w.find("10 of 40 points lie outside the 240x320 frame they were read in and are dropped"),
            std::string::npos) << w;
  EXPECT_NE(w.find("row and column swapped? the columns are row, column, depth (y before x)"), std::string::npos)
      << w;
  // Too few points to judge a corner; depth images are in their own frame.
  WriteRaw(path, "row,column,depth\n1,1,2\n5,5,3\n");
  ReadSparsePoints(path, {608, 968}, {}, &rejections, &report);
  EXPECT_EQ(SparseFrameWarning(report, rejections, {608, 968}), "");
  const std::string npy = testing::TempDir() + "/corner.npy";
  std::vector<float> values(100 * 100, 0.0f);
  for (int i = 0; i < 30; ++i) values[i] = 2.0f;  // first row only
  WriteNpy(npy, MakeNpyFloat32({100, 100}, values));
  ReadSparsePoints(npy, {}, {}, &rejections, &report);
  EXPECT_EQ(SparseFrameWarning(report, rejections, {608, 968}), "");
}

TEST(SparseIo, RangeCheckSaysWhatItSawAndTheLikelyUnit) {
  SparsePoints p;
  p.frame = kFrame;
  const auto with_depths = [&](std::vector<float> depths) {
    p.points.clear();
    for (float d : depths) p.points.push_back({1, 1, d});
  };
  SparseReadReport text;
  text.text = true;
  with_depths({1240, 2500, 7810});  // a CSV in millimetres read as metres
  SparseRangeCheck c = CheckSparseDepthRange(p, text, 0.1, 12);
  EXPECT_TRUE(c.NoneInside());
  EXPECT_EQ(c.above, 3);
  EXPECT_EQ(c.message, "all 3 depths are at or above 12 m (median 2500 m): millimetres? give metres or "
                       "--sparse-encoding mm");
  // Centimetres: a millimetre reading would be below 0.1 m; between 100 and 1200 either fits.
  with_depths({21, 25, 78});
  EXPECT_EQ(CheckSparseDepthRange(p, text, 0.1, 12).message,
            "all 3 depths are at or above 12 m (median 25 m): centimetres? give metres (the depths / 100; "
            "--sparse-encoding has no cm)");
  with_depths({124, 245, 781});
  EXPECT_NE(CheckSparseDepthRange(p, text, 0.1, 12).message.find("millimetres or centimetres? give metres, or "
                                                                 "--sparse-encoding mm for millimetres"),
            std::string::npos);
  with_depths({0.002f, 0.003f});
  c = CheckSparseDepthRange(p, text, 0.1, 12);
  EXPECT_TRUE(c.NoneInside());
  EXPECT_NE(c.message.find("all 2 depths are at or below 0.1 m"), std::string::npos) << c.message;
  with_depths({0.05f, 20.0f});
  c = CheckSparseDepthRange(p, text, 0.1, 12);
  EXPECT_TRUE(c.NoneInside());
  EXPECT_NE(c.message.find("none of the 2 depths is inside (0.1, 12) m (1 at or above 12 m, 1 at or below 0.1 m"),
            std::string::npos)
      << c.message;
  with_depths({2, 3000, 4000});  // most out of range: a warning, not a failure
  c = CheckSparseDepthRange(p, text, 0.1, 12);
  EXPECT_FALSE(c.NoneInside());
  EXPECT_NE(c.message.find("2 of 3 depths are at or above 12 m"), std::string::npos) << c.message;
  EXPECT_NE(c.message.find("only the 1 inside (0.1, 12) m are used"), std::string::npos) << c.message;
  with_depths({2, 3, 4000});  // a minority: nothing to say
  EXPECT_EQ(CheckSparseDepthRange(p, text, 0.1, 12).message, "");
  // A 16-bit image read as whole metres holding metres x 256.
  SparseReadReport image;
  image.encoding = DepthEncoding::kMetresU16;
  with_depths({512, 1024});
  c = CheckSparseDepthRange(p, image, 0.1, 12);
  EXPECT_NE(c.message.find("--sparse-encoding mm or kitti"), std::string::npos) << c.message;
  image.encoding = DepthEncoding::kMillimetresU16;
  with_depths({0.002f, 0.004f});
  EXPECT_NE(CheckSparseDepthRange(p, image, 0.1, 12).message.find("try --sparse-encoding kitti or m16"),
            std::string::npos);
}

}  // namespace
}  // namespace spade
