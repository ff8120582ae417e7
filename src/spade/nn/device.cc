#include "spade/nn/device.h"

#include <torch/cuda.h>
#include <torch/torch.h>
#include <torch/version.h>

#include <algorithm>
#include <cstdlib>
#include <vector>

#include "spade/util/check.h"

namespace spade {

bool CudaAvailable() { return torch::cuda::is_available(); }

c10::Device ParseDevice(const std::string& name) {
  c10::Device device(c10::kCPU);
  try {
    device = c10::Device(name);
  } catch (const std::exception&) {
    SPADE_THROW("unknown device '", name, "' (use cpu, cuda or cuda:N)");
  }
  SPADE_CHECK(device.is_cpu() || device.is_cuda(), "unsupported device '", name, "' (use cpu, cuda or cuda:N)");
  if (device.is_cuda()) {
    SPADE_CHECK(CudaAvailable(), "device '", name,
                "' requested but this LibTorch build or machine has no CUDA; use --device cpu");
  }
  return device;
}

void SynchronizeDevice(const c10::Device& device) {
  if (!device.is_cuda()) return;
  // torch::cuda::synchronize exists from LibTorch 1.13 onwards, CUDA builds only.
  torch::cuda::synchronize(device.index() < 0 ? -1 : device.index());
}

c10::ScalarType NetworkDtype(Precision precision, const c10::Device& device) {
  switch (precision) {
    case Precision::kFloat32: return c10::kFloat;
    case Precision::kBFloat16: return c10::kBFloat16;
    case Precision::kFloat16:
      SPADE_CHECK(device.is_cuda(),
                  "fp16 needs a CUDA device (LibTorch's CPU kernels lack half precision); use bf16 on CPU");
      return c10::kHalf;
  }
  SPADE_THROW("unknown precision");
}

c10::Device DeviceFromEnvironment(const char* variable, const std::string& fallback) {
  const char* value = std::getenv(variable);
  return ParseDevice(value != nullptr && *value != '\0' ? std::string(value) : fallback);
}

void SetAllowTf32(bool allow) {
  at::globalContext().setAllowTF32CuDNN(allow);
  at::globalContext().setAllowTF32CuBLAS(allow);
}

#if TORCH_VERSION_MAJOR > 2 || (TORCH_VERSION_MAJOR == 2 && TORCH_VERSION_MINOR >= 1)
#define SPADE_FUSED_ATTENTION 1
#endif

void ToChannelsLast(torch::nn::Module& module) {
  torch::NoGradGuard no_grad;
  for (auto& p : module.parameters()) {
    if (p.dim() == 4) p.set_data(p.contiguous(at::MemoryFormat::ChannelsLast));
  }
}

at::Tensor LayerNormFloat32(torch::nn::LayerNormImpl& norm, const at::Tensor& x) {
  return at::layer_norm(x.to(torch::kFloat32), norm.options.normalized_shape(), norm.weight.to(torch::kFloat32),
                        norm.bias.to(torch::kFloat32), norm.options.eps());
}

at::Tensor ScaledDotProductAttention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v, double scale) {
#ifdef SPADE_FUSED_ATTENTION
  return at::scaled_dot_product_attention(q, k, v, /*attn_mask=*/{}, /*dropout_p=*/0.0, /*is_causal=*/false, scale);
#else
  // Each query row's softmax needs only its own scores, so the queries can be taken a block of rows at a time
  // with the same result. The scores of a whole ViT-S block at 518x826 are 6 x 2184 x 2184 (114 MB in float32) and
  // run out of cache: blocks of about kScoreBlockBytes made the 518x826 forward 3.5x (fp32) and 3.3x (bf16)
  // faster; below kDirectScoreBytes (SPADE's 336x448, batch 1) one product is as fast.
  constexpr int64_t kScoreBlockBytes = int64_t{8} << 20, kDirectScoreBytes = int64_t{16} << 20;
  const int64_t n = q.size(-2), m = k.size(-2);
  const int64_t slices = q.numel() / std::max<int64_t>(1, n * q.size(-1));  // batch x heads
  const int64_t row_bytes = slices * m * static_cast<int64_t>(q.element_size());
  const auto qs = q * scale;
  const auto kt = k.transpose(-2, -1);
  if (row_bytes * n <= kDirectScoreBytes) return at::matmul(at::softmax(at::matmul(qs, kt), -1), v);
  const int64_t rows = std::max<int64_t>(1, kScoreBlockBytes / std::max<int64_t>(1, row_bytes));
  std::vector<at::Tensor> parts;
  for (int64_t i = 0; i < n; i += rows) {
    parts.push_back(at::matmul(at::softmax(at::matmul(qs.narrow(-2, i, std::min(rows, n - i)), kt), -1), v));
  }
  return at::cat(parts, -2);
#endif
}

}  // namespace spade
