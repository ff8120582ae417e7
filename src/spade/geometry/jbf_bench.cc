// CPU timings of the per-frame geometry steps at SPADE's 336x448 resolution (synthetic inputs).
#include <ATen/ATen.h>
#include <benchmark/benchmark.h>

#include "spade/geometry/alignment.h"
#include "spade/geometry/scale_map.h"

namespace spade {
namespace {

struct Inputs {
  at::Tensor rel, sparse, ga;
  ScaleMap eps;
};

Inputs MakeInputs() {
  at::manual_seed(0);
  Inputs in;
  in.rel = at::rand({1, 1, 336, 448}) * 0.05 + 0.02;
  // About 400 points, like an FLSea frame.
  const at::Tensor mask = at::lt(at::rand({1, 1, 336, 448}), 400.0 / (336 * 448));
  in.sparse = at::where(mask, 1.0 / (in.rel * 3.0 + 0.4), at::zeros_like(in.rel));
  in.ga = GlobalAlign(in.rel, in.sparse, {}, nullptr);
  in.eps = SparseScaleMap(in.ga, in.sparse, in.rel, {});
  return in;
}

void BM_GlobalAlign(benchmark::State& state) {
  const Inputs in = MakeInputs();
  for (auto _ : state) benchmark::DoNotOptimize(GlobalAlign(in.rel, in.sparse, {}, nullptr));
}
BENCHMARK(BM_GlobalAlign)->Unit(benchmark::kMillisecond);

void BM_JointBilateralFilter(benchmark::State& state) {
  const Inputs in = MakeInputs();
  for (auto _ : state) benchmark::DoNotOptimize(JointBilateralFilter(in.eps, in.ga, {}));
}
BENCHMARK(BM_JointBilateralFilter)->Unit(benchmark::kMillisecond);

void BM_JointBilateralFilterReference(benchmark::State& state) {
  const Inputs in = MakeInputs();
  for (auto _ : state) benchmark::DoNotOptimize(JointBilateralFilterReference(in.eps, in.ga, {}));
}
BENCHMARK(BM_JointBilateralFilterReference)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace
}  // namespace spade

BENCHMARK_MAIN();
