// Values at query points (namespace detail): the point path. With a smoothing length per query
// (gather), the cell rows near the query's cell (pruned by their exact distance to it) are listed
// once per cell, and up to kGroup consecutive queries of one cell share one compaction pass over
// them (pair_pass.hpp); the kernel and the sums then run on each query's packed pairs only. With
// the pair's mean h (symmetric), the pairs are compacted level by level on the levels' copied
// candidates, each against its own support (own_values_at_point; each particle's own h is
// scattered, scatter_points.hpp, whose work follows the pairs). One h for all queries on a
// single-level search takes the line path (line_pass.hpp).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "sphcore/engine/outputs.hpp"
#include "sphcore/engine/pair_pass.hpp"

namespace sphcore {
namespace detail {
SPHCORE_LANES_CODE_BEGIN

inline constexpr Index kValuesBlock = 64;  // queries per unit of work of the point path

// The smoothing-length constants of query i (query mode).
template <int D, class Kernel>
void query_constants(const Kernel& kernel, const Job<D>& job, Index i, double& radius, double& inverse_h, double& norm,
                     double& cut2) {
  constexpr double R = double(Kernel::radius());
  const double hq = job.h_query.size() == 1 ? job.h_query(0) : job.h_query(i);
  radius = R * hq;
  inverse_h = 1.0 / hq;
  norm = kernel.sigma(D) * inverse_power<D>(hq);
  cut2 = radius * radius * (1 + 1e-12);
}

// The fields after the first, from the kernel values and slots of the k packed pairs at
// `offset` (padded to whole lane groups with f = 0).
template <int D>
void other_fields(const Job<D>& job, Index k, Index offset, double norm, Accumulator<D>& acc, Candidates<D>& cand) {
  const Index nf = job.nf;
  if (nf == 1) return;
  Index* const inside = cand.selected.data() + offset;
  const double* const w = cand.kernel_values.data() + offset;
  const Index padded = (k + lanes::kWidth - 1) / lanes::kWidth * lanes::kWidth;
  for (Index u = k; u < padded; ++u) inside[u] = k > 0 ? inside[0] : 0;
  for (Index f = 1; f < nf; ++f) {
    double sum[lanes::kWidth] = {};
    for (Index u = 0; u < padded; u += lanes::kWidth)
      for (Index l = 0; l < lanes::kWidth; ++l) sum[l] += job.weighted[inside[u + l] * nf + f] * w[u + l];
    acc.a0[f] = combine_lanes(sum) * norm;
  }
}

// The kernel and the sums over the k packed pairs at `offset` in the candidate buffers
// (without with_weight the packed V_j are not there, and the kernel sum is not formed).
template <int D, class Kernel>
void values_from_pairs(const Kernel& kernel, const Job<D>& job, Index k, Index offset, double inverse_h, double norm,
                       Accumulator<D>& acc, Candidates<D>& cand, bool with_weight = true) {
  double* const r2s = cand.scratch.data() + offset;
  double* const pw = cand.packed_weight.data() + offset;
  double* const pa = cand.packed_field.data() + offset;
  double* const w = cand.kernel_values.data() + offset;
  double c = 0, s0 = 0, a0 = 0;
  lanes::with_lanes(job.simd, [&](auto lanes) {
    using L = decltype(lanes);
    if (with_weight)
      kernel_sums<L, true, D>(kernel, r2s, pw, pa, w, k, inverse_h, c, s0, a0);
    else
      kernel_sums<L, false, D>(kernel, r2s, pw, pa, w, k, inverse_h, c, s0, a0);
  });
  acc.count = static_cast<std::int64_t>(c);
  acc.s0 = s0 * norm;
  acc.a0[0] = a0 * norm;
  other_fields(job, k, offset, norm, acc, cand);
}

template <int D, class Kernel>
void values_at_point(const Kernel& kernel, const Job<D>& job, const Vector<double, D>& y, double search_radius,
                     double inverse_h, double norm, double cut2, Accumulator<D>& acc, Candidates<D>& cand) {
  // The candidates: the ranges of the sorted particles near the query's cell, found once and
  // shared by the queries of the cell (a function of the cell and the radius only, so the
  // result does not depend on which query found them); for a point outside the grid, the
  // ranges near the point itself.
  Where<D>& where = cand.next();
  locate(job.search, y, search_radius, 1.0, 1.0, 0.0, where);
  cache_rows(job.search, cand, where);
  PairPass<D> pass = pair_pass(job, cand);
  pass.rows = cand.rows;
  cand.grow_selection(cand.size + 2 * lanes::kWidth);
  Index k = 0;
  lanes::with_lanes(job.simd, [&](auto lanes) { compact_group<decltype(lanes), 1>(pass, &y, &cut2, 0, &k); });
  values_from_pairs(kernel, job, k, 0, inverse_h, norm, acc, cand);
}

// The queries query_order[b .. e) of the values path, outputs written.
template <int D, class Kernel>
void values_block(const Kernel& kernel, const Job<D>& job, const Index* query_order, Index b, Index e,
                  Accumulator<D>& acc, Candidates<D>& cand) {
  using Point = Vector<double, D>;
  const LevelledGrid<D>& search = job.search;
  Index t = b;
  while (t < e) {
    Index ids[kGroup];
    Point ys[kGroup];
    double inverse_h[kGroup], norm[kGroup], cut2[kGroup];
    double radius;
    ids[0] = query_order[t];
    ys[0] = job.at.row(ids[0]).transpose();
    query_constants(kernel, job, ids[0], radius, inverse_h[0], norm[0], cut2[0]);
    Where<D>& where = cand.next();
    locate(job.search, ys[0], radius, 1.0, 1.0, 0.0, where);
    int count = 1;
    if (where.cacheable) {
      while (count < kGroup && t + count < e) {
        const Index i = query_order[t + count];
        const Point y = job.at.row(i).transpose();
        double r, ih, nm, c2;
        query_constants(kernel, job, i, r, ih, nm, c2);
        if (!(r == radius)) break;
        locate(job.search, y, r, 1.0, 1.0, 0.0, cand.scratch_where);
        if (!cand.scratch_where.same(where, search.levels())) break;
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
      acc.reset(job.nf, Moments::values);
      values_at_point(kernel, job, ys[0], radius, inverse_h[0], norm[0], cut2[0], acc, cand);
      finish<Moments::values>(job, ids[0], acc);
    } else {
      cache_rows(job.search, cand, where);
      const Index slot = (cand.size + 2 * lanes::kWidth) / lanes::kWidth * lanes::kWidth;
      cand.grow_selection(count * slot);
      PairPass<D> pass = pair_pass(job, cand);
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
        acc.reset(job.nf, Moments::values);
        values_from_pairs(kernel, job, k[q], q * slot, inverse_h[q], norm[q], acc, cand);
        finish<Moments::values>(job, ids[q], acc);
      }
    }
    t += count;
  }
}

// Values with the pair's mean smoothing length, the query's and the particle's (symmetric). Per
// level of the query's Where, on the level's copied candidates, in lanes:
// squared distances, the test against each pair's own support and the compaction of the pairs
// inside it, then packed with V_j, V_j A_j, 1/h and sigma / h^D; then the kernel and the sums on
// the packed pairs of all levels.
template <int D, class Kernel>
void own_values_at_point(const Kernel& kernel, const Job<D>& job, const Vector<double, D>& y, double hq, double cq,
                         double cp, Accumulator<D>& acc, Candidates<D>& cand) {
  const LevelledGrid<D>& search = job.search;
  constexpr double R = double(Kernel::radius());
  const double sigma = kernel.sigma(D);
  Where<D>& where = cand.next();
  locate(job.search, y, R, hq, cq, cp, where);
  refresh_copies(job, where, true, cand);
  Index total = 0;
  for (int l = 0; l < search.levels(); ++l) total += cand.copies[static_cast<std::size_t>(l)].size;
  cand.grow_selection(total + 2 * lanes::kWidth);
  double* const r2s = cand.scratch.data();
  double* const pw = cand.packed_weight.data();
  double* const pa = cand.packed_field.data();
  double* const ih = cand.packed_inverse_h.data();
  double* const pn = cand.packed_norm.data();
  double* const w = cand.kernel_values.data();
  Index* const inside = cand.selected.data();
  Index k = 0;
  double cs[lanes::kWidth] = {}, sv[lanes::kWidth] = {}, sa[lanes::kWidth] = {};
  lanes::with_lanes(job.simd, [&](auto lanes) {
    using L = decltype(lanes);
    using V = typename L::V;
    V yv[D];
    for (int a = 0; a < D; ++a) yv[a] = L::set1(y[a]);
    const V half = L::set1(0.5), hqv = L::set1(hq), Rv = L::set1(R), margin = L::set1(1 + 1e-12);
    for (int l = 0; l < search.levels(); ++l) {
      const LevelCopy<D>& c = cand.copies[static_cast<std::size_t>(l)];
      const Index n = c.size;
      if (n == 0) continue;
      // r^2 of the pairs inside their support, packed, and their positions in the copy.
      Index* const picked = inside + k;
      Index m = 0;
      for (Index t = 0; t < n; t += lanes::kWidth) {
        const Index left = n - t;
        const lanes::Mask live = lanes::live(left);
        V xv[D];
        for (int a = 0; a < D; ++a) xv[a] = L::load_n(c.x[a].data() + t, left);
        V r2;
        distance2<L>(yv, xv, r2);
        const V rh = L::mul(Rv, L::mul(half, L::add(hqv, L::load_n(c.h.data() + t, left))));
        const V bound = L::mul(L::mul(rh, rh), margin);
        const lanes::Mask in = L::le(r2, bound, live);
        L::compress_store(r2s + k + m, in, r2);
        m += L::compress_index(picked + m, in, t);
      }
      for (Index u = 0; u < m; ++u) {
        const Index t = picked[u];
        pw[k + u] = c.weight[t];
        pa[k + u] = c.weighted[t];
        const double hij = 0.5 * (hq + c.h[t]);
        ih[k + u] = 1.0 / hij;
        pn[k + u] = sigma * inverse_power<D>(hij);
      }
      for (Index u = 0; u < m; ++u) picked[u] = c.slot[picked[u]];
      k += m;
    }
    // The kernel on the packed pairs of all levels, eight at a time (the last group padded with
    // q beyond the support and zero weights: f = 0 there, not counted).
    const V outside = L::set1(2 * R + 1);
    for (Index u = 0; u < k; u += lanes::kWidth) {
      const Index left = k - u;
      const lanes::Mask live = lanes::live(left);
      alignas(64) double qs[lanes::kWidth], ns[lanes::kWidth], ws[lanes::kWidth], as[lanes::kWidth];
      const V q = L::q_from_r2(L::load_n(r2s + u, left), L::load_n(ih + u, left));
      L::storeu(qs, L::add(L::keep(live, q), L::keep(~live & 0xffu, outside)));
      L::storeu(ns, L::load_n(pn + u, left));
      L::storeu(ws, L::load_n(pw + u, left));
      L::storeu(as, L::load_n(pa + u, left));
      SPHCORE_OMP_SIMD
      for (Index l = 0; l < lanes::kWidth; ++l) {
        const double f = ns[l] * pair_kernel<D>(kernel, qs[l]);
        cs[l] += qs[l] <= R ? 1.0 : 0.0;
        sv[l] += ws[l] * f;
        sa[l] += as[l] * f;
        w[u + l] = f;
      }
    }
  });
  acc.count = static_cast<std::int64_t>(combine_lanes(cs));
  acc.s0 = combine_lanes(sv);
  acc.a0[0] = combine_lanes(sa);
  other_fields(job, k, 0, 1.0, acc, cand);
}

SPHCORE_LANES_CODE_END
}  // namespace detail
}  // namespace sphcore
