#include "spade/train/synthetic.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "spade/io/image_io.h"
#include "spade/util/check.h"

namespace spade {
namespace {

SyntheticSceneOptions Small(std::uint64_t seed) {
  SyntheticSceneOptions o;
  o.size = {96, 128};
  o.seed = seed;
  return o;
}

TEST(Synthetic, SameSeedGivesTheSameSceneAndOtherSeedsDiffer) {
  const SyntheticScene a = GenerateSyntheticScene(Small(11));
  const SyntheticScene b = GenerateSyntheticScene(Small(11));
  const SyntheticScene c = GenerateSyntheticScene(Small(12));
  EXPECT_EQ(a.image.data, b.image.data);
  EXPECT_EQ(a.depth.depth_m, b.depth.depth_m);
  ASSERT_EQ(a.sparse.size(), b.sparse.size());
  for (size_t i = 0; i < a.sparse.size(); ++i) {
    EXPECT_EQ(a.sparse.points[i].u, b.sparse.points[i].u);
    EXPECT_EQ(a.sparse.points[i].depth_m, b.sparse.points[i].depth_m);
  }
  EXPECT_NE(a.image.data, c.image.data);
  EXPECT_NE(a.depth.depth_m, c.depth.depth_m);
  if (const char* dir = std::getenv("SPADE_SYNTHETIC_DUMP")) {  // for looking at scenes by eye
    for (int s = 0; s < 6; ++s) {
      SyntheticSceneOptions o;
      o.seed = s;
      WriteRgbImage(std::string(dir) + "/scene" + std::to_string(s) + ".png", GenerateSyntheticScene(o).image);
    }
  }
}

TEST(Synthetic, DepthIsPositiveWithinRangeAndConsistentWithTheRay) {
  for (std::uint64_t seed = 0; seed < 4; ++seed) {
    const SyntheticSceneOptions o = Small(seed);
    const SyntheticScene s = GenerateSyntheticScene(o);
    ASSERT_EQ(s.image.size, o.size);
    ASSERT_EQ(s.depth.size, o.size);
    long long valid = 0;
    for (int r = 0; r < o.size.height; ++r)
      for (int c = 0; c < o.size.width; ++c) {
        if (!s.depth.IsValid(r, c)) {
          EXPECT_EQ(s.range_m.at(r, c), 0.0f);
          continue;
        }
        ++valid;
        const float d = s.depth.at(r, c), range = s.range_m.at(r, c);
        EXPECT_GT(d, 0.0f);
        EXPECT_LE(range, o.max_range_m + 1e-4);
        // Pinhole: range = depth · |((c − cx)/fx, (r − cy)/fy, 1)|.
        const double x = (c - s.intrinsics.cx) / s.intrinsics.fx, y = (r - s.intrinsics.cy) / s.intrinsics.fy;
        EXPECT_NEAR(range, d * std::sqrt(x * x + y * y + 1), 1e-4 * range);
      }
    // The camera looks down at the seabed: most of the view is solid.
    EXPECT_GT(valid, o.size.NumPixels() / 3) << "seed " << seed;
  }
}

TEST(Synthetic, SparsePointsAreSlamLikeCountedAndExact) {
  for (std::uint64_t seed = 0; seed < 4; ++seed) {
    SyntheticSceneOptions o = Small(seed);
    o.size = {192, 256};
    const SyntheticScene s = GenerateSyntheticScene(o);
    EXPECT_GE(static_cast<int>(s.sparse.size()), o.points_min) << "seed " << seed;
    EXPECT_LE(static_cast<int>(s.sparse.size()), o.points_max);
    EXPECT_EQ(s.sparse.frame, o.size);
    for (const SparsePoint& p : s.sparse.points) {
      const int r = static_cast<int>(p.v), c = static_cast<int>(p.u);
      ASSERT_TRUE(s.depth.IsValid(r, c));
      EXPECT_EQ(p.depth_m, s.depth.at(r, c));  // no noise by default
      EXPECT_LT(p.depth_m, o.point_max_depth_m);
    }
    // Non-maximum suppression keeps points at least point_min_distance_px apart (Chebyshev).
    for (size_t i = 0; i < s.sparse.size(); ++i)
      for (size_t j = i + 1; j < s.sparse.size(); ++j) {
        const float du = std::abs(s.sparse.points[i].u - s.sparse.points[j].u);
        const float dv = std::abs(s.sparse.points[i].v - s.sparse.points[j].v);
        EXPECT_GT(std::max(du, dv), o.point_min_distance_px);
      }
  }
  SyntheticSceneOptions noisy = Small(3);
  noisy.size = {192, 256};
  noisy.point_depth_noise = 0.05;
  const SyntheticScene n = GenerateSyntheticScene(noisy);
  int differ = 0;
  for (const SparsePoint& p : n.sparse.points)
    differ += p.depth_m != n.depth.at(static_cast<int>(p.v), static_cast<int>(p.u));
  EXPECT_GT(differ, static_cast<int>(n.sparse.size()) / 2);
}

TEST(Synthetic, FartherPixelsAreCloserToTheBackscatterColour) {
  const SyntheticSceneOptions o = Small(5);
  const SyntheticScene s = GenerateSyntheticScene(o);
  // The model bounds every pixel: |I − B| = exp(−β r)·|J − B| <= exp(−β r)·max(B, 1 − B), plus 8-bit rounding.
  double near_dist = 0, far_dist = 0;
  long long near_n = 0, far_n = 0;
  double r_sorted_mid = 0;
  {
    std::vector<float> ranges;
    for (float r : s.range_m.data)
      if (r > 0) ranges.push_back(r);
    std::nth_element(ranges.begin(), ranges.begin() + ranges.size() / 2, ranges.end());
    r_sorted_mid = ranges[ranges.size() / 2];
  }
  for (int r = 0; r < o.size.height; ++r)
    for (int c = 0; c < o.size.width; ++c) {
      const double range = s.range_m.at(r, c);
      double dist = 0;
      for (int ch = 0; ch < 3; ++ch) {
        const double i = s.image.at(r, c, ch) / 255.0, b = s.backscatter[ch];
        const double bound = range > 0 ? std::exp(-s.attenuation[ch] * range) * std::max(b, 1 - b) : 0.0;
        EXPECT_LE(std::abs(i - b), bound + 0.5 / 255 + 1e-9);
        dist += std::abs(i - b);
      }
      if (range <= 0) continue;
      if (range < r_sorted_mid) near_dist += dist, ++near_n;
      else far_dist += dist, ++far_n;
    }
  ASSERT_GT(near_n, 0);
  ASSERT_GT(far_n, 0);
  EXPECT_GT(near_dist / near_n, 1.2 * (far_dist / far_n));
}

TEST(Synthetic, BadOptionsNameTheField) {
  SyntheticSceneOptions o;
  o.points_min = 300;
  try {
    GenerateSyntheticScene(o);
    FAIL() << "expected a throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("points_min"), std::string::npos);
  }
  o = SyntheticSceneOptions();
  o.seabed_amplitude_max_m = 5;
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace spade
