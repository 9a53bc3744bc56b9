// Helpers shared by the binding files: the array types they accept and return.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <vector>

#include "sphcore/kernel_registry.hpp"

namespace sphcore_python {

namespace py = pybind11;

/// A C-contiguous float64 array; the facade has already validated and converted it, so forcecast
/// here only guards direct calls of the private module.
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// The Python-side holder of a kernel. A wrapper, not AnyKernel itself, because pybind11's STL
/// casters would otherwise convert the std::variant instead of binding it as a class.
struct PyKernel {
  sphcore::AnyKernel kernel;
};

inline std::vector<py::ssize_t> shape_of(const py::array& a) {
  return std::vector<py::ssize_t>(a.shape(), a.shape() + a.ndim());
}

}  // namespace sphcore_python
