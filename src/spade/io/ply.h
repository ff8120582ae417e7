// Point clouds as binary little-endian PLY.
#pragma once

#include <string>
#include <vector>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"
#include "spade/core/intrinsics.h"

namespace spade {

struct PlyPoint {
  float x = 0, y = 0, z = 0;  // metres, OpenCV camera frame (x right, y down, z forward)
  std::uint8_t red = 0, green = 0, blue = 0;
};

// Back-projects every valid pixel (row r, column c, depth z metres) with
//   x = (c − cx)·z / fx,  y = (r − cy)·z / fy,  z = z
// and writes "format binary_little_endian 1.0" with float x y z and uchar red green blue, atomically.
// Intrinsics whose size differs from the depth map are rescaled with Intrinsics::ScaledTo (their size must then
// be known). `colour` (may be null) is RGB and must have the depth map's size; without it points are grey 200.
// Returns the number of points written. Throws naming the file on a size mismatch or an empty cloud.
long long WritePointCloudPly(const std::string& path, const DepthMap& depth, const Intrinsics& intrinsics,
                             const ImageU8* colour = nullptr);

// Reads the binary little-endian PLY written above (vertex x y z float, red green blue uchar, in that order).
// Throws naming the file for any other layout, a truncated body or a non-PLY file.
std::vector<PlyPoint> ReadPly(const std::string& path);

}  // namespace spade
