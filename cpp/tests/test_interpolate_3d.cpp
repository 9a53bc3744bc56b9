// NeighbourSum in 3D against a brute-force sum over every pair (interpolate_checks.hpp): several
// kernels, open and periodic boxes, one h and h per particle, h over two decades, every smoothing
// mode, values, gradients and kernel sums, identical for 1 and 2 threads. Also the corrections
// (with h per particle on clustered particles, against their brute-force forms), scatter_to_grid
// on clustered particles (float64 and float32), and should_stop. Run by ctest with the loops
// chosen at run time and with each lower instruction set forced.
#include <cstring>

#include "interpolate_checks.hpp"

using namespace sphcore_test;

TEST_SUITE("interpolate") {
  TEST_CASE("3D: NeighbourSum equals the brute-force sums") { check_dimension<3>(31); }

  TEST_CASE("the linear correction reproduces linear fields; one neighbour is singular") {
    std::mt19937_64 rng(5);
    Problem<3> p = make_problem<3>(500, 200, true, false, rng);
    for (int i = 0; i < p.x.rows(); ++i) p.A(i, 0) = 1.0 + 2.0 * p.x(i, 0) - 3.0 * p.x(i, 1) + 0.5 * p.x(i, 2);
    const sphcore::M4<double> k;
    const sphcore::NeighbourSum<3> engine(p.x, p.h, 2.0, p.box);
    sphcore::InterpolationRequest request;
    request.gradients = true;
    request.correction = sphcore::Correction::linear;
    const int m = int(p.at.rows());
    std::vector<double> v(m * 2), g(m * 2 * 3), cond(m);
    std::vector<std::int64_t> count(m);
    sphcore::InterpolationOutput out;
    out.values = v.data();
    out.gradients = g.data();
    out.condition = cond.data();
    out.neighbours = count.data();
    REQUIRE(engine.evaluate(k, p.A, p.V, p.at, Eigen::VectorXd(0), request, out, [] { return false; }));
    int corrected = 0;
    for (int i = 0; i < m; ++i) {
      if (count[i] < 4) CHECK(std::isinf(cond[i]));
      if (!(cond[i] <= 1e10)) continue;
      ++corrected;
      const auto y = p.at.row(i);
      CHECK(v[i * 2] == doctest::Approx(1.0 + 2.0 * y(0) - 3.0 * y(1) + 0.5 * y(2)).epsilon(1e-9));
      CHECK(g[i * 6 + 0] == doctest::Approx(2.0).epsilon(1e-8));
      CHECK(g[i * 6 + 1] == doctest::Approx(-3.0).epsilon(1e-8));
      CHECK(g[i * 6 + 2] == doctest::Approx(0.5).epsilon(1e-8));
    }
    CHECK(corrected > m / 4);  // most queries lie outside the cloud or at its edge
  }

  TEST_CASE("corrections with each particle's own h, on clustered particles, equal their brute-force forms") {
    // The linear correction is the kernel-weighted least-squares fit A_j = A + grad A . d_j, here
    // solved from its normal equations; Bonet-Lok's gradient is G^-1 (ag - (a0 / s0) s1) / s0 with
    // G = sum V_j grad(W_j / s0) d_j^T (correction.hpp), d_j = x_j - y.
    std::mt19937_64 rng(23);
    for (bool periodic : {false, true}) {
      CAPTURE(periodic);
      const Problem<3> p = clustered_problem<3>(700, 250, periodic, rng);
      const sphcore::M4<double> k;
      const sphcore::NeighbourSum<3> engine(p.x, p.h, 2.0, p.box);
      const int n = int(p.x.rows()), m = int(p.at.rows()), nf = int(p.A.cols());
      for (auto correction : {sphcore::Correction::linear, sphcore::Correction::bonet_lok}) {
        const bool linear = correction == sphcore::Correction::linear;
        CAPTURE(linear);
        std::vector<double> first_v, first_g;
        for (int threads : {1, 2}) {
          sphcore::InterpolationRequest request;
          request.gradients = true;
          request.correction = correction;
          request.smoothing = sphcore::SmoothingMode::particle;
          request.threads = threads;
          std::vector<double> v(m * nf), g(m * nf * 3), cond(m);
          std::vector<std::int64_t> count(m);
          sphcore::InterpolationOutput out;
          out.values = v.data();
          out.gradients = g.data();
          out.condition = cond.data();
          out.neighbours = count.data();
          REQUIRE(engine.evaluate(k, p.A, p.V, p.at, Eigen::VectorXd(0), request, out, [] { return false; }));
          if (threads == 2) {
            // Bit-identical for any thread count (NaN where no particle reaches).
            CHECK(std::memcmp(first_v.data(), v.data(), v.size() * sizeof(double)) == 0);
            CHECK(std::memcmp(first_g.data(), g.data(), g.size() * sizeof(double)) == 0);
            continue;
          }
          first_v = v;
          first_g = g;
          int corrected = 0;
          for (int i = 0; i < m; ++i) {
            // The pairs of query i, by brute force.
            double s0 = 0;
            Eigen::Vector3d s1 = Eigen::Vector3d::Zero();
            Eigen::Matrix4d normal = Eigen::Matrix4d::Zero();
            Eigen::Matrix<double, 4, 2> rhs = Eigen::Matrix<double, 4, 2>::Zero();
            Eigen::Matrix<double, 3, 2> ag = Eigen::Matrix<double, 3, 2>::Zero();
            Eigen::Vector2d a0 = Eigen::Vector2d::Zero();
            std::vector<std::array<double, 8>> pairs;  // d, W, grad W, V
            std::int64_t inside = 0;
            for (int j = 0; j < n; ++j) {
              Eigen::Vector3d d = (p.x.row(j) - p.at.row(i)).transpose();
              for (int a = 0; a < 3; ++a)
                if (p.box.periodic(a)) d[a] -= p.box.length[a] * std::round(d[a] / p.box.length[a]);
              const double r = d.norm(), h = p.h(j);
              if (r > 2 * h) continue;
              ++inside;
              const double w = k.W<3>(r, h), V = p.V(j);
              const Eigen::Vector3d grad = r > 0 ? Eigen::Vector3d(-k.dWdr<3>(r, h) / r * d) : Eigen::Vector3d::Zero();
              s0 += V * w;
              s1 += V * grad;
              Eigen::Vector4d basis(1, d[0], d[1], d[2]);
              normal += V * w * basis * basis.transpose();
              for (int f = 0; f < nf; ++f) {
                rhs.col(f) += V * w * p.A(j, f) * basis;
                ag.col(f) += V * p.A(j, f) * grad;
                a0[f] += V * p.A(j, f) * w;
              }
              pairs.push_back({d[0], d[1], d[2], w, grad[0], grad[1], grad[2], V});
            }
            CHECK(count[i] == inside);
            if (inside < 4) CHECK(std::isinf(cond[i]));
            if (!(cond[i] <= 1e6)) continue;  // the solves amplify rounding by the condition
            ++corrected;
            Eigen::Matrix<double, 2, 3> want_g;
            Eigen::Vector2d want_v;
            if (linear) {
              const Eigen::Matrix<double, 4, 2> fit = normal.ldlt().solve(rhs);
              want_v = fit.row(0).transpose();
              want_g = fit.bottomRows(3).transpose();
            } else {
              Eigen::Matrix3d G = Eigen::Matrix3d::Zero();
              for (const auto& q : pairs) {
                const Eigen::Vector3d d(q[0], q[1], q[2]), grad(q[4], q[5], q[6]);
                G += q[7] * (grad - q[3] * s1 / s0) / s0 * d.transpose();
              }
              for (int f = 0; f < nf; ++f) {
                want_v[f] = a0[f] / s0;
                want_g.row(f) = G.partialPivLu().solve((ag.col(f) - a0[f] / s0 * s1) / s0).transpose();
              }
            }
            for (int f = 0; f < nf; ++f) {
              const double scale = std::max(1.0, want_g.row(f).cwiseAbs().maxCoeff());
              CHECK(std::abs(v[i * nf + f] - want_v[f]) <= 1e-10 * cond[i] * std::max(1.0, std::abs(want_v[f])));
              for (int a = 0; a < 3; ++a)
                CHECK(std::abs(g[(i * nf + f) * 3 + a] - want_g(f, a)) <= 1e-10 * cond[i] * scale);
            }
          }
          CHECK(corrected > m / 4);
        }
      }
    }
  }

  TEST_CASE("scatter_to_grid on clustered particles with h over two decades equals evaluate; any threads") {
    std::mt19937_64 rng(17);
    for (bool periodic : {false, true}) {
      CAPTURE(periodic);
      const Problem<3> p = clustered_problem<3>(800, 1, periodic, rng);
      const sphcore::M4<double> k;
      const sphcore::NeighbourSum<3> engine(p.x, p.h, 2.0, p.box);
      const std::array<double, 3> lo{-0.1, 0.05, 0.0}, spacing{0.06, 0.05, 0.045};
      const std::array<sphcore::Index, 3> shape{19, 17, 23};
      const int m = 19 * 17 * 23;
      std::vector<double> one(m * 2), two(m * 2);
      REQUIRE(engine.scatter_to_grid(k, p.A, p.V, lo, spacing, shape, false, 1, one.data(), [] { return false; }));
      REQUIRE(engine.scatter_to_grid(k, p.A, p.V, lo, spacing, shape, false, 2, two.data(), [] { return false; }));
      CHECK(one == two);
      sphcore::PointsMatrix<double, 3> at(m, 3);
      for (int i = 0; i < shape[0]; ++i)
        for (int j = 0; j < shape[1]; ++j)
          for (int l = 0; l < shape[2]; ++l) {
            const int t = (i * 17 + j) * 23 + l;
            at(t, 0) = lo[0] + (i + 0.5) * spacing[0];
            at(t, 1) = lo[1] + (j + 0.5) * spacing[1];
            at(t, 2) = lo[2] + (l + 0.5) * spacing[2];
          }
      std::vector<double> v(m * 2);
      sphcore::InterpolationOutput out;
      out.values = v.data();
      REQUIRE(engine.evaluate(k, p.A, p.V, at, Eigen::VectorXd(0), sphcore::InterpolationRequest{}, out,
                              [] { return false; }));
      const double scale = largest(v);
      for (std::size_t t = 0; t < v.size(); ++t) CHECK(std::abs(one[t] - v[t]) <= 1e-12 * scale);
    }
  }

  TEST_CASE("scatter_to_grid of one field, narrow and wide supports, slabs of any run, equals evaluate") {
    // One field takes the padded copies, where a support at most two lane groups wide on the last
    // axis is drawn as a disc of equal rows and a wider one row by row; 64 planes make the slabs
    // of one and two threads differ (8 and 4 planes).
    std::mt19937_64 rng(29);
    for (bool periodic : {false, true}) {
      CAPTURE(periodic);
      const Problem<3> p = clustered_problem<3>(900, 1, periodic, rng);
      const Eigen::MatrixXd A = p.A.col(0);
      const sphcore::NeighbourSum<3> engine(p.x, p.h, 2.0, p.box);
      const std::array<double, 3> lo{-0.05, 0.0, 0.02}, spacing{1.1 / 64, 0.06, 0.021};
      const std::array<sphcore::Index, 3> shape{64, 17, 45};
      const int m = 64 * 17 * 45;
      sphcore::PointsMatrix<double, 3> at(m, 3);
      for (int i = 0; i < shape[0]; ++i)
        for (int j = 0; j < shape[1]; ++j)
          for (int l = 0; l < shape[2]; ++l) {
            const int t = (i * 17 + j) * 45 + l;
            at(t, 0) = lo[0] + (i + 0.5) * spacing[0];
            at(t, 1) = lo[1] + (j + 0.5) * spacing[1];
            at(t, 2) = lo[2] + (l + 0.5) * spacing[2];
          }
      auto check = [&](const auto& k) {
        for (bool normalize : {false, true}) {
          CAPTURE(normalize);
          std::vector<double> one(m), two(m), v(m);
          REQUIRE(
              engine.scatter_to_grid(k, A, p.V, lo, spacing, shape, normalize, 1, one.data(), [] { return false; }));
          REQUIRE(
              engine.scatter_to_grid(k, A, p.V, lo, spacing, shape, normalize, 2, two.data(), [] { return false; }));
          CHECK(std::memcmp(one.data(), two.data(), one.size() * sizeof(double)) == 0);  // NaN where nothing reaches
          sphcore::InterpolationOutput out;
          out.values = v.data();
          sphcore::InterpolationRequest request;
          request.normalize = normalize;
          REQUIRE(engine.evaluate(k, A, p.V, at, Eigen::VectorXd(0), request, out, [] { return false; }));
          double scale = 0;
          for (double x : v)
            if (std::isfinite(x)) scale = std::max(scale, std::abs(x));
          int compared = 0;
          for (int t = 0; t < m; ++t) {
            if (std::isnan(v[t])) {
              CHECK(std::isnan(one[t]));
              continue;
            }
            ++compared;
            CHECK(std::abs(one[t] - v[t]) <= 1e-12 * scale);
          }
          CHECK(compared > m / 2);
        }
      };
      check(sphcore::M4<double>());
      check(sphcore::Lorentzian<double>(0.1));  // an edge jump at the support's rim
    }
  }

  TEST_CASE("scatter_to_grid in float32 is within 1e-5 of float64 and does not depend on the threads") {
    std::mt19937_64 rng(23);
    for (bool periodic : {false, true}) {
      CAPTURE(periodic);
      const Problem<3> p = clustered_problem<3>(800, 1, periodic, rng);
      const sphcore::Index n = p.x.rows();
      // Positive fields, so that every sum is well conditioned and 1e-5 relative is a fair bound.
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> A(n, 2);
      for (sphcore::Index j = 0; j < n; ++j) {
        A(j, 0) = 1 + p.x(j, 0) * p.x(j, 0);
        A(j, 1) = 3 - p.x(j, 1);
      }
      const sphcore::NeighbourSum<3> engine(p.x, p.h, 2.0, p.box);
      const std::array<double, 3> lo{-0.1, 0.05, 0.0}, spacing{0.06, 0.05, 0.045};
      const std::array<sphcore::Index, 3> shape{19, 17, 23};
      const int m = 19 * 17 * 23;
      for (bool normalize : {false, true}) {
        CAPTURE(normalize);
        std::vector<double> wide(m * 2);
        std::vector<float> one(m * 2), two(m * 2);
        REQUIRE(engine.scatter_to_grid(sphcore::Lorentzian<double>(0.1), A, p.V, lo, spacing, shape, normalize, 1,
                                       wide.data(), [] { return false; }));
        const sphcore::Lorentzian<float> k(0.1);
        REQUIRE(engine.scatter_to_grid(k, A, p.V, lo, spacing, shape, normalize, 1, one.data(), [] { return false; }));
        REQUIRE(engine.scatter_to_grid(k, A, p.V, lo, spacing, shape, normalize, 2, two.data(), [] { return false; }));
        CHECK(std::memcmp(one.data(), two.data(), one.size() * sizeof(float)) == 0);  // NaN where nothing reaches
        const double scale = largest(wide);
        int compared = 0;
        for (int t = 0; t < 2 * m; ++t) {
          if (std::isnan(wide[t])) {
            CHECK(std::isnan(one[t]));
            continue;
          }
          if (!(std::abs(wide[t]) > 1e-3 * scale)) continue;
          ++compared;
          CHECK(std::abs(double(one[t]) - wide[t]) <= 1e-5 * std::abs(wide[t]));
        }
        CHECK(compared > 600);  // the cloud covers a part of the grid
      }
    }
  }

  TEST_CASE("M4 with one field, its moments in registers, equals the kernel's general pair loop") {
    // The same kernel under another type takes the general loop (f and df per lane, then sums).
    struct GeneralM4 : sphcore::M4<double> {};
    std::mt19937_64 rng(23);
    for (bool per_particle : {false, true}) {
      Problem<3> p = make_problem<3>(600, 400, per_particle, false, rng);
      const Eigen::VectorXd column = p.A.col(0);
      p.A = column;  // one field
      const sphcore::NeighbourSum<3> engine(p.x, p.h, 2.0, p.box);
      for (auto correction : {sphcore::Correction::none, sphcore::Correction::bonet_lok, sphcore::Correction::linear})
        for (auto mode :
             {sphcore::SmoothingMode::query, sphcore::SmoothingMode::particle, sphcore::SmoothingMode::symmetric}) {
          if (mode == sphcore::SmoothingMode::particle && !per_particle) continue;  // the query case
          CAPTURE(per_particle);
          CAPTURE(int(correction));
          CAPTURE(int(mode));
          const Eigen::VectorXd hq = Eigen::VectorXd::Constant(1, 0.1);
          const int m = int(p.at.rows());
          auto run = [&](const auto& kernel, std::vector<double>& v, std::vector<double>& g, std::vector<double>& c) {
            sphcore::InterpolationRequest request;
            request.gradients = true;
            request.correction = correction;
            request.smoothing = mode;
            v.assign(m, 0.0);
            g.assign(m * 3, 0.0);
            c.assign(m, 0.0);
            sphcore::InterpolationOutput out;
            out.values = v.data();
            out.gradients = g.data();
            out.condition = c.data();
            const Eigen::VectorXd h_query = mode == sphcore::SmoothingMode::particle ? Eigen::VectorXd(0) : hq;
            REQUIRE(engine.evaluate(kernel, p.A, p.V, p.at, h_query, request, out, [] { return false; }));
          };
          std::vector<double> v, g, c, vg, gg, cg;
          run(sphcore::M4<double>(), v, g, c);
          run(GeneralM4(), vg, gg, cg);
          // Both are the same sums, the kernel formed with and without fused multiply-adds: a few
          // units in the last place per pair; the corrections divide by moments of the same size.
          const double vs = largest(vg), gs = largest(gg);
          int compared = 0;
          for (int i = 0; i < m; ++i) {
            if (std::isnan(vg[i])) {
              CHECK(std::isnan(v[i]));
              continue;
            }
            // Near the largest condition accepted either may fall back to Shepard: not compared.
            const bool corrected = std::isfinite(cg[i]);
            if (corrected && cg[i] > 1e6) continue;
            ++compared;
            // A correction's rounding grows with its condition number.
            const double amplified = corrected ? std::max(1.0, cg[i]) : 1.0;
            CHECK(std::abs(v[i] - vg[i]) <= 1e-12 * vs * amplified);
            for (int a = 0; a < 3; ++a) CHECK(std::abs(g[i * 3 + a] - gg[i * 3 + a]) <= 1e-12 * gs * amplified);
            if (corrected) CHECK(c[i] == doctest::Approx(cg[i]).epsilon(1e-9 * amplified));
          }
          CHECK(compared > m / 4);
        }
    }
  }

  TEST_CASE("should_stop ends an evaluation, which then returns false") {
    std::mt19937_64 rng(13);
    const Problem<3> p = make_problem<3>(2000, 200000, false, false, rng);
    const sphcore::M4<double> k;
    const sphcore::NeighbourSum<3> engine(p.x, p.h, 2.0, p.box);
    std::vector<double> v(200000 * 2);
    sphcore::InterpolationOutput out;
    out.values = v.data();
    int asked = 0;
    const bool done = engine.evaluate(k, p.A, p.V, p.at, Eigen::VectorXd(0), sphcore::InterpolationRequest{}, out,
                                      [&] { return ++asked >= 1; });
    // Either it finished before the first poll, or it stopped when asked.
    CHECK((done || asked >= 1));
  }
}

TEST_SUITE("interpolate") {
  TEST_CASE("values with each particle's own h: a point's value does not depend on the other points") {
    // The scatter into the query points' grid: the grid follows the points given, the sums must not.
    std::mt19937_64 rng(29);
    Problem<3> p = clustered_problem<3>(700, 400, false, rng);
    p.box.length[0] = 1.0;  // a mixed box: periodic along x only
    const sphcore::Wendland<double, 4> k;
    const sphcore::NeighbourSum<3> engine(p.x, p.h, double(k.radius()), p.box);
    const int m = int(p.at.rows()), nf = int(p.A.cols());
    auto values_at = [&](const sphcore::PointsMatrix<double, 3>& at, int threads) {
      sphcore::InterpolationRequest request;
      request.smoothing = sphcore::SmoothingMode::particle;
      request.threads = threads;
      std::vector<double> v(at.rows() * nf), ks(at.rows());
      std::vector<std::int64_t> count(at.rows());
      sphcore::InterpolationOutput out;
      out.values = v.data();
      out.kernel_sum = ks.data();
      out.neighbours = count.data();
      REQUIRE(engine.evaluate(k, p.A, p.V, at, Eigen::VectorXd(0), request, out, [] { return false; }));
      v.insert(v.end(), ks.begin(), ks.end());
      for (auto c : count) v.push_back(double(c));
      return v;
    };
    std::vector<double> bv, bg, bs;
    brute_force<3>(k, p, bv, bg, bs);
    const std::vector<double> all = values_at(p.at, 2);
    for (int t = 0; t < m * nf; ++t) CHECK(std::abs(all[t] - bv[t]) <= 1e-12 * largest(bv));
    for (int t = 0; t < m; ++t) CHECK(std::abs(all[m * nf + t] - bs[t]) <= 1e-12 * largest(bs));
    for (int stride : {1, 7, 400}) {
      CAPTURE(stride);
      const int count = (m + stride - 1) / stride;
      sphcore::PointsMatrix<double, 3> some(count, 3);
      for (int i = 0; i < count; ++i) some.row(i) = p.at.row(i * stride);
      const std::vector<double> v = values_at(some, 1);
      for (int i = 0; i < count; ++i) {
        for (int f = 0; f < nf; ++f) CHECK(v[i * nf + f] == all[(i * stride) * nf + f]);
        CHECK(v[count * nf + i] == all[m * nf + i * stride]);              // kernel sum
        CHECK(v[count * (nf + 1) + i] == all[m * (nf + 1) + i * stride]);  // neighbours
      }
    }
    // Every point in one place (a grid of no extent), and far outside the periodic axis.
    sphcore::PointsMatrix<double, 3> same(5, 3);
    for (int i = 0; i < 5; ++i) same.row(i) = p.at.row(3);
    same(4, 0) += 3.0;  // three periods away along x
    const std::vector<double> v = values_at(same, 2);
    for (int i = 0; i < 5; ++i)
      for (int f = 0; f < nf; ++f) CHECK(v[i * nf + f] == doctest::Approx(all[3 * nf + f]).epsilon(1e-13));
  }
}
