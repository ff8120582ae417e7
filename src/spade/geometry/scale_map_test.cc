#include "spade/geometry/scale_map.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include "spade/geometry/alignment.h"
#include "spade/geometry/test_helpers.h"

namespace spade {
namespace {

ScaleMap RandomScaleMap(int64_t b, int64_t h, int64_t w, double fraction) {
  ScaleMap m;
  m.valid = at::lt(at::rand({b, 1, h, w}), fraction);
  m.epsilon = at::where(m.valid, at::rand({b, 1, h, w}) * 0.4 + 0.8, at::ones({b, 1, h, w}));
  return m;
}

TEST(JointBilateralFilter, VectorisedMatchesPerPixelReference) {
  at::manual_seed(7);
  const ScaleMap m = RandomScaleMap(2, 23, 31, 0.1);
  // Guide spread comparable to σr = 0.001 so the range weights vary between ~0 and 1, plus a step edge.
  at::Tensor guide = at::rand({2, 1, 23, 31}) * 0.003 + 0.5;
  guide.narrow(3, 15, 16).add_(0.02);
  const at::Tensor fast = JointBilateralFilter(m, guide, {});
  const at::Tensor slow = JointBilateralFilterReference(m, guide, {});
  // float32 vs double accumulation of <= 25 terms: 1e-5 absolute on values near 1.
  EXPECT_LT((fast - slow).abs().max().item<float>(), 1e-5);
  // Pixels with no valid neighbour are exactly 1; some pixels must be filtered (not 1).
  EXPECT_GT(at::ne(fast, 1.0).sum().item<int64_t>(), 100);
  // Other window sizes and sigmas.
  ScaleMapOptions o;
  o.window_radius = 3;
  o.sigma_spatial_px = 1.3;
  o.sigma_range_inv = 0.01;
  EXPECT_LT((JointBilateralFilter(m, guide, o) - JointBilateralFilterReference(m, guide, o)).abs().max().item<float>(),
            1e-5);
}

// The CPU filter has two forms: over valid neighbours only (sparse maps, <= 5 % valid) and shifted maps (dense
// stereo points, a fully valid map). Both, with a zero radius, a non-contiguous guide and the ε == 1 convention,
// must give the reference's values.
TEST(JointBilateralFilter, SparseAndDenseMapsAndStridedGuideMatchReference) {
  at::manual_seed(11);
  for (const double fraction : {0.03, 0.6, 1.0}) {
    const ScaleMap m = RandomScaleMap(1, 34, 29, fraction);
    const at::Tensor guide = (at::rand({1, 1, 29, 34}) * 0.003 + 0.5).transpose(2, 3);  // strided [1, 1, 34, 29]
    ASSERT_FALSE(guide.is_contiguous());
    for (const int radius : {0, 2}) {
      ScaleMapOptions o;
      o.window_radius = radius;
      const at::Tensor fast = JointBilateralFilter(m, guide, o);
      EXPECT_LT((fast - JointBilateralFilterReference(m, guide, o)).abs().max().item<float>(), 1e-5)
          << "fraction " << fraction << " radius " << radius;
      EXPECT_GT(at::ne(fast, 1.0).sum().item<int64_t>(), 0);
      if (radius == 0) {  // each pixel alone
        EXPECT_LT((fast - m.epsilon).abs().max().item<float>(), 1e-6);
      }
    }
    ScaleMapOptions released;
    released.treat_one_as_empty = true;
    EXPECT_LT((JointBilateralFilter(m, guide, released) - JointBilateralFilterReference(m, guide, released))
                  .abs()
                  .max()
                  .item<float>(),
              1e-5);
  }
}

TEST(JointBilateralFilter, FlseaFixture) {
  SPADE_REQUIRE_SHARED();
  const at::Tensor ga = testing::LoadFixtureTensor("spade_ga_inv.npy");
  const at::Tensor sparse = testing::LoadFixtureTensor("spade_sparse_336x448.npy");
  const at::Tensor rel = testing::LoadFixtureTensor("spade_rel_depth.npy");
  const ScaleMap m = SparseScaleMap(ga, sparse, rel, {});
  EXPECT_EQ(m.valid.sum().item<int64_t>(), 398);
  const at::Tensor eps_ref = testing::LoadFixtureTensor("spade_scale_sparse.npy");
  EXPECT_TRUE(at::equal(m.epsilon, eps_ref)) << "max |diff| " << (m.epsilon - eps_ref).abs().max().item<float>();
  // No genuine ε == 1 here, so the validity mask and the released "ε != 1" convention agree.
  EXPECT_TRUE(at::equal(m.valid, at::ne(eps_ref, 1.0)));
  const at::Tensor jbf = JointBilateralFilter(m, ga, {});
  const at::Tensor jbf_ref = testing::LoadFixtureTensor("spade_scale_dense_jbf.npy");
  const float max_diff = (jbf - jbf_ref).abs().max().item<float>();
  EXPECT_LE(max_diff, 1e-6f);  // float32 sums of 25 weighted terms in another order: a few ulps of ~1
  RecordProperty("jbf_max_abs_diff", StrCat(max_diff));
  EXPECT_EQ(at::ne(jbf, 1.0).sum().item<int64_t>(), 3282);  // spade_ga.json n_jbf_pixels_not_one
  EXPECT_LT((JointBilateralFilterReference(m, ga, {}) - jbf_ref).abs().max().item<float>(), 1e-5);
}

TEST(JointBilateralFilter, GenuineUnitCorrectionIsKept) {
  // Two valid points in one window on a flat guide: one already agrees with z~ (ε = 1 exactly), one says 2.
  // The released code takes ε == 1 for "empty" and returns 2 between them; the validity mask averages.
  const at::Tensor guide = at::full({1, 1, 9, 9}, 0.5f);
  at::Tensor sparse = at::zeros({1, 1, 9, 9});
  sparse[0][0][4][3] = 2.0f;   // v = 0.5 = z~: ε = 1
  sparse[0][0][4][5] = 1.0f;   // v = 1: ε = 2
  const at::Tensor rel = at::full({1, 1, 9, 9}, 0.1f);
  const ScaleMap m = SparseScaleMap(guide, sparse, rel, {});
  EXPECT_EQ(m.valid.sum().item<int64_t>(), 2);
  EXPECT_EQ(m.epsilon[0][0][4][3].item<float>(), 1.0f);
  const float ours = JointBilateralFilter(m, guide, {})[0][0][4][4].item<float>();
  EXPECT_NEAR(ours, 1.5f, 1e-6);  // equal weights at dx = ±1
  ScaleMapOptions released;
  released.treat_one_as_empty = true;
  const float theirs = JointBilateralFilter(m, guide, released)[0][0][4][4].item<float>();
  EXPECT_NEAR(theirs, 2.0f, 1e-6);
}

TEST(ScaleMap, InvalidPointsAndZeroRelativeGetNoCorrection) {
  const at::Tensor ga = at::full({1, 1, 4, 4}, 0.25f);
  at::Tensor sparse = at::zeros({1, 1, 4, 4});
  at::Tensor rel = at::full({1, 1, 4, 4}, 0.1f);
  sparse[0][0][0][0] = 2.0f;   // valid
  sparse[0][0][1][1] = 20.0f;  // beyond 12 m
  sparse[0][0][2][2] = 3.0f;   // valid depth but z = 0
  rel[0][0][2][2] = 0.0f;
  const ScaleMap m = SparseScaleMap(ga, sparse, rel, {});
  EXPECT_EQ(m.valid.sum().item<int64_t>(), 1);
  EXPECT_FLOAT_EQ(m.epsilon[0][0][0][0].item<float>(), 2.0f);
  EXPECT_EQ(m.epsilon[0][0][1][1].item<float>(), 1.0f);
  EXPECT_EQ(m.epsilon[0][0][2][2].item<float>(), 1.0f);
  EXPECT_THROW(SparseScaleMap(ga, sparse.view({4, 4}), rel, {}), Error);
  ScaleMapOptions bad;
  bad.sigma_range_inv = 0;
  EXPECT_THROW(JointBilateralFilter(m, ga, bad), Error);
}

TEST(JointBilateralFilter, CudaMatchesCpu) {
  if (!at::hasCUDA()) GTEST_SKIP() << "CUDA not available";
  at::manual_seed(8);
  const ScaleMap m = RandomScaleMap(2, 40, 50, 0.05);
  const at::Tensor guide = at::rand({2, 1, 40, 50}) * 0.003 + 0.5;
  const ScaleMap g{m.epsilon.cuda(), m.valid.cuda()};
  const at::Tensor out = JointBilateralFilter(g, guide.cuda(), {});
  EXPECT_TRUE(out.is_cuda());
  EXPECT_LT((out.cpu() - JointBilateralFilter(m, guide, {})).abs().max().item<float>(), 1e-5);
}

}  // namespace
}  // namespace spade
