// The outputs of a query from its moments (namespace detail): the plain sums, Shepard's
// normalised values and gradients, or the corrected ones (correction.hpp) with the condition
// number of the correction, falling back to Shepard above max_condition.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "sphcore/engine/context.hpp"

namespace sphcore {
namespace detail {

template <int D>
void write_shepard(const Accumulator<D>& acc, Index nf, bool empty, double* values, double* grads) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (Index f = 0; f < nf; ++f) {
    const double mean = empty ? nan : acc.a0[f] / acc.s0;
    if (values) values[f] = mean;
    if (grads)
      for (int a = 0; a < D; ++a) grads[f * D + a] = empty ? nan : (acc.ag[f * D + a] - mean * acc.s1(a)) / acc.s0;
  }
}

// Writes the outputs of query i from its moments; a correction's centred moments come from
// centred(linear) (which also writes the linear field moments into acc.a1).
template <Moments Mo, int D, class Centred>
void finish(const Job<D>& job, Index i, const Accumulator<D>& acc, Centred&& centred) {
  const InterpolationRequest& req = job.request;
  const InterpolationOutput& out = job.out;
  const Index nf = job.nf;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (out.neighbours) out.neighbours[i] = acc.count;
  if (out.kernel_sum) out.kernel_sum[i] = acc.s0;
  double* values = out.values ? out.values + i * nf : nullptr;
  double* grads = out.gradients ? out.gradients + i * nf * D : nullptr;
  const bool empty = !(acc.s0 != 0);

  if (Mo == Moments::full && req.correction != Correction::none) {
    const double inf = std::numeric_limits<double>::infinity();
    double condition = inf;
    bool use_shepard = true;
    // Fewer than D + 1 particles in the support: both correction matrices are singular.
    if (!empty && acc.count >= D + 1) {
      const bool linear = req.correction == Correction::linear;
      const CentredMoments<D> c = centred(linear);
      if (linear) {
        const double spread = c.covariance.trace();
        const Eigen::Matrix<double, D, D> unit = c.covariance / spread;  // trace 1
        if (spread > 0) {
          const double lambda = smallest_eigenvalue<D>(unit);
          if (lambda > kRankTolerance) condition = (1.0 + c.centroid.squaredNorm() / spread) / lambda;
        }
        use_shepard = !(condition <= req.max_condition);
        if (!use_shepard) {
          const Eigen::LDLT<Eigen::Matrix<double, D, D>> solver(unit);
          for (Index f = 0; f < nf; ++f) {
            const Vector<double, D> g = solver.solve(Eigen::Map<const Vector<double, D>>(acc.a1 + f * D)) / spread;
            if (values) values[f] = acc.a0[f] / acc.s0 - g.dot(c.centroid);
            if (grads)
              for (int a = 0; a < D; ++a) grads[f * D + a] = g(a);
          }
        }
      } else {  // Bonet-Lok
        const Vector<double, D> sv = singular_values<D>(c.bonet_lok);
        // G is the Jacobian of the neighbours' weighted centroid with respect to y: the identity
        // where they sample the kernel well. Its condition is taken relative to the identity, so a
        // centroid that hardly moves (one heavy neighbour) counts as ill-conditioned in 1 D too.
        if (c.bonet_lok.allFinite() && sv(D - 1) > kRankTolerance * c.bonet_lok_size)
          condition = std::max(sv(0), 1.0) / sv(D - 1);
        use_shepard = !(condition <= req.max_condition);
        if (!use_shepard) {
          const Eigen::PartialPivLU<Eigen::Matrix<double, D, D>> solver(c.bonet_lok);
          for (Index f = 0; f < nf; ++f) {
            const double mean = acc.a0[f] / acc.s0;
            Vector<double, D> gt;
            for (int a = 0; a < D; ++a) gt(a) = (acc.ag[f * D + a] - mean * acc.s1(a)) / acc.s0;
            const Vector<double, D> g = solver.solve(gt);
            if (values) values[f] = mean;
            if (grads)
              for (int a = 0; a < D; ++a) grads[f * D + a] = g(a);
          }
        }
      }
    }
    if (out.condition) out.condition[i] = condition;
    if (use_shepard) write_shepard(acc, nf, empty, values, grads);
    return;
  } else {
    if (out.condition) out.condition[i] = nan;
    if (req.normalize) {
      write_shepard(acc, nf, empty, values, grads);
      return;
    }
    if (values)
      for (Index f = 0; f < nf; ++f) values[f] = acc.a0[f];
    if (grads)
      for (Index f = 0; f < nf * D; ++f) grads[f] = acc.ag[f];
  }
}

// The same, the centred moments from the second pass over the pairs recorded in acc.
template <Moments Mo, int D>
void finish(const Job<D>& job, Index i, const Accumulator<D>& acc) {
  finish<Mo>(job, i, acc, [&](bool linear) {
    CentredMoments<D> c;  // its lane loops in the call's instruction set
    lanes::with_lanes(job.simd, [&](auto) { c = centred_moments<D>(acc.pairs, acc.s0, acc.s1, linear, acc.a1); });
    return c;
  });
}

}  // namespace detail
}  // namespace sphcore
