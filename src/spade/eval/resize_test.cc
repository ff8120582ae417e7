#include "spade/eval/resize.h"

#include <ATen/ATen.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#include "spade/testing/testing.h"

namespace spade {
namespace {

ImageF Make(int h, int w, int c, std::vector<float> values) {
  ImageF im(ImageSize{h, w}, c);
  im.data = std::move(values);
  return im;
}

TEST(Resize, CornersAlignAndMidpointsAverage) {
  const ImageF out = ResizeBilinearAlignCorners(Make(2, 2, 1, {0, 1, 2, 3}), ImageSize{3, 3});
  const std::vector<float> want = {0, 0.5f, 1, 1, 1.5f, 2, 2, 2.5f, 3};
  EXPECT_EQ(out.data, want);
}

TEST(Resize, SingleSourceRowIsCopiedAndChannelsStaySeparate) {
  // A 1×2 image with two channels to 2×3: rows copy the only row, columns interpolate per channel.
  const ImageF out = ResizeBilinearAlignCorners(Make(1, 2, 2, {0, 10, 4, 20}), ImageSize{2, 3});
  const std::vector<float> want = {0, 10, 2, 15, 4, 20, 0, 10, 2, 15, 4, 20};
  EXPECT_EQ(out.data, want);
}

TEST(Resize, SameSizeCopiesAndNaNPropagates) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const ImageF in = Make(1, 3, 1, {1, nan, 3});
  EXPECT_TRUE(std::isnan(ResizeBilinearAlignCorners(in, in.size).data[1]));
  // Every output whose two taps include the NaN is NaN, even at weight 0 (NaN·0 = NaN, as in LibTorch);
  // the last output's taps are both the last input.
  const ImageF up = ResizeBilinearAlignCorners(in, ImageSize{1, 5});
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(std::isnan(up.data[i])) << i;
  EXPECT_EQ(up.data[4], 3.0f);
  EXPECT_THROW(ResizeBilinearAlignCorners(ImageF(), ImageSize{2, 2}), Error);
  EXPECT_THROW(ResizeBilinearAlignCorners(in, ImageSize{0, 2}), Error);
}

std::vector<float> RandomValues(size_t n, std::uint32_t seed) {
  std::vector<float> v(n);
  std::uint32_t s = seed;
  for (float& x : v) {
    s = s * 1664525u + 1013904223u;  // LCG: reproducible everywhere
    x = 0.1f + 12.0f * static_cast<float>(s >> 8) / 16777216.0f;
  }
  return v;
}

int UlpDistance(float a, float b) {
  std::int32_t ia, ib;
  std::memcpy(&ia, &a, 4);
  std::memcpy(&ib, &b, 4);
  return std::abs(ia - ib);  // same sign (positive values) here
}

TEST(ResizeParity, MatchesLibTorchUpsampleBilinear) {
  // 336×448 → 608×968, the evaluation's size change.
  const int h = 336, w = 448, oh = 608, ow = 968;
  const std::vector<float> values = RandomValues(static_cast<size_t>(h) * w * 2, 7);
  // Two channels, NCHW: LibTorch's generic kernel, which this helper reproduces bit for bit.
  at::Tensor t2 = at::from_blob(const_cast<float*>(values.data()), {1, 2, h, w}, at::kFloat);
  at::Tensor r2 = at::upsample_bilinear2d(t2, {oh, ow}, true).contiguous();
  // The helper takes HWC: interleave the two planes.
  ImageF hwc(ImageSize{h, w}, 2);
  for (int i = 0; i < h * w; ++i) {
    hwc.data[2 * i] = values[i];
    hwc.data[2 * i + 1] = values[h * w + i];
  }
  const ImageF mine2 = ResizeBilinearAlignCorners(hwc, ImageSize{oh, ow});
  long long differ2 = 0;
  const float* ref2 = r2.data_ptr<float>();
  for (int k = 0; k < 2; ++k)
    for (int i = 0; i < oh * ow; ++i) differ2 += mine2.data[2 * i + k] != ref2[k * oh * ow + i];
  EXPECT_EQ(differ2, 0) << "pixels differing from LibTorch's two-channel result";

  // One channel (the metric path): LibTorch orders the sums differently; a few ulp at most.
  at::Tensor t1 = at::from_blob(const_cast<float*>(values.data()), {1, 1, h, w}, at::kFloat);
  at::Tensor r1 = at::upsample_bilinear2d(t1, {oh, ow}, true).contiguous();
  const ImageF mine1 =
      ResizeBilinearAlignCorners(Make(h, w, 1, std::vector<float>(values.begin(), values.begin() + h * w)),
                                 ImageSize{oh, ow});
  int max_ulp = 0;
  const float* ref1 = r1.data_ptr<float>();
  for (int i = 0; i < oh * ow; ++i) max_ulp = std::max(max_ulp, UlpDistance(mine1.data[i], ref1[i]));
  EXPECT_LE(max_ulp, 4);
  std::printf("single channel: max %d ulp from LibTorch\n", max_ulp);
}

}  // namespace
}  // namespace spade
