"""Throughput of sphcore on particle data as simulations give it: one h, h per particle, clustered.

Problems (see _problems.py): ``uniform`` (one h), ``uniform-h`` (the same particles with h from
the 57th neighbour, passed as an array) and ``plummer`` (a Plummer sphere plus a 15 % uniform
background, h from the 57th neighbour, h_max / h_min near 100); masses 1/N, densities from
``sphcore.density`` (rho = 1 for the uniform one-h problem), the field
f = sin(2 pi x) cos(2 pi y) + z. N = 1e5 at a 64^3 grid, and with --large also N = 1e6 at 128^3.

Cases, each on one thread and on all (``workers=-1``): values by ``to_grid`` on the G^3 grid,
the same in single precision (``to_grid_f32``, ``dtype=np.float32``; checked against numba's
float64 to 1e-5), values by ``interpolate`` at the same points (scatter h), gradients by ``gradient``, and
linear-corrected gradients (``correction="linear"``). Every timed call builds its neighbour
structure, as the baselines do.

Per case: the median wall time of --repeats runs, in-support pairs per second (the pairs with
|y - x_j| <= 2 h_j, counted once per problem with a cKDTree over the grid points), the peak
resident memory above the level before the call, and the time of each baseline divided by
sphcore's (x numba: > 1 means sphcore is faster):

* a numba cell list (_baselines.py), checked to agree with sphcore to 1e-10 (relative to the
  largest value) before it is timed; it is skipped with a message when numba is not installed;
* sarracen's ``interpolate_3d_grid`` (the same M4 sum, unnormalised; grid values only), and
  swiftsimio's voxel scatter backend (another kernel, Wendland C2, with the same support: a
  throughput comparison only) when installed, on the same arrays.

    python benchmarks/real_data.py [--large] [--repeats N] [--large-repeats 1] [--problems uniform,plummer]
        [--cases to_grid,to_grid_f32,interpolate,gradient,linear] [--threads 1,-1] [--n N --grid G]

AVX2 only for numba: numba reads NUMBA_CPU_NAME when it is imported, so either run
``NUMBA_CPU_NAME=haswell python benchmarks/real_data.py`` or pass ``--numba-cpu haswell``, which
re-executes the script in a subprocess with the variable set. (sphcore's own instruction set is
capped with SPHCORE_SIMD=portable|avx2|avx512, likewise before import.)
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
from typing import Callable

import numpy as np

import _baselines as baselines
import _problems as problems

CASES = ("to_grid", "to_grid_f32", "interpolate", "gradient", "linear")
TOLERANCE = 1e-10
TOLERANCE_F32 = 1e-5  # float32 sums against float64 (numba's), relative to the largest value
GRID_CASES = ("to_grid", "to_grid_f32", "interpolate")


def sphcore_case(problem: problems.Problem, case: str, threads: int) -> Callable[[], np.ndarray]:
    import sphcore

    x, f, h, at, volumes = problem.x, problem.f, problem.h, problem.at, problem.volumes
    if case in ("to_grid", "to_grid_f32"):
        shape = (problem.grid,) * 3
        dtype = np.float32 if case == "to_grid_f32" else np.float64
        return lambda: sphcore.to_grid(
            x, f, h, problem.bounds, shape, volumes=volumes, workers=threads, dtype=dtype
        ).reshape(-1)
    if case == "interpolate":
        return lambda: sphcore.interpolate(x, f, h, at, volumes=volumes, workers=threads)
    if case == "gradient":
        return lambda: sphcore.gradient(x, f, h, at, volumes=volumes, workers=threads)
    return lambda: sphcore.gradient(x, f, h, at, volumes=volumes, correction="linear", workers=threads)


def relative_difference(result: np.ndarray, reference: np.ndarray) -> float:
    scale = max(1.0, float(np.max(np.abs(reference))))
    return float(np.max(np.abs(result - reference))) / scale


def fmt(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


class Row:
    def __init__(self, problem: str, n: int, case: str, threads: int, seconds: float, pairs: int, mib: float):
        self.problem, self.n, self.case, self.threads = problem, n, case, threads
        self.seconds, self.rate, self.mib = seconds, pairs / seconds, mib
        self.others: dict[str, float | None] = {}

    def ratio(self, name: str) -> float | None:
        other = self.others.get(name)
        return None if other is None else other / self.seconds


def run_problem(name: str, n: int, grid: int, repeats: int, args, rows: list[Row], threads_all: int) -> None:
    import sphcore

    problem = problems.make_problem(name, n, grid)
    pairs = problems.count_pairs(problem)
    m = problem.at.shape[0]
    line = f"\n== {name}: N = {n:.0e}, G = {grid} (M = {m}), "
    if problem.per_particle:
        h = problem.h_array
        line += f"h per particle in [{h.min():.3g}, {h.max():.3g}], h_max / h_min = {h.max() / h.min():.1f}"
    else:
        line += f"h = {problem.h:.4g}"
    print(line)
    _, diag = sphcore.interpolate(
        problem.x, problem.f, problem.h, problem.at, volumes=problem.volumes, diagnostics=True, workers=-1
    )
    counted = int(diag.neighbours.sum())
    check = "" if counted == pairs else f" (sphcore's diagnostics count {counted})"
    load = problems.load_note(threads_all)
    print(f"in-support pairs: {pairs:.4g} ({pairs / m:.1f} per grid point){check}; {load}")

    numba_ok = baselines.numba_version() is not None
    grid_baselines: dict[tuple[str, int], float | None] = {}
    for threads in args.threads:
        label = "all" if threads == -1 else str(threads)
        for other, available, make in (
            ("sarracen", args.sarracen, baselines.sarracen_grid),
            ("swiftsimio", args.swiftsimio, baselines.swiftsimio_grid),
        ):
            if not available or not (set(args.cases) & set(GRID_CASES)):
                continue
            run = make(problem, threads)
            run()  # compiles outside the timing
            seconds, _, result = problems.measure(run, repeats, keep=other == "sarracen")
            grid_baselines[(other, threads)] = seconds
            extra = ""
            if result is not None:
                ref = sphcore_case(problem, "to_grid", -1)()
                difference = relative_difference(result.reshape(-1), ref)
                extra = f", max relative difference from sphcore {difference:.2g}"
            print(f"  {other:<10} grid values, threads {label}: {seconds:.4f} s{extra}")
        for case in args.cases:
            seconds, mib, reference = problems.measure(sphcore_case(problem, case, threads), repeats)
            row = Row(name, n, case, threads, seconds, pairs, mib)
            text = (
                f"  sphcore {case:<11} threads {label}: {seconds:.4f} s, {row.rate:.3g} pairs/s, "
                f"{mib:.0f} MiB"
            )
            if numba_ok:
                mode = "values" if case in GRID_CASES else case
                baselines.compile_numba(problem, mode, threads)
                run = baselines.numba_cell_list(problem, mode, threads)
                difference = relative_difference(run(), reference)
                if difference <= (TOLERANCE_F32 if case == "to_grid_f32" else TOLERANCE):
                    t_numba, _, _ = problems.measure(run, repeats, keep=False)
                    row.others["numba"] = t_numba
                    text += f"; numba {t_numba:.4f} s ({pairs / t_numba:.3g} pairs/s)"
                else:
                    text += f"; numba differs from sphcore by {difference:.2g} (not timed)"
            if case in GRID_CASES:
                for other in ("sarracen", "swiftsimio"):
                    row.others[other] = grid_baselines.get((other, threads))
            print(text, flush=True)
            rows.append(row)


def print_table(rows: list[Row], threads_all: int) -> None:
    header = (
        f"{'problem':<10}{'N':>6} {'case':<12}{'thr':>4}{'time [s]':>10}{'pairs/s':>10}{'MiB':>7}"
        f"{'numba [s]':>11}{'x numba':>9}{'x sarracen':>12}{'x swiftsimio':>14}"
    )
    print("\n" + header)
    print("-" * len(header))
    for r in rows:
        label = str(threads_all) if r.threads == -1 else str(r.threads)
        print(
            f"{r.problem:<10}{r.n:>6.0e} {r.case:<12}{label:>4}{r.seconds:>10.4f}{r.rate:>10.3g}{r.mib:>7.0f}"
            f"{fmt(r.others.get('numba'), '.4f'):>11}{fmt(r.ratio('numba'), '.2f'):>9}"
            f"{fmt(r.ratio('sarracen'), '.1f'):>12}{fmt(r.ratio('swiftsimio'), '.1f'):>14}"
        )


def parse(argv: list[str] | None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--large", action="store_true", help="also run N = 1e6 at G = 128")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per case (median)")
    parser.add_argument("--large-repeats", type=int, default=1, help="timed runs per case at N = 1e6")
    parser.add_argument("--problems", default=",".join(problems.PROBLEMS))
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--threads", default="1,-1", help="thread counts to run (-1: all)")
    parser.add_argument("--n", type=int, default=None, help="one N instead of the standard sizes")
    parser.add_argument("--grid", type=int, default=None, help="grid size G for --n (default 64)")
    parser.add_argument("--numba-cpu", default=None, help="re-run with NUMBA_CPU_NAME set, e.g. haswell")
    parser.add_argument("--no-sarracen", action="store_true")
    parser.add_argument("--no-swiftsimio", action="store_true")
    args = parser.parse_args(argv)
    args.problems = [p for p in args.problems.split(",") if p]
    args.cases = [c for c in args.cases.split(",") if c]
    args.threads = [int(t) for t in args.threads.split(",") if t]
    for p in args.problems:
        if p not in problems.PROBLEMS:
            parser.error(f"unknown problem {p!r}; choose from {', '.join(problems.PROBLEMS)}")
    for c in args.cases:
        if c not in CASES:
            parser.error(f"unknown case {c!r}; choose from {', '.join(CASES)}")
    return args


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = parse(argv)
    if args.numba_cpu and os.environ.get("NUMBA_CPU_NAME") != args.numba_cpu:
        env = dict(os.environ, NUMBA_CPU_NAME=args.numba_cpu)
        return subprocess.call([sys.executable, os.path.abspath(__file__), *argv], env=env)

    import sphcore

    threads_all = problems.cpu_count()
    print(
        f"CPU: {problems.cpu_name()}, {threads_all} hardware threads available; "
        f"python {sys.version.split()[0]}, numpy {np.__version__}"
    )
    print(
        f"sphcore {sphcore.__version__}, OpenMP: {sphcore.has_openmp}, vector loops: {sphcore.vector_loops}"
    )
    version = baselines.numba_version()
    if version is None:
        print("numba: not installed, the numba cell list is skipped (pip install numba)")
    else:
        import numba

        print(
            f"numba {version}, {numba.config.NUMBA_NUM_THREADS} threads, "
            f"NUMBA_CPU_NAME={os.environ.get('NUMBA_CPU_NAME', '(host)')}"
        )
    args.sarracen = not args.no_sarracen and baselines.sarracen_version() is not None
    args.swiftsimio = not args.no_swiftsimio and baselines.swiftsimio_version() is not None
    for name, flag, available in (
        ("sarracen", args.no_sarracen, baselines.sarracen_version()),
        ("swiftsimio", args.no_swiftsimio, baselines.swiftsimio_version()),
    ):
        if flag:
            print(f"{name}: skipped (--no-{name})")
        elif available is None:
            print(f"{name}: not installed (or fails to import), skipped (pip install {name})")
        else:
            print(f"{name} {available}")
    print(problems.load_note(threads_all))

    if args.n is not None:
        sizes = [(args.n, args.grid or 64, args.repeats)]
    else:
        sizes = [(100_000, 64, args.repeats)] + ([(1_000_000, 128, args.large_repeats)] if args.large else [])
    rows: list[Row] = []
    for n, grid, repeats in sizes:
        for name in args.problems:
            run_problem(name, n, grid, repeats, args, rows, threads_all)
    print_table(rows, threads_all)
    print(
        f"\nmedians of {args.repeats} runs ({args.large_repeats} at N = 1e6); "
        f"'thr' {threads_all} = workers=-1; x baseline = its time / sphcore's"
    )
    print(problems.load_note(threads_all))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"peak resident memory of the whole process: {peak:.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
