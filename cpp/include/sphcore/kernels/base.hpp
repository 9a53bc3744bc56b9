// The kernel convention and its base class (kernels.hpp gathers the kernels): W(x, h) =
// sigma_D / h^D f(q) with q = |x| / h, the parameter checks, and KernelBase, which derives sigma_D
// in 1, 2 and 3 D and gives every kernel W, its derivatives and moments from the shape f.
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

/// The interval [0, radius] cut into `count` equal panels.
inline std::vector<double> uniform_panels(double radius, int count) {
  std::vector<double> breaks;
  for (int i = 0; i <= count; ++i) breaks.push_back(radius * i / count);
  return breaks;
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

  /// The column integral of W along a line that passes the kernel's centre at distance s, in D
  /// (2 or 3) dimensions: int W(sqrt(s^2 + t^2), h) dt = sigma_D / h^(D-1) g(s / h), with the
  /// column shape g of column_shape(); 0 for s > radius * h. With D = 3 it is what a particle
  /// adds to a projected image per unit of its V A; over the plane it integrates to 1.
  template <int D>
  Scalar column(Scalar s, Scalar h) const {
    static_assert(D >= 1 && D <= 3, "column integrals are defined in 1 to 3 dimensions");
    if constexpr (D == 1) {
      throw std::invalid_argument("column integrals need dim 2 or 3, got 1");
    } else {
      const Scalar u = s / h;
      if (!(u <= Derived::radius())) return 0;
      return detail::times_inverse_power<D - 1>(Scalar(double(sigma_[D - 1]) * column_shape(double(u), D)), h);
    }
  }

  /// The column shape g(u) = int f(sqrt(u^2 + t^2)) dt over the line, u >= 0, in the dim (2 or 3)
  /// dimensional form of f: twice the integral over t in [0, sqrt(R^2 - u^2)], by 24-point
  /// Gauss-Legendre on panels in t whose breaks are where the line crosses a quadrature panel
  /// of q (each piece of a piecewise polynomial kernel whole, and its edge jump, as W_eps has,
  /// at the end). q = sqrt(u^2 + t^2) has branch points at t = +-iu, so for u small beside the
  /// first piece the panels are graded geometrically towards t = 0 (u, 2u, 4u, ... ); at u = 0
  /// q = t and the pieces are polynomial again. Relative accuracy ~1e-14.
  double column_shape(double u, int dim) const {
    if (dim != 2 && dim != 3)
      throw std::invalid_argument("column integrals need dim 2 or 3, got " + std::to_string(dim));
    if (!(u >= 0)) throw std::invalid_argument("column_shape needs u >= 0, got " + detail::format_number(u));
    return dispatch(dim, [&](auto d) {
      constexpr int D = decltype(d)::value;
      if (!(u < double(Derived::radius()))) return 0.0;
      const double u2 = u * u;
      return 2.0 * detail::composite_gauss_legendre(
                       [&](double t) { return double(self().template f<D>(Scalar(std::sqrt(u2 + t * t)))); },
                       column_breaks(u));
    });
  }

  /// The panels in t of the quadrature along a line at distance u < radius from the centre, t in
  /// [0, sqrt(R^2 - u^2)]: breaks where the line crosses a quadrature panel of q, and below the
  /// first one, geometric grading towards t = 0 (column_shape explains why).
  std::vector<double> column_breaks(double u) const {
    const double R = double(Derived::radius());
    // t where the line at distance u reaches q (q >= u), without cancellation near q = u.
    auto t_at = [&](double q) { return std::sqrt((q - u) * (q + u)); };
    const std::vector<double> qs = self().panels();
    std::vector<double> breaks{0.0};
    double first = t_at(R);
    for (const double q : qs)
      if (q > u && q < R) {
        first = t_at(q);
        break;
      }
    // Grading: the panels [0, a], [a, 2a], ... up to the first break, a at least u (the branch
    // points' distance from the line) and no less than 1e-9 of the first break, below which the
    // kink of q near t = 0 weighs less than rounding.
    if (u > 0)
      for (double a = std::max(u, 1e-9 * first); a < 0.5 * first; a *= 2) breaks.push_back(a);
    for (const double q : qs)
      if (q > u && q < R) breaks.push_back(t_at(q));
    breaks.push_back(t_at(R));
    return breaks;
  }

  // Runtime-dimension forms, for callers that choose D at run time.
  Scalar f(Scalar q, int dim) const {
    return dispatch(dim, [&](auto d) { return self().template f<decltype(d)::value>(q); });
  }
  Scalar df(Scalar q, int dim) const {
    return dispatch(dim, [&](auto d) { return self().template df<decltype(d)::value>(q); });
  }
  Scalar d2f(Scalar q, int dim) const {
    return dispatch(dim, [&](auto d) { return self().template d2f<decltype(d)::value>(q); });
  }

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

}  // namespace sphcore
