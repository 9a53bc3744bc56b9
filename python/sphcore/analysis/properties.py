"""The kernel property table, the paper's printed prefactor, and the kernels' Fourier transforms.

Everything here is measured from the library's own kernels at run time, in units of h (h = 1):

* :func:`kernel_properties` -- one :class:`KernelProperties` per kernel and dimension: sigma_D,
  W(edge)/W(0), the jumps of W, W', W'' at the support edge and at the origin, the smoothness
  class on R^D, the moments of |x|^2 and |x|^4, the Dehnen & Aly resolution ratio and, in 3D,
  where the Fourier transform first goes negative (:class:`FourierSign`).
* :func:`prefactor_table` -- one :class:`PrefactorRow` per eps and dimension: how far the paper's
  printed prefactor 1/(4 pi d_W^3) of eq. (4) (and its 1D/2D analogues 1/(S_D d_W^D)) is from
  normalising W_eps, against the exact sigma_D(eps) sphcore uses.
* :func:`fourier_transform` -- the D-dimensional (D = 1 or 3) Fourier transform of a kernel.

The results are frozen dataclasses of plain floats, ints, strings and None; ``as_dict()`` turns
each into JSON-ready dicts. :func:`property_table_markdown` and :func:`prefactor_table_markdown`
render them as Markdown tables.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..kernels import Kernel, kernel, kernel_names
from .smoothness import Jump, jumps, smoothness

__all__ = [
    "DEFAULT_EPS_VALUES",
    "FourierSign",
    "KernelProperties",
    "PrefactorRow",
    "fourier_sign",
    "fourier_transform",
    "kernel_label",
    "kernel_properties",
    "prefactor_table",
    "prefactor_table_markdown",
    "property_table_markdown",
]

FloatArray = NDArray[np.float64]

DIMS = (1, 2, 3)
#: The eps values of the prefactor table (eps in units of d_W = 2h, as the paper and sphcore use it).
DEFAULT_EPS_VALUES = (0.01, 0.03, 0.1, 0.3, 1.0)
#: Area of the unit sphere S^(D-1): 2, 2 pi, 4 pi.
SURFACE = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}
#: The paper's smoothing length d_W in units of h (design.md: d_W = 2h, so d = q / 2).
D_W = 2.0

# A jump from the one-sided fits counts as real when it exceeds this fraction of the derivative's
# size beside it (the default of :func:`smoothness`); below it the fit only sees rounding.
_JUMP_TOLERANCE = 1e-4

# Fourier quadrature: Gauss-Legendre of this order on every panel; panels no wider than a fraction
# of the shortest wavelength, and graded geometrically towards the origin, where the Lorentzian's
# peak (width 2 eps in q) and the printed exponential's cusp live.
_FT_ORDER = 24
_FT_GRADING = 14
_FT_PANELS_PER_WAVELENGTH = 3.0


# -- labels ---------------------------------------------------------------------------------------
def kernel_label(k: Kernel) -> str:
    """``name(param=value, ...)``, or just the name for a kernel without parameters."""
    params = ", ".join(
        f"{key}={value}" if isinstance(value, bool) else f"{key}={value:g}" for key, value in k.params.items()
    )
    return f"{k.name}({params})" if params else k.name


def _kernels(chosen: Iterable[str | Kernel] | None) -> list[Kernel]:
    if chosen is None:
        return [kernel(name) for name in kernel_names()]
    return [kernel(item) for item in chosen]


def _dims(chosen: Iterable[int] | None) -> list[int]:
    dims = list(DIMS) if chosen is None else list(chosen)
    for dim in dims:
        if isinstance(dim, bool) or not isinstance(dim, (int, np.integer)) or dim not in DIMS:
            raise ValueError(f"`dims` must hold 1, 2 or 3, got {dim!r}")
    return [int(d) for d in dims]


# -- Fourier transform ----------------------------------------------------------------------------
def _fourier_nodes(k: Kernel, k_max: float, order: int) -> tuple[FloatArray, FloatArray]:
    """Gauss-Legendre nodes and weights on [0, R]: the kernel's knots, a geometric grading
    towards 0, and panels short enough for the oscillation of sin(k r) up to ``k_max``."""
    radius = k.radius
    breaks = set(k.knots) | {radius * 0.5**j for j in range(1, _FT_GRADING + 1)}
    longest = 2.0 * math.pi / max(k_max, 1.0) / _FT_PANELS_PER_WAVELENGTH
    longest = min(longest, radius / 8.0)
    ordered = sorted(breaks)
    panels: list[float] = [ordered[0]]
    for a, b in zip(ordered[:-1], ordered[1:]):
        pieces = max(1, math.ceil((b - a) / longest))
        panels.extend(a + (b - a) * (i + 1) / pieces for i in range(pieces))
    x, w = np.polynomial.legendre.leggauss(order)
    edges = np.asarray(panels)
    left, right = edges[:-1, None], edges[1:, None]
    nodes = 0.5 * (left + right) + 0.5 * (right - left) * x[None, :]
    weights = 0.5 * (right - left) * w[None, :]
    return nodes.ravel(), weights.ravel()


def _transform(
    k: Kernel, dim: int, wavenumbers: FloatArray, k_max: float, order: int
) -> tuple[FloatArray, FloatArray]:
    """The transform at ``wavenumbers`` and, beside it, the sum of the absolute values of the
    quadrature terms (the scale of its rounding error)."""
    r, w = _fourier_nodes(k, k_max, order)
    f = np.asarray(k.f(r, dim), dtype=np.float64)
    if dim == 1:  # 2 sigma_1 int_0^R f(r) cos(k r) dr
        g = 2.0 * k.sigma(1) * f * w
    else:  # 4 pi sigma_3 int_0^R f(r) r^2 sin(k r) / (k r) dr
        g = 4.0 * math.pi * k.sigma(3) * f * r**2 * w
    flat = wavenumbers.ravel()
    value = np.empty(flat.size, dtype=np.float64)
    scale = np.empty(flat.size, dtype=np.float64)
    chunk = max(1, 1_000_000 // r.size)  # bounds the (k, r) matrix to ~8 MB
    for start in range(0, flat.size, chunk):
        kr = np.outer(flat[start : start + chunk], r)
        oscillation = np.cos(kr) if dim == 1 else np.sinc(kr / math.pi)
        value[start : start + chunk] = oscillation @ g
        scale[start : start + chunk] = np.abs(oscillation) @ np.abs(g)
    return value.reshape(wavenumbers.shape), scale.reshape(wavenumbers.shape)


def fourier_transform(name_or_kernel: str | Kernel, wavenumbers: ArrayLike, dim: int = 3) -> FloatArray:
    """The Fourier transform of W(x, h=1) in ``dim`` = 1 or 3 dimensions at the given wavenumbers
    (in units of 1/h): ``2 int_0^R W(r) cos(k r) dr`` in 1D and ``4 pi int_0^R W(r) r^2 sin(k r)/(k r) dr``
    in 3D, by composite Gauss-Legendre quadrature (the kernel's pieces, graded towards 0, panels a
    third of a wavelength at the largest wavenumber asked for). The transform at k = 0 is 1."""
    if dim not in (1, 3):
        raise ValueError(f"`dim` must be 1 or 3 for the Fourier transform, got {dim!r}")
    k = kernel(name_or_kernel)
    waves = np.abs(np.asarray(wavenumbers, dtype=np.float64))
    if not np.all(np.isfinite(waves)):
        raise ValueError("`wavenumbers` must be finite")
    k_max = float(waves.max()) if waves.size else 1.0
    return _transform(k, dim, waves, k_max, _FT_ORDER)[0]


@dataclass(frozen=True)
class FourierSign:
    """The sign of a kernel's Fourier transform on (0, k_max] (wavenumbers in units of 1/h).

    Dehnen & Aly (2012): a kernel whose transform goes negative at some k admits the pairing
    instability. ``first_negative_k`` is where Ŵ(k) first crosses zero downwards (None if it stays
    non-negative on the range). A dip counts only where Ŵ(k) < 0 beyond the quadrature's error
    bound there (the difference of two quadrature orders plus rounding), and where the transform
    touches zero with high order (the B-splines at k = 2 pi) the crossing is only known to within
    ``first_negative_uncertainty``: the half-width of the interval on which |Ŵ(k)| is below that
    bound. ``noise`` is the largest error bound on the range, relative to Ŵ(0)."""

    dim: int
    k_max: float
    min_ratio: float  # min over the grid of Ŵ(k) / Ŵ(0)
    k_at_min: float
    first_negative_k: float | None
    first_negative_uncertainty: float | None
    noise: float

    @property
    def negative(self) -> bool:
        return self.first_negative_k is not None


def fourier_sign(
    name_or_kernel: str | Kernel, dim: int = 3, k_max: float = 40.0, samples: int = 4000
) -> FourierSign:
    """Scan Ŵ(k)/Ŵ(0) on ``samples`` wavenumbers in (0, k_max], bracket the first place where it
    is negative beyond its error bound, and refine both ends of the band where it is within the
    bound (the last k before the crossing where it is surely positive, the first where it is surely
    negative) by bisection; the crossing is the middle of that band."""
    if dim not in (1, 3):
        raise ValueError(f"`dim` must be 1 or 3 for the Fourier transform, got {dim!r}")
    if not (math.isfinite(k_max) and k_max > 0):
        raise ValueError(f"`k_max` must be finite and > 0, got {k_max!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 2:
        raise ValueError(f"`samples` must be an int >= 2, got {samples!r}")
    k = kernel(name_or_kernel)

    def evaluate(waves: FloatArray) -> tuple[FloatArray, FloatArray]:
        fine, scale = _transform(k, dim, waves, k_max, _FT_ORDER)
        coarse, _ = _transform(k, dim, waves, k_max, _FT_ORDER - 8)
        return fine, np.abs(fine - coarse) + 16.0 * np.finfo(float).eps * scale

    grid = np.linspace(0.0, k_max, samples + 1)
    value, bound = evaluate(grid)
    zero = float(value[0])
    ratio = value / zero
    at_min = int(np.argmin(ratio[1:])) + 1
    first: float | None = None
    uncertainty: float | None = None
    surely_negative = np.nonzero(value < -bound)[0]
    if surely_negative.size:
        j = int(surely_negative[0])
        i = int(np.nonzero(value[:j] > bound[:j])[0][-1])  # the last surely positive sample

        def refine(lo: float, hi: float, lo_side: bool) -> float:
            """Bisect [lo, hi] for the end of the band: where 'surely positive' stops (lo_side)
            or where 'surely negative' starts."""
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                v, b = evaluate(np.array([mid]))
                inside = v[0] > b[0] if lo_side else not v[0] < -b[0]
                lo, hi = (mid, hi) if inside else (lo, mid)
                if hi - lo <= 1e-13 * hi:
                    break
            return 0.5 * (lo + hi)

        last_positive = refine(float(grid[i]), float(grid[i + 1]), True)
        first_negative = refine(float(grid[j - 1]), float(grid[j]), False)
        first = 0.5 * (last_positive + first_negative)
        uncertainty = 0.5 * (first_negative - last_positive)
    noise = float(np.max(bound) / zero)
    return FourierSign(
        dim, float(k_max), float(ratio[at_min]), float(grid[at_min]), first, uncertainty, noise
    )


# -- the property table ---------------------------------------------------------------------------
@dataclass(frozen=True)
class KernelProperties:
    """Measured properties of one kernel in ``dim`` dimensions, with h = 1.

    Jumps are right limit minus left limit of W, dW/dx, d2W/dx2 along a line through the point
    (``jump_edge`` at |x| = R, ``jump_origin`` at x = 0); a radial profile cannot jump in an even
    order at the origin, so ``jump_origin[0]`` and ``jump_origin[2]`` are 0 by symmetry. Jumps the
    one-sided fits cannot tell from rounding are reported as 0. ``smoothness_order`` is k of C^k
    on R^D (-1: W itself jumps; None: no jump up to order ``smoothness_checked_to``)."""

    kernel: str
    label: str
    params: dict[str, float | bool]
    dim: int
    radius: float
    sigma: float
    edge_ratio: float  # W(R) / W(0)
    jump_edge: tuple[float, float, float]
    jump_origin: tuple[float, float, float]
    smoothness_order: int | None
    smoothness_checked_to: int
    smoothness: str
    first_jump_q: float | None
    moment2: float  # int |x|^2 W(x, h=1) d^D x
    moment4: float  # int |x|^4 W(x, h=1) d^D x
    resolution_ratio: float  # Dehnen & Aly H/h: R / (2 sigma), sigma^2 = moment2 / D
    fourier: FourierSign | None  # the 3D transform (in the 3D rows only)

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        if self.fourier is not None:
            out["fourier"]["negative"] = self.fourier.negative
        return out


def _significant(jump: Jump, sigma: float) -> float:
    return float(sigma * jump.jump) if jump.relative > _JUMP_TOLERANCE else 0.0


def _properties(k: Kernel, dim: int, fourier: FourierSign | None) -> KernelProperties:
    sigma = k.sigma(dim)
    found = {(j.q, j.order): j for j in jumps(k, dim)}
    radius = k.radius
    edge = tuple(_significant(found[(radius, order)], sigma) for order in (0, 1, 2))
    origin = (0.0, _significant(found[(0.0, 1)], sigma), 0.0)
    smooth = smoothness(k, dim)
    moment2 = k.moment(2, dim)
    return KernelProperties(
        kernel=k.name,
        label=kernel_label(k),
        params=k.params,
        dim=dim,
        radius=radius,
        sigma=sigma,
        edge_ratio=float(k.f(radius, dim)) / float(k.f(0.0, dim)),
        jump_edge=(edge[0], edge[1], edge[2]),
        jump_origin=origin,
        smoothness_order=smooth.order,
        smoothness_checked_to=smooth.checked_to,
        smoothness=str(smooth),
        first_jump_q=None if smooth.first_jump is None else float(smooth.first_jump.q),
        moment2=moment2,
        moment4=k.moment(4, dim),
        resolution_ratio=radius / (2.0 * math.sqrt(moment2 / dim)),
        fourier=fourier,
    )


def kernel_properties(
    kernels: Sequence[str | Kernel] | None = None,
    dims: Sequence[int] | None = None,
    k_max: float = 40.0,
) -> list[KernelProperties]:
    """The property table: one row per kernel (default: every kernel at its default parameters)
    and dimension (default 1, 2, 3), kernel-major. The 3D rows carry the 3D Fourier sign scanned
    on (0, ``k_max``]."""
    rows = []
    for k in _kernels(kernels):
        for dim in _dims(dims):
            rows.append(_properties(k, dim, fourier_sign(k, 3, k_max) if dim == 3 else None))
    return rows


def _g(value: float | None, digits: int = 4) -> str:
    if value is None:
        return "—"
    if value == 0:
        return "0"
    return f"{value:.{digits}g}"


def _first_negative(sign: FourierSign) -> str:
    if sign.first_negative_k is None:
        return f"never (k ≤ {sign.k_max:g})"
    spread = sign.first_negative_uncertainty or 0.0
    if spread > 5e-5 * sign.first_negative_k:
        return f"{sign.first_negative_k:.4f} ± {spread:.1g}"
    return f"{sign.first_negative_k:.4f}"


def property_table_markdown(rows: Sequence[KernelProperties]) -> str:
    """The property table as GitHub Markdown, with a note on the conventions below it."""
    header = (
        "| kernel | D | σ_D | W(R)/W(0) | [W] at R | [W′] at R | [W″] at R | [W′] at 0 | class on R^D "
        "| ∫\\|x\\|²W | ∫\\|x\\|⁴W | H/h (D&A) | 3D Ŵ < 0 first at k | min Ŵ/Ŵ(0) |"
    )
    lines = [header, "|" + "---|" * 14]
    for row in rows:
        first, lowest = (
            ("", "")
            if row.fourier is None
            else (_first_negative(row.fourier), f"{row.fourier.min_ratio:.3g}")
        )
        smooth = "C^∞" if row.smoothness_order is None else f"C^{row.smoothness_order}"
        if row.smoothness_order is not None and row.first_jump_q is not None:
            smooth += f" (q={row.first_jump_q:g})"
        lines.append(
            f"| {row.label} | {row.dim} | {row.sigma:.10g} | {_g(row.edge_ratio)} "
            f"| {_g(row.jump_edge[0])} | {_g(row.jump_edge[1])} | {_g(row.jump_edge[2])} "
            f"| {_g(row.jump_origin[1])} | {smooth} | {row.moment2:.5g} | {row.moment4:.5g} "
            f"| {row.resolution_ratio:.4f} | {first} | {lowest} |"
        )
    lines += [
        "",
        (
            "W(x, h) = σ_D/h^D f(|x|/h) on |x| ≤ R h, all numbers with h = 1. [g] at a point is the right "
            "limit minus the left limit of g along a line through it (at R: 0 − the inside value); W and "
            "W″ cannot jump at 0 by symmetry. The class is the lowest derivative order that jumps, less "
            "one (C^-1: W itself jumps), and where (q) it first jumps; C^∞ means no jump up to order "
            f"{max((r.smoothness_checked_to for r in rows), default=0)}. H/h (Dehnen & Aly 2012) is R "
            "over twice the standard deviation per axis, σ² = ∫|x|²W / D. The 3D Fourier transform Ŵ(k) "
            "(k in units of 1/h) is given in the 3D rows: where it first turns negative, and its minimum "
            "relative to Ŵ(0) on the scanned range; a kernel with Ŵ < 0 somewhere admits the pairing "
            "instability."
        ),
    ]
    return "\n".join(lines) + "\n"


# -- the printed prefactor ------------------------------------------------------------------------
@dataclass(frozen=True)
class PrefactorRow:
    """The paper's W_eps with its printed prefactor, in ``dim`` dimensions, at width ``eps``.

    The printed kernel is 1/(S_D d_W^D) delta_eps(|x|/d_W) (eq. (4) in 3D, S_3 = 4 pi; its
    dimension analogue with S_1 = 2, S_2 = 2 pi in 1D and 2D). With d_W = 2h, its prefactor is
    ``sigma_printed`` = 1/(S_D 2^D) in sphcore's form sigma_D / h^D f(q). ``integral`` is its
    integral over R^D; ``miss_factor`` = 1/integral is the factor by which it misses 1, equal to
    ``sigma_exact / sigma_printed``."""

    eps: float
    dim: int
    sigma_printed: float
    integral: float
    miss_factor: float
    sigma_exact: float

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def prefactor_table(
    eps_values: Sequence[float] = DEFAULT_EPS_VALUES, dims: Sequence[int] | None = None
) -> list[PrefactorRow]:
    """One row per eps and dimension, eps-major. The integral of the printed kernel is
    S_D sigma_printed int_0^R f(q) q^(D-1) dq, the radial moment of the library's W_eps."""
    rows = []
    for eps in eps_values:
        k = kernel("lorentzian", eps=eps)
        for dim in _dims(dims):
            printed = 1.0 / (SURFACE[dim] * D_W**dim)
            integral = SURFACE[dim] * printed * k.radial_moment(dim - 1, dim)
            rows.append(PrefactorRow(float(eps), dim, printed, integral, 1.0 / integral, k.sigma(dim)))
    return rows


def prefactor_table_markdown(rows: Sequence[PrefactorRow]) -> str:
    """The prefactor table as GitHub Markdown, with a note on the conventions below it."""
    lines = [
        (
            "| ε | D | printed prefactor σ (1/(S_D 2^D)) | ∫ printed W_ε dV | misses 1 by a factor "
            "| exact σ_D(ε) |"
        ),
        "|---|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row.eps:g} | {row.dim} | {row.sigma_printed:.6g} | {row.integral:.6g} "
            f"| {row.miss_factor:.5g} | {row.sigma_exact:.10g} |"
        )
    lines += [
        "",
        (
            "The paper's eq. (4) writes W_ε = δ_ε(|x|/d_W)/(4π d_W³) in 3D, with δ_ε(d) = ε/(π(ε² + d²)) "
            "on d ≤ 1 and ε in units of d_W. In 1D and 2D the table uses the dimension analogue "
            "1/(S_D d_W^D), S_1 = 2, S_2 = 2π (the paper gives only the 3D form). With d_W = 2h the "
            "printed prefactor is σ = 1/(S_D 2^D) in sphcore's W = σ_D/h^D f(|x|/h). The integral is by "
            "the library's quadrature of W_ε; the exact σ_D(ε) is what sphcore uses instead."
        ),
    ]
    return "\n".join(lines) + "\n"
