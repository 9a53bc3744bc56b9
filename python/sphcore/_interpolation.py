"""SPH summation interpolation of particle fields at arbitrary points, one call at a time:
:func:`interpolate`, :func:`gradient` and :func:`density` here, and :func:`divergence`,
:func:`curl` (``_vector_calculus``), :func:`to_grid` and :func:`grid_points` (``_grids``),
:func:`slice`, :func:`line`, :func:`slice_points` and :func:`line_points` (``_slices``) and
:func:`smoothing_lengths` (``_smoothing_lengths``) imported beside them, so that every function
can be imported from this module. Each builds an :class:`~sphcore.Interpolator` (module
``_interpolator``, where the options are described) for the call.
"""

from __future__ import annotations

from typing import Literal, overload

from numpy.typing import ArrayLike

from ._grids import to_grid
from ._interpolator import (
    BoxLike,
    Diagnostics,
    Interpolator,
    KernelLike,
    WithDiagnostics,
    grid_points,
)
from ._particles import build_workers
from ._slices import line, line_points, slice, slice_points
from ._smoothing_lengths import smoothing_lengths
from ._validation import FloatArray
from ._vector_calculus import curl, divergence

__all__ = [
    "Diagnostics",
    "Interpolator",
    "curl",
    "density",
    "divergence",
    "gradient",
    "grid_points",
    "interpolate",
    "line",
    "line_points",
    "slice",
    "slice_points",
    "smoothing_lengths",
    "to_grid",
]


def _interpolator(
    positions: ArrayLike, h: ArrayLike, kernel: KernelLike, box: BoxLike, h_mode: str, workers: int | None
) -> Interpolator:
    # The one call's neighbour grid is built on its workers too (the same grid on any number).
    return Interpolator(positions, h, kernel=kernel, box=box, h_mode=h_mode, workers=build_workers(workers))


@overload
def interpolate(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    at: ArrayLike,
    *,
    kernel: KernelLike = "m4",
    volumes: ArrayLike | None = None,
    masses: ArrayLike | None = None,
    densities: ArrayLike | None = None,
    box: BoxLike = None,
    h_mode: str = "scatter",
    h_query: ArrayLike | None = None,
    normalize: bool = False,
    correction: str | None = None,
    diagnostics: Literal[False] = False,
    max_condition: float = 1e10,
    workers: int = 1,
) -> FloatArray: ...


@overload
def interpolate(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    at: ArrayLike,
    *,
    kernel: KernelLike = "m4",
    volumes: ArrayLike | None = None,
    masses: ArrayLike | None = None,
    densities: ArrayLike | None = None,
    box: BoxLike = None,
    h_mode: str = "scatter",
    h_query: ArrayLike | None = None,
    normalize: bool = False,
    correction: str | None = None,
    diagnostics: Literal[True],
    max_condition: float = 1e10,
    workers: int = 1,
) -> WithDiagnostics: ...


@overload
def interpolate(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    at: ArrayLike,
    *,
    kernel: KernelLike = "m4",
    volumes: ArrayLike | None = None,
    masses: ArrayLike | None = None,
    densities: ArrayLike | None = None,
    box: BoxLike = None,
    h_mode: str = "scatter",
    h_query: ArrayLike | None = None,
    normalize: bool = False,
    correction: str | None = None,
    diagnostics: bool = False,
    max_condition: float = 1e10,
    workers: int = 1,
) -> FloatArray | WithDiagnostics: ...


def interpolate(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    at: ArrayLike,
    *,
    kernel: KernelLike = "m4",
    volumes: ArrayLike | None = None,
    masses: ArrayLike | None = None,
    densities: ArrayLike | None = None,
    box: BoxLike = None,
    h_mode: str = "scatter",
    h_query: ArrayLike | None = None,
    normalize: bool = False,
    correction: str | None = None,
    diagnostics: bool = False,
    max_condition: float = 1e10,
    workers: int = 1,
) -> FloatArray | WithDiagnostics:
    r"""SPH interpolation of particle fields at arbitrary points.

    Parameters
    ----------
    positions : array_like
        Particle positions, shape (N, D), D = 1, 2 or 3; finite.
    values : array_like
        The field at the particles, shape (N,) or (N, F) for F fields at once; finite.
    h : array_like
        Smoothing length, a scalar or one per particle, shape (N,); in [1e-100, 1e100].
    at : array_like
        Query points, shape (M, D); anywhere (on periodic axes they are wrapped into the box).
    kernel : str or Kernel, optional
        The kernel, by name or as a :class:`Kernel`; default ``"m4"``.
    volumes : array_like, optional
        Particle volumes ``V_j``, shape (N,), > 0. Give either ``volumes``, or ``masses`` with
        ``densities`` (``V_j = m_j / rho_j``).
    masses, densities : array_like, optional
        Particle masses and densities, each a scalar or shape (N,), > 0.
    box : float or sequence of float or None, optional
        Periodic box: one period for every axis, or one per axis (``None`` for an open axis).
        Particles must lie in ``[0, L)``, and ``L`` must be at least twice the support radius.
    h_mode : {"scatter", "gather", "symmetric"}, optional
        Whose smoothing length a pair uses when ``h`` is per particle: the particle's
        (``"scatter"``, default, as SPLASH and sarracen render), the query point's
        (``"gather"``) or their mean (``"symmetric"``).
    h_query : array_like, optional
        Smoothing lengths of the query points, a scalar or shape (M,), for ``"gather"`` and
        ``"symmetric"`` (required there with per-particle ``h``).
    normalize : bool, optional
        Shepard normalisation: divide by the kernel sum ``sum_j V_j W`` (default False, unlike
        sarracen).
    correction : {None, "linear"}, optional
        ``"linear"``: the first-order reproducing-kernel (MLS) correction; values of every
        linear field are exact on any particle arrangement.
    diagnostics : bool, optional
        Also return a :class:`Diagnostics`: neighbour counts, kernel sums and condition numbers
        (default False).
    max_condition : float, optional
        Above this condition number of the correction matrix the Shepard result is returned
        instead (default 1e10, >= 1).
    workers : int, optional
        Threads: ``1`` (default), ``-1`` for every core. Results are bit-identical for any
        number.

    Returns
    -------
    ndarray or (ndarray, Diagnostics)
        Shape (M,) for ``values`` of shape (N,), (M, F) for (N, F); with ``diagnostics=True``
        the tuple ``(result, Diagnostics)``.

    Raises
    ------
    ValueError
        For shapes that do not match (the message names the argument and the shape it got),
        non-finite values, non-positive volumes, masses, densities or smoothing lengths, missing
        or doubled volumes, particles outside a periodic box or a box shorter than twice the
        support, an unknown ``h_mode`` or ``correction``, or ``normalize=True`` with a
        correction.
    TypeError
        For arguments of the wrong kind (strings, booleans, complex numbers) and unknown
        keyword arguments.

    See Also
    --------
    Interpolator : bins the particles once for many calls.
    to_grid : the same on the cell centres of a regular grid.

    Notes
    -----
    .. math::

        A(\mathbf{y}) = \sum_j V_j A_j W(\mathbf{y} - \mathbf{x}_j, h_{\mathrm{pair}}),

    with :math:`h_{\mathrm{pair}}` the particle's :math:`h_j`, the query's ``h_query`` or
    their mean (``h_mode``). Shepard (``normalize=True``) divides by
    :math:`\sum_j V_j W`. The linear correction multiplies the kernel by
    :math:`1 + \boldsymbol{\beta} \cdot (\mathbf{x}_j - \bar{\mathbf{x}})`, with moments
    centred on the neighbours' kernel-weighted centroid :math:`\bar{\mathbf{x}}`, so that
    constants and linear fields are reproduced. Where no particle contributes, Shepard and
    corrected results are NaN; where the correction matrix is singular or its condition number
    exceeds ``max_condition``, the Shepard value is returned.

    References
    ----------
    .. [1] J. J. Monaghan, "Smoothed particle hydrodynamics", Rep. Prog. Phys. 68, 1703 (2005).
    .. [2] W. K. Liu, S. Jun, Y. F. Zhang, "Reproducing kernel particle methods", Int. J. Numer.
       Methods Fluids 20, 1081-1106 (1995).

    Examples
    --------
    >>> rng = np.random.default_rng(42)
    >>> x = rng.random((20_000, 3))
    >>> m = np.full(len(x), 1 / len(x))
    >>> rho = sphcore.density(x, m, 0.06, box=1.0)
    >>> T = np.sin(2 * np.pi * x[:, 0])
    >>> at = [[0.25, 0.5, 0.5], [0.75, 0.5, 0.5]]
    >>> T_at = sphcore.interpolate(x, T, 0.06, at, masses=m, densities=rho, box=1.0)
    >>> T_at.shape
    (2,)
    >>> T_sh, diag = sphcore.interpolate(x, T, 0.06, at, masses=m, densities=rho, box=1.0,
    ...                                  normalize=True, diagnostics=True)
    >>> np.round(T_sh, 2)                                         # sin(2 pi x) = 1, -1, smoothed
    array([ 0.98, -0.98])
    >>> bool(np.all(diag.neighbours > 100))
    True
    """
    return _interpolator(positions, h, kernel, box, h_mode, workers).interpolate(
        values,
        at,
        volumes=volumes,
        masses=masses,
        densities=densities,
        h_query=h_query,
        normalize=normalize,
        correction=correction,
        diagnostics=diagnostics,
        max_condition=max_condition,
        workers=workers,
    )


@overload
def gradient(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    at: ArrayLike,
    *,
    kernel: KernelLike = "m4",
    volumes: ArrayLike | None = None,
    masses: ArrayLike | None = None,
    densities: ArrayLike | None = None,
    box: BoxLike = None,
    h_mode: str = "scatter",
    h_query: ArrayLike | None = None,
    normalize: bool = False,
    correction: str | None = None,
    diagnostics: Literal[False] = False,
    max_condition: float = 1e10,
    workers: int = 1,
) -> FloatArray: ...


@overload
def gradient(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    at: ArrayLike,
    *,
    kernel: KernelLike = "m4",
    volumes: ArrayLike | None = None,
    masses: ArrayLike | None = None,
    densities: ArrayLike | None = None,
    box: BoxLike = None,
    h_mode: str = "scatter",
    h_query: ArrayLike | None = None,
    normalize: bool = False,
    correction: str | None = None,
    diagnostics: Literal[True],
    max_condition: float = 1e10,
    workers: int = 1,
) -> WithDiagnostics: ...


@overload
def gradient(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    at: ArrayLike,
    *,
    kernel: KernelLike = "m4",
    volumes: ArrayLike | None = None,
    masses: ArrayLike | None = None,
    densities: ArrayLike | None = None,
    box: BoxLike = None,
    h_mode: str = "scatter",
    h_query: ArrayLike | None = None,
    normalize: bool = False,
    correction: str | None = None,
    diagnostics: bool = False,
    max_condition: float = 1e10,
    workers: int = 1,
) -> FloatArray | WithDiagnostics: ...


def gradient(
    positions: ArrayLike,
    values: ArrayLike,
    h: ArrayLike,
    at: ArrayLike,
    *,
    kernel: KernelLike = "m4",
    volumes: ArrayLike | None = None,
    masses: ArrayLike | None = None,
    densities: ArrayLike | None = None,
    box: BoxLike = None,
    h_mode: str = "scatter",
    h_query: ArrayLike | None = None,
    normalize: bool = False,
    correction: str | None = None,
    diagnostics: bool = False,
    max_condition: float = 1e10,
    workers: int = 1,
) -> FloatArray | WithDiagnostics:
    r"""SPH gradient of particle fields at arbitrary points.

    Parameters
    ----------
    positions : array_like
        Particle positions, shape (N, D), D = 1, 2 or 3; finite.
    values : array_like
        The field at the particles, shape (N,) or (N, F) for F fields at once; finite.
    h : array_like
        Smoothing length, a scalar or one per particle, shape (N,); in [1e-100, 1e100].
    at : array_like
        Query points, shape (M, D); anywhere (on periodic axes they are wrapped into the box).
    kernel : str or Kernel, optional
        The kernel, by name or as a :class:`Kernel`; default ``"m4"``.
    volumes : array_like, optional
        Particle volumes ``V_j``, shape (N,), > 0. Give either ``volumes``, or ``masses`` with
        ``densities`` (``V_j = m_j / rho_j``).
    masses, densities : array_like, optional
        Particle masses and densities, each a scalar or shape (N,), > 0.
    box : float or sequence of float or None, optional
        Periodic box: one period for every axis, or one per axis (``None`` for an open axis).
        Particles must lie in ``[0, L)``, and ``L`` must be at least twice the support radius.
    h_mode : {"scatter", "gather", "symmetric"}, optional
        Whose smoothing length a pair uses when ``h`` is per particle: the particle's
        (``"scatter"``, default, as SPLASH and sarracen render), the query point's
        (``"gather"``) or their mean (``"symmetric"``).
    h_query : array_like, optional
        Smoothing lengths of the query points, a scalar or shape (M,), for ``"gather"`` and
        ``"symmetric"`` (required there with per-particle ``h``).
    normalize : bool, optional
        Shepard normalisation: divide by the kernel sum ``sum_j V_j W`` (default False, unlike
        sarracen).
        For gradients, the gradient of the Shepard interpolant.
    correction : {None, "bonet_lok", "linear"}, optional
        ``"bonet_lok"``: the Bonet & Lok (1999) correction; ``"linear"``: the gradient of the
        first-order reproducing-kernel interpolant. Both give the exact gradient of every linear
        field.
    diagnostics : bool, optional
        Also return a :class:`Diagnostics`: neighbour counts, kernel sums and condition numbers
        (default False).
    max_condition : float, optional
        Above this condition number of the correction matrix the Shepard result is returned
        instead (default 1e10, >= 1).
    workers : int, optional
        Threads: ``1`` (default), ``-1`` for every core. Results are bit-identical for any
        number.

    Returns
    -------
    ndarray or (ndarray, Diagnostics)
        Shape (M, D) for ``values`` of shape (N,), (M, F, D) for (N, F); with
        ``diagnostics=True`` the tuple ``(result, Diagnostics)``.

    Raises
    ------
    ValueError
        For shapes that do not match (the message names the argument and the shape it got),
        non-finite values, non-positive volumes, masses, densities or smoothing lengths, missing
        or doubled volumes, particles outside a periodic box or a box shorter than twice the
        support, an unknown ``h_mode`` or ``correction``, or ``normalize=True`` with a
        correction.
    TypeError
        For arguments of the wrong kind (strings, booleans, complex numbers) and unknown
        keyword arguments.

    See Also
    --------
    Interpolator.gradient, divergence, curl

    Notes
    -----
    .. math::

        \nabla A(\mathbf{y}) = \sum_j V_j A_j \nabla_{\mathbf{y}} W(\mathbf{y} - \mathbf{x}_j, h)

    The plain gradient does not vanish for a constant field near a free surface; Shepard
    normalisation differentiates :math:`\sum_j V_j A_j W / \sum_j V_j W`; Bonet-Lok multiplies
    the gradient of the Shepard kernel by the inverse of the gradient-correction matrix, formed
    from moments centred on the neighbours' kernel-weighted centroid.

    References
    ----------
    .. [1] J. Bonet, T.-S. L. Lok, "Variational and momentum preservation aspects of Smooth
       Particle Hydrodynamic formulations", Comput. Methods Appl. Mech. Engrg. 180, 97-115 (1999).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> x = rng.random((4000, 2))
    >>> V = np.full(4000, 1 / 4000)
    >>> A = 2 * x[:, 0] + x[:, 1]                                    # grad A = (2, 1)
    >>> at = [[0.5, 0.5], [0.0, 0.0]]                                # inside, and at a corner
    >>> np.round(sphcore.gradient(x, A, 0.03, at, volumes=V, correction="linear"), 6)
    array([[2., 1.],
           [2., 1.]])
    >>> plain = sphcore.gradient(x, A, 0.03, at, volumes=V)      # disordered particles: far off
    >>> bool(np.all(np.abs(plain - [2, 1]) > 0.2))
    True
    """
    return _interpolator(positions, h, kernel, box, h_mode, workers).gradient(
        values,
        at,
        volumes=volumes,
        masses=masses,
        densities=densities,
        h_query=h_query,
        normalize=normalize,
        correction=correction,
        diagnostics=diagnostics,
        max_condition=max_condition,
        workers=workers,
    )


@overload
def density(
    positions: ArrayLike,
    masses: ArrayLike,
    h: ArrayLike,
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    at: ArrayLike | None = None,
    h_mode: str = "scatter",
    h_query: ArrayLike | None = None,
    diagnostics: Literal[False] = False,
    workers: int = 1,
) -> FloatArray: ...


@overload
def density(
    positions: ArrayLike,
    masses: ArrayLike,
    h: ArrayLike,
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    at: ArrayLike | None = None,
    h_mode: str = "scatter",
    h_query: ArrayLike | None = None,
    diagnostics: Literal[True],
    workers: int = 1,
) -> WithDiagnostics: ...


@overload
def density(
    positions: ArrayLike,
    masses: ArrayLike,
    h: ArrayLike,
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    at: ArrayLike | None = None,
    h_mode: str = "scatter",
    h_query: ArrayLike | None = None,
    diagnostics: bool = False,
    workers: int = 1,
) -> FloatArray | WithDiagnostics: ...


def density(
    positions: ArrayLike,
    masses: ArrayLike,
    h: ArrayLike,
    *,
    kernel: KernelLike = "m4",
    box: BoxLike = None,
    at: ArrayLike | None = None,
    h_mode: str = "scatter",
    h_query: ArrayLike | None = None,
    diagnostics: bool = False,
    workers: int = 1,
) -> FloatArray | WithDiagnostics:
    r"""Summation density at the particles or at arbitrary points.

    Parameters
    ----------
    positions : array_like
        Particle positions, shape (N, D), D = 1, 2 or 3.
    masses : array_like
        Particle masses, a scalar or shape (N,), > 0.
    h : array_like
        Smoothing length, a scalar or shape (N,).
    kernel : str or Kernel, optional
        The kernel; default ``"m4"``.
    box : float or sequence of float or None, optional
        Periodic box, as in :func:`interpolate`.
    at : array_like, optional
        Query points, shape (M, D); default the particles, each counted in its own sum.
    h_mode : {"scatter", "gather", "symmetric"}, optional
        As in :func:`interpolate`.
    h_query : array_like, optional
        Smoothing lengths of the query points, as in :func:`interpolate`.
    diagnostics : bool, optional
        Also return a :class:`Diagnostics` (default False).
    workers : int, optional
        Threads: ``1`` (default), ``-1`` for every core.

    Returns
    -------
    ndarray or (ndarray, Diagnostics)
        Shape (N,) at the particles, (M,) at ``at``; with ``diagnostics=True`` the tuple
        ``(result, Diagnostics)``.

    Raises
    ------
    ValueError
        For masses, positions or smoothing lengths that are not finite, positive or of the right
        shape, and as :func:`interpolate`.
    TypeError
        For arguments of the wrong kind.

    Notes
    -----
    .. math:: \rho(\mathbf{y}) = \sum_j m_j W(\mathbf{y} - \mathbf{x}_j, h)

    Examples
    --------
    >>> side = (np.arange(10) + 0.5) / 10
    >>> x = np.stack(np.meshgrid(side, side, side, indexing="ij"), axis=-1).reshape(-1, 3)
    >>> rho = sphcore.density(x, 1e-3, 0.12, box=1.0)                # a periodic lattice of mass 1
    >>> rho.shape, bool(np.allclose(rho, 1.0, atol=1e-2))
    ((1000,), True)
    >>> np.round(sphcore.density(x, 1e-3, 0.12, at=[[5.0, 5.0, 5.0]]), 6)   # far outside: empty
    array([0.])
    """
    return _interpolator(positions, h, kernel, box, h_mode, workers).density(
        masses, at, h_query=h_query, diagnostics=diagnostics, workers=workers
    )
