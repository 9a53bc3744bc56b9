// The kernels of Yuan, Fu & Yu (2013): Liu's cubic spline W1, the quartic spline W2 of
// element-free Galerkin methods, the exponential weight W3, and the truncated Lorentzian W_eps
// with its smoothed variant.
#pragma once

#include <cmath>
#include <vector>

#include "sphcore/kernels/base.hpp"

namespace sphcore {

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
  // The value is formed first and the support tested after: the parameters are then read
  // unconditionally and the pair loops over eight lanes vectorise (a read behind the test made
  // them scalar); beyond the support the value (NaN at q = inf for the derivatives) is discarded.
  template <int D>
  Scalar f(Scalar q) const {
    const Scalar t = q / Scalar(2 * eps_), value = Scalar(c0_) / (1 + t * t);
    return q > 2 ? Scalar(0) : value;
  }
  template <int D>
  Scalar df(Scalar q) const {
    const Scalar t = q / Scalar(2 * eps_), g = 1 + t * t, value = -Scalar(c1_) * (t / g) / g;
    return q > 2 ? Scalar(0) : value;
  }
  template <int D>
  Scalar d2f(Scalar q) const {
    const Scalar t = q / Scalar(2 * eps_), g = 1 + t * t, value = -Scalar(c2_) * ((1 - 3 * t * t) / g) / g / g;
    return q > 2 ? Scalar(0) : value;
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

}  // namespace sphcore
