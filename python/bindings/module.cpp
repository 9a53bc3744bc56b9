// The compiled core of sphcore. Each area registers itself; users import the sphcore facade.
#include <pybind11/pybind11.h>

#include "sphcore/interpolate.hpp"
#include "sphcore/version.hpp"

namespace py = pybind11;

void register_kernels(py::module_& m);
void register_interpolate(py::module_& m);
void register_projection(py::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "sphcore compiled core (private: import sphcore instead)";
  m.attr("__version__") = sphcore::version;
#ifdef _OPENMP
  m.attr("has_openmp") = true;
#else
  m.attr("has_openmp") = false;
#endif
  // Read once, at import: SPHCORE_SIMD set before then caps the instruction set (a value other
  // than portable, avx2 or avx512 fails the import with a ValueError naming it).
  m.attr("vector_loops") = sphcore::vector_loops();
  m.attr("simd_available") = sphcore::simd_name(sphcore::detail::simd_available());
  register_kernels(m);
  register_interpolate(m);
  register_projection(m);
}
