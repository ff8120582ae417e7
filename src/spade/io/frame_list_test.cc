#include "spade/io/frame_list.h"

#include <gtest/gtest.h>

#include <fstream>

#include "spade/testing/testing.h"
#include "spade/util/check.h"

namespace spade {
namespace {

using testing::WriteRaw;

void ExpectError(const std::string& path, const std::string& problem) {
  testing::ExpectErrorContaining([&] { ReadFrameList(path); }, {path, problem});
}

TEST(FrameList, ResolvesAgainstListFolderOrRoot) {
  const std::string dir = testing::TempDir();
  WriteRaw(dir + "/list.txt",
           "# frames\r\n\r\nrgb/a.tiff gt/a_depth.tif sparse/a.csv\r\n  rgb/b.png\t/abs/b.tif\n rgb/c.jpg \n");
  const auto list = ReadFrameList(dir + "/list.txt");
  ASSERT_EQ(list.size(), 3u);
  EXPECT_EQ(list[0].id, "a");
  EXPECT_EQ(list[0].rgb, dir + "/rgb/a.tiff");
  EXPECT_EQ(list[0].gt, dir + "/gt/a_depth.tif");
  EXPECT_EQ(list[0].sparse, dir + "/sparse/a.csv");
  EXPECT_EQ(list[1].id, "b");
  EXPECT_EQ(list[1].gt, "/abs/b.tif");
  EXPECT_EQ(list[1].sparse, "");
  EXPECT_EQ(list[2].gt, "");
  const auto rooted = ReadFrameList(dir + "/list.txt", "/data/flsea");
  EXPECT_EQ(rooted[0].rgb, "/data/flsea/rgb/a.tiff");
}

TEST(FrameList, RejectsBadListsNamingFileAndLine) {
  const std::string dir = testing::TempDir();
  ExpectError(dir + "/missing.txt", "cannot open");
  WriteRaw(dir + "/empty.txt", "");
  ExpectError(dir + "/empty.txt", "no frames");
  WriteRaw(dir + "/comments.txt", "# only\n\n");
  ExpectError(dir + "/comments.txt", "no frames");
  WriteRaw(dir + "/four.txt", "a b c\n\na b c d\n");
  ExpectError(dir + "/four.txt", "line 3: expected 'rgb [gt [sparse]]', got 4 fields");
  WriteRaw(dir + "/binary.txt", std::string("\x89PNG\r\n\x1a\n\0\0", 10));
  ExpectError(dir + "/binary.txt", "binary data");
}

TEST(FrameList, ReadsFlseaList) {
  SPADE_REQUIRE_SHARED();
  const auto list = ReadFrameList(testing::FlseaDir() + "/list.txt");
  ASSERT_EQ(list.size(), 15u);
  EXPECT_EQ(list[0].id, "16233044541765633");
  EXPECT_EQ(list[0].rgb, testing::FlseaDir() + "/rgb/16233044541765633.tiff");
  EXPECT_EQ(list[0].sparse, testing::FlseaDir() + "/sparse_csv/16233044541765633_features.csv");
}

}  // namespace
}  // namespace spade
