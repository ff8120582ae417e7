#include "spade/geometry/baselines.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>
#include <utility>

#include "spade/util/check.h"

namespace spade {

void NearestNeighbourOptions::Check() const {
  SPADE_CHECK(max_distance_px >= 0, "max_distance_px must be >= 0, got ", max_distance_px);
}

void GuidedPropagationOptions::Check() const {
  SPADE_CHECK(colour_weight >= 0 && std::isfinite(colour_weight), "colour_weight must be finite and >= 0, got ",
              colour_weight);
}

namespace {

using Sample = SparseSample;  // interpolation.h

void CheckSparse(const at::Tensor& sparse_m) {
  SPADE_CHECK(sparse_m.defined() && sparse_m.dim() == 4 && sparse_m.size(1) == 1,
              "baseline: sparse depth must be [B, 1, H, W], got ", sparse_m.defined() ? sparse_m.sizes() : at::IntArrayRef{});
  SPADE_CHECK(at::isFloatingType(sparse_m.scalar_type()), "baseline: sparse depth must be floating point");
}

// Runs fn(samples, out, b) on every batch element of a CPU float copy; returns the result on sparse_m's device.
template <typename Fn>
at::Tensor PerElement(const at::Tensor& sparse_m, Fn fn) {
  const at::Tensor d = sparse_m.to(at::kFloat).cpu().contiguous();
  const int64_t batch = d.size(0);
  const int h = static_cast<int>(d.size(2)), w = static_cast<int>(d.size(3));
  at::Tensor out = at::zeros({batch, 1, h, w}, at::kFloat);
  for (int64_t b = 0; b < batch; ++b) {
    const std::vector<Sample> s = SamplesFromRaster(d.data_ptr<float>() + b * h * w, h, w);
    if (!s.empty()) fn(s, out.data_ptr<float>() + b * h * w, h, w, b);
  }
  return out.to(sparse_m.device());
}

// Nearest-sample value per pixel through the exact distance transform (interpolation.h), O(H·W) rather than
// O(H·W·N): dense stereo inputs have thousands of samples.
void NearestFill(const std::vector<Sample>& s, float* out, int h, int w, double max_distance) {
  const NearestSampleMap nearest = NearestSamples(s, h, w);
  const double limit2 = max_distance > 0 ? max_distance * max_distance : std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < nearest.index.size(); ++i) {
    const int k = nearest.index[i];
    // Squared pixel distances are integers: rounding undoes the float square root exactly.
    const double d2 = std::round(static_cast<double>(nearest.distance_px[i]) * nearest.distance_px[i]);
    out[i] = k >= 0 && d2 <= limit2 ? s[k].depth_m : 0.0f;
  }
}
}  // namespace

at::Tensor NearestNeighbourDepth(const at::Tensor& sparse_m, const NearestNeighbourOptions& options) {
  options.Check();
  CheckSparse(sparse_m);
  return PerElement(sparse_m, [&](const std::vector<Sample>& s, float* out, int h, int w, int64_t) {
    NearestFill(s, out, h, w, options.max_distance_px);
  });
}

at::Tensor DelaunayLinearDepth(const at::Tensor& sparse_m, const DelaunayInterpolationOptions& options) {
  options.Check();
  CheckSparse(sparse_m);
  return PerElement(sparse_m, [&](const std::vector<Sample>& s, float* out, int h, int w, int64_t) {
    const SampleTriangulation tri = TriangulateSamples(s, h, w);
    std::vector<float> depth_m(s.size());
    for (size_t i = 0; i < s.size(); ++i) depth_m[i] = s[i].depth_m;
    NearestSampleMap nearest;
    if (options.nearest_outside_hull) {
      nearest = NearestSamples(s, h, w);
    } else {
      nearest.index.assign(tri.pixel_triangle.size(), -1);  // no fill outside the hull
    }
    const std::vector<float> dense = InterpolateOnTriangulation(tri, nearest, depth_m);
    std::copy(dense.begin(), dense.end(), out);
  });
}

at::Tensor GuidedPropagationDepth(const at::Tensor& sparse_m, const at::Tensor& guide,
                                  const GuidedPropagationOptions& options) {
  options.Check();
  CheckSparse(sparse_m);
  SPADE_CHECK(guide.defined() && guide.dim() == 4 && guide.size(0) == sparse_m.size(0) &&
                  guide.size(2) == sparse_m.size(2) && guide.size(3) == sparse_m.size(3),
              "guided propagation: guide must be [B, C, H, W] matching the sparse map ", sparse_m.sizes(), ", got ",
              guide.defined() ? guide.sizes() : at::IntArrayRef{});
  const at::Tensor g = guide.to(at::kFloat).cpu().contiguous();
  SPADE_CHECK(at::isfinite(g).all().item<bool>(), "guided propagation: guide contains NaN or infinity");
  const int64_t channels = g.size(1);
  return PerElement(sparse_m, [&](const std::vector<Sample>& s, float* out, int h, int w, int64_t b) {
    const float* img = g.data_ptr<float>() + b * channels * h * w;
    const size_t np = static_cast<size_t>(h) * w;
    std::vector<double> dist(np, std::numeric_limits<double>::infinity());
    using Item = std::pair<double, int>;
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
    for (const Sample& p : s) {
      const int i = p.y * w + p.x;
      dist[i] = 0;
      out[i] = p.depth_m;
      queue.push({0.0, i});
    }
    static const int kDx[8] = {1, -1, 0, 0, 1, 1, -1, -1};
    static const int kDy[8] = {0, 0, 1, -1, 1, -1, 1, -1};
    const int steps = options.eight_connected ? 8 : 4;
    while (!queue.empty()) {
      const auto [d, i] = queue.top();
      queue.pop();
      if (d > dist[i]) continue;
      const int x = i % w, y = i / w;
      for (int k = 0; k < steps; ++k) {
        const int qx = x + kDx[k], qy = y + kDy[k];
        if (qx < 0 || qy < 0 || qx >= w || qy >= h) continue;
        const int j = qy * w + qx;
        double colour2 = 0;
        for (int64_t c = 0; c < channels; ++c) {
          const double diff = img[c * np + i] - img[c * np + j];
          colour2 += diff * diff;
        }
        const double nd = d + (k < 4 ? 1.0 : 1.4142135623730951) + options.colour_weight * std::sqrt(colour2);
        if (nd < dist[j]) {
          dist[j] = nd;
          out[j] = out[i];
          queue.push({nd, j});
        }
      }
    }
  });
}

}  // namespace spade
