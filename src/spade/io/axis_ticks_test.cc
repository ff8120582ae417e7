#include "spade/io/axis_ticks.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

namespace spade {
namespace {

TEST(AxisTicks, StepsAreOneTwoOrFiveTimesAPowerOfTen) {
  EXPECT_DOUBLE_EQ(NiceTickStep(35, 5), 5);
  EXPECT_DOUBLE_EQ(NiceTickStep(2.63, 5), 0.5);
  EXPECT_DOUBLE_EQ(NiceTickStep(0.0012, 5), 0.0002);
  EXPECT_DOUBLE_EQ(NiceTickStep(120000, 5), 20000);
  EXPECT_DOUBLE_EQ(NiceTickStep(2, 5), 0.5);
  EXPECT_DOUBLE_EQ(NiceTickStep(2, 5, /*integer_step=*/true), 1);  // training steps 1..3: no "1.5"
  EXPECT_DOUBLE_EQ(NiceTickStep(0, 5), 1);
  EXPECT_DOUBLE_EQ(NiceTickStep(NAN, 5), 1);
}

TEST(AxisTicks, TicksAreExactMultiplesWithinTheRange) {
  EXPECT_EQ(NiceTicks(2.17, 4.8, 5), (std::vector<double>{2.5, 3.0, 3.5, 4.0, 4.5}));
  EXPECT_EQ(NiceTicks(0, 1, 5), (std::vector<double>{0, 0.2, 2 * 0.2, 3 * 0.2, 4 * 0.2, 1}));  // k·step
  EXPECT_EQ(NiceTicks(8, 2, 3), (std::vector<double>{2, 4, 6, 8}));  // swapped ends
  EXPECT_EQ(NiceTicks(3, 3, 5), (std::vector<double>{3}));
  EXPECT_TRUE(NiceTicks(0, INFINITY, 5).empty());
}

TEST(AxisTicks, LabelsHaveTheDecimalsTheStepNeeds) {
  EXPECT_EQ(FormatTick(0.25, 0.05), "0.25");
  EXPECT_EQ(FormatTick(300, 50), "300");
  EXPECT_EQ(FormatTick(3.0, 0.5), "3.0");
  EXPECT_EQ(FormatTick(-1e-17, 0.1), "0.0");  // not "-0.0"
  EXPECT_EQ(FormatTick(0.3306, 0.0002), "0.3306");
}

TEST(AxisTicks, LinearAxesEndOnRoundTicks) {
  // A loss between 4.1 and 33.3: 0..35 in steps of 5.
  PlotAxis a = ChoosePlotAxis(4.1, 33.3, AxisScale::kAuto);
  EXPECT_FALSE(a.log);
  EXPECT_EQ(a.lo, 0);
  EXPECT_EQ(a.hi, 35);
  EXPECT_EQ(a.labels, (std::vector<std::string>{"0", "5", "10", "15", "20", "25", "30", "35"}));
  EXPECT_DOUBLE_EQ(a.Fraction(17.5), 0.5);
  // Steps 1..3: whole ticks only.
  a = ChoosePlotAxis(1, 3, AxisScale::kLinear, false, /*integer_step=*/true);
  EXPECT_EQ(a.labels, (std::vector<std::string>{"1", "2", "3"}));
  // A single step still gets a range.
  a = ChoosePlotAxis(7, 7, AxisScale::kLinear, false, true);
  EXPECT_EQ(a.labels, (std::vector<std::string>{"7", "8"}));
  // A narrow range keeps enough decimals to tell the ticks apart.
  a = ChoosePlotAxis(0.3306, 0.3318, AxisScale::kAuto);
  ASSERT_GE(a.labels.size(), 4u);
  EXPECT_EQ(a.labels.front(), "0.3306");
  EXPECT_EQ(a.labels.back(), "0.3318");
  // Long numbers are shortened.
  a = ChoosePlotAxis(0, 120000, AxisScale::kLinear, false, true);
  EXPECT_EQ(a.labels, (std::vector<std::string>{"0", "20k", "40k", "60k", "80k", "100k", "120k"}));
  a = ChoosePlotAxis(0, 2.5e7, AxisScale::kLinear);
  EXPECT_EQ(a.labels.back(), "25M");
  // from_zero: errors start at 0 and are never drawn logarithmically.
  a = ChoosePlotAxis(0.4, 1500, AxisScale::kAuto, /*from_zero=*/true);
  EXPECT_FALSE(a.log);
  EXPECT_EQ(a.lo, 0);
  // No data: [0, 1].
  a = ChoosePlotAxis(INFINITY, -INFINITY, AxisScale::kAuto);
  EXPECT_EQ(a.lo, 0);
  EXPECT_EQ(a.hi, 1);
}

TEST(AxisTicks, WideLossesGetALogAxisOfDecades) {
  // 1500 → 0.4: four and a half decades, so labels at the decades only.
  PlotAxis a = ChoosePlotAxis(0.4, 1500, AxisScale::kAuto);
  ASSERT_TRUE(a.log);
  EXPECT_DOUBLE_EQ(a.lo, 0.1);
  EXPECT_DOUBLE_EQ(a.hi, 10000);
  EXPECT_EQ(a.labels, (std::vector<std::string>{"0.1", "1", "10", "100", "1000", "10000"}));
  EXPECT_NEAR(a.Fraction(10), 0.4, 1e-12);
  EXPECT_TRUE(std::isnan(a.Fraction(0)));
  // Two decades: 1, 2 and 5 in each.
  a = ChoosePlotAxis(0.05, 8, AxisScale::kAuto);
  ASSERT_TRUE(a.log);
  EXPECT_EQ(a.labels, (std::vector<std::string>{"0.01", "0.02", "0.05", "0.1", "0.2", "0.5", "1", "2", "5", "10"}));
  // Under 100x stays linear unless asked.
  EXPECT_FALSE(ChoosePlotAxis(1, 90, AxisScale::kAuto).log);
  EXPECT_TRUE(ChoosePlotAxis(1, 90, AxisScale::kLog).log);
  // Forced log without positive data still gives a usable axis.
  a = ChoosePlotAxis(-2, 0, AxisScale::kLog);
  EXPECT_TRUE(a.log);
  EXPECT_GT(a.hi, a.lo);
  EXPECT_GT(a.lo, 0);
}

}  // namespace
}  // namespace spade
