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
class LinearImpl;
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

// y = x·Wᵀ + b of `layer` over the last dimension of x ([..., in] → [..., out]), as layer(x). On the CPU in
// float32 and bfloat16 it runs as a 1x1 convolution through oneDNN on a channels-last view of x (the same
// memory, no copy): LibTorch 1.13 sends float32 linears to the BLAS, and Debian 12's OpenBLAS 0.3.21 runs its
// AVX2 (Haswell) kernels on AVX-512 CPUs it does not know (AMD Zen 4). The four ViT-S linears of one block at
// 336x448 took 16.1 ms through OpenBLAS and 8.2 ms this way (float32, 2 threads); bfloat16 4.7 → 4.1 ms.
// Results agree with at::linear to float rounding (summation order differs). Elsewhere: at::linear.
at::Tensor LinearForward(torch::nn::LinearImpl& layer, const at::Tensor& x);

// Exact GELU, x·Φ(x) = x·(1 + erf(x/√2))/2, elementwise, the result in x's memory layout. A dense but
// non-contiguous x (channels-last maps, the permuted LayerNorm outputs of the refinement network) is evaluated
// through a contiguous view of the same memory: LibTorch 1.13's CPU GELU takes a scalar (unvectorised) path for
// such strides, 7-11x slower (1x384x84x112 channels-last, 2 threads: bf16 10.2 → 0.9 ms, float32 7.3 → 1.1 ms).
// The values are the vectorised kernel's, the same as for a contiguous tensor (the scalar path differs from it by
// float rounding).
at::Tensor GeluInMemoryOrder(const at::Tensor& x);

// Attention softmax(q·kᵀ·scale)·v per batch element and head; q, k, v: [B, H, N, D] (any strides), returns
// [B, H, N, D]. LibTorch >= 2.1: at::scaled_dot_product_attention (fused flash / memory-efficient kernels, no
// N x M matrix kept). Older LibTorch: the explicit product with q scaled first (as the official code), taken a
// block of query rows at a time when the whole score tensor exceeds 16 MB (exact: the softmax is row-wise; ~8 MB
// blocks stay in cache, 3.5x faster at 518x826). On the CPU in float32 both products run as grouped 1x1
// convolutions through oneDNN, one group per head (scores[n, h, m] = Σ_d q[h, n, d]·k[h, m, d] is a 1x1
// convolution of q's [N, H·D] rows with H groups of M filters; the output likewise): ViT-S at 336x448, one block,
// 9.7 → 5.7 ms against OpenBLAS 0.3.21's AVX2 kernels.
at::Tensor ScaledDotProductAttention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v, double scale);

}  // namespace spade
