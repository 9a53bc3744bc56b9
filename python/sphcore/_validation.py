"""Input validation, in one place. Every check names the argument and echoes what it got."""

from __future__ import annotations

import math
import numbers
import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core

FloatArray = NDArray[np.float64]

#: Accepted smoothing lengths, and the largest ratio between any two used in one call (particles'
#: ``h`` and ``h_query`` together). Lengths are rescaled by a power of two before the sums, so
#: within these bounds every kernel value, gradient and moment stays a normal double.
H_MIN, H_MAX, H_RATIO = 1e-100, 1e100, 1e50


def _describe(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape} and dtype {value.dtype}"
    return f"{type(value).__name__} {value!r}"


def as_float_array(name: str, value: Any) -> FloatArray:
    """`value` as a new C-contiguous native float64 array.

    Always a copy: the caller's array may be changed (by another thread, or after the call) without
    changing what was checked and what is computed. Bools are not numbers here.
    """
    if isinstance(value, (str, bytes)):
        raise TypeError(f"`{name}` must be a number or an array of numbers, got {_describe(value)}")
    try:
        array = np.array(value, copy=True)
    except (TypeError, ValueError) as error:
        raise TypeError(
            f"`{name}` must be a number or an array of numbers, got {_describe(value)}"
        ) from error
    if array.dtype.kind not in "iuf":
        raise TypeError(f"`{name}` must be real numbers (not bools), got {_describe(array)}")
    # order="C" converts byte order and (unlike ascontiguousarray) keeps 0-d arrays 0-d.
    return np.asarray(array, dtype=np.float64, order="C")


def _first_bad(mask: NDArray[np.bool_]) -> str:
    index = np.unravel_index(int(np.argmax(mask)), mask.shape) if mask.ndim else ()
    where = tuple(int(i) for i in index)
    return f" at index {where[0] if len(where) == 1 else where}" if where != () else ""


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


# -- interpolation ----------------------------------------------------------------------------------


def require_query_points(name: str, value: Any, dim: int) -> FloatArray:
    """A finite (M, dim) array of query points."""
    array = as_float_array(name, value)
    if array.ndim != 2 or array.shape[1] != dim:
        raise ValueError(f"`{name}` must have shape (M, {dim}) like `positions`, got {array.shape}")
    return require_finite(name, array)


def require_per_particle(name: str, value: Any, n: int, *, scalar_ok: bool = True) -> FloatArray:
    """A finite array of shape (n,), or a scalar broadcast to it."""
    array = as_float_array(name, value)
    if array.ndim == 0 and scalar_ok:
        array = np.full(n, float(array))
    if array.shape != (n,):
        expected = f"a scalar or shape ({n},)" if scalar_ok else f"shape ({n},)"
        raise ValueError(f"`{name}` must be {expected} (one value per particle), got shape {array.shape}")
    return array


def require_fields(name: str, value: Any, n: int) -> FloatArray:
    """Particle fields of shape (n,) or (n, F), finite."""
    array = as_float_array(name, value)
    if array.ndim not in (1, 2) or array.shape[0] != n:
        raise ValueError(
            f"`{name}` must have shape ({n},) or ({n}, F) (one row per particle), got {array.shape}"
        )
    return require_finite(name, array)


def require_vectors(name: str, value: Any, n: int, dim: int) -> FloatArray:
    """A vector field of shape (n, dim), finite."""
    array = as_float_array(name, value)
    if array.shape != (n, dim):
        raise ValueError(
            f"`{name}` must have shape ({n}, {dim}) (one {dim}-vector per particle), got {array.shape}"
        )
    return require_finite(name, array)


def require_smoothing(name: str, value: Any, n: int, count_name: str = "particle") -> FloatArray:
    """Smoothing lengths: a scalar (returned with shape (1,)) or one per point, in [H_MIN, H_MAX]."""
    array = as_float_array(name, value)
    if array.ndim > 1 or (array.ndim == 1 and array.shape[0] != n):
        raise ValueError(
            f"`{name}` must be a scalar or have shape ({n},) (one per {count_name}), got {array.shape}"
        )
    require_h_range(name, require_positive(name, array))
    return array.reshape(-1) if array.ndim == 1 else array.reshape(1)


def require_h_range(name: str, array: FloatArray) -> FloatArray:
    """Smoothing lengths in [H_MIN, H_MAX] (the one range of the kernels and the interpolation)."""
    bad = ~((array >= H_MIN) & (array <= H_MAX))
    if bad.any():
        raise ValueError(
            f"`{name}` must be in [{H_MIN:g}, {H_MAX:g}], got {float(array[bad].flat[0])!r}{_first_bad(bad)}"
        )
    return array


def require_h_ratio(smallest: float, largest: float, what: str) -> None:
    """All smoothing lengths of one call lie within a factor H_RATIO of each other."""
    if largest > smallest * H_RATIO:
        raise ValueError(
            f"smoothing lengths must lie within a factor {H_RATIO:g} of each other, got {what} from "
            f"{smallest!r} to {largest!r}"
        )


def require_grid_size(
    shape: tuple[int, ...], bytes_per_point: int, *, name: str = "shape", given: Any = None
) -> int:
    """The point count of a grid, when the grid's arrays fit this machine's memory.

    The message names the argument `name` and echoes `given` (default `shape`), for counts that
    are not called ``shape`` (the ``n`` points of a line)."""
    points = math.prod(shape)
    needed = points * bytes_per_point
    limit = physical_memory()
    if needed > limit:
        raise ValueError(
            f"`{name}` {shape if given is None else given!r} has {points:.3g} points and would need "
            f"{needed:.3g} bytes, more than this machine's memory ({limit:.3g} bytes)"
        )
    return points


def require_count(name: str, value: Any) -> int:
    """A number of points: an integer >= 1 (not a bool, nor a float such as 10.0)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"`{name}` must be an integer >= 1, got {_describe(value)}")
    if int(value) < 1:
        raise ValueError(f"`{name}` must be an integer >= 1, got {value!r}")
    return int(value)


def require_number(name: str, value: Any) -> float:
    """One real number (not a bool, a string or an array)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"`{name}` must be a real number, got {_describe(value)}")
    return float(value)


def require_positive_number(name: str, value: Any) -> float:
    """One real number, finite and > 0."""
    number = require_number(name, value)
    if not (math.isfinite(number) and number > 0):
        raise ValueError(f"`{name}` must be finite and > 0, got {value!r}")
    return number


def require_fraction(name: str, value: Any, largest: float) -> float:
    """One real number in (0, largest] (a relative tolerance)."""
    number = require_number(name, value)
    if not 0.0 < number <= largest:  # also rejects NaN
        raise ValueError(f"`{name}` must be in (0, {largest:g}], got {value!r}")
    return number


def require_coordinates(name: str, value: Any, dim: int, like: str) -> FloatArray:
    """One point or direction: a finite array of shape (dim,); `like` says where dim comes from."""
    array = as_float_array(name, value)
    if array.shape != (dim,):
        shown = f": {array.tolist()!r}" if 0 < array.size <= 9 else ""
        raise ValueError(f"`{name}` must have {dim} coordinates {like}, got shape {array.shape}{shown}")
    return require_finite(name, array)


#: How far from orthonormal two in-plane directions may be: |e| - 1 and e1 . e2 to this, so
#: vectors typed to ten digits or built by rotations pass, and the plane's points are still
#: ``origin + u e1 + v e2`` with the vectors as given (they are not renormalised).
ORTHONORMAL_TOLERANCE = 1e-10


def require_orthonormal(names: tuple[str, str], a: FloatArray, b: FloatArray) -> None:
    """Two finite 3-vectors that are unit vectors and orthogonal, to ORTHONORMAL_TOLERANCE;
    parallel ones (which span no plane) are named as such, whatever their lengths."""
    norms = (math.hypot(*a), math.hypot(*b))  # hypot: no overflow or underflow on the way
    for name, vector, norm in zip(names, (a, b), norms):
        if not 0.0 < norm < math.inf:
            raise ValueError(f"`{name}` must be a unit vector, got {vector.tolist()!r} of length {norm!r}")
    # The sine of the angle between them from the cross product, which (unlike 1 - cos^2) keeps
    # its precision for nearly parallel vectors.
    if math.hypot(*np.cross(a / norms[0], b / norms[1])) <= ORTHONORMAL_TOLERANCE:
        raise ValueError(
            f"`{names[0]}` and `{names[1]}` must span a plane, got parallel vectors {a.tolist()!r} and "
            f"{b.tolist()!r}"
        )
    for name, vector, norm in zip(names, (a, b), norms):
        if abs(norm - 1.0) > ORTHONORMAL_TOLERANCE:
            raise ValueError(
                f"`{name}` must be a unit vector (length 1 to {ORTHONORMAL_TOLERANCE:g}), got "
                f"{vector.tolist()!r} of length {norm!r}"
            )
    dot = float(np.dot(a, b))
    if abs(dot) > ORTHONORMAL_TOLERANCE:
        raise ValueError(
            f"`{names[0]}` and `{names[1]}` must be orthogonal ({names[0]} . {names[1]} = 0 to "
            f"{ORTHONORMAL_TOLERANCE:g}), got {a.tolist()!r} and {b.tolist()!r} with {names[0]} . "
            f"{names[1]} = {dot!r}"
        )


def physical_memory() -> int:
    """Bytes of physical memory (2**40 where the system does not say)."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return 2**40


def require_choice(name: str, value: Any, choices: tuple[str | None, ...]) -> Any:
    """`value` if it is one of `choices` (names, and None where None is one of them).

    A string that names none of them is a ValueError; anything else (a number, None where None is
    not a choice, a list, bytes) is a TypeError.
    """
    if any(value is c or (isinstance(value, str) and value == c) for c in choices):
        return value
    listed = ", ".join(repr(c) for c in choices)
    if not isinstance(value, str):
        raise TypeError(f"`{name}` must be one of {listed}, got {_describe(value)}")
    raise ValueError(f"`{name}` must be one of {listed}, got {value!r}")


# The engine's options: one vocabulary. The compiled enums are bound under the names users write,
# so the names allowed here are read from them, and what passes on to the engine is the member.

#: Whose smoothing length a pair uses: "scatter" (the particle's), "gather" (the query point's),
#: "symmetric" (their mean), in the order the messages list them.
H_MODES: tuple[str, ...] = tuple(_core.SmoothingMode.__members__)

#: The corrections by name; ``correction=None`` is the member ``none``.
CORRECTIONS: tuple[str | None, ...] = tuple(
    None if name == "none" else name for name in _core.Correction.__members__
)


def require_h_mode(value: Any) -> _core.SmoothingMode:
    """`h_mode` as the engine's enum member of the same name."""
    return _core.SmoothingMode.__members__[require_choice("h_mode", value, H_MODES)]


def require_correction(value: Any, allowed: tuple[str | None, ...] = CORRECTIONS) -> _core.Correction:
    """`correction` (None or one of the names in `allowed`) as the engine's enum member."""
    name = require_choice("correction", value, allowed)
    return _core.Correction.__members__["none" if name is None else name]


def require_flag(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"`{name}` must be a bool, got {_describe(value)}")
    return bool(value)


def require_dtype(name: str, value: Any) -> np.dtype[Any]:
    """float64 or float32 (anything np.dtype reads as one of them: np.float32, "float32", "f4")."""
    try:
        dtype: np.dtype[Any] = np.dtype(value)
    except TypeError:
        raise TypeError(f"`{name}` must be float64 or float32, got {_describe(value)}") from None
    if dtype not in (np.dtype(np.float64), np.dtype(np.float32)):
        raise ValueError(f"`{name}` must be float64 or float32, got {dtype.name} (from {value!r})")
    return dtype


def require_exclusive(normalize: bool, correction: str | None) -> None:
    """Shepard normalisation and a correction are not combined: the corrections already
    reproduce constants. `correction` is the correction's name (None: no correction)."""
    if normalize and correction not in (None, "none"):
        raise ValueError(
            f"`normalize=True` cannot be combined with correction={correction!r} (the corrections already "
            "reproduce constants)"
        )


def require_grid_method(method: str, single: bool, scatter_ok: bool) -> None:
    """A grid's `method` (checked against its choices) and dtype against what the call allows:
    scattering (and so float32) needs the scatter mode and no correction, h_query or diagnostics
    (`scatter_ok`)."""
    require_choice("method", method, ("auto", "scatter", "gather"))
    if method == "scatter" and not scatter_ok:
        raise ValueError(
            "method='scatter' needs h_mode='scatter' and no `correction`, `h_query` or `diagnostics`"
        )
    if single and (method == "gather" or not scatter_ok):
        raise ValueError(
            "dtype=float32 is computed by scattering: it needs h_mode='scatter', method 'auto' or "
            f"'scatter' (got {method!r}) and no `correction`, `h_query` or `diagnostics`"
        )


def require_workers(value: Any, available: int) -> int:
    """scipy's convention: a positive thread count, or -1 for every core; a count above the
    cores available uses them all (more threads than cores would only wait for each other)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"`workers` must be an integer (>= 1, or -1 for all cores), got {_describe(value)}")
    if int(value) == -1:
        return max(1, available)
    if int(value) < 1:
        raise ValueError(f"`workers` must be >= 1, or -1 for all cores, got {value}")
    return min(int(value), max(1, available))


def require_max_condition(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"`max_condition` must be a real number, got {_describe(value)}")
    if not float(value) >= 1.0:  # also rejects NaN; +inf disables the fallback
        raise ValueError(f"`max_condition` must be >= 1, got {value!r}")
    return float(value)


def require_box(value: Any, dim: int) -> FloatArray:
    """A periodic box as one length per axis (0 marks an open axis).

    Accepts None (open), a scalar (the same period on every axis) or a sequence of D entries,
    each a length > 0 or None.
    """
    if value is None:
        return np.zeros(dim)
    if isinstance(value, (str, bytes)):
        raise TypeError(
            f"`box` must be None, a number or a sequence of {dim} lengths, got {_describe(value)}"
        )
    if isinstance(value, numbers.Real) or (isinstance(value, np.ndarray) and value.ndim == 0):
        entries: list[Any] = [value] * dim
    else:
        try:
            entries = list(value)
        except TypeError:
            raise TypeError(
                f"`box` must be None, a number or a sequence of {dim} lengths, got {_describe(value)}"
            ) from None
    if len(entries) != dim:
        raise ValueError(f"`box` must have {dim} entries (one per axis), got {len(entries)}: {value!r}")
    lengths = np.zeros(dim)
    for axis, entry in enumerate(entries):
        if entry is None:
            continue
        if isinstance(entry, bool) or not isinstance(entry, (numbers.Real, np.floating, np.integer)):
            raise TypeError(f"`box` entries must be lengths or None, got {_describe(entry)} for axis {axis}")
        length = float(entry)
        if not (math.isfinite(length) and length > 0):
            raise ValueError(f"`box` lengths must be finite and > 0, got {entry!r} for axis {axis}")
        lengths[axis] = length
    return lengths


def require_inside_box(name: str, points: FloatArray, box: FloatArray) -> None:
    """Every coordinate on a periodic axis lies in [0, L)."""
    for axis in np.flatnonzero(box > 0):
        column = points[:, axis]
        bad = (column < 0) | (column >= box[axis])
        if bad.any():
            index = int(np.argmax(bad))
            raise ValueError(
                f"`{name}` must lie in [0, {box[axis]:g}) on periodic axis {axis}, got "
                f"{float(column[index])!r} at index {index}"
            )


def require_box_fits(box: FloatArray, support: float, what: str) -> None:
    """A periodic length is at least twice the largest support radius (minimum image is unique)."""
    for axis in np.flatnonzero(box > 0):
        if box[axis] < 2.0 * support:
            raise ValueError(
                f"`box` length {box[axis]:g} on axis {axis} is shorter than twice the kernel support "
                f"{support:g} ({what}); the minimum image would not be unique"
            )
