// The installed CMake package works for a consumer: install this build into a temporary prefix, configure and
// build examples/minimal against it with find_package(spade), and run the program on its built-in tiny input
// with synthetic (hashinit) Depth Anything V2 weights.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "spade/checkpoint/hashinit.h"
#include "spade/checkpoint/torch_checkpoint.h"
#include "spade/testing/testing.h"
#include "spade/util/atomic_file.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

// Runs a shell command, its output into `log`; returns the exit status.
int RunShell(const std::string& command, const std::string& log) {
  const int rc = std::system((command + " > '" + log + "' 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::string Quote(const std::string& s) { return "'" + s + "'"; }

TEST(Package, ExampleConsumerBuildsAndRunsAgainstTheInstalledPackage) {
  SPADE_REQUIRE_SHARED();  // the synthetic backbone is built from fixtures/dav2_vits_keys.tsv
  const std::string tmp = testing::TempDir(), prefix = tmp + "/prefix", build = tmp + "/build", log = tmp + "/log";
  const std::string cmake = SPADE_CMAKE_COMMAND;
  ASSERT_EQ(RunShell(Quote(cmake) + " --install " + Quote(SPADE_BINARY_DIR) + " --prefix " + Quote(prefix), log), 0)
      << ReadFileToString(log);
  EXPECT_TRUE(FileExists(prefix + "/bin/spade"));
  EXPECT_TRUE(FileExists(prefix + "/include/spade/pipeline/depth_estimator.h"));
  EXPECT_TRUE(FileExists(prefix + "/include/spade/config.h"));
  // Only public headers: not the tests', benchmarks' or command's helpers, not a module's *_internal.h.
  for (const char* internal : {"testing/testing.h", "io/depth_io_internal.h", "stereo/opencv_internal.h",
                               "nn/bench_util.h", "train/test_config.h", "exe/run_functions.h"}) {
    EXPECT_FALSE(FileExists(prefix + "/include/spade/" + internal)) << internal;
  }

  ASSERT_EQ(RunShell(Quote(cmake) + " -S " + Quote(std::string(SPADE_SOURCE_DIR) + "/examples/minimal") + " -B " +
                    Quote(build) + " -G " + Quote(SPADE_CMAKE_GENERATOR) +
                    " -DCMAKE_BUILD_TYPE=Release -DCMAKE_EXPORT_COMPILE_COMMANDS=ON -DCMAKE_PREFIX_PATH=" +
                    Quote(prefix),
                log),
            0)
      << ReadFileToString(log);
  const std::string configure_log = ReadFileToString(log);
  EXPECT_NE(configure_log.find("Build files have been written"), std::string::npos) << configure_log;
  ASSERT_EQ(RunShell(Quote(cmake) + " --build " + Quote(build), log), 0) << ReadFileToString(log);
  // The consumer links spade::pipeline and spade::io (the public API): LibTorch and OpenCV stay PRIVATE, so its
  // compile command carries neither's include path nor their definitions.
  const std::string commands = ReadFileToString(build + "/compile_commands.json");
  EXPECT_EQ(commands.find("torch/csrc/api/include"), std::string::npos) << commands;
  EXPECT_EQ(commands.find("opencv4"), std::string::npos) << commands;
  EXPECT_EQ(commands.find("SPADE_HAVE_OPENCV"), std::string::npos) << commands;  // spade/config.h says it

  const std::string backbone = tmp + "/depth_anything_v2_vits.pth";
  SaveTorchCheckpoint(backbone, MakeHashinitStateDict(ReadKeyTable(testing::FixturePath("dav2_vits_keys.tsv"))));
  ASSERT_EQ(RunShell(Quote(build + "/spade_minimal") + " " + Quote(backbone) + " -", log), 0) << ReadFileToString(log);
  const std::string out = ReadFileToString(log);
  // 25 points on a plane at 2.12..3.08 m, all used by the alignment; every pixel of the 120x160 image gets a depth.
  EXPECT_NE(out.find("19200 valid pixels of 120x160"), std::string::npos) << out;
  EXPECT_NE(out.find("alignment used 25 points"), std::string::npos) << out;
  EXPECT_NE(out.find("GA + filtered scale map"), std::string::npos) << out;
  // No weight files at all: the weight-free mode.
  ASSERT_EQ(RunShell(Quote(build + "/spade_minimal") + " --weight-free", log), 0) << ReadFileToString(log);
  const std::string free_out = ReadFileToString(log);
  EXPECT_NE(free_out.find("19200 valid pixels of 120x160"), std::string::npos) << free_out;
  EXPECT_NE(free_out.find("no weights"), std::string::npos) << free_out;
}

}  // namespace
}  // namespace spade
