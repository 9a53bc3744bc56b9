// The candidates of a query (namespace detail): where it falls on each level of the search (a
// Where), each level's candidate rows and their copies in structure-of-arrays form with the
// periodic images applied, and a thread's buffers for the packed pairs. A query's candidates are
// a function of its Where alone, so queries of the same cells share them, and a buffer reused
// for the next query changes nothing in its result.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "sphcore/engine/context.hpp"

namespace sphcore {
namespace detail {

// Where a query falls on each level of the search: the cell of the level's grid holding it
// (the grid continued beyond its extent), that cell's box and the search radius on the level;
// levels out of reach of the box are inactive. A query's candidates are a function of its Where
// alone, so the queries of equal Wheres (the same cells and radii) share them. A point too far
// out for its cell to be represented searches from itself and shares nothing.
inline constexpr int kMaxLevels = LevelledGrid<1>::kMaxLevels;

template <int D>
struct Where {
  using Point = Vector<double, D>;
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
// query's h, (1/2, 1/2) for the symmetric mean.
template <int D>
void locate(const LevelledGrid<D>& search, const Vector<double, D>& y, double R, double hq, double cq, double cp,
            Where<D>& where) {
  where.cacheable = true;
  where.active = 0;
  const int key = search.key_level();
  for (int l = 0; l < search.levels(); ++l) {
    const CellGrid<D>& g = search.level(l);
    if (g.size() == 0 && l != key) continue;
    const double radius = R * (cq * hq + cp * search.level_h_max(l));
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
template <int D>
struct LevelRows {
  using Point = Vector<double, D>;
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
template <int D>
struct LevelCopy {
  std::array<std::vector<double>, D> x;
  std::vector<double> weight, weighted, h;  // h: the particles' (for the symmetric mean)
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
    if (per_particle) h.resize(n);
  }
};

// Up to lanes::kWidth pairs of a query for the full moments: y - x_j, r^2, 1/h, sigma / h^D, V_j and
// V_j A_j of every field (field f at fields[f * lanes::kWidth + l]). Lanes from n on are zero.
template <int D>
struct PairBlock {
  // Room for two lane groups: a compaction that fills the first group spills into the second.
  static constexpr int kRoom = 2 * lanes::kWidth;
  alignas(64) double dx[D][kRoom];
  alignas(64) double r2[kRoom], inverse_h[kRoom], norm[kRoom], weight[kRoom];
  std::vector<double> fields;  // field f's lanes from field(f)
  int n = 0;
  void start(Index nf) {
    if (Index(fields.size()) < nf * kRoom) fields.resize(static_cast<std::size_t>(nf * kRoom));
    n = 0;
  }
  double* field(Index f) { return fields.data() + f * kRoom; }
  const double* field(Index f) const { return fields.data() + f * kRoom; }
  /// Moves the pairs from lane kWidth on (the spill) to the front.
  void shift(Index nf) {
    const int k = n - lanes::kWidth;
    for (int l = 0; l < k; ++l) {
      for (int a = 0; a < D; ++a) dx[a][l] = dx[a][lanes::kWidth + l];
      r2[l] = r2[lanes::kWidth + l];
      inverse_h[l] = inverse_h[lanes::kWidth + l];
      norm[l] = norm[lanes::kWidth + l];
      weight[l] = weight[lanes::kWidth + l];
      for (Index f = 0; f < nf; ++f) field(f)[l] = field(f)[lanes::kWidth + l];
    }
    n = k;
  }
};

// The lane partial sums of a query's full moments: count, s0, s1 (D), and per field a0 and
// ag (D); combined into the accumulator in a fixed order once the query's pairs are done.
template <int D>
struct MomentLanes {
  std::vector<double> sums;
  Index nf = 0;
  // Zeroes the sums of the fields after the first: MomentSums::store writes the others.
  void start(Index fields) {
    nf = fields;
    const Index end = (2 + D + std::max<Index>(nf, 1) * (1 + D)) * lanes::kWidth;
    if (Index(sums.size()) < end) sums.resize(static_cast<std::size_t>(end));
    if (nf > 1) std::fill(a0(1), sums.data() + end, 0.0);
  }
  double* count() { return sums.data(); }
  double* s0() { return sums.data() + lanes::kWidth; }
  double* s1(int a) { return sums.data() + (2 + a) * lanes::kWidth; }
  double* a0(Index f) { return sums.data() + (2 + D + f * (1 + D)) * lanes::kWidth; }
  double* ag(Index f, int a) { return a0(f) + (1 + a) * lanes::kWidth; }
  void finish(Accumulator<D>& acc) {
    acc.count += static_cast<std::int64_t>(combine_lanes(count()));
    acc.s0 += combine_lanes(s0());
    for (int a = 0; a < D; ++a) acc.s1[a] += combine_lanes(s1(a));
    for (Index f = 0; f < nf; ++f) {
      acc.a0[f] += combine_lanes(a0(f));
      for (int a = 0; a < D; ++a) acc.ag[f * D + a] += combine_lanes(ag(f, a));
    }
  }
};

// A thread's candidate buffers: the rows of the last Where (the point path), each level's
// copied candidates (the copy paths), and the packed pairs. Grown when a query needs more than
// any before it (amortised, not per query).

template <int D>
struct Candidates {
  std::vector<double> scratch, kernel_values;
  std::vector<Index> selected;
  Index size = 0;
  bool reusable = false;  // the candidates are those of where[current]
  Where<D> where[2];
  int current = 0;
  Where<D>& next() { return where[1 - current]; }  // for the Where of the next query
  Where<D> scratch_where;
  std::array<LevelRows<D>, kMaxLevels> level_rows;
  std::array<LevelCopy<D>, kMaxLevels> copies;

  // The point path: candidate rows, and room for `needed` packed pairs.
  std::vector<Index> row_begin, row_end;
  std::vector<double> row_shift, packed_weight, packed_field;
  std::vector<double> packed_inverse_h, packed_norm;  // the pairs' own 1/h and sigma / h^D
  std::array<std::vector<double>, D> packed_x;        // the pairs' positions (full moments)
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
        packed_weight.size() >= want && packed_field.size() >= want && packed_inverse_h.size() >= want &&
        packed_x[0].size() >= want)
      return;
    const std::size_t n = static_cast<std::size_t>(std::max<Index>({needed, 2 * Index(packed_field.size()), 256}));
    if (scratch.size() < n) scratch.resize(n);
    if (kernel_values.size() < n) kernel_values.resize(n);
    if (selected.size() < n) selected.resize(n);
    if (packed_weight.size() < n) packed_weight.resize(n);
    if (packed_field.size() < n) packed_field.resize(n);
    if (packed_inverse_h.size() < n) packed_inverse_h.resize(n);
    if (packed_norm.size() < n) packed_norm.resize(n);
    for (auto& column : packed_x)
      if (column.size() < n) column.resize(n);
  }

  PairBlock<D> block;  // the full moments' pairs, eight at a time
  MomentLanes<D> moments;
};

// Brings cand.copies up to date with `where`: a level is copied anew only when the query has
// left its cell (or the radius changed). The copy of a level is a function of its cell and
// radius alone, so the result does not depend on which query made it.
template <int D>
void refresh_copies(const Job<D>& job, const Where<D>& where, bool per_particle, Candidates<D>& cand) {
  const LevelledGrid<D>& search = job.search;
  for (int l = 0; l < search.levels(); ++l) {
    LevelCopy<D>& c = cand.copies[static_cast<std::size_t>(l)];
    if (!(where.active >> l & 1u)) {
      c.valid = false;
      c.size = 0;
      continue;
    }
    if (c.valid && where.cacheable && c.cell == where.cell[l] && c.radius == where.radius[l]) continue;
    LevelRows<D>& lr = cand.level_rows[static_cast<std::size_t>(l)];
    lr.rows = 0;
    lr.count = 0;
    lr.valid = false;
    search.for_each_range(l, where.lo[l], where.hi[l], where.radius[l], true,
                          [&lr](Index begin, Index end, const Vector<double, D>& shift) { lr.add(begin, end, shift); });
    copy_rows(job, lr, per_particle, c);
    c.valid = where.cacheable;
    c.cell = where.cell[l];
    c.radius = where.radius[l];
  }
}

template <int D>
void copy_rows(const Job<D>& job, const LevelRows<D>& lr, bool per_particle, LevelCopy<D>& c) {
  const LevelledGrid<D>& search = job.search;
  c.grow(lr.count, job.nf, per_particle);
  const Index capacity = c.capacity;
  Index t = 0;
  for (Index r = 0; r < lr.rows; ++r) {
    const Index begin = lr.begin[r], end = lr.end[r], len = end - begin;
    for (int a = 0; a < D; ++a) {
      const double* X = search.coordinate(a) + begin;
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
    if (per_particle) std::copy(job.h + begin, job.h + end, c.h.data() + t);
    t += len;
  }
  c.size = t;
}

// The rows of `where` in cand.row_*, level after level. Each level's rows are kept while the
// queries stay in its cell (with the same radius), so moving to the next cell of a fine level
// walks that level alone. `where` is cand.next(): it becomes the current one.
template <int D>
void cache_rows(const LevelledGrid<D>& search, Candidates<D>& cand, const Where<D>& where) {
  if (cand.reusable && where.same(cand.where[cand.current], search.levels())) return;
  cand.reusable = false;  // until the rows are complete
  Index rows = 0, count = 0;
  for (int l = 0; l < search.levels(); ++l) {
    LevelRows<D>& lr = cand.level_rows[static_cast<std::size_t>(l)];
    if (!(where.active >> l & 1u)) {
      lr.valid = false;
      continue;
    }
    if (!(lr.valid && where.cacheable && lr.cell == where.cell[l] && lr.radius == where.radius[l])) {
      lr.rows = 0;
      lr.count = 0;
      search.for_each_range(
          l, where.lo[l], where.hi[l], where.radius[l], true,
          [&lr](Index begin, Index end, const Vector<double, D>& shift) { lr.add(begin, end, shift); });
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

}  // namespace detail
}  // namespace sphcore
