#include "spade/nn/cpu_kernels.h"

#include <algorithm>
#include <cstring>
#include <limits>

// One version per instruction set, picked by the loader (GNU ifunc); the loops are written for the compiler's
// auto-vectoriser, which the project's baseline flags would otherwise limit to SSE2.
#if (defined(__GNUC__) || defined(__clang__)) && defined(__x86_64__) && defined(__ELF__)
#define SPADE_CPU_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define SPADE_CPU_CLONES
#endif
// The loop bodies are inlined into each version, so that each is compiled for that version's instruction set.
#if defined(__GNUC__) || defined(__clang__)
#define SPADE_INLINE inline __attribute__((always_inline))
#else
#define SPADE_INLINE inline
#endif

namespace spade::cpu {
namespace {

// Bit casts: __builtin_bit_cast (GCC >= 11, Clang >= 9) keeps the loops vectorisable; memcpy elsewhere.
#if defined(__has_builtin)
#if __has_builtin(__builtin_bit_cast)
#define SPADE_HAS_BIT_CAST 1
#endif
#endif
template <typename To, typename From>
SPADE_INLINE To BitCast(From from) {
#ifdef SPADE_HAS_BIT_CAST
  return __builtin_bit_cast(To, from);
#else
  To to;
  std::memcpy(&to, &from, sizeof to);
  return to;
#endif
}

SPADE_INLINE float ToFloat(float v) { return v; }
SPADE_INLINE float ToFloat(uint16_t v) { return BitCast<float>(static_cast<uint32_t>(v) << 16); }

// float32 → bfloat16 bits, round to nearest even; NaN → the canonical quiet NaN (c10::BFloat16's rule).
SPADE_INLINE uint16_t ToBFloat16(float v) {
  const uint32_t bits = BitCast<uint32_t>(v);
  const uint16_t rounded = static_cast<uint16_t>((bits + 0x7FFFu + ((bits >> 16) & 1u)) >> 16);
  return v != v ? uint16_t{0x7FC0} : rounded;
}

SPADE_INLINE void Store(float v, float* out) { *out = v; }
SPADE_INLINE void Store(float v, uint16_t* out) { *out = ToBFloat16(v); }

// The value a LibTorch op of element type T returns for the float32 result v.
SPADE_INLINE float Round(float v, const float*) { return v; }
SPADE_INLINE float Round(float v, const uint16_t*) { return ToFloat(ToBFloat16(v)); }

// 16 floats as one vector of the GCC/Clang vector extension: each version compiles it to its own registers.
constexpr int64_t kLanes = 16;
typedef float Float16 __attribute__((vector_size(64)));

template <typename T>
SPADE_INLINE void ChannelSumMaxImpl(const T* f, int64_t channels, int64_t begin, int64_t end, float* sum, float* max) {
  for (int64_t p = begin; p < end; ++p) {
    const T* row = f + p * channels;
    for (int64_t c = 0; c < channels; ++c) {
      const float v = ToFloat(row[c]);
      sum[c] += v;
      max[c] = v > max[c] ? v : max[c];
    }
  }
}

template <typename T>
SPADE_INLINE void GatedChannelMeanMaxImpl(const T* f, const float* scale, int64_t channels, int64_t begin, int64_t end,
                             T* pooled) {
  const int64_t vector_end = channels - channels % kLanes;
  for (int64_t p = begin; p < end; ++p) {
    const T* row = f + p * channels;
    Float16 vsum = {}, vmax = Float16{} - std::numeric_limits<float>::infinity();
    for (int64_t c = 0; c < vector_end; c += kLanes) {
      Float16 g;
      for (int64_t j = 0; j < kLanes; ++j) g[j] = Round(scale[c + j] * ToFloat(row[c + j]), pooled);
      vsum += g;
      vmax = g > vmax ? g : vmax;
    }
    float s = 0.0f, m = -std::numeric_limits<float>::infinity();
    for (int64_t j = 0; j < kLanes; ++j) {
      s += vsum[j];
      m = vmax[j] > m ? vmax[j] : m;
    }
    for (int64_t c = vector_end; c < channels; ++c) {
      const float g = Round(scale[c] * ToFloat(row[c]), pooled);
      s += g;
      m = g > m ? g : m;
    }
    Store(s / static_cast<float>(channels), pooled + 2 * p);
    Store(m, pooled + 2 * p + 1);
  }
}

template <typename T>
SPADE_INLINE void GatedResidualReluImpl(const T* x, const T* f, const float* scale, const float* gate, int64_t channels,
                           int64_t begin, int64_t end, T* out) {
  for (int64_t p = begin; p < end; ++p) {
    const float gp = gate[p];
    const int64_t base = p * channels;
    for (int64_t c = 0; c < channels; ++c) {
      const float g = Round(scale[c] * ToFloat(f[base + c]), out);
      const float y = ToFloat(x[base + c]) + gp * g;
      Store(y < 0.0f ? 0.0f : y, out + base + c);  // NaN passes, as through ReLU
    }
  }
}

}  // namespace

SPADE_CPU_CLONES void ChannelSumMax(const float* f, int64_t channels, int64_t begin, int64_t end, float* sum,
                                    float* max) {
  ChannelSumMaxImpl(f, channels, begin, end, sum, max);
}
SPADE_CPU_CLONES void ChannelSumMax(const uint16_t* f, int64_t channels, int64_t begin, int64_t end, float* sum,
                                    float* max) {
  ChannelSumMaxImpl(f, channels, begin, end, sum, max);
}

SPADE_CPU_CLONES void GatedChannelMeanMax(const float* f, const float* scale, int64_t channels, int64_t begin,
                                          int64_t end, float* pooled) {
  GatedChannelMeanMaxImpl(f, scale, channels, begin, end, pooled);
}
SPADE_CPU_CLONES void GatedChannelMeanMax(const uint16_t* f, const float* scale, int64_t channels, int64_t begin,
                                          int64_t end, uint16_t* pooled) {
  GatedChannelMeanMaxImpl(f, scale, channels, begin, end, pooled);
}

SPADE_CPU_CLONES void GatedResidualRelu(const float* x, const float* f, const float* scale, const float* gate,
                                        int64_t channels, int64_t begin, int64_t end, float* out) {
  GatedResidualReluImpl(x, f, scale, gate, channels, begin, end, out);
}
SPADE_CPU_CLONES void GatedResidualRelu(const uint16_t* x, const uint16_t* f, const float* scale, const float* gate,
                                        int64_t channels, int64_t begin, int64_t end, uint16_t* out) {
  GatedResidualReluImpl(x, f, scale, gate, channels, begin, end, out);
}

}  // namespace spade::cpu
