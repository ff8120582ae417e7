// `spade inspect-checkpoint`: what a checkpoint file holds.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <iostream>

#include "spade/checkpoint/inspect.h"
#include "spade/exe/cli.h"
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
  SPADE_PARSE_COMMAND_LINE(app, argc, argv);
  // Errors go to the command boundary (spade.cc): one line, exit 2.
  const CheckpointSummary summary = InspectCheckpoint(path);
  std::cout << (json ? FormatSummaryJson(summary) : FormatSummaryText(summary));
  return 0;
}

}  // namespace spade
