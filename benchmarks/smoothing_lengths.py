"""Smoothing lengths from positions and masses: sphcore.smoothing_lengths against a k-d tree.

Problems (see _problems.py): ``plummer`` (a Plummer sphere plus a 15 % uniform background) and
``uniform``, in the unit cube, masses 1/N. Default N = 1e6, as the issue's figures; --n makes it
smaller.

Cases, each timed on one thread (and on all with --threads 1,-1):

* sphcore ``smoothing_lengths(x, m)``: the self-consistent h_j = eta (m_j / rho_j)^(1/3), eta =
  1.2 (about 58 neighbours inside M4's support), solved by Newton-Raphson on the engine's gather
  density, to tol = 1e-8;
* sphcore ``smoothing_lengths(x, m, n_neighbours=57)``: h from the distance to the 57th nearest
  other particle (an exact search in NumPy);
* scipy's ``cKDTree(x).query(x, k=58)``: the same distances by a k-d tree (what swiftsimio's
  ``generate_smoothing_lengths`` calls, and yt's and sarracen's users reach for); its h is checked
  against sphcore's ``n_neighbours=57`` before it is timed.

Per case: the median wall time of --repeats runs, particles per second, and the tree's time over
sphcore's (> 1: sphcore is faster). The load average is printed: on a shared machine compare the
ratios.

    python benchmarks/smoothing_lengths.py [--n 1000000] [--problems plummer,uniform] [--repeats 3]
        [--threads 1]
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable

import numpy as np

import _problems as problems

NEIGHBOURS = 57
RADIUS = 2.0  # M4's support in units of h


def positions(name: str, n: int) -> np.ndarray:
    if name == "plummer":
        return problems.plummer_positions(n)[0]
    if name == "uniform":
        return problems.uniform_positions(n)
    raise ValueError(f"unknown problem {name!r}; choose from plummer, uniform")


def self_consistent(x: np.ndarray, m: np.ndarray, threads: int) -> Callable[[], np.ndarray]:
    import sphcore

    return lambda: sphcore.smoothing_lengths(x, m, workers=threads)[0]


def from_neighbours(x: np.ndarray, m: np.ndarray, threads: int) -> Callable[[], np.ndarray]:
    import sphcore

    return lambda: sphcore.smoothing_lengths(x, m, n_neighbours=NEIGHBOURS, workers=threads)[0]


def kd_tree(x: np.ndarray, threads: int) -> Callable[[], np.ndarray]:
    from scipy.spatial import cKDTree

    def run() -> np.ndarray:
        distances, _ = cKDTree(x).query(x, k=NEIGHBOURS + 1, workers=threads)
        return distances[:, NEIGHBOURS] / RADIUS

    return run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000)
    parser.add_argument("--problems", default="plummer,uniform")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", default="1")
    args = parser.parse_args(argv)
    threads = [int(t) for t in args.threads.split(",")]
    print(f"# smoothing lengths, N = {args.n:.3g}; {problems.cpu_name()}, {problems.cpu_count()} threads")
    print(f"# {problems.load_note(problems.cpu_count())}")
    try:
        import scipy  # noqa: F401
    except ImportError:
        scipy_ok = False
        print("# scipy missing: install the bench extra (pip install '.[bench]') for the k-d tree")
    else:
        scipy_ok = True
    header = (
        f"{'problem':>9} {'threads':>7} {'case':>30} {'median s':>9} {'particles/s':>11} {'tree/this':>9}"
    )
    for name in args.problems.split(","):
        x = positions(name, args.n)
        m = np.full(args.n, 1.0 / args.n)
        print(f"\n# {name}")
        print(header)
        for count in threads:
            results: dict[str, float] = {}
            seconds, _, h = problems.measure(self_consistent(x, m, count), args.repeats)
            results["sphcore eta=1.2 (Newton)"] = seconds
            assert h is not None
            print(f"# self-consistent h from {h.min():.3g} to {h.max():.3g}")
            seconds, _, h_k = problems.measure(from_neighbours(x, m, count), args.repeats)
            results["sphcore n_neighbours=57"] = seconds
            tree = None
            if scipy_ok:
                run = kd_tree(x, count)
                difference = float(np.max(np.abs(run() - h_k) / h_k))
                print(f"# k-d tree h against n_neighbours=57: largest relative difference {difference:.1e}")
                tree = problems.measure(run, args.repeats, keep=False)[0]
                results["scipy cKDTree k=58"] = tree
            for case, seconds in results.items():
                ratio = f"{tree / seconds:9.2f}" if tree and case.startswith("sphcore") else f"{'':>9}"
                print(f"{name:>9} {count:>7} {case:>30} {seconds:9.3f} {args.n / seconds:11.3g} {ratio}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
