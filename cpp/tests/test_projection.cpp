// Projected images (projection.hpp): the column table against the kernel's own column, a
// particle's pixels summing to its whole V A at any size beside them, the pencil image against a
// brute-force sum of columns, periodic images, and bit-identical images on any thread count.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "sphcore/kernels.hpp"
#include "sphcore/projection.hpp"

namespace {

using sphcore::Simd;

auto never = [] { return false; };

template <class Kernel>
std::vector<double> image_of(const Kernel& kernel, const std::vector<double>& x, const std::vector<double>& y,
                             const std::vector<double>& h, const std::vector<double>& c,
                             const sphcore::ImageGeometry& g, sphcore::ProjectionMethod method, int threads) {
  sphcore::ProjectedParticles p;
  p.x = x.data();
  p.y = y.data();
  p.h = h.data();
  p.h_count = static_cast<sphcore::Index>(h.size());
  p.n = static_cast<sphcore::Index>(x.size());
  p.coefficients = c.data();
  std::vector<double> out(static_cast<std::size_t>(g.shape[0] * g.shape[1]));
  REQUIRE(sphcore::project(kernel, p, g, method, threads, out.data(), never));
  return out;
}

}  // namespace

TEST_CASE("the columns in lanes, from the uniform bins, equal the table's cells on every set and kernel") {
  auto check = [](const auto& kernel, const std::string& name) {
    const sphcore::detail::ColumnTables tables(kernel, false);
    const double R2 = tables.radius() * tables.radius(), peak = tables.column(0);
    std::mt19937_64 rng(21);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const int n = 4003;  // not a multiple of eight
    std::vector<double> w(n + 8), out(n + 8);
    for (int i = 0; i < n + 8; ++i) {
      const double r = u(rng);
      // near 0 (the bins that fall back on the cells), across the support, at and past its edge
      w[static_cast<std::size_t>(i)] = i % 4 == 0 ? 1e-3 * r * R2 : (i % 11 == 0 ? R2 * (1 + 0.01 * r) : 1.05 * r * R2);
    }
    w[5] = 0;
    w[6] = R2;
    for (Simd s : {Simd::portable, Simd::avx2, Simd::avx512}) {
      if (static_cast<int>(s) > static_cast<int>(sphcore::detail::simd_available())) continue;
      CAPTURE(name);
      const std::string set = sphcore::simd_name(s);
      CAPTURE(set);
      std::fill(out.begin(), out.end(), -1.0);
      sphcore::lanes::with_lanes(s, [&](auto tag) { tables.template columns<decltype(tag)>(w.data(), out.data(), n); });
      for (int i = 0; i < n; ++i) {
        const double exact = tables.column(w[static_cast<std::size_t>(i)]);
        const double got = out[static_cast<std::size_t>(i)];
        CHECK(got >= 0);
        if (w[static_cast<std::size_t>(i)] >= R2) CHECK(got == 0);
        CHECK(std::abs(got - std::max(0.0, exact)) <= 2e-14 * peak);
      }
      CHECK(out[static_cast<std::size_t>(n + 8 - n % 8)] == -1.0);  // nothing past n rounded up to eight
    }
  };
  check(sphcore::M4<double>{}, "M4");
  check(sphcore::M6<double>{}, "M6");
  check(sphcore::Wendland<double, 4>{}, "Wendland C4");
  check(sphcore::Gaussian<double>{}, "Gaussian");
  check(sphcore::Lorentzian<double>(0.01), "W_eps 0.01");
  check(sphcore::LorentzianSmooth<double>(0.1), "W_eps smooth 0.1");
  check(sphcore::Exponential<double>(0.3, false), "exponential");
}

TEST_CASE("edge fluxes in batches, on every set and kernel, equal them one at a time") {
  // Rows of edges as the pixel method forms them (one d and consecutive pieces; consecutive d and
  // one piece), of pixels from 1e-3 h to 2 h, crossing the knots, the rim and the line d = 0.
  auto check = [](const auto& kernel, const std::string& name) {
    const sphcore::detail::ColumnTables tables(kernel, true);
    const double R = tables.radius();
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (const double pixel : {1e-3, 0.02, 0.09, 0.3, 0.7, 2.0}) {
      const int n = static_cast<int>(std::min(600.0, std::ceil(2.4 * R / pixel))) + 1;
      std::vector<double> lines(static_cast<std::size_t>(n + 1)), out(static_cast<std::size_t>(n));
      const double start = -1.2 * R + pixel * u(rng);
      for (int i = 0; i <= n; ++i) lines[static_cast<std::size_t>(i)] = start + i * pixel;
      const double y = (2 * u(rng) - 1) * R, y1 = y + pixel;
      for (Simd s : {Simd::portable, Simd::avx2, Simd::avx512}) {
        if (static_cast<int>(s) > static_cast<int>(sphcore::detail::simd_available())) continue;
        const std::string set = sphcore::simd_name(s);
        CAPTURE(name);
        CAPTURE(set);
        CAPTURE(pixel);
        sphcore::detail::ColumnTables::EdgeScratch scratch(tables);
        // One row line: d = y, pieces [lines[i], lines[i + 1]].
        sphcore::lanes::with_lanes(s, [&](auto tag) {
          tables.template edges<decltype(tag)>(&y, 0, lines.data(), lines.data() + 1, 1, n, out.data(), scratch);
        });
        for (int i = 0; i < n; ++i) {
          const auto at = static_cast<std::size_t>(i);
          CHECK(std::abs(out[at] - tables.edge(y, lines[at], lines[at + 1])) <= 1e-15);
        }
        // Column lines d = lines[i] between y and y1.
        sphcore::lanes::with_lanes(s, [&](auto tag) {
          tables.template edges<decltype(tag)>(lines.data(), 1, &y, &y1, 0, n, out.data(), scratch);
        });
        for (int i = 0; i < n; ++i) {
          const auto at = static_cast<std::size_t>(i);
          CHECK(std::abs(out[at] - tables.edge(lines[at], y, y1)) <= 1e-15);
        }
      }
    }
  };
  check(sphcore::M4<double>{}, "M4");
  check(sphcore::M6<double>{}, "M6");
  check(sphcore::Wendland<double, 4>{}, "Wendland C4");
  check(sphcore::Gaussian<double>{}, "Gaussian");
  check(sphcore::Lorentzian<double>(0.01), "W_eps 0.01");
  check(sphcore::Exponential<double>(0.3, false), "exponential");
}

TEST_CASE("the column table is the kernel's column to 1e-14 of its peak") {
  const sphcore::M4<double> m4;
  const sphcore::Lorentzian<double> weps;
  const sphcore::detail::ColumnTables t4(m4, false), te(weps, false);
  for (int i = 0; i <= 400; ++i) {
    const double u = 2.0 * i / 400 * (1 - 1e-9);
    CHECK(std::abs(t4.column(u * u) - m4.column<3>(u, 1.0)) <= 1e-14 * m4.column<3>(0.0, 1.0));
    CHECK(std::abs(te.column(u * u) - weps.column<3>(u, 1.0)) <= 1e-13 * weps.column<3>(0.0, 1.0));
  }
  CHECK(t4.column(4.0 + 1e-12) == 0.0);
}

TEST_CASE("a particle's pixels sum to its V A, from far below a pixel to far above") {
  const sphcore::Wendland<double, 4> kernel;
  for (const double h : {1e-4, 0.003, 0.02, 0.11}) {
    const sphcore::Index n = 64;
    sphcore::ImageGeometry g{{0.0, 0.0}, {1.0 / n, 1.0 / n}, {n, n}, {0.0, 0.0}};
    const auto out = image_of(kernel, {0.4137}, {0.5521}, {h}, {2.5}, g, sphcore::ProjectionMethod::pixel, 1);
    double sum = 0;
    // At the rim of the support a pixel is a difference of edge fluxes, each within ~1e-12 of
    // the particle's V A: it may dip below 0 by that much (V A over the pixel area), no more.
    for (const double v : out) {
      CHECK(v >= -1e-11 * 2.5 * double(n * n));
      sum += v;
    }
    CHECK(sum / (n * n) == doctest::Approx(2.5).epsilon(1e-13));
  }
}

TEST_CASE("the pencil image is the sum of the particles' columns at the pixel centres") {
  const sphcore::M4<double> kernel;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> x(50), y(50), h(50), c(50);
  for (int j = 0; j < 50; ++j) {
    x[j] = u(rng);
    y[j] = u(rng);
    h[j] = 0.02 + 0.1 * u(rng);
    c[j] = u(rng);
  }
  sphcore::ImageGeometry g{{-0.1, 0.0}, {1.2 / 23, 1.0 / 17}, {23, 17}, {0.0, 0.0}};
  const auto out = image_of(kernel, x, y, h, c, g, sphcore::ProjectionMethod::pencil, 2);
  double peak = 0;
  for (const double v : out) peak = std::max(peak, v);
  for (int iy = 0; iy < 17; ++iy)
    for (int ix = 0; ix < 23; ++ix) {
      const double px = g.lo[0] + (ix + 0.5) * g.spacing[0], py = g.lo[1] + (iy + 0.5) * g.spacing[1];
      double expected = 0;
      for (int j = 0; j < 50; ++j) expected += c[j] * kernel.column<3>(std::hypot(px - x[j], py - y[j]), h[j]);
      CHECK(std::abs(out[iy * 23 + ix] - expected) <= 1e-13 * peak);
    }
}

TEST_CASE("periodic axes repeat the particles; images are the same on any thread count") {
  const sphcore::M4<double> kernel;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> x(300), y(300), h(300), c(300);
  for (int j = 0; j < 300; ++j) {
    x[j] = u(rng);
    y[j] = u(rng);
    h[j] = 0.005 + 0.05 * u(rng) * u(rng);
    c[j] = 1.0 / 300;
  }
  for (const auto method : {sphcore::ProjectionMethod::pencil, sphcore::ProjectionMethod::pixel}) {
    sphcore::ImageGeometry g{{-0.5, 0.0}, {2.0 / 40, 1.0 / 24}, {40, 24}, {1.0, 1.0}};
    const auto one = image_of(kernel, x, y, h, c, g, method, 1);
    CHECK(image_of(kernel, x, y, h, c, g, method, 2) == one);
    // The same as the open image of the particles and their copies one period either side.
    std::vector<double> cx, cy, ch, cc;
    for (int kx = -2; kx <= 2; ++kx)
      for (int ky = -1; ky <= 1; ++ky)
        for (int j = 0; j < 300; ++j) {
          cx.push_back(x[j] + kx);
          cy.push_back(y[j] + ky);
          ch.push_back(h[j]);
          cc.push_back(c[j]);
        }
    g.period = {0.0, 0.0};
    const auto copies = image_of(kernel, cx, cy, ch, cc, g, method, 1);
    for (std::size_t i = 0; i < one.size(); ++i) CHECK(one[i] == doctest::Approx(copies[i]).epsilon(1e-12));
  }
}

TEST_CASE("a bad image geometry is refused") {
  const sphcore::M4<double> kernel;
  const double x = 0.5, h = 0.1, c = 1.0;
  sphcore::ProjectedParticles p;
  p.x = &x;
  p.y = &x;
  p.h = &h;
  p.n = 1;
  p.coefficients = &c;
  std::vector<double> out(100);
  sphcore::ImageGeometry g{{0.0, 0.0}, {0.0, 0.1}, {10, 10}, {0.0, 0.0}};
  CHECK_THROWS_AS(sphcore::project(kernel, p, g, sphcore::ProjectionMethod::pixel, 1, out.data(), never),
                  std::invalid_argument);
  g.spacing = {0.1, 0.1};
  g.period = {-1.0, 0.0};
  CHECK_THROWS_AS(sphcore::project(kernel, p, g, sphcore::ProjectionMethod::pencil, 1, out.data(), never),
                  std::invalid_argument);
}
