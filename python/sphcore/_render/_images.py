"""The particles as dask arrays, the image's frame (its axes, bounds and pixels), the slab of a
thin slice, and the lazy image: a projection, or a slice at the pixel centres of its plane."""

from __future__ import annotations

import argparse
import importlib
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .._grids import grid_points
from .._validation import require_grid_size
from ._settings import AXIS_NAMES, BYTES_PER_PIXEL, DEFAULT_PIXELS, IMAGE_AXES, POINTS_PER_CHUNK, InputError

if TYPE_CHECKING:
    from ..io import Snapshot
    from ._options import _Field
    from ._schedulers import _Scheduler


def _particles(
    snapshot: Snapshot, field: _Field, lengths: NDArray[np.float64], scale: float
) -> dict[str, Any]:
    """The arrays of the image as float64 dask arrays in the snapshot's blocks: positions
    (wrapped into a periodic box), h (sphcore's), masses, densities and the field's values."""
    da: Any = importlib.import_module("dask.array")
    source: Any = snapshot  # dask's arrays are not annotated
    positions = source.positions.astype(np.float64)
    if np.any(lengths > 0):
        # Codes wrap their particles, but a single-precision coordinate can round to L itself.
        period = np.where(lengths > 0, lengths, 1.0)
        wrapped = positions % period
        wrapped = da.where(wrapped >= period, wrapped - period, wrapped)
        positions = da.where(lengths > 0, wrapped, positions)
    arrays = {
        "positions": positions,
        "h": source.h.astype(np.float64) * scale,
        "masses": source.masses.astype(np.float64),
    }
    if field.densities:
        arrays["densities"] = source.densities.astype(np.float64)
    if field.values is not None:
        arrays["values"] = field.values.astype(np.float64)
    return arrays


@dataclass(frozen=True)
class _Frame:
    """The image: its line of sight, bounds ((x0, x1), (y0, y1)) in its own axes, pixels
    (nx, ny), and the plane's coordinate along the line of sight (a slice's, or the centre of a
    projection's slab; None for a whole projection)."""

    axis: int
    bounds: tuple[tuple[float, float], tuple[float, float]]
    shape: tuple[int, int]
    at: float | None


def _frame(
    args: argparse.Namespace, lengths: NDArray[np.float64], positions: Any, scheduler: _Scheduler
) -> _Frame:
    axis = AXIS_NAMES.index(args.axis)
    i, j = IMAGE_AXES[axis]
    wants_at = args.kind == "slice" or args.depth is not None
    needed: set[int] = set()
    if args.bounds is None and (args.center is None or args.width is None):
        needed |= {i, j}
    if wants_at and args.at is None and args.center is None:
        needed.add(axis)
    # The default range of each axis: the periodic box, else the particles' extent.
    ranges = {a: (0.0, float(lengths[a])) for a in needed if lengths[a] > 0}
    extent = sorted(a for a in needed if lengths[a] <= 0)
    if extent:
        low, high = scheduler.compute([positions.min(axis=0), positions.max(axis=0)], "the particles' extent")
        ranges.update({a: (float(low[a]), float(high[a])) for a in extent})

    def middle(a: int) -> float:
        return 0.5 * (ranges[a][0] + ranges[a][1])

    if args.bounds is not None:
        x0, x1, y0, y1 = args.bounds
        bounds = ((x0, x1), (y0, y1))
    elif args.center is None and args.width is None:
        bounds = (ranges[i], ranges[j])
    else:
        centre = (args.center[i], args.center[j]) if args.center is not None else (middle(i), middle(j))
        if args.width is not None:
            widths = (args.width[0], args.width[-1])
        else:
            widths = (ranges[i][1] - ranges[i][0], ranges[j][1] - ranges[j][0])
        (cx, cy), (wx, wy) = centre, widths
        bounds = ((cx - wx / 2, cx + wx / 2), (cy - wy / 2, cy + wy / 2))
    for a, (lo, hi) in zip((i, j), bounds):
        if not (math.isfinite(lo) and math.isfinite(hi)):  # only from the particles' extent
            raise InputError(
                f"the particles' {AXIS_NAMES[a]} coordinates are not all finite (from {lo} to {hi})"
            )
        if not lo < hi:  # only the particles' extent can be empty: the options are checked
            raise InputError(
                f"the particles all lie at {AXIS_NAMES[a]} = {lo:g}, so their extent is no image: give "
                "--bounds or --width"
            )
    at = None
    if wants_at:
        if args.at is not None:
            at = args.at
        elif args.center is not None:
            at = args.center[axis]
        else:
            at = middle(axis)
    return _Frame(axis, bounds, _pixels(args, bounds), at)


def _pixels(
    args: argparse.Namespace, bounds: tuple[tuple[float, float], tuple[float, float]]
) -> tuple[int, int]:
    if args.shape is not None:
        counts, option, given = args.shape, "--shape", ",".join(map(str, args.shape))
    else:
        n = args.pixels if args.pixels is not None else DEFAULT_PIXELS
        (x0, x1), (y0, y1) = bounds
        ratio = (y1 - y0) / (x1 - x0)
        counts = (n, max(1, round(n * ratio))) if ratio <= 1 else (max(1, round(n / ratio)), n)
        option, given = "--pixels", str(n)
    try:
        require_grid_size(counts, BYTES_PER_PIXEL, name=option, given=given)
    except ValueError as error:
        raise InputError(str(error).replace(f"`{option}`", option)) from None
    return counts[0], counts[1]


def _take(rows: NDArray[Any], keep: NDArray[np.bool_]) -> NDArray[Any]:
    return rows[keep]


def _slab(
    arrays: dict[str, Any], lengths: NDArray[np.float64], frame: _Frame, depth: float, scheduler: _Scheduler
) -> dict[str, Any]:
    """The particles within depth / 2 of the frame's plane, ``-depth/2 <= d < depth/2`` (the
    minimum image's d in a periodic box), as arrays of known blocks (the distributed functions
    need their sizes): each block counted first, then selected where it is read."""
    dask: Any = importlib.import_module("dask")
    da: Any = importlib.import_module("dask.array")
    assert frame.at is not None
    period = float(lengths[frame.axis])
    if period > 0 and depth >= period:
        return arrays
    along = arrays["positions"][:, frame.axis]
    offset = (along - frame.at + period / 2) % period - period / 2 if period > 0 else along - frame.at
    keep = (offset >= -depth / 2) & (offset < depth / 2)
    blocks = len(keep.chunks[0])
    counted = keep.map_blocks(
        lambda block: np.array([np.count_nonzero(block)]), chunks=((1,) * blocks,), dtype=np.int64
    )
    (counts,) = scheduler.compute([counted], "the slab's particles")
    if int(np.sum(counts)) == 0:
        raise InputError(
            f"--depth {depth:g}: no particle lies within {depth / 2:g} of "
            f"{AXIS_NAMES[frame.axis]} = {frame.at:g}"
        )
    masks = keep.to_delayed().reshape(-1)
    selected = {}
    for name, array in arrays.items():
        pieces = [
            da.from_delayed(
                dask.delayed(_take)(block, mask), shape=(int(count), *array.shape[1:]), dtype=array.dtype
            )
            for block, mask, count in zip(array.to_delayed().reshape(-1), masks, counts)
        ]
        selected[name] = da.concatenate(pieces, axis=0)
    return selected


def _plane_points(frame: _Frame) -> Any:
    """The slice's pixel centres, (ny * nx, 3), a dask array made row by row: the doubles of
    sphcore.slice_points for the plane at ``frame.at`` along the line of sight, e1 and e2 the
    image's axes (so the plane's u and v are the image's coordinates themselves)."""
    da: Any = importlib.import_module("dask.array")
    assert frame.at is not None
    i, j = IMAGE_AXES[frame.axis]
    origin, e1, e2 = np.zeros(3), np.zeros(3), np.zeros(3)
    origin[frame.axis], e1[i], e2[j] = frame.at, 1.0, 1.0
    (u0, u1), (v0, v1) = frame.bounds
    nx, ny = frame.shape
    u = grid_points([(u0, u1)], (nx,))[:, 0]
    v = grid_points([(v0, v1)], (ny,))[:, 0]
    first_row = origin + u[None, :, None] * e1
    rows = da.from_array(v, chunks=max(1, POINTS_PER_CHUNK // nx))
    return (first_row + rows[:, None, None] * e2).reshape(ny * nx, 3)


def _image(
    arrays: dict[str, Any],
    field: _Field,
    frame: _Frame,
    args: argparse.Namespace,
    lengths: NDArray[np.float64],
    block_threads: int,
) -> Any:
    """The image as a lazy dask array (ny, nx)."""
    from .. import distributed

    box = [float(L) if L > 0 else None for L in lengths] if np.any(lengths > 0) else None
    common: dict[str, Any] = dict(kernel=args.kernel, box=box, workers=block_threads)
    x, h, m = arrays["positions"], arrays["h"], arrays["masses"]
    if args.kind == "projection":
        options: dict[str, Any] = dict(common, axis=frame.axis, method=args.method or "pixel")
        if field.values is None:  # sum_j m_j F_j: the mass as the value, of volume 1
            return distributed.project(x, m, h, frame.bounds, frame.shape, volumes=1.0, **options)
        # sum_j m_j A_j F_j / sum_j m_j F_j: A with the volume m and a weight of 1
        return distributed.project(
            x, arrays["values"], h, frame.bounds, frame.shape, volumes=m, weights=1.0, **options
        )
    points = _plane_points(frame)
    values: Any
    if field.values is None and not args.normalize:  # sum_j m_j W(r - r_j, h_j)
        values = distributed.density(x, m, h, at=points, **common)
    else:
        rho = arrays["densities"]
        values = distributed.interpolate(
            x,
            rho if field.values is None else arrays["values"],
            h,
            points,
            masses=m,
            densities=rho,
            normalize=args.normalize,
            **common,
        )
    nx, ny = frame.shape
    return values.reshape(ny, nx)
