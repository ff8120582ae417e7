#include "spade/nn/device.h"

#include <torch/cuda.h>
#include <torch/torch.h>
#include <torch/version.h>

#include <cstdlib>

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

Precision ParsePrecision(const std::string& name) {
  if (name == "fp32" || name == "float32") return Precision::kFloat32;
  if (name == "bf16" || name == "bfloat16") return Precision::kBFloat16;
  if (name == "fp16" || name == "float16") return Precision::kFloat16;
  SPADE_THROW("unknown precision '", name, "' (use fp32, bf16 or fp16)");
}

const char* PrecisionName(Precision precision) {
  switch (precision) {
    case Precision::kFloat32: return "fp32";
    case Precision::kBFloat16: return "bf16";
    case Precision::kFloat16: return "fp16";
  }
  return "?";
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

bool HasFusedAttention() {
#ifdef SPADE_FUSED_ATTENTION
  return true;
#else
  return false;
#endif
}

at::Tensor ScaledDotProductAttention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v, double scale) {
#ifdef SPADE_FUSED_ATTENTION
  return at::scaled_dot_product_attention(q, k, v, /*attn_mask=*/{}, /*dropout_p=*/0.0, /*is_causal=*/false, scale);
#else
  return at::matmul(at::softmax(at::matmul(q * scale, k.transpose(-2, -1)), -1), v);
#endif
}

}  // namespace spade
