#include "spade/eval/resize.h"

#include <cmath>
#include <cstdint>
#include <vector>

#include "spade/util/check.h"

namespace spade {
namespace {

struct AxisTaps {
  std::vector<int> i0, i1;
  std::vector<float> w0, w1;
};

AxisTaps ComputeTaps(int in, int out) {
  AxisTaps t;
  t.i0.resize(out);
  t.i1.resize(out);
  t.w0.resize(out);
  t.w1.resize(out);
  // The scale is a float32 quotient, the source position a double product: the reference kernel's types.
  const float scale = out > 1 ? static_cast<float>(in - 1) / static_cast<float>(out - 1) : 0.0f;
  for (int o = 0; o < out; ++o) {
    if (in == out) {
      t.i0[o] = t.i1[o] = o;
      t.w0[o] = 1.0f;
      t.w1[o] = 0.0f;
      continue;
    }
    const double x = static_cast<double>(scale) * o;
    const int i0 = static_cast<int>(x);
    t.i0[o] = i0;
    t.i1[o] = i0 + (i0 < in - 1 ? 1 : 0);
    t.w1[o] = static_cast<float>(x - i0);
    t.w0[o] = 1.0f - t.w1[o];
  }
  return t;
}

inline float Lerp(float t0, float w0, float t1, float w1) { return std::fma(t0, w0, t1 * w1); }

}  // namespace

ImageF ResizeBilinearAlignCorners(const ImageF& image, ImageSize target) {
  SPADE_CHECK(!image.size.Empty() && image.channels > 0, "cannot resize an empty image");
  SPADE_CHECK(!target.Empty(), "cannot resize to an empty size ", target.ToString());
  SPADE_CHECK(static_cast<long long>(image.data.size()) == image.size.NumPixels() * image.channels,
              "image of size ", image.size.ToString(), "x", image.channels, " holds ", image.data.size(),
              " values");
  if (image.size == target) return image;
  const AxisTaps rows = ComputeTaps(image.size.height, target.height);
  const AxisTaps cols = ComputeTaps(image.size.width, target.width);
  const int c = image.channels;
  const size_t in_stride = static_cast<size_t>(image.size.width) * c;
  ImageF out(target, c);
  for (int y = 0; y < target.height; ++y) {
    const float* r0 = image.data.data() + rows.i0[y] * in_stride;
    const float* r1 = image.data.data() + rows.i1[y] * in_stride;
    const float h0 = rows.w0[y], h1 = rows.w1[y];
    float* dst = out.data.data() + static_cast<size_t>(y) * target.width * c;
    for (int x = 0; x < target.width; ++x) {
      const size_t a = static_cast<size_t>(cols.i0[x]) * c, b = static_cast<size_t>(cols.i1[x]) * c;
      const float w0 = cols.w0[x], w1 = cols.w1[x];
      for (int k = 0; k < c; ++k) {
        const float top = Lerp(r0[a + k], w0, r0[b + k], w1);
        const float bottom = Lerp(r1[a + k], w0, r1[b + k], w1);
        dst[static_cast<size_t>(x) * c + k] = Lerp(top, h0, bottom, h1);
      }
    }
  }
  return out;
}

}  // namespace spade
