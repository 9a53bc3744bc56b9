// Neighbour search for particles with their own smoothing lengths: one cell grid per level of h.
//
// Why levels. A scatter-form SPH sum (particle j contributes within its own support R h_j) needs
// every j with |y - x_j| <= R h_j for a point y. One grid of cells sized for the largest support
// (the classic cell list) is exact, but on clustered data, where h spans two or more decades, it
// puts thousands of small-h particles into each cell, and every query tests all of them: the cost
// grows with h_max / h_min, and one particle with a large h slows every query down. The usual
// remedies are a tree whose nodes carry their extent grown by the largest support inside, or the
// particles binned by h into levels with one grid per level. sphcore uses levels:
//  - level l holds the particles with h in (h_max / 2^(l+1), h_max / 2^l] (the last level also
//    everything smaller), so within a level supports differ by at most a factor of 2, and the
//    level's cells are sized for its own largest support. A query visits ~5^D cells per level,
//    each holding O(neighbours) particles, for any spread of h; a lone large-h particle has a
//    level of its own with a handful of cells;
//  - everything the pair loops rely on is kept: the particles of a run of cells are one contiguous
//    range of the sorted arrays (levels are stored one after another, each in its own cell
//    order), ranges come with their periodic images, rows are pruned by their exact distance, no
//    neighbour list is stored, memory is O(N) and the build is a counting sort per level;
//  - empty levels are dropped, so one h for all, or a spread below a factor of 2, gives exactly
//    one level, which is the uniform grid (the line loop of the interpolator needs that);
//  - a tree also adapts to the positions, but every query descends it (O(log N) steps of
//    irregular memory access) and its build is harder to share among threads; on a level the cell
//    of a point is a few multiplications away, and the clustering in position that a tree would
//    follow is, in SPH data, the clustering in h that the levels follow (h ~ density^(-1/D)).
// Gather (the query's h), scatter (each particle's h) and symmetric sums use the same levels: the
// search radius on level l is R h_q, R h_max(l) or R (h_q + h_max(l)) / 2. Deterministic: levels,
// cells and orders depend on the input only.
//
// Thread safety: a built grid is immutable; all const members may be called concurrently.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "sphcore/search/cell_grid.hpp"
#include "sphcore/types.hpp"

namespace sphcore {

template <int D>
class LevelledGrid {
 public:
  using Point = Vector<double, D>;
  static constexpr int kMaxLevels = 16;  // a spread of 2^16 in h before the last level grows

  LevelledGrid() = default;

  /// positions #N by D; h of size 1 (one level) or N, finite and > 0; cells of each level at
  /// least R h_max(level) / cells_per_support wide, at most 4 n + 64 of them for n particles.
  /// The build runs on up to `threads` threads; the result does not depend on their number.
  LevelledGrid(PointsRef<double, D> positions, ColumnRef<double> h, double support_radius, const PeriodicBox<D>& box,
               double cells_per_support, int threads = 1)
      : box_(box) {
    const Index n = positions.rows();
    if (h.size() != 1 && h.size() != n)
      throw std::invalid_argument("h must have size 1 or N = " + std::to_string(n) + ", got " +
                                  std::to_string(h.size()));
    const double per = std::max(cells_per_support, 1e-3);
    // A hair wider than R h / cells_per_support, so that a support radius of exactly a whole
    // number of cells does not pull in one more ring of cells whose particles all lie beyond it.
    auto cell_size = [&](double hmax) { return support_radius * hmax / per * (1 + 1e-9); };
    const double h_max = h.size() ? h.maxCoeff() : 1.0;
    std::vector<int> level(static_cast<std::size_t>(h.size() == 1 ? 0 : n), 0);
    std::array<Index, kMaxLevels> count{};
    const int workers = detail::usable_threads(threads);
    (void)workers;  // unused without OpenMP
    if (h.size() == 1) {
      count[0] = n;
    } else {
      SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(workers))
      for (Index j = 0; j < n; ++j) {
        int e = 0;
        std::frexp(h_max / h(j), &e);  // h_max / h in [2^(e-1), 2^e)
        level[j] = std::min(std::max(e - 1, 0), kMaxLevels - 1);
      }
      for (Index j = 0; j < n; ++j) ++count[level[j]];
    }
    // The levels that hold particles (all of them, as one, when there are none).
    std::array<int, kMaxLevels> renumber{};
    for (int l = 0; l < kMaxLevels; ++l) {
      renumber[l] = levels_;
      if (count[l] > 0 || (n == 0 && l == 0)) {
        level_begin_.push_back(0);
        ++levels_;
      }
    }
    level_h_max_.assign(static_cast<std::size_t>(levels_), 0.0);
    std::vector<Index> members(static_cast<std::size_t>(levels_ + 1), 0);  // counts, then starts
    for (Index j = 0; j < Index(level.size()); ++j) {
      const int l = renumber[level[j]];
      level[j] = l;
      ++members[l + 1];
      level_h_max_[l] = std::max(level_h_max_[l], h(j));
    }
    if (h.size() == 1 || n == 0) {
      members[1] = n;
      level_h_max_[0] = h_max;
    }
    for (int l = 0; l < levels_; ++l) members[l + 1] += members[l];
    level_begin_.assign(members.begin(), members.end());

    order_.resize(static_cast<std::size_t>(n));
    grids_.reserve(static_cast<std::size_t>(levels_));
    if (levels_ == 1) {
      grids_.emplace_back(positions, cell_size(level_h_max_[0]), box, 4 * n + 64, true, threads);
      order_ = grids_[0].order();
      single_ = true;
      return;
    }
    // Each level's particles (in increasing index), then its grid; slots follow level by level.
    std::vector<Index> by_level(static_cast<std::size_t>(n));
    {
      std::vector<Index> fill(members.begin(), members.end() - 1);
      for (Index j = 0; j < n; ++j) by_level[fill[level[j]]++] = j;
    }
    for (int a = 0; a < D; ++a) coordinates_[a].resize(static_cast<std::size_t>(n));
    for (int l = 0; l < levels_; ++l) {
      const Index b = members[l], m = members[l + 1] - b;
      PointsMatrix<double, D> mine(m, D);
      SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(workers))
      for (Index t = 0; t < m; ++t) mine.row(t) = positions.row(by_level[b + t]);
      grids_.emplace_back(mine, cell_size(level_h_max_[l]), box, 4 * m + 64, false, threads);
      const auto& local = grids_.back().order();
      SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(workers))
      for (Index t = 0; t < m; ++t) {
        const Index j = by_level[b + local[t]];
        order_[b + t] = j;
        for (int a = 0; a < D; ++a) coordinates_[a][b + t] = positions(j, a);
      }
    }
    // Queries are ordered along the grid of the level with the most particles.
    for (int l = 1; l < levels_; ++l)
      if (members[l + 1] - members[l] > members[key_level_ + 1] - members[key_level_]) key_level_ = l;
  }

  std::size_t size() const { return order_.size(); }
  /// Sorted slot -> original particle index; the slots of level l are [level_begin(l), level_begin(l + 1)).
  const std::vector<Index>& order() const { return order_; }
  const double* coordinate(int axis) const { return single_ ? grids_[0].coordinate(axis) : coordinates_[axis].data(); }
  const PeriodicBox<D>& box() const { return box_; }

  int levels() const { return levels_; }
  const CellGrid<D>& level(int l) const { return grids_[static_cast<std::size_t>(l)]; }
  Index level_begin(int l) const { return level_begin_[static_cast<std::size_t>(l)]; }
  double level_h_max(int l) const { return level_h_max_[static_cast<std::size_t>(l)]; }

  /// The level with the most particles: queries are ordered along its grid.
  int key_level() const { return key_level_; }
  /// A key ordering queries spatially, in [0, key_count()).
  Index sort_key(const Point& y) const { return grids_.empty() ? 0 : level(key_level_).sort_key(y); }
  Index key_count() const { return grids_.empty() ? 1 : level(key_level_).key_count(); }

  /// visitor(begin, end, shift) for the candidate ranges of level l (slots of the whole set)
  /// near the box [lo, hi]: CellGrid's contract, by its short walk where it applies.
  template <class Visitor>
  void for_each_range(int l, const Point& lo, const Point& hi, double radius, bool near, Visitor&& visitor) const {
    const CellGrid<D>& g = level(l);
    const Index offset = level_begin(l);
    auto shifted = [&](Index begin, Index end, const Point& shift) { visitor(begin + offset, end + offset, shift); };
    if (!(near && g.for_each_range_near(lo, hi, radius, shifted))) g.for_each_candidate_range(lo, hi, radius, shifted);
  }

  /// Every level's ranges within `radius` of [lo, hi] (one radius for all levels).
  template <class Visitor>
  void for_each_candidate_range(const Point& lo, const Point& hi, double radius, Visitor&& visitor) const {
    for (int l = 0; l < levels_; ++l) for_each_range(l, lo, hi, radius, false, visitor);
  }

 private:
  PeriodicBox<D> box_{};
  std::vector<CellGrid<D>> grids_;
  std::vector<Index> level_begin_;  // levels_ + 1 entries
  std::vector<double> level_h_max_;
  std::vector<Index> order_;
  std::array<std::vector<double>, D> coordinates_;  // several levels: sorted coordinates of all
  int levels_ = 0;
  int key_level_ = 0;
  bool single_ = false;
};

}  // namespace sphcore
