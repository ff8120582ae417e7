// Training losses of SPADE (SPEC.md §6, paper §III-D), all on inverse depth (1/m) with a validity mask.
//
// Inputs are [B, 1, H, W] tensors: the prediction ẑ (the model's z^), the ground truth z* = 1/d* and a bool mask
// (true where d* is valid ground truth). Both maps are first multiplied by `inverse_scale` (the development code
// uses 100, so the losses see "centi-inverse-metres"); N below counts the valid pixels of the whole batch
// (the batch is pooled as one set of pixels, as the reference's masked indexing does).
//
//   RMSE   = sqrt( (1/N) Σ (ẑ − z*)² )
//   SiLog  = β · sqrt( (1/N) Σ g² − λ·((1/N) Σ g)² ),   g = ln ẑ − ln z*          (β = 10, λ = 0.85: paper)
//            The development code computes 10·sqrt(var(g) + 0.85·mean(g)²) = 10·sqrt(mean(g²) − 0.15·mean(g)²)
//            (up to torch.var's N−1), i.e. λ = 0.15: set silog_lambda to 0.15 to reproduce it.
//   Grad   = (1/K) Σ_k [ mean |∂x R^k| + mean |∂y R^k| ],   R = z* − ẑ,   K = 3 scales
//            ∂x R(i, j) = R(i, j+1) − R(i, j), counted only where both pixels are valid (∂y likewise); each mean
//            is over its own valid pairs. Between scales R and the mask are 2x2 average pooled (stride 2, odd last
//            row/column dropped) and a pooled pixel stays valid only when all four of its pixels were valid, so
//            a pooled residual never mixes in an invalid pixel. A scale with no valid pair contributes 0.
//   Total  = w_rmse·RMSE + w_silog·SiLog + w_grad·Grad          (1, 1, 0.5)
//
// Numerical safety: a mask with no valid pixel gives 0 for every term with a zero (not NaN) gradient; invalid
// pixels are replaced before any log, and each sqrt argument is clamped at sqrt_floor so its gradient is finite.
#pragma once

#include <ATen/core/Tensor.h>

#include "spade/train/train_options.h"

namespace spade {


// The three terms and their weighted sum, each a 0-d float32 tensor (differentiable w.r.t. the prediction).
struct LossTerms {
  at::Tensor total;
  at::Tensor rmse;
  at::Tensor silog;
  at::Tensor grad;
};

// All terms. pred_inv, gt_inv: [B, 1, H, W] float (1/m); valid: bool (or 0/1) of the same shape. Throws on
// mismatched shapes or non-4-D inputs.
LossTerms SpadeLoss(const at::Tensor& pred_inv, const at::Tensor& gt_inv, const at::Tensor& valid,
                    const LossOptions& options = {});

// The single terms (inputs as above; the inverse_scale is applied inside each).
at::Tensor RmseLoss(const at::Tensor& pred_inv, const at::Tensor& gt_inv, const at::Tensor& valid,
                    const LossOptions& options = {});
at::Tensor SilogLoss(const at::Tensor& pred_inv, const at::Tensor& gt_inv, const at::Tensor& valid,
                     const LossOptions& options = {});
at::Tensor GradientLoss(const at::Tensor& pred_inv, const at::Tensor& gt_inv, const at::Tensor& valid,
                        const LossOptions& options = {});

}  // namespace spade
