// `spade eval` as a user runs it, on a synthetic frame written here (no ../shared needed).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "spade/io/depth_io.h"
#include "spade/io/image_io.h"
#include "spade/testing/testing.h"
#include "spade/util/atomic_file.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

testing::CommandResult RunSpade(const std::string& args) {
  return testing::RunCommand(std::string(SPADE_EXE_PATH) + " " + args);
}

// `--method files` scores a prediction file with the protocol of SPEC §7: +inf → the range cap r, NaN, −inf
// and negative values → 0.01 m (a +inf used to be read as a missing value and scored as 0.01 m).
TEST(EvalCommand, FilesMethodScoresInfinityAsTheRangeCap) {
  const std::string dir = testing::TempDir();
  const ImageSize size{4, 4};
  WriteRgbImage(dir + "/f.png", ImageU8(size, 3, 100));
  WriteFloatMapNpy(dir + "/gt.npy", size, std::vector<float>(16, 2.0f));
  WriteBytesAtomically(dir + "/s.csv", "row,column,depth\n1.5,1.5,2.0\n2.5,2.5,2.0\n");
  WriteBytesAtomically(dir + "/list.txt", "f.png gt.npy s.csv\n");
  CreateDirectories(dir + "/pred");
  std::vector<float> pred(16, 2.0f);  // exact everywhere except the first row
  pred[0] = std::numeric_limits<float>::infinity();
  pred[1] = std::numeric_limits<float>::quiet_NaN();
  pred[2] = -std::numeric_limits<float>::infinity();
  pred[3] = -1.0f;
  WriteFloatMapNpy(dir + "/pred/f.npy", size, pred);
  const testing::CommandResult r =
      RunSpade("eval --list " + dir + "/list.txt --method files --pred " + dir + "/pred --sparse-frame 4x4 " +
               "--ranges 10,5 --out " + dir + "/out");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json j = nlohmann::json::parse(ReadFileToString(dir + "/out/metrics.json"));
  const nlohmann::json& ranges = j.at("runs").at(0).at("ranges");
  // g = 2 on 16 pixels; errors: +inf → |r − 2|, the other three → |0.01 − 2| = 1.99, the rest 0.
  EXPECT_NEAR(ranges.at("10").at("mae").get<double>(), (8.0 + 3 * 1.99) / 16, 1e-6) << ranges.dump();
  EXPECT_NEAR(ranges.at("5").at("mae").get<double>(), (3.0 + 3 * 1.99) / 16, 1e-6) << ranges.dump();
  EXPECT_EQ(ranges.at("10").at("pixels").get<long long>(), 16);
}

// The synthetic 4x4 frame of the tests below: list.txt (f.png, gt.npy of 2 m, s.csv) in `dir`.
void WriteTinyFrame(const std::string& dir) {
  const ImageSize size{4, 4};
  WriteRgbImage(dir + "/f.png", ImageU8(size, 3, 100));
  WriteFloatMapNpy(dir + "/gt.npy", size, std::vector<float>(16, 2.0f));
  WriteBytesAtomically(dir + "/s.csv", "row,column,depth\n1.5,1.5,2.0\n2.5,2.5,2.0\n");
  WriteBytesAtomically(dir + "/list.txt", "f.png gt.npy s.csv\n");
}

// `spade infer --list --out-dir` writes <id>_depth.npy: `--method files --pred` on that folder reads it. With
// predictions in millimetres the run still scores them but warns once, naming the fix.
TEST(EvalCommand, FilesMethodReadsInferOutputsAndWarnsAboutMillimetres) {
  const std::string dir = testing::TempDir();
  WriteTinyFrame(dir);
  CreateDirectories(dir + "/infer_out");
  WriteFloatMapNpy(dir + "/infer_out/f_depth.npy", ImageSize{4, 4}, std::vector<float>(16, 2.0f));
  const std::string eval = "eval --list " + dir + "/list.txt --method files --sparse-frame 4x4 --out " + dir + "/out";
  testing::CommandResult r = RunSpade(eval + " --pred " + dir + "/infer_out");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(r.output.find("millimetres"), std::string::npos) << r.output;
  nlohmann::json j = nlohmann::json::parse(ReadFileToString(dir + "/out/metrics.json"));
  EXPECT_EQ(j.at("runs").at(0).at("frames_used"), 1) << j.dump();
  EXPECT_NEAR(j.at("runs").at(0).at("ranges").at("10").at("mae").get<double>(), 0.0, 1e-6);

  CreateDirectories(dir + "/mm");
  WriteFloatMapNpy(dir + "/mm/f.npy", ImageSize{4, 4}, std::vector<float>(16, 2006.0f));
  r = RunSpade(eval + " --pred " + dir + "/mm");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("predictions look like millimetres (median prediction / ground truth = 1003 over 1 "
                          "frame): use --pred-unit mm (16-bit files) or --pred-scale 0.001"),
            std::string::npos)
      << r.output;
  r = RunSpade(eval + " --pred " + dir + "/mm --pred-scale 0.001");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(r.output.find("millimetres"), std::string::npos) << r.output;

  r = RunSpade(eval + " --pred " + dir + "/nothing_here_yet --help");
  EXPECT_NE(r.output.find("<id>_depth.<ext>"), std::string::npos) << r.output;
}

// Mistakes in the options are refused before any frame is read or the progress bar starts.
TEST(EvalCommand, BadMethodOrLaserWithoutIntrinsicsFailsBeforeAnyFrame) {
  const std::string dir = testing::TempDir();
  WriteTinyFrame(dir);
  const std::string eval = "eval --list " + dir + "/list.txt --sparse-frame 4x4 --out " + dir + "/out";
  testing::CommandResult r = RunSpade(eval + " --method foo");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("unknown method 'foo'; available: "), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("0/1"), std::string::npos) << r.output;  // no progress bar drawn
  r = RunSpade(eval + " --method nn --pattern laser");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("laser pattern"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--intrinsics"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("0/1"), std::string::npos) << r.output;
  EXPECT_FALSE(FileExists(dir + "/out/metrics.json"));
  // An --out that is a file, and a working size no machine can hold, are refused before the frames too.
  WriteBytesAtomically(dir + "/taken", "x");
  r = RunSpade("eval --list " + dir + "/list.txt --sparse-frame 4x4 --method nn --out " + dir + "/taken");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find(dir + "/taken: --out names an existing file"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("0/1"), std::string::npos) << r.output;
  r = RunSpade(eval + " --method nn --size 100000x100000");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("100000x100000 has more than 4194304 pixels"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("0/1"), std::string::npos) << r.output;
}

// Every frame skipped (ground truth in millimetres: none inside the range) gives tables of nothing: exit 3 with
// the reason, not 0.
TEST(EvalCommand, NoFrameEvaluatedIsNotASuccess) {
  const std::string dir = testing::TempDir();
  WriteTinyFrame(dir);
  WriteFloatMapNpy(dir + "/gt.npy", ImageSize{4, 4}, std::vector<float>(16, 2000.0f));  // millimetres
  const testing::CommandResult r =
      RunSpade("eval --list " + dir + "/list.txt --sparse-frame 4x4 --method nn --out " + dir + "/out");
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("spade eval: no frame was evaluated (first: f: no ground truth"), std::string::npos)
      << r.output;
}

}  // namespace
}  // namespace spade
