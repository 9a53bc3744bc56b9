"""The ``sphcore`` command."""

from __future__ import annotations

import argparse
import sys
from typing import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sphcore", description="SPH kernels: tables and studies")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("kernels", help="print every kernel's radius, normalisation and smoothness")
    args = parser.parse_args(argv)
    if args.command == "kernels":
        from .analysis.table import kernel_table

        sys.stdout.write(kernel_table())
    return 0
