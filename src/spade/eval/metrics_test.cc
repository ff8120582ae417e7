#include "spade/eval/metrics.h"

#include <ATen/ATen.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>

#include "spade/eval/resize.h"
#include "spade/io/depth_io.h"
#include "spade/io/npy.h"
#include "spade/testing/testing.h"

namespace spade {
namespace {

const double kInf = std::numeric_limits<double>::infinity();

DepthMap Gt(std::vector<float> values, std::vector<std::uint8_t> valid = {}) {
  DepthMap m(ImageSize{1, static_cast<int>(values.size())});
  m.depth_m = values;
  m.valid = valid.empty() ? std::vector<std::uint8_t>(values.size(), 1) : valid;
  return m;
}

ImageF Pred(std::vector<float> values) {
  ImageF p(ImageSize{1, static_cast<int>(values.size())}, 1);
  p.data = values;
  return p;
}

TEST(Metrics, HandComputedFactorTwo) {
  // g = {1, 2}, p = {2, 1}: every error is computed by hand below.
  const DepthErrors e = ComputeDepthErrors({1, 2}, {2, 1});
  EXPECT_EQ(e.num_pixels, 2);
  EXPECT_DOUBLE_EQ(e.mae, 1.0);
  EXPECT_DOUBLE_EQ(e.rmse, 1.0);
  EXPECT_DOUBLE_EQ(e.abs_rel, 0.75);  // (1/1 + 1/2)/2
  EXPECT_DOUBLE_EQ(e.sq_rel, 0.75);   // (1/1 + 1/2)/2
  EXPECT_NEAR(e.rmse_log, std::log(2.0), 1e-15);
  EXPECT_NEAR(e.silog, std::log(2.0), 1e-15);  // α = 0
  EXPECT_NEAR(e.log10, std::log10(2.0), 1e-15);
  EXPECT_DOUBLE_EQ(e.imae, 0.5);      // |1 − 1/2|, |1/2 − 1|
  EXPECT_DOUBLE_EQ(e.irmse, 0.5);
  EXPECT_DOUBLE_EQ(e.iabs_rel, 0.75);  // (0.5/1 + 0.5/0.5)/2
  EXPECT_EQ(e.delta1, 0.0);           // ratio 2 fails 1.25, 1.5625 and 1.953125
  EXPECT_EQ(e.delta2, 0.0);
  EXPECT_EQ(e.delta3, 0.0);
  EXPECT_DOUBLE_EQ(e.mdae, 1.0);
  EXPECT_DOUBLE_EQ(e.p90, 1.0);
}

TEST(Metrics, SilogIgnoresAGlobalScale) {
  // p = 2g: the log ratio is constant, so SILog = 0 while RMSE_log = ln 2.
  const DepthErrors e = ComputeDepthErrors({1, 2, 4}, {2, 4, 8});
  EXPECT_NEAR(e.silog, 0.0, 1e-15);
  EXPECT_NEAR(e.rmse_log, std::log(2.0), 1e-15);
  EXPECT_NEAR(e.mae, 7.0 / 3.0, 1e-15);
}

TEST(Metrics, DeltasMedianAndPercentile) {
  // Ratios 1, 1.2, 1.5, 1.9 → δ1 = 2/4, δ2 = 3/4, δ3 = 4/4. Errors {0, .2, .5, .9}: median (0.2 + 0.5)/2;
  // P90 at position 0.9·3 = 2.7 → 0.5 + 0.7·(0.9 − 0.5) = 0.78.
  const DepthErrors e = ComputeDepthErrors({1, 1, 1, 1}, {1, 1.2, 1.5, 1.9});
  EXPECT_DOUBLE_EQ(e.delta1, 0.5);
  EXPECT_DOUBLE_EQ(e.delta2, 0.75);
  EXPECT_DOUBLE_EQ(e.delta3, 1.0);
  EXPECT_NEAR(e.mdae, 0.35, 1e-15);
  EXPECT_NEAR(e.p90, 0.78, 1e-15);
  EXPECT_NEAR(e.mae, 0.4, 1e-15);
  // Odd count: the middle element.
  EXPECT_DOUBLE_EQ(ComputeDepthErrors({1, 1, 1}, {1.5, 1.1, 3}).mdae, 0.5);
}

TEST(Metrics, PredictionClampingRules) {
  // p < 0.01 → 0.01 (−inf included), +inf → r, NaN → 0.01, no upper clip; g = 1 everywhere.
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  MetricsOptions options;
  options.ranges_m = {10, 5};
  const FrameMetrics f =
      ComputeFrameMetrics(Gt({1, 1, 1, 1, 1, 1}), Pred({0.001f, -inf, inf, nan, 1.0f, 30.0f}), options, "c");
  ASSERT_EQ(f.ranges.size(), 2u);
  ASSERT_TRUE(f.ranges[0].evaluated);
  EXPECT_EQ(f.ranges[0].errors.num_pixels, 6);
  // r = 10: errors 0.99, 0.99, 9, 0.99, 0, 29.
  EXPECT_NEAR(f.ranges[0].errors.mae, (0.99 * 3 + 9 + 29) / 6.0, 1e-12);
  // r = 5: +inf becomes 5 → error 4.
  EXPECT_NEAR(f.ranges[1].errors.mae, (0.99 * 3 + 4 + 29) / 6.0, 1e-12);
}

TEST(Metrics, GroundTruthMaskPerRange) {
  // Valid: gt.valid set and 0.01 < g < r. Values: 0.005 and 0.01 too small, 10 not < 10, the flagged-invalid
  // pixel ignored whatever it holds.
  const DepthMap gt = Gt({0.005f, 0.01f, 1.0f, 9.5f, 10.0f, 3.0f}, {1, 1, 1, 1, 1, 0});
  const ImageF pred = Pred({1, 1, 2, 9.5f, 1, 1});
  MetricsOptions options;
  options.ranges_m = {10, 5, 0.5};
  const FrameMetrics f = ComputeFrameMetrics(gt, pred, options);
  EXPECT_EQ(f.ranges[0].errors.num_pixels, 2);           // 1.0 and 9.5
  EXPECT_NEAR(f.ranges[0].errors.mae, 0.5, 1e-12);      // (1 + 0)/2
  EXPECT_EQ(f.ranges[1].errors.num_pixels, 1);           // 1.0 only
  EXPECT_NEAR(f.ranges[1].errors.mae, 1.0, 1e-12);
  EXPECT_FALSE(f.ranges[2].evaluated);                   // nothing in (0.01, 0.5)
}

TEST(Metrics, InvalidDepthMapPredictionCountsAsNaN) {
  DepthMap pred = Gt({2, 0}, {1, 0});
  MetricsOptions options;
  options.ranges_m = {10};
  const FrameMetrics f = ComputeFrameMetrics(Gt({1, 1}), pred, options);
  EXPECT_NEAR(f.ranges[0].errors.mae, (1.0 + 0.99) / 2.0, 1e-12);  // invalid → NaN → 0.01
}

// SPEC §7 on valid ground truth, for a raw map, for a prediction file as `spade eval --method files` reads it
// and for a DepthMap that keeps +inf: NaN → 0.01, +inf → r, −inf and negatives (< 0.01) → 0.01.
TEST(Metrics, NonFiniteAndNegativePredictionsFollowTheProtocolOnEveryPath) {
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<float> raw = {nan, inf, -inf, -3.0f, 2.2f};
  const DepthMap gt = Gt({1, 2, 1, 4, 2});
  MetricsOptions options;
  options.ranges_m = {10, 5};
  // By hand. r = 10: p = {0.01, 10, 0.01, 0.01, 2.2}, |p − g| = {0.99, 8, 0.99, 3.99, 0.2};
  //          r = 5:  p = {0.01, 5, 0.01, 0.01, 2.2},  |p − g| = {0.99, 3, 0.99, 3.99, 0.2}.
  const double mae10 = (0.99 + 8 + 0.99 + 3.99 + 0.2) / 5, mae5 = (0.99 + 3 + 0.99 + 3.99 + 0.2) / 5;
  const double rmse10 = std::sqrt((0.99 * 0.99 * 2 + 64 + 3.99 * 3.99 + 0.04) / 5);
  const double abs_rel10 = (0.99 + 8.0 / 2 + 0.99 + 3.99 / 4 + 0.2 / 2) / 5;
  const double imae10 = (99 + (0.5 - 0.1) + 99 + (100 - 0.25) + (0.5 - 1 / 2.2)) / 5;  // |1/g − 1/p|
  const double imae5 = (99 + (0.5 - 0.2) + 99 + (100 - 0.25) + (0.5 - 1 / 2.2)) / 5;
  auto expect_hand_values = [&](const FrameMetrics& f, const std::string& path) {
    SCOPED_TRACE(path);
    ASSERT_EQ(f.ranges.size(), 2u);
    ASSERT_TRUE(f.ranges[0].evaluated && f.ranges[1].evaluated);
    EXPECT_EQ(f.ranges[0].errors.num_pixels, 5);
    // float 2.2 is not exactly 2.2: 1e-6 covers it.
    EXPECT_NEAR(f.ranges[0].errors.mae, mae10, 1e-6);
    EXPECT_NEAR(f.ranges[0].errors.rmse, rmse10, 1e-6);
    EXPECT_NEAR(f.ranges[0].errors.abs_rel, abs_rel10, 1e-6);
    EXPECT_NEAR(f.ranges[0].errors.imae, imae10, 1e-6);
    EXPECT_NEAR(f.ranges[0].errors.delta1, 0.2, 1e-12);  // only 2.2 vs 2 (ratio 1.1)
    EXPECT_NEAR(f.ranges[1].errors.mae, mae5, 1e-6);
    EXPECT_NEAR(f.ranges[1].errors.imae, imae5, 1e-6);
  };
  expect_hand_values(ComputeFrameMetrics(gt, Pred(raw), options), "raw map");

  const std::string file = testing::TempDir() + "/pred.npy";
  WriteFloatMapNpy(file, ImageSize{1, 5}, raw);
  DepthReadOptions read;
  read.keep_positive_infinity = true;  // what `spade eval` sets for --method files
  const DepthMap from_file = ReadDepth(file, read);
  EXPECT_EQ(from_file.NumValid(), 1);
  expect_hand_values(ComputeFrameMetrics(gt, from_file, options), "prediction file");

  DepthMap built(ImageSize{1, 5});
  built.depth_m[1] = inf;  // invalid but +inf: beyond range
  built.Set(0, 4, 2.2f);
  expect_hand_values(ComputeFrameMetrics(gt, built, options), "DepthMap");

  // Read as ground truth is (default options), +inf is an ordinary invalid pixel holding 0.
  const DepthMap plain = ReadDepth(file);
  EXPECT_EQ(plain.depth_m[1], 0.0f);
  EXPECT_NEAR(ComputeFrameMetrics(gt, plain, options).ranges[0].errors.mae, (0.99 + 1.99 + 0.99 + 3.99 + 0.2) / 5,
              1e-6);
}

TEST(Metrics, AverageIsPerFrameThenOverFrames) {
  MetricsOptions options;
  options.ranges_m = {10, 2};
  // Frame a: one pixel error 1 (g = 1); frame b: errors 3 and 3 on g = 1.5 and 4 (the 4 only in range 10).
  const FrameMetrics a = ComputeFrameMetrics(Gt({1}), Pred({2}), options, "a");
  const FrameMetrics b = ComputeFrameMetrics(Gt({1.5f, 4}), Pred({4.5f, 7}), options, "b");
  const FrameMetrics c = ComputeFrameMetrics(Gt({5}), Pred({5}), options, "c");  // not in range 2
  ASSERT_FALSE(c.ranges[1].evaluated);
  const std::vector<RangeSummary> s = AverageOverFrames({a, b, c}, options);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].frames, 3);
  EXPECT_NEAR(s[0].mean.mae, (1.0 + 3.0 + 0.0) / 3.0, 1e-12);  // not (1 + 3 + 3 + 0)/4
  EXPECT_EQ(s[0].mean.num_pixels, 4);
  EXPECT_EQ(s[1].frames, 2);
  EXPECT_NEAR(s[1].mean.mae, (1.0 + 3.0) / 2.0, 1e-12);
}

TEST(Metrics, RejectsBadInput) {
  MetricsOptions bad;
  bad.ranges_m = {};
  EXPECT_THROW(bad.Check(), Error);
  bad.ranges_m = {0.005};
  EXPECT_THROW(bad.Check(), Error);
  EXPECT_THROW(ComputeDepthErrors({}, {}), Error);
  EXPECT_THROW(ComputeDepthErrors({1}, {1, 2}), Error);
  EXPECT_THROW(ComputeFrameMetrics(Gt({1}), ImageF(), MetricsOptions{}), Error);
  EXPECT_THROW(FindMetric("nope"), Error);
  EXPECT_EQ(FindMetric("silog").field, &DepthErrors::silog);
}

// ---- Parity with the authors' evaluation on the fixture frame (fixtures/metrics_case.json). ----

struct FixtureFrame {
  DepthMap gt;
  ImageF pred_336x448;
  nlohmann::json expected;
};

FixtureFrame LoadFixtureFrame() {
  FixtureFrame f;
  std::ifstream in(testing::FixturePath("metrics_case.json"));
  f.expected = nlohmann::json::parse(in);
  const std::string id = f.expected.at("frame").get<std::string>();
  f.gt = ReadDepth(testing::FlseaDir() + "/gt_depth/" + id + "_SeaErra_abs_depth.tif");
  const NpyArray metric = ReadNpy(testing::FixturePath("spade_metric.npy"));
  f.pred_336x448 = ImageF(ImageSize{336, 448}, 1);
  f.pred_336x448.data = metric.ToFloat32();
  return f;
}

// The reference's own upsampling (LibTorch's CPU kernel on a 1×1×H×W tensor), so that the metrics are
// compared on bit-identical inputs.
ImageF TorchUpsample(const ImageF& pred, ImageSize size) {
  at::Tensor t = at::from_blob(const_cast<float*>(pred.data.data()), {1, 1, pred.size.height, pred.size.width},
                               at::kFloat);
  at::Tensor up = at::upsample_bilinear2d(t, {size.height, size.width}, true).contiguous();
  ImageF out(size, 1);
  std::copy(up.data_ptr<float>(), up.data_ptr<float>() + out.data.size(), out.data.begin());
  return out;
}

const std::vector<std::pair<std::string, std::string>>& FixtureKeys() {
  // fixture key → our metric key
  static const std::vector<std::pair<std::string, std::string>> keys = {
      {"a1", "delta1"},   {"a2", "delta2"},         {"a3", "delta3"},   {"abs_rel", "abs_rel"},
      {"sq_rel", "sq_rel"}, {"rmse", "rmse"},       {"rmse_log", "rmse_log"}, {"log_10", "log10"},
      {"silog", "silog"}, {"mae", "mae"},           {"mdae", "mdae"},   {"p90", "p90"},
      {"iRMSE", "irmse"}, {"iMAE", "imae"},         {"iAbsRel", "iabs_rel"}};
  return keys;
}

// Largest relative difference between our metrics and one of the fixture's result sets.
double MaxRelativeError(const FrameMetrics& ours, const nlohmann::json& expected, const std::string& set,
                        std::string* worst) {
  double max_rel = 0;
  for (const RangeErrors& r : ours.ranges) {
    const nlohmann::json& e = expected.at("ranges").at(std::to_string(static_cast<int>(r.range_m)));
    EXPECT_EQ(r.errors.num_pixels, e.at("n_valid_pixels").get<long long>()) << "range " << r.range_m;
    for (const auto& [fixture_key, key] : FixtureKeys()) {
      const double want = e.at(set).at(fixture_key).get<double>();
      const double got = r.errors.*(FindMetric(key).field);
      const double rel = std::fabs(got - want) / std::max(std::fabs(want), 1e-300);
      if (rel > max_rel) {
        max_rel = rel;
        *worst = set + " range " + std::to_string(r.range_m) + " " + fixture_key;
      }
    }
  }
  return max_rel;
}

TEST(MetricsParity, AuthorsEvaluationOnFixtureFrame) {
  SPADE_REQUIRE_SHARED();
  const FixtureFrame f = LoadFixtureFrame();
  ASSERT_EQ(f.gt.size, (ImageSize{608, 968}));
  MetricsOptions options;  // ranges 10, 5, 2
  const FrameMetrics ours = ComputeFrameMetrics(f.gt, TorchUpsample(f.pred_336x448, f.gt.size), options, "fx");
  std::string worst;
  // float64: the same formulas in double on the same float32 inputs (differences are summation order only).
  const double rel64 = MaxRelativeError(ours, f.expected, "float64", &worst);
  EXPECT_LT(rel64, 1e-9) << worst;
  // authors_float32: NumPy float32 reductions, about 1e-7 relative rounding.
  const double rel32 = MaxRelativeError(ours, f.expected, "authors_float32", &worst);
  EXPECT_LT(rel32, 1e-5) << worst;
  std::printf("max relative error: float64 %.3g, authors_float32 %.3g\n", rel64, rel32);
}

TEST(MetricsParity, TensorFreeResizePathMatchesReference) {
  // The library path (ComputeFrameMetrics resizes with ResizeBilinearAlignCorners) differs from the reference
  // upsampling by float32 rounding only, which moves the means by far less than 1e-6 relative.
  SPADE_REQUIRE_SHARED();
  const FixtureFrame f = LoadFixtureFrame();
  const FrameMetrics ours = ComputeFrameMetrics(f.gt, f.pred_336x448, MetricsOptions{}, "fx");
  std::string worst;
  const double rel64 = MaxRelativeError(ours, f.expected, "float64", &worst);
  EXPECT_LT(rel64, 1e-6) << worst;
  std::printf("tensor-free resize path: max relative error vs float64 %.3g (%s)\n", rel64, worst.c_str());
}

}  // namespace
}  // namespace spade
