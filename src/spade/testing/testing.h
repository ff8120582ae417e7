// Helpers shared by the unit tests.
#pragma once

#include <gtest/gtest.h>

#include <string>

namespace spade::testing {

// The shared folder (fixtures/, data/): $SPADE_SHARED_DIR, else ../shared beside the source tree.
// Returns "" when it does not exist.
std::string SharedDir();
std::string FixturePath(const std::string& name);  // SharedDir()/fixtures/name
std::string FlseaDir();                            // SharedDir()/data/flsea

// A fresh, empty temporary folder for this test, removed at process exit.
std::string TempDir();

}  // namespace spade::testing

// Skips the current test with a clear message when ../shared (fixtures and data) is absent.
#define SPADE_REQUIRE_SHARED()                                                                          \
  do {                                                                                                  \
    if (::spade::testing::SharedDir().empty())                                                          \
      GTEST_SKIP() << "skipped: ../shared (fixtures and FLSea frames) not found; set SPADE_SHARED_DIR"; \
  } while (0)
