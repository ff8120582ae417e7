#include "spade/geometry/alignment.h"

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "spade/geometry/test_helpers.h"

namespace spade {
namespace {

nlohmann::json ReadJson(const std::string& name) {
  std::ifstream in(testing::FixturePath(name));
  return nlohmann::json::parse(in);
}

// Relative depth in [0.02, 0.08] and sparse points on `n` random pixels, depth 1/(s·z + t).
void SyntheticScene(int64_t n, double s, double t, at::Tensor* rel, at::Tensor* sparse, uint64_t seed) {
  at::manual_seed(seed);
  *rel = at::rand({1, 1, 40, 50}) * 0.06 + 0.02;
  *sparse = at::zeros_like(*rel);
  const at::Tensor idx = at::randperm(40 * 50).narrow(0, 0, n);
  const at::Tensor flat_rel = rel->view({-1}).index_select(0, idx);
  sparse->view({-1}).index_put_({idx}, 1.0 / (flat_rel * s + t));
}

TEST(GlobalAlignment, RecoversKnownScaleAndShift) {
  at::Tensor rel, sparse;
  SyntheticScene(300, 3.2, 0.45, &rel, &sparse, 1);
  std::vector<AlignmentResult> res;
  const at::Tensor out = GlobalAlign(rel, sparse, {}, &res);
  ASSERT_EQ(res.size(), 1u);
  EXPECT_EQ(res[0].mode, AlignmentMode::kAffine) << res[0].reason;
  EXPECT_EQ(res[0].points_used, 300);
  // float32 sums over 300 points: relative error of the solve about 1e-4 at most.
  EXPECT_NEAR(res[0].scale, 3.2, 3.2 * 2e-4);
  EXPECT_NEAR(res[0].shift, 0.45, 2e-4 * 3.2 * 0.08 + 1e-5);
  EXPECT_LT((out - (rel * 3.2 + 0.45)).abs().max().item<float>(), 1e-4);
}

// LibTorch's float32 sum depends on the intra-op thread count (the chunks are summed separately); the fixtures
// were made with 2 threads.
class ThreadCount {
 public:
  explicit ThreadCount(int n) : saved_(at::get_num_threads()) { at::set_num_threads(n); }
  ~ThreadCount() { at::set_num_threads(saved_); }

 private:
  int saved_;
};

TEST(GlobalAlignment, FlseaFixtureMatchesReference) {
  SPADE_REQUIRE_SHARED();
  const at::Tensor rel = testing::LoadFixtureTensor("spade_rel_depth.npy");
  const at::Tensor sparse = testing::LoadFixtureTensor("spade_sparse_336x448.npy");
  const at::Tensor expected = testing::LoadFixtureTensor("spade_ga_inv.npy");
  const nlohmann::json ref = ReadJson("spade_ga.json");
  auto field = [](const AlignmentResult& r, const std::string& key) {
    return key == "a00" ? r.a00 : key == "a01" ? r.a01 : key == "a11" ? r.a11 : key == "b0" ? r.b0 : key == "b1" ? r.b1 : r.det;
  };
  {
    // Same thread count as the reference run: bit-exact float32 sums, solve and output.
    ThreadCount threads(2);
    std::vector<AlignmentResult> res;
    const at::Tensor out = GlobalAlign(rel, sparse, {}, &res);
    const AlignmentResult& r = res.at(0);
    EXPECT_EQ(r.mode, AlignmentMode::kAffine) << r.reason;
    EXPECT_EQ(r.points_used, ref["n_valid"].get<long long>());
    EXPECT_EQ(r.rejected_range, 0);
    EXPECT_EQ(r.rejected_zero_relative, 0);
    for (const char* key : {"a00", "a01", "a11", "b0", "b1", "det"}) {
      EXPECT_EQ(field(r, key), ref[key].get<double>()) << key;
    }
    EXPECT_EQ(r.scale, ref["scale"].get<double>());
    EXPECT_EQ(r.shift, ref["shift"].get<double>());
    EXPECT_EQ((out - expected).abs().max().item<float>(), 0.0f);
  }
  {
    // One thread: the sums differ by an ulp or so, amplified by the cancellation in det (a00·a11 ≈ 332 vs
    // det ≈ 7): relative 2e-5 on the scale, 5e-6 absolute on z~.
    ThreadCount threads(1);
    std::vector<AlignmentResult> res;
    const at::Tensor out = GlobalAlign(rel, sparse, {}, &res);
    const AlignmentResult& r = res.at(0);
    for (const char* key : {"a00", "a01", "a11", "b0", "b1"}) {
      EXPECT_NEAR(field(r, key), ref[key].get<double>(), std::abs(ref[key].get<double>()) * 3e-7) << key;
    }
    EXPECT_NEAR(r.scale, ref["scale"].get<double>(), 3.13 * 3e-5);
    EXPECT_NEAR(r.shift, ref["shift"].get<double>(), 3e-5);
    const float max_diff = (out - expected).abs().max().item<float>();
    EXPECT_LE(max_diff, 1e-5f);
    RecordProperty("ga_inv_max_abs_diff_1thread", StrCat(max_diff));
  }
}

TEST(GlobalAlignment, NegativeScaleFallsBackToScaleOnly) {
  SPADE_REQUIRE_SHARED();
  const at::Tensor rel = testing::LoadFixtureTensor("spade_rel_depth.npy");
  const at::Tensor base = testing::LoadFixtureTensor("spade_sparse_336x448.npy");
  const nlohmann::json ref = ReadJson("ga_negative_case.json");
  // Build the sparse input exactly as the fixture's "construction" says and check it against the stored map.
  const at::Tensor valid = at::logical_and(at::gt(base, 0.1), at::lt(base, 12.0));
  const at::Tensor zsel = rel.masked_select(valid);
  const double zmin = zsel.min().item<float>(), zmax = zsel.max().item<float>();
  EXPECT_DOUBLE_EQ(zmin, ref["rmin"].get<double>());
  EXPECT_DOUBLE_EQ(zmax, ref["rmax"].get<double>());
  const at::Tensor inv = 1.0 - 0.875 * (rel.to(at::kDouble) - zmin) / (zmax - zmin);
  const at::Tensor built = at::where(valid, (1.0 / inv).to(at::kFloat), at::zeros_like(rel));
  const at::Tensor stored = testing::LoadFixtureTensor("spade_sparse_negative_336x448.npy");
  EXPECT_TRUE(at::equal(built, stored));

  ThreadCount threads(2);
  std::vector<AlignmentResult> res;
  const at::Tensor out = GlobalAlign(rel, stored, {}, &res);
  const AlignmentResult& r = res.at(0);
  EXPECT_EQ(r.mode, AlignmentMode::kScaleOnly) << r.reason;
  EXPECT_EQ(r.scale_full, ref["scale_full"].get<double>());
  EXPECT_EQ(r.shift_full, ref["shift_full"].get<double>());
  EXPECT_EQ(r.scale, ref["scale"].get<double>());
  EXPECT_EQ(r.shift, 0.0);
  const auto& stats = ref["ga_out"];
  EXPECT_NEAR(out.mean().item<double>(), stats["mean"].get<double>(), 1e-6);
  EXPECT_NEAR(out.to(at::kDouble).std().item<double>(), stats["std"].get<double>(), 1e-6);
  EXPECT_NEAR(out.min().item<float>(), stats["min"].get<double>(), 1e-6);
  EXPECT_NEAR(out.max().item<float>(), stats["max"].get<double>(), 1e-6);
  for (int i = 0; i < 8; ++i) {
    EXPECT_NEAR(out.view({-1})[i].item<float>(), stats["first8"][i].get<double>(), 1e-6) << i;
  }
}

TEST(GlobalAlignment, FallbackIsDecidedPerBatchElement) {
  at::Tensor rel, pos, neg;
  SyntheticScene(200, 2.5, 0.3, &rel, &pos, 2);
  // Second element: inverse depth decreasing with z (negative full-solve scale).
  neg = at::where(at::gt(pos, 0), 1.0 / (1.2 - rel * 10.0), at::zeros_like(pos));
  const at::Tensor rel2 = at::cat({rel, rel});
  const at::Tensor sparse2 = at::cat({pos, neg});
  std::vector<AlignmentResult> res;
  const at::Tensor out = GlobalAlign(rel2, sparse2, {}, &res);
  ASSERT_EQ(res.size(), 2u);
  EXPECT_EQ(res[0].mode, AlignmentMode::kAffine);
  EXPECT_EQ(res[1].mode, AlignmentMode::kScaleOnly);
  EXPECT_LT(res[1].scale_full, 0);
  EXPECT_GT(res[1].scale, 0);
  std::vector<AlignmentResult> single;
  EXPECT_TRUE(at::equal(out[0], GlobalAlign(rel, pos, {}, &single)[0]));
  EXPECT_DOUBLE_EQ(single[0].scale, res[0].scale);
  EXPECT_TRUE(at::equal(out[1], GlobalAlign(rel, neg, {}, &single)[0]));
  EXPECT_DOUBLE_EQ(single[0].scale, res[1].scale);
}

TEST(GlobalAlignment, ZeroOneTwoPoints) {
  const at::Tensor rel = at::rand({1, 1, 8, 8}) * 0.05 + 0.02;
  at::Tensor sparse = at::zeros_like(rel);
  std::vector<AlignmentResult> res;
  // 0 points (one out of range): degenerate, scale 1, shift 0, finite output = clamp(z).
  sparse[0][0][0][0] = 15.0f;
  at::Tensor out = GlobalAlign(rel, sparse, {}, &res);
  EXPECT_EQ(res[0].mode, AlignmentMode::kDegenerate);
  EXPECT_EQ(res[0].rejected_range, 1);
  EXPECT_EQ(res[0].scale, 1.0);
  EXPECT_TRUE(at::isfinite(out).all().item<bool>());
  EXPECT_TRUE(at::allclose(out, at::clamp(rel, 1.0 / 12, 10.0)));
  // 1 point: scale only, the point is reproduced exactly (to float32).
  sparse[0][0][0][0] = 0.0f;
  sparse[0][0][2][3] = 2.0f;
  out = GlobalAlign(rel, sparse, {}, &res);
  EXPECT_EQ(res[0].mode, AlignmentMode::kScaleOnly) << res[0].reason;
  EXPECT_NEAR(out[0][0][2][3].item<float>(), 0.5f, 1e-6);
  // 2 points at different z (inverse depth increasing with z): affine through both, s = 25, t = -0.25.
  rel[0][0][2][3] = 0.03f;
  rel[0][0][5][1] = 0.02f;
  sparse[0][0][5][1] = 4.0f;
  out = GlobalAlign(rel, sparse, {}, &res);
  EXPECT_EQ(res[0].mode, AlignmentMode::kAffine) << res[0].reason;
  EXPECT_NEAR(res[0].scale, 25.0, 25.0 * 1e-4);
  EXPECT_NEAR(res[0].shift, -0.25, 1e-4);
  EXPECT_NEAR(out[0][0][2][3].item<float>(), 0.5f, 1e-5);
  EXPECT_NEAR(out[0][0][5][1].item<float>(), 0.25f, 1e-5);
  // Paper rule: at least 3 points, else scale only.
  GlobalAlignmentOptions paper;
  paper.min_points = 3;
  GlobalAlign(rel, sparse, paper, &res);
  EXPECT_EQ(res[0].mode, AlignmentMode::kScaleOnly);
  // Many points, all at one relative depth: scale only, no NaN.
  const at::Tensor flat = at::full({1, 1, 8, 8}, 0.05f);
  const at::Tensor many = at::full({1, 1, 8, 8}, 3.0f);
  out = GlobalAlign(flat, many, {}, &res);
  EXPECT_EQ(res[0].mode, AlignmentMode::kScaleOnly) << res[0].reason;
  EXPECT_NEAR(out.max().item<float>(), 1.0f / 3, 1e-6);
  // Valid points all with z = 0: degenerate.
  out = GlobalAlign(at::zeros_like(flat), many, {}, &res);
  EXPECT_EQ(res[0].mode, AlignmentMode::kDegenerate);
  EXPECT_EQ(res[0].points_used, 64);
  EXPECT_EQ(res[0].rejected_zero_relative, 64);
  EXPECT_TRUE(at::isfinite(out).all().item<bool>());
}

TEST(GlobalAlignment, RejectsBadInput) {
  const at::Tensor rel = at::rand({1, 1, 4, 4});
  EXPECT_THROW(GlobalAlign(rel, at::zeros({1, 1, 4, 5}), {}, nullptr), Error);
  EXPECT_THROW(GlobalAlign(rel.view({4, 4}), at::zeros({4, 4}), {}, nullptr), Error);
  at::Tensor nan_rel = rel.clone();
  nan_rel[0][0][1][1] = NAN;
  EXPECT_THROW(GlobalAlign(nan_rel, at::zeros_like(rel), {}, nullptr), Error);
  GlobalAlignmentOptions bad;
  bad.max_depth_m = 0.05;
  EXPECT_THROW(GlobalAlign(rel, at::zeros_like(rel), bad, nullptr), Error);
  // Non-float dtypes are accepted and computed in float32.
  std::vector<AlignmentResult> res;
  const at::Tensor out = GlobalAlign(rel.to(at::kDouble), at::full({1, 1, 4, 4}, 2.0, at::kDouble), {}, &res);
  EXPECT_EQ(out.scalar_type(), at::kFloat);
}

TEST(GlobalAlignment, RobustVariantSurvivesGrossOutliers) {
  at::Tensor rel, sparse;
  SyntheticScene(400, 3.0, 0.4, &rel, &sparse, 3);
  // 20 % of the points get a gross error (stereo mismatches): depth replaced by a random 0.5 .. 10 m.
  const at::Tensor idx = at::nonzero(sparse.view({-1})).view({-1});
  const at::Tensor bad = idx.narrow(0, 0, 80);
  sparse.view({-1}).index_put_({bad}, at::rand({80}) * 9.5 + 0.5);
  std::vector<AlignmentResult> plain, robust;
  GlobalAlign(rel, sparse, {}, &plain);
  GlobalAlignmentOptions opts;
  opts.robust.enabled = true;
  GlobalAlign(rel, sparse, opts, &robust);
  EXPECT_GT(std::abs(plain[0].scale - 3.0) / 3.0, 0.05) << "plain LS unexpectedly unaffected";
  EXPECT_EQ(robust[0].mode, AlignmentMode::kAffine) << robust[0].reason;
  EXPECT_NEAR(robust[0].scale, 3.0, 3.0 * 1e-3);
  EXPECT_NEAR(robust[0].shift, 0.4, 1e-3);
  EXPECT_GE(robust[0].robust_outliers, 70);
  EXPECT_LE(robust[0].robust_outliers, 80);
  // Deterministic for a given seed.
  std::vector<AlignmentResult> again;
  GlobalAlign(rel, sparse, opts, &again);
  EXPECT_EQ(again[0].scale, robust[0].scale);
}

TEST(LaserAlignment, SyntheticTiltedPlane) {
  // Relative depth z = k / D with an unknown k; a tilted plane, so the two spots have different depths.
  const double k = 0.37, cx = 223.5;
  const int64_t h = 336, w = 448;
  std::vector<float> zs(h * w);
  auto depth_at = [](int64_t c) { return 1.5 + 0.004 * c; };  // metres
  for (int64_t r = 0; r < h; ++r)
    for (int64_t c = 0; c < w; ++c) zs[r * w + c] = static_cast<float>(k / depth_at(c));
  const at::Tensor rel = at::from_blob(zs.data(), {1, 1, h, w}, at::kFloat).clone();
  // Spots at pixel centres of columns c1 < c2; the focal length that makes them exactly 0.10 m apart laterally.
  const int64_t c1 = 180, c2 = 260;
  const double d1 = depth_at(c1), d2 = depth_at(c2);
  const double fx = ((c2 - cx) * d2 - (c1 - cx) * d1) / 0.10;
  LaserSpots spots{c2 + 0.5, 168.5, c1 + 0.5, 168.5};  // given in either order
  const AlignmentResult r = FitLaserScale(rel, spots, fx, cx, {});
  EXPECT_EQ(r.mode, AlignmentMode::kLaser) << r.reason;
  const double z1 = static_cast<float>(k / d1), z2 = static_cast<float>(k / d2);
  const double expected = ((c2 - cx) / (fx * z2) - (c1 - cx) / (fx * z1)) / 0.10;
  EXPECT_NEAR(r.scale, expected, 1e-12 * expected);
  EXPECT_NEAR(r.scale, 1.0 / k, 1e-6 / k);  // metric depth 1/(s·z) = D
  std::vector<AlignmentResult> res;
  const at::Tensor out = LaserAlign(rel, {spots}, fx, cx, {}, {}, &res);
  EXPECT_NEAR(1.0 / out[0][0][10][c1].item<float>(), d1, 1e-5);
  EXPECT_EQ(r.reason.find("beyond"), std::string::npos);
  // With a shorter trusted range the result is flagged.
  LaserAlignmentOptions short_range;
  short_range.max_depth_m = 2.0;
  EXPECT_NE(FitLaserScale(rel, spots, fx, cx, short_range).reason.find("beyond"), std::string::npos);
  EXPECT_THROW(FitLaserScale(rel, spots, -fx, cx, {}), Error);
  // A spot with relative depth 0 → degenerate, no NaN.
  at::Tensor holed = rel.clone();
  holed[0][0][168][c1] = 0.0f;
  const AlignmentResult bad = FitLaserScale(holed, spots, fx, cx, {});
  EXPECT_EQ(bad.mode, AlignmentMode::kDegenerate);
  EXPECT_EQ(bad.scale, 1.0);
}

TEST(GlobalAlignment, CudaMatchesCpu) {
  if (!at::hasCUDA()) GTEST_SKIP() << "CUDA not available";
  at::Tensor rel, sparse;
  SyntheticScene(300, 3.2, 0.45, &rel, &sparse, 4);
  std::vector<AlignmentResult> cpu, gpu;
  const at::Tensor a = GlobalAlign(rel, sparse, {}, &cpu);
  const at::Tensor b = GlobalAlign(rel.cuda(), sparse.cuda(), {}, &gpu);
  EXPECT_TRUE(b.is_cuda());
  EXPECT_NEAR(gpu[0].scale, cpu[0].scale, 1e-5 * cpu[0].scale);
  EXPECT_LT((a - b.cpu()).abs().max().item<float>(), 1e-5);
}

}  // namespace
}  // namespace spade
