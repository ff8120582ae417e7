// NumPy conversions of the `spade` Python module: strict checks of the arrays a caller passes (dtype, shape,
// C-contiguity; errors name the argument and say what was expected) and zero-copy outputs (a py::capsule owns the
// moved std::vector).
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"
#include "spade/core/sparse_points.h"

namespace spade::python {

namespace py = pybind11;

// "float64 (480, 640, 3)", "non-C-contiguous uint8 (480, 640, 3)" or the Python type name ("list").
std::string DescribeObject(py::handle obj);

// Returns obj as an array when it is a NumPy array of dtype T (native byte order), C-contiguous and aligned, with
// ndim in [min_ndim, max_ndim]; throws TypeError (not an array, wrong dtype) or ValueError (wrong ndim, not
// C-contiguous) "<name>: expected <expected>, got <DescribeObject(obj)>". Shapes are checked by the callers.
py::array CheckedArray(py::handle obj, const char* name, const std::string& expected, int min_ndim, int max_ndim,
                       bool (*dtype_ok)(py::handle));
bool IsUint8(py::handle array);
bool IsFloat32(py::handle array);
bool IsFloat32Or64(py::handle array);
[[noreturn]] void ThrowShape(const char* name, const std::string& expected, py::handle obj);

// H×W×3 uint8 (RGB); with allow_grey also H×W (grey, 1 channel). Copies the pixels into an ImageU8.
ImageU8 ImageFromArray(py::handle obj, const char* name, bool allow_grey = false);
// H×W float32 (metres; NaN allowed): the values as stored.
std::vector<float> FloatMapFromArray(py::handle obj, const char* name, ImageSize* size);
// N×3 float32/float64 rows (row, column, depth m) in `frame`; throws ValueError naming `name` and the row when a
// value is NaN or infinite.
SparsePoints PointsFromRows(py::handle obj, const char* name, ImageSize frame);
// Either N×3 rows in `frame` (default: `image`), or an H'×W' float32 sparse depth map with H', W' >= 8 (0 or less =
// empty; its own frame, a point at each non-empty pixel's centre); see docs/python.md.
SparsePoints PointsFromArray(py::handle obj, const char* name, const std::optional<ImageSize>& frame,
                             ImageSize image);
// None → nullopt; a (height, width) pair of positive ints → the size; else TypeError/ValueError naming `name`.
std::optional<ImageSize> SizeArg(py::handle obj, const char* name);
// A str, bytes or os.PathLike (os.fspath; str through os.fsencode, so undecodable names work) → the path;
// None → "" when allow_none; else TypeError naming `name`.
std::string PathArg(py::handle obj, const char* name, bool allow_none = false);
// Text that may hold file names → str; bytes that are not UTF-8 become surrogate escapes (as os.listdir gives them).
py::str TextWithPaths(const std::string& text);

// A C-contiguous array of `shape` over the moved vector, without copying: a capsule owns the vector.
template <typename T>
py::array_t<T> VectorToArray(std::vector<T>&& values, const std::vector<py::ssize_t>& shape) {
  auto* owned = new std::vector<T>(std::move(values));
  py::capsule owner(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>(shape, owned->data(), owner);
}
// H×W float32 metres, NaN where invalid (in place, then moved); None when the map is empty.
py::object DepthToArray(DepthMap&& depth);
// H×W float32, values as they are; None when empty.
py::object FloatMapToArray(ImageSize size, std::vector<float>&& values);
// N×3 float32 (row, column, depth m).
py::array_t<float> PointsToArray(const SparsePoints& points);

}  // namespace spade::python
