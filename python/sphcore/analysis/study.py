"""sphcore's main job: the study that tests the claims of Yuan, Fu & Yu on W_eps, measured.

    result = run_study(StudyOptions(quick=True))     # every number, computed now
    paths = write_report(result, "report")          # report.md, report.html, results.json, PNGs

Stages: the paper's figures; the kernel property table; the printed prefactor; convergence of
interpolation and gradients on lattices and disordered particles with plain SPH, Shepard /
Bonet-Lok and the linear correction; W_eps with its three eps schedules; the gradient of a linear
field; the verdicts, each decided by numbers from the stages before it.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .. import __version__
from ..kernels import kernel, kernel_names
from . import convergence as conv
from .document import BulletList, Document, Figure, Heading, Paragraph, Table
from .progress import Progress

__all__ = ["StudyOptions", "StudyResult", "Verdict", "run_study", "write_report"]

#: The paper whose claims the study tests.
PAPER = (
    'D. Yuan, H. Fu, J. Yu, "An Infinity Differentiable Weight Function for Smoothed Particle '
    'Hydrodynamics Approaches", International Journal of Engineering Research and Development '
    "7(3), 93-97 (May 2013)"
)

PAPER_KERNELS: list[tuple[str, dict[str, Any]]] = [
    ("cubic_spline_liu", {}),
    ("quartic_spline_efg", {}),
    ("exponential", {}),
    ("lorentzian", {}),
]
#: Kernels of the convergence study besides the paper's four (W_eps and M4 are always included:
#: the verdicts are about the one and measured against the other).
CONVERGENCE_EXTRA_QUICK = ["lorentzian_smooth", "m4", "wendland_c2"]
CONVERGENCE_EXTRA_FULL = ["lorentzian_smooth", "m4", "m5", "wendland_c2", "wendland_c4", "gaussian"]
#: Kernels measured again with a support wide enough to sample W_eps's core.
RESOLVED_KERNELS = ["lorentzian", "lorentzian_smooth", "m4", "wendland_c2"]
EPS_SCHEDULES = ("fixed", "proportional to h", "proportional to h^2")
PU_SUPPORTS = (2.4, 3.0, 4.0, 6.0, 10.0)


@dataclass(frozen=True)
class StudyOptions:
    quick: bool = False
    kernels: tuple[str, ...] | None = None  # narrows the tables and plots
    dims: tuple[int, ...] = (1, 2, 3)
    seed: int = 0

    def __post_init__(self) -> None:
        for dim in self.dims:
            if dim not in (1, 2, 3):
                raise ValueError(f"`dims` must be among 1, 2, 3, got {dim}")
        if not self.dims:
            raise ValueError("`dims` must name at least one dimension")
        if self.kernels is not None:
            for name in self.kernels:
                kernel(name)  # raises ValueError for an unknown name
            if not self.kernels:
                raise ValueError("`kernels` must name at least one kernel")


@dataclass
class Verdict:
    claim: str
    verdict: str  # "holds", "holds partly", "does not hold"
    evidence: str
    instead: str


@dataclass
class StudyResult:
    options: StudyOptions
    properties: list[Any] = field(default_factory=list)
    prefactor: list[Any] = field(default_factory=list)
    convergence: list[conv.ConvergenceCase] = field(default_factory=list)
    resolved: list[conv.ConvergenceCase] = field(default_factory=list)
    partition_of_unity: dict[int, dict[str, dict[float, float]]] = field(default_factory=dict)
    eps_schedules: list[conv.ConvergenceCase] = field(default_factory=list)
    linear_field: dict[str, dict[str, float]] = field(default_factory=dict)
    checks: dict[str, float] = field(default_factory=dict)
    verdicts: list[Verdict] = field(default_factory=list)
    figures: list[Any] = field(default_factory=list)  # FigureFile, written by write_report

    def as_dict(self) -> dict[str, Any]:
        return {
            "sphcore_version": __version__,
            "paper": PAPER,
            "options": asdict(self.options),
            "properties": [p.as_dict() for p in self.properties],
            "prefactor": [p.as_dict() for p in self.prefactor],
            "convergence": [c.as_dict() for c in self.convergence],
            "convergence_resolved": [c.as_dict() for c in self.resolved],
            "partition_of_unity": {
                str(dim): {label: {f"{s:g}": v for s, v in row.items()} for label, row in table.items()}
                for dim, table in self.partition_of_unity.items()
            },
            "eps_schedules": [c.as_dict() for c in self.eps_schedules],
            "linear_field": self.linear_field,
            "checks": self.checks,
            "verdicts": [asdict(v) for v in self.verdicts],
            "figures": [{"key": f.key, "file": Path(f.path).name, "caption": f.title} for f in self.figures],
        }


# -- running --------------------------------------------------------------------------------------
def _convergence_kernels(options: StudyOptions) -> list[tuple[str, dict[str, Any]]]:
    extra = CONVERGENCE_EXTRA_QUICK if options.quick else CONVERGENCE_EXTRA_FULL
    chosen = PAPER_KERNELS + [(name, {}) for name in extra]
    if options.kernels is not None:
        wanted = {kernel(name).name for name in options.kernels} | {"lorentzian", "m4"}
        chosen = [(n, p) for n, p in chosen if n in wanted]
        chosen += [(kernel(n).name, {}) for n in options.kernels if kernel(n).name not in {c[0] for c in chosen}]
    return chosen


def _table_kernels(options: StudyOptions) -> list[str]:
    return list(options.kernels) if options.kernels is not None else kernel_names()


def run_study(options: StudyOptions | None = None, progress: bool = True) -> StudyResult:
    """Runs every stage of the study (figures are drawn by :func:`write_report`)."""
    from .properties import kernel_properties, prefactor_table

    options = options or StudyOptions()
    settings = conv.ConvergenceSettings.quick() if options.quick else conv.ConvergenceSettings.full()
    conv_kernels = _convergence_kernels(options)
    jobs: list[tuple[str, Callable[[], Any]]] = []
    result = StudyResult(options)

    def properties() -> None:
        result.properties = kernel_properties(_table_kernels(options), list(options.dims))

    def prefactor() -> None:
        result.prefactor = prefactor_table(dims=list(options.dims))

    jobs.append(("kernel property table", properties))
    jobs.append(("printed prefactor", prefactor))
    for dim in options.dims:
        for name, params in conv_kernels:
            for disorder in settings.disorders:
                def one(dim: int = dim, name: str = name, params: dict[str, Any] = params, disorder: float = disorder) -> None:
                    result.convergence += conv.run_case(dim, name, params, disorder, settings, options.seed)

                jobs.append((f"convergence {dim}D {name} disorder {disorder:g}", one))
    resolved_kernels = [n for n in RESOLVED_KERNELS if n in {c[0] for c in conv_kernels}]
    resolved_dims = [d for d in options.dims if d in settings.resolved_dims]
    for dim in resolved_dims:
        for name in resolved_kernels:
            for disorder in settings.disorders:
                def wide(dim: int = dim, name: str = name, disorder: float = disorder) -> None:
                    result.resolved += conv.run_case(
                        dim, name, {}, disorder, settings, options.seed, support=settings.resolved_support
                    )

                jobs.append((f"resolved support {dim}D {name} disorder {disorder:g}", wide))
    for dim in resolved_dims:
        for schedule in EPS_SCHEDULES[1:]:
            for disorder in settings.disorders:
                def sched(dim: int = dim, schedule: str = schedule, disorder: float = disorder) -> None:
                    result.eps_schedules += conv.run_case(
                        dim, "lorentzian", {"eps": settings.eps0}, disorder, settings, options.seed, schedule,
                        support=settings.resolved_support,
                    )

                jobs.append((f"W_eps eps {schedule} {dim}D disorder {disorder:g}", sched))
    for dim in options.dims:
        def unity(dim: int = dim) -> None:
            names: list[tuple[str, dict[str, Any]]] = [(n, {}) for n in _table_kernels(options)]
            names.append(("lorentzian", {"eps": 0.01}))
            result.partition_of_unity[dim] = conv.partition_of_unity(names, dim, PU_SUPPORTS, options.seed)

        jobs.append((f"partition of unity {dim}D", unity))

    def linear() -> None:
        result.linear_field = _linear_field_checks(options.seed)

    jobs.append(("gradient of a linear field", linear))
    bar = Progress(len(jobs) + 1, enabled=progress)
    try:
        for stage, job in jobs:
            bar.begin(stage)
            job()
            bar.advance()
        bar.begin("verdicts")
        result.checks = _checks()
        result.verdicts = verdicts(result, settings)
        bar.advance()
    finally:
        bar.close()
    return result


def _linear_field_checks(seed: int) -> dict[str, dict[str, float]]:
    """The SPH gradient of f = x in the interior, with the kernel's core well resolved (40 spacings
    per support radius in 1D and 2D, 20 in 3D, so that what is measured is the kernel, not the
    sampling)."""
    out: dict[str, dict[str, float]] = {}
    for label, name, params in (
        ("W_eps (eps=0.1)", "lorentzian", {"eps": 0.1}),
        ("lorentzian_smooth (eps=0.1)", "lorentzian_smooth", {"eps": 0.1}),
        ("m4", "m4", {}),
    ):
        for dim, n, support in ((1, 4000, 40.0), (2, 400, 40.0), (3, 80, 20.0)):
            lattice = conv.linear_field_gradient(name, dim, n, 0.0, seed, support=support, **params)
            disordered = conv.linear_field_gradient(name, dim, n, 0.3, seed, support=support, **params)
            out[f"{label} {dim}D"] = {
                "lattice_plain": lattice["plain"],
                "lattice_linear": lattice["linear"],
                "disordered_plain": disordered["plain"],
                "disordered_linear": disordered["linear"],
            }
    return out


def _checks() -> dict[str, float]:
    """Numbers the verdicts quote that need no tables: W_eps's positivity, compactness and
    normalisation at the paper's eps = 0.1."""
    w = kernel("lorentzian", eps=0.1)
    q = np.linspace(0.0, w.radius, 2001)
    beyond = np.linspace(w.radius * (1 + 1e-12), 3 * w.radius, 2001)
    return {
        "W_eps_min_over_support_relative": float(np.min(w.f(q)) / w.f(0.0)),
        "W_eps_max_beyond_support": float(np.max(np.abs(w.W(beyond, 1.0, 3)))),
        "W_eps_normalisation_error_3d": abs(w.moment(0, 3) - 1.0),
        "W_eps_second_moment_3d": w.moment(2, 3),
        "W_eps_fourth_moment_3d": w.moment(4, 3),
    }


# -- verdicts -------------------------------------------------------------------------------------
def _case(
    cases: Sequence[conv.ConvergenceCase], dim: int, name: str, disorder: float, method: str, quantity: str
) -> conv.ConvergenceCase | None:
    for c in cases:
        if (c.dim, c.kernel, c.disorder, c.method, c.quantity) == (dim, name, disorder, method, quantity):
            return c
    return None


def _order(c: conv.ConvergenceCase | None) -> str:
    return "n/a" if c is None else f"{c.order_l2:.2f} ± {c.order_l2_error:.2f}"


def verdicts(result: StudyResult, settings: conv.ConvergenceSettings) -> list[Verdict]:
    """Each claim of the paper, decided by the numbers measured above."""
    props = {(p.kernel, p.dim): p for p in result.properties}
    top_dim = max(result.options.dims)
    w_eps = props.get(("lorentzian", top_dim))
    smooth = props.get(("lorentzian_smooth", top_dim))
    w3 = props.get(("exponential", top_dim))
    from .smoothness import smoothness

    w_eps_smooth = w_eps.smoothness if w_eps else str(smoothness("lorentzian", top_dim))
    w_eps_edge = w_eps.edge_ratio if w_eps else float(kernel("lorentzian").f(2.0) / kernel("lorentzian").f(0.0))
    smooth_class = smooth.smoothness if smooth else str(smoothness("lorentzian_smooth", top_dim))
    pre = {(r.eps, r.dim): r for r in result.prefactor}
    pre_dims = sorted({r.dim for r in result.prefactor})
    eps_list = sorted({r.eps for r in result.prefactor})
    pre3 = pre.get((0.1, 3)) or pre.get((0.1, pre_dims[-1]))
    checks = result.checks
    out: list[Verdict] = []

    out.append(Verdict(
        "W_eps is infinitely differentiable",
        "does not hold",
        f"measured on R^{top_dim}: {w_eps_smooth}; W jumps at the support edge by W(R)/W(0) = "
        f"{w_eps_edge:.4g} = eps^2/(1+eps^2) at eps = 0.1. It is smooth only inside its support"
        + (f"; the paper's W3 is {w3.smoothness.split(' ')[0]} too, with a cusp at 0 as well (dW/dx jumps by "
           f"{w3.jump_origin[1]:.4g} there)" if w3 else "") + ".",
        f"`lorentzian_smooth` (W_eps times a C-infinity bump), measured {smooth_class}; Wendland C4/C6 where "
        "pairing stability matters too (their 3D Fourier transforms stay positive).",
    ))
    out.append(Verdict(
        "(3a) positivity W > 0 on the support",
        "holds",
        f"min W / W(0) over the support = {checks['W_eps_min_over_support_relative']:.4g} > 0.",
        "—",
    ))
    out.append(Verdict(
        "(3b) compact support",
        "holds",
        f"max |W| beyond R = 2h: {checks['W_eps_max_beyond_support']:.1g}.",
        "—",
    ))
    if pre3 is not None:
        out.append(Verdict(
            "(3c) unity, with the printed prefactor 1/(4 pi d_W^3)",
            "does not hold",
            f"the printed W_eps integrates to {pre3.integral:.4g} in {pre3.dim}D at eps = 0.1 (misses 1 by a "
            f"factor {pre3.miss_factor:.4g}); sphcore's exact sigma_D(eps) integrates to 1 within "
            f"{checks['W_eps_normalisation_error_3d']:.1e}.",
            "the exact sigma_D(eps) (closed form in every dimension), as `sphcore.kernel('lorentzian', eps=...)` uses.",
        ))
        out.append(Verdict(
            "(3d) delta-function behaviour as h -> 0",
            "holds partly",
            f"only once normalised: with the printed prefactor W -> {pre3.integral:.4g} delta in {pre3.dim}D "
            "at eps = 0.1; with the exact sigma_D the normalised fixed-shape kernel tends to delta as h -> 0. "
            "Shrinking eps at fixed d_W does not concentrate it: in 3D int |x|^2 W = "
            + ", ".join(f"{kernel('lorentzian', eps=e).moment(2, 3):.3g}" for e in (0.1, 0.03, 0.01))
            + " h^2 at eps = 0.1, 0.03, 0.01 (the 1/d^2 tail spreads the mass over the support).",
            "the exact normalisation.",
        ))
        series = ", ".join(f"{pre[(e, pre3.dim)].integral:.3g} (eps={e:g})" for e in eps_list if (e, pre3.dim) in pre)
        limit_1d = ""
        if pre3.dim != 1 and (eps_list[0], 1) in pre:
            limit_1d = (f"; in 1D (prefactor 1/(2 d_W)) it tends to 1/2: {pre[(eps_list[0], 1)].integral:.4g} "
                        f"at eps = {eps_list[0]:g}")
        out.append(Verdict(
            "asymptotic unity when eps = O(h)",
            "does not hold",
            f"the integral of the printed kernel depends on eps alone (not on h) and does not tend to 1 as eps -> 0, "
            f"in {pre3.dim}D: {series}{limit_1d}.",
            "normalise exactly for every eps; then unity holds for every h, not only asymptotically.",
        ))
    out.append(Verdict(
        "(3e) smoothness W in C^p, p >= 1",
        "does not hold",
        f"on R^{top_dim}: {w_eps_smooth} (the edge jump); inside the support it is C-infinity.",
        f"`lorentzian_smooth` ({smooth_class}).",
    ))

    # C1 consistency
    lf = result.linear_field
    weps_1d = lf.get("W_eps (eps=0.1) 1D")
    m4_1d = lf.get("m4 1D")
    weps_2d = lf.get("W_eps (eps=0.1) 2D")
    if weps_1d and m4_1d:
        evidence = (
            "the continuous condition (first moment = x) holds in the interior for every symmetric kernel at any "
            "eps, so Theorem 1 says nothing specific to W_eps and fails near a boundary. The SPH sum is not "
            f"C1-consistent: the plain SPH gradient of f = x (exact 1) on a resolved 1D lattice is "
            f"{weps_1d['lattice_plain']:.4f} with W_eps (the edge jump drops the boundary term)"
            + (f", {weps_2d['lattice_plain']:.4f} in 2D" if weps_2d else "")
            + f", against {m4_1d['lattice_plain']:.6f} with M4; on 30%-disordered particles "
            f"{weps_1d['disordered_plain']:.4f}. The linear correction gives {weps_1d['lattice_linear']:.12f} "
            f"(lattice) and {weps_1d['disordered_linear']:.12f} (disordered)."
        )
        out.append(Verdict(
            "C1 consistency when eps = O(h^2), d_W = O(h) (Theorem 1)",
            "holds partly",
            evidence,
            "the linear reproducing-kernel correction (`correction='linear'`), exact for linear fields with any kernel.",
        ))

    # accuracy claims, on the resolved support (W_eps's core sampled) and at the usual one
    dims = result.options.dims
    d0 = min(dims)
    wide = result.resolved
    lattice_w = _case(wide, d0, "lorentzian", 0.0, "plain", "value")
    lattice_m4 = _case(wide, d0, "m4", 0.0, "plain", "value")
    dis_w = _case(wide, d0, "lorentzian", 0.3, "plain", "value")
    lin_w = _case(wide, d0, "lorentzian", 0.3, "linear", "value")
    usual_w = _case(result.convergence, d0, "lorentzian", 0.0, "plain", "value")
    pu = result.partition_of_unity.get(d0, {})
    pu_w = pu.get("lorentzian(eps=0.1)", {})
    pu_m4 = pu.get("m4", {})
    pu_text = ""
    if pu_w:
        pu_text = (
            f" At the usual support of {settings.support:g} spacings W_eps misses a constant by "
            f"{pu_w.get(settings.support, float('nan')):.0%} on a lattice (M4: {pu_m4.get(settings.support, float('nan')):.1e}) "
            f"and needs {max(pu_w):g} spacings to come within {pu_w[max(pu_w)]:.1e}"
            + (f"; its plain interpolation error there stays at {usual_w.l2[-1]:.2g}" if usual_w else "") + "."
        )
    if lattice_w is not None and dis_w is not None:
        per_dim = []
        lattice_orders = []
        for dim in sorted({c.dim for c in wide}):
            lw = _case(wide, dim, "lorentzian", 0.0, "plain", "value")
            dw = _case(wide, dim, "lorentzian", 0.3, "plain", "value")
            lm = _case(wide, dim, "m4", 0.0, "plain", "value")
            if lw is None:
                continue
            lattice_orders.append(lw.order_l2)
            per_dim.append(f"{dim}D: {_order(lw)} on a lattice, {_order(dw)} at 30% disorder (M4 on a lattice: {_order(lm)})")
        holds = "holds partly" if any(1.6 <= p <= 2.6 for p in lattice_orders) else "does not hold"
        out.append(Verdict(
            "O(h^2) accuracy from the kernel's symmetry",
            holds,
            f"fitted order of the L2 error of plain SPH interpolation with W_eps (eps = {settings.eps0:g} fixed, support "
            f"{settings.resolved_support:g} spacings): " + "; ".join(per_dim)
            + ". Where the order falls short, the summation (partition-of-unity) error, which does not vanish at a "
            f"fixed number of neighbours, takes over; with the linear correction {_order(lin_w)} in {d0}D at 30% "
            f"disorder.{pu_text}",
            "the linear correction on disordered particles; a kernel that vanishes smoothly at its edge; "
            "enough neighbours for the kernel's narrowest feature.",
        ))
        best = max(
            (c.order_l2 for c in result.convergence + wide + result.eps_schedules
             if c.kernel == "lorentzian" and c.method == "plain" and c.quantity == "value" and math.isfinite(c.order_l2)),
            default=float("nan"),
        )
        out.append(Verdict(
            "O(h^4) accuracy (second moment zero)",
            "does not hold",
            f"a positive kernel has a positive second moment: int |x|^2 W d^3x = {checks['W_eps_second_moment_3d']:.4g} h^2 "
            f"for W_eps at eps = 0.1 (and int |x|^4 W = {checks['W_eps_fourth_moment_3d']:.4g} h^4); the best fitted "
            f"order of plain SPH with W_eps over every set-up, support and eps schedule is {best:.2f}.",
            "a kernel with a vanishing second moment needs negative lobes; for positive kernels O(h^2) is the limit.",
        ))
    if lattice_w is not None and dis_w is not None and lattice_m4 is not None:
        n_fine = lattice_w.resolutions[-1]
        ratio_w = dis_w.l2[-1] / lattice_w.l2[-1]
        dis_m4 = _case(wide, d0, "m4", 0.3, "plain", "value")
        wc2_d = _case(wide, d0, "wendland_c2", 0.3, "plain", "value")
        text = (
            f"support {settings.resolved_support:g} spacings, {n_fine} particles per axis in {d0}D, L2 "
            "error of plain SPH interpolation. Two readings of the claim. (1) The growth of the error from "
            f"the lattice to 30% disorder: W_eps {lattice_w.l2[-1]:.3g} -> {dis_w.l2[-1]:.3g} "
            f"(x{ratio_w:.3g})"
        )
        verdict = "does not hold" if ratio_w > 3.0 else "holds partly"
        if dis_m4 is not None:
            ratio_m4 = dis_m4.l2[-1] / lattice_m4.l2[-1]
            text += (
                f", M4 {lattice_m4.l2[-1]:.3g} -> {dis_m4.l2[-1]:.3g} (x{ratio_m4:.3g}): by this reading "
                f"W_eps is {'less' if ratio_w < ratio_m4 else 'not less'} sensitive than M4. (2) The error "
                f"itself on the disordered particles: W_eps's is {dis_w.l2[-1] / dis_m4.l2[-1]:.3g} times M4's"
            )
            if wc2_d is not None:
                text += f" and {dis_w.l2[-1] / wc2_d.l2[-1]:.3g} times Wendland C2's ({wc2_d.l2[-1]:.3g})"
            worse = dis_w.l2[-1] > dis_m4.l2[-1]
            text += (
                ". The verdict follows reading (2), the error one gets on disordered particles, because a "
                "smaller growth from an error that is larger on the lattice already is no gain in accuracy"
                + ("; by reading (1) alone W_eps would look the less sensitive of the two"
                   if ratio_w < ratio_m4 and worse else "")
            )
            verdict = "does not hold" if worse else "holds"
        if lin_w:
            text += f". With the linear correction W_eps gives {lin_w.l2[-1]:.3g} at 30% disorder"
        text += "."
        out.append(Verdict(
            "W_eps 'is not sensitive to the disorder of the particles'",
            verdict,
            text,
            "the linear correction (or Shepard normalisation for values) on disordered particles.",
        ))
    return out


# -- writing --------------------------------------------------------------------------------------
# The eps schedules of W_eps: W_eps's colour, told apart by line style and marker.
_SCHEDULE_STYLES = {
    "eps fixed": ("-", "o"),
    "eps proportional to h": ("--", "s"),
    "eps proportional to h^2": (":", "^"),
}


def _mathtext(text: str) -> str:
    """A title or label in matplotlib mathtext: W_eps, eps_0, eps, h^2 and pi typeset."""
    words = (("W_eps", r"$W_\varepsilon$"), ("eps_0", r"$\varepsilon_0$"), ("eps", r"$\varepsilon$"))
    for word, typeset in words:
        text = re.sub(rf"(?<![\w$\\]){word}(?!\w)", typeset.replace("\\", "\\\\"), text)
    return text.replace("h^2", "h²").replace(" pi ", "π")


def same_kernels(names: Sequence[tuple[str, dict[str, Any]]], dim: int) -> dict[str, str]:
    """Kernels that are one function in ``dim`` dimensions under two names: each later name, keyed
    to the first (e.g. ``{"m4": "cubic_spline_liu"}``; ``quartic_spline_efg`` is Wendland C2 in 1D)."""
    out: dict[str, str] = {}
    seen: list[tuple[str, Any, np.ndarray]] = []
    r = np.linspace(0.0, 3.0, 601)
    for name, params in names:
        k = kernel(name, **params)
        label = conv.ConvergenceCase(dim, name, dict(params), None, 0.0, "", "").label
        w = np.asarray(k.W(r, 1.0, dim), dtype=np.float64)
        for first, radius, values in seen:
            if radius == k.radius and np.allclose(w, values, rtol=1e-12, atol=1e-14 * float(np.max(w))):
                out[label] = first
                break
        else:
            seen.append((label, k.radius, w))
    return out


def log_ticks(low: float, high: float) -> list[float]:
    """Ticks for a log axis from ``low`` to ``high``: at 1, 2 and 5 per decade, or at every
    mantissa 1-9 when that gives fewer than three, so that a span of less than a decade still
    carries three or more labelled ticks."""
    decades = range(math.floor(math.log10(low)), math.ceil(math.log10(high)) + 1)
    for mantissas in ((1.0,), (1.0, 2.0, 5.0), (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0)):
        ticks = [m * 10.0**e for e in decades for m in mantissas if low <= m * 10.0**e <= high]
        if len(ticks) >= 3:
            return ticks
    return ticks


def _log_label(value: float, plain: bool) -> str:
    """A log-axis tick label: "0.05" with ``plain`` (from 10^-4 to 10^3), else "2×10⁻⁵" in mathtext."""
    if plain and 1e-4 <= value < 1e3:
        return f"{value:.2g}"
    exponent = math.floor(math.log10(value) + 1e-9)
    mantissa = value / 10.0**exponent
    if abs(mantissa - 1.0) < 1e-6:
        return rf"$10^{{{exponent}}}$"
    return rf"${mantissa:.2g}\times10^{{{exponent}}}$"


def _convergence_figure(
    cases: Sequence[conv.ConvergenceCase], dim: int, quantity: str, folder: Path, title: str, key: str,
    group: Callable[[conv.ConvergenceCase], str],
) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure as MplFigure
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter, NullLocator

    from .figures import DPI, FigureFile, colour_key, kernel_colour

    chosen = [c for c in cases if c.dim == dim and c.quantity == quantity]
    disorders = sorted({c.disorder for c in chosen})
    methods = list(dict.fromkeys(c.method for c in chosen))
    labels = list(dict.fromkeys(group(c) for c in chosen))
    by_schedule = all(label in _SCHEDULE_STYLES for label in labels)
    first_case = {group(c): c for c in reversed(chosen)}
    named = [(first_case[g].kernel, first_case[g].params) for g in labels]
    twins = {} if by_schedule else same_kernels(named, dim)

    def colour(c: conv.ConvergenceCase) -> str:
        return kernel_colour(kernel(c.kernel, **c.params))

    def style(c: conv.ConvergenceCase) -> dict[str, Any]:
        if by_schedule:
            ls, marker = _SCHEDULE_STYLES[group(c)]
            return {"ls": ls, "marker": marker, "ms": 4.5, "lw": 1.5, "zorder": 2}
        if group(c) in twins:  # the same kernel as one drawn already: dashed, open markers, on top
            return {"ls": "--", "marker": "o", "ms": 6, "mfc": "none", "lw": 1.4, "zorder": 3}
        return {"ls": "-", "marker": "o", "ms": 3.5, "lw": 1.5, "zorder": 2}

    fig = MplFigure(figsize=(11.0, 2.7 * len(methods) + 0.9), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(methods), len(disorders), squeeze=False, sharex=True, sharey=True)
    every_h = [h for c in chosen for h in c.h]
    for i, method in enumerate(methods):
        for j, disorder in enumerate(disorders):
            ax = axes[i][j]
            ref = [c for c in chosen if c.method == method and c.disorder == disorder]
            for c in ref:
                gid = group(c) if by_schedule else colour_key(kernel(c.kernel, **c.params))
                ax.loglog(c.h, c.l2, color=colour(c), gid=gid, **style(c))
            if ref:
                anchor = np.nanmedian([c.l2[0] for c in ref])
                ax.loglog(ref[0].h, anchor * (np.array(ref[0].h) / ref[0].h[0]) ** 2, color="0.55", lw=0.9,
                          ls=":", zorder=1)
            ax.set_title(f"{method}, disorder {disorder:.0%}", fontsize=10)
            ax.grid(alpha=0.3, which="major")
            ax.tick_params(labelsize=9)
            if i == len(methods) - 1:
                ax.set_xlabel("h", fontsize=10)
            if j == 0:
                ax.set_ylabel(f"L2 error, {quantity}", fontsize=10)
    # Labelled ticks at 1, 2, 5 (or more) per decade on both axes, so that a span of less than a decade
    # still reads; no minor ticks, whose labels would overlap.
    low, high = min(every_h), max(every_h)
    y_low, y_high = axes[0][0].get_ylim()
    for ax in axes.ravel():
        ax.set_xlim(low / 1.15, high * 1.15)
        ax.set_ylim(y_low, y_high)
        for axis, ticks, plain in ((ax.xaxis, log_ticks(low / 1.15, high * 1.15), True),
                                   (ax.yaxis, log_ticks(y_low, y_high), False)):
            axis.set_major_locator(FixedLocator(ticks))
            axis.set_major_formatter(FuncFormatter(lambda v, _, plain=plain: _log_label(v, plain)))
            axis.set_minor_locator(NullLocator())
            axis.set_minor_formatter(NullFormatter())
    handles = []
    for label in labels:
        c = first_case[label]
        text = f"{label} (= {twins[label]})" if label in twins else label
        handles.append(Line2D([], [], color=colour(c), label=_mathtext(text), **style(c)))
    handles.append(Line2D([], [], color="0.55", lw=0.9, ls=":", label="slope 2 (error ~ h²)"))
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=9, frameon=False)
    fig.suptitle(_mathtext(title), fontsize=11)
    path = folder / f"{key}.png"
    fig.savefig(path, metadata={"Software": None})
    caption = title + ". Orders fitted to these lines are in the table above."
    if twins:
        caption += " " + "; ".join(
            f"{b} and {a} are the same kernel in {dim}D, so their lines coincide ({a} dashed, open markers)"
            for a, b in twins.items()
        ) + "."
    return FigureFile(key, str(path), caption)


def _orders_tables(cases: Sequence[conv.ConvergenceCase], dim: int, quantity: str,
                   group: Callable[[conv.ConvergenceCase], str]) -> list[Table]:
    """Two tables, one number per cell: the fitted order of the L2 error (± its standard error), and
    the L2 error at the finest resolution (folded in the HTML). The L∞ orders and errors are in
    results.json."""
    chosen = [c for c in cases if c.dim == dim and c.quantity == quantity]
    methods = list(dict.fromkeys(c.method for c in chosen))
    disorders = sorted({c.disorder for c in chosen})
    by_schedule = all(group(c) in _SCHEDULE_STYLES for c in chosen)
    first = "eps schedule" if by_schedule else "kernel"
    header = [first] + [f"{m}, {d:.0%}" for m in methods for d in disorders]
    orders, errors = [], []
    for label in dict.fromkeys(group(c) for c in chosen):
        order_row, error_row = [label], [label]
        for m in methods:
            for d in disorders:
                match = [c for c in chosen if group(c) == label and c.method == m and c.disorder == d]
                order_row.append(f"{match[0].order_l2:.2f} ± {match[0].order_l2_error:.2f}" if match else "")
                error_row.append(f"{match[0].l2[-1]:.1e}" if match else "")
        orders.append(order_row)
        errors.append(error_row)
    if not by_schedule:
        firsts = {group(c): c for c in reversed(chosen)}
        twins = same_kernels([(firsts[row[0]].kernel, firsts[row[0]].params) for row in orders], dim)
        for row in orders + errors:
            if row[0] in twins:
                row[0] += f" (the same kernel as {twins[row[0]]} in {dim}D)"
    what = {"value": "interpolated values", "gradient": "gradients"}[quantity]
    finest = max((c.resolutions[-1] for c in chosen), default=0)
    return [
        Table(header, orders, caption=f"{dim}D, {what}: fitted order p of the L2 error (error ~ h^p) ± "
                                      "its standard error, per method and disorder. The L∞ orders are in "
                                      "results.json."),
        Table(header, errors, caption=f"{dim}D, {what}: L2 error at the finest resolution ({finest} "
                                      "particles per axis).", collapsed=True),
    ]


def write_report(result: StudyResult, out: str | Path, progress: bool = True) -> dict[str, Path]:
    """Writes report.md, report.html (self-contained), results.json and the PNG figures into ``out``."""
    from .figures import paper_figures
    from .properties import prefactor_table_markdown, property_table_markdown

    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    options = result.options
    settings = conv.ConvergenceSettings.quick() if options.quick else conv.ConvergenceSettings.full()
    bar = Progress(2 + 4 * len(options.dims), enabled=progress)
    try:
        bar.begin("paper figures")
        figures = paper_figures(folder, dim=1, kernels=list(options.kernels) if options.kernels else None)
        bar.advance()
        conv_figures: dict[tuple[int, str], Any] = {}
        by_kernel: Callable[[conv.ConvergenceCase], str] = lambda c: c.label  # noqa: E731
        for dim in options.dims:
            for quantity in ("value", "gradient"):
                bar.begin(f"convergence figure {dim}D {quantity}")
                title = (
                    f"Convergence of SPH {'interpolation' if quantity == 'value' else 'gradients'} of "
                    f"{conv.FIELDS[dim].label}, {dim}D periodic box, support R h = {settings.support:g} spacings"
                )
                conv_figures[(dim, quantity)] = _convergence_figure(
                    result.convergence, dim, quantity, folder, title, f"convergence_{dim}d_{quantity}", by_kernel
                )
                bar.advance()
        resolved_dims = sorted({c.dim for c in result.resolved})
        for dim in resolved_dims:
            bar.begin(f"resolved-support figure {dim}D")
            conv_figures[(dim, "resolved")] = _convergence_figure(
                result.resolved, dim, "value", folder,
                f"Convergence of SPH interpolation of {conv.FIELDS[dim].label}, {dim}D, support R h = "
                f"{settings.resolved_support:g} spacings (W_eps's core sampled)",
                f"convergence_{dim}d_value_resolved", by_kernel,
            )
            bar.advance()
        eps_figures: dict[int, Any] = {}
        by_schedule: Callable[[conv.ConvergenceCase], str] = lambda c: f"eps {c.eps_schedule or 'fixed'}"  # noqa: E731
        fixed = [c for c in result.resolved if c.kernel == "lorentzian"]
        for dim in resolved_dims:
            bar.begin(f"eps schedule figure {dim}D")
            eps_figures[dim] = _convergence_figure(
                [c for c in fixed + result.eps_schedules if c.quantity == "value"], dim, "value", folder,
                f"W_eps (eps_0 = {settings.eps0:g}) with eps fixed, proportional to h and to h^2, {dim}D, "
                f"support {settings.resolved_support:g} spacings",
                f"eps_schedules_{dim}d", by_schedule,
            )
            bar.advance()
        bar.begin("report")
        result.figures = figures + list(conv_figures.values()) + list(eps_figures.values())
        doc = _document(result, settings, figures, conv_figures, eps_figures, property_table_markdown,
                        prefactor_table_markdown)
        (folder / "report.md").write_text(doc.markdown(folder), encoding="utf-8")
        (folder / "report.html").write_text(doc.html(), encoding="utf-8")
        (folder / "results.json").write_text(json.dumps(result.as_dict(), indent=1, default=_json_default) + "\n",
                                             encoding="utf-8")
        bar.advance()
    finally:
        bar.close()
    return {"markdown": folder / "report.md", "html": folder / "report.html", "json": folder / "results.json"}


def _json_default(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"cannot serialise {type(value).__name__}")


def _markdown_table(text: str) -> list[Table | Paragraph]:
    """A Table, and the notes under it, from the Markdown the property modules render."""
    lines = text.strip().splitlines()
    rows = [line for line in lines if line.startswith("|")]
    notes = [line for line in lines if line.strip() and not line.startswith("|")]
    cells = [[c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])] for line in rows]
    return [Table(cells[0], cells[2:]), *(Paragraph(note) for note in notes)]


def _document(result: StudyResult, settings: conv.ConvergenceSettings, figures: list[Any],
              conv_figures: dict[tuple[int, str], Any], eps_figures: dict[int, Any],
              property_md: Callable[[Any], str], prefactor_md: Callable[[Any], str]) -> Document:
    options = result.options
    doc = Document("sphcore study: the claims of Yuan, Fu & Yu on W_eps, measured")
    doc.add(Paragraph(f"The paper: {PAPER}."))
    mode = "quick" if options.quick else "full"
    doc.add(Paragraph(
        f"sphcore {__version__}, {mode} study, dimensions {', '.join(map(str, options.dims))}, seed {options.seed}. "
        "Every number below was computed by the library when this report was written; `results.json` holds "
        "them all; a click on a figure opens it full size. "
        "Convention: W(x, h) = sigma_D / h^D f(|x|/h) on |x| <= R h; for the paper's kernels d = |x| / d_W with "
        "d_W = 2h, and eps is in units of d_W."
    ))
    doc.add(Heading("Summary"))
    counts = {v: sum(x.verdict == v for x in result.verdicts)
              for v in ("holds", "holds partly", "does not hold")}
    doc.add(Paragraph(
        f"Of the paper's {len(result.verdicts)} claims tested here, {counts['holds']} hold, "
        f"{counts['holds partly']} hold partly and {counts['does not hold']} do not hold. The numbers behind "
        "each verdict are in the next section; the measurements follow."
    ))
    doc.add(BulletList([
        f"**{word}** ({counts[word]}): " + "; ".join(v.claim for v in result.verdicts if v.verdict == word) + "."
        for word in ("does not hold", "holds partly", "holds") if counts[word]
    ]))
    doc.add(Heading("Verdicts"))
    doc.add(Table(["claim of the paper", "verdict", "the numbers that decide it", "use instead"],
                  [[v.claim, v.verdict, v.evidence, v.instead] for v in result.verdicts]))
    doc.add(Heading("1. The paper's figures, reproduced and extended"))
    for fig in figures:
        doc.add(Figure(Path(fig.path), fig.title))
    doc.add(Heading("2. Kernel properties"))
    doc.add(Paragraph(
        "Per kernel and dimension (h = 1): sigma_D; W(edge)/W(0); the jumps of W, W', W'' at the support edge and at "
        "the origin; the smoothness class on R^D (the lowest derivative order that jumps, measured from one-sided "
        "fits); the moments of |x|^2 and |x|^4; the Dehnen & Aly resolution ratio H/h (h = 2 sigma); and, in 3D, "
        "where the Fourier transform first goes negative (Dehnen & Aly's pairing-instability criterion)."
    ))
    doc.add(*_markdown_table(property_md(result.properties)))
    doc.add(Heading("3. The printed prefactor"))
    doc.add(Paragraph(
        "The paper normalises W_eps with 1/(4 pi d_W^3) (eq. 4). Its integral over R^3 is "
        "(eps/pi)(1 - eps atan(1/eps)), not 1; in 1D and 2D the table uses the analogue 1/(S_D d_W^D). "
        "sigma_exact is the constant sphcore uses (closed form)."
    ))
    doc.add(*_markdown_table(prefactor_md(result.prefactor)))
    doc.add(Heading("4. Convergence and consistency"))
    doc.add(Paragraph(
        f"Particles on the lattice of the periodic unit box, or moved by up to 10% or 30% of the spacing per axis "
        f"(uniformly, seeded); volumes dx^D; support R h = {settings.support:g} spacings for every kernel "
        f"(about 5, 18 and 58 neighbours in 1, 2, 3 D); errors at {settings.points} fixed random points; "
        "resolutions " + "; ".join(f"{d}D: {', '.join(map(str, settings.resolutions[d]))} per axis" for d in options.dims)
        + " (with the resolved support: " + "; ".join(
            f"{d}D: {', '.join(map(str, settings.resolved_resolutions[d]))}" for d in options.dims)
        + "). Methods: plain SPH; Shepard (values) or Bonet-Lok (gradients); the linear reproducing-kernel "
        "correction. The order p is the least-squares slope of log(L2 error) against log(h), ± its standard error."
    ))
    for dim in options.dims:
        for quantity in ("value", "gradient"):
            doc.add(Heading(f"{dim}D, {quantity}s", 3))
            doc.add(*_orders_tables(result.convergence, dim, quantity, lambda c: c.label))
            doc.add(Figure(Path(conv_figures[(dim, quantity)].path), conv_figures[(dim, quantity)].title))
    doc.add(Heading("How many neighbours a kernel needs: the partition of unity", 3))
    doc.add(Paragraph(
        "max |sum_j V_j W(y - x_j) - 1| over random points y of a periodic lattice: how well plain SPH reproduces a "
        "constant, against the support radius R h in lattice spacings. W_eps's core has a width eps d_W = 0.2 h at "
        "eps = 0.1, so the lattice must sample it."
    ))
    for dim in options.dims:
        table = result.partition_of_unity.get(dim, {})
        doc.add(Table(["kernel"] + [f"{s:g} spacings" for s in PU_SUPPORTS],
                      [[label] + [f"{row[s]:.2e}" for s in PU_SUPPORTS] for label, row in table.items()],
                      caption=f"{dim}D"))
    doc.add(Heading(f"Support of {settings.resolved_support:g} spacings: W_eps's core sampled", 3))
    doc.add(Paragraph(
        "The same study with R h = " + f"{settings.resolved_support:g}"
        + " spacings for W_eps, its smooth variant, M4 and Wendland C2: the fair test of the paper's accuracy claims."
    ))
    resolved_dims = sorted({c.dim for c in result.resolved})
    if len(resolved_dims) < len(options.dims):
        doc.add(Paragraph("This series runs in " + ", ".join(f"{d}D" for d in resolved_dims)
                          + " in the quick study; the full study adds 3D."))
    for dim in resolved_dims:
        for quantity in ("value", "gradient"):
            doc.add(*_orders_tables(result.resolved, dim, quantity, lambda c: c.label))
        doc.add(Figure(Path(conv_figures[(dim, "resolved")].path), conv_figures[(dim, "resolved")].title))
    doc.add(Heading("W_eps with eps fixed, proportional to h, and to h^2", 3))
    doc.add(Paragraph(
        f"eps is dimensionless, in units of d_W = 2h (the reading of the paper's proof, where eps multiplies d_W), "
        f"starting from eps_0 = {settings.eps0:g} at the coarsest resolution, support {settings.resolved_support:g} "
        "spacings. Read as a length eps d_W, the "
        "schedules are eps = O(h) (fixed) and eps = O(h^2) (proportional to h), the paper's two cases."
    ))
    for dim in resolved_dims:
        fixed = [c for c in result.resolved if c.kernel == "lorentzian" and c.dim == dim and c.quantity == "value"]
        doc.add(*_orders_tables(fixed + [c for c in result.eps_schedules if c.dim == dim], dim, "value",
                                lambda c: f"eps {c.eps_schedule or 'fixed'}"))
        doc.add(Figure(Path(eps_figures[dim].path), eps_figures[dim].title))
    doc.add(Heading("The gradient of a linear field", 3))
    doc.add(Paragraph(
        "SPH gradient of f = x (exact value 1) at the centre of an open lattice with 40 spacings per support radius "
        "(the kernel's core resolved), plain and with the linear correction."
    ))
    doc.add(Table(["kernel", "lattice, plain", "lattice, linear", "30% disorder, plain", "30% disorder, linear"],
                  [[k, f"{v['lattice_plain']:.6f}", f"{v['lattice_linear']:.12f}", f"{v['disordered_plain']:.6f}",
                    f"{v['disordered_linear']:.12f}"] for k, v in result.linear_field.items()]))
    return doc
