// Shared set-up of the nn forward-pass benchmarks (*_bench.cc only; header-only, not part of the library).
// Every case is registered as Args({height, width, bf16}) and labelled "fp32 336x448 threads=N".
#pragma once

#include <ATen/Parallel.h>
#include <benchmark/benchmark.h>
#include <c10/core/ScalarType.h>

#include <cstdint>
#include <string>

namespace spade::bench {

struct ForwardCase {
  int64_t height = 0;  // network input height, pixels
  int64_t width = 0;   // network input width, pixels
  bool bf16 = false;   // weights and inputs cast to bfloat16 (else float32)

  c10::ScalarType dtype() const { return bf16 ? c10::kBFloat16 : c10::kFloat; }

  // Casts a module (a LibTorch ModuleHolder) to dtype() in eval mode.
  template <typename Module>
  void Prepare(Module& module) const {
    module->eval();
    module->to(dtype());
  }

  // The label shown beside the timings, with LibTorch's intra-op thread count.
  std::string Label() const {
    return std::string(bf16 ? "bf16 " : "fp32 ") + std::to_string(height) + "x" + std::to_string(width) +
           " threads=" + std::to_string(at::get_num_threads());
  }
};

// The case of a benchmark run: range(0) height, range(1) width, range(2) != 0 for bfloat16.
inline ForwardCase ReadForwardCase(const benchmark::State& state) {
  return ForwardCase{state.range(0), state.range(1), state.range(2) != 0};
}

}  // namespace spade::bench
