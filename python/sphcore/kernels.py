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

import math
import numbers
from typing import Any, Callable, NamedTuple, Union

import numpy as np
from numpy.typing import ArrayLike

from . import _core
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

__all__ = ["H_MAX", "H_MIN", "Kernel", "KernelSpec", "kernel", "kernel_names", "kernel_catalogue"]

ArrayOrFloat = Union[FloatArray, float]

def _require_h(value: ArrayLike) -> FloatArray:
    """h in the accepted range [H_MIN, H_MAX] (the interpolation's too): W of every kernel at its
    default parameters stays an ordinary double there."""
    return require_h_range("h", require_positive("h", as_float_array("h", value)))


class ParamSpec(NamedTuple):
    """A kernel parameter: a flag, or a real number in [minimum, maximum] (for flags 0 and 1)."""

    name: str
    default: float | bool
    is_flag: bool
    description: str
    minimum: float
    maximum: float


class KernelSpec(NamedTuple):
    """A catalogue entry: canonical name, aliases, parameters and a one-line summary."""

    name: str
    aliases: tuple[str, ...]
    params: tuple[ParamSpec, ...]
    summary: str


def _load_catalogue() -> dict[str, KernelSpec]:
    catalogue: dict[str, KernelSpec] = {}
    for name, aliases, params, summary in _core.kernel_catalogue():
        specs = tuple(
            ParamSpec(p, bool(default) if is_flag else float(default), bool(is_flag), doc, low, high)
            for p, default, is_flag, doc, low, high in params
        )
        catalogue[name] = KernelSpec(name, tuple(aliases), specs, summary)
    return catalogue


_CATALOGUE = _load_catalogue()
_BY_ALIAS = {alias: spec for spec in _CATALOGUE.values() for alias in (spec.name, *spec.aliases)}


def kernel_names() -> list[str]:
    """The canonical names of every kernel, in table order."""
    return list(_CATALOGUE)


def kernel_catalogue() -> list[KernelSpec]:
    """Every kernel's name, aliases, parameters (with defaults) and summary."""
    return list(_CATALOGUE.values())


def _resolve(name: Any) -> KernelSpec:
    if not isinstance(name, str):
        raise TypeError(f"`kernel` must be a kernel name (str) or a Kernel, got {type(name).__name__} {name!r}")
    try:
        return _BY_ALIAS[name]
    except KeyError:
        known = ", ".join(sorted(_BY_ALIAS))
        raise ValueError(f"`kernel` {name!r} is unknown; known: {known}") from None


def _check_params(spec: KernelSpec, params: dict[str, Any]) -> dict[str, float]:
    allowed = {p.name: p for p in spec.params}
    checked: dict[str, float] = {}
    for key, value in params.items():
        if key not in allowed:
            takes = ", ".join(allowed) if allowed else "none"
            raise TypeError(f"kernel {spec.name!r} takes no parameter {key!r} (its parameters: {takes})")
        if allowed[key].is_flag:
            if not isinstance(value, (bool, np.bool_)):
                raise TypeError(f"`{key}` must be a bool, got {type(value).__name__} {value!r}")
            checked[key] = float(bool(value))
        else:
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise TypeError(f"`{key}` must be a real number, got {type(value).__name__} {value!r}")
            if not (math.isfinite(float(value)) and float(value) > 0):
                raise ValueError(f"`{key}` must be finite and > 0, got {value!r}")
            low, high = allowed[key].minimum, allowed[key].maximum
            if not low <= float(value) <= high:
                raise ValueError(f"`{key}` must be in [{low:g}, {high:g}], got {float(value)!r}")
            checked[key] = float(value)
    return checked


def _scalar_or_array(result: FloatArray, like: FloatArray) -> ArrayOrFloat:
    return float(result) if like.ndim == 0 else result


class Kernel:
    """One SPH kernel with fixed parameters. Build it with :func:`sphcore.kernel`.

    Shapes: ``q`` and ``r`` are arrays of any shape (or floats) and ``h`` broadcasts against
    ``r``; scalars in give floats out. ``gradW(dx, h)`` takes ``dx`` of shape (N, D) and ``h``
    a scalar or shape (N,). Immutable and safe to share between threads.
    """

    __slots__ = ("_core", "_spec")

    def __init__(self, name: str, **params: Any) -> None:
        spec = _resolve(name)
        self._spec = spec
        self._core = _core.Kernel(spec.name, _check_params(spec, params))

    # -- identity ---------------------------------------------------------------------------
    @property
    def name(self) -> str:
        """The canonical name (aliases resolve to it)."""
        return self._spec.name

    @property
    def radius(self) -> float:
        """Support radius in units of h: W = 0 for |x| > radius * h."""
        return float(self._core.radius)

    @property
    def knots(self) -> tuple[float, ...]:
        """Breakpoints of the piecewise definition of f in q, from 0 to radius inclusive."""
        return tuple(self._core.knots)

    @property
    def params(self) -> dict[str, float | bool]:
        """The kernel's parameters, defaults filled in."""
        raw = self._core.params
        return {p.name: (bool(raw[p.name]) if p.is_flag else float(raw[p.name])) for p in self._spec.params}

    @property
    def summary(self) -> str:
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
        """Normalisation sigma_D, so that the integral of W over R^D is 1."""
        return float(self._core.sigma(require_dim(dim)))

    def radial_moment(self, power: float, dim: int = 3) -> float:
        """The integral of f(q) q^power over [0, radius] (f in its ``dim``-dimensional form), by
        Gauss-Legendre quadrature on the kernel's pieces (exact for polynomial pieces)."""
        if isinstance(power, bool) or not isinstance(power, numbers.Real) or not power > -1:
            raise ValueError(f"`power` must be a real number > -1, got {power!r}")
        return float(self._core.radial_moment(float(power), require_dim(dim)))

    def moment(self, order: float, dim: int) -> float:
        """The radial moment of W in units of h: the integral of |x|^order W(x, h=1) over R^dim.
        ``moment(0, dim)`` is 1 (the normalisation); ``moment(2, dim) / dim`` is the variance per axis."""
        dim = require_dim(dim)
        if isinstance(order, bool) or not isinstance(order, numbers.Real) or not order > -dim:
            raise ValueError(f"`order` must be a real number > -dim = {-dim}, got {order!r}")
        # sigma_D is applied inside the quadrature: for a narrow kernel radial_moment (~ width^(order
        # + D)) can underflow although the moment (~ width^order) does not.
        return float(self._core.moment(float(order), dim))

    def _shape(self, method: Callable[[FloatArray, int], FloatArray], q: ArrayLike, dim: int) -> ArrayOrFloat:
        dim = require_dim(dim)
        values = require_nonnegative("q", as_float_array("q", q))
        return _scalar_or_array(method(values, dim), values)

    def f(self, q: ArrayLike, dim: int = 3) -> ArrayOrFloat:
        """Shape function f(q). Only the Wendland kernels depend on ``dim`` (1D vs 2D/3D forms)."""
        return self._shape(self._core.f, q, dim)

    def df(self, q: ArrayLike, dim: int = 3) -> ArrayOrFloat:
        """df/dq (right-sided at q = 0, the left piece at a knot and at the edge)."""
        return self._shape(self._core.df, q, dim)

    def d2f(self, q: ArrayLike, dim: int = 3) -> ArrayOrFloat:
        """d2f/dq2 (right-sided at q = 0, the left piece at a knot and at the edge)."""
        return self._shape(self._core.d2f, q, dim)

    # -- dimensional kernel -----------------------------------------------------------------
    def _radial(
        self, method: Callable[[FloatArray, FloatArray, int], FloatArray], r: ArrayLike, h: ArrayLike, dim: int
    ) -> ArrayOrFloat:
        dim = require_dim(dim)
        rr = require_nonnegative("r", as_float_array("r", r))
        hh = _require_h(h)
        rb, hb = broadcast(("r", "h"), rr, hh)
        return _scalar_or_array(method(rb, hb, dim), rb)

    def W(self, r: ArrayLike, h: ArrayLike, dim: int) -> ArrayOrFloat:
        """W(r, h) = sigma_D / h^D f(r / h) in ``dim`` dimensions."""
        return self._radial(self._core.W, r, h, dim)

    def dWdr(self, r: ArrayLike, h: ArrayLike, dim: int) -> ArrayOrFloat:
        """dW/dr = sigma_D / h^(D+1) f'(r / h)."""
        return self._radial(self._core.dWdr, r, h, dim)

    def d2Wdr2(self, r: ArrayLike, h: ArrayLike, dim: int) -> ArrayOrFloat:
        """d2W/dr2 = sigma_D / h^(D+2) f''(r / h)."""
        return self._radial(self._core.d2Wdr2, r, h, dim)

    def dWdh(self, r: ArrayLike, h: ArrayLike, dim: int) -> ArrayOrFloat:
        """dW/dh = -sigma_D / h^(D+1) (D f(q) + q f'(q))."""
        return self._radial(self._core.dWdh, r, h, dim)

    def laplacianW(self, r: ArrayLike, h: ArrayLike, dim: int) -> ArrayOrFloat:
        """Laplacian sigma_D / h^(D+2) (f'' + (D-1) f'/q); at r = 0, D f''(0) (-inf for a cusp, D > 1)."""
        return self._radial(self._core.laplacianW, r, h, dim)

    def gradW(self, dx: ArrayLike, h: ArrayLike) -> FloatArray:
        """Gradient of W with respect to ``dx`` (shape (N, D), D = 1..3): dW/dr dx/|dx|, 0 at dx = 0."""
        points = require_points("dx", dx)
        hh = _require_h(h)
        if hh.ndim > 1 or (hh.ndim == 1 and hh.shape[0] != points.shape[0]):
            raise ValueError(f"`h` must be a scalar or have shape ({points.shape[0]},), got {hh.shape}")
        hb = np.asarray(np.broadcast_to(hh, (points.shape[0],)), order="C")
        result: FloatArray = self._core.gradW(points, hb)
        return result


def kernel(name: str | Kernel, **params: Any) -> Kernel:
    """The kernel called ``name`` (a canonical name or an alias) with the given parameters.

    >>> sphcore.kernel("W_eps", eps=0.05)
    sphcore.kernel('lorentzian', eps=0.05)
    """
    if isinstance(name, Kernel):
        if params:
            raise TypeError("parameters cannot be given together with a Kernel object")
        return name
    return Kernel(name, **params)
