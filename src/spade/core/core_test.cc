#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "spade/core/depth_map.h"
#include "spade/core/intrinsics.h"
#include "spade/core/sparse_points.h"

namespace spade {
namespace {

TEST(SparsePoints, ScaledToKeepsRelativePosition) {
  SparsePoints p;
  p.frame = {240, 320};
  p.points = {{160.0f, 120.0f, 2.0f}, {0.0f, 0.0f, 1.0f}};
  const auto s = p.ScaledTo({336, 448});
  EXPECT_EQ(s.frame, (ImageSize{336, 448}));
  EXPECT_FLOAT_EQ(s.points[0].u, 224.0f);
  EXPECT_FLOAT_EQ(s.points[0].v, 168.0f);
  EXPECT_FLOAT_EQ(s.points[0].depth_m, 2.0f);
}

TEST(SparsePoints, CleanCountsEveryRejection) {
  SparsePoints p;
  p.frame = {10, 10};
  p.points = {{1, 1, 2}, {1, 1, 2}, {NAN, 1, 2}, {1, 1, -1}, {1, 1, 0}, {10, 1, 2}, {1, -0.5f, 2}, {2, 2, 3}};
  SparseRejections r;
  const auto c = CleanSparsePoints(p, &r);
  EXPECT_EQ(c.size(), 2u);
  EXPECT_EQ(r.duplicates, 1);
  EXPECT_EQ(r.non_finite, 1);
  EXPECT_EQ(r.non_positive, 2);
  EXPECT_EQ(r.outside_frame, 2);
  EXPECT_NE(r.Summary(p.frame).find("outside the 10x10 frame"), std::string::npos);
}

// A duplicate is the same (u, v, depth) again; the first occurrences are kept, in their order.
TEST(SparsePoints, CleanKeepsTheFirstOfEachDuplicateInOrder) {
  SparsePoints p;
  p.frame = {10, 10};
  p.points = {{5, 5, 2}, {1, 1, 3}, {5, 5, 2}, {5, 5, 4}, {1, 1, 3}, {0, 9, 1}, {5, 5, 2}};
  SparseRejections r;
  const auto c = CleanSparsePoints(p, &r);
  ASSERT_EQ(c.size(), 4u);
  EXPECT_EQ(r.duplicates, 3);
  const std::vector<float> depths{c.points[0].depth_m, c.points[1].depth_m, c.points[2].depth_m, c.points[3].depth_m};
  EXPECT_EQ(depths, (std::vector<float>{2, 3, 4, 1}));  // same pixel, other depth: not a duplicate
  EXPECT_FLOAT_EQ(c.points[3].v, 9.0f);
}

TEST(SparsePoints, FrameFitToTheImage) {
  std::string message;
  EXPECT_EQ(FitFrameToImage({240, 320}, {608, 968}, &message), FrameFit::kFits);  // FLSea: 1.19x
  EXPECT_EQ(message, "");
  EXPECT_EQ(FitFrameToImage({608, 968}, {608, 968}, nullptr), FrameFit::kFits);
  EXPECT_EQ(FitFrameToImage({968, 608}, {608, 968}, &message), FrameFit::kTransposed);
  EXPECT_NE(message.find("968x608 map on the 608x968 image"), std::string::npos) << message;
  EXPECT_EQ(FitFrameToImage({320, 240}, {240, 320}, nullptr), FrameFit::kTransposed);   // 1.78x, still caught
  EXPECT_EQ(FitFrameToImage({100, 100}, {102, 100}, nullptr), FrameFit::kFits);        // square: never transposed
  EXPECT_EQ(FitFrameToImage({240, 480}, {240, 320}, &message), FrameFit::kStretched);  // 1.5x
  EXPECT_NE(message.find("stretched"), std::string::npos) << message;
  EXPECT_EQ(FitFrameToImage({40, 400}, {240, 320}, nullptr), FrameFit::kIncompatible);  // 7.5x
}

TEST(Intrinsics, ScalingKeepsProjectionConsistent) {
  Intrinsics k;
  k.fx = 500;
  k.fy = 400;
  k.cx = 319.5;
  k.cy = 239.5;
  k.size = {480, 640};
  const auto s = k.ScaledTo({240, 320});
  EXPECT_DOUBLE_EQ(s.fx, 250);
  EXPECT_DOUBLE_EQ(s.cx, 159.5);  // image centre stays the centre
  EXPECT_DOUBLE_EQ(s.cy, 119.5);
  Intrinsics bad = k;
  bad.fx = -1;
  EXPECT_THROW(bad.Check(), Error);
}

TEST(DepthMap, FromMetresMarksInvalid) {
  const auto d = DepthMap::FromMetres({1, 4}, {1.0f, 0.0f, NAN, -2.0f});
  EXPECT_EQ(d.NumValid(), 1);
  EXPECT_EQ(d.depth_m[2], 0.0f);
  InverseDepthMap inv({1, 2}, true);
  inv.values = {0.5f, 0.0f};
  const auto m = InverseToDepth(inv);
  EXPECT_FLOAT_EQ(m.depth_m[0], 2.0f);
  EXPECT_FALSE(m.IsValid(0, 1));
}

}  // namespace
}  // namespace spade
