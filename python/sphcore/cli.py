"""The ``sphcore`` command (also ``python -m sphcore``).

``sphcore report`` runs the study and writes the report, ``sphcore kernels`` prints the kernel
table, ``sphcore --version`` the version; ``sphcore`` alone prints the help.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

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


def _parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="sphcore",
        description="SPH kernels: the study of the paper's claims, and tables. "
        "Run a command with --help for its options.",
    )
    parser.add_argument("--version", action="version", version=f"sphcore {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="{report,kernels}")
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
