// Round tick values for the axes of line plots and the colour bars of depth pictures (for humans).
#pragma once

#include <string>
#include <vector>

namespace spade {

// A tick step of 1, 2 or 5 × 10^k giving about `target` (>= 1) intervals over `span` (> 0). integer_step: the
// step is at least 1 (axes of counts, such as training steps, have no "2.5"). A non-finite or non-positive span
// gives 1.
double NiceTickStep(double span, int target, bool integer_step = false);

// The multiples of NiceTickStep(hi − lo, target, integer_step) within [lo, hi] (ends included up to rounding),
// ascending, each computed as k·step (no accumulated error). lo > hi are swapped; lo == hi gives that one value.
std::vector<double> NiceTicks(double lo, double hi, int target, bool integer_step = false);

// v with the decimals that `step` needs: "0.25" for step 0.05, "300" for step 50, "0" rather than "-0".
std::string FormatTick(double v, double step);

enum class AxisScale {
  kLinear,
  kLog,   // log10 positions; values <= 0 have no position
  kAuto,  // log when every value is positive and the largest is >= 100 × the smallest (and the axis need not
          // start at 0), so that a loss which starts far above where it settles stays readable; else linear
};

// A plot axis: the range drawn and its labelled ticks.
struct PlotAxis {
  double lo = 0, hi = 1;            // the range drawn
  bool log = false;                 // positions follow log10
  std::vector<double> ticks;        // ascending, within [lo, hi]
  std::vector<std::string> labels;  // one per tick
  // Where v lies along the axis: 0 at lo, 1 at hi (beyond for values outside; NaN for v <= 0 on a log axis).
  double Fraction(double v) const;
};

// The axis for data spanning [min_value, max_value] (non-finite: no data, [0, 1]). Linear: the range is widened
// to multiples of a NiceTickStep (about `target` intervals; from 0 when from_zero and no value is negative;
// integer_step for counts), a tick at each multiple, labelled "20k" / "1.5M" beyond 10^4 / 10^7. Log: whole decades, ticks at 1, 2 and 5 × 10^k (only at
// 10^k over more than 3 decades), labelled "0.05", "200".
PlotAxis ChoosePlotAxis(double min_value, double max_value, AxisScale scale, bool from_zero = false,
                        bool integer_step = false, int target = 5);

}  // namespace spade
