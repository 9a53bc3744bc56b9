"""Vector calculus from the SPH gradient: the divergence and the curl of a vector field, as
methods of :class:`~sphcore.Interpolator` (the mixin :class:`VectorCalculus`) and as the one-call
functions :func:`divergence` and :func:`curl`."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike

from ._diagnostics import WithDiagnostics
from ._particles import BinnedParticles, build_workers
from ._validation import FloatArray, require_query_points, require_vectors

__all__ = ["VectorCalculus", "curl", "divergence"]


class VectorCalculus(BinnedParticles):
    """The divergence and the curl, traces and antisymmetric parts of :meth:`gradient`; a base
    class of :class:`~sphcore.Interpolator`, which provides that method."""

    if TYPE_CHECKING:
        # Interpolator.gradient (overloaded on `diagnostics`), on which both methods are built.
        gradient: Callable[..., FloatArray | WithDiagnostics]

    @overload
    def divergence(
        self,
        vectors: ArrayLike,
        at: ArrayLike | None = None,
        *,
        diagnostics: Literal[False] = False,
        **options: Any,
    ) -> FloatArray: ...

    @overload
    def divergence(
        self,
        vectors: ArrayLike,
        at: ArrayLike | None = None,
        *,
        diagnostics: Literal[True],
        **options: Any,
    ) -> WithDiagnostics: ...

    @overload
    def divergence(
        self,
        vectors: ArrayLike,
        at: ArrayLike | None = None,
        *,
        diagnostics: bool = False,
        **options: Any,
    ) -> FloatArray | WithDiagnostics: ...

    def divergence(
        self, vectors: ArrayLike, at: ArrayLike | None = None, **options: Any
    ) -> FloatArray | WithDiagnostics:
        r"""Divergence of a vector field at the points ``at``.

        Parameters
        ----------
        vectors : array_like
            The vector field at the particles, shape (N, D).
        at : array_like, optional
            Query points, shape (M, D); default the particles.
        **options
            The keyword options of :meth:`gradient`: ``volumes`` or ``masses`` and
            ``densities``, ``h_query``, ``normalize``, ``correction``, ``diagnostics``,
            ``max_condition``, ``workers``.

        Returns
        -------
        ndarray or (ndarray, Diagnostics)
            Shape (M,); with ``diagnostics=True`` the tuple ``(result, Diagnostics)``.

        Raises
        ------
        ValueError
            For ``vectors`` not of shape (N, D), and as :meth:`gradient`.

        Notes
        -----
        The trace of the gradient: :math:`\nabla \cdot \mathbf{A} = \sum_a \partial A_a / \partial y_a`.

        Examples
        --------
        >>> rng = np.random.default_rng(2)
        >>> x = rng.random((3000, 2))
        >>> v = np.stack([2 * x[:, 0], 3 * x[:, 1]], axis=1)            # div v = 5
        >>> interp = sphcore.Interpolator(x, h=0.04)
        >>> np.round(interp.divergence(v, [[0.5, 0.5]], volumes=np.full(3000, 1 / 3000),
        ...                            correction="linear"), 6)
        array([5.])
        """
        field = require_vectors("vectors", vectors, self.n, self.dim)
        out = self.gradient(field, at, **options)
        grads, diag = out if isinstance(out, tuple) else (out, None)
        result = np.trace(grads, axis1=1, axis2=2).copy()
        return (result, diag) if diag is not None else result

    @overload
    def curl(
        self,
        vectors: ArrayLike,
        at: ArrayLike | None = None,
        *,
        diagnostics: Literal[False] = False,
        **options: Any,
    ) -> FloatArray: ...

    @overload
    def curl(
        self,
        vectors: ArrayLike,
        at: ArrayLike | None = None,
        *,
        diagnostics: Literal[True],
        **options: Any,
    ) -> WithDiagnostics: ...

    @overload
    def curl(
        self,
        vectors: ArrayLike,
        at: ArrayLike | None = None,
        *,
        diagnostics: bool = False,
        **options: Any,
    ) -> FloatArray | WithDiagnostics: ...

    def curl(
        self, vectors: ArrayLike, at: ArrayLike | None = None, **options: Any
    ) -> FloatArray | WithDiagnostics:
        r"""Curl of a vector field at the points ``at`` (2D or 3D).

        Parameters
        ----------
        vectors : array_like
            The vector field at the particles, shape (N, D), D = 2 or 3.
        at : array_like, optional
            Query points, shape (M, D); default the particles.
        **options
            The keyword options of :meth:`gradient`.

        Returns
        -------
        ndarray or (ndarray, Diagnostics)
            Shape (M, 3) in 3D; in 2D the scalar :math:`\partial A_y/\partial x - \partial
            A_x/\partial y`, shape (M,). With ``diagnostics=True`` the tuple
            ``(result, Diagnostics)``.

        Raises
        ------
        ValueError
            In 1D, for ``vectors`` not of shape (N, D), and as :meth:`gradient`.

        Notes
        -----
        From the gradient :math:`G_{ab} = \partial A_a / \partial y_b`:
        :math:`\nabla \times \mathbf{A} = (G_{zy} - G_{yz}, G_{xz} - G_{zx}, G_{yx} - G_{xy})`.

        Examples
        --------
        >>> rng = np.random.default_rng(3)
        >>> x = rng.random((3000, 2))
        >>> v = np.stack([-x[:, 1], x[:, 0]], axis=1)                   # a rigid rotation, curl 2
        >>> interp = sphcore.Interpolator(x, h=0.04)
        >>> np.round(interp.curl(v, [[0.5, 0.5]], volumes=np.full(3000, 1 / 3000),
        ...                      correction="linear"), 6)
        array([2.])
        """
        if self.dim == 1:
            raise ValueError(
                f"`curl` needs 2 or 3 dimensions, got positions of shape {self._positions.shape}"
            )
        field = require_vectors("vectors", vectors, self.n, self.dim)
        out = self.gradient(field, at, **options)
        g, diag = out if isinstance(out, tuple) else (out, None)  # g[:, component, derivative]
        if self.dim == 2:
            result = g[:, 1, 0] - g[:, 0, 1]
        else:
            result = np.stack(
                [g[:, 2, 1] - g[:, 1, 2], g[:, 0, 2] - g[:, 2, 0], g[:, 1, 0] - g[:, 0, 1]], axis=1
            )
        return (result, diag) if diag is not None else result


@overload
def divergence(
    positions: ArrayLike,
    vectors: ArrayLike,
    h: ArrayLike,
    at: ArrayLike,
    *,
    diagnostics: Literal[False] = False,
    **options: Any,
) -> FloatArray: ...


@overload
def divergence(
    positions: ArrayLike,
    vectors: ArrayLike,
    h: ArrayLike,
    at: ArrayLike,
    *,
    diagnostics: Literal[True],
    **options: Any,
) -> WithDiagnostics: ...


@overload
def divergence(
    positions: ArrayLike,
    vectors: ArrayLike,
    h: ArrayLike,
    at: ArrayLike,
    *,
    diagnostics: bool = False,
    **options: Any,
) -> FloatArray | WithDiagnostics: ...


def divergence(
    positions: ArrayLike, vectors: ArrayLike, h: ArrayLike, at: ArrayLike, **options: Any
) -> FloatArray | WithDiagnostics:
    r"""Divergence of a vector field at arbitrary points.

    Parameters
    ----------
    positions : array_like
        Particle positions, shape (N, D).
    vectors : array_like
        The vector field at the particles, shape (N, D).
    h : array_like
        Smoothing length, a scalar or shape (N,).
    at : array_like
        Query points, shape (M, D).
    **options
        The keyword options of :func:`gradient` (``kernel``, ``box``, ``h_mode``, ``volumes``
        or ``masses`` and ``densities``, ``correction``, ``diagnostics`` and the rest).

    Returns
    -------
    ndarray or (ndarray, Diagnostics)
        Shape (M,); with ``diagnostics=True`` the tuple ``(result, Diagnostics)``.

    Raises
    ------
    ValueError
        For ``vectors`` not of shape (N, D), and as :func:`gradient`.
    TypeError
        For unknown options, and as :func:`gradient`.

    Notes
    -----
    The trace of :func:`gradient`: :math:`\nabla \cdot \mathbf{A} = \sum_a \partial A_a / \partial y_a`.

    Examples
    --------
    >>> rng = np.random.default_rng(4)
    >>> x = rng.random((3000, 2))
    >>> v = np.stack([x[:, 0], x[:, 1]], axis=1)                     # div v = 2
    >>> np.round(sphcore.divergence(x, v, 0.04, [[0.5, 0.5]], volumes=np.full(3000, 1 / 3000),
    ...                             correction="linear"), 6)
    array([2.])
    """
    from ._interpolator import Interpolator  # here: _interpolator imports this module

    construct = {key: options.pop(key) for key in ("kernel", "box", "h_mode") if key in options}
    interp = Interpolator(positions, h, **construct, workers=build_workers(options.get("workers")))
    result: FloatArray | WithDiagnostics = interp.divergence(
        vectors, require_query_points("at", at, interp.dim), **options
    )
    return result


@overload
def curl(
    positions: ArrayLike,
    vectors: ArrayLike,
    h: ArrayLike,
    at: ArrayLike,
    *,
    diagnostics: Literal[False] = False,
    **options: Any,
) -> FloatArray: ...


@overload
def curl(
    positions: ArrayLike,
    vectors: ArrayLike,
    h: ArrayLike,
    at: ArrayLike,
    *,
    diagnostics: Literal[True],
    **options: Any,
) -> WithDiagnostics: ...


@overload
def curl(
    positions: ArrayLike,
    vectors: ArrayLike,
    h: ArrayLike,
    at: ArrayLike,
    *,
    diagnostics: bool = False,
    **options: Any,
) -> FloatArray | WithDiagnostics: ...


def curl(
    positions: ArrayLike, vectors: ArrayLike, h: ArrayLike, at: ArrayLike, **options: Any
) -> FloatArray | WithDiagnostics:
    r"""Curl of a vector field at arbitrary points (2D or 3D).

    Parameters
    ----------
    positions : array_like
        Particle positions, shape (N, D), D = 2 or 3.
    vectors : array_like
        The vector field at the particles, shape (N, D).
    h : array_like
        Smoothing length, a scalar or shape (N,).
    at : array_like
        Query points, shape (M, D).
    **options
        The keyword options of :func:`gradient`.

    Returns
    -------
    ndarray or (ndarray, Diagnostics)
        Shape (M, 3) in 3D, (M,) in 2D (:math:`\partial A_y/\partial x - \partial A_x/\partial y`);
        with ``diagnostics=True`` the tuple ``(result, Diagnostics)``.

    Raises
    ------
    ValueError
        In 1D, for ``vectors`` not of shape (N, D), and as :func:`gradient`.

    Notes
    -----
    From the gradient :math:`G_{ab} = \partial A_a/\partial y_b`:
    :math:`\nabla \times \mathbf{A} = (G_{zy} - G_{yz}, G_{xz} - G_{zx}, G_{yx} - G_{xy})`.

    Examples
    --------
    >>> rng = np.random.default_rng(5)
    >>> x = rng.random((20_000, 3))
    >>> v = np.stack([-x[:, 1], x[:, 0], np.zeros(len(x))], axis=1)     # curl v = (0, 0, 2)
    >>> w = sphcore.curl(x, v, 0.08, [[0.5, 0.5, 0.5]], volumes=np.full(len(x), 1 / len(x)),
    ...                  correction="linear")
    >>> np.round(w, 6) + 0.0
    array([[0., 0., 2.]])
    """
    from ._interpolator import Interpolator  # here: _interpolator imports this module

    construct = {key: options.pop(key) for key in ("kernel", "box", "h_mode") if key in options}
    interp = Interpolator(positions, h, **construct, workers=build_workers(options.get("workers")))
    result: FloatArray | WithDiagnostics = interp.curl(
        vectors, require_query_points("at", at, interp.dim), **options
    )
    return result
