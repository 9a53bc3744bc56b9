"""Grids on a Dask cluster: :func:`to_grid`."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import dask.array as da
import numpy as np
from numpy.typing import DTypeLike

from .._grids import _cell_centres, _grid_spec
from .._grids import to_grid as _to_grid
from .._interpolation import interpolate as _interpolate
from .._particles import BoxLike, KernelLike
from .._validation import (
    FloatArray,
    require_box,
    require_choice,
    require_dtype,
    require_exclusive,
    require_flag,
    require_grid_method,
    require_h_mode,
    require_max_condition,
    require_workers,
)
from ._blocks import (
    _arguments,
    _assemble,
    _Block,
    _edges,
    _in_cells,
    _kd_cells,
    _sample,
)
from ._common import (
    Chunked,
    _block_count,
    _check,
    _dask,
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
    _row_set,
    _volume_arguments,
)

# -- grids ----------------------------------------------------------------------------------------


def to_grid(
    positions: Chunked,
    values: Chunked,
    h: Chunked,
    bounds: Sequence[Sequence[float]],
    shape: Sequence[int],
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    h_mode: str = "scatter",
    method: str = "auto",
    dtype: DTypeLike = np.float64,
    volumes: Chunked | None = None,
    masses: Chunked | None = None,
    densities: Chunked | None = None,
    normalize: bool = False,
    correction: str | None = None,
    h_query: Chunked | None = None,
    max_condition: float = 1e10,
    workers: int = 1,
    blocks: int | None = None,
) -> da.Array:
    """:func:`sphcore.to_grid` on a Dask cluster: the grid as a lazy ``dask.array``.

    Parameters
    ----------
    positions : array_like or dask.array.Array
        Particle positions, shape (N, D); a dask array chunked along the particles only (its D
        coordinates in one chunk).
    values : array_like or dask.array.Array
        The field at the particles, shape (N,) or (N, F) (the F fields in one chunk).
    h : float or array_like or dask.array.Array
        Smoothing length, a scalar or shape (N,).
    bounds : sequence of (float, float)
        ``(lo, hi)`` for each axis, D of them.
    shape : sequence of int
        Cells per axis, D of them.
    kernel, box, h_mode, method, dtype
        As in :func:`sphcore.to_grid`.
    volumes, masses, densities : float or array_like or dask.array.Array, optional
        Particle volumes, or masses with densities, as in :func:`sphcore.interpolate`.
    normalize, correction, max_condition
        As in :func:`sphcore.interpolate`.
    h_query : float or array_like or dask.array.Array, optional
        Smoothing lengths of the grid's points for ``"gather"`` and ``"symmetric"``: a scalar or
        one per cell, shape ``(prod(shape),)`` in the order of :func:`sphcore.grid_points`.
    workers : int, optional
        Threads of each block's call (default 1); the blocks run on the scheduler's workers.
    blocks : int, optional
        How many blocks the grid is cut into: default four per worker thread of the active
        scheduler; fewer when the grid has too few cells.

    Returns
    -------
    dask.array.Array
        Shape ``shape``, or ``(*shape, F)`` for ``values`` of shape (N, F), lazy: computed, it is
        the grid of :func:`sphcore.to_grid` to rounding (see the module's notes on exactness). Its
        chunks are the blocks, cut where another block's face lies.

    Raises
    ------
    ValueError
        For dask arrays chunked across their rows (``positions`` across its coordinates,
        ``values`` across its fields), per-particle arrays chunked unlike the others along the
        particles, and as :func:`sphcore.to_grid`. The arrays' values (finite, > 0, inside a
        periodic box) are checked when the grid is computed, the message naming the particle by
        its index in the whole array.
    TypeError
        For arguments of the wrong kind.

    See Also
    --------
    sphcore.to_grid : the single-machine function.

    Notes
    -----
    A grid that :func:`sphcore.to_grid` would gather (one ``h``, a correction, ``h_query``,
    ``method="gather"``) is gathered per block at the whole grid's cell centres, bit for bit
    those of :func:`sphcore.grid_points`; one it would scatter is scattered per block on the
    block's bounds.

    Examples
    --------
    >>> import dask.array as da
    >>> import sphcore.distributed
    >>> rng = np.random.default_rng(1)
    >>> x = da.from_array(rng.random((3000, 3)), chunks=(1000, 3))
    >>> h = da.from_array(rng.uniform(0.1, 0.2, 3000), chunks=1000)
    >>> T = x[:, 0]                                       # chunked like x along the particles
    >>> grid = sphcore.distributed.to_grid(x, T, h, [(0, 1)] * 3, (8, 8, 8), volumes=1 / 3000,
    ...                                    box=1.0, blocks=3)
    >>> one = sphcore.to_grid(x.compute(), T.compute(), h.compute(), [(0, 1)] * 3, (8, 8, 8),
    ...                       volumes=1 / 3000, box=1.0)
    >>> grid.shape, bool(np.allclose(grid.compute(), one, rtol=1e-13, atol=0))
    ((8, 8, 8), True)
    """
    _start_graph("to_grid")
    points = _points("positions", positions, None)
    n, dim = int(points.shape[0]), int(points.shape[1])
    spec, counts = _grid_spec(bounds, shape, dim)
    kernel_spec, radius = _kernel_spec(kernel)
    lengths = require_box(box, dim)
    mode = require_h_mode(h_mode).name
    correction = require_choice("correction", correction, (None, "linear"))
    normalize = require_flag("normalize", normalize)
    single = require_dtype("dtype", dtype) == np.float32
    max_condition = require_max_condition(max_condition)
    require_workers(workers, 1)
    count = _block_count(blocks)
    _volume_arguments(volumes, masses, densities)
    named: dict[str, Column | float | None] = {
        "values": _per_row("values", values, n, fields=True, optional=False),
        "h": _per_row("h", h, n, optional=False),
        "volumes": _per_row("volumes", volumes, n),
        "masses": _per_row("masses", masses, n),
        "densities": _per_row("densities", densities, n),
    }
    require_exclusive(normalize, correction)
    scatter_ok = mode == "scatter" and correction is None and h_query is None
    require_grid_method(method, single, scatter_ok)
    if n == 1 and isinstance(named["h"], (np.ndarray, da.Array)):  # one particle: one h, as there
        named["h"] = float(np.asarray(_dask.compute(named["h"])[0]).reshape(-1)[0])
    h_one = named["h"] if isinstance(named["h"], float) else None
    gather = method == "gather" or not scatter_ok or (method == "auto" and h_one is not None and not single)
    hq: Column | float | None = None
    if h_query is not None:
        if mode == "scatter":
            raise ValueError(
                "`h_query` is only used with h_mode='gather' or 'symmetric', got h_mode='scatter'"
            )
        hq = _per_row("h_query", h_query, math.prod(counts), what="grid point")
    elif mode != "scatter" and h_one is None:
        raise ValueError(
            f"`h_query` is required for h_mode={mode!r} when `h` is per particle and `at` is given"
        )
    _box_fits(lengths, radius, mode, h_one, hq)
    particles = _row_set("particles", ("positions", points), named)

    # The blocks: a kd split of the sample of the particles whose support reaches the grid.
    plan = _plan(particles, lengths, radius, mode)
    sample_x, sample_h, (extents,) = _sample(
        points, named["h"], n, count, "positions", lengths, [_extent_tasks(particles, plan)]
    )
    spacing = (spec[:, 1] - spec[:, 0]) / np.asarray(counts, dtype=np.float64)
    cells = _in_cells(sample_x, radius * sample_h, spec, counts, lengths)
    leaves = _kd_cells(cells, counts, spacing.tolist(), count)

    options: dict[str, Any] = dict(
        kernel=kernel_spec, box=_portable_box(lengths), h_mode=mode, normalize=normalize, workers=workers
    )
    if gather:
        options.update(correction=correction, max_condition=max_condition)
        if isinstance(hq, float):
            options["h_query"] = hq
    else:
        options["dtype"] = np.float32 if single else np.float64
    grid_hq = hq.reshape(counts) if isinstance(hq, (np.ndarray, da.Array)) else None
    centres = [_cell_centres(lo, hi, c) for (lo, hi), c in zip(spec, counts)]
    names = tuple(particles.arrays)
    targets: list[Any] = []
    known: list[_Bound] = []
    calls: list[tuple[_Block, Any]] = []
    for start, stop in leaves:
        mine = tuple(c[a:b] for c, a, b in zip(centres, start, stop))
        cells_b = tuple(b - a for a, b in zip(start, stop))
        sub = [_edges(lo, hi, c, a, b) for (lo, hi), c, a, b in zip(spec, counts, start, stop)]
        block_hq = None if grid_hq is None else grid_hq[tuple(slice(a, b) for a, b in zip(start, stop))]
        calls.append(
            (_Block(names, particles.scalars, options, cells_b, mine if gather else (), sub), block_hq)
        )
        lo_b, hi_b = np.array([c[0] for c in mine]), np.array([c[-1] for c in mine])
        if block_hq is not None:
            targets.append(_task(_grid_target, lo_b, hi_b, radius, block_hq))
            known.append(_Bound(lo_b, hi_b, None))
        else:
            query_h = hq if isinstance(hq, float) else h_one
            targets.append(_Target(lo_b, hi_b, 0.0 if query_h is None else radius * query_h))
            known.append(_Bound(lo_b, hi_b, targets[-1].query_reach))
    halos = _halo_tasks(particles, plan, targets, extents, known)
    results = [_task(_grid_block, block, pieces, block_hq) for (block, block_hq), pieces in zip(calls, halos)]
    fields = particles.arrays["values"]
    trailing = () if fields.ndim == 1 else (int(fields.shape[1]),)
    return _assemble(leaves, results, counts, trailing, np.float32 if single else np.float64)


def _grid_target(lo: FloatArray, hi: FloatArray, radius: float, h_query: Any) -> _Target:
    """A gathered block's target, whose query lengths are known once computed."""
    hq = np.asarray(h_query, dtype=np.float64).reshape(-1)
    _check("h_query", hq, "h", 0, scalar=True)
    return _Target(lo, hi, radius * float(np.max(hq, initial=0.0)))


def _grid_block(block: _Block, pieces: Sequence[tuple[FloatArray, ...]], h_query: Any = None) -> FloatArray:
    """A block of a grid from its halo: :func:`sphcore.interpolate` at the whole grid's cell
    centres, or :func:`sphcore.to_grid` scattering on the block's bounds."""
    arguments = _arguments(block, pieces)
    positions, values, h = arguments.pop("positions"), arguments.pop("values"), arguments.pop("h")
    if block.centres:
        mesh = np.meshgrid(*block.centres, indexing="ij")
        points = np.stack([m.reshape(-1) for m in mesh], axis=1)
        if h_query is not None:
            arguments["h_query"] = np.asarray(h_query, dtype=np.float64).reshape(-1)
        result: FloatArray = _interpolate(positions, values, h, points, **arguments)
        return result.reshape(block.shape + result.shape[1:])
    grid: FloatArray = _to_grid(
        positions, values, h, block.bounds, block.shape, method="scatter", **arguments
    )
    return grid
