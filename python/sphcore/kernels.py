"""SPH kernels: ``W(x, h) = sigma_D / h^D * f(|x| / h)`` with support ``|x| <= radius * h``.

Every kernel is exactly normalised in 1, 2 and 3 dimensions (``sigma(dim)`` is derived in closed
form or by quadrature, never typed in) and offers its shape ``f`` with the analytic derivatives
``df``, ``d2f`` and the dimensional ``W``, ``dWdr``, ``d2Wdr2``, ``dWdh``, ``laplacianW`` and
``gradW``, vectorised over NumPy arrays.

The dimensional functions accept smoothing lengths ``h`` in [``H_MIN``, ``H_MAX``] = [1e-100, 1e100]
(a ``ValueError`` names ``h`` otherwise): there ``W ~ sigma_D f / h^D`` of every kernel at its
default parameters is an ordinary double (|W| <= 1e300 sigma_D f in 3D). They are exactly 0 beyond
the support. A derivative, which scales as ``h^-(D+k)``, can exceed the largest double near
``h = H_MIN`` (and so can W for a very peaked kernel); it is then returned as +-inf, never NaN.
"""

from __future__ import annotations

import numbers
from typing import Any, Callable, Union

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._catalogue import KernelSpec, _check_params, _resolve, kernel_catalogue, kernel_names
from ._validation import (
    H_MAX,
    H_MIN,
    FloatArray,
    as_float_array,
    broadcast,
    require_dim,
    require_h_range,
    require_nonnegative,
    require_points,
    require_positive,
)

__all__ = ["H_MAX", "H_MIN", "Kernel", "KernelSpec", "kernel", "kernel_catalogue", "kernel_names"]

ArrayOrFloat = Union[FloatArray, float]


def _require_h(value: ArrayLike) -> FloatArray:
    """h in the accepted range [H_MIN, H_MAX] (the interpolation's too): W of every kernel at its
    default parameters stays an ordinary double there."""
    return require_h_range("h", require_positive("h", as_float_array("h", value)))


def _scalar_or_array(result: FloatArray, like: FloatArray) -> ArrayOrFloat:
    return float(result) if like.ndim == 0 else result


class Kernel:
    r"""One SPH kernel with fixed parameters. Build it with :func:`sphcore.kernel`.

    Parameters
    ----------
    name : str
        A canonical name or an alias (see :func:`kernel_names`).
    **params : float or bool
        The kernel's parameters (``eps`` for the Lorentzians, ``alpha`` and ``squared`` for
        ``exponential``); defaults fill in the rest.

    Raises
    ------
    ValueError
        For an unknown name, or a parameter out of its range (``eps`` and ``alpha`` in
        [1e-50, 1e50]).
    TypeError
        For a name that is not a string, an unknown parameter, or a parameter of the wrong kind.

    See Also
    --------
    kernel : the usual way to build one (also accepts a Kernel).

    Notes
    -----
    Every kernel follows one convention:

    .. math::

        W(\mathbf{x}, h) = \frac{\sigma_D}{h^D} f(q), \quad q = \frac{|\mathbf{x}|}{h},
        \quad W = 0 \text{ for } q > R,

    with ``R`` the :attr:`radius` and :math:`\sigma_D` (:meth:`sigma`) such that
    :math:`\int W \, dV = 1` in D = 1, 2, 3 dimensions, derived in closed form or by
    quadrature. Shapes: ``q`` and ``r`` are arrays of any shape (or floats) and ``h``
    broadcasts against ``r``; scalars in give floats out. ``gradW(dx, h)`` takes ``dx`` of
    shape (N, D) and ``h`` a scalar or shape (N,). The dimensional functions accept ``h`` in
    [1e-100, 1e100] and are exactly 0 beyond the support; a value that truly exceeds the
    largest double is returned as +-inf, never NaN.

    Kernels are immutable and safe to share between threads; they compare equal when their
    names and parameters are equal.

    Examples
    --------
    >>> k = sphcore.kernel("m4")
    >>> k
    sphcore.kernel('m4')
    >>> k.radius, round(k.sigma(3) * np.pi, 12)
    (2.0, 1.0)
    >>> sphcore.Kernel("W_eps", eps=0.05) == sphcore.kernel("lorentzian", eps=0.05)
    True
    """

    __slots__ = ("_compiled", "_spec")

    def __init__(self, name: str, **params: Any) -> None:
        spec = _resolve(name)
        self._spec = spec
        self._compiled = _core.Kernel(spec.name, _check_params(spec, params))

    def _engine_kernel(self) -> _core.Kernel:
        """The compiled kernel, for sphcore's own engines (such as :class:`Interpolator`).

        Package-internal, not public API: its type is the compiled module's and may change in any
        release. Kernels are immutable, so the one object is shared, not copied.
        """
        return self._compiled

    # -- identity ---------------------------------------------------------------------------
    @property
    def name(self) -> str:
        """The canonical name (aliases resolve to it).

        Examples
        --------
        >>> sphcore.kernel("W1").name
        'cubic_spline_liu'
        """
        return self._spec.name

    @property
    def radius(self) -> float:
        """Support radius in units of h: W = 0 for ``|x| > radius * h``.

        Examples
        --------
        >>> sphcore.kernel("m5").radius
        2.5
        """
        return float(self._compiled.radius)

    @property
    def knots(self) -> tuple[float, ...]:
        """Breakpoints of the piecewise definition of f in q, from 0 to radius inclusive.

        Examples
        --------
        >>> sphcore.kernel("m5").knots
        (0.0, 0.5, 1.5, 2.5)
        """
        return tuple(self._compiled.knots)

    @property
    def params(self) -> dict[str, float | bool]:
        """The kernel's parameters, defaults filled in.

        Examples
        --------
        >>> sphcore.kernel("exponential", alpha=0.2).params
        {'alpha': 0.2, 'squared': False}
        """
        raw = self._compiled.params
        return {p.name: (bool(raw[p.name]) if p.is_flag else float(raw[p.name])) for p in self._spec.params}

    @property
    def summary(self) -> str:
        """A one-line description of the kernel.

        Examples
        --------
        >>> sphcore.kernel("m6").summary
        'Schoenberg quintic B-spline M6, R = 3'
        """
        return self._spec.summary

    def __repr__(self) -> str:
        args = "".join(f", {key}={value!r}" for key, value in self.params.items())
        return f"sphcore.kernel({self.name!r}{args})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Kernel) and (self.name, self.params) == (other.name, other.params)

    def __hash__(self) -> int:
        return hash((self.name, tuple(self.params.items())))

    # -- shape function ---------------------------------------------------------------------
    def sigma(self, dim: int) -> float:
        r"""Normalisation sigma_D, so that the integral of W over R^D is 1.

        Parameters
        ----------
        dim : int
            The dimension D, 1, 2 or 3.

        Returns
        -------
        float
            :math:`\sigma_D`.

        Raises
        ------
        ValueError
            If ``dim`` is not 1, 2 or 3.
        TypeError
            If ``dim`` is not an integer.

        Notes
        -----
        .. math::

            \sigma_D = \Big( S_D \int_0^R f(q) \, q^{D-1} \, dq \Big)^{-1},
            \qquad S_1 = 2, \ S_2 = 2\pi, \ S_3 = 4\pi,

        in closed form where one exists, otherwise by Gauss-Legendre quadrature on the kernel's
        pieces, computed once when the kernel is built.

        Examples
        --------
        >>> k = sphcore.kernel("m4")
        >>> [round(k.sigma(d), 12) for d in (1, 2, 3)]    # 2/3, 10/(7 pi), 1/pi
        [0.666666666667, 0.454728408834, 0.318309886184]
        """
        return float(self._compiled.sigma(require_dim(dim)))

    def radial_moment(self, power: float, dim: int = 3) -> float:
        r"""The integral of f(q) q^power over [0, radius].

        Parameters
        ----------
        power : float
            The power of q, > -1.
        dim : int, optional
            Which form of f (only the Wendland kernels differ between 1D and 2D/3D); default 3.

        Returns
        -------
        float
            :math:`\int_0^R f(q) \, q^{p} \, dq`, without :math:`\sigma_D`.

        Raises
        ------
        ValueError
            If ``power`` is not a real number > -1, or ``dim`` is not 1, 2 or 3.

        Notes
        -----
        Gauss-Legendre quadrature on the kernel's pieces, exact for polynomial pieces.

        Examples
        --------
        >>> k = sphcore.kernel("m4")
        >>> round(k.radial_moment(2) * 4 * np.pi * k.sigma(3), 12)   # the 3D normalisation
        1.0
        """
        if isinstance(power, bool) or not isinstance(power, numbers.Real) or not power > -1:
            raise ValueError(f"`power` must be a real number > -1, got {power!r}")
        return float(self._compiled.radial_moment(float(power), require_dim(dim)))

    def moment(self, order: float, dim: int) -> float:
        r"""The radial moment of W in units of h: the integral of ``|x|^order W(x, h=1)`` over R^dim.

        Parameters
        ----------
        order : float
            The power of :math:`|\mathbf{x}|`, > -dim.
        dim : int
            The dimension D, 1, 2 or 3.

        Returns
        -------
        float
            :math:`\int_{\mathbb{R}^D} |\mathbf{x}|^{k} W(\mathbf{x}, 1) \, dV`.

        Raises
        ------
        ValueError
            If ``order`` is not a real number > -dim, or ``dim`` is not 1, 2 or 3.

        Notes
        -----
        ``moment(0, dim)`` is 1 (the normalisation); ``moment(2, dim) / dim`` is the variance
        per axis. A positive kernel has a positive second moment, so no positive kernel gives
        O(h^4) accuracy by symmetry alone.

        Examples
        --------
        >>> k = sphcore.kernel("m4")
        >>> round(k.moment(0, 3), 12), round(k.moment(2, 3), 12)
        (1.0, 0.9)
        """
        dim = require_dim(dim)
        if isinstance(order, bool) or not isinstance(order, numbers.Real) or not order > -dim:
            raise ValueError(f"`order` must be a real number > -dim = {-dim}, got {order!r}")
        # sigma_D is applied inside the quadrature: for a narrow kernel radial_moment (~ width^(order
        # + D)) can underflow although the moment (~ width^order) does not.
        return float(self._compiled.moment(float(order), dim))

    def _shape(self, method: Callable[[FloatArray, int], FloatArray], q: ArrayLike, dim: int) -> ArrayOrFloat:
        dim = require_dim(dim)
        values = require_nonnegative("q", as_float_array("q", q))
        return _scalar_or_array(method(values, dim), values)

    def f(self, q: ArrayLike, dim: int = 3) -> ArrayOrFloat:
        """Shape function f(q), without sigma_D: W = sigma_D / h^D f(r / h).

        Parameters
        ----------
        q : array_like
            r / h, >= 0, any shape.
        dim : int, optional
            Which form of f: only the Wendland kernels depend on it (1D against 2D/3D forms);
            default 3.

        Returns
        -------
        float or ndarray
            f(q), 0 beyond the radius; a float for a scalar ``q``, else an array of its shape.

        Raises
        ------
        ValueError
            If ``q`` is negative or NaN, or ``dim`` is not 1, 2 or 3.
        TypeError
            If ``q`` is not numeric.

        Examples
        --------
        >>> sphcore.kernel("m4").f([0.0, 1.0, 2.0, 3.0])
        array([1.  , 0.25, 0.  , 0.  ])
        >>> w = sphcore.kernel("lorentzian", eps=0.1)
        >>> round(w.f(w.radius) / w.f(0.0), 6)     # eps^2 / (1 + eps^2): no zero at the edge
        0.009901
        """
        return self._shape(self._compiled.f, q, dim)

    def df(self, q: ArrayLike, dim: int = 3) -> ArrayOrFloat:
        """df/dq, analytic.

        Parameters
        ----------
        q : array_like
            r / h, >= 0, any shape.
        dim : int, optional
            Which form of f (see :meth:`f`); default 3.

        Returns
        -------
        float or ndarray
            df/dq: right-sided at q = 0, the left piece at a knot and at the edge, 0 beyond.

        Raises
        ------
        ValueError
            If ``q`` is negative or NaN, or ``dim`` is not 1, 2 or 3.

        Examples
        --------
        >>> sphcore.kernel("m4").df([0.0, 1.0, 1.5])
        array([ 0.    , -0.75  , -0.1875])
        """
        return self._shape(self._compiled.df, q, dim)

    def d2f(self, q: ArrayLike, dim: int = 3) -> ArrayOrFloat:
        """d2f/dq2, analytic.

        Parameters
        ----------
        q : array_like
            r / h, >= 0, any shape.
        dim : int, optional
            Which form of f (see :meth:`f`); default 3.

        Returns
        -------
        float or ndarray
            d2f/dq2: right-sided at q = 0, the left piece at a knot and at the edge, 0 beyond.

        Raises
        ------
        ValueError
            If ``q`` is negative or NaN, or ``dim`` is not 1, 2 or 3.

        Examples
        --------
        >>> sphcore.kernel("m4").d2f([0.0, 0.5, 1.5])
        array([-3.  , -0.75,  0.75])
        """
        return self._shape(self._compiled.d2f, q, dim)

    # -- dimensional kernel -----------------------------------------------------------------
    def _radial(
        self,
        method: Callable[[FloatArray, FloatArray, int], FloatArray],
        r: ArrayLike,
        h: ArrayLike,
        dim: int,
        name: str = "r",
    ) -> ArrayOrFloat:
        dim = require_dim(dim)
        rr = require_nonnegative(name, as_float_array(name, r))
        hh = _require_h(h)
        rb, hb = broadcast((name, "h"), rr, hh)
        return _scalar_or_array(method(rb, hb, dim), rb)

    def W(self, r: ArrayLike, h: ArrayLike, dim: int) -> ArrayOrFloat:
        r"""The kernel W(r, h) in ``dim`` dimensions.

        Parameters
        ----------
        r : array_like
            Distances, >= 0, any shape.
        h : array_like
            Smoothing lengths in [1e-100, 1e100], broadcast against ``r``.
        dim : int
            The dimension D, 1, 2 or 3.

        Returns
        -------
        float or ndarray
            W(r, h), 0 for r > radius * h; a float when ``r`` and ``h`` are scalars.

        Raises
        ------
        ValueError
            If ``r`` is negative or NaN, ``h`` is not finite and in [1e-100, 1e100], the shapes
            do not broadcast, or ``dim`` is not 1, 2 or 3.
        TypeError
            If an argument is not numeric.

        Notes
        -----
        .. math:: W(r, h) = \frac{\sigma_D}{h^D} f(r / h)

        Examples
        --------
        >>> k = sphcore.kernel("m4")
        >>> np.round(k.W([0.0, 1.0, 2.5], h=1.0, dim=3) * np.pi, 12)    # 1, 1/4, 0 times 1/pi
        array([1.  , 0.25, 0.  ])
        >>> round(k.W(0.0, 0.5, 3) / k.W(0.0, 1.0, 3), 12)             # scales as h^-D
        8.0
        """
        return self._radial(self._compiled.W, r, h, dim)

    def dWdr(self, r: ArrayLike, h: ArrayLike, dim: int) -> ArrayOrFloat:
        r"""The radial derivative dW/dr.

        Parameters
        ----------
        r : array_like
            Distances, >= 0, any shape.
        h : array_like
            Smoothing lengths in [1e-100, 1e100], broadcast against ``r``.
        dim : int
            The dimension D, 1, 2 or 3.

        Returns
        -------
        float or ndarray
            dW/dr, 0 for r > radius * h; a float when ``r`` and ``h`` are scalars.

        Raises
        ------
        ValueError
            If ``r`` is negative or NaN, ``h`` is not finite and in [1e-100, 1e100], the shapes
            do not broadcast, or ``dim`` is not 1, 2 or 3.
        TypeError
            If an argument is not numeric.

        Notes
        -----
        .. math:: \frac{\partial W}{\partial r} = \frac{\sigma_D}{h^{D+1}} f'(r / h)

        Examples
        --------
        >>> round(sphcore.kernel("m4").dWdr(1.0, 1.0, 3) * np.pi, 12)    # f'(1) = -3/4
        -0.75
        """
        return self._radial(self._compiled.dWdr, r, h, dim)

    def d2Wdr2(self, r: ArrayLike, h: ArrayLike, dim: int) -> ArrayOrFloat:
        r"""The second radial derivative d2W/dr2.

        Parameters
        ----------
        r : array_like
            Distances, >= 0, any shape.
        h : array_like
            Smoothing lengths in [1e-100, 1e100], broadcast against ``r``.
        dim : int
            The dimension D, 1, 2 or 3.

        Returns
        -------
        float or ndarray
            d2W/dr2, 0 for r > radius * h; a float when ``r`` and ``h`` are scalars.

        Raises
        ------
        ValueError
            If ``r`` is negative or NaN, ``h`` is not finite and in [1e-100, 1e100], the shapes
            do not broadcast, or ``dim`` is not 1, 2 or 3.
        TypeError
            If an argument is not numeric.

        Notes
        -----
        .. math:: \frac{\partial^2 W}{\partial r^2} = \frac{\sigma_D}{h^{D+2}} f''(r / h)

        Examples
        --------
        >>> round(sphcore.kernel("m4").d2Wdr2(1.0, 1.0, 3) * np.pi, 12)  # f''(1) = 3/2
        1.5
        """
        return self._radial(self._compiled.d2Wdr2, r, h, dim)

    def dWdh(self, r: ArrayLike, h: ArrayLike, dim: int) -> ArrayOrFloat:
        r"""The derivative with respect to the smoothing length, dW/dh.

        Parameters
        ----------
        r : array_like
            Distances, >= 0, any shape.
        h : array_like
            Smoothing lengths in [1e-100, 1e100], broadcast against ``r``.
        dim : int
            The dimension D, 1, 2 or 3.

        Returns
        -------
        float or ndarray
            dW/dh, 0 for r > radius * h; a float when ``r`` and ``h`` are scalars.

        Raises
        ------
        ValueError
            If ``r`` is negative or NaN, ``h`` is not finite and in [1e-100, 1e100], the shapes
            do not broadcast, or ``dim`` is not 1, 2 or 3.
        TypeError
            If an argument is not numeric.

        Notes
        -----
        .. math::

            \frac{\partial W}{\partial h} = -\frac{\sigma_D}{h^{D+1}}
            \big( D f(q) + q f'(q) \big), \quad q = r / h

        Examples
        --------
        >>> round(sphcore.kernel("m4").dWdh(0.0, 1.0, 3) * np.pi, 12)    # -D f(0)
        -3.0
        """
        return self._radial(self._compiled.dWdh, r, h, dim)

    def laplacianW(self, r: ArrayLike, h: ArrayLike, dim: int) -> ArrayOrFloat:
        r"""The Laplacian of W in ``dim`` dimensions.

        Parameters
        ----------
        r : array_like
            Distances, >= 0, any shape.
        h : array_like
            Smoothing lengths in [1e-100, 1e100], broadcast against ``r``.
        dim : int
            The dimension D, 1, 2 or 3.

        Returns
        -------
        float or ndarray
            The Laplacian, 0 for r > radius * h; a float when ``r`` and ``h`` are scalars.

        Raises
        ------
        ValueError
            If ``r`` is negative or NaN, ``h`` is not finite and in [1e-100, 1e100], the shapes
            do not broadcast, or ``dim`` is not 1, 2 or 3.
        TypeError
            If an argument is not numeric.

        Notes
        -----
        .. math::

            \nabla^2 W = \frac{\sigma_D}{h^{D+2}} \Big( f''(q) + (D - 1) \frac{f'(q)}{q} \Big),

        and :math:`D f''(0)` at r = 0 (-inf for a kernel with a cusp there, D > 1).

        Examples
        --------
        >>> round(sphcore.kernel("m4").laplacianW(0.0, 1.0, 3) * np.pi, 12)   # 3 f''(0)
        -9.0
        """
        return self._radial(self._compiled.laplacianW, r, h, dim)

    def column(self, s: ArrayLike, h: ArrayLike, dim: int = 3) -> ArrayOrFloat:
        r"""The column integral of W: W integrated along a line passing at distance ``s``.

        This is what a particle adds to a projected image (per unit of its :math:`V_j A_j`):
        the integral of W through the ``dim``-dimensional kernel along a straight line whose
        closest approach to the kernel's centre is ``s``.

        Parameters
        ----------
        s : array_like
            Distances of the line from the centre, >= 0, any shape.
        h : array_like
            Smoothing lengths in [1e-100, 1e100], broadcast against ``s``.
        dim : int, optional
            The dimension of the kernel integrated, 2 or 3 (default 3: projections of 3-D
            data onto a plane).

        Returns
        -------
        float or ndarray
            The column integral, in units of 1 / length^(dim - 1); 0 for s > radius * h;
            a float when ``s`` and ``h`` are scalars.

        Raises
        ------
        ValueError
            If ``s`` is negative or not finite, ``h`` is not finite and in [1e-100, 1e100], the
            shapes do not broadcast, or ``dim`` is not 2 or 3.
        TypeError
            If an argument is not numeric.

        Notes
        -----
        .. math::

            F(s, h) = \int_{-\infty}^{\infty} W\big(\sqrt{s^2 + t^2}, h\big)\, dt
            = \frac{\sigma_D}{h^{D-1}}\, g(s / h), \qquad
            g(u) = 2 \int_0^{\sqrt{R^2 - u^2}} f\big(\sqrt{u^2 + t^2}\big)\, dt

        g is computed from the kernel's own f, for every kernel alike, by Gauss-Legendre
        quadrature on the pieces the line cuts through the kernel's quadrature panels (a
        piecewise polynomial kernel's pieces whole; the edge jump of W_eps is included), graded
        towards t = 0 when the line passes close to the centre. The result is accurate to about
        1e-14 of the central column F(0, h); over the plane it integrates to 1 (to 1e-14 for the
        piecewise polynomial kernels).

        Examples
        --------
        >>> k = sphcore.kernel("m4")
        >>> round(k.column(0.0, 1.0) * np.pi, 12)        # 2 int_0^2 f(t) dt = 3/2, sigma_3 = 1/pi
        1.5
        >>> round(k.column(0.0, 0.5) / k.column(0.0, 1.0), 12)   # scales as h^-(D-1)
        4.0
        >>> float(k.column(2.5, 1.0))
        0.0
        """
        dim = require_dim(dim)
        if dim == 1:
            raise ValueError("`dim` must be 2 or 3 for a column integral, got 1")
        return self._radial(self._compiled.column, s, h, dim, name="s")

    def gradW(self, dx: ArrayLike, h: ArrayLike) -> FloatArray:
        r"""Gradient of W with respect to ``dx``, in the dimension of ``dx``.

        Parameters
        ----------
        dx : array_like
            Separations, shape (N, D), D = 1, 2 or 3.
        h : array_like
            Smoothing length: a scalar, or one per row, shape (N,).

        Returns
        -------
        ndarray
            Shape (N, D): :math:`\partial W/\partial r \; \mathbf{dx} / |\mathbf{dx}|`, 0 at
            dx = 0 and beyond the support.

        Raises
        ------
        ValueError
            If ``dx`` does not have shape (N, D) with D in 1..3 or is not finite, or ``h`` has
            another shape or is out of [1e-100, 1e100].

        Examples
        --------
        >>> k = sphcore.kernel("m4")
        >>> g = k.gradW([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]], h=1.0)
        >>> g.shape
        (2, 3)
        >>> bool(np.isclose(g[0, 0], k.dWdr(0.5, 1.0, 3))), g[1].tolist()
        (True, [0.0, 0.0, 0.0])
        """
        points = require_points("dx", dx)
        hh = _require_h(h)
        if hh.ndim > 1 or (hh.ndim == 1 and hh.shape[0] != points.shape[0]):
            raise ValueError(f"`h` must be a scalar or have shape ({points.shape[0]},), got {hh.shape}")
        hb = np.asarray(np.broadcast_to(hh, (points.shape[0],)), order="C")
        result: FloatArray = self._compiled.gradW(points, hb)
        return result


def kernel(name: str | Kernel, **params: Any) -> Kernel:
    """The kernel called ``name`` (a canonical name or an alias) with the given parameters.

    Parameters
    ----------
    name : str or Kernel
        A name from :func:`kernel_names` or one of the aliases in :func:`kernel_catalogue`
        (``"W1"``, ``"W_eps"``, ``"cubic"``, ...). A :class:`Kernel` is returned as it is.
    **params : float or bool
        The kernel's parameters: ``eps`` (``lorentzian``, ``lorentzian_smooth``; default 0.1),
        ``alpha`` and ``squared`` (``exponential``; defaults 0.3 and False).

    Returns
    -------
    Kernel
        The kernel, immutable.

    Raises
    ------
    ValueError
        For an unknown name, or a parameter out of its range.
    TypeError
        For a name that is neither a string nor a Kernel, an unknown parameter, a parameter of
        the wrong kind, or parameters given with a Kernel.

    Notes
    -----
    The kernels, their formulas and normalisations are listed in the documentation's kernel
    catalogue and by ``sphcore kernels``.

    References
    ----------
    .. [1] D. Yuan, H. Fu, J. Yu, "An Infinity Differentiable Weight Function for Smoothed
       Particle Hydrodynamics Approaches", International Journal of Engineering Research and
       Development 7(3), 93-97 (May 2013): the kernels W1, W2, W3 and W_eps.
    .. [2] W. Dehnen, H. Aly, "Improving convergence in smoothed particle hydrodynamics
       simulations without pairing instability", MNRAS 425, 1068-1082 (2012): the Wendland
       kernels.

    Examples
    --------
    >>> sphcore.kernel("W_eps", eps=0.05)
    sphcore.kernel('lorentzian', eps=0.05)
    >>> sphcore.kernel("cubic")
    sphcore.kernel('m4')
    >>> sphcore.kernel("m4", eps=0.1)
    Traceback (most recent call last):
        ...
    TypeError: kernel 'm4' takes no parameter 'eps' (its parameters: none)
    """
    if isinstance(name, Kernel):
        if params:
            raise TypeError("parameters cannot be given together with a Kernel object")
        return name
    return Kernel(name, **params)
