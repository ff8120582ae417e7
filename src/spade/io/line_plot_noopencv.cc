// Line plots for builds without OpenCV's image codecs (SPADE_WITH_OPENCV or SPADE_WITH_OPENCV_IMGCODECS off):
// DrawLinePlot throws, so that every module still links. With the codecs, line_plot.cc provides these instead.
#include "spade/config.h"

#ifndef SPADE_HAVE_OPENCV_IMGCODECS

#include "spade/io/line_plot.h"
#include "spade/util/check.h"

namespace spade {

bool LinePlotAvailable() { return false; }

void DrawLinePlot(const std::string& png_path, const LinePlotData&) {
  SPADE_THROW(png_path, ": cannot draw the plot, this build has no OpenCV image codecs (SPADE_WITH_OPENCV_IMGCODECS=OFF or SPADE_WITH_OPENCV=OFF)");
}

}  // namespace spade

#endif  // SPADE_HAVE_OPENCV_IMGCODECS
