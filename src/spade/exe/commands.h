// The sub-command table of the `spade` program. Each Run function lives in the file of its domain.
#pragma once

#include <vector>

namespace spade {

struct Command {
  const char* name;
  const char* summary;
  int (*run)(int argc, char** argv);  // argv[0] is the sub-command's name
};

std::vector<Command> AllCommands();

}  // namespace spade
