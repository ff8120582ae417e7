// Edge-aware, image-guided depth completion: the weight-free method that uses the camera image
// (docs/weight-free.md). LibTorch-free.
//
// Unknowns x_p = ln d_p (log metric depth) on the working raster (H×W pixels; the samples' raster). With
//   L      the Delaunay-linear interpolation of the samples (nearest sample outside their convex hull),
//   s_p    the spread of ln depth over the vertices of p's Delaunay triangle (max − min; +inf outside the hull),
//   I_p    the guide colour at p (RGB in [0, 1]),
// x minimises
//   E(x) = C Σ_samples (x_s − ln d_s)²                                    data: the samples
//        + Σ_p κ_p (x_p − ln L_p)²,      κ_p = κ₀ exp(−(s_p / τ)²)        prior: linear where its triangle is flat
//        + λ Σ_{p~q} w_pq (x_p − x_q)²,  w_pq = exp(−‖I_p − I_q‖² / (2σ_c²)) + w_min   4-connected, edge-aware
// so inside triangles whose samples agree (smooth surfaces) the result stays the linear interpolation, which is
// exact for planes, while across depth discontinuities (triangles mixing near and far samples) and outside the
// hull depth is diffused from the samples along paths of similar colour and stops at colour edges.
// The normal equations (C·M + K + λ·L_w) x = C·M·y + K·ln L (L_w the weighted graph Laplacian) are solved by a
// fixed number of Jacobi-preconditioned conjugate-gradient iterations from x = ln L: the iteration count is part
// of the method (it bounds the cost per frame, and the early-stopped solve is what was measured), not a
// tolerance. depth = exp(x).
#pragma once

#include <vector>

#include "spade/core/image.h"
#include "spade/geometry/interpolation.h"

namespace spade {

// Chosen on the 15 FLSea frames and the Middlebury Motorcycle pair, then fixed (docs/weight-free.md).
struct EdgeAwareCompletionOptions {
  double colour_sigma = 0.03;        // σ_c, guide units (RGB in [0, 1])
  double smoothness = 3.0;           // λ
  double data_weight = 100.0;        // C
  double prior_weight = 10.0;        // κ₀
  double prior_spread_log = 0.1;     // τ, in ln depth (0.1 ≈ samples 10 % apart in depth)
  double min_edge_weight = 1e-6;     // w_min: keeps every pixel connected (a well-posed system)
  int iterations = 100;              // conjugate-gradient iterations
  // Dense inputs: L, s and the confidence use at most this many samples (ThinSamples); every sample is still a
  // data term. Above the FLSea (~400) and stereo (~900) counts, so those results are unaffected.
  int max_support_samples = 3000;
  void Check() const;
};

// What the completion computed besides the depth (the confidence model reuses it).
struct EdgeAwareCompletion {
  std::vector<float> depth_m;   // H·W metres; all 0 when there is no sample
  std::vector<float> linear_m;  // L, H·W metres
  std::vector<SparseSample> samples;  // the support: every sample, or ThinSamples of them for dense inputs
  SampleTriangulation triangulation;  // of `samples`
  NearestSampleMap nearest;           // of `samples`
};

// sparse_m: H·W raster, metres (0 = empty); guide: H×W image with ≥ 1 channel (RGB in [0, 1]), finite.
// Throws when the sizes differ or the guide is not finite.
EdgeAwareCompletion CompleteDepthEdgeAware(const std::vector<float>& sparse_m, const ImageF& guide,
                                           const EdgeAwareCompletionOptions& options);

// The guide the completion reads: `rgb` (8-bit) resized to `size` (bilinear, align_corners = true, as the
// network inputs' sparse raster frame) and scaled to [0, 1].
ImageF GuideImage(const ImageU8& rgb, ImageSize size);

}  // namespace spade
