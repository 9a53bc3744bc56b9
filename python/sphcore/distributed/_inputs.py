"""The arguments, checked where their shapes decide, and the particles and query points as sets
of arrays in shared chunks."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple, Union

import dask.array as da
import numpy as np

from .._particles import KernelLike
from .._validation import (
    FloatArray,
    as_float_array,
    require_box_fits,
)
from ..kernels import kernel as make_kernel
from ._common import (
    CHECKS,
    NUMPY_CHUNK_ROWS,
    _check,
    _da,
    _dask,
    _threads,
)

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
