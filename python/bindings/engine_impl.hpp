// The definitions behind engine.hpp, included by the one file of each dimension.
#pragma once

#include "engine.hpp"

namespace sphcore_python {

template <int D>
bool evaluate_engine(const sphcore::NeighbourSum<D>& engine, const sphcore::AnyKernel& kernel,
                     const ConstFieldsMap& fields, const ConstColumnMap& volumes, const double* at, sphcore::Index m,
                     const ConstColumnMap& h_query, const sphcore::InterpolationRequest& request,
                     const sphcore::InterpolationOutput& out) {
  const Eigen::Map<const sphcore::PointsMatrix<double, D>> points(at, m, D);
  return run_released([&](auto should_stop) {
    return std::visit(
        [&](const auto& k) { return engine.evaluate(k, fields, volumes, points, h_query, request, out, should_stop); },
        kernel);
  });
}

template <int D, class Real>
bool scatter_engine(const sphcore::NeighbourSum<D>& engine, const sphcore::KernelVariant<Real>& kernel,
                    const ConstFieldsMap& fields, const ConstColumnMap& volumes, const std::array<double, D>& lo,
                    const std::array<double, D>& spacing, const std::array<sphcore::Index, D>& shape, bool normalize,
                    int threads, Real* values) {
  return run_released([&](auto should_stop) {
    return std::visit(
        [&](const auto& k) {
          return engine.scatter_to_grid(k, fields, volumes, lo, spacing, shape, normalize, threads, values,
                                        should_stop);
        },
        kernel);
  });
}

}  // namespace sphcore_python

// The instantiations of one dimension.
#define SPHCORE_PYTHON_ENGINE_INSTANCES(D)                                                                           \
  template bool sphcore_python::evaluate_engine<D>(                                                                  \
      const sphcore::NeighbourSum<D>&, const sphcore::AnyKernel&, const sphcore_python::ConstFieldsMap&,             \
      const sphcore_python::ConstColumnMap&, const double*, sphcore::Index, const sphcore_python::ConstColumnMap&,   \
      const sphcore::InterpolationRequest&, const sphcore::InterpolationOutput&);                                    \
  template bool sphcore_python::scatter_engine<D, double>(                                                           \
      const sphcore::NeighbourSum<D>&, const sphcore::KernelVariant<double>&, const sphcore_python::ConstFieldsMap&, \
      const sphcore_python::ConstColumnMap&, const std::array<double, D>&, const std::array<double, D>&,             \
      const std::array<sphcore::Index, D>&, bool, int, double*);                                                     \
  template bool sphcore_python::scatter_engine<D, float>(                                                            \
      const sphcore::NeighbourSum<D>&, const sphcore::KernelVariant<float>&, const sphcore_python::ConstFieldsMap&,  \
      const sphcore_python::ConstColumnMap&, const std::array<double, D>&, const std::array<double, D>&,             \
      const std::array<sphcore::Index, D>&, bool, int, float*);
