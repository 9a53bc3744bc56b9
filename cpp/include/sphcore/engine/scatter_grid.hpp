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
#include <initializer_list>
#include <limits>
#include <stdexcept>
#include <type_traits>
#include <vector>

#include "sphcore/detail/counting_sort.hpp"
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

template <class Real>
struct DiscColumns;

// A particle image as the scatter sees it: where it is and its reach in float64, its kernel's
// scale and weights in the sums' type Real.
template <int D, class Real>
struct ScatterParticle {
  static constexpr Index kWalk = std::numeric_limits<Index>::min();
  Vector<double, D> position;
  double reach2, reach;  // reach = sqrt(reach2), formed once for the particle's walks
  // Per axis after the first: the one periodic image whose support meets the grid (0 on open
  // axes), or kWalk when several may.
  PerAxis<Index, D> image;
  Real inverse_h, norm, weight;
  const Real* weighted;        // F values
  DiscColumns<Real>* columns;  // its points on the last axis, once its first disc sets them up
};

// The grid as the particles of a task see it. Point i of the row with linear index b (over the
// axes before the last; 0 in 1D) is at out + ((b - first_row) * row_stride + i - origin) * nf.
// With one field a task writes into its thread's copy of its points, whose rows are padded by a
// lane group (padded), so that whole lane groups are added (zeros past a row's end); with
// several fields it writes into the grid itself.
template <int D, class Real>
struct ScatterGrid {
  const PeriodicBox<D>& box;
  PerAxis<const double*, D> points;  // the grid points' coordinates on each axis
  PerAxis<double, D> lo, spacing, inverse_spacing;
  PerAxis<Index, D> shape;
  Index nf;
  Real* out;
  Real* sums;  // the kernel sums (normalize), or null; one per point, at the same offsets / nf
  Index first_row = 0, row_stride = 0, origin = 0;
  bool padded = false;
  bool two_rows = false;  // a lane group of sixteen may hold two rows (see scatter_disc)
};

// A particle's points on the last axis, for scatter_disc: those within its whole reach of its
// one image there, from j0, as the lanes of a step see them (lane l at column l, or at l mod kW
// when a step holds two rows): their squared distance in float64 (infinite past the last) and
// their distance in Real. Set up at the first disc and kept for the particle's others.
template <class Real>
struct DiscColumns {
  enum State { unset, none, wide, ready };
  State state = unset;
  Index j0 = 0;
  int width = 0;
  bool two_rows = false;
  alignas(64) double dz2[2 * lanes::kWidth];
  alignas(64) Real dr[2 * lanes::kWidth];

  template <int D>
  SPHCORE_ALWAYS_INLINE void set_up(const ScatterGrid<D, Real>& g, const ScatterParticle<D, Real>& p) {
    constexpr int kW = lanes::kWidth, L = D - 1;
    const double reach = p.reach;
    const double cz = p.position[L] + (p.image[L] != 0 ? double(p.image[L]) * g.box.length[L] : 0.0);
    const double from = (cz - reach - g.lo[L]) * g.inverse_spacing[L] - 0.5;
    const double to = (cz + reach - g.lo[L]) * g.inverse_spacing[L] - 0.5;
    const Index top = g.shape[L] - 1;
    state = none;
    if (!(from <= double(top) && to >= 0.0)) return;  // no point on the last axis
    j0 = from <= 0.0 ? 0 : ceil_index(from);
    const Index j1 = to >= double(top) ? top : floor_index(to);
    if (j0 > j1) return;
    state = wide;
    if (j1 - j0 >= 2 * kW) return;
    state = ready;
    width = int(j1 - j0 + 1);
    two_rows = g.two_rows && width <= kW;
    const double d0 = g.points[L][j0] - cz, step = g.spacing[L];
    const int column_mask = two_rows ? kW - 1 : 2 * kW - 1;
    SPHCORE_OMP_SIMD
    for (int l = 0; l < 2 * kW; ++l) {
      const int col = l & column_mask;
      const double dz = d0 + double(col) * step;
      dz2[l] = col < width ? dz * dz : std::numeric_limits<double>::infinity();
      dr[l] = Real(d0) + Real(col) * Real(step);
    }
  }
};

template <int Axis, int D, class Real, class Kernel>
void scatter_axis(const ScatterGrid<D, Real>& g, const Kernel& kernel, const ScatterParticle<D, Real>& p, Index p0,
                  Index p1, double used, Index base);

// Adds the particle to the points first, first + 1, ..., first + count - 1 of a row of the last
// axis, whose distances along it are d0 + k step: the kernel in Real. The distance is formed from
// the row's first one (d0, at most the reach) and not from the coordinates, so float32 keeps its
// precision however far from the origin the grid lies. Rows are short (a few points per h), so
// the kernel runs on whole lane groups, the lanes past the row's end set outside the support,
// and only the adds run point by point.
template <int D, class Real, class Kernel>
SPHCORE_ALWAYS_INLINE void scatter_row(const ScatterGrid<D, Real>& g, const Kernel& kernel,
                                       const ScatterParticle<D, Real>& p, Index first, Index count, double d0,
                                       double step_d, double used) {
  static_assert(lanes::kWidth == 8, "the rows of a task's copy are padded by one lane group");
  constexpr int kW = lanes::kWidth;
  constexpr Real R = Real(Kernel::radius()), outside = 2 * R + 1;  // q there: f = 0
  // The points of the row are those inside the support in float64. Below float64, q is clamped
  // to R, so that a point within rounding of the edge is not dropped by the narrower q: for a
  // kernel with an edge jump (W_eps) that would cost the jump, far more than the rounding.
  constexpr bool kNarrow = !std::is_same_v<Real, double>;
  const Real inverse_h = p.inverse_h, norm = p.norm, step = Real(step_d), start = Real(d0), u = Real(used);
  const Index nf = g.nf;
  Real* const values = g.out + first * nf;
  Real* const sums = g.sums ? g.sums + first : nullptr;
  // The index k in 32-bit pieces: its conversion to Real vectorises on every instruction set.
  constexpr Index kPiece = Index(1) << 30;
  for (Index piece = 0; piece < count; piece += kPiece) {
    const int n = int(std::min(kPiece, count - piece));
    const Real from = start + Real(piece) * step;
    for (int k0 = 0; k0 < n; k0 += kW) {
      const int left = std::min(kW, n - k0);
      alignas(64) Real w[kW];
      SPHCORE_OMP_SIMD
      for (int l = 0; l < kW; ++l) {
        const Real d = from + Real(k0 + l) * step;
        const Real r = std::sqrt(u + d * d) * inverse_h;
        w[l] = norm * kernel.template f<D>(l < left ? (kNarrow ? std::min(r, R) : r) : outside);
      }
      const Index at = piece + k0;
      if (g.padded) {  // whole groups: w = 0 past the row's end, inside its padding
        const Real A = p.weighted[0], V = p.weight;
        SPHCORE_OMP_SIMD
        for (int l = 0; l < kW; ++l) values[at + l] += A * w[l];
        if (sums) {
          SPHCORE_OMP_SIMD
          for (int l = 0; l < kW; ++l) sums[at + l] += V * w[l];
        }
        continue;
      }
      // Several fields (one field always runs padded): point by point.
      for (int l = 0; l < left; ++l) {
        if (w[l] == 0) continue;
        Real* out = values + (at + l) * nf;
        for (Index f = 0; f < nf; ++f) out[f] += p.weighted[f] * w[l];
      }
      if (sums)
        for (int l = 0; l < left; ++l) sums[at + l] += p.weight * w[l];
    }
  }
}

// The particle's disc on the last two axes, for a particle whose support spans at most two lane
// groups along the last axis, with one image along it, written into a padded copy: the rows
// i0 .. i1 of axis D - 2 (distances from c, squared distance `used` on the axes before), each
// run over the same lane groups from the support's first point on the last axis, a lane inside
// the support where its squared distance is within reach2 in float64, as scatter_row decides
// it. No square root or rounding per row and the same trip counts in every row, so the short
// rows of a small support do not each pay for their own range; the columns (p.columns) are
// those of the whole support, set up once for all the particle's discs. Returns false (nothing
// done) when the support is wider than two groups.
template <int D, class Real, class Kernel>
SPHCORE_ALWAYS_INLINE bool scatter_disc(const ScatterGrid<D, Real>& g, const Kernel& kernel,
                                        const ScatterParticle<D, Real>& p, Index i0, Index i1, double used, Index base,
                                        double c) {
  constexpr int kW = lanes::kWidth, L = D - 1;
  constexpr Real R = Real(Kernel::radius()), outside = 2 * R + 1;
  constexpr bool kNarrow = !std::is_same_v<Real, double>;
  DiscColumns<Real>& columns = *p.columns;
  if (columns.state == DiscColumns<Real>::unset) columns.set_up(g, p);
  if (columns.state == DiscColumns<Real>::none) return true;
  if (columns.state == DiscColumns<Real>::wide) return false;
  const Index j0 = columns.j0;
  const int width = columns.width;
  const bool two_rows = columns.two_rows;
  const double* const dz2 = columns.dz2;
  const Real* const dr = columns.dr;
  const Real inverse_h = p.inverse_h, norm = p.norm, A = p.weighted[0], V = p.weight;
  const double reach2 = p.reach2;
  const Index rows_per_step = two_rows ? 2 : 1, second_offset = two_rows ? g.row_stride : kW;
  auto steps = [&](auto lanes_per_step) {
    constexpr int S = decltype(lanes_per_step)::value;
    for (Index i = i0; i <= i1; i += rows_per_step) {
      const bool second_row = two_rows && i < i1;  // the step's second row is on the grid
      const double dy = g.points[L - 1][i] - c, uy = used + dy * dy;
      const double dy2 = second_row ? g.points[L - 1][i + 1] - c : 0.0;
      const double uy2 = !two_rows ? uy : second_row ? used + dy2 * dy2 : std::numeric_limits<double>::infinity();
      const Real u = Real(uy), u2 = second_row ? Real(uy2) : u;
      const Index first = ((base * g.shape[L - 1] + i) - g.first_row) * g.row_stride + j0 - g.origin;
      alignas(64) Real w[S];
      SPHCORE_OMP_SIMD
      for (int l = 0; l < S; ++l) {
        const bool later = l >= kW;
        const bool inside = (later ? uy2 : uy) + dz2[l] <= reach2;
        const Real d = dr[l];
        const Real r = std::sqrt((later ? u2 : u) + d * d) * inverse_h;
        w[l] = norm * kernel.template f<D>(inside ? (kNarrow ? std::min(r, R) : r) : outside);
      }
      const int parts = S == kW || (two_rows && !second_row) ? 1 : 2;
      for (int part = 0; part < parts; ++part) {
        const Index at = first + (part ? second_offset : 0);
        Real* const values = g.out + at;
        const Real* const wp = w + part * kW;
        SPHCORE_OMP_SIMD
        for (int l = 0; l < kW; ++l) values[l] += A * wp[l];
        if (g.sums) {
          Real* const sums = g.sums + at;
          SPHCORE_OMP_SIMD
          for (int l = 0; l < kW; ++l) sums[l] += V * wp[l];
        }
      }
    }
  };
  if (width <= kW && !two_rows)
    steps(std::integral_constant<int, kW>{});
  else
    steps(std::integral_constant<int, 2 * kW>{});
  return true;
}

// The grid points of axis Axis within `extent` of the image coordinate c, and below them the
// later axes (scatter_axis).
template <int Axis, int D, class Real, class Kernel>
void scatter_image(const ScatterGrid<D, Real>& g, const Kernel& kernel, const ScatterParticle<D, Real>& p, Index p0,
                   Index p1, double used, Index base, double extent, double c) {
  const Index limit_lo = Axis == 0 ? p0 : 0, limit_hi = Axis == 0 ? p1 - 1 : g.shape[Axis] - 1;
  // The point indices i with |lo + (i + 1/2) spacing - c| <= extent (the extent carries the
  // margin of reach2, and the kernel is zero beyond its support anyway).
  const double from = (c - extent - g.lo[Axis]) * g.inverse_spacing[Axis] - 0.5;
  const double to = (c + extent - g.lo[Axis]) * g.inverse_spacing[Axis] - 0.5;
  if (!(from <= double(limit_hi) && to >= double(limit_lo))) return;
  const Index i0 = from <= double(limit_lo) ? limit_lo : ceil_index(from);
  const Index i1 = to >= double(limit_hi) ? limit_hi : floor_index(to);
  if constexpr (Axis + 1 < D) {
    if constexpr (Axis + 2 == D) {
      if (g.padded && p.image[D - 1] != p.kWalk && scatter_disc(g, kernel, p, i0, i1, used, base, c)) return;
    }
    for (Index i = i0; i <= i1; ++i) {
      const double d = g.points[Axis][i] - c;
      scatter_axis<Axis + 1>(g, kernel, p, p0, p1, used + d * d, base * g.shape[Axis] + i);
    }
  } else {
    if (i0 > i1) return;
    const Index first = (base - g.first_row) * g.row_stride + i0 - g.origin;
    scatter_row(g, kernel, p, first, i1 - i0 + 1, g.points[Axis][i0] - c, g.spacing[Axis], used);
  }
}

// Visits the grid points of axes Axis.. within the particle's support (each periodic image
// whose support meets the grid), given the squared distance `used` on the earlier axes and the
// linear index `base` of the earlier axes.
template <int Axis, int D, class Real, class Kernel>
void scatter_axis(const ScatterGrid<D, Real>& g, const Kernel& kernel, const ScatterParticle<D, Real>& p, Index p0,
                  Index p1, double used, Index base) {
  const double remaining = p.reach2 - used;
  if (remaining < 0) return;
  const double extent = Axis == 0 ? p.reach : std::sqrt(remaining);  // used = 0 on axis 0
  const double length = g.box.length[Axis];
  if (Axis == 0 || p.image[Axis] != p.kWalk) {  // one image (always on open axes): no walk
    const Index k = Axis == 0 ? 0 : p.image[Axis];
    scatter_image<Axis>(g, kernel, p, p0, p1, used, base, extent,
                        p.position[Axis] + (k != 0 ? double(k) * length : 0.0));
    return;
  }
  const double top = g.lo[Axis] + double(g.shape[Axis]) * g.spacing[Axis];
  const Index k_first = clamped_index(std::ceil((g.lo[Axis] - extent - p.position[Axis]) / length));
  const Index k_last = clamped_index(std::floor((top + extent - p.position[Axis]) / length));
  ImageWalk images(p.position[Axis], extent, length, g.lo[Axis], g.spacing[Axis], g.shape[Axis], k_first, k_last);
  for (Index k; images.next(k);)
    scatter_image<Axis>(g, kernel, p, p0, p1, used, base, extent,
                        p.position[Axis] + (k != 0 ? double(k) * length : 0.0));
}

// The periodic images of p along each axis after the first within its whole reach: p.image.
template <int D, class Real>
void find_images(const ScatterGrid<D, Real>& g, ScatterParticle<D, Real>& p) {
  const double reach = p.reach;
  for (int a = 1; a < D; ++a) {
    p.image[a] = 0;
    if (!g.box.periodic(a)) continue;
    const double length = g.box.length[a], top = g.lo[a] + double(g.shape[a]) * g.spacing[a];
    const double x = p.position[a];
    // Image 0 alone (the usual case, without a division): it meets the grid, its neighbours don't.
    if (x + reach >= g.lo[a] && x - reach <= top && x + length - reach > top && x - length + reach < g.lo[a]) continue;
    const Index k_first = clamped_index(std::ceil((g.lo[a] - reach - p.position[a]) / length));
    const Index k_last = clamped_index(std::floor((top + reach - p.position[a]) / length));
    // None (k_first > k_last): image k_first lies wholly beyond the grid, and meets no point.
    p.image[a] = k_first >= k_last ? k_first : p.kWalk;
  }
}

// The planes of axis 0 per scatter task (points of axis 0 in 1D): see scatter_to_grid.
template <int D>
Index scatter_run(const PerAxis<Index, D>& shape, int workers, Index bytes_per_point) {
  if (D == 1) return 256;
  constexpr Index kCopyBytes = Index(4) << 20, kMaxRun = 32, kTasksPerWorker = 8;
  Index plane = shape[D - 1] + lanes::kWidth;  // a plane of a thread's padded copy, in points
  for (int a = 1; a + 1 < D; ++a) plane *= shape[a];
  const Index by_memory = kCopyBytes / std::max<Index>(1, plane * bytes_per_point);
  const Index by_balance = shape[0] / (kTasksPerWorker * Index(std::max(workers, 1)));
  return std::max<Index>(1, std::min({by_memory, by_balance, kMaxRun}));
}

// NeighbourSum::scatter_to_grid (interpolate.hpp), on the search and the sorted h. The sums, the
// kernel and the grid are in Real (the kernel's scalar type), the positions and the pruning of
// rows and images in float64.
template <int D, class Kernel, class Real, class StopFn>
bool scatter_to_grid(const LevelledGrid<D>& search, ParticleH particle_h, const Kernel& kernel,
                     FieldsRef<double> fields, ColumnRef<double> volumes, const PerAxis<double, D>& lo,
                     const PerAxis<double, D>& spacing, const PerAxis<Index, D>& shape, bool normalize, int threads,
                     Real* values, StopFn&& should_stop) {
  static_assert(std::is_same_v<typename Kernel::scalar_type, Real>,
                "the grid's values and the kernel must have the same scalar type");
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
  std::fill(values, values + m * nf, Real(0));
  std::vector<Real> kernel_sum(normalize ? static_cast<std::size_t>(m) : 0, Real(0));
  constexpr double R = double(Kernel::radius());
  const auto& order = search.order();
  const double sigma = double(kernel.sigma(D));
  // Per particle, in slot order: V_j, V_j A_j, 1 / h_j and sigma / h_j^D.
  std::vector<Real> weight(static_cast<std::size_t>(n)), weighted(static_cast<std::size_t>(n * nf));
  std::vector<Real> inverse_h(static_cast<std::size_t>(n)), norm(static_cast<std::size_t>(n));
  SPHCORE_OMP_PARALLEL_FOR(schedule(static) num_threads(usable_threads(threads)))
  for (Index s = 0; s < n; ++s) {
    weight[s] = Real(volumes(order[s]));
    for (Index f = 0; f < nf; ++f) weighted[s * nf + f] = Real(volumes(order[s]) * fields(order[s], f));
    const double h = particle_h(s);
    inverse_h[s] = Real(1.0 / h);
    norm[s] = Real(sigma * inverse_power<D>(h));
  }
  // Tasks are runs of points along axis 0 (slabs of `run` planes in 2D and 3D). Every image along
  // axis 0 of a particle whose support reaches a grid point is listed under each task it reaches,
  // so a task visits exactly the particles that touch it, in slot order: the work is the pairs,
  // however the smoothing lengths are spread (a list by position alone would make every task scan
  // the particles within the largest support). The list is built on the threads, in slot order:
  // each particle's images counted, then written, then listed under their tasks. A point's sum
  // runs over the particles that reach it in slot order whatever the run, so the run is free:
  // slabs of several planes fetch and set up a particle once for all its planes in the slab
  // (2.5 times fewer visits than one plane per task), kept to 4 MiB of a thread's copy and to
  // eight tasks per thread for the balance of clustered sets.
  const int workers = usable_threads(threads);
  const Index run = scatter_run<D>(shape, workers, Index(sizeof(Real)) * (normalize ? 2 : 1));
  const Index tasks = (shape[0] + run - 1) / run;
  // Calls emit(shift, first point, last point along axis 0) for each image of particle s that reaches the grid.
  auto images_of = [&](Index s, auto&& emit) {
    const double reach = R * particle_h(s);
    const double margin = reach * (1 + 1e-12);
    const double x0 = search.coordinate(0)[s];
    Index k_first = 0, k_last = 0;
    if (box.periodic(0)) {
      const double L = box.length[0];
      k_first = clamped_index(std::ceil((lo[0] - reach - x0) / L));
      k_last = clamped_index(std::floor((lo[0] + double(shape[0]) * spacing[0] + reach - x0) / L));
    }
    ImageWalk walk(x0, reach, box.length[0], lo[0], spacing[0], shape[0], k_first, k_last);
    for (Index k; walk.next(k);) {
      const double shift = box.periodic(0) ? double(k) * box.length[0] : 0.0;
      const double pos = x0 + shift;
      // The grid points i of axis 0 with |lo + (i + 1/2) spacing - pos| <= reach (and a margin).
      const double from = (pos - margin - lo[0]) / spacing[0] - 0.5;
      const double to = (pos + margin - lo[0]) / spacing[0] - 0.5;
      if (!(from <= double(shape[0] - 1) && to >= 0.0)) continue;
      const Index i0 = from <= 0.0 ? 0 : ceil_index(from);
      const Index i1 = to >= double(shape[0] - 1) ? shape[0] - 1 : floor_index(to);
      if (i0 <= i1) emit(shift, i0, i1);
    }
  };
  const ImageList images = list_images(n, workers, images_of);
  std::vector<Index> task_start, entries;
  list_by_bucket(images.first.data(), images.last.data(), images.size(), tasks, workers, task_start, entries, run);
  std::array<std::vector<double>, D> coordinates;  // the grid points' coordinates on each axis
  ScatterGrid<D, Real> grid{box, {}, lo, spacing, {}, shape, nf, values, normalize ? kernel_sum.data() : nullptr};
  grid.row_stride = D == 1 ? 0 : shape[D - 1];
  for (int a = 0; a < D; ++a) {
    grid.inverse_spacing[a] = 1.0 / spacing[a];
    coordinates[a].resize(static_cast<std::size_t>(shape[a]));
    for (Index i = 0; i < shape[a]; ++i) coordinates[a][i] = lo[a] + (double(i) + 0.5) * spacing[a];
    grid.points[a] = coordinates[a].data();
  }
  const Simd simd = simd_selected();
  // float32 fills sixteen lanes with two rows where they fit one register (AVX-512).
  grid.two_rows = std::is_same_v<Real, float> && simd == Simd::avx512;
  constexpr Index kPrefetch = 8;  // entries ahead whose particle is fetched

  // With one field, each task sums into its thread's zeroed copy of its points, rows padded by
  // a lane group, and copies them out after: plane_rows rows of `row` points per plane.
  const bool padded = nf == 1;
  const Index row = D == 1 ? run : shape[D - 1];
  Index plane_rows = 1;
  for (int a = 1; a + 1 < D; ++a) plane_rows *= shape[a];
  const Index stride = row + lanes::kWidth;

  Interrupt interrupt(should_stop);
  {
    std::exception_ptr error;
    SPHCORE_OMP(parallel num_threads(usable_threads(threads)))
    {
      std::vector<Real> copy, copy_sums;
      ScatterGrid<D, Real> mine = grid;
      if (padded) {
        copy.resize(static_cast<std::size_t>((D == 1 ? 1 : run) * plane_rows * stride));
        if (normalize) copy_sums.resize(copy.size());
        mine.out = copy.data();
        mine.sums = normalize ? copy_sums.data() : nullptr;
        mine.row_stride = D == 1 ? 0 : stride;
        mine.padded = true;
      }
      SPHCORE_OMP_FOR(schedule(dynamic, 1))
      for (Index task = 0; task < tasks; ++task) {
        if (interrupt.stopped()) continue;
        try {
          const Index p0 = task * run, p1 = std::min(shape[0], p0 + run);
          if (padded) {
            std::fill(copy.begin(), copy.end(), Real(0));
            std::fill(copy_sums.begin(), copy_sums.end(), Real(0));
            mine.first_row = D == 1 ? 0 : p0 * plane_rows;
            mine.origin = D == 1 ? p0 : 0;
          }
          // The task's loops compiled for the instruction set of the call (the row loop
          // vectorises at its width); lane-wise updates in a fixed order, so every set gives the
          // same sums.
          lanes::with_lanes(simd, [&](auto) {
            DiscColumns<Real> columns;
            PerAxis<const double*, D> coordinate;
            for (int a = 0; a < D; ++a) coordinate[a] = search.coordinate(a);
            const Index e_end = task_start[task + 1];
            for (Index e = task_start[task]; e < e_end; ++e) {
              // A task's particles lie anywhere in the arrays: fetch those a few entries on
              // while this one is drawn.
              if (e + kPrefetch < e_end) {
                const Index ahead = images.particle[entries[e + kPrefetch]];
                for (int a = 0; a < D; ++a) __builtin_prefetch(coordinate[a] + ahead);
                if (particle_h.sorted) __builtin_prefetch(particle_h.sorted + ahead);
                __builtin_prefetch(inverse_h.data() + ahead);
                __builtin_prefetch(norm.data() + ahead);
                __builtin_prefetch(weight.data() + ahead);
                __builtin_prefetch(weighted.data() + ahead * nf);
              }
              const Index entry = entries[e];
              const Index s = images.particle[entry];
              const double h = particle_h(s);
              Vector<double, D> pos;
              for (int a = 0; a < D; ++a) pos[a] = coordinate[a][s];
              pos[0] += images.shift[entry];
              columns.state = DiscColumns<Real>::unset;
              const double reach2 = (R * h) * (R * h) * (1 + 1e-12);
              ScatterParticle<D, Real> particle{pos,     reach2,    std::sqrt(reach2),        {},      inverse_h[s],
                                                norm[s], weight[s], weighted.data() + s * nf, &columns};
              find_images(mine, particle);
              scatter_axis<0>(mine, kernel, particle, p0, p1, 0.0, Index(0));
            }
          });
          if (padded) {  // the task's points: the rows of its planes (one run in 1D) from its copy
            const Index count = D == 1 ? p1 - p0 : row, rows = D == 1 ? 1 : (p1 - p0) * plane_rows;
            const Index first = D == 1 ? p0 : p0 * plane_rows * row;
            for (Index r = 0; r < rows; ++r) {
              std::copy_n(copy.data() + r * stride, count, values + first + r * row);
              if (normalize) std::copy_n(copy_sums.data() + r * stride, count, kernel_sum.data() + first + r * row);
            }
          }
          interrupt.poll();
        } catch (...) {
          SPHCORE_OMP(critical(sphcore_scatter_error))
          if (!error) error = std::current_exception();
        }
      }
    }
    if (error) std::rethrow_exception(error);
  }
  if (interrupt.stopped()) return false;
  if (normalize) {
    const Real nan = std::numeric_limits<Real>::quiet_NaN();
    for (Index i = 0; i < m; ++i)
      for (Index f = 0; f < nf; ++f) values[i * nf + f] = kernel_sum[i] != 0 ? values[i * nf + f] / kernel_sum[i] : nan;
  }
  return true;
}

}  // namespace detail
}  // namespace sphcore
