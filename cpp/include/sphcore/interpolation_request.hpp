// The options and outputs of an interpolation by NeighbourSum (interpolate.hpp): what to
// compute (InterpolationRequest), where to write it (InterpolationOutput), and the threads and
// instruction set the engine runs with.
#pragma once

#include <cstdint>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "sphcore/pairs/lanes.hpp"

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
  int threads = 1;              // capped at the processors available
  // The highest instruction set the pair loops may use (pairs/lanes.hpp): the call uses the
  // lower of it and vector_loops(). Lets one process compare the sets.
  Simd simd = Simd::avx512;
};

/// Caller-owned output buffers, row-major; a null pointer means "not wanted".
struct InterpolationOutput {
  double* values = nullptr;            // #M by F
  double* gradients = nullptr;         // #M by F by D
  std::int64_t* neighbours = nullptr;  // #M
  double* kernel_sum = nullptr;        // #M
  double* condition = nullptr;         // #M
};

/// Which instruction set the pair loops use (pairs/lanes.hpp): "avx512", "avx2" or "portable",
/// the best the CPU has capped by SPHCORE_SIMD. They agree to a few units in the last place.
inline const char* vector_loops() { return simd_name(detail::simd_selected()); }

/// Number of threads OpenMP would use by default (1 without OpenMP).
inline int max_threads() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

}  // namespace sphcore
