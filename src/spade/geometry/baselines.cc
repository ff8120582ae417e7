#include "spade/geometry/baselines.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>
#include <unordered_set>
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

struct Sample {
  int x, y;
  float depth;
};

void CheckSparse(const at::Tensor& sparse_m) {
  SPADE_CHECK(sparse_m.defined() && sparse_m.dim() == 4 && sparse_m.size(1) == 1,
              "baseline: sparse depth must be [B, 1, H, W], got ", sparse_m.defined() ? sparse_m.sizes() : at::IntArrayRef{});
  SPADE_CHECK(at::isFloatingType(sparse_m.scalar_type()), "baseline: sparse depth must be floating point");
}

// Samples of batch element b: non-zero, finite, positive pixels in row-major order.
std::vector<Sample> Samples(const float* d, int h, int w) {
  std::vector<Sample> s;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const float v = d[static_cast<size_t>(y) * w + x];
      if (v > 0.0f && std::isfinite(v)) s.push_back({x, y, v});
    }
  }
  return s;
}

// Runs fn(samples, out, b) on every batch element of a CPU float copy; returns the result on sparse_m's device.
template <typename Fn>
at::Tensor PerElement(const at::Tensor& sparse_m, Fn fn) {
  const at::Tensor d = sparse_m.to(at::kFloat).cpu().contiguous();
  const int64_t batch = d.size(0);
  const int h = static_cast<int>(d.size(2)), w = static_cast<int>(d.size(3));
  at::Tensor out = at::zeros({batch, 1, h, w}, at::kFloat);
  for (int64_t b = 0; b < batch; ++b) {
    const std::vector<Sample> s = Samples(d.data_ptr<float>() + b * h * w, h, w);
    if (!s.empty()) fn(s, out.data_ptr<float>() + b * h * w, h, w, b);
  }
  return out.to(sparse_m.device());
}

void NearestFill(const std::vector<Sample>& s, float* out, int h, int w, double max_distance) {
  const double max_d2 = max_distance > 0 ? max_distance * max_distance : std::numeric_limits<double>::infinity();
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      long long best = std::numeric_limits<long long>::max();
      float value = 0.0f;
      for (const Sample& p : s) {
        const long long dx = p.x - x, dy = p.y - y, d2 = dx * dx + dy * dy;
        if (d2 < best) {
          best = d2;
          value = p.depth;
        }
      }
      out[static_cast<size_t>(y) * w + x] = static_cast<double>(best) <= max_d2 ? value : 0.0f;
    }
  }
}

// The exact in-circle determinant needs ~102 bits (coordinates up to 2^24 + 2^20, see DelaunayTriangulate).
// __int128 is a GCC/Clang extension (hence __extension__, which keeps -Wpedantic quiet under -std=c++17);
// compilers without it stop here rather than silently losing exactness.
#ifndef __SIZEOF_INT128__
#error "DelaunayTriangulate needs a 128-bit integer type (__int128)"
#endif
__extension__ typedef __int128 i128;

std::int64_t Orient(const IntPoint& a, const IntPoint& b, const IntPoint& c) {
  return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
}

// > 0 when d lies strictly inside the circumcircle of the counter-clockwise triangle (a, b, c). Exact.
bool InCircle(const IntPoint& a, const IntPoint& b, const IntPoint& c, const IntPoint& d) {
  const i128 adx = a.x - d.x, ady = a.y - d.y, bdx = b.x - d.x, bdy = b.y - d.y, cdx = c.x - d.x, cdy = c.y - d.y;
  const i128 det = (adx * adx + ady * ady) * (bdx * cdy - cdx * bdy) + (bdx * bdx + bdy * bdy) * (cdx * ady - adx * cdy) +
                   (cdx * cdx + cdy * cdy) * (adx * bdy - bdx * ady);
  return det > 0;
}

}  // namespace

std::vector<Triangle> DelaunayTriangulate(const std::vector<IntPoint>& points) {
  constexpr std::int64_t kMaxCoord = std::int64_t{1} << 20;
  // The super triangle is far enough out (2^24) that it rarely cuts hull triangles, and small enough for the
  // 128-bit in-circle determinant to stay exact.
  constexpr std::int64_t kSuper = std::int64_t{1} << 24;
  const int n = static_cast<int>(points.size());
  for (const IntPoint& p : points) {
    SPADE_CHECK(std::abs(p.x) < kMaxCoord && std::abs(p.y) < kMaxCoord, "Delaunay: coordinate (", p.x, ", ", p.y,
                ") out of range");
  }
  if (n < 3) return {};
  std::vector<IntPoint> v = points;
  v.push_back({-kSuper, -kSuper});
  v.push_back({kSuper, -kSuper});
  v.push_back({0, kSuper});
  std::vector<Triangle> tris = {{n, n + 1, n + 2}};
  if (Orient(v[n], v[n + 1], v[n + 2]) < 0) std::swap(tris[0].b, tris[0].c);
  std::vector<Triangle> keep;
  std::vector<std::pair<int, int>> edges;
  std::unordered_set<std::uint64_t> edge_set;
  auto key = [](int a, int b) { return (static_cast<std::uint64_t>(a) << 32) | static_cast<std::uint32_t>(b); };
  for (int i = 0; i < n; ++i) {
    const IntPoint& p = v[i];
    keep.clear();
    edges.clear();
    edge_set.clear();
    for (const Triangle& t : tris) {
      if (InCircle(v[t.a], v[t.b], v[t.c], p)) {
        for (auto e : {std::make_pair(t.a, t.b), std::make_pair(t.b, t.c), std::make_pair(t.c, t.a)}) {
          edges.push_back(e);
          edge_set.insert(key(e.first, e.second));
        }
      } else {
        keep.push_back(t);
      }
    }
    SPADE_CHECK(!edges.empty(), "Delaunay: duplicate point (", p.x, ", ", p.y, ")");
    // The cavity boundary: directed edges whose reverse is not in another removed triangle.
    for (const auto& e : edges) {
      if (edge_set.count(key(e.second, e.first)) == 0) keep.push_back({e.first, e.second, i});
    }
    tris.swap(keep);
  }
  std::vector<Triangle> out;
  for (const Triangle& t : tris) {
    if (t.a < n && t.b < n && t.c < n) out.push_back(t);
  }
  return out;
}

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
    if (options.nearest_outside_hull) NearestFill(s, out, h, w, 0);
    std::vector<IntPoint> pts;
    pts.reserve(s.size());
    for (const Sample& p : s) pts.push_back({p.x, p.y});
    for (const Triangle& t : DelaunayTriangulate(pts)) {
      const IntPoint &a = pts[t.a], &b = pts[t.b], &c = pts[t.c];
      const std::int64_t area = Orient(a, b, c);  // > 0
      if (area <= 0) continue;
      const std::int64_t x0 = std::min({a.x, b.x, c.x}), x1 = std::max({a.x, b.x, c.x});
      const std::int64_t y0 = std::min({a.y, b.y, c.y}), y1 = std::max({a.y, b.y, c.y});
      for (std::int64_t y = y0; y <= y1; ++y) {
        for (std::int64_t x = x0; x <= x1; ++x) {
          const IntPoint q{x, y};
          const std::int64_t la = Orient(b, c, q), lb = Orient(c, a, q), lc = Orient(a, b, q);
          if (la < 0 || lb < 0 || lc < 0) continue;
          const double value =
              (static_cast<double>(la) * s[t.a].depth + static_cast<double>(lb) * s[t.b].depth +
               static_cast<double>(lc) * s[t.c].depth) /
              static_cast<double>(area);
          out[y * w + x] = static_cast<float>(value);
        }
      }
    }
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
      out[i] = p.depth;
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
