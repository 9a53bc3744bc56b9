// Neighbour search on a uniform cell grid.
//
// Particles are binned into cubic-ish cells by a counting sort and stored in cell order (x the
// fastest axis), so that the particles of a run of cells along x are one contiguous range. A
// query walks the cells that can hold a particle within its search radius, skipping every cell
// row whose nearest face is already too far, and hands each contiguous range of candidates to a
// visitor together with the image of the query point to use for them (minimum image on periodic
// axes). Neighbour lists are never stored: memory is O(N + number of cells), and the number of
// cells is capped at a small multiple of N.
//
// The search interface, used by interpolate.hpp, is what a tree could provide as well:
//   std::size_t size() const;                      // number of particles
//   const std::vector<Index>& order() const;       // sorted slot -> original particle index
//   const double* coordinate(int axis) const;      // sorted coordinates, one array per axis
//   Index sort_key(const Vector<double, D>& y) const;    // key ordering queries spatially
//   Index key_count() const;                              // keys lie in [0, key_count())
//   bool query_cell(const Vector<double, D>& y, std::array<Index, D>& cell,
//                   Vector<double, D>& lo, Vector<double, D>& hi) const;
//       // the cell holding y and its box; false when y has no cell (a tree may always say so)
//   template <class Visitor>                       // visitor(begin, end, shift)
//   void for_each_candidate_range(const Vector<double, D>& lo, const Vector<double, D>& hi,
//                                 double radius, Visitor&&) const;
//   template <class Visitor>                       // the same, or false (nothing
//   bool for_each_range_near(const Vector<double, D>& lo, const Vector<double, D>& hi, double radius,
//                            Visitor&&) const;     // visited) to fall back to the general walk
// Every particle with an image x_j + shift within `radius` of the box [lo, hi] (a point when
// lo == hi) is in a visited range together with that shift (whole periods, zero on open axes);
// ranges may also hold particles farther away, which the caller rejects by distance.
//
// Thread safety: a built grid is immutable; all const members may be called concurrently.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "sphcore/detail/counting_sort.hpp"
#include "sphcore/detail/parallel.hpp"
#include "sphcore/types.hpp"

namespace sphcore {

using Index = std::int64_t;

/// floor(c / n) for n > 0: the period of an unwrapped cell c on an axis of n cells.
inline Index floor_div(Index c, Index n) { return c >= 0 ? c / n : -((-c + n - 1) / n); }

/// Periodicity per axis: length[a] > 0 makes axis a periodic with period length[a] (coordinates
/// in [0, length[a])); length[a] == 0 leaves it open.
template <int D>
struct PeriodicBox {
  std::array<double, D> length{};
  bool periodic(int axis) const { return length[axis] > 0; }
  bool any_periodic() const {
    for (int a = 0; a < D; ++a)
      if (periodic(a)) return true;
    return false;
  }
};

template <int D>
class CellGrid {
 public:
  using Point = Vector<double, D>;

  CellGrid() = default;

  /// Bins `positions` (#N by D) into cells of edge >= `cell_size` (> 0). On a periodic axis the
  /// edge is length / floor(length / cell_size), and coordinates must lie in [0, length). The
  /// total number of cells is capped at `max_cells` (>= 1) by enlarging the cells uniformly.
  /// Without keep_coordinates the sorted coordinates are not stored (coordinate() is then null:
  /// for a caller that keeps its own copy).
  /// The build runs on up to `threads` threads; the result does not depend on their number.
  CellGrid(PointsRef<double, D> positions, double cell_size, const PeriodicBox<D>& box, Index max_cells,
           bool keep_coordinates = true, int threads = 1)
      : box_(box) {
    if (!(cell_size > 0) || !std::isfinite(cell_size))
      throw std::invalid_argument("cell_size must be finite and > 0, got " + std::to_string(cell_size));
    const Index n = positions.rows();
    // Extent of each axis: the periodic length, or the particles' bounding box.
    std::array<double, D> lo{}, extent{};
    for (int a = 0; a < D; ++a) {
      if (box.periodic(a)) {
        lo[a] = 0.0;
        extent[a] = box.length[a];
      } else if (n > 0) {
        lo[a] = positions.col(a).minCoeff();
        extent[a] = positions.col(a).maxCoeff() - lo[a];
      }
    }
    max_cells = std::max<Index>(max_cells, 1);
    double edge = cell_size;
    for (int attempt = 0;; ++attempt) {
      double total = 1.0;
      for (int a = 0; a < D; ++a) total *= double(cells_along(box.periodic(a), extent[a], edge));
      if (total <= double(max_cells) || attempt > 200) break;
      edge *= std::max(1.05, std::pow(total / double(max_cells), 1.0 / D));
    }
    Index stride = 1;
    for (int a = 0; a < D; ++a) {
      origin_[a] = lo[a];
      cells_[a] = cells_along(box.periodic(a), extent[a], edge);
      edge_[a] = box.periodic(a) ? box.length[a] / double(cells_[a]) : edge;
      inverse_edge_[a] = 1.0 / edge_[a];
      stride_[a] = stride;
      stride *= cells_[a];
    }
    cell_count_ = stride;

    // Counting sort of the particles by cell (stable, on threads): the cells, then the slots.
    const int workers = detail::usable_threads(threads);
    (void)workers;  // unused without OpenMP
    std::vector<Index> cell_of(static_cast<std::size_t>(n));
    SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(workers))
    for (Index i = 0; i < n; ++i) {
      Index key = 0;
      for (int a = 0; a < D; ++a) key += clamp_cell(a, cell_coordinate(a, positions(i, a))) * stride_[a];
      cell_of[static_cast<std::size_t>(i)] = key;
    }
    detail::list_by_bucket(cell_of.data(), cell_of.data(), n, cell_count_, threads, cell_start_, order_);
    if (!keep_coordinates) return;
    for (int a = 0; a < D; ++a) coordinates_[a].resize(static_cast<std::size_t>(n));
    SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(workers))
    for (Index s = 0; s < n; ++s)
      for (int a = 0; a < D; ++a) coordinates_[a][s] = positions(order_[s], a);
  }

  std::size_t size() const { return order_.size(); }
  const std::vector<Index>& order() const { return order_; }
  const double* coordinate(int axis) const { return coordinates_[axis].data(); }
  const PeriodicBox<D>& box() const { return box_; }
  Index cell_count() const { return cell_count_; }
  double cell_edge(int axis) const { return edge_[axis]; }
  /// Cells along an axis, and the linear-index stride of that axis (x, axis 0, is the fastest).
  Index cells(int axis) const { return cells_[axis]; }
  Index cell_stride(int axis) const { return stride_[axis]; }
  /// The sorted particles of cell c (a linear index) are the slots [cell_start(c), cell_start(c + 1)).
  Index cell_start(Index c) const { return cell_start_[static_cast<std::size_t>(c)]; }
  double origin(int axis) const { return origin_[axis]; }

  /// The (clamped) cell of y as a linear index: queries sorted by it are in spatial order.
  Index sort_key(const Point& y) const {
    Index key = 0;
    for (int a = 0; a < D; ++a) {
      Index c = cell_coordinate(a, y[a]);
      if (box_.periodic(a)) c = wrap(a, c);
      key += clamp_cell(a, c) * stride_[a];
    }
    return key;
  }
  Index key_count() const { return cell_count_; }

  /// sort_key(y), and in x_cell the x cell of y when y lies inside the grid on every axis
  /// (unwrapped cells in range on periodic axes too), else -1.
  Index locate(const Point& y, Index& x_cell) const {
    Index key = 0;
    bool inside = true;
    for (int a = 0; a < D; ++a) {
      Index c = cell_coordinate(a, y[a]);
      inside = inside && c >= 0 && c < cells_[a];
      if (a == 0) x_cell = c;
      if (box_.periodic(a)) c = wrap(a, c);
      key += clamp_cell(a, c) * stride_[a];
    }
    if (!inside) x_cell = -1;
    return key;
  }

  /// The cell holding y (unwrapped on periodic axes, so it names the image too) and its box.
  /// False when y lies outside the grid on an open axis.
  bool query_cell(const Point& y, std::array<Index, D>& cell, Point& lo, Point& hi) const {
    for (int a = 0; a < D; ++a) {
      const Index c = cell_coordinate(a, y[a]);
      if (!box_.periodic(a) && (c < 0 || c >= cells_[a])) return false;
      cell[a] = c;
      lo[a] = origin_[a] + double(c) * edge_[a];
      hi[a] = lo[a] + edge_[a];
    }
    return true;
  }

  /// The cell holding y on the grid continued beyond its extent (unwrapped on periodic axes) and
  /// its box, for any y. False when that cell's box cannot be represented well enough to hold y
  /// (y about 1e15 cells away); the caller then searches from y itself.
  bool cell_box(const Point& y, std::array<Index, D>& cell, Point& lo, Point& hi) const {
    for (int a = 0; a < D; ++a) {
      const double u = std::floor((y[a] - origin_[a]) * inverse_edge_[a]);
      if (!(std::abs(u) < 1e15)) return false;
      cell[a] = static_cast<Index>(u);
      lo[a] = origin_[a] + u * edge_[a];
      hi[a] = lo[a] + edge_[a];
    }
    return true;
  }

  /// Squared distance from the box [lo, hi] to the cells that exist (0 on periodic axes): no
  /// particle lies within a radius smaller than its square root.
  double distance2_to_cells(const Point& lo, const Point& hi) const {
    double d2 = 0;
    for (int a = 0; a < D; ++a) {
      if (box_.periodic(a)) continue;
      const double top = origin_[a] + double(cells_[a]) * edge_[a];
      const double d = hi[a] < origin_[a] ? origin_[a] - hi[a] : (lo[a] > top ? lo[a] - top : 0.0);
      d2 += d * d;
    }
    return d2;
  }

  /// The same contract as for_each_candidate_range, faster for small radii and boxes: the
  /// squared distances from [lo, hi] to the neighbouring cell slabs of each axis are computed
  /// once, so a cell row costs a few comparisons. Returns false, having visited nothing, when it
  /// does not apply (a periodic axis, or a box and radius spanning more than kNearCells cells on
  /// either side of the cell of lo); the caller then uses for_each_candidate_range.
  static constexpr int kNearCells = 6;

  template <class Visitor>
  bool for_each_range_near(const Point& lo, const Point& hi, double radius, Visitor&& visitor) const {
    constexpr int W = 2 * kNearCells + 1;
    if (order_.empty()) return true;
    const double reach = radius * (1.0 + 1e-12) + 1e-300;
    const double reach2 = reach * reach;
    // d2[a][o]: squared distance from [lo[a], hi[a]] to the slab of cell centre[a] + o -
    // kNearCells, for the offsets o in [from[a], to[a]] of the cells that exist and may be in reach.
    double d2[D][W];
    Index centre[D];
    int from[D], to[D];
    for (int a = 0; a < D; ++a) {
      if (box_.periodic(a)) return false;
      const double k = reach * inverse_edge_[a];
      const double ulo = (lo[a] - origin_[a]) * inverse_edge_[a], uhi = (hi[a] - origin_[a]) * inverse_edge_[a];
      if (!(k < double(kNearCells)) || !(std::abs(ulo) < 1e15) || !(std::abs(uhi) < 1e15) || !(uhi >= ulo))
        return false;
      const Index c = detail_floor(ulo);
      centre[a] = c;
      const Index first = std::max<Index>(detail_floor(ulo - k), 0) - c;
      const Index last = std::min<Index>(detail_floor(uhi + k), cells_[a] - 1) - c;
      if (first > last) return true;
      if (first < -kNearCells || last > kNearCells) return false;
      from[a] = static_cast<int>(first) + kNearCells;
      to[a] = static_cast<int>(last) + kNearCells;
      for (int o = from[a]; o <= to[a]; ++o) {
        const double cell_lo = origin_[a] + double(c + o - kNearCells) * edge_[a];
        const double cell_hi = cell_lo + edge_[a];
        const double d = hi[a] < cell_lo ? cell_lo - hi[a] : (lo[a] > cell_hi ? lo[a] - cell_hi : 0.0);
        d2[a][o] = d * d;
      }
    }
    const Point shift = Point::Zero();
    near_rows<D - 1>(d2, centre, from, to, reach2, Index(0), 0.0, shift, visitor);
    return true;
  }

  /// Calls visitor(begin, end, shift) for contiguous ranges [begin, end) of sorted particles that
  /// hold every particle whose image x_j + shift lies within `radius` of the box [lo, hi]; the
  /// shift is a whole number of periods on periodic axes, so y - (x_j + shift) is the
  /// minimum-image separation for y in the box (when the box is shorter than twice the radius).
  template <class Visitor>
  void for_each_candidate_range(const Point& lo, const Point& hi, double radius, Visitor&& visitor) const {
    if (order_.empty()) return;
    // A relative margin so that a particle at exactly `radius` is never lost to rounding in the
    // cell arithmetic; the caller's distance test is exact.
    const double reach = radius * (1.0 + 1e-12) + 1e-300;
    std::array<Index, D> first{}, last{};
    for (int a = 0; a < D; ++a) {
      first[a] = cell_coordinate(a, lo[a] - reach);
      last[a] = cell_coordinate(a, hi[a] + reach);
      if (!box_.periodic(a)) {
        first[a] = std::max<Index>(first[a], 0);
        last[a] = std::min<Index>(last[a], cells_[a] - 1);
        if (first[a] > last[a]) return;
      }
    }
    Point shift = Point::Zero();
    walk<D - 1>(lo, hi, reach * reach, first, last, Index(0), 0.0, shift, visitor);
  }

 private:
  static Index cells_along(bool periodic, double extent, double edge) {
    const double count = periodic ? std::floor(extent / edge) : std::floor(extent / edge) + 1.0;
    if (!(count >= 1.0)) return 1;
    return count > 1e15 ? Index(1e15) : static_cast<Index>(count);
  }

  Index cell_coordinate(int axis, double x) const {
    const double c = std::floor((x - origin_[axis]) * inverse_edge_[axis]);
    // Far outside the grid only the side matters; keep the value representable.
    const double bound = 4.0e15;
    return static_cast<Index>(std::max(-bound, std::min(bound, c)));
  }
  static Index detail_floor(double u) {  // floor for |u| < 2^62, without a library call
    const Index i = static_cast<Index>(u);
    return i - (u < double(i) ? 1 : 0);
  }
  Index clamp_cell(int axis, Index c) const { return std::max<Index>(0, std::min<Index>(c, cells_[axis] - 1)); }
  Index wrap(int axis, Index c) const {
    const Index n = cells_[axis];
    const Index r = c % n;
    return r < 0 ? r + n : r;
  }
  Index period_of(int axis, Index c) const {  // floor(c / n)
    return floor_div(c, cells_[axis]);
  }

  // Squared distance from the interval [lo, hi] to the slab of (unwrapped) cell c along an axis.
  double slab_distance2(int axis, double lo, double hi, Index c) const {
    const double cell_lo = origin_[axis] + double(c) * edge_[axis];
    const double cell_hi = cell_lo + edge_[axis];
    const double d = hi < cell_lo ? cell_lo - hi : (lo > cell_hi ? lo - cell_hi : 0.0);
    return d * d;
  }

  template <int Axis, class Visitor>
  void near_rows(const double (&d2)[D][2 * kNearCells + 1], const Index (&centre)[D], const int (&from)[D],
                 const int (&to)[D], double reach2, Index base, double used, const Point& shift,
                 Visitor& visitor) const {
    if constexpr (Axis == 0) {
      // The cells of the row within reach are one run of offsets (d2 falls, then rises).
      int first = 2 * kNearCells + 1, last = -1;
      for (int o = from[0]; o <= to[0]; ++o) {
        const bool ok = used + d2[0][o] <= reach2;
        first = ok && o < first ? o : first;
        last = ok ? o : last;
      }
      if (first > last) return;
      const Index c0 = centre[0] + first - kNearCells, c1 = centre[0] + last - kNearCells;
      const Index begin = cell_start_[static_cast<std::size_t>(base + c0)];
      const Index end = cell_start_[static_cast<std::size_t>(base + c1 + 1)];
      if (begin < end) visitor(begin, end, shift);
    } else {
      for (int o = from[Axis]; o <= to[Axis]; ++o) {
        const double spent = used + d2[Axis][o];
        if (!(spent <= reach2)) continue;
        const Index cell = centre[Axis] + o - kNearCells;
        near_rows<Axis - 1>(d2, centre, from, to, reach2, base + cell * stride_[Axis], spent, shift, visitor);
      }
    }
  }

  // Recurses from the slowest axis down to x; `base` is the linear index of the cell row so far
  // and `used` the squared distance already spent on the slower axes.
  template <int Axis, class Visitor>
  void walk(const Point& lo, const Point& hi, double reach2, const std::array<Index, D>& first,
            const std::array<Index, D>& last, Index base, double used, Point& shift, Visitor& visitor) const {
    if constexpr (Axis == 0) {
      // The x run of cells still within reach, then its contiguous pieces (one per period).
      const double remaining = std::sqrt(std::max(0.0, reach2 - used));
      Index from = std::max(first[0], cell_coordinate(0, lo[0] - remaining));
      Index to = std::min(last[0], cell_coordinate(0, hi[0] + remaining));
      while (from <= to) {
        const Index period = box_.periodic(0) ? period_of(0, from) : 0;
        const Index piece_end = box_.periodic(0) ? std::min(to, (period + 1) * cells_[0] - 1) : to;
        const Index c0 = from - period * cells_[0], c1 = piece_end - period * cells_[0];
        const Index begin = cell_start_[static_cast<std::size_t>(base + c0)];
        const Index end = cell_start_[static_cast<std::size_t>(base + c1 + 1)];
        if (begin < end) {
          shift[0] = double(period) * box_.length[0];
          visitor(begin, end, static_cast<const Point&>(shift));
        }
        from = piece_end + 1;
      }
    } else {
      for (Index c = first[Axis]; c <= last[Axis]; ++c) {
        const double spent = used + slab_distance2(Axis, lo[Axis], hi[Axis], c);
        if (spent > reach2) continue;
        Index cell = c;
        shift[Axis] = 0.0;
        if (box_.periodic(Axis)) {
          const Index period = period_of(Axis, c);
          cell = c - period * cells_[Axis];
          shift[Axis] = double(period) * box_.length[Axis];
        }
        walk<Axis - 1>(lo, hi, reach2, first, last, base + cell * stride_[Axis], spent, shift, visitor);
      }
    }
  }

  PeriodicBox<D> box_{};
  std::array<double, D> origin_{}, edge_{}, inverse_edge_{};
  std::array<Index, D> cells_{}, stride_{};
  Index cell_count_ = 0;
  std::vector<Index> cell_start_;  // cell c holds sorted slots [cell_start_[c], cell_start_[c + 1])
  std::vector<Index> order_;
  std::array<std::vector<double>, D> coordinates_;
};

}  // namespace sphcore
