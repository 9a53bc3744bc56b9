"""Input validation, in one place. Every check names the argument and echoes what it got."""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def _describe(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape} and dtype {value.dtype}"
    return f"{type(value).__name__} {value!r}"


def as_float_array(name: str, value: Any) -> FloatArray:
    """`value` as a C-contiguous native float64 array (copying only when needed)."""
    if isinstance(value, (str, bytes)):
        raise TypeError(f"`{name}` must be a number or an array of numbers, got {_describe(value)}")
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as error:
        raise TypeError(f"`{name}` must be a number or an array of numbers, got {_describe(value)}") from error
    if array.dtype.kind not in "biuf":
        raise TypeError(f"`{name}` must be real numbers, got {_describe(array)}")
    # order="C" copies only when needed, converts byte order, and (unlike ascontiguousarray)
    # keeps 0-d arrays 0-d.
    return np.asarray(array, dtype=np.float64, order="C")


def _first_bad(mask: NDArray[np.bool_]) -> str:
    index = np.unravel_index(int(np.argmax(mask)), mask.shape) if mask.ndim else ()
    return f" at index {index[0] if len(index) == 1 else index}" if index != () else ""


def require_finite(name: str, array: FloatArray) -> FloatArray:
    bad = ~np.isfinite(array)
    if bad.any():
        raise ValueError(f"`{name}` must be finite, got {array[bad].flat[0]}{_first_bad(bad)}")
    return array


def require_nonnegative(name: str, array: FloatArray) -> FloatArray:
    require_finite(name, array)
    bad = array < 0
    if bad.any():
        raise ValueError(f"`{name}` must be >= 0, got {array[bad].flat[0]}{_first_bad(bad)}")
    return array


def require_positive(name: str, array: FloatArray) -> FloatArray:
    bad = ~(np.isfinite(array) & (array > 0))
    if bad.any():
        raise ValueError(f"`{name}` must be finite and > 0, got {array[bad].flat[0]}{_first_bad(bad)}")
    return array


def require_dim(dim: Any) -> int:
    if isinstance(dim, bool) or not isinstance(dim, numbers.Integral):
        raise TypeError(f"`dim` must be an integer 1, 2 or 3, got {_describe(dim)}")
    if int(dim) not in (1, 2, 3):
        raise ValueError(f"`dim` must be 1, 2 or 3, got {dim}")
    return int(dim)


def require_points(name: str, value: Any) -> FloatArray:
    """A finite (N, D) array with D in 1..3."""
    array = as_float_array(name, value)
    if array.ndim != 2 or array.shape[1] not in (1, 2, 3):
        raise ValueError(f"`{name}` must have shape (N, D) with D in 1..3, got {array.shape}")
    return require_finite(name, array)


def broadcast(names: tuple[str, str], a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """`a` and `b` broadcast to one shape, as contiguous arrays."""
    try:
        x, y = np.broadcast_arrays(a, b)
    except ValueError as error:
        raise ValueError(
            f"`{names[1]}` of shape {b.shape} does not broadcast against `{names[0]}` of shape {a.shape}"
        ) from error
    return np.asarray(x, order="C"), np.asarray(y, order="C")
