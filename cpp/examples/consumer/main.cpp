// Uses sphcore from another project: builds a kernel, checks its normalisation in 3D by a
// midpoint sum over the support, then bins a periodic lattice of particles once and computes
// their summation density and a field's gradient with NeighbourSum on two threads.
#include <cmath>
#include <cstdio>
#include <sphcore/sphcore.hpp>
#include <vector>

int main() {
  const sphcore::M4<double> kernel;
  const double h = 0.5;
  const int steps = 200000;
  const double dr = kernel.radius() * h / steps;
  double integral = 0.0;
  for (int i = 0; i < steps; ++i) {
    const double r = (i + 0.5) * dr;
    integral += 4.0 * sphcore::pi * r * r * kernel.W<3>(r, h) * dr;
  }
  const Eigen::Vector3d dx(0.2, 0.1, -0.3);
  const Eigen::Vector3d grad = kernel.gradW<3>(dx, h);
  std::printf("sphcore %s: M4 sigma_3 = %.15g, integral of W over R^3 = %.12f\n", sphcore::version, kernel.sigma(3),
              integral);
  std::printf("W(dx) = %.10g, gradW(dx) = (%.10g, %.10g, %.10g)\n", kernel.W<3>(dx.norm(), h), grad.x(), grad.y(),
              grad.z());

  // A 20^3 lattice in the periodic unit box: density 1 everywhere, and the gradient of
  // sin(2 pi x), 2 pi cos(2 pi x) along x, smoothed by the kernel (a few per cent low at h = 1.2
  // spacings: the plain SPH gradient of a wave of 17 spacings).
  const int side = 20, n = side * side * side;
  sphcore::PointsMatrix<double, 3> x(n, 3);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> fields(n, 2);
  for (int i = 0; i < n; ++i) {
    x(i, 0) = (i % side + 0.5) / side;
    x(i, 1) = (i / side % side + 0.5) / side;
    x(i, 2) = (i / (side * side) + 0.5) / side;
    fields(i, 0) = 1.0;                                  // with V = m / rho = 1 / n: the density
    fields(i, 1) = std::sin(2 * sphcore::pi * x(i, 0));  // a field to differentiate
  }
  const Eigen::VectorXd smoothing = Eigen::VectorXd::Constant(1, 1.2 / side);  // one h for all
  const Eigen::VectorXd volumes = Eigen::VectorXd::Constant(n, 1.0 / n);
  sphcore::PeriodicBox<3> box;
  box.length = {1.0, 1.0, 1.0};
  const sphcore::NeighbourSum<3> particles(x, smoothing, kernel.radius(), box);  // binned once

  sphcore::InterpolationRequest request;
  request.gradients = true;
  request.threads = 2;  // OpenMP threads (sphcore::openmp); results are the same for any count
  std::vector<double> values(n * 2), gradients(n * 2 * 3);
  sphcore::InterpolationOutput out;
  out.values = values.data();
  out.gradients = gradients.data();
  const Eigen::VectorXd no_query_h(0);  // queries take the particles' h
  particles.evaluate(kernel, fields, volumes, x, no_query_h, request, out, [] { return false; });
  double density_error = 0, gradient_error = 0;
  for (int i = 0; i < n; ++i) {
    density_error = std::max(density_error, std::abs(values[i * 2] - 1.0));
    const double exact = 2 * sphcore::pi * std::cos(2 * sphcore::pi * x(i, 0));
    gradient_error = std::max(gradient_error, std::abs(gradients[(i * 2 + 1) * 3 + 0] - exact));
  }
  std::printf("NeighbourSum on %d threads at most (%s loops): |rho - 1| <= %.2e, |d sin/dx - exact| <= %.2e\n",
              sphcore::max_threads(), sphcore::vector_loops(), density_error, gradient_error);
  return std::abs(integral - 1.0) < 1e-8 && density_error < 1e-3 && gradient_error < 0.1 * 2 * sphcore::pi ? 0 : 1;
}
