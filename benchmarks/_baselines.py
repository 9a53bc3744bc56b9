"""Baselines for the benchmarks: cKDTree + NumPy, a numba cell list, sarracen and swiftsimio.

The numba cell list is written as a user who knows numba would write it: compiled with
``fastmath=True`` (and ``parallel=True`` with ``prange`` over the query points for the threaded
runs), particles sorted by cell with a counting sort, cells at least 2h wide so that the 27 cells
around a query's cell hold its whole support, and the three cells of each (y, z) row scanned as one
contiguous span of the sorted arrays. With h per particle the particles are split into levels of
h within a factor 2 (h_max / 2^(k+1) < h <= h_max / 2^k), each with its own grid of cells at least
2 h_max(level) wide over the level's bounding box (and no more cells than particles), and every
query scans its 27 cells on each level. Building the cells is part of every timed run, as it is
for sphcore.

The numba environment variable NUMBA_CPU_NAME (e.g. ``haswell`` for AVX2 code only) must be set
before numba is imported; the scripts re-execute themselves with it for ``--numba-cpu``.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from _problems import RADIUS, Problem

VALUES, GRADIENT, LINEAR = 0, 1, 2
MODES = {"values": VALUES, "gradient": GRADIENT, "linear": LINEAR}
MAX_LEVELS = 12


# -- cKDTree + NumPy ----------------------------------------------------------------------------


def m4_w(r, h):
    q = r / h
    a = np.clip(2.0 - q, 0.0, None)
    b = np.clip(1.0 - q, 0.0, None)
    return (a**3 / 4.0 - b**3) / (math.pi * h**3)


def kdtree_baseline(x, weight, h, at, chunk=8192):
    """sum_j weight_j W(|y - x_j|, h) for one h, with cKDTree ball queries and NumPy."""
    from scipy.spatial import cKDTree

    tree = cKDTree(x)
    out = np.empty(at.shape[0])
    for start in range(0, at.shape[0], chunk):
        y = at[start : start + chunk]
        lists = tree.query_ball_point(y, RADIUS * h, return_sorted=False)
        counts = np.fromiter((len(found) for found in lists), dtype=np.int64, count=len(lists))
        j = np.fromiter((k for found in lists for k in found), dtype=np.int64, count=int(counts.sum()))
        i = np.repeat(np.arange(len(lists)), counts)
        r = np.sqrt(np.sum((y[i] - x[j]) ** 2, axis=1))
        out[start : start + chunk] = np.bincount(i, weights=weight[j] * m4_w(r, h), minlength=len(lists))
    return out


# -- numba cell list ----------------------------------------------------------------------------


def numba_version() -> str | None:
    try:
        import numba
    except ImportError:
        return None
    return str(numba.__version__)


def _levels(h: np.ndarray, per_particle: bool) -> np.ndarray:
    if not per_particle:
        return np.zeros(h.shape[0], np.int64)
    level = np.floor(np.log2(np.max(h) / h)).astype(np.int64)
    return np.clip(level, 0, MAX_LEVELS - 1)


def _layout(x: np.ndarray, h: np.ndarray, level: np.ndarray):
    """Per level: lower corner, cells per unit length, cells per axis, first cell's index."""
    used = np.unique(level)
    lo = np.zeros((used.size, 3))
    inv = np.ones((used.size, 3))
    nc = np.ones((used.size, 3), np.int64)
    remap = np.full(MAX_LEVELS, -1, np.int64)
    for k, lev in enumerate(used):
        remap[lev] = k
        mine = level == lev
        pts = x[mine]
        lo[k] = pts.min(axis=0)
        extent = np.maximum(pts.max(axis=0) - lo[k], 1e-300)
        width = RADIUS * float(np.max(h[mine]))
        # At least 2 h_max(level) wide, and no more cells than the level's particles.
        width = max(width, (float(np.prod(extent)) / pts.shape[0]) ** (1.0 / 3.0))
        nc[k] = np.maximum(1, np.floor(extent / width)).astype(np.int64)
        inv[k] = nc[k] / extent
    offset = np.zeros(used.size + 1, np.int64)
    offset[1:] = np.cumsum(np.prod(nc, axis=1))
    return lo, inv, nc, offset, remap[level]


_COMPILED: dict[Any, Any] = {}


def _sorter():
    import numba

    if "sort" in _COMPILED:
        return _COMPILED["sort"]

    @numba.njit(fastmath=True, cache=False)
    def sort_by_cell(x, h, vol, f, level, lo, inv, nc, offset):
        n = x.shape[0]
        key = np.empty(n, np.int64)
        start = np.zeros(offset[-1] + 1, np.int64)
        for p in range(n):
            k = level[p]
            cx = min(nc[k, 0] - 1, int((x[p, 0] - lo[k, 0]) * inv[k, 0]))
            cy = min(nc[k, 1] - 1, int((x[p, 1] - lo[k, 1]) * inv[k, 1]))
            cz = min(nc[k, 2] - 1, int((x[p, 2] - lo[k, 2]) * inv[k, 2]))
            key[p] = offset[k] + (cz * nc[k, 1] + cy) * nc[k, 0] + cx
            start[key[p] + 1] += 1
        for c in range(offset[-1]):
            start[c + 1] += start[c]
        fill = start[:-1].copy()
        xs = np.empty((n, 3))
        hs = np.empty(n)
        vs = np.empty(n)
        fs = np.empty(n)
        ws = np.empty(n)
        for p in range(n):
            s = fill[key[p]]
            fill[key[p]] += 1
            xs[s, 0] = x[p, 0]
            xs[s, 1] = x[p, 1]
            xs[s, 2] = x[p, 2]
            hs[s] = h[p]
            vs[s] = vol[p]
            fs[s] = f[p]
            ws[s] = vol[p] * f[p]
        return start, xs, hs, vs, fs, ws

    _COMPILED["sort"] = sort_by_cell
    return sort_by_cell


def _gather(mode: int, per_particle: bool, parallel: bool):
    """The query loop, compiled for one output (mode), one or many h, serial or prange."""
    import numba

    signature = (mode, per_particle, parallel)
    if signature in _COMPILED:
        return _COMPILED[signature]
    inv_pi = 1.0 / math.pi
    reach = RADIUS

    def gather(at, lo, inv, nc, offset, start, xs, hs, vs, fs, ws, h0, max_condition, out):
        m = at.shape[0]
        nlev = lo.shape[0]
        ih0 = 1.0 / h0
        norm0 = inv_pi * ih0 * ih0 * ih0
        reach0 = reach * h0 * reach * h0
        for i in numba.prange(m):
            y0 = at[i, 0]
            y1 = at[i, 1]
            y2 = at[i, 2]
            count = 0
            s0 = 0.0
            a0 = 0.0
            g0 = 0.0
            g1 = 0.0
            g2 = 0.0
            # linear correction: sum V W d, sum V W d d^T, sum V A W d, sum V grad W (d = x_j - y)
            c0 = 0.0
            c1 = 0.0
            c2 = 0.0
            m00 = 0.0
            m01 = 0.0
            m02 = 0.0
            m11 = 0.0
            m12 = 0.0
            m22 = 0.0
            b0 = 0.0
            b1 = 0.0
            b2 = 0.0
            t0 = 0.0
            t1 = 0.0
            t2 = 0.0
            for k in range(nlev):
                cx = int(math.floor((y0 - lo[k, 0]) * inv[k, 0]))  # noqa: RUF046 (a float in numba)
                cy = int(math.floor((y1 - lo[k, 1]) * inv[k, 1]))  # noqa: RUF046 (a float in numba)
                cz = int(math.floor((y2 - lo[k, 2]) * inv[k, 2]))  # noqa: RUF046 (a float in numba)
                x_lo = max(cx - 1, 0)
                x_hi = min(cx + 1, nc[k, 0] - 1)
                y_lo = max(cy - 1, 0)
                y_hi = min(cy + 1, nc[k, 1] - 1)
                z_lo = max(cz - 1, 0)
                z_hi = min(cz + 1, nc[k, 2] - 1)
                if x_lo > x_hi or y_lo > y_hi or z_lo > z_hi:
                    continue
                for ez in range(z_lo, z_hi + 1):
                    for ey in range(y_lo, y_hi + 1):
                        row = offset[k] + (ez * nc[k, 1] + ey) * nc[k, 0]
                        for s in range(start[row + x_lo], start[row + x_hi + 1]):
                            d0 = y0 - xs[s, 0]
                            d1 = y1 - xs[s, 1]
                            d2 = y2 - xs[s, 2]
                            r2 = d0 * d0 + d1 * d1 + d2 * d2
                            if per_particle:
                                hj = hs[s]
                                if r2 > reach * reach * hj * hj:
                                    continue
                                ih = 1.0 / hj
                                norm = inv_pi * ih * ih * ih
                            else:
                                if r2 > reach0:
                                    continue
                                ih = ih0
                                norm = norm0
                            r = math.sqrt(r2)
                            q = r * ih
                            a = 2.0 - q
                            if mode == 0:
                                w = 0.25 * a * a * a
                                if q < 1.0:
                                    b = 1.0 - q
                                    w -= b * b * b
                                a0 += ws[s] * (norm * w)
                            else:
                                dw = -0.75 * a * a
                                if q < 1.0:
                                    b = 1.0 - q
                                    dw += 3.0 * b * b
                                slope = norm * ih * dw / r if r > 0.0 else 0.0
                                if mode == 1:
                                    sw = ws[s] * slope
                                    g0 += sw * d0
                                    g1 += sw * d1
                                    g2 += sw * d2
                                else:
                                    w = 0.25 * a * a * a
                                    if q < 1.0:
                                        b = 1.0 - q
                                        w -= b * b * b
                                    w *= norm
                                    count += 1
                                    vw = vs[s] * w
                                    vaw = ws[s] * w
                                    s0 += vw
                                    a0 += vaw
                                    # d = x_j - y = -(d0, d1, d2)
                                    c0 -= vw * d0
                                    c1 -= vw * d1
                                    c2 -= vw * d2
                                    m00 += vw * d0 * d0
                                    m01 += vw * d0 * d1
                                    m02 += vw * d0 * d2
                                    m11 += vw * d1 * d1
                                    m12 += vw * d1 * d2
                                    m22 += vw * d2 * d2
                                    b0 -= vaw * d0
                                    b1 -= vaw * d1
                                    b2 -= vaw * d2
                                    sv = vs[s] * slope
                                    sa = ws[s] * slope
                                    t0 += sv * d0
                                    t1 += sv * d1
                                    t2 += sv * d2
                                    g0 += sa * d0
                                    g1 += sa * d1
                                    g2 += sa * d2
            if mode == 0:
                out[i, 0] = a0
            elif mode == 1:
                out[i, 0] = g0
                out[i, 1] = g1
                out[i, 2] = g2
            else:
                if s0 == 0.0:
                    out[i, 0] = np.nan
                    out[i, 1] = np.nan
                    out[i, 2] = np.nan
                    continue
                mean = a0 / s0
                # Shepard gradient, the fallback
                r0 = (g0 - mean * t0) / s0
                r1 = (g1 - mean * t1) / s0
                r2_ = (g2 - mean * t2) / s0
                if count >= 4:
                    c0 /= s0
                    c1 /= s0
                    c2 /= s0
                    # centred covariance C and right-hand side sum V A W e / s0
                    k00 = m00 / s0 - c0 * c0
                    k01 = m01 / s0 - c0 * c1
                    k02 = m02 / s0 - c0 * c2
                    k11 = m11 / s0 - c1 * c1
                    k12 = m12 / s0 - c1 * c2
                    k22 = m22 / s0 - c2 * c2
                    e0 = b0 / s0 - mean * c0
                    e1 = b1 / s0 - mean * c1
                    e2 = b2 / s0 - mean * c2
                    spread = k00 + k11 + k22
                    if spread > 0.0:
                        # smallest eigenvalue of C / spread (trigonometric form for 3x3 symmetric)
                        u00 = k00 / spread
                        u11 = k11 / spread
                        u22 = k22 / spread
                        u01 = k01 / spread
                        u02 = k02 / spread
                        u12 = k12 / spread
                        p1 = u01 * u01 + u02 * u02 + u12 * u12
                        qm = (u00 + u11 + u22) / 3.0
                        p2 = (u00 - qm) ** 2 + (u11 - qm) ** 2 + (u22 - qm) ** 2 + 2.0 * p1
                        p = math.sqrt(p2 / 6.0)
                        if p > 0.0:
                            v00 = (u00 - qm) / p
                            v11 = (u11 - qm) / p
                            v22 = (u22 - qm) / p
                            v01 = u01 / p
                            v02 = u02 / p
                            v12 = u12 / p
                            det = (
                                v00 * (v11 * v22 - v12 * v12)
                                - v01 * (v01 * v22 - v12 * v02)
                                + v02 * (v01 * v12 - v11 * v02)
                            )
                            half = min(1.0, max(-1.0, det / 2.0))
                            phi = math.acos(half) / 3.0
                            lam = qm + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
                        else:
                            lam = qm
                        condition = (
                            (1.0 + (c0 * c0 + c1 * c1 + c2 * c2) / spread) / lam if lam > 1e-12 else np.inf
                        )
                        if condition <= max_condition:
                            i00 = k11 * k22 - k12 * k12
                            i01 = k02 * k12 - k01 * k22
                            i02 = k01 * k12 - k02 * k11
                            i11 = k00 * k22 - k02 * k02
                            i12 = k01 * k02 - k00 * k12
                            i22 = k00 * k11 - k01 * k01
                            det = k00 * i00 + k01 * i01 + k02 * i02
                            r0 = (i00 * e0 + i01 * e1 + i02 * e2) / det
                            r1 = (i01 * e0 + i11 * e1 + i12 * e2) / det
                            r2_ = (i02 * e0 + i12 * e1 + i22 * e2) / det
                out[i, 0] = r0
                out[i, 1] = r1
                out[i, 2] = r2_

    compiled = numba.njit(fastmath=True, parallel=parallel, cache=False)(gather)
    _COMPILED[signature] = compiled
    return compiled


def numba_cell_list(problem: Problem, mode: str, threads: int) -> Callable[[], np.ndarray]:
    """A function that builds the cells and evaluates `mode` at the problem's grid points."""
    import numba

    code = MODES[mode]
    per_particle = problem.per_particle
    parallel = threads != 1
    h = problem.h_array
    h0 = float(h[0])
    vol = problem.volumes
    at = problem.at
    sort_by_cell = _sorter()
    gather = _gather(code, per_particle, parallel)
    width = 1 if code == VALUES else 3
    count = numba.config.NUMBA_NUM_THREADS if threads == -1 else threads

    def run() -> np.ndarray:
        if parallel:
            numba.set_num_threads(count)
        level = _levels(h, per_particle)
        lo, inv, nc, offset, index = _layout(problem.x, h, level)
        start, xs, hs, vs, fs, ws = sort_by_cell(problem.x, h, vol, problem.f, index, lo, inv, nc, offset)
        out = np.empty((at.shape[0], width))
        gather(at, lo, inv, nc, offset, start, xs, hs, vs, fs, ws, h0, 1e10, out)
        return out[:, 0] if width == 1 else out

    return run


def compile_numba(problem: Problem, mode: str, threads: int) -> None:
    """Compiles the numba functions for these types outside any timing, on a small subset."""
    small = Problem(
        problem.name,
        problem.x[:200],
        problem.h if not problem.per_particle else problem.h_array[:200],
        problem.masses[:200],
        problem.densities[:200],
        problem.f[:200],
        problem.grid,
        problem.at[:50],
    )
    numba_cell_list(small, mode, threads)()


# -- sarracen and swiftsimio ---------------------------------------------------------------------


def sarracen_version() -> str | None:
    try:
        import sarracen
    except Exception:  # noqa: BLE001 - any failure to import means: not available
        return None
    return str(getattr(sarracen, "__version__", "?"))


def swiftsimio_version() -> str | None:
    try:
        import swiftsimio
    except Exception:  # noqa: BLE001
        return None
    return str(getattr(swiftsimio, "__version__", "?"))


def sarracen_frame(problem: Problem) -> Any:
    """The problem's particles as a SarracenDataFrame: x, y, z, h, m, rho and the field f."""
    import sarracen

    return sarracen.SarracenDataFrame(
        {
            "x": problem.x[:, 0],
            "y": problem.x[:, 1],
            "z": problem.x[:, 2],
            "h": problem.h_array,
            "m": problem.masses,
            "rho": problem.densities,
            "f": problem.f,
        },
        params={"mass": 1.0 / problem.n},
    )


def sarracen_grid(problem: Problem, threads: int) -> Callable[[], np.ndarray]:
    """sarracen's interpolate_3d_grid (its CPU backend, numba) on the problem's arrays: the same
    sum m_j / rho_j f_j W(y - x_j, h_j) with the same cubic spline (M4), unnormalised, at the same
    cell centres; returned in sphcore's axis order (x, y, z)."""
    import numba
    from sarracen.interpolate import interpolate_3d_grid

    g = problem.grid
    data = sarracen_frame(problem)
    count = numba.config.NUMBA_NUM_THREADS if threads == -1 else threads

    def run() -> np.ndarray:
        numba.set_num_threads(count)
        grid = interpolate_3d_grid(
            data,
            "f",
            x_pixels=g,
            y_pixels=g,
            z_pixels=g,
            xlim=(0.0, 1.0),
            ylim=(0.0, 1.0),
            zlim=(0.0, 1.0),
            backend="cpu",
            normalize=False,
        )
        return np.ascontiguousarray(np.transpose(grid, (2, 1, 0)))

    return run


def swiftsimio_grid(problem: Problem, threads: int) -> Callable[[], np.ndarray]:
    """swiftsimio's voxel-grid scatter backend (numba; ``scatter`` on one thread, ``scatter_parallel``
    otherwise) with the same support: its Wendland C2 kernel reaches kernel_gamma * h_swift, so
    h_swift = 2 h / kernel_gamma. Not the same answer (another kernel, float32 grid, kernels
    narrower than a voxel deposited into one voxel): a throughput comparison only."""
    import numba
    from swiftsimio.visualisation.slice_backends.sph import kernel_gamma
    from swiftsimio.visualisation.volume_render_backends import backends, backends_parallel

    backend = backends["scatter"] if threads == 1 else backends_parallel["scatter"]
    x = np.ascontiguousarray(problem.x[:, 0])
    y = np.ascontiguousarray(problem.x[:, 1])
    z = np.ascontiguousarray(problem.x[:, 2])
    weight = (problem.volumes * problem.f).astype(np.float32)
    h = (RADIUS * problem.h_array / float(kernel_gamma)).astype(np.float32)
    count = numba.config.NUMBA_NUM_THREADS if threads == -1 else threads

    def run() -> np.ndarray:
        numba.set_num_threads(count)
        return backend(x, y, z, weight, h, problem.grid)

    return run
