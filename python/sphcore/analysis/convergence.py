"""Measured convergence and consistency of SPH interpolation, kernel by kernel.

The set-up is the textbook one: a smooth periodic field on the unit box, particles on a lattice of
spacing ``dx`` (optionally each moved by a uniform random offset of up to ``disorder * dx`` per
axis), volumes ``dx^D`` (uniform density), and a support radius ``R h = support * dx`` held fixed
in units of the spacing, so that every kernel sees the same neighbours. The interpolant and its
gradient are evaluated at fixed random points (independent of the resolution) and compared with
the exact field.

Uncertainty: each series is measured on several realisations (seeds): each draws its own
evaluation points and, off the lattice, its own particle disorder. The error of a series is the L2
error pooled over the realisations' points; its spread is the range over the realisations.

Orders are quoted only where the measured range is asymptotic: the local slopes of successive
pairs, log(e_i+1 / e_i) / log(h_i+1 / h_i), must agree within :data:`ASYMPTOTIC_TOLERANCE` over the
finest three resolutions at least. The order is then the least-squares slope of log(error)
against log(h) over the longest run of finest resolutions whose local slopes agree that well,
fitted once to the pooled error and once to each realisation: the report quotes the mean and
standard deviation over the realisations. A series that fails the test has no order; its finest
local slope says where it is heading (an error that levels off at a fixed number of neighbours
heads to 0).

Methods: ``plain`` SPH summation, ``shepard`` (divided by the kernel sum; for gradients the
Bonet-Lok kernel-gradient correction takes its place) and ``linear`` (the reproducing-kernel
correction, exact for linear fields).

The paper's kernel W_eps has a width ``eps`` in units of its support d_W = 2h (the reading of its
proof, where eps multiplies d_W). Three schedules: eps fixed; eps proportional to h; eps
proportional to h^2 (both from eps_0 at the coarsest resolution). As a length, eps d_W, the first
is "eps = O(h)" and the second "eps = O(h^2)".
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from ..kernels import Kernel, kernel

__all__ = [
    "ASYMPTOTIC_TOLERANCE",
    "FIELDS",
    "ConvergenceCase",
    "ConvergenceSettings",
    "asymptotic_start",
    "fit_order",
    "lattice",
    "linear_field_gradient",
    "local_slopes",
    "partition_of_unity",
    "run_case",
]

FloatArray = NDArray[np.float64]
TWO_PI = 2.0 * math.pi
#: Successive local slopes that differ by more than this (max - min) are not asymptotic.
ASYMPTOTIC_TOLERANCE = 0.2
#: The fewest resolutions an order is fitted to (two local slopes).
MIN_FIT_POINTS = 3


@dataclass(frozen=True)
class Field:
    """A smooth periodic test field on the unit box and its gradient."""

    label: str
    value: Callable[[FloatArray], FloatArray]
    gradient: Callable[[FloatArray], FloatArray]


def _sin_product_value(x: FloatArray) -> FloatArray:
    result: FloatArray = np.prod(np.sin(TWO_PI * x), axis=1)
    return result


def _sin_product_gradient(x: FloatArray) -> FloatArray:
    s = np.sin(TWO_PI * x)
    c = np.cos(TWO_PI * x)
    grad = np.empty_like(x)
    for axis in range(x.shape[1]):
        others = np.prod(np.delete(s, axis, axis=1), axis=1) if x.shape[1] > 1 else 1.0
        grad[:, axis] = TWO_PI * c[:, axis] * others
    return grad


FIELDS = {
    1: Field("sin(2 pi x)", _sin_product_value, _sin_product_gradient),
    2: Field("sin(2 pi x) sin(2 pi y)", _sin_product_value, _sin_product_gradient),
    3: Field("sin(2 pi x) sin(2 pi y) sin(2 pi z)", _sin_product_value, _sin_product_gradient),
}


@dataclass(frozen=True)
class ConvergenceSettings:
    """Resolutions (particles per axis) per dimension, and the fixed parts of the set-up."""

    resolutions: dict[int, tuple[int, ...]]
    resolved_resolutions: dict[int, tuple[int, ...]]  # for the resolved support (box > 2 R h)
    support: float = 2.4  # R h in units of the spacing: ~ 5, 18 and 58 neighbours in 1, 2, 3 D
    resolved_support: float = 10.0  # enough to sample W_eps's core (eps d_W = 1 spacing at eps = 0.1)
    points: int = 2000  # evaluation points per realisation
    realisations: int = 4  # seeds: evaluation points and disorder drawn anew for each
    disorders: tuple[float, ...] = (0.0, 0.1, 0.3)
    eps0: float = 0.1
    # Where the resolved-support series runs. Not in 3D: there h = 5 spacings, and |k| h stays near 1
    # or above at every affordable resolution (see :func:`resolved_reach`), where the smoothing error
    # is not yet in its h^2 regime and is larger than the summation error that tells the methods apart.
    resolved_dims: tuple[int, ...] = (1, 2)

    @classmethod
    def quick(cls) -> ConvergenceSettings:
        return cls(
            {1: (32, 64, 128, 256, 512), 2: (16, 24, 40, 64, 100, 160), 3: (8, 10, 12, 16, 20)},
            {1: (64, 128, 256, 512, 1024), 2: (24, 48, 96, 240), 3: (24, 28, 32, 36, 40)},
            points=1000,
            realisations=3,
        )

    @classmethod
    def full(cls) -> ConvergenceSettings:
        return cls(
            {
                1: (32, 64, 128, 256, 512, 1024, 2048),
                2: (16, 24, 32, 48, 64, 96, 128, 160),
                3: (8, 12, 16, 24, 32, 48, 64, 80),
            },
            {
                1: (64, 128, 256, 512, 1024, 2048, 4096),
                2: (24, 32, 48, 64, 96, 128, 192, 256),
                3: (24, 28, 32, 40, 48, 56),
            },
            points=2000,
            realisations=4,
        )


def resolved_reach(settings: ConvergenceSettings, dim: int, k_h: float = 0.3) -> dict[str, float]:
    """What the resolved support asks of a ``dim``-D lattice: the neighbours in the support, |k| h
    at the finest resolved resolution (|k| = 2 pi sqrt(dim), the test field's wave number; the
    support radius is 2h for the kernels of this series), and the particles per axis and in all
    needed to bring |k| h down to ``k_h``."""
    wave_number = TWO_PI * math.sqrt(dim)
    spacings_per_h = settings.resolved_support / 2.0
    finest = max(settings.resolved_resolutions.get(dim, (0,)))
    ball = {1: 2.0, 2: math.pi, 3: 4.0 * math.pi / 3.0}[dim]
    needed = math.ceil(wave_number * spacings_per_h / k_h)
    return {
        "neighbours": ball * settings.resolved_support**dim,
        "finest": float(finest),
        "k_h_finest": wave_number * spacings_per_h / finest if finest else float("nan"),
        "k_h_target": k_h,
        "per_axis_needed": float(needed),
        "particles_needed": float(needed**dim),
    }


@dataclass
class ConvergenceCase:
    """One line of a log-log plot: errors against h for one kernel, set-up and method, pooled over
    the realisations, with the order where the range is asymptotic (see the module's notes)."""

    dim: int
    kernel: str
    params: dict[str, Any]
    eps_schedule: str | None
    disorder: float
    method: str
    quantity: str  # "value" or "gradient"
    support: float = 2.4  # R h in lattice spacings
    resolutions: list[int] = field(default_factory=list)
    h: list[float] = field(default_factory=list)
    l2: list[float] = field(default_factory=list)  # pooled over the realisations
    linf: list[float] = field(default_factory=list)  # the largest over the realisations
    l2_realisations: list[list[float]] = field(default_factory=list)  # [realisation][resolution]
    local_slopes: list[float] = field(default_factory=list)  # of the pooled L2 error, coarse to fine
    fit_from: int | None = None  # the first resolution of the asymptotic range; None: not asymptotic
    order_l2: float = float("nan")  # fitted to the pooled error over the asymptotic range
    order_l2_error: float = float("nan")  # that fit's standard error
    order_l2_mean: float = float("nan")  # over the realisations, each fitted over the same range
    order_l2_std: float = float("nan")
    order_l2_min: float = float("nan")
    order_l2_max: float = float("nan")
    order_linf: float = float("nan")  # the pooled L-infinity error, over the same range
    order_linf_error: float = float("nan")

    @property
    def label(self) -> str:
        params = ", ".join(f"{k}={v:g}" for k, v in self.params.items() if not isinstance(v, bool))
        name = f"{self.kernel}({params})" if params else self.kernel
        if self.eps_schedule:
            name += f" [eps {self.eps_schedule}]"
        return name

    @property
    def realisations(self) -> int:
        return len(self.l2_realisations)

    @property
    def asymptotic(self) -> bool:
        return self.fit_from is not None

    @property
    def finest_slope(self) -> float:
        return self.local_slopes[-1] if self.local_slopes else float("nan")

    def quoted_order(self) -> str:
        """The order as the report quotes it: "1.99 ± 0.01" (mean ± standard deviation over the
        realisations), or, off the asymptotic range, the finest local slope marked "†"."""
        if not self.asymptotic:
            return f"{self.finest_slope:.2f} †"
        spread = self.order_l2_std if math.isfinite(self.order_l2_std) else 0.0
        return f"{self.order_l2_mean:.2f} ± {spread:.2f}"

    def describe_order(self) -> str:
        """The order in a sentence: "1.99 ± 0.01 (4 seeds, resolutions 64-1024)" or "not
        asymptotic (local slopes 1.87, 1.17, 0.24, 0.03)"."""
        if not self.asymptotic:
            return "not asymptotic (local slopes " + ", ".join(f"{s:.2f}" for s in self.local_slopes) + ")"
        first = self.resolutions[self.fit_from or 0]
        return (
            f"{self.quoted_order()} ({self.realisations} seeds, {first}-{self.resolutions[-1]} "
            "particles per axis)"
        )

    def finish(self) -> None:
        """Pools the realisations, takes the local slopes and fits the order over the asymptotic range."""
        errors = np.asarray(self.l2_realisations, dtype=float)
        self.l2 = [float(x) for x in np.sqrt(np.mean(errors**2, axis=0))]
        self.local_slopes = local_slopes(self.h, self.l2)
        self.fit_from = asymptotic_start(self.local_slopes)
        if self.fit_from is None:
            return
        tail = slice(self.fit_from, None)
        self.order_l2, self.order_l2_error = fit_order(self.h[tail], self.l2[tail])
        self.order_linf, self.order_linf_error = fit_order(self.h[tail], self.linf[tail])
        each = np.array([fit_order(self.h[tail], list(row[tail]))[0] for row in errors])
        self.order_l2_mean = float(np.mean(each))
        self.order_l2_std = float(np.std(each, ddof=1)) if each.size > 1 else float("nan")
        self.order_l2_min, self.order_l2_max = float(np.min(each)), float(np.max(each))

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["label"] = self.label
        out["asymptotic"] = self.asymptotic
        return out


def fit_order(h: Sequence[float], error: Sequence[float]) -> tuple[float, float]:
    """Least-squares order p in error ~ C h^p, with its standard error (NaN for < 3 points)."""
    x = np.log(np.asarray(h, dtype=float))
    y = np.log(np.asarray(error, dtype=float))
    good = np.isfinite(y)
    x, y = x[good], y[good]
    if x.size < 2:
        return float("nan"), float("nan")
    slope, intercept = np.polyfit(x, y, 1)
    if x.size < 3:
        return float(slope), float("nan")
    residual = y - (slope * x + intercept)
    standard_error = math.sqrt(float(residual @ residual) / (x.size - 2) / float(((x - x.mean()) ** 2).sum()))
    return float(slope), standard_error


def local_slopes(h: Sequence[float], error: Sequence[float]) -> list[float]:
    """log(e_i+1 / e_i) / log(h_i+1 / h_i) for each successive pair, in the order given."""
    x = np.log(np.asarray(h, dtype=float))
    y = np.log(np.asarray(error, dtype=float))
    return [float(v) for v in np.diff(y) / np.diff(x)]


def asymptotic_start(slopes: Sequence[float], tolerance: float = ASYMPTOTIC_TOLERANCE) -> int | None:
    """The first resolution of the longest run of finest resolutions (at least
    :data:`MIN_FIT_POINTS`) whose local slopes differ by at most ``tolerance``; None when the
    finest ones already disagree (or are not finite)."""
    slopes = list(slopes)
    need = MIN_FIT_POINTS - 1
    if len(slopes) < need or not all(math.isfinite(s) for s in slopes[-need:]):
        return None
    start = len(slopes) - need
    if max(slopes[start:]) - min(slopes[start:]) > tolerance:
        return None
    while start > 0 and math.isfinite(slopes[start - 1]):
        run = slopes[start - 1 :]
        if max(run) - min(run) > tolerance:
            break
        start -= 1
    return start


def lattice(dim: int, n: int, disorder: float, rng: np.random.Generator) -> FloatArray:
    """n^dim particles on the cell-centred lattice of the unit box, each moved by up to
    ``disorder`` spacings per axis (uniformly), wrapped back into [0, 1)."""
    axis = (np.arange(n) + 0.5) / n
    grid = np.stack(np.meshgrid(*([axis] * dim), indexing="ij"), axis=-1).reshape(-1, dim)
    if disorder > 0:
        grid = grid + rng.uniform(-disorder, disorder, size=grid.shape) / n
    return np.asarray(np.mod(grid, 1.0), dtype=np.float64)


def _kernel_for(name: str, params: dict[str, Any], schedule: str | None, h_ratio: float) -> Kernel:
    """The kernel at one resolution; ``h_ratio`` = h / h_coarsest for the eps schedules."""
    if schedule is None or schedule == "fixed":
        return kernel(name, **params)
    eps = float(params["eps"])
    if schedule == "proportional to h":
        return kernel(name, **{**params, "eps": eps * h_ratio})
    if schedule == "proportional to h^2":
        return kernel(name, **{**params, "eps": eps * h_ratio**2})
    raise ValueError(f"unknown eps schedule {schedule!r}")


def _engine() -> Any:
    from .. import Interpolator  # the neighbour-sum engine

    return Interpolator


VALUE_METHODS: dict[str, dict[str, Any]] = {
    "plain": {},
    "shepard": {"normalize": True},
    "linear": {"correction": "linear"},
}
GRADIENT_METHODS: dict[str, dict[str, Any]] = {
    "plain": {},
    "bonet_lok": {"correction": "bonet_lok"},
    "linear": {"correction": "linear"},
}


def run_case(
    dim: int,
    kernel_name: str,
    params: dict[str, Any],
    disorder: float,
    settings: ConvergenceSettings,
    seed: int,
    eps_schedule: str | None = None,
    support: float | None = None,
) -> list[ConvergenceCase]:
    """Every method, for values and gradients, over the resolutions of ``dim``, on
    ``settings.realisations`` realisations: realisation r draws its evaluation points from the seed
    sequence (seed, r, dim, 0) and the disorder of resolution n from (seed, r, dim, n, disorder in
    thousandths). ``support`` (R h in spacings) defaults to the settings' value."""
    resolved = support is not None and support != settings.support
    support = settings.support if support is None else support
    interpolator = _engine()
    fld = FIELDS[dim]
    cases = {
        (quantity, method): ConvergenceCase(
            dim, kernel_name, dict(params), eps_schedule, disorder, method, quantity, support
        )
        for quantity, methods in (("value", VALUE_METHODS), ("gradient", GRADIENT_METHODS))
        for method in methods
    }
    resolutions = (settings.resolved_resolutions if resolved else settings.resolutions)[dim]
    box = [1.0] * dim
    for case in cases.values():
        case.resolutions = list(resolutions)
        case.l2_realisations = [[] for _ in range(settings.realisations)]
        case.linf = [0.0] * len(resolutions)
    # The same evaluation points at every resolution of a realisation, and the exact field there.
    evaluations = [
        np.random.default_rng([seed, realisation, dim, 0]).uniform(0.0, 1.0, size=(settings.points, dim))
        for realisation in range(settings.realisations)
    ]
    exact = [{"value": fld.value(at), "gradient": fld.gradient(at)} for at in evaluations]
    for index, n in enumerate(resolutions):
        spacing = 1.0 / n
        k = _kernel_for(kernel_name, params, eps_schedule, (1.0 / n) / (1.0 / resolutions[0]))
        h = support * spacing / k.radius
        for case in cases.values():
            case.h.append(h)
        for realisation, evaluation in enumerate(evaluations):
            rng = np.random.default_rng([seed, realisation, dim, n, round(float(disorder) * 1000)])
            positions = lattice(dim, n, disorder, rng)
            values = fld.value(positions)
            volumes = np.full(positions.shape[0], spacing**dim)
            engine = interpolator(positions, h, kernel=k, box=box)
            for quantity, methods in (("value", VALUE_METHODS), ("gradient", GRADIENT_METHODS)):
                for method, options in methods.items():
                    if quantity == "value":
                        result = engine.interpolate(values, evaluation, volumes=volumes, **options)
                        err = result - exact[realisation]["value"]
                    else:
                        result = engine.gradient(values, evaluation, volumes=volumes, **options)
                        # relative to the gradient's amplitude
                        err = np.linalg.norm(result - exact[realisation]["gradient"], axis=1) / TWO_PI
                    case = cases[(quantity, method)]
                    case.l2_realisations[realisation].append(float(np.sqrt(np.mean(err**2))))
                    case.linf[index] = max(case.linf[index], float(np.max(np.abs(err))))
    for case in cases.values():
        case.finish()
    return list(cases.values())


def linear_field_gradient(
    kernel_or_name: str | Kernel,
    dim: int = 1,
    n: int = 64,
    disorder: float = 0.0,
    seed: int = 0,
    support: float = 2.4,
    **params: Any,
) -> dict[str, float]:
    """The SPH gradient of the linear field f = x (exact gradient 1) in the interior of an open
    lattice: plain summation and the linear correction. A kernel that does not vanish at its edge
    loses the boundary term of the integration by parts, and its plain gradient misses 1."""
    k = kernel(kernel_or_name, **params)
    rng = np.random.default_rng([seed, dim, n])
    positions = lattice(dim, n, disorder, rng)
    spacing = 1.0 / n
    volumes = np.full(positions.shape[0], spacing**dim)
    h = support * spacing / k.radius
    centre = np.full((1, dim), 0.5)
    values = positions[:, 0].copy()
    engine = _engine()(positions, h, kernel=k)
    plain = engine.gradient(values, centre, volumes=volumes)[0, 0]
    linear = engine.gradient(values, centre, volumes=volumes, correction="linear")[0, 0]
    return {"plain": float(plain), "linear": float(linear)}


def partition_of_unity(
    names: Sequence[tuple[str, dict[str, Any]]],
    dim: int,
    supports: Sequence[float],
    seed: int = 0,
    n: int | None = None,
    points: int = 2000,
) -> dict[str, dict[float, float]]:
    """max |sum_j V_j W(y - x_j) - 1| over random points y of the periodic lattice, for each
    kernel and support radius (in spacings): how many neighbours a kernel needs before plain SPH
    reproduces a constant."""
    interpolator = _engine()
    n = n or {1: 128, 2: 48, 3: 24}[dim]
    positions = lattice(dim, n, 0.0, np.random.default_rng(seed))
    volumes = np.full(positions.shape[0], n**-dim)
    ones = np.ones(positions.shape[0])
    at = np.random.default_rng([seed, dim, 1]).uniform(0.0, 1.0, size=(points, dim))
    out: dict[str, dict[float, float]] = {}
    for name, params in names:
        k = kernel(name, **params)
        row = {}
        for support in supports:
            engine = interpolator(positions, support / n / k.radius, kernel=k, box=[1.0] * dim)
            row[float(support)] = float(np.max(np.abs(engine.interpolate(ones, at, volumes=volumes) - 1.0)))
        out[_label(k)] = row
    return out


def _label(k: Kernel) -> str:
    params = ", ".join(f"{key}={value:g}" for key, value in k.params.items() if not isinstance(value, bool))
    return f"{k.name}({params})" if params else k.name


def summary_orders(cases: Iterable[ConvergenceCase]) -> dict[str, float]:
    """order_l2 by 'dim/kernel/disorder/method/quantity' key, for verdicts and JSON."""
    return {f"{c.dim}/{c.label}/{c.disorder:g}/{c.method}/{c.quantity}": c.order_l2 for c in cases}
