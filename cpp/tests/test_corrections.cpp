// The corrections' centred moments (correction.hpp): neighbours at one point give exactly zero
// moments, the moments do not depend on the volumes' scale, and the linear fit's covariance and
// field moments reproduce a linear field; the closed-form smallest eigenvalue agrees with the
// Jacobi rotations, degenerate spectra included.
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>
#include <vector>

#include "sphcore/correction.hpp"

namespace {

using P = sphcore::Vector<double, 2>;

struct Pair {
  P d;
  double w, V;
  P g;
  double A;
};

sphcore::PairRecords<2> records(const std::vector<Pair>& pairs, double volume_scale, double& s0, P& s1) {
  sphcore::PairRecords<2> r;
  r.start(1);
  s0 = 0;
  s1.setZero();
  for (const auto& p : pairs) {
    const double V = p.V * volume_scale;
    const double VA = V * p.A;
    r.add(p.d, p.w, p.g, V, &VA);
    s0 += V * p.w;
    s1 += V * p.g;
  }
  return r;
}

std::vector<Pair> random_pairs(int n, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0), pos(0.1, 1.0);
  std::vector<Pair> pairs;
  for (int j = 0; j < n; ++j) {
    const P d(u(rng), u(rng));
    const double w = pos(rng);
    pairs.push_back({d, w, pos(rng), P(-w * d), 2.0 + 3.0 * d[0] - 1.5 * d[1]});
  }
  return pairs;
}

}  // namespace

TEST_CASE("neighbours at one point have exactly zero centred moments") {
  std::vector<Pair> pairs;
  for (int j = 0; j < 5; ++j) pairs.push_back({P(0.3, -0.7), 0.5 + 0.1 * j, 1.0, P(-0.1, 0.2), double(j)});
  double s0;
  P s1;
  const auto r = records(pairs, 1.0, s0, s1);
  double field[2];
  const auto c = sphcore::centred_moments<2>(r, s0, s1, true, field);
  const auto bl = sphcore::centred_moments<2>(r, s0, s1, false, field);
  CHECK(c.covariance.norm() == 0.0);
  CHECK(bl.bonet_lok.norm() == 0.0);
  CHECK(bl.bonet_lok_size == 0.0);
  for (const auto& m : {c, bl}) {
    CHECK(m.centroid[0] == 0.3);
    CHECK(m.centroid[1] == -0.7);
  }
}

TEST_CASE("centred moments do not depend on the volumes' scale") {
  std::mt19937_64 rng(7);
  const auto pairs = random_pairs(20, rng);
  double s0, t0, f1[2], f2[2];
  P s1, t1;
  const auto ra = records(pairs, 1.0, s0, s1);
  const auto rb = records(pairs, 1e-200, t0, t1);
  const auto a = sphcore::centred_moments<2>(ra, s0, s1, true, f1);
  const auto b = sphcore::centred_moments<2>(rb, t0, t1, true, f2);
  CHECK((a.covariance - b.covariance).norm() <= 1e-14 * a.covariance.norm());
  const auto abl = sphcore::centred_moments<2>(ra, s0, s1, false, f1);
  const auto bbl = sphcore::centred_moments<2>(rb, t0, t1, false, f2);
  CHECK((abl.bonet_lok - bbl.bonet_lok).norm() <= 1e-14 * abl.bonet_lok.norm());
  CHECK((a.centroid - b.centroid).norm() <= 1e-14);
  CHECK(std::abs(f1[0] - f2[0]) <= 1e-14 * std::abs(f1[0]));
}

TEST_CASE("the centred linear fit reproduces a linear field") {
  std::mt19937_64 rng(11);
  const auto pairs = random_pairs(12, rng);
  double s0, field[2];
  P s1;
  const auto r = records(pairs, 1.0, s0, s1);
  const auto c = sphcore::centred_moments<2>(r, s0, s1, true, field);
  // A_j = 2 + 3 d_x - 1.5 d_y: the gradient C^-1 b, and the value at the query (d = 0).
  const P g = c.covariance.ldlt().solve(P(field[0], field[1]));
  CHECK(g[0] == doctest::Approx(3.0).epsilon(1e-12));
  CHECK(g[1] == doctest::Approx(-1.5).epsilon(1e-12));
  double a0 = 0;
  for (const auto& p : pairs) a0 += p.V * p.w * p.A;
  CHECK(a0 / s0 - g.dot(c.centroid) == doctest::Approx(2.0).epsilon(1e-12));
}

namespace {

// Q diag(lambda) Q^T for a random rotation Q.
template <int N>
Eigen::Matrix<double, N, N> with_spectrum(const Eigen::Matrix<double, N, 1>& lambda, std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  Eigen::Matrix<double, N, N> X;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) X(i, j) = g(rng);
  const Eigen::HouseholderQR<Eigen::Matrix<double, N, N>> qr(X);
  const Eigen::Matrix<double, N, N> Q = qr.householderQ();
  const Eigen::Matrix<double, N, N> A = Q * lambda.asDiagonal() * Q.transpose();
  return 0.5 * (A + A.transpose());
}

template <int N>
void check_spectra(const std::vector<Eigen::Matrix<double, N, 1>>& spectra) {
  std::mt19937_64 rng(3);
  for (const auto& lambda : spectra)
    for (int trial = 0; trial < 200; ++trial) {
      const Eigen::Matrix<double, N, N> A = with_spectrum<N>(lambda, rng);
      const double scale = lambda.cwiseAbs().maxCoeff();
      const double fast = sphcore::smallest_eigenvalue<N>(A);
      const double jacobi = sphcore::symmetric_eigenvalues<N>(A)(0);
      INFO("spectrum ", lambda.transpose(), " trial ", trial);
      CHECK(std::abs(fast - jacobi) <= 1e-14 * scale);
      CHECK(std::abs(fast - lambda.minCoeff()) <= 1e-14 * scale);
    }
}

}  // namespace

TEST_CASE("the smallest eigenvalue in closed form, degenerate spectra included") {
  using V2 = Eigen::Vector2d;
  using V3 = Eigen::Vector3d;
  check_spectra<2>({V2(0.3, 0.7), V2(0.5, 0.5), V2(0, 1), V2(1e-9, 1), V2(0, 0)});
  check_spectra<3>({V3(0.2, 0.3, 0.5), V3(1.0 / 3, 1.0 / 3, 1.0 / 3), V3(0, 0, 1), V3(1e-7, 1e-7, 1), V3(0, 0.5, 0.5),
                    V3(1e-6, 0.5, 0.5), V3(0.25, 0.25, 0.5), V3(0.4, 0.4, 0.2), V3(0, 1e-3, 1),
                    V3(0.1, 0.1 + 1e-9, 0.8)});
  CHECK(sphcore::smallest_eigenvalue<1>(Eigen::Matrix<double, 1, 1>(0.25)) == 0.25);
  CHECK(sphcore::smallest_eigenvalue<3>(Eigen::Matrix3d::Identity() / 3) == doctest::Approx(1.0 / 3).epsilon(1e-15));
}
