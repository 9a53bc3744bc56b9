// Counting sorts on threads with the result of one thread (namespace detail, not part of the API):
// the particles into cells, the queries into cells, the particle images into the tasks they reach,
// and the lists of those images.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "sphcore/detail/parallel.hpp"

namespace sphcore {
namespace detail {

/// Lists each item e of 0..count-1 under every bucket of [first[e] / run, last[e] / run]
/// (0 <= first <= last < buckets * run): bucket b's items are items[start[b] .. start[b + 1]), in
/// increasing e. With one bucket per item (first == last, run 1) this is a stable counting sort by
/// key. On up to `threads` threads, each counting and then placing a contiguous share of the items,
/// the shares' slots in share order, so the result is that of one thread; one thread does it all
/// when the threads' counts would need more room than 4 count. The slots are laid out on the
/// threads too, each over a range of the buckets.
inline void list_by_bucket(const std::int64_t* first, const std::int64_t* last, std::int64_t count,
                           std::int64_t buckets, int threads, std::vector<std::int64_t>& start,
                           std::vector<std::int64_t>& items, std::int64_t run = 1) {
  using Index = std::int64_t;
  const int workers = usable_threads(threads);
  const int shares = workers > 1 && Index(workers) * buckets <= 4 * count ? workers : 1;
  Buffer<Index> next(static_cast<std::size_t>(shares * buckets));  // counts, then slots
  auto share_begin = [&](int share) { return count * share / shares; };
  auto range_begin = [&](int share) { return buckets * share / shares; };  // the buckets laid out by a share
  SPHCORE_OMP_PARALLEL_FOR(schedule(static, 1) num_threads(shares))
  for (int share = 0; share < shares; ++share) {
    Index* const mine = next.data() + share * buckets;
    std::fill(mine, mine + buckets, Index(0));
    for (Index e = share_begin(share); e < share_begin(share + 1); ++e)
      for (Index b = first[e] / run; b <= last[e] / run; ++b) ++mine[b];
  }
  // The slots: bucket by bucket, share by share within a bucket. Each thread totals a range of
  // the buckets, then, from the totals of the ranges before, lays its range out.
  std::vector<Index> range_total(static_cast<std::size_t>(shares) + 1, 0);
  start.resize(static_cast<std::size_t>(buckets + 1));
  SPHCORE_OMP(parallel num_threads(shares))
  {
    SPHCORE_OMP_FOR(schedule(static, 1))
    for (int range = 0; range < shares; ++range) {
      Index total = 0;
      for (Index b = range_begin(range); b < range_begin(range + 1); ++b)
        for (int share = 0; share < shares; ++share) total += next[static_cast<std::size_t>(share * buckets + b)];
      range_total[static_cast<std::size_t>(range) + 1] = total;
    }
    SPHCORE_OMP(single)
    for (int range = 0; range < shares; ++range) range_total[range + 1] += range_total[range];
    SPHCORE_OMP_FOR(schedule(static, 1))
    for (int range = 0; range < shares; ++range) {
      Index at = range_total[static_cast<std::size_t>(range)];
      for (Index b = range_begin(range); b < range_begin(range + 1); ++b) {
        start[static_cast<std::size_t>(b)] = at;
        for (int share = 0; share < shares; ++share) {
          Index& slot = next[static_cast<std::size_t>(share * buckets + b)];
          const Index k = slot;
          slot = at;
          at += k;
        }
      }
    }
  }
  const Index total = range_total[static_cast<std::size_t>(shares)];
  start[static_cast<std::size_t>(buckets)] = total;
  items.resize(static_cast<std::size_t>(total));
  SPHCORE_OMP_PARALLEL_FOR(schedule(static, 1) num_threads(shares))
  for (int share = 0; share < shares; ++share) {
    Index* const mine = next.data() + share * buckets;
    for (Index e = share_begin(share); e < share_begin(share + 1); ++e)
      for (Index b = first[e] / run; b <= last[e] / run; ++b) items[static_cast<std::size_t>(mine[b]++)] = e;
  }
}

/// Particle images, each with the range of cells (or grid points) it reaches along one axis:
/// image e is particle[e] moved by shift[e] along that axis, reaching first[e] .. last[e].
struct ImageList {
  Buffer<std::int64_t> particle, first, last;
  Buffer<double> shift;
  std::int64_t size() const { return std::int64_t(particle.size()); }
};

/// The images of the particles 0..n-1, in particle order, on up to `threads` threads: particle s
/// emits its own through images_of(s, emit), with emit(shift, first, last). They are counted
/// first, then each thread writes those of its particles at their positions.
template <class ImagesOf>
ImageList list_images(std::int64_t n, int threads, const ImagesOf& images_of) {
  using Index = std::int64_t;
  const int workers = usable_threads(threads);
  (void)workers;  // unused without OpenMP
  Buffer<Index> begin(static_cast<std::size_t>(n + 1));
  begin[0] = 0;
  SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(workers))
  for (Index s = 0; s < n; ++s) {
    Index k = 0;
    images_of(s, [&](double, Index, Index) { ++k; });
    begin[static_cast<std::size_t>(s + 1)] = k;
  }
  for (Index s = 0; s < n; ++s) begin[static_cast<std::size_t>(s + 1)] += begin[static_cast<std::size_t>(s)];
  ImageList list;
  const auto total = static_cast<std::size_t>(begin[static_cast<std::size_t>(n)]);
  for (auto* column : {&list.particle, &list.first, &list.last}) column->resize(total);
  list.shift.resize(total);
  SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(workers))
  for (Index s = 0; s < n; ++s) {
    auto e = static_cast<std::size_t>(begin[static_cast<std::size_t>(s)]);
    images_of(s, [&](double shift, Index a, Index b) {
      list.particle[e] = s;
      list.shift[e] = shift;
      list.first[e] = a;
      list.last[e] = b;
      ++e;
    });
  }
  return list;
}

}  // namespace detail
}  // namespace sphcore
