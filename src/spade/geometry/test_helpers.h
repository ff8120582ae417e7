// Helpers for the geometry tests only (header-only, not part of the library).
#pragma once

#include <ATen/ATen.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "spade/core/sparse_points.h"
#include "spade/geometry/tensor_convert.h"
#include "spade/io/npy.h"
#include "spade/testing/testing.h"
#include "spade/util/check.h"

namespace spade::testing {

// A fixture .npy as a float32 CPU tensor of its stored shape.
inline at::Tensor LoadFixtureTensor(const std::string& name) { return NpyToTensor(ReadNpy(FixturePath(name))); }

// The FLSea sparse CSV (header "row,column,depth"), every row in file order (duplicates kept), frame 240x320.
inline SparsePoints ReadFlseaCsv(const std::string& path) {
  std::ifstream in(path);
  SPADE_CHECK(in, "cannot open ", path);
  std::string line;
  std::getline(in, line);
  SparsePoints pts;
  pts.frame = {240, 320};
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::stringstream s(line);
    std::string a, b, c;
    std::getline(s, a, ',');
    std::getline(s, b, ',');
    std::getline(s, c, ',');
    pts.points.push_back({std::stof(b), std::stof(a), std::stof(c)});
  }
  return pts;
}

inline std::string FlseaCsv() { return FlseaDir() + "/sparse_csv/16233044541765633_features.csv"; }

}  // namespace spade::testing
