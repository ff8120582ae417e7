// Scattered-data interpolation on a pixel raster, LibTorch-free: the Delaunay triangulation of the samples,
// exact nearest-sample distances, and linear interpolation of any per-sample value on the triangulation.
// Shared by the weight-free methods (baselines.h, edge_aware_completion.h) and the confidence model
// (depth_confidence.h).
//
// Frames: a sample sits at integer pixel coordinates (x = column, y = row) of an H×W row-major raster; distances
// are in pixels of that raster.
#pragma once

#include <cstdint>
#include <vector>

namespace spade {

struct IntPoint {
  std::int64_t x = 0, y = 0;
};
struct Triangle {
  int a = 0, b = 0, c = 0;
};

// Twice the signed area of (a, b, c): (b − a) × (c − a); > 0 for counter-clockwise (y down: clockwise on screen).
std::int64_t SignedArea2(const IntPoint& a, const IntPoint& b, const IntPoint& c);

// Delaunay triangulation of distinct integer points (|x|, |y| < 2^20; Bowyer–Watson with exact integer
// predicates). Triangles are counter-clockwise index triples into `points`. Throws on a duplicate point.
std::vector<Triangle> DelaunayTriangulate(const std::vector<IntPoint>& points);

// One sample of a sparse raster: pixel (x, y) and its metric depth (metres).
struct SparseSample {
  int x = 0, y = 0;
  float depth_m = 0;
};
// The samples of an H×W raster (metres, 0 = empty): finite values > 0, in row-major order.
std::vector<SparseSample> SamplesFromRaster(const float* sparse_m, int height, int width);

// At most `max_samples` of the samples, spread evenly: a regular grid of about max_samples cells over the raster
// keeps the first sample (row-major) of each cell; all samples when there are no more than max_samples. Bounds the
// cost of the triangulation (Bowyer–Watson here is quadratic: ~1 s for 8000 points) for dense inputs.
std::vector<SparseSample> ThinSamples(const std::vector<SparseSample>& samples, int height, int width,
                                      int max_samples);

// For every pixel p: the index of its nearest sample (Euclidean, exact: the separable squared-distance transform
// of Felzenszwalb & Huttenlocher, O(H·W)) and that distance ‖p − s‖₂ in pixels. Ties go to either sample.
// Empty `samples`: index −1 and distance +inf everywhere.
struct NearestSampleMap {
  std::vector<int> index;          // H·W, row-major
  std::vector<float> distance_px;  // H·W
};
NearestSampleMap NearestSamples(const std::vector<SparseSample>& samples, int height, int width);

// The Delaunay triangulation of the samples and, per pixel, the triangle holding it.
struct SampleTriangulation {
  int height = 0, width = 0;
  std::vector<IntPoint> points;     // one per sample
  std::vector<Triangle> triangles;
  std::vector<int> pixel_triangle;  // H·W: index into `triangles`, −1 outside the convex hull
  // Delaunay neighbours of each sample (sorted, unique); empty for fewer than 3 non-collinear samples.
  std::vector<std::vector<int>> neighbours;
};
SampleTriangulation TriangulateSamples(const std::vector<SparseSample>& samples, int height, int width);

// Linear interpolation of per-sample `values` (one per sample): inside triangle (a, b, c) of pixel p,
// f(p) = λa·va + λb·vb + λc·vc with barycentric λ (exact for a planar field); outside the hull f(p) = v of the
// nearest sample (`nearest`). Returns H·W values.
std::vector<float> InterpolateOnTriangulation(const SampleTriangulation& tri, const NearestSampleMap& nearest,
                                              const std::vector<float>& values);

// Per pixel, max − min of `values` over the vertices of its triangle (e.g. log depth: how far apart in depth the
// samples that linear interpolation mixes there are); +inf outside the hull.
std::vector<float> TriangleSpread(const SampleTriangulation& tri, const std::vector<float>& values);

}  // namespace spade
