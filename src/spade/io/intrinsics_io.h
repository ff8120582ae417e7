// Camera intrinsics files.
//
// Formats (by extension):
//   .yaml/.yml  OpenCV FileStorage YAML ("%YAML:1.0", `camera_matrix` or `K` as !!opencv-matrix,
//               `distortion_coefficients` or `D`, optional `image_width`/`image_height`) or ROS camera_info
//               YAML (`width`, `height`, `camera_matrix: {rows: 3, cols: 3, data: [...]}`,
//               `distortion_coefficients: {data: [...]}`, or the flat message form `K: [9 values]`, `D: [...]`).
//               A matrix may also be a flat list of 9 numbers or a 3x3 nested list. Plain `fx`, `fy`, `cx`, `cy`
//               keys are accepted too (so is the same content as .json).
//   .xml        OpenCV FileStorage XML with the same keys (needs OpenCV).
//   other (.txt) a 3x3 matrix, 9 numbers separated by spaces/commas over three lines, optionally followed by a
//               line "width height" (pixels).
// K = [fx 0 cx; 0 fy cy; 0 0 1] in OpenCV's convention (pixel centres at integers, see core/intrinsics.h).
#pragma once

#include <string>

#include "spade/core/intrinsics.h"

namespace spade {

// Throws spade::Error naming the file and the field when the file is missing or malformed, K is not
// [fx 0 cx; 0 fy cy; 0 0 1] with fx, fy > 0 (skew is not supported), or width/height are not positive.
Intrinsics ReadIntrinsics(const std::string& path);

// Writes OpenCV FileStorage-compatible YAML (camera_matrix, distortion_coefficients, image_width, image_height)
// atomically; ReadIntrinsics reads it back.
void WriteIntrinsicsYaml(const std::string& path, const Intrinsics& intrinsics);

}  // namespace spade
