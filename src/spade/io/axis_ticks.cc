#include "spade/io/axis_ticks.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace spade {

double NiceTickStep(double span, int target, bool integer_step) {
  if (!std::isfinite(span) || span <= 0) return 1;
  const double raw = span / std::max(1, target);
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / magnitude;
  const double step = (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * magnitude;
  return integer_step ? std::max(1.0, std::round(step)) : step;
}

std::vector<double> NiceTicks(double lo, double hi, int target, bool integer_step) {
  if (lo > hi) std::swap(lo, hi);
  if (!std::isfinite(lo) || !std::isfinite(hi)) return {};
  if (lo == hi) return {lo};
  const double step = NiceTickStep(hi - lo, target, integer_step);
  const double slack = step * 1e-9;  // an end that is a multiple up to rounding still gets its tick
  std::vector<double> ticks;
  for (double k = std::ceil((lo - slack) / step); k * step <= hi + slack; ++k) ticks.push_back(k * step);
  return ticks;
}

std::string FormatTick(double v, double step) {
  const int decimals =
      step > 0 && std::isfinite(step) ? std::clamp(static_cast<int>(-std::floor(std::log10(step) + 1e-9)), 0, 12) : 0;
  if (std::fabs(v) < std::fabs(step) * 1e-6) v = 0;  // no "-0.0" from k·step rounding
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", decimals, v);
  return text;
}

double PlotAxis::Fraction(double v) const {
  if (!log) return (v - lo) / (hi - lo);
  if (!(v > 0)) return std::nan("");
  return (std::log10(v) - std::log10(lo)) / (std::log10(hi) - std::log10(lo));
}

PlotAxis ChoosePlotAxis(double min_value, double max_value, AxisScale scale, bool from_zero, bool integer_step,
                        int target) {
  if (!std::isfinite(min_value) || !std::isfinite(max_value)) min_value = 0, max_value = 1;
  if (min_value > max_value) std::swap(min_value, max_value);
  PlotAxis axis;
  axis.log = scale == AxisScale::kLog ||
             (scale == AxisScale::kAuto && !from_zero && min_value > 0 && max_value >= 100 * min_value);
  if (axis.log) {
    if (!(min_value > 0)) {  // forced log scale without positive data: one decade below the largest value
      min_value = max_value > 0 ? max_value / 10 : 1;
      max_value = std::max(max_value, 10 * min_value);
    }
    const int first = static_cast<int>(std::floor(std::log10(min_value) + 1e-9));
    int last = static_cast<int>(std::ceil(std::log10(max_value) - 1e-9));
    if (last <= first) last = first + 1;
    axis.lo = std::pow(10.0, first);
    axis.hi = std::pow(10.0, last);
    const bool fine = last - first <= 3;
    for (int k = first; k <= last; ++k) {
      const double decade = std::pow(10.0, k);
      for (double m : {1.0, 2.0, 5.0}) {
        if ((m != 1.0 && !fine) || decade * m > axis.hi * (1 + 1e-9)) continue;
        axis.ticks.push_back(decade * m);
        axis.labels.push_back(FormatTick(decade * m, decade * m));
      }
    }
    return axis;
  }
  if (from_zero) min_value = std::min(min_value, 0.0);
  if (max_value <= min_value) max_value = min_value + (integer_step ? 1 : std::max(1e-6, std::fabs(min_value) * 0.1));
  const double step = NiceTickStep(max_value - min_value, target, integer_step);
  axis.lo = std::floor(min_value / step + 1e-9) * step;
  axis.hi = std::ceil(max_value / step - 1e-9) * step;
  if (axis.hi <= axis.lo) axis.hi = axis.lo + step;
  // Every multiple of the step the range was built on (NiceTicks of the widened span could pick another step).
  for (double k = std::round(axis.lo / step); k <= std::round(axis.hi / step); ++k) axis.ticks.push_back(k * step);
  // Thousands and millions as "20k", "1.5M" once the numbers get long.
  const double largest = std::max(std::fabs(axis.lo), std::fabs(axis.hi));
  const double unit = largest >= 1e7 && step >= 1e5 ? 1e6 : largest >= 1e4 && step >= 100 ? 1e3 : 1;
  const char* suffix = unit == 1e6 ? "M" : unit == 1e3 ? "k" : "";
  for (double v : axis.ticks) {
    const std::string number = FormatTick(v / unit, step / unit);
    axis.labels.push_back(number == "0" ? number : number + suffix);
  }
  return axis;
}

}  // namespace spade
