"""Projections: images of the line-of-sight integral of a field through 3-D particle data,
:func:`project`.

The particles are turned into the image's frame (``axis`` or ``rotation``), and each adds its
kernel's column integral, ``F(s) = int W(sqrt(s^2 + t^2)) dt`` (:meth:`Kernel.column
<sphcore.Kernel.column>`), to the pixels it reaches: at their centres (``method="pencil"``) or
averaged over their area, exactly (``method="pixel"``). The compiled part is
``sphcore/projection.hpp``; the column and its integral over a rectangle are tabulated once per
call from the kernel's own ``f`` (``sphcore/imaging/columns.hpp``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._grids import _grid_spec
from ._particles import BoxLike, KernelLike, _available_threads, _exponent, particle_volumes
from ._validation import (
    ORTHONORMAL_TOLERANCE,
    FloatArray,
    _describe,
    as_float_array,
    physical_memory,
    require_box,
    require_choice,
    require_fields,
    require_finite,
    require_grid_size,
    require_inside_box,
    require_nonnegative,
    require_per_particle,
    require_points,
    require_smoothing,
    require_workers,
)
from .kernels import kernel as make_kernel

__all__ = ["project"]

METHODS = ("pixel", "pencil")

# The image axes (x, y) of a projection along each coordinate axis: the cyclic order, so that
# (x, y, line of sight) is always right-handed (yt's convention); the line of sight points away
# from the viewer.
IMAGE_AXES = {0: (1, 2), 1: (2, 0), 2: (0, 1)}


def _frame(axis: Any, rotation: Any) -> tuple[FloatArray, tuple[int, int, int] | None]:
    """The rotation (3, 3), rows the image's x, y and the line of sight, and the coordinate axes
    they are when the rotation is a permutation (None otherwise)."""
    if rotation is None:
        if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)) or int(axis) not in IMAGE_AXES:
            raise (
                TypeError if not isinstance(axis, (int, np.integer)) or isinstance(axis, bool) else ValueError
            )(f"`axis` must be 0, 1 or 2 (the line of sight), got {_describe(axis)}")
        x, y = IMAGE_AXES[int(axis)]
        matrix = np.zeros((3, 3))
        matrix[0, x] = matrix[1, y] = matrix[2, int(axis)] = 1.0
        return matrix, (x, y, int(axis))
    if axis != 2:
        raise ValueError(f"give either `axis` or `rotation`, not both (got axis={axis!r} with a rotation)")
    matrix = as_float_array("rotation", rotation)
    if matrix.shape != (3, 3):
        raise ValueError(f"`rotation` must be a 3 x 3 matrix, got shape {matrix.shape}")
    require_finite("rotation", matrix)
    error = float(np.max(np.abs(matrix @ matrix.T - np.eye(3))))
    if error > ORTHONORMAL_TOLERANCE:
        raise ValueError(
            f"`rotation` must be orthonormal (R R^T = I to {ORTHONORMAL_TOLERANCE:g}), got "
            f"{matrix.tolist()!r}, "
            f"off by {error:.3g}"
        )
    if np.linalg.det(matrix) < 0:
        raise ValueError(
            f"`rotation` must be a rotation (determinant +1), got a reflection {matrix.tolist()!r}"
        )
    axes = None
    if np.all((matrix == 0) | (matrix == 1)):
        axes = tuple(int(np.argmax(row)) for row in matrix)
    return matrix, axes  # type: ignore[return-value]


def project(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    bounds: Sequence[Sequence[float]],
    shape: Sequence[int],
    *,
    volumes: ArrayLike | None = None,
    masses: ArrayLike | None = None,
    densities: ArrayLike | None = None,
    kernel: KernelLike = "m4",
    axis: int = 2,
    rotation: ArrayLike | None = None,
    method: str = "pixel",
    weights: ArrayLike | None = None,
    box: BoxLike = None,
    workers: int = 1,
) -> FloatArray:
    r"""A projected image: the integral of a field along the line of sight through 3-D particles.

    Parameters
    ----------
    positions : array_like
        Particle positions, shape (N, 3).
    values : array_like
        The field at the particles, shape (N,) or (N, F).
    h : array_like
        Smoothing length, a scalar or shape (N,): each particle's own (scatter).
    bounds : sequence of (float, float)
        ``((x0, x1), (y0, y1))``: the image's range in its own coordinates (see ``axis``), finite
        with ``x0 < x1`` and ``y0 < y1``.
    shape : sequence of int
        ``(nx, ny)``: pixels along the image's x and y, each >= 1.
    volumes : array_like, optional
        Particle volumes V, a scalar or shape (N,), > 0.
    masses, densities : array_like, optional
        Instead of ``volumes``: V = masses / densities.
    kernel : str or Kernel, optional
        The kernel; default ``"m4"``. Every kernel of :func:`kernel_names`.
    axis : {0, 1, 2}, optional
        The line of sight (default 2, z). The image's (x, y) are the other two axes in cyclic
        order, so that (x, y, line of sight) is right-handed: (y, z) for ``axis=0``, (z, x) for
        ``axis=1``, (x, y) for ``axis=2``.
    rotation : array_like, optional
        Instead of ``axis``: a rotation matrix (3, 3), orthonormal to 1e-10 with determinant +1.
        A position p is seen at ``rotation @ p``: its first two coordinates are the image's x and
        y, the third is along the line of sight. Rotate about another centre c by passing
        ``positions - c``.
    method : {"pixel", "pencil"}, optional
        ``"pixel"`` (default): each pixel is the column's average over its area, integrated exactly
        per particle, so a particle smaller than a pixel gives it all of its ``V A`` and the image
        times the pixel area sums to ``sum V A`` over the particles inside the image.
        ``"pencil"``: the column through each pixel's centre (what SPLASH and yt draw by default),
        which misses or overcounts particles smaller than a pixel.
    weights : array_like, optional
        A weight w per particle, a scalar or shape (N,), finite and >= 0: the image is then the
        weighted mean along the line of sight, ``sum w V A F / sum w V F`` (for example
        density-weighted temperature with ``weights=densities``), NaN in pixels that no particle
        with w > 0 reaches.
    box : float or sequence of float or None, optional
        Periodic box, as in :func:`interpolate`: periodic image axes repeat the particles across
        the image, the line of sight integrates over one period. Only with ``axis`` or a
        permutation ``rotation``.
    workers : int, optional
        Threads: ``1`` (default), ``-1`` for every core. The image is the same for any number.

    Returns
    -------
    ndarray
        The image, shape (ny, nx), or (ny, nx, F) for ``values`` of shape (N, F): row ``j`` along
        the image's y, column ``i`` along its x, pixel (i, j) covering
        ``[x0 + i dx, x0 + (i + 1) dx] x [y0 + j dy, y0 + (j + 1) dy]``. The units are those of
        ``values`` times length: a column density for ``values = densities``.

    Raises
    ------
    ValueError
        For positions that are not (N, 3) or not finite, arrays of the wrong shape, volumes,
        masses or densities that are not finite and > 0, negative weights, reversed or empty
        bounds, pixel counts < 1, an image larger than the machine's memory (refused before
        anything is allocated), a rotation that is not one, both ``axis`` and ``rotation``, a
        periodic box with a rotation that is not a permutation, or positions outside a periodic
        box.
    TypeError
        For arguments of the wrong kind.

    Notes
    -----
    With :math:`F_j(s) = \int W(\sqrt{s^2 + t^2}, h_j)\,dt` the column of particle j,

    .. math::

        I_\text{pencil}(P) = \sum_j V_j A_j F_j(\mathbf{c}_P - \mathbf{x}_j), \qquad
        I_\text{pixel}(P) = \sum_j \frac{V_j A_j}{|P|} \int_P F_j(\mathbf{s} - \mathbf{x}_j)\,d^2s.

    The pixel integral is the flux of a radial field through the pixel's four edges (divergence
    theorem), integrated along each edge between the points where it crosses the kernel's knots;
    beyond the support it is an arctangent in closed form. Each pixel is accurate to about
    1e-12 of the particle's whole contribution; the sum over a particle's pixels is its whole
    contribution to rounding. The pencil image is exact at the pixel centres (the column to
    1e-14 of its peak).

    Examples
    --------
    >>> x = np.array([[0.5, 0.5, 0.5]])
    >>> image = sphcore.project(x, [1.0], 0.01, [(0, 1), (0, 1)], (4, 4), volumes=1.0)
    >>> image.shape, round(float(image.sum()) * 0.25 * 0.25, 12)   # a particle smaller than a pixel
    ((4, 4), 1.0)
    >>> pencil = sphcore.project(x, [1.0], 0.01, [(0, 1), (0, 1)], (4, 4), volumes=1.0, method="pencil")
    >>> float(pencil.sum())                                      # no pixel centre inside its support
    0.0
    """
    points = require_points("positions", positions)
    n, dim = points.shape
    if dim != 3:
        raise ValueError(
            f"project() needs 3-D `positions` (an image along a line of sight), got shape {points.shape}; "
            "2-D data is already an image: to_grid()"
        )
    fields = require_fields("values", values, n)
    nf = 1 if fields.ndim == 1 else int(fields.shape[1])
    smoothing = require_smoothing("h", h, n)
    volume = particle_volumes(volumes, masses, densities, n)
    k = make_kernel(kernel)
    chosen = require_choice("method", method, METHODS)
    matrix, axes = _frame(axis, rotation)
    lengths = require_box(box, 3)
    require_inside_box("positions", points, lengths)
    period = np.zeros(2)
    if np.any(lengths > 0):
        if axes is None:
            raise ValueError(
                "a periodic `box` can only be projected along its axes (`axis`, or a permutation "
                "`rotation`), "
                f"got the rotation {matrix.tolist()!r}; pass box=None to project the particles as they are"
            )
        period = lengths[list(axes[:2])]
    spec, counts = _grid_spec(bounds, shape, 2, like="(nx, ny), the pixels along the image's x and y")
    w = None
    if weights is not None:
        w = require_nonnegative(
            "weights", require_finite("weights", require_per_particle("weights", weights, n))
        )
    require_grid_size(counts, 16 * nf + (8 if w is not None else 0))  # the image, its copy, the sums
    workers = require_workers(workers, _available_threads())
    reach = k.radius * (smoothing if smoothing.size == n else np.full(n, smoothing[0]))
    spacing = (spec[:, 1] - spec[:, 0]) / np.asarray(counts, dtype=np.float64)
    if not np.all(np.isfinite(spacing)) or not np.all(spacing > 0):
        raise ValueError(
            f"`bounds` {spec.tolist()!r} are too wide or too narrow for {counts} pixels in doubles"
        )
    # The list of which particle reaches which row: refused when it would not fit in memory.
    rows = float(np.sum(np.minimum(2.0 * reach / spacing[1] + 2.0, counts[1]))) if n else 0.0
    if rows * 32.0 > physical_memory():
        raise ValueError(
            f"the particles reach {rows:.3g} rows of the image in all (`h` up to "
            f"{float(np.max(reach)) / k.radius!r} "
            f"beside a pixel of {spacing[1]!r}): more than this machine's memory holds"
        )
    frame = points @ matrix.T
    x = np.ascontiguousarray(frame[:, 0])
    y = np.ascontiguousarray(frame[:, 1])
    # The sums in units that cannot overflow: lengths by a power of two near the smoothing lengths,
    # the coefficients by one near their largest (both exact), undone on the image at the end.
    shift = (
        round(0.5 * (math.log2(float(np.min(smoothing))) + math.log2(float(np.max(smoothing)))))
        if smoothing.size
        else 0  # no particles, and h given per particle
    )
    numerator = volume if w is None else volume * w
    coefficients = (fields.reshape(n, nf) * numerator[:, None]) if n else np.zeros((0, nf))
    scale = _exponent(float(np.max(np.abs(coefficients), initial=0.0)))
    coefficients = np.ldexp(coefficients, -scale)
    den = None
    den_scale = 0
    if w is not None:
        den_scale = _exponent(float(np.max(numerator, initial=0.0)))
        den = np.ascontiguousarray(np.ldexp(numerator, -den_scale))
    image = _core.project(
        k._engine_kernel(),
        np.ldexp(x, -shift),
        np.ldexp(y, -shift),
        np.ldexp(smoothing, -shift),
        np.ascontiguousarray(coefficients),
        den,
        np.ldexp(spec[:, 0], -shift),
        np.ldexp(spacing, -shift),
        np.asarray(counts, dtype=np.int64),
        np.ldexp(period, -shift),
        chosen,
        workers,
    )
    # An area density in the scaled units: times 2**(scale - 2 shift), a ratio without the area.
    with np.errstate(over="ignore"):
        image = np.ldexp(image, scale - den_scale - (0 if w is not None else 2 * shift))
    overflowed = np.isinf(image) if w is not None else ~np.isfinite(image)
    if overflowed.any():
        raise ValueError(
            "the projected image overflows doubles: `values` times the volumes over the pixel area is "
            "too large"
        )
    return image.reshape(counts[1], counts[0]) if fields.ndim == 1 else image
