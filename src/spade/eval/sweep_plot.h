// A line plot of a sweep (error versus number of sparse points, or versus pattern): io/line_plot.h on categories.
#pragma once

#include <string>
#include <vector>

namespace spade {

struct SweepSeries {
  std::string name;            // legend entry (method name)
  std::vector<double> values;  // one per x tick; NaN = no value (gap)
};

struct SweepPlotData {
  std::string x_label;
  std::string y_label;
  std::vector<std::string> x_ticks;  // evenly spaced categories, left to right
  std::vector<SweepSeries> series;
};

// False in builds without OpenCV (SPADE_WITH_OPENCV off): DrawSweepPlot then throws (LinePlotAvailable).
bool SweepPlotAvailable();

// Draws axes, ticks, labels and one coloured line with markers per series, and a legend; writes a PNG
// atomically. Throws when a series has a different number of values than there are ticks, or on write errors.
void DrawSweepPlot(const std::string& png_path, const SweepPlotData& data);

}  // namespace spade
