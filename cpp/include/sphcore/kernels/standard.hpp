// The standard modern kernels: Schoenberg's B-splines M4, M5 and M6, Wendland's C2, C4 and C6
// functions, and the truncated Gaussian.
#pragma once

#include <cmath>
#include <vector>

#include "sphcore/kernels/base.hpp"

namespace sphcore {

/// Schoenberg's cubic B-spline M4 (Monaghan & Lattanzio 1985), R = 2:
/// f = (2-q)^3/4 - (1-q)^3 (q < 1), (2-q)^3/4 (q < 2).
template <class Scalar = double>
class M4 : public KernelBase<M4<Scalar>, Scalar> {
 public:
  static constexpr const char* name = "m4";
  M4() { this->normalise(); }
  static constexpr Scalar radius() { return 2; }
  static std::array<double, 3> knots() { return {0.0, 1.0, 2.0}; }
  std::vector<KernelParam> params() const { return {}; }

  template <int D>
  Scalar f(Scalar q) const {
    const Scalar a = 2 - q, b = 1 - q;
    if (q <= 1) return a * a * a / 4 - b * b * b;
    return q <= 2 ? a * a * a / 4 : Scalar(0);
  }
  template <int D>
  Scalar df(Scalar q) const {
    const Scalar a = 2 - q, b = 1 - q;
    if (q <= 1) return -Scalar(0.75) * a * a + 3 * b * b;
    return q <= 2 ? -Scalar(0.75) * a * a : Scalar(0);
  }
  template <int D>
  Scalar d2f(Scalar q) const {
    const Scalar a = 2 - q, b = 1 - q;
    if (q <= 1) return Scalar(1.5) * a - 6 * b;
    return q <= 2 ? Scalar(1.5) * a : Scalar(0);
  }
  double radial_integral(int dim) const { return this->piecewise_polynomial_integral(dim); }
};

/// Schoenberg's quartic B-spline M5, R = 2.5: f = (5/2-q)^4 - 5(3/2-q)^4 + 10(1/2-q)^4, each
/// term a truncated power (x)_+ = max(x, 0).
template <class Scalar = double>
class M5 : public KernelBase<M5<Scalar>, Scalar> {
 public:
  static constexpr const char* name = "m5";
  M5() { this->normalise(); }
  static constexpr Scalar radius() { return Scalar(2.5); }
  static std::array<double, 4> knots() { return {0.0, 0.5, 1.5, 2.5}; }
  std::vector<KernelParam> params() const { return {}; }

  template <int D>
  Scalar f(Scalar q) const {
    return sum(q, [](Scalar x) { return x * x * x * x; }, 1);
  }
  template <int D>
  Scalar df(Scalar q) const {
    return sum(q, [](Scalar x) { return x * x * x; }, -4);
  }
  template <int D>
  Scalar d2f(Scalar q) const {
    return sum(q, [](Scalar x) { return x * x; }, 12);
  }
  double radial_integral(int dim) const { return this->piecewise_polynomial_integral(dim); }

 private:
  template <class Power>
  static Scalar sum(Scalar q, Power power, Scalar factor) {
    if (q > Scalar(2.5)) return 0;
    Scalar s = power(Scalar(2.5) - q);
    if (q < Scalar(1.5)) s -= 5 * power(Scalar(1.5) - q);
    if (q < Scalar(0.5)) s += 10 * power(Scalar(0.5) - q);
    return factor * s;
  }
};

/// Schoenberg's quintic B-spline M6, R = 3: f = (3-q)^5 - 6(2-q)^5 + 15(1-q)^5 (truncated powers).
template <class Scalar = double>
class M6 : public KernelBase<M6<Scalar>, Scalar> {
 public:
  static constexpr const char* name = "m6";
  M6() { this->normalise(); }
  static constexpr Scalar radius() { return 3; }
  static std::array<double, 4> knots() { return {0.0, 1.0, 2.0, 3.0}; }
  std::vector<KernelParam> params() const { return {}; }

  template <int D>
  Scalar f(Scalar q) const {
    return sum(q, [](Scalar x) { return x * x * x * x * x; }, 1);
  }
  template <int D>
  Scalar df(Scalar q) const {
    return sum(q, [](Scalar x) { return x * x * x * x; }, -5);
  }
  template <int D>
  Scalar d2f(Scalar q) const {
    return sum(q, [](Scalar x) { return x * x * x; }, 20);
  }
  double radial_integral(int dim) const { return this->piecewise_polynomial_integral(dim); }

 private:
  template <class Power>
  static Scalar sum(Scalar q, Power power, Scalar factor) {
    if (q > 3) return 0;
    Scalar s = power(3 - q);
    if (q < 2) s -= 6 * power(2 - q);
    if (q < 1) s += 15 * power(1 - q);
    return factor * s;
  }
};

/// Wendland functions (Wendland 1995; Dehnen & Aly 2012, table 1) of smoothness C^Order, Order in
/// {2, 4, 6}, R = 2, t = q/2, u = 1 - t. In 2D and 3D:
///   C2: u^4 (1 + 4t),  C4: u^6 (1 + 6t + 35/3 t^2),  C6: u^8 (1 + 8t + 25t^2 + 32t^3);
/// in 1D the 1D functions:
///   C2: u^3 (1 + 3t),  C4: u^5 (1 + 5t + 8t^2),     C6: u^7 (1 + 7t + 19t^2 + 21t^3).
/// Derivatives in factored form so they keep their relative accuracy near the edge.
template <class Scalar, int Order>
class Wendland : public KernelBase<Wendland<Scalar, Order>, Scalar> {
  static_assert(Order == 2 || Order == 4 || Order == 6, "Wendland kernels are C2, C4 or C6");

 public:
  static constexpr const char* name = Order == 2 ? "wendland_c2" : (Order == 4 ? "wendland_c4" : "wendland_c6");
  Wendland() { this->normalise(); }
  static constexpr Scalar radius() { return 2; }
  static std::array<double, 2> knots() { return {0.0, 2.0}; }
  std::vector<KernelParam> params() const { return {}; }

  template <int D>
  Scalar f(Scalar q) const {
    const Scalar t = q / 2, u = 1 - t;
    if (t > 1) return 0;
    if constexpr (D == 1) {
      if constexpr (Order == 2) return pow<3>(u) * (1 + 3 * t);
      if constexpr (Order == 4) return pow<5>(u) * (1 + 5 * t + 8 * t * t);
      if constexpr (Order == 6) return pow<7>(u) * (1 + t * (7 + t * (19 + 21 * t)));
    } else {
      if constexpr (Order == 2) return pow<4>(u) * (1 + 4 * t);
      if constexpr (Order == 4) return pow<6>(u) * (1 + 6 * t + Scalar(35) / 3 * t * t);
      if constexpr (Order == 6) return pow<8>(u) * (1 + t * (8 + t * (25 + 32 * t)));
    }
  }
  template <int D>
  Scalar df(Scalar q) const {  // d/dq = (1/2) d/dt
    const Scalar t = q / 2, u = 1 - t;
    if (t > 1) return 0;
    if constexpr (D == 1) {
      if constexpr (Order == 2) return -6 * t * pow<2>(u);
      if constexpr (Order == 4) return -7 * t * pow<4>(u) * (1 + 4 * t);
      if constexpr (Order == 6) return -3 * t * pow<6>(u) * (3 + t * (18 + 35 * t));
    } else {
      if constexpr (Order == 2) return -10 * t * pow<3>(u);
      if constexpr (Order == 4) return -Scalar(28) / 3 * t * pow<5>(u) * (1 + 5 * t);
      if constexpr (Order == 6) return -11 * t * pow<7>(u) * (1 + t * (7 + 16 * t));
    }
  }
  template <int D>
  Scalar d2f(Scalar q) const {  // d2/dq2 = (1/4) d2/dt2
    const Scalar t = q / 2, u = 1 - t;
    if (t > 1) return 0;
    if constexpr (D == 1) {
      if constexpr (Order == 2) return 3 * u * (3 * t - 1);
      if constexpr (Order == 4) return -Scalar(3.5) * pow<3>(u) * (1 + 3 * t - 24 * t * t);
      if constexpr (Order == 6) return -Scalar(1.5) * pow<5>(u) * (3 + t * (15 - t * (39 + 315 * t)));
    } else {
      if constexpr (Order == 2) return 5 * pow<2>(u) * (4 * t - 1);
      if constexpr (Order == 4) return -Scalar(14) / 3 * pow<4>(u) * (1 + 4 * t - 35 * t * t);
      if constexpr (Order == 6) return -Scalar(5.5) * pow<6>(u) * (1 + t * (6 - t * (15 + 160 * t)));
    }
  }
  double radial_integral(int dim) const { return this->piecewise_polynomial_integral(dim); }

 private:
  template <int N>
  static Scalar pow(Scalar x) {
    Scalar p = 1;
    for (int i = 0; i < N; ++i) p *= x;
    return p;
  }
};

/// The Gaussian exp(-q^2) truncated at q = 3 and renormalised for the truncation (it then keeps
/// a jump of e^-9 ~ 1.2e-4 of its central value at the edge). Closed-form normalisation:
/// int_0^3 e^(-q^2) q^(D-1) dq = gamma(D/2, 9) / 2.
template <class Scalar = double>
class Gaussian : public KernelBase<Gaussian<Scalar>, Scalar> {
 public:
  static constexpr const char* name = "gaussian";
  Gaussian() { this->normalise(); }
  static constexpr Scalar radius() { return 3; }
  static std::array<double, 2> knots() { return {0.0, 3.0}; }
  std::vector<double> panels() const { return detail::uniform_panels(3.0, 16); }
  std::vector<KernelParam> params() const { return {}; }

  template <int D>
  Scalar f(Scalar q) const {
    return q <= 3 ? std::exp(-q * q) : Scalar(0);
  }
  template <int D>
  Scalar df(Scalar q) const {
    return q <= 3 ? -2 * q * std::exp(-q * q) : Scalar(0);
  }
  template <int D>
  Scalar d2f(Scalar q) const {
    return q <= 3 ? (4 * q * q - 2) * std::exp(-q * q) : Scalar(0);
  }
  double radial_integral(int dim) const { return detail::lower_incomplete_gamma(0.5 * dim, 9.0) / 2.0; }
};

}  // namespace sphcore
