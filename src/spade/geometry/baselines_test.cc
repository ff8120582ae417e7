#include "spade/geometry/baselines.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "spade/util/check.h"

namespace spade {
namespace {

// Random distinct sample pixels of a depth field.
at::Tensor SampleField(const at::Tensor& field, int64_t n, uint64_t seed) {
  at::manual_seed(seed);
  const int64_t hw = field.size(2) * field.size(3);
  const at::Tensor idx = at::randperm(hw).narrow(0, 0, n);
  at::Tensor sparse = at::zeros_like(field);
  sparse.view({-1}).index_put_({idx}, field.reshape({-1}).index_select(0, idx));
  return sparse;
}

at::Tensor Plane(int64_t h, int64_t w) {
  const at::Tensor y = at::arange(h, at::kFloat).view({1, 1, h, 1});
  const at::Tensor x = at::arange(w, at::kFloat).view({1, 1, 1, w});
  return 2.0 + 0.01 * x + 0.005 * y + at::zeros({1, 1, h, w});
}

// Convex hull (Andrew's monotone chain) of the sample pixels, counter-clockwise in (x, y).
std::vector<IntPoint> Hull(std::vector<IntPoint> p) {
  std::sort(p.begin(), p.end(), [](auto a, auto b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
  auto cross = [](IntPoint o, IntPoint a, IntPoint b) { return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x); };
  std::vector<IntPoint> h(2 * p.size());
  size_t k = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && cross(h[k - 2], h[k - 1], p[i]) <= 0) --k;
    h[k++] = p[i];
  }
  for (size_t i = p.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross(h[k - 2], h[k - 1], p[i - 1]) <= 0) --k;
    h[k++] = p[i - 1];
  }
  h.resize(k - 1);
  return h;
}

TEST(Delaunay, LinearInterpolationIsExactOnAPlane) {
  const at::Tensor field = Plane(60, 80);
  const at::Tensor sparse = SampleField(field, 150, 11);
  const at::Tensor out = DelaunayLinearDepth(sparse, {});
  // Inside the convex hull every pixel is on a triangle of the planar samples: exact to float rounding.
  std::vector<IntPoint> pts;
  const at::Tensor nz = at::nonzero(sparse[0][0]);
  for (int64_t i = 0; i < nz.size(0); ++i) pts.push_back({nz[i][1].item<int64_t>(), nz[i][0].item<int64_t>()});
  const std::vector<IntPoint> hull = Hull(pts);
  int64_t inside = 0;
  float max_err = 0;
  for (int64_t y = 0; y < 60; ++y) {
    for (int64_t x = 0; x < 80; ++x) {
      bool in = true;
      for (size_t i = 0; i < hull.size() && in; ++i) {
        const IntPoint a = hull[i], b = hull[(i + 1) % hull.size()];
        in = (b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x) >= 0;
      }
      if (!in) continue;
      ++inside;
      max_err = std::max(max_err, std::abs(out[0][0][y][x].item<float>() - field[0][0][y][x].item<float>()));
    }
  }
  EXPECT_GT(inside, 60 * 80 / 2);
  EXPECT_LT(max_err, 1e-5f);  // float32 depth values ~2..3 m
  // Outside the hull nearest neighbour fills in: no empty pixel.
  EXPECT_EQ(at::eq(out, 0).sum().item<int64_t>(), 0);
  DelaunayInterpolationOptions no_fill;
  no_fill.nearest_outside_hull = false;
  EXPECT_EQ(at::gt(DelaunayLinearDepth(sparse, no_fill), 0).sum().item<int64_t>(), inside);
}

TEST(Delaunay, TriangulationOfASquareGridIsComplete) {
  // Cocircular and collinear points everywhere: a 5x5 grid must give 2·(4·4) triangles covering the square.
  std::vector<IntPoint> pts;
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 5; ++x) pts.push_back({3 * x, 3 * y});
  const auto tris = DelaunayTriangulate(pts);
  EXPECT_EQ(tris.size(), 32u);
  std::int64_t area2 = 0;
  for (const auto& t : tris) {
    const auto &a = pts[t.a], &b = pts[t.b], &c = pts[t.c];
    const std::int64_t o = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    EXPECT_GT(o, 0);
    area2 += o;
  }
  EXPECT_EQ(area2, 2 * 12 * 12);
  EXPECT_TRUE(DelaunayTriangulate({{0, 0}, {1, 1}, {2, 2}}).empty());  // collinear
  EXPECT_THROW(DelaunayTriangulate({{0, 0}, {5, 0}, {0, 5}, {5, 0}}), Error);
}

TEST(NearestNeighbour, SamplesKeepTheirValue) {
  const at::Tensor field = Plane(30, 40) + at::rand({1, 1, 30, 40});
  const at::Tensor sparse = SampleField(field, 25, 12);
  const at::Tensor out = NearestNeighbourDepth(sparse, {});
  const at::Tensor mask = at::gt(sparse, 0);
  EXPECT_TRUE(at::equal(out.masked_select(mask), sparse.masked_select(mask)));
  EXPECT_EQ(at::eq(out, 0).sum().item<int64_t>(), 0);
  // Every output value is one of the samples.
  const at::Tensor values = std::get<0>(at::_unique(sparse.masked_select(mask)));
  EXPECT_TRUE(at::isin(out, values).all().item<bool>());
  // A distance limit leaves far pixels empty.
  at::Tensor one = at::zeros({1, 1, 10, 10});
  one[0][0][0][0] = 3.0f;
  NearestNeighbourOptions near;
  near.max_distance_px = 2.0;
  const at::Tensor limited = NearestNeighbourDepth(one, near);
  EXPECT_EQ(limited[0][0][2][0].item<float>(), 3.0f);
  EXPECT_EQ(limited[0][0][2][1].item<float>(), 0.0f);
  // An element without samples stays empty; batch elements are independent.
  const at::Tensor batch = NearestNeighbourDepth(at::cat({one, at::zeros_like(one)}), {});
  EXPECT_EQ(batch[0].min().item<float>(), 3.0f);
  EXPECT_EQ(batch[1].max().item<float>(), 0.0f);
}

TEST(NearestNeighbour, EveryPixelTakesASampleAtTheSmallestDistance) {
  // Brute force over all samples, with many samples (the dense-stereo case) and a distance limit on the diagonal.
  const int64_t h = 45, w = 61;
  const at::Tensor sparse = SampleField(Plane(h, w) + at::rand({1, 1, h, w}), 300, 5);
  NearestNeighbourOptions limited;
  limited.max_distance_px = std::sqrt(8.0);  // exactly 2 px along both axes
  const at::Tensor out = NearestNeighbourDepth(sparse, {});
  const at::Tensor out_limited = NearestNeighbourDepth(sparse, limited);
  const at::Tensor s = sparse.contiguous(), o = out.contiguous(), ol = out_limited.contiguous();
  const float *sp = s.data_ptr<float>(), *op = o.data_ptr<float>(), *lp = ol.data_ptr<float>();
  int64_t mismatches = 0, limit_errors = 0;
  for (int64_t y = 0; y < h; ++y) {
    for (int64_t x = 0; x < w; ++x) {
      const float got = op[y * w + x];
      int64_t best = -1;
      bool value_at_best = false;
      for (int64_t i = 0; i < h * w; ++i) {
        if (sp[i] <= 0) continue;
        const int64_t dx = i % w - x, dy = i / w - y, d2 = dx * dx + dy * dy;
        if (best < 0 || d2 < best) {
          best = d2;
          value_at_best = false;
        }
        if (d2 == best && sp[i] == got) value_at_best = true;
      }
      mismatches += !value_at_best;
      const float limited_value = lp[y * w + x];
      const bool kept = limited_value > 0;
      limit_errors += kept != (best <= 8) || (kept && limited_value != got);
    }
  }
  EXPECT_EQ(mismatches, 0);
  EXPECT_EQ(limit_errors, 0);
}

TEST(GuidedPropagation, RespectsAColourEdgeBetterThanNearest) {
  // Two fronto-parallel planes: left (x < 20) 2 m and dark, right 5 m and bright; samples near each side's far
  // end, so nearest neighbour bleeds the left depth across the edge.
  const int64_t h = 30, w = 40;
  at::Tensor gt = at::full({1, 1, h, w}, 2.0f);
  gt.narrow(3, 20, 20).fill_(5.0f);
  at::Tensor guide = at::full({1, 3, h, w}, 0.2f);
  guide.narrow(3, 20, 20).fill_(0.8f);
  at::Tensor sparse = at::zeros_like(gt);
  for (int64_t y = 2; y < h; y += 6) {
    sparse[0][0][y][17] = 2.0f;
    sparse[0][0][y][37] = 5.0f;
  }
  const at::Tensor nn = NearestNeighbourDepth(sparse, {});
  const at::Tensor guided = GuidedPropagationDepth(sparse, guide, {});
  const double nn_err = (nn - gt).abs().mean().item<double>();
  const double guided_err = (guided - gt).abs().mean().item<double>();
  EXPECT_GT(nn_err, 0.3);
  EXPECT_EQ(guided_err, 0.0);
  // Without colour cost it is a (geodesic = chessboard-ish) nearest neighbour and fails like NN.
  GuidedPropagationOptions blind;
  blind.colour_weight = 0;
  EXPECT_GT((GuidedPropagationDepth(sparse, guide, blind) - gt).abs().mean().item<double>(), 0.3);
  EXPECT_THROW(GuidedPropagationDepth(sparse, guide.narrow(3, 0, 20), {}), Error);
}

}  // namespace
}  // namespace spade
