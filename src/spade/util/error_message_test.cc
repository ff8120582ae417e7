#include "spade/util/error_message.h"

#include <gtest/gtest.h>

#include <new>
#include <stdexcept>

#include "spade/util/check.h"

namespace spade {
namespace {

TEST(ErrorMessage, LibTorchBacktraceIsCut) {
  // The layout of c10::Error::what() in LibTorch 1.13.
  const std::runtime_error torch_error(
      "Expected all tensors to be on the same device\nException raised from check at ../aten/src/x.cpp:12 (most "
      "recent call first):\nframe #0: c10::Error::Error(...) + 0x6b (0x7f in /usr/lib/libc10.so)\nframe #1: ...");
  EXPECT_EQ(OneLineErrorMessage(torch_error), "Expected all tensors to be on the same device");
  EXPECT_NE(FullErrorMessage(torch_error).find("frame #1"), std::string::npos);
}

TEST(ErrorMessage, OutOfMemoryNamesTheWorkAndTheBytes) {
  const std::runtime_error torch_oom(
      "[enforce fail at alloc_cpu.cpp:75] data. DefaultCPUAllocator: not enough memory: you tried to allocate "
      "4800000000 bytes.\nframe #0: c10::ThrowEnforceNotMet(...)");
  EXPECT_TRUE(IsOutOfMemory(torch_oom));
  EXPECT_EQ(OneLineErrorMessage(torch_oom, "spade infer"),
            "not enough memory for spade infer (4800000000 bytes = 4.5 GiB requested)");
  const std::bad_alloc bad_alloc;
  EXPECT_TRUE(IsOutOfMemory(bad_alloc));
  EXPECT_EQ(OneLineErrorMessage(bad_alloc, "spade stereo").rfind("not enough memory for spade stereo (", 0), 0u);
  EXPECT_FALSE(IsOutOfMemory(Error("frame.png: cannot open")));
  // OpenCV 4.6's wording (exit code 4, not 2, in every command).
  const std::runtime_error cv_oom(
      "OpenCV(4.6.0) /build/opencv/modules/core/src/alloc.cpp:73: error: (-4:Insufficient memory) Failed to "
      "allocate 36000000 bytes in function 'OutOfMemoryError'\n");
  EXPECT_TRUE(IsOutOfMemory(cv_oom));
}

TEST(ErrorMessage, OpenCvSourcePathIsDroppedAndLinesFolded) {
  const std::runtime_error cv_error(
      "OpenCV(4.6.0) /build/opencv/modules/imgproc/src/resize.cpp:4052: error: (-215:Assertion failed) "
      "!ssize.empty() in function 'resize'\n");
  EXPECT_EQ(OneLineErrorMessage(cv_error), "OpenCV: (-215:Assertion failed) !ssize.empty() in function 'resize'");
  EXPECT_EQ(OneLineErrorMessage(Error("first line\nsecond line\n\n")), "first line; second line");
  EXPECT_EQ(OneLineErrorMessage(std::runtime_error("")), "unknown error");
  // Gloo's bracketed source locations (distributed training) go too; other brackets stay.
  EXPECT_EQ(OneLineErrorMessage(std::runtime_error(
                "rank 1: within the 20 s timeout: [./gloo/transport/tcp/pair.cc:598] Connection closed by peer")),
            "rank 1: within the 20 s timeout: Connection closed by peer");
  EXPECT_EQ(OneLineErrorMessage(Error("shape [1, 3] vs [2:3] in a.cc")), "shape [1, 3] vs [2:3] in a.cc");
}

}  // namespace
}  // namespace spade
