// Every moment of a query's pairs (namespace detail): the values, gradients and the first pass
// of the corrections, for any smoothing mode, on the levels' copied candidates. The pairs inside
// the support go eight at a time through block_moments (pair_pass.hpp) into lane partial sums,
// and with a correction each is recorded, in order, for its second pass. Values alone take the
// point path (point_values.hpp).
#pragma once

#include <cstdint>

#include "sphcore/engine/point_values.hpp"

namespace sphcore {
namespace detail {
SPHCORE_LANES_CODE_BEGIN

// block_moments on the block's pairs (the lanes after them zeroed), in the lanes L of the
// caller's instruction set; the block is then empty.
template <class L, int D, class Kernel>
SPHCORE_ALWAYS_INLINE void flush_block(const Kernel& kernel, const Job<D>& job, Candidates<D>& cand,
                                       MomentSums<L, D>& sums, Accumulator<D>& acc) {
  PairBlock<D>& b = cand.block;
  const Index nf = job.nf;
  for (int l = b.n; l < lanes::kWidth; ++l) {
    for (int a = 0; a < D; ++a) b.dx[a][l] = 0;
    b.r2[l] = b.inverse_h[l] = b.norm[l] = b.weight[l] = 0;
    for (Index f = 0; f < nf; ++f) b.field(f)[l] = 0;
  }
  block_moments(kernel, b, nf, sums, cand.moments, acc);
  b.n = 0;
}

// block_moments on the block's first lane group once the block holds one; the pairs spilled
// past it move to the front.
template <class L, int D, class Kernel>
SPHCORE_ALWAYS_INLINE void drain_block(const Kernel& kernel, const Job<D>& job, Candidates<D>& cand,
                                       MomentSums<L, D>& sums, Accumulator<D>& acc) {
  PairBlock<D>& b = cand.block;
  if (b.n < lanes::kWidth) return;
  const int total = b.n;
  b.n = lanes::kWidth;
  block_moments(kernel, b, job.nf, sums, cand.moments, acc);
  b.n = total;
  b.shift(job.nf);
}

// The moments of the pairs of y with one level's copied candidates. With the query's h the
// candidates are tested eight at a time and those inside the support compressed into the block,
// in order; the symmetric mean h tests them one by one.
template <class L, SmoothingMode Mode, int D, class Kernel>
SPHCORE_ALWAYS_INLINE void full_moments(const Kernel& kernel, const Job<D>& job, const Vector<double, D>& y, double hq,
                                        const LevelCopy<D>& c, MomentSums<L, D>& sums, Accumulator<D>& acc,
                                        Candidates<D>& cand) {
  using V = typename L::V;
  constexpr double R = double(Kernel::radius());
  const Index nf = job.nf;
  const double sigma = kernel.sigma(D);
  const Index n = c.size, capacity = c.capacity;
  const double* X[D];
  for (int a = 0; a < D; ++a) X[a] = c.x[a].data();
  const double* weight = c.weight.data();
  const double* weighted = c.weighted.data();
  PairBlock<D>& b = cand.block;

  if constexpr (Mode == SmoothingMode::query) {
    const double cut2 = (R * hq) * (R * hq) * (1 + 1e-12);
    V yv[D];
    for (int a = 0; a < D; ++a) yv[a] = L::set1(y[a]);
    const V bound = L::set1(cut2), query_ih = L::set1(1.0 / hq), query_nv = L::set1(sigma * inverse_power<D>(hq));
    for (Index t = 0; t < n; t += lanes::kWidth) {
      const Index left = n - t;
      // |y - x|^2 summed axis by axis, as in the scalar loop below.
      V d[D], r2;
      d[0] = L::sub(yv[0], L::load_n(X[0] + t, left));
      r2 = L::mul(d[0], d[0]);
      for (int a = 1; a < D; ++a) {
        d[a] = L::sub(yv[a], L::load_n(X[a] + t, left));
        r2 = L::add(r2, L::mul(d[a], d[a]));
      }
      const lanes::Mask live = lanes::live(left);
      const lanes::Mask in = L::le(r2, bound, live);
      if (!in) continue;
      const int k = b.n;
      for (int a = 0; a < D; ++a) L::compress_store(b.dx[a] + k, in, d[a]);
      L::compress_store(b.r2 + k, in, r2);
      L::storeu(b.inverse_h + k, query_ih);
      L::storeu(b.norm + k, query_nv);
      L::compress_store(b.weight + k, in, L::load_n(weight + t, left));
      for (Index f = 0; f < nf; ++f)
        L::compress_store(b.field(f) + k, in, L::load_n(weighted + f * capacity + t, left));
      b.n = k + lanes::count(in);
      drain_block(kernel, job, cand, sums, acc);
    }
    return;
  }
  for (Index t = 0; t < n; ++t) {
    Vector<double, D> dx;
    double r2 = 0;
    for (int a = 0; a < D; ++a) {
      dx[a] = y[a] - X[a][t];
      r2 += dx[a] * dx[a];
    }
    const double hij = 0.5 * (hq + c.h[t]);
    const double reach = R * hij;
    if (r2 > reach * reach * (1 + 1e-12)) continue;
    const int l = b.n++;
    for (int a = 0; a < D; ++a) b.dx[a][l] = dx[a];
    b.r2[l] = r2;
    b.inverse_h[l] = 1.0 / hij;
    b.norm[l] = sigma * inverse_power<D>(hij);
    b.weight[l] = weight[t];
    for (Index f = 0; f < nf; ++f) b.field(f)[l] = weighted[f * capacity + t];
    if (b.n == lanes::kWidth) flush_block(kernel, job, cand, sums, acc);
  }
}

// Accumulates the moments of query i.
template <Moments Mo, SmoothingMode Mode, int D, class Kernel>
void query(const Kernel& kernel, const Job<D>& job, Index i, Accumulator<D>& acc, Candidates<D>& cand) {
  const LevelledGrid<D>& search = job.search;
  constexpr double R = double(Kernel::radius());
  const Index nf = job.nf;
  acc.reset(nf, Mo, job.request.correction != Correction::none);
  const Vector<double, D> y = job.at.row(i).transpose();
  const double hq = job.h_query.size() == 1 ? job.h_query(0) : (job.h_query.size() ? job.h_query(i) : 0.0);
  const double sigma = kernel.sigma(D);
  // The search radius on level l is R (cq h_q + cp h_max(l)).
  double search_radius = 0, query_inverse_h = 0, query_norm = 0, cut2 = 0, cq = 1, cp = 0;
  if constexpr (Mode == SmoothingMode::query) {
    search_radius = R * hq;
    query_inverse_h = 1.0 / hq;
    query_norm = sigma * inverse_power<D>(hq);
    cut2 = search_radius * search_radius * (1 + 1e-12);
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
  Where<D>& where = cand.next();
  locate(search, y, R, hq, cq, cp, where);
  refresh_copies(job, where, per_particle, cand);
  cand.block.start(job.nf);
  cand.moments.start(job.nf);
  lanes::with_lanes(job.simd, [&](auto lanes) {
    using L = decltype(lanes);
    MomentSums<L, D> sums;
    sums.start();
    for (int l = 0; l < search.levels(); ++l) {
      if (!(where.active >> l & 1u)) continue;
      full_moments<L, Mode>(kernel, job, y, hq, cand.copies[static_cast<std::size_t>(l)], sums, acc, cand);
    }
    if (cand.block.n > 0) flush_block(kernel, job, cand, sums, acc);
    sums.store(cand.moments);
  });
  cand.moments.finish(acc);
}

SPHCORE_LANES_CODE_END
}  // namespace detail
}  // namespace sphcore
