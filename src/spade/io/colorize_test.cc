#include "spade/io/colorize.h"

#include <gtest/gtest.h>

#include <cmath>

#include "spade/io/image_io.h"
#include "spade/testing/testing.h"
#include "spade/util/check.h"

namespace spade {
namespace {

TEST(Colorize, ColormapEndpointsMatchPublishedMaps) {
  std::uint8_t c[3];
  ColormapRgb(Colormap::kInferno, 0.0f, c);  // inferno(0) = (0, 0, 4) in matplotlib
  EXPECT_LE(c[0], 2);
  EXPECT_LE(c[1], 2);
  EXPECT_LE(c[2], 6);
  ColormapRgb(Colormap::kInferno, 1.0f, c);  // inferno(1) = (252, 255, 164)
  EXPECT_NEAR(c[0], 252, 3);
  EXPECT_NEAR(c[1], 255, 3);
  EXPECT_NEAR(c[2], 164, 4);
  // Turbo is Google's polynomial approximation: dark at 0, blue-dominant low, red-dominant at 1.
  ColormapRgb(Colormap::kTurbo, 0.0f, c);
  EXPECT_LT(c[0] + c[1] + c[2], 120);
  ColormapRgb(Colormap::kTurbo, 0.15f, c);
  EXPECT_GT(c[2], c[0]);
  EXPECT_GT(c[2], c[1]);
  ColormapRgb(Colormap::kTurbo, 1.0f, c);
  EXPECT_GT(c[0], 2 * c[1]);
  EXPECT_GT(c[0], 2 * c[2]);
  ColormapRgb(Colormap::kTurbo, 0.5f, c);  // turbo(0.5) is green-dominant
  EXPECT_GT(c[1], c[0]);
  EXPECT_GT(c[1], c[2]);
}

TEST(Colorize, NearIsWarmInvalidIsBlack) {
  DepthMap d({1, 4});
  d.Set(0, 0, 1.0f);
  d.Set(0, 1, 5.0f);
  d.Set(0, 2, 9.0f);
  ColorizeOptions options;
  options.colormap = Colormap::kInferno;
  options.min_value = 1.0f;
  options.max_value = 9.0f;
  ColorRange range;
  const ImageU8 image = ColorizeDepth(d, options, &range);
  EXPECT_EQ(range.low, 1.0f);
  EXPECT_EQ(range.high, 9.0f);
  std::uint8_t near[3], far[3];
  ColormapRgb(Colormap::kInferno, 1.0f, near);
  ColormapRgb(Colormap::kInferno, 0.0f, far);
  EXPECT_EQ(image.at(0, 0, 0), near[0]);
  EXPECT_EQ(image.at(0, 0, 2), near[2]);
  EXPECT_EQ(image.at(0, 2, 0), far[0]);
  EXPECT_EQ(image.at(0, 3, 0) + image.at(0, 3, 1) + image.at(0, 3, 2), 0);  // invalid pixel
}

TEST(Colorize, PercentileRangeIgnoresOutliers) {
  DepthMap d({1, 100});
  for (int c = 0; c < 100; ++c) d.Set(0, c, 1.0f + c * 0.01f);
  d.Set(0, 99, 1000.0f);  // outlier above the 98th percentile
  ColorRange range;
  ColorizeDepth(d, {}, &range);
  // NumPy's linear rule over 100 values: p2 at position 1.98 (1.01 + 0.98·0.01), p98 at 97.02.
  EXPECT_NEAR(range.low, 1.0198f, 1e-5);
  EXPECT_NEAR(range.high, 1.9702f, 1e-5);
}

TEST(Colorize, InverseDepthLargerIsWarmAndColourBarWidens) {
  InverseDepthMap inv({2, 3}, false);
  inv.values = {0.1f, 0.2f, 0.3f, 0.4f, 0.5f, NAN};
  ColorizeOptions options;
  options.colormap = Colormap::kInferno;
  options.low_percentile = 0;
  options.high_percentile = 100;
  const ImageU8 image = ColorizeInverseDepth(inv, options);
  EXPECT_GT(image.at(1, 1, 0), image.at(0, 0, 0));  // 0.5 (near) brighter than 0.1 in inferno
  EXPECT_EQ(image.at(1, 2, 0), 0);                  // NaN is black
  options.colour_bar = true;
  DepthMap d({60, 40});
  for (int r = 0; r < 60; ++r)
    for (int c = 0; c < 40; ++c) d.Set(r, c, 1.0f + r);
  const ImageU8 with_bar = ColorizeDepth(d, options);
  EXPECT_EQ(with_bar.size, (ImageSize{60, 40 + options.colour_bar_width}));
  EXPECT_EQ(with_bar.at(5, 3, 0), ColorizeDepth(d, ColorizeOptions{Colormap::kInferno, 0, 0, 0, 100}).at(5, 3, 0));
  long long bright = 0;  // some label pixels are drawn
  for (int r = 0; r < 60; ++r)
    for (int c = 40; c < with_bar.size.width; ++c) bright += with_bar.at(r, c, 1) > 128;
  EXPECT_GT(bright, 10);
  const std::string path = testing::TempDir() + "/bar.png";
  WriteColorPng(path, with_bar);
  EXPECT_EQ(ReadRgbImage(path).data, with_bar.data);
}

TEST(Colorize, RejectsBadOptionsAndEmptyMaps) {
  ColorizeOptions bad;
  bad.low_percentile = 99;
  bad.high_percentile = 2;
  EXPECT_THROW(bad.Check(), Error);
  bad = {};
  bad.min_value = 5;
  bad.max_value = 1;
  EXPECT_THROW(bad.Check(), Error);
  EXPECT_THROW(ColorizeDepth(DepthMap({2, 2})), Error);
  EXPECT_THROW(ParseColormap("jet"), Error);
  EXPECT_EQ(ParseColormap("Inferno"), Colormap::kInferno);
  EXPECT_THROW(WriteColorPng(testing::TempDir() + "/x.jpg", ImageU8({1, 1}, 3)), Error);
}

}  // namespace
}  // namespace spade
