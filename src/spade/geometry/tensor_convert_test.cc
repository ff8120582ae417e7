#include "spade/geometry/tensor_convert.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>

#include "spade/util/check.h"

namespace spade {
namespace {

TEST(TensorConvert, DepthMapRoundTrip) {
  at::Tensor t = at::rand({1, 1, 4, 6}) + 0.5;
  t[0][0][1][2] = 0.0f;
  t[0][0][3][3] = NAN;
  const DepthMap m = TensorToDepthMap(t);
  EXPECT_EQ(m.size, (ImageSize{4, 6}));
  EXPECT_EQ(m.NumValid(), 22);
  EXPECT_FALSE(m.IsValid(3, 3));
  const at::Tensor back = DepthMapToTensor(m);
  EXPECT_EQ(back[0][0][3][3].item<float>(), 0.0f);
  EXPECT_EQ(back[0][0][0][0].item<float>(), t[0][0][0][0].item<float>());
  EXPECT_EQ(TensorToDepthMap(t[0][0]).NumValid(), 22);  // [H, W] too
  EXPECT_THROW(TensorToDepthMap(at::ones({2, 1, 4, 6})), Error);  // a batch of two is not one map
}

TEST(TensorConvert, InverseDepthAndNpy) {
  const NpyArray a = MakeNpyFloat32({2, 3}, std::vector<float>{1, 2, 3, 4, 5, 6});
  const at::Tensor t = NpyToTensor(a);
  EXPECT_EQ(t.sizes(), (at::IntArrayRef{2, 3}));
  const InverseDepthMap inv = TensorToInverseDepth(t.view({1, 1, 2, 3}).to(at::kDouble), /*metric=*/true);
  EXPECT_TRUE(inv.metric);
  EXPECT_EQ(inv.size, (ImageSize{2, 3}));
  EXPECT_EQ(inv.values[5], 6.0f);
}

TEST(TensorConvert, ImagesAreChannelsFirst) {
  ImageU8 rgb(ImageSize{2, 3}, 3);
  for (size_t i = 0; i < rgb.data.size(); ++i) rgb.data[i] = static_cast<std::uint8_t>(i);
  const at::Tensor t = ImageToTensor(rgb);
  EXPECT_EQ(t.sizes(), (at::IntArrayRef{1, 3, 2, 3}));
  EXPECT_EQ(t[0][2][1][0].item<int>(), rgb.at(1, 0, 2));
  const ImageU8 back = TensorToImageU8(t);
  EXPECT_EQ(back.channels, 3);
  EXPECT_EQ(back.data, rgb.data);
  EXPECT_THROW(TensorToImageU8(t.to(at::kFloat)), Error);  // rounding is the caller's choice

  ImageF grey(ImageSize{2, 2}, 1, 0.25f);
  at::Tensor g = ImageToTensor(grey);
  grey.data[0] = 1.0f;  // the tensor is a copy, not a view of the image
  EXPECT_EQ(g[0][0][0][0].item<float>(), 0.25f);
  const ImageF f = TensorToImageF(g[0][0] * 2);  // [H, W]: one channel
  EXPECT_EQ(f.channels, 1);
  EXPECT_EQ(f.at(1, 1), 0.5f);
}

}  // namespace
}  // namespace spade
