// Corrections of SPH summation interpolants at a point y, from the kernel moments gathered there.
//
// Notation (sums over the particles j inside the support at y, V_j the particle volumes,
// W_j = W(y - x_j, h), g_j = grad_y W_j, d_j = x_j - y):
//   s0 = sum V_j W_j        s1 = sum V_j g_j   (D)      a0 = sum V_j A_j W_j   ag = sum V_j A_j g_j
// for one field A. Every function here is pure and thread-safe; every quantity is divided by s0
// before it is used, so that no result depends on the scale of the volumes.
//
// * Shepard: value a0 / s0; gradient of the Shepard interpolant (ag - (a0 / s0) s1) / s0.
// * The corrections are formed from centred moments, in a second pass over the pairs (the
//   records below): c = sum V_j W_j d_j / s0 is the neighbours' kernel-weighted centroid (relative
//   to y) and e_j = d_j - c. The separations are first taken from the heaviest neighbour (the
//   anchor), so neighbours at one point give e_j = 0 exactly, and the centred separations of the
//   pairs that weigh most do not cancel.
// * Bonet & Lok (1999), mixed correction: the gradient of the Shepard-normalised kernel
//   W~_j = W_j / s0, corrected by G = sum V_j grad W~_j e_j^T (= sum V_j grad W~_j d_j^T, since
//   sum V_j grad W~_j = 0): the result G^-1 (ag - (a0 / s0) s1) / s0 is the exact gradient of every
//   linear field, at any point.
// * Linear reproducing kernel (first-order MLS/RK with the implicit gradient): the
//   kernel-weighted least-squares fit A_j = A(y) + grad A . d_j, solved in centred form:
//   grad A = C^-1 sum V_j A_j W_j e_j / s0 with the covariance C = sum V_j W_j e_j e_j^T / s0, and
//   A(y) = a0 / s0 - grad A . c. Reproduces every linear field exactly, value and gradient.
//
// Defined results: where s0 == 0 (no particle contributes) everything is NaN. A correction matrix
// is singular, reported with condition infinity, when fewer than D + 1 particles are inside the
// support, or when it is numerically rank-deficient: Bonet-Lok's smallest singular value below
// kRankTolerance times the size of the sum that forms G (sum V_j (|g_j| + W_j |s1| / s0) |e_j| / s0),
// the linear covariance's smallest eigenvalue below kRankTolerance times its trace. Where the matrix
// is singular or its condition number exceeds `max_condition`, the Shepard value and gradient are
// returned instead. The condition numbers: Bonet-Lok's is max(1, sigma_max) / sigma_min of G (G is
// the Jacobian of the neighbours' kernel-weighted centroid with respect to y, the identity where
// they sample the kernel well, so its condition is taken relative to the identity); the linear
// correction's is that of the centred moment matrix [[1, 0], [0, C / s^2]], lengths scaled by the
// kernel-weighted RMS distance s from y (s^2 = trace(C) + |c|^2), which is s^2 / lambda_min(C):
// independent of units, and large both for flat neighbourhoods and for points far outside them.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "sphcore/types.hpp"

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

/// The smallest eigenvalue of a small symmetric matrix, accurate to a few ulps of its norm (as
/// the Jacobi rotations above) at a fraction of their cost in 2 and 3 D. In 2 D the closed form
/// m - hypot((a - d) / 2, b). In 3 D the trigonometric solution of the characteristic cubic
/// (Smith 1961), which is stable for the smallest root except when the two smallest nearly
/// coincide (r = det(B) / 2 near 1, where acos loses half the digits); there the largest root is
/// the stable one, and the smallest is found in the plane orthogonal to its eigenvector, by the
/// 2 D form.
template <int N>
double smallest_eigenvalue(const Eigen::Matrix<double, N, N>& A) {
  if constexpr (N == 1) {
    return A(0, 0);
  } else if constexpr (N == 2) {
    return 0.5 * (A(0, 0) + A(1, 1)) - std::hypot(0.5 * (A(0, 0) - A(1, 1)), A(0, 1));
  } else if constexpr (N == 3) {
    const double q = A.trace() / 3;
    const double b00 = A(0, 0) - q, b11 = A(1, 1) - q, b22 = A(2, 2) - q;
    const double a01 = A(0, 1), a02 = A(0, 2), a12 = A(1, 2);
    const double p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2 * (a01 * a01 + a02 * a02 + a12 * a12);
    if (!(p2 > 0)) return q;  // a multiple of the identity
    const double p = std::sqrt(p2 / 6);
    const double det = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02) + a02 * (a01 * a12 - b11 * a02);
    const double r = std::max(-1.0, std::min(1.0, det / (2 * p * p * p)));
    const double phi = std::acos(r) / 3;
    constexpr double third_turn = 2.0943951023931954923;  // 2 pi / 3
    if (r <= 0.5) return q + 2 * p * std::cos(phi + third_turn);
    // The largest eigenvalue is then at least 1.7 p above the others: its eigenvector is the
    // largest cross product of two rows of A - lambda I.
    const double top = q + 2 * p * std::cos(phi);
    Eigen::Matrix<double, 3, 3> M = A;
    M.diagonal().array() -= top;
    const Eigen::Matrix<double, 3, 1> c0 = M.row(0).transpose().cross(M.row(1).transpose());
    const Eigen::Matrix<double, 3, 1> c1 = M.row(0).transpose().cross(M.row(2).transpose());
    const Eigen::Matrix<double, 3, 1> c2 = M.row(1).transpose().cross(M.row(2).transpose());
    const double n0 = c0.squaredNorm(), n1 = c1.squaredNorm(), n2 = c2.squaredNorm();
    Eigen::Matrix<double, 3, 1> v = n0 >= n1 && n0 >= n2 ? c0 : (n1 >= n2 ? c1 : c2);
    const double norm = v.norm();
    if (!(norm > 0)) return symmetric_eigenvalues<3>(A)(0);
    v /= norm;
    // An orthonormal basis (u, w) of the plane orthogonal to v, and A restricted to it.
    const int k = std::abs(v(0)) <= std::abs(v(1)) && std::abs(v(0)) <= std::abs(v(2))
                      ? 0
                      : (std::abs(v(1)) <= std::abs(v(2)) ? 1 : 2);
    const Eigen::Matrix<double, 3, 1> u = v.cross(Eigen::Matrix<double, 3, 1>::Unit(k)).normalized();
    const Eigen::Matrix<double, 3, 1> w = v.cross(u);
    const Eigen::Matrix<double, 3, 1> Au = A * u, Aw = A * w;
    Eigen::Matrix<double, 2, 2> plane;
    plane << u.dot(Au), u.dot(Aw), u.dot(Aw), w.dot(Aw);
    return smallest_eigenvalue<2>(plane);
  } else {
    return symmetric_eigenvalues<N>(A)(0);
  }
}

/// Relative threshold of the rank tests (see the header comment): far above the rounding of the
/// sums that form the matrices (a few units in the last place per pair), far below any
/// correction matrix worth inverting.
inline constexpr double kRankTolerance = 1e-12;

/// The in-support pairs of one query, recorded by the pair loop for the corrections' second
/// pass: per pair d = x_j - y (D), W_j, g_j = grad_y W_j (D), V_j, then V_j A_j for each field.
template <int D>
class PairRecords {
 public:
  void start(std::int64_t fields) {
    stride_ = 2 * D + 2 + fields;
    size_ = 0;
    heaviest_ = 0;
    heaviest_weight_ = -1;
  }
  double* add() {  // room for one pair
    const std::size_t need = static_cast<std::size_t>((size_ + 1) * stride_);
    if (data_.size() < need) data_.resize(std::max<std::size_t>(need, 2 * data_.size()));
    return data_.data() + (size_++) * stride_;
  }
  /// Appends a pair; returns where its fields' V_j A_j go.
  double* add(const Vector<double, D>& d, double w, const Vector<double, D>& g, double V) {
    double* r = add();
    for (int a = 0; a < D; ++a) r[a] = d[a];
    r[D] = w;
    for (int a = 0; a < D; ++a) r[D + 1 + a] = g[a];
    r[2 * D + 1] = V;
    if (V * w > heaviest_weight_) {  // the first of equals
      heaviest_weight_ = V * w;
      heaviest_ = size_ - 1;
    }
    return r + 2 * D + 2;
  }
  /// The pair with the largest V_j W_j (the first of equals).
  std::int64_t heaviest() const { return heaviest_; }
  std::int64_t size() const { return size_; }
  std::int64_t fields() const { return stride_ - (2 * D + 2); }
  const double* operator[](std::int64_t k) const { return data_.data() + k * stride_; }

 private:
  std::vector<double> data_;
  std::int64_t stride_ = 0, size_ = 0, heaviest_ = 0;
  double heaviest_weight_ = -1;
};

/// The centred moments of the corrections (see the header comment), all divided by s0.
template <int D>
struct CentredMoments {
  Vector<double, D> centroid = Vector<double, D>::Zero();                        // c, relative to y
  Eigen::Matrix<double, D, D> covariance = Eigen::Matrix<double, D, D>::Zero();  // C
  Eigen::Matrix<double, D, D> bonet_lok = Eigen::Matrix<double, D, D>::Zero();   // G
  double bonet_lok_size = 0;  // sum V_j (|g_j| + W_j |s1| / s0) |e_j| / s0
};

/// Second pass over the recorded pairs, given s0 > 0 and s1 from the first: the centroid, and
/// with `linear` the covariance, with `field_moments` receiving sum V_j A_j W_j e_j / s0 for each
/// field (#fields by D); otherwise Bonet-Lok's G and its size.
template <int D>
CentredMoments<D> centred_moments(const PairRecords<D>& pairs, double s0, const Vector<double, D>& s1, bool linear,
                                  double* field_moments) {
  CentredMoments<D> out;
  const std::int64_t n = pairs.size(), nf = pairs.fields();
  if (n == 0 || !(s0 > 0)) return out;
  // The anchor: the heaviest pair (largest V_j W_j, the first of equals). The centroid's offset
  // from it is then a sum of lighter pairs' separations, and the centred separation of the pair
  // that weighs most is accurate to its last bit.
  const Eigen::Map<const Vector<double, D>> anchor(pairs[pairs.heaviest()]);
  Vector<double, D> offset = Vector<double, D>::Zero();  // sum V W (d - anchor)
  for (std::int64_t k = 0; k < n; ++k) {
    const double* r = pairs[k];
    for (int a = 0; a < D; ++a) offset[a] += r[2 * D + 1] * r[D] * (r[a] - anchor[a]);
  }
  offset /= s0;
  out.centroid = anchor + offset;
  if (linear) {
    // The covariance's upper triangle and the field moments, each pair weighted by V W / s0.
    double upper[D * (D + 1) / 2] = {};
    std::fill(field_moments, field_moments + nf * D, 0.0);
    for (std::int64_t k = 0; k < n; ++k) {
      const double* r = pairs[k];
      double e[D];
      for (int a = 0; a < D; ++a) e[a] = (r[a] - anchor[a]) - offset[a];
      const double w = r[D] / s0, vw = r[2 * D + 1] * r[D] / s0;
      for (int a = 0, u = 0; a < D; ++a)
        for (int b = a; b < D; ++b, ++u) upper[u] += vw * (e[a] * e[b]);
      for (std::int64_t f = 0; f < nf; ++f) {
        const double scaled = r[2 * D + 2 + f] * w;
        for (int a = 0; a < D; ++a) field_moments[f * D + a] += scaled * e[a];
      }
    }
    for (int a = 0, u = 0; a < D; ++a)
      for (int b = a; b < D; ++b, ++u) out.covariance(a, b) = out.covariance(b, a) = upper[u];
    return out;
  }
  const Vector<double, D> mean_slope = s1 / s0;
  const double slope_size = mean_slope.norm();
  for (std::int64_t k = 0; k < n; ++k) {
    const double* r = pairs[k];
    Vector<double, D> e, g;
    for (int a = 0; a < D; ++a) {
      e[a] = (r[a] - anchor[a]) - offset[a];
      g[a] = r[D + 1 + a];
    }
    const double w = r[D], V = r[2 * D + 1];
    const Vector<double, D> shepard_slope = (g - w * mean_slope) / s0;  // grad W~_j
    out.bonet_lok.noalias() += V * (shepard_slope * e.transpose());
    out.bonet_lok_size += V * (g.norm() + w * slope_size) / s0 * e.norm();
  }
  return out;
}

}  // namespace sphcore
