"""Slices and lines: the sums at the pixel centres of a plane through 3-D data and at points along
a segment, evaluated by :meth:`interpolate` at those points (a gather), as the methods ``slice``
and ``line`` of :class:`~sphcore.Interpolator` (the mixin :class:`Sectioning`) and as the one-call
functions :func:`slice` and :func:`line`; their points are :func:`slice_points` and
:func:`line_points`.

Both place their points as :func:`~sphcore.grid_points` places cell centres, at
``lo + (i + 1/2) (hi - lo) / count``: a slice's pixels are the cells of a 2-D grid laid on the
plane, a line's points the centres of equal pieces of the segment.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike

from ._diagnostics import WithDiagnostics
from ._grids import Gridding, _cell_centres, _grid_spec
from ._particles import BoxLike, KernelLike, build_workers
from ._validation import (
    FloatArray,
    as_float_array,
    require_coordinates,
    require_count,
    require_fields,
    require_finite,
    require_grid_size,
    require_orthonormal,
)

__all__ = ["Sectioning", "line", "line_points", "slice", "slice_points"]


def _plane(
    origin: Any, e1: Any, e2: Any, extent: Any, shape: Any
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, tuple[int, int]]:
    """The checked plane: origin, e1, e2 (3-vectors, e1 and e2 orthonormal), extent (2, 2) as
    ((u0, u1), (v0, v1)) and shape (nu, nv)."""
    where = "(a point or direction in 3-D space)"
    o = require_coordinates("origin", origin, 3, where)
    a = require_coordinates("e1", e1, 3, where)
    b = require_coordinates("e2", e2, 3, where)
    require_orthonormal(("e1", "e2"), a, b)
    box, counts = _grid_spec(
        extent, shape, 2, bounds_name="extent", like="(nu, nv), the pixels along `e1` and `e2`"
    )
    return o, a, b, box, (counts[0], counts[1])


def _plane_points(
    o: FloatArray, a: FloatArray, b: FloatArray, box: FloatArray, counts: tuple[int, int]
) -> FloatArray:
    """``origin + u_i e1 + v_j e2`` at the pixel centres, shape (nv * nu, 3), v the slow index (the
    image's rows); u and v are spaced as grid_points spaces an axis."""
    (u0, u1), (v0, v1) = box
    u = _cell_centres(u0, u1, counts[0])
    v = _cell_centres(v0, v1, counts[1])
    with np.errstate(over="ignore", invalid="ignore"):  # refused just below, by name
        points = (o + u[None, :, None] * a) + v[:, None, None] * b
    if not np.all(np.isfinite(points)):
        raise ValueError(
            f"the plane's points overflow: `origin` {o.tolist()!r} with `extent` {box.tolist()!r} reach "
            "beyond the largest double"
        )
    return points.reshape(-1, 3)


def _segment(start: Any, end: Any, n: Any, dim: int | None) -> tuple[FloatArray, FloatArray, int]:
    """The checked segment: start and end (D coordinates, D from `dim` or from `start`; distinct)
    and the number of points n >= 1."""
    if dim is None:
        a = as_float_array("start", start)
        if a.ndim != 1 or a.shape[0] not in (1, 2, 3):
            raise ValueError(f"`start` must have 1, 2 or 3 coordinates, got shape {a.shape}")
        require_finite("start", a)
        b = require_coordinates("end", end, a.shape[0], "like `start`")
    else:
        a = require_coordinates("start", start, dim, "like `positions`")
        b = require_coordinates("end", end, dim, "like `positions`")
    count = require_count("n", n)
    # A segment of length 0 has no direction and makes n copies of one point: refused, as a grid's
    # empty bounds (lo = hi) are; it is nearly always start and end mixed up.
    if np.array_equal(a, b):
        raise ValueError(f"`start` and `end` must differ (a line needs a direction), got both {a.tolist()!r}")
    return a, b, count


def _segment_points(a: FloatArray, b: FloatArray, count: int) -> FloatArray:
    # The centres of n equal pieces rather than n points from end to end: the convention of
    # grid_points and slice pixels, so a line along a grid axis across the grid's bounds meets the
    # cells' centres, each point stands for an equal length (the mean of the values is the
    # midpoint rule's mean along the line), and neither end (often a box face, or the edge of the
    # data where the sums fall off) is sampled itself.
    with np.errstate(over="ignore", invalid="ignore"):  # refused just below, by name
        points = np.ascontiguousarray(_cell_centres(a, b, count))
    if not np.all(np.isfinite(points)):
        raise ValueError(
            f"the line's points overflow: `start` {a.tolist()!r} and `end` {b.tolist()!r} are too far apart "
            "for doubles"
        )
    return points


def slice_points(
    origin: ArrayLike,
    e1: ArrayLike,
    e2: ArrayLike,
    extent: Sequence[Sequence[float]],
    shape: Sequence[int],
) -> FloatArray:
    """The pixel centres of a slice: points of a plane through 3-D space, in the image's order.

    Parameters
    ----------
    origin : array_like
        A point of the plane, 3 coordinates: where ``u = v = 0``.
    e1, e2 : array_like
        The plane's in-plane directions, 3 coordinates each: unit vectors, orthogonal (both to
        1e-10).
    extent : sequence of (float, float)
        ``((u0, u1), (v0, v1))``: the plane's range along ``e1`` and ``e2``, finite with
        ``u0 < u1`` and ``v0 < v1``.
    shape : sequence of int
        ``(nu, nv)``: pixels along ``e1`` and ``e2``, each >= 1.

    Returns
    -------
    ndarray
        Shape (nv * nu, 3): the points ``origin + u_i e1 + v_j e2`` with ``v_j`` the slow index,
        so that values at them reshape to the image ``(nv, nu)`` of :func:`slice`.

    Raises
    ------
    ValueError
        For vectors without 3 finite coordinates, ``e1`` or ``e2`` not of unit length, not
        orthogonal or parallel, an extent that is not finite or has ``u1 <= u0`` or
        ``v1 <= v0``, pixel counts < 1, or an image too large for the machine's memory (refused
        before anything is allocated).
    TypeError
        For pixel counts that are not integers, and arguments that are not numbers.

    Notes
    -----
    Pixel ``(j, i)`` has its centre at ``u_i = u0 + (i + 1/2) (u1 - u0) / nu`` along ``e1`` and
    ``v_j = v0 + (j + 1/2) (v1 - v0) / nv`` along ``e2``: the cell centres of
    :func:`grid_points` on the plane. ``e1`` and ``e2`` are used as given (not renormalised).

    Examples
    --------
    >>> sphcore.slice_points([0, 0, 0.5], [1, 0, 0], [0, 1, 0], [(0, 1), (0, 2)], (2, 2))
    array([[0.25, 0.5 , 0.5 ],
           [0.75, 0.5 , 0.5 ],
           [0.25, 1.5 , 0.5 ],
           [0.75, 1.5 , 0.5 ]])
    """
    o, a, b, box, counts = _plane(origin, e1, e2, extent, shape)
    require_grid_size(counts, 8 * 3 * 2)  # the points, and the check of them
    return _plane_points(o, a, b, box, counts)


def line_points(start: ArrayLike, end: ArrayLike, n: int) -> FloatArray:
    """The points of a line profile: the centres of ``n`` equal pieces of the segment.

    Parameters
    ----------
    start, end : array_like
        The segment's ends, D = 1, 2 or 3 coordinates each, finite and distinct.
    n : int
        The number of points, >= 1.

    Returns
    -------
    ndarray
        Shape (n, D): ``start + (k + 1/2) (end - start) / n`` for ``k = 0, ..., n - 1``, at the
        distances ``(k + 1/2) |end - start| / n`` from ``start``.

    Raises
    ------
    ValueError
        For ends without 1, 2 or 3 finite coordinates, ends of different lengths or equal,
        ``n < 1``, or more points than the machine's memory holds (refused before anything is
        allocated).
    TypeError
        For an ``n`` that is not an integer, and ends that are not numbers.

    Notes
    -----
    Neither end is a point: the centres of equal pieces are the convention of
    :func:`grid_points` and of the pixels of :func:`slice`, so a line along a grid's axis across
    its bounds meets the cells' centres.

    Examples
    --------
    >>> points = sphcore.line_points([0, 0], [1, 2], 4)
    >>> points
    array([[0.125, 0.25 ],
           [0.375, 0.75 ],
           [0.625, 1.25 ],
           [0.875, 1.75 ]])
    >>> np.round(np.linalg.norm(points - [0, 0], axis=1) / np.sqrt(5), 6)   # distance / length
    array([0.125, 0.375, 0.625, 0.875])
    """
    a, b, count = _segment(start, end, n, None)
    require_grid_size((count,), 8 * a.shape[0] * 2, name="n", given=count)
    return _segment_points(a, b, count)


class Sectioning(Gridding):
    """Slices and lines, :meth:`interpolate` at the pixel centres of a plane and at points along a
    segment; a base class of :class:`~sphcore.Interpolator`, which provides that method."""

    @overload
    def slice(
        self,
        values: ArrayLike,
        origin: ArrayLike,
        e1: ArrayLike,
        e2: ArrayLike,
        extent: Sequence[Sequence[float]],
        shape: Sequence[int],
        *,
        diagnostics: Literal[False] = False,
        **options: Any,
    ) -> FloatArray: ...

    @overload
    def slice(
        self,
        values: ArrayLike,
        origin: ArrayLike,
        e1: ArrayLike,
        e2: ArrayLike,
        extent: Sequence[Sequence[float]],
        shape: Sequence[int],
        *,
        diagnostics: Literal[True],
        **options: Any,
    ) -> WithDiagnostics: ...

    @overload
    def slice(
        self,
        values: ArrayLike,
        origin: ArrayLike,
        e1: ArrayLike,
        e2: ArrayLike,
        extent: Sequence[Sequence[float]],
        shape: Sequence[int],
        *,
        diagnostics: bool = False,
        **options: Any,
    ) -> FloatArray | WithDiagnostics: ...

    def slice(
        self,
        values: ArrayLike,
        origin: ArrayLike,
        e1: ArrayLike,
        e2: ArrayLike,
        extent: Sequence[Sequence[float]],
        shape: Sequence[int],
        **options: Any,
    ) -> FloatArray | WithDiagnostics:
        """An image of the field on a plane through 3-D data; see :func:`sphcore.slice`.

        Parameters
        ----------
        values : array_like
            The field at the particles, shape (N,) or (N, F).
        origin : array_like
            A point of the plane (3 coordinates), where ``u = v = 0``.
        e1, e2 : array_like
            Orthonormal in-plane directions, 3 coordinates each.
        extent : sequence of (float, float)
            ``((u0, u1), (v0, v1))``, the range along ``e1`` and ``e2``.
        shape : sequence of int
            ``(nu, nv)``, pixels along ``e1`` and ``e2``.
        **options
            The keyword options of :meth:`interpolate`: ``volumes`` or ``masses`` and
            ``densities``, ``normalize``, ``correction``, ``h_query`` (a scalar, or one per
            pixel as (nv, nu) or flattened), ``diagnostics``, ``max_condition``, ``workers``.

        Returns
        -------
        ndarray or (ndarray, Diagnostics)
            The image, shape (nv, nu), or (nv, nu, F) for ``values`` of shape (N, F): row ``j``
            along ``e2``, column ``i`` along ``e1``; with ``diagnostics=True`` also a
            :class:`Diagnostics` over the flattened image.

        Raises
        ------
        ValueError
            For positions that are not 3-D, and as :func:`sphcore.slice`.

        Examples
        --------
        >>> side = (np.arange(10) + 0.5) / 10
        >>> x = np.stack(np.meshgrid(side, side, side, indexing="ij"), axis=-1).reshape(-1, 3)
        >>> interp = sphcore.Interpolator(x, h=0.15, box=1.0)
        >>> V = np.full(1000, 1e-3)
        >>> image = interp.slice(np.ones(1000), [0, 0, 0.5], [1, 0, 0], [0, 1, 0],
        ...                      [(0, 1), (0, 1)], (4, 2), volumes=V, normalize=True)
        >>> image.shape, bool(np.allclose(image, 1.0))
        ((2, 4), True)
        """
        if self.dim != 3:
            raise ValueError(
                f"slice() needs 3-D `positions` (a plane through 3-D space), got D = {self.dim}; in 2-D "
                "a cut is a line (line()), and an image of the data is to_grid()"
            )
        o, a, b, box, counts = _plane(origin, e1, e2, extent, shape)
        image = (counts[1], counts[0])
        fields = require_fields("values", values, self.n)
        nf = 1 if fields.ndim == 1 else int(fields.shape[1])
        require_grid_size(counts, self._gather_bytes(3, nf))  # before the points are made
        h_query = options.get("h_query")
        if h_query is not None:
            # One per pixel may come in the image's own shape; interpolate takes them flattened.
            hq = as_float_array("h_query", h_query)
            options = {**options, "h_query": hq.reshape(-1) if hq.shape == image else hq}
        return self._gather(fields, _plane_points(o, a, b, box, counts), image, options)

    @overload
    def line(
        self,
        values: ArrayLike,
        start: ArrayLike,
        end: ArrayLike,
        n: int,
        *,
        diagnostics: Literal[False] = False,
        **options: Any,
    ) -> FloatArray: ...

    @overload
    def line(
        self,
        values: ArrayLike,
        start: ArrayLike,
        end: ArrayLike,
        n: int,
        *,
        diagnostics: Literal[True],
        **options: Any,
    ) -> WithDiagnostics: ...

    @overload
    def line(
        self,
        values: ArrayLike,
        start: ArrayLike,
        end: ArrayLike,
        n: int,
        *,
        diagnostics: bool = False,
        **options: Any,
    ) -> FloatArray | WithDiagnostics: ...

    def line(
        self, values: ArrayLike, start: ArrayLike, end: ArrayLike, n: int, **options: Any
    ) -> FloatArray | WithDiagnostics:
        """A profile of the field along a segment; see :func:`sphcore.line`.

        Parameters
        ----------
        values : array_like
            The field at the particles, shape (N,) or (N, F).
        start, end : array_like
            The segment's ends, D coordinates each like the positions; distinct.
        n : int
            The number of points, >= 1, at the centres of ``n`` equal pieces of the segment
            (:func:`sphcore.line_points`).
        **options
            The keyword options of :meth:`interpolate`: ``volumes`` or ``masses`` and
            ``densities``, ``normalize``, ``correction``, ``h_query`` (a scalar or shape (n,)),
            ``diagnostics``, ``max_condition``, ``workers``.

        Returns
        -------
        ndarray or (ndarray, Diagnostics)
            Shape (n,), or (n, F) for ``values`` of shape (N, F), from ``start`` to ``end``;
            with ``diagnostics=True`` also a :class:`Diagnostics`.

        Raises
        ------
        ValueError
            As :func:`sphcore.line`.

        Examples
        --------
        >>> x = (np.arange(100)[:, None] + 0.5) / 100
        >>> interp = sphcore.Interpolator(x, h=0.012)
        >>> V = np.full(100, 0.01)
        >>> np.round(interp.line(x[:, 0], [0.2], [0.6], 4, volumes=V, correction="linear"), 6)
        array([0.25, 0.35, 0.45, 0.55])
        """
        a, b, count = _segment(start, end, n, self.dim)
        fields = require_fields("values", values, self.n)
        nf = 1 if fields.ndim == 1 else int(fields.shape[1])
        require_grid_size((count,), self._gather_bytes(self.dim, nf), name="n", given=count)
        return self._gather(fields, _segment_points(a, b, count), (count,), options)


@overload
def slice(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    origin: ArrayLike,
    e1: ArrayLike,
    e2: ArrayLike,
    extent: Sequence[Sequence[float]],
    shape: Sequence[int],
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    h_mode: str = "scatter",
    diagnostics: Literal[False] = False,
    **options: Any,
) -> FloatArray: ...


@overload
def slice(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    origin: ArrayLike,
    e1: ArrayLike,
    e2: ArrayLike,
    extent: Sequence[Sequence[float]],
    shape: Sequence[int],
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    h_mode: str = "scatter",
    diagnostics: Literal[True],
    **options: Any,
) -> WithDiagnostics: ...


@overload
def slice(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    origin: ArrayLike,
    e1: ArrayLike,
    e2: ArrayLike,
    extent: Sequence[Sequence[float]],
    shape: Sequence[int],
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    h_mode: str = "scatter",
    diagnostics: bool = False,
    **options: Any,
) -> FloatArray | WithDiagnostics: ...


def slice(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    origin: ArrayLike,
    e1: ArrayLike,
    e2: ArrayLike,
    extent: Sequence[Sequence[float]],
    shape: Sequence[int],
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    h_mode: str = "scatter",
    **options: Any,
) -> FloatArray | WithDiagnostics:
    """An image of particle fields on a plane through 3-D data (a cross-section).

    The plane holds the points ``origin + u e1 + v e2``; the image samples it at the pixel
    centres of :func:`slice_points`, where :func:`interpolate` evaluates the sums.

    Parameters
    ----------
    positions : array_like
        Particle positions, shape (N, 3).
    values : array_like
        The field at the particles, shape (N,) or (N, F).
    h : array_like
        Smoothing length, a scalar or shape (N,).
    origin : array_like
        A point of the plane, 3 coordinates: where ``u = v = 0``.
    e1, e2 : array_like
        The plane's in-plane directions, 3 coordinates each: unit vectors, orthogonal (both to
        1e-10), used as given. Their cross product ``e1 x e2`` is the plane's normal, towards
        the viewer of the image.
    extent : sequence of (float, float)
        ``((u0, u1), (v0, v1))``: the plane's range along ``e1`` and ``e2``, finite with
        ``u0 < u1`` and ``v0 < v1``.
    shape : sequence of int
        ``(nu, nv)``: pixels along ``e1`` and ``e2`` (in the order of ``extent``), each >= 1.
    kernel : str or Kernel, optional
        The kernel; default ``"m4"``.
    box : float or sequence of float or None, optional
        Periodic box, as in :func:`interpolate`; the plane may reach beyond it (its points are
        wrapped into the box).
    h_mode : {"scatter", "gather", "symmetric"}, optional
        As in :func:`interpolate`.
    **options
        The other keyword options of :func:`interpolate`: ``volumes`` or ``masses`` and
        ``densities``, ``normalize``, ``correction``, ``h_query`` (a scalar, or one per pixel,
        shape (nv, nu) or flattened to (nv * nu,)), ``diagnostics``, ``max_condition``,
        ``workers``.

    Returns
    -------
    ndarray or (ndarray, Diagnostics)
        The image, shape (nv, nu), or (nv, nu, F) for ``values`` of shape (N, F): ``image[j, i]``
        is the value at ``origin + u_i e1 + v_j e2``, rows along ``e2`` and columns along
        ``e1``, so that ``matplotlib.pyplot.imshow(image, origin="lower", extent=(u0, u1, v0,
        v1))`` shows it the right way round (``e1`` to the right, ``e2`` up). Equal to
        :func:`interpolate` at ``slice_points(origin, e1, e2, extent, shape)``, reshaped to
        (nv, nu). With ``diagnostics=True`` also a :class:`Diagnostics` over the flattened
        image, in that order.

    Raises
    ------
    ValueError
        For positions that are not 3-D (in 2-D a cut is a :func:`line`, and an image of the
        data is :func:`to_grid`), vectors without 3 finite coordinates, ``e1`` or ``e2`` not of
        unit length, not orthogonal or parallel, an extent that is not finite or has
        ``u1 <= u0`` or ``v1 <= v0``, pixel counts < 1, an image too large for the machine's
        memory (refused before anything is allocated), and as :func:`interpolate`.
    TypeError
        For pixel counts that are not integers, unknown keyword arguments, and as
        :func:`interpolate`.

    See Also
    --------
    slice_points : the pixel centres.
    line : a profile along a segment.
    Interpolator.slice : the same on particles binned once, for many images.

    Notes
    -----
    Pixel ``(j, i)`` has its centre at ``u_i = u0 + (i + 1/2) (u1 - u0) / nu``,
    ``v_j = v0 + (j + 1/2) (v1 - v0) / nv``: the convention of :func:`grid_points`, SPLASH and
    sarracen. The image is in the ``[y, x]`` order of sarracen's and SPLASH's images, unlike
    :func:`to_grid`'s axis order (``grid[ix, iy]``), so a slice on ``e1 = x``, ``e2 = y`` is the
    transpose of a grid's layer.

    Each pixel is a point value (the sums at its centre), not an average over the pixel, so
    features narrower than a pixel may fall between centres.

    Examples
    --------
    >>> side = (np.arange(10) + 0.5) / 10
    >>> x = np.stack(np.meshgrid(side, side, side, indexing="ij"), axis=-1).reshape(-1, 3)
    >>> A = x[:, 0] + 2 * x[:, 1]
    >>> V = np.full(1000, 1e-3)
    >>> image = sphcore.slice(x, A, 0.15, origin=[0, 0, 0.5], e1=[1, 0, 0], e2=[0, 1, 0],
    ...                       extent=[(0, 1), (0, 1)], shape=(4, 2), volumes=V,
    ...                       correction="linear")
    >>> image.shape                     # (nv, nu): rows along e2, columns along e1
    (2, 4)
    >>> np.round(image, 6)              # A = u + 2 v at u = 1/8, 3/8, 5/8, 7/8 and v = 1/4, 3/4
    array([[0.625, 0.875, 1.125, 1.375],
           [1.625, 1.875, 2.125, 2.375]])

    A plane at any angle, here through the cube's centre with its normal along (1, 1, 1):

    >>> e1 = np.array([1, -1, 0]) / np.sqrt(2)
    >>> e2 = np.array([1, 1, -2]) / np.sqrt(6)
    >>> plane = dict(origin=[0.5, 0.5, 0.5], e1=e1, e2=e2, extent=[(-0.3, 0.3)] * 2, shape=(3, 3))
    >>> image = sphcore.slice(x, A, 0.15, **plane, volumes=V, box=1.0)
    >>> same = sphcore.interpolate(x, A, 0.15, sphcore.slice_points(**plane), volumes=V, box=1.0)
    >>> bool(np.array_equal(image, same.reshape(3, 3)))
    True
    """
    from ._interpolator import Interpolator  # here: _interpolator imports this module

    interp = Interpolator(
        positions, h, kernel=kernel, box=box, h_mode=h_mode, workers=build_workers(options.get("workers"))
    )
    result: FloatArray | WithDiagnostics = interp.slice(values, origin, e1, e2, extent, shape, **options)
    return result


@overload
def line(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    start: ArrayLike,
    end: ArrayLike,
    n: int,
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    h_mode: str = "scatter",
    diagnostics: Literal[False] = False,
    **options: Any,
) -> FloatArray: ...


@overload
def line(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    start: ArrayLike,
    end: ArrayLike,
    n: int,
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    h_mode: str = "scatter",
    diagnostics: Literal[True],
    **options: Any,
) -> WithDiagnostics: ...


@overload
def line(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    start: ArrayLike,
    end: ArrayLike,
    n: int,
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    h_mode: str = "scatter",
    diagnostics: bool = False,
    **options: Any,
) -> FloatArray | WithDiagnostics: ...


def line(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    start: ArrayLike,
    end: ArrayLike,
    n: int,
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    h_mode: str = "scatter",
    **options: Any,
) -> FloatArray | WithDiagnostics:
    """A profile of particle fields along a segment, in 1, 2 or 3 dimensions.

    The profile samples the segment from ``start`` to ``end`` at the centres of ``n`` equal
    pieces (:func:`line_points`), where :func:`interpolate` evaluates the sums.

    Parameters
    ----------
    positions : array_like
        Particle positions, shape (N, D), D = 1, 2 or 3.
    values : array_like
        The field at the particles, shape (N,) or (N, F).
    h : array_like
        Smoothing length, a scalar or shape (N,).
    start, end : array_like
        The segment's ends, D coordinates each, finite and distinct (a segment of length 0 has
        no direction, and is refused as a grid's empty bounds are).
    n : int
        The number of points, >= 1.
    kernel : str or Kernel, optional
        The kernel; default ``"m4"``.
    box : float or sequence of float or None, optional
        Periodic box, as in :func:`interpolate`; the segment may reach beyond it and be longer
        than it (its points are wrapped into the box).
    h_mode : {"scatter", "gather", "symmetric"}, optional
        As in :func:`interpolate`.
    **options
        The other keyword options of :func:`interpolate`: ``volumes`` or ``masses`` and
        ``densities``, ``normalize``, ``correction``, ``h_query`` (a scalar or shape (n,)),
        ``diagnostics``, ``max_condition``, ``workers``.

    Returns
    -------
    ndarray or (ndarray, Diagnostics)
        Shape (n,), or (n, F) for ``values`` of shape (N, F): entry ``k`` at
        ``start + (k + 1/2) (end - start) / n``, a distance ``(k + 1/2) |end - start| / n``
        along the line. Equal to :func:`interpolate` at ``line_points(start, end, n)``. With
        ``diagnostics=True`` also a :class:`Diagnostics`.

    Raises
    ------
    ValueError
        For ends without D finite coordinates (D of the positions), equal ends, ``n < 1``, more
        points than the machine's memory holds (refused before anything is allocated), and as
        :func:`interpolate`.
    TypeError
        For an ``n`` that is not an integer, unknown keyword arguments, and as
        :func:`interpolate`.

    See Also
    --------
    line_points : the points.
    slice : an image of a plane.
    Interpolator.line : the same on particles binned once, for many profiles.

    Notes
    -----
    Neither end is a point of the profile: the points are the centres of equal pieces, the
    convention of :func:`grid_points` and of the pixels of :func:`slice`, so a line along a
    grid's axis across its bounds meets the cells' centres, and every point stands for an equal
    length of the line.

    Examples
    --------
    >>> side = (np.arange(20) + 0.5) / 20
    >>> x = np.stack(np.meshgrid(side, side, indexing="ij"), axis=-1).reshape(-1, 2)
    >>> A = 3 * x[:, 0] - x[:, 1]
    >>> V = np.full(400, 1 / 400)
    >>> profile = sphcore.line(x, A, 0.08, start=[0, 0], end=[1, 1], n=4, volumes=V,
    ...                        correction="linear")
    >>> np.round(profile, 6)            # A = 2 t at t = 1/8, 3/8, 5/8, 7/8 of the diagonal
    array([0.25, 0.75, 1.25, 1.75])
    >>> distance = (np.arange(4) + 0.5) * np.sqrt(2) / 4    # along the line, for plotting
    """
    from ._interpolator import Interpolator  # here: _interpolator imports this module

    interp = Interpolator(
        positions, h, kernel=kernel, box=box, h_mode=h_mode, workers=build_workers(options.get("workers"))
    )
    result: FloatArray | WithDiagnostics = interp.line(values, start, end, n, **options)
    return result
