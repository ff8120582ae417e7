#include "spade/geometry/sparse_raster.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include "spade/geometry/test_helpers.h"
#include "spade/io/sparse_io.h"

namespace spade {
namespace {

TEST(SparseRaster, FlseaFrameMatchesAuthorsLoaderExactly) {
  SPADE_REQUIRE_SHARED();
  const SparsePoints pts = testing::ReadFlseaCsv(testing::FlseaCsv());
  ASSERT_EQ(pts.size(), 458u);
  RasterStats stats;
  const at::Tensor raster = RasterizeSparse(pts, {336, 448}, &stats);
  const at::Tensor expected = testing::LoadFixtureTensor("spade_sparse_336x448.npy");
  ASSERT_EQ(raster.sizes(), expected.sizes());
  EXPECT_TRUE(at::equal(raster, expected)) << "max |diff| " << (raster - expected).abs().max().item<float>();
  EXPECT_EQ(at::ne(raster, 0).sum().item<int64_t>(), 398);
  EXPECT_EQ(stats.written - stats.overwritten, 398);
  EXPECT_EQ(stats.written + stats.dropped_outside + stats.dropped_invalid, 458);
  // Through the project's reader: it drops exact duplicate rows; a duplicate only rewrites the same depth at the
  // same pixel, so the raster is unchanged.
  SparseRejections rejections;
  const SparsePoints read = ReadSparsePoints(testing::FlseaCsv(), {240, 320}, {}, &rejections);
  RasterStats read_stats;
  const at::Tensor from_reader = RasterizeSparse(read, {336, 448}, &read_stats);
  EXPECT_TRUE(at::equal(from_reader, expected));
  EXPECT_EQ(read.size() + rejections.duplicates, 458u);
  EXPECT_EQ(read_stats.written - read_stats.overwritten, 398);
}

TEST(SparseRaster, TruncatesOverwritesAndDrops) {
  SparsePoints pts;
  pts.frame = {4, 4};
  pts.points = {{1.9f, 0.99f, 2.0f},   // (v 0.99 → row 1, u 1.9 → col 3) after x2 scaling
                {1.6f, 0.51f, 3.0f},   // same pixel: overwrites
                {0.2f, 0.0f, 4.0f},    // u·2 = 0.4 → column 0
                {-0.2f, 0.0f, 6.0f},   // u < 0: outside the frame, dropped (int() alone would put it in column 0)
                {4.0f, 1.0f, 5.0f},    // u·2 = 8 → column 8 outside the 8-wide target
                {1.0f, 1.0f, 0.0f},    // depth 0: dropped (0 marks empty)
                {NAN, 1.0f, 1.0f}};
  RasterStats s;
  const at::Tensor r = RasterizeSparse(pts, {8, 8}, &s);
  EXPECT_EQ(r.sizes(), (std::vector<int64_t>{1, 1, 8, 8}));
  EXPECT_FLOAT_EQ(r[0][0][1][3].item<float>(), 3.0f);
  EXPECT_FLOAT_EQ(r[0][0][0][0].item<float>(), 4.0f);
  EXPECT_EQ(at::ne(r, 0).sum().item<int64_t>(), 2);
  EXPECT_EQ(s.written, 3);
  EXPECT_EQ(s.overwritten, 1);
  EXPECT_EQ(s.dropped_outside, 2);
  EXPECT_EQ(s.dropped_invalid, 2);
}

TEST(SparseRaster, RoundTripThroughPoints) {
  at::Tensor r = at::zeros({1, 1, 5, 7});
  r[0][0][1][2] = 1.5f;
  r[0][0][4][6] = 7.0f;
  const SparsePoints pts = SparseFromRaster(r);
  ASSERT_EQ(pts.size(), 2u);
  EXPECT_FLOAT_EQ(pts.points[0].u, 2.5f);
  EXPECT_FLOAT_EQ(pts.points[0].v, 1.5f);
  EXPECT_TRUE(at::equal(RasterizeSparse(pts, {5, 7}, nullptr), r));
  std::vector<RasterStats> stats;
  const at::Tensor batch = RasterizeSparseBatch({pts, pts}, {5, 7}, &stats);
  EXPECT_EQ(batch.size(0), 2);
  EXPECT_EQ(stats.size(), 2u);
  EXPECT_THROW(RasterizeSparse(pts, {0, 7}, nullptr), Error);
}

}  // namespace
}  // namespace spade
