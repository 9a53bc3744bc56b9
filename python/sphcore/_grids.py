"""Regular grids: the cell centres of :func:`grid_points`, and the checks of the ``bounds`` and
``shape`` that every gridding call shares."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._validation import FloatArray, as_float_array, require_grid_size

__all__ = ["grid_points"]


def _grid_spec(bounds: Any, shape: Any, dim: int | None = None) -> tuple[FloatArray, tuple[int, ...]]:
    try:
        counts = tuple(shape)
    except TypeError:
        raise TypeError(
            f"`shape` must be a sequence of integers, got {type(shape).__name__} {shape!r}"
        ) from None
    if len(counts) not in (1, 2, 3) or (dim is not None and len(counts) != dim):
        want = f"{dim} entries like `positions`" if dim is not None else "1, 2 or 3 entries"
        raise ValueError(f"`shape` must have {want}, got {counts!r}")
    for axis, count in enumerate(counts):
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)):
            raise TypeError(f"`shape` entries must be integers >= 1, got {count!r} for axis {axis}")
        if count < 1:
            raise ValueError(f"`shape` entries must be integers >= 1, got {count!r} for axis {axis}")
    box = as_float_array("bounds", bounds)
    if box.shape != (len(counts), 2):
        raise ValueError(
            f"`bounds` must have shape ({len(counts)}, 2) (one (lo, hi) per axis of `shape`), got {box.shape}"
        )
    if not np.all(np.isfinite(box)) or np.any(box[:, 1] <= box[:, 0]):
        raise ValueError(f"`bounds` must be finite with lo < hi on every axis, got {box.tolist()}")
    return box, tuple(int(c) for c in counts)


def grid_points(bounds: ArrayLike, shape: Sequence[int]) -> FloatArray:
    """Cell centres of a regular grid.

    Parameters
    ----------
    bounds : array_like
        ``(lo, hi)`` for each axis, shape (D, 2), finite with lo < hi.
    shape : sequence of int
        Cells per axis, D entries >= 1, D = 1, 2 or 3.

    Returns
    -------
    ndarray
        Shape (prod(shape), D), the last axis fastest (C order, so that values at these points
        reshape to ``shape``).

    Raises
    ------
    ValueError
        For bounds of the wrong shape or with lo >= hi, counts < 1, or a grid too large for the
        machine's memory (refused before anything is allocated).
    TypeError
        For counts that are not integers.

    Notes
    -----
    Cell ``i`` on axis ``a`` has its centre at ``lo + (i + 1/2) (hi - lo) / shape[a]``: the
    pixel centres of SPLASH and sarracen.

    Examples
    --------
    >>> sphcore.grid_points([(0, 1), (0, 2)], (2, 2))
    array([[0.25, 0.5 ],
           [0.25, 1.5 ],
           [0.75, 0.5 ],
           [0.75, 1.5 ]])
    """
    box, counts = _grid_spec(bounds, shape)
    require_grid_size(counts, 8 * 3 * len(counts))  # the coordinates, while they are made and stacked
    axes = [lo + (np.arange(count) + 0.5) * ((hi - lo) / count) for (lo, hi), count in zip(box, counts)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.ascontiguousarray(np.stack([m.reshape(-1) for m in mesh], axis=1))
