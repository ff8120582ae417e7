// NumPy .npy arrays (format versions 1.0, 2.0 and 3.0), tensor-free and OpenCV-free.
//
// File layout: the magic "\x93NUMPY", a major and minor version byte, the header length (uint16 little-endian
// for 1.0, uint32 for 2.0/3.0), an ASCII (3.0: UTF-8) Python dict literal such as
//   {'descr': '<f4', 'fortran_order': False, 'shape': (1, 1, 336, 448), }
// padded with spaces and ended by '\n', then the raw element bytes. Only little-endian (or byte-order-free)
// dtypes and C (row-major) order are supported; anything else is rejected with a message naming the file.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace spade {

struct NpyArray {
  std::string dtype;            // NumPy descr: "<f4", "<f2", "<f8", "|u1", "<u2", "<u4", "<u8", "|i1", "<i2",
                                // "<i4", "<i8", "|b1"
  std::vector<int64_t> shape;   // empty = 0-d scalar (one element)
  bool fortran_order = false;   // always false for arrays returned by ReadNpy (Fortran order is rejected)
  std::string data;             // raw element bytes, C order, little-endian; NumElements() * ItemSize() bytes

  // Product of the shape (1 for a 0-d array).
  int64_t NumElements() const;
  // Bytes per element, from the dtype ("<f4" → 4). Throws on an unsupported dtype.
  size_t ItemSize() const;
  // All elements converted to float32, in C order. Supports f2 (IEEE 754 half, including subnormals, inf and
  // NaN), f4, f8, u1, u2, u4, u8, i1, i2, i4, i8 and b1 (0/1). Integers above 2^24 lose precision.
  std::vector<float> ToFloat32() const;
};

// Reads an .npy file. Throws spade::Error naming the file when it cannot be opened, is empty, is not an npy
// file (bad magic), has an unsupported version, an unbounded (> 1 MiB) or malformed header, a big-endian or
// unsupported dtype, Fortran order, or when the data is truncated or longer than the shape says ("expected N
// bytes, got M"), or when the shape holds more than max_elements elements (checked before any allocation).
NpyArray ReadNpy(const std::string& path, int64_t max_elements = std::numeric_limits<int64_t>::max());

// Writes an .npy file atomically (format 1.0, or 2.0 when the header does not fit 65535 bytes; header padded to
// a multiple of 64 bytes like NumPy). Throws when the array is inconsistent (data size vs shape, dtype,
// fortran_order) or the file cannot be written.
void WriteNpy(const std::string& path, const NpyArray& array);
// Writes a "<f4" array of the given shape from NumElements(shape) floats, streamed from `values` (no copy).
void WriteNpyFloat32(const std::string& path, const std::vector<int64_t>& shape, const float* values);

// Builds a "<f4" array of the given shape from NumElements(shape) floats.
NpyArray MakeNpyFloat32(std::vector<int64_t> shape, const float* values);
NpyArray MakeNpyFloat32(std::vector<int64_t> shape, const std::vector<float>& values);

// IEEE 754 binary16 → binary32 (exact, including subnormals, infinities and NaN).
float HalfToFloat(uint16_t half);

}  // namespace spade
