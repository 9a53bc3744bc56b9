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

// Calls check(kernel) for every kernel of the catalogue at its default parameters, the kernel's
// name captured for the messages.
template <class Check>
void for_each_catalogue_kernel(Check&& check) {
  for (const auto& info : sphcore::kernel_catalogue()) {
    const sphcore::AnyKernel any = sphcore::make_kernel(info.name);
    std::visit(
        [&](const auto& k) {
          CAPTURE(std::string(info.name));
          check(k);
        },
        any);
  }
}

}  // namespace

TEST_CASE("every catalogue kernel is normalised in 1, 2 and 3 D") {
  for_each_catalogue_kernel([&](const auto& k) {
    CHECK(normalisation<1>(k) == doctest::Approx(1.0).epsilon(1e-8));
    CHECK(normalisation<2>(k) == doctest::Approx(1.0).epsilon(1e-8));
    CHECK(normalisation<3>(k) == doctest::Approx(1.0).epsilon(1e-8));
  });
}

TEST_CASE("every catalogue kernel is zero beyond its support and df is the derivative of f") {
  for_each_catalogue_kernel([&](const auto& k) {
    const double R = double(k.radius());
    CHECK(k.template W<3>(R * 1.0001, 1.0) == 0.0);
    CHECK(k.template W<2>(1e300, 1.0) == 0.0);
    for (double q = 0.05 * R; q < 0.95 * R; q += 0.0731 * R) {
      const double step = 1e-6 * R;
      const double numeric = (k.template f<3>(q + step) - k.template f<3>(q - step)) / (2 * step);
      CHECK(k.template df<3>(q) == doctest::Approx(numeric).epsilon(1e-6).scale(k.template f<3>(0.0)));
    }
  });
}

TEST_CASE("column integrals: M4's in closed form, every kernel's over the image plane is 1") {
  const sphcore::M4<double> m4;
  // 2 int_0^2 f(t) dt = 3/2 through the centre; at s = h, 2 int_0^sqrt(3) (2 - q)^3 / 4 dt with
  // q = sqrt(1 + t^2), from the closed forms of int q^k dt.
  CHECK(m4.column<3>(0.0, 1.0) == doctest::Approx(1.5 / sphcore::pi).epsilon(1e-15));
  const double t = std::sqrt(3.0), int_q = 0.5 * (2 * t + std::asinh(t)), int_q2 = t + t * t * t / 3;
  const double int_q3 = t * (2 * t * t + 5) * 2 / 8 + 0.375 * std::asinh(t);
  CHECK(m4.column<3>(1.0, 1.0) ==
        doctest::Approx(2 * (8 * t - 12 * int_q + 6 * int_q2 - int_q3) / 4 / sphcore::pi).epsilon(1e-13));
  CHECK(m4.column<3>(2.0, 1.0) == 0.0);
  CHECK(m4.column<2>(0.5, 2.0) == doctest::Approx(m4.column<2>(0.25, 1.0) / 2).epsilon(1e-15));
  CHECK_THROWS_AS(m4.column<1>(0.0, 1.0), std::invalid_argument);
  for_each_catalogue_kernel([&](const auto& k) {
    const double R = double(k.radius());
    // 2 pi int_0^R F(s) s ds in 3 D and 2 int_0^R F(s) ds in 2 D, on fine panels graded
    // towards the centre (where the column of a kernel with a cusp is not smooth) and
    // towards the edge (where that of a kernel with an edge jump falls as sqrt(R - s)).
    std::vector<double> breaks{0.0};
    for (double s = 1e-6 * R; s < 0.5 * R; s *= 1.25) breaks.push_back(s);
    for (double gap = 0.5 * R; gap > 1e-14 * R; gap /= 1.25) breaks.push_back(R - gap);
    breaks.push_back(R);
    const double plane = sphcore::detail::composite_gauss_legendre(
        [&](double s) { return 2 * sphcore::pi * s * k.template column<3>(s, 1.0); }, breaks);
    const double line =
        sphcore::detail::composite_gauss_legendre([&](double s) { return 2 * k.template column<2>(s, 1.0); }, breaks);
    CHECK(plane == doctest::Approx(1.0).epsilon(1e-11));
    CHECK(line == doctest::Approx(1.0).epsilon(1e-11));
  });
}
