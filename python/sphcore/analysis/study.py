"""sphcore's main job: the study that tests the claims of Yuan, Fu & Yu on W_eps, measured.

    result = run_study(StudyOptions(quick=True))     # every number, computed now
    paths = write_report(result, "report")          # report.md, report.html, results.json, PNGs

Stages: the paper's figures; the kernel property table; the printed prefactor; convergence of
interpolation and gradients on lattices and disordered particles with plain SPH, Shepard /
Bonet-Lok and the linear correction; W_eps with its three eps schedules; the gradient of a linear
field; the verdicts, each decided by numbers from the stages before it.

This module runs the stages; the options and results are in :mod:`.results`, the judging in
:mod:`.verdicts` and the writing in :mod:`.report`. Their public names are imported here too.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from ..kernels import kernel, kernel_names
from . import convergence as conv
from .progress import Progress
from .report import write_report
from .results import (
    CONVERGENCE_EXTRA_FULL,
    CONVERGENCE_EXTRA_QUICK,
    EPS_SCHEDULES,
    PAPER_KERNELS,
    PU_SUPPORTS,
    RESOLVED_KERNELS,
    StudyOptions,
    StudyResult,
    Verdict,
)
from .verdicts import verdicts

__all__ = ["StudyOptions", "StudyResult", "Verdict", "run_study", "write_report"]


def _convergence_kernels(options: StudyOptions) -> list[tuple[str, dict[str, Any]]]:
    extra = CONVERGENCE_EXTRA_QUICK if options.quick else CONVERGENCE_EXTRA_FULL
    chosen = PAPER_KERNELS + [(name, {}) for name in extra]
    if options.kernels is not None:
        wanted = {kernel(name).name for name in options.kernels} | {"lorentzian", "m4"}
        chosen = [(n, p) for n, p in chosen if n in wanted]
        chosen += [
            (kernel(n).name, {}) for n in options.kernels if kernel(n).name not in {c[0] for c in chosen}
        ]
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
    result = StudyResult(options, settings)

    def properties() -> None:
        result.properties = kernel_properties(_table_kernels(options), list(options.dims))

    def prefactor() -> None:
        result.prefactor = prefactor_table(dims=list(options.dims))

    jobs.append(("kernel property table", properties))
    jobs.append(("printed prefactor", prefactor))
    for dim in options.dims:
        for name, params in conv_kernels:
            for disorder in settings.disorders:

                def one(
                    dim: int = dim,
                    name: str = name,
                    params: dict[str, Any] = params,
                    disorder: float = disorder,
                ) -> None:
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
                        dim,
                        "lorentzian",
                        {"eps": settings.eps0},
                        disorder,
                        settings,
                        options.seed,
                        schedule,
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
