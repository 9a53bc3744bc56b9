// Binds sphcore::project as _core.project: projected images of 3-D particle data, the particles
// given in the image plane's coordinates (sphcore.project rotates them and checks every argument).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine.hpp"
#include "numpy_utils.hpp"
#include "sphcore/projection.hpp"

namespace py = pybind11;
using sphcore::Index;
using sphcore_python::DoubleArray;
using sphcore_python::PyKernel;

namespace {

using IndexArray = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;

DoubleArray project(const PyKernel& kernel, const DoubleArray& x, const DoubleArray& y, const DoubleArray& h,
                    const DoubleArray& coefficients, const std::optional<DoubleArray>& weights, const DoubleArray& lo,
                    const DoubleArray& spacing, const IndexArray& shape, const DoubleArray& period,
                    const std::string& method, int threads) {
  const py::ssize_t n = x.size();
  if (x.ndim() != 1 || y.ndim() != 1 || y.size() != n) throw std::invalid_argument("x and y must have shape (N,)");
  if (h.ndim() != 1 || (h.size() != 1 && h.size() != n)) throw std::invalid_argument("h must have shape (1,) or (N,)");
  if (coefficients.ndim() != 2 || coefficients.shape(0) != n || coefficients.shape(1) < 1)
    throw std::invalid_argument("coefficients must have shape (N, F)");
  if (weights && (weights->ndim() != 1 || weights->size() != n))
    throw std::invalid_argument("weights must have shape (N,)");
  if (lo.size() != 2 || spacing.size() != 2 || shape.size() != 2 || period.size() != 2)
    throw std::invalid_argument("lo, spacing, shape and period must have two entries (x, y)");
  if (method != "pencil" && method != "pixel") throw std::invalid_argument("method must be 'pencil' or 'pixel'");
  sphcore::ImageGeometry geometry;
  for (int a = 0; a < 2; ++a) {
    geometry.lo[a] = lo.data()[a];
    geometry.spacing[a] = spacing.data()[a];
    geometry.shape[a] = shape.data()[a];
    geometry.period[a] = period.data()[a];
    if (geometry.shape[a] < 1) throw std::invalid_argument("shape entries must be >= 1");
  }
  const py::ssize_t nf = coefficients.shape(1);
  DoubleArray image(std::vector<py::ssize_t>{static_cast<py::ssize_t>(geometry.shape[1]),
                                             static_cast<py::ssize_t>(geometry.shape[0]), nf});
  sphcore::ProjectedParticles particles;
  particles.x = x.data();
  particles.y = y.data();
  particles.h = h.data();
  particles.h_count = h.size();
  particles.n = n;
  particles.coefficients = coefficients.data();
  particles.fields = nf;
  particles.weights = weights ? weights->data() : nullptr;
  const auto chosen = method == "pixel" ? sphcore::ProjectionMethod::pixel : sphcore::ProjectionMethod::pencil;
  double* out = image.mutable_data();
  // Safe: only the buffers of the arrays above (kept alive by this frame) are touched.
  const bool completed = sphcore_python::run_released([&](auto should_stop) {
    return std::visit(
        [&](const auto& k) { return sphcore::project(k, particles, geometry, chosen, threads, out, should_stop); },
        kernel.kernel);
  });
  if (!completed) throw py::error_already_set();
  return image;
}

}  // namespace

void register_projection(py::module_& m) {
  m.def("project", &project, py::arg("kernel"), py::arg("x"), py::arg("y"), py::arg("h"), py::arg("coefficients"),
        py::arg("weights"), py::arg("lo"), py::arg("spacing"), py::arg("shape"), py::arg("period"), py::arg("method"),
        py::arg("threads"),
        "Projected image (ny, nx, F) of particles given in image coordinates: pencil (the column at each "
        "pixel centre) or pixel (its average over each pixel); divided by the weights' image if given.");
}
