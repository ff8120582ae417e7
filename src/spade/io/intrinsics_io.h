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
//   other (.txt) a 3x3 matrix, 9 numbers separated by spaces/commas over three lines, or one line "fx fy cx cy",
//               optionally followed by a line "width height" (pixels); or a Middlebury 2014 calib.txt (a `cam0=` line, see
//               ReadMiddleburyCalibration): the left camera cam0 with the calib's width and height, so the file
//               `spade stereo --calib` takes also serves `spade infer --intrinsics`.
// K = [fx 0 cx; 0 fy cy; 0 0 1] in OpenCV's convention (pixel centres at integers, see core/intrinsics.h).
#pragma once

#include <array>
#include <map>
#include <string>
#include <vector>

#include "spade/core/intrinsics.h"

namespace spade {

// Throws spade::Error naming the file and the field when the file is missing or malformed, K is not
// [fx 0 cx; 0 fy cy; 0 0 1] with fx, fy > 0 (skew is not supported), or width/height are not positive.
Intrinsics ReadIntrinsics(const std::string& path);

// One numeric field of a calibration file, values row-major. Its shape: an OpenCV matrix (!!opencv-matrix) or a
// {rows, cols, data} map has rows x cols (data alone: N x 1); a nested list has rows = the outer length; a flat
// list of N numbers is N x 1 (as cv::FileStorage reads it); a number is 1 x 1 with scalar set.
struct CalibrationField {
  std::vector<double> values;
  int rows = 0, cols = 0;
  bool scalar = false;
};

// Every top-level numeric field of a camera or stereo calibration file, by name: the project's one reader of
// those files (ReadIntrinsics and stereo/stereo_calibration.h use it). .yaml/.yml/.json are read with yaml-cpp
// (OpenCV's "%YAML:1.0" first line is accepted), .xml with OpenCV's FileStorage (needs OpenCV). Fields that are
// not numbers (names, dates, models) are left out. Throws spade::Error naming the file when it is missing, empty
// or malformed, and the field when a matrix's data is not numbers or does not fill rows x cols.
std::map<std::string, CalibrationField> ReadCalibrationFields(const std::string& path);

// A Middlebury 2014 calib.txt: `key=value` lines, matrices as [a b c; d e f; g h i], e.g.
//   cam0=[3979.911 0 1244.772; 0 3979.911 1019.507; 0 0 1]
//   cam1=[3979.911 0 1369.115; 0 3979.911 1019.507; 0 0 1]
//   doffs=124.343
//   baseline=193.001
//   width=2964
//   height=1988
// (other keys, e.g. ndisp, vmin, are ignored). The project's one parser of the format (ReadIntrinsics and
// stereo/stereo_calibration.h's ReadStereoCalibration use it).
struct MiddleburyCalibration {
  std::array<double, 9> cam0{};  // left camera K, row-major, pixels
  std::array<double, 9> cam1{};  // right camera K
  double doffs_px = 0;           // cx_right − cx_left, pixels (`doffs`, else cam1's cx − cam0's)
  double baseline_mm = 0;        // `baseline`, millimetres
  ImageSize size;                // `width` x `height`, pixels
};
// Throws spade::Error naming the file and the key when the file is missing, a required key (cam0, cam1,
// baseline, width, height) is absent, a matrix does not hold 9 numbers, or width/height are not positive integers.
MiddleburyCalibration ReadMiddleburyCalibration(const std::string& path);
// True when `text` has a `cam0=` line (how ReadIntrinsics tells a calib.txt from a K.txt).
bool IsMiddleburyCalibrationText(const std::string& text);

// Writes OpenCV FileStorage-compatible YAML (camera_matrix, distortion_coefficients, image_width, image_height)
// atomically; ReadIntrinsics reads it back.
void WriteIntrinsicsYaml(const std::string& path, const Intrinsics& intrinsics);

}  // namespace spade
