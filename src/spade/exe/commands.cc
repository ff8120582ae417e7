#include "spade/exe/commands.h"

#include "spade/exe/run_functions.h"

namespace spade {

std::vector<Command> AllCommands() {
  return {
      {"version", "print the version and the build's LibTorch, OpenCV and BLAS", RunVersion},
  };
}

}  // namespace spade
