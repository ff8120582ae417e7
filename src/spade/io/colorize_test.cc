#include "spade/io/colorize.h"

#include <gtest/gtest.h>

#include <algorithm>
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

// One sparse point's plane: 2.5 m with float noise. Its automatic range is widened to 1e-4 of the value, so every
// pixel takes (nearly) the middle colour (the noise spread over the map gave a speckle of clip colours).
TEST(Colorize, ANearlyConstantMapIsOneColour) {
  DepthMap d({3, 3});
  const float noisy[] = {2.4999998f, 2.5f, 2.5000002f};
  for (int i = 0; i < 9; ++i) d.Set(i / 3, i % 3, noisy[i % 3]);
  ColorRange range;
  const ImageU8 image = ColorizeDepth(d, {}, &range);
  EXPECT_NEAR(range.low, 2.5f - 1.25e-4f, 1e-6);
  EXPECT_NEAR(range.high, 2.5f + 1.25e-4f, 1e-6);
  for (size_t i = 3; i < image.data.size(); ++i) EXPECT_NEAR(image.data[i], image.data[i % 3], 2) << i;  // 1/625 apart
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
  EXPECT_EQ(with_bar.size.height, 60);
  EXPECT_GT(with_bar.size.width, 40 + 30);  // as wide as its labels need
  EXPECT_EQ(with_bar.at(5, 3, 0), ColorizeDepth(d, ColorizeOptions{Colormap::kInferno, 0, 0, 0, 100}).at(5, 3, 0));
  options.colour_bar_width = 300;  // a minimum width
  EXPECT_EQ(ColorizeDepth(d, options).size, (ImageSize{60, 40 + 300}));
  options.colour_bar_width = 0;
  long long bright = 0;  // some label pixels are drawn
  for (int r = 0; r < 60; ++r)
    for (int c = 40; c < with_bar.size.width; ++c) bright += with_bar.at(r, c, 1) > 128;
  EXPECT_GT(bright, 10);
  const std::string path = testing::TempDir() + "/bar.png";
  WriteColorPng(path, with_bar);
  EXPECT_EQ(ReadRgbImage(path).data, with_bar.data);
}

// Pixel c of row 0 equals `rgb`.
void ExpectPixel(const ImageU8& image, int c, const std::uint8_t rgb[3], const char* what) {
  for (int ch = 0; ch < 3; ++ch) EXPECT_EQ(image.at(0, c, ch), rgb[ch]) << what << ", channel " << ch;
}

TEST(Colorize, ClippedPixelsTakeTheClipColoursInvalidStayBlackInRangeUnchanged) {
  DepthMap d({1, 6});
  const float depths[5] = {0.5f, 1.0f, 5.0f, 9.0f, 12.0f};  // below, at the ends, inside, above [1, 9]
  for (int c = 0; c < 5; ++c) d.Set(0, c, depths[c]);      // column 5 stays invalid
  ColorizeOptions options;
  options.min_value = 1.0f;
  options.max_value = 9.0f;
  ColorRange range;
  const ImageU8 marked = ColorizeDepth(d, options, &range);
  EXPECT_EQ(range.below_low, 1);
  EXPECT_EQ(range.above_high, 1);
  std::uint8_t near_clip[3], far_clip[3], warm[3], middle[3], cold[3];
  ColormapClipRgb(Colormap::kTurbo, true, near_clip);
  ColormapClipRgb(Colormap::kTurbo, false, far_clip);
  ColormapRgb(Colormap::kTurbo, 1.0f, warm);
  ColormapRgb(Colormap::kTurbo, 0.5f, middle);
  ColormapRgb(Colormap::kTurbo, 0.0f, cold);
  const std::uint8_t white[3] = {255, 255, 255}, magenta[3] = {255, 0, 255}, black[3] = {0, 0, 0};
  ExpectPixel(marked, 0, white, "nearer than the range (turbo)");
  ExpectPixel(marked, 4, magenta, "farther than the range");
  ExpectPixel(marked, 5, black, "invalid");
  ExpectPixel(marked, 1, warm, "at the near end");
  ExpectPixel(marked, 2, middle, "inside");
  ExpectPixel(marked, 3, cold, "at the far end");
  // The clip colours are none of the map's: they cannot be mistaken for a depth.
  for (float t = 0; t <= 1.0f; t += 1.0f / 256) {
    std::uint8_t c[3];
    ColormapRgb(Colormap::kTurbo, t, c);
    EXPECT_FALSE(std::equal(c, c + 3, near_clip)) << t;
    EXPECT_FALSE(std::equal(c, c + 3, far_clip)) << t;
  }

  // Unmarked: the ends' colours beyond the range, every other pixel as before.
  options.mark_out_of_range = false;
  const ImageU8 clamped = ColorizeDepth(d, options);
  ExpectPixel(clamped, 0, warm, "clamped near");
  ExpectPixel(clamped, 4, cold, "clamped far");
  for (int c : {1, 2, 3, 5})
    for (int ch = 0; ch < 3; ++ch) EXPECT_EQ(clamped.at(0, c, ch), marked.at(0, c, ch)) << c;

  // Inferno's warm end is pale yellow, so nearer than the range is cyan there.
  options.mark_out_of_range = true;
  options.colormap = Colormap::kInferno;
  const std::uint8_t cyan[3] = {0, 255, 255};
  const ImageU8 inferno = ColorizeDepth(d, options);
  ExpectPixel(inferno, 0, cyan, "nearer than the range (inferno)");
  ExpectPixel(inferno, 4, magenta, "farther than the range (inferno)");
  ExpectPixel(inferno, 5, black, "invalid (inferno)");

  // Inverse depth: larger is nearer, so above the range takes the near (warm) clip colour.
  InverseDepthMap inv({1, 4}, false);
  inv.values = {0.05f, 0.3f, 2.0f, NAN};
  options.colormap = Colormap::kTurbo;
  options.min_value = 0.1f;
  options.max_value = 1.0f;
  const ImageU8 inv_image = ColorizeInverseDepth(inv, options, &range);
  EXPECT_EQ(range.below_low, 1);
  EXPECT_EQ(range.above_high, 1);
  ExpectPixel(inv_image, 0, magenta, "inverse depth below the range: farther");
  ExpectPixel(inv_image, 2, white, "inverse depth above the range: nearer");
  ExpectPixel(inv_image, 3, black, "non-finite inverse depth");
  std::uint8_t inside[3];
  ColormapRgb(Colormap::kTurbo, (0.3f - 0.1f) / (1.0f - 0.1f), inside);
  ExpectPixel(inv_image, 1, inside, "inverse depth inside the range");
}

// Pixels of the colour bar (columns >= picture_width) equal to rgb.
long long BarPixelsOf(const ImageU8& image, int picture_width, const std::uint8_t rgb[3]) {
  long long n = 0;
  for (int r = 0; r < image.size.height; ++r)
    for (int c = picture_width; c < image.size.width; ++c)
      n += image.at(r, c, 0) == rgb[0] && image.at(r, c, 1) == rgb[1] && image.at(r, c, 2) == rgb[2];
  return n;
}

TEST(Colorize, ColourBarCapsShowClippingOnlyWhereItHappens) {
  DepthMap d({200, 100});
  for (int r = 0; r < 200; ++r)
    for (int c = 0; c < 100; ++c) d.Set(r, c, 0.5f + 0.05f * r);  // 0.5 .. 10.45 m
  ColorizeOptions options;
  options.colormap = Colormap::kInferno;  // its clip colours (cyan, magenta) appear nowhere else in a bar
  options.colour_bar = true;
  std::uint8_t near_clip[3], far_clip[3];
  ColormapClipRgb(Colormap::kInferno, true, near_clip);
  ColormapClipRgb(Colormap::kInferno, false, far_clip);
  options.min_value = 2;
  options.max_value = 8;
  const ImageU8 both = ColorizeDepth(d, options);
  EXPECT_GT(BarPixelsOf(both, 100, near_clip), 10);
  EXPECT_GT(BarPixelsOf(both, 100, far_clip), 10);
  options.min_value = 0.1f;  // only the far end clips
  const ImageU8 far_only = ColorizeDepth(d, options);
  EXPECT_EQ(BarPixelsOf(far_only, 100, near_clip), 0);
  EXPECT_GT(BarPixelsOf(far_only, 100, far_clip), 10);
  options.max_value = 20;  // nothing clips: no caps
  const ImageU8 none = ColorizeDepth(d, options);
  EXPECT_EQ(BarPixelsOf(none, 100, near_clip), 0);
  EXPECT_EQ(BarPixelsOf(none, 100, far_clip), 0);
  options.min_value = 2;  // clipped but not marked: no clip colour anywhere, picture included
  options.max_value = 8;
  options.mark_out_of_range = false;
  const ImageU8 unmarked = ColorizeDepth(d, options);
  EXPECT_EQ(BarPixelsOf(unmarked, 0, near_clip), 0);
  EXPECT_EQ(BarPixelsOf(unmarked, 0, far_clip), 0);
}

TEST(Colorize, ColourBarTextGrowsWithThePictureAndBadBarsThrow) {
  ColourBarOptions bar;
  bar.warm_value = 1.5f;
  bar.cold_value = 12.0f;
  bar.caption = "depth (m)";
  const ImageU8 small = AppendColourBar(ImageU8({150, 10}, 3), bar);
  const ImageU8 large = AppendColourBar(ImageU8({600, 10}, 3), bar);
  // Labels are sized for the picture's height (a figure scales it down): a 4x taller picture, a much wider bar.
  EXPECT_GT(large.size.width - 10, 2 * (small.size.width - 10));
  const std::uint8_t white[3] = {255, 255, 255};
  EXPECT_GT(BarPixelsOf(large, 10, white), 4 * BarPixelsOf(small, 10, white));
  // A saturated end is capped in its own colour; kClosed ends have no cap.
  bar.colormap = Colormap::kInferno;
  bar.warm_end = ColourBarEnd::kSaturated;
  std::uint8_t warm[3], near_clip[3];
  ColormapRgb(Colormap::kInferno, 1.0f, warm);
  ColormapClipRgb(Colormap::kInferno, true, near_clip);
  const ImageU8 saturated = AppendColourBar(ImageU8({300, 10}, 3), bar);
  bar.warm_end = ColourBarEnd::kClosed;
  const ImageU8 closed = AppendColourBar(ImageU8({300, 10}, 3), bar);
  EXPECT_GT(BarPixelsOf(saturated, 10, warm), BarPixelsOf(closed, 10, warm) + 10);
  EXPECT_EQ(BarPixelsOf(saturated, 10, near_clip), 0);
  bar.cold_value = bar.warm_value;
  EXPECT_THROW(AppendColourBar(ImageU8({300, 10}, 3), bar), Error);
  bar.cold_value = 12.0f;
  EXPECT_THROW(AppendColourBar(ImageU8({300, 10}, 1), bar), Error);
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
