"""Values at points on a Dask cluster: :func:`interpolate` and :func:`density`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import dask.array as da
import numpy as np
from numpy.typing import NDArray

from .._interpolation import density as _density
from .._interpolation import interpolate as _interpolate
from .._particles import BoxLike, KernelLike
from .._validation import (
    FloatArray,
    require_box,
    require_box_fits,
    require_choice,
    require_exclusive,
    require_flag,
    require_h_mode,
    require_max_condition,
    require_workers,
)
from ._blocks import (
    _arguments,
    _Block,
    _kd_space,
    _sample,
)
from ._common import (
    Chunked,
    _block_count,
    _check,
    _chunk_tasks,
    _da,
    _delayed,
    _start_graph,
    _task,
)
from ._halos import (
    _Bound,
    _extent_tasks,
    _halo_tasks,
    _plan,
    _Target,
)
from ._inputs import (
    Column,
    _box_fits,
    _kernel_spec,
    _per_row,
    _points,
    _portable_box,
    _query_h,
    _query_lengths,
    _row_set,
    _Set,
    _volume_arguments,
)

# -- values at points -----------------------------------------------------------------------------


class _Queries(NamedTuple):
    """One chunk's query points in one block: their indices in the chunk, the points as given,
    and their smoothing lengths (None: not per point)."""

    rows: NDArray[np.int64]
    points: FloatArray
    h_query: FloatArray | None


class _Extent(NamedTuple):
    """One chunk's query points in one block, summed up: how many, their box (wrapped into a
    periodic box) and their largest smoothing length (0 when not per point)."""

    size: int
    lo: FloatArray
    hi: FloatArray
    h_max: float


class _QueryPlan(NamedTuple):
    """What a query chunk's task needs: the names of the points and of their smoothing lengths
    (for the checks), the box, the blocks' regions (which tile space), the kernel's radius and
    the mode (for the box's check against the query lengths)."""

    name: str
    h_name: str | None
    box: FloatArray
    leaves: tuple[tuple[FloatArray, FloatArray], ...]
    radius: float
    h_mode: str


def _split_queries(
    start: int, plan: _QueryPlan, points: FloatArray, h_query: FloatArray | None = None
) -> tuple[Any, ...]:
    """One chunk's query points shared among the blocks by where they lie (wrapped into a
    periodic box, as the engine wraps them): for each block its `_Queries`, then for each block
    its `_Extent`."""
    points = np.asarray(points, dtype=np.float64)
    _check(plan.name, points, "finite", start, plan.box if plan.name == "positions" else None)
    hq = None if h_query is None else np.asarray(h_query, dtype=np.float64)
    if hq is not None and plan.h_name is not None:
        _check(plan.h_name, hq, "h", start)
        if plan.h_mode == "gather" and hq.size:
            require_box_fits(plan.box, plan.radius * float(np.max(hq)), "radius * max(h_query)")
    wrapped = points.copy()
    for axis in np.flatnonzero(plan.box > 0):
        wrapped[:, axis] = np.mod(wrapped[:, axis], plan.box[axis])
    queries, extents = [], []
    for lo, hi in plan.leaves:
        index = np.flatnonzero(np.all((wrapped >= lo) & (wrapped < hi), axis=1))
        mine = wrapped[index]
        queries.append(_Queries(index, points[index], None if hq is None else hq[index]))
        extents.append(
            _Extent(
                int(index.size),
                mine.min(axis=0, initial=np.inf),
                mine.max(axis=0, initial=-np.inf),
                float(np.max(hq[index], initial=0.0)) if hq is not None else 0.0,
            )
        )
    return (*queries, *extents)


def _points_target(extents: Sequence[_Extent], radius: float, h_query: float | None) -> _Target | None:
    """A block's target from its query points' extents (None: the block has no query point)."""
    if not sum(e.size for e in extents):
        return None
    lo = np.min([e.lo for e in extents], axis=0)
    hi = np.max([e.hi for e in extents], axis=0)
    h_max = max(e.h_max for e in extents) if h_query is None else h_query
    return _Target(lo, hi, radius * h_max)


def _points_block(
    function: str, block: _Block, queries: Sequence[_Queries], pieces: Sequence[tuple[FloatArray, ...]]
) -> tuple[tuple[NDArray[np.int64], FloatArray], ...]:
    """A block's values at its query points, for each query chunk (its indices there, values)."""
    points = np.concatenate([q.points for q in queries])
    sizes = np.cumsum([q.rows.size for q in queries])[:-1]
    if not points.shape[0]:
        return tuple((q.rows, np.zeros((0,))) for q in queries)
    arguments = _arguments(block, pieces)
    if queries[0].h_query is not None:
        arguments["h_query"] = np.concatenate([q.h_query for q in queries if q.h_query is not None])
    positions, h = arguments.pop("positions"), arguments.pop("h")
    if function == "density":
        result = _density(positions, arguments.pop("masses"), h, at=points, **arguments)
    else:
        result = _interpolate(positions, arguments.pop("values"), h, points, **arguments)
    return tuple((q.rows, part) for q, part in zip(queries, np.split(result, sizes)))


def _place(
    size: int, trailing: tuple[int, ...], parts: Sequence[tuple[NDArray[np.int64], FloatArray]]
) -> FloatArray:
    """A query chunk's values from its share of every block."""
    out = np.empty((size, *trailing))
    for index, values in parts:
        out[index] = values
    return out


def _at_points(
    function: str,
    particles: _Set,
    queries: _Set,
    query_name: str,
    query_h: str | float,
    *,
    radius: float,
    lengths: FloatArray,
    mode: str,
    options: dict[str, Any],
    count: int,
    trailing: tuple[int, ...],
) -> da.Array:
    """The values of `function` ("interpolate" or "density") at the query points, in their
    order and chunks: blocks cut from a sample of the query points, their halos, their calls,
    and each query chunk put together from its share of every block. `query_h` is the query
    points' smoothing length (0 in the scatter mode), or the name of their array of them."""
    n_queries = int(queries.points.shape[0])
    box = lengths if query_name == "positions" else np.zeros_like(lengths)
    particle_plan = _plan(particles, lengths, radius, mode)
    sample, _, (extents,) = _sample(
        queries.points, None, n_queries, count, query_name, box, [_extent_tasks(particles, particle_plan)]
    )
    for axis in np.flatnonzero(lengths > 0):
        sample[:, axis] = np.mod(sample[:, axis], lengths[axis])
    leaves = tuple(_kd_space(sample, count))
    per_point = isinstance(query_h, str)
    plan = _QueryPlan(
        query_name, query_h if isinstance(query_h, str) else None, lengths, leaves, radius, mode
    )
    hq_chunks = _chunk_tasks(queries.arrays[query_h]) if isinstance(query_h, str) else []
    split = [
        _task(_split_queries, start, plan, chunk, *hq_chunks[c : c + 1], nout=2 * len(leaves))
        for c, (start, chunk) in enumerate(zip(queries.rows.starts, _chunk_tasks(queries.points)))
    ]
    one = None if per_point else float(query_h)
    targets = [
        _task(_points_target, [chunk[len(leaves) + b] for chunk in split], radius, one)
        for b in range(len(leaves))
    ]
    reach = 0.0 if mode == "scatter" else None if one is None else radius * one
    bounds = [_Bound(lo, hi, reach) for lo, hi in leaves]
    halos = _halo_tasks(particles, particle_plan, targets, extents, bounds)
    block = _Block(tuple(particles.arrays), particles.scalars, options)
    outs = [
        _task(_points_block, function, block, [chunk[b] for chunk in split], pieces, nout=len(split))
        for b, pieces in enumerate(halos)
    ]
    places = [
        _task(_place, size, trailing, [out[c] for out in outs]) for c, size in enumerate(queries.rows.chunks)
    ]
    parts = [
        _da.from_delayed(_delayed(place), shape=(size, *trailing), dtype=np.float64)
        for place, size in zip(places, queries.rows.chunks)
    ]
    joined: da.Array = parts[0] if len(parts) == 1 else _da.concatenate(parts, axis=0)
    return joined


def interpolate(
    positions: Chunked,
    values: Chunked,
    h: Chunked,
    at: Chunked,
    *,
    kernel: KernelLike = "m4",
    volumes: Chunked | None = None,
    masses: Chunked | None = None,
    densities: Chunked | None = None,
    box: BoxLike = None,
    h_mode: str = "scatter",
    h_query: Chunked | None = None,
    normalize: bool = False,
    correction: str | None = None,
    max_condition: float = 1e10,
    workers: int = 1,
    blocks: int | None = None,
) -> da.Array:
    """:func:`sphcore.interpolate` on a Dask cluster: the values at the query points as a lazy
    ``dask.array``, in the order of ``at``.

    Parameters
    ----------
    positions : array_like or dask.array.Array
        Particle positions, shape (N, D); a dask array chunked along the particles only (its D
        coordinates in one chunk).
    values : array_like or dask.array.Array
        The field at the particles, shape (N,) or (N, F) (the F fields in one chunk).
    h : float or array_like or dask.array.Array
        Smoothing length, a scalar or shape (N,).
    at : array_like or dask.array.Array
        Query points, shape (M, D), a dask array chunked along the points only.
    kernel, box, h_mode, normalize, correction, max_condition
        As in :func:`sphcore.interpolate`.
    volumes, masses, densities : float or array_like or dask.array.Array, optional
        Particle volumes, or masses with densities, as in :func:`sphcore.interpolate`; arrays
        chunked like ``positions``.
    h_query : float or array_like or dask.array.Array, optional
        Smoothing lengths of the query points, a scalar or shape (M,) chunked like ``at``.
    workers : int, optional
        Threads of each block's call (default 1); the blocks run on the scheduler's workers.
    blocks : int, optional
        How many blocks the query points are shared among: default four per worker thread of
        the active scheduler; fewer for few points.

    Returns
    -------
    dask.array.Array
        Shape (M,), or (M, F) for ``values`` of shape (N, F), in the chunks of ``at`` (along
        M), lazy: computed, the values of :func:`sphcore.interpolate` to rounding.

    Raises
    ------
    ValueError
        For dask arrays chunked across their rows, per-particle arrays chunked unlike the others
        (``h_query`` unlike ``at``), and as :func:`sphcore.interpolate`; the arrays' values are
        checked when the result is computed, the message naming the row by its index in the
        whole array.
    TypeError
        For arguments of the wrong kind.

    See Also
    --------
    sphcore.interpolate : the single-machine function.

    Examples
    --------
    >>> import dask.array as da
    >>> import sphcore.distributed
    >>> rng = np.random.default_rng(3)
    >>> x = rng.random((4000, 2))
    >>> at = da.from_array(rng.random((500, 2)), chunks=200)
    >>> A = np.sin(2 * np.pi * x[:, 0])
    >>> V = np.full(4000, 1 / 4000)
    >>> A_at = sphcore.distributed.interpolate(x, A, 0.05, at, volumes=V, box=1.0, blocks=4)
    >>> A_at.shape, A_at.chunks
    ((500,), ((200, 200, 100),))
    >>> one = sphcore.interpolate(x, A, 0.05, at.compute(), volumes=V, box=1.0)
    >>> bool(np.allclose(A_at.compute(), one, rtol=1e-13, atol=1e-13))
    True
    """
    _start_graph("interpolate")
    points = _points("positions", positions, None)
    n, dim = int(points.shape[0]), int(points.shape[1])
    query_points = _points("at", at, dim)
    m = int(query_points.shape[0])
    kernel_spec, radius = _kernel_spec(kernel)
    lengths = require_box(box, dim)
    mode = require_h_mode(h_mode).name
    correction = require_choice("correction", correction, (None, "linear"))
    normalize = require_flag("normalize", normalize)
    max_condition = require_max_condition(max_condition)
    require_workers(workers, 1)
    count = _block_count(blocks)
    _volume_arguments(volumes, masses, densities)
    require_exclusive(normalize, correction)
    named: dict[str, Column | float | None] = {
        "values": _per_row("values", values, n, fields=True, optional=False),
        "h": _per_row("h", h, n, optional=False),
        "volumes": _per_row("volumes", volumes, n),
        "masses": _per_row("masses", masses, n),
        "densities": _per_row("densities", densities, n),
    }
    hq = _query_lengths(mode, h_query, m, named["h"], lengths, radius)
    particles = _row_set("particles", ("positions", points), named)
    queries = _row_set("query points", ("at", query_points), {"h_query": hq})
    options: dict[str, Any] = dict(
        kernel=kernel_spec,
        box=_portable_box(lengths),
        h_mode=mode,
        normalize=normalize,
        correction=correction,
        max_condition=max_condition,
        workers=workers,
    )
    if isinstance(hq, float):
        options["h_query"] = hq
    fields = particles.arrays["values"]
    trailing = () if fields.ndim == 1 else (int(fields.shape[1]),)
    return _at_points(
        "interpolate",
        particles,
        queries,
        "at",
        _query_h(mode, queries, hq, named["h"]),
        radius=radius,
        lengths=lengths,
        mode=mode,
        options=options,
        count=count,
        trailing=trailing,
    )


def density(
    positions: Chunked,
    masses: Chunked,
    h: Chunked,
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    at: Chunked | None = None,
    h_mode: str = "scatter",
    h_query: Chunked | None = None,
    workers: int = 1,
    blocks: int | None = None,
) -> da.Array:
    """:func:`sphcore.density` on a Dask cluster: the summation density, at the particles or at
    query points, as a lazy ``dask.array``.

    Parameters
    ----------
    positions : array_like or dask.array.Array
        Particle positions, shape (N, D); a dask array chunked along the particles only.
    masses : float or array_like or dask.array.Array
        Particle masses, a scalar or shape (N,), > 0.
    h : float or array_like or dask.array.Array
        Smoothing length, a scalar or shape (N,).
    kernel, box, h_mode
        As in :func:`sphcore.density`.
    at : array_like or dask.array.Array, optional
        Query points, shape (M, D); default the particles, each counted in its own sum.
    h_query : float or array_like or dask.array.Array, optional
        Smoothing lengths of the query points (of the particles, without ``at``), as in
        :func:`sphcore.density`, chunked like ``at`` (like ``positions``).
    workers : int, optional
        Threads of each block's call (default 1); the blocks run on the scheduler's workers.
    blocks : int, optional
        How many blocks the points are shared among: default four per worker thread of the
        active scheduler.

    Returns
    -------
    dask.array.Array
        Shape (N,) in the chunks of ``positions``, or (M,) in those of ``at``, lazy: computed,
        the densities of :func:`sphcore.density` to rounding.

    Raises
    ------
    ValueError
        For dask arrays chunked across their rows, per-particle arrays chunked unlike the others,
        and as :func:`sphcore.density`; the arrays' values are checked when the result is
        computed, the message naming the row by its index in the whole array.
    TypeError
        For arguments of the wrong kind.

    See Also
    --------
    sphcore.density : the single-machine function.

    Examples
    --------
    >>> import dask.array as da
    >>> import sphcore.distributed
    >>> side = (np.arange(20) + 0.5) / 20
    >>> x = np.stack(np.meshgrid(side, side, indexing="ij"), axis=-1).reshape(-1, 2)
    >>> x = da.from_array(x, chunks=(100, 2))                  # a periodic lattice of mass 1
    >>> rho = sphcore.distributed.density(x, 1 / 400, 0.08, box=1.0, blocks=4)
    >>> rho.shape, rho.chunks[0][:2], bool(np.allclose(rho.compute(), 1.0, atol=1e-2))
    ((400,), (100, 100), True)
    """
    _start_graph("density")
    points = _points("positions", positions, None)
    n, dim = int(points.shape[0]), int(points.shape[1])
    kernel_spec, radius = _kernel_spec(kernel)
    lengths = require_box(box, dim)
    mode = require_h_mode(h_mode).name
    require_workers(workers, 1)
    count = _block_count(blocks)
    named: dict[str, Column | float | None] = {
        "masses": _per_row("masses", masses, n, optional=False),
        "h": _per_row("h", h, n, optional=False),
    }
    options: dict[str, Any] = dict(
        kernel=kernel_spec, box=_portable_box(lengths), h_mode=mode, workers=workers
    )
    if at is not None:
        query_points = _points("at", at, dim)
        hq = _query_lengths(mode, h_query, int(query_points.shape[0]), named["h"], lengths, radius)
        particles = _row_set("particles", ("positions", points), named)
        queries = _row_set("query points", ("at", query_points), {"h_query": hq})
        query_name = "at"
    else:
        # At the particles: the query points are the positions, in their chunks; their lengths
        # are `h_query`, or in the gather and symmetric modes each particle's own h.
        if h_query is not None and mode == "scatter":
            raise ValueError(
                "`h_query` is only used with h_mode='gather' or 'symmetric', got h_mode='scatter'"
            )
        hq = _per_row("h_query", h_query, n, what="particle")
        _box_fits(lengths, radius, mode, named["h"], hq)
        particles = _row_set("particles", ("positions", points), {**named, "h_query": hq})
        particles.scalars.pop("h_query", None)
        own = particles.arrays.pop("h_query", None)
        if own is None and mode != "scatter" and "h" in particles.arrays:
            queries = _Set(particles.rows, particles.points, {"h": particles.arrays["h"]}, {})
        else:
            queries = _Set(particles.rows, particles.points, {} if own is None else {"h_query": own}, {})
        query_name = "positions"
    if isinstance(hq, float):
        options["h_query"] = hq
    return _at_points(
        "density",
        particles,
        queries,
        query_name,
        _query_h(mode, queries, hq, named["h"]),
        radius=radius,
        lengths=lengths,
        mode=mode,
        options=options,
        count=count,
        trailing=(),
    )
