"""The study's report: figures, tables and verdicts written as Markdown, HTML and JSON."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .. import __version__
from ..kernels import kernel
from . import convergence as conv
from .document import BulletList, Document, Figure, Heading, Paragraph, Table
from .progress import Progress
from .results import PAPER, PU_SUPPORTS, StudyResult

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
    cases: Sequence[conv.ConvergenceCase],
    dim: int,
    quantity: str,
    folder: Path,
    title: str,
    key: str,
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
                if c.realisations > 1:  # the range over the realisations, shaded
                    each = np.asarray(c.l2_realisations)
                    ax.fill_between(
                        c.h, each.min(axis=0), each.max(axis=0), color=colour(c), alpha=0.18, lw=0, zorder=1
                    )
            if ref:
                anchor = np.nanmedian([c.l2[0] for c in ref])
                ax.loglog(
                    ref[0].h,
                    anchor * (np.array(ref[0].h) / ref[0].h[0]) ** 2,
                    color="0.55",
                    lw=0.9,
                    ls=":",
                    zorder=1,
                )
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
        for axis, ticks, plain in (
            (ax.xaxis, log_ticks(low / 1.15, high * 1.15), True),
            (ax.yaxis, log_ticks(y_low, y_high), False),
        ):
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
    realisations = max((c.realisations for c in chosen), default=1)
    if realisations > 1:
        caption += (
            f" Each line is the L2 error pooled over {realisations} realisations (seeds); the "
            "shaded band, where wider than the line, is the range over them."
        )
    if twins:
        caption += (
            " "
            + "; ".join(
                f"{b} and {a} are the same kernel in {dim}D, so their lines coincide ({a} dashed, open "
                "markers)"
                for a, b in twins.items()
            )
            + "."
        )
    return FigureFile(key, str(path), caption)


def _orders_tables(
    cases: Sequence[conv.ConvergenceCase],
    dim: int,
    quantity: str,
    group: Callable[[conv.ConvergenceCase], str],
) -> list[Table]:
    """Two tables, one number per cell: the fitted order of the L2 error (mean ± standard deviation
    over the realisations, or the finest local slope marked † where the range is not asymptotic),
    and the L2 error at the finest resolution (folded in the HTML). The L∞ orders and errors, the
    local slopes and the fit's own standard error are in results.json."""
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
                order_row.append(match[0].quoted_order() if match else "")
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
    realisations = max((c.realisations for c in chosen), default=1)
    return [
        Table(
            header,
            orders,
            caption=(
                f"{dim}D, {what}: order p of the L2 error (error ~ h^p) per method and disorder, mean ± "
                f"standard deviation over {realisations} realisations, fitted over the finest resolutions "
                f"whose local slopes agree within {conv.ASYMPTOTIC_TOLERANCE:g}. †: not asymptotic (the "
                "finest local slopes differ by more than that); the number is the finest local slope, not "
                "an order."
            ),
        ),
        Table(
            header,
            errors,
            caption=f"{dim}D, {what}: L2 error at the finest resolution ({finest} "
            f"particles per axis), pooled over {realisations} realisations.",
            collapsed=True,
        ),
    ]


def write_report(result: StudyResult, out: str | Path, progress: bool = True) -> dict[str, Path]:
    """Writes report.md, report.html (self-contained), results.json and the PNG figures into ``out``."""
    from .figures import paper_figures
    from .images import FULL_IMAGES, QUICK_IMAGES, kernel_image_figure, kernel_images
    from .properties import prefactor_table_markdown, property_table_markdown

    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    options = result.options
    settings = result.settings or (
        conv.ConvergenceSettings.quick() if options.quick else conv.ConvergenceSettings.full()
    )
    bar = Progress(3 + 4 * len(options.dims), enabled=progress)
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
                    f"{conv.FIELDS[dim].label}, {dim}D periodic box, support R h = {settings.support:g} "
                    "spacings"
                )
                conv_figures[(dim, quantity)] = _convergence_figure(
                    result.convergence,
                    dim,
                    quantity,
                    folder,
                    title,
                    f"convergence_{dim}d_{quantity}",
                    by_kernel,
                )
                bar.advance()
        resolved_dims = sorted({c.dim for c in result.resolved})
        for dim in resolved_dims:
            bar.begin(f"resolved-support figure {dim}D")
            conv_figures[(dim, "resolved")] = _convergence_figure(
                result.resolved,
                dim,
                "value",
                folder,
                f"Convergence of SPH interpolation of {conv.FIELDS[dim].label}, {dim}D, support R h = "
                f"{settings.resolved_support:g} spacings (W_eps's core sampled)",
                f"convergence_{dim}d_value_resolved",
                by_kernel,
            )
            bar.advance()
        eps_figures: dict[int, Any] = {}
        by_schedule: Callable[[conv.ConvergenceCase], str] = lambda c: f"eps {c.eps_schedule or 'fixed'}"  # noqa: E731
        fixed = [c for c in result.resolved if c.kernel == "lorentzian"]
        for dim in resolved_dims:
            bar.begin(f"eps schedule figure {dim}D")
            eps_figures[dim] = _convergence_figure(
                [c for c in fixed + result.eps_schedules if c.quantity == "value"],
                dim,
                "value",
                folder,
                f"W_eps (eps_0 = {settings.eps0:g}) with eps fixed, proportional to h and to h^2, {dim}D, "
                f"support {settings.resolved_support:g} spacings",
                f"eps_schedules_{dim}d",
                by_schedule,
            )
            bar.advance()
        bar.begin("kernel images")
        images = kernel_images(QUICK_IMAGES if options.quick else FULL_IMAGES, options.seed)
        image_figure = kernel_image_figure(folder, images)
        result.kernel_images = images.summary()
        bar.advance()
        bar.begin("report")
        result.figures = figures + list(conv_figures.values()) + list(eps_figures.values()) + [image_figure]
        doc = _document(
            result,
            settings,
            figures,
            conv_figures,
            eps_figures,
            image_figure,
            property_table_markdown,
            prefactor_table_markdown,
        )
        (folder / "report.md").write_text(doc.markdown(folder), encoding="utf-8")
        (folder / "report.html").write_text(doc.html(), encoding="utf-8")
        (folder / "results.json").write_text(
            json.dumps(result.as_dict(), indent=1, default=_json_default) + "\n", encoding="utf-8"
        )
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
    cells = [
        [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])] for line in rows
    ]
    return [Table(cells[0], cells[2:]), *(Paragraph(note) for note in notes)]


def _no_resolved_3d(result: StudyResult, settings: conv.ConvergenceSettings) -> str:
    """Why the resolved-support series does not run in 3D, in numbers: the neighbours, |k| h at the
    finest resolution one could afford, the resolution the h^2 regime needs, and how closely the three
    methods agree on the 2D lattice of this run, where the smoothing error dominates already."""
    reach = conv.resolved_reach(settings, 3)
    text = (
        f"Not in 3D. With a support of {settings.resolved_support:g} spacings a 3D particle has about "
        f"{reach['neighbours']:.0f} neighbours and h = {settings.resolved_support / 2:g} spacings, so at "
        f"{reach['finest']:.0f} particles per axis the test field's |k| h is {reach['k_h_finest']:.2f}: "
        "the smoothing error is far from its h^2 regime, and much larger than the summation error, the "
        "only error in which plain SPH, Shepard and the linear correction differ (in the continuum limit, "
        "on a periodic box, the three are one for a symmetric kernel), so the three give the same numbers"
    )
    finest = [
        c
        for c in result.resolved
        if c.dim == 2 and c.kernel == "m4" and c.disorder == 0.0 and c.quantity == "value"
    ]
    if len(finest) > 1:
        errors = [c.l2[-1] for c in finest]
        text += (
            f"; on the 2D lattice below they differ by {max(errors) / min(errors) - 1:.1e} (relative, "
            "M4, finest resolution)"
        )
    return text + (
        f". Reaching |k| h = {reach['k_h_target']:g} takes {reach['per_axis_needed']:.0f} particles per "
        f"axis, {reach['particles_needed']:.1e} in all, per realisation. The 3D series would test nothing "
        "the 1D and 2D ones do not, so it is not run, and no verdict uses it."
    )


def _document(
    result: StudyResult,
    settings: conv.ConvergenceSettings,
    figures: list[Any],
    conv_figures: dict[tuple[int, str], Any],
    eps_figures: dict[int, Any],
    image_figure: Any,
    property_md: Callable[[Any], str],
    prefactor_md: Callable[[Any], str],
) -> Document:
    options = result.options
    doc = Document("sphcore study: the claims of Yuan, Fu & Yu on W_eps, measured")
    doc.add(Paragraph(f"The paper: {PAPER}."))
    mode = "quick" if options.quick else "full"
    doc.add(
        Paragraph(
            f"sphcore {__version__}, {mode} study, dimensions {', '.join(map(str, options.dims))}, seed "
            f"{options.seed}. Every number below was computed by the library when this report was written; "
            "`results.json` holds them all; a click on a figure opens it full size. Convention: W(x, h) = "
            "sigma_D / h^D f(|x|/h) on |x| <= R h; for the paper's kernels d = |x| / d_W with d_W = 2h, and "
            "eps is in units of d_W."
        )
    )
    doc.add(Heading("Summary"))
    counts = {
        v: sum(x.verdict == v for x in result.verdicts) for v in ("holds", "holds partly", "does not hold")
    }
    doc.add(
        Paragraph(
            f"Of the paper's {len(result.verdicts)} claims tested here, {counts['holds']} hold, "
            f"{counts['holds partly']} hold partly and {counts['does not hold']} do not hold. The numbers "
            "behind each verdict are in the next section; the measurements follow."
        )
    )
    doc.add(
        BulletList(
            [
                f"**{word}** ({counts[word]}): "
                + "; ".join(v.claim for v in result.verdicts if v.verdict == word)
                + "."
                for word in ("does not hold", "holds partly", "holds")
                if counts[word]
            ]
        )
    )
    doc.add(Heading("Verdicts"))
    doc.add(
        Table(
            ["claim of the paper", "verdict", "the numbers that decide it", "use instead"],
            [[v.claim, v.verdict, v.evidence, v.instead] for v in result.verdicts],
        )
    )
    doc.add(Heading("1. The paper's figures, reproduced and extended"))
    for fig in figures:
        doc.add(Figure(Path(fig.path), fig.title))
    doc.add(Heading("2. Kernel properties"))
    doc.add(
        Paragraph(
            "Per kernel and dimension (h = 1): sigma_D; W(edge)/W(0); the jumps of W, W', W'' at the "
            "support edge and at the origin; the smoothness class on R^D (the lowest derivative order that "
            "jumps, measured from one-sided fits); the moments of |x|^2 and |x|^4; the Dehnen & Aly "
            "resolution ratio H/h (h = 2 sigma); and, in 3D, where the Fourier transform first goes "
            "negative (Dehnen & Aly's pairing-instability criterion)."
        )
    )
    doc.add(*_markdown_table(property_md(result.properties)))
    doc.add(Heading("3. The printed prefactor"))
    doc.add(
        Paragraph(
            "The paper normalises W_eps with 1/(4 pi d_W^3) (eq. 4). Its integral over R^3 is "
            "(eps/pi)(1 - eps atan(1/eps)), not 1; in 1D and 2D the table uses the analogue 1/(S_D d_W^D). "
            "sigma_exact is the constant sphcore uses (closed form)."
        )
    )
    doc.add(*_markdown_table(prefactor_md(result.prefactor)))
    doc.add(Heading("4. Convergence and consistency"))
    doc.add(
        Paragraph(
            "Particles on the lattice of the periodic unit box, or moved by up to 10% or 30% of the spacing "
            f"per axis (uniformly, seeded); volumes dx^D; support R h = {settings.support:g} spacings for "
            f"every kernel (about 5, 18 and 58 neighbours in 1, 2, 3 D); errors at {settings.points} random "
            "points per realisation, the same at every resolution; resolutions "
            + "; ".join(
                f"{d}D: {', '.join(map(str, settings.resolutions[d]))} per axis" for d in options.dims
            )
            + " (with the resolved support: "
            + "; ".join(
                f"{d}D: {', '.join(map(str, settings.resolved_resolutions[d]))}"
                for d in options.dims
                if d in settings.resolved_dims
            )
            + "). Methods: plain SPH; Shepard (values) or Bonet-Lok (gradients); the linear "
            "reproducing-kernel correction."
        )
    )
    doc.add(
        Paragraph(
            f"Uncertainty and the asymptotic range. Every series is measured on {settings.realisations} "
            "realisations (seeds): each draws its own evaluation points and its own disorder. The error "
            "shown is the L2 error pooled over them. An order is quoted only where the measured range is "
            "asymptotic: the local slopes log(e_i+1/e_i)/log(h_i+1/h_i) of successive resolutions must "
            f"agree within {conv.ASYMPTOTIC_TOLERANCE:g} (largest minus smallest) over at least the finest "
            f"{conv.MIN_FIT_POINTS} resolutions. The order is then the least-squares slope over the longest "
            "such run of finest resolutions, fitted to each realisation; the tables give the mean ± the "
            "standard deviation over the realisations (results.json adds their range, the local slopes, the "
            "fitted range and the fit's own standard error). A series that fails the test is marked † with "
            "its finest local slope. At a fixed number of neighbours the summation error of plain SPH does "
            "not shrink with h, so its error levels off: its local slopes fall towards 0, its asymptotic "
            "order."
        )
    )
    for dim in options.dims:
        for quantity in ("value", "gradient"):
            doc.add(Heading(f"{dim}D, {quantity}s", 3))
            doc.add(*_orders_tables(result.convergence, dim, quantity, lambda c: c.label))
            doc.add(Figure(Path(conv_figures[(dim, quantity)].path), conv_figures[(dim, quantity)].title))
    doc.add(Heading("How many neighbours a kernel needs: the partition of unity", 3))
    doc.add(
        Paragraph(
            "max |sum_j V_j W(y - x_j) - 1| over random points y of a periodic lattice: how well plain SPH "
            "reproduces a constant, against the support radius R h in lattice spacings. W_eps's core has a "
            "width eps d_W = 0.2 h at eps = 0.1, so the lattice must sample it."
        )
    )
    for dim in options.dims:
        table = result.partition_of_unity.get(dim, {})
        doc.add(
            Table(
                ["kernel"] + [f"{s:g} spacings" for s in PU_SUPPORTS],
                [[label] + [f"{row[s]:.2e}" for s in PU_SUPPORTS] for label, row in table.items()],
                caption=f"{dim}D",
            )
        )
    doc.add(Heading(f"Support of {settings.resolved_support:g} spacings: W_eps's core sampled", 3))
    doc.add(
        Paragraph(
            "The same study with R h = "
            + f"{settings.resolved_support:g}"
            + " spacings for W_eps, its smooth variant, M4 and Wendland C2: the fair test of the paper's "
            "accuracy claims."
        )
    )
    resolved_dims = sorted({c.dim for c in result.resolved})
    if 3 in options.dims and 3 not in resolved_dims:
        doc.add(Paragraph(_no_resolved_3d(result, settings)))
    for dim in resolved_dims:
        for quantity in ("value", "gradient"):
            doc.add(*_orders_tables(result.resolved, dim, quantity, lambda c: c.label))
        doc.add(Figure(Path(conv_figures[(dim, "resolved")].path), conv_figures[(dim, "resolved")].title))
    doc.add(Heading("W_eps with eps fixed, proportional to h, and to h^2", 3))
    doc.add(
        Paragraph(
            "eps is dimensionless, in units of d_W = 2h (the reading of the paper's proof, where eps "
            f"multiplies d_W), starting from eps_0 = {settings.eps0:g} at the coarsest resolution, support "
            f"{settings.resolved_support:g} spacings. Read as a length eps d_W, the schedules are eps = O(h) "
            "(fixed) and eps = O(h^2) (proportional to h), the paper's two cases."
        )
    )
    for dim in resolved_dims:
        fixed = [
            c for c in result.resolved if c.kernel == "lorentzian" and c.dim == dim and c.quantity == "value"
        ]
        doc.add(
            *_orders_tables(
                fixed + [c for c in result.eps_schedules if c.dim == dim],
                dim,
                "value",
                lambda c: f"eps {c.eps_schedule or 'fixed'}",
            )
        )
        doc.add(Figure(Path(eps_figures[dim].path), eps_figures[dim].title))
    doc.add(Heading("The gradient of a linear field", 3))
    doc.add(
        Paragraph(
            "SPH gradient of f = x (exact value 1) at the centre of an open lattice with 40 spacings per "
            "support radius (the kernel's core resolved), plain and with the linear correction."
        )
    )
    doc.add(
        Table(
            ["kernel", "lattice, plain", "lattice, linear", "30% disorder, plain", "30% disorder, linear"],
            [
                [
                    k,
                    f"{v['lattice_plain']:.6f}",
                    f"{v['lattice_linear']:.12f}",
                    f"{v['disordered_plain']:.6f}",
                    f"{v['disordered_linear']:.12f}",
                ]
                for k, v in result.linear_field.items()
            ],
        )
    )
    _images_section(doc, result.kernel_images, image_figure)
    return doc


def _images_section(doc: Document, numbers: dict[str, Any], figure: Any) -> None:
    """Section 5: one clustered particle set drawn with W_eps, its C-infinity variant, M4 and
    Wendland C4, and what to look for in the pictures."""
    kernels = numbers["kernels"]
    names = {
        "lorentzian": "W_eps",
        "lorentzian_smooth": "the C-infinity variant",
        "wendland_c4": "Wendland C4",
    }
    rms = {name: kernels[name]["relative_difference_from_m4_rms"] for name in names}
    widest = max(rms, key=lambda name: rms[name])
    worst = max(entry["image_mass_relative_error"] for entry in kernels.values())
    same_h = all(entry["h_factor"] == 1.0 for entry in kernels.values())
    projection = (
        "**A projection hides the edge.** The four column densities (a) look alike. Each differs from "
        "M4 by "
        + ", ".join(f"{rms[name]:.1%} rms ({label})" for name, label in names.items())
        + f" (b), in blotches the size of h, most for {names[widest]}: the kernels smooth the same "
        "particle noise over different widths. No rims show: the column of a W_eps particle falls to "
        "zero at its edge as sqrt((R h)^2 - s^2), continuously, and about "
        f"{numbers['discs_per_point']:.0f} particles' discs overlap at each point of the image."
    )
    slices = (
        "**A slice shows it.** Where the plane z = 0.5 cuts the support sphere of a W_eps particle, the "
        "density jumps by m W(edge), about "
        f"{kernels['lorentzian']['edge_jump_over_density']:.1%} of the density of "
        f"{numbers['neighbours'] + 1} particles in a support. The relative change between neighbouring "
        "pixels (c1) is a web of thin arcs of circles, one per particle the plane cuts, and the density "
        "along a line (b3) has small steps. The C-infinity variant (c2) has no arcs; its rings, which "
        "W_eps has too, surround the particles nearest the plane: the Lorentzian core (0.2 h wide) the "
        "two share, which also gives both the narrow spikes in (b3). M4 and Wendland C4 (c3, c4) vary "
        "smoothly, on the scale of h."
    )
    mass = (
        "**Every kernel keeps the mass.** The pixel method integrates each kernel's own column exactly "
        "over each pixel, and the periodic box wraps every support into the image, so each image times "
        f"the pixel area is the total mass to {worst:.1g} (relative): the kernels move the mass about, "
        "none loses it."
    )
    doc.add(Heading("5. W_eps's edge in a picture"))
    doc.add(
        Paragraph(
            f"The same {numbers['particles']:,} particles, a Plummer sphere in a uniform background, drawn "
            "with W_eps, its C-infinity variant, M4 and Wendland C4, every kernel with the same h (from the "
            f"{numbers['neighbours']}th neighbour with M4's support radius"
            + (
                "; all four have support radius 2h, so each particle reaches the same neighbours with each"
                if same_h
                else ", times M4's support radius over the kernel's, so each particle reaches the same "
                "neighbours with each"
            )
            + "). What to look for:"
        )
    )
    doc.add(BulletList([projection, slices, mass]))
    doc.add(Figure(Path(figure.path), figure.title))
