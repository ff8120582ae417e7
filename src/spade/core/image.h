// Tensor-free image containers shared by every module.
//
// Layout: row-major, channels interleaved (HWC); colour images are RGB in that order. Pixel (row r, column c)
// covers the continuous area [r, r+1) x [c, c+1) of its frame (see sparse_points.h for the coordinate frame).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "spade/util/check.h"

namespace spade {

struct ImageSize {
  int height = 0;  // rows, pixels
  int width = 0;   // columns, pixels

  long long NumPixels() const { return static_cast<long long>(height) * width; }
  bool Empty() const { return height <= 0 || width <= 0; }
  bool operator==(const ImageSize& o) const { return height == o.height && width == o.width; }
  bool operator!=(const ImageSize& o) const { return !(*this == o); }
  // "HEIGHTxWIDTH", the form the command line takes (336x448).
  std::string ToString() const { return std::to_string(height) + "x" + std::to_string(width); }
};

template <typename T>
struct Image {
  ImageSize size;
  int channels = 0;
  std::vector<T> data;  // size.height * size.width * channels values, HWC

  Image() = default;
  Image(ImageSize s, int c, T fill = T()) : size(s), channels(c), data(s.NumPixels() * c, fill) {}

  bool Empty() const { return data.empty(); }
  // Throws spade::Error "<what>: ..." unless the size is positive, channels is 1..4 and data holds exactly
  // height·width·channels values (an image wrapped around a camera buffer with row padding does not).
  void CheckLayout(const std::string& what) const {
    SPADE_CHECK(!size.Empty() && !data.empty(), what, ": the image is empty (", size.ToString(), ", ", data.size(),
                " values)");
    SPADE_CHECK(channels >= 1 && channels <= 4, what, ": ", channels, " channels (1 to 4 expected)");
    const auto expected = static_cast<unsigned long long>(size.NumPixels()) * static_cast<unsigned long long>(channels);
    SPADE_CHECK(data.size() == expected, what, ": data holds ", data.size(), " values, but a ", size.ToString(), "x",
                channels, " image needs height x width x channels = ", expected,
                " (rows are packed: no stride or padding)");
  }
  T& at(int row, int col, int ch = 0) { return data[(static_cast<size_t>(row) * size.width + col) * channels + ch]; }
  const T& at(int row, int col, int ch = 0) const {
    return data[(static_cast<size_t>(row) * size.width + col) * channels + ch];
  }
};

using ImageU8 = Image<std::uint8_t>;  // 8-bit, values 0..255
using ImageF = Image<float>;          // float; colour images in [0, 1]

// Converts 8-bit to float in [0, 1] (value / 255, as the reference code does in float32).
ImageF ToFloatImage(const ImageU8& image);

}  // namespace spade
