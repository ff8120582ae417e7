// Labelled figures for humans (`spade demo` summaries): panels side by side under a title, and a colour bar for
// maps of non-negative errors. Not a data format.
#pragma once

#include <string>
#include <vector>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"
#include "spade/io/colorize.h"

namespace spade {

struct FigurePanel {
  ImageU8 image;      // RGB (grey is replicated), any size
  std::string label;  // drawn in a strip above the panel
};

struct FigureOptions {
  int panel_height = 300;   // every panel is scaled (keeping its aspect) to this height, pixels
  int gap_px = 8;           // space between panels, pixels
  int label_height = 30;    // label strip above each panel, pixels
  int title_height = 36;    // title strip at the top (0 = no title), pixels
  double font_scale = 0.6;  // OpenCV Hershey simplex scale of the labels (the title is 1.15x)
  void Check() const;
};

// Panels in one row under `title`, on a dark background, each with its label above it. A label wider than its
// panel (or a title wider than the figure) is shrunk a little or wrapped onto more lines, the strip growing to
// hold them, so that no text is cut off or runs into the next panel.
ImageU8 ComposeFigure(const std::vector<FigurePanel>& panels, const std::string& title,
                      const FigureOptions& options = {});

// Absolute error |p − g| (metres) where both maps are valid (same size), coloured with `colormap` on [0, max_m]
// (0 = dark, max_m and above = bright), invalid pixels dark grey, with a colour bar in metres on the right
// (AppendColourBar, at least 100 pixels wide; its top reads "> max_m" when errors exceed it). max_m <= 0: the 95th percentile of the errors. Throws when the sizes differ or no pixel is valid in both.
ImageU8 ColorizeAbsError(const DepthMap& prediction, const DepthMap& gt, float max_m = 0,
                         Colormap colormap = Colormap::kInferno, float* used_max_m = nullptr);

}  // namespace spade
