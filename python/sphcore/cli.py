"""The ``sphcore`` command (also ``python -m sphcore``).

``sphcore report`` runs the study and writes the report, ``sphcore kernels`` prints the kernel
table, ``sphcore render`` draws a projection or a slice of a snapshot (the work is in
:mod:`sphcore._render`, imported only for that command, so that the others and ``--help`` never
import dask), ``sphcore --version`` the version; ``sphcore`` alone prints the help.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any

_DIMS_ERROR = "--dims takes a comma-separated list of 1, 2, 3, got {text!r}"


def _dims(text: str) -> tuple[int, ...]:
    try:
        dims = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(_DIMS_ERROR.format(text=text)) from None
    if not dims or any(d not in (1, 2, 3) for d in dims):
        raise argparse.ArgumentTypeError(_DIMS_ERROR.format(text=text))
    return tuple(sorted(set(dims)))


def _kernels(text: str) -> tuple[str, ...]:
    from .kernels import kernel

    names = tuple(part.strip() for part in text.split(",") if part.strip())
    for name in names:
        try:
            kernel(name)
        except ValueError as error:
            raise argparse.ArgumentTypeError(str(error)) from None
    if not names:
        raise argparse.ArgumentTypeError("--kernels takes a comma-separated list of kernel names")
    return names


def _count(text: str) -> int:
    """An integer >= 1 (a pixel, worker or thread count)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def _positive(text: str) -> float:
    """A finite number > 0 (a length, a time)."""
    value = _finite(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def _numbers(*counts: int, positive: bool = False, what: str) -> Callable[[str], tuple[float, ...]]:
    """A comma-separated list of `counts` finite numbers (> 0 with `positive`)."""

    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(part) for part in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"takes {what}, got {text!r}") from None
        if len(values) not in counts or not all(map(math.isfinite, values)):
            raise argparse.ArgumentTypeError(f"takes {what}, got {text!r}")
        if positive and not all(v > 0 for v in values):
            raise argparse.ArgumentTypeError(f"takes {what}, each > 0, got {text!r}")
        return values

    return parse


def _shape(text: str) -> tuple[int, int]:
    parts = text.split(",")
    try:
        values = tuple(int(part) for part in parts)
    except ValueError:
        values = ()
    if len(values) != 2 or min(values) < 1:
        raise argparse.ArgumentTypeError(f"takes NX,NY, two integers >= 1, got {text!r}")
    return values[0], values[1]


def _kernel_name(text: str) -> str:
    from .kernels import kernel

    try:
        kernel(text)
    except (ValueError, TypeError) as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


RENDER_DESCRIPTION = """\
Draw a projection or a slice of a GADGET, AREPO, SWIFT or GIZMO HDF5 snapshot
and write it as an image with a colour bar and labelled axes (--out, PNG by
default) and as a NumPy array beside it (the same name ending in .npy).

The .npy holds the image as float64, shape (NY, NX): row j along the image's y,
column i along its x, pixel (0, 0) at the lower left corner (x0, y0), as
sphcore.project and sphcore.slice return it (draw it with
imshow(a, origin="lower", extent=(x0, x1, y0, y1))). The image's (x, y) are the
axes after the line of sight in cyclic order: (x, y) along z, (y, z) along x,
(z, x) along y.

Fields (--field):
  density   projection: the column density, sum_j m_j F_j, F_j particle j's
            kernel integrated along the line of sight (mass per area; no
            densities needed); slice: the SPH density at the plane,
            sum_j m_j W(r - r_j, h_j).
  DATASET   any dataset of the particle type with one number per particle
            (InternalEnergy, Temperature, ...). projection: its mass-weighted
            mean along the line of sight, sum_j m_j A_j F_j / sum_j m_j F_j
            (the density-weighted projection; NaN where no particle reaches);
            slice: sum_j (m_j / rho_j) A_j W(r - r_j, h_j), which needs the
            file's densities (--normalize divides by sum_j (m_j / rho_j) W).

Smoothing lengths: sphcore's kernel W(r, h) has support R h (R = 2 for m4 and
the Wendland kernels, 2.5 for m5, 3 for m6). --h-convention says what the
file's smoothing length is, and the image uses sphcore's --kernel with the same
support: 'support' for GADGET, GIZMO and AREPO (their SmoothingLength or Hsml
is the support radius H: h = H / R); 'swift' for SWIFT (its h has support
gamma h, gamma of the kernel SWIFT ran with, from the file's HydroScheme
"Kernel function" in 3-D, 1.825742 for its cubic spline, or --gamma: h =
gamma h_file / R); 'sphcore' to take the file's h as sphcore's; 'auto' (the
default) is 'swift' for a file whose Header says Code = SWIFT, else 'support'.

Without --scheduler or --workers the blocks run one after another in this
process, each on --threads threads (Ctrl-C stops at once); --workers N starts a
local cluster of N single-threaded processes; --scheduler connects to a running
dask.distributed scheduler, whose workers must be able to read the snapshot at
its absolute path.
"""


def _render_parser(sub: Any) -> None:
    render = sub.add_parser(
        "render",
        help="draw a projection or a slice of a snapshot: an image and its array (.npy)",
        description=RENDER_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    render.add_argument(
        "snapshot",
        metavar="SNAPSHOT",
        help="a snapshot file (any file of a multi-file snapshot stands for all of them), or its stem",
    )
    what = render.add_argument_group("what to draw")
    what.add_argument(
        "--field",
        default="density",
        help="'density' (default) or a dataset of the particle type with one number per particle",
    )
    what.add_argument(
        "--kind",
        choices=("projection", "slice"),
        default="projection",
        help="a projection along the line of sight (default) or a slice through the plane at --at",
    )
    what.add_argument(
        "--part-type",
        type=int,
        choices=range(6),
        default=0,
        metavar="N",
        help="the particle type, 0 to 5: the group PartType<N> (default 0, the gas)",
    )
    what.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="the image (a .png, or any format matplotlib writes: .pdf, .svg, ...); the array goes to "
        "FILE with .npy for its suffix (default: <snapshot>_<field>_<kind>.png here)",
    )
    particles = render.add_argument_group("the particles")
    particles.add_argument(
        "--kernel", type=_kernel_name, default="m4", metavar="NAME", help="sphcore's kernel (default m4)"
    )
    particles.add_argument(
        "--h-convention",
        choices=("auto", "support", "swift", "sphcore"),
        default="auto",
        help="what the file's smoothing length is (see above; default auto)",
    )
    particles.add_argument(
        "--gamma",
        type=_positive,
        default=None,
        help="SWIFT's H / h, with --h-convention swift (default: from the file's kernel)",
    )
    particles.add_argument(
        "--boundary",
        choices=("auto", "periodic", "open"),
        default="auto",
        help="periodic in the file's BoxSize, or open; auto (default): periodic when the file has a "
        "BoxSize and does not say that the run was not periodic. Periodic coordinates are wrapped "
        "into [0, L)",
    )
    image = render.add_argument_group("the image")
    image.add_argument(
        "--axis",
        choices=("x", "y", "z"),
        default="z",
        help="the line of sight, normal to a slice (default z)",
    )
    pixels = image.add_mutually_exclusive_group()
    pixels.add_argument(
        "--pixels",
        type=_count,
        default=None,
        metavar="N",
        help="pixels along the image's longer side, the other side in proportion (default 512)",
    )
    pixels.add_argument("--shape", type=_shape, default=None, metavar="NX,NY", help="pixels along x and y")
    image.add_argument(
        "--bounds",
        type=_numbers(4, what="X0,X1,Y0,Y1, four finite numbers"),
        default=None,
        metavar="X0,X1,Y0,Y1",
        help="the image's range in its x and y (default: the periodic box, else the particles' extent)",
    )
    image.add_argument(
        "--center",
        type=_numbers(3, what="X,Y,Z, a point of three finite numbers"),
        default=None,
        metavar="X,Y,Z",
        help="a point of the snapshot to centre the image on (and to slice through, unless --at)",
    )
    image.add_argument(
        "--width",
        type=_numbers(1, 2, positive=True, what="W or WX,WY"),
        default=None,
        metavar="W[,WY]",
        help="the image's width along x and y (one number for both; default that of the default bounds)",
    )
    image.add_argument(
        "--at",
        type=_finite,
        default=None,
        metavar="COORD",
        help="the slice's coordinate along the line of sight, or the centre of a projection's --depth "
        "(default: --center's, else the box's centre, else the particles')",
    )
    image.add_argument(
        "--depth",
        type=_positive,
        default=None,
        help="project only the particles within DEPTH / 2 of --at along the line of sight (a slab, "
        "-DEPTH/2 <= d < DEPTH/2, periodic when the box is); default every particle",
    )
    image.add_argument(
        "--method",
        choices=("pixel", "pencil"),
        default=None,
        help="projections: each pixel the column's exact average over it (pixel, default: no particle "
        "smaller than a pixel is lost) or the column at its centre (pencil, as SPLASH and yt draw)",
    )
    image.add_argument(
        "--normalize",
        action="store_true",
        help="slices: divide by sum_j (m_j / rho_j) W (Shepard), exact for constant fields, needs densities",
    )
    colours = render.add_argument_group("colours")
    scale = colours.add_mutually_exclusive_group()
    scale.add_argument(
        "--log", dest="log", action="store_true", default=True, help="a logarithmic colour scale (default)"
    )
    scale.add_argument("--linear", dest="log", action="store_false", help="a linear colour scale")
    colours.add_argument(
        "--cmap", default="viridis", metavar="NAME", help="matplotlib's colour map (default viridis)"
    )
    colours.add_argument("--vmin", type=_finite, default=None, help="the colour scale's lower limit")
    colours.add_argument("--vmax", type=_finite, default=None, help="the colour scale's upper limit")
    computing = render.add_argument_group("computing")
    where = computing.add_mutually_exclusive_group()
    where.add_argument(
        "--scheduler", default=None, metavar="ADDRESS", help="a dask.distributed scheduler (tcp://host:8786)"
    )
    where.add_argument(
        "--workers",
        type=_count,
        default=None,
        metavar="N",
        help="start a local cluster of N worker processes",
    )
    computing.add_argument(
        "--threads",
        type=_count,
        default=None,
        metavar="N",
        help="threads without --scheduler or --workers (default: every core)",
    )
    computing.add_argument(
        "--timeout",
        type=_positive,
        default=10.0,
        metavar="SECONDS",
        help="how long to try to reach --scheduler (default 10)",
    )
    computing.add_argument("--no-progress", action="store_true", help="do not show the progress bars")


def _parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="sphcore",
        description="SPH kernels: the study of the paper's claims, tables, and images of snapshots. "
        "Run a command with --help for its options.",
    )
    parser.add_argument("--version", action="version", version=f"sphcore {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="{report,kernels,render}")
    report = sub.add_parser(
        "report",
        help="run the study and write report.md, report.html and results.json",
        description="Run the study of the paper's claims and write report.md, report.html (figures "
        "embedded) and results.json. A full run writes to ./report, a --quick one to ./report-quick, "
        "so a quick run never replaces a full report unless --out says so.",
    )
    report.add_argument(
        "--out", default=None, help="output folder (default: ./report, or ./report-quick with --quick)"
    )
    report.add_argument(
        "--quick", action="store_true", help="fewer resolutions and kernels (under 2 minutes)"
    )
    report.add_argument(
        "--kernels",
        type=_kernels,
        default=None,
        help="comma-separated kernels for the tables and plots (W_eps and M4 are always measured)",
    )
    report.add_argument(
        "--dims", type=_dims, default=(1, 2, 3), help="comma-separated dimensions (default 1,2,3)"
    )
    report.add_argument(
        "--seed", type=int, default=0, help="seed of the particle disorder and evaluation points"
    )
    report.add_argument(
        "--no-progress", action="store_true", help="do not show the progress bar (e.g. in logs)"
    )
    sub.add_parser("kernels", help="print every kernel's radius, normalisation and smoothness")
    _render_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    if args.command == "kernels":
        from .analysis.table import kernel_table

        sys.stdout.write(kernel_table())
        return 0
    if args.command == "render":
        from ._render import render

        return render(args)
    from .analysis.study import StudyOptions, run_study, write_report

    out = args.out if args.out is not None else ("report-quick" if args.quick else "report")
    options = StudyOptions(quick=args.quick, kernels=args.kernels, dims=args.dims, seed=args.seed)
    try:
        result = run_study(options, progress=not args.no_progress)
        paths = write_report(result, out, progress=not args.no_progress)
    except KeyboardInterrupt:
        sys.stderr.write("\nsphcore report: interrupted\n")
        return 130
    for verdict in result.verdicts:
        sys.stdout.write(f"{verdict.verdict:>14}  {verdict.claim}\n")
    sys.stdout.write(f"\nwrote {paths['markdown']}, {paths['html']} and {paths['json']}\n")
    return 0
