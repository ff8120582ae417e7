#include "spade/stereo/sparse_overlay.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include "spade/stereo/opencv_internal.h"
#include "spade/util/check.h"
#include "spade/util/statistics.h"

namespace spade {

void SparseOverlayOptions::Check() const {
  SPADE_CHECK(std::isfinite(min_depth_m) && std::isfinite(max_depth_m), "overlay options: depth range is not finite");
  SPADE_CHECK(radius_px >= 1 && radius_px <= 64, "overlay options: radius_px must be in [1, 64], got ", radius_px);
}

ImageU8 DrawSparseOverlay(const ImageU8& image, const SparsePoints& points, const SparseOverlayOptions& options,
                          ColorRange* used) {
  options.Check();
  cv::Mat canvas;
  const cv::Mat view = stereo_internal::MatView(image);
  if (image.channels == 1) {
    cv::cvtColor(view, canvas, cv::COLOR_GRAY2RGB);
  } else {
    canvas = view.clone();
  }
  const SparsePoints pts = points.frame == image.size || points.frame.Empty() ? points : points.ScaledTo(image.size);
  ColorRange range{options.min_depth_m, options.max_depth_m};
  if (!(range.high > range.low) && !pts.points.empty()) {
    std::vector<double> d;
    for (const SparsePoint& p : pts.points) d.push_back(p.depth_m);
    range.low = static_cast<float>(Percentile(d, 2));
    range.high = static_cast<float>(Percentile(d, 98));
    if (!(range.high > range.low)) range.high = range.low + 1e-3f;
  }
  for (const SparsePoint& p : pts.points) {
    range.below_low += p.depth_m < range.low;
    range.above_high += p.depth_m > range.high;
    std::uint8_t rgb[3];
    ColormapRgb(options.colormap, (range.high - p.depth_m) / (range.high - range.low), rgb);
    // Corner-origin (u, v) to OpenCV's pixel-centre drawing coordinates.
    const cv::Point c(static_cast<int>(std::lround(p.u - 0.5f)), static_cast<int>(std::lround(p.v - 0.5f)));
    cv::circle(canvas, c, options.radius_px + 1, cv::Scalar(0, 0, 0), cv::FILLED, cv::LINE_AA);
    cv::circle(canvas, c, options.radius_px, cv::Scalar(rgb[0], rgb[1], rgb[2]), cv::FILLED, cv::LINE_AA);
  }
  if (used) *used = range;
  const ImageU8 overlay = stereo_internal::FromMat(canvas);
  if (!options.legend || !(range.high > range.low)) return overlay;  // no points and no fixed range: no scale
  ColourBarOptions bar;
  bar.colormap = options.colormap;
  bar.warm_value = range.low;  // near = warm, at the top, as in the depth pictures
  bar.cold_value = range.high;
  // Dots beyond the range take the end colours (they are clamped), so those ends read "< low" / "> high".
  bar.warm_end = range.below_low > 0 ? ColourBarEnd::kSaturated : ColourBarEnd::kClosed;
  bar.cold_end = range.above_high > 0 ? ColourBarEnd::kSaturated : ColourBarEnd::kClosed;
  bar.caption = "depth (m)";
  return AppendColourBar(overlay, bar);
}

}  // namespace spade
