#include "spade/eval/confidence_metrics.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "spade/testing/testing.h"
#include "spade/util/check.h"

namespace spade {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

std::vector<double> UniformErrors(size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 2.0);
  std::vector<double> e(n);
  for (double& x : e) x = u(rng);
  return e;
}

TEST(ConfidenceMetrics, FractionsAreZeroToNinetyFivePercent) {
  const std::vector<double> f = ConfidenceOptions().Fractions();
  ASSERT_EQ(f.size(), 20u);
  EXPECT_EQ(f[0], 0.0);
  EXPECT_DOUBLE_EQ(f[1], 0.05);
  EXPECT_DOUBLE_EQ(f[19], 0.95);
  ConfidenceOptions bad;
  bad.num_fractions = 1;
  EXPECT_THROW(bad.Check(), Error);
}

TEST(ConfidenceMetrics, SigmaEqualToTheErrorIsTheOracle) {
  const std::vector<double> e = UniformErrors(1000, 1);
  const ConfidenceMetrics m = ComputeConfidenceMetrics(e, e);
  EXPECT_EQ(m.num_pixels, 1000);
  EXPECT_EQ(m.invalid_sigma_pixels, 0);
  ASSERT_EQ(m.curve_mae.size(), 20u);
  for (size_t k = 0; k < 20; ++k) {
    EXPECT_DOUBLE_EQ(m.curve_mae[k], m.oracle_mae[k]) << k;
    EXPECT_DOUBLE_EQ(m.curve_rmse[k], m.oracle_rmse[k]) << k;
  }
  EXPECT_NEAR(m.ause_mae, 0.0, 1e-12);
  EXPECT_NEAR(m.ause_rmse, 0.0, 1e-12);
  EXPECT_GT(m.ause_random_mae, 0.1);
  EXPECT_EQ(m.coverage_1sigma, 1.0);
  EXPECT_EQ(m.coverage_2sigma, 1.0);
  // The curves decrease as the largest errors go; at f = 0 every curve is the plain MAE.
  double mae = 0;
  for (double x : e) mae += x;
  mae /= 1000;
  EXPECT_NEAR(m.curve_mae[0], mae, 1e-12);
  EXPECT_NEAR(m.random_mae[0], mae, 1e-12);
  for (size_t k = 1; k < 20; ++k) EXPECT_LT(m.oracle_mae[k], m.oracle_mae[k - 1]);
}

// Errors 1, 2, 3, 4 with a constant σ and four fractions (0, 0.25, 0.5, 0.75: 4, 3, 2, 1 pixels kept).
TEST(ConfidenceMetrics, ConstantSigmaIsFlatAndItsAuseIsTheAreaToTheOracleByHand) {
  ConfidenceOptions o;
  o.num_fractions = 4;
  const ConfidenceMetrics m = ComputeConfidenceMetrics({3, 1, 4, 2}, {0.5, 0.5, 0.5, 0.5}, o);
  ASSERT_EQ(m.curve_mae.size(), 4u);
  for (size_t k = 0; k < 4; ++k) {
    EXPECT_DOUBLE_EQ(m.curve_mae[k], 2.5) << k;             // ties: the kept share of the sums, a flat curve
    EXPECT_DOUBLE_EQ(m.curve_rmse[k], std::sqrt(7.5)) << k;  // (1 + 4 + 9 + 16) / 4
  }
  const std::vector<double> oracle_mae = {2.5, 2.0, 1.5, 1.0};
  const std::vector<double> oracle_rmse = {std::sqrt(7.5), std::sqrt(14.0 / 3), std::sqrt(2.5), 1.0};
  for (size_t k = 0; k < 4; ++k) {
    EXPECT_DOUBLE_EQ(m.oracle_mae[k], oracle_mae[k]) << k;
    EXPECT_DOUBLE_EQ(m.oracle_rmse[k], oracle_rmse[k]) << k;
  }
  // d = 0, 0.5, 1, 1.5: 0.25 · (0.25 + 0.75 + 1.25).
  EXPECT_DOUBLE_EQ(m.ause_mae, 0.5625);
  double area_rmse = 0;
  for (size_t k = 0; k < 3; ++k) {
    area_rmse += 0.25 * ((std::sqrt(7.5) - oracle_rmse[k]) + (std::sqrt(7.5) - oracle_rmse[k + 1])) / 2;
  }
  EXPECT_DOUBLE_EQ(m.ause_rmse, area_rmse);
  EXPECT_EQ(m.coverage_1sigma, 0.0);   // every error exceeds σ = 0.5
  // only the error 1 is within 2σ
  EXPECT_EQ(m.coverage_2sigma, 0.25);
  // With the default fractions the flat curve stays at the full MAE, and a constant σ ranks no better than chance.
  const std::vector<double> e = UniformErrors(5000, 2);
  const ConfidenceMetrics flat = ComputeConfidenceMetrics(e, std::vector<double>(e.size(), 1.0));
  for (size_t k = 0; k < 20; ++k) EXPECT_NEAR(flat.curve_mae[k], flat.curve_mae[0], 1e-12) << k;
  EXPECT_NEAR(flat.ause_mae, flat.ause_random_mae, 0.05 * flat.ause_random_mae);
}

TEST(ConfidenceMetrics, AntiCorrelatedSigmaIsWorseThanRandomAndAGoodOneBetter) {
  const std::vector<double> e = UniformErrors(20000, 3);
  std::vector<double> anti(e.size()), noisy(e.size());
  std::mt19937 rng(4);
  std::normal_distribution<double> noise(0.0, 0.2);
  for (size_t i = 0; i < e.size(); ++i) {
    anti[i] = 1.0 / (e[i] + 0.01);
    noisy[i] = std::fabs(e[i] + noise(rng));
  }
  const ConfidenceMetrics bad = ComputeConfidenceMetrics(e, anti);
  EXPECT_GT(bad.ause_mae, 1.5 * bad.ause_random_mae);
  EXPECT_GT(bad.ause_rmse, 1.5 * bad.ause_random_rmse);
  EXPECT_GT(bad.curve_mae[19], bad.curve_mae[0]);  // removing the best pixels first raises the error
  const ConfidenceMetrics good = ComputeConfidenceMetrics(e, noisy);
  EXPECT_GT(good.ause_mae, 0.0);
  EXPECT_LT(good.ause_mae, 0.5 * good.ause_random_mae);
  // The random baseline is seeded: the same twice, another with another seed.
  EXPECT_EQ(ComputeConfidenceMetrics(e, noisy).random_mae, good.random_mae);
  ConfidenceOptions other;
  other.random_seed = 99;
  EXPECT_NE(ComputeConfidenceMetrics(e, noisy, other).random_mae, good.random_mae);
}

TEST(ConfidenceMetrics, GaussianErrorsWithTheirTrueSigmaCoverSixtyEightAndNinetyFivePercent) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> sigma_of(0.05, 1.0);
  std::normal_distribution<double> unit(0.0, 1.0);
  const size_t n = 200000;
  std::vector<double> e(n), s(n);
  for (size_t i = 0; i < n; ++i) {
    s[i] = sigma_of(rng);
    e[i] = std::fabs(s[i] * unit(rng));
  }
  const ConfidenceMetrics m = ComputeConfidenceMetrics(e, s);
  EXPECT_NEAR(m.coverage_1sigma, 0.6827, 0.01);
  EXPECT_NEAR(m.coverage_2sigma, 0.9545, 0.01);
  EXPECT_LT(m.ause_mae, m.ause_random_mae);  // a true σ of varying size ranks errors
  EXPECT_GT(m.ause_mae, 0.0);
}

TEST(ConfidenceMetrics, InvalidSigmaIsCountedAndLeftOut) {
  const ConfidenceMetrics m =
      ComputeConfidenceMetrics({1, 2, 3, 100, 100, 100}, {1, 2, 3, kNaN, kInf, -1.0});
  EXPECT_EQ(m.num_pixels, 3);
  EXPECT_EQ(m.invalid_sigma_pixels, 3);
  EXPECT_DOUBLE_EQ(m.curve_mae[0], 2.0);
  EXPECT_EQ(m.coverage_1sigma, 1.0);
  EXPECT_THROW(ComputeConfidenceMetrics({1, 2}, {kNaN, kNaN}), Error);
  EXPECT_THROW(ComputeConfidenceMetrics({1, 2}, {1}), Error);
  EXPECT_THROW(ComputeConfidenceMetrics({kNaN}, {1}), Error);
}

// A 20x30 frame: ground truth 0.5 .. 14.5 m (some invalid), predictions with noise (some NaN, below the floor or
// +inf), σ with some invalid values. Per range, the frame scores equal the vector scores over the pixels the depth
// metrics select, with the depth metrics' clamping.
TEST(ConfidenceMetrics, FrameScoresUseTheDepthMetricsPixelsAndClamping) {
  const ImageSize size{20, 30};
  DepthMap gt(size);
  ImageF pred(size, 1), sigma(size, 1);
  std::mt19937 rng(6);
  std::uniform_real_distribution<float> depth(0.5f, 14.5f), err(-0.5f, 0.5f), sig(0.05f, 0.6f);
  for (size_t i = 0; i < gt.depth_m.size(); ++i) {
    gt.depth_m[i] = depth(rng);
    gt.valid[i] = i % 17 != 0;
    pred.data[i] = gt.depth_m[i] + err(rng);
    sigma.data[i] = sig(rng);
    if (i % 23 == 0) pred.data[i] = std::numeric_limits<float>::quiet_NaN();
    if (i % 29 == 0) pred.data[i] = -1.0f;
    if (i % 31 == 0) pred.data[i] = std::numeric_limits<float>::infinity();
    if (i % 13 == 0) sigma.data[i] = std::numeric_limits<float>::quiet_NaN();
    if (i % 19 == 0) sigma.data[i] = -0.5f;
  }
  MetricsOptions mo;  // 10, 5, 2 m
  const FrameConfidence fc = ComputeFrameConfidence(gt, pred, sigma, mo, {}, "f");
  EXPECT_EQ(fc.id, "f");
  ASSERT_EQ(fc.ranges.size(), 3u);
  for (size_t ri = 0; ri < 3; ++ri) {
    const double r = mo.ranges_m[ri];
    std::vector<double> e, s;
    long long invalid = 0;
    for (size_t i = 0; i < gt.depth_m.size(); ++i) {
      const double g = gt.depth_m[i];
      if (!gt.valid[i] || !(g > 0.01 && g < r)) continue;
      double p = pred.data[i];
      if (p < 0.01) p = 0.01;
      if (std::isinf(p)) p = r;
      if (std::isnan(p)) p = 0.01;
      e.push_back(std::fabs(p - g));
      s.push_back(sigma.data[i]);
      invalid += !(std::isfinite(sigma.data[i]) && sigma.data[i] >= 0);
    }
    const ConfidenceMetrics want = ComputeConfidenceMetrics(e, s);
    const RangeConfidence& got = fc.ranges[ri];
    EXPECT_EQ(got.range_m, r);
    ASSERT_TRUE(got.evaluated);
    EXPECT_GT(invalid, 0);
    EXPECT_EQ(got.metrics.invalid_sigma_pixels, invalid) << r;
    EXPECT_EQ(got.metrics.num_pixels, want.num_pixels) << r;
    EXPECT_DOUBLE_EQ(got.metrics.coverage_1sigma, want.coverage_1sigma) << r;
    EXPECT_DOUBLE_EQ(got.metrics.coverage_2sigma, want.coverage_2sigma) << r;
    for (size_t k = 0; k < 20; ++k) {
      EXPECT_NEAR(got.metrics.curve_mae[k], want.curve_mae[k], 1e-12) << r << " " << k;
      EXPECT_NEAR(got.metrics.curve_rmse[k], want.curve_rmse[k], 1e-12) << r << " " << k;
      EXPECT_NEAR(got.metrics.oracle_mae[k], want.oracle_mae[k], 1e-12) << r << " " << k;
      EXPECT_NEAR(got.metrics.oracle_rmse[k], want.oracle_rmse[k], 1e-12) << r << " " << k;
    }
    EXPECT_NEAR(got.metrics.ause_mae, want.ause_mae, 1e-12);
    EXPECT_NEAR(got.metrics.ause_rmse, want.ause_rmse, 1e-12);
    // The widest range takes the same random order as the vector form (the same pixels in the same order).
    if (ri == 0) {
      EXPECT_NEAR(got.metrics.ause_random_mae, want.ause_random_mae, 1e-12);
    }
  }
  // A constant σ: every curve flat (ties share the cut).
  const FrameConfidence flat = ComputeFrameConfidence(gt, pred, ImageF(size, 1, 0.3f), mo);
  for (size_t k = 0; k < 20; ++k) {
    EXPECT_NEAR(flat.ranges[1].metrics.curve_mae[k], flat.ranges[1].metrics.curve_mae[0], 1e-12) << k;
  }
  // Outside every range cap: not evaluated.
  MetricsOptions near;
  near.ranges_m = {0.4};
  const FrameConfidence none = ComputeFrameConfidence(gt, pred, sigma, near);
  ASSERT_EQ(none.ranges.size(), 1u);
  EXPECT_FALSE(none.ranges[0].evaluated);
  EXPECT_EQ(none.ranges[0].metrics.invalid_sigma_pixels, 0);
  // Wrong sizes throw.
  EXPECT_THROW(ComputeFrameConfidence(gt, pred, ImageF(ImageSize{10, 15}, 1), mo), Error);
}

TEST(ConfidenceMetrics, ResizedSigmaSpreadsInvalidPixelsAndThePredictionMatchesTheMetrics) {
  const ImageSize coarse{4, 6}, fine{10, 16};
  DepthMap sigma(coarse), pred(coarse);
  for (int r = 0; r < coarse.height; ++r) {
    for (int c = 0; c < coarse.width; ++c) {
      sigma.Set(r, c, 0.1f * static_cast<float>(r + c));
      pred.Set(r, c, 1.0f + static_cast<float>(r) + 0.5f * static_cast<float>(c));
    }
  }
  sigma.valid[0] = 0;  // invalid: NaN, spread to its bilinear neighbours
  pred.valid[5] = 0;
  pred.depth_m[5] = std::numeric_limits<float>::infinity();  // beyond range: kept as +inf
  const ImageF s = SigmaAtSize(sigma, fine);
  EXPECT_EQ(s.size, fine);
  EXPECT_TRUE(std::isnan(s.data[0]));
  EXPECT_TRUE(std::isnan(s.data[1]));
  EXPECT_FALSE(std::isnan(s.data[fine.NumPixels() - 1]));
  EXPECT_NEAR(s.data[fine.NumPixels() - 1], 0.8f, 1e-6f);
  const ImageF p = ScoredPrediction(pred, fine);
  EXPECT_TRUE(std::isinf(p.data[15]));
  DepthMap gt(fine);
  for (size_t i = 0; i < gt.depth_m.size(); ++i) {
    gt.depth_m[i] = 1.0f + 0.05f * static_cast<float>(i);
    gt.valid[i] = 1;
  }
  const FrameMetrics a = ComputeFrameMetrics(gt, pred, MetricsOptions());
  const FrameMetrics b = ComputeFrameMetrics(gt, p, MetricsOptions());
  for (size_t r = 0; r < a.ranges.size(); ++r) {
    for (const MetricInfo& m : AllMetrics()) EXPECT_EQ(a.ranges[r].errors.*(m.field), b.ranges[r].errors.*(m.field));
  }
  EXPECT_THROW(SigmaAtSize(DepthMap(), fine), Error);
}

TEST(ConfidenceMetrics, AverageOverFramesIsPerFrameThenPointwise) {
  MetricsOptions mo;
  mo.ranges_m = {10.0};
  ConfidenceOptions o;
  o.num_fractions = 4;
  FrameConfidence a, b, no_sigma;
  a.id = "a";
  b.id = "b";
  no_sigma.id = "none";
  RangeConfidence ra{10.0, true, ComputeConfidenceMetrics({1, 2, 3, 4}, {1, 2, 3, 4}, o)};
  RangeConfidence rb{10.0, true, ComputeConfidenceMetrics({1, 1}, {0.5, 0.5}, o)};
  ra.metrics.invalid_sigma_pixels = 2;
  a.ranges = {ra};
  b.ranges = {rb};
  const std::vector<ConfidenceSummary> s = AverageConfidenceOverFrames({a, b, no_sigma}, mo, o);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s[0].frames, 2);
  EXPECT_EQ(s[0].mean.num_pixels, 6);
  EXPECT_EQ(s[0].mean.invalid_sigma_pixels, 2);
  for (size_t k = 0; k < 4; ++k) {
    EXPECT_DOUBLE_EQ(s[0].mean.curve_mae[k], (ra.metrics.curve_mae[k] + rb.metrics.curve_mae[k]) / 2);
    EXPECT_DOUBLE_EQ(s[0].mean.random_rmse[k], (ra.metrics.random_rmse[k] + rb.metrics.random_rmse[k]) / 2);
  }
  EXPECT_DOUBLE_EQ(s[0].mean.coverage_2sigma, (ra.metrics.coverage_2sigma + rb.metrics.coverage_2sigma) / 2);
  EXPECT_DOUBLE_EQ(s[0].mean.ause_random_mae, (ra.metrics.ause_random_mae + rb.metrics.ause_random_mae) / 2);
  const std::vector<ConfidenceSummary> empty = AverageConfidenceOverFrames({no_sigma}, mo, o);
  EXPECT_EQ(empty[0].frames, 0);
  EXPECT_TRUE(empty[0].mean.curve_mae.empty());
  a.ranges[0].range_m = 5.0;
  EXPECT_THROW(AverageConfidenceOverFrames({a}, mo, o), Error);
}

// A 600x1000 frame with three ranges: well under 100 ms in a release build (loose bound here: shared machines).
TEST(ConfidenceMetrics, AFullFrameIsFast) {
  const ImageSize size{600, 1000};
  DepthMap gt(size);
  ImageF pred(size, 1), sigma(size, 1);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> depth(0.2f, 12.0f), u(0.0f, 1.0f);
  for (size_t i = 0; i < gt.depth_m.size(); ++i) {
    gt.depth_m[i] = depth(rng);
    gt.valid[i] = 1;
    const float s = 0.02f + 0.1f * u(rng);
    sigma.data[i] = s;
    pred.data[i] = gt.depth_m[i] + s * (u(rng) - 0.5f) * 3.0f;
  }
  const auto t0 = std::chrono::steady_clock::now();
  const FrameConfidence fc = ComputeFrameConfidence(gt, pred, sigma, MetricsOptions());
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("600x1000 frame, 3 ranges: %.1f ms\n", ms);
  ASSERT_TRUE(fc.ranges[0].evaluated);
  EXPECT_LT(fc.ranges[0].metrics.ause_mae, fc.ranges[0].metrics.ause_random_mae);
  EXPECT_LT(ms, 1000.0);
}

}  // namespace
}  // namespace spade
