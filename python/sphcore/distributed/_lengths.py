"""Smoothing lengths on a Dask cluster: :func:`smoothing_lengths`.

A particle's smoothing length depends on its neighbours within its support, which is what is
being solved for, so a block's halo cannot be known before its lengths are. Each block is solved
twice at most, in one graph:

1. with a halo of reach ``r1``, estimated from the sample: 1.5 times the largest distance to the
   k-th neighbour its sample points imply (k the neighbours of the first guess, or
   ``n_neighbours``). The solve reports the largest reach it used: over its particles, ``R`` times
   the largest h at which a density was summed, and the distance to the k-th neighbour of the
   first guess. At or below ``r1``, every sum of the solve saw all its neighbours: the lengths are
   those of the single machine, to rounding, and they are kept.
2. Otherwise the block is solved again with a halo of that reported reach. Missing neighbours only
   lower a density (and lengthen a k-th neighbour's distance), and a kernel that decreases outwards
   makes a lower density give a longer h, so the first solve's reach bounds the second's; the
   second checks that it does (a ``RuntimeError`` if not).

The blocks are those of :func:`sphcore.distributed.density` at the particles (a kd split of a
sample of the positions, tiling space); within a block only its own particles are solved for,
the halo serving as neighbours, and the whole set's size, mean mass, total mass and volume per
particle enter the first guess and the checks as they do on one machine.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import dask.array as da
import numpy as np
from numpy.typing import NDArray

from .._neighbours import kth_neighbour_distances
from .._particles import BoxLike, KernelLike
from .._smoothing_lengths import (
    TOL_MAX,
    Subset,
    _check_solvable,
    _first_guess,
    _from_neighbours,
    _solve,
    guess_neighbours,
    require_definition,
    require_eta,
    volume_per_particle,
)
from .._validation import (
    FloatArray,
    require_box,
    require_count,
    require_fraction,
    require_workers,
)
from ..kernels import kernel as make_kernel
from ._blocks import _kd_space, _sample
from ._common import Chunked, _block_count, _chunk_tasks, _da, _delayed, _start_graph, _task
from ._halos import _Bound, _extent_tasks, _halo, _halo_tasks, _plan, _Target
from ._inputs import _kernel_spec, _per_row, _points, _row_set
from ._points import _Extent, _place, _points_target, _Queries, _QueryPlan, _split_queries

#: The first halo's reach: this times the k-th neighbour's distance the sample implies.
FIRST_REACH = 1.5
#: Neighbours of each sample point in the sample, for that estimate.
SAMPLE_NEIGHBOURS = 8


class _Whole(NamedTuple):
    """What the blocks take from the whole set: its size, mean and total mass, volume per particle."""

    total: int
    mean_mass: float
    total_mass: float
    spacing: float


def _whole(n: int, lo: Any, hi: Any, box: FloatArray, mass_sum: Any) -> _Whole:
    total_mass = float(mass_sum)
    return _Whole(n, total_mass / n, total_mass, volume_per_particle(np.asarray(lo), np.asarray(hi), box, n))


class _Solve(NamedTuple):
    """One block's solve: the kernel as (name, parameters), the box, eta (0 with ``k``) or the
    k-th neighbour, tol, iterations and threads, the particle chunks' first rows, the names of
    the halo's arrays after the positions, and the one mass of every particle (None: per
    particle, in the halo)."""

    kernel: tuple[str, dict[str, Any]]
    box: FloatArray
    eta: float
    k: int | None
    tol: float
    max_iterations: int
    workers: int
    starts: tuple[int, ...]
    names: tuple[str, ...]
    mass: float | None


class _Result(NamedTuple):
    """A block's lengths and densities for each query chunk (its indices there, (h, rho) rows),
    and the reach its solve used (inf: it could not be solved on this halo)."""

    parts: tuple[tuple[NDArray[np.int64], FloatArray], ...]
    used: float


def _solve_block(
    solve: _Solve,
    whole: _Whole,
    queries: Sequence[_Queries],
    pieces: Sequence[tuple[FloatArray, ...]],
    reach: float,
    final: bool,
) -> _Result:
    """The block's own particles (`queries`, one entry per particle chunk) solved with the halo
    `pieces` as neighbours. Not `final` and a finite `reach`: a halo too short for the solve gives
    ``used = inf`` instead of the error it causes."""
    own = np.concatenate([start + q.rows for start, q in zip(solve.starts, queries)]).astype(np.int64)
    empty = tuple((q.rows, np.zeros((0, 2))) for q in queries)
    if not own.size:
        return _Result(empty, 0.0)
    halo = _halo(pieces, solve.names)
    rows = halo["rows"].astype(np.int64)
    targets = np.searchsorted(rows, own)
    if np.any(targets >= rows.size) or not np.array_equal(rows[np.minimum(targets, rows.size - 1)], own):
        raise RuntimeError("a block's halo does not hold all of its own particles")  # pragma: no cover
    points = halo["positions"]
    n, dim = points.shape
    name, params = solve.kernel
    kern = make_kernel(name, **params)
    masses = halo["masses"] if solve.mass is None else np.full(n, solve.mass)
    subset = Subset(targets, own, whole.total, whole.mean_mass, whole.total_mass, whole.spacing)
    k = solve.k if solve.k is not None else guess_neighbours(kern, dim, solve.eta, whole.total)
    try:
        if "h_guess" not in halo and n <= k:
            raise ValueError(f"the halo holds {n} particles, the k-th neighbour needs {k + 1}")
        if solve.k is not None:
            h, rho = _from_neighbours(points, masses, kern, solve.box, solve.k, solve.workers, subset)
            used = kern.radius * float(np.max(h))
        else:
            _check_solvable(points, masses, kern, solve.box, solve.eta, subset)
            if "h_guess" in halo:
                guess, reached = halo["h_guess"].copy(), 0.0
            else:
                guess, distance = _first_guess(points, masses, kern, solve.box, solve.eta, subset)
                # The search for each own particle's k-th neighbour reached that far.
                reached = float(np.max(distance[targets])) * (1.0 + 1e-9)
            evaluated = np.zeros(n)
            h, rho = _solve(
                points,
                masses,
                kern,
                solve.box,
                solve.eta,
                solve.tol,
                guess,
                solve.max_iterations,
                solve.workers,
                subset,
                evaluated,
            )
            used = max(kern.radius * float(np.max(evaluated[targets])), reached)
    except (ValueError, RuntimeError):
        if final or not np.isfinite(reach):  # an infinite halo has nothing longer to try
            raise
        return _Result(empty, np.inf)
    if final and used > reach:
        raise RuntimeError(
            f"a block's smoothing lengths reached {used:.6g}, beyond the halo of {reach:.6g} their first "
            "solve bounded: the density does not grow with h for some particle (a kernel that does not "
            "decrease outwards?)"
        )
    sizes = np.cumsum([q.rows.size for q in queries])[:-1]
    values = np.stack([h, rho], axis=1)
    return _Result(tuple((q.rows, part) for q, part in zip(queries, np.split(values, sizes))), used)


def _second_target(extents: Sequence[_Extent], first: _Result, reach: float) -> _Target | None:
    """The second halo's target: none when the first solve stayed within its halo."""
    if first.used <= reach:
        return None
    return _points_target(extents, 1.0, first.used * (1.0 + 1e-9))


def _second(
    solve: _Solve,
    whole: _Whole,
    queries: Sequence[_Queries],
    pieces: Sequence[tuple[FloatArray, ...]],
    first: _Result,
    reach: float,
) -> tuple[tuple[NDArray[np.int64], FloatArray], ...]:
    """A block's final lengths: the first solve's, or a second on the longer halo."""
    if first.used <= reach:
        return first.parts
    return _solve_block(solve, whole, queries, pieces, first.used * (1.0 + 1e-9), True).parts


def _first_reaches(
    sample: FloatArray, leaves: Sequence[tuple[FloatArray, FloatArray]], box: FloatArray, k: int, n: int
) -> list[float]:
    """Each block's first reach, from the distance to the k-th neighbour its sample points imply."""
    size, dim = sample.shape
    if size <= SAMPLE_NEIGHBOURS:
        return [np.inf] * len(leaves)
    d = kth_neighbour_distances(sample, SAMPLE_NEIGHBOURS, box)
    implied = FIRST_REACH * d * (k * size / (SAMPLE_NEIGHBOURS * n)) ** (1.0 / dim)
    reaches = []
    for lo, hi in leaves:
        inside = np.all((sample >= lo) & (sample < hi), axis=1)
        reaches.append(float(np.max(implied[inside], initial=0.0)))
    return reaches


def smoothing_lengths(
    positions: Chunked,
    masses: Chunked,
    *,
    eta: float | None = None,
    n_neighbours: int | None = None,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    tol: float = 1e-8,
    h_guess: Chunked | None = None,
    max_iterations: int = 100,
    workers: int = 1,
    blocks: int | None = None,
) -> tuple[da.Array, da.Array]:
    r""":func:`sphcore.smoothing_lengths` on a Dask cluster: the lengths and the densities at
    them, as two lazy ``dask.array`` arrays in the chunks of ``positions``.

    Parameters
    ----------
    positions : array_like or dask.array.Array
        Particle positions, shape (N, D); a dask array chunked along the particles only.
    masses : float or array_like or dask.array.Array
        Particle masses, a scalar or shape (N,), > 0, chunked like ``positions``.
    eta, n_neighbours, kernel, box, tol, max_iterations
        As in :func:`sphcore.smoothing_lengths`.
    h_guess : float or array_like or dask.array.Array, optional
        First guesses, as in :func:`sphcore.smoothing_lengths`, chunked like ``positions``.
    workers : int, optional
        Threads of each block's solve (default 1); the blocks run on the scheduler's workers.
    blocks : int, optional
        How many blocks the particles are shared among: default four per worker thread of the
        active scheduler.

    Returns
    -------
    h, densities : dask.array.Array
        Shape (N,) each, in the chunks of ``positions``, lazy: computed, those of
        :func:`sphcore.smoothing_lengths` to rounding (each particle follows the same iterations
        on the same neighbours; see the notes).

    Raises
    ------
    ValueError
        For dask arrays chunked across their rows, ``masses`` or ``h_guess`` chunked unlike
        ``positions``, and as :func:`sphcore.smoothing_lengths`; the arrays' values are checked
        when the result is computed, the message naming the particle by its index in the whole
        array.
    TypeError
        For arguments of the wrong kind.
    RuntimeError
        As :func:`sphcore.smoothing_lengths`, when the result is computed.

    See Also
    --------
    sphcore.smoothing_lengths : the single-machine function.

    Notes
    -----
    A particle's halo depends on the length being solved for, so each block is solved on a
    halo estimated from the sample, and solved again on a longer one when the first solve
    reached beyond it (the reach it needed bounds the second's: missing neighbours only lower a
    density, which lengthens h). Either way the solve that is kept saw, at every iteration, every
    neighbour of every particle it solved for: the lengths are the single machine's to the
    rounding of the sums. On 5e4 particles in 16 blocks (a Plummer-like sphere in a uniform
    background, open or periodic, and a uniform set) no block needed the second solve.

    Examples
    --------
    >>> import dask.array as da
    >>> import sphcore.distributed
    >>> rng = np.random.default_rng(4)
    >>> x = rng.random((3000, 3))
    >>> h, rho = sphcore.distributed.smoothing_lengths(da.from_array(x, chunks=(1000, 3)), 1 / 3000,
    ...                                                box=1.0, blocks=4)
    >>> h.chunks, rho.shape
    (((1000, 1000, 1000),), (3000,))
    >>> one, _ = sphcore.smoothing_lengths(x, 1 / 3000, box=1.0)
    >>> bool(np.allclose(h.compute(), one, rtol=1e-12, atol=0))
    True
    """
    _start_graph("smoothing_lengths")
    points = _points("positions", positions, None)
    n, dim = int(points.shape[0]), int(points.shape[1])
    kernel_spec, radius = _kernel_spec(kernel)
    kern = make_kernel(kernel)
    lengths = require_box(box, dim)
    tolerance = require_fraction("tol", tol, TOL_MAX)
    iterations = require_count("max_iterations", max_iterations)
    require_workers(workers, 1)
    count = _block_count(blocks)
    named = {
        "masses": _per_row("masses", masses, n, optional=False),
        "h_guess": _per_row("h_guess", h_guess, n),
    }
    ratio, k = require_definition(eta, n_neighbours, h_guess, n)
    if k is None:
        require_eta(kern, dim, ratio)
    if n == 0:
        nothing: da.Array = _da.zeros((0,), chunks=1)
        return nothing, nothing
    particles = _row_set("particles", ("positions", points), named)
    particles.arrays["rows"] = _da.arange(n, chunks=(particles.rows.chunks,)).astype(np.float64)
    m: Any = particles.arrays.get("masses")
    mass_sum = m.sum() if m is not None else float(particles.scalars["masses"] or 0.0) * n
    whole = _task(_whole, n, points.min(axis=0), points.max(axis=0), lengths, mass_sum)

    # The blocks, from a sample of the positions as they are wrapped into a periodic box.
    names = tuple(particles.arrays)
    # Gathered with each block's reach: its particles' own h are not known (and not read).
    halo_plan = _plan(particles, lengths, radius, "gather")
    sample, _, (chunk_extents,) = _sample(
        points, None, n, count, "positions", lengths, [_extent_tasks(particles, halo_plan)]
    )
    for axis in np.flatnonzero(lengths > 0):
        sample[:, axis] = np.mod(sample[:, axis], lengths[axis])
    leaves = tuple(_kd_space(sample, count))
    k_guess = k if k is not None else guess_neighbours(kern, dim, ratio, n)
    reaches = _first_reaches(sample, leaves, lengths, max(k_guess, 1), n)

    plan = _QueryPlan("positions", None, lengths, leaves, radius, "gather")
    split = [
        _task(_split_queries, start, plan, chunk, nout=2 * len(leaves))
        for start, chunk in zip(particles.rows.starts, _chunk_tasks(particles.points))
    ]
    queries = [[chunk[b] for chunk in split] for b in range(len(leaves))]
    extents = [[chunk[len(leaves) + b] for chunk in split] for b in range(len(leaves))]
    first_targets = [_task(_points_target, e, 1.0, r) for e, r in zip(extents, reaches)]
    first_bounds = [_Bound(lo, hi, r) for (lo, hi), r in zip(leaves, reaches)]
    first_halos = _halo_tasks(particles, halo_plan, first_targets, chunk_extents, first_bounds)
    solve = _Solve(
        kernel_spec,
        lengths,
        ratio,
        k,
        tolerance,
        iterations,
        workers,
        tuple(particles.rows.starts),
        names,
        particles.scalars.get("masses"),
    )
    firsts = [
        _task(_solve_block, solve, whole, q, pieces, r, False)
        for q, pieces, r in zip(queries, first_halos, reaches)
    ]
    second_targets = [_task(_second_target, e, f, r) for e, f, r in zip(extents, firsts, reaches)]
    second_halos = _halo_tasks(particles, halo_plan, second_targets)
    finals = [
        _task(_second, solve, whole, q, pieces, f, r, nout=len(split))
        for q, pieces, f, r in zip(queries, second_halos, firsts, reaches)
    ]
    places = [
        _task(_place, size, (2,), [out[c] for out in finals]) for c, size in enumerate(particles.rows.chunks)
    ]
    parts = [
        _da.from_delayed(_delayed(place), shape=(size, 2), dtype=np.float64)
        for place, size in zip(places, particles.rows.chunks)
    ]
    joined: da.Array = parts[0] if len(parts) == 1 else _da.concatenate(parts, axis=0)
    return joined[:, 0], joined[:, 1]
