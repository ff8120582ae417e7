// Helpers shared by the unit tests.
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

namespace spade::testing {

// The shared folder (fixtures/, data/): $SPADE_SHARED_DIR, else ../shared beside the source tree.
// Returns "" when it does not exist.
std::string SharedDir();
std::string FixturePath(const std::string& name);  // SharedDir()/fixtures/name
std::string FlseaDir();                            // SharedDir()/data/flsea

// A fresh, empty temporary folder for this test, removed at process exit.
std::string TempDir();

struct CommandResult {
  int exit_code = -1;  // the command's exit status; 128 + N when a signal N ended it (as sh reports it)
  std::string output;  // stdout and stderr together
};
// Runs a shell command line and collects its output (for tests of the `spade` program).
CommandResult RunCommand(const std::string& command_line);

// Writes bytes to path as they are (tests make broken files on purpose, so not through the atomic writer).
void WriteRaw(const std::string& path, const std::string& bytes);

// Expects call() to throw a spade::Error whose message contains every one of `needles` (for example the file's
// path and the problem), and reports the message otherwise.
void ExpectErrorContaining(const std::function<void()>& call, const std::vector<std::string>& needles);

}  // namespace spade::testing

// Skips the current test with a clear message when ../shared (fixtures and data) is absent.
#define SPADE_REQUIRE_SHARED()                                                                          \
  do {                                                                                                  \
    if (::spade::testing::SharedDir().empty())                                                          \
      GTEST_SKIP() << "skipped: ../shared (fixtures and FLSea frames) not found; set SPADE_SHARED_DIR"; \
  } while (0)
