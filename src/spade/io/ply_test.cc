#include "spade/io/ply.h"

#include <gtest/gtest.h>

#include <fstream>

#include "spade/testing/testing.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

Intrinsics Camera(ImageSize size) {
  Intrinsics k;
  k.fx = 100;
  k.fy = 50;
  k.cx = 1.5;
  k.cy = 0.5;
  k.size = size;
  return k;
}

TEST(Ply, BackProjectsValidPixelsWithColour) {
  const std::string path = testing::TempDir() + "/cloud.ply";
  DepthMap depth({2, 4});
  depth.Set(0, 3, 2.0f);
  depth.Set(1, 0, 4.0f);
  ImageU8 colour({2, 4}, 3, 0);
  colour.at(0, 3, 0) = 255;
  colour.at(1, 0, 2) = 9;
  EXPECT_EQ(WritePointCloudPly(path, depth, Camera({2, 4}), &colour), 2);
  const auto points = ReadPly(path);
  ASSERT_EQ(points.size(), 2u);
  EXPECT_FLOAT_EQ(points[0].x, (3 - 1.5f) * 2 / 100);  // x = (c - cx) z / fx
  EXPECT_FLOAT_EQ(points[0].y, (0 - 0.5f) * 2 / 50);
  EXPECT_FLOAT_EQ(points[0].z, 2.0f);
  EXPECT_EQ(points[0].red, 255);
  EXPECT_FLOAT_EQ(points[1].x, (0 - 1.5f) * 4 / 100);
  EXPECT_FLOAT_EQ(points[1].y, (1 - 0.5f) * 4 / 50);
  EXPECT_EQ(points[1].blue, 9);
}

TEST(Ply, RescalesIntrinsicsToTheDepthMap) {
  const std::string path = testing::TempDir() + "/scaled.ply";
  DepthMap depth({2, 4});
  depth.Set(1, 2, 1.0f);
  const Intrinsics full = Camera({4, 8});  // twice the depth map's size
  WritePointCloudPly(path, depth, full);
  const Intrinsics k = full.ScaledTo({2, 4});
  const auto points = ReadPly(path);
  ASSERT_EQ(points.size(), 1u);
  EXPECT_FLOAT_EQ(points[0].x, static_cast<float>((2 - k.cx) / k.fx));
  EXPECT_FLOAT_EQ(points[0].y, static_cast<float>((1 - k.cy) / k.fy));
  EXPECT_EQ(points[0].green, 200);  // no colour: grey
}

TEST(Ply, RejectsBadInputAndFiles) {
  const std::string dir = testing::TempDir();
  DepthMap empty({2, 2});
  EXPECT_THROW(WritePointCloudPly(dir + "/e.ply", empty, Camera({2, 2})), Error);
  DepthMap one({2, 2});
  one.Set(0, 0, 1.0f);
  ImageU8 wrong({3, 3}, 3);
  EXPECT_THROW(WritePointCloudPly(dir + "/w.ply", one, Camera({2, 2}), &wrong), Error);
  WritePointCloudPly(dir + "/ok.ply", one, Camera({2, 2}));
  const std::string bytes = ReadFileToString(dir + "/ok.ply");
  std::ofstream(dir + "/cut.ply", std::ios::binary) << bytes.substr(0, bytes.size() - 4);
  try {
    ReadPly(dir + "/cut.ply");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("truncated data"), std::string::npos) << e.what();
  }
  std::ofstream(dir + "/text.ply") << "hello";
  EXPECT_THROW(ReadPly(dir + "/text.ply"), Error);
}

}  // namespace
}  // namespace spade
