#include "spade/train/losses.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <limits>
#include <vector>

#include "spade/util/check.h"

namespace spade {
namespace {

at::Tensor Map(int h, int w, const std::vector<float>& v) {
  return torch::tensor(v, torch::kFloat).reshape({1, 1, h, w});
}
at::Tensor Mask(int h, int w, const std::vector<int>& v) {
  std::vector<float> f(v.begin(), v.end());
  return Map(h, w, f).to(torch::kBool);
}
LossOptions Unscaled() {
  LossOptions o;
  o.inverse_scale = 1.0;
  return o;
}

TEST(Losses, RmseOnAHandComputedCase) {
  const at::Tensor pred = Map(2, 2, {1, 2, 3, 4});
  const at::Tensor gt = Map(2, 2, {2, 2, 2, 2});
  // d = (-1, 0, 1, 2): mean d² = 1.5.
  EXPECT_NEAR(RmseLoss(pred, gt, Mask(2, 2, {1, 1, 1, 1}), Unscaled()).item<double>(), std::sqrt(1.5), 1e-6);
  // Last pixel masked out: mean d² = 2/3.
  EXPECT_NEAR(RmseLoss(pred, gt, Mask(2, 2, {1, 1, 1, 0}), Unscaled()).item<double>(), std::sqrt(2.0 / 3), 1e-6);
  // The default scale of 100 scales RMSE linearly.
  EXPECT_NEAR(RmseLoss(pred / 100, gt / 100, Mask(2, 2, {1, 1, 1, 1})).item<double>(), std::sqrt(1.5), 1e-5);
}

TEST(Losses, SilogOnAHandComputedCaseWithBothLambdas) {
  const at::Tensor pred = Map(1, 3, {1, 2, 4});
  const at::Tensor gt = Map(1, 3, {2, 2, 2});
  const double g[3] = {std::log(0.5), 0.0, std::log(2.0)};
  const double mg = (g[0] + g[1] + g[2]) / 3, mg2 = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]) / 3;
  LossOptions o = Unscaled();
  EXPECT_NEAR(SilogLoss(pred, gt, Mask(1, 3, {1, 1, 1}), o).item<double>(), 10 * std::sqrt(mg2 - 0.85 * mg * mg),
              1e-5);
  // A shifted pair: g = (ln 0.5, ln 1.5): mean g ≠ 0 so λ matters.
  const at::Tensor pred2 = Map(1, 2, {1, 3});
  const double h[2] = {std::log(0.5), std::log(1.5)};
  const double mh = (h[0] + h[1]) / 2, mh2 = (h[0] * h[0] + h[1] * h[1]) / 2;
  EXPECT_NEAR(SilogLoss(pred2, Map(1, 2, {2, 2}), Mask(1, 2, {1, 1}), o).item<double>(),
              10 * std::sqrt(mh2 - 0.85 * mh * mh), 1e-5);
  o.silog_lambda = 0.15;  // the development code's variant
  EXPECT_NEAR(SilogLoss(pred2, Map(1, 2, {2, 2}), Mask(1, 2, {1, 1}), o).item<double>(),
              10 * std::sqrt(mh2 - 0.15 * mh * mh), 1e-5);
  // Scale invariance of the log: the 100x pre-scaling leaves SiLog unchanged.
  EXPECT_NEAR(SilogLoss(pred2 / 100, Map(1, 2, {0.02f, 0.02f}), Mask(1, 2, {1, 1})).item<double>(),
              10 * std::sqrt(mh2 - 0.85 * mh * mh), 1e-4);
}

TEST(Losses, GradientLossOnAHandComputedCase) {
  // R = gt − pred = [[1, 0], [-1, -2]]: |∂x| = 1, 1 (mean 1); |∂y| = 2, 2 (mean 2).
  const at::Tensor pred = Map(2, 2, {1, 2, 3, 4});
  const at::Tensor gt = Map(2, 2, {2, 2, 2, 2});
  LossOptions o = Unscaled();
  o.grad_scales = 1;
  EXPECT_NEAR(GradientLoss(pred, gt, Mask(2, 2, {1, 1, 1, 1}), o).item<double>(), 3.0, 1e-6);
  // K = 3: the pooled 1x1 scale has no pair and the third cannot be pooled: (3 + 0 + 0) / 3.
  o.grad_scales = 3;
  EXPECT_NEAR(GradientLoss(pred, gt, Mask(2, 2, {1, 1, 1, 1}), o).item<double>(), 1.0, 1e-6);
  // Pixel (1, 1) invalid: only the pair (0,0)-(0,1) in x (|0 − 1| = 1) and (0,0)-(1,0) in y (|-1 − 1| = 2).
  o.grad_scales = 1;
  EXPECT_NEAR(GradientLoss(pred, gt, Mask(2, 2, {1, 1, 1, 0}), o).item<double>(), 3.0, 1e-6);
  // Pixel (0, 0) invalid: x pair on row 1 (1), y pair on column 1 (2).
  EXPECT_NEAR(GradientLoss(pred, gt, Mask(2, 2, {0, 1, 1, 1}), o).item<double>(), 3.0, 1e-6);
  // Pixel (0, 1) invalid: x pair on row 1 (|-2+1| = 1), y pair on column 0 (2).
  const at::Tensor pred2 = Map(2, 2, {1, 7, 3, 4});
  EXPECT_NEAR(GradientLoss(pred2, gt, Mask(2, 2, {1, 0, 1, 1}), o).item<double>(), 3.0, 1e-6);
}

// An independent double-precision reference of the multi-scale gradient loss (loops, no tensors).
double ReferenceGradLoss(std::vector<double> r, std::vector<int> m, int h, int w, int k_scales) {
  double total = 0;
  for (int k = 0; k < k_scales; ++k) {
    if (k > 0) {
      if (h < 2 || w < 2) break;
      const int h2 = h / 2, w2 = w / 2;
      std::vector<double> r2(h2 * w2);
      std::vector<int> m2(h2 * w2);
      for (int i = 0; i < h2; ++i)
        for (int j = 0; j < w2; ++j) {
          double s = 0;
          int all = 1;
          for (int a = 0; a < 2; ++a)
            for (int b = 0; b < 2; ++b) {
              s += r[(2 * i + a) * w + 2 * j + b];
              all &= m[(2 * i + a) * w + 2 * j + b];
            }
          r2[i * w2 + j] = s / 4;
          m2[i * w2 + j] = all;
        }
      r = r2, m = m2, h = h2, w = w2;
    }
    double sx = 0, sy = 0;
    int nx = 0, ny = 0;
    for (int i = 0; i < h; ++i)
      for (int j = 0; j < w; ++j) {
        if (j + 1 < w && m[i * w + j] && m[i * w + j + 1]) sx += std::abs(r[i * w + j + 1] - r[i * w + j]), ++nx;
        if (i + 1 < h && m[i * w + j] && m[(i + 1) * w + j]) sy += std::abs(r[(i + 1) * w + j] - r[i * w + j]), ++ny;
      }
    total += (nx ? sx / nx : 0) + (ny ? sy / ny : 0);
  }
  return total / k_scales;
}

TEST(Losses, GradientLossMatchesALoopReferenceWithHolesAndOddSizes) {
  torch::manual_seed(3);
  const int h = 13, w = 18;
  const at::Tensor pred = torch::rand({1, 1, h, w}) + 0.1;
  const at::Tensor gt = torch::rand({1, 1, h, w}) + 0.1;
  const at::Tensor valid = torch::rand({1, 1, h, w}) > 0.15;
  std::vector<double> r(h * w);
  std::vector<int> m(h * w);
  for (int i = 0; i < h * w; ++i) {
    m[i] = valid.flatten()[i].item<bool>();
    r[i] = m[i] ? 100.0 * (gt.flatten()[i].item<double>() - pred.flatten()[i].item<double>()) : 0.0;
  }
  const double expected = ReferenceGradLoss(r, m, h, w, 3);
  EXPECT_GT(expected, 1.0);
  EXPECT_NEAR(GradientLoss(pred, gt, valid).item<double>(), expected, 1e-4 * expected);
}

TEST(Losses, TotalIsTheWeightedSum) {
  torch::manual_seed(4);
  const at::Tensor pred = torch::rand({2, 1, 8, 10}) + 0.1;
  const at::Tensor gt = torch::rand({2, 1, 8, 10}) + 0.1;
  const at::Tensor valid = torch::rand({2, 1, 8, 10}) > 0.2;
  const LossTerms t = SpadeLoss(pred, gt, valid);
  EXPECT_NEAR(t.total.item<double>(),
              t.rmse.item<double>() + t.silog.item<double>() + 0.5 * t.grad.item<double>(), 1e-4);
  EXPECT_NEAR(t.rmse.item<double>(), RmseLoss(pred, gt, valid).item<double>(), 1e-6);
  LossOptions o;
  o.rmse_weight = 2, o.silog_weight = 0, o.grad_weight = 1;
  const LossTerms u = SpadeLoss(pred, gt, valid, o);
  EXPECT_NEAR(u.total.item<double>(), 2 * u.rmse.item<double>() + u.grad.item<double>(), 1e-4);
}

TEST(Losses, EmptyMaskGivesZeroAndZeroGradient) {
  const at::Tensor pred = (torch::rand({1, 1, 6, 6}) + 0.1).requires_grad_(true);
  const at::Tensor gt = torch::zeros({1, 1, 6, 6});  // invalid ground truth: inverse 0, log would be -inf
  const LossTerms t = SpadeLoss(pred, gt, torch::zeros({1, 1, 6, 6}, torch::kBool));
  EXPECT_EQ(t.total.item<double>(), 0.0);
  EXPECT_EQ(t.rmse.item<double>(), 0.0);
  EXPECT_EQ(t.silog.item<double>(), 0.0);
  EXPECT_EQ(t.grad.item<double>(), 0.0);
  t.total.backward();
  ASSERT_TRUE(pred.grad().defined());
  EXPECT_TRUE(torch::isfinite(pred.grad()).all().item<bool>());
  EXPECT_EQ(pred.grad().abs().sum().item<double>(), 0.0);
}

TEST(Losses, PerfectPredictionHasFiniteGradientAndInvalidPixelsAreIgnored) {
  const at::Tensor gt = torch::rand({1, 1, 6, 6}) + 0.1;
  at::Tensor valid = torch::ones({1, 1, 6, 6}, torch::kBool);
  valid.index_put_({0, 0, 2, 3}, false);
  at::Tensor init = gt.clone();
  init.index_put_({0, 0, 2, 3}, std::numeric_limits<float>::quiet_NaN());
  const at::Tensor pred = init.requires_grad_(true);
  at::Tensor gt_bad = gt.clone();
  gt_bad.index_put_({0, 0, 2, 3}, std::numeric_limits<float>::infinity());
  const LossTerms t = SpadeLoss(pred, gt_bad, valid);
  EXPECT_LT(t.total.item<double>(), 1e-2);  // only the sqrt floors remain (sqrt(1e-8)·(1 + 10))
  t.total.backward();
  EXPECT_TRUE(torch::isfinite(pred.grad()).all().item<bool>());
  EXPECT_EQ(pred.grad()[0][0][2][3].item<double>(), 0.0);
}

TEST(Losses, GradientPointsDownhill) {
  torch::manual_seed(6);
  const at::Tensor gt = torch::rand({1, 1, 8, 8}) + 0.2;
  at::Tensor pred = (gt * 1.3 + 0.05).detach().requires_grad_(true);
  const at::Tensor valid = torch::ones({1, 1, 8, 8}, torch::kBool);
  const double before = SpadeLoss(pred, gt, valid).total.item<double>();
  SpadeLoss(pred, gt, valid).total.backward();
  const at::Tensor stepped = (pred - 1e-4 * pred.grad()).detach();
  EXPECT_LT(SpadeLoss(stepped, gt, valid).total.item<double>(), before);
}

TEST(Losses, BadInputsAndOptionsThrowNamingTheProblem) {
  const at::Tensor a = torch::ones({1, 1, 4, 4});
  EXPECT_THROW(SpadeLoss(a, torch::ones({1, 1, 4, 5}), torch::ones({1, 1, 4, 4}, torch::kBool)), Error);
  EXPECT_THROW(SpadeLoss(torch::ones({4, 4}), torch::ones({4, 4}), torch::ones({4, 4}, torch::kBool)), Error);
  LossOptions o;
  o.silog_lambda = 1.5;
  try {
    o.Check();
    FAIL() << "expected a throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("silog_lambda"), std::string::npos);
  }
  o = LossOptions();
  o.grad_scales = 0;
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace spade
