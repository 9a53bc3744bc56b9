// The queries of the scatter at points (namespace detail): sorted into a grid of cells, in cell
// order, so that the queries of a run of cells are one contiguous range (engine/scatter_points.hpp).
#pragma once

#include <algorithm>
#include <array>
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
  std::array<std::vector<double>, D> x;
};

// The grid's shape for the queries `at` (inside the box on periodic axes): cells of about
// `factor` times the queries' mean spacing over their bounding box (the box on periodic axes), at
// most kMaxQueryCells in all.
inline constexpr Index kMaxQueryCells = Index(1) << 24;

template <int D>
void shape_query_grid(PointsRef<double, D> at, const PeriodicBox<D>& box, double factor, QueryGrid<D>& g) {
  const Index m = at.rows();
  std::array<double, D> extent{};
  double volume = 1;
  int spread = 0;  // axes with a positive extent
  for (int a = 0; a < D; ++a) {
    if (box.periodic(a)) {
      g.lo[a] = 0;
      extent[a] = g.length[a] = box.length[a];
    } else {
      const double low = at.col(a).minCoeff(), high = at.col(a).maxCoeff();
      g.lo[a] = low;
      extent[a] = high - low;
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
template <int D>
Index query_cell(const QueryGrid<D>& g, int a, double v) {
  const double c = std::floor((v - g.lo[a]) / g.edge[a]);
  return c <= 0 ? 0 : (c >= double(g.cells[a] - 1) ? g.cells[a] - 1 : Index(c));
}

// The queries in cell order (a stable counting sort, on threads): g.start[c] the first position
// of cell c, g.order the query at each position.
template <int D>
std::vector<Index> query_keys(PointsRef<double, D> at, const QueryGrid<D>& g, int threads) {
  (void)threads;  // unused without OpenMP
  const Index m = at.rows();
  std::vector<Index> key(static_cast<std::size_t>(m));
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

template <int D>
void sort_queries(PointsRef<double, D> at, QueryGrid<D>& g, int threads) {
  const std::vector<Index> key = query_keys(at, g, threads);
  list_by_bucket(key.data(), key.data(), at.rows(), cell_count(g), threads, g.start, g.order);
}

// The number of cells of g that hold a query (without sorting them).
template <int D>
Index occupied_cells(PointsRef<double, D> at, const QueryGrid<D>& g, int threads) {
  const std::vector<Index> key = query_keys(at, g, threads);
  std::vector<unsigned char> held(static_cast<std::size_t>(cell_count(g)), 0);
  Index occupied = 0;
  for (const Index k : key) {
    occupied += held[k] ? 0 : 1;
    held[k] = 1;
  }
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
