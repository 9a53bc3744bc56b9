"""The distance from each particle to its k-th nearest other particle, in NumPy: the neighbour
search behind ``smoothing_lengths(..., n_neighbours=k)``.

The particles are binned on a family of cell grids ("levels"): the cells of level ``l`` are
``S / 2**l`` across for the largest extent ``S`` of the data (on a periodic axis ``L / n``, for
the largest whole number ``n`` of such cells that fit the period), and each level is one
``np.argsort`` of the cells' linear ids, a row of cells along the last axis one range of the
sorted ids (``np.searchsorted``).

Each particle then searches a ball about itself: every cell that meets the ball, on the level
whose cells are at least half the ball's radius across. Where the ball holds k + 1 particles
(the particle and k others), the k-th smallest distance among them is the exact k-th neighbour
distance, since every particle within the radius was a candidate; where it holds fewer, the
radius grows and the particle searches again. The first radius comes from the number of
particles in the block of 3**D cells around the particle on the finest level where that block
still holds k + 1 of them, so clustered data, whose density varies by decades, costs about what
uniform data does, and few particles search twice.

Distances are ``sqrt(sum_a dx_a**2)``, with ``dx_a`` the minimum image ``dx - L round(dx / L)``
on a periodic axis, summed over the axes in order: the bits of a brute-force NumPy sum of the
same terms. Particles are processed in chunks, so that at most ``PAIR_BUDGET`` candidate
distances are held at once, whatever the number of particles.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ._validation import FloatArray

__all__ = ["kth_neighbour_distances"]

IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Candidate distances held at once (and the rows of the table they are ranked in): 2**22
#: doubles, 32 MiB per array.
PAIR_BUDGET = 1 << 22
#: Particles whose cells are enumerated together before their candidates are gathered.
QUERY_CHUNK = 4096
#: The cells searched reach this far beyond the ball (in cell widths, and relative to the radius),
#: so that the rounding of a coordinate's cell index never leaves a particle of the ball out.
MARGIN = 1e-6
#: A ball of radius r searches the cells of the finest level whose cells are r / RADIUS_CELLS
#: across or more.
RADIUS_CELLS = 2.0
#: The first radius is this much larger than the estimate of the k-th neighbour's distance.
SAFETY = 1.15
#: A level holds a table of its cells' first positions when it has at most this many cells per
#: particle (plus 65536).
DENSE_CELLS_PER_PARTICLE = 8
#: Cell grids are kept below 2**60 cells (their linear ids are int64).
MAX_CELLS = 2.0**60
#: The volume of the unit ball in 1, 2 and 3 dimensions.
UNIT_BALL = {1: 2.0, 2: math.pi, 3: 4.0 * math.pi / 3.0}


class _Level:
    """One cell grid: its cell counts and widths per axis, and the particles in cell order."""

    def __init__(self, points: FloatArray, lo: FloatArray, span: FloatArray, box: FloatArray, side: float):
        periodic = box > 0
        with np.errstate(over="ignore"):
            counts = np.where(periodic, np.floor(box / side), np.floor(span / side) + 1.0)
        self.counts: IntArray = np.maximum(counts, 1.0).astype(np.int64)
        self.widths: FloatArray = np.where(periodic, box / self.counts, side)
        self.periodic: BoolArray = periodic
        self.lo = lo
        # C order: the last axis is the fastest, so that a row of cells along it is one id range.
        strides = np.ones(len(self.counts), dtype=np.int64)
        for axis in range(len(self.counts) - 2, -1, -1):
            strides[axis] = strides[axis + 1] * self.counts[axis + 1]
        self.strides: IntArray = strides
        ids = self.cells(points) @ strides
        self.order: IntArray = np.argsort(ids, kind="stable").astype(np.int64)
        self.sorted_ids: IntArray = ids[self.order]
        self.sorted_points: FloatArray = np.ascontiguousarray(points[self.order].T)  # (D, N)
        # Where there are not many more cells than particles, a table of each cell's first
        # position finds a cell's particles by indexing instead of a binary search.
        cells = int(np.prod(self.counts.astype(np.float64)))
        self.table: IntArray | None = None
        if cells <= DENSE_CELLS_PER_PARTICLE * len(points) + 65536:
            table = np.zeros(cells + 1, dtype=np.int64)
            np.cumsum(np.bincount(ids, minlength=cells), out=table[1:])
            self.table = table

    def cells(self, points: FloatArray) -> IntArray:
        """The cell index of each point on each axis, shape (M, D)."""
        index = np.floor((points - self.lo) / self.widths)
        cells: IntArray = np.clip(index, 0, self.counts - 1).astype(np.int64)
        return cells

    def found(self, lo_ids: IntArray, hi_ids: IntArray) -> tuple[IntArray, IntArray]:
        """The particles in the cells with ids lo_ids..hi_ids: start positions in cell order and
        counts."""
        if self.table is not None:
            last = len(self.table) - 2
            start: IntArray = self.table[np.clip(lo_ids, 0, last)]
            stop: IntArray = self.table[np.clip(hi_ids, -1, last) + 1]
        else:
            start = np.searchsorted(self.sorted_ids, lo_ids, side="left")
            stop = np.searchsorted(self.sorted_ids, hi_ids, side="right")
        return start, np.maximum(stop - start, 0)


class _Levels:
    """The cell grids of a particle set, each built when first needed."""

    def __init__(self, points: FloatArray, box: FloatArray):
        periodic = box > 0
        self.points = points
        self.box = box
        self.lo: FloatArray = np.where(periodic, 0.0, np.min(points, axis=0))
        self.span: FloatArray = np.where(periodic, box, np.max(points, axis=0) - self.lo)
        largest = float(np.max(self.span))
        self.side = largest if largest > 0 else 1.0  # every point on one spot: one cell
        # The finest level: fewer than MAX_CELLS cells, each wider than 1e-12 of the extent.
        self.finest = 0
        while self.finest < 60:
            side = self.side * 2.0 ** -(self.finest + 1)
            cells = float(np.prod(np.where(periodic, box / side, self.span / side + 1.0)))
            if cells >= MAX_CELLS or side <= 1e-12 * self.side:
                break
            self.finest += 1
        self._built: dict[int, _Level] = {}

    def side_of(self, level: int) -> float:
        return self.side * 2.0**-level

    def __getitem__(self, level: int) -> _Level:
        if level not in self._built:
            self._built[level] = _Level(self.points, self.lo, self.span, self.box, self.side_of(level))
        return self._built[level]

    def for_radius(self, radius: FloatArray) -> IntArray:
        """For each radius, the finest level whose cells are at least RADIUS_CELLS-th of it across."""
        with np.errstate(divide="ignore", over="ignore"):
            level = np.floor(np.log2(RADIUS_CELLS * self.side / radius))
        finest = float(self.finest)
        clipped = np.clip(np.nan_to_num(level, nan=0.0, posinf=finest, neginf=0.0), 0.0, finest)
        levels: IntArray = clipped.astype(np.int64)
        return levels


def _axis_ranges(
    level: _Level, axis: int, begin: FloatArray, end: FloatArray
) -> tuple[tuple[IntArray, IntArray], tuple[IntArray, IntArray]]:
    """The cells of one axis that meet the intervals [begin, end] (one per row of `begin`), as up
    to two ranges of cell indices (inclusive; empty where the end is below the start), the second
    one where the interval wraps round a periodic axis."""
    count = int(level.counts[axis])
    width = level.widths[axis]
    lo = np.floor((begin - level.lo[axis]) / width - MARGIN).astype(np.int64)
    hi = np.floor((end - level.lo[axis]) / width + MARGIN).astype(np.int64)
    none = np.full(lo.shape, -1, dtype=np.int64)
    zero = np.zeros(lo.shape, dtype=np.int64)
    if not level.periodic[axis]:
        return (np.maximum(lo, 0), np.minimum(hi, count - 1)), (zero, none)
    full = hi - lo + 1 >= count
    first = lo % count
    last = first + (hi - lo)
    wraps = ~full & (last >= count)
    one = (np.where(full, 0, first), np.where(full, count - 1, np.minimum(last, count - 1)))
    two = (zero, np.where(wraps, last - count, -1))
    return one, two


def _ball_ranges(level: _Level, points: FloatArray, radius: FloatArray, w: int) -> tuple[IntArray, IntArray]:
    """The particles in the cells that meet the balls about `points` (M, D) of `radius` (M,),
    within w cells of each point's own on every axis but the last, as ranges of positions in the
    level's cell order: starts and lengths, shape (M, P)."""
    m, dim = points.shape
    cells = level.cells(points)
    reach = radius * (1.0 + MARGIN)
    # The rows: every combination of cells on the axes but the last, and their squared gap to
    # the point (0 on an axis searched whole).
    base = np.zeros((m, 1), dtype=np.int64)
    gap2 = np.zeros((m, 1))
    valid = np.ones((m, 1), dtype=bool)
    for axis in range(dim - 1):
        count = int(level.counts[axis])
        width = level.widths[axis]
        if level.periodic[axis] and 2 * w + 1 >= count:
            index = np.broadcast_to(np.arange(count, dtype=np.int64), (m, count))
            gap = np.zeros((m, count))
            inside = np.ones((m, count), dtype=bool)
        else:
            if level.periodic[axis] or 2 * w + 1 < count:
                unwrapped = cells[:, axis, None] + np.arange(-w, w + 1, dtype=np.int64)
            else:  # an open axis of fewer cells than the block is wide: each of its cells
                unwrapped = np.broadcast_to(np.arange(count, dtype=np.int64), (m, count))
            offset = points[:, axis, None] - level.lo[axis]
            gap = np.maximum(
                np.maximum(unwrapped * width - offset, offset - (unwrapped + 1) * width) - MARGIN * width, 0.0
            )
            if level.periodic[axis]:
                index = np.mod(unwrapped, count)
                inside = np.ones(index.shape, dtype=bool)
            else:
                index = unwrapped
                inside = (index >= 0) & (index < count)
        base = (base[:, :, None] + index[:, None, :] * level.strides[axis]).reshape(m, -1)
        gap2 = (gap2[:, :, None] + (gap * gap)[:, None, :]).reshape(m, -1)
        valid = (valid[:, :, None] & inside[:, None, :]).reshape(m, -1)
    valid &= gap2 <= (reach * reach)[:, None]
    # Along the last axis, the cells within the ball's chord of each row.
    last = dim - 1
    chord = np.sqrt(np.maximum((reach * reach)[:, None] - gap2, 0.0))
    centre = points[:, last, None]
    ranges = _axis_ranges(level, last, centre - chord, centre + chord)
    starts, lengths = [], []
    for begin, end in ranges:
        start, held = level.found(base + begin, base + end)
        starts.append(start)
        lengths.append(np.where(valid & (end >= begin), held, 0))
    return np.concatenate(starts, axis=1), np.concatenate(lengths, axis=1)


def _kth_within(
    levels: _Levels,
    level: _Level,
    queries: IntArray,
    radius: FloatArray,
    starts: IntArray,
    lengths: IntArray,
    k: int,
) -> tuple[FloatArray, IntArray]:
    """The k-th smallest squared distance (0-based: the query itself is one of the zeros) from
    each query to the particles of its ranges within its radius (inf where there are k or
    fewer), and the number within the radius."""
    points, box = levels.points, levels.box
    counts = lengths.sum(axis=1)
    total = int(counts.sum())
    flat = lengths.ravel()
    segment = np.cumsum(flat) - flat
    positions = np.arange(total, dtype=np.int64) - np.repeat(segment - starts.ravel(), flat)
    owner = np.repeat(np.arange(len(queries), dtype=np.int64), counts)
    centres = points[queries].T
    squared = np.zeros(total)
    for axis in range(points.shape[1]):
        dx = level.sorted_points[axis][positions] - centres[axis][owner]
        if box[axis] > 0:
            dx -= box[axis] * np.round(dx / box[axis])
        squared += dx * dx
    inside = squared <= (radius * radius)[owner]
    owner, squared = owner[inside], squared[inside]
    within = np.bincount(owner, minlength=len(queries)).astype(np.int64)
    first = np.cumsum(within) - within
    width = max(int(within.max(initial=0)), k + 1)
    if len(queries) * width <= 2 * PAIR_BUDGET:
        # Ranked in a table padded with inf, one row per query.
        table = np.full((len(queries), width), np.inf)
        table[owner, np.arange(owner.size, dtype=np.int64) - np.repeat(first, within)] = squared
        kth: FloatArray = np.partition(table, k, axis=1)[:, k]
    else:  # counts too uneven for a table: sorted within each query
        ranked = squared[np.lexsort((squared, owner))]
        kth = np.full(len(queries), np.inf)
        enough = within >= k + 1
        kth[enough] = ranked[first[enough] + k]
    return kth, within


def _search(
    levels: _Levels, queries: IntArray, radius: FloatArray, level_index: int, w: int, k: int
) -> tuple[FloatArray, IntArray]:
    """_kth_within for queries searching one level, chunked so that no more than about
    PAIR_BUDGET candidates are held at once."""
    level = levels[level_index]
    kth = np.empty(len(queries))
    within = np.empty(len(queries), dtype=np.int64)
    for begin in range(0, len(queries), QUERY_CHUNK):
        chunk = queries[begin : begin + QUERY_CHUNK]
        reach = radius[begin : begin + QUERY_CHUNK]
        starts, lengths = _ball_ranges(level, levels.points[chunk], reach, w)
        cumulative = np.cumsum(lengths.sum(axis=1))
        first = 0
        while first < len(chunk):
            held = cumulative[first - 1] if first else 0
            stop = max(first + 1, int(np.searchsorted(cumulative, held + PAIR_BUDGET, side="right")))
            piece = slice(first, stop)
            kth[begin + first : begin + stop], within[begin + first : begin + stop] = _kth_within(
                levels, level, chunk[piece], reach[piece], starts[piece], lengths[piece], k
            )
            first = stop
    return kth, within


def _block_counts(level: _Level, cells: IntArray) -> IntArray:
    """The number of particles in the block of 3**D cells around each of `cells` (M, D) (on a
    periodic axis of fewer than three cells, each cell once)."""
    m, dim = cells.shape
    base = np.zeros((m, 1), dtype=np.int64)
    valid = np.ones((m, 1), dtype=bool)
    for axis in range(dim - 1):
        count = int(level.counts[axis])
        index = cells[:, axis, None] + np.arange(-1, 2, dtype=np.int64)
        if level.periodic[axis]:
            inside = np.ones(index.shape, dtype=bool) if count >= 3 else index == np.clip(index, 0, count - 1)
            index = index % count
        else:
            inside = (index >= 0) & (index < count)
        base = (base[:, :, None] + index[:, None, :] * level.strides[axis]).reshape(m, -1)
        valid = (valid[:, :, None] & inside[:, None, :]).reshape(m, -1)
    last = dim - 1
    width = level.widths[last]
    centre = level.lo[last] + (cells[:, last, None] + 0.5) * width
    total = np.zeros(m, dtype=np.int64)
    for begin, end in _axis_ranges(level, last, centre - 1.25 * width, centre + 1.25 * width):
        _, held = level.found(base + begin, base + end)
        total += np.where(valid & (end >= begin), held, 0).sum(axis=1)
    return total


def _first_radius(levels: _Levels, k: int) -> FloatArray:
    """An estimate of each point's k-th neighbour distance, a little over: from the number of
    particles in the block of 3**D cells around its cell, on the finest level where that block
    holds k + 1 of them."""
    points = levels.points
    n, dim = points.shape
    # A start: the finest level whose cell holds a 3**D-th of k + 1 (two look-ups a particle per
    # level); from there coarser until the block holds k + 1, then finer while it still does.
    level_of = np.zeros(n, dtype=np.int64)
    for level_index in range(1, levels.finest + 1):
        level = levels[level_index]
        _, count = level.found(*(2 * [level.cells(points) @ level.strides]))
        full = count * 3**dim >= k + 1
        if not full.any():
            levels._built.pop(level_index)
            break
        level_of[full] = level_index
    held = np.full(n, n, dtype=np.int64)  # level 0's block is every particle
    moving = np.flatnonzero(level_of > 0)
    while moving.size:
        counts = np.zeros(moving.size, dtype=np.int64)
        for level_index in np.unique(level_of[moving]):
            group = level_of[moving] == level_index
            level = levels[int(level_index)]
            counts[group] = _block_counts(level, level.cells(points[moving[group]]))
        enough = counts >= k + 1
        held[moving[enough]] = counts[enough]
        moving = moving[~enough]
        level_of[moving] -= 1
        moving = moving[level_of[moving] > 0]
    moving = np.arange(n, dtype=np.int64)
    while moving.size:
        moving = moving[level_of[moving] < levels.finest]
        finer = level_of[moving] + 1
        counts = np.zeros(moving.size, dtype=np.int64)
        for level_index in np.unique(finer):
            group = finer == level_index
            level = levels[int(level_index)]
            counts[group] = _block_counts(level, level.cells(points[moving[group]]))
        ahead = counts >= k + 1
        moving, counts = moving[ahead], counts[ahead]
        level_of[moving] += 1
        held[moving] = counts
    sides = levels.side * np.exp2(-level_of.astype(np.float64))
    density = held / (3.0 * sides) ** dim
    estimate: FloatArray = SAFETY * ((k + 1) / (UNIT_BALL[dim] * density)) ** (1.0 / dim)
    return estimate


def kth_neighbour_distances(
    points: FloatArray, k: int, box: FloatArray, targets: IntArray | None = None
) -> FloatArray:
    """The distance from each point to its k-th nearest other point (minimum image on the axes
    where ``box > 0``), exactly; ``points`` (N, D) with N > k >= 1. With `targets` (indices),
    exactly for those, and for the others an estimate from cell counts (a little over)."""
    n, dim = points.shape
    if not 1 <= k < n:
        raise ValueError(f"the k-th nearest other point needs 1 <= k < N = {n}, got k = {k}")
    levels = _Levels(points, box)
    radius = _first_radius(levels, k)
    result = np.full(n, np.nan) if targets is None else radius.copy()
    pending = np.arange(n, dtype=np.int64) if targets is None else np.asarray(targets, dtype=np.int64)
    while pending.size:
        level_of = levels.for_radius(radius[pending])
        sides = levels.side * np.exp2(-level_of.astype(np.float64))
        half_width = np.minimum(np.ceil(radius[pending] / sides * (1.0 + MARGIN) + MARGIN), 2**20)
        keys = level_of * 2**21 + half_width.astype(np.int64)
        short: list[IntArray] = []
        for key in np.unique(keys):
            group = pending[keys == key]
            level_index, w = divmod(int(key), 2**21)
            kth, within = _search(levels, group, radius[group], level_index, w, k)
            done = within >= k + 1
            result[group[done]] = np.sqrt(kth[done])
            # Too few within the radius: a larger one, from how many were found, and again.
            missing = group[~done]
            grow = ((k + 1) / np.maximum(within[~done], 1)) ** (1.0 / dim) * SAFETY
            radius[missing] *= np.clip(grow, 1.25, 4.0)
            short.append(missing)
        pending = np.concatenate(short)
    return result
