#include "spade/nn/preprocess.h"

#include <torch/torch.h>

#include <cmath>

#include "spade/geometry/tensor_convert.h"
#include "spade/util/check.h"

namespace spade {
namespace F = torch::nn::functional;

namespace {

at::Tensor ToChannelsFirst(const ImageU8& image, at::ScalarType type) {
  SPADE_CHECK(image.channels == 3, "expected an RGB image with 3 channels, got ", image.channels);
  SPADE_CHECK(!image.size.Empty(), "image is empty");
  return ImageToTensor(image).to(type);
}

at::Tensor Normalize(const at::Tensor& x01, const ImageNormalization& n) {
  auto opts = torch::TensorOptions().dtype(x01.scalar_type());
  auto mean = torch::tensor({n.mean[0], n.mean[1], n.mean[2]}, torch::kFloat64).to(opts).view({1, 3, 1, 1});
  auto std = torch::tensor({n.std[0], n.std[1], n.std[2]}, torch::kFloat64).to(opts).view({1, 3, 1, 1});
  return (x01 - mean) / std;
}

}  // namespace

at::Tensor PreprocessImage(const ImageU8& image, const PreprocessOptions& options) {
  options.Check();
  torch::NoGradGuard no_grad;
  const ImageSize size = NetworkInputSize(image.size, options);
  if (options.mode == PreprocessMode::kOfficial) {
    auto x = ToChannelsFirst(image, torch::kFloat64) / 255.0;
    if (size != image.size) {
      x = at::upsample_bicubic2d(x, {size.height, size.width}, /*align_corners=*/false);
    }
    return Normalize(x, options.normalization).to(torch::kFloat32).contiguous();
  }
  auto x = Normalize(ToChannelsFirst(image, torch::kFloat32) / 255.0f, options.normalization);
  if (size != image.size) {
    x = F::interpolate(x, F::InterpolateFuncOptions()
                              .size(std::vector<int64_t>{size.height, size.width})
                              .mode(torch::kBilinear)
                              .align_corners(false));
  }
  return x.contiguous();
}

at::Tensor ResizeAlignCorners(const at::Tensor& map, ImageSize size) {
  SPADE_CHECK(map.dim() == 3 || map.dim() == 4, "expected a [B, H, W] or [B, C, H, W] map, got ", map.sizes());
  auto x = map.dim() == 3 ? map.unsqueeze(1) : map;
  if (x.size(2) != size.height || x.size(3) != size.width) {
    x = F::interpolate(x, F::InterpolateFuncOptions()
                              .size(std::vector<int64_t>{size.height, size.width})
                              .mode(torch::kBilinear)
                              .align_corners(true));
  }
  return map.dim() == 3 ? x.squeeze(1) : x;
}

}  // namespace spade
