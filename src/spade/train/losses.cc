#include "spade/train/losses.h"

#include <ATen/ATen.h>

#include <cmath>

#include "spade/util/check.h"

namespace spade {

namespace {

struct Prepared {
  at::Tensor pred;   // scaled prediction, invalid pixels replaced by the ground truth (residual 0)
  at::Tensor gt;     // scaled ground truth, invalid pixels 1
  at::Tensor mask;   // float 0/1
  at::Tensor count;  // 0-d, number of valid pixels
};

Prepared Prepare(const at::Tensor& pred_inv, const at::Tensor& gt_inv, const at::Tensor& valid,
                 const LossOptions& options) {
  options.Check();
  SPADE_CHECK(pred_inv.defined() && gt_inv.defined() && valid.defined(), "loss: undefined input tensor");
  SPADE_CHECK(pred_inv.dim() == 4, "loss: prediction must be [B, 1, H, W], got ", pred_inv.sizes());
  SPADE_CHECK(pred_inv.sizes() == gt_inv.sizes(), "loss: prediction ", pred_inv.sizes(), " and ground truth ",
              gt_inv.sizes(), " differ in shape");
  SPADE_CHECK(valid.sizes() == gt_inv.sizes(), "loss: mask ", valid.sizes(), " and ground truth ",
              gt_inv.sizes(), " differ in shape");
  const at::Tensor pred = pred_inv.to(at::kFloat);
  const at::Tensor gt = gt_inv.to(pred.device(), at::kFloat).detach();
  // A pixel counts only when the mask says so and both values are finite (a NaN must never leak in).
  const at::Tensor m = valid.to(pred.device()).to(at::kBool) & at::isfinite(gt) & at::isfinite(pred.detach());
  Prepared p;
  p.mask = m.to(at::kFloat);
  p.count = p.mask.sum();
  const double s = options.inverse_scale;
  p.gt = at::where(m, gt * s, at::ones_like(gt));
  // where() routes no gradient to the unselected branch, so invalid pixels contribute exactly nothing.
  p.pred = at::where(m, pred * s, p.gt);
  return p;
}

at::Tensor SafeMean(const at::Tensor& values, const at::Tensor& mask, const at::Tensor& count) {
  return (values * mask).sum() / at::clamp_min(count, 1.0);
}

at::Tensor Rmse(const Prepared& p, const LossOptions& o) {
  const at::Tensor d = p.pred - p.gt;
  return at::sqrt(at::clamp_min(SafeMean(d * d, p.mask, p.count), o.sqrt_floor)) * (p.count > 0).to(at::kFloat);
}

at::Tensor Silog(const Prepared& p, const LossOptions& o) {
  const at::Tensor g = at::log(at::clamp_min(p.pred, o.log_floor)) - at::log(at::clamp_min(p.gt, o.log_floor));
  const at::Tensor mean_g = SafeMean(g, p.mask, p.count);
  const at::Tensor mean_g2 = SafeMean(g * g, p.mask, p.count);
  const at::Tensor arg = at::clamp_min(mean_g2 - o.silog_lambda * mean_g * mean_g, o.sqrt_floor);
  return o.silog_beta * at::sqrt(arg) * (p.count > 0).to(at::kFloat);
}

// mean |∂x R| + mean |∂y R| over valid pairs at one scale.
at::Tensor GradientTerm(const at::Tensor& r, const at::Tensor& m) {
  const int64_t h = r.size(2), w = r.size(3);
  at::Tensor total = at::zeros({}, r.options());
  if (w >= 2) {
    const at::Tensor mx = m.narrow(3, 1, w - 1) * m.narrow(3, 0, w - 1);
    const at::Tensor dx = (r.narrow(3, 1, w - 1) - r.narrow(3, 0, w - 1)).abs();
    total = total + SafeMean(dx, mx, mx.sum());
  }
  if (h >= 2) {
    const at::Tensor my = m.narrow(2, 1, h - 1) * m.narrow(2, 0, h - 1);
    const at::Tensor dy = (r.narrow(2, 1, h - 1) - r.narrow(2, 0, h - 1)).abs();
    total = total + SafeMean(dy, my, my.sum());
  }
  return total;
}

at::Tensor Grad(const Prepared& p, const LossOptions& o) {
  at::Tensor r = (p.gt - p.pred) * p.mask;
  at::Tensor m = p.mask;
  at::Tensor total = at::zeros({}, r.options());
  for (int k = 0; k < o.grad_scales; ++k) {
    if (k > 0) {
      if (r.size(2) < 2 || r.size(3) < 2) break;  // nothing left to pool: coarser scales contribute 0
      r = at::avg_pool2d(r, {2, 2}, {2, 2});
      // Fully valid pooled pixels only; r was zeroed at invalid pixels, so it is their exact mean there.
      m = (at::avg_pool2d(m, {2, 2}, {2, 2}) > 0.999).to(at::kFloat);
      r = r * m;
    }
    total = total + GradientTerm(r, m);
  }
  return total / static_cast<double>(o.grad_scales);
}

}  // namespace

at::Tensor RmseLoss(const at::Tensor& pred_inv, const at::Tensor& gt_inv, const at::Tensor& valid,
                    const LossOptions& options) {
  return Rmse(Prepare(pred_inv, gt_inv, valid, options), options);
}

at::Tensor SilogLoss(const at::Tensor& pred_inv, const at::Tensor& gt_inv, const at::Tensor& valid,
                     const LossOptions& options) {
  return Silog(Prepare(pred_inv, gt_inv, valid, options), options);
}

at::Tensor GradientLoss(const at::Tensor& pred_inv, const at::Tensor& gt_inv, const at::Tensor& valid,
                        const LossOptions& options) {
  return Grad(Prepare(pred_inv, gt_inv, valid, options), options);
}

LossTerms SpadeLoss(const at::Tensor& pred_inv, const at::Tensor& gt_inv, const at::Tensor& valid,
                    const LossOptions& options) {
  const Prepared p = Prepare(pred_inv, gt_inv, valid, options);
  LossTerms t;
  t.rmse = Rmse(p, options);
  t.silog = Silog(p, options);
  t.grad = Grad(p, options);
  t.total = options.rmse_weight * t.rmse + options.silog_weight * t.silog + options.grad_weight * t.grad;
  return t;
}

}  // namespace spade
