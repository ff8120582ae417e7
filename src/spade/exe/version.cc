#include <ATen/Parallel.h>
#include <torch/version.h>

#include <cstdio>
#include <fstream>
#include <set>
#include <string>

#include "spade/config.h"
#ifdef SPADE_HAVE_OPENCV
#include <opencv2/core/version.hpp>
#endif

#include "spade/exe/run_functions.h"

namespace spade {
namespace {

// The BLAS libraries actually mapped into this process (Debian's alternatives decide which one LibTorch gets;
// without libopenblas0-openmp it falls back to the 10x slower reference BLAS).
std::set<std::string> LoadedBlasLibraries() {
  std::set<std::string> found;
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line)) {
    const size_t slash = line.find('/');
    if (slash == std::string::npos) continue;
    const std::string path = line.substr(slash);
    if (path.find("blas") != std::string::npos || path.find("lapack") != std::string::npos) found.insert(path);
  }
  return found;
}

}  // namespace

int RunVersion(int, char**) {
  std::printf("spade %s\n", SPADE_VERSION_STRING);  // the CMake project version (exe/CMakeLists.txt)
  std::printf("LibTorch %s, %d intra-op threads\n", TORCH_VERSION, at::get_num_threads());
#ifdef SPADE_HAVE_OPENCV
  std::printf("OpenCV %s\n", CV_VERSION);
#else
  std::printf("OpenCV: not in this build\n");
#endif
  const auto blas = LoadedBlasLibraries();
  if (blas.empty()) std::printf("BLAS: none mapped yet\n");
  for (const auto& path : blas) std::printf("BLAS: %s\n", path.c_str());
  return 0;
}

}  // namespace spade
