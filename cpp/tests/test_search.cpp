// The cell grid's contract (search/cell_grid.hpp): every particle with an image within `radius` of
// a box is in a visited range, with that image's shift; against a brute-force scan, on uniform
// and clustered particles, open, periodic and mixed boxes, points and boxes.
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <set>
#include <utility>
#include <vector>

#include "sphcore/detail/counting_sort.hpp"
#include "sphcore/search/cell_grid.hpp"
#include "sphcore/search/levelled_grid.hpp"

namespace {

using Points3 = sphcore::PointsMatrix<double, 3>;

Points3 particles(int n, bool clustered, const std::array<double, 3>& length, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 0.03);
  Points3 x(n, 3);
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) {
      double v = clustered && i % 4 ? 0.3 + (i % 3) * 0.2 + g(rng) : u(rng);
      v = v - std::floor(v);
      x(i, a) = v * (length[a] > 0 ? length[a] : 1.0);
      if (length[a] > 0 && x(i, a) >= length[a]) x(i, a) = 0.0;
    }
  return x;
}

// Squared distance from the box [lo, hi] to the point p.
double box_distance2(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Eigen::Vector3d& p) {
  double d2 = 0;
  for (int a = 0; a < 3; ++a) {
    const double d = p[a] < lo[a] ? lo[a] - p[a] : (p[a] > hi[a] ? p[a] - hi[a] : 0.0);
    d2 += d * d;
  }
  return d2;
}

// (original index, shift in periods per axis) of particle images.
using Images = std::set<std::pair<long, std::array<long, 3>>>;

// Adds the images in the grid's slots [begin, end), moved by `shift`, to `visited`, checking that
// none is there already.
template <class Grid>
void record_images(const Grid& grid, const std::array<double, 3>& length, sphcore::Index begin, sphcore::Index end,
                   const Eigen::Vector3d& shift, Images& visited) {
  for (sphcore::Index s = begin; s < end; ++s) {
    std::array<long, 3> k{};
    for (int a = 0; a < 3; ++a) k[a] = length[a] > 0 ? std::lround(shift[a] / length[a]) : 0;
    CHECK(visited.insert({long(grid.order()[s]), k}).second);  // no image twice
  }
}

// The brute-force scan: every image of every particle, up to `periods` periods away on each
// periodic axis, that lies within reach(i) of the box [lo, hi] must be in `visited`.
template <class Reach>
void check_images_in_reach_visited(const Points3& x, const std::array<double, 3>& length, int periods,
                                   const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, Reach reach,
                                   const Images& visited) {
  for (long i = 0; i < long(x.rows()); ++i) {
    const double r = reach(i);
    for (int kx = -periods; kx <= periods; ++kx)
      for (int ky = -periods; ky <= periods; ++ky)
        for (int kz = -periods; kz <= periods; ++kz) {
          const std::array<long, 3> k{kx, ky, kz};
          Eigen::Vector3d p = x.row(i).transpose();
          bool allowed = true;
          for (int a = 0; a < 3; ++a) {
            if (length[a] > 0)
              p[a] += k[a] * length[a];
            else
              allowed = allowed && k[a] == 0;
          }
          if (allowed && box_distance2(lo, hi, p) <= r * r * (1 - 1e-9)) CHECK(visited.count({i, k}) == 1);
        }
  }
}

void check_contract(const Points3& x, const std::array<double, 3>& length, double cell, std::mt19937_64& rng) {
  sphcore::PeriodicBox<3> box;
  box.length = length;
  const sphcore::CellGrid<3> grid(x, cell, box, 4 * x.rows() + 64);
  std::uniform_real_distribution<double> u(-0.2, 1.2);
  std::uniform_real_distribution<double> size(0.0, 0.1);
  for (int trial = 0; trial < 200; ++trial) {
    Eigen::Vector3d lo, hi;
    for (int a = 0; a < 3; ++a) {
      lo[a] = length[a] > 0 ? u(rng) * length[a] : u(rng);
      hi[a] = lo[a] + (trial % 2 ? size(rng) : 0.0);
    }
    const double radius = 0.02 + 0.2 * (trial % 7) / 7.0;
    Images visited;
    grid.for_each_candidate_range(lo, hi, radius,
                                  [&](sphcore::Index b, sphcore::Index e, const Eigen::Vector3d& shift) {
                                    record_images(grid, length, b, e, shift, visited);
                                  });
    check_images_in_reach_visited(x, length, 2, lo, hi, [&](long) { return radius; }, visited);
    // The near walk, where it applies, visits the same particles (without periodic axes).
    std::set<long> near, general;
    for (const auto& entry : visited) general.insert(entry.first);
    const bool applied = grid.for_each_range_near(lo, hi, radius, [&](sphcore::Index b, sphcore::Index e, const auto&) {
      for (sphcore::Index s = b; s < e; ++s) near.insert(long(grid.order()[s]));
    });
    if (applied)
      for (long i = 0; i < long(x.rows()); ++i)
        if (box_distance2(lo, hi, x.row(i).transpose()) <= radius * radius * (1 - 1e-9)) CHECK(near.count(i) == 1);
  }
}

}  // namespace

TEST_CASE("cell grid: every particle in reach is visited once per image") {
  std::mt19937_64 rng(20261215);
  const std::array<std::array<double, 3>, 4> boxes{{{0, 0, 0}, {1, 1, 1}, {1, 0, 0.8}, {0, 2, 0}}};
  for (const auto& length : boxes)
    for (bool clustered : {false, true})
      for (double cell : {0.01, 0.05, 0.3}) {
        CAPTURE(clustered);
        CAPTURE(cell);
        const Points3 x = particles(300, clustered, length, rng);
        check_contract(x, length, cell, rng);
      }
}

TEST_CASE("cell grid: empty and single-particle sets") {
  std::mt19937_64 rng(1);
  sphcore::PeriodicBox<3> box;
  const Points3 none(0, 3);
  const sphcore::CellGrid<3> empty(none, 0.1, box, 64);
  int calls = 0;
  empty.for_each_candidate_range(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), 1.0,
                                 [&](sphcore::Index, sphcore::Index, const Eigen::Vector3d&) { ++calls; });
  CHECK(calls == 0);
  const Points3 one = particles(1, false, {0, 0, 0}, rng);
  check_contract(one, {0, 0, 0}, 0.1, rng);
}

TEST_CASE("levelled grid: levels of h, every slot once, and every particle in its own reach visited") {
  std::mt19937_64 rng(20261217);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const std::array<std::array<double, 3>, 3> boxes{{{0, 0, 0}, {1, 1, 1}, {1, 0, 0.8}}};
  for (const auto& length : boxes) {
    const Points3 x = particles(500, true, length, rng);
    Eigen::VectorXd h(x.rows());
    for (int i = 0; i < h.size(); ++i) h(i) = 0.2 * std::pow(2.0, -9.0 * u(rng));  // about 10 levels
    h(7) = 0.3;
    sphcore::PeriodicBox<3> box;
    box.length = length;
    const double R = 2.0;
    const sphcore::LevelledGrid<3> grid(x, h, R, box, 2.0);
    REQUIRE(grid.levels() >= 8);
    CHECK(grid.level_begin(grid.levels()) == x.rows());
    std::vector<int> seen(x.rows(), 0);
    for (int l = 0; l < grid.levels(); ++l) {
      CHECK(grid.level_begin(l) < grid.level_begin(l + 1));  // no empty level
      for (sphcore::Index s = grid.level_begin(l); s < grid.level_begin(l + 1); ++s) {
        const sphcore::Index j = grid.order()[s];
        ++seen[j];
        CHECK(h(j) <= grid.level_h_max(l));
        if (l + 1 < grid.levels()) CHECK(h(j) > grid.level_h_max(l) / 4);  // levels 2 apart at most
        for (int a = 0; a < 3; ++a) CHECK(grid.coordinate(a)[s] == x(j, a));
      }
    }
    for (int c : seen) CHECK(c == 1);
    // Scatter: with radius R h_max(l) on level l, every particle with an image within R h_j.
    std::uniform_real_distribution<double> q(-0.2, 1.2);
    for (int trial = 0; trial < 100; ++trial) {
      Eigen::Vector3d y;
      for (int a = 0; a < 3; ++a) y[a] = length[a] > 0 ? u(rng) * length[a] : q(rng);
      Images visited;
      for (int l = 0; l < grid.levels(); ++l)
        grid.for_each_range(l, y, y, R * grid.level_h_max(l), trial % 2 == 0,
                            [&](sphcore::Index b, sphcore::Index e, const Eigen::Vector3d& shift) {
                              record_images(grid, length, b, e, shift, visited);
                            });
      check_images_in_reach_visited(x, length, 1, y, y, [&](long i) { return R * h(i); }, visited);
    }
  }
}

TEST_CASE("levelled grid: one h, or a spread below a factor of 2, is one level: the uniform grid") {
  std::mt19937_64 rng(3);
  const Points3 x = particles(200, false, {0, 0, 0}, rng);
  sphcore::PeriodicBox<3> box;
  const sphcore::LevelledGrid<3> one(x, Eigen::VectorXd::Constant(1, 0.05), 2.0, box, 2.0);
  CHECK(one.levels() == 1);
  Eigen::VectorXd h(x.rows());
  for (int i = 0; i < h.size(); ++i) h(i) = 0.05 * (1.0 + 0.9 * (i % 10) / 10.0);
  const sphcore::LevelledGrid<3> narrow(x, h, 2.0, box, 2.0);
  CHECK(narrow.levels() == 1);
  const sphcore::CellGrid<3> uniform(x, 2.0 * h.maxCoeff() / 2.0 * (1 + 1e-9), box, 4 * x.rows() + 64);
  CHECK(narrow.order() == uniform.order());
  const Points3 none(0, 3);
  const sphcore::LevelledGrid<3> empty(none, Eigen::VectorXd(0), 2.0, box, 2.0);
  CHECK(empty.size() == 0);
  CHECK(empty.levels() == 1);
}

TEST_CASE("cell and levelled grids: the same build on any number of threads") {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (const bool clustered : {false, true}) {
    const Points3 x = particles(20000, clustered, {1, 0, 0}, rng);
    sphcore::PeriodicBox<3> box;
    box.length = {1, 0, 0};
    Eigen::VectorXd h(x.rows());
    for (int i = 0; i < h.size(); ++i) h(i) = 0.05 * std::pow(2.0, -4.0 * u(rng));
    // Large cells (counted by each thread) and small ones, as many as the cap allows (counted by
    // one thread even with several: the threads' counts would outgrow the particles' arrays).
    for (const double cell : {0.2, 0.01}) {
      const sphcore::CellGrid<3> one(x, cell, box, 4 * x.rows() + 64, true, 1);
      for (const int threads : {2, 3, 8}) {
        const sphcore::CellGrid<3> many(x, cell, box, 4 * x.rows() + 64, true, threads);
        CHECK(many.order() == one.order());
        for (int a = 0; a < 3; ++a)
          CHECK(std::equal(one.coordinate(a), one.coordinate(a) + x.rows(), many.coordinate(a)));
        for (sphcore::Index c = 0; c <= one.cell_count(); ++c) CHECK(many.cell_start(c) == one.cell_start(c));
      }
    }
    const sphcore::LevelledGrid<3> one(x, h, 2.0, box, 2.0, 1);
    REQUIRE(one.levels() >= 4);
    for (const int threads : {2, 8}) {
      const sphcore::LevelledGrid<3> many(x, h, 2.0, box, 2.0, threads);
      CHECK(many.order() == one.order());
      REQUIRE(many.levels() == one.levels());
      for (int l = 0; l <= one.levels(); ++l) CHECK(many.level_begin(l) == one.level_begin(l));
      for (int a = 0; a < 3; ++a)
        CHECK(std::equal(one.coordinate(a), one.coordinate(a) + x.rows(), many.coordinate(a)));
    }
  }
}

TEST_CASE("list_by_bucket: every item under each bucket of its range, in item order, on any number of threads") {
  std::mt19937_64 rng(5);
  for (const std::int64_t run : {1, 3}) {
    for (const std::int64_t buckets : {1, 7, 300, 100000}) {
      const std::int64_t count = 20000, span = buckets * run;
      std::vector<std::int64_t> first(count), last(count);
      for (std::int64_t e = 0; e < count; ++e) {
        first[e] = std::int64_t(rng() % std::uint64_t(span));
        last[e] = std::min<std::int64_t>(span - 1, first[e] + std::int64_t(rng() % std::uint64_t(3 * run)));
      }
      // The brute-force listing: item e under the buckets of the values first[e] .. last[e].
      std::vector<std::vector<std::int64_t>> expected(static_cast<std::size_t>(buckets));
      for (std::int64_t e = 0; e < count; ++e)
        for (std::int64_t b = 0; b < buckets; ++b)
          if (first[e] < (b + 1) * run && last[e] >= b * run) expected[b].push_back(e);
      for (const int threads : {1, 2, 5}) {
        std::vector<std::int64_t> start, items;
        sphcore::detail::list_by_bucket(first.data(), last.data(), count, buckets, threads, start, items, run);
        REQUIRE(start.size() == std::size_t(buckets + 1));
        for (std::int64_t b = 0; b < buckets; ++b)
          CHECK(std::vector<std::int64_t>(items.begin() + start[b], items.begin() + start[b + 1]) == expected[b]);
      }
    }
  }
}

TEST_CASE("list_images: each particle's images in particle order, on any number of threads") {
  // Particle s has s % 4 images, image j moved by j and reaching s .. s + j.
  const std::int64_t n = 5003;
  auto images_of = [](std::int64_t s, auto&& emit) {
    for (std::int64_t j = 0; j < s % 4; ++j) emit(double(j), s, s + j);
  };
  sphcore::detail::ImageList expected;
  for (std::int64_t s = 0; s < n; ++s)
    images_of(s, [&](double shift, std::int64_t a, std::int64_t b) {
      expected.particle.push_back(s);
      expected.shift.push_back(shift);
      expected.first.push_back(a);
      expected.last.push_back(b);
    });
  for (const int threads : {1, 2, 7}) {
    const sphcore::detail::ImageList list = sphcore::detail::list_images(n, threads, images_of);
    REQUIRE(list.size() == expected.size());
    CHECK(list.particle == expected.particle);
    CHECK(list.shift == expected.shift);
    CHECK(list.first == expected.first);
    CHECK(list.last == expected.last);
  }
}
