// `spade stereo` over a folder of pairs as a user runs it, on the real Middlebury Motorcycle pair (python3-skimage):
// every left image either gets its CSV or is named with the reason it got none, and the exit code says so.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "spade/config.h"
#include "spade/io/image_io.h"
#include "spade/io/intrinsics_io.h"
#include "spade/io/sparse_io.h"
#include "spade/stereo/middlebury.h"
#include "spade/testing/testing.h"
#include "spade/util/atomic_file.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

namespace fs = std::filesystem;
const std::string kSkimage = std::string(kSkimageDataDir) + "/";
std::string Quote(const std::string& s) { return "'" + s + "'"; }
// skimage's Motorcycle (Middlebury calib.txt / 4), given as a rectified rig on the command line.
std::string RigArgs() {
  const MotorcycleCalibration k;
  return StrCat(" --focal ", k.focal_px, " --baseline ", k.baseline_m, " --cx ", k.cx, " --cy ", k.cy, " --doffs ",
                k.doffs_px);
}

TEST(StereoCommand, AFolderNamesEveryPairWithoutPoints) {
#ifndef SPADE_HAVE_OPENCV_IMGCODECS
  GTEST_SKIP() << "skipped: `spade stereo` and the Motorcycle PNGs need OpenCV with its image codecs";
#endif
  if (!fs::exists(kSkimage + "motorcycle_left.png")) GTEST_SKIP() << "python3-skimage's Motorcycle pair is missing";
  const std::string dir = testing::TempDir();
  fs::create_directories(dir + "/L");
  fs::create_directories(dir + "/R");
  const std::string left = ReadFileToString(kSkimage + "motorcycle_left.png");
  WriteBytesAtomically(dir + "/L/a.png", left);  // the real pair
  WriteBytesAtomically(dir + "/R/a.png", ReadFileToString(kSkimage + "motorcycle_right.png"));
  WriteBytesAtomically(dir + "/L/b.png", left);  // the left camera's image given as both views
  WriteBytesAtomically(dir + "/R/b.png", left);
  WriteBytesAtomically(dir + "/L/c.png", left);  // no right image
  const testing::CommandResult r = testing::RunCommand(
      StrCat(SPADE_EXE_PATH, " stereo --left-dir ", Quote(dir + "/L"), " --right-dir ",
             Quote(dir + "/R"), " --out-dir ", Quote(dir + "/out"), RigArgs()));
  EXPECT_EQ(r.exit_code, 3) << r.output;  // some left images got no CSV
  EXPECT_NE(r.output.find("b.png: the left and right images are identical: no disparity, no depth"),
            std::string::npos) << r.output;
  EXPECT_NE(r.output.find(StrCat("c.png: no right image of that name in ", dir, "/R: skipped")), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("3 pairs: 1 written"), std::string::npos) << r.output;
  const SparsePoints points = ReadSparsePoints(dir + "/out/a.csv", ImageSize{500, 741});
  EXPECT_GT(points.size(), 500u);
  EXPECT_FALSE(fs::exists(dir + "/out/b.csv"));
  EXPECT_FALSE(fs::exists(dir + "/out/c.csv"));

  // The same single pair is an error (exit 2), no file.
  const testing::CommandResult same = testing::RunCommand(
      StrCat(SPADE_EXE_PATH, " stereo --left ", Quote(dir + "/L/b.png"), " --right ",
             Quote(dir + "/R/b.png"), " --out ", Quote(dir + "/b.csv"), " --subpixel", RigArgs()));
  EXPECT_EQ(same.exit_code, 2) << same.output;
  EXPECT_NE(same.output.find("the left and right images are identical"), std::string::npos) << same.output;
  EXPECT_FALSE(fs::exists(dir + "/b.csv"));
}

// A raw calibration (K1 D1 K2 D2 R T) is rectified: the points refer to the rectified left image, which the run
// says and, asked, writes with its camera for spade infer.
TEST(StereoCommand, ARawCalibrationWritesTheFrameOfItsPoints) {
#ifndef SPADE_HAVE_OPENCV_IMGCODECS
  GTEST_SKIP() << "skipped: `spade stereo` and the Motorcycle PNGs need OpenCV with its image codecs";
#endif
  if (!fs::exists(kSkimage + "motorcycle_left.png")) GTEST_SKIP() << "python3-skimage's Motorcycle pair is missing";
  const std::string dir = testing::TempDir();
  const auto matrix = [](const char* name, int rows, int cols, const std::string& data) {
    return StrCat(name, ": !!opencv-matrix\n   rows: ", rows, "\n   cols: ", cols, "\n   dt: d\n   data: [ ", data,
                  " ]\n");
  };
  // Motorcycle's two cameras as calibrated, before rectification: the right principal point is doffs further.
  WriteBytesAtomically(dir + "/raw.yaml",
                       "%YAML:1.0\n---\nimage_width: 741\nimage_height: 500\n" +
                           matrix("K1", 3, 3, "994.978, 0., 311.193, 0., 994.978, 254.877, 0., 0., 1.") +
                           matrix("D1", 1, 5, "0., 0., 0., 0., 0.") +
                           matrix("K2", 3, 3, "994.978, 0., 342.279, 0., 994.978, 254.877, 0., 0., 1.") +
                           matrix("D2", 1, 5, "0., 0., 0., 0., 0.") +
                           matrix("R", 3, 3, "1., 0., 0., 0., 1., 0., 0., 0., 1.") +
                           matrix("T", 3, 1, "-0.193001, 0., 0."));
  const std::string pair = StrCat(" stereo --left ", Quote(kSkimage + "motorcycle_left.png"), " --right ",
                                  Quote(kSkimage + "motorcycle_right.png"), " --calib ", Quote(dir + "/raw.yaml"));
  const testing::CommandResult plain = testing::RunCommand(StrCat(SPADE_EXE_PATH, pair, " --out ",
                                                                  Quote(dir + "/p.csv")));
  ASSERT_EQ(plain.exit_code, 0) << plain.output;
  EXPECT_NE(plain.output.find("note: the points are in the rectified left frame, not " + kSkimage +
                              "motorcycle_left.png's: --rectified-left writes that image"),
            std::string::npos) << plain.output;
  const testing::CommandResult r = testing::RunCommand(
      StrCat(SPADE_EXE_PATH, pair, " --out ", Quote(dir + "/q.csv"), " --rectified-left ", Quote(dir + "/rect.png"),
             " --rectified-intrinsics ", Quote(dir + "/rect.yaml")));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(r.output.find("note: "), std::string::npos) << r.output;
  const ImageU8 rectified = ReadRgbImage(dir + "/rect.png");
  EXPECT_EQ(rectified.size, (ImageSize{500, 741}));
  EXPECT_NE(rectified.data, ReadRgbImage(kSkimage + "motorcycle_left.png").data);  // remapped, not a copy
  const Intrinsics k = ReadIntrinsics(dir + "/rect.yaml");
  EXPECT_EQ(k.size, (ImageSize{500, 741}));
  EXPECT_DOUBLE_EQ(k.fx, k.fy);
  EXPECT_TRUE(k.distortion.empty() || k.distortion == std::vector<double>(k.distortion.size(), 0.0));
  // The CSV's frame is that image's.
  EXPECT_GT(ReadSparsePoints(dir + "/q.csv", rectified.size).size(), 500u);
  // Folder mode has no single left image to write.
  const testing::CommandResult folder = testing::RunCommand(
      StrCat(SPADE_EXE_PATH, " stereo --left-dir ", Quote(dir), " --right-dir ", Quote(dir), " --out-dir ",
             Quote(dir + "/o"), " --calib ", Quote(dir + "/raw.yaml"), " --rectified-left ", Quote(dir + "/x.png")));
  EXPECT_EQ(folder.exit_code, 2) << folder.output;
  EXPECT_NE(folder.output.find("--rectified-left / --rectified-intrinsics are for one pair"), std::string::npos)
      << folder.output;
}

}  // namespace
}  // namespace spade
