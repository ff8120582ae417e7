// Fused CPU loops for inference steps that LibTorch 1.13 runs as several passes over a large map. Tensor-free
// (raw pixel-major buffers: one batch element of an NHWC / channels-last map, `channels` values per pixel) so that
// it compiles in a second; callers split the pixel range across threads.
//
// Element types: float32, or bfloat16 as its 16 raw bits (the upper half of a float32; rounded to nearest even
// as c10::BFloat16). Every kernel computes in float32 and rounds where the unfused LibTorch sequence rounds, so
// the results equal that sequence's up to the summation order of the reductions. Each has AVX-512, AVX2 and
// baseline x86-64 versions (chosen at load time) where the compiler supports it.
#pragma once

#include <cstdint>

namespace spade::cpu {

// CBAM channel attention's statistics over pixels [begin, end): sum[c] += Σ_p f[p][c] and
// max[c] = max(max[c], max_p f[p][c]) (float32 accumulators, updated in place).
void ChannelSumMax(const float* f, int64_t channels, int64_t begin, int64_t end, float* sum, float* max);
void ChannelSumMax(const uint16_t* f, int64_t channels, int64_t begin, int64_t end, float* sum, float* max);

// CBAM spatial attention's statistics for pixels [begin, end) of g[p][c] = round(scale[c]·f[p][c]) (the channel-
// gated map, not stored): pooled[2p] = round(mean_c g[p][c]), pooled[2p + 1] = max_c g[p][c] (a [2]-channel NHWC map).
void GatedChannelMeanMax(const float* f, const float* scale, int64_t channels, int64_t begin, int64_t end,
                         float* pooled);
void GatedChannelMeanMax(const uint16_t* f, const float* scale, int64_t channels, int64_t begin, int64_t end,
                         uint16_t* pooled);

// The CBAM block's output for pixels [begin, end): out[p][c] = round(max(0, x[p][c] + gate[p]·g[p][c])) with
// g[p][c] = round(scale[c]·f[p][c]) as above (the residual sum with ReLU). out may be x.
void GatedResidualRelu(const float* x, const float* f, const float* scale, const float* gate, int64_t channels,
                       int64_t begin, int64_t end, float* out);
void GatedResidualRelu(const uint16_t* x, const uint16_t* f, const float* scale, const float* gate, int64_t channels,
                       int64_t begin, int64_t end, uint16_t* out);

}  // namespace spade::cpu
