#include "spade/eval/sweep_plot.h"

#include <utility>

#include "spade/io/line_plot.h"
#include "spade/util/check.h"

namespace spade {

bool SweepPlotAvailable() { return LinePlotAvailable(); }

void DrawSweepPlot(const std::string& png_path, const SweepPlotData& data) {
  SPADE_CHECK(!data.x_ticks.empty(), png_path, ": sweep plot without x ticks");
  LinePlotData plot;
  plot.x_label = data.x_label;
  plot.y_label = data.y_label;
  plot.x_ticks = data.x_ticks;
  for (const SweepSeries& s : data.series) {
    LinePlotSeries line;
    line.name = s.name;
    line.values = s.values;
    plot.series.push_back(std::move(line));
  }
  DrawLinePlot(png_path, plot);
}

}  // namespace spade
