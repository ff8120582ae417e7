// The `spade` command: a table of sub-commands. Each Run<Name>(argc, argv) parses its options into the
// library's options struct, checks them, and calls library code.
#include <ATen/Parallel.h>

#include <cstdio>
#include <cstdlib>
#include <thread>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include "spade/exe/commands.h"
#include "spade/util/check.h"
#include "spade/util/memory.h"

namespace {

void PrintUsage(const std::vector<spade::Command>& commands) {
  std::printf("SPADE: sparsity-adaptive metric depth for underwater robots.\n\n");
  std::printf("Usage: spade <command> [options]   (spade <command> --help for its options)\n\nCommands:\n");
  for (const auto& c : commands) std::printf("  %-22s %s\n", c.name, c.summary);
  std::printf("\nProcess settings: the program uses every CPU core for LibTorch unless OMP_NUM_THREADS or a\n"
              "command's --threads says otherwise, and keeps freed memory for reuse across frames (faster on CPU;\n"
              "docs/speed.md). The library (DepthEstimatorOptions) does neither unless asked.\n");
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<spade::Command> commands = spade::AllCommands();
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0 ||
      std::strcmp(argv[1], "help") == 0) {
    PrintUsage(commands);
    return argc < 2 ? 1 : 0;
  }
  // LibTorch's default here can be a single intra-op thread; use every core unless the user chose
  // (OMP_NUM_THREADS, or a command's --threads option, which is applied later).
  if (std::getenv("OMP_NUM_THREADS") == nullptr) {
    const unsigned cores = std::thread::hardware_concurrency();
    if (cores > 0) at::set_num_threads(static_cast<int>(cores));
  }
  // Every command reuses freed memory across frames and training steps instead of page-faulting fresh pages
  // each time (util/memory.h).
  spade::RetainFreedMemory();
  const std::string name = argv[1];
  for (const auto& c : commands) {
    if (name != c.name) continue;
    try {
      return c.run(argc - 1, argv + 1);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "spade %s: error: %s\n", c.name, e.what());
      return 2;
    }
  }
  std::fprintf(stderr, "spade: unknown command '%s'\n\n", name.c_str());
  PrintUsage(commands);
  return 1;
}
