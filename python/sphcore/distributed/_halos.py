"""The halo of each block: which particles of each chunk a block needs, tested in one task per
particle chunk."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from dask.delayed import Delayed
from numpy.typing import NDArray

from .._validation import (
    FloatArray,
    require_box_fits,
)
from ._common import (
    CHECKS,
    HALO_MARGIN,
    _check,
    _chunk_tasks,
    _Graph,
    _Ref,
    _task,
)
from ._inputs import (
    _Set,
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
    every: Sequence[_Target | None],
    blocks: Sequence[int],
    positions: FloatArray,
    *arrays: FloatArray,
) -> tuple[tuple[FloatArray, ...], ...]:
    """One chunk's particles (positions, then `arrays` in ``plan.names`` order) that each target
    of `blocks` (indices into `every`) needs: the chunk's share of their halos. Checks the chunk
    first."""
    targets = [every[b] for b in blocks]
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


class _Extent(NamedTuple):
    """A particle chunk as the pruning sees it: the box [lo, hi] of its test coordinates (inf and
    -inf for no particle) and the largest reach of its own particles, ``R max(h)``."""

    lo: FloatArray
    hi: FloatArray
    reach: float


class _Bound(NamedTuple):
    """What is known of a block's target when the graph is built: a box holding it (infinite
    sides allowed) and the reach of its queries (None: not known until computed)."""

    lo: FloatArray
    hi: FloatArray
    query_reach: float | None


def _chunk_extent(plan: _ParticlePlan, positions: Any, h: Any = None) -> _Extent:
    """One chunk's extent (NaN and inf values make a chunk meet nothing: its task checks it)."""
    x = np.asarray(positions, dtype=np.float64)
    x = x if plan.frame is None else x @ plan.frame.T
    with np.errstate(invalid="ignore"):
        lo, hi = x.min(axis=0, initial=np.inf), x.max(axis=0, initial=-np.inf)
        reach = plan.radius * (
            float(np.max(np.asarray(h), initial=0.0)) if h is not None else (plan.h or 0.0)
        )
    return _Extent(lo, hi, reach)


def _extent_tasks(particles: _Set, plan: _ParticlePlan) -> list[Delayed]:
    """Each particle chunk's extent, lazily, computed with the sample in the same pass over the
    chunks: in a graph of its own, as the graph being built is computed only once complete."""
    graph = _Graph("extents")
    arrays: list[Any] = [particles.points] + ([particles.arrays["h"]] if "h" in particles.arrays else [])
    refs = [graph.task(_chunk_extent, plan, *chunk) for chunk in zip(*(graph.chunks(a) for a in arrays))]
    return [graph.delayed(ref) for ref in refs]


def _meets(extent: _Extent, bound: _Bound, plan: _ParticlePlan) -> bool:
    """Whether a chunk may hold particles of a block's halo: its box within the reach of the
    block's (per axis, or by distance), images along periodic axes included; generously."""
    if bound.query_reach is None and plan.h_mode != "scatter":
        return True
    query = bound.query_reach or 0.0
    reach = (
        extent.reach
        if plan.h_mode == "scatter"
        else query
        if plan.h_mode == "gather"
        else max(extent.reach, query)
    )
    reach = reach * (1.0 + 1e-3) + 1e-9 * float(np.max(np.abs(np.concatenate([plan.periods, [1.0]]))))
    distances = []
    with np.errstate(invalid="ignore"):
        for axis in range(len(extent.lo)):
            c0, c1, b0, b1 = extent.lo[axis], extent.hi[axis], bound.lo[axis], bound.hi[axis]
            period = float(plan.periods[axis])
            if period > 0 and (c1 - c0 >= period or b1 - b0 >= period):
                distances.append(0.0)
                continue
            shifts = (-2, -1, 0, 1, 2) if period > 0 else (0,)
            gaps = [max(b0 - (c1 + k * period), (c0 + k * period) - b1, 0.0) for k in shifts]
            distances.append(min(gaps))
    d = np.asarray(distances)
    if not np.all(np.isfinite(d)):
        return False
    return bool(np.max(d) <= reach if plan.square else np.sqrt(np.sum(d * d)) <= reach)


def _pack(*targets: _Target | None) -> tuple[_Target | None, ...]:
    return targets


def _halo_tasks(
    particles: _Set,
    plan: _ParticlePlan,
    targets: Sequence[_Target | None | _Ref],
    extents: Sequence[_Extent] | None = None,
    bounds: Sequence[_Bound] | None = None,
) -> list[list[_Ref]]:
    """The halo tasks, one per particle chunk; for each block, its piece of every chunk in order.
    With the chunks' `extents` and the blocks' `bounds`, a chunk gives pieces only to the blocks
    it may reach (and always one, so that its task, which checks it, runs), and a block takes
    pieces only from those chunks (at least one)."""
    columns = [_chunk_tasks(particles.points)] + [_chunk_tasks(particles.arrays[n]) for n in plan.names]
    count = len(targets)
    if extents is None or bounds is None:
        given = [list(range(count)) for _ in columns[0]]
    else:
        given = [[b for b in range(count) if _meets(e, bounds[b], plan)] for e in extents]
        for c, blocks in enumerate(given):
            if not blocks:
                blocks.append(0)
        taken = {b for blocks in given for b in blocks}
        for b in range(count):
            if b not in taken:
                given[0].append(b)
        given = [sorted(blocks) for blocks in given]
    # Targets known only once computed travel as one task, which every chunk's task takes: a
    # task given each of them would merge all their graphs.
    every: Any = _task(_pack, *targets) if any(isinstance(t, _Ref) for t in targets) else list(targets)
    halos: list[list[_Ref]] = [[] for _ in range(count)]
    for start, chunk, blocks in zip(particles.rows.starts, zip(*columns), given):
        split = _task(_split_particles, start, plan, every, blocks, *chunk, nout=len(blocks))
        for i, b in enumerate(blocks):
            halos[b].append(split[i])
    return halos


def _plan(
    particles: _Set,
    box: FloatArray,
    radius: float,
    h_mode: str,
    frame: FloatArray | None = None,
    periods: FloatArray | None = None,
) -> _ParticlePlan:
    """A grid's, or the points', halo test (by distance); with `frame`, an image's (by axis).
    Particles without ``h`` (whose lengths are being solved for) take the gather mode only: the
    reach is then the block's, their own is never read (and counts as 0)."""
    h = particles.scalars.get("h")
    if h is None and "h" not in particles.arrays:
        if h_mode != "gather":  # pragma: no cover
            raise RuntimeError(f"particles without h have no reach of their own: h_mode={h_mode!r}")
        h = 0.0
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
