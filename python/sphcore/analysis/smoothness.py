"""The true smoothness class of a kernel on R^D, measured numerically.

A radial kernel W(x) = f(|x|) is C^k on R^D when no derivative of order <= k jumps anywhere. The
candidate places are the origin (where the radial profile meets its mirror image: an odd-order
one-sided derivative f^(k)(0+) != 0 is a jump of 2 f^(k)(0+) along any line through 0), every
interior knot, and the support edge q = R (where f meets the zero outside).

One-sided derivatives come from Chebyshev least-squares fits of f, f' and f'' on a small interval
beside each place, shrunk until two successive widths agree; orders above 2 are derivatives of
the f'' fit. A jump counts when it exceeds ``tolerance`` times the size of that derivative on the
interval itself, so the test is scale-free: a kernel that is flat to all orders at its edge (the
bump-tapered Lorentzian) shows no jump, while the Gaussian's e^-9 step at its truncation does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from numpy.polynomial import chebyshev

from ..kernels import Kernel, kernel

__all__ = ["Jump", "Smoothness", "jumps", "smoothness"]

MAX_ORDER = 7
_DEGREE = 14
_WIDTHS = 8


@dataclass(frozen=True)
class Jump:
    """The jump of d^k f / dq^k at ``q`` (right limit minus left limit), and its local scale."""

    q: float
    order: int
    jump: float
    scale: float

    @property
    def relative(self) -> float:
        return abs(self.jump) / self.scale if self.scale > 0 else 0.0


@dataclass(frozen=True)
class Smoothness:
    """The smoothness class: W is C^order on R^D (order -1: W itself jumps; None: no jump found
    up to ``checked_to``). ``first_jump`` says where the class is decided."""

    order: int | None
    checked_to: int
    first_jump: Jump | None

    def __str__(self) -> str:
        if self.order is None:
            return f"C^inf (none to {self.checked_to})"
        where = self.first_jump.q if self.first_jump is not None else float("nan")
        return f"C^{self.order} (f^({self.order + 1}) jumps at q={where:g})"


def _one_sided(
    functions: tuple[Callable[[np.ndarray], np.ndarray], ...], point: float, side: int, width: float
) -> tuple[np.ndarray, np.ndarray]:
    """Derivative estimates of orders 0..MAX_ORDER at ``point`` from one side, and their scales."""
    a, b = (point - width, point) if side < 0 else (point, point + width)
    nodes = 0.5 * (a + b) + 0.5 * (b - a) * np.cos(np.pi * (np.arange(2 * _DEGREE) + 0.5) / (2 * _DEGREE))
    estimates = np.empty(MAX_ORDER + 1)
    scales = np.empty(MAX_ORDER + 1)
    fits = [chebyshev.Chebyshev.fit(nodes, fun(nodes), _DEGREE, domain=[a, b]) for fun in functions]
    for order in range(MAX_ORDER + 1):
        fit, m = (fits[order], 0) if order < 2 else (fits[2], order - 2)
        derivative = fit.deriv(m) if m else fit
        estimates[order] = derivative(point)
        scales[order] = np.max(np.abs(derivative(nodes)))
    return estimates, scales


def _one_sided_widths(
    k: Kernel, dim: int, point: float, side: int, room: float
) -> tuple[np.ndarray, np.ndarray]:
    """Estimates and scales, shape (widths, orders), for fit widths halving from 0.45 ``room``."""
    functions: tuple[Callable[[np.ndarray], np.ndarray], ...] = (
        lambda q: np.asarray(k.f(q, dim)),
        lambda q: np.asarray(k.df(q, dim)),
        lambda q: np.asarray(k.d2f(q, dim)),
    )
    fits = [_one_sided(functions, point, side, 0.45 * room * 0.5**j) for j in range(_WIDTHS)]
    return np.array([f[0] for f in fits]), np.array([f[1] for f in fits])


def _best_one_sided(
    k: Kernel, dim: int, point: float, side: int, room: float
) -> tuple[np.ndarray, np.ndarray]:
    """One-sided estimates at the fit width where two successive widths agree best, per order:
    wide enough to keep rounding from growing with the order, narrow enough to resolve the piece."""
    estimates, scales = _one_sided_widths(k, dim, point, side, room)
    disagreement = np.abs(np.diff(estimates, axis=0)) / np.maximum(scales[1:], 1e-300)
    best = np.argmin(disagreement, axis=0) + 1
    orders = np.arange(MAX_ORDER + 1)
    return estimates[best, orders], scales[best, orders]


def _edge_one_sided(k: Kernel, dim: int, point: float, room: float) -> tuple[np.ndarray, np.ndarray]:
    """At the support edge the limit is what matters (a profile flat to all orders there only
    shows it on the narrowest interval): the narrowest fit's estimates, against the derivative's
    size over the widest interval beside the edge."""
    estimates, scales = _one_sided_widths(k, dim, point, -1, room)
    return estimates[-1], scales.max(axis=0)


def jumps(name_or_kernel: str | Kernel, dim: int = 3, **params: float) -> list[Jump]:
    """Every jump of orders 0..MAX_ORDER at the origin, the interior candidates and the edge."""
    k = kernel(name_or_kernel, **params)
    places = list(k.knots)
    found: list[Jump] = []
    for i, q in enumerate(places):
        left_room = q - places[i - 1] if i > 0 else 0.0
        right_room = places[i + 1] - q if i + 1 < len(places) else 0.0
        if i == 0:  # the origin: odd orders of the right-sided profile, mirrored
            right, scale = _best_one_sided(k, dim, q, +1, right_room)
            for order in range(1, MAX_ORDER + 1, 2):
                found.append(Jump(q, order, 2.0 * right[order], scale[order]))
        elif i == len(places) - 1:  # the edge: against the zero outside
            left, scale = _edge_one_sided(k, dim, q, left_room)
            for order in range(MAX_ORDER + 1):
                found.append(Jump(q, order, -left[order], scale[order]))
        else:
            left, lscale = _best_one_sided(k, dim, q, -1, left_room)
            right, rscale = _best_one_sided(k, dim, q, +1, right_room)
            for order in range(MAX_ORDER + 1):
                found.append(Jump(q, order, right[order] - left[order], max(lscale[order], rscale[order])))
    return found


def smoothness(
    name_or_kernel: str | Kernel, dim: int = 3, tolerance: float = 1e-4, floor: float = 1e-9, **params: float
) -> Smoothness:
    """The smoothness class of the kernel on R^dim: the lowest derivative order that jumps, less one.

    A jump counts when it exceeds ``tolerance`` times the derivative's size beside it and ``floor``
    times the derivative's largest size found anywhere on the support (which keeps a profile that
    has decayed to 1e-250 at a smooth edge from counting as a jump there)."""
    found = jumps(name_or_kernel, dim, **params)
    largest = {order: max(j.scale for j in found if j.order == order) for order in {j.order for j in found}}
    significant = [j for j in found if j.relative > tolerance and abs(j.jump) > floor * largest[j.order]]
    if not significant:
        return Smoothness(None, MAX_ORDER, None)
    first = min(significant, key=lambda j: (j.order, j.q))
    return Smoothness(first.order - 1, MAX_ORDER, first)
