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
// Clenshaw's recurrence (stable for any degree).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace sphcore {
namespace detail {

class RadialTable {
 public:
  static constexpr int kDegree = 8;
  static constexpr int kPoints = kDegree + 1;
  static constexpr int kDirectory = 512;  // bins of v per piece
  static constexpr int kMaxDepth = 48;
  static constexpr std::size_t kMaxCells = 1 << 16;  // per piece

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

  /// The number of cells (for tests and the docs' account of the cost).
  std::size_t cells() const {
    std::size_t n = 0;
    for (const Piece& p : pieces_) n += p.cells.size();
    return n;
  }

 private:
  struct Cell {
    double lo = 0, hi = 0, centre = 0, inverse_half = 0;
    std::array<double, kPoints> coefficients{};
    double evaluate(double v) const {  // Clenshaw
      const double x = (v - centre) * inverse_half, two_x = 2 * x;
      double b1 = 0, b2 = 0;
      for (int j = kDegree; j >= 1; --j) {
        const double b0 = coefficients[j] + two_x * b1 - b2;
        b2 = b1;
        b1 = b0;
      }
      return coefficients[0] + x * b1 - b2;
    }
  };
  struct Piece {
    double top = 0, length = 0, bin_scale = 0;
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

  std::vector<double> breaks_;
  std::vector<Piece> pieces_;
};

}  // namespace detail
}  // namespace sphcore
