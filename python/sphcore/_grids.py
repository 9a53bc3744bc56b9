"""Regular grids: the cell centres of :func:`grid_points`, and the sums on them, as the method
``to_grid`` of :class:`~sphcore.Interpolator` (the mixin :class:`Gridding`) and as the one-call
function :func:`to_grid`."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, DTypeLike

from ._core import SmoothingMode
from ._diagnostics import WithDiagnostics
from ._particles import BinnedParticles, BoxLike, KernelLike, _columns, build_workers
from ._validation import (
    FloatArray,
    as_float_array,
    require_correction,
    require_dtype,
    require_fields,
    require_flag,
    require_grid_method,
    require_grid_size,
)

__all__ = ["Gridding", "grid_points", "to_grid"]


def _grid_spec(
    bounds: Any,
    shape: Any,
    dim: int | None = None,
    *,
    bounds_name: str = "bounds",
    like: str = "like `positions`",
) -> tuple[FloatArray, tuple[int, ...]]:
    """Checked ``(lo, hi)`` per axis, shape (D, 2), and cell counts; `bounds_name` and `like` (where
    `dim` comes from) word the messages for the extent of a slice."""
    try:
        counts = tuple(shape)
    except TypeError:
        raise TypeError(
            f"`shape` must be a sequence of integers, got {type(shape).__name__} {shape!r}"
        ) from None
    if len(counts) not in (1, 2, 3) or (dim is not None and len(counts) != dim):
        want = f"{dim} entries {like}" if dim is not None else "1, 2 or 3 entries"
        raise ValueError(f"`shape` must have {want}, got {counts!r}")
    for axis, count in enumerate(counts):
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)):
            raise TypeError(f"`shape` entries must be integers >= 1, got {count!r} for axis {axis}")
        if count < 1:
            raise ValueError(f"`shape` entries must be integers >= 1, got {count!r} for axis {axis}")
    box = as_float_array(bounds_name, bounds)
    if box.shape != (len(counts), 2):
        raise ValueError(
            f"`{bounds_name}` must have shape ({len(counts)}, 2) (one (lo, hi) per axis of `shape`), "
            f"got {box.shape}"
        )
    if not np.all(np.isfinite(box)) or np.any(box[:, 1] <= box[:, 0]):
        raise ValueError(f"`{bounds_name}` must be finite with lo < hi on every axis, got {box.tolist()}")
    return box, tuple(int(c) for c in counts)


def _cell_centres(lo: Any, hi: Any, count: int) -> FloatArray:
    """The centres of `count` equal cells from `lo` to `hi`, ``lo + (i + 1/2) (hi - lo) / count``,
    shape (count,) for numbers and (count, D) for points of shape (D,) (a segment, each coordinate
    spaced as a grid axis is)."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    steps = (np.arange(count) + 0.5).reshape((count,) + (1,) * lo.ndim)
    centres: FloatArray = lo + steps * ((hi - lo) / count)
    return centres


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
    axes = [_cell_centres(lo, hi, count) for (lo, hi), count in zip(box, counts)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.ascontiguousarray(np.stack([m.reshape(-1) for m in mesh], axis=1))


class Gridding(BinnedParticles):
    """The sums on the cell centres of a regular grid, by scattering each particle over the cells
    in its support or by :meth:`interpolate` at every centre; a base class of
    :class:`~sphcore.Interpolator`, which provides that method."""

    if TYPE_CHECKING:
        # Interpolator.interpolate (overloaded on `diagnostics`), which the gathering path calls.
        interpolate: Callable[..., FloatArray | WithDiagnostics]

    @staticmethod
    def _gather_bytes(dim: int, nf: int) -> int:
        """Bytes per point of a gather at points of `dim` coordinates for `nf` fields: the points
        (several copies while they are made) and the result."""
        return 8 * (3 * dim + 2 * nf + 3)

    def _gather(
        self, values: ArrayLike, points: FloatArray, shape: tuple[int, ...], options: dict[str, Any]
    ) -> FloatArray | WithDiagnostics:
        """interpolate at `points`, the values reshaped to `shape` (+ F), the diagnostics (if asked
        for) left over the flattened points."""
        out = self.interpolate(values, points, **options)
        result, diag = out if isinstance(out, tuple) else (out, None)
        result = result.reshape(shape + result.shape[1:])
        return (result, diag) if diag is not None else result

    @overload
    def to_grid(
        self,
        values: ArrayLike,
        bounds: Sequence[Sequence[float]],
        shape: Sequence[int],
        *,
        method: str = "auto",
        volumes: ArrayLike | None = None,
        masses: ArrayLike | None = None,
        densities: ArrayLike | None = None,
        normalize: bool = False,
        workers: int | None = None,
        dtype: DTypeLike = np.float64,
        diagnostics: Literal[False] = False,
        **options: Any,
    ) -> FloatArray: ...

    @overload
    def to_grid(
        self,
        values: ArrayLike,
        bounds: Sequence[Sequence[float]],
        shape: Sequence[int],
        *,
        method: str = "auto",
        volumes: ArrayLike | None = None,
        masses: ArrayLike | None = None,
        densities: ArrayLike | None = None,
        normalize: bool = False,
        workers: int | None = None,
        dtype: DTypeLike = np.float64,
        diagnostics: Literal[True],
        **options: Any,
    ) -> WithDiagnostics: ...

    @overload
    def to_grid(
        self,
        values: ArrayLike,
        bounds: Sequence[Sequence[float]],
        shape: Sequence[int],
        *,
        method: str = "auto",
        volumes: ArrayLike | None = None,
        masses: ArrayLike | None = None,
        densities: ArrayLike | None = None,
        normalize: bool = False,
        workers: int | None = None,
        dtype: DTypeLike = np.float64,
        diagnostics: bool = False,
        **options: Any,
    ) -> FloatArray | WithDiagnostics: ...

    def to_grid(
        self,
        values: ArrayLike,
        bounds: Sequence[Sequence[float]],
        shape: Sequence[int],
        *,
        method: str = "auto",
        volumes: ArrayLike | None = None,
        masses: ArrayLike | None = None,
        densities: ArrayLike | None = None,
        normalize: bool = False,
        workers: int | None = None,
        dtype: DTypeLike = np.float64,
        **options: Any,
    ) -> FloatArray | WithDiagnostics:
        """Values on the cell centres of a regular grid; see :func:`sphcore.to_grid`.

        Parameters
        ----------
        values : array_like
            The field at the particles, shape (N,) or (N, F).
        bounds : sequence of (float, float)
            ``(lo, hi)`` for each axis, D of them.
        shape : sequence of int
            Cells per axis, D of them.
        method : {"auto", "scatter", "gather"}, optional
            How the sums are formed; see :func:`sphcore.to_grid`.
        volumes, masses, densities, normalize, workers
            As in :meth:`interpolate`.
        dtype : {np.float64, np.float32}, optional
            The precision of the sums and of the result; see :func:`sphcore.to_grid`.
        **options
            Further options of :meth:`interpolate` (``correction``, ``h_query``,
            ``diagnostics``, ``max_condition``); they make the method gather.

        Returns
        -------
        ndarray or (ndarray, Diagnostics)
            Shape ``shape``, or ``(*shape, F)`` for ``values`` of shape (N, F); with
            ``diagnostics=True`` also a :class:`Diagnostics` over the flattened grid.

        Raises
        ------
        ValueError
            As :func:`sphcore.to_grid`.

        Examples
        --------
        >>> x = (np.arange(100)[:, None] + 0.5) / 100
        >>> interp = sphcore.Interpolator(x, h=0.012, box=1.0)
        >>> np.round(interp.to_grid(np.ones(100), [(0, 1)], (4,), volumes=np.full(100, 0.01)), 2)
        array([1., 1., 1., 1.])
        """
        box, counts = _grid_spec(bounds, shape, self.dim)
        if "correction" in options:  # checked here: the scatter path below does not read it
            require_correction(options["correction"], (None, "linear"))
        normalize = require_flag("normalize", normalize)
        single = require_dtype("dtype", dtype) == np.float32
        scatter_ok = self._h_mode == SmoothingMode.scatter and not any(
            options.get(key) not in (None, False) for key in ("correction", "h_query", "diagnostics")
        )
        require_grid_method(method, single, scatter_ok)
        # Scattering is the faster loop whenever the options allow it, with one h (from 0.3 to 4
        # times the grid spacing) as with h per particle: it visits only the points in a support.
        fields = require_fields("values", values, self.n)
        nf = 1 if fields.ndim == 1 else int(fields.shape[1])
        if method == "gather" or not scatter_ok:
            require_grid_size(counts, self._gather_bytes(self.dim, nf))
            gathered = dict(
                volumes=volumes, masses=masses, densities=densities, normalize=normalize, workers=workers
            )
            return self._gather(values, grid_points(box, counts), counts, {**gathered, **options})
        unknown = set(options) - {"correction", "h_query", "diagnostics", "max_condition"}
        if unknown:
            raise TypeError(f"to_grid() got unexpected keyword arguments {sorted(unknown)}")
        require_grid_size(counts, (4 if single else 8) * (nf + 2))
        volume = self._volumes(volumes, masses, densities)
        scaled_fields, scaled_volumes, field_exponents, volume_exponent = self._normalised(
            _columns(fields), volume
        )
        spacing = (box[:, 1] - box[:, 0]) / np.array(counts, dtype=float)
        lo = np.ldexp(box[:, 0], -self._shift)
        scaled_spacing = np.ldexp(spacing, -self._shift)
        if not (
            np.all(np.isfinite(lo)) and np.all(np.isfinite(scaled_spacing)) and np.all(scaled_spacing > 0)
        ):
            raise ValueError(f"`bounds` {box.tolist()} are out of range for the smoothing lengths h")
        grid = self._engine.scatter_to_grid(
            scaled_fields,
            scaled_volumes,
            np.ascontiguousarray(lo),
            np.ascontiguousarray(scaled_spacing),
            np.array(counts, dtype=np.int64),
            normalize,
            self._workers_of(workers),
            single,
        )
        with np.errstate(over="ignore") if single else contextlib.nullcontext():  # raised below
            grid = self._physical(grid, field_exponents, None if normalize else volume_exponent)
        if single and np.isinf(grid).any():
            raise ValueError(
                "the grid's values exceed float32's range (about 3.4e38); use dtype=np.float64 for them"
            )
        return grid.reshape(counts) if fields.ndim == 1 else grid.reshape(counts + (nf,))


@overload
def to_grid(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    bounds: Sequence[Sequence[float]],
    shape: Sequence[int],
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    h_mode: str = "scatter",
    method: str = "auto",
    dtype: DTypeLike = np.float64,
    diagnostics: Literal[False] = False,
    **options: Any,
) -> FloatArray: ...


@overload
def to_grid(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    bounds: Sequence[Sequence[float]],
    shape: Sequence[int],
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    h_mode: str = "scatter",
    method: str = "auto",
    dtype: DTypeLike = np.float64,
    diagnostics: Literal[True],
    **options: Any,
) -> WithDiagnostics: ...


@overload
def to_grid(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    bounds: Sequence[Sequence[float]],
    shape: Sequence[int],
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    h_mode: str = "scatter",
    method: str = "auto",
    dtype: DTypeLike = np.float64,
    diagnostics: bool = False,
    **options: Any,
) -> FloatArray | WithDiagnostics: ...


def to_grid(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    bounds: Sequence[Sequence[float]],
    shape: Sequence[int],
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    h_mode: str = "scatter",
    method: str = "auto",
    dtype: DTypeLike = np.float64,
    **options: Any,
) -> FloatArray | WithDiagnostics:
    """Interpolates ``values`` onto the cell centres of a regular grid (see :func:`grid_points`).

    Parameters
    ----------
    positions : array_like
        Particle positions, shape (N, D).
    values : array_like
        The field at the particles, shape (N,) or (N, F).
    h : array_like
        Smoothing length, a scalar or shape (N,).
    bounds : sequence of (float, float)
        ``(lo, hi)`` for each axis, D of them.
    shape : sequence of int
        Cells per axis, D of them.
    kernel : str or Kernel, optional
        The kernel; default ``"m4"``.
    box : float or sequence of float or None, optional
        Periodic box, as in :func:`interpolate`; give it for periodic data, or the cells near the
        faces miss the particles across them.
    h_mode : {"scatter", "gather", "symmetric"}, optional
        As in :func:`interpolate`.
    method : {"auto", "scatter", "gather"}, optional
        ``"scatter"`` spreads each particle over the grid points in its support (scatter
        smoothing lengths, plain or Shepard sums only); ``"gather"`` evaluates
        :func:`interpolate` at every point; ``"auto"`` (default) scatters whenever the options
        allow it (the faster loop, with one smoothing length or one per particle) and otherwise
        gathers.
    dtype : {np.float64, np.float32}, optional
        The precision of the sums and of the result, default float64. ``np.float32`` scatters
        (with any ``h``, and only where scattering is allowed) and forms the kernel and the sums
        in single precision, from distances taken in float64: values within about 1e-5 relative
        of float64 where the field is well above the rounding of its largest terms, half the
        grid's memory, 1.1-1.5 times faster in the benchmarks (see the Notes). Inputs of any
        float type are read as float64 either way.
    **options
        The other keyword options of :func:`interpolate`: ``volumes`` or ``masses`` and
        ``densities``, ``normalize``, ``correction``, ``h_query``, ``diagnostics``,
        ``max_condition``, ``workers``.

    Returns
    -------
    ndarray or (ndarray, Diagnostics)
        Shape ``shape``, or ``(*shape, F)`` for ``values`` of shape (N, F), in axis order
        (``result[ix, iy, iz]``); equal to rounding to :func:`interpolate` at
        ``grid_points(bounds, shape)``. With ``diagnostics=True`` (gathering) also a
        :class:`Diagnostics` over the flattened grid.

    Raises
    ------
    ValueError
        For bounds or a shape that do not match the positions' dimension, ``method="scatter"``
        with options it cannot honour, a grid too large for the machine's memory (refused
        before anything is allocated), and as :func:`interpolate`.
    TypeError
        For unknown keyword arguments, and as :func:`interpolate`.

    Notes
    -----
    Each cell holds the sum of :func:`interpolate` at its centre; images of sarracen and SPLASH
    are indexed ``[y, x]`` (``[z, y, x]``), so transpose to compare. sarracen normalises by
    default: pass ``normalize=True`` for its numbers.

    With ``dtype=np.float32`` each term is rounded to single precision and the sum at a cell
    grows in it, so the error relative to the float64 grid is a few times 1e-7 times the
    number of terms at the cell in the worst case (1e-6 to 1e-5 for the usual tens to hundreds
    of neighbours), and larger relative to a cell whose value is a near cancellation of large
    terms. A grid whose values exceed float32's range raises ValueError.

    Examples
    --------
    >>> side = (np.arange(16) + 0.5) / 16
    >>> x = np.stack(np.meshgrid(side, side, indexing="ij"), axis=-1).reshape(-1, 2)
    >>> A = np.sin(2 * np.pi * x[:, 0])
    >>> V = np.full(len(x), 1 / len(x))
    >>> image = sphcore.to_grid(x, A, 0.08, [(0, 1), (0, 1)], (8, 4), volumes=V, box=1.0)
    >>> image.shape
    (8, 4)
    >>> same = sphcore.interpolate(x, A, 0.08, sphcore.grid_points([(0, 1), (0, 1)], (8, 4)),
    ...                            volumes=V, box=1.0)
    >>> bool(np.allclose(image.reshape(-1), same))
    True
    """
    from ._interpolator import Interpolator  # here: _interpolator imports this module

    interp = Interpolator(
        positions, h, kernel=kernel, box=box, h_mode=h_mode, workers=build_workers(options.get("workers"))
    )
    result: FloatArray | WithDiagnostics = interp.to_grid(
        values, bounds, shape, method=method, dtype=dtype, **options
    )
    return result
