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
#include <type_traits>
#include <vector>

#include "sphcore/pairs/lanes.hpp"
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
/// pass, column by column: d = x_j - y (columns 0 .. D - 1), W_j (D), g_j = grad_y W_j
/// (D + 1 .. 2 D), V_j (2 D + 1), then V_j A_j for each field (2 D + 2 + f). Every column has room
/// for kSlack rows past the last pair, so a pair loop can store whole lane groups.
template <int D>
class PairRecords {
 public:
  static constexpr std::int64_t kSlack = 8;
  void start(std::int64_t fields) {
    const std::int64_t columns = 2 * D + 2 + fields;
    if (columns != columns_) {  // no pairs to keep: the storage is cut into the new columns
      columns_ = columns;
      capacity_ = std::int64_t(data_.size()) / columns_;
    }
    size_ = 0;
    heaviest_ = 0;
    heaviest_weight_ = -1;
    reserve(0);
  }
  /// Room for `more` pairs (and kSlack rows) after the current ones.
  void reserve(std::int64_t more) {
    const std::int64_t need = size_ + more + kSlack;
    if (need <= capacity_) return;
    const std::int64_t capacity = std::max<std::int64_t>(need, 2 * capacity_);
    std::vector<double> grown(static_cast<std::size_t>(columns_ * capacity));
    if (size_ > 0)
      for (std::int64_t c = 0; c < columns_; ++c)
        std::copy(data_.data() + c * capacity_, data_.data() + c * capacity_ + size_, grown.data() + c * capacity);
    data_.swap(grown);
    capacity_ = capacity;
  }
  double* column(std::int64_t c) { return data_.data() + c * capacity_; }
  const double* column(std::int64_t c) const { return data_.data() + c * capacity_; }
  /// Takes the `count` pairs written into the columns after the current ones (the heaviest is
  /// updated in their order).
  void added(std::int64_t count) { added(count, std::numeric_limits<double>::infinity()); }
  /// The same, told that none of them weighs more than `bound`: when none can be the heaviest,
  /// they are not scanned.
  void added(std::int64_t count, double bound) {
    const double* w = column(D);
    const double* V = column(2 * D + 1);
    if (bound > heaviest_weight_)
      for (std::int64_t k = size_; k < size_ + count; ++k)
        if (V[k] * w[k] > heaviest_weight_) {  // the first of equals
          heaviest_weight_ = V[k] * w[k];
          heaviest_ = k;
        }
    size_ += count;
    reserve(0);
  }
  /// Appends a pair, with V_j A_j of the fields from VA.
  void add(const Vector<double, D>& d, double w, const Vector<double, D>& g, double V, const double* VA) {
    const std::int64_t k = size_;
    for (int a = 0; a < D; ++a) column(a)[k] = d[a];
    column(D)[k] = w;
    for (int a = 0; a < D; ++a) column(D + 1 + a)[k] = g[a];
    column(2 * D + 1)[k] = V;
    for (std::int64_t f = 0; f < fields(); ++f) column(2 * D + 2 + f)[k] = VA[f];
    added(1);
  }
  /// The pair with the largest V_j W_j (the first of equals).
  std::int64_t heaviest() const { return heaviest_; }
  std::int64_t size() const { return size_; }
  std::int64_t fields() const { return columns_ - (2 * D + 2); }

 private:
  std::vector<double> data_;
  std::int64_t columns_ = 0, capacity_ = 0, size_ = 0, heaviest_ = 0;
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
  constexpr int L = 8;  // lane partial sums, combined in a fixed order: the loops vectorise
  CentredMoments<D> out;
  const std::int64_t n = pairs.size(), nf = pairs.fields();
  if (n == 0 || !(s0 > 0)) return out;
  const double* d[D];
  const double* g[D];
  for (int a = 0; a < D; ++a) {
    d[a] = pairs.column(a);
    g[a] = pairs.column(D + 1 + a);
  }
  const double* const w = pairs.column(D);
  const double* const V = pairs.column(2 * D + 1);
  // The anchor: the heaviest pair (largest V_j W_j, the first of equals). The centroid's offset
  // from it is then a sum of lighter pairs' separations, and the centred separation of the pair
  // that weighs most is accurate to its last bit.
  double anchor[D];
  for (int a = 0; a < D; ++a) anchor[a] = d[a][pairs.heaviest()];
  // The loops below read whole lane groups (the columns have room past the last pair) and
  // select the pairs' lanes, so that they vectorise without control flow.
  alignas(64) double part[D][L] = {};  // sum V W (d - anchor)
  for (std::int64_t k0 = 0; k0 < n; k0 += L) {
    for (int a = 0; a < D; ++a) {
      SPHCORE_OMP_SIMD
      for (int l = 0; l < L; ++l) {
        const std::int64_t k = k0 + l;
        const double term = V[k] * w[k] * (d[a][k] - anchor[a]);
        part[a][l] += k < n ? term : 0.0;
      }
    }
  }
  Vector<double, D> offset;
  for (int a = 0; a < D; ++a) offset[a] = detail::combine_lanes(part[a]) / s0;
  for (int a = 0; a < D; ++a) out.centroid[a] = anchor[a] + offset[a];
  alignas(64) double e[D][L], scale[L];
  // e_j = (d_j - anchor) - offset of the lane group from k0 (zero past the last pair).
  auto centred = [&](std::int64_t k0) {
    for (int a = 0; a < D; ++a) {
      SPHCORE_OMP_SIMD
      for (int l = 0; l < L; ++l) {
        const std::int64_t k = k0 + l;
        const double centred_k = (d[a][k] - anchor[a]) - offset[a];
        e[a][l] = k < n ? centred_k : 0.0;
      }
    }
  };
  if (linear) {
    // The covariance's upper triangle and the field moments, each pair weighted by V W / s0 (one
    // field known at compile time, so that its moments stay in registers).
    constexpr int U = D * (D + 1) / 2;
    const double inverse_s0 = 1 / s0;
    auto pass = [&](auto single) {
      constexpr bool kSingle = decltype(single)::value;
      const std::int64_t fields = kSingle ? 1 : nf;
      alignas(64) double upper[U][L] = {}, vw[L];
      alignas(64) double fixed[4 * D * L];  // up to four fields without an allocation
      std::vector<double> more(fields > 4 ? static_cast<std::size_t>(fields * D * L) : 0, 0.0);
      double* const field_part = fields > 4 ? more.data() : fixed;
      if (fields <= 4) std::fill(fixed, fixed + fields * D * L, 0.0);
      for (std::int64_t k0 = 0; k0 < n; k0 += L) {
        centred(k0);
        SPHCORE_OMP_SIMD
        for (int l = 0; l < L; ++l) {
          const std::int64_t k = k0 + l;
          const double vw_k = V[k] * w[k] * inverse_s0, scale_k = w[k] * inverse_s0;
          vw[l] = k < n ? vw_k : 0.0;
          scale[l] = k < n ? scale_k : 0.0;
        }
        for (int a = 0, u = 0; a < D; ++a)
          for (int b = a; b < D; ++b, ++u) {
            double* const up = upper[u];
            SPHCORE_OMP_SIMD
            for (int l = 0; l < L; ++l) up[l] += vw[l] * (e[a][l] * e[b][l]);
          }
        for (std::int64_t f = 0; f < fields; ++f) {
          const double* const VA = pairs.column(2 * D + 2 + f) + k0;
          alignas(64) double scaled[L];
          SPHCORE_OMP_SIMD
          for (int l = 0; l < L; ++l) {
            const double product = VA[l] * scale[l];
            scaled[l] = k0 + l < n ? product : 0.0;
          }
          for (int a = 0; a < D; ++a) {
            double* const fp = field_part + (f * D + a) * L;
            SPHCORE_OMP_SIMD
            for (int l = 0; l < L; ++l) fp[l] += scaled[l] * e[a][l];
          }
        }
      }
      for (int a = 0, u = 0; a < D; ++a)
        for (int b = a; b < D; ++b, ++u) out.covariance(a, b) = out.covariance(b, a) = detail::combine_lanes(upper[u]);
      for (std::int64_t f = 0; f < fields * D; ++f) field_moments[f] = detail::combine_lanes(field_part + f * L);
    };
    if (nf == 1)
      pass(std::true_type{});
    else
      pass(std::false_type{});
    return out;
  }
  const Vector<double, D> mean_slope = s1 / s0;
  const double slope_size = mean_slope.norm();
  alignas(64) double G[D][D][L] = {}, size[L] = {}, weight[L], wk[L], gk[D][L], e2[L], g2[L];
  for (std::int64_t k0 = 0; k0 < n; k0 += L) {
    centred(k0);
    SPHCORE_OMP_SIMD
    for (int l = 0; l < L; ++l) {
      const std::int64_t k = k0 + l;
      const double Vk = V[k], w_k = w[k];
      weight[l] = k < n ? Vk : 0.0;
      wk[l] = k < n ? w_k : 0.0;
      e2[l] = g2[l] = 0;
    }
    for (int a = 0; a < D; ++a) {
      const double* const ga = g[a] + k0;
      SPHCORE_OMP_SIMD
      for (int l = 0; l < L; ++l) {
        const double gal = ga[l];
        gk[a][l] = k0 + l < n ? gal : 0.0;
        e2[l] += e[a][l] * e[a][l];
        g2[l] += gk[a][l] * gk[a][l];
      }
    }
    SPHCORE_OMP_SIMD
    for (int l = 0; l < L; ++l) size[l] += weight[l] * (std::sqrt(g2[l]) + wk[l] * slope_size) / s0 * std::sqrt(e2[l]);
    for (int a = 0; a < D; ++a)
      for (int b = 0; b < D; ++b) {
        double* const Gab = G[a][b];
        SPHCORE_OMP_SIMD
        for (int l = 0; l < L; ++l) {
          const double shepard_slope = (gk[a][l] - wk[l] * mean_slope[a]) / s0;  // grad W~_j
          Gab[l] += weight[l] * (shepard_slope * e[b][l]);
        }
      }
  }
  for (int a = 0; a < D; ++a)
    for (int b = 0; b < D; ++b) out.bonet_lok(a, b) = detail::combine_lanes(G[a][b]);
  out.bonet_lok_size = detail::combine_lanes(size);
  return out;
}

}  // namespace sphcore
