// SPH weight functions (kernels).
//
// Convention, one for every kernel:  W(x, h) = sigma_D / h^D * f(q),  q = |x| / h,
// with compact support q <= radius(). sigma_D normalises W to unit integral over R^D; it is derived
// at construction (closed form where one exists, otherwise Gauss-Legendre quadrature), never typed
// in from a table.
//
// Every kernel is a stateless value type (its parameters are members), templated on the scalar
// type. The shape f and its q-derivatives df, d2f take the dimension as a template argument, since
// the Wendland functions differ in 1D; the others ignore it. One-sided conventions: at q = 0 the
// right-sided value, at an interior knot and at q = radius() the piece on the left; f = 0 beyond.
//
// Thread safety: kernel objects are immutable after construction; every const member may be called
// concurrently.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "sphcore/detail/quadrature.hpp"
#include "sphcore/types.hpp"

namespace sphcore {

inline constexpr double pi = 3.141592653589793238462643383279502884;

/// Surface of the unit sphere in D dimensions: 2, 2 pi, 4 pi.
constexpr double unit_sphere_surface(int dim) { return dim == 1 ? 2.0 : (dim == 2 ? 2.0 * pi : 4.0 * pi); }

/// A named kernel parameter and its value; kernels list theirs in params().
struct KernelParam {
  std::string name;
  double value;
};

namespace detail {

inline void require_dim(int dim) {
  if (dim < 1 || dim > 3) throw std::invalid_argument("dim must be 1, 2 or 3, got " + std::to_string(dim));
}

/// The shortest of %.15g, %.16g, %.17g that reads back as value (so 1e-160 prints as 1e-160).
inline std::string format_number(double value) {
  char buffer[32];
  for (int digits = 15; digits <= 17; ++digits) {
    std::snprintf(buffer, sizeof buffer, "%.*g", digits, value);
    if (std::strtod(buffer, nullptr) == value) break;
  }
  return buffer;
}

inline double require_positive(const char* what, double value) {
  if (!(std::isfinite(value) && value > 0.0)) {
    throw std::invalid_argument(std::string(what) + " must be finite and > 0, got " + format_number(value));
  }
  return value;
}

/// value if it is finite and in [low, high]; std::invalid_argument naming it otherwise.
inline double require_in_range(const char* what, double value, double low, double high) {
  require_positive(what, value);
  if (!(value >= low && value <= high)) {
    char bounds[64];
    std::snprintf(bounds, sizeof bounds, "[%g, %g]", low, high);
    throw std::invalid_argument(std::string(what) + " must be in " + bounds + ", got " + format_number(value));
  }
  return value;
}

template <int D, class Scalar>
constexpr Scalar inverse_power(Scalar h) {
  const Scalar inv = Scalar(1) / h;
  if constexpr (D == 1) return inv;
  if constexpr (D == 2) return inv * inv;
  if constexpr (D == 3) return inv * inv * inv;
  if constexpr (D == 4) return (inv * inv) * (inv * inv);
  if constexpr (D == 5) return (inv * inv) * (inv * inv) * inv;
}

/// value / h^N, as value times 1/h N times: |value| moves monotonically towards the result, so
/// it overflows (to +-inf) only if the result does, and a zero value stays exactly 0 for any h.
template <int N, class Scalar>
constexpr Scalar times_inverse_power(Scalar value, Scalar h) {
  if (value == 0) return value;
  const Scalar inv = Scalar(1) / h;
  for (int i = 0; i < N; ++i) value *= inv;
  return value;
}

}  // namespace detail

/// Shared machinery: dimensional W and its derivatives from the derived kernel's f, df, d2f, and
/// the normalisation from its radial integrals int_0^R f(q) q^(D-1) dq.
template <class Derived, class Scalar>
class KernelBase {
 public:
  using scalar_type = Scalar;

  /// Normalisation constant sigma_D, dim in 1..3.
  Scalar sigma(int dim) const {
    detail::require_dim(dim);
    return sigma_[dim - 1];
  }

  // Dimensional values, for any h > 0. Beyond the support they are exactly 0 (also where r / h
  // overflows to inf). Inside, sigma_D f^(k)(q) is multiplied by 1/h one factor at a time, so no
  // intermediate overflows ahead of the result: a value whose magnitude exceeds the largest double
  // comes out as +-inf, a zero stays 0 (never 0 * inf = NaN), and a value below the smallest
  // double underflows gradually towards 0.

  /// W(r, h) = sigma_D / h^D f(r / h).
  template <int D>
  Scalar W(Scalar r, Scalar h) const {
    const Scalar q = r / h;
    if (q > Derived::radius()) return 0;
    return detail::times_inverse_power<D>(sigma_[D - 1] * self().template f<D>(q), h);
  }
  /// dW/dr = sigma_D / h^(D+1) f'(q).
  template <int D>
  Scalar dWdr(Scalar r, Scalar h) const {
    const Scalar q = r / h;
    if (q > Derived::radius()) return 0;
    return detail::times_inverse_power<D + 1>(sigma_[D - 1] * self().template df<D>(q), h);
  }
  /// d2W/dr2 = sigma_D / h^(D+2) f''(q).
  template <int D>
  Scalar d2Wdr2(Scalar r, Scalar h) const {
    const Scalar q = r / h;
    if (q > Derived::radius()) return 0;
    return detail::times_inverse_power<D + 2>(sigma_[D - 1] * self().template d2f<D>(q), h);
  }
  /// dW/dh = -sigma_D / h^(D+1) (D f(q) + q f'(q)).
  template <int D>
  Scalar dWdh(Scalar r, Scalar h) const {
    const Scalar q = r / h;
    if (q > Derived::radius()) return 0;
    const Scalar shape = Scalar(D) * self().template f<D>(q) + q * self().template df<D>(q);
    return detail::times_inverse_power<D + 1>(-sigma_[D - 1] * shape, h);
  }
  /// Laplacian of W in D dimensions: sigma_D / h^(D+2) (f'' + (D-1) f'/q). At q = 0 the limit
  /// D f''(0) when f'(0) = 0; a kernel with a cusp at 0 (f'(0) != 0) gives +-infinity for D > 1.
  template <int D>
  Scalar laplacianW(Scalar r, Scalar h) const {
    const Scalar q = r / h;
    if (q > Derived::radius()) return 0;
    const Scalar d1 = self().template df<D>(q);
    const Scalar d2 = self().template d2f<D>(q);
    Scalar radial;
    if (q > 0) {
      radial = d2 + Scalar(D - 1) * d1 / q;
    } else if (D == 1 || d1 == 0) {
      radial = Scalar(D) * d2;
    } else {
      radial = std::copysign(std::numeric_limits<Scalar>::infinity(), d1);
    }
    return detail::times_inverse_power<D + 2>(sigma_[D - 1] * radial, h);
  }
  /// Gradient of W with respect to dx = x_a - x_b: dW/dr dx / |dx|, zero at dx = 0. |dx| is
  /// taken without squaring under- or overflow, and a zero component of dx gives a zero
  /// component even where dW/dr overflows.
  template <int D>
  Vector<Scalar, D> gradW(const Vector<Scalar, D>& dx, Scalar h) const {
    const Scalar r = dx.stableNorm();
    if (r == 0) return Vector<Scalar, D>::Zero();
    const Scalar slope = dWdr<D>(r, h);
    Vector<Scalar, D> out;
    for (int i = 0; i < D; ++i) out[i] = dx[i] == 0 ? Scalar(0) : slope * (dx[i] / r);
    return out;
  }

  // Runtime-dimension forms, for callers that choose D at run time.
  Scalar f(Scalar q, int dim) const { return dispatch(dim, [&](auto d) { return self().template f<decltype(d)::value>(q); }); }
  Scalar df(Scalar q, int dim) const { return dispatch(dim, [&](auto d) { return self().template df<decltype(d)::value>(q); }); }
  Scalar d2f(Scalar q, int dim) const { return dispatch(dim, [&](auto d) { return self().template d2f<decltype(d)::value>(q); }); }

  /// Invokes fun(std::integral_constant<int, D>) for dim in 1..3.
  template <class Fun>
  static decltype(auto) dispatch(int dim, Fun&& fun) {
    switch (dim) {
      case 1: return fun(std::integral_constant<int, 1>{});
      case 2: return fun(std::integral_constant<int, 2>{});
      case 3: return fun(std::integral_constant<int, 3>{});
      default: detail::require_dim(dim);
    }
    return fun(std::integral_constant<int, 3>{});  // unreachable: require_dim threw
  }

 protected:
  /// Called by each derived constructor once its parameters are set.
  void normalise() {
    for (int dim = 1; dim <= 3; ++dim) {
      const double integral = self().radial_integral(dim);
      sigma_[dim - 1] = static_cast<Scalar>(1.0 / (unit_sphere_surface(dim) * integral));
    }
  }

  /// int_0^R f(q) q^(D-1) dq by Gauss-Legendre on the quadrature panels (exact for polynomial
  /// pieces of degree <= 46). Kernels with a closed form override radial_integral.
  double piecewise_polynomial_integral(int dim) const { return radial_moment(dim - 1, dim); }

 public:
  /// int_0^R f(q) q^power dq (f in its dim-dimensional form), by 24-point Gauss-Legendre on each
  /// of panels(). Moments of W follow: int |x|^p W d^Dx = S_D sigma_D h^p radial_moment(p+D-1, D).
  double radial_moment(double power, int dim) const {
    return dispatch(dim, [&](auto d) {
      constexpr int D = decltype(d)::value;
      return detail::composite_gauss_legendre(
          [&](double q) { return double(self().template f<D>(Scalar(q))) * std::pow(q, power); }, self().panels());
    });
  }

  /// The radial moment of W in units of h: int |x|^order W(x, h = 1) d^Dx
  /// = S_D sigma_D int_0^R f q^(order+D-1) dq, order > -dim. sigma_D and q^(D-1) are inside the
  /// integrand, so the high moments of a narrow kernel (~ width^order) do not underflow through a
  /// radial_moment (~ width^(order+D)) far smaller than the result.
  double moment(double order, int dim) const {
    return dispatch(dim, [&](auto d) {
      constexpr int D = decltype(d)::value;
      const double s = double(sigma_[D - 1]);
      const auto integrand = [&](double q) {
        return s * double(self().template f<D>(Scalar(q))) * std::pow(q, D - 1) * std::pow(q, order);
      };
      return unit_sphere_surface(D) * detail::composite_gauss_legendre(integrand, self().panels());
    });
  }

  /// Quadrature panels in q: the knots (Gauss-Legendre is exact on polynomial pieces); kernels
  /// that are not piecewise polynomial refine them.
  std::vector<double> panels() const {
    const auto knots = self().knots();
    return std::vector<double>(knots.begin(), knots.end());
  }

 private:
  const Derived& self() const { return static_cast<const Derived&>(*this); }
  std::array<Scalar, 3> sigma_{};
};

/// W1 of Yuan, Fu & Yu: Liu's cubic spline in d = q/2 (d_W = 2h), R = 2.
/// f = 2/3 - 4d^2 + 4d^3 (d <= 1/2), 4/3 (1-d)^3 (d <= 1). The same shape as M4, times 2/3.
/// G. R. Liu, Mesh Free Methods (2003), eq. (3.24) family.
template <class Scalar = double>
class CubicSplineLiu : public KernelBase<CubicSplineLiu<Scalar>, Scalar> {
 public:
  static constexpr const char* name = "cubic_spline_liu";
  CubicSplineLiu() { this->normalise(); }
  static constexpr Scalar radius() { return 2; }
  static std::array<double, 3> knots() { return {0.0, 1.0, 2.0}; }
  std::vector<KernelParam> params() const { return {}; }

  template <int D>
  Scalar f(Scalar q) const {
    const Scalar d = q / 2;
    if (d <= Scalar(0.5)) return Scalar(2) / 3 - 4 * d * d + 4 * d * d * d;
    if (d <= 1) return Scalar(4) / 3 * (1 - d) * (1 - d) * (1 - d);
    return 0;
  }
  template <int D>
  Scalar df(Scalar q) const {
    const Scalar d = q / 2;
    if (d <= Scalar(0.5)) return -4 * d + 6 * d * d;
    if (d <= 1) return -2 * (1 - d) * (1 - d);
    return 0;
  }
  template <int D>
  Scalar d2f(Scalar q) const {
    const Scalar d = q / 2;
    if (d <= Scalar(0.5)) return -2 + 6 * d;
    if (d <= 1) return 2 * (1 - d);
    return 0;
  }
  double radial_integral(int dim) const { return this->piecewise_polynomial_integral(dim); }
};

/// W2 of Yuan, Fu & Yu: the quartic spline of the EFG literature, f = 1 - 6d^2 + 8d^3 - 3d^4
/// = (1-d)^3 (1+3d), d = q/2, R = 2. Not the M5 B-spline. (Equal to 1D Wendland C2 in shape.)
template <class Scalar = double>
class QuarticSplineEFG : public KernelBase<QuarticSplineEFG<Scalar>, Scalar> {
 public:
  static constexpr const char* name = "quartic_spline_efg";
  QuarticSplineEFG() { this->normalise(); }
  static constexpr Scalar radius() { return 2; }
  static std::array<double, 2> knots() { return {0.0, 2.0}; }
  std::vector<KernelParam> params() const { return {}; }

  template <int D>
  Scalar f(Scalar q) const {
    const Scalar d = q / 2, u = 1 - d;
    return d <= 1 ? u * u * u * (1 + 3 * d) : Scalar(0);
  }
  template <int D>
  Scalar df(Scalar q) const {
    const Scalar d = q / 2, u = 1 - d;
    return d <= 1 ? -6 * d * u * u : Scalar(0);
  }
  template <int D>
  Scalar d2f(Scalar q) const {
    const Scalar d = q / 2, u = 1 - d;
    return d <= 1 ? 3 * u * (3 * d - 1) : Scalar(0);
  }
  double radial_integral(int dim) const { return this->piecewise_polynomial_integral(dim); }
};

namespace detail {
/// The interval [0, radius] cut into `count` equal panels.
inline std::vector<double> uniform_panels(double radius, int count) {
  std::vector<double> breaks;
  for (int i = 0; i <= count; ++i) breaks.push_back(radius * i / count);
  return breaks;
}

/// Panels in q = 2d for a feature of width `width` in d at the origin: breaks at 2 width 2^k / 16
/// below d = `upto`, so each panel is no wider than its distance from the origin plus width / 16
/// (Gauss-Legendre then converges geometrically on a Lorentzian or an exponential of that width),
/// and a last panel up to d = 1. At most ~1100 breaks for any width > 0 (the doubling starts no
/// lower than the smallest normal double).
inline std::vector<double> graded_panels(double width, double upto) {
  std::vector<double> breaks{0.0};
  for (double b = std::max(width / 16.0, std::numeric_limits<double>::min()); b < upto; b *= 2.0) {
    breaks.push_back(2.0 * b);
  }
  breaks.push_back(2.0);
  return breaks;
}

/// Panels in q = 2d for a Lorentzian core of width eps in d: geometric on the scale eps around
/// the origin, and towards the edge, where a taper flattens.
inline std::vector<double> lorentzian_panels(double eps) {
  std::vector<double> breaks = graded_panels(eps, 0.5);
  for (int k = 1; k <= 12; ++k) breaks.push_back(2.0 * (1.0 - std::ldexp(1.0, -k)));
  std::sort(breaks.begin(), breaks.end());
  breaks.erase(std::unique(breaks.begin(), breaks.end()), breaks.end());
  return breaks;
}
}  // namespace detail

/// The accepted range of the width parameters eps (Lorentzians) and alpha (exponential), in units
/// of d_W = 2h, chosen from a sweep over every decade: inside it sigma_D, the normalisation, the
/// moments and, at h = 1, W and its derivatives are finite (and normalised) in 1, 2 and 3
/// dimensions. The nearest failures lie ten decades below the lower end: d2W/dr2 of the
/// exponential in 3D exceeds the largest double below alpha ~ 6e-63 (it grows as
/// 1 / (256 pi alpha^5)), and an intermediate of lorentzian_smooth's d2f overflows below
/// eps ~ 1e-61. Nothing fails up to 1e153; the upper end mirrors the lower one, far beyond where
/// the kernels equal their eps, alpha -> infinity limits to rounding.
inline constexpr double width_parameter_min = 1e-50;
inline constexpr double width_parameter_max = 1e50;

/// W3 of Yuan, Fu & Yu: f = exp(-d/alpha) as printed (a cusp at 0), or with squared = true Liu's
/// book form exp(-(d/alpha)^2); d = q/2, R = 2. Normalised in closed form through the lower
/// incomplete gamma function. alpha in [alpha_min, alpha_max].
template <class Scalar = double>
class Exponential : public KernelBase<Exponential<Scalar>, Scalar> {
 public:
  static constexpr const char* name = "exponential";
  static constexpr double alpha_min = width_parameter_min;
  static constexpr double alpha_max = width_parameter_max;
  explicit Exponential(double alpha = 0.3, bool squared = false)
      : alpha_(detail::require_in_range("alpha", alpha, alpha_min, alpha_max)),
        squared_(squared),
        scale_(Scalar(2 * alpha)) {
    this->normalise();
  }
  static constexpr Scalar radius() { return 2; }
  static std::array<double, 2> knots() { return {0.0, 2.0}; }
  double alpha() const { return alpha_; }
  bool squared() const { return squared_; }
  std::vector<double> panels() const { return detail::graded_panels(alpha_, 1.0); }
  std::vector<KernelParam> params() const { return {{"alpha", alpha_}, {"squared", squared_ ? 1.0 : 0.0}}; }

  template <int D>
  Scalar f(Scalar q) const {
    if (q > 2) return 0;
    const Scalar s = q / scale_;
    return squared_ ? std::exp(-s * s) : std::exp(-s);
  }
  template <int D>
  Scalar df(Scalar q) const {
    if (q > 2) return 0;
    const Scalar s = q / scale_;
    return squared_ ? -2 * s / scale_ * std::exp(-s * s) : -std::exp(-s) / scale_;
  }
  template <int D>
  Scalar d2f(Scalar q) const {
    if (q > 2) return 0;
    const Scalar s = q / scale_;
    return squared_ ? (4 * s * s - 2) / (scale_ * scale_) * std::exp(-s * s) : std::exp(-s) / (scale_ * scale_);
  }
  /// int_0^2 f q^(D-1) dq = s^D gamma(D, 2/s), or s^D gamma(D/2, (2/s)^2) / 2 when squared
  /// (s = 2 alpha). With x = 2/s = 1/alpha these are 2^D gamma(D, x) / x^D and
  /// 2^D gamma(D/2, x^2) / x^D / 2, taken as one factor: s^D and gamma(a, x) on their own
  /// under- and overflow at extreme alpha (and at large alpha their product lost digits).
  double radial_integral(int dim) const {
    const double x = 1.0 / alpha_, scale = std::pow(2.0, dim);
    if (squared_) return scale * detail::lower_incomplete_gamma_over_power(0.5 * dim, x * x) / 2.0;
    return scale * detail::lower_incomplete_gamma_over_power(dim, x);
  }

 private:
  double alpha_;
  bool squared_;
  Scalar scale_;  // 2 alpha: the decay length in units of h
};


namespace detail {
/// eps ln(1 + 1/eps^2), with neither 1/eps^2 overflowing for small eps (there it is
/// eps (ln(1 + eps^2) - 2 ln eps), a sum of two positive terms) nor underflowing for large eps
/// (there it is (1/eps) ln(1 + u) / u, u = 1/eps^2, and ln(1 + u) / u = 1 - u/2 + u^2/3 for tiny u).
inline double lorentzian_moment_2d(double eps) {
  if (eps < 1.0) return eps * (std::log1p(eps * eps) - 2.0 * std::log(eps));
  const double t = 1.0 / eps, u = t * t;
  return t * (u < 1e-8 ? 1.0 - u * (0.5 - u / 3.0) : std::log1p(u) / u);
}

/// eps (1 - eps atan(1/eps)). The difference cancels for large eps (all digits by eps ~ 1e8), so
/// from eps = 2 on it is summed as its series in u = 1/eps^2 <= 1/4:
/// (1/eps) sum_k (-u)^k / (2k + 3), 28 terms (u^28 / 59 < 1e-18), by Horner from the smallest.
inline double lorentzian_moment_3d(double eps) {
  if (eps < 2.0) return eps * (1.0 - eps * std::atan(1.0 / eps));
  const double u = 1.0 / (eps * eps);
  double sum = 0.0;
  for (int k = 27; k >= 0; --k) sum = 1.0 / (2 * k + 3) - u * sum;
  return sum / eps;
}
}  // namespace detail

/// W_eps of Yuan, Fu & Yu: the derivative of the smeared Heaviside H_eps(d) = atan(d/eps)/pi + 1/2,
/// f = eps / (pi (eps^2 + d^2)), d = q/2, truncated at d = 1 (R = 2). It does not vanish at the
/// edge: f(R)/f(0) = eps^2 / (1 + eps^2), so W is discontinuous there. Normalised in closed form:
/// int_0^1 f d^(D-1) dd = atan(1/eps)/pi, eps ln(1 + 1/eps^2)/(2 pi), (eps/pi)(1 - eps atan(1/eps)),
/// the last two in forms that neither overflow nor cancel (detail::lorentzian_moment_2d, _3d).
/// The shape is evaluated in t = d / eps, f = 1 / (pi eps (1 + t^2)), so that no power of eps
/// beyond the one each quantity scales with is formed. eps in [eps_min, eps_max].
template <class Scalar = double>
class Lorentzian : public KernelBase<Lorentzian<Scalar>, Scalar> {
 public:
  static constexpr const char* name = "lorentzian";
  static constexpr double eps_min = width_parameter_min;
  static constexpr double eps_max = width_parameter_max;
  explicit Lorentzian(double eps = 0.1)
      : eps_(detail::require_in_range("eps", eps, eps_min, eps_max)),
        c0_(1.0 / (pi * eps_)),
        c1_(c0_ / eps_),
        c2_(c1_ / (2.0 * eps_)) {
    this->normalise();
  }
  static constexpr Scalar radius() { return 2; }
  static std::array<double, 2> knots() { return {0.0, 2.0}; }
  double eps() const { return eps_; }
  std::vector<KernelParam> params() const { return {{"eps", eps_}}; }
  std::vector<double> panels() const { return detail::lorentzian_panels(eps_); }

  // With t = d / eps and g = 1 + t^2: f = c0 / g, df/dq = -c1 t / g^2, d2f/dq2 = -c2 (1 - 3t^2) / g^3,
  // c0 = 1 / (pi eps), c1 = c0 / eps, c2 = c1 / (2 eps); each division by g keeps the size in range.
  template <int D>
  Scalar f(Scalar q) const {
    if (q > 2) return 0;
    const Scalar t = q / Scalar(2 * eps_);
    return Scalar(c0_) / (1 + t * t);
  }
  template <int D>
  Scalar df(Scalar q) const {
    if (q > 2) return 0;
    const Scalar t = q / Scalar(2 * eps_), g = 1 + t * t;
    return -Scalar(c1_) * (t / g) / g;
  }
  template <int D>
  Scalar d2f(Scalar q) const {
    if (q > 2) return 0;
    const Scalar t = q / Scalar(2 * eps_), g = 1 + t * t;
    return -Scalar(c2_) * ((1 - 3 * t * t) / g) / g / g;
  }
  double radial_integral(int dim) const {
    const double scale = std::pow(2.0, dim);  // dq q^(D-1) = 2^D dd d^(D-1)
    if (dim == 1) return scale * std::atan(1.0 / eps_) / pi;
    if (dim == 2) return scale * detail::lorentzian_moment_2d(eps_) / (2.0 * pi);
    return scale * detail::lorentzian_moment_3d(eps_) / pi;
  }

 private:
  double eps_;
  double c0_, c1_, c2_;  // 1 / (pi eps), 1 / (pi eps^2), 1 / (2 pi eps^3)
};

/// W_eps made C-infinity on all of R^D: f = eps / (pi (eps^2 + d^2)) * exp(-d^2 / (1 - d^2)) for
/// d = q/2 < 1, 0 beyond. The factor is the standard bump exp(1 - 1/(1 - d^2)): a function of d^2
/// (so the kernel stays smooth through the origin), equal to 1 - d^2 + O(d^4) near the core, and
/// vanishing with every derivative at d = 1 (so W is smooth through the support edge, which the
/// truncated Lorentzian is not). Normalised by graded Gauss-Legendre quadrature. eps in
/// [eps_min, eps_max].
template <class Scalar = double>
class LorentzianSmooth : public KernelBase<LorentzianSmooth<Scalar>, Scalar> {
 public:
  static constexpr const char* name = "lorentzian_smooth";
  static constexpr double eps_min = width_parameter_min;
  static constexpr double eps_max = width_parameter_max;
  explicit LorentzianSmooth(double eps = 0.1) : eps_(detail::require_in_range("eps", eps, eps_min, eps_max)) {
    this->normalise();
  }
  static constexpr Scalar radius() { return 2; }
  static std::array<double, 2> knots() { return {0.0, 2.0}; }
  double eps() const { return eps_; }
  std::vector<KernelParam> params() const { return {{"eps", eps_}}; }

  template <int D>
  Scalar f(Scalar q) const {
    Scalar L, T, dL, dT, d2L, d2T;
    if (!factors(q, L, T, dL, dT, d2L, d2T)) return 0;
    return L * T;
  }
  template <int D>
  Scalar df(Scalar q) const {  // d/dq = (q/2) d/du with u = d^2 = q^2/4
    Scalar L, T, dL, dT, d2L, d2T;
    if (!factors(q, L, T, dL, dT, d2L, d2T)) return 0;
    return (dL * T + L * dT) * (q / 2);
  }
  template <int D>
  Scalar d2f(Scalar q) const {  // d2/dq2 = (q/2)^2 d2/du2 + (1/2) d/du
    Scalar L, T, dL, dT, d2L, d2T;
    if (!factors(q, L, T, dL, dT, d2L, d2T)) return 0;
    const Scalar dF = dL * T + L * dT;
    const Scalar d2F = d2L * T + 2 * dL * dT + L * d2T;
    return d2F * (q * q / 4) + dF / 2;
  }
  std::vector<double> panels() const { return detail::lorentzian_panels(eps_); }
  double radial_integral(int dim) const { return this->radial_moment(dim - 1, dim); }

 private:
  // The two factors as functions of u = d^2 and their u-derivatives; false outside the support.
  bool factors(Scalar q, Scalar& L, Scalar& T, Scalar& dL, Scalar& dT, Scalar& d2L, Scalar& d2T) const {
    const Scalar u = q * q / 4;
    if (!(u < 1)) return false;
    const Scalar w = 1 - u;
    T = std::exp(-u / w);
    if (T == 0) return false;  // the bump has underflowed; so has every derivative
    const Scalar e = Scalar(eps_), g = e * e + u;
    L = e / (Scalar(pi) * g);
    dL = -L / g;
    d2L = 2 * L / (g * g);
    const Scalar iw2 = 1 / (w * w);
    dT = -T * iw2;
    d2T = T * (iw2 * iw2 - 2 * iw2 / w);
    return true;
  }
  double eps_;
};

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
