// Forward pass of the SPADE refinement network (DINO fusion included) on CPU at 336x448, float32 and bfloat16
// (weights and inputs explicitly cast, no autocast; grid sampling runs in float32 inside). Default-initialised
// weights: speed does not depend on values.
//   build/src/spade/nn/nn_refinement_bench --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include "spade/nn/bench_util.h"
#include "spade/nn/refinement.h"

namespace {

void BM_Refinement(benchmark::State& state) {
  const spade::bench::ForwardCase c = spade::bench::ReadForwardCase(state);
  const int64_t h = c.height, w = c.width;
  const auto dtype = c.dtype();
  torch::NoGradGuard no_grad;
  spade::RefinementNet net;
  c.Prepare(net);
  const int64_t ph = h / 14, pw = w / 14;
  const at::Tensor ga = (torch::rand({1, 1, h, w}) * 0.5 + 0.3).to(dtype);
  const at::Tensor scale = (torch::rand({1, 1, h, w}) * 0.4 + 0.8).to(dtype);
  const std::vector<at::Tensor> layers = {
      torch::randn({1, 64, 4 * ph, 4 * pw}).to(dtype), torch::randn({1, 64, 2 * ph, 2 * pw}).to(dtype),
      torch::randn({1, 64, ph, pw}).to(dtype), torch::randn({1, 64, (ph + 1) / 2, (pw + 1) / 2}).to(dtype)};
  net->forward(ga, scale, layers);  // warm-up: oneDNN primitives, grid cache
  for (auto _ : state) {
    auto y = net->forward(ga, scale, layers);
    benchmark::DoNotOptimize(y.data_ptr());
  }
  state.SetLabel(c.Label());
}

BENCHMARK(BM_Refinement)->Args({336, 448, 0})->Args({336, 448, 1})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
