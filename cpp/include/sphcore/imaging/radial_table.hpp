// A smooth-by-pieces function of w = q^2 on [0, w_max], tabulated once to near rounding
// (namespace detail, not part of the API): the column integrals of a kernel and their disc
// averages (imaging/columns.hpp), which the projections evaluate at every pixel.
//
// The functions it holds are integrals of a piecewise kernel, and they are not smooth where the
// kernel's pieces meet: at a knot q_k, the column of a kernel whose derivative of order n jumps
// behaves like (q_k^2 - w)^(n + 1/2) on the side where the line cuts the sphere q = q_k, and is
// analytic on the other. So [0, w_max] is split at the squared knots, and on each piece [a, b] the
// variable is v = sqrt(b - w), in which that one-sided half-integer power is an odd power of v: a
// polynomial. Each piece is then split adaptively in v, by halving, until a Chebyshev series of
// degree kDegree through the cell's Chebyshev points matches the function at the points between
// them to `tolerance` of the table's largest value. (Near w = 0 the columns of kernels with odd
// powers of q carry w^2 log w terms: the halving resolves them in a few dozen cells.)
//
// Evaluation: the piece by a short scan of the breaks, the cell by a uniform directory of v, then
// Clenshaw's recurrence (stable for any degree). For loops over many points a second copy of
// the same function sits in kBins uniform bins of v per piece, each a polynomial of degree
// kFastDegree in powers of the position in the bin, refitted from the cells and checked against
// them at points between its nodes: a point then needs no search beyond its piece. Each bin's
// eight coefficients are one 64-byte row, so eight points go through one pass of lanes
// (pairs/lanes.hpp) with their rows loaded and transposed in registers (with AVX-512 gathers
// made the pencil image 1.7 times slower, with AVX2 several times), then Estrin's scheme, whose
// products do not wait on each other, in lanes and in scalar loops alike. Bins that do not meet
// the tolerance (the few near a singular point, or where a peaked function changes faster than a
// bin) hold NaN, and the points that fall in them are evaluated from the bin's 16 sub-bins,
// fitted in the same way, or from the cells where a sub-bin misses too (the one that holds the
// singular point): at 1e5 particles, 5 % of the pencil's lanes of eight held such a point, and
// the cells alone cost it 10 % of its time. (Cubics in 4,096 bins were tried: too many bins of
// the one-piece kernels missed the tolerance near w = 0, where dw / dv is largest.)
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "sphcore/pairs/lanes.hpp"

SPHCORE_LANES_CODE_BEGIN

namespace sphcore {
namespace detail {

class RadialTable {
 public:
  static constexpr int kDegree = 8;
  static constexpr int kPoints = kDegree + 1;
  static constexpr int kDirectory = 512;  // bins of v per piece
  static constexpr int kMaxDepth = 48;
  static constexpr std::size_t kMaxCells = 1 << 16;  // per piece
  static constexpr int kBins = 256;                  // uniform bins of v per piece
  static constexpr int kFastDegree = 7;              // the degree of their polynomials (eight coefficients)
  static constexpr int kSubBins = 16;                // per bin that misses the tolerance

  RadialTable() = default;

  /// Tabulates fun(w) over [breaks.front() = 0, breaks.back()], breaks increasing.
  template <class Fun>
  RadialTable(Fun&& fun, std::vector<double> breaks, double tolerance) : breaks_(std::move(breaks)) {
    if (breaks_.size() < 2 || breaks_.front() != 0)
      throw std::invalid_argument("RadialTable needs breaks from 0 upwards");
    constexpr double pi = 3.141592653589793238462643383279502884;
    std::array<double, kPoints> nodes{}, between{};
    for (int i = 0; i < kPoints; ++i) nodes[i] = std::cos(pi * (i + 0.5) / kPoints);
    for (int i = 0; i < kDegree; ++i) between[i] = std::cos(pi * (i + 1.0) / kPoints);
    // The scale: the largest value at the nodes of the first pass.
    double scale = 0;
    for (std::size_t k = 0; k + 1 < breaks_.size(); ++k)
      for (int i = 0; i < kPoints; ++i) {
        const double b = breaks_[k + 1], a = breaks_[k];
        scale = std::max(scale, std::abs(fun(b - 0.25 * (b - a) * (1 + nodes[i]) * (1 + nodes[i]))));
      }
    const double limit = tolerance * (scale > 0 ? scale : 1.0);
    pieces_.resize(breaks_.size() - 1);
    for (std::size_t k = 0; k + 1 < breaks_.size(); ++k) {
      Piece& piece = pieces_[k];
      const double b = breaks_[k + 1];
      piece.top = b;
      piece.length = std::sqrt(b - breaks_[k]);
      auto value_at = [&](double v) { return fun(std::max(breaks_[k], b - v * v)); };
      // Cells of [0, length] in v, halved until they fit; kept in increasing v.
      struct Pending {
        double lo, hi;
        int depth;
        double parent_error;
      };
      std::vector<Pending> stack{{0.0, piece.length, 0, std::numeric_limits<double>::infinity()}};
      std::vector<Cell> cells;
      while (!stack.empty()) {
        const Pending c = stack.back();
        stack.pop_back();
        Cell cell = fit(value_at, c.lo, c.hi, nodes);
        double error = 0;
        for (int i = 0; i < kDegree; ++i) {
          const double v = 0.5 * (c.lo + c.hi) + 0.5 * (c.hi - c.lo) * between[i];
          error = std::max(error, std::abs(cell.evaluate(v) - value_at(v)));
        }
        // Done when it fits, and also near the limit when halving has stopped helping (the error
        // not below 0.7 of the parent's: the rounding of the function itself is what is left;
        // a singular point still shrinks it by 2 or more per halving).
        const bool stalled = c.depth >= 4 && error > 0.7 * c.parent_error && error <= 1e3 * limit;
        if (error <= limit || stalled || c.depth >= kMaxDepth) {
          cells.push_back(cell);
          continue;
        }
        if (cells.size() + stack.size() >= kMaxCells)
          throw std::runtime_error("a column table did not converge in " + std::to_string(kMaxCells) + " cells");
        const double mid = 0.5 * (c.lo + c.hi);
        stack.push_back({mid, c.hi, c.depth + 1, error});  // the lower half is popped first
        stack.push_back({c.lo, mid, c.depth + 1, error});
      }
      piece.cells = std::move(cells);
      piece.bin_scale = piece.length > 0 ? kDirectory / piece.length : 0;
      piece.directory.resize(kDirectory + 1);
      std::size_t cell = 0;
      for (int bin = 0; bin <= kDirectory; ++bin) {
        const double v = bin / piece.bin_scale;
        while (cell + 1 < piece.cells.size() && piece.cells[cell].hi <= v) ++cell;
        piece.directory[bin] = static_cast<int>(cell);
      }
    }
    bin_into(limit);
  }

  /// The tabulated function at w in [0, breaks.back()].
  double operator()(double w) const {
    std::size_t k = 0;
    while (k + 1 < pieces_.size() && w > pieces_[k].top) ++k;
    const Piece& piece = pieces_[k];
    const double v = std::sqrt(std::max(0.0, piece.top - w));
    const int bin = std::min(kDirectory, static_cast<int>(v * piece.bin_scale));
    std::size_t c = static_cast<std::size_t>(piece.directory[bin]);
    while (c + 1 < piece.cells.size() && v > piece.cells[c].hi) ++c;
    return piece.cells[c].evaluate(v);
  }

  /// The same from the uniform bins (to within the tolerance of the cells).
  double fast(double w) const {
    std::size_t k = 0;
    while (k + 1 < pieces_.size() && w > pieces_[k].top) ++k;
    const Piece& piece = pieces_[k];
    const double t = std::sqrt(std::max(0.0, piece.top - w)) * piece.uniform_scale;
    const int b = std::min(kBins - 1, static_cast<int>(t));
    const double* c = rows() + (k * kBins + std::size_t(b)) * 8;
    const double value = polynomial(c, t - b);
    return value == value ? value : rescue(w, t - b, std::int32_t(k * kBins + std::size_t(b)));
  }

  /// The uniform bins' evaluation in lanes L, eight points at a time, with the pieces' constants
  /// set up once: f(w, out) sets out to the function at the lanes of w (finite, >= 0), and to 0
  /// where w >= zero_from or the function is below 0. (Into out, not returned: a returned
  /// AVX-512 value would change the ABI of a function that has no target of its own.)
  template <class L>
  class Lanes {
   public:
    using V = typename L::V;
    static constexpr int kMostPieces = 4;
    SPHCORE_ALWAYS_INLINE Lanes(const RadialTable& table, double zero_from)
        : table_(table), rows_(table.rows()), pieces_(static_cast<int>(table.pieces_.size())) {
      for (int k = 0; k < std::min(pieces_, kMostPieces); ++k) {
        top_[k] = L::set1(table.pieces_[k].top);
        scale_[k] = L::set1(table.pieces_[k].uniform_scale);
        first_[k] = L::set1(double(k * kBins));
      }
      zero_ = L::set1(0.0);
      edge_ = L::set1(zero_from);
      zero_from_ = zero_from;
    }
    SPHCORE_ALWAYS_INLINE void operator()(const V& wv, V& out) const {
      constexpr lanes::Mask all = lanes::live(lanes::kWidth);
      if (pieces_ > kMostPieces) {  // the table's scalar form, lane by lane
        double w[lanes::kWidth];
        L::storeu(w, wv);
        for (double& x : w) x = x < zero_from_ ? std::max(0.0, table_.fast(x)) : 0.0;
        out = L::loadu(w);
        return;
      }
      V piece_top = top_[0], piece_scale = scale_[0], piece_first = first_[0];
      for (int k = 1; k < pieces_; ++k) {  // past the top of the piece below
        const lanes::Mask up = L::le(top_[k - 1], wv, all), stay = ~up & all;
        piece_top = L::add(L::keep(up, top_[k]), L::keep(stay, piece_top));
        piece_scale = L::add(L::keep(up, scale_[k]), L::keep(stay, piece_scale));
        piece_first = L::add(L::keep(up, first_[k]), L::keep(stay, piece_first));
      }
      const V t = L::mul(L::sqrt(L::max(zero_, L::sub(piece_top, wv))), piece_scale);
      const V b = L::floor_below(t, double(kBins - 1));
      std::int32_t at[lanes::kWidth];
      L::store_index(at, L::add(piece_first, b));
      const V f = L::sub(t, b);
      V value = L::template polynomial_rows<kFastDegree>(rows_, at, f);
      const lanes::Mask missed = all & ~L::le(value, value, all);  // NaN: a bin the fit did not meet
      if (missed) {
        double w[lanes::kWidth], in_bin[lanes::kWidth], o[lanes::kWidth];
        L::storeu(w, wv);
        L::storeu(in_bin, f);
        L::storeu(o, value);
        for (int l = 0; l < lanes::kWidth; ++l)
          if ((missed >> l) & 1u) o[l] = table_.rescue(w[l], in_bin[l], at[l]);
        value = L::loadu(o);
      }
      out = L::max(zero_, L::keep(all & ~L::le(edge_, wv, all), value));
    }

   private:
    const RadialTable& table_;
    const double* rows_;
    int pieces_;
    V top_[kMostPieces], scale_[kMostPieces], first_[kMostPieces];
    V zero_, edge_;
    double zero_from_;
  };

  /// The function at w[0..n) into out[0..n), as Lanes<L> gives it: w and out have room for n
  /// rounded up to eight, and w holds finite values >= 0 there.
  template <class L>
  SPHCORE_ALWAYS_INLINE void fast_many(const double* w, double* out, Index n, double zero_from) const {
    const Lanes<L> f(*this, zero_from);
    typename L::V value;
    for (Index start = 0; start < n; start += lanes::kWidth) {
      f(L::loadu(w + start), value);
      L::storeu(out + start, value);
    }
  }

  /// The number of cells (for tests and the docs' account of the cost).
  std::size_t cells() const {
    std::size_t n = 0;
    for (const Piece& p : pieces_) n += p.cells.size();
    return n;
  }

 private:
  // A bin's polynomial at f, by Estrin's scheme, as the lanes evaluate it.
  static double polynomial(const double* c, double f) {
    double p;
    detail::polynomial<kFastDegree, ScalarOps>(c, f, p);
    return p;
  }
  static double clenshaw(const double* coefficients, double x) {
    const double two_x = 2 * x;
    double b1 = 0, b2 = 0;
    for (int j = kDegree; j >= 1; --j) {
      const double b0 = coefficients[j] + two_x * b1 - b2;
      b2 = b1;
      b1 = b0;
    }
    return coefficients[0] + x * b1 - b2;
  }
  struct Cell {
    double lo = 0, hi = 0, centre = 0, inverse_half = 0;
    std::array<double, kPoints> coefficients{};
    double evaluate(double v) const { return clenshaw(coefficients.data(), (v - centre) * inverse_half); }
  };
  struct Piece {
    double top = 0, length = 0, bin_scale = 0, uniform_scale = 0;
    std::vector<Cell> cells;
    std::vector<int> directory;
  };

  template <class ValueAt>
  static Cell fit(ValueAt& value_at, double lo, double hi, const std::array<double, kPoints>& nodes) {
    constexpr double pi = 3.141592653589793238462643383279502884;
    Cell cell;
    cell.lo = lo;
    cell.hi = hi;
    cell.centre = 0.5 * (lo + hi);
    cell.inverse_half = hi > lo ? 2 / (hi - lo) : 0;
    std::array<double, kPoints> values{};
    for (int i = 0; i < kPoints; ++i) values[i] = value_at(cell.centre + 0.5 * (hi - lo) * nodes[i]);
    for (int j = 0; j < kPoints; ++j) {
      double sum = 0;
      for (int i = 0; i < kPoints; ++i) sum += values[i] * std::cos(pi * j * (i + 0.5) / kPoints);
      cell.coefficients[j] = (j == 0 ? 1.0 : 2.0) * sum / kPoints;
    }
    return cell;
  }

  // The uniform bins, refitted from the cells: bin b of piece k covers t = v kBins / length in
  // [b, b + 1), where the function is sum_j c_j f^j, f = t - b, j <= kFastDegree, from
  // rows()[8 (k kBins + b)] (64-byte rows): the polynomial through the function at the
  // Chebyshev points of the bin, in powers of f, NaN where it misses the cells by more than the
  // limit at 17 points between and at the ends; then its sub-bins (rescue()).
  void bin_into(double limit) {
    constexpr double pi = 3.141592653589793238462643383279502884;
    constexpr int n = kFastDegree + 1;
    bins_.assign(pieces_.size() * kBins * 8 + 8, std::numeric_limits<double>::quiet_NaN());
    double* rows = const_cast<double*>(this->rows());
    std::array<double, n> nodes{};
    for (int i = 0; i < n; ++i) nodes[i] = std::cos(pi * (i + 0.5) / n);  // in x = 2 f - 1
    // The monomials of T_j(x) (in x), and of x^j in f.
    std::array<std::array<double, n>, n> chebyshev{}, binomial{};
    chebyshev[0][0] = 1;
    if (n > 1) chebyshev[1][1] = 1;
    for (int j = 2; j < n; ++j)
      for (int i = 0; i < n; ++i) chebyshev[j][i] = (i > 0 ? 2 * chebyshev[j - 1][i - 1] : 0.0) - chebyshev[j - 2][i];
    for (int j = 0; j < n; ++j)  // (2 f - 1)^j = sum_i C(j, i) 2^i (-1)^(j - i) f^i
      for (int i = 0; i <= j; ++i) {
        double c = 1;
        for (int m = 0; m < i; ++m) c = c * (j - m) / (m + 1);
        binomial[j][i] = c * std::ldexp(1.0, i) * ((j - i) % 2 ? -1.0 : 1.0);
      }
    for (std::size_t k = 0; k < pieces_.size(); ++k) {
      Piece& piece = pieces_[k];
      if (!(piece.length > 0)) continue;
      piece.uniform_scale = kBins / piece.length;
      const double width = piece.length / kBins;
      auto value_at = [&](double v) { return (*this)(piece.top - v * v); };
      // The polynomial in f in [0, 1) of the function over v in [from, from + span), and whether
      // it meets the limit.
      auto fit = [&](double from, double span, double* into) {
        std::array<double, n> values{}, a{}, in_x{}, c{};
        for (int i = 0; i < n; ++i) values[i] = value_at(from + 0.5 * (1 + nodes[i]) * span);
        for (int j = 0; j < n; ++j) {
          double sum = 0;
          for (int i = 0; i < n; ++i) sum += values[i] * std::cos(pi * j * (i + 0.5) / n);
          a[j] = (j == 0 ? 1.0 : 2.0) * sum / n;
        }
        for (int j = 0; j < n; ++j)
          for (int i = 0; i < n; ++i) in_x[i] += a[j] * chebyshev[j][i];
        for (int j = 0; j < n; ++j)
          for (int i = 0; i <= j; ++i) c[i] += in_x[j] * binomial[j][i];
        double error = 0;
        for (int i = 0; i <= 16; ++i) {
          const double f = i / 16.0;
          error = std::max(error, std::abs(polynomial(c.data(), f) - value_at(from + f * span)));
        }
        if (error <= limit) std::copy(c.begin(), c.end(), into);
        return error <= limit;
      };
      for (int b = 0; b < kBins; ++b) {
        double* row = rows + (k * kBins + b) * 8;
        if (fit(b * width, width, row)) continue;
        // A bin that misses: NaN in its row's first coefficient, and in its second the first of
        // its kSubBins sub-bins (rows in sub_rows_, NaN where they miss too).
        row[1] = double(sub_rows_.size() / 8);
        for (int sub = 0; sub < kSubBins; ++sub) {
          sub_rows_.resize(sub_rows_.size() + 8, std::numeric_limits<double>::quiet_NaN());
          fit((b + double(sub) / kSubBins) * width, width / kSubBins, sub_rows_.data() + sub_rows_.size() - 8);
        }
      }
    }
  }

  // The function at w whose bin (row at, position f in it) missed the tolerance: from its
  // sub-bins, or from the cells.
  double rescue(double w, double f, std::int32_t at) const {
    const double first = rows()[8 * std::ptrdiff_t(at) + 1];
    if (first >= 0) {
      const double g = f * kSubBins;
      const int sub = std::min(kSubBins - 1, static_cast<int>(g));
      const double value = polynomial(sub_rows_.data() + (std::size_t(first) + std::size_t(sub)) * 8, g - sub);
      if (value == value) return value;
    }
    return (*this)(w);
  }

  std::vector<double> breaks_;
  std::vector<Piece> pieces_;
  std::vector<double> bins_;      // 8 kBins per piece, from the first 64-byte boundary (rows())
  std::vector<double> sub_rows_;  // 8 kSubBins per bin that missed
  const double* rows() const {
    const auto address = reinterpret_cast<std::uintptr_t>(bins_.data());
    return bins_.data() + ((64 - address % 64) % 64) / sizeof(double);
  }
};

}  // namespace detail
}  // namespace sphcore

SPHCORE_LANES_CODE_END
