"""Projected images on a Dask cluster: :func:`project`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import dask.array as da
import numpy as np
from numpy.typing import ArrayLike

from .._grids import _grid_spec
from .._particles import BoxLike, KernelLike
from .._projections import METHODS as PROJECTION_METHODS
from .._projections import _frame
from .._projections import project as _project
from .._validation import (
    FloatArray,
    require_box,
    require_choice,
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
    _kernel_spec,
    _per_row,
    _points,
    _portable_box,
    _row_set,
    _volume_arguments,
)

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
    _start_graph("project")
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
    frame = matrix[:2]
    plan = _plan(particles, lengths, radius, "scatter", frame, periods)
    sample_x, sample_h, (extents,) = _sample(
        points, named["h"], n, count, "positions", lengths, [_extent_tasks(particles, plan)]
    )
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
    known = [_Bound(t.lo, t.hi, 0.0) for t in targets]
    halos = _halo_tasks(particles, plan, targets, extents, known)
    results = [_task(_image_block, block, pieces) for block, pieces in zip(calls, halos)]
    fields = particles.arrays["values"]
    trailing = () if fields.ndim == 1 else (int(fields.shape[1]),)
    return _assemble(leaves, results, counts[::-1], trailing, np.float64)


def _image_block(block: _Block, pieces: Sequence[tuple[FloatArray, ...]]) -> FloatArray:
    """A block of a projected image from its halo: :func:`sphcore.project` on the sub-image."""
    arguments = _arguments(block, pieces)
    positions, values, h = arguments.pop("positions"), arguments.pop("values"), arguments.pop("h")
    if not positions.shape[0] and np.ndim(h):
        h = 1.0  # no particle: any h (project reduces over h, which an empty array cannot)
    image: FloatArray = _project(positions, values, h, block.bounds, block.shape, **arguments)
    return image
