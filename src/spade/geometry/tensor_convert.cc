#include "spade/geometry/tensor_convert.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include "spade/util/check.h"

namespace spade {
namespace {

// A single map as a contiguous float32 CPU [H, W] tensor.
at::Tensor As2d(const at::Tensor& map) {
  SPADE_CHECK(map.defined(), "expected a map tensor, got an undefined one");
  at::Tensor t = map.detach().to(at::kCPU, at::kFloat);
  while (t.dim() > 2) {
    SPADE_CHECK(t.size(0) == 1, "expected a single map ([H, W], [1, H, W] or [1, 1, H, W]), got ", map.sizes());
    t = t.squeeze(0);
  }
  SPADE_CHECK(t.dim() == 2, "expected a 2-D map, got ", map.sizes());
  return t.contiguous();
}

ImageSize SizeOf2d(const at::Tensor& t) { return {static_cast<int>(t.size(0)), static_cast<int>(t.size(1))}; }

// [C, H, W] or [1, C, H, W] (or [H, W] when allow_2d) → contiguous CPU [H, W, C] of the same dtype.
at::Tensor AsHwc(const at::Tensor& image, bool allow_2d) {
  SPADE_CHECK(image.defined(), "expected an image tensor, got an undefined one");
  at::Tensor t = image.detach().cpu();
  if (t.dim() == 2 && allow_2d) t = t.unsqueeze(0);
  if (t.dim() == 4) {
    SPADE_CHECK(t.size(0) == 1, "expected a single image ([C, H, W] or [1, C, H, W]), got ", image.sizes());
    t = t.squeeze(0);
  }
  SPADE_CHECK(t.dim() == 3, "expected an image tensor [C, H, W] or [1, C, H, W], got ", image.sizes());
  return t.permute({1, 2, 0}).contiguous();
}

template <typename T>
at::Tensor ImageToTensorOf(const Image<T>& image, at::ScalarType type) {
  SPADE_CHECK(static_cast<long long>(image.data.size()) == image.size.NumPixels() * image.channels,
              "image ", image.size.ToString(), " x ", image.channels, " has an inconsistent buffer");
  return at::from_blob(const_cast<T*>(image.data.data()), {image.size.height, image.size.width, image.channels},
                       type)
      .permute({2, 0, 1})
      .unsqueeze(0)
      .clone(at::MemoryFormat::Contiguous);  // never a view of the image's memory (C = 1 would be one)
}

}  // namespace

at::Tensor NpyToTensor(const NpyArray& array) {
  std::vector<float> values = array.ToFloat32();
  std::vector<int64_t> shape(array.shape.begin(), array.shape.end());
  return at::from_blob(values.data(), shape, at::kFloat).clone();
}

InverseDepthMap TensorToInverseDepth(const at::Tensor& map, bool metric) {
  const at::Tensor t = As2d(map);
  InverseDepthMap out(SizeOf2d(t), metric);
  std::copy(t.data_ptr<float>(), t.data_ptr<float>() + t.numel(), out.values.begin());
  return out;
}

DepthMap TensorToDepthMap(const at::Tensor& depth_m) {
  const at::Tensor t = As2d(depth_m);
  std::vector<float> values(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
  return DepthMap::FromMetres(SizeOf2d(t), std::move(values));
}

at::Tensor DepthMapToTensor(const DepthMap& map) {
  SPADE_CHECK(static_cast<long long>(map.depth_m.size()) == map.size.NumPixels() &&
                  map.valid.size() == map.depth_m.size(),
              "depth map ", map.size.ToString(), " has inconsistent buffers");
  at::Tensor out = at::zeros({1, 1, map.size.height, map.size.width}, at::kFloat);
  float* o = out.data_ptr<float>();
  for (size_t i = 0; i < map.depth_m.size(); ++i) o[i] = map.valid[i] ? map.depth_m[i] : 0.0f;
  return out;
}

at::Tensor ImageToTensor(const ImageU8& image) { return ImageToTensorOf(image, at::kByte); }
at::Tensor ImageToTensor(const ImageF& image) { return ImageToTensorOf(image, at::kFloat); }

ImageU8 TensorToImageU8(const at::Tensor& image) {
  SPADE_CHECK(image.defined(), "TensorToImageU8: undefined tensor");
  SPADE_CHECK(image.scalar_type() == at::kByte, "TensorToImageU8: expected a uint8 tensor, got ", image.scalar_type());
  const at::Tensor t = AsHwc(image, /*allow_2d=*/false);
  ImageU8 out({static_cast<int>(t.size(0)), static_cast<int>(t.size(1))}, static_cast<int>(t.size(2)));
  std::copy(t.data_ptr<std::uint8_t>(), t.data_ptr<std::uint8_t>() + t.numel(), out.data.begin());
  return out;
}

ImageF TensorToImageF(const at::Tensor& image) {
  const at::Tensor t = AsHwc(image, /*allow_2d=*/true).to(at::kFloat);
  ImageF out({static_cast<int>(t.size(0)), static_cast<int>(t.size(1))}, static_cast<int>(t.size(2)));
  std::copy(t.data_ptr<float>(), t.data_ptr<float>() + t.numel(), out.data.begin());
  return out;
}

}  // namespace spade
