// Dense depth containers with explicit units and validity.
#pragma once

#include <cstdint>
#include <vector>

#include "spade/core/image.h"

namespace spade {

// Metric depth in metres. A pixel is valid when valid[i] != 0; invalid pixels hold 0 in depth_m, except that a
// prediction may hold +inf there ("beyond range", e.g. read with DepthReadOptions::keep_positive_infinity):
// the evaluation metrics score such a pixel as the range cap and any other invalid pixel as NaN (→ 0.01 m).
struct DepthMap {
  ImageSize size;
  std::vector<float> depth_m;
  std::vector<std::uint8_t> valid;

  DepthMap() = default;
  explicit DepthMap(ImageSize s) : size(s), depth_m(s.NumPixels(), 0.0f), valid(s.NumPixels(), 0) {}

  // Builds a map from raw values in metres: a value is valid when finite and > 0 (0 = no measurement).
  static DepthMap FromMetres(ImageSize size, std::vector<float> metres);

  float at(int row, int col) const { return depth_m[static_cast<size_t>(row) * size.width + col]; }
  bool IsValid(int row, int col) const { return valid[static_cast<size_t>(row) * size.width + col] != 0; }
  void Set(int row, int col, float metres) {
    const size_t i = static_cast<size_t>(row) * size.width + col;
    depth_m[i] = metres;
    valid[i] = 1;
  }
  long long NumValid() const;
};

// Inverse depth. `metric` true: values in 1/m (the output of alignment); false: relative inverse depth
// (Depth Anything's disparity-like output: larger is nearer, unknown scale and shift, no unit).
struct InverseDepthMap {
  ImageSize size;
  std::vector<float> values;
  bool metric = false;

  InverseDepthMap() = default;
  InverseDepthMap(ImageSize s, bool is_metric) : size(s), values(s.NumPixels(), 0.0f), metric(is_metric) {}
  float at(int row, int col) const { return values[static_cast<size_t>(row) * size.width + col]; }
};

// depth = 1 / inverse for inverse > 0, invalid otherwise. Requires a metric inverse depth map.
DepthMap InverseToDepth(const InverseDepthMap& inverse);

}  // namespace spade
