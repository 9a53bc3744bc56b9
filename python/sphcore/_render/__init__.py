"""``sphcore render``: a projection or a slice of a snapshot, computed with Dask, drawn and saved.

The command's options are defined in :mod:`sphcore.cli`; this package runs it, and is imported
only then (it imports dask, h5py and matplotlib, and distributed for a cluster). In order, each
step in its module (``_options``, ``_schedulers``, ``_images``, ``_picture``; the settings and the
errors in ``_settings``):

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
import sys

import numpy as np

from ..kernels import kernel as make_kernel
from ._images import _frame, _image, _particles, _slab
from ._options import (
    _check_options,
    _field,
    _outputs,
    _periods,
    _read,
    _require_colour_map,
    _require_modules,
    _smoothing,
)
from ._picture import _dpi, _figure, _title
from ._schedulers import _scheduler
from ._settings import AXIS_NAMES, IMAGE_AXES, InputError, RunError


def render(args: argparse.Namespace) -> int:
    """Runs ``sphcore render`` with the arguments parsed by :mod:`sphcore.cli`; returns the exit
    status: 0, 2 for refused input, 1 for other failures, 130 when interrupted."""
    try:
        return _run(args)
    except KeyboardInterrupt:
        sys.stderr.write("\nsphcore render: interrupted\n")
        return 130
    except InputError as error:
        sys.stderr.write(f"sphcore render: error: {error}\n")
        return 2
    except RunError as error:
        sys.stderr.write(f"sphcore render: error: {error}\n")
        return 1


def _run(args: argparse.Namespace) -> int:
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
