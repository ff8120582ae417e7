// Weight-free stage-2 baselines: metric depth from sparse points alone, or guided by the RGB image. (Relative
// depth + GA + scale map is the model's weight-free path, SpadeModel::ForwardFromRelative.)
//
// Every function takes the rasterised sparse depth [B, 1, H, W] (metres, 0 = empty; sparse_raster.h) and returns
// metric depth [B, 1, H, W] float32 in metres on the input's device. The sample of a non-empty pixel (row r,
// column c) sits at integer coordinates (x = c, y = r); distances are in pixels. Sparse-only methods run on the
// CPU (plain C++) and leave pixels 0 when a batch element has no sample.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <vector>

#include "spade/geometry/interpolation.h"


namespace spade {

// Nearest neighbour: each pixel p takes the depth of the sample s minimising ‖p − s‖₂ (exact Euclidean distance
// transform, O(H·W) whatever the number of samples; ties go to either sample). Sample pixels keep their own value.
struct NearestNeighbourOptions {
  double max_distance_px = 0;  // > 0: pixels farther than this from every sample stay 0 (empty); 0 = no limit
  void Check() const;
};
at::Tensor NearestNeighbourDepth(const at::Tensor& sparse_m, const NearestNeighbourOptions& options);

// Linear interpolation on the Delaunay triangulation of the samples (Bowyer–Watson with exact integer
// predicates): inside a triangle (a, b, c), d(p) = (λa·da + λb·db + λc·dc) with barycentric λ; exact for a planar
// depth field. Outside the convex hull (or with fewer than 3 non-collinear samples) nearest neighbour is used.
struct DelaunayInterpolationOptions {
  bool nearest_outside_hull = true;  // false: pixels outside every triangle stay 0 (empty)
  void Check() const {}
};
at::Tensor DelaunayLinearDepth(const at::Tensor& sparse_m, const DelaunayInterpolationOptions& options);

// DelaunayTriangulate, IntPoint and Triangle: geometry/interpolation.h.

// Image-guided geodesic propagation: each pixel takes the depth of the sample with the smallest geodesic
// distance, path cost Σ (step length + colour_weight · ‖I(p) − I(q)‖₂) over 8-connected steps (Dijkstra from all
// samples at once), so depth spreads within regions of similar colour and stops at colour edges.
struct GuidedPropagationOptions {
  double colour_weight = 30.0;  // cost of a unit colour difference relative to one pixel step (guide in [0, 1])
  bool eight_connected = true;  // false: 4-connected steps
  void Check() const;
};
// guide: [B, C, H, W] (e.g. RGB in [0, 1]) of the same size as sparse_m.
at::Tensor GuidedPropagationDepth(const at::Tensor& sparse_m, const at::Tensor& guide,
                                  const GuidedPropagationOptions& options);

}  // namespace spade
