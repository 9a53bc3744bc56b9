// The line path (namespace detail): values, gradients and corrections with one smoothing length
// for all queries on a single-level search. Queries are sorted by cell, x fastest, so the queries
// of one slab (cells with the same z, or all of them in 1 and 2 D) are consecutive, and in a slab
// those of one cell. A slab's candidates (or a piece's: the cells within reach of its queries)
// are copied once into a buffer of blocks, one per (x cell, y cell) with y the faster, each block
// holding the cells z - K .. z + K of that column, periodic images applied. The candidates of a
// query cell (cx, cy) are then 2 K + 1 contiguous ranges, one per x cell cx - K .. cx + K, each
// the blocks cy - K .. cy + K (one range in 1 D). K[a] = 1 + floor(reach / edge[a]) cells on each
// side hold every particle in reach of the cell. A query's result depends only on its cell's
// ranges, not on the slab, the piece, the grouping or the threads.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "sphcore/engine/moments.hpp"

namespace sphcore {
namespace detail {
SPHCORE_LANES_CODE_BEGIN

template <int D>
struct LineStencil {
  bool usable = false;
  std::array<int, D> reach{};            // K per axis
  std::vector<std::array<int, D>> rows;  // offsets on axes 2 .. D-1 (entries 0, 1 unused)
};
inline constexpr Index kSlabTask = 2048;

// Keys per slab: cells with the same coordinates on axes 2 .. D-1.
template <int D>
Index slab_keys(const LevelledGrid<D>& search) {
  if (search.levels() == 1) {
    return D >= 3 ? search.level(0).cell_stride(2) : search.key_count();
  } else {
    return 1;
  }
}

template <int D>
LineStencil<D> line_stencil(const LevelledGrid<D>& search, double radius) {
  LineStencil<D> st;
  if (search.levels() == 1) {
    const double reach = radius * (1.0 + 1e-12) + 1e-300;
    for (int a = 0; a < D; ++a) {
      const double k = std::floor(reach / search.level(0).cell_edge(a));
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

// A slab's candidates (structure of arrays), block by block.
template <int D>
struct LineBuffer {
  using Point = Vector<double, D>;
  std::array<std::vector<double>, D> x;
  std::vector<double> weight, field;  // V_j and V_j A_j (field 0)
  std::vector<Index> slot;            // the sorted particle (for the fields after the first)
  std::vector<Index> start;           // block (kx, ky) begins at start[kx ny + ky]
  std::vector<Index> row_base;        // per stencil row: linear index of its cell at x = y = 0
  std::vector<Point> row_shift;
  std::vector<Index> span;             // (begin, end, destination) per block and row
  std::vector<Index> wrap0, wrap1;     // the grid's x cell of each kx, y cell of each ky
  std::vector<double> shift0, shift1;  // and their periodic shifts
  Index x0 = 0, x1 = -1, y0 = 0, y1 = 0, ny = 1, size = 0;
  bool weights = true;  // whether `weight` is filled
  // Room for n candidates and lanes::kWidth of slack.
  void grow(Index n, bool slots) {
    n += lanes::kWidth;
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
template <int D>
std::pair<Index, Index> axis_cells(const LevelledGrid<D>& search, int a, Index first, Index last,
                                   std::vector<Index>& wrapped, std::vector<double>& shift) {
  const PeriodicBox<D>& box = search.box();
  const Index n = search.level(0).cells(a);
  if (!box.periodic(a)) {
    first = std::max<Index>(first, 0);
    last = std::min<Index>(last, n - 1);
  }
  const Index count = std::max<Index>(last - first + 1, 0);
  wrapped.resize(static_cast<std::size_t>(count));
  shift.resize(static_cast<std::size_t>(count));
  for (Index k = 0; k < count; ++k) {
    const Index c = first + k;
    const Index period = box.periodic(a) ? floor_div(c, n) : 0;
    wrapped[k] = c - period * n;
    shift[k] = double(period) * box.length[a];
  }
  return {first, last};
}

// The copy of build_line, in the grid's order, so that the particles are read in sequence (the
// buffer's order comes from the destinations).
template <class L, int D>
SPHCORE_ALWAYS_INLINE void fill_line(const Job<D>& job, bool slots, LineBuffer<D>& buf) {
  const LevelledGrid<D>& search = job.search;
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
                         L::add(L::load_n(search.coordinate(a) + b + u, left), L::set1(shift[a])), left);
            if (buf.weights) L::store_n(buf.weight.data() + t + u, L::load_n(job.weight + b + u, left), left);
            L::store_n(buf.field.data() + t + u, L::load_n(job.weighted + b + u, left), left);
          }
          continue;
        }
        for (int a = 0; a < D; ++a) {
          const double* from = search.coordinate(a) + b;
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

// Fills `buf` with the candidates of the slab holding `cell` (its axes 2 .. D-1) within reach
// of the query cells [cx_lo, cx_hi] x [cy_lo, cy_hi].
template <int D>
void build_line(const Job<D>& job, const PerAxis<Index, D>& cell, Index cx_lo, Index cx_hi, Index cy_lo, Index cy_hi,
                bool slots, bool weights, LineBuffer<D>& buf) {
  using Point = Vector<double, D>;
  const LevelledGrid<D>& search = job.search;
  buf.weights = weights;
  if (search.levels() == 1) {
    const LineStencil<D>& st = *job.lines;
    const PeriodicBox<D>& box = search.box();
    buf.row_base.clear();
    buf.row_shift.clear();
    for (const auto& o : st.rows) {
      Index base = 0;
      Point shift = Point::Zero();
      bool inside = true;
      for (int a = 2; a < D; ++a) {
        Index c = cell[a] + o[a];
        const Index n = search.level(0).cells(a);
        if (box.periodic(a)) {
          const Index period = floor_div(c, n);
          c -= period * n;
          shift[a] = double(period) * box.length[a];
        } else if (c < 0 || c >= n) {
          inside = false;
          break;
        }
        base += c * search.level(0).cell_stride(a);
      }
      if (!inside) continue;
      buf.row_base.push_back(base);
      buf.row_shift.push_back(shift);
    }
    std::tie(buf.x0, buf.x1) = axis_cells(search, 0, cx_lo - st.reach[0], cx_hi + st.reach[0], buf.wrap0, buf.shift0);
    if (D >= 2) {
      std::tie(buf.y0, buf.y1) = axis_cells(search, D >= 2 ? 1 : 0, cy_lo - st.reach[D >= 2 ? 1 : 0],
                                            cy_hi + st.reach[D >= 2 ? 1 : 0], buf.wrap1, buf.shift1);
    } else {
      buf.y0 = buf.y1 = 0;
      buf.wrap1.assign(1, 0);
      buf.shift1.assign(1, 0.0);
    }
    const Index stride1 = D >= 2 ? search.level(0).cell_stride(D >= 2 ? 1 : 0) : 0;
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
          span[0] = search.level(0).cell_start(c);
          span[1] = search.level(0).cell_start(c + 1);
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
    lanes::with_lanes(job.simd, [&](auto lanes) { fill_line<decltype(lanes)>(job, slots, buf); });
  } else {
    (void)job, (void)cell, (void)cx_lo, (void)cx_hi, (void)cy_lo, (void)cy_hi, (void)slots, (void)weights, (void)buf;
  }
}

// The full moments of a query from its k packed pairs at `offset` (r^2, positions, V_j, V_j A_j,
// and with more fields their slots): the sums of the general loop in `query`, over the pairs
// inside the support only, eight at a time in the call's lanes.
template <int D, class Kernel>
void moments_from_pairs(const Kernel& kernel, const Job<D>& job, const Vector<double, D>& y, Index k, Index offset,
                        double inverse_h, double norm, Accumulator<D>& acc, Candidates<D>& cand) {
  const Index nf = job.nf;
  acc.reset(nf, Moments::full, job.request.correction != Correction::none);
  PairBlock<D>& b = cand.block;
  b.start(nf);
  cand.moments.start(nf);
  const double* const r2s = cand.scratch.data() + offset;
  const double* const pw = cand.packed_weight.data() + offset;
  const double* const pa = cand.packed_field.data() + offset;
  const Index* const slot = cand.selected.data() + offset;
  const double* px[D];
  for (int a = 0; a < D; ++a) px[a] = cand.packed_x[a].data() + offset;
  if constexpr (std::is_same_v<Kernel, M4<double>>) {
    if (nf == 1) {  // the default kernel's gradients and first pass: in registers
      lanes::with_lanes(job.simd, [&](auto lanes) {
        using L = decltype(lanes);
        MomentSums<L, D> sums;
        sums.start();
        m4_moments<L, D>(r2s, pw, pa, px, y, k, inverse_h, norm, sums, acc.record ? &acc.pairs : nullptr);
        sums.store(cand.moments);
      });
      cand.moments.finish(acc);
      return;
    }
  }
  lanes::with_lanes(job.simd, [&](auto lanes) {
    using L = decltype(lanes);
    MomentSums<L, D> sums;
    sums.start();
    for (int l = 0; l < lanes::kWidth; ++l) {
      b.inverse_h[l] = inverse_h;
      b.norm[l] = norm;
    }
    for (Index u = 0; u < k; u += lanes::kWidth) {
      const Index left = k - u;
      for (int a = 0; a < D; ++a) L::storeu(b.dx[a], L::sub(L::set1(y[a]), L::load_n(px[a] + u, left)));
      L::storeu(b.r2, L::load_n(r2s + u, left));
      L::storeu(b.weight, L::load_n(pw + u, left));
      L::storeu(b.field(0), L::load_n(pa + u, left));
      b.n = int(std::min<Index>(left, lanes::kWidth));
      for (Index f = 1; f < nf; ++f)
        for (int l = 0; l < lanes::kWidth; ++l) b.field(f)[l] = l < b.n ? job.weighted[slot[u + l] * nf + f] : 0.0;
      block_moments(kernel, b, nf, sums, cand.moments, acc);
    }
    b.n = 0;
    sums.store(cand.moments);
  });
  cand.moments.finish(acc);
}

// The queries query_order[b .. e) of slab `line_id` (line path), outputs written.
template <Moments Mo, int D, class Kernel>
void values_line(const Kernel& kernel, const Job<D>& job, const Index* query_order, Index b, Index e, Index line_id,
                 Accumulator<D>& acc, Candidates<D>& cand, LineBuffer<D>& line) {
  using Point = Vector<double, D>;
  const LevelledGrid<D>& search = job.search;
  if (search.levels() == 1) {
    constexpr bool full = Mo == Moments::full;
    // Full moments pack V_j and the positions with the pairs.
    const bool with_weight = full || job.request.normalize || job.out.kernel_sum != nullptr;
    const bool slots = job.nf > 1;
    double radius, inverse_h, norm, cut2;
    query_constants(kernel, job, query_order[b], radius, inverse_h, norm, cut2);
    const Index n0 = search.level(0).cells(0), n1 = D >= 2 ? search.level(0).cells(D >= 2 ? 1 : 0) : 1;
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
      for (int a = 2; a < D; ++a)
        slab[a] = (line_id * slab_keys(search) / search.level(0).cell_stride(a)) % search.level(0).cells(a);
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
          acc.reset(job.nf, Moments::values);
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
      RangePass<D> pass;
      for (int a = 0; a < D; ++a) pass.x[a] = line.x[a].data();
      pass.weight = line.weight.data();
      pass.field = line.field.data();
      pass.slot = slots ? line.slot.data() : nullptr;
      pass.positions = full;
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
      const Index slot = (total + 2 * lanes::kWidth) / lanes::kWidth * lanes::kWidth;
      cand.grow_selection(count * slot);
      Index k[kGroup] = {};
      compact_range(job.simd, pass, ys, cut, count, slot, with_weight, cand, k);
      if constexpr (full) {
        for (int q = 0; q < count; ++q) {
          moments_from_pairs(kernel, job, ys[q], k[q], q * slot, inverse_h, norm, acc, cand);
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
          acc.reset(job.nf, Moments::values);
          acc.count = static_cast<std::int64_t>(c[q]);
          acc.s0 = s0[q] * norm;
          acc.a0[0] = a0[q] * norm;
          other_fields(job, k[q], q * slot, norm, acc, cand);
          finish<Moments::values>(job, ids[q], acc);
        }
        done = true;
      }
      for (int q = 0; q < count && !done; ++q) {
        acc.reset(job.nf, Moments::values);
        values_from_pairs(kernel, job, k[q], q * slot, inverse_h, norm, acc, cand, with_weight);
        finish<Moments::values>(job, ids[q], acc);
      }
      t += count;
    }
  } else {
    (void)kernel, (void)job, (void)query_order, (void)b, (void)e, (void)line_id, (void)acc, (void)cand, (void)line;
  }
}

SPHCORE_LANES_CODE_END
}  // namespace detail
}  // namespace sphcore
