#include "spade/geometry/interpolation.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <unordered_set>
#include <utility>

#include "spade/util/check.h"

namespace spade {
namespace {

// The exact in-circle determinant needs ~102 bits (coordinates up to 2^24 + 2^20, see DelaunayTriangulate).
// __int128 is a GCC/Clang extension (hence __extension__, which keeps -Wpedantic quiet under -std=c++17);
// compilers without it stop here rather than silently losing exactness.
#ifndef __SIZEOF_INT128__
#error "DelaunayTriangulate needs a 128-bit integer type (__int128)"
#endif
__extension__ typedef __int128 i128;

// > 0 when d lies strictly inside the circumcircle of the counter-clockwise triangle (a, b, c). Exact.
bool InCircle(const IntPoint& a, const IntPoint& b, const IntPoint& c, const IntPoint& d) {
  const i128 adx = a.x - d.x, ady = a.y - d.y, bdx = b.x - d.x, bdy = b.y - d.y, cdx = c.x - d.x, cdy = c.y - d.y;
  const i128 det = (adx * adx + ady * ady) * (bdx * cdy - cdx * bdy) + (bdx * bdx + bdy * bdy) * (cdx * ady - adx * cdy) +
                   (cdx * cdx + cdy * cdy) * (adx * bdy - bdx * ady);
  return det > 0;
}


// 1D squared-distance transform (Felzenszwalb & Huttenlocher 2012) of f over n cells with stride: d[i] =
// min_j (i − j)² + f[j], arg[i] = the minimising j. f = +inf marks "no site". Scratch vectors are reused.
void DistanceTransform1D(const float* f, int n, float* d, int* arg, std::vector<int>& v, std::vector<float>& z) {
  v.resize(n);
  z.resize(n + 1);
  int k = -1;
  const float inf = std::numeric_limits<float>::infinity();
  for (int q = 0; q < n; ++q) {
    if (!std::isfinite(f[q])) continue;
    while (k >= 0) {
      const double s = ((f[q] + double(q) * q) - (f[v[k]] + double(v[k]) * v[k])) / (2.0 * (q - v[k]));
      if (s <= z[k]) {
        --k;
      } else {
        ++k;
        v[k] = q;
        z[k] = static_cast<float>(s);
        z[k + 1] = inf;
        break;
      }
    }
    if (k < 0) {
      k = 0;
      v[0] = q;
      z[0] = -inf;
      z[1] = inf;
    }
  }
  if (k < 0) {
    for (int q = 0; q < n; ++q) {
      d[q] = inf;
      arg[q] = -1;
    }
    return;
  }
  int j = 0;
  for (int q = 0; q < n; ++q) {
    while (z[j + 1] < q) ++j;
    const double dq = double(q - v[j]);
    d[q] = static_cast<float>(dq * dq + f[v[j]]);
    arg[q] = v[j];
  }
}

}  // namespace

std::int64_t SignedArea2(const IntPoint& a, const IntPoint& b, const IntPoint& c) {
  return (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
}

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
  if (SignedArea2(v[n], v[n + 1], v[n + 2]) < 0) std::swap(tris[0].b, tris[0].c);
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

std::vector<SparseSample> SamplesFromRaster(const float* sparse_m, int height, int width) {
  std::vector<SparseSample> s;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const float v = sparse_m[static_cast<size_t>(y) * width + x];
      if (v > 0.0f && std::isfinite(v)) s.push_back({x, y, v});
    }
  }
  return s;
}

std::vector<SparseSample> ThinSamples(const std::vector<SparseSample>& samples, int height, int width,
                                      int max_samples) {
  SPADE_CHECK(max_samples >= 3, "ThinSamples: max_samples must be >= 3, got ", max_samples);
  if (samples.size() <= static_cast<size_t>(max_samples)) return samples;
  // Square cells of side c with ceil(H/c)·ceil(W/c) <= max_samples.
  int cell = std::max(1, static_cast<int>(std::sqrt(static_cast<double>(height) * width / max_samples)));
  while (static_cast<long long>((height + cell - 1) / cell) * ((width + cell - 1) / cell) > max_samples) ++cell;
  const int cols = (width + cell - 1) / cell;
  std::vector<char> taken(static_cast<size_t>((height + cell - 1) / cell) * cols, 0);
  std::vector<SparseSample> kept;
  for (const SparseSample& s : samples) {
    const size_t k = static_cast<size_t>(s.y / cell) * cols + s.x / cell;
    if (k >= taken.size() || taken[k]) continue;
    taken[k] = 1;
    kept.push_back(s);
  }
  return kept;
}

NearestSampleMap NearestSamples(const std::vector<SparseSample>& samples, int height, int width) {
  SPADE_CHECK(height > 0 && width > 0, "NearestSamples: empty raster ", height, "x", width);
  const size_t np = static_cast<size_t>(height) * width;
  const float inf = std::numeric_limits<float>::infinity();
  NearestSampleMap m;
  m.index.assign(np, -1);
  m.distance_px.assign(np, inf);
  if (samples.empty()) return m;
  std::vector<int> site(np, -1);  // sample index at its pixel
  for (size_t i = 0; i < samples.size(); ++i) {
    const SparseSample& s = samples[i];
    SPADE_CHECK(s.x >= 0 && s.y >= 0 && s.x < width && s.y < height, "NearestSamples: sample (", s.x, ", ", s.y,
                ") outside the ", height, "x", width, " raster");
    site[static_cast<size_t>(s.y) * width + s.x] = static_cast<int>(i);
  }
  // Pass 1, down each column: squared distance to the nearest site row; pass 2, along each row. Columns (then
  // rows) are independent, so they are shared among threads, each with its own scratch.
  std::vector<float> col_d(np);
  std::vector<int> col_row(np);
  const int longest = std::max(height, width);
  at::parallel_for(0, width, 16, [&](int64_t begin, int64_t end) {
    std::vector<float> f(longest), d(longest), z;
    std::vector<int> arg(longest), v;
    for (int x = static_cast<int>(begin); x < end; ++x) {
      for (int y = 0; y < height; ++y) f[y] = site[static_cast<size_t>(y) * width + x] >= 0 ? 0.0f : inf;
      DistanceTransform1D(f.data(), height, d.data(), arg.data(), v, z);
      for (int y = 0; y < height; ++y) {
        col_d[static_cast<size_t>(y) * width + x] = d[y];
        col_row[static_cast<size_t>(y) * width + x] = arg[y];
      }
    }
  });
  at::parallel_for(0, height, 16, [&](int64_t begin, int64_t end) {
    std::vector<float> d(longest), z;
    std::vector<int> arg(longest), v;
    for (int y = static_cast<int>(begin); y < end; ++y) {
      const size_t row = static_cast<size_t>(y) * width;
      DistanceTransform1D(&col_d[row], width, d.data(), arg.data(), v, z);
      for (int x = 0; x < width; ++x) {
        if (arg[x] < 0) continue;
        const int sy = col_row[row + arg[x]];
        m.index[row + x] = site[static_cast<size_t>(sy) * width + arg[x]];
        m.distance_px[row + x] = std::sqrt(d[x]);
      }
    }
  });
  return m;
}

SampleTriangulation TriangulateSamples(const std::vector<SparseSample>& samples, int height, int width) {
  SPADE_CHECK(height > 0 && width > 0, "TriangulateSamples: empty raster ", height, "x", width);
  SampleTriangulation t;
  t.height = height;
  t.width = width;
  t.points.reserve(samples.size());
  for (const SparseSample& s : samples) t.points.push_back({s.x, s.y});
  t.triangles = DelaunayTriangulate(t.points);
  t.pixel_triangle.assign(static_cast<size_t>(height) * width, -1);
  t.neighbours.assign(samples.size(), {});
  for (const Triangle& tr : t.triangles) {
    if (SignedArea2(t.points[tr.a], t.points[tr.b], t.points[tr.c]) <= 0) continue;
    for (auto [i, j] : {std::make_pair(tr.a, tr.b), std::make_pair(tr.b, tr.c), std::make_pair(tr.c, tr.a)}) {
      t.neighbours[i].push_back(j);
      t.neighbours[j].push_back(i);
    }
  }
  // Pixel → triangle, a band of rows per thread: every band visits the triangles in the same order, so a pixel on
  // a shared edge gets the same (last) triangle as in one pass.
  at::parallel_for(0, height, 16, [&](int64_t band_begin, int64_t band_end) {
    for (size_t k = 0; k < t.triangles.size(); ++k) {
      const Triangle& tr = t.triangles[k];
      const IntPoint &a = t.points[tr.a], &b = t.points[tr.b], &c = t.points[tr.c];
      if (SignedArea2(a, b, c) <= 0) continue;
      const std::int64_t x0 = std::max<std::int64_t>(0, std::min({a.x, b.x, c.x}));
      const std::int64_t x1 = std::min<std::int64_t>(width - 1, std::max({a.x, b.x, c.x}));
      const std::int64_t y0 = std::max<std::int64_t>(band_begin, std::min({a.y, b.y, c.y}));
      const std::int64_t y1 = std::min<std::int64_t>(band_end - 1, std::max({a.y, b.y, c.y}));
      for (std::int64_t y = y0; y <= y1; ++y) {
        for (std::int64_t x = x0; x <= x1; ++x) {
          const IntPoint q{x, y};
          if (SignedArea2(b, c, q) < 0 || SignedArea2(c, a, q) < 0 || SignedArea2(a, b, q) < 0) continue;
          t.pixel_triangle[static_cast<size_t>(y) * width + x] = static_cast<int>(k);
        }
      }
    }
  });
  for (auto& n : t.neighbours) {
    std::sort(n.begin(), n.end());
    n.erase(std::unique(n.begin(), n.end()), n.end());
  }
  return t;
}

std::vector<float> InterpolateOnTriangulation(const SampleTriangulation& tri, const NearestSampleMap& nearest,
                                              const std::vector<float>& values) {
  SPADE_CHECK(values.size() == tri.points.size(), "InterpolateOnTriangulation: ", values.size(), " values for ",
              tri.points.size(), " samples");
  const size_t np = tri.pixel_triangle.size();
  SPADE_CHECK(nearest.index.size() == np, "InterpolateOnTriangulation: nearest-sample map of another size");
  std::vector<float> out(np, 0.0f);
  at::parallel_for(0, static_cast<int64_t>(np), 4096, [&](int64_t begin, int64_t end) {
    for (size_t i = static_cast<size_t>(begin); i < static_cast<size_t>(end); ++i) {
      const int k = tri.pixel_triangle[i];
      if (k < 0) {
        if (nearest.index[i] >= 0) out[i] = values[nearest.index[i]];
        continue;
      }
      const Triangle& t = tri.triangles[k];
      const IntPoint &a = tri.points[t.a], &b = tri.points[t.b], &c = tri.points[t.c];
      const IntPoint q{static_cast<std::int64_t>(i % tri.width), static_cast<std::int64_t>(i / tri.width)};
      const double area = static_cast<double>(SignedArea2(a, b, c));
      const double la = static_cast<double>(SignedArea2(b, c, q)), lb = static_cast<double>(SignedArea2(c, a, q)),
                   lc = static_cast<double>(SignedArea2(a, b, q));
      out[i] = static_cast<float>((la * values[t.a] + lb * values[t.b] + lc * values[t.c]) / area);
    }
  });
  return out;
}

std::vector<float> TriangleSpread(const SampleTriangulation& tri, const std::vector<float>& values) {
  SPADE_CHECK(values.size() == tri.points.size(), "TriangleSpread: ", values.size(), " values for ",
              tri.points.size(), " samples");
  std::vector<float> spread_per_triangle(tri.triangles.size());
  for (size_t k = 0; k < tri.triangles.size(); ++k) {
    const Triangle& t = tri.triangles[k];
    spread_per_triangle[k] = std::max({values[t.a], values[t.b], values[t.c]}) -
                             std::min({values[t.a], values[t.b], values[t.c]});
  }
  std::vector<float> out(tri.pixel_triangle.size(), std::numeric_limits<float>::infinity());
  for (size_t i = 0; i < out.size(); ++i) {
    if (tri.pixel_triangle[i] >= 0) out[i] = spread_per_triangle[tri.pixel_triangle[i]];
  }
  return out;
}

}  // namespace spade
