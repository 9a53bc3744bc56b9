// The lanes of the pair loops (pairs/lanes.hpp): every instruction set this CPU has against the
// portable lanes, operation by operation, and NeighbourSum run on each set against the portable
// set and the brute-force sums, on every path that uses lanes (the line path, groups of queries
// with their own h, h per particle and symmetric), with one and two fields, for 1 and 2 threads.
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "sphcore/interpolate.hpp"

#if defined(__GNUC__) && !defined(__clang__)
// The lambdas below take lanes by value from the dispatched functions they are inlined into.
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

namespace {

using sphcore::Index;
using sphcore::Simd;
namespace lanes = sphcore::lanes;

std::vector<Simd> available_sets() {
  std::vector<Simd> sets;
  for (Simd s : {Simd::portable, Simd::avx2, Simd::avx512})
    if (static_cast<int>(s) <= static_cast<int>(sphcore::detail::simd_available())) sets.push_back(s);
  return sets;
}

// Results of the lanes operations on fixed inputs, to compare one set with another.
struct OpResults {
  std::vector<double> values;
  std::vector<Index> indices;
  std::vector<unsigned> masks;
};

OpResults run_ops(Simd s, const std::vector<double>& a, const std::vector<double>& b, const std::vector<Index>& from) {
  OpResults r;
  lanes::with_lanes(s, [&](auto tag) {
    using L = decltype(tag);
    using V = typename L::V;
    CHECK(L::simd == s);
    for (Index n = 0; n <= 9; ++n) {
      const V x = L::load_n(a.data(), n), y = L::load_n(b.data(), n);
      const lanes::Mask live = lanes::live(n);
      double out[2 * lanes::kWidth];
      for (double& o : out) o = -7;
      L::store_n(out, x, n);
      r.values.insert(r.values.end(), out, out + lanes::kWidth);  // -7 past n
      L::storeu(out, L::add(x, y));
      r.values.insert(r.values.end(), out, out + lanes::kWidth);
      L::storeu(out, L::sub(x, y));
      r.values.insert(r.values.end(), out, out + lanes::kWidth);
      L::storeu(out, L::mul(x, y));
      r.values.insert(r.values.end(), out, out + lanes::kWidth);
      L::storeu(out, L::max(x, y));
      r.values.insert(r.values.end(), out, out + lanes::kWidth);
      L::storeu(out, L::sqrt(L::mul(x, x)));
      r.values.insert(r.values.end(), out, out + lanes::kWidth);
      const lanes::Mask in = L::le(x, y, live);
      r.masks.push_back(in);
      L::storeu(out, L::keep(in, x));
      r.values.insert(r.values.end(), out, out + lanes::kWidth);
      const int k = L::compress_store(out, in, x);
      CHECK(k == lanes::count(in));
      r.values.insert(r.values.end(), out, out + k);
      Index idx[lanes::kWidth];
      CHECK(L::compress_index(idx, in, 1000 * n) == k);
      r.indices.insert(r.indices.end(), idx, idx + k);
      CHECK(L::compress_indices(idx, in, from.data()) == k);
      r.indices.insert(r.indices.end(), idx, idx + k);
      r.values.push_back(L::sum(x));
    }
  });
  return r;
}

TEST_SUITE("lanes") {
  TEST_CASE("SPHCORE_SIMD caps the set: names and bad values") {
    CHECK(sphcore::detail::simd_cap(nullptr) == Simd::avx512);
    CHECK(sphcore::detail::simd_cap("") == Simd::avx512);
    CHECK(sphcore::detail::simd_cap("portable") == Simd::portable);
    CHECK(sphcore::detail::simd_cap("avx2") == Simd::avx2);
    CHECK(sphcore::detail::simd_cap("avx512") == Simd::avx512);
    CHECK_THROWS_WITH_AS(sphcore::detail::simd_cap("sse9"),
                         "SPHCORE_SIMD must be portable, avx2 or avx512 (or unset), got 'sse9'", std::invalid_argument);
    CHECK(static_cast<int>(sphcore::detail::simd_selected()) <= static_cast<int>(sphcore::detail::simd_available()));
    CHECK(std::string(sphcore::vector_loops()) == sphcore::simd_name(sphcore::detail::simd_selected()));
  }

  TEST_CASE("every operation on every set equals the portable one") {
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u(-2.0, 2.0);
    std::vector<double> a(16), b(16);
    std::vector<Index> from(16);
    for (int t = 0; t < 200; ++t) {
      for (int l = 0; l < 16; ++l) {
        a[l] = u(rng);
        b[l] = l % 3 == 0 ? a[l] : u(rng);  // ties: le includes them
        from[l] = Index(rng() % 100000);
      }
      const OpResults portable = run_ops(Simd::portable, a, b, from);
      for (Simd s : available_sets()) {
        CAPTURE(sphcore::simd_name(s));
        const OpResults other = run_ops(s, a, b, from);
        CHECK(other.masks == portable.masks);
        CHECK(other.indices == portable.indices);
        CHECK(other.values == portable.values);  // exact: these operations round once, or not at all
      }
    }
  }

  TEST_CASE("compression stores the selected lanes in order, and only whole lanes after them") {
    const std::array<double, lanes::kWidth> a{1.5, -2.25, 3.125, 4e-300, -5e300, 6.0, 7.75, -8.5};
    for (Simd s : available_sets())
      lanes::with_lanes(s, [&](auto tag) {
        using L = decltype(tag);
        const auto x = L::loadu(a.data());
        for (unsigned m = 0; m < 256; ++m) {
          double out[lanes::kWidth] = {};  // lanes not stored stay zero
          const int k = L::compress_store(out, lanes::Mask(m), x);
          REQUIRE(k == lanes::count(lanes::Mask(m)));
          int j = 0;
          for (int l = 0; l < lanes::kWidth; ++l)
            if ((m >> l) & 1u) CHECK(out[j++] == a[static_cast<std::size_t>(l)]);
          for (int l = k; l < lanes::kWidth; ++l) {  // not stored, or one of the input's lanes
            bool whole = out[l] == 0.0;
            for (double v : a) whole = whole || out[l] == v;
            CHECK_MESSAGE(whole, "set ", int(s), ", mask ", m, ", lane ", l, ": ", out[l]);
          }
        }
      });
  }

  TEST_CASE("floors, int32 indices and polynomials from rows of coefficients agree with the portable ones") {
    std::mt19937_64 rng(13);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    // 64-byte aligned rows of eight coefficients, as the tables keep them
    std::vector<double> storage(8 * 64 + 8);
    double* rows = storage.data();
    while (reinterpret_cast<std::uintptr_t>(rows) % 64) ++rows;
    for (int i = 0; i < 8 * 64; ++i) rows[i] = 2 * u(rng) - 1;
    for (Simd s : available_sets()) {
      CAPTURE(sphcore::simd_name(s));
      lanes::with_lanes(s, [&](auto tag) {
        using L = decltype(tag);
        for (int t = 0; t < 300; ++t) {
          double a[8], f[8], floors[8], values[8][8];
          std::int32_t at[8], stored[8];
          for (int l = 0; l < 8; ++l) {
            a[l] = t % 5 == 0 && l < 3 ? double(l + 60) : 70 * u(rng);  // whole numbers, and past the cap 63
            f[l] = u(rng);
            at[l] = std::int32_t(rng() % 64);
          }
          const auto floor = L::floor_below(L::loadu(a), 63.0);
          L::storeu(floors, floor);
          L::store_index(stored, floor);
          const auto fv = L::loadu(f);
          L::storeu(values[0], L::template polynomial_rows<0>(rows, at, fv));
          L::storeu(values[1], L::template polynomial_rows<1>(rows, at, fv));
          L::storeu(values[3], L::template polynomial_rows<3>(rows, at, fv));
          L::storeu(values[4], L::template polynomial_rows<4>(rows, at, fv));
          L::storeu(values[7], L::template polynomial_rows<7>(rows, at, fv));
          for (int l = 0; l < 8; ++l) {
            CHECK(floors[l] == std::min(std::floor(a[l]), 63.0));
            CHECK(stored[l] == std::int32_t(floors[l]));
            for (int degree : {0, 1, 3, 4, 7}) {
              const double* c = rows + 8 * at[l];
              double p = 0, size = 0;
              for (int i = degree; i >= 0; --i) {
                p = p * f[l] + c[i];
                size = size * f[l] + std::abs(c[i]);
              }
              CHECK(std::abs(values[degree][l] - p) <= 1e-15 * size);
            }
          }
        }
      });
    }
  }

  TEST_CASE("fused multiply-adds and q from r^2 agree with the portable ones to a few units in the last place") {
    std::mt19937_64 rng(9);
    std::uniform_real_distribution<double> u(0.0, 3.0);
    for (Simd s : available_sets()) {
      CAPTURE(sphcore::simd_name(s));
      lanes::with_lanes(s, [&](auto tag) {
        using L = decltype(tag);
        for (int t = 0; t < 500; ++t) {
          double x[8], y[8], z[8], out[8], q[8];
          for (int l = 0; l < 8; ++l) {
            x[l] = u(rng);
            y[l] = u(rng);
            z[l] = t % 7 == 0 && l == 3 ? 0.0 : u(rng) * u(rng);  // r^2 = 0 included
          }
          L::storeu(out, L::fmadd(L::loadu(x), L::loadu(y), L::loadu(z)));
          L::storeu(q, L::q_from_r2(L::loadu(z), L::set1(1.7)));
          for (int l = 0; l < 8; ++l) {
            CHECK(std::abs(out[l] - (x[l] * y[l] + z[l])) <= 4e-16 * (x[l] * y[l] + z[l]));
            CHECK(std::abs(q[l] - std::sqrt(z[l]) * 1.7) <= 1e-15 * std::sqrt(z[l]) * 1.7);
          }
        }
      });
    }
  }
}

// A clustered set in 3D with h over two decades, and query points in and around it.
struct Set {
  sphcore::PointsMatrix<double, 3> x, at;
  Eigen::VectorXd h, V;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> A;
};

Set make_set(int n, int m, bool per_particle) {
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 0.05);
  Set s;
  s.x.resize(n, 3);
  s.at.resize(m, 3);
  s.h.resize(per_particle ? n : 1);
  for (int i = 0; i < n; ++i) {
    const bool clump = i % 4 != 0;
    for (int a = 0; a < 3; ++a) s.x(i, a) = clump ? 0.5 + g(rng) : u(rng);
    if (per_particle) s.h(i) = clump ? 0.08 * std::pow(2.0, -5.0 * u(rng)) : 0.08 * (0.5 + u(rng));
  }
  if (!per_particle) s.h(0) = 0.07;
  for (int i = 0; i < m; ++i)
    for (int a = 0; a < 3; ++a) s.at(i, a) = i % 2 ? 0.5 + 2 * g(rng) : 1.2 * u(rng) - 0.1;
  s.V = Eigen::VectorXd::Constant(n, 1.0 / n);
  s.A.resize(n, 2);
  for (int i = 0; i < n; ++i) {
    s.A(i, 0) = std::cos(5.0 * s.x(i, 0)) + s.x(i, 1);
    s.A(i, 1) = 1.0 + s.x(i, 2) * s.x(i, 2);
  }
  return s;
}

template <class Kernel>
std::vector<double> evaluate_on(Simd simd, const Kernel& k, const Set& s, const sphcore::NeighbourSum<3>& engine,
                                sphcore::SmoothingMode mode, const Eigen::VectorXd& h_query, int fields, int threads,
                                std::vector<double>* kernel_sum = nullptr) {
  const Index m = s.at.rows();
  sphcore::InterpolationRequest request;
  request.smoothing = mode;
  request.threads = threads;
  request.simd = simd;
  std::vector<double> v(m * fields), ks(m);
  sphcore::InterpolationOutput out;
  out.values = v.data();
  out.kernel_sum = ks.data();
  const Eigen::MatrixXd A = s.A.leftCols(fields);
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> Ar = A;
  REQUIRE(engine.evaluate(k, Ar, s.V, s.at, h_query, request, out, [] { return false; }));
  if (kernel_sum) *kernel_sum = ks;
  return v;
}

// The plain sums by brute force (open box), h of the pair as the mode says.
template <class Kernel>
std::vector<double> brute(const Kernel& k, const Set& s, sphcore::SmoothingMode mode, const Eigen::VectorXd& hq,
                          int fields) {
  const Index n = s.x.rows(), m = s.at.rows();
  std::vector<double> v(m * fields, 0.0);
  for (Index i = 0; i < m; ++i) {
    const double hi = hq.size() == 0 ? 0.0 : hq.size() == 1 ? hq(0) : hq(i);
    for (Index j = 0; j < n; ++j) {
      const double hj = s.h.size() == 1 ? s.h(0) : s.h(j);
      const double h = mode == sphcore::SmoothingMode::particle ? hj
                       : mode == sphcore::SmoothingMode::query  ? hi
                                                                : 0.5 * (hi + hj);
      const double r = (s.at.row(i) - s.x.row(j)).norm();
      if (r > double(k.radius()) * h) continue;
      const double w = k.template W<3>(r, h);
      for (int f = 0; f < fields; ++f) v[i * fields + f] += s.V(j) * s.A(j, f) * w;
    }
  }
  return v;
}

double scale(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

template <class Kernel>
void check_all_paths(const Kernel& k) {
  const Set one = make_set(1500, 700, false), own = make_set(1500, 700, true);
  const sphcore::NeighbourSum<3> line_engine(one.x, one.h, double(k.radius()), {});
  const sphcore::NeighbourSum<3> own_engine(own.x, own.h, double(k.radius()), {});
  Eigen::VectorXd per_query(one.at.rows());
  for (Index i = 0; i < per_query.size(); ++i) per_query(i) = i % 3 == 0 ? 0.05 : 0.07;  // runs of equal h: groups
  struct Case {
    const char* name;
    const Set* set;
    const sphcore::NeighbourSum<3>* engine;
    sphcore::SmoothingMode mode;
    Eigen::VectorXd hq;
  };
  const std::vector<Case> cases = {
      {"line (one h)", &one, &line_engine, sphcore::SmoothingMode::query, Eigen::VectorXd::Constant(1, 0.07)},
      {"h per query", &one, &line_engine, sphcore::SmoothingMode::query, per_query},
      {"h per particle", &own, &own_engine, sphcore::SmoothingMode::particle, Eigen::VectorXd(0)},
      {"symmetric", &own, &own_engine, sphcore::SmoothingMode::symmetric, Eigen::VectorXd::Constant(1, 0.03)},
  };
  for (const Case& c : cases) {
    for (int fields : {1, 2}) {
      CAPTURE(c.name);
      CAPTURE(fields);
      const std::vector<double> reference = brute(k, *c.set, c.mode, c.hq, fields);
      std::vector<double> ks_portable;
      const std::vector<double> portable =
          evaluate_on(Simd::portable, k, *c.set, *c.engine, c.mode, c.hq, fields, 1, &ks_portable);
      const double vs = scale(reference);
      REQUIRE(vs > 0);
      for (std::size_t t = 0; t < portable.size(); ++t) CHECK(std::abs(portable[t] - reference[t]) <= 1e-12 * vs);
      for (Simd s : available_sets()) {
        CAPTURE(sphcore::simd_name(s));
        std::vector<double> ks;
        const std::vector<double> v = evaluate_on(s, k, *c.set, *c.engine, c.mode, c.hq, fields, 1, &ks);
        for (std::size_t t = 0; t < v.size(); ++t) CHECK(std::abs(v[t] - portable[t]) <= 1e-14 * vs);
        for (std::size_t t = 0; t < ks.size(); ++t)
          CHECK(std::abs(ks[t] - ks_portable[t]) <= 1e-14 * scale(ks_portable));
        CHECK(evaluate_on(s, k, *c.set, *c.engine, c.mode, c.hq, fields, 2) == v);  // any thread count
      }
    }
  }
}

TEST_SUITE("interpolate") {
  TEST_CASE("every instruction set on every lanes path equals the portable lanes and the brute-force sums") {
    check_all_paths(sphcore::M4<double>{});           // M4 has its own kernel pass on the line path
    check_all_paths(sphcore::Wendland<double, 4>{});  // the kernels' scalar form in lanes
  }
}

}  // namespace
