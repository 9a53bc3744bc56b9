"""Throughput of SPH summation interpolation: sphcore against two baselines in the same process.

The standard problem: N particles uniform in the unit cube (seed 42), m = 1/N, rho = 1, the field
f = sin(2 pi x) cos(2 pi y) + z, the M4 kernel with h such that ~57 particles lie within 2h, and
queries at the cell centres of a G^3 grid. Cases: N = 1e5, G = 64, and (with --large) N = 1e6,
G = 128.

For each method it prints the median wall time of repeated runs (building the neighbour
structure included), the peak resident memory above the process's level before the run, and the
in-support pair evaluations per second (pairs with |y - x_j| <= 2h, counted once, divided by the
time). The baselines are a scipy cKDTree + NumPy vectorised sum and a numba cell list (skipped
with a message if numba is not installed). All run on one thread unless --workers is given
(which applies to sphcore only; the baselines stay serial).

    python benchmarks/interpolate.py [--large] [--repeats 5] [--workers 1]
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import resource
import statistics
import sys
import time
from typing import Callable

import numpy as np

import sphcore

NEIGHBOURS = 57


def problem(n: int, grid: int):
    rng = np.random.default_rng(42)
    x = rng.random((n, 3))
    f = np.sin(2 * np.pi * x[:, 0]) * np.cos(2 * np.pi * x[:, 1]) + x[:, 2]
    # (4/3) pi (2h)^3 n = NEIGHBOURS at unit number density.
    h = 0.5 * (3.0 * NEIGHBOURS / (4.0 * math.pi * n)) ** (1.0 / 3.0)
    g = (np.arange(grid) + 0.5) / grid
    at = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    return x, f, h, at


# -- memory -------------------------------------------------------------------------------------


def _rss_kib(field: str) -> int | None:
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def _reset_peak() -> bool:
    """Resets the kernel's peak-RSS counter of this process (Linux >= 4.0)."""
    try:
        with open("/proc/self/clear_refs", "w") as refs:
            refs.write("5")
        return True
    except OSError:
        return False


def measure(run: Callable[[], np.ndarray], repeats: int) -> tuple[float, float, np.ndarray]:
    """Median wall time (s), peak memory above the starting level (MiB), last result."""
    times = []
    peak_mib = float("nan")
    result = None
    for _ in range(repeats):
        gc.collect()
        base = _rss_kib("VmRSS")
        resettable = _reset_peak()
        start = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - start)
        if resettable and base is not None:
            peak = _rss_kib("VmHWM")
            if peak is not None:
                peak_mib = (peak - base) / 1024.0 if math.isnan(peak_mib) else max(peak_mib, (peak - base) / 1024.0)
        del result
        result = None
    result = run()
    return statistics.median(times), peak_mib, result


# -- baselines ----------------------------------------------------------------------------------


def m4_w(r, h):
    q = r / h
    a = np.clip(2.0 - q, 0.0, None)
    b = np.clip(1.0 - q, 0.0, None)
    return (a**3 / 4.0 - b**3) / (math.pi * h**3)


def kdtree_baseline(x, f, h, at, chunk=8192):
    from scipy.spatial import cKDTree

    tree = cKDTree(x)
    weight = f / x.shape[0]
    out = np.empty(at.shape[0])
    for start in range(0, at.shape[0], chunk):
        y = at[start : start + chunk]
        lists = tree.query_ball_point(y, 2.0 * h, return_sorted=False)
        counts = np.fromiter((len(l) for l in lists), dtype=np.int64, count=len(lists))
        j = np.fromiter((k for l in lists for k in l), dtype=np.int64, count=int(counts.sum()))
        i = np.repeat(np.arange(len(lists)), counts)
        r = np.sqrt(np.sum((y[i] - x[j]) ** 2, axis=1))
        out[start : start + chunk] = np.bincount(i, weights=weight[j] * m4_w(r, h), minlength=len(lists))
    return out


def numba_baseline():
    try:
        import numba
    except ImportError:
        return None

    @numba.njit(cache=False, fastmath=False)
    def run(x, weight, h, at):
        n = x.shape[0]
        cell = 2.0 * h
        nc = max(1, int(1.0 / cell))
        inv = nc  # cells of edge 1/nc >= 2h on the unit cube
        key = np.empty(n, np.int64)
        start = np.zeros(nc * nc * nc + 1, np.int64)
        for p in range(n):
            cx = min(nc - 1, int(x[p, 0] * inv))
            cy = min(nc - 1, int(x[p, 1] * inv))
            cz = min(nc - 1, int(x[p, 2] * inv))
            key[p] = (cz * nc + cy) * nc + cx
            start[key[p] + 1] += 1
        for c in range(nc * nc * nc):
            start[c + 1] += start[c]
        fill = start[:-1].copy()
        xs = np.empty((n, 3))
        ws = np.empty(n)
        for p in range(n):
            s = fill[key[p]]
            fill[key[p]] += 1
            xs[s] = x[p]
            ws[s] = weight[p]
        out = np.zeros(at.shape[0])
        norm = 1.0 / (math.pi * h**3)
        r2max = cell * cell
        for i in range(at.shape[0]):
            cx = min(nc - 1, int(at[i, 0] * inv))
            cy = min(nc - 1, int(at[i, 1] * inv))
            cz = min(nc - 1, int(at[i, 2] * inv))
            acc = 0.0
            for dz in range(max(cz - 1, 0), min(cz + 2, nc)):
                for dy in range(max(cy - 1, 0), min(cy + 2, nc)):
                    row = (dz * nc + dy) * nc
                    for s in range(start[row + max(cx - 1, 0)], start[row + min(cx + 2, nc)]):
                        ddx = at[i, 0] - xs[s, 0]
                        ddy = at[i, 1] - xs[s, 1]
                        ddz = at[i, 2] - xs[s, 2]
                        r2 = ddx * ddx + ddy * ddy + ddz * ddz
                        if r2 < r2max:
                            q = math.sqrt(r2) / h
                            a = 2.0 - q
                            w = 0.25 * a * a * a
                            if q < 1.0:
                                b = 1.0 - q
                                w -= b * b * b
                            acc += ws[s] * w
            out[i] = acc * norm
        return out

    return run


# -- main ---------------------------------------------------------------------------------------


def run_case(n: int, grid: int, repeats: int, workers: int, skip_kdtree: bool) -> None:
    x, f, h, at = problem(n, grid)
    m = at.shape[0]
    print(f"\nN = {n:.0e}, G = {grid} (M = {m}), h = {h:.5g}, M4, {repeats} repeats (median)")
    _, diag = sphcore.interpolate(x, f, h, at, volumes=1.0 / n, diagnostics=True, workers=-1)
    pairs = int(diag.neighbours.sum())
    print(f"in-support pairs: {pairs:.4g} ({pairs / m:.1f} per query point)")
    header = f"{'method':<34}{'time [s]':>10}{'peak mem [MiB]':>16}{'pairs/s':>12}{'max |diff|':>12}"
    print(header)
    print("-" * len(header))

    def report(name, seconds, mib, result, reference):
        diff = float(np.max(np.abs(result - reference))) if reference is not None else 0.0
        print(f"{name:<34}{seconds:>10.4f}{mib:>16.1f}{pairs / seconds:>12.3g}{diff:>12.2g}")

    def sphcore_run():
        return sphcore.interpolate(x, f, h, at, volumes=1.0 / n, workers=workers)

    t, mem, ref = measure(sphcore_run, repeats)
    report("sphcore.interpolate", t, mem, ref, None)

    bounds = [(0.0, 1.0)] * 3
    for method in ("auto", "scatter"):
        t, mem, res = measure(
            lambda: sphcore.to_grid(
                x, f, h, bounds, (grid,) * 3, volumes=1.0 / n, workers=workers, method=method
            ).reshape(-1),
            repeats,
        )
        report(f"sphcore.to_grid ({method})", t, mem, res, ref)

    interp = sphcore.Interpolator(x, h, workers=workers)
    t, mem, res = measure(lambda: interp.interpolate(f, at, volumes=1.0 / n), repeats)
    report("sphcore, prebuilt Interpolator", t, mem, res, ref)
    if workers != 1:
        print(f"(sphcore rows: workers={workers})")

    numba_run = numba_baseline()
    if numba_run is None:
        print(f"{'numba cell list':<34}  skipped: numba is not installed")
    else:
        weight = f / n
        numba_run(x[:100], weight[:100], h, at[:10])  # compile outside the timing
        t, mem, res = measure(lambda: numba_run(x, weight, h, at), repeats)
        report("numba cell list (1 thread)", t, mem, res, ref)

    if skip_kdtree:
        print(f"{'cKDTree + NumPy':<34}  skipped (--skip-kdtree)")
    else:
        t, mem, res = measure(lambda: kdtree_baseline(x, f, h, at), max(1, min(repeats, 3)))
        report("cKDTree + NumPy (1 thread)", t, mem, res, ref)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--large", action="store_true", help="also run N = 1e6, G = 128")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--workers", type=int, default=1, help="threads for sphcore (-1: all cores)")
    parser.add_argument("--skip-kdtree", action="store_true", help="skip the (slow) cKDTree baseline")
    args = parser.parse_args(argv)
    print(f"sphcore {sphcore.__version__}, OpenMP: {sphcore.has_openmp}, cores: {os.cpu_count()}, "
          f"python {sys.version.split()[0]}, numpy {np.__version__}")
    run_case(100_000, 64, args.repeats, args.workers, args.skip_kdtree)
    if args.large:
        run_case(1_000_000, 128, max(1, min(args.repeats, 3)), args.workers, args.skip_kdtree)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"\npeak resident memory of the whole process: {peak:.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
