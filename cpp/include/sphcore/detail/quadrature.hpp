// Gauss-Legendre quadrature and the lower incomplete gamma function: the numerical tools that
// derive kernel normalisations. Nodes are computed by Newton iteration, never typed in.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <stdexcept>

namespace sphcore::detail {

/// Nodes and weights of the N-point Gauss-Legendre rule on [-1, 1]; exact for polynomials of
/// degree <= 2N - 1.
template <std::size_t N>
struct GaussLegendre {
  std::array<double, N> nodes{};
  std::array<double, N> weights{};

  GaussLegendre() {
    constexpr double pi = 3.141592653589793238462643383279502884;
    for (std::size_t i = 0; i < (N + 1) / 2; ++i) {
      // Tricomi's initial guess, then Newton on P_N.
      double x = std::cos(pi * (static_cast<double>(i) + 0.75) / (static_cast<double>(N) + 0.5));
      double dp = 0.0;
      for (int iteration = 0; iteration < 100; ++iteration) {
        double p0 = 1.0;
        double p1 = x;
        for (std::size_t k = 2; k <= N; ++k) {
          const double kk = static_cast<double>(k);
          const double p2 = ((2.0 * kk - 1.0) * x * p1 - (kk - 1.0) * p0) / kk;
          p0 = p1;
          p1 = p2;
        }
        if constexpr (N == 1) p0 = 1.0;
        dp = static_cast<double>(N) * (x * p1 - p0) / (x * x - 1.0);
        const double step = p1 / dp;
        x -= step;
        if (std::abs(step) < 1e-17) break;
      }
      const double w = 2.0 / ((1.0 - x * x) * dp * dp);
      nodes[i] = -x;
      nodes[N - 1 - i] = x;
      weights[i] = w;
      weights[N - 1 - i] = w;
    }
  }

  static const GaussLegendre& instance() {
    static const GaussLegendre rule;  // thread-safe initialisation (C++11 magic statics)
    return rule;
  }
};

/// Integral of fun over [a, b] with the 24-point Gauss-Legendre rule.
template <class Fun>
double gauss_legendre(Fun&& fun, double a, double b) {
  const auto& rule = GaussLegendre<24>::instance();
  const double half = 0.5 * (b - a);
  const double mid = 0.5 * (a + b);
  double sum = 0.0;
  for (std::size_t i = 0; i < rule.nodes.size(); ++i) sum += rule.weights[i] * fun(mid + half * rule.nodes[i]);
  return half * sum;
}

/// Composite Gauss-Legendre over consecutive panels [breaks[i], breaks[i+1]].
template <class Fun, class Breaks>
double composite_gauss_legendre(Fun&& fun, const Breaks& breaks) {
  double sum = 0.0;
  for (std::size_t i = 0; i + 1 < breaks.size(); ++i) {
    if (breaks[i + 1] > breaks[i]) sum += gauss_legendre(fun, breaks[i], breaks[i + 1]);
  }
  return sum;
}

/// Lower incomplete gamma function gamma(a, x) = int_0^x t^(a-1) e^(-t) dt for a > 0, x >= 0,
/// by its everywhere-convergent series of positive terms (no cancellation):
/// gamma(a, x) = x^a e^(-x) sum_k x^k / (a (a+1) ... (a+k)).
inline double lower_incomplete_gamma(double a, double x) {
  if (x == 0.0) return 0.0;
  // Beyond x = 600 the upper tail Gamma(a, x) < e^-600 x^(a-1) is far below rounding, and the
  // series' partial sums would overflow.
  if (x > 600.0) return std::tgamma(a);
  double term = 1.0 / a;
  double sum = term;
  for (int k = 1; k < 100000; ++k) {
    term *= x / (a + k);
    sum += term;
    if (term < sum * 1e-17) return std::exp(a * std::log(x) - x) * sum;
  }
  throw std::runtime_error("lower_incomplete_gamma: series did not converge");
}

/// gamma(a, x) / x^a for a > 0, x >= 0 (1/a at x = 0), by the same series without the factor x^a:
/// e^(-x) sum_k x^k / (a (a+1) ... (a+k)). Finite wherever the quotient is, also where x^a and
/// gamma(a, x) on their own under- or overflow.
inline double lower_incomplete_gamma_over_power(double a, double x) {
  if (x > 600.0) return std::tgamma(a) * std::pow(x, -a);  // the upper tail is below rounding
  double term = 1.0 / a;
  double sum = term;
  for (int k = 1; k < 100000; ++k) {
    term *= x / (a + k);
    sum += term;
    if (term <= sum * 1e-17) return std::exp(-x) * sum;
  }
  throw std::runtime_error("lower_incomplete_gamma_over_power: series did not converge");
}

}  // namespace sphcore::detail
