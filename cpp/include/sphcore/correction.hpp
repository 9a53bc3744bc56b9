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

/// Second pass over the recorded pairs, given s0 > 0 and s1 from the first. `field_moments`
/// receives sum V_j A_j W_j e_j / s0 for each field (#fields by D) when `linear`.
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
  const Vector<double, D> mean_slope = s1 / s0;
  const double slope_size = mean_slope.norm();
  if (linear) std::fill(field_moments, field_moments + nf * D, 0.0);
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
    if (linear) {
      out.covariance.noalias() += (V * w / s0) * (e * e.transpose());
      for (std::int64_t f = 0; f < nf; ++f) {
        const double scaled = r[2 * D + 2 + f] * w / s0;
        for (int a = 0; a < D; ++a) field_moments[f * D + a] += scaled * e[a];
      }
    }
  }
  return out;
}

}  // namespace sphcore
