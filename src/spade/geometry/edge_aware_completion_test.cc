#include "spade/geometry/edge_aware_completion.h"

#include <gtest/gtest.h>

#include <cmath>

#include "spade/util/check.h"

namespace spade {
namespace {

// A piecewise-planar scene: a near plane (dark) on the left of column `edge`, a far plane (bright) on the right,
// the image edge exactly on the depth edge. Samples on a regular grid that straddles the edge, none on it.
struct Scene {
  int h = 60, w = 80, edge = 41;
  std::vector<float> depth, sparse;
  ImageF guide;
  Scene() : depth(static_cast<size_t>(h) * w), sparse(depth.size(), 0.0f), guide(ImageSize{h, w}, 3) {
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const bool near = x < edge;
        depth[static_cast<size_t>(y) * w + x] =
            static_cast<float>(near ? 1.0 + 0.002 * x + 0.001 * y : 3.0 + 0.003 * x - 0.002 * y);
        for (int c = 0; c < 3; ++c) guide.at(y, x, c) = near ? 0.2f : 0.8f;
      }
    }
    for (int y = 2; y < h; y += 8) {
      for (int x = 3; x < w; x += 9) sparse[static_cast<size_t>(y) * w + x] = depth[static_cast<size_t>(y) * w + x];
    }
  }
};

TEST(EdgeAwareCompletion, PlacesTheDepthEdgeOnTheImageEdge) {
  const Scene s;
  const EdgeAwareCompletion c = CompleteDepthEdgeAware(s.sparse, s.guide, EdgeAwareCompletionOptions());
  double max_rel = 0, linear_max_rel = 0;
  for (size_t i = 0; i < s.depth.size(); ++i) {
    max_rel = std::max(max_rel, std::abs(c.depth_m[i] - s.depth[i]) / double(s.depth[i]));
    linear_max_rel = std::max(linear_max_rel, std::abs(c.linear_m[i] - s.depth[i]) / double(s.depth[i]));
  }
  // Linear interpolation mixes the planes in the triangles across the edge (~100 % off next to it); the
  // edge-aware solve keeps each plane on its side. Not exact: outside the samples' hull and in the triangles
  // across the edge depth is diffused (harmonic in ln depth), which bends a tilted plane slightly.
  EXPECT_GT(linear_max_rel, 0.5);
  EXPECT_LT(max_rel, 0.03);
  // Samples are kept (data weight 100 against the smoothness).
  for (int y = 2; y < s.h; y += 8) {
    for (int x = 3; x < s.w; x += 9) {
      const size_t i = static_cast<size_t>(y) * s.w + x;
      EXPECT_NEAR(c.depth_m[i], s.depth[i], 0.01 * s.depth[i]);
    }
  }
}

TEST(EdgeAwareCompletion, ExactForOnePlaneSampledEverywhereInsideTheHull) {
  // One plane, no image edge: the prior keeps the linear interpolation (exact for a plane) inside the hull.
  Scene s;
  for (size_t i = 0; i < s.depth.size(); ++i) {
    const int x = static_cast<int>(i % s.w), y = static_cast<int>(i / s.w);
    s.depth[i] = static_cast<float>(2.0 + 0.001 * x + 0.0005 * y);
    for (int ch = 0; ch < 3; ++ch) s.guide.at(y, x, ch) = 0.5f;
    if (s.sparse[i] > 0) s.sparse[i] = s.depth[i];
  }
  const EdgeAwareCompletion c = CompleteDepthEdgeAware(s.sparse, s.guide, EdgeAwareCompletionOptions());
  for (size_t i = 0; i < s.depth.size(); ++i) {
    if (c.triangulation.pixel_triangle[i] >= 0) {
      EXPECT_NEAR(c.depth_m[i], s.depth[i], 1e-3 * s.depth[i]);
    }
  }
}

TEST(EdgeAwareCompletion, RejectsBadInputsAndHandlesNoSamples) {
  const Scene s;
  EdgeAwareCompletionOptions bad;
  bad.colour_sigma = 0;
  EXPECT_THROW(CompleteDepthEdgeAware(s.sparse, s.guide, bad), Error);
  EXPECT_THROW(CompleteDepthEdgeAware(std::vector<float>(10, 0.0f), s.guide, {}), Error);
  ImageF nan_guide = s.guide;
  nan_guide.data[5] = std::nanf("");
  EXPECT_THROW(CompleteDepthEdgeAware(s.sparse, nan_guide, {}), Error);
  const EdgeAwareCompletion empty = CompleteDepthEdgeAware(std::vector<float>(s.depth.size(), 0.0f), s.guide, {});
  for (float d : empty.depth_m) EXPECT_EQ(d, 0.0f);
  // One sample: constant depth everywhere.
  std::vector<float> one(s.depth.size(), 0.0f);
  one[100] = 4.0f;
  const EdgeAwareCompletion single = CompleteDepthEdgeAware(one, s.guide, {});
  for (float d : single.depth_m) EXPECT_NEAR(d, 4.0f, 1e-3);
}

// A dense input (every pixel of a 120x160 raster): the support is thinned, every sample still a data term.
TEST(EdgeAwareCompletion, DenseInputsKeepEverySampleWithABoundedSupport) {
  const int h = 120, w = 160;
  std::vector<float> sparse(static_cast<size_t>(h) * w);
  ImageF guide(ImageSize{h, w}, 3, 0.5f);
  for (size_t i = 0; i < sparse.size(); ++i)  // a curved surface: not what the thinned support's linear prior gives
    sparse[i] = 1.0f + 0.01f * static_cast<float>(i % w) + 1e-4f * static_cast<float>((i / w) * (i / w));
  EdgeAwareCompletionOptions o;
  o.max_support_samples = 500;
  const EdgeAwareCompletion c = CompleteDepthEdgeAware(sparse, guide, o);
  EXPECT_LE(c.samples.size(), 500u);
  for (size_t i = 0; i < sparse.size(); ++i) ASSERT_NEAR(c.depth_m[i], sparse[i], 0.005 * sparse[i]) << i;
}

TEST(EdgeAwareCompletion, GuideImageIsTheAlignCornersResizeInZeroOne) {
  ImageU8 rgb(ImageSize{2, 2}, 3);
  rgb.at(0, 0, 0) = 0;
  rgb.at(0, 1, 0) = 255;
  rgb.at(1, 0, 0) = 0;
  rgb.at(1, 1, 0) = 255;
  const ImageF g = GuideImage(rgb, ImageSize{3, 3});
  EXPECT_FLOAT_EQ(g.at(1, 0, 0), 0.0f);
  EXPECT_FLOAT_EQ(g.at(1, 1, 0), 0.5f);
  EXPECT_FLOAT_EQ(g.at(2, 2, 0), 1.0f);
}

}  // namespace
}  // namespace spade
