// OpenMP without #ifdefs at the call sites (namespace detail, not part of the API).
//
// SPHCORE_OMP(...) is `#pragma omp ...` with OpenMP and nothing without (no unknown-pragma
// warnings); SPHCORE_OMP_FOR(...) and SPHCORE_OMP_PARALLEL_FOR(...) are `omp for ...` and `omp
// parallel for ...`; SPHCORE_OMP_SIMD is `omp simd`, which lets the compiler vectorise a loop of
// lane-wise updates. usable_threads() bounds a requested thread count.
#pragma once

#include <algorithm>

#ifdef _OPENMP
#include <omp.h>
#endif

#define SPHCORE_PRAGMA(x) _Pragma(#x)
#ifdef _OPENMP
#define SPHCORE_OMP(...) SPHCORE_PRAGMA(omp __VA_ARGS__)
#define SPHCORE_OMP_FOR(...) SPHCORE_PRAGMA(omp for __VA_ARGS__)
#define SPHCORE_OMP_PARALLEL_FOR(...) SPHCORE_PRAGMA(omp parallel for __VA_ARGS__)
#define SPHCORE_OMP_SIMD SPHCORE_PRAGMA(omp simd)
#else
#define SPHCORE_OMP(...)
#define SPHCORE_OMP_FOR(...)
#define SPHCORE_OMP_PARALLEL_FOR(...)
#define SPHCORE_OMP_SIMD
#endif

namespace sphcore {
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

}  // namespace detail
}  // namespace sphcore
