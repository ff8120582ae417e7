#include "spade/app/figure.h"

#include <gtest/gtest.h>

#include <string>

#include "spade/util/check.h"

namespace spade {
namespace {

// Pixels brighter than the figure's background (text is drawn in light grey) in rows [r0, r1), columns [c0, c1).
long long BrightPixels(const ImageU8& image, int r0, int r1, int c0, int c1) {
  long long n = 0;
  for (int r = r0; r < r1; ++r)
    for (int c = c0; c < c1; ++c) n += image.at(r, c, 0) > 100;
  return n;
}

TEST(Figure, LongLabelsWrapWithinTheirPanelAndTheStripGrows) {
  const FigureOptions o;  // panels 300 high, gap 8, label strip 30, title strip 36
  const std::string label = "a label much longer than its narrow panel is wide";
  const ImageU8 fig = ComposeFigure({{ImageU8(ImageSize{300, 60}, 3, 0), label}, {ImageU8(ImageSize{300, 200}, 3, 0), ""}},
                                    "t", o);
  const int label_height = fig.size.height - o.title_height - o.panel_height - o.gap_px;
  EXPECT_GT(label_height, o.label_height);  // several lines
  const int second_panel_x = o.gap_px + 60 + o.gap_px;
  EXPECT_GT(BrightPixels(fig, o.title_height, o.title_height + label_height, 0, second_panel_x), 100);
  // Nothing of it runs over the second panel (whose own label is empty).
  EXPECT_EQ(BrightPixels(fig, o.title_height, o.title_height + label_height, second_panel_x, fig.size.width), 0);

  // Labels that fit keep the usual layout.
  const ImageU8 plain = ComposeFigure({{ImageU8(ImageSize{300, 400}, 3, 0), "RGB"}}, "t", o);
  EXPECT_EQ(plain.size.height, o.title_height + o.label_height + o.panel_height + o.gap_px);
}

TEST(Figure, ATitleWiderThanTheFigureWrapsInsteadOfRunningOffIt) {
  const FigureOptions o;
  std::string title;
  for (int i = 0; i < 12; ++i) title += "MAE 0.235 m, AbsRel 0.075 | ";
  const ImageU8 fig = ComposeFigure({{ImageU8(ImageSize{300, 300}, 3, 0), "a"}}, title, o);
  const int title_height = fig.size.height - o.label_height - o.panel_height - o.gap_px;
  EXPECT_GT(title_height, o.title_height);
  EXPECT_GT(BrightPixels(fig, 0, title_height, 0, fig.size.width), 500);
  EXPECT_EQ(BrightPixels(fig, 0, title_height, fig.size.width - o.gap_px, fig.size.width), 0);  // right margin clear
}

TEST(Figure, AbsErrorBarIsSizedForThePictureAndCapsTheSaturatedEnd) {
  DepthMap gt(ImageSize{500, 300}), pred(ImageSize{500, 300});
  for (int r = 0; r < 500; ++r)
    for (int c = 0; c < 300; ++c) {
      gt.Set(r, c, 2.0f);
      pred.Set(r, c, 2.0f + 0.002f * r);  // errors 0 .. 1 m
    }
  const ImageU8 within = ColorizeAbsError(pred, gt, 2.0f);  // no error above max_m
  const ImageU8 beyond = ColorizeAbsError(pred, gt, 0.5f);  // half the errors above: "> 0.5", capped
  // Labels sized for a 500-pixel-high picture need more than the minimum 100 pixels.
  EXPECT_GT(within.size.width, 300 + 100);
  std::uint8_t top[3];
  ColormapRgb(Colormap::kInferno, 1.0f, top);
  const auto top_coloured = [&](const ImageU8& image) {
    long long n = 0;
    for (int r = 0; r < image.size.height; ++r)
      for (int c = 300; c < image.size.width; ++c)
        n += image.at(r, c, 0) == top[0] && image.at(r, c, 1) == top[1] && image.at(r, c, 2) == top[2];
    return n;
  };
  EXPECT_GT(top_coloured(beyond), top_coloured(within) + 20);  // the cap above the bar
}

}  // namespace
}  // namespace spade
