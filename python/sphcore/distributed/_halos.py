"""The halo of each block: which particles of each chunk a block needs, tested in one task per
particle chunk."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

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
