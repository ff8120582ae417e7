// Forward pass of Depth Anything V2 Small on CPU at SPADE's 336x448 and the official 518x826, float32 and
// bfloat16 (weights and activations cast; oneDNN kernels). Weights are random: speed does not depend on values.
//   build/src/spade/nn/nn_dav2_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include "spade/nn/bench_util.h"
#include "spade/nn/dav2.h"

namespace {

void BM_DepthAnything(benchmark::State& state) {
  const spade::bench::ForwardCase c = spade::bench::ReadForwardCase(state);
  torch::NoGradGuard no_grad;
  spade::DepthAnythingV2 model;
  c.Prepare(model);
  auto x = torch::randn({1, 3, c.height, c.width}).to(c.dtype());
  model->forward(x);  // warm-up: oneDNN primitive creation, position-embedding cache
  for (auto _ : state) {
    auto y = model->forward(x);
    benchmark::DoNotOptimize(y.data_ptr());
  }
  state.SetLabel(c.Label());
}

BENCHMARK(BM_DepthAnything)
    ->Args({336, 448, 0})
    ->Args({336, 448, 1})
    ->Args({518, 826, 0})
    ->Args({518, 826, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
