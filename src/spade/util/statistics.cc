#include "spade/util/statistics.h"

#include <algorithm>
#include <cmath>

#include "spade/util/check.h"

namespace spade {

double Median(std::vector<double> values) {
  SPADE_CHECK(!values.empty(), "Median of no values");
  const size_t n = values.size(), mid = n / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  const double upper = values[mid];
  if (n % 2 == 1) return upper;
  const double lower = *std::max_element(values.begin(), values.begin() + mid);
  return (lower + upper) / 2.0;
}

double Percentile(std::vector<double> values, double percent) {
  SPADE_CHECK(!values.empty(), "Percentile of no values");
  SPADE_CHECK(percent >= 0 && percent <= 100, "Percentile: percent must be in [0, 100], got ", percent);
  const size_t n = values.size();
  const double position = percent / 100.0 * static_cast<double>(n - 1);
  const size_t lo = std::min(static_cast<size_t>(std::floor(position)), n - 1);
  const double t = position - static_cast<double>(lo);
  std::nth_element(values.begin(), values.begin() + lo, values.end());
  const double a = values[lo];
  const double b = lo + 1 < n ? *std::min_element(values.begin() + lo + 1, values.end()) : a;
  return t >= 0.5 ? b - (b - a) * (1.0 - t) : a + (b - a) * t;
}

}  // namespace spade
