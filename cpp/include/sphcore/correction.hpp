// Corrections of SPH summation interpolants at a point y, from the kernel moments gathered there.
//
// Notation (sums over the particles j near y, V_j the particle volumes, W_j = W(y - x_j, h),
// grad W_j its gradient with respect to y, d_j = x_j - y):
//   s0 = sum V_j W_j                 s1 = sum V_j grad W_j            (D)
//   m1 = sum V_j W_j d_j    (D)      m2 = sum V_j W_j d_j d_j^T       (D by D)
//   g2 = sum V_j grad W_j d_j^T      (D by D, row k = derivative k)
//   a0 = sum V_j A_j W_j             ag = sum V_j A_j grad W_j        (D)
//   a1 = sum V_j A_j W_j d_j         (D)
// for one field A. Every function here is pure and thread-safe.
//
// * Shepard: value a0 / s0; gradient of the Shepard interpolant (s0 ag - a0 s1) / s0^2.
// * Bonet & Lok (1999), mixed correction: the gradient of the Shepard-normalised kernel, corrected
//   by the matrix G = sum V_j grad W~_j d_j^T = (s0 g2 - s1 m1^T) / s0^2. Because the Shepard
//   kernel sums to one, sum V_j grad W~_j = 0 exactly, so the result G^-1 (s0 ag - a0 s1) / s0^2 is
//   the exact gradient of every linear field, at any point.
// * Linear reproducing kernel (first-order MLS/RK with the implicit gradient): solves
//   M [A(y); grad A(y)] = [a0; a1] with the moment matrix M = [[s0, m1^T], [m1, m2]], i.e. the
//   kernel-weighted least-squares fit of A_j = A(y) + grad A . d_j. Reproduces every linear field
//   exactly, value and gradient.
//
// Defined results: where s0 == 0 (no particle contributes) everything is NaN. Where the correction
// matrix has a 2-norm condition number above `max_condition` (or is singular), the Shepard value
// and Shepard gradient are returned instead; the condition number is reported so that callers can
// see where that happened. The linear moment matrix is conditioned after scaling d_j by the
// kernel-weighted RMS distance sqrt(trace(m2) / s0), which makes the number independent of units.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>

namespace sphcore {

/// Singular values of a small square matrix by one-sided Jacobi rotations (Hestenes), which
/// keeps their relative accuracy; descending.
template <int N>
Eigen::Matrix<double, N, 1> singular_values(Eigen::Matrix<double, N, N> A) {
  for (int sweep = 0; sweep < 60; ++sweep) {
    bool rotated = false;
    for (int p = 0; p < N; ++p)
      for (int q = p + 1; q < N; ++q) {
        const double alpha = A.col(p).squaredNorm(), beta = A.col(q).squaredNorm();
        const double gamma = A.col(p).dot(A.col(q));
        if (!(std::abs(gamma) > 1e-15 * std::sqrt(alpha * beta))) continue;
        rotated = true;
        const double zeta = (beta - alpha) / (2 * gamma);
        const double t = (zeta >= 0 ? 1.0 : -1.0) / (std::abs(zeta) + std::sqrt(1 + zeta * zeta));
        const double c = 1 / std::sqrt(1 + t * t), s = c * t;
        for (int k = 0; k < N; ++k) {
          const double apk = A(k, p), aqk = A(k, q);
          A(k, p) = c * apk - s * aqk;
          A(k, q) = s * apk + c * aqk;
        }
      }
    if (!rotated) break;
  }
  Eigen::Matrix<double, N, 1> sigma;
  for (int k = 0; k < N; ++k) sigma(k) = A.col(k).norm();
  std::sort(sigma.data(), sigma.data() + N, [](double a, double b) { return a > b; });
  return sigma;
}

/// Condition number of the Bonet-Lok matrix G (D by D); infinity if singular.
template <int D>
double bonet_lok_condition(const Eigen::Matrix<double, D, D>& G) {
  if (!G.allFinite()) return std::numeric_limits<double>::infinity();
  const Eigen::Matrix<double, D, 1> s = singular_values<D>(G);
  const double smallest = s(D - 1), largest = s(0);
  if (!(smallest > 0)) return std::numeric_limits<double>::infinity();
  return largest / smallest;
}

/// The linear moment matrix, scaled to unit length; `scale` receives the length used.
template <int D>
Eigen::Matrix<double, D + 1, D + 1> scaled_moment_matrix(double s0, const Eigen::Matrix<double, D, 1>& m1,
                                                         const Eigen::Matrix<double, D, D>& m2, double& scale) {
  const double trace = m2.trace();
  scale = (s0 > 0 && trace > 0) ? std::sqrt(trace / s0) : 1.0;
  Eigen::Matrix<double, D + 1, D + 1> M;
  M(0, 0) = s0;
  M.template block<D, 1>(1, 0) = m1 / scale;
  M.template block<1, D>(0, 1) = m1.transpose() / scale;
  M.template block<D, D>(1, 1) = m2 / (scale * scale);
  return M;
}

/// Eigenvalues of a small symmetric matrix by cyclic Jacobi rotations (accurate to a few ulps of
/// the largest eigenvalue; much lighter to compile than Eigen's general solver), ascending.
template <int N>
Eigen::Matrix<double, N, 1> symmetric_eigenvalues(Eigen::Matrix<double, N, N> A) {
  for (int sweep = 0; sweep < 60; ++sweep) {
    double off = 0, diag = 0;
    for (int p = 0; p < N; ++p) {
      diag += A(p, p) * A(p, p);
      for (int q = p + 1; q < N; ++q) off += A(p, q) * A(p, q);
    }
    if (!(off > 1e-36 * diag)) break;
    for (int p = 0; p < N; ++p)
      for (int q = p + 1; q < N; ++q) {
        if (A(p, q) == 0) continue;
        const double theta = (A(q, q) - A(p, p)) / (2 * A(p, q));
        const double t = (theta >= 0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1));
        const double c = 1 / std::sqrt(t * t + 1), s = t * c;
        for (int k = 0; k < N; ++k) {  // A <- A J
          const double akp = A(k, p), akq = A(k, q);
          A(k, p) = c * akp - s * akq;
          A(k, q) = s * akp + c * akq;
        }
        for (int k = 0; k < N; ++k) {  // A <- J^T A
          const double apk = A(p, k), aqk = A(q, k);
          A(p, k) = c * apk - s * aqk;
          A(q, k) = s * apk + c * aqk;
        }
      }
  }
  Eigen::Matrix<double, N, 1> lambda = A.diagonal();
  std::sort(lambda.data(), lambda.data() + N);
  return lambda;
}

/// Condition number of a symmetric positive semi-definite matrix; infinity if singular.
template <int N>
double symmetric_condition(const Eigen::Matrix<double, N, N>& M) {
  if (!M.allFinite()) return std::numeric_limits<double>::infinity();
  const Eigen::Matrix<double, N, 1> lambda = symmetric_eigenvalues<N>(M);
  const double smallest = lambda(0), largest = std::abs(lambda(N - 1));
  if (!(smallest > 0)) return std::numeric_limits<double>::infinity();
  return largest / smallest;
}

}  // namespace sphcore
