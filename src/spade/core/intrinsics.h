// Pinhole camera intrinsics.
//
// Convention (OpenCV): pixel centres at integer coordinates, x to the right, y down, z forward. A pixel
// (row r, column c) with depth z (metres) back-projects to
//   X = (c − cx)·z / fx,   Y = (r − cy)·z / fy,   Z = z.
// Distortion coefficients are OpenCV's (k1, k2, p1, p2[, k3, ...]); the library's back-projection ignores
// them (undistort first if they matter).
#pragma once

#include <string>
#include <vector>

#include "spade/core/image.h"

namespace spade {

struct Intrinsics {
  double fx = 0;  // focal length, pixels
  double fy = 0;
  double cx = 0;  // principal point, pixels (OpenCV centre convention)
  double cy = 0;
  std::vector<double> distortion;
  ImageSize size;  // image size the values refer to (0x0 = unknown)

  // Throws spade::Error naming the bad field.
  void Check() const;
  // The intrinsics of the same camera after resizing its images to `target`:
  //   fx' = fx·sx, cx' = (cx + 0.5)·sx − 0.5 (and likewise for y), sx = W'/W.
  // Requires `size` to be known.
  Intrinsics ScaledTo(ImageSize target) const;
};

}  // namespace spade
