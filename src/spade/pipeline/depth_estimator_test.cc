// DepthEstimator on synthetic weights at a reduced network size (fast): a batch equals its frames run one by
// one; per-element alignment; option checks.
#include "spade/pipeline/depth_estimator.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "spade/pipeline/benchmark.h"
#include "spade/util/check.h"

namespace spade {
namespace {

DepthEstimatorOptions SmallRandom() {
  DepthEstimatorOptions o;
  o.random_weights = true;
  o.preprocess.fixed_size = {112, 140};
  o.num_threads = 2;
  return o;
}

// One model for the whole binary: building it (random initialisation of 54 M parameters) dominates the run time.
DepthEstimator& SharedEstimator() {
  static DepthEstimator* estimator = [] {
    torch::manual_seed(0);
    return new DepthEstimator(SmallRandom());
  }();
  return *estimator;
}

double MaxRelativeDifference(const DepthMap& a, const DepthMap& b) {
  double worst = 0;
  for (size_t i = 0; i < a.depth_m.size(); ++i) {
    if (!a.valid[i] || !b.valid[i]) continue;
    worst = std::max(worst, std::abs(static_cast<double>(a.depth_m[i]) - b.depth_m[i]) / b.depth_m[i]);
  }
  return worst;
}

TEST(DepthEstimator, BatchEqualsFramesOneByOne) {
  DepthEstimator& estimator = SharedEstimator();
  EXPECT_TRUE(estimator.HasRefinement());
  EXPECT_NE(estimator.WeightsSummary().find("random weights"), std::string::npos);
  const BenchmarkInput a = SyntheticBenchmarkInput({120, 160}, 40, 1);
  BenchmarkInput b = SyntheticBenchmarkInput({90, 150}, 40, 2);  // another size: its own output resolution
  b.sparse.points.resize(1);                                       // one point: not an affine fit
  const auto batch = estimator.EstimateBatch({a.left, b.left}, {a.sparse, b.sparse});
  ASSERT_EQ(batch.size(), 2u);
  const DepthEstimate one_a = estimator.Estimate(a.left, a.sparse);
  const DepthEstimate one_b = estimator.Estimate(b.left, b.sparse);
  EXPECT_EQ(batch[0].depth.size, (ImageSize{120, 160}));
  EXPECT_EQ(batch[1].depth.size, (ImageSize{90, 150}));
  EXPECT_EQ(batch[0].network_inverse.size, (ImageSize{112, 140}));
  EXPECT_EQ(batch[0].depth.NumValid(), 120 * 160);
  // float32 batched vs single convolutions differ only by summation order (measured up to 6e-5 relative on
  // random weights, whose unnormalised activations amplify rounding): 5e-4.
  const double err_a = MaxRelativeDifference(batch[0].depth, one_a.depth);
  const double err_b = MaxRelativeDifference(batch[1].depth, one_b.depth);
  std::printf("batch vs single: max relative depth difference %.3g, %.3g\n", err_a, err_b);
  EXPECT_LT(err_a, 5e-4);
  EXPECT_LT(err_b, 5e-4);
  EXPECT_EQ(batch[0].alignment.mode, one_a.alignment.mode);
  EXPECT_EQ(batch[1].alignment.mode, one_b.alignment.mode);
  EXPECT_NE(batch[0].alignment.mode, batch[1].alignment.mode);  // fallback decided per element
  EXPECT_EQ(batch[0].sparse_pixels, one_a.sparse_pixels);
  EXPECT_GT(batch[0].timings.backbone_ms, 0.0);
  EXPECT_GT(batch[0].timings.refinement_ms, 0.0);
  EXPECT_EQ(batch[0].timings.total_ms, batch[1].timings.total_ms);  // the batch's timings
  EXPECT_GE(batch[0].timings.total_ms, batch[0].timings.backbone_ms + batch[0].timings.refinement_ms);
}

TEST(DepthEstimator, RejectsBadBatchesAndConflictingWeights) {
  DepthEstimator& estimator = SharedEstimator();
  const BenchmarkInput a = SyntheticBenchmarkInput({120, 160}, 10, 1);
  EXPECT_THROW(estimator.EstimateBatch({}, {}), Error);
  EXPECT_THROW(estimator.EstimateBatch({a.left, a.left}, {a.sparse}), Error);
  DepthEstimatorOptions o = SmallRandom();
  o.hashinit_table = "keys.tsv";
  EXPECT_THROW(o.Check(), Error);
  o.random_weights = false;
  EXPECT_THROW(DepthEstimator{o}, Error);  // the table does not exist: the error names it
}

}  // namespace
}  // namespace spade
