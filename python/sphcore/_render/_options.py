"""The options of ``sphcore render`` checked against each other and against the snapshot: the
field, the output names, the colour map, the smoothing lengths' convention and the box."""

from __future__ import annotations

import argparse
import importlib
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ._settings import AXIS_NAMES, SWIFT_GAMMA, InputError, RunError

if TYPE_CHECKING:
    from ..io import Snapshot
    from ._images import _Frame


def _numbers(values: Sequence[float]) -> str:
    """Numbers as a comma-separated option value."""
    return ",".join(f"{v:g}" for v in values)


def _check_options(args: argparse.Namespace) -> None:
    """What the options say of each other, before anything is read."""
    projection = args.kind == "projection"
    if projection and args.normalize:
        raise InputError("--normalize applies to slices (--kind slice), got it with --kind projection")
    if not projection and args.method is not None:
        raise InputError(f"--method applies to projections, got --method {args.method} with --kind slice")
    if not projection and args.depth is not None:
        raise InputError(
            f"--depth applies to projections (a slab), got --depth {args.depth:g} with --kind slice, "
            "whose plane --at places"
        )
    if projection and args.at is not None and args.depth is None:
        raise InputError(
            f"--at places a projection's slab, whose --depth is missing: got --at {args.at:g} alone "
            "(or pass --kind slice for a slice)"
        )
    if args.bounds is not None:
        if args.center is not None or args.width is not None:
            given = "--center" if args.center is not None else "--width"
            raise InputError(
                f"--bounds gives the whole range: give it or --center and --width, not it and {given}"
            )
        x0, x1, y0, y1 = args.bounds
        if not (x0 < x1 and y0 < y1):
            raise InputError(f"--bounds must have X0 < X1 and Y0 < Y1, got {_numbers(args.bounds)}")
    if args.vmin is not None and args.vmax is not None and not args.vmin < args.vmax:
        raise InputError(f"--vmin must be < --vmax, got --vmin {args.vmin:g} and --vmax {args.vmax:g}")
    if args.log and args.vmin is not None and args.vmin <= 0:
        raise InputError(
            f"--vmin must be > 0 on a logarithmic colour scale (--log, the default), got {args.vmin:g}: "
            "pass --linear for a linear one"
        )
    if args.threads is not None and (args.scheduler is not None or args.workers is not None):
        raise InputError(
            f"--threads {args.threads} sets the threads of this process; the workers of --scheduler or "
            "--workers have their own"
        )
    if args.gamma is not None and args.h_convention not in ("auto", "swift"):
        raise InputError(
            f"--gamma applies to SWIFT's smoothing lengths (--h-convention swift), got --gamma "
            f"{args.gamma:g} with --h-convention {args.h_convention}"
        )


def _require_modules(*, distributed: bool) -> None:
    needed = ["dask.array", "h5py", "matplotlib"] + (["distributed"] if distributed else [])
    for name in needed:
        try:
            importlib.import_module(name)
        except ImportError:
            raise RunError(
                "sphcore render needs dask, h5py and matplotlib (and distributed for --scheduler and "
                f"--workers), and {name.split('.')[0]} could not be imported: "
                'pip install "sphcore[dask,report]"'
            ) from None


def _read(args: argparse.Namespace) -> Snapshot:
    """The snapshot, opened (nothing read), by its absolute path (so that workers elsewhere find
    its files too), with what every image needs: smoothing lengths, particles, three dimensions."""
    from ..io import read_hdf5

    given = args.snapshot
    try:
        snapshot = read_hdf5(os.path.abspath(given), args.part_type)
    except (OSError, ValueError) as error:
        raise InputError(f"SNAPSHOT {given!r}: {error}") from None
    group = f"PartType{snapshot.part_type}"
    if snapshot.h is None:
        raise InputError(
            f"SNAPSHOT {given!r}: {group} has no smoothing lengths (a SmoothingLengths, SmoothingLength or "
            "Hsml dataset), which an image of SPH particles needs"
        )
    if snapshot.positions.shape[0] == 0:
        raise InputError(f"SNAPSHOT {given!r}: {group} has no particles")
    dimension = snapshot.header.get("Dimension")
    if dimension is not None and dimension != 3:
        raise InputError(
            f"SNAPSHOT {given!r}: its Header says Dimension = {dimension!r}, and sphcore render draws "
            "3-D snapshots"
        )
    return snapshot


@dataclass(frozen=True)
class _Field:
    """What is drawn: the density (``values`` None) or a dataset's values, dask (N,); and
    whether the particles' densities are needed (for their volumes m / rho)."""

    name: str
    values: Any
    densities: bool

    def label(self, args: argparse.Namespace, frame: _Frame) -> str:
        along = AXIS_NAMES[frame.axis]
        shepard = ", Shepard-normalised" if args.normalize else ""
        if self.values is None:
            return "column density" if args.kind == "projection" else f"density{shepard}"
        if args.kind == "projection":
            return f"{self.name}, mass-weighted along {along}"
        return f"{self.name}{shepard}"


def _field(snapshot: Snapshot, args: argparse.Namespace) -> _Field:
    from ..io import read_dataset

    group = f"PartType{snapshot.part_type}"
    values = None
    if args.field != "density":
        try:
            values = read_dataset(snapshot, args.field)
        except ValueError as error:
            raise InputError(f"--field {args.field!r}: {error}; or 'density'") from None
        if values.ndim != 1:
            raise InputError(
                f"--field {args.field!r} must be a dataset with one number per particle, got `{group}/"
                f"{args.field}` of shape {values.shape}"
            )
    needs_densities = args.kind == "slice" and (values is not None or args.normalize)
    if needs_densities and snapshot.densities is None:
        why = "--normalize" if values is None else f"--field {args.field!r} with --kind slice"
        raise InputError(
            f"{why} needs the particles' densities (their volumes are m / rho), and {group} of "
            f"{snapshot.files[0]!r} has no Densities or Density dataset"
        )
    return _Field(args.field, values, needs_densities)


def _stem(snapshot: Snapshot) -> str:
    """The snapshot's name without ``.hdf5`` (and the number of a multi-file snapshot's file)."""
    name = re.sub(r"\.(hdf5|h5)$", "", Path(snapshot.files[0]).name)
    return re.sub(r"\.[0-9]+$", "", name) if len(snapshot.files) > 1 else name


def _outputs(args: argparse.Namespace, snapshot: Snapshot) -> tuple[Path, Path]:
    """The image's path and the array's (the same with ``.npy``)."""
    from matplotlib.backend_bases import FigureCanvasBase

    given = args.out if args.out is not None else f"{_stem(snapshot)}_{args.field}_{args.kind}.png"
    image = Path(given)
    if not image.suffix:
        image = image.with_suffix(".png")
    kind = image.suffix[1:].lower()
    if kind == "npy":
        raise InputError(
            f"--out names the image, and the array goes beside it with .npy for its suffix: got {given!r}; "
            "give image.png, say"
        )
    formats = FigureCanvasBase.get_supported_filetypes()
    if kind not in formats:
        raise InputError(
            f"--out {given!r}: matplotlib cannot write .{kind} images (it writes {', '.join(formats)})"
        )
    array = image.with_suffix(".npy")
    for path in (image, array):
        for file in snapshot.files:
            if path.exists() and os.path.samefile(path, file):
                raise InputError(f"--out {given!r} would overwrite the snapshot's file {file!r}")
    return image, array


def _require_colour_map(name: str) -> None:
    import matplotlib

    if name not in matplotlib.colormaps:
        known = ", ".join(sorted(n for n in matplotlib.colormaps if not n.endswith("_r"))[:12])
        raise InputError(f"--cmap {name!r} is not one of matplotlib's colour maps ({known}, ...)")


def _smoothing(snapshot: Snapshot, args: argparse.Namespace, radius: float) -> tuple[float, str]:
    """The factor from the file's smoothing lengths to sphcore's h with the same support, and a
    line saying what it is."""
    convention = args.h_convention
    if convention == "auto":
        convention = "swift" if snapshot.header.get("Code") == "SWIFT" else "support"
    how = f"--h-convention {args.h_convention}" + (
        f", taken as {convention}" if args.h_convention == "auto" else ""
    )
    if args.gamma is not None and convention != "swift":
        raise InputError(
            f"--gamma applies to SWIFT's smoothing lengths, and --h-convention auto takes those of "
            f"{snapshot.files[0]!r} as the support radius (its Header has no Code = SWIFT): give "
            "--h-convention swift too"
        )
    source = snapshot.sources["h"]
    if convention == "sphcore":
        return 1.0, f"{source} as sphcore's h ({how})"
    if convention == "support":
        return 1.0 / radius, f"{source} as the support radius H, h = H / {radius:g} ({how})"
    gamma, kernel = (args.gamma, "--gamma") if args.gamma is not None else _swift_gamma(snapshot)
    return gamma / radius, (
        f"{source} as SWIFT's h, support {gamma:.7g} h ({kernel}): "
        f"h = {gamma:.7g} h_file / {radius:g} ({how})"
    )


def _swift_gamma(snapshot: Snapshot) -> tuple[float, str]:
    """SWIFT's H / h for the kernel the file names, and that name."""
    h5py: Any = importlib.import_module("h5py")
    path = snapshot.files[0]
    with h5py.File(path, "r") as handle:
        scheme = handle.get("HydroScheme")
        name = scheme.attrs.get("Kernel function") if isinstance(scheme, h5py.Group) else None
    if isinstance(name, np.ndarray) and name.size == 1:
        name = name.reshape(()).item()
    if isinstance(name, bytes):
        name = name.decode("utf-8", errors="replace")
    if not isinstance(name, str):
        raise InputError(
            f"--h-convention swift needs SWIFT's gamma = H / h, and {path!r} names no kernel (HydroScheme "
            "'Kernel function'): give --gamma (1.825742 for the cubic spline in 3-D)"
        )
    if name.strip() not in SWIFT_GAMMA:
        raise InputError(
            f"--h-convention swift needs SWIFT's gamma = H / h, and the kernel {name!r} of {path!r} is not "
            f"one of {sorted(SWIFT_GAMMA)!r}: give --gamma"
        )
    return SWIFT_GAMMA[name.strip()], name.strip()


def _periods(snapshot: Snapshot, boundary: str) -> NDArray[np.float64]:
    """The period along each axis, 0 where open."""
    if boundary == "open" or (snapshot.box is None and boundary == "auto"):
        return np.zeros(3)
    if snapshot.box is None:
        raise InputError(
            f"--boundary periodic needs the box, and the Header of {snapshot.files[0]!r} has no BoxSize "
            "(or 0)"
        )
    if boundary == "auto" and snapshot.periodic is False:
        return np.zeros(3)
    return np.array(snapshot.box, dtype=np.float64)
