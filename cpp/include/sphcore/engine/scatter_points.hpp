// Values and gradients at arbitrary points with each particle's own smoothing length, by scattering (namespace
// detail): the queries are sorted into a grid of cells, and each particle visits only the cells
// its support reaches, axis by axis, with the reach left on the later axes shrunk by the distance
// already used on the earlier ones (so the cells visited hug the sphere of its support), then tests
// the queries of each cell in one contiguous loop. Unlike the point path (point_values.hpp), which
// tests every particle of each level within that level's largest support of the query's cell, the
// work follows the pairs: on clustered particles with h over decades this is what makes values at
// points cost about what scatter_to_grid costs.
//
// Determinism: the tasks are the cells along axis 0; each particle image is listed under the tasks
// it reaches, in slot order, and each task writes only its own queries. A query's sums are then
// formed over the particles in slot order and their images in a fixed order, whatever the grid,
// the other queries or the threads (a pair outside the support adds nothing, not even a rounding).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <exception>
#include <initializer_list>
#include <type_traits>
#include <vector>

#include "sphcore/detail/counting_sort.hpp"
#include "sphcore/engine/outputs.hpp"
#include "sphcore/engine/pair_pass.hpp"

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

// The per-query sums, in sorted order: count, s0 = sum V_j W and a0 = sum V_j A_j W (F per query);
// for gradients also s1 = sum V_j grad W and ag = sum V_j A_j grad W, axis-major (s1[a m + u],
// ag[(f D + a) m + u]) so that the pair loop reads them in sequence.
struct PointSums {
  std::vector<double> count, s0, a0, s1, ag;
  Index m = 0;
};

// One particle image for the cell walk: its position, its support and its weights.
template <int D>
struct ScatterSource {
  Vector<double, D> position;
  double reach2, inverse_h, norm, weight;
  const double* weighted;  // F values
};

// The terms of the pair of query u with the particle image p: the offset dx = y_u - x_j, the
// kernel w, the slope (with Moments::full) dW/dr / r, zero at r = 0, and whether the pair is
// counted in the support; w and slope are zero outside the image's reach. Returns the pair is
// within reach.
template <Moments Mo, int D, class Kernel>
SPHCORE_ALWAYS_INLINE bool scatter_pair(const Kernel& kernel, const double* const (&x)[D], Index u,
                                        const ScatterSource<D>& p, double (&dx)[D], double& w, double& slope,
                                        double& counted) {
  constexpr double R = double(Kernel::radius());
  double r2 = 0;
  for (int a = 0; a < D; ++a) {
    dx[a] = x[a][u] - p.position[a];
    r2 += dx[a] * dx[a];
  }
  const double r = std::sqrt(r2), q = r * p.inverse_h;
  const bool inside = r2 <= p.reach2;
  w = inside ? p.norm * pair_kernel<D>(kernel, q) : 0.0;
  counted = inside && q <= R ? 1.0 : 0.0;
  if constexpr (Mo == Moments::full)
    slope = inside && r > 0 ? p.norm * p.inverse_h * kernel.template df<D>(q) / r : 0.0;
  return inside;
}

// The pairs of the particle image p with the sorted queries [b, e): those inside its support add
// to the queries' sums (with Moments::full, the gradients' too: grad_y W = slope (y - x_j)); Lean
// sums only the fields' (when the outputs are the plain sums, without the count or the kernel's).
// One field runs in a loop the compiler vectorises; more fields skip the pairs out of reach.
template <Moments Mo, bool Lean, int D, class Kernel>
void add_pairs(const Kernel& kernel, const QueryGrid<D>& g, const ScatterSource<D>& p, Index nf, Index b, Index e,
               PointSums& sums) {
  constexpr bool full = Mo == Moments::full;
  const double V = p.weight, A = p.weighted[0];
  double* const count = sums.count.data();
  double* const s0 = sums.s0.data();
  double* const a0 = sums.a0.data();
  double* const s1 = sums.s1.data();
  double* const ag = sums.ag.data();
  const Index m = sums.m;
  const double* x[D];
  for (int a = 0; a < D; ++a) x[a] = g.x[a].data();
  if (nf == 1) {
    SPHCORE_OMP_SIMD
    for (Index u = b; u < e; ++u) {
      double dx[D], w, slope = 0, counted;
      scatter_pair<Mo>(kernel, x, u, p, dx, w, slope, counted);
      if constexpr (!Lean) {
        count[u] += counted;
        s0[u] += V * w;
      }
      a0[u] += A * w;
      if constexpr (full)
        for (int a = 0; a < D; ++a) {
          if constexpr (!Lean) s1[a * m + u] += V * (slope * dx[a]);
          ag[a * m + u] += A * (slope * dx[a]);
        }
    }
    return;
  }
  for (Index u = b; u < e; ++u) {
    double dx[D], w, slope = 0, counted;
    if (!scatter_pair<Mo>(kernel, x, u, p, dx, w, slope, counted)) continue;
    if constexpr (!Lean) {
      count[u] += counted;
      s0[u] += V * w;
    }
    for (Index f = 0; f < nf; ++f) a0[u * nf + f] += p.weighted[f] * w;
    if constexpr (full)
      for (int a = 0; a < D; ++a) {
        if constexpr (!Lean) s1[a * m + u] += V * (slope * dx[a]);
        for (Index f = 0; f < nf; ++f) ag[(f * D + a) * m + u] += p.weighted[f] * (slope * dx[a]);
      }
  }
}

// Visits the cells of axes Axis.. within reach of the particle image p, given the squared distance
// `used` to the cells of the earlier axes and the linear index `base` of those cells. On the last
// axis the cells in reach are consecutive, so are their queries: one range per periodic image.
template <Moments Mo, bool Lean, int Axis, int D, class Kernel>
void visit_query_cells(const Kernel& kernel, const QueryGrid<D>& g, const ScatterSource<D>& p, Index nf, double used,
                       Index base, PointSums& sums) {
  if constexpr (Axis == D) {  // 1 D: the cell of axis 0
    add_pairs<Mo, Lean>(kernel, g, p, nf, g.start[base], g.start[base + 1], sums);
  } else {
    const double remaining = p.reach2 - used;
    if (remaining < 0) return;
    const double reach = std::sqrt(remaining);
    const double edge = g.edge[Axis], lo = g.lo[Axis], x = p.position[Axis];
    const Index n = g.cells[Axis];
    Index first = floor_index((x - reach - lo) / edge), last = floor_index((x + reach - lo) / edge);
    if (!(g.length[Axis] > 0)) {  // an open axis: the grid's cells only
      first = std::max<Index>(first, 0);
      last = std::min<Index>(last, n - 1);
    }
    for (Index c = first; c <= last;) {
      // On a periodic axis, unwrapped cell c is cell w of the image `period` boxes away.
      const Index period = floor_div(c, n);
      const Index w = c - period * n;
      ScatterSource<D> image = p;
      image.position[Axis] -= double(period) * g.length[Axis];
      if constexpr (Axis == D - 1) {
        const Index w1 = std::min(n - 1, w + (last - c));
        add_pairs<Mo, Lean>(kernel, g, image, nf, g.start[base + w], g.start[base + w1 + 1], sums);
        c += w1 - w + 1;
      } else {
        const double cell_lo = lo + double(c) * edge;
        const double d = std::max({0.0, cell_lo - x, x - (cell_lo + edge)});
        if (used + d * d <= p.reach2)
          visit_query_cells<Mo, Lean, Axis + 1>(kernel, g, image, nf, used + d * d, base + w * g.stride[Axis], sums);
        ++c;
      }
    }
  }
}

// Values (with the count and the kernel sum), and with Moments::full the gradients, at the Job's
// points with each particle's own h: the Job's per-particle arrays (weight, weighted, inverse_h,
// norm, reach2, in the search's order) are scattered into the queries' grid, then each query's
// outputs are written by finish(). Not for the corrections, which need a second pass over each
// query's pairs.
template <Moments Mo, int D, class Kernel>
void scatter_values(const Kernel& kernel, const Job<D>& job, int threads) {
  const LevelledGrid<D>& search = job.search;
  const Index n = Index(search.size()), m = job.at.rows(), nf = job.nf;
  QueryGrid<D> g;
  // Cells of about the queries' mean spacing, or twice it when the queries are spread out (at most
  // a few per occupied cell, as on a grid): fewer cells to walk, a few more queries to test.
  shape_query_grid(job.at, search.box(), 1.0, g);
  const Index occupied = occupied_cells(job.at, g, threads);
  if (double(m) < 4.0 * double(std::max<Index>(occupied, 1))) shape_query_grid(job.at, search.box(), 2.0, g);
  sort_queries(job.at, g, threads);
  place_queries(job.at, g, threads);

  // Entries: each particle image along axis 0 with the cells of axis 0 it reaches, listed under
  // each task (a run of cells along axis 0) it reaches, in slot order: counted, written and
  // listed on the threads.
  const Index run = D == 1 ? 64 : 1;
  const Index n0 = g.cells[0], tasks = (n0 + run - 1) / run;
  const double edge0 = g.edge[0], lo0 = g.lo[0], period0 = g.length[0];
  // Calls emit(shift, first cell, last cell) for each image of particle s (one per period of its
  // unwrapped range of cells).
  auto images_of = [&](Index s, auto&& emit) {
    const double x = search.coordinate(0)[s], reach = std::sqrt(job.reach2[s]);
    Index first = floor_index((x - reach - lo0) / edge0), last = floor_index((x + reach - lo0) / edge0);
    if (!(period0 > 0)) {
      first = std::max<Index>(first, 0);
      last = std::min<Index>(last, n0 - 1);
    }
    for (Index c = first; c <= last;) {
      const Index period = floor_div(c, n0);
      const Index w0 = c - period * n0, w1 = std::min(n0 - 1, w0 + (last - c));
      emit(-double(period) * period0, w0, w1);
      c += w1 - w0 + 1;
    }
  };
  const ImageList images = list_images(n, threads, images_of);
  std::vector<Index> task_start, entries;
  list_by_bucket(images.first.data(), images.last.data(), images.size(), tasks, threads, task_start, entries, run);

  PointSums sums;
  sums.count.assign(static_cast<std::size_t>(m), 0.0);
  sums.s0.assign(static_cast<std::size_t>(m), 0.0);
  sums.a0.assign(static_cast<std::size_t>(m * nf), 0.0);
  sums.m = m;
  if (Mo == Moments::full) {
    sums.s1.assign(static_cast<std::size_t>(m * D), 0.0);
    sums.ag.assign(static_cast<std::size_t>(m * nf * D), 0.0);
  }
  constexpr Index kPrefetch = 8;  // entries ahead whose particle is fetched
  // The plain sums need neither the count nor the kernel's sums (nor its slopes').
  const bool lean = !job.request.normalize && job.request.correction == Correction::none &&
                    job.out.neighbours == nullptr && job.out.kernel_sum == nullptr;
  std::exception_ptr error;
  SPHCORE_OMP_PARALLEL_FOR(schedule(dynamic, 1) num_threads(threads))
  for (Index task = 0; task < tasks; ++task) {
    if (job.interrupt->stopped()) continue;
    try {
      const Index c0 = task * run, c1 = std::min(n0, c0 + run) - 1;
      // The task's loops compiled for the call's instruction set (the pair loops vectorise at its
      // width; they do not depend on it, so neither do the sums).
      auto walk = [&](auto lean) {
        constexpr bool kLean = decltype(lean)::value;
        const Index k_end = task_start[task + 1];
        for (Index k = task_start[task]; k < k_end && !job.interrupt->stopped(); ++k) {
          // A task's particles lie anywhere in the arrays: fetch those a few entries on while
          // this one is summed.
          if (k + kPrefetch < k_end) {
            const Index ahead = images.particle[entries[k + kPrefetch]];
            for (int a = 0; a < D; ++a) __builtin_prefetch(search.coordinate(a) + ahead);
            __builtin_prefetch(job.reach2 + ahead);
            __builtin_prefetch(job.inverse_h + ahead);
            __builtin_prefetch(job.norm + ahead);
            __builtin_prefetch(job.weight + ahead);
            __builtin_prefetch(job.weighted + ahead * nf);
          }
          const Index entry = entries[k];
          const Index s = images.particle[entry];
          ScatterSource<D> p{Vector<double, D>(), job.reach2[s], job.inverse_h[s],
                             job.norm[s],         job.weight[s], job.weighted + s * nf};
          for (int a = 0; a < D; ++a) p.position[a] = search.coordinate(a)[s];
          p.position[0] += images.shift[entry];
          for (Index c = std::max(c0, images.first[entry]); c <= std::min(c1, images.last[entry]); ++c) {
            const double cell_lo = lo0 + double(c) * edge0;
            const double d = std::max({0.0, cell_lo - p.position[0], p.position[0] - (cell_lo + edge0)});
            if (d * d > p.reach2) continue;
            visit_query_cells<Mo, kLean, 1>(kernel, g, p, nf, d * d, c * g.stride[0], sums);
          }
          job.interrupt->poll();  // a task can hold many particles: each one is a unit of work
        }
      };
      lanes::with_lanes(job.simd, [&](auto) {
        if (lean)
          walk(std::true_type{});
        else
          walk(std::false_type{});
      });
    } catch (...) {
      SPHCORE_OMP(critical(sphcore_scatter_points_error))
      if (!error) error = std::current_exception();
    }
  }
  if (error) std::rethrow_exception(error);
  if (job.interrupt->stopped()) return;

  std::vector<double> buffer(static_cast<std::size_t>(Accumulator<D>::buffer_size(nf)));
  Accumulator<D> acc(buffer.data(), nf);
  for (Index u = 0; u < m; ++u) {
    acc.reset(nf, Mo);
    acc.count = static_cast<std::int64_t>(sums.count[u]);
    acc.s0 = sums.s0[u];
    for (Index f = 0; f < nf; ++f) acc.a0[f] = sums.a0[u * nf + f];
    if constexpr (Mo == Moments::full) {
      for (int a = 0; a < D; ++a) acc.s1[a] = sums.s1[a * m + u];
      for (Index f = 0; f < nf * D; ++f) acc.ag[f] = sums.ag[f * m + u];
    }
    finish<Mo>(job, g.order[u], acc);
  }
}

}  // namespace detail
}  // namespace sphcore
