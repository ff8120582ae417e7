#include "spade/nn/tensor_io.h"

#include <torch/torch.h>

#include "spade/util/check.h"

namespace spade {

at::Tensor NpyToTensor(const NpyArray& array) {
  std::vector<float> values = array.ToFloat32();
  std::vector<int64_t> shape(array.shape.begin(), array.shape.end());
  return torch::from_blob(values.data(), shape, torch::kFloat32).clone();
}

NpyArray TensorToNpy(const at::Tensor& tensor) {
  auto t = tensor.detach().to(torch::kCPU, torch::kFloat32).contiguous();
  std::vector<int64_t> shape(t.sizes().begin(), t.sizes().end());
  return MakeNpyFloat32(shape, t.data_ptr<float>());
}

namespace {

at::Tensor As2d(const at::Tensor& map) {
  auto t = map.detach().to(torch::kCPU, torch::kFloat32);
  while (t.dim() > 2) {
    SPADE_CHECK(t.size(0) == 1, "expected a single map ([H, W], [1, H, W] or [1, 1, H, W]), got ", map.sizes());
    t = t.squeeze(0);
  }
  SPADE_CHECK(t.dim() == 2, "expected a 2-D map, got ", map.sizes());
  return t.contiguous();
}

}  // namespace

InverseDepthMap TensorToInverseDepth(const at::Tensor& map, bool metric) {
  auto t = As2d(map);
  InverseDepthMap out({static_cast<int>(t.size(0)), static_cast<int>(t.size(1))}, metric);
  std::copy(t.data_ptr<float>(), t.data_ptr<float>() + t.numel(), out.values.begin());
  return out;
}

DepthMap TensorToDepthMap(const at::Tensor& depth_m) {
  auto t = As2d(depth_m);
  std::vector<float> values(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
  return DepthMap::FromMetres({static_cast<int>(t.size(0)), static_cast<int>(t.size(1))}, std::move(values));
}

}  // namespace spade
