// The pair pass in lanes (namespace detail), written once over the lanes types of
// pairs/lanes.hpp and run in the call's instruction set. First the candidate test and the
// compaction of the pairs inside the support into packed arrays (compact_group for queries
// sharing a cell's rows, compact_range_lanes for the line path's ranges), then the kernel pass
// with its lane partial sums (kernel_sums; m4_lanes, M4 in registers; block_moments, every moment
// of eight pairs; m4_step, the same for M4 with one field, in registers). The packed arrays are
// the same on every set, and the partial sums are combined in one fixed order, so results do not
// depend on the thread count.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <type_traits>

#include "sphcore/engine/candidates.hpp"
#include "sphcore/kernels.hpp"

namespace sphcore {
namespace detail {
SPHCORE_LANES_CODE_BEGIN

// |y - x|^2 of eight candidates, with fused multiply-adds after the first axis (an out
// parameter: no vector crosses a function boundary by value).
template <class L, int D>
SPHCORE_ALWAYS_INLINE void distance2(const typename L::V (&y)[D], const typename L::V (&x)[D], typename L::V& r2) {
  typename L::V d = L::sub(y[0], x[0]);
  r2 = L::mul(d, d);
  for (int a = 1; a < D; ++a) {
    d = L::sub(y[a], x[a]);
    r2 = L::fmadd(d, d, r2);
  }
}

// The source of a pair pass: rows [row_begin, row_end) of the arrays x, weight and field
// (field 0 at field[t * field_stride]), each row with its periodic shift.
template <int D>
struct PairPass {
  Index rows = 0;
  Candidates<D>* cand = nullptr;
  const double* x[D] = {};
  const double* weight = nullptr;
  const double* field = nullptr;
  Index field_stride = 1;
};

template <int D>
PairPass<D> pair_pass(const Job<D>& job, Candidates<D>& cand) {
  PairPass<D> pass{};
  pass.cand = &cand;
  for (int a = 0; a < D; ++a) pass.x[a] = job.search.coordinate(a);
  pass.weight = job.weight;
  pass.field = job.weighted;
  pass.field_stride = job.nf;
  return pass;
}

// The pair pass of G queries of one cell at once (query q's pairs at q * slot): each group of
// eight candidates is loaded once and compacted for every query. Packed: r^2, V_j, V_j A_j
// (field 0; with more fields, the candidate's position, and the field gathered after), for the
// pairs with r^2 <= cut2[q]. Each query's packed pairs are those it gets alone; there is room
// for lanes::kWidth past the last.
template <class L, int G, int D>
SPHCORE_ALWAYS_INLINE void compact_group(const PairPass<D>& p, const Vector<double, D>* ys, const double* cut2,
                                         Index slot, Index* count) {
  using V = typename L::V;
  const Candidates<D>& cand = *p.cand;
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
    for (Index s = begin; s < end; s += lanes::kWidth) {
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

// Ranges [begin[r], end[r]) of candidate arrays, for the range compaction.
inline constexpr int kMaxRanges = 2 * kMaxLineReach + 1;
template <int D>
struct RangePass {
  const double* x[D] = {};
  const double* weight = nullptr;
  const double* field = nullptr;
  const Index* slot = nullptr;  // when set, the packed pairs record it (fields after the first)
  bool positions = false;       // whether the packed pairs record their positions (full moments)
  Index begin[kMaxRanges] = {}, end[kMaxRanges] = {};
  int ranges = 0;
};

// The range compaction for G queries at once, eight candidates at a time: each candidate
// group is loaded once for all G (W: with V_j; with the slots and positions when the pass asks).
template <class L, int G, bool W, bool P, int D>
SPHCORE_ALWAYS_INLINE void compact_range_lanes(const RangePass<D>& p, const Vector<double, D>* ys, const double* cut2,
                                               Index slot_size, Candidates<D>& cand, Index* count) {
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
    for (Index s = p.begin[r], end = p.end[r]; s < end; s += lanes::kWidth) {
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
        if (P)
          for (int a = 0; a < D; ++a) L::compress_store(cand.packed_x[a].data() + k[q], in, xv[a]);
        k[q] += lanes::count(in);
      }
    }
  for (int q = 0; q < G; ++q) count[q] = k[q] - q * slot_size;
}

// Packs, for each of `count` queries, the candidates of the ranges inside its support: r^2,
// the field, (with_weight) V_j, the slot and the position, into the candidate buffers at
// q * slot_size.
template <int D>
void compact_range(Simd simd, const RangePass<D>& p, const Vector<double, D>* ys, const double* cut2, int count,
                   Index slot_size, bool with_weight, Candidates<D>& cand, Index* k) {
  lanes::with_lanes(simd, [&](auto lanes) {
    using L = decltype(lanes);
    switch (count) {
#define SPHCORE_RANGE_CASE(G)                                                                      \
  case G:                                                                                          \
    return p.positions   ? compact_range_lanes<L, G, true, true>(p, ys, cut2, slot_size, cand, k)  \
           : with_weight ? compact_range_lanes<L, G, true, false>(p, ys, cut2, slot_size, cand, k) \
                         : compact_range_lanes<L, G, false, false>(p, ys, cut2, slot_size, cand, k);
      SPHCORE_RANGE_CASE(1)
      SPHCORE_RANGE_CASE(2)
      SPHCORE_RANGE_CASE(3)
      SPHCORE_RANGE_CASE(4)
      SPHCORE_RANGE_CASE(5)
      SPHCORE_RANGE_CASE(6)
      SPHCORE_RANGE_CASE(7)
      default: SPHCORE_RANGE_CASE(8)
#undef SPHCORE_RANGE_CASE
    }
  });
}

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

// Kernel values and the sums of count, V_j W (with W) and V_j A_j W over the k packed pairs
// (r^2 at r2s, V_j at pw, V_j A_j at pa), norm not applied; the kernel values go to w, padded
// with zeros to whole lane groups. q = |y - x_j| / h is formed in lanes, the kernel's scalar
// form runs in a loop over the eight lanes (which vectorises at any width).
template <class L, bool W, int D, class Kernel>
SPHCORE_ALWAYS_INLINE void kernel_sums(const Kernel& kernel, const double* r2s, const double* pw, const double* pa,
                                       double* w, Index k, double inverse_h, double& count, double& s0, double& a0) {
  using V = typename L::V;
  constexpr double R = double(Kernel::radius());
  const V ih = L::set1(inverse_h), outside = L::set1(2 * R + 1);  // f = 0 there
  double c[lanes::kWidth] = {}, sv[lanes::kWidth] = {}, sa[lanes::kWidth] = {};
  for (Index u = 0; u < k; u += lanes::kWidth) {
    const Index left = k - u;
    const lanes::Mask live = lanes::live(left);
    alignas(64) double qs[lanes::kWidth], ws[lanes::kWidth], as[lanes::kWidth];
    const V q = L::q_from_r2(L::load_n(r2s + u, left), ih);
    L::storeu(qs, L::add(L::keep(live, q), L::keep(~live & 0xffu, outside)));
    L::storeu(as, L::load_n(pa + u, left));
    if (W) L::storeu(ws, L::load_n(pw + u, left));
    // Lane-wise updates (no reduction inside a group), so this vectorises at any width.
    SPHCORE_OMP_SIMD
    for (Index l = 0; l < lanes::kWidth; ++l) {
      const double f = pair_kernel<D>(kernel, qs[l]);
      c[l] += qs[l] <= R ? 1.0 : 0.0;
      if (W) sv[l] += ws[l] * f;
      sa[l] += as[l] * f;
      w[u + l] = f;
    }
  }
  count = combine_lanes(c);
  s0 = W ? combine_lanes(sv) : 0.0;
  a0 = combine_lanes(sa);
}

// M4 in lanes, beside its scalar form pair_kernel: f(q) = (2 - q)_+^3 / 4 - (1 - q)_+^3 into f,
// and with DF its derivative 3 (1 - q)_+^2 - 3 (2 - q)_+^2 / 4 into df, for q >= 0 (out
// parameters: no vector crosses a function boundary by value).
template <class L, bool DF = false>
SPHCORE_ALWAYS_INLINE void m4_in_lanes(const typename L::V& q, typename L::V& f, typename L::V* df = nullptr) {
  using V = typename L::V;
  const V zero = L::set1(0);
  const V a = L::max(L::sub(L::set1(2), q), zero), b = L::max(L::sub(L::set1(1), q), zero);
  const V a2 = L::mul(a, a), b2 = L::mul(b, b);
  if constexpr (DF) *df = L::fmsub(L::set1(3), b2, L::mul(L::set1(0.75), a2));
  f = L::fmsub(L::mul(a2, a), L::set1(0.25), L::mul(b2, b));
}

template <class L, int G, bool W, int D>
SPHCORE_ALWAYS_INLINE void m4_lanes(Candidates<D>& cand, Index slot, const Index* k, double inverse_h, bool store,
                                    double* count, double* s0, double* a0) {
  using V = typename L::V;
  const double* const r2s = cand.scratch.data();
  const double* const pw = cand.packed_weight.data();
  const double* const pa = cand.packed_field.data();
  double* const w = cand.kernel_values.data();
  const V ih = L::set1(inverse_h), one = L::set1(1), two = L::set1(2), zero = L::set1(0);
  V c[G], sv[G], sa[G];
  Index vectors = 0;
  for (int q = 0; q < G; ++q) {
    c[q] = sv[q] = sa[q] = zero;
    vectors = std::max(vectors, (k[q] + lanes::kWidth - 1) / lanes::kWidth);
  }
  for (Index v = 0; v < vectors; ++v) {
    for (int q = 0; q < G; ++q) {
      const Index left = k[q] - v * lanes::kWidth;
      if (left <= 0) continue;
      const Index u = q * slot + v * lanes::kWidth;
      const lanes::Mask live = lanes::live(left);
      const V qv = L::q_from_r2(L::load_n(r2s + u, left), ih);
      V f;
      m4_in_lanes<L>(qv, f);
      f = L::keep(live, f);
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

// The kernel pass of the line path for M4, the default kernel, for the `count` queries of a
// group at once (their packed pairs at q * slot): the kernel in registers, with fused
// multiply-adds, fused with q, the queries interleaved so that their dependency chains overlap.
// With `store` the kernel values go to the candidate buffers, for the fields after the first.
template <int D>
void m4_group(Simd simd, int count, Candidates<D>& cand, Index slot, const Index* k, double inverse_h, bool with_weight,
              bool store, double* c, double* s0, double* a0) {
  lanes::with_lanes(simd, [&](auto lanes) {
    using L = decltype(lanes);
    switch (count) {
#define SPHCORE_M4_CASE(G)                                                                \
  case G:                                                                                 \
    return with_weight ? m4_lanes<L, G, true>(cand, slot, k, inverse_h, store, c, s0, a0) \
                       : m4_lanes<L, G, false>(cand, slot, k, inverse_h, store, c, s0, a0);
      SPHCORE_M4_CASE(1)
      SPHCORE_M4_CASE(2)
      SPHCORE_M4_CASE(3)
      SPHCORE_M4_CASE(4)
      SPHCORE_M4_CASE(5)
      SPHCORE_M4_CASE(6)
      SPHCORE_M4_CASE(7)
      default: SPHCORE_M4_CASE(8)
#undef SPHCORE_M4_CASE
    }
  });
}

// The lane partial sums of a query's full moments for field 0 (count, s0, s1, a0, ag), kept in
// registers while its pairs pass; the fields after the first sum in MomentLanes. store() puts
// them in the MomentLanes' arrays (started at zero), which combine them in their fixed order.
template <class L, int D>
struct MomentSums {
  using V = typename L::V;
  V count, s0, a0, s1[D], ag[D];
  SPHCORE_ALWAYS_INLINE void start() {
    count = s0 = a0 = L::set1(0);
    for (int a = 0; a < D; ++a) s1[a] = ag[a] = L::set1(0);
  }
  SPHCORE_ALWAYS_INLINE void store(MomentLanes<D>& m) const {
    L::storeu(m.count(), count);
    L::storeu(m.s0(), s0);
    L::storeu(m.a0(0), a0);
    for (int a = 0; a < D; ++a) {
      L::storeu(m.s1(a), s1[a]);
      L::storeu(m.ag(0, a), ag[a]);
    }
  }
};

// M4's full moments of eight pairs (the lanes of `live`; r^2, 1/h, the kernel's norm, y - x_j,
// V_j and V_j A_j of one field): block_moments' sums and records (when `records` is set), with
// the kernel, its slope and the sums in registers. The slope is df / r as there; lanes outside
// `live` and a pair at r = 0 add nothing.
template <class L, int D>
SPHCORE_ALWAYS_INLINE void m4_step(const typename L::V& r2, const typename L::V& inverse_h, const typename L::V& norm,
                                   const typename L::V (&dx)[D], const typename L::V& weight, const typename L::V& A,
                                   lanes::Mask live, MomentSums<L, D>& sums, PairRecords<D>* records) {
  using V = typename L::V;
  const V one = L::set1(1), two = L::set1(2), zero = L::set1(0);
  const V r = L::sqrt(r2), q = L::mul(r, inverse_h);
  const lanes::Mask inside = L::le(q, two, live), positive = live & ~L::le(r, zero, live);
  V f, df;
  m4_in_lanes<L, true>(q, f, &df);
  const V w = L::keep(live, L::mul(norm, f));
  const V slope = L::keep(positive, L::div(L::mul(L::mul(norm, inverse_h), df), r));
  sums.count = L::add(sums.count, L::keep(inside, one));
  sums.s0 = L::fmadd(weight, w, sums.s0);
  sums.a0 = L::fmadd(A, w, sums.a0);
  V g[D];
  for (int d = 0; d < D; ++d) {
    g[d] = L::mul(slope, dx[d]);
    sums.s1[d] = L::fmadd(weight, g[d], sums.s1[d]);
    sums.ag[d] = L::fmadd(A, g[d], sums.ag[d]);
  }
  if (records) {  // the pairs inside the support, as block_moments records them
    PairRecords<D>& rec = *records;
    const Index at = rec.size();  // the columns have room for a lane group past it
    for (int d = 0; d < D; ++d) L::compress_store(rec.column(d) + at, inside, L::sub(zero, dx[d]));
    L::compress_store(rec.column(D) + at, inside, w);
    for (int d = 0; d < D; ++d) L::compress_store(rec.column(D + 1 + d) + at, inside, g[d]);
    L::compress_store(rec.column(2 * D + 1) + at, inside, weight);
    L::compress_store(rec.column(2 * D + 2) + at, inside, A);
    // The heaviest pair is looked for among these only when the heaviest of the lanes is heavier.
    alignas(64) double vw[lanes::kWidth];
    L::storeu(vw, L::keep(inside, L::mul(weight, w)));
    double bound = vw[0];
    for (int l = 1; l < lanes::kWidth; ++l) bound = std::max(bound, vw[l]);
    rec.added(lanes::count(inside), bound);
  }
}

// m4_step over one query's k packed pairs (r^2 at r2s, V_j at pw, V_j A_j at pa, the positions
// at px), read where they were packed.
template <class L, int D>
SPHCORE_ALWAYS_INLINE void m4_moments(const double* r2s, const double* pw, const double* pa,
                                      const double* const (&px)[D], const Vector<double, D>& y, Index k,
                                      double inverse_h, double norm, MomentSums<L, D>& sums, PairRecords<D>* records) {
  using V = typename L::V;
  const V ih = L::set1(inverse_h), nv = L::set1(norm);
  V yv[D];
  for (int a = 0; a < D; ++a) yv[a] = L::set1(y[a]);
  for (Index u = 0; u < k; u += lanes::kWidth) {
    const Index left = k - u;
    V dx[D];
    for (int d = 0; d < D; ++d) dx[d] = L::sub(yv[d], L::load_n(px[d] + u, left));
    m4_step<L, D>(L::load_n(r2s + u, left), ih, nv, dx, L::load_n(pw + u, left), L::load_n(pa + u, left),
                  lanes::live(left), sums, records);
  }
}

// The full moments of the pairs of a block (lanes b.n.. zeroed), in the call's instruction set:
// the kernel's scalar forms f and df run in a loop over the eight lanes (which vectorises), the
// sums go to the lane partial sums, and with a correction each pair inside the support is
// recorded, in order.
template <class L, int D, class Kernel>
SPHCORE_ALWAYS_INLINE void block_moments(const Kernel& kernel, const PairBlock<D>& b, Index nf, MomentSums<L, D>& sums,
                                         MomentLanes<D>& m, Accumulator<D>& acc) {
  using V = typename L::V;
  if constexpr (std::is_same_v<Kernel, M4<double>>) {
    if (nf == 1) {  // the default kernel: in registers
      V dx[D];
      for (int a = 0; a < D; ++a) dx[a] = L::loadu(b.dx[a]);
      m4_step<L, D>(L::loadu(b.r2), L::loadu(b.inverse_h), L::loadu(b.norm), dx, L::loadu(b.weight),
                    L::loadu(b.field(0)), lanes::live(b.n), sums, acc.record ? &acc.pairs : nullptr);
      return;
    }
  }
  constexpr double R = double(Kernel::radius());
  alignas(64) double w[lanes::kWidth], slope[lanes::kWidth], in[lanes::kWidth];
  SPHCORE_OMP_SIMD
  for (int l = 0; l < lanes::kWidth; ++l) {
    const double r = std::sqrt(b.r2[l]);
    const double q = r * b.inverse_h[l];
    const bool inside = l < b.n && q <= R;
    const double f = kernel.template f<D>(q), df = kernel.template df<D>(q);
    w[l] = inside ? b.norm[l] * f : 0.0;
    // grad_y W = dW/dr (y - x_j) / r, zero at r = 0.
    slope[l] = inside && r > 0 ? b.norm[l] * b.inverse_h[l] * df / r : 0.0;
    in[l] = inside ? 1.0 : 0.0;
  }
  const V wv = L::loadu(w), sv = L::loadu(slope), weight = L::loadu(b.weight), A = L::loadu(b.field(0));
  sums.count = L::add(sums.count, L::loadu(in));
  sums.s0 = L::fmadd(weight, wv, sums.s0);
  sums.a0 = L::fmadd(A, wv, sums.a0);
  V g[D];
  for (int a = 0; a < D; ++a) {
    g[a] = L::mul(sv, L::loadu(b.dx[a]));
    sums.s1[a] = L::fmadd(weight, g[a], sums.s1[a]);
    sums.ag[a] = L::fmadd(A, g[a], sums.ag[a]);
  }
  for (Index f = 1; f < nf; ++f) {
    const V Af = L::loadu(b.field(f));
    double* const a0 = m.a0(f);
    L::storeu(a0, L::fmadd(Af, wv, L::loadu(a0)));
    for (int a = 0; a < D; ++a) {
      double* const ag = m.ag(f, a);
      L::storeu(ag, L::fmadd(Af, g[a], L::loadu(ag)));
    }
  }
  if (acc.record) {  // the pairs inside the support, compressed into the records' columns
    lanes::Mask inside = 0;
    for (int l = 0; l < b.n; ++l) inside |= (in[l] > 0 ? 1u : 0u) << l;
    PairRecords<D>& r = acc.pairs;
    const Index k = r.size();  // the columns have room for a lane group past it
    for (int a = 0; a < D; ++a) L::compress_store(r.column(a) + k, inside, L::sub(L::set1(0.0), L::loadu(b.dx[a])));
    L::compress_store(r.column(D) + k, inside, wv);
    for (int a = 0; a < D; ++a) L::compress_store(r.column(D + 1 + a) + k, inside, g[a]);
    L::compress_store(r.column(2 * D + 1) + k, inside, weight);
    for (Index f = 0; f < nf; ++f) L::compress_store(r.column(2 * D + 2 + f) + k, inside, L::loadu(b.field(f)));
    r.added(lanes::count(inside));
  }
}

SPHCORE_LANES_CODE_END
}  // namespace detail
}  // namespace sphcore
