// Interpolation at query points, the driver (namespace detail): the particle data put in the
// search's order, the queries sorted by cell, and the passes run over OpenMP threads. Small units
// of work (a slab piece of the line path, a block of queries, or single queries) are shared out
// dynamically, and every output row is written by one thread after a fixed-order sum, so results
// are bit-identical for any thread count. Between units the calling thread polls should_stop().
// No exception escapes an OpenMP region: the first is captured and rethrown after it.
#pragma once

#include <algorithm>
#include <exception>
#include <stdexcept>
#include <string>
#include <vector>

#include "sphcore/detail/counting_sort.hpp"
#include "sphcore/engine/line_pass.hpp"
#include "sphcore/engine/scatter_points.hpp"

namespace sphcore {
namespace detail {

template <Moments Mo, SmoothingMode Mode, int D, class Kernel>
void run(const Kernel& kernel, const Job<D>& job, const Index* query_order, Index first, Index last, int threads) {
  (void)threads;  // unused without OpenMP
  std::exception_ptr error;
  // The line path's tasks: the queries [tasks[3k], tasks[3k + 1]) of slab tasks[3k + 2], at
  // most kSlabTask of them (a query's result does not depend on where its task begins).
  std::vector<Index> tasks;
  if constexpr (Mode == SmoothingMode::query) {
    if (job.lines) {
      const Index* ls = job.line_start;
      Index l = Index(std::upper_bound(ls, ls + job.line_count + 1, first) - ls) - 1;
      for (; l < job.line_count && ls[l] < last; ++l) {
        const Index b = std::max(first, ls[l]), e = std::min(last, ls[l + 1]);
        const Index pieces = (e - b + kSlabTask - 1) / kSlabTask;
        for (Index p = 0; p < pieces; ++p)
          tasks.insert(tasks.end(), {b + (e - b) * p / pieces, b + (e - b) * (p + 1) / pieces, l});
      }
    }
  }
  SPHCORE_OMP(parallel num_threads(threads))
  {
    std::vector<double> buffer;
    try {
      buffer.resize(static_cast<std::size_t>(Accumulator<D>::buffer_size(job.nf)));
    } catch (...) {
      SPHCORE_OMP(critical(sphcore_interpolate_error))
      if (!error) error = std::current_exception();
    }
    Candidates<D> candidates;
    if (!buffer.empty() && !tasks.empty()) {
      Accumulator<D> acc(buffer.data(), job.nf);
      LineBuffer<D> line;
      SPHCORE_OMP_FOR(schedule(dynamic, 1))
      for (Index task = 0; task < Index(tasks.size()) / 3; ++task) {
        if (job.interrupt->stopped()) continue;
        try {
          values_line<Mo>(kernel, job, query_order, tasks[3 * task], tasks[3 * task + 1], tasks[3 * task + 2], acc,
                          candidates, line);
          job.interrupt->poll();
        } catch (...) {
          SPHCORE_OMP(critical(sphcore_interpolate_error))
          if (!error) error = std::current_exception();
        }
      }
    } else if constexpr (Mo == Moments::values && Mode == SmoothingMode::query) {
      if (!buffer.empty()) {
        Accumulator<D> acc(buffer.data(), job.nf);
        // Blocks of kValuesBlock queries (fixed by `first`, not by the threads); within a block,
        // up to kGroup consecutive queries with the same cell and radius share one pass over the
        // cell's rows. Each query's packed pairs, and so its result, do not depend on the grouping.
        const Index block = kValuesBlock, blocks = (last - first + block - 1) / block;
        SPHCORE_OMP_FOR(schedule(dynamic, 1))
        for (Index blk = 0; blk < blocks; ++blk) {
          if (job.interrupt->stopped()) continue;
          try {
            const Index b = first + blk * block;
            values_block(kernel, job, query_order, b, std::min(last, b + block), acc, candidates);
            job.interrupt->poll();
          } catch (...) {
            SPHCORE_OMP(critical(sphcore_interpolate_error))
            if (!error) error = std::current_exception();
          }
        }
      }
    } else if (!buffer.empty()) {
      Accumulator<D> acc(buffer.data(), job.nf);
      SPHCORE_OMP_FOR(schedule(dynamic, 64))
      for (Index t = first; t < last; ++t) {
        if (job.interrupt->stopped()) continue;
        try {
          const Index i = query_order[t];
#if defined(__GNUC__)
          // Queries are visited in spatial order, not in memory order: fetch ahead.
          if (t + 8 < last) {
            const Index ahead = query_order[t + 8];
            __builtin_prefetch(job.at.data() + ahead * job.at.rowStride());
            if (job.out.values) __builtin_prefetch(job.out.values + ahead * job.nf, 1);
          }
#endif
          query<Mo, Mode>(kernel, job, i, acc, candidates);
          finish<Mo>(job, i, acc);
          job.interrupt->poll();
        } catch (...) {
          SPHCORE_OMP(critical(sphcore_interpolate_error))
          if (!error) error = std::current_exception();
        }
      }
    }
  }
  if (error) std::rethrow_exception(error);
}

// Two pair loops per kernel and dimension: the query's smoothing length or the pair's mean
// (symmetric; each particle's own is scattered, scatter_points.hpp), values only or every moment.
template <int D, class Kernel>
void dispatch(const Kernel& kernel, Moments moments, SmoothingMode mode, const Job<D>& job, const Index* query_order,
              Index first, Index last, int threads) {
  const bool full = moments == Moments::full;
  if (mode == SmoothingMode::query) {
    if (full) return run<Moments::full, SmoothingMode::query>(kernel, job, query_order, first, last, threads);
    return run<Moments::values, SmoothingMode::query>(kernel, job, query_order, first, last, threads);
  }
  if (full) return run<Moments::full, SmoothingMode::symmetric>(kernel, job, query_order, first, last, threads);
  return run<Moments::values, SmoothingMode::symmetric>(kernel, job, query_order, first, last, threads);
}

// Evaluates `request` at the points `at` (already inside the box on periodic axes) with the
// pairs' smoothing length chosen by `mode`: the particle data in the search's order, the queries
// sorted by cell (for the line path also their coordinates and cells), then the passes. Returns
// false if stopped.
template <int D, class Kernel, class StopFn>
bool evaluate_sorted(const LevelledGrid<D>& search, ParticleH particle_h, const Kernel& kernel,
                     FieldsRef<double> fields, ColumnRef<double> volumes, PointsRef<double, D> at,
                     ColumnRef<double> h_query, SmoothingMode mode, const InterpolationRequest& request,
                     const InterpolationOutput& out, StopFn&& should_stop) {
  const Index n = Index(search.size()), m = at.rows(), nf = fields.cols();
  if (mode != SmoothingMode::particle) {
    if (h_query.size() != 1 && h_query.size() != m)
      throw std::invalid_argument("h_query must have size 1 or M = " + std::to_string(m));
  }
  if (m == 0) return true;

  // Particle data in the search's order: volumes, volume-weighted fields, per-particle h.
  const auto& order = search.order();
  const int threads = usable_threads(request.threads);
  std::vector<double> weight(static_cast<std::size_t>(n)), weighted(static_cast<std::size_t>(n * nf));
  SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(threads))
  for (Index s = 0; s < n; ++s) {
    const Index j = order[s];
    weight[s] = volumes(j);
    for (Index f = 0; f < nf; ++f) weighted[s * nf + f] = volumes(j) * fields(j, f);
  }
  std::vector<double> inverse_h, norm, reach2, hs;
  if (mode != SmoothingMode::query) {
    const double sigma = kernel.sigma(D);
    const double R = double(Kernel::radius());
    inverse_h.resize(static_cast<std::size_t>(n));
    norm.resize(static_cast<std::size_t>(n));
    reach2.resize(static_cast<std::size_t>(n));
    hs.resize(static_cast<std::size_t>(n));
    SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(threads))
    for (Index s = 0; s < n; ++s) {
      hs[s] = particle_h(s);
      inverse_h[s] = 1.0 / hs[s];
      norm[s] = sigma * inverse_power<D>(hs[s]);
      reach2[s] = (R * hs[s]) * (R * hs[s]) * (1 + 1e-12);
    }
  }

  const Moments moments = request.correction != Correction::none || request.gradients ? Moments::full : Moments::values;
  // The line path: values with one smoothing length for all queries, on a cell grid.
  LineStencil<D> stencil;
  if (mode == SmoothingMode::query && h_query.size() == 1 && n > 0)
    stencil = line_stencil(search, double(Kernel::radius()) * h_query(0));
  const bool lines = stencil.usable;

  // Values, gradients and corrections with each particle's own h are scattered into a grid of
  // the queries (scatter_points.hpp), which sorts them itself; the pair loops gather the rest.
  const bool scatter = mode == SmoothingMode::particle;

  // Queries in spatial order, by a counting sort on their cell. For the line path, also their
  // coordinates and cells (-1 outside the grid) in that order, read there in sequence.
  std::vector<Index> query_order, line_start, sorted_x;
  std::vector<double> sorted_at;
  if (!scatter) {
    const Index keys = std::max<Index>(search.key_count(), 1);
    std::vector<Index> start, key(static_cast<std::size_t>(m)), x_cell;
    if (lines) {
      x_cell.resize(static_cast<std::size_t>(m));
      sorted_x.resize(static_cast<std::size_t>(m));
      sorted_at.resize(static_cast<std::size_t>(m * D));
    }
    SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(threads))
    for (Index i = 0; i < m; ++i) {
      if (lines) {  // one level
        key[i] = search.level(0).locate(at.row(i).transpose(), x_cell[i]);
        x_cell[i] = x_cell[i] < 0 ? -1 : key[i];
      } else {
        key[i] = n > 0 ? search.sort_key(at.row(i).transpose()) : 0;
      }
    }
    list_by_bucket(key.data(), key.data(), m, keys, threads, start, query_order);
    if (lines) {
      // Slab l (cells of keys [l S, (l + 1) S)) holds the sorted queries [line_start[l], line_start[l + 1]).
      const Index slab = slab_keys(search), count = keys / slab;
      line_start.resize(static_cast<std::size_t>(count + 1));
      for (Index l = 0; l <= count; ++l) line_start[l] = start[l * slab];
      SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(threads))
      for (Index t = 0; t < m; ++t) {
        const Index i = query_order[t];
        sorted_x[t] = x_cell[i];
        for (int a = 0; a < D; ++a) sorted_at[t * D + a] = at(i, a);
      }
    }
  }

  Job<D> job{search,          fields,           at,          h_query,       request,   out, weight.data(),
             weighted.data(), inverse_h.data(), norm.data(), reach2.data(), hs.data(), nf,  mode};
  if (lines) {
    job.lines = &stencil;
    job.line_start = line_start.data();
    job.line_count = Index(line_start.size()) - 1;
    job.sorted_at = sorted_at.data();
    job.sorted_x = sorted_x.data();
  }
  Interrupt interrupt(should_stop);
  job.interrupt = &interrupt;
  job.simd = std::min(simd_selected(), request.simd);
  if (scatter) {
    if (moments == Moments::full) {
      scatter_values<Moments::full>(kernel, job, threads);
    } else {
      scatter_values<Moments::values>(kernel, job, threads);
    }
  } else {
    dispatch(kernel, moments, mode, job, query_order.data(), 0, m, threads);
  }
  return !interrupt.stopped();
}

}  // namespace detail
}  // namespace sphcore
