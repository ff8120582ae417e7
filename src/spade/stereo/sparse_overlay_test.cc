#include "spade/stereo/sparse_overlay.h"

#include <gtest/gtest.h>

#include "spade/util/check.h"

namespace spade {
namespace {

TEST(SparseOverlay, LegendIsAppendedOnTheRightAndCountsPointsBeyondTheRange) {
  const ImageU8 grey(ImageSize{200, 160}, 1, 128);
  SparsePoints pts;
  pts.frame = {200, 160};
  pts.points = {{40.5f, 50.5f, 0.5f}, {80.5f, 100.5f, 3.0f}, {120.5f, 150.5f, 9.0f}};  // below, inside, above
  SparseOverlayOptions options;
  options.min_depth_m = 1.0f;
  options.max_depth_m = 6.0f;
  ColorRange used;
  const ImageU8 with_legend = DrawSparseOverlay(grey, pts, options, &used);
  EXPECT_EQ(used.low, 1.0f);
  EXPECT_EQ(used.high, 6.0f);
  EXPECT_EQ(used.below_low, 1);
  EXPECT_EQ(used.above_high, 1);
  options.legend = false;
  const ImageU8 plain = DrawSparseOverlay(grey, pts, options);
  ASSERT_EQ(plain.size, grey.size);
  ASSERT_EQ(with_legend.size.height, 200);
  ASSERT_GT(with_legend.size.width, 160 + 30);
  // The image part keeps its pixels and coordinates; dots beyond the range take the end colours.
  for (int r = 0; r < 200; ++r)
    for (int c = 0; c < 160; ++c)
      for (int ch = 0; ch < 3; ++ch) ASSERT_EQ(with_legend.at(r, c, ch), plain.at(r, c, ch)) << r << "," << c;
  std::uint8_t near_rgb[3], far_rgb[3];
  ColormapRgb(Colormap::kTurbo, 1.0f, near_rgb);
  ColormapRgb(Colormap::kTurbo, 0.0f, far_rgb);
  for (int ch = 0; ch < 3; ++ch) {
    EXPECT_EQ(plain.at(50, 40, ch), near_rgb[ch]);
    EXPECT_EQ(plain.at(150, 120, ch), far_rgb[ch]);
  }
  // The legend shows the turbo scale: near (red-dominant) above far (blue-dominant).
  long long warm_rows_above = 0, cold_rows_below = 0;
  for (int r = 0; r < 200; ++r)
    for (int c = 160; c < with_legend.size.width; ++c) {
      const std::uint8_t red = with_legend.at(r, c, 0), blue = with_legend.at(r, c, 2);
      warm_rows_above += r < 100 && red > 2 * blue + 40;
      cold_rows_below += r >= 100 && blue > 2 * red + 40;
    }
  EXPECT_GT(warm_rows_above, 50);
  EXPECT_GT(cold_rows_below, 50);
}

TEST(SparseOverlay, NoPointsAndNoRangeMeansNoLegend) {
  const ImageU8 image(ImageSize{40, 50}, 3, 10);
  ColorRange used;
  const ImageU8 out = DrawSparseOverlay(image, SparsePoints{}, {}, &used);
  EXPECT_EQ(out.size, image.size);
  EXPECT_EQ(out.data, image.data);
  SparseOverlayOptions bad;
  bad.radius_px = 0;
  EXPECT_THROW(DrawSparseOverlay(image, SparsePoints{}, bad), Error);
}

}  // namespace
}  // namespace spade
