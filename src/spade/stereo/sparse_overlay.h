// A picture of sparse depth points over their image, for humans (`spade stereo --overlay`).
#pragma once

#include "spade/core/image.h"
#include "spade/core/sparse_points.h"
#include "spade/io/colorize.h"

namespace spade {

struct SparseOverlayOptions {
  Colormap colormap = Colormap::kTurbo;  // near = warm (io/colorize.h)
  float min_depth_m = 0;   // colour range, metres; used when max_depth_m > min_depth_m
  float max_depth_m = 0;   // 0 = automatic: the 2nd..98th percentile of the points' depths
  int radius_px = 3;       // dot radius, pixels of the image
  bool legend = true;      // append a colour bar in metres on the right (io/colorize.h AppendColourBar)
  void Check() const;
};

// The image (RGB; grey is replicated) with one filled dot per point, coloured by t = (high − d)/(high − low)
// clamped to [0, 1], with a 1 px black outline, and (options.legend, when there is a range) the colour bar on
// the right: depth (m), near = warm at the top, an end that points lie beyond is capped in its colour and
// labelled "< low" / "> high". The image's pixels keep their coordinates. Points are given in any frame and
// scaled to the image's; *used receives the range and the number of points beyond each end (may be null).
ImageU8 DrawSparseOverlay(const ImageU8& image, const SparsePoints& points, const SparseOverlayOptions& options = {},
                          ColorRange* used = nullptr);

}  // namespace spade
