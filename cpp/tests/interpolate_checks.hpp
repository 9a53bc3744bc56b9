// Shared by the interpolation tests (test_interpolate_1d/2d/3d.cpp, one translation unit per
// dimension so that they compile in parallel): test problems, a brute-force sum over every pair,
// and the checks of NeighbourSum against it for one kernel and one dimension.
#pragma once

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "sphcore/interpolate.hpp"
#include "sphcore/kernels.hpp"

namespace sphcore_test {

template <int D>
struct Problem {
  sphcore::PointsMatrix<double, D> x, at;
  Eigen::VectorXd h, V;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> A;
  sphcore::PeriodicBox<D> box;
};

template <int D>
Problem<D> make_problem(int n, int m, bool per_particle, bool periodic, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Problem<D> p;
  p.x.resize(n, D);
  p.at.resize(m, D);
  for (int i = 0; i < n; ++i)
    for (int a = 0; a < D; ++a) p.x(i, a) = i % 3 ? u(rng) : 0.5 + 0.1 * (u(rng) - 0.5);  // some clustering
  for (int i = 0; i < m; ++i)
    for (int a = 0; a < D; ++a) p.at(i, a) = 1.4 * u(rng) - 0.2;
  // R h_max <= 0.45 for every kernel (R <= 3), so the unit box holds twice the largest support.
  const double h0 = D == 1 ? 0.02 : D == 2 ? 0.06 : 0.1;
  p.h = per_particle ? Eigen::VectorXd(n) : Eigen::VectorXd(1);
  for (int i = 0; i < p.h.size(); ++i) p.h(i) = per_particle ? h0 * (0.5 + u(rng)) : h0;
  p.V = Eigen::VectorXd::Constant(n, 1.0 / n);
  p.A.resize(n, 2);
  for (int i = 0; i < n; ++i) {
    p.A(i, 0) = std::sin(6.0 * p.x(i, 0)) + p.x.row(i).sum();
    p.A(i, 1) = 1.0 + p.x(i, D - 1);
  }
  for (int a = 0; a < D; ++a) p.box.length[a] = periodic ? 1.0 : 0.0;
  return p;
}

// Brute force: values (M by F) and gradients (M by F by D) of the plain sums, with s0 (M); the
// pair's h is the particle's (mode particle), the query's hq (query) or their mean (symmetric).
template <int D, class Kernel>
void brute_force(const Kernel& k, const Problem<D>& p, std::vector<double>& values, std::vector<double>& grads,
                 std::vector<double>& s0, sphcore::SmoothingMode mode = sphcore::SmoothingMode::particle,
                 double hq = 0) {
  const int n = int(p.x.rows()), m = int(p.at.rows()), nf = int(p.A.cols());
  values.assign(m * nf, 0.0);
  grads.assign(m * nf * D, 0.0);
  s0.assign(m, 0.0);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) {
      const double hj = p.h.size() == 1 ? p.h(0) : p.h(j);
      const double h = mode == sphcore::SmoothingMode::particle ? hj
                       : mode == sphcore::SmoothingMode::query  ? hq
                                                                : 0.5 * (hq + hj);
      Eigen::Matrix<double, D, 1> dx = (p.at.row(i) - p.x.row(j)).transpose();
      for (int a = 0; a < D; ++a)
        if (p.box.periodic(a)) dx[a] -= p.box.length[a] * std::round(dx[a] / p.box.length[a]);
      const double r = dx.norm();
      if (r > double(k.radius()) * h) continue;
      const double w = k.template W<D>(r, h);
      const double slope = r > 0 ? k.template dWdr<D>(r, h) / r : 0.0;
      s0[i] += p.V(j) * w;
      for (int f = 0; f < nf; ++f) {
        values[i * nf + f] += p.V(j) * p.A(j, f) * w;
        for (int a = 0; a < D; ++a) grads[(i * nf + f) * D + a] += p.V(j) * p.A(j, f) * slope * dx[a];
      }
    }
}

inline double largest(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

template <int D, class Kernel>
void check_kernel(const Kernel& k, bool per_particle, bool periodic, std::mt19937_64& rng) {
  const Problem<D> p = make_problem<D>(400, 300, per_particle, periodic, rng);
  const sphcore::NeighbourSum<D> engine(p.x, p.h, double(k.radius()), p.box);
  std::vector<double> bv, bg, bs;
  brute_force<D>(k, p, bv, bg, bs);
  const int m = int(p.at.rows()), nf = int(p.A.cols());
  for (int threads : {1, 2}) {
    sphcore::InterpolationRequest request;
    request.gradients = true;
    request.smoothing = sphcore::SmoothingMode::particle;
    request.threads = threads;
    std::vector<double> v(m * nf), g(m * nf * D), ks(m);
    sphcore::InterpolationOutput out;
    out.values = v.data();
    out.gradients = g.data();
    out.kernel_sum = ks.data();
    const Eigen::VectorXd none(0);
    REQUIRE(engine.evaluate(k, p.A, p.V, p.at, none, request, out, [] { return false; }));
    const double vs = largest(bv), gs = largest(bg);
    for (int t = 0; t < m * nf; ++t) CHECK(std::abs(v[t] - bv[t]) <= 1e-12 * vs);
    for (int t = 0; t < m * nf * D; ++t) CHECK(std::abs(g[t] - bg[t]) <= 1e-12 * gs);
    for (int t = 0; t < m; ++t) CHECK(std::abs(ks[t] - bs[t]) <= 1e-12 * largest(bs));
  }
}

// A clustered set whose smoothing lengths span two decades (h ~ density^(-1/D) as in SPH data:
// small in the clump, large outside), and one particle with an h of a quarter of the box: the
// search then has several levels.
template <int D>
Problem<D> clustered_problem(int n, int m, bool periodic, std::mt19937_64& rng) {
  Problem<D> p = make_problem<D>(n, m, true, periodic, rng);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 0.02);
  const double h0 = D == 1 ? 0.02 : D == 2 ? 0.06 : 0.1;
  for (int i = 0; i < n; ++i) {
    const bool clump = i % 5 != 0;
    for (int a = 0; a < D; ++a) {
      double v = clump ? 0.5 + g(rng) : u(rng);
      p.x(i, a) = v - std::floor(v);
    }
    p.h(i) = clump ? h0 * std::pow(2.0, -7.0 * u(rng)) : h0 * (0.5 + 0.5 * u(rng));
  }
  p.h(0) = 0.15;
  for (int i = 0; i < m; ++i)
    for (int a = 0; a < D; ++a) p.at(i, a) = i % 2 ? 0.5 + 3 * g(rng) : 1.4 * u(rng) - 0.2;
  return p;
}

template <int D, class Kernel>
void check_levels(const Kernel& k, bool periodic, std::mt19937_64& rng) {
  const Problem<D> p = clustered_problem<D>(600, 300, periodic, rng);
  const sphcore::NeighbourSum<D> engine(p.x, p.h, double(k.radius()), p.box);
  CHECK(engine.search().levels() >= 5);
  const int m = int(p.at.rows()), nf = int(p.A.cols());
  const double hq = 0.03;
  for (auto mode :
       {sphcore::SmoothingMode::particle, sphcore::SmoothingMode::symmetric, sphcore::SmoothingMode::query}) {
    std::vector<double> bv, bg, bs;
    brute_force<D>(k, p, bv, bg, bs, mode, hq);
    for (bool gradients : {false, true}) {
      CAPTURE(int(mode));
      CAPTURE(gradients);
      std::vector<double> first;
      for (int threads : {1, 2}) {
        sphcore::InterpolationRequest request;
        request.gradients = gradients;
        request.smoothing = mode;
        request.threads = threads;
        std::vector<double> v(m * nf), g(m * nf * D), ks(m);
        sphcore::InterpolationOutput out;
        out.values = v.data();
        if (gradients) out.gradients = g.data();
        out.kernel_sum = ks.data();
        const Eigen::VectorXd h_query = Eigen::VectorXd::Constant(1, hq);
        REQUIRE(engine.evaluate(k, p.A, p.V, p.at, h_query, request, out, [] { return false; }));
        const double vs = largest(bv), gs = largest(bg);
        for (int t = 0; t < m * nf; ++t) CHECK(std::abs(v[t] - bv[t]) <= 1e-12 * vs);
        if (gradients)
          for (int t = 0; t < m * nf * D; ++t) CHECK(std::abs(g[t] - bg[t]) <= 1e-12 * gs);
        for (int t = 0; t < m; ++t) CHECK(std::abs(ks[t] - bs[t]) <= 1e-12 * largest(bs));
        if (threads == 1)
          first = v;
        else
          CHECK(first == v);  // bit-identical for any thread count
      }
    }
  }
}

// Runs f on a default-constructed kernel of each type, in order. The engine's code is one template
// over the kernel, so these stand for the registry: M4 (its own pass in registers), a Wendland
// (the generic pass), two kernels of radius 3 (Gaussian, M6) and the paper's Lorentzian. Each
// kernel instantiates the whole engine once per dimension and instruction set, which is what these
// tests' compile time is made of; the Python suite runs every kernel of the registry through the
// same engine against a NumPy brute force.
template <class... Kernels, class F>
void for_each_kernel(F&& f) {
  (f(Kernels{}), ...);
}

// Every check of one dimension: each kernel of for_each_kernel's list against the brute-force
// sums (one h and h per particle, open and periodic), and the several-level checks.
template <int D>
void check_dimension(std::mt19937_64::result_type seed) {
  std::mt19937_64 rng(seed);
  SUBCASE("values, gradients and kernel sums equal the brute-force sums") {
    for_each_kernel<sphcore::M4<double>, sphcore::Wendland<double, 4>, sphcore::Lorentzian<double>,
                    sphcore::Gaussian<double>, sphcore::M6<double>>([&](const auto& k) {
      for (bool per_particle : {false, true})
        for (bool periodic : {false, true}) {
          const std::string name = k.name;
          CAPTURE(name);
          CAPTURE(per_particle);
          CAPTURE(periodic);
          check_kernel<D>(k, per_particle, periodic, rng);
        }
    });
  }
  SUBCASE("h spread over two decades (several search levels): every mode equals the brute-force sums") {
    for_each_kernel<sphcore::M4<double>, sphcore::Wendland<double, 4>, sphcore::Gaussian<double>>([&](const auto& k) {
      for (bool periodic : {false, true}) {
        const std::string name = k.name;
        CAPTURE(name);
        CAPTURE(periodic);
        check_levels<D>(k, periodic, rng);
      }
    });
  }
}

}  // namespace sphcore_test
