#include "spade/io/line_plot.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "spade/io/image_io.h"
#include "spade/testing/testing.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

TEST(LinePlot, CategoricalAndNumericAxes) {
  if (!LinePlotAvailable()) GTEST_SKIP() << "skipped: no OpenCV in this build";
  const std::string dir = testing::TempDir();
  LinePlotData sweep;
  sweep.x_label = "sparse points";
  sweep.y_label = "MAE (m)";
  sweep.x_ticks = {"200", "100", "50"};
  LinePlotSeries spade;
  spade.name = "spade";
  spade.values = {0.1, 0.2, std::nan("")};  // NaN: a gap
  sweep.series.push_back(spade);
  DrawLinePlot(dir + "/sweep.png", sweep);
  EXPECT_GT(ReadFileToString(dir + "/sweep.png").size(), 1000u);

  LinePlotData loss;
  loss.y_from_zero = false;
  LinePlotSeries s;
  s.x = {10, 20, 30};
  s.values = {0.5, 0.4, 0.45};
  loss.series.push_back(s);
  DrawLinePlot(dir + "/loss.png", loss);
  EXPECT_GT(ReadFileToString(dir + "/loss.png").size(), 1000u);

  sweep.series[0].values.pop_back();  // 2 values for 3 ticks
  testing::ExpectErrorContaining([&] { DrawLinePlot(dir + "/bad.png", sweep); }, {"bad.png", "2 values for 3 ticks"});
  loss.series[0].x.pop_back();
  testing::ExpectErrorContaining([&] { DrawLinePlot(dir + "/bad.png", loss); }, {"3 values at 2 x positions"});
  EXPECT_FALSE(FileExists(dir + "/bad.png"));
}

TEST(LinePlot, LogAxisSkipsNonPositiveValuesAndTheMarginFitsTheTickLabels) {
  if (!LinePlotAvailable()) GTEST_SKIP() << "skipped: no OpenCV in this build";
  const std::string dir = testing::TempDir();
  LinePlotData loss;
  loss.y_from_zero = false;
  loss.y_label = "loss";
  LinePlotSeries s;
  for (int step = 1; step <= 200; ++step) {
    s.x.push_back(step);
    s.values.push_back(1500.0 * std::exp(-step / 10.0) + 0.4);  // 1357 → 0.4: a log axis (ChoosePlotAxis)
  }
  s.values[5] = 0;  // no place on a log axis: a gap, not a crash
  s.values[6] = std::nan("");
  loss.series.push_back(s);
  DrawLinePlot(dir + "/log.png", loss);
  EXPECT_EQ(ReadRgbImage(dir + "/log.png").size, (ImageSize{600, 900}));
  loss.y_scale = AxisScale::kLog;  // forced, with every value 0: still an axis
  std::fill(loss.series[0].values.begin(), loss.series[0].values.end(), 0.0);
  DrawLinePlot(dir + "/zeros.png", loss);
  EXPECT_GT(ReadFileToString(dir + "/zeros.png").size(), 1000u);

  // Long tick labels ("0.3306") widen the left margin so that the rotated y label stays clear of them.
  LinePlotData flat = loss;
  flat.y_scale = AxisScale::kAuto;
  for (size_t i = 0; i < flat.series[0].values.size(); ++i) flat.series[0].values[i] = 0.3306 + 1e-5 * (i % 100);
  DrawLinePlot(dir + "/flat.png", flat);
  EXPECT_GT(ReadRgbImage(dir + "/flat.png").size.width, 900);
}

}  // namespace
}  // namespace spade
