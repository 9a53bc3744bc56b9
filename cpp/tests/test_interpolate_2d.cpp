// NeighbourSum in 2D against a brute-force sum over every pair (interpolate_checks.hpp): several
// kernels, open and periodic boxes, one h and h per particle, h over two decades, every smoothing
// mode, values, gradients and kernel sums, identical for 1 and 2 threads. Also scatter_to_grid against
// evaluate, and query points far outside a periodic box. Run by ctest with the loops chosen at run
// time and with each lower instruction set forced.
#include "interpolate_checks.hpp"

using namespace sphcore_test;

TEST_SUITE("interpolate") {
  TEST_CASE("2D: NeighbourSum equals the brute-force sums") { check_dimension<2>(21); }

  TEST_CASE("scatter_to_grid equals evaluate at the grid points") {
    std::mt19937_64 rng(9);
    const Problem<2> p = make_problem<2>(300, 1, true, true, rng);
    const sphcore::Wendland<double, 2> k;
    const sphcore::NeighbourSum<2> engine(p.x, p.h, 2.0, p.box);
    const std::array<double, 2> lo{-0.3, 0.1}, spacing{0.07, 0.05};
    const std::array<sphcore::Index, 2> shape{23, 17};
    std::vector<double> grid(23 * 17 * 2);
    REQUIRE(engine.scatter_to_grid(k, p.A, p.V, lo, spacing, shape, false, 2, grid.data(), [] { return false; }));
    sphcore::PointsMatrix<double, 2> at(23 * 17, 2);
    for (int i = 0; i < 23; ++i)
      for (int j = 0; j < 17; ++j) {
        at(i * 17 + j, 0) = lo[0] + (i + 0.5) * spacing[0];
        at(i * 17 + j, 1) = lo[1] + (j + 0.5) * spacing[1];
      }
    std::vector<double> v(23 * 17 * 2);
    sphcore::InterpolationOutput out;
    out.values = v.data();
    REQUIRE(engine.evaluate(k, p.A, p.V, at, Eigen::VectorXd(0), sphcore::InterpolationRequest{}, out,
                            [] { return false; }));
    for (std::size_t t = 0; t < v.size(); ++t) CHECK(grid[t] == doctest::Approx(v[t]).epsilon(1e-12).scale(1.0));
  }

  TEST_CASE("query points far outside a periodic box are wrapped into it") {
    std::mt19937_64 rng(17);
    const Problem<2> p = make_problem<2>(300, 40, true, true, rng);
    const sphcore::M4<double> k;
    const sphcore::NeighbourSum<2> engine(p.x, p.h, 2.0, p.box);
    sphcore::PointsMatrix<double, 2> inside(40, 2), far(40, 2);
    for (int i = 0; i < 40; ++i)
      for (int a = 0; a < 2; ++a) {
        // On a grid of 2^-40, so that whole periods away is exact.
        inside(i, a) = std::ldexp(std::round(std::ldexp(p.at(i, a) - std::floor(p.at(i, a)), 40)), -40);
        if (inside(i, a) >= 1.0) inside(i, a) = 0.0;
        far(i, a) = inside(i, a) + (i % 2 ? 4096.0 : -7.0);
      }
    std::vector<double> near_values(80), far_values(80);
    sphcore::InterpolationOutput out;
    sphcore::InterpolationRequest request;
    request.smoothing = sphcore::SmoothingMode::particle;
    out.values = near_values.data();
    REQUIRE(engine.evaluate(k, p.A, p.V, inside, Eigen::VectorXd(0), request, out, [] { return false; }));
    out.values = far_values.data();
    REQUIRE(engine.evaluate(k, p.A, p.V, far, Eigen::VectorXd(0), request, out, [] { return false; }));
    for (int t = 0; t < 80; ++t) CHECK(far_values[t] == near_values[t]);  // the same points after wrapping
  }
}
