#include <cstdio>

#include "spade/exe/run_functions.h"

namespace spade {

int RunVersion(int, char**) {
  std::printf("spade 0.1.0\n");
  return 0;
}

}  // namespace spade
