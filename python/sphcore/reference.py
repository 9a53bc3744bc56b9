"""Plain-NumPy reference implementations, the oracle the compiled core is tested against.

Everything here is written for clarity, not speed, and depends on NumPy only.

Sections
--------
1. Kernels: ``f``, ``df``, ``d2f``, ``sigma``, ``radius``, ``knots``, the dimensional ``W``,
   ``dWdr``, ``d2Wdr2``, ``dWdh``, ``laplacianW``, ``gradW``, and a small object interface
   ``kernel(name, **params)`` mirroring ``sphcore.kernel``.

Kernel convention
-----------------
``W(x, h) = sigma_D / h**D * f(q)`` with ``q = |x| / h`` and support ``q <= R`` (``R`` is the
kernel's ``radius``), where ``sigma_D = 1 / (S_D * integral_0^R f(q) q**(D-1) dq)`` and
``S_1 = 2``, ``S_2 = 2 pi``, ``S_3 = 4 pi``.

Branch rules: ``f``, ``df``, ``d2f`` at ``q = 0`` are right-sided values; at an interior knot and at
``q = R`` the piece on the left is used (``q <= knot`` belongs to the left piece); everything is
zero for ``q > R``. The shape functions are complex-safe (branches are chosen by ``q.real``, no
``abs`` is taken), so complex-step differentiation of ``f`` and ``df`` works.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Sequence
from functools import cache
from typing import Any, ClassVar, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "ALIASES",
    "KERNEL_NAMES",
    "ReferenceKernel",
    "W",
    "canonical_name",
    "d2Wdr2",
    "d2f",
    "dWdh",
    "dWdr",
    "df",
    "f",
    "gradW",
    "kernel",
    "kernel_defaults",
    "knots",
    "laplacianW",
    "radius",
    "sigma",
]

#: A float or complex array (complex only for complex-step differentiation of the shapes).
Array = NDArray[Any]
#: A parameter value: a float (``eps``, ``alpha``) or a flag (``squared``).
Param = Any


# =================================================================================================
# 1. Kernels
# =================================================================================================

# Surface area of the unit sphere in D dimensions (the "sphere" in 1D is the two points +-1).
_SPHERE_AREA = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}


# -- small numerical helpers ----------------------------------------------------------------------


def _horner(coefficients: Sequence[float], x: Array) -> Array:
    """Evaluate ``sum_k coefficients[k] * x**k`` (works for complex ``x``)."""
    result = np.zeros_like(x)
    for c in reversed(coefficients):
        result = result * x + c
    return result


def _poly_derivative(coefficients: Sequence[float]) -> list[float]:
    """Coefficients (lowest order first) of the derivative of a polynomial."""
    return [k * c for k, c in enumerate(coefficients)][1:] or [0.0]


@cache
def _gauss_legendre(n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Gauss-Legendre nodes and weights on [-1, 1], by Newton's method on the recurrence.

    (Polished to full double precision: ``numpy.polynomial.legendre.leggauss`` loses about a
    digit in its weights for n >~ 20.)
    """
    x = np.cos(np.pi * (np.arange(1, n + 1) - 0.25) / (n + 0.5))
    for _ in range(100):
        p_previous, p = np.ones_like(x), x.copy()
        for k in range(2, n + 1):
            p_previous, p = p, ((2 * k - 1) * x * p - (k - 1) * p_previous) / k
        derivative = n * (x * p - p_previous) / (x * x - 1.0)
        step = p / derivative
        x = x - step
        if np.max(np.abs(step)) < 1e-17:
            break
    p_previous, p = np.ones_like(x), x.copy()
    for k in range(2, n + 1):
        p_previous, p = p, ((2 * k - 1) * x * p - (k - 1) * p_previous) / k
    derivative = n * (x * p - p_previous) / (x * x - 1.0)
    weights = 2.0 / ((1.0 - x * x) * derivative**2)
    return x[::-1], weights[::-1]


def _composite_gauss_legendre(integrand: Callable[[Array], Array], edges: ArrayLike, n: int = 30) -> float:
    """Integrate ``integrand`` over ``[edges[0], edges[-1]]`` panel by panel with ``n`` points.

    Exact (to rounding) for polynomials of degree <= 2n - 1 on each panel.
    """
    nodes, weights = _gauss_legendre(n)
    panel_edges = np.unique(np.asarray(edges, dtype=float))
    total = 0.0
    for a, b in zip(panel_edges[:-1], panel_edges[1:]):
        half = 0.5 * (b - a)
        x = 0.5 * (a + b) + half * nodes
        total += half * float(np.dot(weights, integrand(x)))
    return total


def _piecewise(q: Array, pieces: Sequence[tuple[float, Callable[[Array], Array]]]) -> Array:
    """Evaluate a piecewise function of the real part of ``q``.

    ``pieces`` is a sequence of ``(upper, function)``; a point belongs to the first piece whose
    ``upper >= q.real`` (so a knot belongs to the piece on its left). Points beyond the last
    ``upper`` are zero.
    """
    out = np.zeros_like(q)
    lower = -np.inf
    for upper, function in pieces:
        mask = (q.real > lower) & (q.real <= upper)
        if np.any(mask):
            out[mask] = function(q[mask])
        lower = upper
    return out


#: The accepted range of the width parameters ``eps`` and ``alpha``, as in the compiled core.
WIDTH_MIN, WIDTH_MAX = 1e-50, 1e50


def _check_positive_parameter(name: str, value: object) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise TypeError(f"`{name}` must be a real number, got {value!r}")
    number = float(value)
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"`{name}` must be finite and > 0, got {number!r}")
    if not WIDTH_MIN <= number <= WIDTH_MAX:
        raise ValueError(f"`{name}` must be in [{WIDTH_MIN:g}, {WIDTH_MAX:g}], got {number!r}")
    return number


def _check_dim(dim: object) -> int:
    if isinstance(dim, (bool, np.bool_)) or not isinstance(dim, (int, np.integer)):
        raise TypeError(f"`dim` must be an integer, got {dim!r}")
    if dim not in (1, 2, 3):
        raise ValueError(f"`dim` must be 1, 2 or 3, got {dim}")
    return int(dim)


# -- kernel definitions ---------------------------------------------------------------------------
#
# Each definition implements ``_shape(q, order, dim)``: the ``order``-th derivative of f with
# respect to q (order 0, 1, 2) for points with 0 <= q.real <= R; and ``_moment(dim)``: the
# integral of f(q) q**(D-1) over [0, R]. The paper's four kernels and the Wendland functions are
# written in ``d = q / 2`` (``t = q / 2``), so a derivative of order k carries the factor 2**-k.


class _KernelDefinition:
    name: ClassVar[str] = ""
    aliases: ClassVar[tuple[str, ...]] = ()
    defaults: ClassVar[dict[str, Param]] = {}
    support_radius: ClassVar[float] = 2.0

    def __init__(self, **params: Param) -> None:
        self.params = params
        #: True when f'(0) != 0 (a cusp at the origin), which makes the Laplacian infinite there.
        self.cusp_at_origin = False

    @property
    def radius(self) -> float:
        return self.support_radius

    def knots(self) -> tuple[float, ...]:
        """Interior break points in q, strictly between 0 and R."""
        return ()

    def quadrature_edges(self, dim: int) -> ArrayLike:
        """Panel edges in q on which f q**(D-1) is smooth (polynomial for the splines)."""
        return [0.0, *self.knots(), self.radius]

    def _moment(self, dim: int) -> float:
        return _composite_gauss_legendre(
            lambda q: self._shape(q, 0, dim) * q ** (dim - 1), self.quadrature_edges(dim)
        )

    def _shape(self, q: Array, order: int, dim: int) -> Array:  # pragma: no cover - abstract
        raise NotImplementedError


class _CubicSplineLiu(_KernelDefinition):
    """W1: 2/3 - 4d^2 + 4d^3 (d <= 1/2), 4/3 (1 - d)^3 (1/2 < d <= 1), d = q/2."""

    name = "cubic_spline_liu"
    aliases = ("W1",)

    def knots(self) -> tuple[float, ...]:
        return (1.0,)

    def _shape(self, q: Array, order: int, dim: int) -> Array:
        d = q / 2
        scale = 0.5**order
        inner: list[Callable[[Array], Array]] = [
            lambda d: 2.0 / 3.0 - 4.0 * d**2 + 4.0 * d**3,
            lambda d: -8.0 * d + 12.0 * d**2,
            lambda d: -8.0 + 24.0 * d,
        ]
        outer: list[Callable[[Array], Array]] = [
            lambda d: 4.0 / 3.0 * (1.0 - d) ** 3,
            lambda d: -4.0 * (1.0 - d) ** 2,
            lambda d: 8.0 * (1.0 - d),
        ]
        return scale * _piecewise(d, [(0.5, inner[order]), (1.0, outer[order])])


#: dim -> (m, coefficients of P, lowest order first) for f = (1 - t)^m P(t)
_Forms = dict[int, tuple[int, list[float]]]


class _CompactPolynomialTimesPower(_KernelDefinition):
    """f = (1 - t)^m P(t) for t = q/2 <= 1 (Wendland functions and the EFG quartic)."""

    forms: ClassVar[_Forms] = {}

    def _shape(self, q: Array, order: int, dim: int) -> Array:
        m, p0 = self.forms[dim]
        p1 = _poly_derivative(p0)
        p2 = _poly_derivative(p1)
        t = q / 2
        s = 1.0 - t
        P0, P1, P2 = _horner(p0, t), _horner(p1, t), _horner(p2, t)
        if order == 0:
            value = s**m * P0
        elif order == 1:
            value = s ** (m - 1) * (s * P1 - m * P0)
        else:
            value = s ** (m - 2) * (m * (m - 1) * P0 - 2 * m * s * P1 + s**2 * P2)
        return 0.5**order * value


class _QuarticSplineEFG(_CompactPolynomialTimesPower):
    """W2: 1 - 6d^2 + 8d^3 - 3d^4 = (1 - d)^3 (1 + 3d), d = q/2."""

    name = "quartic_spline_efg"
    aliases = ("W2",)
    forms: ClassVar[_Forms] = {dim: (3, [1.0, 3.0]) for dim in (1, 2, 3)}


class _WendlandC2(_CompactPolynomialTimesPower):
    """Dehnen & Aly (2012) C2: (1-t)^4 (1+4t) in 2D/3D, (1-t)^3 (1+3t) in 1D, t = q/2."""

    name = "wendland_c2"
    forms: ClassVar[_Forms] = {1: (3, [1.0, 3.0]), 2: (4, [1.0, 4.0]), 3: (4, [1.0, 4.0])}


class _WendlandC4(_CompactPolynomialTimesPower):
    """Dehnen & Aly (2012) C4: (1-t)^6 (1+6t+35/3 t^2) in 2D/3D, (1-t)^5 (1+5t+8t^2) in 1D."""

    name = "wendland_c4"
    forms: ClassVar[_Forms] = {
        1: (5, [1.0, 5.0, 8.0]),
        2: (6, [1.0, 6.0, 35.0 / 3.0]),
        3: (6, [1.0, 6.0, 35.0 / 3.0]),
    }


class _WendlandC6(_CompactPolynomialTimesPower):
    """Dehnen & Aly (2012) C6: (1-t)^8 (1+8t+25t^2+32t^3) in 2D/3D, (1-t)^7 (1+7t+19t^2+21t^3) in 1D."""

    name = "wendland_c6"
    forms: ClassVar[_Forms] = {
        1: (7, [1.0, 7.0, 19.0, 21.0]),
        2: (8, [1.0, 8.0, 25.0, 32.0]),
        3: (8, [1.0, 8.0, 25.0, 32.0]),
    }


class _TruncatedPowerBSpline(_KernelDefinition):
    """Schoenberg B-spline f = sum_k c_k (a_k - q)_+^n (Monaghan's M4, M5, M6)."""

    # ((c_k, a_k), ...) and the power n
    terms: ClassVar[tuple[tuple[float, float], ...]] = ()
    power: ClassVar[int] = 3

    def knots(self) -> tuple[float, ...]:
        return tuple(sorted(a for _, a in self.terms if a < self.support_radius))

    def _shape(self, q: Array, order: int, dim: int) -> Array:
        n = self.power
        factor = math.factorial(n) // math.factorial(n - order) * (-1) ** order
        out = np.zeros_like(q)
        for c, a in self.terms:
            mask = q.real < a
            out[mask] += c * factor * (a - q[mask]) ** (n - order)
        return out


class _M4(_TruncatedPowerBSpline):
    """M4 cubic: (2-q)^3/4 - (1-q)^3 (q <= 1), (2-q)^3/4 (1 < q <= 2)."""

    name = "m4"
    aliases = ("cubic",)
    support_radius = 2.0
    terms = ((0.25, 2.0), (-1.0, 1.0))
    power = 3


class _M5(_TruncatedPowerBSpline):
    """M5 quartic: (2.5-q)_+^4 - 5 (1.5-q)_+^4 + 10 (0.5-q)_+^4."""

    name = "m5"
    aliases = ("quartic",)
    support_radius = 2.5
    terms = ((1.0, 2.5), (-5.0, 1.5), (10.0, 0.5))
    power = 4


class _M6(_TruncatedPowerBSpline):
    """M6 quintic: (3-q)_+^5 - 6 (2-q)_+^5 + 15 (1-q)_+^5."""

    name = "m6"
    aliases = ("quintic",)
    support_radius = 3.0
    terms = ((1.0, 3.0), (-6.0, 2.0), (15.0, 1.0))
    power = 5


class _Exponential(_KernelDefinition):
    """W3: exp(-d/alpha) (as printed, cusp at 0) or exp(-(d/alpha)^2) (squared), d = q/2 <= 1."""

    name = "exponential"
    aliases = ("W3",)
    defaults: ClassVar[dict[str, Param]] = {"alpha": 0.3, "squared": False}

    def __init__(self, alpha: Param = 0.3, squared: Param = False) -> None:
        self.alpha = _check_positive_parameter("alpha", alpha)
        if not isinstance(squared, (bool, np.bool_)):
            raise TypeError(f"`squared` must be a bool, got {squared!r}")
        self.squared = bool(squared)
        super().__init__(alpha=self.alpha, squared=self.squared)
        self.cusp_at_origin = not self.squared

    def quadrature_edges(self, dim: int) -> ArrayLike:
        # Panels doubling in width from the decay scale alpha (in d), so every panel sees a
        # moderate exponential; the integrand is entire, so Gauss-Legendre converges fast.
        edges_d: list[float] = [0.0, 1.0]
        x = self.alpha
        while x < 1.0:
            edges_d.append(x)
            x *= 2.0
        return np.array(edges_d, dtype=np.float64) * 2.0

    def _shape(self, q: Array, order: int, dim: int) -> Array:
        d = q / 2
        a = self.alpha
        if self.squared:
            value = np.exp(-((d / a) ** 2))
            if order == 1:
                value = value * (-2.0 * d / a**2)
            elif order == 2:
                value = value * (4.0 * d**2 / a**4 - 2.0 / a**2)
        else:
            value = np.exp(-d / a) * (-1.0 / a) ** order
        return 0.5**order * value


class _Lorentzian(_KernelDefinition):
    """W_eps: the smeared delta eps / (pi (eps^2 + d^2)) for d = q/2 <= 1 (f(R) != 0)."""

    name = "lorentzian"
    aliases = ("W_eps", "smeared_heaviside")
    defaults: ClassVar[dict[str, Param]] = {"eps": 0.1}

    def __init__(self, eps: Param = 0.1) -> None:
        self.eps = _check_positive_parameter("eps", eps)
        super().__init__(eps=self.eps)

    def _shape(self, q: Array, order: int, dim: int) -> Array:
        d = q / 2
        e2 = self.eps**2
        denominator = e2 + d**2
        value = self.eps / (math.pi * denominator)
        if order == 1:
            value = value * (-2.0 * d / denominator)
        elif order == 2:
            value = value * (6.0 * d**2 - 2.0 * e2) / denominator**2
        return 0.5**order * value

    def _moment(self, dim: int) -> float:
        # integral_0^2 f q^(D-1) dq = 2^D integral_0^1 eps d^(D-1) / (pi (eps^2 + d^2)) dd
        # For small eps, ln(1 + 1/eps^2) = ln(1 + eps^2) - 2 ln(eps) keeps 1/eps^2 from overflowing
        # (for large eps 1/eps^2 >= 1e-100 in the accepted range).
        # For large eps, 1 - eps atan(1/eps) cancels (every digit by eps ~ 1e8); its series in
        # u = 1/eps^2 is sum_k (-u)^k / (2k + 3) * u, summed here from eps = 2 (u <= 1/4) on.
        e = self.eps
        if dim == 1:
            return 2.0 * math.atan(1.0 / e) / math.pi
        if dim == 2:
            log_term = math.log1p(e * e) - 2.0 * math.log(e) if e < 1.0 else math.log1p(1.0 / e**2)
            return 4.0 * e * log_term / (2.0 * math.pi)
        if e < 2.0:
            return 8.0 * (e / math.pi) * (1.0 - e * math.atan(1.0 / e))
        u = 1.0 / (e * e)
        series = math.fsum((-u) ** k / (2 * k + 3) for k in range(28))
        return 8.0 * series / (math.pi * e)


class _LorentzianSmooth(_KernelDefinition):
    """eps / (pi (eps^2 + d^2)) * exp(-d^2 / (1 - d^2)) for d = q/2 < 1, 0 for d >= 1.

    The taper is the standard C-infinity bump, a function of d^2 (smooth at the origin on R^D)
    that vanishes with all its derivatives at d = 1.
    """

    name = "lorentzian_smooth"
    defaults: ClassVar[dict[str, Param]] = {"eps": 0.1}

    def __init__(self, eps: Param = 0.1) -> None:
        self.eps = _check_positive_parameter("eps", eps)
        super().__init__(eps=self.eps)

    def quadrature_edges(self, dim: int) -> ArrayLike:
        # In d: the Lorentzian has poles at +-i eps, so panels near the origin are no wider than
        # their distance to the poles (first panel [0, eps], then doubling up to 1/2). The bump
        # has an essential singularity at d = 1, so panels halve towards it; beyond
        # 1 - 2^-14 the integrand is below exp(-8000) and the last panel contributes nothing.
        edges_d: list[float] = [0.0, 0.5, 1.0]
        x = self.eps
        while x < 0.5:
            edges_d.append(x)
            x *= 2.0
        edges_d += [1.0 - 2.0**-k for k in range(2, 15)]
        return np.array(edges_d, dtype=np.float64) * 2.0

    def _shape(self, q: Array, order: int, dim: int) -> Array:
        d = q / 2
        inside = d.real < 1.0
        d = np.where(inside, d, 0.0)  # keeps the formulas finite where the result is 0
        e2 = self.eps**2
        lorentz_denominator = e2 + d**2
        one_minus_d2 = (1.0 - d) * (1.0 + d)  # factored: accurate as d -> 1
        value = self.eps / (math.pi * lorentz_denominator) * np.exp(-(d**2) / one_minus_d2)
        if order >= 1:
            # logarithmic derivatives of the two factors with respect to d
            a = -2.0 * d / lorentz_denominator
            g = -2.0 * d / one_minus_d2**2
            if order == 1:
                value = value * (a + g)
            else:
                a_prime = -2.0 / lorentz_denominator + 4.0 * d**2 / lorentz_denominator**2
                g_prime = -(2.0 + 6.0 * d**2) / one_minus_d2**3
                value = value * ((a + g) ** 2 + a_prime + g_prime)
        return np.where(inside, 0.5**order * value, 0.0)


class _Gaussian(_KernelDefinition):
    """exp(-q^2) truncated at q = 3 and renormalised for the truncation."""

    name = "gaussian"
    support_radius = 3.0

    def _shape(self, q: Array, order: int, dim: int) -> Array:
        value: Array = np.exp(-(q**2))
        if order == 1:
            value = value * (-2.0 * q)
        elif order == 2:
            value = value * (4.0 * q**2 - 2.0)
        return value

    def _moment(self, dim: int) -> float:
        erf3, e9 = math.erf(3.0), math.exp(-9.0)
        if dim == 1:
            return math.sqrt(math.pi) / 2.0 * erf3
        if dim == 2:
            return -math.expm1(-9.0) / 2.0
        return math.sqrt(math.pi) / 4.0 * erf3 - 1.5 * e9


_DEFINITIONS: dict[str, type[_KernelDefinition]] = {
    cls.name: cls
    for cls in (
        _CubicSplineLiu,
        _QuarticSplineEFG,
        _Exponential,
        _Lorentzian,
        _LorentzianSmooth,
        _M4,
        _M5,
        _M6,
        _WendlandC2,
        _WendlandC4,
        _WendlandC6,
        _Gaussian,
    )
}

#: Canonical kernel names.
KERNEL_NAMES = tuple(_DEFINITIONS)

#: Alias -> canonical name.
ALIASES = {alias: cls.name for cls in _DEFINITIONS.values() for alias in cls.aliases}


def canonical_name(name: str) -> str:
    """The canonical name of a kernel given its name or an alias (case-sensitive)."""
    if name in _DEFINITIONS:
        return name
    if name in ALIASES:
        return ALIASES[name]
    known = ", ".join(KERNEL_NAMES)
    raise ValueError(f"unknown kernel {name!r}; known: {known}")


def kernel_defaults(name: str) -> dict[str, Param]:
    """Parameter names and default values of a kernel, e.g. ``{"eps": 0.1}``."""
    return dict(_DEFINITIONS[canonical_name(name)].defaults)


@cache
def _checked_definition(name: str, typed_params: tuple[tuple[str, type, Param], ...]) -> _KernelDefinition:
    # Keyed on the values' types too: True == 1.0 and hash(True) == hash(1.0), so a cache keyed on
    # the values alone would hand eps=True the kernel built for eps=1.0 instead of rejecting it.
    return _build_definition(name, {key: value for key, _, value in typed_params})


def _definition(name: str, frozen_params: tuple[tuple[str, Param], ...]) -> _KernelDefinition:
    typed = tuple((key, type(value), value) for key, value in frozen_params)
    return _checked_definition(name, cast(Hashable, typed))  # the cache's key: hashable values


def _build_definition(name: str, params: dict[str, Param]) -> _KernelDefinition:
    cls = _DEFINITIONS[canonical_name(name)]
    for key in params:
        if key not in cls.defaults:
            raise TypeError(f"kernel {cls.name!r} takes no parameter {key!r}")
    return cls(**params)


def _get(name: str, params: dict[str, Param]) -> _KernelDefinition:
    return _definition(name, tuple(sorted(params.items())))


def _as_q(q: ArrayLike) -> Array:
    """q as an array (float, or complex for complex-step use), checked to be >= 0."""
    values = np.asarray(q)
    if not np.issubdtype(values.dtype, np.complexfloating):
        values = values.astype(float)
    if np.any(values.real < 0):
        raise ValueError("`q` must be >= 0")
    return values


def _shape_function(name: str, q: ArrayLike, order: int, dim: int, params: dict[str, Param]) -> Any:
    kernel_definition = _get(name, params)
    dim = _check_dim(dim)
    values = _as_q(q)
    scalar = values.ndim == 0
    values = np.atleast_1d(values)
    out = np.zeros_like(values)
    support = values.real <= kernel_definition.radius
    if np.any(support):
        out[support] = kernel_definition._shape(values[support], order, dim)
    return out[0] if scalar else out


def radius(name: str, **params: Param) -> float:
    """Support radius R in units of h."""
    return float(_get(name, params).radius)


def knots(name: str, **params: Param) -> tuple[float, ...]:
    """Interior knots in q (strictly between 0 and R) where a piece of f changes."""
    return tuple(float(k) for k in _get(name, params).knots())


def f(name: str, q: ArrayLike, dim: int = 3, **params: Param) -> Any:
    """Dimensionless shape f(q); zero for q > R."""
    return _shape_function(name, q, 0, dim, params)


def df(name: str, q: ArrayLike, dim: int = 3, **params: Param) -> Any:
    """df/dq."""
    return _shape_function(name, q, 1, dim, params)


def d2f(name: str, q: ArrayLike, dim: int = 3, **params: Param) -> Any:
    """d^2 f / dq^2."""
    return _shape_function(name, q, 2, dim, params)


@cache
def _sigma(name: str, frozen_params: tuple[tuple[str, Param], ...], dim: int) -> float:
    kernel_definition = _definition(name, frozen_params)
    return 1.0 / (_SPHERE_AREA[dim] * kernel_definition._moment(dim))


def sigma(name: str, dim: int, **params: Param) -> float:
    """Normalisation sigma_D = 1 / (S_D * integral_0^R f(q) q^(D-1) dq)."""
    _get(name, params)
    return _sigma(canonical_name(name), tuple(sorted(params.items())), _check_dim(dim))


#: The accepted smoothing lengths, as in ``sphcore.kernels``.
H_MIN, H_MAX = 1e-100, 1e100


def _r_and_h(r: ArrayLike, h: ArrayLike) -> tuple[Array, Array]:
    r_values = np.asarray(r, dtype=float)
    h_values = np.asarray(h, dtype=float)
    if np.any(~np.isfinite(h_values)) or np.any(h_values <= 0):
        raise ValueError("`h` must be finite and > 0")
    bad = (h_values < H_MIN) | (h_values > H_MAX)
    if np.any(bad):
        raise ValueError(f"`h` must be in [{H_MIN:g}, {H_MAX:g}], got {float(h_values[bad].flat[0])!r}")
    if np.any(~np.isfinite(r_values)) or np.any(r_values < 0):
        raise ValueError("`r` must be finite and >= 0")
    r_values, h_values = np.broadcast_arrays(r_values, h_values)
    return r_values, h_values


def _scaled_q(r: ArrayLike, h: ArrayLike) -> tuple[Array, Array, Array]:
    """h, q = r / h, and the mask of finite q: far beyond the support r / h may overflow to inf,
    where every value is 0 (callers set q = 0 there so that q f'(q) cannot become inf * 0)."""
    r_values, h_values = _r_and_h(r, h)
    with np.errstate(over="ignore"):
        q = r_values / h_values
    return h_values, q, np.isfinite(q)


def _over_h_power(value: Array, h: Array, power: int, finite: Array) -> Array:
    """value / h**power, dividing by h one factor at a time (h**power itself may over- or underflow
    although the result does not), and exactly 0 where q is not finite."""
    result = np.where(finite, value, 0.0)
    with np.errstate(over="ignore", under="ignore"):
        for _ in range(power):
            result = result / h
    return result


def _radial(name: str, r: ArrayLike, h: ArrayLike, dim: int, params: dict[str, Param], order: int) -> Any:
    h_values, q, finite = _scaled_q(r, h)
    shape = _shape_function(name, np.where(finite, q, 0.0), order, dim, params)
    return _over_h_power(sigma(name, dim, **params) * shape, h_values, dim + order, finite)


def W(name: str, r: ArrayLike, h: ArrayLike, dim: int, **params: Param) -> Any:
    """W(r, h) = sigma_D / h^D f(r/h)."""
    return _radial(name, r, h, dim, params, 0)


def dWdr(name: str, r: ArrayLike, h: ArrayLike, dim: int, **params: Param) -> Any:
    """dW/dr = sigma_D / h^(D+1) f'(q)."""
    return _radial(name, r, h, dim, params, 1)


def d2Wdr2(name: str, r: ArrayLike, h: ArrayLike, dim: int, **params: Param) -> Any:
    """d^2 W / dr^2 = sigma_D / h^(D+2) f''(q)."""
    return _radial(name, r, h, dim, params, 2)


def dWdh(name: str, r: ArrayLike, h: ArrayLike, dim: int, **params: Param) -> Any:
    """dW/dh = -sigma_D / h^(D+1) (D f(q) + q f'(q))."""
    h_values, q, finite = _scaled_q(r, h)
    q = np.where(finite, q, 0.0)
    shape = f(name, q, dim, **params)
    slope = df(name, q, dim, **params)
    return _over_h_power(-sigma(name, dim, **params) * (dim * shape + q * slope), h_values, dim + 1, finite)


def laplacianW(name: str, r: ArrayLike, h: ArrayLike, dim: int, **params: Param) -> Any:
    """Laplacian of W in D dimensions: sigma_D / h^(D+2) (f''(q) + (D-1) f'(q) / q).

    At q = 0 the limit is D f''(0) when f'(0) = 0. With a cusp (f'(0) != 0) the value there is
    sign(f'(0)) * inf for D > 1 and f''(0) for D = 1.
    """
    h_values, q, finite = _scaled_q(r, h)
    q = np.where(finite, q, 0.0)
    slope = df(name, q, dim, **params)
    curvature = d2f(name, q, dim, **params)
    at_origin = q == 0
    safe_q = np.where(at_origin, 1.0, q)
    value = curvature + (dim - 1) * slope / safe_q
    if _get(name, params).cusp_at_origin and dim > 1:
        origin_value = np.where(slope < 0, -np.inf, np.inf)
    else:
        origin_value = dim * curvature
    value = np.where(at_origin, origin_value, value)
    return _over_h_power(sigma(name, dim, **params) * value, h_values, dim + 2, finite)


def gradW(name: str, dx: ArrayLike, h: ArrayLike, **params: Param) -> Array:
    """Gradient of W at separations ``dx`` (#N by D): dW/dr(|dx|) dx/|dx|, and 0 at dx = 0.

    ``h`` is a scalar or has shape (N,). Returns an array of shape (N, D). |dx| is taken with the
    largest component factored out, so it neither under- nor overflows; a zero component of dx
    gives a zero component of the gradient even where dW/dr overflows.
    """
    separations = np.asarray(dx, dtype=float)
    if separations.ndim != 2 or separations.shape[1] not in (1, 2, 3):
        raise ValueError(f"`dx` must have shape (N, D) with D in 1..3, got {separations.shape}")
    largest = np.max(np.abs(separations), axis=1)
    safe_largest = np.where(largest == 0, 1.0, largest)
    with np.errstate(over="ignore"):
        r = largest * np.sqrt(np.sum((separations / safe_largest[:, None]) ** 2, axis=1))
    slope = dWdr(name, r, h, separations.shape[1], **params)
    safe_r = np.where(r == 0, 1.0, r)
    with np.errstate(invalid="ignore"):
        gradient: Array = np.where(
            (r[:, None] == 0) | (separations == 0), 0.0, slope[:, None] * (separations / safe_r[:, None])
        )
    return gradient


class ReferenceKernel:
    """Object interface over the functions above, mirroring the compiled ``sphcore.kernel``."""

    def __init__(self, name: str, **params: Param) -> None:
        definition = _get(name, params)
        self.name = definition.name
        self.params = {**definition.defaults, **params}
        self._params = params

    def __repr__(self) -> str:
        arguments = "".join(f", {k}={v!r}" for k, v in self.params.items())
        return f"ReferenceKernel({self.name!r}{arguments})"

    @property
    def radius(self) -> float:
        return radius(self.name, **self._params)

    def knots(self) -> tuple[float, ...]:
        return knots(self.name, **self._params)

    def sigma(self, dim: int) -> float:
        return sigma(self.name, dim, **self._params)

    def f(self, q: ArrayLike, dim: int = 3) -> Any:
        return f(self.name, q, dim, **self._params)

    def df(self, q: ArrayLike, dim: int = 3) -> Any:
        return df(self.name, q, dim, **self._params)

    def d2f(self, q: ArrayLike, dim: int = 3) -> Any:
        return d2f(self.name, q, dim, **self._params)

    def W(self, r: ArrayLike, h: ArrayLike, dim: int) -> Any:
        return W(self.name, r, h, dim, **self._params)

    def dWdr(self, r: ArrayLike, h: ArrayLike, dim: int) -> Any:
        return dWdr(self.name, r, h, dim, **self._params)

    def d2Wdr2(self, r: ArrayLike, h: ArrayLike, dim: int) -> Any:
        return d2Wdr2(self.name, r, h, dim, **self._params)

    def dWdh(self, r: ArrayLike, h: ArrayLike, dim: int) -> Any:
        return dWdh(self.name, r, h, dim, **self._params)

    def laplacianW(self, r: ArrayLike, h: ArrayLike, dim: int) -> Any:
        return laplacianW(self.name, r, h, dim, **self._params)

    def gradW(self, dx: ArrayLike, h: ArrayLike) -> Array:
        return gradW(self.name, dx, h, **self._params)


def kernel(name: str, **params: Param) -> ReferenceKernel:
    """A :class:`ReferenceKernel` (same methods as the compiled ``sphcore.kernel``)."""
    return ReferenceKernel(name, **params)
