// The parts of the `spade` Python module, bound in module.cc.
#pragma once

#include <pybind11/pybind11.h>

namespace spade::python {

void BindEstimator(pybind11::module_& m);  // DepthEstimator, Estimate, Alignment (estimator.cc)
void BindFunctions(pybind11::module_& m);  // file I/O, metrics, stereo_sparse (functions.cc)

}  // namespace spade::python
