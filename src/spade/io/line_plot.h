// Line plots written as PNG (drawn with OpenCV): the sweep plot of `spade eval` and the training loss curve.
#pragma once

#include <string>
#include <vector>

#include "spade/io/axis_ticks.h"

namespace spade {

struct LinePlotSeries {
  std::string name;            // legend entry; empty = not in the legend
  std::vector<double> values;  // y of each point; NaN = no value (a gap in the line)
  std::vector<double> x;       // x of each point on a numeric axis; empty = the categories of LinePlotData::x_ticks
  int rgb = -1;                // colour 0xRRGGBB; -1 = the next colour of the default cycle
  int line_width = 2;          // pixels; 0 = markers only
  int marker_radius = 4;       // pixels; 0 = no markers
};

struct LinePlotData {
  std::string title;                 // above the plot; empty = none
  std::string x_label;
  std::string y_label;
  std::vector<std::string> x_ticks;  // categorical x axis: evenly spaced labels, left to right; empty = numeric x
  bool y_from_zero = true;           // the y axis starts at 0 (errors); false: at the smallest value (losses)
  AxisScale y_scale = AxisScale::kAuto;  // kAuto: logarithmic for a loss spanning >= 100x (io/axis_ticks.h)
  std::vector<LinePlotSeries> series;
};

// False in builds without OpenCV (SPADE_WITH_OPENCV off): DrawLinePlot then throws.
bool LinePlotAvailable();

// Draws axes with tick marks and numeric labels at round values (ChoosePlotAxis: 1, 2 or 5 × 10^k; whole numbers
// only on an x axis whose values are all whole, such as training steps; decades on a log y axis), light grid
// lines at the ticks, the labels, each series as a line with markers, and a legend on the right; writes a PNG
// atomically. Series go on the categories of x_ticks (values.size() must equal its size) or, without x_ticks,
// on a numeric x axis at their x (x.size() must equal values.size()). Throws on a size mismatch or a write
// error.
void DrawLinePlot(const std::string& png_path, const LinePlotData& data);

}  // namespace spade
