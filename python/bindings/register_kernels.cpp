// Binds sphcore::AnyKernel as _core.Kernel: every kernel method, vectorised over float64 arrays.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <map>
#include <stdexcept>
#include <string>

#include "numpy_utils.hpp"
#include "sphcore/kernel_registry.hpp"

namespace py = pybind11;
using sphcore::AnyKernel;
using sphcore_python::DoubleArray;
using sphcore_python::PyKernel;

namespace {

// Applies op(kernel, x, D) element-wise; op is a generic lambda taking the concrete kernel and an
// std::integral_constant for D, so the loop body is statically dispatched.
template <class Op>
DoubleArray map_unary(const AnyKernel& kernel, const DoubleArray& x, int dim, Op op) {
  sphcore::detail::require_dim(dim);
  DoubleArray out(sphcore_python::shape_of(x));
  const double* in = x.data();
  double* res = out.mutable_data();
  const py::ssize_t n = x.size();
  {
    // Safe: the arrays are owned by this frame and no Python object is touched below.
    py::gil_scoped_release release;
    std::visit(
        [&](const auto& k) {
          sphcore::KernelBase<std::decay_t<decltype(k)>, double>::dispatch(dim, [&](auto d) {
            for (py::ssize_t i = 0; i < n; ++i) res[i] = op(k, in[i], d);
            return 0;
          });
        },
        kernel);
  }
  return out;
}

// The same for op(kernel, r, h, D) with r and h of one shape.
template <class Op>
DoubleArray map_binary(const AnyKernel& kernel, const DoubleArray& r, const DoubleArray& h, int dim, Op op) {
  if (r.size() != h.size()) throw std::invalid_argument("r and h must have the same size");
  sphcore::detail::require_dim(dim);
  DoubleArray out(sphcore_python::shape_of(r));
  const double* rr = r.data();
  const double* hh = h.data();
  double* res = out.mutable_data();
  const py::ssize_t n = r.size();
  {
    py::gil_scoped_release release;  // safe: plain buffers only
    std::visit(
        [&](const auto& k) {
          sphcore::KernelBase<std::decay_t<decltype(k)>, double>::dispatch(dim, [&](auto d) {
            for (py::ssize_t i = 0; i < n; ++i) res[i] = op(k, rr[i], hh[i], d);
            return 0;
          });
        },
        kernel);
  }
  return out;
}

template <int D, class K>
void grad_rows(const K& k, const double* dx, const double* h, double* out, py::ssize_t n) {
  using Vec = sphcore::Vector<double, D>;
  for (py::ssize_t i = 0; i < n; ++i) {
    const Vec g = k.template gradW<D>(Eigen::Map<const Vec>(dx + i * D), h[i]);
    Eigen::Map<Vec>(out + i * D) = g;
  }
}

DoubleArray grad_w(const AnyKernel& kernel, const DoubleArray& dx, const DoubleArray& h) {
  if (dx.ndim() != 2) throw std::invalid_argument("dx must have shape (N, D)");
  const py::ssize_t n = dx.shape(0);
  const int dim = static_cast<int>(dx.shape(1));
  sphcore::detail::require_dim(dim);
  if (h.size() != n) throw std::invalid_argument("h must have one value per row of dx");
  DoubleArray out(sphcore_python::shape_of(dx));
  const double* in = dx.data();
  const double* hh = h.data();
  double* res = out.mutable_data();
  {
    py::gil_scoped_release release;  // safe: plain buffers only
    std::visit(
        [&](const auto& k) {
          sphcore::KernelBase<std::decay_t<decltype(k)>, double>::dispatch(dim, [&](auto d) {
            grad_rows<decltype(d)::value>(k, in, hh, res, n);
            return 0;
          });
        },
        kernel);
  }
  return out;
}

#define SPHCORE_UNARY(method)                                                                                     \
  [](const PyKernel& k, const DoubleArray& q, int dim) {                                                          \
    return map_unary(k.kernel, q, dim,                                                                            \
                     [](const auto& kk, double x, auto d) { return kk.template method<decltype(d)::value>(x); }); \
  }
#define SPHCORE_BINARY(method)                                                               \
  [](const PyKernel& k, const DoubleArray& r, const DoubleArray& h, int dim) {               \
    return map_binary(k.kernel, r, h, dim, [](const auto& kk, double x, double hh, auto d) { \
      return kk.template method<decltype(d)::value>(x, hh);                                  \
    });                                                                                      \
  }

}  // namespace

void register_kernels(py::module_& m) {
  py::class_<PyKernel>(m, "Kernel", "A kernel chosen at run time (private; use sphcore.kernel).")
      .def(py::init([](const std::string& name, const std::map<std::string, double>& params) {
             return PyKernel{sphcore::make_kernel(name, params)};
           }),
           py::arg("name"), py::arg("params") = std::map<std::string, double>{})
      .def_property_readonly("name", [](const PyKernel& k) { return sphcore::kernel_name(k.kernel); })
      .def_property_readonly("radius", [](const PyKernel& k) { return sphcore::kernel_radius(k.kernel); })
      .def_property_readonly("knots",
                             [](const PyKernel& k) {
                               return std::visit(
                                   [](const auto& kk) {
                                     const auto knots = kk.knots();
                                     return std::vector<double>(knots.begin(), knots.end());
                                   },
                                   k.kernel);
                             })
      .def_property_readonly("params",
                             [](const PyKernel& k) {
                               std::map<std::string, double> out;
                               for (const auto& p : sphcore::kernel_params(k.kernel)) out[p.name] = p.value;
                               return out;
                             })
      .def(
          "sigma",
          [](const PyKernel& k, int dim) {
            return std::visit([&](const auto& kk) { return kk.sigma(dim); }, k.kernel);
          },
          py::arg("dim"))
      .def(
          "radial_moment",
          [](const PyKernel& k, double power, int dim) {
            return std::visit([&](const auto& kk) { return kk.radial_moment(power, dim); }, k.kernel);
          },
          py::arg("power"), py::arg("dim"))
      .def(
          "moment",
          [](const PyKernel& k, double order, int dim) {
            return std::visit([&](const auto& kk) { return kk.moment(order, dim); }, k.kernel);
          },
          py::arg("order"), py::arg("dim"))
      .def("f", SPHCORE_UNARY(f), py::arg("q"), py::arg("dim"))
      .def("df", SPHCORE_UNARY(df), py::arg("q"), py::arg("dim"))
      .def("d2f", SPHCORE_UNARY(d2f), py::arg("q"), py::arg("dim"))
      .def("W", SPHCORE_BINARY(W), py::arg("r"), py::arg("h"), py::arg("dim"))
      .def("dWdr", SPHCORE_BINARY(dWdr), py::arg("r"), py::arg("h"), py::arg("dim"))
      .def("d2Wdr2", SPHCORE_BINARY(d2Wdr2), py::arg("r"), py::arg("h"), py::arg("dim"))
      .def("dWdh", SPHCORE_BINARY(dWdh), py::arg("r"), py::arg("h"), py::arg("dim"))
      .def("laplacianW", SPHCORE_BINARY(laplacianW), py::arg("r"), py::arg("h"), py::arg("dim"))
      .def("column", SPHCORE_BINARY(column), py::arg("s"), py::arg("h"), py::arg("dim"))
      .def(
          "gradW",
          [](const PyKernel& k, const DoubleArray& dx, const DoubleArray& h) { return grad_w(k.kernel, dx, h); },
          py::arg("dx"), py::arg("h"));

  m.def(
      "kernel_catalogue",
      []() {
        py::list out;
        for (const auto& info : sphcore::kernel_catalogue()) {
          py::list aliases;
          for (const char* a : info.aliases) aliases.append(a);
          py::list params;
          for (const auto& p : info.params)
            params.append(py::make_tuple(p.name, p.default_value, p.is_flag, p.description, p.minimum, p.maximum));
          out.append(py::make_tuple(info.name, aliases, params, info.summary));
        }
        return out;
      },
      "Every kernel as (name, aliases, [(param, default, is_flag, description, minimum, maximum)], summary).");
}
