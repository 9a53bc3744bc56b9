// The queries of the scatter at points (namespace detail): sorted into a grid of cells, in cell
// order, so that the queries of a run of cells are one contiguous range (engine/scatter_points.hpp).
#pragma once

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <vector>

#include "sphcore/detail/counting_sort.hpp"
#include "sphcore/detail/parallel.hpp"
#include "sphcore/search/cell_grid.hpp"
#include "sphcore/types.hpp"

namespace sphcore {
namespace detail {

// The queries sorted into a grid of cells (structure of arrays, in cell order).
template <int D>
struct QueryGrid {
  std::array<double, D> lo{}, edge{}, length{};  // length: the period on a periodic axis, else 0
  std::array<Index, D> cells{}, stride{};
  std::vector<Index> start;  // the queries of cell c are the sorted queries [start[c], start[c + 1])
  std::vector<Index> order;  // the query of each sorted position
  std::array<Buffer<double>, D> x;
};

// The grid's shape for the queries `at` (inside the box on periodic axes): cells of about
// `factor` times the queries' mean spacing over their bounding box (the box on periodic axes), at
// most kMaxQueryCells in all.
inline constexpr Index kMaxQueryCells = Index(1) << 24;

// The queries' lowest and highest coordinate on each axis (at least one query), in one pass over
// their rows, each thread over a share of them.
template <int D>
void query_bounds(PointsRef<double, D> at, int threads, std::array<double, D>& low, std::array<double, D>& high) {
  const Index m = at.rows();
  const int shares = int(std::max<Index>(1, std::min<Index>(usable_threads(threads), m / 65536)));
  std::vector<std::array<double, 2 * D>> share_bounds(static_cast<std::size_t>(shares));
  SPHCORE_OMP_PARALLEL_FOR(schedule(static, 1) num_threads(shares))
  for (int share = 0; share < shares; ++share) {
    std::array<double, 2 * D> b;
    for (int a = 0; a < D; ++a) b[a] = b[D + a] = at(m * share / shares, a);
    for (Index i = m * share / shares; i < m * (share + 1) / shares; ++i)
      for (int a = 0; a < D; ++a) {
        const double v = at(i, a);
        b[a] = v < b[a] ? v : b[a];
        b[D + a] = v > b[D + a] ? v : b[D + a];
      }
    share_bounds[static_cast<std::size_t>(share)] = b;
  }
  for (int a = 0; a < D; ++a) {
    low[a] = share_bounds[0][a];
    high[a] = share_bounds[0][D + a];
    for (const auto& b : share_bounds) {
      low[a] = std::min(low[a], b[a]);
      high[a] = std::max(high[a], b[D + a]);
    }
  }
}

// The queries' bounding box (m >= 1): `low` and `high` from query_bounds.
template <int D>
void shape_query_grid(PointsRef<double, D> at, const PeriodicBox<D>& box, const std::array<double, D>& low,
                      const std::array<double, D>& high, double factor, QueryGrid<D>& g) {
  const Index m = at.rows();
  std::array<double, D> extent{};
  double volume = 1;
  int spread = 0;  // axes with a positive extent
  for (int a = 0; a < D; ++a) {
    if (box.periodic(a)) {
      g.lo[a] = 0;
      extent[a] = g.length[a] = box.length[a];
    } else {
      g.lo[a] = low[a];
      extent[a] = high[a] - low[a];
      g.length[a] = 0;
    }
    if (extent[a] > 0) {
      volume *= extent[a];
      ++spread;
    }
  }
  const double spacing = spread > 0 ? std::pow(volume / double(m), 1.0 / spread) : 1.0;
  double edge = factor * spacing;
  for (int pass = 0; pass < 64; ++pass, edge *= 1.25) {
    Index total = 1;
    for (int a = 0; a < D; ++a) {
      const double count = extent[a] > 0 ? std::floor(extent[a] / edge) : 1.0;
      g.cells[a] = Index(std::max(1.0, std::min(count, double(kMaxQueryCells))));
      total = total > kMaxQueryCells / g.cells[a] ? kMaxQueryCells + 1 : total * g.cells[a];
    }
    if (total <= kMaxQueryCells) break;
  }
  Index stride = 1;
  for (int a = D - 1; a >= 0; --a) {
    g.edge[a] = extent[a] > 0 ? extent[a] / double(g.cells[a]) : 1.0;
    g.stride[a] = stride;
    stride *= g.cells[a];
  }
}

// The cell of coordinate v on axis a (clamped: the bounding box's top face is in the last cell).
// Past the clamps c is at least 1, so the conversion truncates it to its floor (no call to
// std::floor, a library call on baseline x86-64).
template <int D>
Index query_cell(const QueryGrid<D>& g, int a, double v) {
  const double c = (v - g.lo[a]) / g.edge[a];
  return c < 1 ? 0 : (c >= double(g.cells[a] - 1) ? g.cells[a] - 1 : Index(c));
}

// The queries in cell order (a stable counting sort, on threads): g.start[c] the first position
// of cell c, g.order the query at each position.
template <int D>
Buffer<Index> query_keys(PointsRef<double, D> at, const QueryGrid<D>& g, int threads) {
  (void)threads;  // unused without OpenMP
  const Index m = at.rows();
  Buffer<Index> key(static_cast<std::size_t>(m));
  SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(threads))
  for (Index i = 0; i < m; ++i) {
    Index k = 0;
    for (int a = 0; a < D; ++a) k += query_cell(g, a, at(i, a)) * g.stride[a];
    key[i] = k;
  }
  return key;
}

template <int D>
Index cell_count(const QueryGrid<D>& g) {
  Index total = 1;
  for (int a = 0; a < D; ++a) total *= g.cells[a];
  return total;
}

// The queries sorted by their keys (query_keys of the grid's present shape).
template <int D>
void sort_queries(const Buffer<Index>& key, QueryGrid<D>& g, int threads) {
  list_by_bucket(key.data(), key.data(), Index(key.size()), cell_count(g), threads, g.start, g.order);
}

// The number of cells of g that hold a query, from the queries' keys (without sorting them): the
// threads mark the cells of their shares of the queries, then count their shares of the cells.
template <int D>
Index occupied_cells(const Buffer<Index>& key, const QueryGrid<D>& g, int threads) {
  const Index m = Index(key.size()), cells = cell_count(g);
  const int workers = usable_threads(threads);
  (void)workers;                                                                  // unused without OpenMP
  std::vector<std::atomic<unsigned char>> held(static_cast<std::size_t>(cells));  // zeroed
  SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(workers))
  for (Index i = 0; i < m; ++i) held[key[i]].store(1, std::memory_order_relaxed);
  Index occupied = 0;
  SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(workers) reduction(+ : occupied))
  for (Index c = 0; c < cells; ++c) occupied += held[c].load(std::memory_order_relaxed);
  return occupied;
}

// After sort_queries: the queries' coordinates in cell order.
template <int D>
void place_queries(PointsRef<double, D> at, QueryGrid<D>& g, int threads) {
  (void)threads;  // unused without OpenMP
  const Index m = at.rows();
  for (auto& column : g.x) column.resize(static_cast<std::size_t>(m));
  SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(threads))
  for (Index t = 0; t < m; ++t)
    for (int a = 0; a < D; ++a) g.x[a][t] = at(g.order[t], a);
}

}  // namespace detail
}  // namespace sphcore
