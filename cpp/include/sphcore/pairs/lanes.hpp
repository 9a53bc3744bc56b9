// Lanes: eight doubles processed together, the unit of the pair loops.
//
// The pair loops (distances, the test against the support, compaction of the pairs inside it,
// the kernel pass and its sums) are written once, as templates over a lanes type L, and
// instantiated for each instruction set:
//   Portable  plain arrays of eight, with loops the compiler vectorises for the build's target
//             (SSE2 on baseline x86-64, NEON on ARM); no intrinsics
//   Avx2      two 256-bit registers (x86-64 with AVX2 and FMA)
//   Avx512    one 512-bit register (x86-64 with AVX-512F)
// Every type holds eight lanes, so the partial sums of a pair loop are the same eight lanes on
// every instruction set, combined in one fixed order (sum()): the instruction set changes the
// rounding of a fused multiply-add or of |y - x| (Avx512 takes it from a refined reciprocal
// square root), never the order of a sum or the thread count's effect (none).
//
// The instruction set is chosen once per call (simd_selected()) and each hot loop is entered
// through with_lanes(), which runs its body compiled for that set (a flattened function with the
// set's target attribute, so a build for baseline x86-64 still gets AVX2 and AVX-512 loops).
// SPHCORE_SIMD in the environment caps the set: portable, avx2 or avx512 (read once; unset or
// empty: the best the CPU has). The run-time dispatch needs GCC on x86-64 and an optimised build;
// elsewhere, or with SPHCORE_NO_DISPATCH defined, only the portable lanes exist.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "sphcore/detail/parallel.hpp"
#include "sphcore/types.hpp"

// Without optimisation GCC does not flatten, so the dispatched loops would call the lanes'
// operations across an ABI boundary: unoptimised builds use the portable lanes only.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__OPTIMIZE__) && \
    !defined(SPHCORE_NO_DISPATCH)
#define SPHCORE_X86_DISPATCH 1
#include <immintrin.h>
// The compiler does not contract a * b + c in the dispatched code, so generic code (the kernels'
// scalar forms) rounds there as in the portable build; the lanes' fmadd is fused explicitly.
#define SPHCORE_TARGET_AVX2 __attribute__((target("avx2,fma"), optimize("fp-contract=off")))
#define SPHCORE_TARGET_AVX512 __attribute__((target("avx512f"), optimize("fp-contract=off")))
#endif
#if defined(__GNUC__)
#define SPHCORE_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define SPHCORE_ALWAYS_INLINE inline
#endif
// Around code that passes lanes between functions that are always inlined: GCC's note that an
// AVX-512 value is passed with another ABI without AVX-512 (-Wpsabi) does not apply there.
#if defined(__GNUC__) && !defined(__clang__)
#define SPHCORE_LANES_CODE_BEGIN _Pragma("GCC diagnostic push") _Pragma("GCC diagnostic ignored \"-Wpsabi\"")
#define SPHCORE_LANES_CODE_END _Pragma("GCC diagnostic pop")
#else
#define SPHCORE_LANES_CODE_BEGIN
#define SPHCORE_LANES_CODE_END
#endif

namespace sphcore {

using Index = std::int64_t;

/// The instruction sets of the pair loops, in increasing order.
enum class Simd { portable = 0, avx2 = 1, avx512 = 2 };

inline const char* simd_name(Simd s) {
  switch (s) {
    case Simd::avx512: return "avx512";
    case Simd::avx2: return "avx2";
    default: return "portable";
  }
}

namespace detail {

/// The best instruction set this build can dispatch to on this CPU.
inline Simd simd_available() {
#ifdef SPHCORE_X86_DISPATCH
  static const Simd best = [] {
    if (__builtin_cpu_supports("avx512f")) return Simd::avx512;
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return Simd::avx2;
    return Simd::portable;
  }();
  return best;
#else
  return Simd::portable;
#endif
}

/// The cap that SPHCORE_SIMD asks for (unset or empty: none); std::invalid_argument for a value
/// other than portable, avx2 and avx512.
inline Simd simd_cap(const char* value) {
  if (value == nullptr || *value == '\0') return Simd::avx512;
  const std::string v(value);
  if (v == "portable") return Simd::portable;
  if (v == "avx2") return Simd::avx2;
  if (v == "avx512") return Simd::avx512;
  throw std::invalid_argument("SPHCORE_SIMD must be portable, avx2 or avx512 (or unset), got '" + v + "'");
}

/// The instruction set the pair loops use: the best available, capped by SPHCORE_SIMD (read once).
inline Simd simd_selected() {
  static const Simd selected = [] {
    const Simd cap = simd_cap(std::getenv("SPHCORE_SIMD"));
    const Simd best = simd_available();
    return static_cast<int>(cap) < static_cast<int>(best) ? cap : best;
  }();
  return selected;
}

// The polynomial sum_i c[i] f^i of degree D into p, with Ops::fmadd(a, b, c) = a b + c and
// Ops::mul: of degree 7 by Estrin's scheme (four levels of products that do not wait on each
// other, where Horner's rule chains seven), otherwise by Horner's rule. The same order for
// scalars and lanes. (The result is stored, not returned: a returned AVX-512 value would change
// the ABI of a function that has no target of its own.)
SPHCORE_LANES_CODE_BEGIN
template <int D, class Ops, class T>
SPHCORE_ALWAYS_INLINE void polynomial(const T* c, const T& f, T& p) {
  if constexpr (D == 7) {
    const T f2 = Ops::mul(f, f), f4 = Ops::mul(f2, f2);
    const T low = Ops::fmadd(Ops::fmadd(c[3], f, c[2]), f2, Ops::fmadd(c[1], f, c[0]));
    const T high = Ops::fmadd(Ops::fmadd(c[7], f, c[6]), f2, Ops::fmadd(c[5], f, c[4]));
    p = Ops::fmadd(high, f4, low);
  } else {
    p = c[D];
    for (int i = D - 1; i >= 0; --i) p = Ops::fmadd(p, f, c[i]);
  }
}
SPHCORE_LANES_CODE_END
struct ScalarOps {
  static double fmadd(double a, double b, double c) { return a * b + c; }
  static double mul(double a, double b) { return a * b; }
};

// The fixed order in which the eight partial sums of a pair loop are combined.
inline double combine_lanes(const double* p) {
  return ((p[0] + p[4]) + (p[2] + p[6])) + ((p[1] + p[5]) + (p[3] + p[7]));
}

}  // namespace detail

namespace lanes {

inline constexpr int kWidth = 8;

/// Lane l of a Mask is bit l. live(n): the first n lanes (n may be <= 0 or >= 8).
using Mask = unsigned;
constexpr Mask live(Index n) { return n >= kWidth ? 0xffu : (n <= 0 ? 0u : (1u << n) - 1u); }
inline int count(Mask m) { return __builtin_popcount(m); }

/// Eight doubles in an array; the loops vectorise at the build's width.
struct Portable {
  static constexpr Simd simd = Simd::portable;
  struct V {
    double v[kWidth];
  };
  static V set1(double a) {
    V r;
    for (int l = 0; l < kWidth; ++l) r.v[l] = a;
    return r;
  }
  static V loadu(const double* p) {
    V r;
    for (int l = 0; l < kWidth; ++l) r.v[l] = p[l];
    return r;
  }
  /// The first n lanes from p, zeros after (reads nothing past p + n).
  static V load_n(const double* p, Index n) {
    if (n >= kWidth) return loadu(p);
    V r;
    for (int l = 0; l < kWidth; ++l) r.v[l] = l < n ? p[l] : 0.0;
    return r;
  }
  static void storeu(double* p, const V& a) {
    for (int l = 0; l < kWidth; ++l) p[l] = a.v[l];
  }
  /// Stores the first n lanes (n may be <= 0).
  static void store_n(double* p, const V& a, Index n) {
    if (n >= kWidth) return storeu(p, a);
    for (int l = 0; l < kWidth; ++l)
      if (l < n) p[l] = a.v[l];
  }
#define SPHCORE_PORTABLE_BINARY(name, expr) \
  static V name(const V& a, const V& b) {   \
    V r;                                    \
    for (int l = 0; l < kWidth; ++l) {      \
      const double x = a.v[l], y = b.v[l];  \
      r.v[l] = expr;                        \
    }                                       \
    return r;                               \
  }
  // (unformatted: clang-format would read x * y as a declaration)
  // clang-format off
  SPHCORE_PORTABLE_BINARY(add, x + y)
  SPHCORE_PORTABLE_BINARY(sub, x - y)
  SPHCORE_PORTABLE_BINARY(mul, x * y)
  SPHCORE_PORTABLE_BINARY(div, x / y)
  SPHCORE_PORTABLE_BINARY(max, x > y ? x : y)
#undef SPHCORE_PORTABLE_BINARY
  // clang-format on
  /// a b + c (fused where the compiler contracts).
  static V fmadd(const V& a, const V& b, const V& c) {
    V r;
    for (int l = 0; l < kWidth; ++l) r.v[l] = a.v[l] * b.v[l] + c.v[l];
    return r;
  }
  /// a b - c (fused where the compiler contracts).
  static V fmsub(const V& a, const V& b, const V& c) {
    V r;
    for (int l = 0; l < kWidth; ++l) r.v[l] = a.v[l] * b.v[l] - c.v[l];
    return r;
  }
  static V sqrt(const V& a) {
    V r;
    for (int l = 0; l < kWidth; ++l) r.v[l] = __builtin_sqrt(a.v[l]);
    return r;
  }
  /// |y - x| / h from r^2 = |y - x|^2 and 1/h.
  static V q_from_r2(const V& r2, const V& inverse_h) { return mul(sqrt(r2), inverse_h); }
  /// The lanes of m where a <= b.
  static Mask le(const V& a, const V& b, Mask m) {
    Mask r = 0;
    for (int l = 0; l < kWidth; ++l) r |= (a.v[l] <= b.v[l] ? 1u : 0u) << l;
    return r & m;
  }
  /// a where m is set, 0 elsewhere.
  static V keep(Mask m, const V& a) {
    V r;
    for (int l = 0; l < kWidth; ++l) r.v[l] = (m >> l) & 1u ? a.v[l] : 0.0;
    return r;
  }
  /// The lanes of a selected by m, stored contiguously from p (eight stores: p needs room for
  /// eight); returns their number.
  static int compress_store(double* p, Mask m, const V& a) {
    int k = 0;
    for (int l = 0; l < kWidth; ++l) {
      p[k] = a.v[l];
      k += (m >> l) & 1u;
    }
    return k;
  }
  /// The same for the indices base + l of the selected lanes.
  static int compress_index(Index* p, Mask m, Index base) {
    int k = 0;
    for (int l = 0; l < kWidth; ++l) {
      p[k] = base + l;
      k += (m >> l) & 1u;
    }
    return k;
  }
  /// The same for from[l] of the selected lanes (from holds at least the selected lanes).
  static int compress_indices(Index* p, Mask m, const Index* from) {
    int k = 0;
    for (int l = 0; l < kWidth; ++l) {
      p[k] = (m >> l) & 1u ? from[l] : 0;
      k += (m >> l) & 1u;
    }
    return k;
  }
  /// floor(a), at most cap (a >= 0).
  static V floor_below(const V& a, double cap) {
    V r;
    for (int l = 0; l < kWidth; ++l) r.v[l] = std::min(std::floor(a.v[l]), cap);
    return r;
  }
  /// The lanes of a (whole numbers in int32's range) as int32.
  static void store_index(std::int32_t* p, const V& a) {
    for (int l = 0; l < kWidth; ++l) p[l] = static_cast<std::int32_t>(a.v[l]);
  }
  /// Lane l: sum_{i <= Degree} c_i f^i with c_i = rows[8 at[l] + i], from rows of eight
  /// (64-byte aligned), by detail::polynomial (Estrin's scheme at degree 7).
  template <int Degree>
  static V polynomial_rows(const double* rows, const std::int32_t* at, const V& f) {
    static_assert(Degree >= 0 && Degree < 8, "rows hold eight coefficients");
    V r;
    for (int l = 0; l < kWidth; ++l) {
      const double* row = rows + 8 * std::ptrdiff_t(at[l]);
      detail::polynomial<Degree, detail::ScalarOps>(row, f.v[l], r.v[l]);
    }
    return r;
  }
  static double sum(const V& a) { return detail::combine_lanes(a.v); }
};

#ifdef SPHCORE_X86_DISPATCH
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"  // vector arguments of functions that are always inlined

namespace avx2_detail {
// For a 4-bit mask, the 32-bit lane permutation that moves the selected 64-bit lanes to the front,
// in order, and the others after them: the lanes stored past the selected ones are whole lanes of
// the input (as in the portable lanes), never halves of two.
struct CompressTable {
  alignas(32) std::int32_t index[16][8];
  constexpr CompressTable() : index{} {
    for (int m = 0; m < 16; ++m) {
      int k = 0;
      for (int pass = 0; pass < 2; ++pass)
        for (int l = 0; l < 4; ++l)
          if (((m >> l) & 1) == (pass == 0 ? 1 : 0)) {
            index[m][2 * k] = 2 * l;
            index[m][2 * k + 1] = 2 * l + 1;
            ++k;
          }
    }
  }
};
inline constexpr CompressTable kCompress{};
}  // namespace avx2_detail

/// Eight doubles in two AVX registers.
struct Avx2 {
  static constexpr Simd simd = Simd::avx2;
  struct V {
    __m256d lo, hi;
  };
  SPHCORE_TARGET_AVX2 static V set1(double a) { return {_mm256_set1_pd(a), _mm256_set1_pd(a)}; }
  SPHCORE_TARGET_AVX2 static V loadu(const double* p) { return {_mm256_loadu_pd(p), _mm256_loadu_pd(p + 4)}; }
  SPHCORE_TARGET_AVX2 static __m256i first(Index n, int from) {
    return _mm256_cmpgt_epi64(_mm256_set1_epi64x(n - from), _mm256_set_epi64x(3, 2, 1, 0));
  }
  SPHCORE_TARGET_AVX2 static V load_n(const double* p, Index n) {
    if (n >= kWidth) return loadu(p);
    return {_mm256_maskload_pd(p, first(n, 0)), _mm256_maskload_pd(p + 4, first(n, 4))};
  }
  SPHCORE_TARGET_AVX2 static void storeu(double* p, const V& a) {
    _mm256_storeu_pd(p, a.lo);
    _mm256_storeu_pd(p + 4, a.hi);
  }
  SPHCORE_TARGET_AVX2 static void store_n(double* p, const V& a, Index n) {
    if (n >= kWidth) return storeu(p, a);
    _mm256_maskstore_pd(p, first(n, 0), a.lo);
    _mm256_maskstore_pd(p + 4, first(n, 4), a.hi);
  }
  SPHCORE_TARGET_AVX2 static V add(const V& a, const V& b) {
    return {_mm256_add_pd(a.lo, b.lo), _mm256_add_pd(a.hi, b.hi)};
  }
  SPHCORE_TARGET_AVX2 static V sub(const V& a, const V& b) {
    return {_mm256_sub_pd(a.lo, b.lo), _mm256_sub_pd(a.hi, b.hi)};
  }
  SPHCORE_TARGET_AVX2 static V mul(const V& a, const V& b) {
    return {_mm256_mul_pd(a.lo, b.lo), _mm256_mul_pd(a.hi, b.hi)};
  }
  SPHCORE_TARGET_AVX2 static V div(const V& a, const V& b) {
    return {_mm256_div_pd(a.lo, b.lo), _mm256_div_pd(a.hi, b.hi)};
  }
  SPHCORE_TARGET_AVX2 static V max(const V& a, const V& b) {
    return {_mm256_max_pd(a.lo, b.lo), _mm256_max_pd(a.hi, b.hi)};
  }
  SPHCORE_TARGET_AVX2 static V fmadd(const V& a, const V& b, const V& c) {
    return {_mm256_fmadd_pd(a.lo, b.lo, c.lo), _mm256_fmadd_pd(a.hi, b.hi, c.hi)};
  }
  SPHCORE_TARGET_AVX2 static V fmsub(const V& a, const V& b, const V& c) {
    return {_mm256_fmsub_pd(a.lo, b.lo, c.lo), _mm256_fmsub_pd(a.hi, b.hi, c.hi)};
  }
  SPHCORE_TARGET_AVX2 static V sqrt(const V& a) { return {_mm256_sqrt_pd(a.lo), _mm256_sqrt_pd(a.hi)}; }
  SPHCORE_TARGET_AVX2 static V q_from_r2(const V& r2, const V& inverse_h) { return mul(sqrt(r2), inverse_h); }
  SPHCORE_TARGET_AVX2 static Mask le(const V& a, const V& b, Mask m) {
    const Mask lo = Mask(_mm256_movemask_pd(_mm256_cmp_pd(a.lo, b.lo, _CMP_LE_OQ)));
    const Mask hi = Mask(_mm256_movemask_pd(_mm256_cmp_pd(a.hi, b.hi, _CMP_LE_OQ)));
    return (lo | (hi << 4)) & m;
  }
  SPHCORE_TARGET_AVX2 static __m256d lanes_of(Mask m) {
    const __m256i bits = _mm256_set_epi64x(8, 4, 2, 1);
    return _mm256_castsi256_pd(_mm256_cmpeq_epi64(_mm256_and_si256(_mm256_set1_epi64x(m), bits), bits));
  }
  SPHCORE_TARGET_AVX2 static V keep(Mask m, const V& a) {
    return {_mm256_and_pd(lanes_of(m & 15u), a.lo), _mm256_and_pd(lanes_of(m >> 4), a.hi)};
  }
  SPHCORE_TARGET_AVX2 static __m256i permutation(Mask m4) {
    return _mm256_load_si256(reinterpret_cast<const __m256i*>(avx2_detail::kCompress.index[m4]));
  }
  SPHCORE_TARGET_AVX2 static int compress_store(double* p, Mask m, const V& a) {
    const Mask lo = m & 15u, hi = m >> 4;
    _mm256_storeu_pd(p, _mm256_castps_pd(_mm256_permutevar8x32_ps(_mm256_castpd_ps(a.lo), permutation(lo))));
    const int k = count(lo);
    _mm256_storeu_pd(p + k, _mm256_castps_pd(_mm256_permutevar8x32_ps(_mm256_castpd_ps(a.hi), permutation(hi))));
    return k + count(hi);
  }
  SPHCORE_TARGET_AVX2 static int compress_vectors(Index* p, Mask m, __m256i lo_v, __m256i hi_v) {
    const Mask lo = m & 15u, hi = m >> 4;
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), _mm256_permutevar8x32_epi32(lo_v, permutation(lo)));
    const int k = count(lo);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(p + k), _mm256_permutevar8x32_epi32(hi_v, permutation(hi)));
    return k + count(hi);
  }
  SPHCORE_TARGET_AVX2 static int compress_index(Index* p, Mask m, Index base) {
    const __m256i b = _mm256_set1_epi64x(base);
    return compress_vectors(p, m, _mm256_add_epi64(b, _mm256_set_epi64x(3, 2, 1, 0)),
                            _mm256_add_epi64(b, _mm256_set_epi64x(7, 6, 5, 4)));
  }
  SPHCORE_TARGET_AVX2 static int compress_indices(Index* p, Mask m, const Index* from) {
    const __m256i lo =
        _mm256_maskload_epi64(reinterpret_cast<const long long*>(from), _mm256_castpd_si256(lanes_of(m & 15u)));
    const __m256i hi =
        _mm256_maskload_epi64(reinterpret_cast<const long long*>(from + 4), _mm256_castpd_si256(lanes_of(m >> 4)));
    return compress_vectors(p, m, lo, hi);
  }
  SPHCORE_TARGET_AVX2 static V floor_below(const V& a, double cap) {
    const __m256d c = _mm256_set1_pd(cap);
    return {_mm256_min_pd(_mm256_floor_pd(a.lo), c), _mm256_min_pd(_mm256_floor_pd(a.hi), c)};
  }
  SPHCORE_TARGET_AVX2 static void store_index(std::int32_t* p, const V& a) {
    _mm_storeu_si128(reinterpret_cast<__m128i*>(p), _mm256_cvttpd_epi32(a.lo));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(p + 4), _mm256_cvttpd_epi32(a.hi));
  }
  // Four rows of four transposed: lane l of c_i is row l's element i.
  SPHCORE_TARGET_AVX2 static void transpose4(__m256d r0, __m256d r1, __m256d r2, __m256d r3, __m256d& c0, __m256d& c1,
                                             __m256d& c2, __m256d& c3) {
    const __m256d t0 = _mm256_unpacklo_pd(r0, r1), t1 = _mm256_unpackhi_pd(r0, r1);
    const __m256d t2 = _mm256_unpacklo_pd(r2, r3), t3 = _mm256_unpackhi_pd(r2, r3);
    c0 = _mm256_permute2f128_pd(t0, t2, 0x20);
    c1 = _mm256_permute2f128_pd(t1, t3, 0x20);
    c2 = _mm256_permute2f128_pd(t0, t2, 0x31);
    c3 = _mm256_permute2f128_pd(t1, t3, 0x31);
  }
  // polynomial_rows: the rows transposed in two halves of four lanes (c[i] holds coefficient i
  // of each lane).
  template <int Degree>
  SPHCORE_TARGET_AVX2 static V polynomial_rows(const double* rows, const std::int32_t* at, const V& f) {
    static_assert(Degree >= 0 && Degree < 8, "rows hold eight coefficients");
    V c[8];
    for (int half = 0; half < 2; ++half) {
      const std::int32_t* a = at + 4 * half;
      const double *r0 = rows + 8 * std::ptrdiff_t(a[0]), *r1 = rows + 8 * std::ptrdiff_t(a[1]);
      const double *r2 = rows + 8 * std::ptrdiff_t(a[2]), *r3 = rows + 8 * std::ptrdiff_t(a[3]);
      __m256d t[8];
      transpose4(_mm256_load_pd(r0), _mm256_load_pd(r1), _mm256_load_pd(r2), _mm256_load_pd(r3), t[0], t[1], t[2],
                 t[3]);
      if (Degree >= 4)
        transpose4(_mm256_load_pd(r0 + 4), _mm256_load_pd(r1 + 4), _mm256_load_pd(r2 + 4), _mm256_load_pd(r3 + 4), t[4],
                   t[5], t[6], t[7]);
      for (int i = 0; i <= Degree; ++i) (half ? c[i].hi : c[i].lo) = t[i];
    }
    V p;
    detail::polynomial<Degree, Avx2>(c, f, p);
    return p;
  }
  SPHCORE_TARGET_AVX2 static double sum(const V& a) {
    double p[kWidth];
    storeu(p, a);
    return detail::combine_lanes(p);
  }
};

/// Eight doubles in one AVX-512 register.
struct Avx512 {
  static constexpr Simd simd = Simd::avx512;
  using V = __m512d;
  SPHCORE_TARGET_AVX512 static V set1(double a) { return _mm512_set1_pd(a); }
  SPHCORE_TARGET_AVX512 static V loadu(const double* p) { return _mm512_loadu_pd(p); }
  SPHCORE_TARGET_AVX512 static V load_n(const double* p, Index n) {
    return n >= kWidth ? _mm512_loadu_pd(p) : _mm512_maskz_loadu_pd(__mmask8(live(n)), p);
  }
  SPHCORE_TARGET_AVX512 static void storeu(double* p, V a) { _mm512_storeu_pd(p, a); }
  SPHCORE_TARGET_AVX512 static void store_n(double* p, V a, Index n) { _mm512_mask_storeu_pd(p, __mmask8(live(n)), a); }
  SPHCORE_TARGET_AVX512 static V add(V a, V b) { return _mm512_add_pd(a, b); }
  SPHCORE_TARGET_AVX512 static V sub(V a, V b) { return _mm512_sub_pd(a, b); }
  SPHCORE_TARGET_AVX512 static V mul(V a, V b) { return _mm512_mul_pd(a, b); }
  SPHCORE_TARGET_AVX512 static V div(V a, V b) { return _mm512_div_pd(a, b); }
  SPHCORE_TARGET_AVX512 static V max(V a, V b) { return _mm512_max_pd(a, b); }
  SPHCORE_TARGET_AVX512 static V fmadd(V a, V b, V c) { return _mm512_fmadd_pd(a, b, c); }
  SPHCORE_TARGET_AVX512 static V fmsub(V a, V b, V c) { return _mm512_fmsub_pd(a, b, c); }
  SPHCORE_TARGET_AVX512 static V sqrt(V a) { return _mm512_sqrt_pd(a); }
  // The hardware reciprocal square root refined by two Newton steps: within a few units in the
  // last place of sqrt, at a fraction of its cost; r^2 = 0 gives q = 0 (r^2 is kept normal, as
  // subnormals cost microcode assists).
  SPHCORE_TARGET_AVX512 static V q_from_r2(V r2, V inverse_h) {
    const __m512d half = _mm512_set1_pd(0.5), three_halves = _mm512_set1_pd(1.5);
    const __m512d x = _mm512_max_pd(r2, _mm512_set1_pd(1e-300));
    const __m512d hx = _mm512_mul_pd(half, x);
    __m512d y = _mm512_rsqrt14_pd(x);
    y = _mm512_mul_pd(y, _mm512_fnmadd_pd(hx, _mm512_mul_pd(y, y), three_halves));
    y = _mm512_mul_pd(y, _mm512_fnmadd_pd(hx, _mm512_mul_pd(y, y), three_halves));
    return _mm512_mul_pd(_mm512_mul_pd(r2, y), inverse_h);
  }
  SPHCORE_TARGET_AVX512 static Mask le(V a, V b, Mask m) {
    return Mask(_mm512_mask_cmp_pd_mask(__mmask8(m), a, b, _CMP_LE_OQ));
  }
  SPHCORE_TARGET_AVX512 static V keep(Mask m, V a) { return _mm512_maskz_mov_pd(__mmask8(m), a); }
  SPHCORE_TARGET_AVX512 static int compress_store(double* p, Mask m, V a) {
    _mm512_storeu_pd(p, _mm512_maskz_compress_pd(__mmask8(m), a));
    return count(m);
  }
  SPHCORE_TARGET_AVX512 static int compress_index(Index* p, Mask m, Index base) {
    const __m512i v = _mm512_add_epi64(_mm512_set1_epi64(base), _mm512_set_epi64(7, 6, 5, 4, 3, 2, 1, 0));
    _mm512_storeu_si512(p, _mm512_maskz_compress_epi64(__mmask8(m), v));
    return count(m);
  }
  SPHCORE_TARGET_AVX512 static int compress_indices(Index* p, Mask m, const Index* from) {
    _mm512_storeu_si512(p, _mm512_maskz_compress_epi64(__mmask8(m), _mm512_maskz_loadu_epi64(__mmask8(m), from)));
    return count(m);
  }
  SPHCORE_TARGET_AVX512 static V floor_below(V a, double cap) {
    return _mm512_min_pd(_mm512_roundscale_pd(a, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC), _mm512_set1_pd(cap));
  }
  SPHCORE_TARGET_AVX512 static void store_index(std::int32_t* p, V a) {
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), _mm512_cvttpd_epi32(a));
  }
  template <int Degree>
  SPHCORE_TARGET_AVX512 static V polynomial_rows(const double* rows, const std::int32_t* at, V f) {
    static_assert(Degree >= 0 && Degree < 8, "rows hold eight coefficients");
    // The eight rows transposed in registers (c[i] holds coefficient i of each lane): pairs of
    // rows interleaved, then their 128-bit blocks twice.
    __m512d r[8], t[8], u[8], c[8];
    for (int l = 0; l < 8; ++l) r[l] = _mm512_load_pd(rows + 8 * std::ptrdiff_t(at[l]));
    for (int l = 0; l < 8; l += 2) {
      t[l] = _mm512_unpacklo_pd(r[l], r[l + 1]);      // coefficients 0, 2, 4, 6 of rows l, l + 1
      t[l + 1] = _mm512_unpackhi_pd(r[l], r[l + 1]);  // 1, 3, 5, 7
    }
    for (int l = 0; l < 8; l += 4)
      for (int odd = 0; odd < 2; ++odd) {
        u[l + odd] = _mm512_shuffle_f64x2(t[l + odd], t[l + 2 + odd], _MM_SHUFFLE(2, 0, 2, 0));      // 0, 4 (1, 5)
        u[l + 2 + odd] = _mm512_shuffle_f64x2(t[l + odd], t[l + 2 + odd], _MM_SHUFFLE(3, 1, 3, 1));  // 2, 6 (3, 7)
      }
    for (int i = 0; i < 4; ++i) {  // u[i]: coefficients i and i + 4 of rows 0-3; u[4 + i]: of rows 4-7
      c[i] = _mm512_shuffle_f64x2(u[i], u[4 + i], _MM_SHUFFLE(2, 0, 2, 0));
      c[i + 4] = _mm512_shuffle_f64x2(u[i], u[4 + i], _MM_SHUFFLE(3, 1, 3, 1));
    }
    V p;
    detail::polynomial<Degree, Avx512>(c, f, p);
    return p;
  }
  SPHCORE_TARGET_AVX512 static double sum(V a) {
    double p[kWidth];
    _mm512_storeu_pd(p, a);
    return detail::combine_lanes(p);
  }
};

// The bodies of with_lanes for the dispatched sets: flattened, so that everything the body calls
// (the lanes' operations, the kernel's scalar form) is compiled for the set.
template <class F>
SPHCORE_TARGET_AVX2 __attribute__((flatten)) void on_avx2(F& f) {
  f(Avx2{});
}
template <class F>
SPHCORE_TARGET_AVX512 __attribute__((flatten)) void on_avx512(F& f) {
  f(Avx512{});
}
#pragma GCC diagnostic pop
#endif

/// Runs f(L{}) with the lanes type L of instruction set s (at most what the CPU has).
template <class F>
void with_lanes(Simd s, F&& f) {
#ifdef SPHCORE_X86_DISPATCH
  if (s == Simd::avx512) return on_avx512(f);
  if (s == Simd::avx2) return on_avx2(f);
#endif
  (void)s;
  f(Portable{});
}

}  // namespace lanes
}  // namespace sphcore
