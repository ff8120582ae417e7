// Helpers shared by the unit tests.
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

namespace spade::testing {

// The shared folder (fixtures/, data/): $SPADE_SHARED_DIR when set, else ../shared beside the source tree
// (compiled in). Returns "" when it has no fixtures/ folder, so SPADE_SHARED_DIR=/nonexistent simulates a
// machine without ../shared.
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

// A command run under an address-space limit, with its cost.
struct LimitedCommandResult {
  CommandResult result;
  double seconds = 0;         // wall clock
  long long peak_rss_kb = 0;  // the command's peak resident memory (getrusage ru_maxrss), KiB
};
// Runs `exec <command_line>` through /bin/sh with RLIMIT_AS = address_space_bytes (like `ulimit -v`; 0 = no
// limit), so that an allocation sized by a hostile header fails inside the command instead of exhausting the
// machine, and measures wall time and peak RSS.
LimitedCommandResult RunCommandLimited(const std::string& command_line, unsigned long long address_space_bytes);

// Writes bytes to path as they are (tests make broken files on purpose, so not through the atomic writer).
void WriteRaw(const std::string& path, const std::string& bytes);

// Expects call() to throw a spade::Error whose message contains every one of `needles` (for example the file's
// path and the problem), and reports the message otherwise.
void ExpectErrorContaining(const std::function<void()>& call, const std::vector<std::string>& needles);

// Whether a missing ../shared must fail the tests that need it instead of skipping them: true when the
// environment has CI=true (a CI run without fixtures must not look green).
bool SharedRequired();
// Records that a test was skipped because ../shared is missing; the shared gtest main then exits with
// kSkipExitCode (when nothing failed), so CTest reports the test program as skipped, not passed.
void NoteSharedMissing();
bool SharedWasMissing();
constexpr int kSkipExitCode = 77;  // CTest's SKIP_RETURN_CODE (set on every test in the CMake files)

}  // namespace spade::testing

// Skips the current test with a clear message when ../shared (fixtures and data) is absent (SharedDir() is ""),
// and fails it instead under CI=true. Use at the top of a TEST body (it returns from the enclosing function).
#define SPADE_REQUIRE_SHARED()                                                                             \
  do {                                                                                                     \
    if (::spade::testing::SharedDir().empty()) {                                                           \
      if (::spade::testing::SharedRequired())                                                              \
        FAIL() << "../shared (fixtures and FLSea frames) not found and CI=true: set SPADE_SHARED_DIR";     \
      ::spade::testing::NoteSharedMissing();                                                               \
      GTEST_SKIP() << "skipped: ../shared (fixtures and FLSea frames) not found; set SPADE_SHARED_DIR";    \
    }                                                                                                      \
  } while (0)
