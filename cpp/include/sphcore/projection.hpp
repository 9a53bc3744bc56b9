// Projected images of 3-D particle data: the line-of-sight integral of a field through every
// pixel of a regular image.
//
// The particles come with their coordinates in the image plane (x_j, y_j: the caller has
// rotated them; the coordinate along the line of sight does not enter), a smoothing length h_j
// and per field a coefficient c_j (V_j A_j, or w_j V_j A_j for a weighted image). The image is
// nx by ny pixels from lo with the given spacing, stored row by row (row iy at y = lo_y + (iy +
// 1/2) spacing_y), each pixel F values. Per pixel P:
//   pencil  sum_j c_j F_j(pixel centre),   F_j(s) = int W(|s - x_j|, z; h_j) dz, the column
//   pixel   sum_j c_j (1 / |P|) int_P F_j,  the column averaged over the pixel, exactly
// F_j = F(|s - x_j| / h_j) / h_j^2 with the kernel's column F in units of h (imaging/columns.hpp).
// The pixel image times the pixel area sums to sum_j c_j over every particle whose support lies
// inside the image, at any h: what the pencil image loses or gains on particles smaller than a
// pixel, the pixel image keeps. With `weights` (w_j V_j per particle) each pixel is divided by
// the same sum of w_j V_j: a weighted mean along the line of sight, NaN where no particle
// reaches. Periodic axes (period > 0) add each particle's images along x and y.
//
// Threads: each run of a few rows of pixels is one task, which visits the particles reaching it
// in index order and writes its own rows, so images are bit-identical for any thread count.
// should_stop() is polled between runs, as in interpolate.hpp.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <exception>
#include <limits>
#include <stdexcept>
#include <type_traits>
#include <vector>

#include "sphcore/detail/counting_sort.hpp"
#include "sphcore/engine/context.hpp"
#include "sphcore/imaging/columns.hpp"
#include "sphcore/pairs/lanes.hpp"
#include "sphcore/types.hpp"

SPHCORE_LANES_CODE_BEGIN

namespace sphcore {

enum class ProjectionMethod { pencil, pixel };

/// The image: pixel (ix, iy) covers lo + [i, i + 1) spacing on each axis (x first).
struct ImageGeometry {
  std::array<double, 2> lo{};
  std::array<double, 2> spacing{};
  std::array<Index, 2> shape{};    // nx, ny
  std::array<double, 2> period{};  // a periodic length along x, y; 0 on open axes
};

/// The particles of a projection: x, y and h (h_count 1 or n) of n particles, `fields`
/// coefficients per particle (row-major n by fields), and weights (n, or null).
struct ProjectedParticles {
  const double* x = nullptr;
  const double* y = nullptr;
  const double* h = nullptr;
  Index h_count = 1;
  Index n = 0;
  const double* coefficients = nullptr;
  Index fields = 1;
  const double* weights = nullptr;
};

namespace detail {

// The particles' rows of the image: the range of rows (a row iy spans [lo + iy, lo + iy + 1)
// spacing) within reach of each periodic image along y, for the pencil the rows whose centre is.
template <class Emit>
void rows_of(double y, double reach, const ImageGeometry& g, ProjectionMethod method, Emit&& emit) {
  const double lo = g.lo[1], dy = g.spacing[1], L = g.period[1];
  const Index ny = g.shape[1];
  Index k_first = 0, k_last = 0;
  if (L > 0) {
    k_first = clamped_index(std::ceil((lo - reach - y) / L));
    k_last = clamped_index(std::floor((lo + double(ny) * dy + reach - y) / L));
  }
  const double half = method == ProjectionMethod::pencil ? 0.5 : 0.0;
  for (Index k = k_first; k <= k_last; ++k) {
    const double shift = L > 0 ? double(k) * L : 0.0, c = y + shift;
    const double from = (c - reach - lo) / dy - half, to = (c + reach - lo) / dy - half;
    if (!(from <= double(ny - 1) + (1 - half) && to >= 0.0)) continue;
    const Index i0 = from <= 0.0 ? 0 : (method == ProjectionMethod::pencil ? ceil_index(from) : floor_index(from));
    const Index i1 = to >= double(ny - 1) ? ny - 1 : floor_index(to);
    if (i0 <= i1) emit(shift, i0, i1);
  }
}

// Rows of pixels a task owns: rows first..last, whose values start at `out` (nx * fields per
// row) and sums at `sums` (nx per row, or null), with scratch room for two rows of edges and
// the pencil's batch.
struct PencilBatch;
struct ImageRun {
  Index first, last;
  double* out;
  double* sums;
  double* below;          // nx values
  double* above;          // nx values
  const double* offsets;  // nx + 8 values: 0, 1, 2, ...
  double* edges;          // nx + 2 values: the pixel method's column lines
  double* fluxes;         // nx + 2 values
  ColumnTables::EdgeScratch* scratch;
  PencilBatch* batch;

  // amount times a particle's coefficients c (nf of them) added to pixel (ix, iy), and times its
  // weight to the pixel's sum.
  void add(Index nx, Index nf, Index iy, Index ix, const double* c, double weight, double amount) const {
    double* o = out + ((iy - first) * nx + ix) * nf;
    for (Index f = 0; f < nf; ++f) o[f] += c[f] * amount;
    if (sums) sums[(iy - first) * nx + ix] += weight * amount;
  }
};

// The pencil's pixels of a task, particle after particle and row after row, waiting for their
// columns: each row's pixels of a particle (a segment) put their w = (distance / h)^2 side by
// side in w, so that the columns of many rows and particles are evaluated in one long loop of
// lanes (rows of a few pixels, one after another, left the lanes idle on each row's dependent
// chain of a square root, a table row's load and a polynomial), then added to the image
// segment after segment, in the order the particles were visited.
struct PencilBatch {
  struct Segment {
    Index iy, i0, count, at;  // the row, its first pixel, how many, where their w start
    const double* c;          // the particle's coefficients
    double scale, weight;     // 1 / h^2, and the particle's weight
  };
  explicit PencilBatch(Index nx)
      : capacity(std::max<Index>(2048, nx + lanes::kWidth)),
        w(static_cast<std::size_t>(capacity + lanes::kWidth), 0.0),  // finite past any segment
        values(w.size()) {}
  Index capacity, size = 0;
  std::vector<double> w, values;
  std::vector<Segment> segments;
};

// The columns of the batch's w, added to the rows of `run` (nx pixels of nf values a row), and
// the batch emptied.
template <class Lanes>
SPHCORE_ALWAYS_INLINE void flush_pencil(const ColumnTables& tables, const ImageRun& run, Index nx, Index nf) {
  using V = typename Lanes::V;
  PencilBatch& batch = *run.batch;
  const double* values = batch.values.data();
  tables.template columns<Lanes>(batch.w.data(), batch.values.data(), batch.size);
  for (const PencilBatch::Segment& s : batch.segments) {
    const double* F = values + s.at;
    if (nf == 1 && !run.sums) {
      double* row = run.out + (s.iy - run.first) * nx + s.i0;
      const V c0 = Lanes::set1(s.c[0]), scale = Lanes::set1(s.scale);
      for (Index l = 0; l < s.count; l += lanes::kWidth) {
        const V amount = Lanes::mul(c0, Lanes::mul(Lanes::loadu(F + l), scale));
        Lanes::store_n(row + l, Lanes::add(Lanes::load_n(row + l, s.count - l), amount), s.count - l);
      }
    } else {
      for (Index l = 0; l < s.count; ++l)
        if (F[l] > 0) run.add(nx, nf, s.iy, s.i0 + l, s.c, s.weight, F[l] * s.scale);
    }
  }
  batch.size = 0;
  batch.segments.clear();
}

// The pixel method's flux up through the row line at y (in units of h from the particle) of the
// pixels first..last, between their column lines edges[ix - i0] and edges[ix + 1 - i0]: into
// line[ix - i0]. (A function and not a lambda: GCC compiles a lambda apart from the lanes' code.)
template <class Lanes>
SPHCORE_ALWAYS_INLINE void row_line_fluxes(const ColumnTables& tables, const double* edges, Index i0, double y,
                                           double* line, Index first, Index last, ColumnTables::EdgeScratch& scratch) {
  if (first > last) return;
  const double* from = edges + (first - i0);
  tables.template edges<Lanes>(&y, 0, from, from + 1, 1, last - first + 1, line + (first - i0), scratch);
}

// One particle image at (px, py) (its y image already chosen) added to the rows of `run`, over
// its images along x; the pencil's columns, and the points of the pixel method's edges, eight at
// a time in lanes L.
template <ProjectionMethod Method, class Lanes>
SPHCORE_ALWAYS_INLINE void project_run(const ColumnTables& tables, const ImageGeometry& g, const ImageRun& run,
                                       double px, double py, double h, const double* c, Index nf, double weight) {
  using V = typename Lanes::V;
  const double R = tables.radius(), reach = R * h, inverse_h = 1 / h;
  const double lo_x = g.lo[0], dx = g.spacing[0], L = g.period[0], lo_y = g.lo[1], dy = g.spacing[1];
  const Index nx = g.shape[0];
  Index k_first = 0, k_last = 0;
  if (L > 0) {
    k_first = clamped_index(std::ceil((lo_x - reach - px) / L));
    k_last = clamped_index(std::floor((lo_x + double(nx) * dx + reach - px) / L));
  }
  auto add = [&](Index iy, Index ix, double amount) { run.add(nx, nf, iy, ix, c, weight, amount); };
  // The run's rows that the support reaches.
  const Index r0 = std::max(run.first, clamped_index(std::floor((py - reach - lo_y) / dy)));
  const Index r1 = std::min(run.last, clamped_index(std::floor((py + reach - lo_y) / dy)));
  if constexpr (Method == ProjectionMethod::pencil) {
    const double scale = inverse_h * inverse_h;
    for (Index iy = r0; iy <= r1; ++iy) {
      const double v = lo_y + (double(iy) + 0.5) * dy - py;
      const double remaining = reach * reach * (1 + 1e-12) - v * v;
      if (remaining < 0) continue;
      const double extent = std::sqrt(remaining), v2 = v * v * scale;
      for (Index k = k_first; k <= k_last; ++k) {
        const double x = px + (L > 0 ? double(k) * L : 0.0);
        const double from = (x - extent - lo_x) / dx - 0.5, to = (x + extent - lo_x) / dx - 0.5;
        if (!(from <= double(nx - 1) && to >= 0.0)) continue;
        const Index i0 = from <= 0.0 ? 0 : ceil_index(from), i1 = to >= double(nx - 1) ? nx - 1 : floor_index(to);
        // w at the row's pixels i0..i1, eight at a time, into the batch. u at pixel i0 + l, its
        // centre's index i0 + l + 1/2 formed as a double (exactly, so that the centre is what any
        // image cut at these pixels computes) from l read as a double: AVX2 has no conversion
        // of 64-bit integers to doubles.
        const Index count = i1 - i0 + 1;
        PencilBatch& batch = *run.batch;
        if (batch.size + count > batch.capacity) flush_pencil<Lanes>(tables, run, nx, nf);
        const V first = Lanes::set1(double(i0) + 0.5), origin = Lanes::set1(lo_x), step = Lanes::set1(dx);
        const V centre = Lanes::set1(x), per_h = Lanes::set1(inverse_h), v2_lanes = Lanes::set1(v2);
        double* w = batch.w.data() + batch.size;
        for (Index l = 0; l < count; l += lanes::kWidth) {  // up to seven more, overwritten by the next
          const V index = Lanes::add(first, Lanes::loadu(run.offsets + l));
          const V u = Lanes::mul(Lanes::sub(Lanes::add(origin, Lanes::mul(index, step)), centre), per_h);
          Lanes::storeu(w + l, Lanes::add(Lanes::mul(u, u), v2_lanes));
        }
        batch.segments.push_back({iy, i0, count, batch.size, c, scale, weight});
        batch.size += count;
      }
    }
  } else {
    // The pixel's share of the particle (in units of h, so a fraction of 1) over the pixel's area:
    // the flux through its right and left edges (one per column line, shared along the row) and
    // through its top and bottom (one per row line, shared with the row above in the run).
    const double per_area = 1 / (dx * dy);
    auto edge_y = [&](Index j) { return (lo_y + double(j) * dy - py) * inverse_h; };
    for (Index k = k_first; k <= k_last; ++k) {
      const double x = px + (L > 0 ? double(k) * L : 0.0);
      const double from = (x - reach - lo_x) / dx, to = (x + reach - lo_x) / dx;
      if (!(from < double(nx) && to >= 0.0)) continue;
      const Index i0 = from <= 0.0 ? 0 : floor_index(from), i1 = to >= double(nx - 1) ? nx - 1 : floor_index(to);
      if (r0 == r1 && i0 == i1 && edge_y(r0) <= -R && edge_y(r0 + 1) >= R && from >= double(i0) &&
          to < double(i0 + 1)) {
        add(r0, i0, per_area);  // the whole support inside one pixel
        continue;
      }
      // The column lines i0..i1 + 1, in units of h from the particle.
      double* edges = run.edges;
      for (Index i = i0; i <= i1 + 1; ++i) edges[i - i0] = (lo_x + double(i) * dx - x) * inverse_h;
      // The pixels of row iy that the support's disc reaches, first..last (none: first > last).
      // The others have no mass inside and all their edges outside the support: their shares are
      // 0 (to rounding), and the boundary of the pixels kept, outside the support too, still has
      // the particle's whole flux through it.
      auto reached = [&](Index iy, Index& first, Index& last) {
        first = 1;
        last = 0;
        if (iy < r0 || iy > r1) return;
        const double ya = edge_y(iy), yb = edge_y(iy + 1);
        const double nearest = ya <= 0 && yb >= 0 ? 0.0 : std::min(std::abs(ya), std::abs(yb));
        const double half2 = R * R - nearest * nearest;
        if (half2 < 0) return;
        const double half = std::sqrt(half2) * h * (1 + 1e-12) + 1e-300;
        const double a = (x - half - lo_x) / dx, b = (x + half - lo_x) / dx;
        first = std::max(i0, a <= double(i0) ? i0 : floor_index(a));
        last = std::min(i1, b >= double(i1) ? i1 : floor_index(b));
      };
      double* below = run.below;
      double* above = run.above;
      double y0 = edge_y(r0);
      Index first = 0, last = 0;
      reached(r0, first, last);
      row_line_fluxes<Lanes>(tables, edges, i0, y0, below, first, last, *run.scratch);
      for (Index iy = r0; iy <= r1; ++iy) {
        const double y1 = edge_y(iy + 1);
        Index next_first = 0, next_last = 0;
        reached(iy + 1, next_first, next_last);
        // The line between this row and the next, for the pixels of either.
        const bool none = first > last, next_none = next_first > next_last;
        const Index line_first = none ? next_first : next_none ? first : std::min(first, next_first);
        const Index line_last = none ? next_last : next_none ? last : std::max(last, next_last);
        row_line_fluxes<Lanes>(tables, edges, i0, y1, above, line_first, line_last, *run.scratch);
        if (first <= last) {
          // The flux right through the column lines first..last + 1 between the row lines.
          double* fluxes = run.fluxes;
          tables.template edges<Lanes>(edges + (first - i0), 1, &y0, &y1, 0, last - first + 2, fluxes, *run.scratch);
          for (Index ix = first; ix <= last; ++ix) {
            // Not clamped at 0: at the rim of a support the share is the difference of fluxes
            // within their accuracy (~1e-12 of the particle) of each other, and clamping would
            // break the cancellation that makes the particle's pixels sum to all of it.
            const double share = fluxes[ix - first + 1] - fluxes[ix - first] + above[ix - i0] - below[ix - i0];
            if (share != 0) add(iy, ix, share * per_area);
          }
        }
        std::swap(below, above);
        y0 = y1;
        first = next_first;
        last = next_last;
      }
    }
  }
}

}  // namespace detail

/// The projected image of the particles (see the file's opening comment): out holds ny * nx *
/// fields values, row by row. Returns false when should_stop() stopped it (out then incomplete).
template <class Kernel, class StopFn>
bool project(const Kernel& kernel, const ProjectedParticles& p, const ImageGeometry& g, ProjectionMethod method,
             int threads, double* out, StopFn&& should_stop) {
  for (int a = 0; a < 2; ++a) {
    if (g.shape[a] < 1 || !(g.spacing[a] > 0) || !std::isfinite(g.lo[a]) || !(g.period[a] >= 0))
      throw std::invalid_argument("image shape, spacing and periods must be positive (periods >= 0)");
  }
  if (p.fields < 1 || p.n < 0 || (p.h_count != 1 && p.h_count != p.n))
    throw std::invalid_argument("particles need one h, or one per particle, and at least one field");
  const Index nx = g.shape[0], ny = g.shape[1], nf = p.fields;
  if (nx > std::numeric_limits<Index>::max() / 16 / ny / nf)
    throw std::invalid_argument("image too large: its pixel count overflows");
  std::fill(out, out + nx * ny * nf, 0.0);
  const detail::ColumnTables tables(kernel, method == ProjectionMethod::pixel);
  const double R = tables.radius();
  auto h_of = [&](Index j) { return p.h[p.h_count == 1 ? 0 : j]; };
  const int workers = detail::usable_threads(threads);
  const Simd simd = detail::simd_selected();
  auto images_of = [&](Index j, auto&& emit) { detail::rows_of(p.y[j], R * h_of(j) * (1 + 1e-12), g, method, emit); };
  const detail::ImageList images = detail::list_images(p.n, workers, images_of);
  // Tasks are runs of kRun rows: a particle's row lines inside a run are integrated once.
  constexpr Index kRun = 4;
  constexpr Index kPrefetch = 8;  // entries ahead whose particle is fetched
  const Index tasks = (ny + kRun - 1) / kRun;
  std::vector<Index> task_start, entries;
  detail::list_by_bucket(images.first.data(), images.last.data(), images.size(), tasks, workers, task_start, entries,
                         kRun);
  std::vector<double> sums(p.weights ? static_cast<std::size_t>(nx * ny) : 0, 0.0);
  detail::Interrupt interrupt(should_stop);
  std::exception_ptr error;
  SPHCORE_OMP(parallel num_threads(workers))
  {
    std::vector<double> scratch(static_cast<std::size_t>(5 * nx + 2 * lanes::kWidth + 4));
    double* offsets = scratch.data() + 2 * nx;
    double* edges = offsets + nx + lanes::kWidth;  // nx + 2 values, then nx + 2 fluxes
    detail::ColumnTables::EdgeScratch edge_scratch(tables);
    detail::PencilBatch batch(method == ProjectionMethod::pencil ? nx : 0);
    for (Index l = 0; l < nx + lanes::kWidth; ++l) offsets[l] = double(l);
    SPHCORE_OMP_FOR(schedule(dynamic, 1))
    for (Index task = 0; task < tasks; ++task) {
      if (interrupt.stopped()) continue;
      try {
        const Index first = task * kRun;
        const detail::ImageRun run{first,
                                   std::min(ny, first + kRun) - 1,
                                   out + first * nx * nf,
                                   p.weights ? sums.data() + first * nx : nullptr,
                                   scratch.data(),
                                   scratch.data() + nx,
                                   offsets,
                                   edges,
                                   edges + nx + 2,
                                   &edge_scratch,
                                   &batch};
        auto visit = [&](auto method_tag, auto lanes_type) {
          batch.size = 0;  // nothing left by a task that failed
          batch.segments.clear();
          const Index e_end = task_start[task + 1];
          for (Index e = task_start[task]; e < e_end; ++e) {
            // The particles of a task lie anywhere in the arrays: fetch those a few entries on
            // while this one is drawn (5-10 % of the pencil's time at N = 1e6).
            if (e + kPrefetch < e_end) {
              const Index ahead = images.particle[entries[e + kPrefetch]];
              __builtin_prefetch(p.x + ahead);
              __builtin_prefetch(p.y + ahead);
              __builtin_prefetch(p.coefficients + ahead * nf);
              if (p.h_count > 1) __builtin_prefetch(p.h + ahead);
            }
            const Index entry = entries[e], j = images.particle[entry];
            detail::project_run<decltype(method_tag)::value, decltype(lanes_type)>(
                tables, g, run, p.x[j], p.y[j] + images.shift[entry], h_of(j), p.coefficients + j * nf, nf,
                p.weights ? p.weights[j] : 0.0);
          }
          if constexpr (decltype(method_tag)::value == ProjectionMethod::pencil)
            detail::flush_pencil<decltype(lanes_type)>(tables, run, nx, nf);
        };
        using Pencil = std::integral_constant<ProjectionMethod, ProjectionMethod::pencil>;
        using Pixel = std::integral_constant<ProjectionMethod, ProjectionMethod::pixel>;
        if (method == ProjectionMethod::pencil)
          lanes::with_lanes(simd, [&](auto lanes_type) { visit(Pencil{}, lanes_type); });
        else
          lanes::with_lanes(simd, [&](auto lanes_type) { visit(Pixel{}, lanes_type); });
        interrupt.poll();
      } catch (...) {
        SPHCORE_OMP(critical(sphcore_projection_error))
        if (!error) error = std::current_exception();
      }
    }
  }
  if (error) std::rethrow_exception(error);
  if (interrupt.stopped()) return false;
  if (p.weights) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (Index i = 0; i < nx * ny; ++i)
      for (Index f = 0; f < nf; ++f) out[i * nf + f] = sums[i] != 0 ? out[i * nf + f] / sums[i] : nan;
  }
  return true;
}

}  // namespace sphcore

SPHCORE_LANES_CODE_END
