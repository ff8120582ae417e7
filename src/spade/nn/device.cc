#include "spade/nn/device.h"

#include <torch/cuda.h>
#include <torch/torch.h>
#include <torch/version.h>

#include <algorithm>
#include <cstdlib>
#include <numeric>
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
                "' requested but this LibTorch build or machine has no CUDA; use the cpu device");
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

namespace {

bool OneDnnOnCpu(const at::Tensor& x) {
  return x.device().is_cpu() && at::hasMKLDNN() && (x.scalar_type() == at::kFloat || x.scalar_type() == at::kBFloat16);
}

// Rows [R, C] (row-major, contiguous) seen as a [1, C, R, 1] channels-last image: the same memory.
at::Tensor RowsAsImage(const at::Tensor& rows) {
  return rows.view({1, rows.size(0), 1, rows.size(1)}).permute({0, 3, 1, 2});
}

// The inverse: a [1, C, R, 1] channels-last convolution output back to [R, C] rows (a view).
at::Tensor ImageAsRows(const at::Tensor& image) {
  return image.permute({0, 2, 3, 1}).reshape({image.size(2), image.size(1)});
}

// One batch element: q [H, N, D], k [H, M, D], v [H, M, Dv] → [N, H·Dv], by two grouped 1x1 convolutions.
at::Tensor AttentionByConvolutions(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v, double scale,
                                   int64_t row_block) {
  const int64_t heads = q.size(0), n = q.size(1), m = k.size(1), dv = v.size(2);
  const std::vector<int64_t> one{1, 1}, zero{0, 0};  // (an IntArrayRef of a braced list would dangle)
  const at::Tensor q_rows = (q.transpose(0, 1) * scale).reshape({n, heads * q.size(2)});  // [N, H·D]
  const at::Tensor k_filters = k.reshape({heads * m, k.size(2), 1, 1});                   // [H·M, D, 1, 1]
  const at::Tensor v_filters = v.transpose(1, 2).reshape({heads * dv, m, 1, 1});          // [H·Dv, M, 1, 1]
  std::vector<at::Tensor> parts;
  for (int64_t i = 0; i < n; i += row_block) {
    const int64_t rows = std::min(row_block, n - i);
    const at::Tensor block = RowsAsImage(q_rows.narrow(0, i, rows).contiguous());
    const at::Tensor scores = at::conv2d(block, k_filters, at::Tensor(), one, zero, one, heads);  // [1, H·M, rows, 1]
    const at::Tensor p = at::softmax(ImageAsRows(scores).view({rows, heads, m}), -1);  // [rows, H, M]
    const at::Tensor out = at::conv2d(RowsAsImage(p.view({rows, heads * m})), v_filters, at::Tensor(), one, zero,
                                      one, heads);  // [1, H·Dv, rows, 1]
    parts.push_back(ImageAsRows(out));
  }
  return parts.size() == 1 ? parts[0] : at::cat(parts, 0);
}

}  // namespace

at::Tensor LinearForward(torch::nn::LinearImpl& layer, const at::Tensor& x) {
  if (!OneDnnOnCpu(x) || x.scalar_type() != layer.weight.scalar_type() || x.dim() < 2) return layer.forward(x);
  const int64_t in = x.size(-1), out = layer.weight.size(0);
  const at::Tensor rows = x.reshape({-1, in}).contiguous();
  const at::Tensor bias = layer.bias.defined() ? layer.bias : at::Tensor();
  const at::Tensor y = at::conv2d(RowsAsImage(rows), layer.weight.reshape({out, in, 1, 1}), bias);
  std::vector<int64_t> shape(x.sizes().begin(), x.sizes().end());
  shape.back() = out;
  return ImageAsRows(y).view(shape);
}

at::Tensor GeluInMemoryOrder(const at::Tensor& x) {
  if (x.is_contiguous() || !x.is_non_overlapping_and_dense()) return at::gelu(x);
  // The dimensions in decreasing stride order: that permutation of a dense tensor is contiguous.
  std::vector<int64_t> order(static_cast<size_t>(x.dim()));
  std::iota(order.begin(), order.end(), int64_t{0});
  std::stable_sort(order.begin(), order.end(), [&](int64_t a, int64_t b) { return x.stride(a) > x.stride(b); });
  const at::Tensor dense = x.permute(order);
  if (!dense.is_contiguous()) return at::gelu(x);
  std::vector<int64_t> inverse(order.size());
  for (size_t i = 0; i < order.size(); ++i) inverse[static_cast<size_t>(order[i])] = static_cast<int64_t>(i);
  return at::gelu(dense).permute(inverse);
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
  const int64_t rows = row_bytes * n <= kDirectScoreBytes
                           ? n
                           : std::max<int64_t>(1, kScoreBlockBytes / std::max<int64_t>(1, row_bytes));
  if (q.dim() == 4 && OneDnnOnCpu(q) && q.scalar_type() == at::kFloat) {  // bf16: the matmuls were as fast
    std::vector<at::Tensor> batch;
    const int64_t row_block = std::max<int64_t>(1, rows * q.size(0));  // the budget was for the whole batch
    for (int64_t b = 0; b < q.size(0); ++b) {
      batch.push_back(AttentionByConvolutions(q[b], k[b], v[b], scale, row_block));
    }
    return at::stack(batch, 0).view({q.size(0), n, q.size(1), v.size(-1)}).transpose(1, 2);
  }
  const auto qs = q * scale;
  const auto kt = k.transpose(-2, -1);
  if (rows == n) return at::matmul(at::softmax(at::matmul(qs, kt), -1), v);
  std::vector<at::Tensor> parts;
  for (int64_t i = 0; i < n; i += rows) {
    parts.push_back(at::matmul(at::softmax(at::matmul(qs.narrow(-2, i, std::min(rows, n - i)), kt), -1), v));
  }
  return at::cat(parts, -2);
#endif
}

}  // namespace spade
