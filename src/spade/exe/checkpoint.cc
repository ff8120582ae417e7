// `spade inspect-checkpoint`: what a checkpoint file holds.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <iostream>

#include "spade/checkpoint/inspect.h"
#include "spade/exe/run_functions.h"
#include "spade/util/check.h"

namespace spade {

int RunInspectCheckpoint(int argc, char** argv) {
  CLI::App app{"List the tensors of a checkpoint (torch.save .pth/.pt zip, or .safetensors): keys, dtypes, "
               "shapes, parameter counts (values; aliases counted once), format, structure (wrapped under "
               "'model'? 'module.' stripped? Hugging Face names mapped?) and the recognised model "
               "(Depth Anything V2 Small, SPADE full, SPADE refinement only).",
               "inspect-checkpoint"};
  std::string path;
  bool json = false;
  app.add_option("file", path, "checkpoint file (.pth / .pt / .safetensors)")->required()->check(CLI::ExistingFile);
  app.add_flag("--json", json, "print a JSON document instead of text (default: text)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    const CheckpointSummary summary = InspectCheckpoint(path);
    std::cout << (json ? FormatSummaryJson(summary) : FormatSummaryText(summary));
  } catch (const Error& e) {
    std::fprintf(stderr, "inspect-checkpoint: %s\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace spade
