// OpenMP without #ifdefs at the call sites (namespace detail, not part of the API).
//
// SPHCORE_OMP(...) is `#pragma omp ...` with OpenMP and nothing without (no unknown-pragma
// warnings); SPHCORE_OMP_FOR(...) and SPHCORE_OMP_PARALLEL_FOR(...) are `omp for ...` and `omp
// parallel for ...`; SPHCORE_OMP_SIMD is `omp simd`, which lets the compiler vectorise a loop of
// lane-wise updates. usable_threads() bounds a requested thread count. Buffer<T> is a vector
// whose resize leaves its (trivial) elements unset, for arrays that the threads write in full:
// no serial zeroing, and each page is first touched by the thread that writes it.
#pragma once

#include <algorithm>
#include <memory>
#include <new>
#include <utility>
#include <vector>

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

/// An allocator that default-initialises (leaves a trivial element unset) where std::allocator
/// value-initialises (zeroes).
template <class T>
struct DefaultInitAllocator : std::allocator<T> {
  template <class U>
  struct rebind {
    using other = DefaultInitAllocator<U>;
  };
  DefaultInitAllocator() = default;
  template <class U>
  DefaultInitAllocator(const DefaultInitAllocator<U>&) noexcept {}
  template <class U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};

template <class T>
using Buffer = std::vector<T, DefaultInitAllocator<T>>;

}  // namespace detail
}  // namespace sphcore
