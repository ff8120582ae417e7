#include "spade/core/image.h"

#include <algorithm>
#include <cmath>

namespace spade {

ImageF ToFloatImage(const ImageU8& image) {
  ImageF out(image.size, image.channels);
  for (size_t i = 0; i < image.data.size(); ++i) out.data[i] = static_cast<float>(image.data[i]) / 255.0f;
  return out;
}

ImageU8 ToU8Image(const ImageF& image) {
  ImageU8 out(image.size, image.channels);
  for (size_t i = 0; i < image.data.size(); ++i) {
    const float v = std::isfinite(image.data[i]) ? image.data[i] : 0.0f;
    out.data[i] = static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f));
  }
  return out;
}

}  // namespace spade
