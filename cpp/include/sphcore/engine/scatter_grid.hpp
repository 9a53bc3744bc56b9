// Interpolation onto a regular grid by scattering (namespace detail): each particle adds its
// kernel to the grid points inside its own support, periodic images included. The tasks are
// runs of points along axis 0; each particle image is listed under exactly the tasks it reaches,
// so a task visits the particles that touch it, in slot order, however the smoothing lengths are
// spread, and each task's points are written by one thread: bit-identical for any thread count.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <exception>
#include <limits>
#include <stdexcept>
#include <vector>

#include "sphcore/engine/context.hpp"
#include "sphcore/kernels.hpp"

namespace sphcore {
namespace detail {

// The periodic images k, in increasing order within [k_first, k_last], of a coordinate x whose
// `reach` may touch a grid point lo + (i + 1/2) spacing, i in [0, count): `for (Index k;
// walk.next(k);)`. When the images outnumber the grid points (bounds much wider than the box),
// only the images near each grid point are visited, so the work follows the grid and not the
// bounds; otherwise every image is (the caller skips those that touch nothing).
struct ImageWalk {
  ImageWalk(double x, double reach, double length, double lo, double spacing, Index count, Index k_first, Index k_last)
      : x_(x),
        margin_(reach * (1 + 1e-12)),
        length_(length),
        lo_(lo),
        spacing_(spacing),
        count_(count),
        next_(k_first),
        last_(k_last),
        window_(k_first - 1),
        per_point_(length > 0 && k_last - k_first > count + 2) {}
  bool next(Index& k) {
    if (!per_point_) {
      if (next_ > last_) return false;
      k = next_++;
      return true;
    }
    while (next_ > window_) {  // the window of the next grid point
      if (point_ >= count_) return false;
      const double g = lo_ + (double(point_++) + 0.5) * spacing_;
      next_ = std::max(next_, clamped_index(std::ceil((g - margin_ - x_) / length_)));
      window_ = std::min(last_, clamped_index(std::floor((g + margin_ - x_) / length_)));
    }
    k = next_++;
    return true;
  }

 private:
  double x_, margin_, length_, lo_, spacing_;
  Index count_, next_, last_, window_, point_ = 0;
  bool per_point_;
};

template <int D>
struct ScatterParticle {
  Vector<double, D> position;
  double reach2, inverse_h, norm, weight;
  const double* weighted;  // F values
};

template <int Axis, int D, class Kernel>
void scatter_axis(const PeriodicBox<D>& box, const Kernel& kernel, const ScatterParticle<D>& p,
                  const PerAxis<const double*, D>& grid, const PerAxis<double, D>& lo,
                  const PerAxis<double, D>& spacing, const PerAxis<Index, D>& shape, Index p0, Index p1, Index nf,
                  double used, Index base, double* values, double* sums);

// The grid points of axis Axis within `extent` of the image coordinate c, and below them the
// later axes (scatter_axis).
template <int Axis, int D, class Kernel>
void scatter_image(const PeriodicBox<D>& box, const Kernel& kernel, const ScatterParticle<D>& p,
                   const PerAxis<const double*, D>& grid, const PerAxis<double, D>& lo,
                   const PerAxis<double, D>& spacing, const PerAxis<Index, D>& shape, Index p0, Index p1, Index nf,
                   double used, Index base, double* values, double* sums, double extent, double c) {
  const Index limit_lo = Axis == 0 ? p0 : 0, limit_hi = Axis == 0 ? p1 - 1 : shape[Axis] - 1;
  {
    // The point indices i with |lo + (i + 1/2) spacing - c| <= extent (the extent carries the
    // margin of reach2, and the kernel is zero beyond its support anyway).
    const double from = (c - extent - lo[Axis]) / spacing[Axis] - 0.5;
    const double to = (c + extent - lo[Axis]) / spacing[Axis] - 0.5;
    if (!(from <= double(limit_hi) && to >= double(limit_lo))) return;
    const Index i0 = from <= double(limit_lo) ? limit_lo : ceil_index(from);
    const Index i1 = to >= double(limit_hi) ? limit_hi : floor_index(to);
    if constexpr (Axis + 1 < D) {
      for (Index i = i0; i <= i1; ++i) {
        const double d = grid[Axis][i] - c;
        scatter_axis<Axis + 1>(box, kernel, p, grid, lo, spacing, shape, p0, p1, nf, used + d * d,
                               base * shape[Axis] + i, values, sums);
      }
    } else {
      constexpr double R = double(Kernel::radius());
      const double* g = grid[Axis];
      const double inverse_h = p.inverse_h, norm = p.norm;
      const Index row = base;  // (D > 1) linear index of the row; the point is row * n + i
      const Index n_last = Axis == 0 ? 0 : shape[Axis];
      if (nf == 1) {
        double* out = values + row * n_last;
        const double A = p.weighted[0], V = p.weight;
        double* sum = sums ? sums + row * n_last : nullptr;
        if (sum) {
          SPHCORE_OMP_SIMD
          for (Index i = i0; i <= i1; ++i) {
            const double d = g[i] - c;
            const double w = norm * kernel.template f<D>(std::sqrt(used + d * d) * inverse_h);
            out[i] += A * w;
            sum[i] += V * w;
          }
        } else {
          SPHCORE_OMP_SIMD
          for (Index i = i0; i <= i1; ++i) {
            const double d = g[i] - c;
            out[i] += A * (norm * kernel.template f<D>(std::sqrt(used + d * d) * inverse_h));
          }
        }
      } else {
        for (Index i = i0; i <= i1; ++i) {
          const double d = g[i] - c;
          const double q = std::sqrt(used + d * d) * inverse_h;
          if (q > R) continue;
          const double w = norm * kernel.template f<D>(q);
          double* out = values + (row * n_last + i) * nf;
          for (Index f = 0; f < nf; ++f) out[f] += p.weighted[f] * w;
          if (sums) sums[row * n_last + i] += p.weight * w;
        }
      }
    }
  }
}

// Visits the grid points of axes Axis.. within the particle's support (each periodic image
// whose support meets the grid), given the squared distance `used` on the earlier axes and the
// linear index `base` of the earlier axes.
template <int Axis, int D, class Kernel>
void scatter_axis(const PeriodicBox<D>& box, const Kernel& kernel, const ScatterParticle<D>& p,
                  const PerAxis<const double*, D>& grid, const PerAxis<double, D>& lo,
                  const PerAxis<double, D>& spacing, const PerAxis<Index, D>& shape, Index p0, Index p1, Index nf,
                  double used, Index base, double* values, double* sums) {
  const double remaining = p.reach2 - used;
  if (remaining < 0) return;
  const double extent = std::sqrt(remaining);
  Index k_first = 0, k_last = 0;
  const double length = box.length[Axis];
  if (Axis > 0 && box.periodic(Axis)) {
    const double top = lo[Axis] + double(shape[Axis]) * spacing[Axis];
    k_first = clamped_index(std::ceil((lo[Axis] - extent - p.position[Axis]) / length));
    k_last = clamped_index(std::floor((top + extent - p.position[Axis]) / length));
  }
  if (k_first == k_last) {  // one image (always on open axes): no walk
    scatter_image<Axis>(box, kernel, p, grid, lo, spacing, shape, p0, p1, nf, used, base, values, sums, extent,
                        p.position[Axis] + (k_first != 0 ? double(k_first) * length : 0.0));
    return;
  }
  ImageWalk images(p.position[Axis], extent, length, lo[Axis], spacing[Axis], shape[Axis], k_first, k_last);
  for (Index k; images.next(k);)
    scatter_image<Axis>(box, kernel, p, grid, lo, spacing, shape, p0, p1, nf, used, base, values, sums, extent,
                        p.position[Axis] + (k != 0 ? double(k) * length : 0.0));
}

// NeighbourSum::scatter_to_grid (interpolate.hpp), on the search and the sorted h.
template <int D, class Kernel, class StopFn>
bool scatter_to_grid(const LevelledGrid<D>& search, ParticleH particle_h, const Kernel& kernel,
                     FieldsRef<double> fields, ColumnRef<double> volumes, const PerAxis<double, D>& lo,
                     const PerAxis<double, D>& spacing, const PerAxis<Index, D>& shape, bool normalize, int threads,
                     double* values, StopFn&& should_stop) {
  (void)threads;  // unused without OpenMP
  const PeriodicBox<D>& box = search.box();
  const Index n = Index(search.size()), nf = fields.cols();
  if (fields.rows() != n || volumes.size() != n)
    throw std::invalid_argument("fields and volumes must have one row per particle");
  Index m = 1;
  for (int a = 0; a < D; ++a) {
    if (shape[a] < 1 || !(spacing[a] > 0)) throw std::invalid_argument("grid shape and spacing must be positive");
    if (m > std::numeric_limits<Index>::max() / 8 / std::max<Index>(nf, 1) / shape[a])
      throw std::invalid_argument("grid shape too large: its point count overflows");
    m *= shape[a];
  }
  std::fill(values, values + m * nf, 0.0);
  std::vector<double> kernel_sum(normalize ? static_cast<std::size_t>(m) : 0, 0.0);
  constexpr double R = double(Kernel::radius());
  const auto& order = search.order();
  std::vector<double> weight(static_cast<std::size_t>(n)), weighted(static_cast<std::size_t>(n * nf));
  for (Index s = 0; s < n; ++s) {
    weight[s] = volumes(order[s]);
    for (Index f = 0; f < nf; ++f) weighted[s * nf + f] = volumes(order[s]) * fields(order[s], f);
  }
  // Tasks are runs of points along axis 0 (single planes in 2D and 3D). Every image along axis 0
  // of a particle whose support reaches a grid point is listed under each task it reaches, so a
  // task visits exactly the particles that touch it, in slot order: the work is the pairs, however
  // the smoothing lengths are spread (a list by position alone would make every task scan the
  // particles within the largest support).
  const Index run = D == 1 ? 256 : 1;
  const Index tasks = (shape[0] + run - 1) / run;
  std::vector<Index> entry_particle, entry_first, entry_last;
  std::vector<double> entry_shift;
  std::vector<Index> task_start(static_cast<std::size_t>(tasks + 1), 0);  // counts, then starts
  for (Index s = 0; s < n; ++s) {
    const double reach = R * particle_h(s);
    const double margin = reach * (1 + 1e-12);
    const double x0 = search.coordinate(0)[s];
    Index k_first = 0, k_last = 0;
    if (box.periodic(0)) {
      const double L = box.length[0];
      k_first = clamped_index(std::ceil((lo[0] - reach - x0) / L));
      k_last = clamped_index(std::floor((lo[0] + double(shape[0]) * spacing[0] + reach - x0) / L));
    }
    ImageWalk images(x0, reach, box.length[0], lo[0], spacing[0], shape[0], k_first, k_last);
    for (Index k; images.next(k);) {
      const double shift = box.periodic(0) ? double(k) * box.length[0] : 0.0;
      const double pos = x0 + shift;
      // The grid points i of axis 0 with |lo + (i + 1/2) spacing - pos| <= reach (and a margin).
      const double from = (pos - margin - lo[0]) / spacing[0] - 0.5;
      const double to = (pos + margin - lo[0]) / spacing[0] - 0.5;
      if (!(from <= double(shape[0] - 1) && to >= 0.0)) continue;
      const Index i0 = from <= 0.0 ? 0 : ceil_index(from);
      const Index i1 = to >= double(shape[0] - 1) ? shape[0] - 1 : floor_index(to);
      if (i0 > i1) continue;
      entry_particle.push_back(s);
      entry_shift.push_back(shift);
      entry_first.push_back(i0 / run);
      entry_last.push_back(i1 / run);
      for (Index t = i0 / run; t <= i1 / run; ++t) ++task_start[t + 1];
    }
  }
  for (Index t = 0; t < tasks; ++t) task_start[t + 1] += task_start[t];
  std::vector<Index> entries(static_cast<std::size_t>(task_start[tasks]));
  {
    std::vector<Index> fill(task_start.begin(), task_start.end() - 1);
    for (std::size_t e = 0; e < entry_particle.size(); ++e)
      for (Index t = entry_first[e]; t <= entry_last[e]; ++t) entries[fill[t]++] = Index(e);
  }
  const double sigma = kernel.sigma(D);
  double* sums = normalize ? kernel_sum.data() : nullptr;
  std::array<std::vector<double>, D> coordinates;  // the grid points' coordinates on each axis
  std::array<const double*, D> grid;
  for (int a = 0; a < D; ++a) {
    coordinates[a].resize(static_cast<std::size_t>(shape[a]));
    for (Index i = 0; i < shape[a]; ++i) coordinates[a][i] = lo[a] + (double(i) + 0.5) * spacing[a];
    grid[a] = coordinates[a].data();
  }

  Interrupt interrupt(should_stop);
  {
    std::exception_ptr error;
    SPHCORE_OMP_PARALLEL_FOR(schedule(dynamic, 1) num_threads(usable_threads(threads)))
    for (Index task = 0; task < tasks; ++task) {
      if (interrupt.stopped()) continue;
      try {
        const Index p0 = task * run, p1 = std::min(shape[0], p0 + run);
        for (Index e = task_start[task]; e < task_start[task + 1]; ++e) {
          const Index entry = entries[e];
          const Index s = entry_particle[entry];
          const double h = particle_h(s);
          Vector<double, D> pos;
          for (int a = 0; a < D; ++a) pos[a] = search.coordinate(a)[s];
          pos[0] += entry_shift[entry];
          const ScatterParticle<D> particle{pos,       (R * h) * (R * h) * (1 + 1e-12),
                                            1.0 / h,   sigma * inverse_power<D>(h),
                                            weight[s], weighted.data() + s * nf};
          scatter_axis<0>(box, kernel, particle, grid, lo, spacing, shape, p0, p1, nf, 0.0, Index(0), values, sums);
        }
        interrupt.poll();
      } catch (...) {
        SPHCORE_OMP(critical(sphcore_scatter_error))
        if (!error) error = std::current_exception();
      }
    }
    if (error) std::rethrow_exception(error);
  }
  if (interrupt.stopped()) return false;
  if (normalize) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (Index i = 0; i < m; ++i)
      for (Index f = 0; f < nf; ++f) values[i * nf + f] = kernel_sum[i] != 0 ? values[i * nf + f] / kernel_sum[i] : nan;
  }
  return true;
}

}  // namespace detail
}  // namespace sphcore
