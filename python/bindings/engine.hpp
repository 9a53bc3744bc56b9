// The engine's entry points for the bindings, one instantiation per dimension (engine_1d.cpp,
// engine_2d.cpp, engine_3d.cpp, built in parallel): each runs with the GIL released, asks the
// interpreter for a pending signal between units of work, and returns false when one stopped it.
#pragma once

#include <Python.h>
#include <pybind11/pybind11.h>

#include <array>
#include <cstdint>
#include <variant>

#include "sphcore/interpolate.hpp"
#include "sphcore/kernel_registry.hpp"

namespace sphcore_python {

using ConstFieldsMap = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;
using ConstColumnMap = Eigen::Map<const Eigen::VectorXd>;

/// The engines of every dimension; monostate before one is built.
using AnyNeighbourSum =
    std::variant<std::monostate, sphcore::NeighbourSum<1>, sphcore::NeighbourSum<2>, sphcore::NeighbourSum<3>>;

/// NeighbourSum<D>::evaluate at the m points `at` (m by D, C order).
template <int D>
bool evaluate_engine(const sphcore::NeighbourSum<D>& engine, const sphcore::AnyKernel& kernel,
                     const ConstFieldsMap& fields, const ConstColumnMap& volumes, const double* at, sphcore::Index m,
                     const ConstColumnMap& h_query, const sphcore::InterpolationRequest& request,
                     const sphcore::InterpolationOutput& out);

/// NeighbourSum<D>::scatter_to_grid into `values` (prod(shape) by F), float64 or float32.
template <int D, class Real>
bool scatter_engine(const sphcore::NeighbourSum<D>& engine, const sphcore::KernelVariant<Real>& kernel,
                    const ConstFieldsMap& fields, const ConstColumnMap& volumes, const std::array<double, D>& lo,
                    const std::array<double, D>& spacing, const std::array<sphcore::Index, D>& shape, bool normalize,
                    int threads, Real* values);

/// Runs body(should_stop) with the GIL released; should_stop re-acquires it to check for signals
/// (a false return from body leaves the KeyboardInterrupt that PyErr_CheckSignals set).
template <class Body>
bool run_released(Body&& body) {
  pybind11::gil_scoped_release release;
  auto should_stop = []() {
    pybind11::gil_scoped_acquire acquire;
    return PyErr_CheckSignals() != 0;
  };
  return body(should_stop);
}

}  // namespace sphcore_python
