"""The study's options and results: what is asked, what every stage measured, the verdicts."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from ..kernels import kernel
from . import convergence as conv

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
    settings: conv.ConvergenceSettings | None = None  # the convergence set-up run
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
    kernel_images: dict[str, Any] = field(default_factory=dict)  # the images' numbers, by write_report

    def as_dict(self) -> dict[str, Any]:
        return {
            "sphcore_version": __version__,
            "paper": PAPER,
            "options": asdict(self.options),
            "convergence_settings": None
            if self.settings is None
            else {
                **asdict(self.settings),
                "asymptotic_tolerance": conv.ASYMPTOTIC_TOLERANCE,
                "min_fit_points": conv.MIN_FIT_POINTS,
            },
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
            "kernel_images": self.kernel_images,
            "figures": [{"key": f.key, "file": Path(f.path).name, "caption": f.title} for f in self.figures],
        }
