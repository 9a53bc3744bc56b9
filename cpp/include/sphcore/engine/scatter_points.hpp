// Values, gradients and corrected values and gradients at arbitrary points with each particle's
// own smoothing length, by scattering (namespace detail): the queries are sorted into a grid of
// cells (search/query_grid.hpp), and each particle visits only the cells its support reaches,
// axis by axis, with the reach left on the later axes shrunk by the distance already used on the
// earlier ones (so the cells visited hug the sphere of its support), then tests the queries of
// each cell in one contiguous loop. Unlike the point path (point_values.hpp), which tests every
// particle of each level within that level's largest support of the query's cell, the work
// follows the pairs: on clustered particles with h over decades this is what makes values at
// points cost about what scatter_to_grid costs. A correction, which needs each query's first sums
// before its centred moments (correction.hpp), walks a task's particles three times over the
// task's own sums instead of recording each query's pairs.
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
#include "sphcore/search/query_grid.hpp"

namespace sphcore {
namespace detail {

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

// The sums of one task's queries, by their index t from the task's first sorted query, each sum
// a column over t ([k * n + t]) so that the pair loops read and write them in sequence; a0 is
// [t * nf + f].
//   pass 1  count, s0 = sum V_j W, a0 = sum V_j A_j W; with Moments::full s1 = sum V_j grad W and
//           ag = sum V_j A_j grad W ([(f D + a) n + t]); with a correction the heaviest pair's
//           V_j W and its separation d_j = x_j - y, the anchor (correction.hpp)
//   pass 2  the centroid's offset from the anchor, sum V_j W (d_j - anchor), then / s0
//   pass 3  over e_j = d_j - anchor - offset: linear, the covariance's upper triangle sum V_j W
//           e_a e_b and the field moments sum V_j A_j W e ([(f D + a) n + t]); Bonet-Lok, G =
//           sum V_j (g_j - W_j s1 / s0) e_j^T ([(a D + b) n + t]) and its size. Divided by s0 after.
// The gather forms the same sums from its records of each query's pairs (moments.hpp,
// correction.hpp) for the other smoothing modes.
template <int D>
struct TaskSums {
  static constexpr int kUpper = D * (D + 1) / 2;
  // The upper triangle's entries k = (a, b), b >= a, row by row: a at 2 k, b at 2 k + 1.
  static constexpr std::array<int, 2 * kUpper> kEntries = [] {
    std::array<int, 2 * kUpper> entries{};
    for (int a = 0, k = 0; a < D; ++a)
      for (int b = a; b < D; ++b, ++k) {
        entries[2 * k] = a;
        entries[2 * k + 1] = b;
      }
    return entries;
  }();
  Index n = 0, nf = 1;
  std::vector<double> count, s0, a0, s1, ag, heaviest, anchor, offset, slope, slope_size, centred, size, moments;
  void start(Index queries, Index fields, Moments mo, Correction correction) {
    n = queries;
    nf = fields;
    auto zero = [](std::vector<double>& v, Index k) { v.assign(static_cast<std::size_t>(k), 0.0); };
    zero(count, n);
    zero(s0, n);
    zero(a0, n * nf);
    if (mo == Moments::full) {
      zero(s1, n * D);
      zero(ag, n * nf * D);
    }
    if (correction == Correction::none) return;
    heaviest.assign(static_cast<std::size_t>(n), -1.0);
    zero(anchor, n * D);
    zero(offset, n * D);
    if (correction == Correction::linear) {
      zero(centred, n * kUpper);
      zero(moments, n * nf * D);
    } else {
      zero(slope, n * D);
      zero(slope_size, n);
      zero(centred, n * D * D);
      zero(size, n);
    }
  }
};

// Pass 1 over the pairs of a particle image p with the task's queries [b, e): those inside its
// support add to the sums (Lean: only the fields', when the outputs are the plain sums; Record:
// the heaviest pair too). One field runs in a loop the compiler vectorises; more fields skip the
// pairs out of reach.
template <Moments Mo, bool Lean, bool Record, int D>
struct FirstPass {
  TaskSums<D>& sums;
  template <class Kernel>
  SPHCORE_ALWAYS_INLINE void operator()(const Kernel& kernel, const ScatterSource<D>& p, const double* const (&x)[D],
                                        Index b, Index e) const {
    constexpr bool full = Mo == Moments::full;
    const double V = p.weight, A = p.weighted[0];
    double* const count = sums.count.data();
    double* const s0 = sums.s0.data();
    double* const a0 = sums.a0.data();
    double* const s1 = sums.s1.data();
    double* const ag = sums.ag.data();
    double* const heaviest = sums.heaviest.data();
    double* const anchor = sums.anchor.data();
    const Index n = sums.n, nf = sums.nf;
    auto record = [&](Index u, bool inside, double w, const double (&dx)[D]) {
      if constexpr (Record) {  // the first of equals, as the gather's records take it
        const double vw = V * w;
        const bool heavier = inside && vw > heaviest[u];
        heaviest[u] = heavier ? vw : heaviest[u];
        for (int a = 0; a < D; ++a) anchor[a * n + u] = heavier ? -dx[a] : anchor[a * n + u];
      }
    };
    if (nf == 1) {
      SPHCORE_OMP_SIMD
      for (Index u = b; u < e; ++u) {
        double dx[D], w, slope = 0, counted;
        const bool inside = scatter_pair<Mo>(kernel, x, u, p, dx, w, slope, counted);
        if constexpr (!Lean) {
          count[u] += counted;
          s0[u] += V * w;
        }
        a0[u] += A * w;
        if constexpr (full)
          for (int a = 0; a < D; ++a) {
            if constexpr (!Lean) s1[a * n + u] += V * (slope * dx[a]);
            ag[a * n + u] += A * (slope * dx[a]);
          }
        record(u, inside, w, dx);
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
          if constexpr (!Lean) s1[a * n + u] += V * (slope * dx[a]);
          for (Index f = 0; f < nf; ++f) ag[(f * D + a) * n + u] += p.weighted[f] * (slope * dx[a]);
        }
      record(u, true, w, dx);
    }
  }
};

// Pass 2: the weighted separations from the anchor (a pair out of reach adds an exact zero).
template <int D>
struct CentroidPass {
  TaskSums<D>& sums;
  template <class Kernel>
  SPHCORE_ALWAYS_INLINE void operator()(const Kernel& kernel, const ScatterSource<D>& p, const double* const (&x)[D],
                                        Index b, Index e) const {
    const double V = p.weight;
    const double* const anchor = sums.anchor.data();
    double* const offset = sums.offset.data();
    const Index n = sums.n;
    SPHCORE_OMP_SIMD
    for (Index u = b; u < e; ++u) {
      double dx[D], w, slope, counted;
      scatter_pair<Moments::values>(kernel, x, u, p, dx, w, slope, counted);
      for (int a = 0; a < D; ++a) offset[a * n + u] += V * w * (-dx[a] - anchor[a * n + u]);
    }
  }
};

// Pass 3: the centred moments of the linear correction (Linear) or of Bonet-Lok's. One field
// runs in a loop the compiler vectorises (Single), more fields skip the pairs out of reach.
template <bool Linear, int D>
struct CentredPass {
  TaskSums<D>& sums;
  template <bool Single, class Kernel>
  SPHCORE_ALWAYS_INLINE void pairs(const Kernel& kernel, const ScatterSource<D>& p, const double* const (&x)[D],
                                   Index b, Index e) const {
    constexpr Moments kMo = Linear ? Moments::values : Moments::full;
    const double* const anchor = sums.anchor.data();
    const double* const offset = sums.offset.data();
    const double* const mean_slope = sums.slope.data();
    const double* const slope_size = sums.slope_size.data();
    double* const centred = sums.centred.data();
    double* const moments = sums.moments.data();
    double* const size = sums.size.data();
    const Index n = sums.n, nf = Single ? 1 : sums.nf;
    const double V = p.weight;
    SPHCORE_OMP_SIMD
    for (Index u = b; u < e; ++u) {
      double dx[D], w, slope = 0, counted, c[D];
      const bool inside = scatter_pair<kMo>(kernel, x, u, p, dx, w, slope, counted);
      if (!Single && !inside) continue;
      for (int a = 0; a < D; ++a) {  // read whether inside or not, so that the loop has no branch
        const double centred_a = (-dx[a] - anchor[a * n + u]) - offset[a * n + u];
        c[a] = inside ? centred_a : 0.0;
      }
      if constexpr (Linear) {
        const double vw = V * w;
        for (int k = 0; k < TaskSums<D>::kUpper; ++k)  // a trip count the compiler unrolls
          centred[k * n + u] += vw * (c[TaskSums<D>::kEntries[2 * k]] * c[TaskSums<D>::kEntries[2 * k + 1]]);
        for (Index f = 0; f < nf; ++f)
          for (int a = 0; a < D; ++a) moments[(f * D + a) * n + u] += (p.weighted[f] * w) * c[a];
      } else {
        double g2 = 0, e2 = 0;
        for (int a = 0; a < D; ++a) {
          const double g = slope * dx[a], m = mean_slope[a * n + u];
          g2 += g * g;
          e2 += c[a] * c[a];
          for (int d = 0; d < D; ++d) centred[(a * D + d) * n + u] += V * ((g - w * m) * c[d]);
        }
        size[u] += V * (std::sqrt(g2) + w * slope_size[u]) * std::sqrt(e2);
      }
    }
  }
  template <class Kernel>
  SPHCORE_ALWAYS_INLINE void operator()(const Kernel& kernel, const ScatterSource<D>& p, const double* const (&x)[D],
                                        Index b, Index e) const {
    if (sums.nf == 1)
      pairs<true>(kernel, p, x, b, e);
    else
      pairs<false>(kernel, p, x, b, e);
  }
};

// Visits the cells of axes Axis.. within reach of the particle image p, given the squared distance
// `used` to the cells of the earlier axes and the linear index `base` of those cells. On the last
// axis the cells in reach are consecutive, so are their queries: one range per periodic image,
// given to pass(kernel, image, x, b, e) in the task's indices (from its first query u0; x is
// the queries' coordinates from there).
template <int Axis, int D, class Kernel, class Pass>
SPHCORE_ALWAYS_INLINE void visit_query_cells(const Kernel& kernel, const QueryGrid<D>& g, const ScatterSource<D>& p,
                                             double used, Index base, Index u0, const double* const (&x)[D],
                                             const Pass& pass) {
  if constexpr (Axis == D) {  // 1 D: the cell of axis 0
    pass(kernel, p, x, g.start[base] - u0, g.start[base + 1] - u0);
  } else {
    const double remaining = p.reach2 - used;
    if (remaining < 0) return;
    const double reach = std::sqrt(remaining);
    const double edge = g.edge[Axis], lo = g.lo[Axis], position = p.position[Axis];
    const Index n = g.cells[Axis];
    Index first = floor_index((position - reach - lo) / edge), last = floor_index((position + reach - lo) / edge);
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
        pass(kernel, image, x, g.start[base + w] - u0, g.start[base + w1 + 1] - u0);
        c += w1 - w + 1;
      } else {
        const double cell_lo = lo + double(c) * edge;
        const double d = std::max({0.0, cell_lo - position, position - (cell_lo + edge)});
        if (used + d * d <= p.reach2)
          visit_query_cells<Axis + 1>(kernel, g, image, used + d * d, base + w * g.stride[Axis], u0, x, pass);
        ++c;
      }
    }
  }
}

// The particle images listed under the tasks (runs of cells along axis 0), as each pass walks them.
struct ScatterEntries {
  ImageList images;
  std::vector<Index> task_start, entries;
  Index run = 1, tasks = 0;
};

// One pass of a task (its cells c0..c1 of axis 0, its queries from u0): every particle image
// listed under it, in slot order, through the cells it reaches, in the call's instruction set.
template <int D, class Kernel, class Pass>
void walk_task(const Kernel& kernel, const Job<D>& job, const QueryGrid<D>& g, const ScatterEntries& list, Index task,
               Index u0, const Pass& pass) {
  const LevelledGrid<D>& search = job.search;
  const ImageList& images = list.images;
  const Index* const entries = list.entries.data();
  const Index nf = job.nf, c0 = task * list.run, c1 = std::min(g.cells[0], c0 + list.run) - 1;
  const double edge0 = g.edge[0], lo0 = g.lo[0];
  const double* x[D];
  for (int a = 0; a < D; ++a) x[a] = g.x[a].data() + u0;
  constexpr Index kPrefetch = 8;  // entries ahead whose particle is fetched
  // The pair loops vectorise at the set's width; they do not depend on it, so neither do the sums.
  lanes::with_lanes(job.simd, [&](auto) {
    const Index k_end = list.task_start[task + 1];
    for (Index k = list.task_start[task]; k < k_end && !job.interrupt->stopped(); ++k) {
      // A task's particles lie anywhere in the arrays: fetch those a few entries on while this
      // one is summed.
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
        visit_query_cells<1>(kernel, g, p, d * d, c * g.stride[0], u0, x, pass);
      }
      job.interrupt->poll();  // a task can hold many particles: each one is a unit of work
    }
  });
}

// The outputs of the task's queries [u0, u0 + sums.n) from its sums.
template <Moments Mo, int D>
void finish_task(const Job<D>& job, const QueryGrid<D>& g, Index u0, const TaskSums<D>& sums, Accumulator<D>& acc) {
  const Index n = sums.n, nf = sums.nf;
  const Correction correction = job.request.correction;
  for (Index t = 0; t < n; ++t) {
    acc.reset(nf, Mo);
    acc.count = static_cast<std::int64_t>(sums.count[t]);
    acc.s0 = sums.s0[t];
    for (Index f = 0; f < nf; ++f) acc.a0[f] = sums.a0[t * nf + f];
    if constexpr (Mo == Moments::full) {
      for (int a = 0; a < D; ++a) acc.s1[a] = sums.s1[a * n + t];
      for (Index f = 0; f < nf * D; ++f) acc.ag[f] = sums.ag[f * n + t];
    }
    // The centred moments of the correction, divided by s0 as centred_moments() gives them.
    auto centred = [&](bool linear) {
      CentredMoments<D> c;
      const double s0 = acc.s0;
      for (int a = 0; a < D; ++a) c.centroid[a] = sums.anchor[a * n + t] + sums.offset[a * n + t];
      if (linear) {
        for (int a = 0, k = 0; a < D; ++a)
          for (int b = a; b < D; ++b, ++k) c.covariance(a, b) = c.covariance(b, a) = sums.centred[k * n + t] / s0;
        for (Index f = 0; f < nf * D; ++f) acc.a1[f] = sums.moments[f * n + t] / s0;
      } else {
        for (int a = 0; a < D; ++a)
          for (int b = 0; b < D; ++b) c.bonet_lok(a, b) = sums.centred[(a * D + b) * n + t] / s0;
        c.bonet_lok_size = sums.size[t] / s0;
      }
      return c;
    };
    if (correction == Correction::none)
      finish<Mo>(job, g.order[u0 + t], acc);
    else
      finish<Mo>(job, g.order[u0 + t], acc, centred);
  }
}

// Values (with the count and the kernel sum), gradients with Moments::full, and the corrected
// values and gradients at the Job's points with each particle's own h: the Job's per-particle
// arrays (weight, weighted, inverse_h, norm, reach2, in the search's order) are scattered into the
// queries' grid. Each task (a cell of axis 0, its queries contiguous) runs its passes over its own
// sums, held by its thread (one pass, or three for a correction, whose second and third need each
// query's first-pass sums), and writes its queries' outputs (finish()).
template <Moments Mo, int D, class Kernel>
void scatter_values(const Kernel& kernel, const Job<D>& job, int threads) {
  const LevelledGrid<D>& search = job.search;
  const Index n = Index(search.size()), nf = job.nf;
  const Correction correction = Mo == Moments::full ? job.request.correction : Correction::none;
  if (job.at.rows() == 0) return;
  QueryGrid<D> g;
  // Cells of about the queries' mean spacing, or twice it when the queries are spread out (at most
  // a few per occupied cell, as on a grid): fewer cells to walk, a few more queries to test.
  std::array<double, D> low, high;
  query_bounds<D>(job.at, threads, low, high);
  shape_query_grid<D>(job.at, search.box(), low, high, 1.0, g);
  Buffer<Index> key = query_keys(job.at, g, threads);
  if (double(job.at.rows()) < 4.0 * double(std::max<Index>(occupied_cells(key, g, threads), 1))) {
    shape_query_grid<D>(job.at, search.box(), low, high, 2.0, g);
    key = query_keys(job.at, g, threads);
  }
  sort_queries(key, g, threads);
  place_queries(job.at, g, threads);

  // Entries: each particle image along axis 0 with the cells of axis 0 it reaches, listed under
  // each task (a run of cells along axis 0) it reaches, in slot order: counted, written and
  // listed on the threads.
  ScatterEntries list;
  list.run = D == 1 ? 64 : 1;
  const Index n0 = g.cells[0];
  list.tasks = (n0 + list.run - 1) / list.run;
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
  list.images = list_images(n, threads, images_of);
  list_by_bucket(list.images.first.data(), list.images.last.data(), list.images.size(), list.tasks, threads,
                 list.task_start, list.entries, list.run);

  // The plain sums need neither the count nor the kernel's sums (nor its slopes').
  const bool lean = !job.request.normalize && correction == Correction::none && job.out.neighbours == nullptr &&
                    job.out.kernel_sum == nullptr;
  std::exception_ptr error;
  SPHCORE_OMP(parallel num_threads(threads))
  {
    TaskSums<D> sums;
    std::vector<double> buffer(static_cast<std::size_t>(Accumulator<D>::buffer_size(nf)));
    Accumulator<D> acc(buffer.data(), nf);
    SPHCORE_OMP_FOR(schedule(dynamic, 1))
    for (Index task = 0; task < list.tasks; ++task) {
      if (job.interrupt->stopped()) continue;
      try {
        const Index c0 = task * list.run, c1 = std::min(n0, c0 + list.run);
        const Index u0 = g.start[c0 * g.stride[0]], u1 = g.start[c1 * g.stride[0]];
        if (u0 == u1) continue;
        sums.start(u1 - u0, nf, Mo, correction);
        if (correction == Correction::none) {
          if (lean)
            walk_task(kernel, job, g, list, task, u0, FirstPass<Mo, true, false, D>{sums});
          else
            walk_task(kernel, job, g, list, task, u0, FirstPass<Mo, false, false, D>{sums});
        } else {
          walk_task(kernel, job, g, list, task, u0, FirstPass<Mo, false, true, D>{sums});
          walk_task(kernel, job, g, list, task, u0, CentroidPass<D>{sums});
          for (Index t = 0; t < sums.n; ++t) {
            const double s0 = sums.s0[t];
            for (int a = 0; a < D; ++a) {
              sums.offset[a * sums.n + t] = s0 > 0 ? sums.offset[a * sums.n + t] / s0 : 0.0;
              if (correction == Correction::bonet_lok)
                sums.slope[a * sums.n + t] = s0 > 0 ? sums.s1[a * sums.n + t] / s0 : 0.0;
            }
            if (correction == Correction::bonet_lok) {  // |s1 / s0|, once per query and not per pair
              double m2 = 0;
              for (int a = 0; a < D; ++a) m2 += sums.slope[a * sums.n + t] * sums.slope[a * sums.n + t];
              sums.slope_size[t] = std::sqrt(m2);
            }
          }
          if (correction == Correction::linear)
            walk_task(kernel, job, g, list, task, u0, CentredPass<true, D>{sums});
          else
            walk_task(kernel, job, g, list, task, u0, CentredPass<false, D>{sums});
        }
        if (job.interrupt->stopped()) continue;
        finish_task<Mo>(job, g, u0, sums, acc);
      } catch (...) {
        SPHCORE_OMP(critical(sphcore_scatter_points_error))
        if (!error) error = std::current_exception();
      }
    }
  }
  if (error) std::rethrow_exception(error);
}

}  // namespace detail
}  // namespace sphcore
