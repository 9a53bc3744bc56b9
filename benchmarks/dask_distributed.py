"""sphcore.distributed on two local workers against single-process sphcore: overhead and balance.

The problem is the clustered set of _problems.py: a Plummer sphere (85 %) in a uniform background
(15 %) in the unit cube, masses 1/N, the field f = sin(2 pi x) cos(2 pi y) + z; default N = 1e7.
Its smoothing lengths and densities come from

* ``--h neighbours`` (the default, the set of the other benchmarks): h = d57 / 2 from scipy's
  cKDTree on all threads, densities from ``sphcore.density``;
* ``--h analytic``: h and densities from the model's own density n(x) (the truncated Plummer
  profile plus the background): h = (3 * 57 / (4 pi n))^(1/3) / 2, rho = n / N. Much cheaper at
  large N (no neighbour search), and the same kind of spread of h.

The particles come in the order the set is drawn in (``--order given``: the sphere's particles,
then the background's, each in random order), or sorted along a Morton curve (``--order morton``,
as snapshot writers store them: compact chunks, which reach few blocks); both with a comma.

Cases, each the median wall time of --repeats runs:

* ``sphcore.project`` (column density, P x P pixels, ``--method``) and ``sphcore.to_grid``
  (the field scattered onto a G^3 grid), in this process with ``workers=1`` and ``workers=2``;
* the same through ``sphcore.distributed`` on a ``LocalCluster`` of two worker processes with one
  thread each, the inputs held by the workers first (scattered in chunks of --chunk particles,
  chunk i on worker i mod 2, as if read from a file and persisted), timed from the call (which
  reads a sample and builds the graph) to the result; blocks as the default, four per worker
  thread, or --blocks; checked against the single-process result.

The overhead is the distributed time over the single-process one. The balance, from one more
distributed run of the graph as built (Dask's optimisation would fuse some of its tasks): per
block the particles of its halo (every particle its call is given, its own and those whose
support reaches it; from the bytes of its pieces, as the scheduler counted them), for an image
also its own particles (centres inside it), and its task's time, each as min, mean, max and
max / mean; per worker the time spent computing; and the time of each kind of task (halo tests,
blocks, the rest). A scattered grid's block needs only the particles whose support reaches one
of its cell centres, which may be fewer than lie inside it (small h, coarse cells). The load
average is printed: on a shared machine compare the ratios.

The script is not called distributed.py: run from this folder, that name would stand for the
``distributed`` package, in this process and in the workers it starts.

    python benchmarks/dask_distributed.py [--n 10000000] [--pixels 1024] [--grid 128] [--repeats 3]
        [--cases project,to_grid] [--method pencil] [--h neighbours|analytic]
        [--order given,morton] [--chunk 1048576] [--blocks B] [--json results.json]
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import statistics
import sys
import time
from typing import Any, Callable

import numpy as np

import _problems as problems

BOUNDS2 = [(0.0, 1.0), (0.0, 1.0)]
BOUNDS3 = [(0.0, 1.0)] * 3
#: Bytes per particle of the per-particle arrays each case passes (positions, values, h, masses,
#: densities), what the halo of a block holds.
PARTICLE_BYTES = 8 * (3 + 1 + 1 + 1 + 1)


def analytic_density(x: np.ndarray, n: int) -> np.ndarray:
    """The model's number density of the set at x: the truncated Plummer sphere's particles
    plus the background's (uniform in the unit cube)."""
    r = np.linalg.norm(x - 0.5, axis=1)
    a, truncation = problems.PLUMMER_A, problems.PLUMMER_TRUNCATION
    n_background = round(problems.BACKGROUND * n)
    sphere = 3.0 / (4.0 * math.pi * a**3) * (1.0 + (r / a) ** 2) ** -2.5
    sphere /= problems.plummer_mass_fraction(truncation, a)
    return (n - n_background) * np.where(r < truncation, sphere, 0.0) + n_background


def morton_order(x: np.ndarray, bits: int = 16) -> np.ndarray:
    """The permutation that sorts positions in the unit cube along a Morton (Z-order) curve."""
    cells = np.minimum((x * (1 << bits)).astype(np.uint64), np.uint64((1 << bits) - 1))
    key = np.zeros(len(x), dtype=np.uint64)
    for bit in range(bits):
        for axis in range(3):
            key |= ((cells[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
    return np.argsort(key, kind="stable")


class Set:
    """The particle arrays of one run (positions, h, masses, densities, the field)."""

    def __init__(self, x: np.ndarray, h: np.ndarray, rho: np.ndarray) -> None:
        self.x, self.h, self.rho = x, h, rho
        self.m = np.full(len(x), 1.0 / len(x))
        self.f = problems.field_values(x)

    def reordered(self, order: np.ndarray) -> Set:
        return Set(self.x[order], self.h[order], self.rho[order])


def make_set(n: int, h_from: str) -> tuple[Set, dict[str, float]]:
    import sphcore

    seconds: dict[str, float] = {}
    start = time.perf_counter()
    x, _ = problems.plummer_positions(n)
    seconds["positions"] = time.perf_counter() - start
    if h_from == "neighbours":
        start = time.perf_counter()
        h = problems.neighbour_h(x)
        seconds["h (cKDTree, 57th neighbour)"] = time.perf_counter() - start
        start = time.perf_counter()
        rho = sphcore.density(x, np.full(n, 1.0 / n), h, workers=-1)
        seconds["densities (sphcore.density)"] = time.perf_counter() - start
    else:
        start = time.perf_counter()
        number = analytic_density(x, n)
        h = 0.5 * (3.0 * problems.NEIGHBOURS / (4.0 * math.pi * number)) ** (1.0 / 3.0)
        rho = number / n
        seconds["h and densities (analytic)"] = time.perf_counter() - start
    return Set(x, h, rho), seconds


# -- the cases --------------------------------------------------------------------------------------


def single_case(kind: str, s: Set, args: argparse.Namespace, threads: int) -> Callable[[], np.ndarray]:
    import sphcore

    if kind == "project":
        return lambda: sphcore.project(
            s.x,
            s.rho,
            s.h,
            BOUNDS2,
            (args.pixels, args.pixels),
            masses=s.m,
            densities=s.rho,
            method=args.method,
            workers=threads,
        )
    return lambda: sphcore.to_grid(
        s.x, s.f, s.h, BOUNDS3, (args.grid,) * 3, masses=s.m, densities=s.rho, workers=threads
    )


def distributed_call(kind: str, arrays: dict[str, Any], args: argparse.Namespace) -> Any:
    import sphcore.distributed as sd

    a = arrays
    if kind == "project":
        return sd.project(
            a["x"],
            a["rho"],
            a["h"],
            BOUNDS2,
            (args.pixels, args.pixels),
            masses=a["m"],
            densities=a["rho"],
            method=args.method,
            blocks=args.blocks,
        )
    return sd.to_grid(
        a["x"],
        a["f"],
        a["h"],
        BOUNDS3,
        (args.grid,) * 3,
        masses=a["m"],
        densities=a["rho"],
        blocks=args.blocks,
    )


# -- what the scheduler saw -------------------------------------------------------------------------


def _sizes_plugin() -> Any:
    """A scheduler plugin that keeps the bytes of every result of sphcore's tasks (by key)."""
    from distributed.diagnostics.plugin import SchedulerPlugin

    class Sizes(SchedulerPlugin):  # type: ignore[misc]
        name = "sphcore-benchmark-sizes"

        def __init__(self) -> None:
            self.nbytes: dict[Any, int] = {}
            self.scheduler: Any = None

        async def start(self, scheduler: Any) -> None:
            self.scheduler = scheduler

        def transition(self, key: Any, start: str, finish: str, *args: Any, **kwargs: Any) -> None:
            if finish == "memory" and isinstance(key, tuple) and str(key[0]).startswith("sphcore-"):
                task = self.scheduler.tasks.get(key)
                if task is not None:
                    self.nbytes[key] = int(task.nbytes)

    return Sizes()


def _sizes(dask_scheduler: Any) -> dict[Any, int]:
    plugin = dask_scheduler.plugins["sphcore-benchmark-sizes"]
    sizes = dict(plugin.nbytes)
    plugin.nbytes.clear()
    return sizes


def _function_and_args(task: Any) -> tuple[Any, tuple[Any, ...]]:
    """A graph task's function and arguments (a tuple task, or a task object), or (None, ())."""
    if isinstance(task, tuple) and task and callable(task[0]):
        return task[0], task[1:]
    func = getattr(task, "func", None)
    return (func, tuple(getattr(task, "args", ()))) if callable(func) else (None, ())


def _kind(name: str) -> str:
    if name.endswith("_block"):
        return "blocks"
    if name.startswith("_split"):
        return "halo tests"
    if name == "getitem":
        return "pieces"
    return "other"


def balance(
    graph: dict[Any, Any], stream: list[dict[str, Any]], sizes: dict[Any, int], s: Set
) -> dict[str, Any]:
    """Per block: halo particles (from its pieces' bytes), own particles, task time; per worker:
    computing time; per kind of task: computing time."""
    kinds: dict[Any, str] = {}
    blocks: dict[Any, dict[str, Any]] = {}
    for key, task in graph.items():
        func, args = _function_and_args(task)
        if func is None:
            continue
        name = getattr(func, "__name__", "")
        kinds[key] = _kind(name)
        if kinds[key] == "blocks":
            pieces = next((a for a in args if isinstance(a, list)), [])
            block = args[0] if args else None
            blocks[key] = {
                "halo": sum(sizes.get(p, 0) for p in pieces) / PARTICLE_BYTES,
                "own": own_count(getattr(block, "bounds", None), s) if name == "_image_block" else None,
            }
    per_kind: dict[str, float] = {}
    per_worker: dict[str, float] = {}
    transfer = 0.0
    for record in stream:
        key = record["key"]
        for step in record["startstops"]:
            length = step["stop"] - step["start"]
            if step["action"] == "compute":
                kind = kinds.get(key, "assembly")
                per_kind[kind] = per_kind.get(kind, 0.0) + length
                per_worker[record["worker"]] = per_worker.get(record["worker"], 0.0) + length
                if key in blocks:
                    blocks[key]["seconds"] = length
            elif step["action"] == "transfer":
                transfer += length
    rows = list(blocks.values())

    def spread(name: str) -> dict[str, float]:
        values = [r[name] for r in rows if r.get(name) is not None]
        if not values or not statistics.fmean(values) > 0:
            return {}
        mean = statistics.fmean(values)
        return {"min": min(values), "mean": mean, "max": max(values), "max/mean": max(values) / mean}

    return {
        "blocks": len(rows),
        "halo particles": spread("halo"),
        "own particles": spread("own"),
        "block seconds": spread("seconds"),
        "halo / own (all blocks)": (
            sum(r["halo"] for r in rows) / sum(r["own"] for r in rows)
            if rows and all(r["own"] for r in rows)
            else None
        ),
        "worker compute seconds": per_worker,
        "worker max/mean": max(per_worker.values()) / statistics.fmean(per_worker.values())
        if per_worker
        else None,
        "compute seconds by kind": per_kind,
        "transfer seconds": transfer,
    }


def own_count(bounds: Any, s: Set) -> float | None:
    """Particles whose centre lies in a block's bounds ((lo, hi) per axis: x, y for an image
    along z, x, y, z for a grid; the upper faces belong to the next block)."""
    if bounds is None:
        return None
    inside = np.ones(len(s.x), dtype=bool)
    for axis, (lo, hi) in enumerate(bounds):
        column = s.x[:, axis]
        inside &= (column >= lo) & ((column < hi) if hi < 1.0 else (column <= hi))
    return float(np.count_nonzero(inside))


def on_cluster(client: Any, s: Set, chunk: int) -> dict[str, Any]:
    """The set's arrays as dask arrays of chunks held by the workers (scattered there, chunk i of
    every array on worker i mod 2), as if persisted after reading them from a file."""
    import dask.array as da

    workers = sorted(client.scheduler_info()["workers"])
    names = ("x", "h", "m", "rho", "f")
    parts: dict[str, list[Any]] = {name: [] for name in names}
    for i, start in enumerate(range(0, len(s.x), chunk)):
        chunks = [getattr(s, name)[start : start + chunk] for name in names]
        futures = client.scatter(chunks, workers=[workers[i % len(workers)]])
        for name, piece, future in zip(names, chunks, futures):
            parts[name].append(da.from_delayed(future, shape=piece.shape, dtype=piece.dtype))
    return {name: da.concatenate(parts[name]) for name in names}


# -- main -------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10_000_000)
    parser.add_argument("--pixels", type=int, default=1024)
    parser.add_argument("--grid", type=int, default=128)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cases", default="project,to_grid")
    parser.add_argument("--method", default="pencil", help="the projection's method (pencil or pixel)")
    parser.add_argument("--h", dest="h_from", choices=("neighbours", "analytic"), default="neighbours")
    parser.add_argument("--order", default="given", help="given, morton, or both: given,morton")
    parser.add_argument("--chunk", type=int, default=1 << 20, help="particles per chunk on the cluster")
    parser.add_argument("--blocks", type=int, default=None, help="blocks (default: four per worker thread)")
    parser.add_argument("--json", default=None, help="also write the results to this JSON file")
    args = parser.parse_args(argv)

    from distributed import Client, LocalCluster, get_task_stream

    started = time.perf_counter()
    print(
        f"# sphcore.distributed, N = {args.n:.3g}, {args.pixels}^2 pixels ({args.method}), {args.grid}^3 "
        f"grid; {problems.cpu_name()}, {problems.cpu_count()} threads"
    )
    print(f"# {problems.load_note(problems.cpu_count())}")
    base, setup = make_set(args.n, args.h_from)
    for what, seconds in setup.items():
        print(f"# {what}: {seconds:.1f} s")
    print(f"# h from {base.h.min():.3g} to {base.h.max():.3g} ({args.h_from})")
    results: dict[str, Any] = {
        "n": args.n,
        "pixels": args.pixels,
        "grid": args.grid,
        "method": args.method,
        "h": args.h_from,
        "setup seconds": setup,
        "cpu": problems.cpu_name(),
        "load before": problems.load_note(problems.cpu_count()),
        "cases": {},
    }
    cases = args.cases.split(",")
    orders = args.order.split(",")

    header = f"{'case':>8} {'order':>7} {'how':>32} {'median s':>9} {'over w=1':>9} {'over w=2':>9}"
    cluster = LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=logging.ERROR
    )
    with cluster, Client(cluster) as client:
        client.register_plugin(_sizes_plugin())
        for order_name in orders:
            s = base if order_name == "given" else base.reordered(morton_order(base.x))
            print(f"\n# order: {order_name}")
            print(header)
            arrays = on_cluster(client, s, args.chunk)
            for kind in cases:
                record: dict[str, Any] = {}
                single: dict[int, float] = {}
                want = None
                for threads in (1, 2):
                    seconds, peak, image = problems.measure(single_case(kind, s, args, threads), args.repeats)
                    single[threads] = seconds
                    want = image if want is None else want
                    record[f"sphcore workers={threads}"] = {"seconds": seconds, "peak MiB": peak}
                    print(f"{kind:>8} {order_name:>7} {f'sphcore, workers={threads}':>32} {seconds:9.3f}")
                assert want is not None
                times, calls = [], []
                got = None
                for _ in range(max(1, args.repeats)):
                    start = time.perf_counter()
                    lazy = distributed_call(kind, arrays, args)
                    calls.append(time.perf_counter() - start)
                    got = lazy.compute()
                    times.append(time.perf_counter() - start)
                # The balance from one more run of the graph as built (Dask's optimisation would
                # fuse a block's task with the one that pastes its result, and a chunk's pieces
                # with their blocks when there is one chunk), its tasks' bytes and times recorded.
                client.run_on_scheduler(_sizes)  # forgets the earlier runs' sizes
                lazy = distributed_call(kind, arrays, args)
                start = time.perf_counter()
                with get_task_stream(client) as ts:
                    client.compute(lazy, optimize_graph=False).result()
                unfused = time.perf_counter() - start
                sizes = client.run_on_scheduler(_sizes)
                seconds = statistics.median(times)
                scale = float(np.max(np.abs(want)))
                difference = float(np.max(np.abs(np.asarray(got) - want))) / scale
                spread = balance(dict(lazy.__dask_graph__()), ts.data, sizes, s)
                spread["seconds of that run"] = unfused
                record["sphcore.distributed"] = {
                    "seconds": seconds,
                    "call seconds (sample, graph)": statistics.median(calls),
                    "over workers=1": seconds / single[1],
                    "over workers=2": seconds / single[2],
                    "largest difference / largest value": difference,
                    "balance": spread,
                }
                results["cases"][f"{kind}, {order_name}"] = record
                how = f"distributed, 2x1, {spread['blocks']} blocks"
                print(
                    f"{kind:>8} {order_name:>7} {how:>32} {seconds:9.3f} {seconds / single[1]:9.2f} "
                    f"{seconds / single[2]:9.2f}"
                )
                print_balance(spread, statistics.median(calls), difference)
    results["load after"] = problems.load_note(problems.cpu_count())
    results["total seconds"] = time.perf_counter() - started
    print(f"\n# {results['load after']}; {results['total seconds']:.0f} s in all")
    if args.json:
        with open(args.json, "w") as out:
            json.dump(results, out, indent=1, default=str)
    return 0


def print_balance(spread: dict[str, Any], call: float, difference: float) -> None:
    def fmt(name: str, unit: str = "") -> str:
        d = spread.get(name) or {}
        if not d:
            return f"{name}: n/a"
        return (
            f"{name}: mean {d['mean']:.3g}{unit}, min {d['min']:.3g}{unit}, max {d['max']:.3g}{unit} "
            f"(max/mean {d['max/mean']:.2f})"
        )

    ratio = spread["halo / own (all blocks)"]
    print(f"#   {fmt('halo particles')}" + (f"; all halos / all own particles {ratio:.3f}" if ratio else ""))
    if ratio:
        print(f"#   {fmt('own particles')}")
    print(f"#   {fmt('block seconds', ' s')}")
    workers = ", ".join(f"{v:.2f}" for v in spread["worker compute seconds"].values())
    kinds = ", ".join(f"{k} {v:.2f} s" for k, v in sorted(spread["compute seconds by kind"].items()))
    ratio = spread["worker max/mean"]
    print(f"#   the run recorded: {spread['seconds of that run']:.2f} s (the graph as built, not fused)")
    print(f"#   computing per worker: {workers} s (max/mean {ratio:.2f}); by kind: {kinds}")
    print(
        f"#   transfers {spread['transfer seconds']:.2f} s; the call (sample, graph) {call:.2f} s; "
        f"largest difference {difference:.1e} of the largest value"
    )


if __name__ == "__main__":
    sys.exit(main())
