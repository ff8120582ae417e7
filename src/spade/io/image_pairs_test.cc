#include "spade/io/image_pairs.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "spade/testing/testing.h"
#include "spade/util/check.h"

namespace spade {
namespace {

using testing::WriteRaw;

// Two folders under a fresh temp folder; files are empty (listing never decodes them).
struct Folders {
  std::string left, right;
};
Folders MakeFolders() {
  const std::string dir = testing::TempDir();
  Folders f{dir + "/left", dir + "/right"};
  std::filesystem::create_directories(f.left);
  std::filesystem::create_directories(f.right);
  return f;
}

TEST(ImagePairs, PairsByNameInSortedOrder) {
  const Folders f = MakeFolders();
  for (const char* n : {"c.png", "a.JPG", "b.tiff", "B.bmp", "d.ppm"}) {
    WriteRaw(f.left + "/" + n, "");
    WriteRaw(f.right + "/" + n, "");
  }
  const auto pairs = ListStereoPairs(f.left, f.right);
  ASSERT_EQ(pairs.size(), 5u);
  EXPECT_EQ(pairs[0].name, "B.bmp");  // byte order: upper case first
  EXPECT_EQ(pairs[1].name, "a.JPG");
  EXPECT_EQ(pairs[2].name, "b.tiff");
  EXPECT_EQ(pairs[3].name, "c.png");
  EXPECT_EQ(pairs[4].name, "d.ppm");  // PGM / PPM: what builds without OpenCV's image codecs read
  EXPECT_EQ(pairs[3].left_path, f.left + "/c.png");
  EXPECT_EQ(pairs[3].right_path, f.right + "/c.png");
}

TEST(ImagePairs, IgnoresNonImageFilesAndFolders) {
  const Folders f = MakeFolders();
  WriteRaw(f.left + "/a.png", "");
  WriteRaw(f.right + "/a.png", "");
  for (const char* n : {"notes.txt", "points.csv", "README", "a.png.bak"}) {
    WriteRaw(f.left + "/" + n, "");
    WriteRaw(f.right + "/" + n, "");
  }
  std::filesystem::create_directories(f.left + "/sub.png");  // a folder with an image-like name
  const auto pairs = ListStereoPairs(f.left, f.right);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].name, "a.png");
  EXPECT_TRUE(IsImageFileName("x/y.JPEG"));
  EXPECT_FALSE(IsImageFileName("x.png/y"));
  EXPECT_FALSE(IsImageFileName("y.exr"));
}

TEST(ImagePairs, MissingPartnerThrowsOrIsCollected) {
  const Folders f = MakeFolders();
  for (const char* n : {"a.png", "b.png", "c.png"}) WriteRaw(f.left + "/" + n, "");
  WriteRaw(f.right + "/b.png", "");
  testing::ExpectErrorContaining([&] { ListStereoPairs(f.left, f.right); },
                                 {f.left + "/a.png", f.right + "/a.png", "no right image"});
  std::vector<std::string> unpaired;
  const auto pairs = ListStereoPairs(f.left, f.right, &unpaired);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].name, "b.png");
  EXPECT_EQ(unpaired, (std::vector<std::string>{"a.png", "c.png"}));
}

TEST(ImagePairs, NoPairAtAllThrowsNamingBothFolders) {
  const Folders f = MakeFolders();
  WriteRaw(f.left + "/a.png", "");
  WriteRaw(f.right + "/b.png", "");
  std::vector<std::string> unpaired;
  testing::ExpectErrorContaining([&] { ListStereoPairs(f.left, f.right, &unpaired); },
                                 {f.left, f.right, "no image with a same-named pair"});
}

TEST(ImagePairs, EmptyOrMissingFolderThrowsNamingIt) {
  const Folders f = MakeFolders();
  WriteRaw(f.left + "/notes.txt", "");
  testing::ExpectErrorContaining([&] { ListStereoPairs(f.left, f.right); }, {f.left, "no images"});
  testing::ExpectErrorContaining([&] { ListStereoPairs(f.left + "/nope", f.right); },
                                 {f.left + "/nope", "not a folder"});
  testing::ExpectErrorContaining([&] { ListStereoPairs(f.left, f.right + "/nope"); },
                                 {f.right + "/nope", "not a folder"});
  testing::ExpectErrorContaining([&] { ListStereoPairs(f.left + "/notes.txt", f.right); },
                                 {f.left + "/notes.txt", "not a folder"});
}

}  // namespace
}  // namespace spade
