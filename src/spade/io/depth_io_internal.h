// Internal to spade_io: the codecs behind depth_io.cc that need OpenCV or OpenEXR (depth_io_opencv.cc).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "spade/core/image.h"
#include "spade/io/image_header.h"

namespace spade::internal {

// A depth file's values before unit conversion.
struct RawDepth {
  ImageSize size;
  std::vector<float> values;  // row-major; uint16 values are stored exactly
  bool integer = false;       // true for uint16 files (an integer encoding is required)
  std::string format;         // for reports and messages
};

// PNG or TIFF through OpenCV (16-bit unsigned or float single channel); `bytes` is the file's content, whose
// header has been checked (ReadImageHeader).
RawDepth DecodeDepthImage(const std::string& path, const std::string& bytes);
// Writes float32 (TIFF) or uint16 (PNG/TIFF) single-channel images atomically.
void WriteDepthImageFloat(const std::string& path, ImageSize size, const std::vector<float>& metres);
void WriteDepthImageU16(const std::string& path, ImageSize size, const std::vector<uint16_t>& values);

// OpenEXR; throw when the library was built without it.
// The header is checked against `limits` before the decoder is opened.
RawDepth DecodeExrDepth(const std::string& path, const ImageReadOptions& limits);
void WriteExrDepth(const std::string& path, ImageSize size, const std::vector<float>& metres);

}  // namespace spade::internal
