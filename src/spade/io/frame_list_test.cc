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
           "# frames\r\n\r\nrgb/a.tiff gt/a_depth.tif sparse/a.csv  # dive 3\r\n  rgb/b.png\t/abs/b.tif #no gt\n"
           " rgb/c.jpg \n");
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
  // A '#' inside a path is part of it; a field starting with '#' begins an end-of-line comment.
  WriteRaw(dir + "/hash.txt", "rgb/take#2.png gt/x.tif # comment with four words\n");
  const auto hashed = ReadFrameList(dir + "/hash.txt");
  ASSERT_EQ(hashed.size(), 1u);
  EXPECT_EQ(hashed[0].rgb, dir + "/rgb/take#2.png");
  EXPECT_EQ(hashed[0].sparse, "");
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

TEST(FrameList, MissingFilesAreCountedOnceNamingTheFolderPathsResolveAgainst) {
  const std::string dir = testing::TempDir();
  WriteRaw(dir + "/a.png", "x");
  WriteRaw(dir + "/a.csv", "x");
  WriteRaw(dir + "/list.txt", "# two frames\na.png - a.csv\nrgb/b.png - b.csv\n");
  auto list = ReadFrameList(dir + "/list.txt");
  ASSERT_EQ(list.size(), 2u);
  EXPECT_EQ(list[0].line, 2);
  EXPECT_EQ(list[1].line, 3);
  MissingListFiles m = FindMissingListFiles(list, dir + "/list.txt", "", ListField::kUnused, ListField::kRequired);
  EXPECT_EQ(m.frames, 1);
  EXPECT_FALSE(m.All());
  EXPECT_EQ(m.message, dir + "/list.txt: 1 of 2 frames name files that do not exist (first: line 3, rgb " + dir +
                           "/rgb/b.png); relative paths are resolved against the list's folder '" + dir +
                           "' (--root changes it)");
  // With --root: every frame misses its files, and the message names the root.
  list = ReadFrameList(dir + "/list.txt", dir + "/elsewhere");
  m = FindMissingListFiles(list, dir + "/list.txt", dir + "/elsewhere", ListField::kUnused, ListField::kRequired);
  EXPECT_TRUE(m.All());
  EXPECT_NE(m.message.find("2 of 2 frames"), std::string::npos) << m.message;
  EXPECT_NE(m.message.find("against --root '" + dir + "/elsewhere'"), std::string::npos) << m.message;
  // A field the command needs but the line leaves out; a folder where a file belongs.
  WriteRaw(dir + "/short.txt", "a.png\n");
  m = FindMissingListFiles(ReadFrameList(dir + "/short.txt"), dir + "/short.txt", "", ListField::kRequired,
                           ListField::kOptional);
  EXPECT_NE(m.message.find("cannot be used (first: line 1 lists no gt file)"), std::string::npos) << m.message;
  EXPECT_EQ(FindMissingListFiles(ReadFrameList(dir + "/short.txt"), dir + "/short.txt", "", ListField::kOptional,
                                 ListField::kOptional)
                .frames,
            0);
  // The placeholder gt "-" of a list for `spade infer` is not looked at there, but is a missing file for eval.
  const auto plain = ReadFrameList(dir + "/list.txt");
  EXPECT_EQ(FindMissingListFiles(plain, dir + "/list.txt", "", ListField::kUnused, ListField::kUnused).frames, 1);
  EXPECT_EQ(FindMissingListFiles(plain, dir + "/list.txt", "", ListField::kOptional, ListField::kUnused).frames, 2);
  WriteRaw(dir + "/folder.txt", ". - a.csv\n");
  m = FindMissingListFiles(ReadFrameList(dir + "/folder.txt"), dir + "/folder.txt", "", ListField::kUnused,
                           ListField::kRequired);
  EXPECT_NE(m.message.find("rgb " + dir + "/. is a folder"), std::string::npos) << m.message;
  EXPECT_EQ(FrameListBase("list.txt"), "");
  EXPECT_EQ(DescribeFrameListBase("list.txt"), "the list's folder '.' (--root changes it)");
}

}  // namespace
}  // namespace spade
