// Global alignment of relative inverse depth to sparse metric points, in inverse depth (SPEC §3).
//
// Inputs are tensors [B, 1, H, W] on any device and of any floating dtype; everything is computed in float32
// (as the reference) and the output is float32 on the input's device.
//
// With z the relative inverse depth and d the sparse depth (metres, 0 = empty), the valid points are
// min_depth_m < d < max_depth_m, v = 1/d (1/m). Per batch element, over the valid pixels, float32 sums
//   a00 = Σz², a01 = Σz, a11 = N, b0 = Σz·v, b1 = Σv,   det = a00·a11 − a01²,
//   s = (a11·b0 − a01·b1) / (det + ε),   t = (a00·b1 − a01·b0) / (det + ε)        (ε = det_epsilon = 1e-12)
// and the aligned inverse depth z~ = clamp(s·z + t, 1/12, 10) (1/m). Fallbacks, decided per element:
//   - s < 0 (clustered points overfit the shift): scale only, s = b0 / (a00 + ε), t = 0   (reference);
//   - N < min_points, or det <= min_det_relative·a00·a11 (one point, or all points at one relative depth):
//     scale only as above (the reference would divide rounding noise by 1e-12);
//   - N = 0, or a00 = 0 (every valid point has z = 0): degenerate, s = 1, t = 0 (the reference gives 1/12
//     everywhere for N = 0). The mode and a reason are reported in AlignmentResult.
// The sums are LibTorch float32 reductions like the reference's, so they are bit-identical to it at the same
// intra-op thread count (the fixtures: 2 threads) and differ by an ulp or so otherwise; det's cancellation turns
// that into about 1e-5 relative on s.
#pragma once

#include <ATen/core/Tensor.h>

#include <vector>

#include "spade/geometry/alignment_options.h"

namespace spade {

// Returns z~ = clamp(s·z + t, clamp_min_inv, clamp_max_inv), [B, 1, H, W] float32, 1/m. `relative` must be
// finite; `sparse_m` has the same shape (metres, 0 = empty; non-finite values count as rejected). One result
// per batch element is written to *results (may be null).
at::Tensor GlobalAlign(const at::Tensor& relative, const at::Tensor& sparse_m, const GlobalAlignmentOptions& options,
                       std::vector<AlignmentResult>* results);

// The fit alone (no output map): one AlignmentResult per batch element.
std::vector<AlignmentResult> FitGlobalAlignment(const at::Tensor& relative, const at::Tensor& sparse_m,
                                                const GlobalAlignmentOptions& options);

// Applies per-element (scale, shift): clamp(s·z + t, clamp_min_inv, clamp_max_inv), float32 multiply then add
// (two roundings, as the reference).
at::Tensor ApplyAlignment(const at::Tensor& relative, const std::vector<AlignmentResult>& fits,
                          const GlobalAlignmentOptions& options);

// Valid sparse points, bool [B, 1, H, W]: min_depth_m < d < max_depth_m (false for NaN).
at::Tensor ValidSparseMask(const at::Tensor& sparse_m, const GlobalAlignmentOptions& options);

// Laser-scaler scale for one frame. The beams are parallel to the optical axis and baseline_m apart, so the
// spots' lateral positions X_i = (u_i − cx)·D_i / fx differ by B, with metric depth D_i = 1/(s·z_i):
//   s_laser = ((u2 − cx)/(fx·z2) − (u1 − cx)/(fx·z1)) / B,     metric depth = 1/(s_laser·z),
// with u in OpenCV's convention (u_opencv = u − 0.5) and the spots ordered so that u1 < u2. fx, cx (pixels) must
// refer to the relative map's frame (Intrinsics::ScaledTo). z_i is read at pixel (int(v_i), int(u_i)) of the
// [1, 1, H, W] (or [H, W]) relative map. A non-positive or non-finite s gives kDegenerate (s = 1); spots deeper
// than max_depth_m under the fitted scale are reported in `reason` (the mode stays kLaser).
AlignmentResult FitLaserScale(const at::Tensor& relative, const LaserSpots& spots, double fx, double cx,
                              const LaserAlignmentOptions& options);

// Laser alignment of a batch (one LaserSpots per element): clamp(s_laser·z, clamp_min_inv, clamp_max_inv).
at::Tensor LaserAlign(const at::Tensor& relative, const std::vector<LaserSpots>& spots, double fx, double cx,
                      const LaserAlignmentOptions& laser_options, const GlobalAlignmentOptions& clamp_options,
                      std::vector<AlignmentResult>* results);

}  // namespace spade
