// SPH summation interpolation at arbitrary points.
//
// For particles x_j (#N by D) with volumes V_j (#N) and fields A_j (#N by F), at query points y_i
// (#M by D; on periodic axes anywhere, wrapped into the box first):
//   values     A(y) = sum_j V_j A_j W(y - x_j, h)                       (#M by F)
//   gradients  grad A(y) = sum_j V_j A_j grad_y W(y - x_j, h)           (#M by F by D, row-major)
// optionally Shepard-normalised or corrected (correction.hpp), with per-point diagnostics: the
// number of particles with |y - x_j| <= R h, the kernel sum sum_j V_j W, and the condition number
// of the correction matrix (NaN without a correction). Summation density is the value of the field
// 1 with V_j = m_j.
//
// Smoothing length of a pair (y_i, x_j), SmoothingMode:
//   query      h_i, one per query point, or one for all (gather; also the constant-h case)
//   particle   h_j, each particle's own (scatter, what SPLASH and sarracen render with)
//   symmetric  (h_i + h_j) / 2
//
// Neighbour search (search/levelled_grid.hpp): the particles are binned by h into levels a factor
// of 2 apart, one cell grid per level sized for the level's largest support, so clustered sets
// with h over decades cost about what uniform ones do. A query's candidates are the rows of its
// cell on every level in reach (a Where), kept level by level while the queries stay in a cell.
//
// Threads and determinism: queries are processed in the spatial order of the grid; OpenMP shares
// out small units of work (blocks of queries), and each output row is written by exactly one
// thread after a fixed-order summation, so results are bit-identical for any thread count. The
// thread count is capped at the processors available. Between two units of its own work the
// calling thread calls the caller's should_stop(), at most every few milliseconds of wall time;
// when it returns true every thread skips the units left, and the evaluation returns false
// (outputs are then incomplete). No exception escapes an OpenMP region: the first one is
// captured and rethrown after it. No allocation per query.
//
// Thread safety: a NeighbourSum is immutable once built; evaluate() may be called concurrently.
//
// Speed: the value loops are written to vectorise; with GCC or Clang compile with OpenMP (or
// -fopenmp-simd) and -fno-math-errno -fno-trapping-math, which allow it without changing any
// computed value. The pair loops are written once over lanes (pairs/lanes.hpp) and run with the
// instruction set chosen once per call: AVX-512 or AVX2 with FMA where the CPU has them (with GCC
// on x86-64; SPHCORE_NO_DISPATCH turns the dispatch off), else the portable lanes. Their results
// differ by a few units in the last place, never with the thread count. SPHCORE_SIMD in the
// environment caps the set (portable, avx2, avx512); vector_loops() says which runs. With one
// smoothing length for all queries, values and gradients take the line path (engine/
// line_pass.hpp): the candidates of each slab of cells are copied once and shared.
//
// Where the engine lives (namespace detail, headers in engine/): context.hpp (the Job, the
// accumulators, stopping), candidates.hpp (a query's candidates on each level), pair_pass.hpp
// (the compaction and kernel passes in lanes), point_values.hpp (values at points), moments.hpp
// (gradients and the corrections' moments), outputs.hpp (plain, Shepard and corrected outputs),
// line_pass.hpp (one h for all queries), scatter_points.hpp (values, gradients and corrections
// with each particle's own h, scattered into a grid of the queries, search/query_grid.hpp),
// evaluate.hpp (the driver over threads) and scatter_grid.hpp (scatter onto a grid).
#pragma once

#include <Eigen/Dense>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "sphcore/engine/evaluate.hpp"
#include "sphcore/engine/scatter_grid.hpp"
#include "sphcore/interpolation_request.hpp"
#include "sphcore/kernels.hpp"
#include "sphcore/search/levelled_grid.hpp"
#include "sphcore/types.hpp"

namespace sphcore {

/// Particles binned once for many summations, by the neighbour search of search/levelled_grid.hpp
/// (one cell grid per level of h).
template <int D>
class NeighbourSum {
 public:
  using Point = Vector<double, D>;
  using Search = LevelledGrid<D>;

  /// positions #N by D; h: one smoothing length for all (size 1) or one per particle (size N),
  /// finite and > 0 (checked by the caller); support_radius: the kernel's R, used to size cells;
  /// cells_per_support: cells per support radius R h_max (2 visits ~5^D cells per query).
  /// The build runs on up to `threads` threads; the result does not depend on their number.
  NeighbourSum(PointsRef<double, D> positions, ColumnRef<double> h, double support_radius, const PeriodicBox<D>& box,
               double cells_per_support = 2.0, int threads = 1) {
    const Index n = positions.rows();
    if (h.size() != 1 && h.size() != n)
      throw std::invalid_argument("h must have size 1 or N = " + std::to_string(n) + ", got " +
                                  std::to_string(h.size()));
    constant_h_ = h.size() == 1;
    search_ = Search(positions, h, support_radius, box, cells_per_support, threads);
    if (constant_h_) {
      h_constant_ = h(0);
    } else {
      sorted_h_.resize(static_cast<std::size_t>(n));
      SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(detail::usable_threads(threads)))
      for (Index s = 0; s < n; ++s) sorted_h_[s] = h(search_.order()[s]);
    }
  }

  Index size() const { return static_cast<Index>(search_.size()); }
  const Search& search() const { return search_; }
  bool constant_h() const { return constant_h_; }
  double h_max() const { return search_.level_h_max(0); }  // level 0 holds the largest h

  /// Evaluates `request` with `kernel` for fields #N by F and volumes #N at points `at` #M by D;
  /// h_query has size 1 or M (or 0 when the mode does not use it). Returns false if stopped.
  template <class Kernel, class StopFn>
  bool evaluate(const Kernel& kernel, FieldsRef<double> fields, ColumnRef<double> volumes, PointsRef<double, D> at,
                ColumnRef<double> h_query, const InterpolationRequest& request, const InterpolationOutput& out,
                StopFn&& should_stop) const {
    const Index n = size();
    if (fields.rows() != n || volumes.size() != n)
      throw std::invalid_argument("fields and volumes must have one row per particle");
    // Query points outside the box on a periodic axis are wrapped into [0, L) first (into a
    // copy), so the search sees each at its image in the box however far outside it was given.
    PointsMatrix<double, D> wrapped;
    const bool wrap = outside_box(at);
    if (wrap) wrapped = wrapped_into_box(at);
    const PointsRef<double, D> points = wrap ? PointsRef<double, D>(wrapped) : at;
    // Scatter with one h for all particles is the constant-h case.
    if (request.smoothing == SmoothingMode::particle && constant_h_) {
      const Eigen::Matrix<double, 1, 1> particle_h(h_constant_);
      return detail::evaluate_sorted(search_, particle_h_(), kernel, fields, volumes, points,
                                     ColumnRef<double>(particle_h), SmoothingMode::query, request, out, should_stop);
    }
    return detail::evaluate_sorted(search_, particle_h_(), kernel, fields, volumes, points, h_query, request.smoothing,
                                   request, out, should_stop);
  }

  /// Interpolation onto the points of a regular grid by scattering each particle onto the grid
  /// points inside its own support (the "scatter" convention: h_j per particle): the same sums as
  /// evaluate() at those points, in another order (so equal to rounding). Grid point i has
  /// coordinates lo[a] + (i[a] + 1/2) spacing[a]; `values` is #prod(shape) by F, C order (the
  /// last axis fastest); with `normalize` the Shepard value (NaN where nothing contributes).
  /// Threads share out runs of points along axis 0, each slab written by one thread after a fixed-order
  /// sum, so results are bit-identical for any thread count. Returns false if stopped.
  /// Real, the grid's and the kernel's scalar type, is double or float: with float (a Kernel<float>
  /// and a float grid) the kernel and the sums are formed in single precision, from distances
  /// taken in double, and the grid takes half the memory.
  template <class Kernel, class Real, class StopFn>
  bool scatter_to_grid(const Kernel& kernel, FieldsRef<double> fields, ColumnRef<double> volumes,
                       const std::array<double, D>& lo, const std::array<double, D>& spacing,
                       const std::array<Index, D>& shape, bool normalize, int threads, Real* values,
                       StopFn&& should_stop) const {
    return detail::scatter_to_grid(search_, particle_h_(), kernel, fields, volumes, lo, spacing, shape, normalize,
                                   threads, values, should_stop);
  }

 private:
  detail::ParticleH particle_h_() const { return {constant_h_ ? nullptr : sorted_h_.data(), h_constant_}; }

  bool outside_box(PointsRef<double, D> at) const {
    for (int a = 0; a < D; ++a) {
      if (!search_.box().periodic(a)) continue;
      for (Index i = 0; i < at.rows(); ++i)
        if (!(at(i, a) >= 0 && at(i, a) < search_.box().length[a])) return true;
    }
    return false;
  }
  PointsMatrix<double, D> wrapped_into_box(PointsRef<double, D> at) const {
    PointsMatrix<double, D> points = at;
    for (int a = 0; a < D; ++a) {
      if (!search_.box().periodic(a)) continue;
      const double L = search_.box().length[a];
      for (Index i = 0; i < points.rows(); ++i) {
        double r = std::fmod(points(i, a), L);  // exact
        if (r < 0) r += L;
        points(i, a) = r < L ? r : 0.0;  // a tiny negative r rounds up to L
      }
    }
    return points;
  }

  Search search_;
  bool constant_h_ = true;  // one h for all particles, h_constant_; else sorted_h_
  double h_constant_ = 1.0;
  std::vector<double> sorted_h_;  // each particle's h, in the search's order
};

}  // namespace sphcore
