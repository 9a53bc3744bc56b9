"""``sphcore render``: a projection or a slice of a snapshot, computed with Dask, drawn and saved.

The command's options are defined in :mod:`sphcore.cli`; this module runs it, and is imported
only then (it imports dask, h5py and matplotlib, and distributed for a cluster). In order:

1. the options are checked against each other and against the snapshot, which
   :func:`sphcore.io.read_hdf5` opens without reading any particle data; the field, the
   smoothing lengths' convention, the box and the output names are settled before anything is
   computed, so that bad input fails at once;
2. the scheduler is chosen: without ``--scheduler`` or ``--workers``, Dask's synchronous
   scheduler in this process, each block's call on every core (``--threads``), so that Ctrl-C
   reaches the compiled loops, which poll for it in the main thread, and stops them at once
   (the threaded scheduler's workers cannot be interrupted, and would hold the process until
   their blocks end); with ``--workers N`` a ``distributed.LocalCluster`` of N single-threaded
   processes; with ``--scheduler`` a ``distributed.Client`` of that address;
3. the image is a lazy dask array from :func:`sphcore.distributed.project` (projections) or
   :func:`sphcore.distributed.density` and :func:`~sphcore.distributed.interpolate` at the
   pixel centres of the plane (slices), those points made lazily, row by row, from the same
   doubles as :func:`sphcore.slice_points`;
4. it is computed with a progress bar (dask's ``ProgressBar``, or ``distributed.progress`` for a
   client), saved as ``.npy`` and drawn by :func:`sphcore.plot.image`.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import importlib
import logging
import math
import os
import re
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ._grids import grid_points
from ._validation import require_grid_size
from .kernels import kernel as make_kernel

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .io import Snapshot

#: The image's (x, y) axes for each line of sight, as :func:`sphcore.project` orders them: the
#: two after it in cyclic order, so that (x, y, line of sight) is right-handed.
IMAGE_AXES = {0: (1, 2), 1: (2, 0), 2: (0, 1)}
AXIS_NAMES = ("x", "y", "z")

#: SWIFT's gamma = H / h (support over smoothing length) in 3-D for each kernel it can be built
#: with, by the name its snapshots give in ``HydroScheme`` ``Kernel function``: Dehnen & Aly
#: (2012), table 1, as SWIFT's ``kernel_hydro.h`` has them.
SWIFT_GAMMA = {
    "Cubic spline (M4)": 1.825742,
    "Quartic spline (M5)": 2.018932,
    "Quintic spline (M6)": 2.195775,
    "Wendland C2": 1.936492,
    "Wendland C4": 2.207940,
    "Wendland C6": 2.449490,
}

#: Pixels along the longer side of the image, without --pixels or --shape.
DEFAULT_PIXELS = 512
#: Pixel centres per chunk of a slice's query points (6 MiB of coordinates).
POINTS_PER_CHUNK = 2**18
#: Bytes a pixel takes at most while the image is computed, saved and drawn (the float64 image,
#: matplotlib's masked copy and mask, its colours): for the refusal of images that cannot fit.
BYTES_PER_PIXEL = 32
#: How long a local cluster's worker is given to stop on Ctrl-C before it is killed, in seconds.
KILL_SECONDS = 0.2
#: How often a client's results are checked for, in seconds.
POLL_SECONDS = 0.05
#: Seconds between redraws of a progress bar on a terminal, and when the standard error goes to
#: a file or a pipe (where each redraw is more of the log).
BAR_SECONDS, BAR_SECONDS_LOGGED = 0.1, 10.0
#: The drawn image's width in inches, and the range of the dots per inch of the saved figure
#: (chosen so that the drawn image has about as many dots as the array has pixels).
FIGURE_WIDTH, DPI_RANGE = 5.0, (100, 600)


class InputError(Exception):
    """Input the command refuses, found once the arguments are parsed: the message names the
    option (or the snapshot) and echoes the value; exit status 2, as argparse's own refusals."""


class RunError(Exception):
    """What stops the command other than its input (a scheduler that cannot be reached, a
    package that is missing): exit status 1."""


def render(args: argparse.Namespace) -> int:
    """Runs ``sphcore render`` with the arguments parsed by :mod:`sphcore.cli`; returns the exit
    status: 0, 2 for refused input, 1 for other failures, 130 when interrupted."""
    try:
        return _render(args)
    except KeyboardInterrupt:
        sys.stderr.write("\nsphcore render: interrupted\n")
        return 130
    except InputError as error:
        sys.stderr.write(f"sphcore render: error: {error}\n")
        return 2
    except RunError as error:
        sys.stderr.write(f"sphcore render: error: {error}\n")
        return 1


def _render(args: argparse.Namespace) -> int:
    _check_options(args)
    _require_modules(distributed=args.scheduler is not None or args.workers is not None)
    snapshot = _read(args)
    field = _field(snapshot, args)
    image_path, array_path = _outputs(args, snapshot)
    _require_colour_map(args.cmap)
    radius = float(make_kernel(args.kernel).radius)
    scale, h_note = _smoothing(snapshot, args, radius)
    lengths = _periods(snapshot, args.boundary)
    with _scheduler(args) as scheduler:
        try:
            arrays = _particles(snapshot, field, lengths, scale)
            frame = _frame(args, lengths, arrays["positions"], scheduler)
            if args.depth is not None:
                arrays = _slab(arrays, lengths, frame, args.depth, scheduler)
            lazy = _image(arrays, field, frame, args, lengths, scheduler.block_threads)
            (image,) = scheduler.compute([lazy], f"the {args.kind}")
        except ValueError as error:  # the particles' values, checked as the blocks read them
            raise InputError(str(error)) from None
    image = np.asarray(image, dtype=np.float64)
    array_path.parent.mkdir(parents=True, exist_ok=True)
    np.save(array_path, image)
    figure = _figure(image, frame, field.label(args, frame), args, _title(snapshot, args, frame), array_path)
    # "tight": the colour bar is an inset of the image's Axes, whose labels the layout leaves out.
    figure.savefig(image_path, dpi=_dpi(frame), bbox_inches="tight", pad_inches=0.1)
    (x0, x1), (y0, y1) = frame.bounds
    x_name, y_name = (AXIS_NAMES[a] for a in IMAGE_AXES[frame.axis])
    ny, nx = image.shape
    sys.stdout.write(
        f"wrote {image_path} and {array_path}: {field.label(args, frame)}, {nx} x {ny} pixels over "
        f"{x_name} = {x0:g} to {x1:g} and {y_name} = {y0:g} to {y1:g} (the array: float64, shape "
        f"({ny}, {nx}), rows along {y_name})\nsmoothing lengths: {h_note}\n"
    )
    return 0


# -- the options and the snapshot ------------------------------------------------------------------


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
    from .io import read_hdf5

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
    from .io import read_dataset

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


# -- where the work runs ---------------------------------------------------------------------------


def _bar_seconds() -> float:
    return BAR_SECONDS if sys.stderr.isatty() else BAR_SECONDS_LOGGED


class _Scheduler:
    """Computes dask arrays with a progress bar; ``block_threads`` is the thread count of each
    block's call to the single-machine code."""

    block_threads = 1

    def __init__(self, progress: bool) -> None:
        self.progress = progress

    def compute(self, arrays: list[Any], what: str) -> list[Any]:
        raise NotImplementedError

    def _announce(self, what: str) -> None:
        if self.progress:
            sys.stderr.write(f"computing {what}\n")
            sys.stderr.flush()


class _Local(_Scheduler):
    """Dask's synchronous scheduler, in this process (the blocks one after another, each on
    every thread)."""

    def __init__(self, progress: bool, threads: int) -> None:
        super().__init__(progress)
        self.block_threads = threads

    def compute(self, arrays: list[Any], what: str) -> list[Any]:
        dask: Any = importlib.import_module("dask")
        self._announce(what)
        bar: Any = contextlib.nullcontext()
        if self.progress:
            diagnostics: Any = importlib.import_module("dask.diagnostics")
            bar = diagnostics.ProgressBar(out=sys.stderr, dt=_bar_seconds())
        with bar:
            return list(dask.compute(*arrays))


class _Client(_Scheduler):
    """A ``distributed.Client``: the futures cancelled when interrupted or failed."""

    def __init__(self, progress: bool, client: Any) -> None:
        super().__init__(progress)
        self.client = client

    def compute(self, arrays: list[Any], what: str) -> list[Any]:
        distributed: Any = importlib.import_module("distributed")
        futures = self.client.compute(arrays)
        try:
            self._announce(what)
            if self.progress:
                with contextlib.redirect_stdout(sys.stderr):  # its bar writes to stdout
                    distributed.progress(futures, notebook=False, interval=f"{_bar_seconds()}s")
                sys.stderr.write("\n")  # it ends its line with none
            # Waiting here rather than in gather(): Ctrl-C then finds no gather pending in the
            # client's event loop, which would report its cancellation as an unretrieved error.
            while not all(future.done() for future in futures):
                time.sleep(POLL_SECONDS)
            return list(self.client.gather(futures))
        except BaseException:
            self.client.cancel(futures)
            raise


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def _scheduler(args: argparse.Namespace) -> Iterator[_Scheduler]:
    progress = not args.no_progress
    if args.scheduler is None and args.workers is None:
        dask: Any = importlib.import_module("dask")
        threads = args.threads if args.threads is not None else _cores()
        # num_workers: sphcore.distributed cuts four blocks per thread of the active scheduler.
        with dask.config.set(scheduler="synchronous", num_workers=threads):
            yield _Local(progress, threads)
        return
    distributed: Any = importlib.import_module("distributed")
    with contextlib.ExitStack() as stack:
        target: Any = args.scheduler
        cluster: Any = None
        if args.workers is not None:
            try:
                # Warnings of the workers' own (a cancelled task, a slow shutdown) are not the
                # user's business; errors still show.
                cluster = distributed.LocalCluster(
                    n_workers=args.workers,
                    threads_per_worker=1,
                    dashboard_address=":0",  # any free port: 8787 may be taken
                    silence_logs=logging.ERROR,
                )
            except Exception as error:  # noqa: BLE001  (whatever stops it, said in one line)
                raise RunError(
                    f"--workers {args.workers}: could not start a local cluster ({error})"
                ) from None
            stack.callback(cluster.close)
            target = cluster
        try:
            client = distributed.Client(target, timeout=args.timeout)
        except Exception as error:  # noqa: BLE001  (refused, timed out, a bad address: one line)
            where = f"--scheduler {args.scheduler!r}" if args.scheduler is not None else "--workers"
            raise RunError(f"{where}: could not connect ({error})") from None
        stack.callback(client.close)
        try:
            yield _Client(progress, client)
        except KeyboardInterrupt:
            if cluster is not None:
                _stop_workers(cluster)
            raise


def _stop_workers(cluster: Any) -> None:
    """The worker processes of a local cluster stopped at once (on Ctrl-C), rather than after
    the blocks they run, which cannot be interrupted, or after a nanny's grace period (4 s)."""

    async def kill() -> None:
        nannies = [worker for worker in list(cluster.workers.values()) if hasattr(worker, "kill")]
        await asyncio.gather(*(nanny.kill(timeout=KILL_SECONDS) for nanny in nannies), return_exceptions=True)

    with contextlib.suppress(Exception):  # the cluster's own close() follows in any case
        cluster.sync(kill)


# -- the particles, the frame and the image --------------------------------------------------------


def _particles(
    snapshot: Snapshot, field: _Field, lengths: NDArray[np.float64], scale: float
) -> dict[str, Any]:
    """The arrays of the image as float64 dask arrays in the snapshot's blocks: positions
    (wrapped into a periodic box), h (sphcore's), masses, densities and the field's values."""
    da: Any = importlib.import_module("dask.array")
    source: Any = snapshot  # dask's arrays are not annotated
    positions = source.positions.astype(np.float64)
    if np.any(lengths > 0):
        # Codes wrap their particles, but a single-precision coordinate can round to L itself.
        period = np.where(lengths > 0, lengths, 1.0)
        wrapped = positions % period
        wrapped = da.where(wrapped >= period, wrapped - period, wrapped)
        positions = da.where(lengths > 0, wrapped, positions)
    arrays = {
        "positions": positions,
        "h": source.h.astype(np.float64) * scale,
        "masses": source.masses.astype(np.float64),
    }
    if field.densities:
        arrays["densities"] = source.densities.astype(np.float64)
    if field.values is not None:
        arrays["values"] = field.values.astype(np.float64)
    return arrays


@dataclass(frozen=True)
class _Frame:
    """The image: its line of sight, bounds ((x0, x1), (y0, y1)) in its own axes, pixels
    (nx, ny), and the plane's coordinate along the line of sight (a slice's, or the centre of a
    projection's slab; None for a whole projection)."""

    axis: int
    bounds: tuple[tuple[float, float], tuple[float, float]]
    shape: tuple[int, int]
    at: float | None


def _frame(
    args: argparse.Namespace, lengths: NDArray[np.float64], positions: Any, scheduler: _Scheduler
) -> _Frame:
    axis = AXIS_NAMES.index(args.axis)
    i, j = IMAGE_AXES[axis]
    wants_at = args.kind == "slice" or args.depth is not None
    needed: set[int] = set()
    if args.bounds is None and (args.center is None or args.width is None):
        needed |= {i, j}
    if wants_at and args.at is None and args.center is None:
        needed.add(axis)
    # The default range of each axis: the periodic box, else the particles' extent.
    ranges = {a: (0.0, float(lengths[a])) for a in needed if lengths[a] > 0}
    extent = sorted(a for a in needed if lengths[a] <= 0)
    if extent:
        low, high = scheduler.compute([positions.min(axis=0), positions.max(axis=0)], "the particles' extent")
        ranges.update({a: (float(low[a]), float(high[a])) for a in extent})

    def middle(a: int) -> float:
        return 0.5 * (ranges[a][0] + ranges[a][1])

    if args.bounds is not None:
        x0, x1, y0, y1 = args.bounds
        bounds = ((x0, x1), (y0, y1))
    elif args.center is None and args.width is None:
        bounds = (ranges[i], ranges[j])
    else:
        centre = (args.center[i], args.center[j]) if args.center is not None else (middle(i), middle(j))
        if args.width is not None:
            widths = (args.width[0], args.width[-1])
        else:
            widths = (ranges[i][1] - ranges[i][0], ranges[j][1] - ranges[j][0])
        (cx, cy), (wx, wy) = centre, widths
        bounds = ((cx - wx / 2, cx + wx / 2), (cy - wy / 2, cy + wy / 2))
    for a, (lo, hi) in zip((i, j), bounds):
        if not (math.isfinite(lo) and math.isfinite(hi)):  # only from the particles' extent
            raise InputError(
                f"the particles' {AXIS_NAMES[a]} coordinates are not all finite (from {lo} to {hi})"
            )
        if not lo < hi:  # only the particles' extent can be empty: the options are checked
            raise InputError(
                f"the particles all lie at {AXIS_NAMES[a]} = {lo:g}, so their extent is no image: give "
                "--bounds or --width"
            )
    at = None
    if wants_at:
        if args.at is not None:
            at = args.at
        elif args.center is not None:
            at = args.center[axis]
        else:
            at = middle(axis)
    return _Frame(axis, bounds, _pixels(args, bounds), at)


def _pixels(
    args: argparse.Namespace, bounds: tuple[tuple[float, float], tuple[float, float]]
) -> tuple[int, int]:
    if args.shape is not None:
        counts, option, given = args.shape, "--shape", ",".join(map(str, args.shape))
    else:
        n = args.pixels if args.pixels is not None else DEFAULT_PIXELS
        (x0, x1), (y0, y1) = bounds
        ratio = (y1 - y0) / (x1 - x0)
        counts = (n, max(1, round(n * ratio))) if ratio <= 1 else (max(1, round(n / ratio)), n)
        option, given = "--pixels", str(n)
    try:
        require_grid_size(counts, BYTES_PER_PIXEL, name=option, given=given)
    except ValueError as error:
        raise InputError(str(error).replace(f"`{option}`", option)) from None
    return counts[0], counts[1]


def _take(rows: NDArray[Any], keep: NDArray[np.bool_]) -> NDArray[Any]:
    return rows[keep]


def _slab(
    arrays: dict[str, Any], lengths: NDArray[np.float64], frame: _Frame, depth: float, scheduler: _Scheduler
) -> dict[str, Any]:
    """The particles within depth / 2 of the frame's plane, ``-depth/2 <= d < depth/2`` (the
    minimum image's d in a periodic box), as arrays of known blocks (the distributed functions
    need their sizes): each block counted first, then selected where it is read."""
    dask: Any = importlib.import_module("dask")
    da: Any = importlib.import_module("dask.array")
    assert frame.at is not None
    period = float(lengths[frame.axis])
    if period > 0 and depth >= period:
        return arrays
    along = arrays["positions"][:, frame.axis]
    offset = (along - frame.at + period / 2) % period - period / 2 if period > 0 else along - frame.at
    keep = (offset >= -depth / 2) & (offset < depth / 2)
    blocks = len(keep.chunks[0])
    counted = keep.map_blocks(
        lambda block: np.array([np.count_nonzero(block)]), chunks=((1,) * blocks,), dtype=np.int64
    )
    (counts,) = scheduler.compute([counted], "the slab's particles")
    if int(np.sum(counts)) == 0:
        raise InputError(
            f"--depth {depth:g}: no particle lies within {depth / 2:g} of "
            f"{AXIS_NAMES[frame.axis]} = {frame.at:g}"
        )
    masks = keep.to_delayed().reshape(-1)
    selected = {}
    for name, array in arrays.items():
        pieces = [
            da.from_delayed(
                dask.delayed(_take)(block, mask), shape=(int(count), *array.shape[1:]), dtype=array.dtype
            )
            for block, mask, count in zip(array.to_delayed().reshape(-1), masks, counts)
        ]
        selected[name] = da.concatenate(pieces, axis=0)
    return selected


def _plane_points(frame: _Frame) -> Any:
    """The slice's pixel centres, (ny * nx, 3), a dask array made row by row: the doubles of
    sphcore.slice_points for the plane at ``frame.at`` along the line of sight, e1 and e2 the
    image's axes (so the plane's u and v are the image's coordinates themselves)."""
    da: Any = importlib.import_module("dask.array")
    assert frame.at is not None
    i, j = IMAGE_AXES[frame.axis]
    origin, e1, e2 = np.zeros(3), np.zeros(3), np.zeros(3)
    origin[frame.axis], e1[i], e2[j] = frame.at, 1.0, 1.0
    (u0, u1), (v0, v1) = frame.bounds
    nx, ny = frame.shape
    u = grid_points([(u0, u1)], (nx,))[:, 0]
    v = grid_points([(v0, v1)], (ny,))[:, 0]
    first_row = origin + u[None, :, None] * e1
    rows = da.from_array(v, chunks=max(1, POINTS_PER_CHUNK // nx))
    return (first_row + rows[:, None, None] * e2).reshape(ny * nx, 3)


def _image(
    arrays: dict[str, Any],
    field: _Field,
    frame: _Frame,
    args: argparse.Namespace,
    lengths: NDArray[np.float64],
    block_threads: int,
) -> Any:
    """The image as a lazy dask array (ny, nx)."""
    from . import distributed

    box = [float(L) if L > 0 else None for L in lengths] if np.any(lengths > 0) else None
    common: dict[str, Any] = dict(kernel=args.kernel, box=box, workers=block_threads)
    x, h, m = arrays["positions"], arrays["h"], arrays["masses"]
    if args.kind == "projection":
        options = dict(common, axis=frame.axis, method=args.method or "pixel")
        if field.values is None:  # sum_j m_j F_j: the mass as the value, of volume 1
            return distributed.project(x, m, h, frame.bounds, frame.shape, volumes=1.0, **options)
        # sum_j m_j A_j F_j / sum_j m_j F_j: A with the volume m and a weight of 1
        return distributed.project(
            x, arrays["values"], h, frame.bounds, frame.shape, volumes=m, weights=1.0, **options
        )
    points = _plane_points(frame)
    values: Any
    if field.values is None and not args.normalize:  # sum_j m_j W(r - r_j, h_j)
        values = distributed.density(x, m, h, at=points, **common)
    else:
        rho = arrays["densities"]
        values = distributed.interpolate(
            x,
            rho if field.values is None else arrays["values"],
            h,
            points,
            masses=m,
            densities=rho,
            normalize=args.normalize,
            **common,
        )
    nx, ny = frame.shape
    return values.reshape(ny, nx)


# -- the picture -----------------------------------------------------------------------------------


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

    from .plot import image as draw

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
