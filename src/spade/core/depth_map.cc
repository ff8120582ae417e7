#include "spade/core/depth_map.h"

#include <cmath>

namespace spade {

DepthMap DepthMap::FromMetres(ImageSize size, std::vector<float> metres) {
  SPADE_CHECK(static_cast<long long>(metres.size()) == size.NumPixels(), "depth map of size ", size.ToString(),
              " needs ", size.NumPixels(), " values, got ", metres.size());
  DepthMap map;
  map.size = size;
  map.valid.assign(metres.size(), 0);
  for (size_t i = 0; i < metres.size(); ++i) {
    if (std::isfinite(metres[i]) && metres[i] > 0.0f) {
      map.valid[i] = 1;
    } else {
      metres[i] = 0.0f;
    }
  }
  map.depth_m = std::move(metres);
  return map;
}

long long DepthMap::NumValid() const {
  long long n = 0;
  for (auto v : valid) n += v != 0;
  return n;
}

DepthMap InverseToDepth(const InverseDepthMap& inverse) {
  SPADE_CHECK(inverse.metric, "cannot convert relative inverse depth to metres: align it first");
  DepthMap out(inverse.size);
  for (size_t i = 0; i < inverse.values.size(); ++i) {
    const float z = inverse.values[i];
    if (std::isfinite(z) && z > 0.0f) {
      out.depth_m[i] = 1.0f / z;
      out.valid[i] = 1;
    }
  }
  return out;
}

}  // namespace spade
