// Uses sphcore from another project: builds a kernel, checks its normalisation in 3D by a
// midpoint sum over the support, and prints W and its gradient at one point.
#include <cmath>
#include <cstdio>

#include <sphcore/sphcore.hpp>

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
  std::printf("sphcore %s: M4 sigma_3 = %.15g, integral of W over R^3 = %.12f\n", sphcore::version,
              kernel.sigma(3), integral);
  std::printf("W(dx) = %.10g, gradW(dx) = (%.10g, %.10g, %.10g)\n", kernel.W<3>(dx.norm(), h), grad.x(), grad.y(),
              grad.z());
  return std::abs(integral - 1.0) < 1e-8 ? 0 : 1;
}
