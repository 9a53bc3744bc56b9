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
// smoothing length for all queries,
// values and gradients take the line loop (values_line): the candidates of each slab of cells
// are copied once and shared.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <atomic>
#include <chrono>
#include <exception>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "sphcore/correction.hpp"
#include "sphcore/kernels.hpp"
#include "sphcore/pairs/lanes.hpp"
#include "sphcore/search/cell_grid.hpp"
#include "sphcore/search/levelled_grid.hpp"
#include "sphcore/types.hpp"

// `#pragma omp simd reduction(...)` where OpenMP is on: it lets the compiler vectorise the sums
// of the pair loops (in an order fixed at compile time, so results stay deterministic).
// SPHCORE_OMP(...) is `#pragma omp ...` with OpenMP and nothing without (no unknown-pragma warnings).
#ifdef _OPENMP
#define SPHCORE_PRAGMA(x) _Pragma(#x)
#define SPHCORE_OMP(...) SPHCORE_PRAGMA(omp __VA_ARGS__)
#define SPHCORE_SIMD_REDUCTION(...) SPHCORE_PRAGMA(omp simd reduction(__VA_ARGS__))
#define SPHCORE_SIMD SPHCORE_PRAGMA(omp simd)
#else
#define SPHCORE_OMP(...)
#define SPHCORE_SIMD_REDUCTION(...)
#define SPHCORE_SIMD
#endif

namespace sphcore {

enum class SmoothingMode { query, particle, symmetric };
enum class Correction { none, bonet_lok, linear };

/// What to compute. `normalize` (Shepard) and `correction` are mutually exclusive.
struct InterpolationRequest {
  bool values = true;
  bool gradients = false;
  bool normalize = false;
  Correction correction = Correction::none;
  SmoothingMode smoothing = SmoothingMode::particle;
  double max_condition = 1e10;  // above it a correction falls back to Shepard
  int threads = 1;  // capped at the processors available
  // The highest instruction set the pair loops may use (pairs/lanes.hpp): the call uses the
  // lower of it and vector_loops(). Lets one process compare the sets.
  Simd simd = Simd::avx512;
};

/// Caller-owned output buffers, row-major; a null pointer means "not wanted".
struct InterpolationOutput {
  double* values = nullptr;          // #M by F
  double* gradients = nullptr;       // #M by F by D
  std::int64_t* neighbours = nullptr;  // #M
  double* kernel_sum = nullptr;      // #M
  double* condition = nullptr;       // #M
};

/// Which instruction set the pair loops use (pairs/lanes.hpp): "avx512", "avx2" or "portable",
/// the best the CPU has capped by SPHCORE_SIMD. They agree to a few units in the last place.
inline const char* vector_loops();

/// Number of threads OpenMP would use by default (1 without OpenMP).
inline int max_threads() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

namespace detail {

/// Threads to use for a request of `requested`: at least 1, at most the processors available.
inline int usable_threads(int requested) {
#ifdef _OPENMP
  return std::max(1, std::min(requested, omp_get_num_procs()));
#else
  (void)requested;
  return 1;
#endif
}

/// Stops long loops promptly. Every thread calls stopped() before a unit of work and skips the
/// unit once it is true; poll() after each unit asks the caller's should_stop(), only on the
/// calling thread (OpenMP's thread 0, which may re-enter the interpreter) and at most every
/// kInterval of wall time, so a stop takes effect within one unit of work of each thread.
class Interrupt {
 public:
  static constexpr std::chrono::milliseconds kInterval{20};
  static constexpr unsigned kUnitsPerClock = 8;  // a unit is at least a query: ~1 us or more

  template <class StopFn>
  explicit Interrupt(StopFn& should_stop)
      : function_(&should_stop), call_([](void* f) { return static_cast<bool>((*static_cast<StopFn*>(f))()); }),
        last_(std::chrono::steady_clock::now()) {}

  bool stopped() const { return stopped_.load(std::memory_order_relaxed); }
  void poll() {
#ifdef _OPENMP
    if (omp_get_thread_num() != 0) return;
#endif
    if (++units_ % kUnitsPerClock != 0) return;  // the clock only every few units
    const auto now = std::chrono::steady_clock::now();
    if (now - last_ < kInterval) return;
    last_ = now;
    if (call_(function_)) stopped_.store(true, std::memory_order_relaxed);
  }

 private:
  void* function_;
  bool (*call_)(void*);
  std::chrono::steady_clock::time_point last_;
  unsigned units_ = 0;  // thread 0's units so far
  std::atomic<bool> stopped_{false};
};


// The kernel's f(q) in the point pair loops: the kernel's own, or for M4 the same arithmetic
// written without branches (equal for every q >= 0: the missing terms are exact zeros), so that
// the loop vectorises.
template <int D, class Kernel>
SPHCORE_ALWAYS_INLINE double pair_kernel(const Kernel& kernel, double q) {
  return kernel.template f<D>(q);
}
template <int D>
SPHCORE_ALWAYS_INLINE double pair_kernel(const M4<double>&, double q) {
  const double a = std::max(2 - q, 0.0), b = std::max(1 - q, 0.0);
  return a * a * a / 4 - b * b * b;
}

// floor and ceil for values well inside the Index range: std::floor is a library call on baseline
// x86-64 (no SSE4.1), and these run for every row of grid points a particle touches.
inline Index floor_index(double v) {
  const Index i = static_cast<Index>(v);
  return i - (v < double(i) ? 1 : 0);
}
// v (a whole number) as an Index, clamped far inside the representable range.
inline Index clamped_index(double v) {
  const double bound = 4.0e18;
  return static_cast<Index>(std::max(-bound, std::min(bound, v)));
}
inline Index ceil_index(double v) {
  const Index i = static_cast<Index>(v);
  return i + (v > double(i) ? 1 : 0);
}

// Which kernel moments the pair loop accumulates: W only (values), or W, grad W and the
// correction moments (gradients and corrections).
enum class Moments { values, full };

// Per-query accumulators, in one caller-provided buffer (allocated once per thread). With a
// correction, the pair loop also records the pairs inside the support for the second pass
// (correction.hpp); a1 then receives the centred field moments.
template <int D>
struct Accumulator {
  double s0 = 0;
  std::int64_t count = 0;
  double* a0;  // F
  double* ag;  // F * D
  double* a1;  // F * D
  Vector<double, D> s1;
  PairRecords<D> pairs;
  bool record = false;

  static Index buffer_size(Index fields) { return fields * (1 + 2 * D); }
  Accumulator(double* buffer, Index fields) : a0(buffer), ag(buffer + fields), a1(buffer + fields * (1 + D)) {}
  void reset(Index fields, Moments moments, bool corrected = false) {
    s0 = 0;
    count = 0;
    std::fill(a0, a0 + fields, 0.0);
    if (moments != Moments::values) {
      std::fill(ag, ag + fields * D, 0.0);
      s1.setZero();
    }
    record = moments == Moments::full && corrected;
    if (record) pairs.start(fields);
  }
};

}  // namespace detail

inline const char* vector_loops() { return simd_name(detail::simd_selected()); }

/// Particles binned once for many summations, by the neighbour search of search/levelled_grid.hpp
/// (one cell grid per level of h).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"  // lanes passed between functions that are always inlined
#endif
template <int D>
class NeighbourSum {
 public:
  using Point = Vector<double, D>;
  using Search = LevelledGrid<D>;

  /// positions #N by D; h: one smoothing length for all (size 1) or one per particle (size N),
  /// finite and > 0 (checked by the caller); support_radius: the kernel's R, used to size cells;
  /// cells_per_support: cells per support radius R h_max (2 visits ~5^D cells per query).
  NeighbourSum(PointsRef<double, D> positions, ColumnRef<double> h, double support_radius, const PeriodicBox<D>& box,
               double cells_per_support = 2.0)
      : box_(box) {
    const Index n = positions.rows();
    if (h.size() != 1 && h.size() != n)
      throw std::invalid_argument("h must have size 1 or N = " + std::to_string(n) + ", got " +
                                  std::to_string(h.size()));
    constant_h_ = h.size() == 1;
    search_ = Search(positions, h, support_radius, box, cells_per_support);
    if (!constant_h_) {
      sorted_h_.resize(static_cast<std::size_t>(n));
      for (Index s = 0; s < n; ++s) sorted_h_[s] = h(search_.order()[s]);
    } else {
      h_constant_ = h(0);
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
    SmoothingMode mode = request.smoothing;
    // Query points outside the box on a periodic axis are wrapped into [0, L) first (into a
    // copy), so the search sees each at its image in the box however far outside it was given.
    PointsMatrix<double, D> wrapped;
    const bool wrap = outside_box(at);
    if (wrap) wrapped = wrapped_into_box(at);
    const PointsRef<double, D> points = wrap ? PointsRef<double, D>(wrapped) : at;
    // Scatter with one h for all particles is the constant-h case.
    const Eigen::Matrix<double, 1, 1> particle_h(h_constant_);
    if (mode == SmoothingMode::particle && constant_h_) {
      mode = SmoothingMode::query;
      return evaluate_in(kernel, fields, volumes, points, ColumnRef<double>(particle_h), mode, request, out,
                         should_stop);
    }
    return evaluate_in(kernel, fields, volumes, points, h_query, mode, request, out, should_stop);
  }

 private:
  template <class Kernel, class StopFn>
  bool evaluate_in(const Kernel& kernel, FieldsRef<double> fields, ColumnRef<double> volumes, PointsRef<double, D> at,
                   ColumnRef<double> h_query, SmoothingMode mode, const InterpolationRequest& request,
                   const InterpolationOutput& out, StopFn&& should_stop) const {
    const Index n = size(), m = at.rows(), nf = fields.cols();
    if (mode != SmoothingMode::particle) {
      if (h_query.size() != 1 && h_query.size() != m)
        throw std::invalid_argument("h_query must have size 1 or M = " + std::to_string(m));
    }
    if (m == 0) return true;

    // Particle data in the search's order: volumes, volume-weighted fields, per-particle h.
    const auto& order = search_.order();
    std::vector<double> weight(static_cast<std::size_t>(n)), weighted(static_cast<std::size_t>(n * nf));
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
      for (Index s = 0; s < n; ++s) {
        hs[s] = constant_h_ ? h_constant_ : sorted_h_[s];
        inverse_h[s] = 1.0 / hs[s];
        norm[s] = sigma * detail::inverse_power<D>(hs[s]);
        reach2[s] = (R * hs[s]) * (R * hs[s]) * (1 + 1e-12);
      }
    }

    const detail::Moments moments = request.correction != Correction::none || request.gradients
                                        ? detail::Moments::full
                                        : detail::Moments::values;
    // The line path: values with one smoothing length for all queries, on a cell grid.
    LineStencil stencil;
    if (mode == SmoothingMode::query && h_query.size() == 1 && n > 0)
      stencil = line_stencil(double(Kernel::radius()) * h_query(0));
    const bool lines = stencil.usable;

    // Queries in spatial order, by a counting sort on their cell. For the line path, also their
    // coordinates and cells (-1 outside the grid) in that order, read there in sequence.
    std::vector<Index> query_order(static_cast<std::size_t>(m)), line_start, sorted_x;
    std::vector<double> sorted_at;
    {
      const Index keys = std::max<Index>(search_.key_count(), 1);
      std::vector<Index> start(static_cast<std::size_t>(keys + 1), 0), key(static_cast<std::size_t>(m)), x_cell;
      if (lines) {
        x_cell.resize(static_cast<std::size_t>(m));
        sorted_x.resize(static_cast<std::size_t>(m));
        sorted_at.resize(static_cast<std::size_t>(m * D));
      }
      for (Index i = 0; i < m; ++i) {
        if (search_.levels() == 1) {
          if (lines) {
            key[i] = grid().locate(at.row(i).transpose(), x_cell[i]);
            x_cell[i] = x_cell[i] < 0 ? -1 : key[i];
          }
        }
        if (!lines) key[i] = n > 0 ? search_.sort_key(at.row(i).transpose()) : 0;
        ++start[key[i] + 1];
      }
      for (Index k = 0; k < keys; ++k) start[k + 1] += start[k];
      if (search_.levels() == 1) {
        // Slab l (cells of keys [l S, (l + 1) S)) holds the sorted queries [line_start[l], line_start[l + 1]).
        if (lines) {
          const Index slab = slab_keys(), count = keys / slab;
          line_start.resize(static_cast<std::size_t>(count + 1));
          for (Index l = 0; l <= count; ++l) line_start[l] = start[l * slab];
        }
      }
      for (Index i = 0; i < m; ++i) {
        const Index t = start[key[i]]++;
        query_order[t] = i;
        if (lines) {
          sorted_x[t] = x_cell[i];
          for (int a = 0; a < D; ++a) sorted_at[t * D + a] = at(i, a);
        }
      }
    }

    Job job{fields,        at,         h_query,       request,   out, weight.data(), weighted.data(),
            inverse_h.data(), norm.data(), reach2.data(), hs.data(), nf,  mode};
    if (lines) {
      job.lines = &stencil;
      job.line_start = line_start.data();
      job.line_count = Index(line_start.size()) - 1;
      job.sorted_at = sorted_at.data();
      job.sorted_x = sorted_x.data();
    }
    detail::Interrupt interrupt(should_stop);
    job.interrupt = &interrupt;
    job.simd = std::min(detail::simd_selected(), request.simd);
    dispatch(kernel, moments, mode, job, query_order.data(), 0, m, detail::usable_threads(request.threads));
    return !interrupt.stopped();
  }

 public:
  /// Interpolation onto the points of a regular grid by scattering each particle onto the grid
  /// points inside its own support (the "scatter" convention: h_j per particle): the same sums as
  /// evaluate() at those points, in another order (so equal to rounding). Grid point i has
  /// coordinates lo[a] + (i[a] + 1/2) spacing[a]; `values` is #prod(shape) by F, C order (the
  /// last axis fastest); with `normalize` the Shepard value (NaN where nothing contributes).
  /// Threads share out slabs along axis 0, each slab written by one thread after a fixed-order
  /// sum, so results are bit-identical for any thread count. Returns false if stopped.
  template <class Kernel, class StopFn>
  bool scatter_to_grid(const Kernel& kernel, FieldsRef<double> fields, ColumnRef<double> volumes,
                       const std::array<double, D>& lo, const std::array<double, D>& spacing,
                       const std::array<Index, D>& shape, bool normalize, int threads, double* values,
                       StopFn&& should_stop) const {
    (void)threads;  // unused without OpenMP
    const Index n = size(), nf = fields.cols();
    if (fields.rows() != n || volumes.size() != n)
      throw std::invalid_argument("fields and volumes must have one row per particle");
    Index m = 1;
    for (int a = 0; a < D; ++a) {
      if (shape[a] < 1 || !(spacing[a] > 0)) throw std::invalid_argument("grid shape and spacing must be positive");
      if (m > std::numeric_limits<Index>::max() / 8 / std::max<Index>(nf, 1) / shape[a])
        throw std::invalid_argument("grid shape too large: its point count overflows");
      m *= shape[a];
    }
    std::fill(values, values + m * nf, 0.0);
    std::vector<double> kernel_sum(normalize ? static_cast<std::size_t>(m) : 0, 0.0);
    constexpr double R = double(Kernel::radius());
    const auto& order = search_.order();
    std::vector<double> weight(static_cast<std::size_t>(n)), weighted(static_cast<std::size_t>(n * nf));
    for (Index s = 0; s < n; ++s) {
      weight[s] = volumes(order[s]);
      for (Index f = 0; f < nf; ++f) weighted[s * nf + f] = volumes(order[s]) * fields(order[s], f);
    }
    // Tasks are runs of points along axis 0 (single planes in 2D and 3D). Every image along axis 0
    // of a particle whose support reaches a grid point is listed under each task it reaches, so a
    // task visits exactly the particles that touch it, in slot order: the work is the pairs, however
    // the smoothing lengths are spread (a list by position alone would make every task scan the
    // particles within the largest support).
    const Index run = D == 1 ? 256 : 1;
    const Index tasks = (shape[0] + run - 1) / run;
    std::vector<Index> entry_particle, entry_first, entry_last;
    std::vector<double> entry_shift;
    std::vector<Index> task_start(static_cast<std::size_t>(tasks + 1), 0);  // counts, then starts
    for (Index s = 0; s < n; ++s) {
      const double reach = R * particle_h(s);
      const double margin = reach * (1 + 1e-12);
      const double x0 = search_.coordinate(0)[s];
      Index k_first = 0, k_last = 0;
      if (box_.periodic(0)) {
        const double L = box_.length[0];
        k_first = detail::clamped_index(std::ceil((lo[0] - reach - x0) / L));
        k_last = detail::clamped_index(std::floor((lo[0] + double(shape[0]) * spacing[0] + reach - x0) / L));
      }
      ImageWalk images(x0, reach, box_.length[0], lo[0], spacing[0], shape[0], k_first, k_last);
      for (Index k; images.next(k);) {
        const double shift = box_.periodic(0) ? double(k) * box_.length[0] : 0.0;
        const double pos = x0 + shift;
        // The grid points i of axis 0 with |lo + (i + 1/2) spacing - pos| <= reach (and a margin).
        const double from = (pos - margin - lo[0]) / spacing[0] - 0.5;
        const double to = (pos + margin - lo[0]) / spacing[0] - 0.5;
        if (!(from <= double(shape[0] - 1) && to >= 0.0)) continue;
        const Index i0 = from <= 0.0 ? 0 : detail::ceil_index(from);
        const Index i1 = to >= double(shape[0] - 1) ? shape[0] - 1 : detail::floor_index(to);
        if (i0 > i1) continue;
        entry_particle.push_back(s);
        entry_shift.push_back(shift);
        entry_first.push_back(i0 / run);
        entry_last.push_back(i1 / run);
        for (Index t = i0 / run; t <= i1 / run; ++t) ++task_start[t + 1];
      }
    }
    for (Index t = 0; t < tasks; ++t) task_start[t + 1] += task_start[t];
    std::vector<Index> entries(static_cast<std::size_t>(task_start[tasks]));
    {
      std::vector<Index> fill(task_start.begin(), task_start.end() - 1);
      for (std::size_t e = 0; e < entry_particle.size(); ++e)
        for (Index t = entry_first[e]; t <= entry_last[e]; ++t) entries[fill[t]++] = Index(e);
    }
    const double sigma = kernel.sigma(D);
    double* sums = normalize ? kernel_sum.data() : nullptr;
    std::array<std::vector<double>, D> coordinates;  // the grid points' coordinates on each axis
    std::array<const double*, D> grid;
    for (int a = 0; a < D; ++a) {
      coordinates[a].resize(static_cast<std::size_t>(shape[a]));
      for (Index i = 0; i < shape[a]; ++i) coordinates[a][i] = lo[a] + (double(i) + 0.5) * spacing[a];
      grid[a] = coordinates[a].data();
    }

    detail::Interrupt interrupt(should_stop);
    {
      std::exception_ptr error;
SPHCORE_OMP(parallel for schedule(dynamic, 1) num_threads(detail::usable_threads(threads)))
      for (Index task = 0; task < tasks; ++task) {
        if (interrupt.stopped()) continue;
        try {
          const Index p0 = task * run, p1 = std::min(shape[0], p0 + run);
          for (Index e = task_start[task]; e < task_start[task + 1]; ++e) {
            const Index entry = entries[e];
            const Index s = entry_particle[entry];
            const double h = particle_h(s);
            Point pos;
            for (int a = 0; a < D; ++a) pos[a] = search_.coordinate(a)[s];
            pos[0] += entry_shift[entry];
            const ScatterParticle particle{pos, (R * h) * (R * h) * (1 + 1e-12), 1.0 / h,
                                           sigma * detail::inverse_power<D>(h), weight[s], weighted.data() + s * nf};
            scatter_axis<0>(kernel, particle, grid, lo, spacing, shape, p0, p1, nf, 0.0, Index(0), values, sums);
          }
          interrupt.poll();
        } catch (...) {
SPHCORE_OMP(critical(sphcore_scatter_error))
          if (!error) error = std::current_exception();
        }
      }
      if (error) std::rethrow_exception(error);
    }
    if (interrupt.stopped()) return false;
    if (normalize) {
      const double nan = std::numeric_limits<double>::quiet_NaN();
      for (Index i = 0; i < m; ++i)
        for (Index f = 0; f < nf; ++f) values[i * nf + f] = kernel_sum[i] != 0 ? values[i * nf + f] / kernel_sum[i] : nan;
    }
    return true;
  }

 private:
  double particle_h(Index s) const { return constant_h_ ? h_constant_ : sorted_h_[s]; }

  bool outside_box(PointsRef<double, D> at) const {
    for (int a = 0; a < D; ++a) {
      if (!box_.periodic(a)) continue;
      for (Index i = 0; i < at.rows(); ++i)
        if (!(at(i, a) >= 0 && at(i, a) < box_.length[a])) return true;
    }
    return false;
  }
  PointsMatrix<double, D> wrapped_into_box(PointsRef<double, D> at) const {
    PointsMatrix<double, D> points = at;
    for (int a = 0; a < D; ++a) {
      if (!box_.periodic(a)) continue;
      const double L = box_.length[a];
      for (Index i = 0; i < points.rows(); ++i) {
        double r = std::fmod(points(i, a), L);  // exact
        if (r < 0) r += L;
        points(i, a) = r < L ? r : 0.0;  // a tiny negative r rounds up to L
      }
    }
    return points;
  }

  struct ScatterParticle {
    Point position;
    double reach2, inverse_h, norm, weight;
    const double* weighted;  // F values
  };

  // Visits the grid points of axes Axis.. within the particle's support (each periodic image
  // whose support meets the grid), given the squared distance `used` on the earlier axes and the
  // linear index `base` of the earlier axes.
  template <int Axis, class Kernel>
  void scatter_axis(const Kernel& kernel, const ScatterParticle& p, const std::array<const double*, D>& grid,
                    const std::array<double, D>& lo,
                    const std::array<double, D>& spacing, const std::array<Index, D>& shape, Index p0, Index p1,
                    Index nf, double used, Index base, double* values, double* sums) const {
    const double remaining = p.reach2 - used;
    if (remaining < 0) return;
    const double extent = std::sqrt(remaining);
    Index k_first = 0, k_last = 0;
    const double length = box_.length[Axis];
    if (Axis > 0 && box_.periodic(Axis)) {
      const double top = lo[Axis] + double(shape[Axis]) * spacing[Axis];
      k_first = detail::clamped_index(std::ceil((lo[Axis] - extent - p.position[Axis]) / length));
      k_last = detail::clamped_index(std::floor((top + extent - p.position[Axis]) / length));
    }
    if (k_first == k_last) {  // one image (always on open axes): no walk
      scatter_image<Axis>(kernel, p, grid, lo, spacing, shape, p0, p1, nf, used, base, values, sums, extent,
                          p.position[Axis] + (k_first != 0 ? double(k_first) * length : 0.0));
      return;
    }
    ImageWalk images(p.position[Axis], extent, length, lo[Axis], spacing[Axis], shape[Axis], k_first, k_last);
    for (Index k; images.next(k);)
      scatter_image<Axis>(kernel, p, grid, lo, spacing, shape, p0, p1, nf, used, base, values, sums, extent,
                          p.position[Axis] + (k != 0 ? double(k) * length : 0.0));
  }

  // The grid points of axis Axis within `extent` of the image coordinate c, and below them the
  // later axes (scatter_axis).
  template <int Axis, class Kernel>
  void scatter_image(const Kernel& kernel, const ScatterParticle& p, const std::array<const double*, D>& grid,
                     const std::array<double, D>& lo, const std::array<double, D>& spacing,
                     const std::array<Index, D>& shape, Index p0, Index p1, Index nf, double used, Index base,
                     double* values, double* sums, double extent, double c) const {
    const Index limit_lo = Axis == 0 ? p0 : 0, limit_hi = Axis == 0 ? p1 - 1 : shape[Axis] - 1;
    {
      // The point indices i with |lo + (i + 1/2) spacing - c| <= extent (the extent carries the
      // margin of reach2, and the kernel is zero beyond its support anyway).
      const double from = (c - extent - lo[Axis]) / spacing[Axis] - 0.5;
      const double to = (c + extent - lo[Axis]) / spacing[Axis] - 0.5;
      if (!(from <= double(limit_hi) && to >= double(limit_lo))) return;
      const Index i0 = from <= double(limit_lo) ? limit_lo : detail::ceil_index(from);
      const Index i1 = to >= double(limit_hi) ? limit_hi : detail::floor_index(to);
      if constexpr (Axis + 1 < D) {
        for (Index i = i0; i <= i1; ++i) {
          const double d = grid[Axis][i] - c;
          scatter_axis<Axis + 1>(kernel, p, grid, lo, spacing, shape, p0, p1, nf, used + d * d, base * shape[Axis] + i,
                                 values, sums);
        }
      } else {
        constexpr double R = double(Kernel::radius());
        const double* g = grid[Axis];
        const double inverse_h = p.inverse_h, norm = p.norm;
        const Index row = base;  // (D > 1) linear index of the row; the point is row * n + i
        const Index n_last = Axis == 0 ? 0 : shape[Axis];
        if (nf == 1) {
          double* out = values + row * n_last;
          const double A = p.weighted[0], V = p.weight;
          double* sum = sums ? sums + row * n_last : nullptr;
          if (sum) {
            SPHCORE_SIMD
            for (Index i = i0; i <= i1; ++i) {
              const double d = g[i] - c;
              const double w = norm * kernel.template f<D>(std::sqrt(used + d * d) * inverse_h);
              out[i] += A * w;
              sum[i] += V * w;
            }
          } else {
            SPHCORE_SIMD
            for (Index i = i0; i <= i1; ++i) {
              const double d = g[i] - c;
              out[i] += A * (norm * kernel.template f<D>(std::sqrt(used + d * d) * inverse_h));
            }
          }
        } else {
          for (Index i = i0; i <= i1; ++i) {
            const double d = g[i] - c;
            const double q = std::sqrt(used + d * d) * inverse_h;
            if (q > R) continue;
            const double w = norm * kernel.template f<D>(q);
            double* out = values + (row * n_last + i) * nf;
            for (Index f = 0; f < nf; ++f) out[f] += p.weighted[f] * w;
            if (sums) sums[row * n_last + i] += p.weight * w;
          }
        }
      }
    }
  }

  // The periodic images k, in increasing order within [k_first, k_last], of a coordinate x whose
  // `reach` may touch a grid point lo + (i + 1/2) spacing, i in [0, count): `for (Index k;
  // walk.next(k);)`. When the images outnumber the grid points (bounds much wider than the box),
  // only the images near each grid point are visited, so the work follows the grid and not the
  // bounds; otherwise every image is (the caller skips those that touch nothing).
  struct ImageWalk {
    ImageWalk(double x, double reach, double length, double lo, double spacing, Index count, Index k_first,
              Index k_last)
        : x_(x), margin_(reach * (1 + 1e-12)), length_(length), lo_(lo), spacing_(spacing), count_(count),
          next_(k_first), last_(k_last), window_(k_first - 1),
          per_point_(length > 0 && k_last - k_first > count + 2) {}
    bool next(Index& k) {
      if (!per_point_) {
        if (next_ > last_) return false;
        k = next_++;
        return true;
      }
      while (next_ > window_) {  // the window of the next grid point
        if (point_ >= count_) return false;
        const double g = lo_ + (double(point_++) + 0.5) * spacing_;
        next_ = std::max(next_, detail::clamped_index(std::ceil((g - margin_ - x_) / length_)));
        window_ = std::min(last_, detail::clamped_index(std::floor((g + margin_ - x_) / length_)));
      }
      k = next_++;
      return true;
    }

   private:
    double x_, margin_, length_, lo_, spacing_;
    Index count_, next_, last_, window_, point_ = 0;
    bool per_point_;
  };

  // The grid of the line path, which runs when the search has a single level.
  const CellGrid<D>& grid() const { return search_.level(0); }

  // The line path (values with one smoothing length for all queries on a cell grid). Queries are
  // sorted by cell, x fastest, so the queries of one slab (cells with the same z, or all of them
  // in 1 and 2 D) are consecutive, and in a slab those of one cell. A slab's candidates (or a
  // piece's: the cells within reach of its queries) are copied once into a buffer of blocks, one
  // per (x cell, y cell) with y the faster, each block holding the cells z - K .. z + K of that
  // column, periodic images applied. The candidates of a query cell (cx, cy) are then 2 K + 1
  // contiguous ranges, one per x cell cx - K .. cx + K, each the blocks cy - K .. cy + K (one
  // range in 1 D). K[a] = 1 + floor(reach / edge[a]) cells on each side hold every particle in
  // reach of the cell. A query's result depends only on its cell's ranges, not on the slab, the
  // piece, the grouping or the threads.
  struct LineStencil {
    bool usable = false;
    std::array<int, D> reach{};              // K per axis
    std::vector<std::array<int, D>> rows;    // offsets on axes 2 .. D-1 (entries 0, 1 unused)
  };
  static constexpr Index kSlabTask = 2048;

  // Keys per slab: cells with the same coordinates on axes 2 .. D-1.
  Index slab_keys() const {
    if (search_.levels() == 1) {
      return D >= 3 ? grid().cell_stride(2) : search_.key_count();
    } else {
      return 1;
    }
  }

  struct Job {
    FieldsRef<double> fields;
    PointsRef<double, D> at;
    ColumnRef<double> h_query;
    const InterpolationRequest& request;
    const InterpolationOutput& out;
    const double* weight;
    const double* weighted;
    const double* inverse_h;  // per sorted particle (particle and symmetric modes)
    const double* norm;       // sigma_D / h^D
    const double* reach2;     // (R h)^2, with a relative margin of 1e-12
    const double* h;
    Index nf;
    SmoothingMode mode;
    const LineStencil* lines = nullptr;  // the line path's stencil, when it applies
    const Index* line_start = nullptr;   // for the line path: the queries of each slab,
    Index line_count = 0;
    // and of query_order[t] its
    const double* sorted_at = nullptr;   // coordinates (D per query)
    const Index* sorted_x = nullptr;     // and cell key (-1 outside the grid)
    detail::Interrupt* interrupt = nullptr;
    Simd simd = Simd::portable;  // the pair loops' instruction set, chosen once per call
  };

  // Two pair loops per kernel and dimension: smoothing length per query or per particle
  // (symmetric is the per-particle loop with a run-time flag), values only or every moment.
  template <class Kernel>
  void dispatch(const Kernel& kernel, detail::Moments moments, SmoothingMode mode, const Job& job,
                const Index* query_order, Index first, Index last, int threads) const {
    using detail::Moments;
    const bool full = moments == Moments::full;
    if (mode == SmoothingMode::query) {
      if (full) return run<Moments::full, SmoothingMode::query>(kernel, job, query_order, first, last, threads);
      return run<Moments::values, SmoothingMode::query>(kernel, job, query_order, first, last, threads);
    }
    if (full) return run<Moments::full, SmoothingMode::particle>(kernel, job, query_order, first, last, threads);
    return run<Moments::values, SmoothingMode::particle>(kernel, job, query_order, first, last, threads);
  }

  template <detail::Moments Mo, SmoothingMode Mode, class Kernel>
  void run(const Kernel& kernel, const Job& job, const Index* query_order, Index first, Index last,
           int threads) const {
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
        buffer.resize(static_cast<std::size_t>(detail::Accumulator<D>::buffer_size(job.nf)));
      } catch (...) {
SPHCORE_OMP(critical(sphcore_interpolate_error))
        if (!error) error = std::current_exception();
      }
      Candidates candidates;
      if (!buffer.empty() && !tasks.empty()) {
        detail::Accumulator<D> acc(buffer.data(), job.nf);
        LineBuffer line;
SPHCORE_OMP(for schedule(dynamic, 1))
        for (Index task = 0; task < Index(tasks.size()) / 3; ++task) {
          if (job.interrupt->stopped()) continue;
          try {
            this->template values_line<Mo>(kernel, job, query_order, tasks[3 * task], tasks[3 * task + 1],
                                           tasks[3 * task + 2], acc, candidates, line);
            job.interrupt->poll();
          } catch (...) {
SPHCORE_OMP(critical(sphcore_interpolate_error))
            if (!error) error = std::current_exception();
          }
        }
      } else if constexpr (Mo == detail::Moments::values && Mode == SmoothingMode::query) {
        if (!buffer.empty()) {
          detail::Accumulator<D> acc(buffer.data(), job.nf);
          // Blocks of kValuesBlock queries (fixed by `first`, not by the threads); within a block,
          // up to kGroup consecutive queries with the same cell and radius share one pass over the
          // cell's rows. Each query's packed pairs, and so its result, do not depend on the grouping.
          const Index block = kValuesBlock, blocks = (last - first + block - 1) / block;
SPHCORE_OMP(for schedule(dynamic, 1))
          for (Index blk = 0; blk < blocks; ++blk) {
            if (job.interrupt->stopped()) continue;
            try {
              const Index b = first + blk * block;
              this->values_block(kernel, job, query_order, b, std::min(last, b + block), acc, candidates);
              job.interrupt->poll();
            } catch (...) {
SPHCORE_OMP(critical(sphcore_interpolate_error))
              if (!error) error = std::current_exception();
            }
          }
        }
      } else if (!buffer.empty()) {
        detail::Accumulator<D> acc(buffer.data(), job.nf);
SPHCORE_OMP(for schedule(dynamic, 64))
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

  // The candidate neighbours of a cell of queries, copied contiguously (structure of arrays) with
  // their periodic images applied: the pair loops then stream through plain arrays. A buffer
  // is a function of (cell, search radius) only, so reusing it for the next query of the same
  // cell changes nothing in the result. Grows only when a cell has more candidates than any
  // before it (amortised, not per query).
  // Where a query falls on each level of the search: the cell of the level's grid holding it
  // (the grid continued beyond its extent), that cell's box and the search radius on the level;
  // levels out of reach of the box are inactive. A query's candidates are a function of its Where
  // alone, so the queries of equal Wheres (the same cells and radii) share them. A point too far
  // out for its cell to be represented searches from itself and shares nothing.
  static constexpr int kMaxLevels = LevelledGrid<D>::kMaxLevels;
  struct Where {
    bool cacheable = false;
    std::uint32_t active = 0;
    std::array<std::array<Index, D>, kMaxLevels> cell;
    std::array<Point, kMaxLevels> lo, hi;
    std::array<double, kMaxLevels> radius;

    bool same(const Where& o, int levels) const {
      if (!(cacheable && o.cacheable && active == o.active)) return false;
      for (int l = 0; l < levels; ++l)
        if ((active >> l & 1u) && !(cell[l] == o.cell[l] && radius[l] == o.radius[l])) return false;
      return true;
    }
  };

  // The Where of y, the search radius on level l being R (cq h_q + cp h_max(l)): (1, 0) for the
  // query's h, (0, 1) for the particles' own, (1/2, 1/2) for the symmetric mean.
  void locate(const Point& y, double R, double hq, double cq, double cp, Where& where) const {
    where.cacheable = true;
    where.active = 0;
    const int key = search_.key_level();
    for (int l = 0; l < search_.levels(); ++l) {
      const CellGrid<D>& g = search_.level(l);
      if (g.size() == 0 && l != key) continue;
      const double radius = R * (cq * hq + cp * search_.level_h_max(l));
      if (l > key) {
        // Finer levels than the most populous one take its cell: a query moves to the next
        // cell of a fine level at nearly every step, and rebuilding the fine level's few
        // candidates that often costs more than the ones a larger cell adds.
        where.cell[l] = where.cell[key];
        where.lo[l] = where.lo[key];
        where.hi[l] = where.hi[key];
      } else if (!g.cell_box(y, where.cell[l], where.lo[l], where.hi[l])) {
        where.cacheable = false;
        where.cell[l].fill(0);
        where.lo[l] = y;
        where.hi[l] = y;
      }
      if (g.size() == 0) continue;
      const double reach = radius * (1.0 + 1e-12) + 1e-300;
      if (!(g.distance2_to_cells(where.lo[l], where.hi[l]) <= reach * reach)) continue;
      where.radius[l] = radius;
      where.active |= 1u << l;
    }
  }

  // One level's candidate rows for one (cell, radius).
  struct LevelRows {
    std::vector<Index> begin, end;
    std::vector<double> shift;  // D per row
    Index rows = 0, count = 0;
    bool valid = false;
    std::array<Index, D> cell{};
    double radius = -1;
    void add(Index b, Index e, const Point& s) {
      if (rows == Index(begin.size())) {
        const std::size_t n = static_cast<std::size_t>(std::max<Index>(2 * rows, 32));
        begin.resize(n);
        end.resize(n);
        shift.resize(n * D);
      }
      begin[rows] = b;
      end[rows] = e;
      for (int a = 0; a < D; ++a) shift[rows * D + a] = s[a];
      ++rows;
      count += e - b;
    }
  };

  // One level's candidates for one (cell, radius), copied contiguously (structure of arrays) with
  // their periodic images applied, fields field-major (weighted[f * capacity + t]), kept while the
  // queries stay in that cell: the pair loops then stream through plain arrays.
  struct LevelCopy {
    std::array<std::vector<double>, D> x;
    std::vector<double> weight, weighted, inverse_h, norm, reach2, h;
    std::vector<Index> slot;
    Index size = 0, capacity = 0;
    bool valid = false;
    std::array<Index, D> cell{};
    double radius = -1;
    void grow(Index needed, Index nf, bool per_particle) {
      if (capacity >= needed) return;
      capacity = std::max<Index>(needed, 2 * capacity);
      const std::size_t n = static_cast<std::size_t>(capacity);
      for (auto& column : x) column.resize(n);
      weight.resize(n);
      weighted.resize(n * static_cast<std::size_t>(nf));
      slot.resize(n);
      if (per_particle) {
        inverse_h.resize(n);
        norm.resize(n);
        reach2.resize(n);
        h.resize(n);
      }
    }
  };

  // A thread's candidate buffers: the rows of the last Where (the point path), each level's
  // copied candidates (the copy paths), and the packed pairs. Grown when a query needs more than
  // any before it (amortised, not per query).
  // Up to kLanes pairs of a query for the full moments: y - x_j, r^2, 1/h, sigma / h^D, V_j and
  // V_j A_j of every field (field f at fields[f * kLanes + l]). Lanes from n on are zero.
  struct PairBlock {
    alignas(64) double dx[D][8];
    alignas(64) double r2[8], inverse_h[8], norm[8], weight[8];
    std::vector<double> fields;
    int n = 0;
    void start(Index nf) {
      if (Index(fields.size()) < nf * 8) fields.resize(static_cast<std::size_t>(nf * 8));
      n = 0;
    }
  };

  // The lane partial sums of a query's full moments: count, s0, s1 (D), and per field a0 and
  // ag (D); combined into the accumulator in a fixed order once the query's pairs are done.
  struct MomentLanes {
    std::vector<double> sums;
    Index nf = 0;
    void start(Index fields) {
      nf = fields;
      sums.assign(static_cast<std::size_t>((2 + D + nf * (1 + D)) * 8), 0.0);
    }
    double* count() { return sums.data(); }
    double* s0() { return sums.data() + 8; }
    double* s1(int a) { return sums.data() + (2 + a) * 8; }
    double* a0(Index f) { return sums.data() + (2 + D + f * (1 + D)) * 8; }
    double* ag(Index f, int a) { return a0(f) + (1 + a) * 8; }
    void finish(detail::Accumulator<D>& acc) {
      acc.count += static_cast<std::int64_t>(detail::combine_lanes(count()));
      acc.s0 += detail::combine_lanes(s0());
      for (int a = 0; a < D; ++a) acc.s1[a] += detail::combine_lanes(s1(a));
      for (Index f = 0; f < nf; ++f) {
        acc.a0[f] += detail::combine_lanes(a0(f));
        for (int a = 0; a < D; ++a) acc.ag[f * D + a] += detail::combine_lanes(ag(f, a));
      }
    }
  };

  struct Candidates {
    std::vector<double> scratch, kernel_values;
    std::vector<Index> selected;
    Index size = 0;
    bool reusable = false;  // the candidates are those of where[current]
    Where where[2];
    int current = 0;
    Where& next() { return where[1 - current]; }  // for the Where of the next query
    Where scratch_where;
    std::array<LevelRows, kMaxLevels> level_rows;
    std::array<LevelCopy, kMaxLevels> copies;

    // The point path: candidate rows, and room for `needed` packed pairs.
    std::vector<Index> row_begin, row_end;
    std::vector<double> row_shift, packed_weight, packed_field;
    std::vector<double> packed_inverse_h, packed_norm;  // the pairs' own 1/h and sigma / h^D
    Index rows = 0;
    void grow_rows(Index needed) {
      const std::size_t n = static_cast<std::size_t>(std::max<Index>({needed, 2 * Index(row_begin.size()), 64}));
      row_begin.resize(n);
      row_end.resize(n);
      row_shift.resize(n * D);
    }
    // Room for `needed` packed pairs in every packed array.
    void grow_selection(Index needed) {
      const std::size_t want = static_cast<std::size_t>(needed);
      if (scratch.size() >= want && kernel_values.size() >= want && selected.size() >= want &&
          packed_weight.size() >= want && packed_field.size() >= want && packed_inverse_h.size() >= want)
        return;
      const std::size_t n = static_cast<std::size_t>(std::max<Index>({needed, 2 * Index(packed_field.size()), 256}));
      if (scratch.size() < n) scratch.resize(n);
      if (kernel_values.size() < n) kernel_values.resize(n);
      if (selected.size() < n) selected.resize(n);
      if (packed_weight.size() < n) packed_weight.resize(n);
      if (packed_field.size() < n) packed_field.resize(n);
      if (packed_inverse_h.size() < n) packed_inverse_h.resize(n);
      if (packed_norm.size() < n) packed_norm.resize(n);
    }

    PairBlock block;  // the full moments' pairs, eight at a time
    MomentLanes moments;
  };

  // Brings cand.copies up to date with `where`: a level is copied anew only when the query has
  // left its cell (or the radius changed). The copy of a level is a function of its cell and
  // radius alone, so the result does not depend on which query made it.
  void refresh_copies(const Job& job, const Where& where, bool per_particle, Candidates& cand) const {
    for (int l = 0; l < search_.levels(); ++l) {
      LevelCopy& c = cand.copies[static_cast<std::size_t>(l)];
      if (!(where.active >> l & 1u)) {
        c.valid = false;
        c.size = 0;
        continue;
      }
      if (c.valid && where.cacheable && c.cell == where.cell[l] && c.radius == where.radius[l]) continue;
      LevelRows& lr = cand.level_rows[static_cast<std::size_t>(l)];
      lr.rows = 0;
      lr.count = 0;
      lr.valid = false;
      search_.for_each_range(l, where.lo[l], where.hi[l], where.radius[l], true,
                             [&lr](Index begin, Index end, const Point& shift) { lr.add(begin, end, shift); });
      copy_rows(job, lr, per_particle, c);
      c.valid = where.cacheable;
      c.cell = where.cell[l];
      c.radius = where.radius[l];
    }
  }

  void copy_rows(const Job& job, const LevelRows& lr, bool per_particle, LevelCopy& c) const {
    c.grow(lr.count, job.nf, per_particle);
    const Index capacity = c.capacity;
    Index t = 0;
    for (Index r = 0; r < lr.rows; ++r) {
      const Index begin = lr.begin[r], end = lr.end[r], len = end - begin;
      for (int a = 0; a < D; ++a) {
        const double* X = search_.coordinate(a) + begin;
        const double shift = lr.shift[r * D + a];
        double* out = c.x[a].data() + t;
        for (Index s = 0; s < len; ++s) out[s] = X[s] + shift;
      }
      for (Index s = 0; s < len; ++s) c.slot[t + s] = begin + s;
      std::copy(job.weight + begin, job.weight + end, c.weight.data() + t);
      if (job.nf == 1) {
        std::copy(job.weighted + begin, job.weighted + end, c.weighted.data() + t);
      } else {
        for (Index f = 0; f < job.nf; ++f)
          for (Index s = begin; s < end; ++s) c.weighted[f * capacity + t + (s - begin)] = job.weighted[s * job.nf + f];
      }
      if (per_particle) {
        std::copy(job.inverse_h + begin, job.inverse_h + end, c.inverse_h.data() + t);
        std::copy(job.norm + begin, job.norm + end, c.norm.data() + t);
        std::copy(job.reach2 + begin, job.reach2 + end, c.reach2.data() + t);
        std::copy(job.h + begin, job.h + end, c.h.data() + t);
      }
      t += len;
    }
    c.size = t;
  }

  // Values with a smoothing length per query (the point loop; one h for all takes the line loop
  // above). The cell rows near the query's cell (pruned by their exact distance to it) are listed
  // once per cell; then one pass over the sorted particle arrays computes squared distances and
  // compacts the pairs inside the support (branch-free) into packed arrays of r^2, V_j and
  // V_j A_j; then the kernel and the sums run on those only. Both passes run over lanes in the
  // call's instruction set; the packed arrays are the same on every set, and the kernel pass
  // keeps kLanes explicit partial sums combined in a fixed order, so the result does not depend
  // on the number of threads.
  static constexpr Index kLanes = 8;
  static constexpr Index kValuesBlock = 64;

  // The source of a pair pass: rows [row_begin, row_end) of the arrays x, weight and field
  // (field 0 at field[t * field_stride]), each row with its periodic shift.
  struct PairPass {
    Index rows = 0;
    Candidates* cand = nullptr;
    const double* x[D] = {};
    const double* weight = nullptr;
    const double* field = nullptr;
    Index field_stride = 1;
  };

  static constexpr int kGroup = 8;

  // The smoothing-length constants of query i (query mode).
  template <class Kernel>
  static void query_constants(const Kernel& kernel, const Job& job, Index i, double& radius, double& inverse_h,
                              double& norm, double& cut2) {
    constexpr double R = double(Kernel::radius());
    const double hq = job.h_query.size() == 1 ? job.h_query(0) : job.h_query(i);
    radius = R * hq;
    inverse_h = 1.0 / hq;
    norm = kernel.sigma(D) * detail::inverse_power<D>(hq);
    cut2 = radius * radius * (1 + 1e-12);
  }

  // The queries query_order[b .. e) of the values path, outputs written.
  template <class Kernel>
  void values_block(const Kernel& kernel, const Job& job, const Index* query_order, Index b, Index e,
                    detail::Accumulator<D>& acc, Candidates& cand) const {
    Index t = b;
    while (t < e) {
      Index ids[kGroup];
      Point ys[kGroup];
      double inverse_h[kGroup], norm[kGroup], cut2[kGroup];
      double radius;
      ids[0] = query_order[t];
      ys[0] = job.at.row(ids[0]).transpose();
      query_constants(kernel, job, ids[0], radius, inverse_h[0], norm[0], cut2[0]);
      Where& where = cand.next();
      locate(ys[0], radius, 1.0, 1.0, 0.0, where);
      int count = 1;
      if (where.cacheable) {
        while (count < kGroup && t + count < e) {
          const Index i = query_order[t + count];
          const Point y = job.at.row(i).transpose();
          double r, ih, nm, c2;
          query_constants(kernel, job, i, r, ih, nm, c2);
          if (!(r == radius)) break;
          locate(y, r, 1.0, 1.0, 0.0, cand.scratch_where);
          if (!cand.scratch_where.same(where, search_.levels())) break;
          ids[count] = i;
          ys[count] = y;
          inverse_h[count] = ih;
          norm[count] = nm;
          cut2[count] = c2;
          ++count;
        }
      }
#if defined(__GNUC__)
      // Queries are visited in spatial order, not in memory order: fetch ahead.
      for (Index a = t + count; a < std::min(e, t + count + 8); ++a) {
        const Index ahead = query_order[a];
        __builtin_prefetch(job.at.data() + ahead * job.at.rowStride());
        if (job.out.values) __builtin_prefetch(job.out.values + ahead * job.nf, 1);
      }
#endif
      if (count == 1) {
        acc.reset(job.nf, detail::Moments::values);
        values_at_point(kernel, job, ys[0], radius, inverse_h[0], norm[0], cut2[0], acc, cand);
        finish<detail::Moments::values>(job, ids[0], acc);
      } else {
        cache_rows(cand, where);
        const Index slot = (cand.size + 2 * kLanes) / kLanes * kLanes;
        cand.grow_selection(count * slot);
        PairPass pass = pair_pass(job, cand);
        pass.rows = cand.rows;
        Index k[kGroup] = {};
        lanes::with_lanes(job.simd, [&](auto lanes) {
          using L = decltype(lanes);
          switch (count) {
            case 2: return compact_group<L, 2>(pass, ys, cut2, slot, k);
            case 3: return compact_group<L, 3>(pass, ys, cut2, slot, k);
            case 4: return compact_group<L, 4>(pass, ys, cut2, slot, k);
            case 5: return compact_group<L, 5>(pass, ys, cut2, slot, k);
            case 6: return compact_group<L, 6>(pass, ys, cut2, slot, k);
            case 7: return compact_group<L, 7>(pass, ys, cut2, slot, k);
            default: return compact_group<L, 8>(pass, ys, cut2, slot, k);
          }
        });
        for (int q = 0; q < count; ++q) {
          acc.reset(job.nf, detail::Moments::values);
          values_from_pairs(kernel, job, k[q], q * slot, inverse_h[q], norm[q], cut2[q], acc, cand);
          finish<detail::Moments::values>(job, ids[q], acc);
        }
      }
      t += count;
    }
  }

  // The rows of `where` in cand.row_*, level after level. Each level's rows are kept while the
  // queries stay in its cell (with the same radius), so moving to the next cell of a fine level
  // walks that level alone. `where` is cand.next(): it becomes the current one.
  void cache_rows(Candidates& cand, const Where& where) const {
    if (cand.reusable && where.same(cand.where[cand.current], search_.levels())) return;
    cand.reusable = false;  // until the rows are complete
    Index rows = 0, count = 0;
    for (int l = 0; l < search_.levels(); ++l) {
      LevelRows& lr = cand.level_rows[static_cast<std::size_t>(l)];
      if (!(where.active >> l & 1u)) {
        lr.valid = false;
        continue;
      }
      if (!(lr.valid && where.cacheable && lr.cell == where.cell[l] && lr.radius == where.radius[l])) {
        lr.rows = 0;
        lr.count = 0;
        search_.for_each_range(l, where.lo[l], where.hi[l], where.radius[l], true,
                               [&lr](Index begin, Index end, const Point& shift) { lr.add(begin, end, shift); });
        lr.valid = where.cacheable;
        lr.cell = where.cell[l];
        lr.radius = where.radius[l];
      }
      if (rows + lr.rows > Index(cand.row_begin.size())) cand.grow_rows(rows + lr.rows);
      std::copy(lr.begin.begin(), lr.begin.begin() + lr.rows, cand.row_begin.begin() + rows);
      std::copy(lr.end.begin(), lr.end.begin() + lr.rows, cand.row_end.begin() + rows);
      std::copy(lr.shift.begin(), lr.shift.begin() + lr.rows * D, cand.row_shift.begin() + rows * D);
      rows += lr.rows;
      count += lr.count;
    }
    cand.rows = rows;
    cand.size = count;
    cand.current = 1 - cand.current;
    cand.reusable = where.cacheable;
  }

  PairPass pair_pass(const Job& job, Candidates& cand) const {
    PairPass pass{};
    pass.cand = &cand;
    for (int a = 0; a < D; ++a) pass.x[a] = search_.coordinate(a);
    pass.weight = job.weight;
    pass.field = job.weighted;
    pass.field_stride = job.nf;
    return pass;
  }

  LineStencil line_stencil(double radius) const {
    LineStencil st;
    if (search_.levels() == 1) {
      const double reach = radius * (1.0 + 1e-12) + 1e-300;
      for (int a = 0; a < D; ++a) {
        const double k = std::floor(reach / grid().cell_edge(a));
        if (!(k >= 0 && k < double(kMaxLineReach))) return st;
        st.reach[a] = 1 + static_cast<int>(k);
      }
      // Odometer over the offsets of axes 2 .. D-1 (one row of no offsets below 3 D).
      std::array<int, D> o{};
      for (int a = 2; a < D; ++a) o[a] = -st.reach[a];
      while (true) {
        st.rows.push_back(o);
        int a = 2;
        while (a < D && o[a] == st.reach[a]) {
          o[a] = -st.reach[a];
          ++a;
        }
        if (a >= D) break;
        ++o[a];
      }
      st.usable = true;
    }
    return st;
  }
  static constexpr int kMaxLineReach = 8;

  // A slab's candidates (structure of arrays), block by block.
  struct LineBuffer {
    std::array<std::vector<double>, D> x;
    std::vector<double> weight, field;  // V_j and V_j A_j (field 0)
    std::vector<Index> slot;            // the sorted particle (for the fields after the first)
    std::vector<Index> position;        // 0, 1, 2, ... (the pairs of full moments record it)
    std::vector<Index> start;           // block (kx, ky) begins at start[kx ny + ky]
    std::vector<Index> row_base;        // per stencil row: linear index of its cell at x = y = 0
    std::vector<Point> row_shift;
    std::vector<Index> span;            // (begin, end, destination) per block and row
    std::vector<Index> wrap0, wrap1;    // the grid's x cell of each kx, y cell of each ky
    std::vector<double> shift0, shift1;  // and their periodic shifts
    Index x0 = 0, x1 = -1, y0 = 0, y1 = 0, ny = 1, size = 0;
    bool weights = true;  // whether `weight` is filled
    // Room for n candidates and kLanes of slack.
    void grow(Index n, bool slots) {
      n += kLanes;
      if (Index(weight.size()) >= n && (!slots || Index(slot.size()) >= n)) return;
      const std::size_t cap = static_cast<std::size_t>(std::max<Index>(n, 2 * Index(weight.size())));
      for (auto& c : x) c.resize(cap);
      weight.resize(cap);
      field.resize(cap);
      if (slots) slot.resize(cap);
    }
  };

  // The cells first .. last of axis a (unwrapped, clamped to the grid on an open axis): their
  // cells in the grid and periodic shifts. Returns the clamped range.
  std::pair<Index, Index> axis_cells(int a, Index first, Index last, std::vector<Index>& wrapped,
                                     std::vector<double>& shift) const {
    const PeriodicBox<D>& box = search_.box();
    const Index n = grid().cells(a);
    if (!box.periodic(a)) {
      first = std::max<Index>(first, 0);
      last = std::min<Index>(last, n - 1);
    }
    const Index count = std::max<Index>(last - first + 1, 0);
    wrapped.resize(static_cast<std::size_t>(count));
    shift.resize(static_cast<std::size_t>(count));
    for (Index k = 0; k < count; ++k) {
      const Index c = first + k;
      const Index period = box.periodic(a) ? (c >= 0 ? c / n : -((-c + n - 1) / n)) : 0;
      wrapped[k] = c - period * n;
      shift[k] = double(period) * box.length[a];
    }
    return {first, last};
  }

  // Fills `buf` with the candidates of the slab holding `cell` (its axes 2 .. D-1) within reach
  // of the query cells [cx_lo, cx_hi] x [cy_lo, cy_hi].
  void build_line(const Job& job, const std::array<Index, D>& cell, Index cx_lo, Index cx_hi, Index cy_lo,
                  Index cy_hi, bool slots, bool weights, LineBuffer& buf) const {
    buf.weights = weights;
    if (search_.levels() == 1) {
      const LineStencil& st = *job.lines;
      const PeriodicBox<D>& box = search_.box();
      buf.row_base.clear();
      buf.row_shift.clear();
      for (const auto& o : st.rows) {
        Index base = 0;
        Point shift = Point::Zero();
        bool inside = true;
        for (int a = 2; a < D; ++a) {
          Index c = cell[a] + o[a];
          const Index n = grid().cells(a);
          if (box.periodic(a)) {
            const Index period = c >= 0 ? c / n : -((-c + n - 1) / n);
            c -= period * n;
            shift[a] = double(period) * box.length[a];
          } else if (c < 0 || c >= n) {
            inside = false;
            break;
          }
          base += c * grid().cell_stride(a);
        }
        if (!inside) continue;
        buf.row_base.push_back(base);
        buf.row_shift.push_back(shift);
      }
      std::tie(buf.x0, buf.x1) = axis_cells(0, cx_lo - st.reach[0], cx_hi + st.reach[0], buf.wrap0, buf.shift0);
      if (D >= 2) {
        std::tie(buf.y0, buf.y1) = axis_cells(D >= 2 ? 1 : 0, cy_lo - st.reach[D >= 2 ? 1 : 0],
                                              cy_hi + st.reach[D >= 2 ? 1 : 0], buf.wrap1, buf.shift1);
      } else {
        buf.y0 = buf.y1 = 0;
        buf.wrap1.assign(1, 0);
        buf.shift1.assign(1, 0.0);
      }
      const Index stride1 = D >= 2 ? grid().cell_stride(D >= 2 ? 1 : 0) : 0;
      const Index rows = Index(buf.row_base.size()), nx = buf.x1 - buf.x0 + 1, ny = buf.y1 - buf.y0 + 1;
      buf.ny = ny;
      const Index blocks = nx * ny;
      // Spans (begin, end, destination) per block and row at span[3 (block rows + r)], found in
      // the grid's order (so cell_start is read in sequence); destinations block by block.
      buf.span.resize(static_cast<std::size_t>(3 * rows * blocks));
      buf.start.resize(static_cast<std::size_t>(blocks + 1));
      for (Index r = 0; r < rows; ++r)
        for (Index ky = 0; ky < ny; ++ky)
          for (Index kx = 0; kx < nx; ++kx) {
            const Index c = buf.row_base[r] + buf.wrap1[ky] * stride1 + buf.wrap0[kx];
            Index* span = buf.span.data() + 3 * ((kx * ny + ky) * rows + r);
            span[0] = grid().cell_start(c);
            span[1] = grid().cell_start(c + 1);
          }
      Index total = 0;
      for (Index block = 0; block < blocks; ++block) {
        buf.start[block] = total;
        for (Index r = 0; r < rows; ++r) {
          Index* span = buf.span.data() + 3 * (block * rows + r);
          span[2] = total;
          total += span[1] - span[0];
        }
      }
      buf.start[blocks] = total;
      buf.size = total;
      buf.grow(total, slots);
      if (Index(buf.position.size()) < total) {
        const Index old = Index(buf.position.size());
        buf.position.resize(static_cast<std::size_t>(total));
        for (Index u = old; u < total; ++u) buf.position[u] = u;
      }
      lanes::with_lanes(job.simd, [&](auto lanes) { fill_line<decltype(lanes)>(job, slots, buf); });
    } else {
      (void)job, (void)cell, (void)cx_lo, (void)cx_hi, (void)cy_lo, (void)cy_hi, (void)slots, (void)weights,
          (void)buf;
    }
  }

  // The copy of build_line, in the grid's order, so that the particles are read in sequence (the
  // buffer's order comes from the destinations).
  template <class L>
  SPHCORE_ALWAYS_INLINE void fill_line(const Job& job, bool slots, LineBuffer& buf) const {
    const Index nf = job.nf;
    const Index rows = Index(buf.row_base.size()), nx = buf.x1 - buf.x0 + 1, ny = buf.ny;
    for (Index r = 0; r < rows; ++r) {
      double shift[D];
      for (int a = 2; a < D; ++a) shift[a] = buf.row_shift[r][a];
      for (Index ky = 0; ky < ny; ++ky) {
        if (D >= 2) shift[D >= 2 ? 1 : 0] = buf.shift1[ky];
        for (Index kx = 0; kx < nx; ++kx) {
          const Index* span = buf.span.data() + 3 * ((kx * ny + ky) * rows + r);
          const Index b = span[0], len = span[1] - span[0], t = span[2];
          shift[0] = buf.shift0[kx];
          if (len <= 0) continue;
          if (L::simd != Simd::portable && nf == 1 && !slots) {
            // Eight candidates at a time, the last group masked.
            for (Index u = 0; u < len; u += lanes::kWidth) {
              const Index left = len - u;
              for (int a = 0; a < D; ++a)
                L::store_n(buf.x[a].data() + t + u,
                           L::add(L::load_n(search_.coordinate(a) + b + u, left), L::set1(shift[a])), left);
              if (buf.weights) L::store_n(buf.weight.data() + t + u, L::load_n(job.weight + b + u, left), left);
              L::store_n(buf.field.data() + t + u, L::load_n(job.weighted + b + u, left), left);
            }
            continue;
          }
          for (int a = 0; a < D; ++a) {
            const double* from = search_.coordinate(a) + b;
            double* to = buf.x[a].data() + t;
            for (Index u = 0; u < len; ++u) to[u] = from[u] + shift[a];
          }
          if (buf.weights)
            for (Index u = 0; u < len; ++u) buf.weight[t + u] = job.weight[b + u];
          for (Index u = 0; u < len; ++u) buf.field[t + u] = job.weighted[(b + u) * nf];
          if (slots)
            for (Index u = 0; u < len; ++u) buf.slot[t + u] = b + u;
        }
      }
    }
  }

  // The queries query_order[b .. e) of slab `line_id` (line path), outputs written.
  template <detail::Moments Mo, class Kernel>
  void values_line(const Kernel& kernel, const Job& job, const Index* query_order, Index b, Index e, Index line_id,
                   detail::Accumulator<D>& acc, Candidates& cand, LineBuffer& line) const {
    if (search_.levels() == 1) {
      constexpr bool full = Mo == detail::Moments::full;
      // Full moments read V_j and the positions from the buffer (the pairs record them).
      const bool with_weight = full || job.request.normalize || job.out.kernel_sum != nullptr;
      const bool slots = job.nf > 1;
      double radius, inverse_h, norm, cut2;
      query_constants(kernel, job, query_order[b], radius, inverse_h, norm, cut2);
      const Index n0 = grid().cells(0), n1 = D >= 2 ? grid().cells(D >= 2 ? 1 : 0) : 1;
      // The cells of the queries inside the grid (the others take the point path): keys are
      // sorted, so the first and last give the y range, and the x range unless they differ in y.
      Index first = -1, last = -1;
      for (Index t = b; t < e && first < 0; ++t) first = job.sorted_x[t];
      for (Index t = e; t > b && last < 0; --t) last = job.sorted_x[t - 1];
      if (first >= 0) {
        const Index cy_lo = D >= 2 ? (first / n0) % n1 : 0, cy_hi = D >= 2 ? (last / n0) % n1 : 0;
        const bool one_row = cy_lo == cy_hi;
        const Index cx_lo = one_row ? first % n0 : 0, cx_hi = one_row ? last % n0 : n0 - 1;
        std::array<Index, D> slab{};
        for (int a = 2; a < D; ++a) slab[a] = (line_id * slab_keys() / grid().cell_stride(a)) % grid().cells(a);
        build_line(job, slab, cx_lo, cx_hi, cy_lo, cy_hi, slots, with_weight, line);
      }
      const Index K0 = job.lines->reach[0], K1 = D >= 2 ? job.lines->reach[D >= 2 ? 1 : 0] : 0;
      Index t = b;
      while (t < e) {
#if defined(__GNUC__)
        if (job.out.values && t + 16 < e) __builtin_prefetch(job.out.values + query_order[t + 16] * job.nf, 1);
#endif
        Index ids[kGroup];
        Point ys[kGroup];
        double cut[kGroup];
        ids[0] = query_order[t];
        ys[0] = Eigen::Map<const Point>(job.sorted_at + t * D);
        cut[0] = cut2;
        const Index key = job.sorted_x[t];
        if (key < 0) {
          if constexpr (full) {
            query<Mo, SmoothingMode::query>(kernel, job, ids[0], acc, cand);
          } else {
            acc.reset(job.nf, detail::Moments::values);
            values_at_point(kernel, job, ys[0], radius, inverse_h, norm, cut2, acc, cand);
          }
          finish<Mo>(job, ids[0], acc);
          ++t;
          continue;
        }
        int count = 1;
        while (count < kGroup && t + count < e && job.sorted_x[t + count] == key) {
          ids[count] = query_order[t + count];
          ys[count] = Eigen::Map<const Point>(job.sorted_at + (t + count) * D);
          cut[count] = cut2;
          ++count;
        }
        // The candidate ranges: per x cell within reach, the blocks of the y cells within reach.
        const Index cx = key % n0, cy = D >= 2 ? (key / n0) % n1 : 0;
        const Index ky0 = std::max(cy - K1, line.y0) - line.y0, ky1 = std::min(cy + K1, line.y1) - line.y0 + 1;
        RangePass pass;
        for (int a = 0; a < D; ++a) pass.x[a] = line.x[a].data();
        pass.weight = line.weight.data();
        pass.field = line.field.data();
        pass.slot = full ? line.position.data() : (slots ? line.slot.data() : nullptr);
        Index total = 0;
        for (Index kx = std::max(cx - K0, line.x0) - line.x0; kx <= std::min(cx + K0, line.x1) - line.x0; ++kx) {
          const Index from = line.start[kx * line.ny + ky0], to = line.start[kx * line.ny + ky1];
          if (pass.ranges > 0 && pass.end[pass.ranges - 1] == from) {
            pass.end[pass.ranges - 1] = to;  // adjacent (always in 1 D): one range
          } else {
            pass.begin[pass.ranges] = from;
            pass.end[pass.ranges] = to;
            ++pass.ranges;
          }
          total += to - from;
        }
        const Index slot = (total + 2 * kLanes) / kLanes * kLanes;
        cand.grow_selection(count * slot);
        Index k[kGroup] = {};
        compact_range(job.simd, pass, ys, cut, count, slot, with_weight && !full, cand, k);
        if constexpr (full) {
          for (int q = 0; q < count; ++q) {
            moments_from_pairs(kernel, job, ys[q], k[q], q * slot, inverse_h, norm, line, acc, cand);
            finish<Mo>(job, ids[q], acc);
          }
          t += count;
          continue;
        }
        bool done = false;
        if constexpr (std::is_same_v<Kernel, M4<double>>) {
          double c[kGroup], s0[kGroup], a0[kGroup];
          m4_group(job.simd, count, cand, slot, k, inverse_h, with_weight, job.nf > 1, c, s0, a0);
          for (int q = 0; q < count; ++q) {
            acc.reset(job.nf, detail::Moments::values);
            acc.count = static_cast<std::int64_t>(c[q]);
            acc.s0 = s0[q] * norm;
            acc.a0[0] = a0[q] * norm;
            other_fields(job, k[q], q * slot, norm, acc, cand);
            finish<detail::Moments::values>(job, ids[q], acc);
          }
          done = true;
        }
        for (int q = 0; q < count && !done; ++q) {
          acc.reset(job.nf, detail::Moments::values);
          values_from_pairs(kernel, job, k[q], q * slot, inverse_h, norm, cut2, acc, cand, with_weight);
          finish<detail::Moments::values>(job, ids[q], acc);
        }
        t += count;
      }
    } else {
      (void)kernel, (void)job, (void)query_order, (void)b, (void)e, (void)line_id, (void)acc, (void)cand, (void)line;
    }
  }

  // The kernel pass of the line path for M4, the default kernel, for the `count` queries of a
  // group at once (their packed pairs at q * slot): the kernel in registers, with fused
  // multiply-adds, fused with q, the queries interleaved so that their dependency chains overlap.
  // With `store` the kernel values go to the candidate buffers, for the fields after the first.
  void m4_group(Simd simd, int count, Candidates& cand, Index slot, const Index* k, double inverse_h, bool with_weight,
                bool store, double* c, double* s0, double* a0) const {
    lanes::with_lanes(simd, [&](auto lanes) {
      using L = decltype(lanes);
      switch (count) {
#define SPHCORE_M4_CASE(G)                                                                         \
  case G:                                                                                          \
    return with_weight ? m4_lanes<L, G, true>(cand, slot, k, inverse_h, store, c, s0, a0)          \
                       : m4_lanes<L, G, false>(cand, slot, k, inverse_h, store, c, s0, a0);
        SPHCORE_M4_CASE(1)
        SPHCORE_M4_CASE(2)
        SPHCORE_M4_CASE(3)
        SPHCORE_M4_CASE(4)
        SPHCORE_M4_CASE(5)
        SPHCORE_M4_CASE(6)
        SPHCORE_M4_CASE(7)
        default:
          SPHCORE_M4_CASE(8)
#undef SPHCORE_M4_CASE
      }
    });
  }

  template <class L, int G, bool W>
  SPHCORE_ALWAYS_INLINE static void m4_lanes(Candidates& cand, Index slot, const Index* k, double inverse_h,
                                             bool store, double* count, double* s0, double* a0) {
    using V = typename L::V;
    const double* const r2s = cand.scratch.data();
    const double* const pw = cand.packed_weight.data();
    const double* const pa = cand.packed_field.data();
    double* const w = cand.kernel_values.data();
    const V ih = L::set1(inverse_h), one = L::set1(1), two = L::set1(2), zero = L::set1(0), quarter = L::set1(0.25);
    V c[G], sv[G], sa[G];
    Index vectors = 0;
    for (int q = 0; q < G; ++q) {
      c[q] = sv[q] = sa[q] = zero;
      vectors = std::max(vectors, (k[q] + kLanes - 1) / kLanes);
    }
    for (Index v = 0; v < vectors; ++v) {
      for (int q = 0; q < G; ++q) {
        const Index left = k[q] - v * kLanes;
        if (left <= 0) continue;
        const Index u = q * slot + v * kLanes;
        const lanes::Mask live = lanes::live(left);
        const V qv = L::q_from_r2(L::load_n(r2s + u, left), ih);
        const V a = L::max(L::sub(two, qv), zero), b = L::max(L::sub(one, qv), zero);
        const V f = L::keep(live, L::fmsub(L::mul(L::mul(a, a), a), quarter, L::mul(L::mul(b, b), b)));
        c[q] = L::add(c[q], L::keep(L::le(qv, two, live), one));
        if (W) sv[q] = L::fmadd(L::load_n(pw + u, left), f, sv[q]);
        sa[q] = L::fmadd(L::load_n(pa + u, left), f, sa[q]);
        if (store) L::storeu(w + u, f);
      }
    }
    for (int q = 0; q < G; ++q) {
      count[q] = L::sum(c[q]);
      s0[q] = W ? L::sum(sv[q]) : 0.0;
      a0[q] = L::sum(sa[q]);
    }
  }

  // The full moments of the pairs of a block, in the call's instruction set: the kernel's scalar
  // forms f and df run in a loop over the eight lanes (which vectorises), the sums go to the lane
  // partial sums, and with a correction each pair inside the support is recorded, in order.
  template <class Kernel>
  SPHCORE_ALWAYS_INLINE static void block_moments(const Kernel& kernel, PairBlock& b, Index nf, MomentLanes& m,
                                                  detail::Accumulator<D>& acc) {
    constexpr double R = double(Kernel::radius());
    alignas(64) double w[8], slope[8], in[8];
    SPHCORE_SIMD
    for (int l = 0; l < 8; ++l) {
      const double r = std::sqrt(b.r2[l]);
      const double q = r * b.inverse_h[l];
      const bool inside = l < b.n && q <= R;
      const double f = kernel.template f<D>(q), df = kernel.template df<D>(q);
      w[l] = inside ? b.norm[l] * f : 0.0;
      // grad_y W = dW/dr (y - x_j) / r, zero at r = 0.
      slope[l] = inside && r > 0 ? b.norm[l] * b.inverse_h[l] * df / r : 0.0;
      in[l] = inside ? 1.0 : 0.0;
    }
    double* const count = m.count();
    double* const s0 = m.s0();
    SPHCORE_SIMD
    for (int l = 0; l < 8; ++l) {
      count[l] += in[l];
      s0[l] += b.weight[l] * w[l];
    }
    for (int a = 0; a < D; ++a) {
      double* const s1 = m.s1(a);
      SPHCORE_SIMD
      for (int l = 0; l < 8; ++l) s1[l] += b.weight[l] * (slope[l] * b.dx[a][l]);
    }
    for (Index f = 0; f < nf; ++f) {
      const double* const A = b.fields.data() + f * 8;
      double* const a0 = m.a0(f);
      SPHCORE_SIMD
      for (int l = 0; l < 8; ++l) a0[l] += A[l] * w[l];
      for (int a = 0; a < D; ++a) {
        double* const ag = m.ag(f, a);
        SPHCORE_SIMD
        for (int l = 0; l < 8; ++l) ag[l] += A[l] * (slope[l] * b.dx[a][l]);
      }
    }
    if (acc.record) {
      for (int l = 0; l < b.n; ++l) {
        if (!(in[l] > 0)) continue;
        Point dx, g;
        for (int a = 0; a < D; ++a) {
          dx[a] = -b.dx[a][l];
          g[a] = slope[l] * b.dx[a][l];
        }
        double* recorded = acc.pairs.add(dx, w[l], g, b.weight[l]);
        for (Index f = 0; f < nf; ++f) recorded[f] = b.fields[f * 8 + l];
      }
    }
  }

  // block_moments on the block's pairs (the lanes after them zeroed), in the call's instruction
  // set; the block is then empty.
  template <class Kernel>
  void flush_block(const Kernel& kernel, const Job& job, Candidates& cand, detail::Accumulator<D>& acc) const {
    PairBlock& b = cand.block;
    const Index nf = job.nf;
    for (int l = b.n; l < 8; ++l) {
      for (int a = 0; a < D; ++a) b.dx[a][l] = 0;
      b.r2[l] = b.inverse_h[l] = b.norm[l] = b.weight[l] = 0;
      for (Index f = 0; f < nf; ++f) b.fields[f * 8 + l] = 0;
    }
    lanes::with_lanes(job.simd, [&](auto) { block_moments(kernel, b, nf, cand.moments, acc); });
    b.n = 0;
  }

  // The full moments of a query from its k packed pairs at `offset` (their buffer positions in
  // `selected`): the sums of the general loop in `query`, over the pairs inside the support only.
  template <class Kernel>
  void moments_from_pairs(const Kernel& kernel, const Job& job, const Point& y, Index k, Index offset,
                          double inverse_h, double norm, const LineBuffer& line, detail::Accumulator<D>& acc,
                          Candidates& cand) const {
    using detail::Moments;
    const Index nf = job.nf;
    acc.reset(nf, Moments::full, job.request.correction != Correction::none);
    const Index* const position = cand.selected.data() + offset;
    PairBlock& b = cand.block;
    b.start(nf);
    cand.moments.start(nf);
    for (Index u = 0; u < k; ++u) {
      const Index t = position[u];
      const int l = b.n++;
      double r2 = 0;
      for (int a = 0; a < D; ++a) {
        const double d = y[a] - line.x[a][t];
        b.dx[a][l] = d;
        r2 += d * d;
      }
      b.r2[l] = r2;
      b.inverse_h[l] = inverse_h;
      b.norm[l] = norm;
      b.weight[l] = line.weight[t];
      b.fields[l] = line.field[t];
      for (Index f = 1; f < nf; ++f) b.fields[f * 8 + l] = job.weighted[line.slot[t] * nf + f];
      if (b.n == 8) flush_block(kernel, job, cand, acc);
    }
    if (b.n > 0) flush_block(kernel, job, cand, acc);
    cand.moments.finish(acc);
  }

  // The cell of y when y lies inside the grid on every axis (periodic axes included: a point
  // outside [0, L) takes the point path).
  bool in_grid_cell(const Point& y, std::array<Index, D>& cell, Point& lo, Point& hi) const {
    if (search_.levels() == 1) {
      if (!grid().query_cell(y, cell, lo, hi)) return false;
      for (int a = 0; a < D; ++a)
        if (cell[a] < 0 || cell[a] >= grid().cells(a)) return false;
      return true;
    } else {
      (void)y, (void)cell, (void)lo, (void)hi;
      return false;
    }
  }

  // Ranges [begin[r], end[r]) of candidate arrays, for the range compaction.
  static constexpr int kMaxRanges = 2 * kMaxLineReach + 1;
  struct RangePass {
    const double* x[D] = {};
    const double* weight = nullptr;
    const double* field = nullptr;
    const Index* slot = nullptr;  // when set, the packed pairs record it (fields after the first)
    Index begin[kMaxRanges] = {}, end[kMaxRanges] = {};
    int ranges = 0;
  };

  // Packs, for each of `count` queries, the candidates of the ranges inside its support: r^2,
  // the field, (with_weight) V_j and the slot, into the candidate buffers at q * slot_size.
  void compact_range(Simd simd, const RangePass& p, const Point* ys, const double* cut2, int count, Index slot_size,
                     bool with_weight, Candidates& cand, Index* k) const {
    lanes::with_lanes(simd, [&](auto lanes) {
      using L = decltype(lanes);
      switch (count) {
#define SPHCORE_RANGE_CASE(G)                                                                \
  case G:                                                                                    \
    return with_weight ? compact_range_lanes<L, G, true>(p, ys, cut2, slot_size, cand, k)   \
                       : compact_range_lanes<L, G, false>(p, ys, cut2, slot_size, cand, k);
        SPHCORE_RANGE_CASE(1)
        SPHCORE_RANGE_CASE(2)
        SPHCORE_RANGE_CASE(3)
        SPHCORE_RANGE_CASE(4)
        SPHCORE_RANGE_CASE(5)
        SPHCORE_RANGE_CASE(6)
        SPHCORE_RANGE_CASE(7)
        default:
          SPHCORE_RANGE_CASE(8)
#undef SPHCORE_RANGE_CASE
      }
    });
  }

  // |y - x|^2 of eight candidates, with fused multiply-adds after the first axis (an out
  // parameter: no vector crosses a function boundary by value).
  template <class L>
  SPHCORE_ALWAYS_INLINE static void distance2(const typename L::V* y, const typename L::V* x, typename L::V& r2) {
    typename L::V d = L::sub(y[0], x[0]);
    r2 = L::mul(d, d);
    for (int a = 1; a < D; ++a) {
      d = L::sub(y[a], x[a]);
      r2 = L::fmadd(d, d, r2);
    }
  }

  // The range compaction for G queries at once, eight candidates at a time: each candidate
  // group is loaded once for all G (W: with V_j; with the slots when the pass has them).
  template <class L, int G, bool W>
  SPHCORE_ALWAYS_INLINE void compact_range_lanes(const RangePass& p, const Point* ys, const double* cut2,
                                                 Index slot_size, Candidates& cand, Index* count) const {
    using V = typename L::V;
    double* const r2s = cand.scratch.data();
    double* const pw = cand.packed_weight.data();
    double* const pa = cand.packed_field.data();
    Index* const inside = cand.selected.data();
    V yv[G][D], bound[G];
    Index k[G];
    for (int q = 0; q < G; ++q) {
      for (int a = 0; a < D; ++a) yv[q][a] = L::set1(ys[q][a]);
      bound[q] = L::set1(cut2[q]);
      k[q] = q * slot_size;
    }
    for (int r = 0; r < p.ranges; ++r)
      for (Index s = p.begin[r], end = p.end[r]; s < end; s += kLanes) {
        const Index left = end - s;
        const lanes::Mask live = lanes::live(left);
        V xv[D];
        for (int a = 0; a < D; ++a) xv[a] = L::load_n(p.x[a] + s, left);
        const V fv = L::load_n(p.field + s, left);
        const V wv = W ? L::load_n(p.weight + s, left) : fv;
        for (int q = 0; q < G; ++q) {
          V r2;
          distance2<L>(yv[q], xv, r2);
          const lanes::Mask in = L::le(r2, bound[q], live);
          L::compress_store(r2s + k[q], in, r2);
          L::compress_store(pa + k[q], in, fv);
          if (W) L::compress_store(pw + k[q], in, wv);
          if (p.slot) L::compress_indices(inside + k[q], in, p.slot + s);
          k[q] += lanes::count(in);
        }
      }
    for (int q = 0; q < G; ++q) count[q] = k[q] - q * slot_size;
  }

  template <class Kernel>
  void values_at_point(const Kernel& kernel, const Job& job, const Point& y, double search_radius,
                       double inverse_h, double norm, double cut2, detail::Accumulator<D>& acc,
                       Candidates& cand) const {
    // The candidates: the ranges of the sorted particles near the query's cell, found once and
    // shared by the queries of the cell (a function of the cell and the radius only, so the
    // result does not depend on which query found them); for a point outside the grid, the
    // ranges near the point itself.
    Where& where = cand.next();
    locate(y, search_radius, 1.0, 1.0, 0.0, where);
    cache_rows(cand, where);
    PairPass pass = pair_pass(job, cand);
    pass.rows = cand.rows;
    cand.grow_selection(cand.size + 2 * kLanes);
    Index k = 0;
    lanes::with_lanes(job.simd,
                      [&](auto lanes) { compact_group<decltype(lanes), 1>(pass, &y, &cut2, 0, &k); });
    values_from_pairs(kernel, job, k, 0, inverse_h, norm, cut2, acc, cand);
  }

  // The kernel and the sums over the k packed pairs at `offset` in the candidate buffers
  // (without with_weight the packed V_j are not there, and the kernel sum is not formed).
  template <class Kernel>
  void values_from_pairs(const Kernel& kernel, const Job& job, Index k, Index offset, double inverse_h, double norm,
                         double cut2, detail::Accumulator<D>& acc, Candidates& cand, bool with_weight = true) const {
    double* const r2s = cand.scratch.data() + offset;
    double* const pw = cand.packed_weight.data() + offset;
    double* const pa = cand.packed_field.data() + offset;
    double* const w = cand.kernel_values.data() + offset;
    (void)cut2;
    double c = 0, s0 = 0, a0 = 0;
    lanes::with_lanes(job.simd, [&](auto lanes) {
      using L = decltype(lanes);
      if (with_weight)
        kernel_sums<L, true>(kernel, r2s, pw, pa, w, k, inverse_h, c, s0, a0);
      else
        kernel_sums<L, false>(kernel, r2s, pw, pa, w, k, inverse_h, c, s0, a0);
    });
    acc.count = static_cast<std::int64_t>(c);
    acc.s0 = s0 * norm;
    acc.a0[0] = a0 * norm;
    other_fields(job, k, offset, norm, acc, cand);
  }

  // Values with each particle's own smoothing length (scatter) or the pair's mean with the query's
  // (symmetric). Per level of the query's Where, on the level's copied candidates, in lanes:
  // squared distances, the test against each pair's own support and the compaction of the pairs
  // inside it, then packed with V_j, V_j A_j, 1/h and sigma / h^D; then the kernel and the sums on
  // the packed pairs of all levels.
  template <class Kernel>
  void own_values_at_point(const Kernel& kernel, const Job& job, const Point& y, double hq, double cq, double cp,
                           detail::Accumulator<D>& acc, Candidates& cand) const {
    constexpr double R = double(Kernel::radius());
    const double sigma = kernel.sigma(D);
    const bool symmetric = job.mode == SmoothingMode::symmetric;
    Where& where = cand.next();
    locate(y, R, hq, cq, cp, where);
    refresh_copies(job, where, true, cand);
    Index total = 0;
    for (int l = 0; l < search_.levels(); ++l) total += cand.copies[static_cast<std::size_t>(l)].size;
    cand.grow_selection(total + 2 * kLanes);
    double* const r2s = cand.scratch.data();
    double* const pw = cand.packed_weight.data();
    double* const pa = cand.packed_field.data();
    double* const ih = cand.packed_inverse_h.data();
    double* const pn = cand.packed_norm.data();
    double* const w = cand.kernel_values.data();
    Index* const inside = cand.selected.data();
    Index k = 0;
    double cs[kLanes] = {}, sv[kLanes] = {}, sa[kLanes] = {};
    lanes::with_lanes(job.simd, [&](auto lanes) {
      using L = decltype(lanes);
      using V = typename L::V;
      V yv[D];
      for (int a = 0; a < D; ++a) yv[a] = L::set1(y[a]);
      const V half = L::set1(0.5), hqv = L::set1(hq), Rv = L::set1(R), margin = L::set1(1 + 1e-12);
      for (int l = 0; l < search_.levels(); ++l) {
        const LevelCopy& c = cand.copies[static_cast<std::size_t>(l)];
        const Index n = c.size;
        if (n == 0) continue;
        // r^2 of the pairs inside their support, packed, and their positions in the copy.
        Index* const picked = inside + k;
        Index m = 0;
        for (Index t = 0; t < n; t += kLanes) {
          const Index left = n - t;
          const lanes::Mask live = lanes::live(left);
          V xv[D];
          for (int a = 0; a < D; ++a) xv[a] = L::load_n(c.x[a].data() + t, left);
          V r2;
          distance2<L>(yv, xv, r2);
          V bound;
          if (symmetric) {
            const V rh = L::mul(Rv, L::mul(half, L::add(hqv, L::load_n(c.h.data() + t, left))));
            bound = L::mul(L::mul(rh, rh), margin);
          } else {
            bound = L::load_n(c.reach2.data() + t, left);
          }
          const lanes::Mask in = L::le(r2, bound, live);
          L::compress_store(r2s + k + m, in, r2);
          m += L::compress_index(picked + m, in, t);
        }
        for (Index u = 0; u < m; ++u) {
          const Index t = picked[u];
          pw[k + u] = c.weight[t];
          pa[k + u] = c.weighted[t];
          if (symmetric) {
            const double hij = 0.5 * (hq + c.h[t]);
            ih[k + u] = 1.0 / hij;
            pn[k + u] = sigma * detail::inverse_power<D>(hij);
          } else {
            ih[k + u] = c.inverse_h[t];
            pn[k + u] = c.norm[t];
          }
        }
        for (Index u = 0; u < m; ++u) picked[u] = c.slot[picked[u]];
        k += m;
      }
      // The kernel on the packed pairs of all levels, eight at a time (the last group padded with
      // q beyond the support and zero weights: f = 0 there, not counted).
      const V outside = L::set1(2 * R + 1);
      for (Index u = 0; u < k; u += kLanes) {
        const Index left = k - u;
        const lanes::Mask live = lanes::live(left);
        alignas(64) double qs[kLanes], ns[kLanes], ws[kLanes], as[kLanes];
        const V q = L::q_from_r2(L::load_n(r2s + u, left), L::load_n(ih + u, left));
        L::storeu(qs, L::add(L::keep(live, q), L::keep(~live & 0xffu, outside)));
        L::storeu(ns, L::load_n(pn + u, left));
        L::storeu(ws, L::load_n(pw + u, left));
        L::storeu(as, L::load_n(pa + u, left));
        SPHCORE_SIMD
        for (Index l = 0; l < kLanes; ++l) {
          const double f = ns[l] * detail::pair_kernel<D>(kernel, qs[l]);
          cs[l] += qs[l] <= R ? 1.0 : 0.0;
          sv[l] += ws[l] * f;
          sa[l] += as[l] * f;
          w[u + l] = f;
        }
      }
    });
    acc.count = static_cast<std::int64_t>(combine(cs));
    acc.s0 = combine(sv);
    acc.a0[0] = combine(sa);
    other_fields(job, k, 0, 1.0, acc, cand);
  }

  // The fields after the first, from the kernel values and slots of the k packed pairs at
  // `offset` (padded to whole lane groups with f = 0).
  void other_fields(const Job& job, Index k, Index offset, double norm, detail::Accumulator<D>& acc,
                    Candidates& cand) const {
    const Index nf = job.nf;
    if (nf == 1) return;
    Index* const inside = cand.selected.data() + offset;
    const double* const w = cand.kernel_values.data() + offset;
    const Index padded = (k + kLanes - 1) / kLanes * kLanes;
    for (Index u = k; u < padded; ++u) inside[u] = k > 0 ? inside[0] : 0;
    for (Index f = 1; f < nf; ++f) {
      double sum[kLanes] = {};
      for (Index u = 0; u < padded; u += kLanes)
        for (Index l = 0; l < kLanes; ++l) sum[l] += job.weighted[inside[u + l] * nf + f] * w[u + l];
      acc.a0[f] = combine(sum) * norm;
    }
  }

  // The pair pass of G queries of one cell at once (query q's pairs at q * slot): each group of
  // eight candidates is loaded once and compacted for every query. Packed: r^2, V_j, V_j A_j
  // (field 0; with more fields, the candidate's position, and the field gathered after), for the
  // pairs with r^2 <= cut2[q]. Each query's packed pairs are those it gets alone; there is room
  // for kLanes past the last.
  template <class L, int G>
  SPHCORE_ALWAYS_INLINE void compact_group(const PairPass& p, const Point* ys, const double* cut2, Index slot,
                                           Index* count) const {
    using V = typename L::V;
    const Candidates& cand = *p.cand;
    double* const r2s = p.cand->scratch.data();
    double* const pw = p.cand->packed_weight.data();
    double* const pa = p.cand->packed_field.data();
    Index* const inside = p.cand->selected.data();
    const Index stride = p.field_stride;
    V bound[G];
    Index k[G];
    for (int q = 0; q < G; ++q) {
      bound[q] = L::set1(cut2[q]);
      k[q] = q * slot;
    }
    for (Index r = 0; r < p.rows; ++r) {
      const Index begin = cand.row_begin[r], end = cand.row_end[r];
      V yv[G][D];
      for (int q = 0; q < G; ++q)
        for (int a = 0; a < D; ++a) yv[q][a] = L::set1(ys[q][a] - cand.row_shift[r * D + a]);
      for (Index s = begin; s < end; s += kLanes) {
        const Index left = end - s;
        const lanes::Mask live = lanes::live(left);
        V xv[D];
        for (int a = 0; a < D; ++a) xv[a] = L::load_n(p.x[a] + s, left);
        const V wv = L::load_n(p.weight + s, left);
        const V fv = stride == 1 ? L::load_n(p.field + s, left) : wv;
        for (int q = 0; q < G; ++q) {
          V r2;
          distance2<L>(yv[q], xv, r2);
          const lanes::Mask in = L::le(r2, bound[q], live);
          L::compress_store(r2s + k[q], in, r2);
          L::compress_store(pw + k[q], in, wv);
          if (stride == 1) {
            L::compress_store(pa + k[q], in, fv);
          } else {
            L::compress_index(inside + k[q], in, s);
          }
          k[q] += lanes::count(in);
        }
      }
    }
    for (int q = 0; q < G; ++q) {
      count[q] = k[q] - q * slot;
      if (stride != 1)
        for (Index u = q * slot; u < k[q]; ++u) pa[u] = p.field[inside[u] * stride];
    }
  }

  // Kernel values and the sums of count, V_j W (with W) and V_j A_j W over the k packed pairs
  // (r^2 at r2s, V_j at pw, V_j A_j at pa), norm not applied; the kernel values go to w, padded
  // with zeros to whole lane groups. q = |y - x_j| / h is formed in lanes, the kernel's scalar
  // form runs in a loop over the eight lanes (which vectorises at any width).
  template <class L, bool W, class Kernel>
  SPHCORE_ALWAYS_INLINE static void kernel_sums(const Kernel& kernel, const double* r2s, const double* pw,
                                                const double* pa, double* w, Index k, double inverse_h,
                                                double& count, double& s0, double& a0) {
    using V = typename L::V;
    constexpr double R = double(Kernel::radius());
    const V ih = L::set1(inverse_h), outside = L::set1(2 * R + 1);  // f = 0 there
    double c[kLanes] = {}, sv[kLanes] = {}, sa[kLanes] = {};
    for (Index u = 0; u < k; u += kLanes) {
      const Index left = k - u;
      const lanes::Mask live = lanes::live(left);
      alignas(64) double qs[kLanes], ws[kLanes], as[kLanes];
      const V q = L::q_from_r2(L::load_n(r2s + u, left), ih);
      L::storeu(qs, L::add(L::keep(live, q), L::keep(~live & 0xffu, outside)));
      L::storeu(as, L::load_n(pa + u, left));
      if (W) L::storeu(ws, L::load_n(pw + u, left));
      // Lane-wise updates (no reduction inside a group), so this vectorises at any width.
      SPHCORE_SIMD
      for (Index l = 0; l < kLanes; ++l) {
        const double f = detail::pair_kernel<D>(kernel, qs[l]);
        c[l] += qs[l] <= R ? 1.0 : 0.0;
        if (W) sv[l] += ws[l] * f;
        sa[l] += as[l] * f;
        w[u + l] = f;
      }
    }
    count = combine(c);
    s0 = W ? combine(sv) : 0.0;
    a0 = combine(sa);
  }

  static double combine(const double (&p)[kLanes]) { return detail::combine_lanes(p); }

  // Accumulates the moments of query i.
  template <detail::Moments Mo, SmoothingMode Mode, class Kernel>
  void query(const Kernel& kernel, const Job& job, Index i, detail::Accumulator<D>& acc, Candidates& cand) const {
    using detail::Moments;
    constexpr double R = double(Kernel::radius());
    const Index nf = job.nf;
    acc.reset(nf, Mo, job.request.correction != Correction::none);
    const Point y = job.at.row(i).transpose();
    const double hq = job.h_query.size() == 1 ? job.h_query(0) : (job.h_query.size() ? job.h_query(i) : 0.0);
    const double sigma = kernel.sigma(D);
    const bool symmetric = job.mode == SmoothingMode::symmetric;
    // The search radius on level l is R (cq h_q + cp h_max(l)).
    double search_radius = 0, query_inverse_h = 0, query_norm = 0, cut2 = 0, cq = 1, cp = 0;
    if constexpr (Mode == SmoothingMode::query) {
      search_radius = R * hq;
      query_inverse_h = 1.0 / hq;
      query_norm = sigma * detail::inverse_power<D>(hq);
      cut2 = search_radius * search_radius * (1 + 1e-12);
    } else if (!symmetric) {
      cq = 0;
      cp = 1;
    } else {
      cq = 0.5;
      cp = 0.5;
    }
    constexpr bool per_particle = Mode != SmoothingMode::query;

    if constexpr (Mo == Moments::values && Mode == SmoothingMode::query) {
      values_at_point(kernel, job, y, search_radius, query_inverse_h, query_norm, cut2, acc, cand);
      return;
    } else if constexpr (Mo == Moments::values) {
      own_values_at_point(kernel, job, y, hq, cq, cp, acc, cand);
      return;
    }

    // The candidates of the query's Where, level by level (each level's copy shared while the
    // queries stay in its cell).
    Where& where = cand.next();
    locate(y, R, hq, cq, cp, where);
    refresh_copies(job, where, per_particle, cand);
    cand.block.start(job.nf);
    cand.moments.start(job.nf);
    for (int l = 0; l < search_.levels(); ++l) {
      if (!(where.active >> l & 1u)) continue;
      full_moments<Mode>(kernel, job, y, hq, cand.copies[static_cast<std::size_t>(l)], acc, cand);
    }
    if (cand.block.n > 0) flush_block(kernel, job, cand, acc);
    cand.moments.finish(acc);
  }

  // The moments of the pairs of y with one level's copied candidates.
  template <SmoothingMode Mode, class Kernel>
  void full_moments(const Kernel& kernel, const Job& job, const Point& y, double hq, const LevelCopy& c,
                    detail::Accumulator<D>& acc, Candidates& cand) const {
    constexpr double R = double(Kernel::radius());
    const Index nf = job.nf;
    const double sigma = kernel.sigma(D);
    const bool symmetric = job.mode == SmoothingMode::symmetric;
    double query_inverse_h = 0, query_norm = 0, cut2 = 0;
    if constexpr (Mode == SmoothingMode::query) {
      query_inverse_h = 1.0 / hq;
      query_norm = sigma * detail::inverse_power<D>(hq);
      cut2 = (R * hq) * (R * hq) * (1 + 1e-12);
    }
    const Index n = c.size, capacity = c.capacity;
    const double* X[D];
    for (int a = 0; a < D; ++a) X[a] = c.x[a].data();
    const double* weight = c.weight.data();
    const double* weighted = c.weighted.data();

    for (Index t = 0; t < n; ++t) {
      Point dx;
      double r2 = 0;
      for (int a = 0; a < D; ++a) {
        dx[a] = y[a] - X[a][t];
        r2 += dx[a] * dx[a];
      }
      double inverse_h, norm;
      if constexpr (Mode == SmoothingMode::query) {
        if (r2 > cut2) continue;
        inverse_h = query_inverse_h;
        norm = query_norm;
      } else if (!symmetric) {
        if (r2 > c.reach2[t]) continue;
        inverse_h = c.inverse_h[t];
        norm = c.norm[t];
      } else {
        const double hij = 0.5 * (hq + c.h[t]);
        const double reach = R * hij;
        if (r2 > reach * reach * (1 + 1e-12)) continue;
        inverse_h = 1.0 / hij;
        norm = sigma * detail::inverse_power<D>(hij);
      }
      PairBlock& b = cand.block;
      const int l = b.n++;
      for (int a = 0; a < D; ++a) b.dx[a][l] = dx[a];
      b.r2[l] = r2;
      b.inverse_h[l] = inverse_h;
      b.norm[l] = norm;
      b.weight[l] = weight[t];
      for (Index f = 0; f < nf; ++f) b.fields[f * 8 + l] = weighted[f * capacity + t];
      if (b.n == 8) flush_block(kernel, job, cand, acc);
    }
  }

  // Writes the outputs of query i from its moments.
  template <detail::Moments Mo>
  void finish(const Job& job, Index i, const detail::Accumulator<D>& acc) const {
    using detail::Moments;
    const InterpolationRequest& req = job.request;
    const InterpolationOutput& out = job.out;
    const Index nf = job.nf;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (out.neighbours) out.neighbours[i] = acc.count;
    if (out.kernel_sum) out.kernel_sum[i] = acc.s0;
    double* values = out.values ? out.values + i * nf : nullptr;
    double* grads = out.gradients ? out.gradients + i * nf * D : nullptr;
    const bool empty = !(acc.s0 != 0);

    if (Mo == Moments::full && req.correction != Correction::none) {
      const double inf = std::numeric_limits<double>::infinity();
      double condition = inf;
      bool use_shepard = true;
      // Fewer than D + 1 particles in the support: both correction matrices are singular.
      if (!empty && acc.count >= D + 1) {
        const bool linear = req.correction == Correction::linear;
        const CentredMoments<D> c = centred_moments<D>(acc.pairs, acc.s0, acc.s1, linear, acc.a1);
        if (linear) {
          const double spread = c.covariance.trace();
          const Eigen::Matrix<double, D, D> unit = c.covariance / spread;  // trace 1
          if (spread > 0) {
            const Vector<double, D> lambda = symmetric_eigenvalues<D>(unit);
            if (lambda(0) > kRankTolerance)
              condition = (1.0 + c.centroid.squaredNorm() / spread) / lambda(0);
          }
          use_shepard = !(condition <= req.max_condition);
          if (!use_shepard) {
            const Eigen::LDLT<Eigen::Matrix<double, D, D>> solver(unit);
            for (Index f = 0; f < nf; ++f) {
              const Vector<double, D> g = solver.solve(Eigen::Map<const Vector<double, D>>(acc.a1 + f * D)) / spread;
              if (values) values[f] = acc.a0[f] / acc.s0 - g.dot(c.centroid);
              if (grads)
                for (int a = 0; a < D; ++a) grads[f * D + a] = g(a);
            }
          }
        } else {  // Bonet-Lok
          const Vector<double, D> sv = singular_values<D>(c.bonet_lok);
          // G is the Jacobian of the neighbours' weighted centroid with respect to y: the identity
          // where they sample the kernel well. Its condition is taken relative to the identity, so a
          // centroid that hardly moves (one heavy neighbour) counts as ill-conditioned in 1 D too.
          if (c.bonet_lok.allFinite() && sv(D - 1) > kRankTolerance * c.bonet_lok_size)
            condition = std::max(sv(0), 1.0) / sv(D - 1);
          use_shepard = !(condition <= req.max_condition);
          if (!use_shepard) {
            const Eigen::PartialPivLU<Eigen::Matrix<double, D, D>> solver(c.bonet_lok);
            for (Index f = 0; f < nf; ++f) {
              const double mean = acc.a0[f] / acc.s0;
              Vector<double, D> gt;
              for (int a = 0; a < D; ++a) gt(a) = (acc.ag[f * D + a] - mean * acc.s1(a)) / acc.s0;
              const Vector<double, D> g = solver.solve(gt);
              if (values) values[f] = mean;
              if (grads)
                for (int a = 0; a < D; ++a) grads[f * D + a] = g(a);
            }
          }
        }
      }
      if (out.condition) out.condition[i] = condition;
      if (use_shepard) write_shepard(acc, nf, empty, values, grads);
      return;
    } else {
      if (out.condition) out.condition[i] = nan;
      if (req.normalize) {
        write_shepard(acc, nf, empty, values, grads);
        return;
      }
      if (values)
        for (Index f = 0; f < nf; ++f) values[f] = acc.a0[f];
      if (grads)
        for (Index f = 0; f < nf * D; ++f) grads[f] = acc.ag[f];
    }
  }

  static void write_shepard(const detail::Accumulator<D>& acc, Index nf, bool empty, double* values, double* grads) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (Index f = 0; f < nf; ++f) {
      const double mean = empty ? nan : acc.a0[f] / acc.s0;
      if (values) values[f] = mean;
      if (grads)
        for (int a = 0; a < D; ++a) grads[f * D + a] = empty ? nan : (acc.ag[f * D + a] - mean * acc.s1(a)) / acc.s0;
    }
  }

  PeriodicBox<D> box_{};
  Search search_;
  bool constant_h_ = true;
  double h_constant_ = 1.0;
  std::vector<double> sorted_h_;
};

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

}  // namespace sphcore
