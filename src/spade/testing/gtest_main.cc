// The main of every test program. Exit status: gtest's (0 all passed, 1 a failure), except that a run where
// nothing failed but a test was skipped because ../shared is missing (SPADE_REQUIRE_SHARED) exits with
// spade::testing::kSkipExitCode (77), which CTest's SKIP_RETURN_CODE reports as "Skipped", not "Passed".
#include <gtest/gtest.h>

#include <cstdio>

#include "spade/testing/testing.h"

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  const int status = RUN_ALL_TESTS();
  if (status == 0 && ::spade::testing::SharedWasMissing()) {
    std::fprintf(stderr,
                 "some tests were skipped: ../shared (fixtures and FLSea frames) not found; exit status %d "
                 "(CTest: Skipped)\n",
                 ::spade::testing::kSkipExitCode);
    return ::spade::testing::kSkipExitCode;
  }
  return status;
}
