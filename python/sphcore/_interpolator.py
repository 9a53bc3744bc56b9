"""SPH summation interpolation of particle fields at arbitrary points: :class:`Interpolator`, the
particles binned once for many calls (the one-call functions of the same names build one
Interpolator per call).

The class is put together from one module per topic:

* ``_particles``: its base ``BinnedParticles``, the binning and what every method shares (the
  checks of the arguments, the units the engine computes in, the call of the engine);
* ``_interpolator`` (here): ``interpolate``, ``gradient`` and ``density``;
* ``_vector_calculus``: ``divergence`` and ``curl``, with the one-call functions;
* ``_grids``: ``to_grid`` and :func:`grid_points`, with the one-call ``to_grid``;
* ``_slices``: ``slice`` and ``line``, with the one-call functions and their points;
* ``_diagnostics``: :class:`Diagnostics`.

The one-call ``interpolate``, ``gradient`` and ``density`` are in ``_interpolation``, which also
re-exports the other functions.

For particles ``x_j`` with volumes ``V_j`` (given, or ``m_j / rho_j``) and a field ``A_j``::

    A(y)      = sum_j V_j A_j W(y - x_j, h)                       (interpolate)
    grad A(y) = sum_j V_j A_j grad_y W(y - x_j, h)                (gradient)
    rho(y)    = sum_j m_j W(y - x_j, h)                           (density)

Options:

* ``normalize=True``: Shepard normalisation, divided by ``sum_j V_j W`` (for gradients, the gradient
  of the Shepard interpolant). Where no particle contributes the result is NaN.
* ``correction="linear"``: first-order reproducing-kernel (MLS) interpolation; value and gradient
  reproduce every linear field exactly on any particle arrangement. ``correction="bonet_lok"``
  (gradients): the Bonet & Lok (1999) mixed correction, the gradient of the Shepard kernel times the
  inverse gradient-correction matrix; exact gradients of linear fields at any point. Both are
  formed from moments centred on the neighbours' kernel-weighted centroid. Where the correction
  matrix is singular (fewer than D + 1 particles in the support, or rank-deficient to rounding;
  condition ``inf``) or its condition number exceeds ``max_condition``, the Shepard value and
  gradient are returned instead (the condition number is in the diagnostics).
* ranges: ``h`` and ``h_query`` in [1e-100, 1e100], within a factor 1e50 of each other. Lengths
  are computed in units of a power of two near them, and volumes and fields are divided by powers
  of two near their largest values (exact), so nothing under- or overflows and no result depends
  on the units or on the scale of the volumes. Every input is copied before the work starts.
* smoothing lengths: one ``h`` for all, or one per particle with ``h_mode`` ``"scatter"`` (each
  particle's own ``h_j``, the default, as SPLASH and sarracen render), ``"gather"`` (the query
  point's ``h_query``) or ``"symmetric"`` (``(h_query + h_j) / 2``).
* ``box``: periodic boxes, one length per axis (``None`` for an open axis), minimum image.
  Particles must lie in ``[0, L)`` on periodic axes; a length shorter than twice the support
  radius is an error. Query points may lie anywhere (they are wrapped into the box first).
* ``diagnostics=True`` also returns a :class:`Diagnostics` (neighbour count, kernel sum and the
  correction matrix's condition number, NaN without a correction).
* ``workers``: threads, as in scipy (``1`` default, ``-1`` every core; more than the cores available
  uses them all). Results are bit-identical for any number of workers. Long calls can be
  interrupted with Ctrl-C, and stop within a fraction of a second.
"""

from __future__ import annotations

from typing import Literal, overload

import numpy as np
from numpy.typing import ArrayLike

from ._core import Correction
from ._diagnostics import Diagnostics, WithDiagnostics
from ._grids import Gridding, grid_points
from ._particles import BoxLike, KernelLike, _columns
from ._slices import Sectioning
from ._validation import (
    FloatArray,
    require_correction,
    require_fields,
    require_per_particle,
    require_positive,
)
from ._vector_calculus import VectorCalculus

__all__ = ["BoxLike", "Diagnostics", "Interpolator", "KernelLike", "WithDiagnostics", "grid_points"]


class Interpolator(VectorCalculus, Sectioning, Gridding):
    r"""Particles binned once (a uniform cell grid), then any number of summations on them.

    Parameters
    ----------
    positions : array_like
        Particle positions, shape (N, D), D = 1, 2 or 3; finite. Copied.
    h : array_like
        Smoothing length: a scalar for every particle, or one per particle, shape (N,); finite,
        in [1e-100, 1e100] and within a factor 1e50 of each other.
    kernel : str or Kernel, optional
        The kernel, by name (:func:`sphcore.kernel_names`) or as a :class:`Kernel`; default M4.
    box : float or sequence of float or None, optional
        Periodic box: one period for every axis, or one per axis (``None`` for an open axis).
        Particles must lie in ``[0, L)`` on periodic axes; default no periodic axis.
    h_mode : {"scatter", "gather", "symmetric"}, optional
        Whose smoothing length a pair uses when ``h`` is per particle: the particle's
        (``"scatter"``, default), the query point's (``"gather"``, ``h_query``) or their mean.
    workers : int, optional
        Threads for every method unless a call says otherwise: ``1`` (default), ``-1`` for every
        core, as in scipy.

    Raises
    ------
    ValueError
        For positions not of shape (N, D) or not finite, bad smoothing lengths, an unknown
        ``h_mode``, particles outside a periodic box, or a box shorter than twice the support
        radius.
    TypeError
        For arguments of the wrong kind (strings, booleans, complex numbers).

    See Also
    --------
    interpolate, gradient, density, to_grid, slice, line : the same sums in one call, binning
        included.

    Notes
    -----
    Every method sums over the particles ``j`` whose support reaches the query point
    :math:`\mathbf{y}`, with volumes :math:`V_j` (``volumes``, or ``masses / densities``):

    .. math::

        A(\mathbf{y}) = \sum_j V_j A_j W(\mathbf{y} - \mathbf{x}_j, h), \qquad
        \nabla A(\mathbf{y}) = \sum_j V_j A_j \nabla W(\mathbf{y} - \mathbf{x}_j, h).

    The methods at points take ``at`` of shape (M, D), or ``None`` for the particles
    themselves; ``to_grid``, ``slice`` and ``line`` make their points from a grid, a plane or a
    segment.
    Results are bit-identical for any number of workers. An Interpolator is immutable, and its
    methods may be called from several threads at once.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> x = rng.random((4000, 2))
    >>> interp = sphcore.Interpolator(x, h=0.03, box=1.0)
    >>> interp
    sphcore.Interpolator(n=4000, dim=2, kernel=sphcore.kernel('m4'), h_mode='scatter')
    >>> rho = interp.density(np.full(4000, 1 / 4000))           # at the particles
    >>> T = interp.interpolate(x[:, 0], [[0.5, 0.5]], masses=np.full(4000, 1 / 4000), densities=rho,
    ...                        correction="linear")
    >>> np.round(T, 6)
    array([0.5])
    """

    def __repr__(self) -> str:
        return (
            f"sphcore.Interpolator(n={self.n}, dim={self.dim}, kernel={self._kernel!r}, "
            f"h_mode={self.h_mode!r})"
        )

    # -- public methods -----------------------------------------------------------------------
    @overload
    def interpolate(
        self,
        values: ArrayLike,
        at: ArrayLike | None = None,
        *,
        volumes: ArrayLike | None = None,
        masses: ArrayLike | None = None,
        densities: ArrayLike | None = None,
        h_query: ArrayLike | None = None,
        normalize: bool = False,
        correction: str | None = None,
        diagnostics: Literal[False] = False,
        max_condition: float = 1e10,
        workers: int | None = None,
    ) -> FloatArray: ...

    @overload
    def interpolate(
        self,
        values: ArrayLike,
        at: ArrayLike | None = None,
        *,
        volumes: ArrayLike | None = None,
        masses: ArrayLike | None = None,
        densities: ArrayLike | None = None,
        h_query: ArrayLike | None = None,
        normalize: bool = False,
        correction: str | None = None,
        diagnostics: Literal[True],
        max_condition: float = 1e10,
        workers: int | None = None,
    ) -> WithDiagnostics: ...

    @overload
    def interpolate(
        self,
        values: ArrayLike,
        at: ArrayLike | None = None,
        *,
        volumes: ArrayLike | None = None,
        masses: ArrayLike | None = None,
        densities: ArrayLike | None = None,
        h_query: ArrayLike | None = None,
        normalize: bool = False,
        correction: str | None = None,
        diagnostics: bool = False,
        max_condition: float = 1e10,
        workers: int | None = None,
    ) -> FloatArray | WithDiagnostics: ...

    def interpolate(
        self,
        values: ArrayLike,
        at: ArrayLike | None = None,
        *,
        volumes: ArrayLike | None = None,
        masses: ArrayLike | None = None,
        densities: ArrayLike | None = None,
        h_query: ArrayLike | None = None,
        normalize: bool = False,
        correction: str | None = None,
        diagnostics: bool = False,
        max_condition: float = 1e10,
        workers: int | None = None,
    ) -> FloatArray | WithDiagnostics:
        r"""Field values at the points ``at``.

        Parameters
        ----------
        values : array_like
            The field at the particles, shape (N,) or (N, F) for F fields at once; finite.
        at : array_like, optional
            Query points, shape (M, D); default the particles themselves.
        volumes : array_like, optional
            Particle volumes ``V_j``, shape (N,), > 0. Give either ``volumes``, or ``masses``
            with ``densities`` (``V_j = m_j / rho_j``).
        masses, densities : array_like, optional
            Particle masses and densities, each a scalar or shape (N,), > 0.
        h_query : array_like, optional
            Smoothing lengths of the query points, a scalar or shape (M,), for
            ``h_mode="gather"`` and ``"symmetric"`` (required there when ``h`` is per particle
            and ``at`` is given; an error with ``"scatter"``).
        normalize : bool, optional
            Shepard normalisation: divide by the kernel sum ``sum_j V_j W`` (default False).
        correction : {None, "linear"}, optional
            ``"linear"``: the first-order reproducing-kernel correction, exact for linear fields.
        diagnostics : bool, optional
            Also return a :class:`Diagnostics` (default False).
        max_condition : float, optional
            Above this condition number of the correction matrix the Shepard result is returned
            instead (default 1e10; >= 1).
        workers : int, optional
            Threads for this call (default: the Interpolator's).

        Returns
        -------
        ndarray or (ndarray, Diagnostics)
            Shape (M,) for ``values`` of shape (N,), (M, F) for (N, F); with
            ``diagnostics=True`` the tuple ``(result, Diagnostics)``.

        Raises
        ------
        ValueError
            For shapes that do not match, non-finite or non-positive inputs, missing or doubled
            volumes, ``normalize=True`` with a correction, or an unknown ``correction``.
        TypeError
            For arguments of the wrong kind.

        See Also
        --------
        sphcore.interpolate : the same in one call.

        Notes
        -----
        .. math:: A(\mathbf{y}) = \sum_j V_j A_j W(\mathbf{y} - \mathbf{x}_j, h)

        Shepard: divided by :math:`\sum_j V_j W`. Where no particle contributes, Shepard and
        corrected values are NaN.

        Examples
        --------
        >>> x = (np.arange(100)[:, None] + 0.5) / 100               # a 1D lattice
        >>> interp = sphcore.Interpolator(x, h=0.012)
        >>> V = np.full(100, 0.01)
        >>> A = np.stack([np.ones(100), 2 * x[:, 0]], axis=1)        # two fields
        >>> np.round(interp.interpolate(A, [[0.5], [0.999]], volumes=V), 2)   # 0.999: an edge
        array([[1.  , 1.  ],
               [0.56, 1.11]])
        >>> np.round(interp.interpolate(A, [[0.999]], volumes=V, correction="linear"), 4)
        array([[1.   , 1.998]])
        """
        fields = require_fields("values", values, self.n)
        kind = require_correction(correction, (None, "linear"))
        volume = self._volumes(volumes, masses, densities)
        vals, _, diag = self._evaluate(
            _columns(fields),
            volume,
            at,
            h_query,
            correction=kind,
            normalize=normalize,
            values=True,
            gradients=False,
            diagnostics=diagnostics,
            max_condition=max_condition,
            workers=workers,
        )
        result = vals[:, 0] if fields.ndim == 1 else vals
        return (result, diag) if diag is not None else result

    @overload
    def gradient(
        self,
        values: ArrayLike,
        at: ArrayLike | None = None,
        *,
        volumes: ArrayLike | None = None,
        masses: ArrayLike | None = None,
        densities: ArrayLike | None = None,
        h_query: ArrayLike | None = None,
        normalize: bool = False,
        correction: str | None = None,
        diagnostics: Literal[False] = False,
        max_condition: float = 1e10,
        workers: int | None = None,
    ) -> FloatArray: ...

    @overload
    def gradient(
        self,
        values: ArrayLike,
        at: ArrayLike | None = None,
        *,
        volumes: ArrayLike | None = None,
        masses: ArrayLike | None = None,
        densities: ArrayLike | None = None,
        h_query: ArrayLike | None = None,
        normalize: bool = False,
        correction: str | None = None,
        diagnostics: Literal[True],
        max_condition: float = 1e10,
        workers: int | None = None,
    ) -> WithDiagnostics: ...

    @overload
    def gradient(
        self,
        values: ArrayLike,
        at: ArrayLike | None = None,
        *,
        volumes: ArrayLike | None = None,
        masses: ArrayLike | None = None,
        densities: ArrayLike | None = None,
        h_query: ArrayLike | None = None,
        normalize: bool = False,
        correction: str | None = None,
        diagnostics: bool = False,
        max_condition: float = 1e10,
        workers: int | None = None,
    ) -> FloatArray | WithDiagnostics: ...

    def gradient(
        self,
        values: ArrayLike,
        at: ArrayLike | None = None,
        *,
        volumes: ArrayLike | None = None,
        masses: ArrayLike | None = None,
        densities: ArrayLike | None = None,
        h_query: ArrayLike | None = None,
        normalize: bool = False,
        correction: str | None = None,
        diagnostics: bool = False,
        max_condition: float = 1e10,
        workers: int | None = None,
    ) -> FloatArray | WithDiagnostics:
        r"""Gradients of a field at the points ``at``.

        Parameters
        ----------
        values : array_like
            The field at the particles, shape (N,) or (N, F); finite.
        at : array_like, optional
            Query points, shape (M, D); default the particles themselves.
        volumes : array_like, optional
            Particle volumes ``V_j``, shape (N,), > 0. Give either ``volumes``, or ``masses``
            with ``densities`` (``V_j = m_j / rho_j``).
        masses, densities : array_like, optional
            Particle masses and densities, each a scalar or shape (N,), > 0.
        h_query : array_like, optional
            Smoothing lengths of the query points, a scalar or shape (M,), for
            ``h_mode="gather"`` and ``"symmetric"`` (required there when ``h`` is per particle
            and ``at`` is given; an error with ``"scatter"``).
        normalize : bool, optional
            Shepard normalisation: divide by the kernel sum ``sum_j V_j W`` (default False).
            For gradients, the gradient of the Shepard interpolant.
        correction : {None, "bonet_lok", "linear"}, optional
            ``"bonet_lok"``: the Bonet & Lok gradient correction; ``"linear"``: the gradient of
            the first-order reproducing-kernel interpolant. Both are exact for linear fields.
        diagnostics : bool, optional
            Also return a :class:`Diagnostics` (default False).
        max_condition : float, optional
            Above this condition number of the correction matrix the Shepard result is returned
            instead (default 1e10; >= 1).
        workers : int, optional
            Threads for this call (default: the Interpolator's).

        Returns
        -------
        ndarray or (ndarray, Diagnostics)
            Shape (M, D) for ``values`` of shape (N,), (M, F, D) for (N, F); with
            ``diagnostics=True`` the tuple ``(result, Diagnostics)``.

        Raises
        ------
        ValueError
            For shapes that do not match, non-finite or non-positive inputs, missing or doubled
            volumes, ``normalize=True`` with a correction, or an unknown ``correction``.
        TypeError
            For arguments of the wrong kind.

        See Also
        --------
        sphcore.gradient : the same in one call.

        Notes
        -----
        .. math:: \nabla A(\mathbf{y}) = \sum_j V_j A_j \nabla_{\mathbf{y}} W(\mathbf{y} - \mathbf{x}_j, h)

        Bonet-Lok multiplies the gradient of the Shepard kernel by the inverse of
        :math:`\mathbf{L} = \sum_j V_j (\mathbf{x}_j - \bar{\mathbf{x}}) \otimes \nabla \tilde W_j`,
        with moments centred on the neighbours' kernel-weighted centroid
        :math:`\bar{\mathbf{x}}`. Where the correction matrix is singular or its condition
        number exceeds ``max_condition``, the Shepard gradient is returned.

        References
        ----------
        .. [1] J. Bonet, T.-S. L. Lok, "Variational and momentum preservation aspects of Smooth
           Particle Hydrodynamic formulations", Comput. Methods Appl. Mech. Engrg. 180, 97-115
           (1999).

        Examples
        --------
        >>> rng = np.random.default_rng(1)
        >>> x = rng.random((3000, 2))
        >>> interp = sphcore.Interpolator(x, h=0.04)
        >>> A = 3 * x[:, 0] - x[:, 1]                                  # a linear field
        >>> V = np.full(3000, 1 / 3000)
        >>> g = interp.gradient(A, [[0.5, 0.5], [0.01, 0.5]], volumes=V, correction="bonet_lok")
        >>> np.round(g, 6)
        array([[ 3., -1.],
               [ 3., -1.]])
        """
        fields = require_fields("values", values, self.n)
        kind = require_correction(correction)
        volume = self._volumes(volumes, masses, densities)
        _, grads, diag = self._evaluate(
            _columns(fields),
            volume,
            at,
            h_query,
            correction=kind,
            normalize=normalize,
            values=False,
            gradients=True,
            diagnostics=diagnostics,
            max_condition=max_condition,
            workers=workers,
        )
        result = grads[:, 0, :] if fields.ndim == 1 else grads
        return (result, diag) if diag is not None else result

    @overload
    def density(
        self,
        masses: ArrayLike,
        at: ArrayLike | None = None,
        *,
        h_query: ArrayLike | None = None,
        diagnostics: Literal[False] = False,
        workers: int | None = None,
    ) -> FloatArray: ...

    @overload
    def density(
        self,
        masses: ArrayLike,
        at: ArrayLike | None = None,
        *,
        h_query: ArrayLike | None = None,
        diagnostics: Literal[True],
        workers: int | None = None,
    ) -> WithDiagnostics: ...

    @overload
    def density(
        self,
        masses: ArrayLike,
        at: ArrayLike | None = None,
        *,
        h_query: ArrayLike | None = None,
        diagnostics: bool = False,
        workers: int | None = None,
    ) -> FloatArray | WithDiagnostics: ...

    def density(
        self,
        masses: ArrayLike,
        at: ArrayLike | None = None,
        *,
        h_query: ArrayLike | None = None,
        diagnostics: bool = False,
        workers: int | None = None,
    ) -> FloatArray | WithDiagnostics:
        r"""Summation density at the particles or at the points ``at``.

        Parameters
        ----------
        masses : array_like
            Particle masses, a scalar or shape (N,), > 0.
        at : array_like, optional
            Query points, shape (M, D); default the particles, each included in its own sum.
        h_query : array_like, optional
            Smoothing lengths of the query points (``h_mode`` "gather" or "symmetric").
        diagnostics : bool, optional
            Also return a :class:`Diagnostics` (default False).
        workers : int, optional
            Threads for this call (default: the Interpolator's).

        Returns
        -------
        ndarray or (ndarray, Diagnostics)
            Shape (N,) at the particles or (M,) at ``at``; with ``diagnostics=True`` the tuple
            ``(result, Diagnostics)``.

        Raises
        ------
        ValueError
            For masses that are not finite and > 0 or not of shape (N,), or bad query points.

        Notes
        -----
        .. math:: \rho(\mathbf{y}) = \sum_j m_j W(\mathbf{y} - \mathbf{x}_j, h)

        Examples
        --------
        >>> side = (np.arange(20) + 0.5) / 20
        >>> x = np.stack(np.meshgrid(side, side, indexing="ij"), axis=-1).reshape(-1, 2)
        >>> rho = sphcore.Interpolator(x, h=0.06, box=1.0).density(np.full(400, 1 / 400))
        >>> bool(np.allclose(rho, 1.0, atol=1e-3))                   # a periodic lattice
        True
        """
        m = require_positive("masses", require_per_particle("masses", masses, self.n))
        vals, _, diag = self._evaluate(
            np.ones((self.n, 1)),
            np.ascontiguousarray(m),
            at,
            h_query,
            correction=Correction.none,
            normalize=False,
            values=True,
            gradients=False,
            diagnostics=diagnostics,
            max_condition=1e10,
            workers=workers,
        )
        return (vals[:, 0], diag) if diag is not None else vals[:, 0]
