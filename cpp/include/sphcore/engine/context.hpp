// The engine's shared pieces (namespace detail, not part of the API): stopping on request, index
// helpers, the per-query accumulators and the Job, one evaluation's read-only inputs as every
// pass sees them (the OpenMP macros and the thread count are in detail/parallel.hpp).
#pragma once

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>

#include "sphcore/correction.hpp"
#include "sphcore/detail/parallel.hpp"
#include "sphcore/interpolation_request.hpp"
#include "sphcore/pairs/lanes.hpp"
#include "sphcore/search/levelled_grid.hpp"
#include "sphcore/types.hpp"

namespace sphcore {
namespace detail {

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
      : function_(&should_stop),
        call_([](void* f) { return static_cast<bool>((*static_cast<StopFn*>(f))()); }),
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

// Queries grouped for one pass over shared candidates (at most one lane group of them).
inline constexpr int kGroup = 8;
// The line path's reach in cells on each side, at most (beyond it, queries take the point path).
inline constexpr int kMaxLineReach = 8;

// One entry per axis, as a parameter that takes no part in deducing D (which comes from the
// search or the Job beside it).
template <class T, int D>
using PerAxis = std::array<T, std::size_t(D)>;

// The particles' smoothing lengths in the search's order: one for all, or one each.
struct ParticleH {
  const double* sorted = nullptr;  // one per particle, or null for `constant`
  double constant = 1.0;
  double operator()(Index s) const { return sorted ? sorted[s] : constant; }
  bool is_constant() const { return sorted == nullptr; }
};

template <int D>
struct LineStencil;  // line_pass.hpp

// One evaluation's inputs, in the search's order where per particle, as every pass reads them.
template <int D>
struct Job {
  const LevelledGrid<D>& search;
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
  const LineStencil<D>* lines = nullptr;  // the line path's stencil, when it applies
  // The line path: slab l holds the sorted queries [line_start[l], line_start[l + 1]), and the
  // t-th sorted query has coordinates sorted_at[t D ..] and cell key sorted_x[t] (-1 outside).
  const Index* line_start = nullptr;
  Index line_count = 0;
  const double* sorted_at = nullptr;
  const Index* sorted_x = nullptr;
  Interrupt* interrupt = nullptr;
  Simd simd = Simd::portable;  // the pair loops' instruction set, chosen once per call
};

}  // namespace detail
}  // namespace sphcore
