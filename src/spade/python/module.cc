// The `spade` Python module: SPADE's C++ pipeline (metric depth from one RGB image + sparse metric points) with
// NumPy arrays in and out. docs/python.md; type stub: spade.pyi.
#include <pybind11/pybind11.h>

#include <exception>
#include <new>
#include <stdexcept>
#include <string>

#include "spade/config.h"
#include "spade/python/bindings.h"
#include "spade/util/check.h"
#include "spade/util/error_message.h"

#ifndef SPADE_PYTHON_VERSION
#define SPADE_PYTHON_VERSION "unknown"
#endif

namespace py = pybind11;

namespace {

// Messages name files, and a file name need not be UTF-8 (PyErr_SetString would then raise UnicodeDecodeError
// instead): undecodable bytes become surrogate escapes, as os.listdir gives them.
void SetError(PyObject* type, const std::string& message) {
  PyObject* text = PyUnicode_DecodeUTF8(message.data(), static_cast<Py_ssize_t>(message.size()), "surrogateescape");
  if (text == nullptr) return;  // the decoder's own error is set
  PyErr_SetObject(type, text);
  Py_DECREF(text);
}

}  // namespace

PYBIND11_MODULE(spade, m) {
  m.doc() =
      "SPADE: metric depth for underwater robots from one RGB image + sparse metric depth points.\n\n"
      "The C++ pipeline (spade::DepthEstimator) with NumPy arrays in and out. Units: depth and sigma in metres,\n"
      "pixel coordinates in the corner-origin frame (row, column), times in milliseconds. Images are HxWx3 uint8\n"
      "RGB, depth maps HxW float32 with NaN where invalid. See docs/python.md.\n\n"
      "Errors: spade.Error (a ValueError) carries the library's message for bad input (arguments, files, options);\n"
      "other failures of the C++ code (LibTorch, OpenCV) raise RuntimeError, out of memory MemoryError.";
  m.attr("__version__") = SPADE_PYTHON_VERSION;
#ifdef SPADE_HAVE_OPENCV
  m.attr("HAVE_OPENCV") = true;
#else
  m.attr("HAVE_OPENCV") = false;
#endif
#ifdef SPADE_HAVE_OPENEXR
  m.attr("HAVE_OPENEXR") = true;
#else
  m.attr("HAVE_OPENEXR") = false;
#endif

  // spade::Error → spade.Error (subclass of ValueError), the same message. Allocated once and never freed: the
  // translator may run until the interpreter ends.
  static auto* error = new py::exception<spade::Error>(m, "Error", PyExc_ValueError);
  error->doc() = "The library rejected an input (argument, file, option); the message says which and why.";
  py::register_exception_translator([](std::exception_ptr p) {
    if (!p) return;
    try {
      std::rethrow_exception(p);
    } catch (const spade::Error& e) {
      SetError(error->ptr(), e.what());
    } catch (const py::builtin_exception&) {
      throw;  // pybind11's own (TypeError, ValueError, ... raised by the argument checks)
    } catch (const py::error_already_set&) {
      throw;
    } catch (const std::bad_alloc& e) {
      SetError(PyExc_MemoryError, spade::OneLineErrorMessage(e, "spade"));
    } catch (const std::logic_error&) {
      throw;  // std::invalid_argument, std::out_of_range, ...: pybind11's standard mapping
    } catch (const std::exception& e) {
      // LibTorch (c10::Error) and OpenCV messages without their backtraces / source paths.
      const std::string message = spade::OneLineErrorMessage(e, "spade");
      SetError(spade::IsOutOfMemory(e) ? PyExc_MemoryError : PyExc_RuntimeError, message);
    }
  });

  spade::python::BindEstimator(m);
  spade::python::BindFunctions(m);
}
