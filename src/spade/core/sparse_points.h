// Sparse metric depth points and the pixel frame they are expressed in.
//
// Pixel frame: continuous coordinates (u = column, v = row) with the origin at the top-left corner of the
// top-left pixel; pixel (row r, column c) covers [r, r+1) x [c, c+1). Changing the frame from HxW to H'xW'
// maps (v, u) to (v·H'/H, u·W'/W), and rasterising takes (int(v), int(u)): exactly what the SPADE authors'
// data loader does with FLSea's 240x320 point files. (OpenCV's intrinsics put pixel centres at integers:
// u_opencv = u - 0.5; see intrinsics.h.)
#pragma once

#include <string>
#include <vector>

#include "spade/core/image.h"

namespace spade {

struct SparsePoint {
  float u = 0;        // column, pixels, in the frame of the owning SparsePoints
  float v = 0;        // row, pixels
  float depth_m = 0;  // metric depth along the optical axis, metres
};

struct SparsePoints {
  ImageSize frame;  // the image size the coordinates refer to
  std::vector<SparsePoint> points;
  // true: the points are the non-empty pixels of a sparse depth map of size `frame` (its own frame, read from an
  // image file or array), not coordinates measured in a frame someone named: no coordinate-frame warnings.
  bool own_frame = false;

  size_t size() const { return points.size(); }
  // The same points expressed in a frame of another size (pure scaling of u and v).
  SparsePoints ScaledTo(ImageSize target) const;
};

// Why points were dropped by CleanSparsePoints.
struct SparseRejections {
  long long non_finite = 0;      // NaN or infinite coordinate or depth
  long long non_positive = 0;    // depth <= 0 m
  long long outside_frame = 0;   // u outside [0, width) or v outside [0, height)
  long long duplicates = 0;      // the same (u, v, depth) as an earlier point
  long long Total() const { return non_finite + non_positive + outside_frame + duplicates; }
  // "3 dropped: 1 NaN, 2 outside the 240x320 frame" or "none dropped".
  std::string Summary(ImageSize frame) const;
};

// Returns the points that are finite, have depth > 0, lie inside the frame and are not exact duplicates,
// in their original order; counts every dropped point in *rejections (may be null).
SparsePoints CleanSparsePoints(const SparsePoints& points, SparseRejections* rejections);

// How points in their own frame (a sparse depth map of size `frame`) fit an image they are scaled onto: the
// aspect ratios a = H/W of both and the factor f = max(a_frame/a_image, a_image/a_frame).
enum class FrameFit {
  kFits,          // f <= 1.25 (FLSea: 240x320 maps for 608x968 images, f = 1.19)
  kStretched,     // 1.25 < f <= 2: anisotropic scaling; plausible, worth a warning
  kTransposed,    // the frame is the image's size transposed (within 3 %), for a non-square image: a mistake
  kIncompatible,  // f > 2: not this image's frame
};
// `message` (may be null) gets what was seen, e.g. "the 968x608 map on the 608x968 image: its height and width
// are the image's swapped (transposed map?)"; `what` names the frame's owner ("map", "calibration").
FrameFit FitFrameToImage(ImageSize frame, ImageSize image, std::string* message, const std::string& what = "map");
// FitFrameToImage as the rule every reader applies: throws spade::Error "<owner>: <what was seen><advice>" when
// the frame is transposed or incompatible; returns what was seen when it is stretched (a warning for the caller
// to show) and "" when it fits.
std::string CheckFrameFits(ImageSize frame, ImageSize image, const std::string& what, const std::string& owner,
                           const std::string& advice = "");

}  // namespace spade
