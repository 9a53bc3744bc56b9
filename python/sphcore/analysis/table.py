"""The kernel table printed by ``sphcore kernels``: every number computed by the library."""

from __future__ import annotations

from dataclasses import dataclass

from ..kernels import Kernel, kernel, kernel_catalogue
from .smoothness import Smoothness, smoothness

__all__ = ["KernelRow", "kernel_table", "kernel_table_rows"]


@dataclass(frozen=True)
class KernelRow:
    kernel: Kernel
    sigma: tuple[float, float, float]
    smoothness_1d: Smoothness
    smoothness_3d: Smoothness
    edge_ratio: float  # W(edge) / W(0)


def kernel_table_rows(kernels: list[Kernel] | None = None) -> list[KernelRow]:
    """One row per kernel (every kernel at its default parameters when none are given)."""
    chosen = kernels if kernels is not None else [kernel(spec.name) for spec in kernel_catalogue()]
    rows = []
    for k in chosen:
        sigma = (k.sigma(1), k.sigma(2), k.sigma(3))
        edge_ratio = float(k.f(k.radius)) / float(k.f(0.0))
        rows.append(KernelRow(k, sigma, smoothness(k, 1), smoothness(k, 3), edge_ratio))
    return rows


def _label(k: Kernel) -> str:
    params = ", ".join(
        f"{key}={value:g}" if not isinstance(value, bool) else f"{key}={value}"
        for key, value in k.params.items()
    )
    return f"{k.name}({params})" if params else k.name


def kernel_table(kernels: list[Kernel] | None = None) -> str:
    """The table as text: radius, sigma_1..3 to 15 significant digits, the smoothness class on
    R^D measured at the origin, the knots and the edge (3D; 1D where it differs), and W(edge)/W(0)."""
    rows = kernel_table_rows(kernels)
    header = ("kernel", "R", "sigma_1", "sigma_2", "sigma_3", "smoothness on R^D", "W(edge)/W(0)")
    lines = []
    for row in rows:
        smooth = str(row.smoothness_3d)
        if str(row.smoothness_1d) != smooth:
            smooth = f"{smooth}; 1D: {row.smoothness_1d}"
        lines.append(
            (
                _label(row.kernel),
                f"{row.kernel.radius:g}",
                *(f"{s:.15g}" for s in row.sigma),
                smooth,
                f"{row.edge_ratio:.3g}",
            )
        )
    widths = [max(len(header[i]), *(len(line[i]) for line in lines)) for i in range(len(header))]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    out = [fmt.format(*header), fmt.format(*("-" * w for w in widths))]
    out += [fmt.format(*line) for line in lines]
    out.append("")
    out.append("W = sigma_D / h^D f(|x|/h) on |x| <= R h. Smoothness: the lowest derivative of W that jumps")
    out.append("on R^D (at the origin, a knot or the support edge), measured from one-sided fits; C^-1 means")
    out.append("W itself jumps at the edge.")
    return "\n".join(out) + "\n"
