// Sparse scale-correction map and its joint bilateral densification (SPEC §4).
//
// Scale map: at valid sparse points (min_depth_m < d < max_depth_m of GlobalAlignmentOptions) with relative
// depth z > 0, ε = v / z~ with v = 1/d (1/m) and z~ the aligned inverse depth; ε = 1 and valid = false elsewhere.
//
// Joint bilateral filter (JBF) guided by z~, for every pixel p over the (2R+1)² window q (centre included):
//   w(p, q) = exp(−(dx² + dy²) / (2σs²)) · exp(−(z~q − z~p)² / (2σr²)) · valid(q)
//   ε~(p)   = Σ w·ε(q) / (Σ w + 1e-8),   and ε~(p) = 1 when Σ w < 1e-8 (no usable neighbour),
// with R = 2, σs = 2 px, σr = 0.001 1/m. Outside the image ε is empty (padded invalid) and the guide is
// reflect-padded. All in float32; [B, 1, H, W] tensors on any device.
//
// Validity: the released code marks "empty" as ε == 1.0 exactly, so a genuine correction of exactly 1 (the
// point already agrees with z~) is ignored there; here a separate mask keeps it. `treat_one_as_empty`
// reproduces the released convention for parity checks.
#pragma once

#include <ATen/core/Tensor.h>

#include "spade/geometry/alignment_options.h"

namespace spade {

struct ScaleMapOptions {
  int window_radius = 2;            // JBF window is (2R+1) x (2R+1) pixels, centre included
  double sigma_spatial_px = 2.0;    // σs, pixels
  double sigma_range_inv = 0.001;   // σr, inverse depth (1/m)
  double weight_epsilon = 1e-8;     // added to Σw; Σw below it means "no usable neighbour" → 1
  bool treat_one_as_empty = false;  // true: released code's convention (ε == 1 counts as empty)
  void Check() const;
};

struct ScaleMap {
  at::Tensor epsilon;  // [B, 1, H, W] float32, ε (1 where empty)
  at::Tensor valid;    // [B, 1, H, W] bool, true where ε is a measurement
};

// ε and its validity from the aligned map z~ (1/m), the sparse depth (m, 0 = empty) and the relative depth z.
ScaleMap SparseScaleMap(const at::Tensor& aligned_inv, const at::Tensor& sparse_m, const at::Tensor& relative,
                        const GlobalAlignmentOptions& range);

// The JBF; returns ε~ [B, 1, H, W] float32 on the inputs' device. Sparse maps on the CPU (at most 5 % valid
// pixels) run per pixel over the valid neighbours only, so the cost grows with the measurements; dense ones and
// other devices as (2R+1)² shifted tensor operations. Both are float32 with the same summation order.
at::Tensor JointBilateralFilter(const ScaleMap& scale_map, const at::Tensor& guide_inv, const ScaleMapOptions& options);

// The same filter written per pixel in double precision on the CPU (slow; for tests).
at::Tensor JointBilateralFilterReference(const ScaleMap& scale_map, const at::Tensor& guide_inv,
                                         const ScaleMapOptions& options);

}  // namespace spade
