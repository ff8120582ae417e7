#include "spade/testing/testing.h"

#include "spade/util/check.h"

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <vector>

namespace spade::testing {
namespace {

std::vector<std::string>& TempDirs() {
  static std::vector<std::string> dirs;
  return dirs;
}

void RemoveTempDirs() {
  for (const auto& d : TempDirs()) {
    std::error_code ec;
    std::filesystem::remove_all(d, ec);
  }
}

}  // namespace

std::string SharedDir() {
  const char* env = std::getenv("SPADE_SHARED_DIR");
  std::string dir = env != nullptr && *env ? env : SPADE_DEFAULT_SHARED_DIR;
  if (!std::filesystem::is_directory(std::filesystem::path(dir) / "fixtures")) return "";
  return dir;
}

bool SharedRequired() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::strcmp(ci, "true") == 0;
}

namespace {
std::atomic<bool> shared_missing{false};
}  // namespace

void NoteSharedMissing() { shared_missing = true; }
bool SharedWasMissing() { return shared_missing; }

std::string FixturePath(const std::string& name) { return SharedDir() + "/fixtures/" + name; }
std::string FlseaDir() { return SharedDir() + "/data/flsea"; }

std::string TempDir() {
  static std::mutex mutex;
  std::lock_guard<std::mutex> lock(mutex);
  if (TempDirs().empty()) std::atexit(RemoveTempDirs);
  std::string pattern =
      (std::filesystem::temp_directory_path() / "spade_test_XXXXXX").string();
  std::vector<char> buf(pattern.begin(), pattern.end());
  buf.push_back('\0');
  const char* made = ::mkdtemp(buf.data());
  if (made == nullptr) throw std::runtime_error("cannot create a temporary folder");
  TempDirs().push_back(made);
  return made;
}

CommandResult RunCommand(const std::string& command_line) {
  CommandResult r;
  const std::string command = command_line + " 2>&1";
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) return r;
  char buffer[4096];
  size_t n;
  while ((n = std::fread(buffer, 1, sizeof(buffer), pipe)) > 0) r.output.append(buffer, n);
  const int status = ::pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

LimitedCommandResult RunCommandLimited(const std::string& command_line, unsigned long long address_space_bytes) {
  LimitedCommandResult r;
  int fds[2];
  if (::pipe(fds) != 0) return r;
  const auto start = std::chrono::steady_clock::now();
  const std::string command = "exec " + command_line;
  const pid_t pid = ::fork();
  if (pid < 0) return r;
  if (pid == 0) {  // the child: limit, redirect stdout and stderr into the pipe, run
    if (address_space_bytes > 0) {
      const rlimit limit{address_space_bytes, address_space_bytes};
      ::setrlimit(RLIMIT_AS, &limit);
    }
    ::dup2(fds[1], 1);
    ::dup2(fds[1], 2);
    ::close(fds[0]);
    ::close(fds[1]);
    ::execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(fds[1]);
  char buffer[4096];
  ssize_t n;
  while ((n = ::read(fds[0], buffer, sizeof buffer)) > 0) r.result.output.append(buffer, static_cast<size_t>(n));
  ::close(fds[0]);
  int status = 0;
  rusage usage{};
  ::wait4(pid, &status, 0, &usage);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  r.peak_rss_kb = usage.ru_maxrss;
  r.result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

void WriteRaw(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

void ExpectErrorContaining(const std::function<void()>& call, const std::vector<std::string>& needles) {
  try {
    call();
    ADD_FAILURE() << "expected an error mentioning '" << (needles.empty() ? "" : needles.front()) << "', got none";
  } catch (const spade::Error& e) {
    const std::string message = e.what();
    for (const auto& needle : needles) {
      EXPECT_NE(message.find(needle), std::string::npos) << "expected '" << needle << "' in: " << message;
    }
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected spade::Error, got another exception: " << e.what();
  }
}

}  // namespace spade::testing
