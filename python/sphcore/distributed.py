"""sphcore on a Dask cluster: :func:`to_grid`, :func:`project`, :func:`interpolate` and
:func:`density`, with the arguments of their namesakes in :mod:`sphcore` (and ``blocks``), for
particles given as ``dask.array`` arrays chunked along the particles, or as NumPy arrays; the
results are lazy ``dask.array`` arrays.

It needs ``dask[array]``, and ``distributed`` for a cluster (the ``dask`` extra: ``pip install
"sphcore[dask]"``): ``import sphcore`` does not import them, ``import sphcore.distributed`` does.
The work runs on the active scheduler, a ``distributed.Client`` if one exists, else Dask's
default; nothing here schedules tasks.

Design
------
Decomposition of the output, balanced by particles. The output (the cells of a grid, the pixels
of an image, the query points) is cut into blocks by a kd split of a seeded random sample of the
particles (of the query points for :func:`interpolate` and :func:`density`): each split shares
the region's sample points between its two halves in proportion to the blocks each half gets,
along the region's longest side, so blocks follow the particles and not the volume -- a cluster
holding half the particles of a uniform background is cut into half of the blocks, instead of
landing on one worker. Cuts of grids and images lie on cell or pixel edges; the blocks of query
points tile all of space. A coarse grid of equal cells would put the cluster in a few of them,
and a grid cut at each axis' quantiles balances the slabs but not their crossings. The sample is
computed when the function is called (it shapes the graph; every other step is lazy). There are
four blocks per worker thread (``blocks=`` sets the number): the work of a block is not only its
particle count (a scattered grid costs each particle the cells in its support), and several
blocks per worker let the scheduler even that out.

A halo per block. Particle j is needed by a block when its support reaches the block's box: the
distance from x_j to the box is below ``R h_j`` with ``h_mode="scatter"``, ``R h_q`` with the
largest query length of the block (``"gather"``), ``R max(h_j, h_q)`` (``"symmetric"``, whose pair
length is the mean of the two), R the kernel's support radius. Shepard normalisation and the
linear correction sum over the same neighbours, so the same halo serves them. On periodic axes
the distance is the minimum image's: halos wrap around the box. An image's halo is tested per
axis (the support's bounding square against the block): a pixel inside that square but outside
the support still gets a share at the rounding level from the exact pixel integration, and
keeping it keeps those bits. One task per particle chunk tests its particles against every
block's box in one vectorised NumPy pass (taking particles within 1e-6 of their reach beyond it
too, which adds nothing) and checks the chunk's values (finite, > 0, inside a periodic box),
naming a bad particle by its index in the whole array. A block's halo is its selections of the
chunks in chunk order, that is in the particles' global order: the same particles in the same
order whatever the chunks, so a result does not depend on them, bit for bit.

Each block by the single-machine code. One task per block calls, on its halo,
:func:`sphcore.to_grid` scattering on the block's bounds, :func:`sphcore.interpolate` at the
block's points (for a grid that :func:`sphcore.to_grid` would gather: at the whole grid's cell
centres, the same doubles :func:`sphcore.grid_points` gives), :func:`sphcore.density`, or
:func:`sphcore.project` on the sub-image. A grid or an image is one ``dask.array`` in regular
chunks (about one per block, their edges moved to block faces nearby), each chunk pasted from the
blocks it overlaps; values at points come back in the order and the chunks of ``at`` (of
``positions``, for densities at the particles). No task ever holds the whole particle set. NumPy
inputs travel inside the graph: pass large sets as dask arrays (from their files, or persisted).

Exactness
---------
Every value is the single machine's to rounding: the same neighbours, the same kernel values,
summed in another order. The compiled engine sums in the order of its own neighbour search, which
it builds on the particles it is given (a block's halo), and a grid scattered on a block's bounds
has cell centres ``lo' + (i + 1/2) dx`` that may differ from the whole grid's in the last bit.
The differences are a few units in the last place of the largest values (the tests measure up to
3e-15 of the largest value, and hold them to 1e-13 of it); the linear correction multiplies them
by the condition number of its moment matrix (``Diagnostics.condition``, up to
``max_condition``), as it does the single machine's own rounding, and ``dtype=np.float32`` grids
agree to float32's rounding.

Bit-identical: :func:`project` wherever the pixel edges ``x0 + i dx`` and ``y0 + j dy`` are exact
in doubles (bounds and pixel sizes that are binary fractions, such as ``(0, 1)`` with a power of
two of pixels), because each pixel sums its particles in index order, which the halo keeps; and
any result computed from the same inputs in other chunks (NumPy or dask). Everything else agrees
to rounding (often to the bit, with no guarantee).

Not yet provided
----------------
``smoothing_lengths``; ``diagnostics=True``; a scheduler address (the active scheduler is used);
a command line. A few checks of the single-machine functions span all the particles or cells and
are made per block here, on what the block uses: that all smoothing lengths lie within a factor
1e50 of each other, that a periodic box holds twice the symmetric mode's support, and the values
of a grid's ``h_query`` array (the message then names no cell).

Examples
--------
>>> import dask.array as da
>>> import sphcore.distributed
>>> rng = np.random.default_rng(0)
>>> x = da.from_array(rng.random((4000, 2)), chunks=(1000, 2))
>>> V = np.full(4000, 1 / 4000)
>>> image = sphcore.distributed.to_grid(x, np.ones(4000), 0.04, [(0, 1), (0, 1)], (32, 32),
...                                     volumes=V, box=1.0, normalize=True, blocks=4)
>>> type(image).__name__, image.shape
('Array', (32, 32))
>>> bool(np.allclose(image.compute(), 1.0))
True
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import Any, NamedTuple, Union

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

try:
    import dask
    import dask.array as da
    from dask.delayed import Delayed
except ImportError as error:  # pragma: no cover - the optional dependency is missing
    raise ImportError(
        "sphcore.distributed needs dask: pip install 'sphcore[dask]' (or 'dask[array]' distributed)"
    ) from error

from ._grids import _cell_centres, _grid_spec
from ._grids import to_grid as _to_grid
from ._interpolation import density as _density
from ._interpolation import interpolate as _interpolate
from ._particles import BoxLike, KernelLike, _available_threads
from ._projections import METHODS as PROJECTION_METHODS
from ._projections import _frame
from ._projections import project as _project
from ._validation import (
    H_MAX,
    H_MIN,
    FloatArray,
    as_float_array,
    require_box,
    require_box_fits,
    require_choice,
    require_count,
    require_dtype,
    require_flag,
    require_h_mode,
    require_max_condition,
    require_workers,
)
from .kernels import kernel as make_kernel

__all__ = ["density", "interpolate", "project", "to_grid"]

# Dask's functions are not annotated: they are called through these (as Any), their results
# annotated where they are kept.
_dask: Any = dask
_da: Any = da

#: An input array: NumPy (or anything NumPy reads) or a ``dask.array.Array``.
Chunked = Union[ArrayLike, da.Array]

#: Blocks per worker thread, when ``blocks`` is not given.
BLOCKS_PER_THREAD = 4
#: The seed of the sample the blocks are cut from (the same inputs give the same blocks).
SAMPLE_SEED = 20240612
#: Sample points per block, and at most in all.
SAMPLE_PER_BLOCK, SAMPLE_MAX = 1000, 100_000
#: The halo test's margin: a particle within (1 + HALO_MARGIN) times its reach of a block is taken.
HALO_MARGIN = 1e-6
#: NumPy arrays are cut into one chunk per worker thread, of at least this many rows.
NUMPY_CHUNK_ROWS = 1 << 14

#: What each per-particle (or per-query) argument must hold, checked chunk by chunk in the tasks.
CHECKS = {
    "positions": "finite",
    "at": "finite",
    "values": "finite",
    "h": "h",
    "h_query": "h",
    "volumes": "positive",
    "masses": "positive",
    "densities": "positive",
    "weights": "nonnegative",
}


# -- the scheduler --------------------------------------------------------------------------------


def _threads() -> int:
    """Worker threads of the active scheduler: a ``distributed.Client``'s, else Dask's default
    (its ``num_workers`` setting, or this machine's cores)."""
    distributed = sys.modules.get("distributed")
    if distributed is not None:
        try:
            client = distributed.default_client()
        except ValueError:  # no client
            pass
        else:
            return max(1, sum(int(n) for n in client.nthreads().values()))
    configured = dask.config.get("num_workers", None)
    return max(1, int(configured) if configured else _available_threads())


def _block_count(blocks: Any) -> int:
    return BLOCKS_PER_THREAD * _threads() if blocks is None else require_count("blocks", blocks)


def _task(function: Any, *args: Any, nout: int | None = None) -> Any:
    """``dask.delayed(function, nout=nout)(*args)``: one task of the graph (a Delayed, or with
    `nout` a tuple of them)."""
    return dask.delayed(function, nout=nout)(*args)  # type: ignore[attr-defined]


def _chunk_tasks(array: da.Array) -> list[Delayed]:
    """The chunks of an array chunked along axis 0 only, one Delayed each, in order."""
    chunks: Any = array
    return list(chunks.to_delayed().reshape(-1))


# -- inputs ---------------------------------------------------------------------------------------

Column = Union[da.Array, FloatArray]


def _describe(value: Any) -> str:
    if isinstance(value, da.Array):
        return f"a dask array of shape {value.shape} and dtype {value.dtype}"
    return f"an array of shape {np.shape(value)}"


def _as_array(name: str, value: Any) -> Column:
    """A dask array as float64 (converted lazily), or a float64 NumPy copy of anything else."""
    if not isinstance(value, da.Array):
        return as_float_array(name, value)
    if value.dtype.kind not in "iuf":
        raise TypeError(f"`{name}` must be real numbers (not bools), got {_describe(value)}")
    if any(isinstance(s, float) and math.isnan(s) for s in value.shape):
        raise ValueError(
            f"`{name}` has unknown chunk sizes (shape {value.shape}): call its compute_chunk_sizes()"
        )
    if value.ndim == 0:  # a lazy scalar: read now, it has no chunks to follow
        return as_float_array(name, _dask.compute(value)[0])
    converted: da.Array = value if value.dtype == np.float64 else _da.asarray(value).astype(np.float64)
    return converted


def _one_chunk_across(name: str, array: Column, what: str) -> None:
    if isinstance(array, da.Array) and array.ndim == 2 and len(array.chunks[1]) != 1:
        raise ValueError(
            f"`{name}` must be chunked along its rows only (axis 1, {what}, in one chunk), got chunks "
            f"{array.chunks}"
        )


def _points(name: str, value: Any, dim: int | None) -> Column:
    """Positions (dim None) or query points of `dim` coordinates: shape and chunks."""
    array = _as_array(name, value)
    if dim is None:
        if array.ndim != 2 or array.shape[1] not in (1, 2, 3):
            raise ValueError(f"`{name}` must have shape (N, D) with D in 1..3, got {array.shape}")
    elif array.ndim != 2 or array.shape[1] != dim:
        raise ValueError(f"`{name}` must have shape (M, {dim}) like `positions`, got {array.shape}")
    _one_chunk_across(name, array, "the coordinates")
    return array


def _per_row(
    name: str, value: Any, n: int, *, fields: bool = False, what: str = "particle", optional: bool = True
) -> Column | float | None:
    """A per-particle (or per-query) argument: None (if `optional`), a float (checked here), or an
    array of shape (n,) (with ``fields``, (n,) or (n, F); its values are checked in the tasks)."""
    if value is None and optional:
        return None
    array = _as_array(name, value)
    if fields:
        if array.ndim not in (1, 2) or array.shape[0] != n:
            raise ValueError(
                f"`{name}` must have shape ({n},) or ({n}, F) (one row per {what}), got {array.shape}"
            )
        _one_chunk_across(name, array, "the fields")
        return array
    if array.ndim == 0:
        number = float(array)
        _check(name, np.array([number]), CHECKS[name], 0, scalar=True)
        return number
    if array.shape != (n,):
        raise ValueError(
            f"`{name}` must be a scalar or have shape ({n},) (one per {what}), got {array.shape}"
        )
    return array


class _Rows:
    """The chunks along axis 0 that every array of one set (the particles, or the query points)
    shares: those of the first dask array among them, into which NumPy arrays are cut."""

    def __init__(self, kind: str, n: int, arrays: Sequence[tuple[str, Any]]) -> None:
        self.kind = kind
        self.reference = next(
            ((name, a) for name, a in arrays if isinstance(a, da.Array) and a.ndim >= 1), None
        )
        if self.reference is not None:
            self.chunks = tuple(int(c) for c in self.reference[1].chunks[0])
        else:
            rows = max(NUMPY_CHUNK_ROWS, -(-n // _threads()))
            self.chunks = tuple(min(rows, n - s) for s in range(0, n, rows)) or (0,)
        self.starts = [0, *np.cumsum(self.chunks[:-1], dtype=np.int64).tolist()]

    def chunked(self, name: str, array: Column) -> da.Array:
        """`array` as a dask array in these chunks (a dask array must already have them)."""
        if not isinstance(array, da.Array):
            cut: da.Array = _da.from_array(array, chunks=(self.chunks,) + tuple(array.shape[1:]))
            return cut
        got = tuple(int(c) for c in array.chunks[0])
        if got != self.chunks:
            assert self.reference is not None
            other = self.reference[0]
            raise ValueError(
                f"`{name}` must be chunked like `{other}` along the {self.kind} (axis 0), got chunks "
                f"{got} for `{name}` and {self.chunks} for `{other}`"
            )
        return array


class _Set(NamedTuple):
    """A set of rows (the particles, or the query points): the first array (positions or query
    points), the other per-row arrays by name, all in the same chunks, and the per-row arguments
    given as one number (or None) by name."""

    rows: _Rows
    points: da.Array
    arrays: dict[str, da.Array]
    scalars: dict[str, float | None]


def _row_set(kind: str, first: tuple[str, Column], named: dict[str, Column | float | None]) -> _Set:
    rows = _Rows(kind, int(first[1].shape[0]), [first, *named.items()])
    arrays = {
        name: rows.chunked(name, v) for name, v in named.items() if isinstance(v, (np.ndarray, da.Array))
    }
    scalars = {name: v for name, v in named.items() if not isinstance(v, (np.ndarray, da.Array))}
    return _Set(rows, rows.chunked(first[0], first[1]), arrays, scalars)


def _kernel_spec(kernel: KernelLike) -> tuple[tuple[str, dict[str, Any]], float]:
    """The kernel as (name, parameters), what a worker rebuilds it from (kernels do not pickle),
    and its support radius."""
    k = make_kernel(kernel)
    return (k.name, k.params), k.radius


def _volume_arguments(volumes: Any, masses: Any, densities: Any) -> None:
    """One of the two forms of the volumes (their values are checked in the tasks)."""
    if volumes is not None:
        if masses is not None or densities is not None:
            raise ValueError("give either `volumes`, or `masses` with `densities`, not both")
        return
    if masses is None or densities is None:
        missing = (
            "`densities`" if masses is not None else "`masses`" if densities is not None else "`volumes`"
        )
        raise ValueError(
            f"{missing} missing: particle volumes are needed, as `volumes`, or as `masses` with `densities`"
        )


def _portable_box(lengths: FloatArray) -> list[float | None]:
    """The checked box (one length per axis, 0 for open axes) as the single-machine functions
    take it, a list with None for the open axes: what the blocks' calls are given."""
    return [float(length) if length > 0 else None for length in lengths]


# -- checks of the values, in the tasks -----------------------------------------------------------


def _check(
    name: str,
    rows: FloatArray,
    kind: str,
    start: int | NDArray[np.int64],
    box: FloatArray | None = None,
    *,
    scalar: bool = False,
) -> None:
    """The single-machine functions' checks on one chunk, whose first row is row `start` of the
    whole array (or on rows `start` of it): the message gives the index in the whole array (none
    for a scalar)."""

    def fail(message: str, bad: NDArray[np.bool_]) -> None:
        if scalar:
            raise ValueError(message)
        at = np.unravel_index(int(np.argmax(bad)), bad.shape)
        row = int(at[0]) + start if isinstance(start, int) else int(start[int(at[0])])
        index = (row, *(int(i) for i in at[1:]))
        raise ValueError(f"{message} at index {index[0] if len(index) == 1 else index}")

    finite = np.isfinite(rows)
    if kind in ("positive", "h"):
        bad = ~(finite & (rows > 0))
        if bad.any():
            fail(f"`{name}` must be finite and > 0, got {rows[bad].flat[0]}", bad)
    elif not finite.all():
        fail(f"`{name}` must be finite, got {rows[~finite].flat[0]}", ~finite)
    if kind == "h":
        bad = ~((rows >= H_MIN) & (rows <= H_MAX))
        if bad.any():
            fail(f"`{name}` must be in [{H_MIN:g}, {H_MAX:g}], got {float(rows[bad].flat[0])!r}", bad)
    if kind == "nonnegative":
        bad = rows < 0
        if bad.any():
            fail(f"`{name}` must be >= 0, got {rows[bad].flat[0]}", bad)
    lengths = np.zeros(0) if box is None else box
    for axis in np.flatnonzero(lengths > 0):
        column = rows[:, axis]
        bad = (column < 0) | (column >= lengths[axis])
        if bad.any():
            fail(
                f"`{name}` must lie in [0, {lengths[axis]:g}) on periodic axis {axis}, got "
                f"{float(column[int(np.argmax(bad))])!r}",
                bad,
            )


# -- the halo test --------------------------------------------------------------------------------


class _Target(NamedTuple):
    """A block as the halo test sees it: the box [lo, hi] of its points (on the test's axes) and
    the reach of its queries, R max(h_query), for the gather and symmetric modes."""

    lo: FloatArray
    hi: FloatArray
    query_reach: float


def _axis_distance(x: FloatArray, lo: float, hi: float, period: float, reach: float) -> FloatArray:
    """The distance from coordinates x to [lo, hi], the minimum image's on a periodic axis where
    it matters: where it may be `reach` or less (x in [0, period) there)."""
    if period > 0 and not (lo - reach > 0 and hi + reach < period):  # images may come nearer
        width = hi - lo
        if width >= period:
            return np.zeros_like(x)
        t = np.mod(x - lo, period)  # the image of x at or above lo, less than a period up
        beyond: FloatArray = np.where(t <= width, 0.0, np.minimum(t - width, period - t))
        return beyond
    outside = lo - x
    np.maximum(outside, x - hi, out=outside)
    np.maximum(outside, 0.0, out=outside)
    return outside


def _near(
    coordinates: FloatArray, reach: FloatArray | float, target: _Target, periods: FloatArray, square: bool
) -> NDArray[np.bool_]:
    """Which points lie within `reach` (> 0, one or one per point) of the target's box, with a
    margin (a particle just beyond its support adds nothing, so taking it changes nothing): by
    distance, or with `square` by axis (the support's bounding box meets the target's)."""
    scale = float(np.max(np.abs(np.concatenate([target.lo, target.hi, periods]))))
    limit = np.asarray(reach) * (1.0 + HALO_MARGIN) + 1e-12 * scale
    largest = float(np.max(limit, initial=0.0))
    total = np.zeros(coordinates.shape[0])
    with np.errstate(over="ignore"):
        for axis in range(coordinates.shape[1]):
            lo, hi = float(target.lo[axis]), float(target.hi[axis])
            d = _axis_distance(coordinates[:, axis], lo, hi, float(periods[axis]), largest)
            d /= limit
            if square:
                np.maximum(total, d, out=total)
            else:
                total += d * d
    near: NDArray[np.bool_] = total <= 1.0
    return near


class _ParticlePlan(NamedTuple):
    """What a particle chunk's task needs: the names of its arrays after the positions, the box,
    the test's coordinates (``frame @ position``; None: the position), their periods and the
    test (by distance; ``square``: by axis), and how a particle's reach is formed (its own
    ``radius * h``, the block's query reach, or the larger)."""

    names: tuple[str, ...]
    box: FloatArray
    frame: FloatArray | None
    periods: FloatArray
    square: bool
    radius: float
    h_mode: str
    h: float | None


def _split_particles(
    start: int,
    plan: _ParticlePlan,
    targets: Sequence[_Target | None],
    positions: FloatArray,
    *arrays: FloatArray,
) -> tuple[tuple[FloatArray, ...], ...]:
    """One chunk's particles (positions, then `arrays` in ``plan.names`` order) that each target
    needs: the chunk's share of every block's halo. Checks the chunk first."""
    positions = np.asarray(positions, dtype=np.float64)
    arrays = tuple(np.asarray(a, dtype=np.float64) for a in arrays)
    _check("positions", positions, "finite", start, plan.box)
    for name, array in zip(plan.names, arrays):
        _check(name, array, CHECKS[name], start)
    if plan.h is None:
        h = arrays[plan.names.index("h")]
        if plan.h_mode == "scatter" and h.size:
            require_box_fits(plan.box, plan.radius * float(np.max(h)), "radius * max(h)")
        own: FloatArray | float = plan.radius * h
    else:
        own = plan.radius * plan.h
    coordinates = positions if plan.frame is None else positions @ plan.frame.T
    pieces = []
    for target in targets:
        if target is None:
            mask = np.zeros(positions.shape[0], dtype=bool)
        else:
            reach = (
                own
                if plan.h_mode == "scatter"
                else target.query_reach
                if plan.h_mode == "gather"
                else np.maximum(own, target.query_reach)
            )
            mask = _near(coordinates, reach, target, plan.periods, plan.square)
        pieces.append((positions[mask], *(a[mask] for a in arrays)))
    return tuple(pieces)


def _halo(pieces: Sequence[tuple[FloatArray, ...]], names: tuple[str, ...]) -> dict[str, FloatArray]:
    """A block's halo: its pieces of every chunk, in chunk order (the particles' global order)."""
    return {name: np.concatenate([p[i] for p in pieces]) for i, name in enumerate(("positions", *names))}


def _halo_tasks(
    particles: _Set, plan: _ParticlePlan, targets: Sequence[_Target | None | Delayed]
) -> list[list[Delayed]]:
    """The halo tasks, one per particle chunk; for each block, its piece of every chunk in order."""
    columns = [_chunk_tasks(particles.points)] + [_chunk_tasks(particles.arrays[n]) for n in plan.names]
    split = [
        _task(_split_particles, start, plan, list(targets), *chunk, nout=len(targets))
        for start, chunk in zip(particles.rows.starts, zip(*columns))
    ]
    return [[chunk[b] for chunk in split] for b in range(len(targets))]


def _plan(
    particles: _Set,
    box: FloatArray,
    radius: float,
    h_mode: str,
    frame: FloatArray | None = None,
    periods: FloatArray | None = None,
) -> _ParticlePlan:
    """A grid's, or the points', halo test (by distance); with `frame`, an image's (by axis)."""
    h = particles.scalars.get("h")
    return _ParticlePlan(
        tuple(particles.arrays),
        box,
        frame,
        box if periods is None else periods,
        frame is not None,
        radius,
        h_mode,
        h,
    )


# -- the decomposition ----------------------------------------------------------------------------


def _sample(
    points: Column, h: Any, n: int, blocks: int, name: str, box: FloatArray
) -> tuple[FloatArray, Any]:
    """A seeded random sample of the points (and the same rows of `h`, or `h` itself when it is
    a number), computed together and checked: what the blocks are cut from."""
    size = min(n, SAMPLE_MAX, SAMPLE_PER_BLOCK * blocks)
    rng = np.random.default_rng(SAMPLE_SEED)
    index = np.sort(rng.choice(n, size=size, replace=False)) if size < n else np.arange(n)
    lazy = [a[index] if isinstance(a, (da.Array, np.ndarray)) else a for a in (points, h)]
    x, hs = _dask.compute(*lazy)
    x = np.asarray(x, dtype=np.float64)
    _check(name, x, "finite", index, box)
    if isinstance(hs, np.ndarray):
        _check("h", hs, "h", index)
    return x, hs


def _kd_cells(
    sample: FloatArray, counts: Sequence[int], widths: Sequence[float], blocks: int
) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """Up to `blocks` boxes of whole cells, index ranges ``(start, stop)`` that tile the grid
    `counts`: each region is split along its longest side (`widths`: a cell's size per axis) at
    the cell edge nearest the quantile of the sample points (in cell units) that shares them
    between the halves as the blocks are shared."""
    leaves: list[tuple[tuple[int, ...], tuple[int, ...]]] = []

    def split(start: list[int], stop: list[int], points: FloatArray, k: int) -> None:
        sizes = [b - a for a, b in zip(start, stop)]
        axes = [a for a in range(len(counts)) if sizes[a] >= 2]
        if k <= 1 or not axes:
            leaves.append((tuple(start), tuple(stop)))
            return
        axis = max(axes, key=lambda a: (sizes[a] * widths[a], -a))
        left = k // 2
        if points.shape[0]:
            edge = int(np.rint(np.quantile(points[:, axis], left / k)))
        else:
            edge = start[axis] + int(np.rint(sizes[axis] * left / k))
        edge = min(max(edge, start[axis] + 1), stop[axis] - 1)
        below = points[:, axis] < edge
        split(start, [*stop[:axis], edge, *stop[axis + 1 :]], points[below], left)
        split([*start[:axis], edge, *start[axis + 1 :]], stop, points[~below], k - left)

    split([0] * len(counts), list(counts), sample, blocks)
    return leaves


def _kd_space(sample: FloatArray, blocks: int) -> list[tuple[FloatArray, FloatArray]]:
    """Up to `blocks` boxes ``[lo, hi)`` that tile all of space (the outer ones unbounded), each
    region split along the sample points' widest spread, at the one of them below which the
    quantile falls (a face through a point: the point is in the block above)."""
    leaves: list[tuple[FloatArray, FloatArray]] = []

    def split(lo: FloatArray, hi: FloatArray, points: FloatArray, k: int) -> None:
        if k > 1 and points.shape[0] >= 2:
            spread = points.max(axis=0) - points.min(axis=0)
            axis = int(np.argmax(spread))
            left = k // 2
            value = float(np.quantile(points[:, axis], left / k, method="lower"))  # a sample point
            below = points[:, axis] < value
            if spread[axis] > 0 and below.any() and not below.all():
                upper, lower = hi.copy(), lo.copy()
                upper[axis] = lower[axis] = value
                split(lo, upper, points[below], left)
                split(lower, hi, points[~below], k - left)
                return
        leaves.append((lo, hi))

    dim = sample.shape[1]
    split(np.full(dim, -np.inf), np.full(dim, np.inf), sample, blocks)
    return leaves


def _in_cells(
    coordinates: FloatArray, reach: Any, spec: FloatArray, counts: Sequence[int], periods: FloatArray
) -> FloatArray:
    """Sample points (coordinates along the output's axes) in cell units of the grid `spec`:
    those whose support reaches it, on periodic axes moved to their image at or above ``lo``."""
    lo, hi = spec[:, 0], spec[:, 1]
    x = coordinates.copy()
    for axis in np.flatnonzero(periods > 0):
        x[:, axis] = lo[axis] + np.mod(x[:, axis] - lo[axis], periods[axis])
    margin = np.reshape(reach, (-1, 1)) if np.ndim(reach) else reach
    keep = np.all((x >= lo - margin) & (x <= hi + margin), axis=1)
    size = np.asarray(counts, dtype=np.float64)
    cells: FloatArray = np.clip((x[keep] - lo) / ((hi - lo) / size), 0.0, size)
    return cells


def _edges(lo: float, hi: float, count: int, start: int, stop: int) -> tuple[float, float]:
    """Cell edges ``lo + i (hi - lo) / count`` at i = start and stop (lo and hi themselves at the
    ends), with the single-machine grid's spacing."""
    step = (hi - lo) / count
    return (lo if start == 0 else lo + start * step), (hi if stop == count else lo + stop * step)


def _output_cuts(
    leaves: Sequence[tuple[tuple[int, ...], tuple[int, ...]]], counts: Sequence[int]
) -> list[list[int]]:
    """The output's chunk edges per axis: a regular grid of about as many chunks as blocks (more
    pieces on the axes with more cells), each edge moved to a block face within a quarter of a
    chunk of it, so that a chunk draws on few blocks."""
    parts = [1] * len(counts)
    while math.prod(parts) < len(leaves):
        axis = max(range(len(counts)), key=lambda a: (counts[a] / parts[a], -a))
        if counts[axis] < parts[axis] + 1:
            break
        parts[axis] += 1
    cuts = []
    for axis, (count, p) in enumerate(zip(counts, parts)):
        faces = np.array(sorted({leaf[0][axis] for leaf in leaves} | {leaf[1][axis] for leaf in leaves}))
        edges = [0]
        for i in range(1, p):
            target = round(i * count / p)
            near = int(faces[np.argmin(np.abs(faces - target))])
            edge = near if abs(near - target) <= count / (4 * p) else target
            if edges[-1] < edge < count:
                edges.append(edge)
        cuts.append([*edges, count])
    return cuts


def _paste(
    start: tuple[int, ...],
    stop: tuple[int, ...],
    trailing: tuple[int, ...],
    dtype: Any,
    boxes: Sequence[tuple[tuple[int, ...], tuple[int, ...]]],
    *results: NDArray[Any],
) -> NDArray[Any]:
    """One chunk of the output, cells ``start..stop``, from the blocks that overlap it (their
    boxes and results)."""
    if len(boxes) == 1 and tuple(boxes[0][0]) == tuple(start) and tuple(boxes[0][1]) == tuple(stop):
        return results[0]  # the chunk is the block
    out = np.empty(tuple(b - a for a, b in zip(start, stop)) + trailing, dtype=dtype)
    for (lo, hi), result in zip(boxes, results):
        first = [max(a, b) for a, b in zip(start, lo)]
        last = [min(a, b) for a, b in zip(stop, hi)]
        into = tuple(slice(f - s, e - s) for f, e, s in zip(first, last, start))
        out[into] = result[tuple(slice(f - o, e - o) for f, e, o in zip(first, last, lo))]
    return out


def _assemble(
    leaves: Sequence[tuple[tuple[int, ...], tuple[int, ...]]],
    results: Sequence[Delayed],
    counts: Sequence[int],
    trailing: tuple[int, ...],
    dtype: Any,
) -> da.Array:
    """One dask array of shape ``counts + trailing`` from the blocks' results (each an array of
    its cells, ``stop - start`` per axis, and `trailing`), in regular chunks (`_output_cuts`),
    each pasted together from the blocks it overlaps."""
    dim = len(counts)
    cuts = _output_cuts(leaves, counts)

    def chunk(index: tuple[int, ...]) -> da.Array:
        lo = tuple(cuts[a][i] for a, i in enumerate(index))
        hi = tuple(cuts[a][i + 1] for a, i in enumerate(index))
        mine = [
            j
            for j, (start, stop) in enumerate(leaves)
            if all(s < b and t > a for s, t, a, b in zip(start, stop, lo, hi))
        ]
        task = _task(_paste, lo, hi, trailing, dtype, [leaves[j] for j in mine], *(results[j] for j in mine))
        piece: da.Array = _da.from_delayed(
            task, shape=tuple(b - a for a, b in zip(lo, hi)) + trailing, dtype=dtype
        )
        return piece

    def level(prefix: tuple[int, ...]) -> da.Array:
        if len(prefix) == dim:
            return chunk(prefix)
        row = [level((*prefix, i)) for i in range(len(cuts[len(prefix)]) - 1)]
        joined: da.Array = row[0] if len(row) == 1 else _da.concatenate(row, axis=len(prefix))
        return joined

    return level(())


# -- the blocks -----------------------------------------------------------------------------------


class _Block(NamedTuple):
    """One block's call of a single-machine function: the names of the halo's arrays after the
    positions, the per-particle arguments given as numbers, the call's other options (the kernel
    as (name, parameters)), and what the block covers: ``shape`` cells or pixels, with
    ``centres`` (a gathered grid: the whole grid's cell centres, one array per axis, cut to the
    block) or ``bounds`` (a scattered grid, an image)."""

    names: tuple[str, ...]
    scalars: dict[str, Any]
    options: dict[str, Any]
    shape: tuple[int, ...] = ()
    centres: tuple[FloatArray, ...] = ()
    bounds: Any = None


def _arguments(block: _Block, pieces: Sequence[tuple[FloatArray, ...]]) -> dict[str, Any]:
    name, params = block.options["kernel"]
    return {
        **block.scalars,
        **_halo(pieces, block.names),
        **block.options,
        "kernel": make_kernel(name, **params),
    }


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


def _image_block(block: _Block, pieces: Sequence[tuple[FloatArray, ...]]) -> FloatArray:
    """A block of a projected image from its halo: :func:`sphcore.project` on the sub-image."""
    arguments = _arguments(block, pieces)
    positions, values, h = arguments.pop("positions"), arguments.pop("values"), arguments.pop("h")
    if not positions.shape[0] and np.ndim(h):
        h = 1.0  # no particle: any h (project reduces over h, which an empty array cannot)
    image: FloatArray = _project(positions, values, h, block.bounds, block.shape, **arguments)
    return image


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
    points = _points("positions", positions, None)
    n, dim = int(points.shape[0]), int(points.shape[1])
    spec, counts = _grid_spec(bounds, shape, dim)
    kernel_spec, radius = _kernel_spec(kernel)
    lengths = require_box(box, dim)
    mode = require_h_mode(h_mode).name
    require_choice("method", method, ("auto", "scatter", "gather"))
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
    if normalize and correction is not None:
        raise ValueError(
            f"`normalize=True` cannot be combined with correction={correction!r} (the corrections already "
            "reproduce constants)"
        )
    scatter_ok = mode == "scatter" and correction is None and h_query is None
    if method == "scatter" and not scatter_ok:
        raise ValueError(
            "method='scatter' needs h_mode='scatter' and no `correction`, `h_query` or `diagnostics`"
        )
    if single and (method == "gather" or not scatter_ok):
        raise ValueError(
            "dtype=float32 is computed by scattering: it needs h_mode='scatter', method 'auto' or "
            f"'scatter' (got {method!r}) and no `correction`, `h_query` or `diagnostics`"
        )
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
    sample_x, sample_h = _sample(points, named["h"], n, count, "positions", lengths)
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
        else:
            query_h = hq if isinstance(hq, float) else h_one
            targets.append(_Target(lo_b, hi_b, 0.0 if query_h is None else radius * query_h))
    halos = _halo_tasks(particles, _plan(particles, lengths, radius, mode), targets)
    results = [_task(_grid_block, block, pieces, block_hq) for (block, block_hq), pieces in zip(calls, halos)]
    fields = particles.arrays["values"]
    trailing = () if fields.ndim == 1 else (int(fields.shape[1]),)
    return _assemble(leaves, results, counts, trailing, np.float32 if single else np.float64)


def _grid_target(lo: FloatArray, hi: FloatArray, radius: float, h_query: Any) -> _Target:
    """A gathered block's target, whose query lengths are known once computed."""
    hq = np.asarray(h_query, dtype=np.float64).reshape(-1)
    _check("h_query", hq, "h", 0, scalar=True)
    return _Target(lo, hi, radius * float(np.max(hq, initial=0.0)))


# -- projections ----------------------------------------------------------------------------------


def project(
    positions: Chunked,
    values: Chunked,
    h: Chunked,
    bounds: Sequence[Sequence[float]],
    shape: Sequence[int],
    *,
    volumes: Chunked | None = None,
    masses: Chunked | None = None,
    densities: Chunked | None = None,
    kernel: KernelLike = "m4",
    axis: int = 2,
    rotation: ArrayLike | None = None,
    method: str = "pixel",
    weights: Chunked | None = None,
    box: BoxLike = None,
    workers: int = 1,
    blocks: int | None = None,
) -> da.Array:
    """:func:`sphcore.project` on a Dask cluster: the projected image as a lazy ``dask.array``.

    Parameters
    ----------
    positions : array_like or dask.array.Array
        Particle positions, shape (N, 3); a dask array chunked along the particles only.
    values : array_like or dask.array.Array
        The field at the particles, shape (N,) or (N, F) (the F fields in one chunk).
    h : float or array_like or dask.array.Array
        Smoothing length, a scalar or shape (N,).
    bounds : sequence of (float, float)
        ``((x0, x1), (y0, y1))``, the image's range in its own coordinates.
    shape : sequence of int
        ``(nx, ny)``: pixels along the image's x and y.
    volumes, masses, densities, weights : float or array_like or dask.array.Array, optional
        As in :func:`sphcore.project`; arrays chunked like ``positions``.
    kernel, axis, rotation, method, box
        As in :func:`sphcore.project`.
    workers : int, optional
        Threads of each block's call (default 1); the blocks run on the scheduler's workers.
    blocks : int, optional
        How many blocks the image is cut into: default four per worker thread of the active
        scheduler; fewer when it has too few pixels.

    Returns
    -------
    dask.array.Array
        Shape (ny, nx), or (ny, nx, F) for ``values`` of shape (N, F), lazy: computed, it is the
        image of :func:`sphcore.project` to rounding, and bit for bit where the pixel edges are
        exact in doubles (see the module's notes on exactness).

    Raises
    ------
    ValueError
        For dask arrays chunked across their rows, per-particle arrays chunked unlike the others,
        and as :func:`sphcore.project`; the arrays' values are checked when the image is
        computed, the message naming the particle by its index in the whole array.
    TypeError
        For arguments of the wrong kind.

    See Also
    --------
    sphcore.project : the single-machine function.

    Examples
    --------
    >>> import dask.array as da
    >>> import sphcore.distributed
    >>> rng = np.random.default_rng(2)
    >>> x = da.from_array(rng.random((3000, 3)), chunks=(1000, 3))
    >>> rho = np.ones(3000)
    >>> image = sphcore.distributed.project(x, rho, 0.1, [(0, 1), (0, 1)], (16, 16),
    ...                                     volumes=1 / 3000, box=1.0, blocks=4)
    >>> one = sphcore.project(x.compute(), rho, 0.1, [(0, 1), (0, 1)], (16, 16), volumes=1 / 3000,
    ...                       box=1.0)
    >>> image.shape, bool(np.array_equal(image.compute(), one))   # dyadic pixel edges: the same bits
    ((16, 16), True)
    """
    points = _points("positions", positions, None)
    n, dim = int(points.shape[0]), int(points.shape[1])
    if dim != 3:
        raise ValueError(
            f"project() needs 3-D `positions` (an image along a line of sight), got shape {points.shape}; "
            "2-D data is already an image: to_grid()"
        )
    kernel_spec, radius = _kernel_spec(kernel)
    require_choice("method", method, PROJECTION_METHODS)
    matrix, axes = _frame(axis, rotation)
    lengths = require_box(box, 3)
    periods = np.zeros(2)
    if np.any(lengths > 0):
        if axes is None:
            raise ValueError(
                "a periodic `box` can only be projected along its axes (`axis`, or a permutation "
                f"`rotation`), got the rotation {matrix.tolist()!r}; pass box=None to project the particles "
                "as they are"
            )
        periods = lengths[list(axes[:2])]
    spec, counts = _grid_spec(bounds, shape, 2, like="(nx, ny), the pixels along the image's x and y")
    require_workers(workers, 1)
    count = _block_count(blocks)
    _volume_arguments(volumes, masses, densities)
    named: dict[str, Column | float | None] = {
        "values": _per_row("values", values, n, fields=True, optional=False),
        "h": _per_row("h", h, n, optional=False),
        "volumes": _per_row("volumes", volumes, n),
        "masses": _per_row("masses", masses, n),
        "densities": _per_row("densities", densities, n),
        "weights": _per_row("weights", weights, n),
    }
    particles = _row_set("particles", ("positions", points), named)

    # The blocks, in the image's array order (rows along y first): a kd split of the sample.
    sample_x, sample_h = _sample(points, named["h"], n, count, "positions", lengths)
    frame = matrix[:2]
    rows_first = spec[::-1], counts[::-1], periods[::-1]
    spacing = (spec[:, 1] - spec[:, 0]) / np.asarray(counts, dtype=np.float64)
    pixels = _in_cells((sample_x @ frame.T)[:, ::-1], radius * sample_h, *rows_first)
    leaves = _kd_cells(pixels, counts[::-1], spacing[::-1].tolist(), count)

    options: dict[str, Any] = dict(
        kernel=kernel_spec, method=method, box=_portable_box(lengths), workers=workers
    )
    if rotation is None:
        options["axis"] = axis
    else:
        options["rotation"] = matrix
    calls, targets = [], []
    for (j0, i0), (j1, i1) in leaves:
        x_range = _edges(spec[0, 0], spec[0, 1], counts[0], i0, i1)
        y_range = _edges(spec[1, 0], spec[1, 1], counts[1], j0, j1)
        calls.append(
            _Block(
                tuple(particles.arrays),
                particles.scalars,
                options,
                (i1 - i0, j1 - j0),
                (),
                [x_range, y_range],
            )
        )
        targets.append(_Target(np.array([x_range[0], y_range[0]]), np.array([x_range[1], y_range[1]]), 0.0))
    plan = _plan(particles, lengths, radius, "scatter", frame, periods)
    halos = _halo_tasks(particles, plan, targets)
    results = [_task(_image_block, block, pieces) for block, pieces in zip(calls, halos)]
    fields = particles.arrays["values"]
    trailing = () if fields.ndim == 1 else (int(fields.shape[1]),)
    return _assemble(leaves, results, counts[::-1], trailing, np.float64)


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
    sample, _ = _sample(queries.points, None, n_queries, count, query_name, box)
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
    halos = _halo_tasks(particles, _plan(particles, lengths, radius, mode), targets)
    block = _Block(tuple(particles.arrays), particles.scalars, options)
    outs = [
        _task(_points_block, function, block, [chunk[b] for chunk in split], pieces, nout=len(split))
        for b, pieces in enumerate(halos)
    ]
    parts = [
        _da.from_delayed(
            _task(_place, size, trailing, [out[c] for out in outs]), shape=(size, *trailing), dtype=np.float64
        )
        for c, size in enumerate(queries.rows.chunks)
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
    if normalize and correction is not None:
        raise ValueError(
            f"`normalize=True` cannot be combined with correction={correction!r} (the corrections already "
            "reproduce constants)"
        )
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


def _query_lengths(
    mode: str, h_query: Any, m: int, h: Column | float | None, lengths: FloatArray, radius: float
) -> Column | float | None:
    """`h_query` checked as the single-machine functions check it (its values: in the tasks)."""
    if h_query is not None:
        if mode == "scatter":
            raise ValueError(
                "`h_query` is only used with h_mode='gather' or 'symmetric', got h_mode='scatter'"
            )
        hq = _per_row("h_query", h_query, m, what="query point")
        _box_fits(lengths, radius, mode, h, hq)
        return hq
    if mode != "scatter" and not isinstance(h, float):
        raise ValueError(
            f"`h_query` is required for h_mode={mode!r} when `h` is per particle and `at` is given"
        )
    _box_fits(lengths, radius, mode, h, None)
    return None


def _box_fits(lengths: FloatArray, radius: float, mode: str, h: Any, h_query: Any) -> None:
    """The single-machine functions' checks that a periodic box holds twice the support, where
    numbers decide them (arrays of h are checked per chunk in the tasks, in the scatter mode)."""
    if isinstance(h, float):
        require_box_fits(lengths, radius * h, "radius * max(h)")
    if isinstance(h_query, float) and mode == "gather":
        require_box_fits(lengths, radius * h_query, "radius * max(h_query)")
    if isinstance(h_query, float) and mode == "symmetric" and isinstance(h, float):
        require_box_fits(lengths, radius * 0.5 * (h + h_query), "radius * (max(h_query) + max(h)) / 2")


def _query_h(
    mode: str, queries: _Set, h_query: Column | float | None, h: Column | float | None
) -> str | float:
    """The query points' smoothing length: 0 in the scatter mode (only the particles' count),
    the name of the queries' array of them, or the one number (h_query's, or h's)."""
    if mode == "scatter":
        return 0.0
    if queries.arrays:
        return next(iter(queries.arrays))
    value = h_query if isinstance(h_query, float) else h
    assert isinstance(value, float)  # h per particle without h_query is refused before
    return value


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
