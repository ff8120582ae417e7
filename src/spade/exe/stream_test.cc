// `spade stream` as a user runs it: a folder of stereo pairs (the real Middlebury Motorcycle pair of
// python3-skimage, as PNG and as PPM) through the streaming pipeline, weight-free so that it runs on any machine.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "spade/config.h"
#include "spade/io/depth_io.h"
#include "spade/io/image_io.h"
#include "spade/io/pnm.h"
#include "spade/stereo/middlebury.h"
#include "spade/testing/testing.h"
#include "spade/util/atomic_file.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

std::string MotorcycleRig() {
  const MotorcycleCalibration k;
  return " --focal " + std::to_string(k.focal_px) + " --baseline " + std::to_string(k.baseline_m) + " --cx " +
         std::to_string(k.cx) + " --cy " + std::to_string(k.cy) + " --doffs " + std::to_string(k.doffs_px);
}

class StreamCommand : public ::testing::Test {
 protected:
  void SetUp() override {
#ifndef SPADE_HAVE_OPENCV_IMGCODECS
    GTEST_SKIP() << "skipped: this build has no OpenCV image codecs to read the Motorcycle PNGs "
                    "(SPADE_WITH_OPENCV or SPADE_WITH_OPENCV_IMGCODECS off)";
#endif
    const std::string data = std::string(kSkimageDataDir) + "/";
    if (!FileExists(data + "motorcycle_left.png")) {
      GTEST_SKIP() << "skipped: the Middlebury Motorcycle pair of python3-skimage is not installed (" << data << ")";
    }
    dir_ = testing::TempDir();
    CreateDirectories(dir_ + "/left");
    CreateDirectories(dir_ + "/right");
    // Three pairs, matched by file name: two PNG copies and one PPM (the format of builds without OpenCV's
    // image codecs, scripts/gpu_check.sh).
    for (const char* side : {"left", "right"}) {
      const std::string png = ReadFileToString(data + "motorcycle_" + side + ".png");
      for (const char* name : {"a.png", "b.png"}) WriteBytesAtomically(dir_ + "/" + side + "/" + name, png);
      const std::string ppm = dir_ + "/" + side + "/c.ppm";
      WriteBytesAtomically(ppm, EncodePnm(ReadRgbImage(data + "motorcycle_" + side + ".png"), ppm));
    }
  }
  testing::CommandResult Stream(const std::string& args) {
    return testing::RunCommand(std::string(SPADE_EXE_PATH) + " stream --weight-free --left-dir " + dir_ +
                               "/left --right-dir " + dir_ + "/right --out-dir " + dir_ + "/out" + MotorcycleRig() +
                               " " + args);
  }
  std::string dir_;
};

TEST_F(StreamCommand, WritesDepthPerPairAndTimesOnlyThePairsAfterTheWarmUp) {
  const auto r = Stream("--warmup 1 --stereo-threads 2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("3 pairs pushed, 3 done, 0 failed, 0 dropped, 0 unreadable, 0 without a right image; 2 "
                          "timed (after 1 warm-up)"),
            std::string::npos)
      << r.output;
  const nlohmann::json s = nlohmann::json::parse(ReadFileToString(dir_ + "/out/stream_summary.json"));
  EXPECT_EQ(s["completed"], 3);
  EXPECT_EQ(s["timed"], 2);
  EXPECT_EQ(s["warmup"], 1);
  EXPECT_EQ(s["camera_fps"], 0);
  EXPECT_EQ(s["stereo_threads"], 2);
  EXPECT_GT(s["frames_per_s"].get<double>(), 0);
  const auto& lat = s["latency_ms"];
  EXPECT_GT(lat["median"].get<double>(), 0);
  EXPECT_GE(lat["p95"].get<double>(), lat["median"].get<double>());
  EXPECT_GE(lat["p99"].get<double>(), lat["p95"].get<double>());
  EXPECT_GT(s["stereo_ms_median"].get<double>(), 0);
  ASSERT_EQ(s["frames"].size(), 3u);

  // The same pixels as PNG and as PPM give the same metric depth, and it is the scene's: the Motorcycle is
  // about 2-4 m from the rig (ground truth Z = B·f/(d + doffs)).
  const DepthMap png = ReadDepth(dir_ + "/out/a.npy"), ppm = ReadDepth(dir_ + "/out/c.npy");
  ASSERT_EQ(png.size, (ImageSize{500, 741}));
  EXPECT_EQ(png.depth_m, ppm.depth_m);
  EXPECT_EQ(png.valid, ppm.valid);
  std::vector<float> valid;
  for (size_t i = 0; i < png.depth_m.size(); ++i)
    if (png.valid[i] && std::isfinite(png.depth_m[i])) valid.push_back(png.depth_m[i]);
  ASSERT_GT(valid.size(), png.depth_m.size() / 2);
  std::nth_element(valid.begin(), valid.begin() + valid.size() / 2, valid.end());
  EXPECT_GT(valid[valid.size() / 2], 1.5f);
  EXPECT_LT(valid[valid.size() / 2], 5.0f);
}

// A pair that cannot be read is logged and left out; the others still stream, and the exit code says that
// some pairs failed (3, docs/errors.md). Before, the first unreadable pair ended the stream with exit 2.
TEST_F(StreamCommand, SkipsAnUnreadablePairAndExitsThree) {
  WriteBytesAtomically(dir_ + "/left/b.png", "not a PNG");
  const auto r = Stream("--stereo-threads 2");
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("b.png: "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("2 pairs pushed, 2 done, 0 failed, 0 dropped, 1 unreadable"), std::string::npos) << r.output;
  const nlohmann::json s = nlohmann::json::parse(ReadFileToString(dir_ + "/out/stream_summary.json"));
  EXPECT_EQ(s["unreadable"], 1);
  ASSERT_EQ(s["frames"].size(), 2u);
  EXPECT_EQ(s["frames"][0]["name"], "a.png");
  EXPECT_EQ(s["frames"][1]["name"], "c.ppm");  // names follow the pairs that were pushed
  EXPECT_TRUE(FileExists(dir_ + "/out/c.npy"));
}

// A left image without a right one is named and left out (it was left out silently); the exit code says so.
TEST_F(StreamCommand, NamesALeftImageWithoutARightOne) {
  std::filesystem::remove(dir_ + "/right/b.png");
  const auto r = Stream("--stereo-threads 2");
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("spade stream: b.png: no right image of that name in " + dir_ + "/right: left out"),
            std::string::npos) << r.output;
  EXPECT_NE(r.output.find("2 pairs pushed, 2 done, 0 failed, 0 dropped, 0 unreadable, 1 without a right image"),
            std::string::npos) << r.output;
  const nlohmann::json s = nlohmann::json::parse(ReadFileToString(dir_ + "/out/stream_summary.json"));
  EXPECT_EQ(s["without_right_image"], 1);
  EXPECT_FALSE(FileExists(dir_ + "/out/b.npy"));
}

TEST_F(StreamCommand, RefusesTooManyStereoThreadsBeforeStarting) {
  const auto r = Stream("--stereo-threads 100000");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--stereo-threads) must be in 1..256, got 100000"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("terminate"), std::string::npos) << r.output;
}

TEST_F(StreamCommand, RefusesAWarmUpThatLeavesNothingToTime) {
  const auto r = Stream("--warmup 3");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--warmup 3 leaves none of the 3 pairs to time"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("terminate"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace spade
