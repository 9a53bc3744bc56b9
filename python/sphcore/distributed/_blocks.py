"""The decomposition into blocks (kd splits of a sample), the blocks' calls, and the output
assembled from them."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import dask.array as da
import numpy as np
from numpy.typing import NDArray

from .._validation import (
    FloatArray,
)
from ..kernels import kernel as make_kernel
from ._common import (
    SAMPLE_MAX,
    SAMPLE_PER_BLOCK,
    SAMPLE_SEED,
    _check,
    _da,
    _dask,
    _delayed,
    _Ref,
    _task,
)
from ._halos import (
    _halo,
)
from ._inputs import (
    Column,
)

# -- the decomposition ----------------------------------------------------------------------------


def _sample(
    points: Column, h: Any, n: int, blocks: int, name: str, box: FloatArray, also: Sequence[Any] = ()
) -> tuple[FloatArray, Any, list[Any]]:
    """A seeded random sample of the points (and the same rows of `h`, or `h` itself when it is
    a number), computed together with `also` (the chunks' extents: one pass over the chunks)
    and checked: what the blocks are cut from."""
    size = min(n, SAMPLE_MAX, SAMPLE_PER_BLOCK * blocks)
    rng = np.random.default_rng(SAMPLE_SEED)
    index = np.sort(rng.choice(n, size=size, replace=False)) if size < n else np.arange(n)
    lazy = [a[index] if isinstance(a, (da.Array, np.ndarray)) else a for a in (points, h)]
    x, hs, *computed = _dask.compute(*lazy, *also)
    x = np.asarray(x, dtype=np.float64)
    _check(name, x, "finite", index, box)
    if isinstance(hs, np.ndarray):
        _check("h", hs, "h", index)
    return x, hs, computed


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
    results: Sequence[_Ref],
    counts: Sequence[int],
    trailing: tuple[int, ...],
    dtype: Any,
) -> da.Array:
    """One dask array of shape ``counts + trailing`` from the blocks' results (each an array of
    its cells, ``stop - start`` per axis, and `trailing`), in regular chunks (`_output_cuts`),
    each pasted together from the blocks it overlaps."""
    dim = len(counts)
    cuts = _output_cuts(leaves, counts)
    pastes: dict[tuple[int, ...], tuple[_Ref, tuple[int, ...]]] = {}
    for index in itertools.product(*(range(len(c) - 1) for c in cuts)):
        lo = tuple(cuts[a][i] for a, i in enumerate(index))
        hi = tuple(cuts[a][i + 1] for a, i in enumerate(index))
        mine = [
            j
            for j, (start, stop) in enumerate(leaves)
            if all(s < b and t > a for s, t, a, b in zip(start, stop, lo, hi))
        ]
        task = _task(_paste, lo, hi, trailing, dtype, [leaves[j] for j in mine], *(results[j] for j in mine))
        pastes[index] = task, tuple(b - a for a, b in zip(lo, hi)) + trailing

    def chunk(index: tuple[int, ...]) -> da.Array:
        task, shape = pastes[index]
        piece: da.Array = _da.from_delayed(_delayed(task), shape=shape, dtype=dtype)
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
