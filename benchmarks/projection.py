"""Projected images: sphcore.project (pencil and pixel) against sarracen and swiftsimio.

Problems (see _problems.py): ``plummer`` (a Plummer sphere plus a 15 % uniform background, h
from the 57th neighbour, h_max / h_min near 100) and ``uniform`` (one h), masses 1/N, densities
from ``sphcore.density``; the image is the column density of the unit cube along z, P x P pixels.
Default N = 1e6 and P = 1024, as the issue's figures; --n and --pixels make it smaller.

Cases, each timed on one thread (and on all with --threads 1,-1):

* sphcore ``method="pencil"`` (the column at the pixel centres) and ``method="pixel"`` (the
  column's exact average over each pixel);
* sarracen's ``interpolate_3d_proj`` (its pencil beam: the same M4 column, from a table of
  ``integral_samples`` entries), checked against sphcore's pencil image before it is timed;
* swiftsimio's projection backends ``fast`` and, with --subsampled, ``subsampled`` (Wendland C2 in
  float32, the same support: a throughput comparison only).

Per case: the median wall time of --repeats runs, pixel-particle pairs per second (the pairs
whose pixel centre lies in the support), and the fastest peer's time over sphcore's (> 1:
sphcore is faster). The load average is printed: on a shared machine compare the ratios.

    python benchmarks/projection.py [--n 1000000] [--pixels 1024] [--problems plummer,uniform]
        [--repeats 3] [--threads 1] [--methods pencil,pixel] [--subsampled]
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable

import numpy as np

import _baselines as baselines
import _problems as problems

RADIUS = 2.0  # M4's support in units of h


def sphcore_case(
    problem: problems.Problem, pixels: int, method: str, threads: int
) -> Callable[[], np.ndarray]:
    import sphcore

    def run() -> np.ndarray:
        return sphcore.project(
            problem.x,
            problem.densities,
            problem.h,
            [(0.0, 1.0), (0.0, 1.0)],
            (pixels, pixels),
            masses=problem.masses,
            densities=problem.densities,
            method=method,
            workers=threads,
        )

    return run


def sarracen_case(problem: problems.Problem, pixels: int, threads: int) -> Callable[[], np.ndarray]:
    import numba
    from sarracen.interpolate import interpolate_3d_proj

    data = baselines.sarracen_frame(problem)
    count = numba.config.NUMBA_NUM_THREADS if threads == -1 else threads

    def run() -> np.ndarray:
        numba.set_num_threads(count)
        return interpolate_3d_proj(
            data,
            "rho",
            x_pixels=pixels,
            y_pixels=pixels,
            xlim=(0.0, 1.0),
            ylim=(0.0, 1.0),
            backend="cpu",
            normalize=False,
        )

    return run


def swiftsimio_case(
    problem: problems.Problem, pixels: int, backend: str, threads: int
) -> Callable[[], np.ndarray]:
    import numba
    from swiftsimio.visualisation.projection_backends import backends, backends_parallel
    from swiftsimio.visualisation.slice_backends.sph import kernel_gamma

    scatter = backends[backend] if threads == 1 else backends_parallel[backend]
    x = np.ascontiguousarray(problem.x[:, 0])
    y = np.ascontiguousarray(problem.x[:, 1])
    m = problem.masses.astype(np.float32)
    h = (RADIUS * problem.h_array / float(kernel_gamma)).astype(np.float32)
    count = numba.config.NUMBA_NUM_THREADS if threads == -1 else threads

    def run() -> np.ndarray:
        numba.set_num_threads(count)
        return scatter(x, y, m, h, pixels, 1.0, 1.0)

    return run


def pencil_pairs(problem: problems.Problem, pixels: int) -> int:
    """Pairs (pixel, particle) with the pixel centre inside the particle's support."""
    h = problem.h_array
    reach = RADIUS * h * pixels  # in pixels
    cx, cy = problem.x[:, 0] * pixels - 0.5, problem.x[:, 1] * pixels - 0.5
    total = 0
    for j0 in range(0, problem.n, 65536):
        sl = slice(j0, j0 + 65536)
        r, x, y = reach[sl], cx[sl], cy[sl]
        lo, hi = np.maximum(np.ceil(y - r), 0), np.minimum(np.floor(y + r), pixels - 1)
        rows = np.maximum(hi - lo + 1, 0).astype(np.int64)
        index = np.repeat(np.arange(len(r)), rows)
        row = lo[index] + (np.arange(rows.sum()) - np.repeat(np.cumsum(rows) - rows, rows))
        half = np.sqrt(np.maximum(r[index] ** 2 - (row - y[index]) ** 2, 0))
        a = np.maximum(np.ceil(x[index] - half), 0)
        b = np.minimum(np.floor(x[index] + half), pixels - 1)
        total += int(np.maximum(b - a + 1, 0).sum())
    return total


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000)
    parser.add_argument("--pixels", type=int, default=1024)
    parser.add_argument("--problems", default="plummer,uniform")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", default="1")
    parser.add_argument("--methods", default="pencil,pixel", help="sphcore's methods to time")
    parser.add_argument(
        "--subsampled", action="store_true", help="also time swiftsimio's subsampled backend (slow)"
    )
    args = parser.parse_args(argv)
    threads = [int(t) for t in args.threads.split(",")]
    print(
        f"# projection, N = {args.n:.3g}, {args.pixels}^2 pixels; {problems.cpu_name()}, "
        f"{problems.cpu_count()} threads"
    )
    print(f"# {problems.load_note(problems.cpu_count())}")
    have_sarracen = baselines.sarracen_version() is not None
    have_swift = baselines.swiftsimio_version() is not None
    if not have_sarracen or not have_swift:
        print(
            "# sarracen or swiftsimio missing: install the bench extra (pip install '.[bench]') for the peers"
        )
    header = f"{'problem':>9} {'threads':>7} {'case':>22} {'median s':>9} {'pairs/s':>9} {'peer/this':>9}"
    for name in args.problems.split(","):
        problem = problems.make_problem(name, args.n, 8)
        pairs = pencil_pairs(problem, args.pixels)
        print(
            f"\n# {name}: h from {problem.h_array.min():.3g} to {problem.h_array.max():.3g}, "
            f"{pairs:.3g} pencil pairs"
        )
        print(header)
        for count in threads:
            results: dict[str, float] = {}
            pencil = None
            methods = args.methods.split(",")
            for method in dict.fromkeys(["pencil", *methods]):  # the pencil image checks sarracen's
                seconds, _, image = problems.measure(
                    sphcore_case(problem, args.pixels, method, count), args.repeats
                )
                if method in methods:
                    results[f"sphcore {method}"] = seconds
                if method == "pencil":
                    pencil = image
            peers: dict[str, float] = {}
            if have_sarracen:
                run = sarracen_case(problem, args.pixels, count)
                check = run()  # compiles, and is checked against the pencil image
                difference = float(np.max(np.abs(check - pencil)) / np.max(np.abs(pencil)))
                print(
                    f"# sarracen pencil against sphcore pencil: largest difference {difference:.2e} "
                    "of the peak"
                )
                peers["sarracen pencil"] = problems.measure(run, args.repeats, keep=False)[0]
            if have_swift:
                backends = ["fast"] + (["subsampled"] if args.subsampled else [])
                for backend in backends:
                    run = swiftsimio_case(problem, args.pixels, backend, count)
                    run()  # compiles
                    peers[f"swiftsimio {backend}"] = problems.measure(
                        run, max(1, args.repeats if backend == "fast" else 1), keep=False
                    )[0]
            fastest = min(peers.values()) if peers else None
            for case, seconds in {**results, **peers}.items():
                ratio = f"{fastest / seconds:9.2f}" if fastest and case.startswith("sphcore") else f"{'':>9}"
                print(f"{name:>9} {count:>7} {case:>22} {seconds:9.3f} {pairs / seconds:9.2e} {ratio}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
