#include "spade/geometry/interpolation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

namespace spade {
namespace {

std::vector<SparseSample> RandomSamples(int n, int h, int w, unsigned seed) {
  std::mt19937 rng(seed);
  std::vector<float> raster(static_cast<size_t>(h) * w, 0.0f);
  for (int k = 0; k < n; ++k) raster[rng() % raster.size()] = 1.0f + static_cast<float>(rng() % 1000) / 100.0f;
  return SamplesFromRaster(raster.data(), h, w);
}

TEST(Interpolation, NearestSamplesIsTheExactEuclideanDistance) {
  const int h = 37, w = 53;
  for (unsigned seed : {1u, 2u, 3u}) {
    const std::vector<SparseSample> s = RandomSamples(static_cast<int>(5 + seed * 7), h, w, seed);
    const NearestSampleMap m = NearestSamples(s, h, w);
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        double best = std::numeric_limits<double>::infinity();
        for (const SparseSample& p : s) best = std::min(best, std::hypot(double(p.x - x), double(p.y - y)));
        const size_t i = static_cast<size_t>(y) * w + x;
        ASSERT_NEAR(m.distance_px[i], best, 1e-4) << x << "," << y;
        const SparseSample& chosen = s.at(m.index[i]);
        ASSERT_NEAR(std::hypot(double(chosen.x - x), double(chosen.y - y)), best, 1e-4);
      }
    }
  }
  const NearestSampleMap none = NearestSamples({}, 4, 5);
  EXPECT_EQ(none.index[7], -1);
  EXPECT_TRUE(std::isinf(none.distance_px[7]));
}

TEST(Interpolation, LinearOnTheTriangulationIsExactForAPlaneAndNearestOutside) {
  const int h = 40, w = 60;
  std::vector<SparseSample> s = RandomSamples(30, h, w, 7);
  std::vector<float> plane(s.size());
  const auto f = [](double x, double y) { return 2.0 + 0.03 * x - 0.02 * y; };
  for (size_t i = 0; i < s.size(); ++i) plane[i] = static_cast<float>(f(s[i].x, s[i].y));
  const SampleTriangulation t = TriangulateSamples(s, h, w);
  const NearestSampleMap m = NearestSamples(s, h, w);
  const std::vector<float> v = InterpolateOnTriangulation(t, m, plane);
  int inside = 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const size_t i = static_cast<size_t>(y) * w + x;
      if (t.pixel_triangle[i] >= 0) {
        ++inside;
        EXPECT_NEAR(v[i], f(x, y), 1e-4);
      } else {
        EXPECT_EQ(v[i], plane[m.index[i]]);
      }
    }
  }
  EXPECT_GT(inside, h * w / 3);
  // Every sample has Delaunay neighbours, and the relation is symmetric.
  for (size_t i = 0; i < s.size(); ++i) {
    ASSERT_FALSE(t.neighbours[i].empty());
    for (int j : t.neighbours[i]) {
      const auto& back = t.neighbours[j];
      EXPECT_TRUE(std::find(back.begin(), back.end(), static_cast<int>(i)) != back.end());
    }
  }
  const std::vector<float> spread = TriangleSpread(t, plane);
  for (size_t i = 0; i < spread.size(); ++i) EXPECT_EQ(t.pixel_triangle[i] < 0, std::isinf(spread[i]));
}

}  // namespace
}  // namespace spade

namespace spade {
namespace {

TEST(Interpolation, ThinSamplesKeepsAtMostTheCapSpreadOverTheRaster) {
  const int h = 120, w = 160;
  std::vector<float> raster(static_cast<size_t>(h) * w, 2.0f);  // every pixel a sample
  const std::vector<SparseSample> all = SamplesFromRaster(raster.data(), h, w);
  const std::vector<SparseSample> kept = ThinSamples(all, h, w, 300);
  EXPECT_LE(kept.size(), 300u);
  EXPECT_GT(kept.size(), 200u);
  int left = 0, bottom = 0;
  for (const SparseSample& s : kept) left += s.x < w / 2, bottom += s.y >= h / 2;
  EXPECT_NEAR(left, static_cast<int>(kept.size()) / 2, static_cast<int>(kept.size()) / 10);
  EXPECT_NEAR(bottom, static_cast<int>(kept.size()) / 2, static_cast<int>(kept.size()) / 10);
  EXPECT_EQ(ThinSamples(kept, h, w, 300).size(), kept.size());  // under the cap: unchanged
}

}  // namespace
}  // namespace spade
