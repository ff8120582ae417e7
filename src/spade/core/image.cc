#include "spade/core/image.h"

namespace spade {

ImageF ToFloatImage(const ImageU8& image) {
  ImageF out(image.size, image.channels);
  for (size_t i = 0; i < image.data.size(); ++i) out.data[i] = static_cast<float>(image.data[i]) / 255.0f;
  return out;
}

}  // namespace spade
