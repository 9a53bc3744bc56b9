// A kernel seen from along the line of sight (namespace detail): its column integral, and the
// integral of that column over any rectangle, which the projections need per pixel.
//
// In units of h (q = |x| / h, the 3-D kernel W = sigma f(q) of unit mass):
//   column  F(u) = int W(sqrt(u^2 + t^2)) dt, whose integral over the plane is 1;
//   disc    M(rho) = int_0^rho F(u) u du, so that the mass inside a cylinder of radius rho about
//           the line of sight is 2 pi M(rho), 1 at and beyond the support.
// Both come from the kernel's own f by Gauss-Legendre (KernelBase::column_shape, and for M the
// cylinder's content sum of the spheres' caps inside it:
//   2 pi M(rho) = int_0^rho W 4 pi r^2 dr + int_rho^R W 4 pi r (r - sqrt(r^2 - rho^2)) dr,
// the second with r = sqrt(rho^2 + t^2), where it reads 4 pi rho^2 int W t / (r + t) dt without
// a square-root singularity), then tabulated in w = u^2 (radial_table.hpp) to 1e-14 of the peak.
//
// The integral of F over a rectangle, by the divergence theorem: the field r M(|r|) / |r|^2 has
// divergence F in the plane, so the rectangle's integral is its flux through the four edges,
// and on an edge at signed distance d from the centre (outward) the flux is
//   E(d; a, b) = int_a^b d K(d^2 + s^2) ds,   K(w) = M(sqrt w) / w,
// s along the edge. K is smooth at w = 0 (K(0) = F(0) / 2), and beyond the support K = 1 /
// (2 pi w), where E is (atan(b / d) - atan(a / d)) / (2 pi) exactly: a rectangle that holds the
// whole support gets 1 to rounding, and the edges shared by neighbouring pixels cancel, so a
// particle's pixels sum to its whole mass however small it is beside them. Inside the support E
// is integrated by Gauss-Legendre between the points where the edge crosses a knot's circle; K
// behaves there like a half-integer power of the distance along the edge on one side, which the
// substitution s = s_k -+ L tau^2 towards the crossing turns into a polynomial in tau.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <vector>

#include "sphcore/detail/quadrature.hpp"
#include "sphcore/imaging/radial_table.hpp"

namespace sphcore {
namespace detail {

class ColumnTables {
 public:
  static constexpr double kPi = 3.141592653589793238462643383279502884;
  static constexpr double kOverTwoPi = 1 / (2 * kPi);
  static constexpr double kTolerance = 1e-14;

  /// The tables of a kernel (any KernelBase type): the column always, the disc for pixel sums.
  template <class Kernel>
  ColumnTables(const Kernel& kernel, bool disc) {
    radius_ = double(kernel.radius());
    radius2_ = radius_ * radius_;
    std::vector<double> breaks{0.0};
    for (const double q : kernel.knots())
      if (q > 0 && q < radius_) breaks.push_back(q * q);
    breaks.push_back(radius2_);
    // The edges' breaks: the knots (singular) and the quadrature panels of kernels that are not
    // piecewise polynomial (smooth, but changing on their scale, as the peaked ones do).
    for (const double q : kernel.panels())
      if (q > 0 && q < radius_) {
        const bool knot = std::find(breaks.begin(), breaks.end(), q * q) != breaks.end();
        circles_.push_back({q * q, knot});
      }
    std::sort(circles_.begin(), circles_.end(), [](const Circle& a, const Circle& b) { return a.q2 < b.q2; });
    knots_only_ = std::all_of(circles_.begin(), circles_.end(), [](const Circle& c) { return c.knot; });
    if (circles_.size() > kMaxCircles)
      throw std::invalid_argument("projections take kernels of at most 64 quadrature panels");
    // An edge's points at most: its pieces between crossings and their parts of at most
    // kLongest, each in two halves at most, of up to kMostPoints.
    most_points_ = 2 * kMostPoints * (2 * Index(circles_.size()) + 2 + Index(std::ceil(4 * radius_ / kLongest)));
    const double sigma = double(kernel.sigma(3));
    column_ = RadialTable([&](double w) { return sigma * kernel.column_shape(std::sqrt(w), 3); }, breaks, kTolerance);
    if (!disc) return;
    const std::vector<double> panels = kernel.panels();
    auto disc_over_w = [&](double w) {
      const double rho = std::sqrt(w);
      auto f = [&](double r) { return double(kernel.template f<3>(r)); };
      // int_0^rho f r^2 dr / rho^2, on the panels below rho
      double inner = 0;
      if (rho > 0) {
        std::vector<double> cut{0.0};
        for (const double q : panels)
          if (q > 0 && q < rho) cut.push_back(q);
        cut.push_back(rho);
        inner = composite_gauss_legendre([&](double r) { return f(r) * r * r; }, cut) / w;
      }
      double outer = 0;
      if (rho < radius_)
        outer = composite_gauss_legendre(
            [&](double t) {
              const double r = std::sqrt(w + t * t);
              return f(r) * t / (r + t);
            },
            kernel.column_breaks(rho));
      return 2 * sigma * (inner + outer);
    };
    disc_ = RadialTable(disc_over_w, breaks, kTolerance);
    has_disc_ = true;
  }

  double radius() const { return radius_; }
  bool has_disc() const { return has_disc_; }

  /// F at w = u^2 (u in units of h), 0 beyond the support.
  double column(double w) const { return w < radius2_ ? column_(w) : 0.0; }

  /// F (>= 0) at w[0..n) into out[0..n), in lanes L; both have room for n rounded up to eight,
  /// w finite there.
  template <class L>
  SPHCORE_ALWAYS_INLINE void columns(const double* w, double* out, Index n) const {
    column_.template fast_many<L>(w, out, n, radius2_);
  }

  /// Room for the points of edges(): its quadratures' points, in batches.
  struct EdgeScratch {
    explicit EdgeScratch(const ColumnTables& tables)
        : capacity(std::max<Index>(4096, 4 * tables.most_points_)),
          w(static_cast<std::size_t>(capacity + lanes::kWidth)),
          k(w.size()),
          c(static_cast<std::size_t>(capacity)),
          target(c.size()) {}
    Index capacity;
    std::vector<double> w, k, c;  // the points' w, their K(w), and their coefficients
    std::vector<Index> target;    // the edge each point belongs to
    Index count = 0;
  };

  /// E(d_i; a_i, b_i) into out[i] for i < n, d_i = d[i d_step], a_i = a[i ab_step], b_i = b[i
  /// ab_step]: what edge() gives, to rounding, with the points of all their quadratures
  /// evaluated in lanes L, eight at a time. The edges that lie inside the support at least their
  /// length away from its rim and from every circle (all but those near a crossing, when a pixel
  /// is smaller than h) are recognised without a square root.
  template <class L>
  SPHCORE_ALWAYS_INLINE void edges(const double* d, Index d_step, const double* a, const double* b, Index ab_step,
                                   Index n, double* out, EdgeScratch& scratch) const {
    scratch.count = 0;
    for (Index i = 0; i < n; ++i) {
      const double di = d[i * d_step], ai = a[i * ab_step], bi = b[i * ab_step];
      if (scratch.count + most_points_ > scratch.capacity) flush<L>(out, scratch);
      PointSink sink{scratch, i};
      const int rule = plain_rule(di, ai, bi);
      if (rule == 0) {
        out[i] = edge_parts(di, ai, bi, sink);
        continue;
      }
      out[i] = 0;
      by_points(rule, di, di * di, ai, bi, false, false, sink);
    }
    flush<L>(out, scratch);
  }

  /// E(d; a, b), a <= b: the flux through the edge at signed distance d from s = a to s = b.
  double edge(double d, double a, double b) const {
    double sum = 0;
    auto add = [&](double w, double c) { sum += c * disc_.fast(w); };
    const double outside = edge_parts(d, a, b, add);
    return outside + sum;
  }

 private:
  // The points of E(d; a, b): returns the parts outside the support (in closed form) and calls
  // emit(w, c) for the points of the quadrature of the rest, E = returned + sum c K(w).
  template <class Emit>
  double edge_parts(double d, double a, double b, Emit& emit) const {
    if (d == 0 || !(b > a)) return 0;
    const double d2 = d * d;
    if (d2 >= radius2_) return kOverTwoPi * (std::atan(b / d) - std::atan(a / d));
    const double s_edge = std::sqrt((radius_ - std::abs(d)) * (radius_ + std::abs(d)));
    double sum = 0;
    if (a < -s_edge) sum += kOverTwoPi * (std::atan(std::min(b, -s_edge) / d) - std::atan(a / d));
    if (b > s_edge) sum += kOverTwoPi * (std::atan(b / d) - std::atan(std::max(a, s_edge) / d));
    const double lo = std::max(a, -s_edge), hi = std::min(b, s_edge);
    if (!(lo < hi)) return sum;
    // The crossings of the circles inside (lo, hi), in increasing s, those of knots singular.
    std::array<double, 2 * kMaxCircles + 2> at;  // not zeroed: a kilobyte per edge
    std::array<bool, 2 * kMaxCircles + 2> singular;
    int count = 0;
    at[count] = lo;
    singular[count++] = lo == -s_edge;
    const int circles = static_cast<int>(circles_.size());
    for (int k = circles - 1; k >= 0; --k) {  // -s_k in increasing order: the largest circle first
      if (circles_[k].q2 <= d2) break;
      const double s = -std::sqrt(circles_[k].q2 - d2);
      if (s > lo && s < hi) {
        at[count] = s;
        singular[count++] = circles_[k].knot;
      }
    }
    for (int k = 0; k < circles; ++k) {
      if (circles_[k].q2 <= d2) continue;
      const double s = std::sqrt(circles_[k].q2 - d2);
      if (s > lo && s < hi) {
        at[count] = s;
        singular[count++] = circles_[k].knot;
      }
    }
    at[count] = hi;
    singular[count++] = hi == s_edge;
    if (count == 2 && !singular[0] && !singular[1] && knots_only_) {
      // One piece with no crossing at either end (the usual case of a pixel much smaller than
      // h), of a kernel whose only features are its knots: the distance to the nearest crossing
      // beyond the piece, at least its own length, lets fewer points reach the same accuracy.
      double near = std::min(lo + s_edge, s_edge - hi);
      for (const Circle& c : circles_) {
        if (c.q2 <= d2) continue;
        const double s = std::sqrt(c.q2 - d2);
        near = std::min({near, std::abs(lo - s), std::abs(hi - s), std::abs(lo + s), std::abs(hi + s)});
      }
      const double length = hi - lo;
      if (near >= length && clear_points(length) > 0) {
        by_points(clear_points(length), d, d2, lo, hi, false, false, emit);
        return sum;
      }
    }
    for (int i = 0; i + 1 < count; ++i) piece(d, d2, at[i], at[i + 1], singular[i], singular[i + 1], emit);
    return sum;
  }

  static constexpr std::size_t kMaxCircles = 64;
  struct Circle {
    double q2;
    bool knot;
  };
  static constexpr double kLongest = 0.5;
  static constexpr int kMostPoints = 12;  // the largest rule of piece()
  // The points of edge()'s rule for E(d; a, b) when the edge, widened by its length on either
  // side, lies inside the support and crosses no circle: edge() then integrates it as one piece
  // without a singular end (its fewer points where the kernel has no features but its knots, as
  // there). 0 otherwise. The tests are on squares: s crosses the circle q^2 = c where
  // c - d^2 lies between the smallest and the largest s^2 over the widened edge.
  SPHCORE_ALWAYS_INLINE int plain_rule(double d, double a, double b) const {
    if (d == 0 || !(b > a)) return 0;
    const double d2 = d * d, length = b - a;
    if (length > kLongest) return 0;
    const double lo = a - length, hi = b + length;
    const double s2_max = std::max(lo * lo, hi * hi), s2_min = lo < 0 && hi > 0 ? 0.0 : std::min(lo * lo, hi * hi);
    if (!(d2 + s2_max < radius2_)) return 0;
    for (const Circle& c : circles_) {  // in increasing q^2
      if (c.q2 >= d2 + s2_max) break;
      if (c.q2 > d2 + s2_min) return 0;
    }
    const int clear = knots_only_ ? clear_points(length) : 0;
    return clear > 0 ? clear : piece_points(length);
  }

  // The rule's points for a piece of `length` (in units of h, at most kLongest): the fewest that
  // keep an edge within ~1e-12 of the particle's whole mass (measured against pieces of 0.01
  // with 16 points, on every kernel of the catalogue).
  static int piece_points(double length) {
    if (length <= 0.01) return 3;
    if (length <= 0.03) return 4;
    if (length <= 0.1) return 5;
    if (length <= 0.15) return 6;
    if (length <= 0.25) return 8;
    return 12;
  }
  // The fewer points of a piece of a kernel whose only features are its knots, with no crossing
  // within its own length of it (0: none fewer, above 0.15).
  static int clear_points(double length) {
    if (length > 0.15) return 0;
    return length <= 0.003 ? 2 : length <= 0.05 ? 3 : 4;
  }

  // The points of int_p^q d K(d^2 + s^2) ds by the rule of `points` points (those of
  // piece_points or clear_points).
  template <class Emit>
  void by_points(int points, double d, double d2, double p, double q, bool singular_p, bool singular_q,
                 Emit& emit) const {
    switch (points) {
      case 2: return rule<2>(d, d2, p, q, singular_p, singular_q, emit);
      case 3: return rule<3>(d, d2, p, q, singular_p, singular_q, emit);
      case 4: return rule<4>(d, d2, p, q, singular_p, singular_q, emit);
      case 5: return rule<5>(d, d2, p, q, singular_p, singular_q, emit);
      case 6: return rule<6>(d, d2, p, q, singular_p, singular_q, emit);
      case 8: return rule<8>(d, d2, p, q, singular_p, singular_q, emit);
      default: return rule<12>(d, d2, p, q, singular_p, singular_q, emit);
    }
  }

  // The points of int_p^q d K(d^2 + s^2) ds: in pieces no longer than kLongest, those at a
  // singular end substituted towards it.
  template <class Emit>
  void piece(double d, double d2, double p, double q, bool singular_p, bool singular_q, Emit& emit) const {
    const double length = q - p;
    if (length > kLongest) {
      const int parts = static_cast<int>(std::ceil(length / kLongest));
      const double step = length / parts;
      for (int i = 0; i < parts; ++i) {
        const double a = i == 0 ? p : p + i * step, b = i + 1 == parts ? q : p + (i + 1) * step;
        piece(d, d2, a, b, i == 0 && singular_p, i + 1 == parts && singular_q, emit);
      }
      return;
    }
    if (singular_p && singular_q) {
      const double mid = 0.5 * (p + q);
      piece(d, d2, p, mid, true, false, emit);
      piece(d, d2, mid, q, false, true, emit);
      return;
    }
    by_points(piece_points(length), d, d2, p, q, singular_p, singular_q, emit);
  }

  // The N points of Gauss-Legendre over [p, q] (towards a singular end, s = end -+ length
  // tau^2, tau in [0, 1], ds = 2 length tau dtau), each emitted as (w, its coefficient).
  template <std::size_t N, class Emit>
  void rule(double d, double d2, double p, double q, bool singular_p, bool singular_q, Emit& emit) const {
    const GaussLegendre<N>& gl = GaussLegendre<N>::instance();
    const double length = q - p;
    if (!singular_p && !singular_q) {
      const double half = 0.5 * length, centre = 0.5 * (p + q), scale = half * d;
      for (std::size_t i = 0; i < N; ++i) {
        const double s = centre + half * gl.nodes[i];
        emit(std::min(radius2_, d2 + s * s), scale * gl.weights[i]);
      }
      return;
    }
    const double end = singular_q ? q : p, sign = singular_q ? -1.0 : 1.0, scale = length * d;
    for (std::size_t i = 0; i < N; ++i) {
      const double tau = 0.5 * (1 + gl.nodes[i]);  // 2 length tau dtau, with dtau = dx / 2 on [-1, 1]
      const double s = end + sign * length * tau * tau;
      emit(std::min(radius2_, d2 + s * s), scale * gl.weights[i] * tau);
    }
  }

  // Collects the points of one edge (its index) into the scratch.
  struct PointSink {
    EdgeScratch& scratch;
    Index edge;
    SPHCORE_ALWAYS_INLINE void operator()(double w, double c) const {
      const Index at = scratch.count++;
      scratch.w[at] = w;
      scratch.c[at] = c;
      scratch.target[at] = edge;
    }
  };

  // K at the points collected, in lanes L, each times its coefficient added to its edge.
  template <class L>
  SPHCORE_ALWAYS_INLINE void flush(double* out, EdgeScratch& scratch) const {
    const Index count = scratch.count;
    if (count == 0) return;
    double* w = scratch.w.data();
    for (Index j = count; j < count + lanes::kWidth; ++j) w[j] = 0;
    double* k = scratch.k.data();
    disc_.template fast_many<L>(w, k, count, std::numeric_limits<double>::infinity());
    // An edge's points are consecutive: summed in a register, not through its output.
    Index edge = scratch.target[0];
    double sum = 0;
    for (Index j = 0; j < count; ++j) {
      if (scratch.target[j] != edge) {
        out[edge] += sum;
        edge = scratch.target[j];
        sum = 0;
      }
      sum += scratch.c[j] * k[j];
    }
    out[edge] += sum;
    scratch.count = 0;
  }

  double radius_ = 0, radius2_ = 0;
  Index most_points_ = 0;  // the most points of one edge's quadrature
  bool has_disc_ = false;
  bool knots_only_ = false;      // no quadrature panels but the knots: a piecewise polynomial kernel
  std::vector<Circle> circles_;  // the squared panel radii inside the support, knots flagged
  RadialTable column_, disc_;
};

}  // namespace detail
}  // namespace sphcore
