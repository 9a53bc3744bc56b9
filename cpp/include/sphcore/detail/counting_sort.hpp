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

/// Lists each item e of 0..count-1 under every bucket of [first[e], last[e]] (0 <= first <= last
/// < buckets): bucket b's items are items[start[b] .. start[b + 1]), in increasing e. With one
/// bucket per item (first == last) this is a stable counting sort by key. On up to `threads`
/// threads, each counting and then placing a contiguous share of the items, the shares' slots in
/// share order, so the result is that of one thread; one thread does it all when the threads'
/// counts would need more room than 4 count.
inline void list_by_bucket(const std::int64_t* first, const std::int64_t* last, std::int64_t count,
                           std::int64_t buckets, int threads, std::vector<std::int64_t>& start,
                           std::vector<std::int64_t>& items) {
  using Index = std::int64_t;
  const int workers = usable_threads(threads);
  const int shares = workers > 1 && Index(workers) * buckets <= 4 * count ? workers : 1;
  std::vector<Index> next(static_cast<std::size_t>(shares * buckets), 0);  // counts, then slots
  auto share_begin = [&](int share) { return count * share / shares; };
  SPHCORE_OMP_PARALLEL_FOR(schedule(static, 1) num_threads(shares))
  for (int share = 0; share < shares; ++share) {
    Index* const mine = next.data() + share * buckets;
    for (Index e = share_begin(share); e < share_begin(share + 1); ++e)
      for (Index b = first[e]; b <= last[e]; ++b) ++mine[b];
  }
  start.assign(static_cast<std::size_t>(buckets + 1), 0);
  Index at = 0;
  for (Index b = 0; b < buckets; ++b) {
    start[static_cast<std::size_t>(b)] = at;
    for (int share = 0; share < shares; ++share) {
      Index& slot = next[static_cast<std::size_t>(share * buckets + b)];
      const Index k = slot;
      slot = at;
      at += k;
    }
  }
  start[static_cast<std::size_t>(buckets)] = at;
  items.resize(static_cast<std::size_t>(at));
  SPHCORE_OMP_PARALLEL_FOR(schedule(static, 1) num_threads(shares))
  for (int share = 0; share < shares; ++share) {
    Index* const mine = next.data() + share * buckets;
    for (Index e = share_begin(share); e < share_begin(share + 1); ++e)
      for (Index b = first[e]; b <= last[e]; ++b) items[static_cast<std::size_t>(mine[b]++)] = e;
  }
}

/// The entries of the items 0..n-1, in item order, on up to `threads` threads: item s emits its
/// own through entries_of(s, emit), with emit(double, Index, Index). They are counted first, then
/// resize(total) is called and each written through store(e, s, ...) at its position e.
template <class EntriesOf, class Resize, class Store>
void list_entries(std::int64_t n, int threads, const EntriesOf& entries_of, const Resize& resize, const Store& store) {
  using Index = std::int64_t;
  const int workers = usable_threads(threads);
  (void)workers;  // unused without OpenMP
  std::vector<Index> first(static_cast<std::size_t>(n + 1), 0);
  SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(workers))
  for (Index s = 0; s < n; ++s) {
    Index k = 0;
    entries_of(s, [&](double, Index, Index) { ++k; });
    first[static_cast<std::size_t>(s + 1)] = k;
  }
  for (Index s = 0; s < n; ++s) first[static_cast<std::size_t>(s + 1)] += first[static_cast<std::size_t>(s)];
  resize(first[static_cast<std::size_t>(n)]);
  SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(workers))
  for (Index s = 0; s < n; ++s) {
    Index e = first[static_cast<std::size_t>(s)];
    entries_of(s, [&](double shift, Index a, Index b) { store(e++, s, shift, a, b); });
  }
}

}  // namespace detail
}  // namespace sphcore
