#include "spade/io/line_plot.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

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

}  // namespace
}  // namespace spade
