"""The picture of an image: its title, its dots per inch, and the figure with labelled axes and a
colour bar."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ._settings import AXIS_NAMES, DPI_RANGE, FIGURE_WIDTH, IMAGE_AXES, InputError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ..io import Snapshot
    from ._images import _Frame


def _title(snapshot: Snapshot, args: argparse.Namespace, frame: _Frame) -> str:
    name = f"{Path(snapshot.files[0]).name}, PartType{snapshot.part_type}"
    along = AXIS_NAMES[frame.axis]
    if args.kind == "slice":
        return f"{name}: slice at {along} = {frame.at:g}"
    if frame.at is None or args.depth is None:
        return f"{name}: projection along {along}"
    low, high = frame.at - args.depth / 2, frame.at + args.depth / 2
    return f"{name}: projection along {along} of {low:g} <= {along} < {high:g}"


def _dpi(frame: _Frame) -> int:
    nx, _ = frame.shape
    return int(min(max(math.ceil(nx / FIGURE_WIDTH), DPI_RANGE[0]), DPI_RANGE[1]))


def _figure(
    image: NDArray[np.float64],
    frame: _Frame,
    label: str,
    args: argparse.Namespace,
    title: str,
    array_path: Path,
) -> Figure:
    """The image drawn by sphcore.plot.image into a figure of its own (no pyplot: no backend, no
    window), its colour bar beside it."""
    from matplotlib.figure import Figure

    from ..plot import image as draw

    finite = image[np.isfinite(image)]
    if finite.size == 0:
        raise InputError(f"the image has no finite pixel (no particle reaches it), as {array_path} holds it")
    if args.log and not np.any(finite > 0):
        raise InputError(
            "the image has no pixel > 0 to draw on a logarithmic colour scale (--log, the default; its "
            f"values go from {finite.min():g} to {finite.max():g}): pass --linear ({array_path} is written)"
        )
    (x0, x1), (y0, y1) = frame.bounds
    height = min(max(FIGURE_WIDTH * (y1 - y0) / (x1 - x0), 1.5), 3 * FIGURE_WIDTH)
    figure = Figure(figsize=(FIGURE_WIDTH + 1.8, height + 0.9), layout="constrained")
    axes = figure.add_subplot()
    x_name, y_name = (AXIS_NAMES[a] for a in IMAGE_AXES[frame.axis])
    try:
        draw(
            image,
            frame.bounds,
            ax=axes,
            log=args.log,
            cmap=args.cmap,
            vmin=args.vmin,
            vmax=args.vmax,
            label=label,
            xlabel=x_name,
            ylabel=y_name,
        )
    except ValueError as error:  # limits beyond the data: the message names vmin or vmax
        raise InputError(f"{error} ({array_path} is written)") from None
    axes.set_title(title, fontsize="medium")
    return figure
