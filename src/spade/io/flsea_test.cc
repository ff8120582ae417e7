// All 15 FLSea sample frames load through the io readers (needs ../shared).
#include <gtest/gtest.h>

#include "spade/io/depth_io.h"
#include "spade/io/frame_list.h"
#include "spade/io/image_io.h"
#include "spade/io/sparse_io.h"
#include "spade/testing/testing.h"

namespace spade {
namespace {

TEST(Flsea, AllFramesLoad) {
  SPADE_REQUIRE_SHARED();
  const auto list = ReadFrameList(testing::FlseaDir() + "/list.txt");
  ASSERT_EQ(list.size(), 15u);
  long long total_rows = 0, total_kept = 0, total_duplicates = 0;
  for (const auto& frame : list) {
    SCOPED_TRACE(frame.id);
    const ImageU8 rgb = ReadRgbImage(frame.rgb);
    EXPECT_EQ(rgb.size, (ImageSize{608, 968}));
    EXPECT_EQ(rgb.channels, 3);

    DepthReadReport depth_report;
    const DepthMap gt = ReadDepth(frame.gt, {}, &depth_report);
    EXPECT_EQ(gt.size, (ImageSize{608, 968}));
    EXPECT_EQ(depth_report.format, "float32 TIFF");
    EXPECT_GT(depth_report.zero, 0);  // README: 8-50 % of a frame has no ground truth
    EXPECT_LT(depth_report.zero, depth_report.pixels * 6 / 10);
    EXPECT_EQ(depth_report.non_finite + depth_report.negative, 0);

    SparseRejections rejections;
    SparseReadReport sparse_report;
    const SparsePoints points = ReadSparsePoints(frame.sparse, {240, 320}, {}, &rejections, &sparse_report);
    EXPECT_EQ(points.frame, (ImageSize{240, 320}));
    EXPECT_GE(sparse_report.rows, 191);  // README: 191-505 rows per frame
    EXPECT_LE(sparse_report.rows, 505);
    EXPECT_EQ(sparse_report.unparsable, 0);
    EXPECT_EQ(sparse_report.rows, sparse_report.kept + rejections.Total());
    EXPECT_EQ(rejections.Total(), rejections.duplicates);  // FLSea rows are clean apart from duplicates
    total_rows += sparse_report.rows;
    total_kept += sparse_report.kept;
    total_duplicates += rejections.duplicates;
    ::testing::Test::RecordProperty("rows_" + frame.id, static_cast<int>(sparse_report.rows));
  }
  // README: about 10 % exact duplicate rows.
  EXPECT_GT(total_duplicates, total_rows / 20);
  EXPECT_LT(total_duplicates, total_rows / 5);
  std::printf("FLSea sparse: %lld rows, %lld kept, %lld duplicates\n", total_rows, total_kept, total_duplicates);
}

TEST(Flsea, ReferenceFrameHas458Rows) {
  SPADE_REQUIRE_SHARED();
  SparseReadReport report;
  ReadSparsePoints(testing::FlseaDir() + "/sparse_csv/16233044541765633_features.csv", {240, 320}, {}, nullptr,
                   &report);
  EXPECT_EQ(report.rows, 458);  // fixtures README
}

}  // namespace
}  // namespace spade
