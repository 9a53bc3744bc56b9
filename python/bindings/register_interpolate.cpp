// Binds sphcore::NeighbourSum (1, 2 and 3 D) as _core.NeighbourSum, and its options as the enums
// _core.SmoothingMode and _core.Correction. NeighbourSum: particles binned once, then
// summation interpolation, gradients, corrections and diagnostics at query points.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <variant>

#include "engine.hpp"
#include "numpy_utils.hpp"

namespace py = pybind11;
using sphcore::Index;
using sphcore_python::DoubleArray;
using sphcore_python::PyKernel;

namespace {

template <int D>
using PointsMap = Eigen::Map<const sphcore::PointsMatrix<double, D>>;
using FieldsMap = sphcore_python::ConstFieldsMap;
using ColumnMap = sphcore_python::ConstColumnMap;

void require_rows(const char* what, const py::array& a, py::ssize_t ndim, py::ssize_t rows) {
  if (a.ndim() != ndim || (rows >= 0 && a.shape(0) != rows))
    throw std::invalid_argument(std::string(what) + " has the wrong shape");
}

class PyNeighbourSum {
 public:
  PyNeighbourSum(const DoubleArray& positions, const DoubleArray& h, const PyKernel& kernel, const DoubleArray& box,
                 double cells_per_support, int threads)
      : kernel_(kernel.kernel) {
    if (positions.ndim() != 2 || positions.shape(1) < 1 || positions.shape(1) > 3)
      throw std::invalid_argument("positions must have shape (N, D) with D in 1..3");
    dim_ = static_cast<int>(positions.shape(1));
    n_ = positions.shape(0);
    if (h.ndim() != 1 || (h.shape(0) != 1 && h.shape(0) != n_))
      throw std::invalid_argument("h must have shape (1,) or (N,)");
    if (box.ndim() != 1 || box.shape(0) != dim_) throw std::invalid_argument("box must have shape (D,)");
    const double radius = sphcore::kernel_radius(kernel_);
    const double* p = positions.data();
    const ColumnMap hh(h.data(), h.shape(0));
    const double* b = box.data();
    // Safe: only the buffers of the arrays above (kept alive by this frame) are read.
    py::gil_scoped_release release;
    sphcore::KernelBase<sphcore::M4<double>, double>::dispatch(dim_, [&](auto d) {
      constexpr int D = decltype(d)::value;
      sphcore::PeriodicBox<D> periodic;
      for (int a = 0; a < D; ++a) periodic.length[a] = b[a];
      engine_.template emplace<sphcore::NeighbourSum<D>>(PointsMap<D>(p, n_, D), hh, radius, periodic,
                                                         cells_per_support, threads);
      return 0;
    });
  }

  int dim() const { return dim_; }
  py::ssize_t size() const { return n_; }

  py::tuple evaluate(const DoubleArray& fields, const DoubleArray& volumes, const DoubleArray& at,
                     const DoubleArray& h_query, sphcore::SmoothingMode h_mode, sphcore::Correction correction,
                     bool normalize, bool want_values, bool want_gradients, bool diagnostics, double max_condition,
                     int threads) const {
    require_rows("fields", fields, 2, n_);
    require_rows("volumes", volumes, 1, n_);
    if (at.ndim() != 2 || at.shape(1) != dim_) throw std::invalid_argument("at must have shape (M, D)");
    if (h_query.ndim() != 1) throw std::invalid_argument("h_query must be one-dimensional");
    sphcore::InterpolationRequest request;
    request.values = want_values;
    request.gradients = want_gradients;
    request.normalize = normalize;
    request.correction = correction;
    request.smoothing = h_mode;
    request.max_condition = max_condition;
    request.threads = threads;
    if (normalize && request.correction != sphcore::Correction::none)
      throw std::invalid_argument("normalize cannot be combined with a correction");

    const py::ssize_t m = at.shape(0), nf = fields.shape(1);
    std::optional<DoubleArray> values, gradients, kernel_sum, condition;
    std::optional<py::array_t<std::int64_t>> neighbours;
    sphcore::InterpolationOutput out;
    if (want_values) {
      values.emplace(std::vector<py::ssize_t>{m, nf});
      out.values = values->mutable_data();
    }
    if (want_gradients) {
      gradients.emplace(std::vector<py::ssize_t>{m, nf, static_cast<py::ssize_t>(dim_)});
      out.gradients = gradients->mutable_data();
    }
    if (diagnostics) {
      neighbours.emplace(std::vector<py::ssize_t>{m});
      kernel_sum.emplace(std::vector<py::ssize_t>{m});
      condition.emplace(std::vector<py::ssize_t>{m});
      out.neighbours = neighbours->mutable_data();
      out.kernel_sum = kernel_sum->mutable_data();
      out.condition = condition->mutable_data();
    }
    const FieldsMap field_map(fields.data(), n_, nf);
    const ColumnMap volume_map(volumes.data(), n_);
    const ColumnMap hq_map(h_query.data(), h_query.shape(0));
    const double* points = at.data();
    on_engine([&](const auto& engine) {
      constexpr int D = std::decay_t<decltype(engine)>::Point::RowsAtCompileTime;
      return sphcore_python::evaluate_engine<D>(engine, kernel_, field_map, volume_map, points, m, hq_map, request,
                                                out);
    });
    auto maybe = [](auto& a) -> py::object { return a ? py::object(*a) : py::object(py::none()); };
    return py::make_tuple(maybe(values), maybe(gradients), maybe(neighbours), maybe(kernel_sum), maybe(condition));
  }

  py::array scatter_to_grid(const DoubleArray& fields, const DoubleArray& volumes, const DoubleArray& lo,
                            const DoubleArray& spacing,
                            const py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>& shape,
                            bool normalize, int threads, bool single) const {
    require_rows("fields", fields, 2, n_);
    require_rows("volumes", volumes, 1, n_);
    if (lo.size() != dim_ || spacing.size() != dim_ || shape.size() != dim_)
      throw std::invalid_argument("lo, spacing and shape must have one entry per dimension");
    py::ssize_t m = 1;
    for (py::ssize_t a = 0; a < dim_; ++a) {
      if (shape.data()[a] < 1) throw std::invalid_argument("shape entries must be >= 1");
      m *= shape.data()[a];
    }
    const py::ssize_t nf = fields.shape(1);
    py::array values = single ? py::array(py::array_t<float>(std::vector<py::ssize_t>{m, nf}))
                              : py::array(DoubleArray(std::vector<py::ssize_t>{m, nf}));
    void* out = values.mutable_data();
    // The kernel at the grid's scalar type (float32: built from the name and parameters).
    const std::optional<sphcore::KernelVariant<float>> single_kernel =
        single ? std::optional<sphcore::KernelVariant<float>>(sphcore::kernel_as<float>(kernel_)) : std::nullopt;
    const FieldsMap field_map(fields.data(), n_, nf);
    const ColumnMap volume_map(volumes.data(), n_);
    const double* l = lo.data();
    const double* sp = spacing.data();
    const std::int64_t* sh = shape.data();
    on_engine([&](const auto& engine) {
      constexpr int D = std::decay_t<decltype(engine)>::Point::RowsAtCompileTime;
      std::array<double, D> lo_a{}, spacing_a{};
      std::array<Index, D> shape_a{};
      for (int a = 0; a < D; ++a) {
        lo_a[a] = l[a];
        spacing_a[a] = sp[a];
        shape_a[a] = sh[a];
      }
      if (single_kernel)
        return sphcore_python::scatter_engine<D, float>(engine, *single_kernel, field_map, volume_map, lo_a, spacing_a,
                                                        shape_a, normalize, threads, static_cast<float*>(out));
      return sphcore_python::scatter_engine<D, double>(engine, kernel_, field_map, volume_map, lo_a, spacing_a, shape_a,
                                                       normalize, threads, static_cast<double*>(out));
    });
    return values;
  }

 private:
  // Runs body(engine) on the concrete engine (body releases the GIL while it works). A false
  // return (stopped by a signal) becomes the KeyboardInterrupt that PyErr_CheckSignals set.
  template <class Body>
  void on_engine(Body&& body) const {
    const bool completed = std::visit(
        [&](const auto& engine) {
          if constexpr (std::is_same_v<std::decay_t<decltype(engine)>, std::monostate>) {
            return true;
          } else {
            return body(engine);
          }
        },
        engine_);
    if (!completed) throw py::error_already_set();
  }

  sphcore::AnyKernel kernel_;
  int dim_ = 0;
  py::ssize_t n_ = 0;
  sphcore_python::AnyNeighbourSum engine_;
};

}  // namespace

void register_interpolate(py::module_& m) {
  // The options' one vocabulary: each enum is bound under the names users write in Python
  // (h_mode="scatter", correction="bonet_lok"), in the order the facade lists them. sphcore's
  // _validation.py checks the user's string against these names and passes the member through.
  py::enum_<sphcore::SmoothingMode>(m, "SmoothingMode", "Whose smoothing length a pair (query point, particle j) uses.")
      .value("scatter", sphcore::SmoothingMode::particle, "The particle's own h_j (SPLASH's and sarracen's).")
      .value("gather", sphcore::SmoothingMode::query, "The query point's h.")
      .value("symmetric", sphcore::SmoothingMode::symmetric, "The mean of the two, (h + h_j) / 2.");
  py::enum_<sphcore::Correction>(m, "Correction", "The correction applied to the kernel sums.")
      .value("none", sphcore::Correction::none, "Plain summation interpolation.")
      .value("bonet_lok", sphcore::Correction::bonet_lok, "Bonet & Lok (1999) gradient correction.")
      .value("linear", sphcore::Correction::linear, "First-order reproducing-kernel (MLS) correction.");
  py::class_<PyNeighbourSum>(m, "NeighbourSum",
                             "Particles binned once for SPH summation interpolation (private; use "
                             "sphcore.Interpolator).")
      .def(py::init<const DoubleArray&, const DoubleArray&, const PyKernel&, const DoubleArray&, double, int>(),
           py::arg("positions"), py::arg("h"), py::arg("kernel"), py::arg("box"), py::arg("cells_per_support") = 2.0,
           py::arg("threads") = 1)
      .def_property_readonly("dim", &PyNeighbourSum::dim)
      .def_property_readonly("size", &PyNeighbourSum::size)
      .def("evaluate", &PyNeighbourSum::evaluate, py::arg("fields"), py::arg("volumes"), py::arg("at"),
           py::arg("h_query"), py::arg("h_mode"), py::arg("correction"), py::arg("normalize"), py::arg("values"),
           py::arg("gradients"), py::arg("diagnostics"), py::arg("max_condition"), py::arg("threads"),
           "Returns (values | None, gradients | None, neighbours | None, kernel_sum | None, condition | None).")
      .def("scatter_to_grid", &PyNeighbourSum::scatter_to_grid, py::arg("fields"), py::arg("volumes"), py::arg("lo"),
           py::arg("spacing"), py::arg("shape"), py::arg("normalize"), py::arg("threads"), py::arg("single") = false,
           "Scatter-mode interpolation onto the cell centres lo + (i + 1/2) spacing; returns (prod(shape), F), "
           "float32 with `single`.");
  m.def("max_threads", &sphcore::max_threads, "Threads OpenMP uses by default (1 without OpenMP).");
}
