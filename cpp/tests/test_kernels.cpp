// Every kernel of the catalogue is normalised in 1, 2 and 3 D, vanishes beyond its support and
// has the derivative of its shape, checked by quadrature and finite differences independent of
// the library's own.
#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <variant>

#include "sphcore/kernel_registry.hpp"

namespace {

// The integral of f over [a, b] by composite Simpson with n (even) panels.
template <class F>
double simpson(F&& f, double a, double b, int n) {
  const double step = (b - a) / n;
  double sum = f(a) + f(b);
  for (int i = 1; i < n; ++i) sum += (i % 2 ? 4.0 : 2.0) * f(a + i * step);
  return sum * step / 3.0;
}

template <int D, class Kernel>
double normalisation(const Kernel& kernel) {
  const double area = D == 1 ? 2.0 : D == 2 ? 2.0 * sphcore::pi : 4.0 * sphcore::pi;
  const double R = double(kernel.radius());
  // Panels whose ends fall on a fine grid, in r^(D-1) W(r) with h = 1. The Lorentzian's
  // narrow core needs fine panels near 0: integrate [0, 0.05 R] and the rest separately.
  auto g = [&](double r) { return area * std::pow(r, D - 1) * kernel.template W<D>(r, 1.0); };
  return simpson(g, 0.0, 0.05 * R, 20000) + simpson(g, 0.05 * R, R, 200000);
}

}  // namespace

TEST_CASE("every catalogue kernel is normalised in 1, 2 and 3 D") {
  for (const auto& info : sphcore::kernel_catalogue()) {
    const sphcore::AnyKernel any = sphcore::make_kernel(info.name);
    std::visit(
        [&](const auto& k) {
          CAPTURE(std::string(info.name));
          CHECK(normalisation<1>(k) == doctest::Approx(1.0).epsilon(1e-8));
          CHECK(normalisation<2>(k) == doctest::Approx(1.0).epsilon(1e-8));
          CHECK(normalisation<3>(k) == doctest::Approx(1.0).epsilon(1e-8));
        },
        any);
  }
}

TEST_CASE("every catalogue kernel is zero beyond its support and df is the derivative of f") {
  for (const auto& info : sphcore::kernel_catalogue()) {
    const sphcore::AnyKernel any = sphcore::make_kernel(info.name);
    std::visit(
        [&](const auto& k) {
          CAPTURE(std::string(info.name));
          const double R = double(k.radius());
          CHECK(k.template W<3>(R * 1.0001, 1.0) == 0.0);
          CHECK(k.template W<2>(1e300, 1.0) == 0.0);
          for (double q = 0.05 * R; q < 0.95 * R; q += 0.0731 * R) {
            const double step = 1e-6 * R;
            const double numeric = (k.template f<3>(q + step) - k.template f<3>(q - step)) / (2 * step);
            CHECK(k.template df<3>(q) == doctest::Approx(numeric).epsilon(1e-6).scale(k.template f<3>(0.0)));
          }
        },
        any);
  }
}
