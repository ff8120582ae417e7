// Device and precision handling in one place, so the same code builds against Debian's CPU LibTorch 1.13 and a
// CUDA-enabled LibTorch 2.x (the API differences are confined to device.cc).
#pragma once

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>
#include <c10/core/ScalarType.h>

#include <string>

#include "spade/nn/inference_options.h"

namespace torch {
namespace nn {
class Module;
class LayerNormImpl;
}  // namespace nn
}  // namespace torch

namespace spade {

// "cpu", "cuda", "cuda:1". Throws when the device is unknown or CUDA is not available in this build/machine.
c10::Device ParseDevice(const std::string& name);
// Waits for all queued work on the device (no-op on CPU): needed for honest timings.
void SynchronizeDevice(const c10::Device& device);
// fp32 → Float, bf16 → BFloat16, fp16 → Half; fp16 on CPU is refused (LibTorch 1.13 lacks the kernels).
c10::ScalarType NetworkDtype(Precision precision, const c10::Device& device);
bool CudaAvailable();

// The device named by an environment variable (e.g. SPADE_TEST_DEVICE=cuda for the parity tests), `fallback`
// when it is unset or empty. Throws like ParseDevice.
c10::Device DeviceFromEnvironment(const char* variable, const std::string& fallback = "cpu");
// CUDA only: allow (true, LibTorch's default for convolutions) or forbid TF32 tensor-core arithmetic in float32
// convolutions and matmuls. Parity tests forbid it (TF32 rounds to ~1e-3). No-op on CPU-only builds.
void SetAllowTf32(bool allow);

// Stores every 4-D parameter of `module` (convolution weights) in channels-last (NHWC) memory order; values and
// the module's results are unchanged. Convolutions then produce NHWC maps that later convolutions take without a
// reorder. For inference (parameters are replaced in place through set_data).
void ToChannelsLast(torch::nn::Module& module);

// LayerNorm of `norm` evaluated in float32 whatever the module's and x's dtypes; returns float32. The reduced-
// precision networks keep their norms (and the streams around them) in float32, and LibTorch 1.13's CPU bf16
// layer_norm is ~10x slower than its float32 one. In float32 it equals norm(x).
at::Tensor LayerNormFloat32(torch::nn::LayerNormImpl& norm, const at::Tensor& x);

// Attention softmax(q·kᵀ·scale)·v over the last two dimensions ([..., N, D] x [..., M, D] x [..., M, Dv]).
// LibTorch >= 2.1: at::scaled_dot_product_attention (fused flash / memory-efficient kernels, no N x M matrix
// kept); older LibTorch: the explicit matmul → softmax → matmul, with q scaled first (as the official code),
// over blocks of query rows of ~8 MB of scores when the whole N x M score tensor exceeds 16 MB (exact: row-wise
// softmax; keeps the scores in cache, 3.5x faster at 518x826).
at::Tensor ScaledDotProductAttention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v, double scale);

}  // namespace spade
