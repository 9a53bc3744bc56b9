"""The paper's Figs. 1-4, reproduced from the library's own kernels and extended.

* Fig. 1 -- the smeared Heaviside H_eps(x) = atan(x/eps)/pi + 1/2 against the step, for two eps.
* Fig. 2 -- the normalised weight functions W(x, h=1) in ``dim`` dimensions (1D by default).
* Fig. 3, 4 -- their first and second derivatives along a line through the centre.

Figs. 2-4 have two panels: (a) the paper's W1, W2, W3 and W_eps, (b) the C-infinity variant of
W_eps and the standard kernels. The y axis is linear where the ordinary kernels live and
logarithmic beyond (symlog), so the tall, narrow peak of W_eps at small eps stays in view without
flattening the rest; an inset zooms on the support edge, where W_eps and the printed W3 jump.

Each function writes one PNG into a folder and returns a :class:`FigureFile` (its path and a
caption), so a report can place and caption it. matplotlib is imported inside the functions, and
only its Agg canvas is used, so ``import sphcore`` stays NumPy-only and no global backend is set.
The output is deterministic: same inputs, same pixels.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..kernels import Kernel, kernel
from .properties import kernel_label

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = [
    "DPI",
    "KERNEL_COLOURS",
    "PAPER_KERNELS",
    "STANDARD_KERNELS",
    "FigureFile",
    "colour_key",
    "derivative_figure",
    "heaviside_figure",
    "kernel_colour",
    "paper_figures",
    "weight_function_figure",
]

FloatArray = NDArray[np.float64]

#: Panel (a): the paper's four weight functions (W_eps at two widths; eps in units of d_W = 2h).
PAPER_KERNELS: tuple[tuple[str, dict[str, float]], ...] = (
    ("cubic_spline_liu", {}),
    ("quartic_spline_efg", {}),
    ("exponential", {}),
    ("lorentzian", {"eps": 0.1}),
    ("lorentzian", {"eps": 0.01}),
)
#: Panel (b): sphcore's C-infinity variant of W_eps and the standard kernels.
STANDARD_KERNELS: tuple[tuple[str, dict[str, float]], ...] = (
    ("lorentzian_smooth", {"eps": 0.1}),
    ("m4", {}),
    ("m5", {}),
    ("m6", {}),
    ("wendland_c2", {}),
    ("wendland_c4", {}),
    ("wendland_c6", {}),
    ("gaussian", {}),
)
_PAPER_NAMES = {
    "cubic_spline_liu": "W1",
    "quartic_spline_efg": "W2",
    "exponential": "W3",
    "lorentzian": "W_ε",
}
#: Figures are about 11 in wide, the report page's width, so that 9-10 pt text reads at the page's
#: scale; 150 dpi leaves the full-size view (a click in the HTML) half as large again.
DPI = 150
_ORDER_NAMES = ("W", "dW/dx", "d²W/dx²")

#: One colour per kernel, the same in every panel and figure of the report (Figs. 2-4 and the
#: convergence plots). W_eps is keyed by its eps; the C-infinity variant is black.
KERNEL_COLOURS: dict[str, str] = {
    "cubic_spline_liu": "#1f77b4",
    "quartic_spline_efg": "#ff7f0e",
    "exponential": "#2ca02c",
    "lorentzian(eps=0.1)": "#d62728",
    "lorentzian(eps=0.01)": "#7f0010",
    "lorentzian_smooth(eps=0.1)": "black",
    "m4": "#9467bd",
    "m5": "#8c564b",
    "m6": "#e377c2",
    "wendland_c2": "#17becf",
    "wendland_c4": "#bcbd22",
    "wendland_c6": "#393b79",
    "gaussian": "#7f7f7f",
}
# For kernels (or eps) the table does not name: colours none of the named kernels uses.
_SPARE_COLOURS = ("#843c39", "#637939", "#7b4173", "#3182bd", "#e6550d", "#31a354", "#756bb1", "#636363")


def colour_key(k: Kernel) -> str:
    """The key of :data:`KERNEL_COLOURS` for a kernel: its name, with eps for W_eps and its variant
    (other parameters keep the kernel's colour)."""
    if "eps" in k.params and k.name.startswith("lorentzian"):
        return f"{k.name}(eps={k.params['eps']:g})"
    return k.name


def kernel_colour(k: Kernel | str) -> str:
    """The kernel's colour in every figure of the report (deterministic for unnamed kernels too)."""
    key = colour_key(kernel(k) if isinstance(k, str) else k)
    if key in KERNEL_COLOURS:
        return KERNEL_COLOURS[key]
    return _SPARE_COLOURS[sum(key.encode()) % len(_SPARE_COLOURS)]


def _number(value: float) -> str:
    """Three significant digits, as mathtext ``a x 10^b`` beyond 10^4 ("85", "8.01 x 10^4")."""
    if abs(value) < 1e4:
        return f"{value:.3g}"
    exponent = math.floor(math.log10(abs(value)))
    return rf"${value / 10**exponent:.3g}\times10^{{{exponent}}}$"


def _plain_formatter() -> Any:
    """Tick labels as "%g" ("0.5", "−1", "0.02", with a true minus sign): short, and without a
    shared offset or exponent."""
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda value, _: f"{value:g}".replace("-", "\u2212"))


@dataclass(frozen=True)
class FigureFile:
    """A written figure: a short ``key`` (e.g. ``"fig2_weight_functions"``), the PNG's path and its
    caption (the figure's title, ready to print under it)."""

    key: str
    path: str
    title: str

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _new_figure(width: float, height: float) -> Any:
    # The Figure object with an Agg canvas: no pyplot, no global backend switch.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _save(figure: Any, folder: str | Path, filename: str) -> Path:
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    path = out / filename
    # No metadata beyond the image, so repeated runs write identical bytes.
    figure.savefig(path, dpi=DPI, metadata={"Software": None})
    return path


# -- Fig. 1 ---------------------------------------------------------------------------------------
def heaviside_figure(folder: str | Path, eps_values: Sequence[float] = (0.01, 0.1)) -> FigureFile:
    """Fig. 1: H_eps(x) = atan(x/eps)/pi + 1/2 and the Heaviside step on x in [-1, 1] (x in units of
    d_W, as in the paper), one panel per eps."""
    if not eps_values:
        raise ValueError("`eps_values` must name at least one eps")
    for eps in eps_values:
        if not (math.isfinite(eps) and eps > 0):
            raise ValueError(f"`eps_values` must be finite and > 0, got {eps!r}")
    figure = _new_figure(4.2 * len(eps_values), 3.4)
    axes = figure.subplots(1, len(eps_values), squeeze=False)[0]
    x = np.union1d(np.linspace(-1.0, 1.0, 2001), np.linspace(-0.05, 0.05, 1001))
    for index, (ax, eps) in enumerate(zip(axes, eps_values)):
        ax.plot([-1.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 1.0], color="0.35", lw=1.2, ls="--", label="H(x)")
        label = rf"$H_\varepsilon(x)$, $\varepsilon$ = {eps:g}"
        ax.plot(x, np.arctan(x / eps) / math.pi + 0.5, color="C0", lw=2.0, label=label)
        ax.set_xlim(-1.0, 1.0)
        ax.set_ylim(-0.05, 1.05)
        # Five ticks labelled "-1", "-0.5", ...: the default eight two-decimal labels run together.
        ax.set_xticks([-1.0, -0.5, 0.0, 0.5, 1.0])
        ax.xaxis.set_major_formatter(_plain_formatter())
        ax.set_xlabel("x (units of $d_W$)")
        ax.set_ylabel("H(x)")
        ax.set_title(rf"({chr(ord('a') + index)}) $\varepsilon$ = {eps:g}")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    path = _save(figure, folder, "fig1_heaviside.png")
    panels = "; ".join(f"({chr(ord('a') + i)}) ε = {eps:g}" for i, eps in enumerate(eps_values))
    title = (
        "Fig. 1. The smeared Heaviside function H_ε(x) = arctan(x/ε)/π + 1/2 (solid) against the "
        f"Heaviside step H(x) (dashed): {panels}; x in units of d_W as in the paper. W_ε is its "
        "derivative δ_ε(d) = ε/(π(ε² + d²)), cut off at d = 1."
    )
    return FigureFile("fig1_heaviside", str(path), title)


# -- Figs. 2-4 ------------------------------------------------------------------------------------
def _label(k: Kernel, math: bool = False) -> str:
    """The kernel's name in a caption (Unicode), or with ``math`` in a plot (matplotlib mathtext)."""
    eps, alpha = (r"$\varepsilon$", r"$\alpha$") if math else ("ε", "α")
    short = _PAPER_NAMES.get(k.name)
    if short is None:
        if math and k.name == "lorentzian_smooth":
            return rf"lorentzian_smooth ($C^\infty$ $W_\varepsilon$), {eps} = {k.params['eps']:g}"
        return kernel_label(k)
    if k.name == "lorentzian":
        name = r"$W_\varepsilon$" if math else "W_ε"
        return f"{name}, {eps} = {k.params['eps']:g}"
    if k.name == "exponential":
        return f"W3 ({alpha} = {k.params['alpha']:g}{', squared' if k.params['squared'] else ''})"
    return f"{short} ({k.name})"


def _radial(k: Kernel, r: FloatArray, order: int, dim: int) -> FloatArray:
    method = (k.W, k.dWdr, k.d2Wdr2)[order]
    return np.asarray(method(r, 1.0, dim), dtype=np.float64)


def _segments(k: Kernel, x_max: float, order: int, dim: int) -> list[tuple[FloatArray, FloatArray]]:
    """The curve of the ``order``-th derivative along a line, as separate pieces on [-x_max, -R],
    [-R, 0], [0, R] and [R, x_max], so a jump (at the edge, or W3's cusp at 0) shows as a gap
    instead of a steep line. Inside, the values at 0 and R are the one-sided limits."""
    radius = k.radius
    width = min(1.0, 2.0 * min(k.params.get("eps", 1.0), k.params.get("alpha", 1.0)))  # in q
    inner = np.union1d(
        np.linspace(0.0, radius, 1601), np.geomspace(1e-4 * width, min(radius, 20.0 * width), 800)
    )
    inner = np.union1d(inner, [0.0])
    value = _radial(k, inner, order, dim)
    sign = -1.0 if order == 1 else 1.0  # dW/dx is odd along the line, W and d2W/dx2 even
    pieces = [(-inner[::-1], sign * value[::-1]), (inner, value)]
    if x_max > radius:
        outer = np.linspace(radius, x_max, 50)
        zero = _radial(k, np.nextafter(outer, np.inf), order, dim)
        pieces += [(outer, zero), (-outer[::-1], sign * zero[::-1])]
    return pieces


def _choose_kernels(
    kernels: Sequence[str | Kernel] | None,
) -> tuple[list[Kernel], list[Kernel]]:
    if kernels is None:
        return ([kernel(n, **p) for n, p in PAPER_KERNELS], [kernel(n, **p) for n, p in STANDARD_KERNELS])
    chosen = [kernel(item) for item in kernels]
    return ([k for k in chosen if k.name in _PAPER_NAMES], [k for k in chosen if k.name not in _PAPER_NAMES])


def _ordinary_peak(curves: list[FloatArray]) -> float:
    """The largest peak |y| among the curves within 4x of the median peak: the y range of the
    ordinary kernels (a tall, narrow W_eps peak is left off the linear panel, shown in the log one)."""
    peaks = np.array([float(np.max(np.abs(c))) for c in curves])
    return float(np.max(peaks[peaks <= 4.0 * float(np.median(peaks))]))


def _edge_value(k: Kernel, order: int, dim: int) -> float:
    """The inside limit at the support edge: minus the jump there."""
    return float(_radial(k, np.array([k.radius]), order, dim)[0])


def _jumps_at_edge(k: Kernel, order: int, dim: int) -> bool:
    """Whether the ``order``-th derivative jumps at the edge by more than rounding."""
    inside = np.linspace(0.0, k.radius, 201)
    return abs(_edge_value(k, order, dim)) > 1e-12 * float(np.max(np.abs(_radial(k, inside, order, dim))))


def _linear_panel(ax: Axes, ks: list[Kernel], order: int, dim: int, colours: list[str], title: str) -> None:
    """The kernels along a line through the centre, on a linear y axis fitted to the ordinary ones;
    a curve that leaves it says so, with its peak, in the legend (not on the plot, where it would
    cover the curves)."""
    x_max = 1.2 * max(k.radius for k in ks)
    pieces_of = [_segments(k, x_max, order, dim) for k in ks]
    curves = [np.concatenate([y for _, y in pieces]) for pieces in pieces_of]
    peak = _ordinary_peak(curves)
    for k, colour, pieces, curve in zip(ks, colours, pieces_of, curves):
        label = _label(k, math=True)
        biggest = float(np.max(np.abs(curve)))
        if biggest > 4.0 * peak:
            label += f"\n  (peak |{_ORDER_NAMES[order]}| = {_number(biggest)}, off scale)"
        for i, (x, y) in enumerate(pieces):
            ax.plot(x, y, color=colour, lw=1.6, label=label if i == 0 else None, gid=colour_key(k))
    lows = [float(np.min(c)) for c in curves if float(np.max(np.abs(c))) <= 4.0 * peak]
    high = max(float(np.max(c)) for c in curves if float(np.max(np.abs(c))) <= 4.0 * peak)
    low = min(min(lows), 0.0)
    pad = 0.06 * (high - low)
    ax.set_ylim(low - pad if order else -0.03 * high, high + 3.0 * pad)
    ax.set_xlim(-x_max, x_max)
    ax.axhline(0.0, color="0.6", lw=0.6)
    for radius in sorted({k.radius for k in ks}):
        for side in (-1.0, 1.0):
            ax.axvline(side * radius, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel(f"x / h (along a line through the centre; normalised in {dim}D)")
    ax.set_ylabel(f"{_ORDER_NAMES[order]}  (h = 1)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.25)
    _outside_legend(ax)


def _outside_legend(ax: Axes) -> None:
    """The panel's legend under its x label, in two columns, clear of the curves."""
    ax.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, -0.15),
        borderaxespad=0.0,
        fontsize=9,
        ncol=2,
        frameon=False,
        handlelength=1.6,
        columnspacing=1.2,
    )


_RADIAL_NAMES = ("|W|", "|dW/dr|", "|d²W/dr²|")


def _loglog_panel(ax: Axes, ks: list[Kernel], order: int, dim: int, colours: list[str], title: str) -> None:
    """|d^k W / dr^k| against r on log-log axes, from r = 1e-3 h to the edge: every peak in view.
    A kernel that does not vanish at its edge ends on a dot, with a dashed drop to the axis."""
    tops = []
    for k, colour in zip(ks, colours):
        r = np.union1d(np.geomspace(1e-3, k.radius, 1500), [k.radius])
        y = np.abs(_radial(k, r, order, dim))
        y = np.where(y > 0, y, np.nan)
        ax.plot(r, y, color=colour, lw=1.6, label=_label(k, math=True), gid=colour_key(k))
        tops.append(float(np.nanmax(y)))
    ax.set_xscale("log")
    ax.set_yscale("log")
    edges = [abs(_edge_value(k, order, dim)) for k in ks if _jumps_at_edge(k, order, dim)]
    bottom = min([1e-4 * _ordinary_peak([np.array([t]) for t in tops])] + [0.3 * e for e in edges])
    for k, colour in zip(ks, colours):
        edge = abs(_edge_value(k, order, dim))
        if _jumps_at_edge(k, order, dim) and edge > bottom:
            ax.plot([k.radius], [edge], "o", color=colour, ms=4, gid=colour_key(k))
            ax.plot([k.radius, k.radius], [edge, bottom], color=colour, lw=0.9, ls="--", gid=colour_key(k))
    ax.set_ylim(bottom, 3.0 * max(tops))
    ax.set_xlim(1e-3, 1.25 * max(k.radius for k in ks))
    ax.set_xlabel("r / h (log scale)")
    ax.set_ylabel(f"{_RADIAL_NAMES[order]}  (h = 1, log scale)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.25, which="both")
    _outside_legend(ax)


def _edge_panel(ax: Axes, ks: list[Kernel], order: int, dim: int, colours: list[str], title: str) -> None:
    """A zoom on the support edge: the kernels that jump there end on a filled dot (the inside
    limit) above an open one (the zero outside)."""
    radius = max(k.radius for k in ks)
    lo_x, hi_x = 0.7 * radius, 1.1 * radius
    extent, lowest, highest = 0.0, 0.0, 0.0
    for k, colour in zip(ks, colours):
        edge = _edge_value(k, order, dim) if _jumps_at_edge(k, order, dim) else 0.0
        name = _label(k, math=True)
        label: str | None = f"{name}: jumps by {-edge:.3g}" if edge != 0.0 else f"{name}: no jump"
        for x, y in _segments(k, hi_x, order, dim):
            keep = (x >= lo_x) & (x <= hi_x)
            if keep.any():
                ax.plot(x[keep], y[keep], color=colour, lw=1.6, label=label, gid=colour_key(k))
                label = None
        if edge != 0.0:
            ax.plot([k.radius], [edge], "o", color=colour, ms=5, gid=colour_key(k))
            ax.plot([k.radius], [0.0], "o", mfc="white", color=colour, ms=5, gid=colour_key(k))
        extent, lowest, highest = max(extent, abs(edge)), min(lowest, edge), max(highest, edge)
    extent = extent if extent > 0 else 1.0
    ax.set_xlim(lo_x, hi_x)
    ax.set_ylim(lowest - 0.6 * extent, highest + (1.5 if highest > 0 else 0.6) * extent)
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.axvline(radius, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("x / h")
    ax.set_ylabel(f"{_ORDER_NAMES[order]}  (h = 1)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.25)
    _outside_legend(ax)


def _kernel_figure(
    folder: str | Path, order: int, dim: int, kernels: Sequence[str | Kernel] | None
) -> FigureFile:
    if isinstance(dim, bool) or dim not in (1, 2, 3):
        raise ValueError(f"`dim` must be 1, 2 or 3, got {dim!r}")
    paper, standard = _choose_kernels(kernels)
    if not paper and not standard:
        raise ValueError("`kernels` must name at least one kernel")
    jumping = [k for k in paper + standard if _jumps_at_edge(k, order, dim)]
    smooth_variant = [k for k in standard if k.name == "lorentzian_smooth"]
    edge_set = (paper or jumping) + [k for k in smooth_variant if k not in jumping]
    panels: list[tuple[Any, list[Kernel], str]] = []
    letters = iter("abcd")
    if paper:
        panels.append((_linear_panel, paper, "the paper's weight functions"))
    if standard:
        others_title = (
            r"the $C^\infty$ variant of $W_\varepsilon$ and the standard kernels"
            if smooth_variant
            else "standard kernels"
        )
        panels.append((_linear_panel, standard, others_title))
    if paper or smooth_variant:
        panels.append(
            (
                _loglog_panel,
                paper + smooth_variant,
                r"log–log: the peaks of $W_\varepsilon$ and its $C^\infty$ variant",
            )
        )
    if jumping:
        panels.append((_edge_panel, edge_set, "zoom on the support edge: who jumps there"))
    rows, cols = (1, len(panels)) if len(panels) <= 2 else (2, 2)
    figure = _new_figure(5.5 * cols if cols > 1 else 6.4, 5.2 * rows)
    grid = figure.subplots(rows, cols, squeeze=False).ravel()
    for ax, (draw, ks, title) in zip(grid, panels):
        draw(ax, ks, order, dim, [kernel_colour(k) for k in ks], f"({next(letters)}) {title}")
    for ax in grid[len(panels) :]:
        ax.set_visible(False)
    key, what = (
        ("fig2_weight_functions", "The weight functions W(x, h = 1)"),
        ("fig3_first_derivatives", "The first derivatives dW/dx"),
        ("fig4_second_derivatives", "The second derivatives d²W/dx²"),
    )[order]
    path = _save(figure, folder, f"{key}.png")
    labels = "; ".join(_label(k) for k in paper + standard)
    title = (
        f"Fig. {order + 2}. {what} along a line through the kernel centre, each kernel exactly "
        f"normalised in {dim}D (σ_{dim} from the library; h = 1, so the paper's d_W = 2 and d = x/2). "
        f"Kernels: {labels}. Dotted lines mark the support edges |x| = R h; a curve too tall for "
        "its linear panel gives its peak in the legend."
    )
    if any(draw is _loglog_panel for draw, _, _ in panels):
        title += (
            f" The log–log panel shows {_RADIAL_NAMES[order]} against r whole; a kernel that does not "
            "vanish at its edge ends there on a dot."
        )
    if jumping:
        title += (
            " The edge panel zooms on |x| = R: filled and open dots are the inside and outside limits "
            "of the kernels that jump there."
        )
    return FigureFile(key, str(path), title)


def weight_function_figure(
    folder: str | Path, dim: int = 1, kernels: Sequence[str | Kernel] | None = None
) -> FigureFile:
    """Fig. 2: W(x, h=1) normalised in ``dim`` dimensions. ``kernels`` narrows the set; the paper's
    kernels go to panel (a), the others to panel (b) (defaults: :data:`PAPER_KERNELS`,
    :data:`STANDARD_KERNELS`)."""
    return _kernel_figure(folder, 0, dim, kernels)


def derivative_figure(
    folder: str | Path, order: int, dim: int = 1, kernels: Sequence[str | Kernel] | None = None
) -> FigureFile:
    """Fig. 3 (``order`` = 1, dW/dx) or Fig. 4 (``order`` = 2, d²W/dx²), as :func:`weight_function_figure`."""
    if order not in (1, 2):
        raise ValueError(f"`order` must be 1 or 2, got {order!r}")
    return _kernel_figure(folder, order, dim, kernels)


def paper_figures(
    folder: str | Path, dim: int = 1, kernels: Sequence[str | Kernel] | None = None
) -> list[FigureFile]:
    """Figs. 1-4 written into ``folder``: the smeared Heaviside, then W, dW/dx and d²W/dx²."""
    return [
        heaviside_figure(folder),
        weight_function_figure(folder, dim, kernels),
        derivative_figure(folder, 1, dim, kernels),
        derivative_figure(folder, 2, dim, kernels),
    ]
