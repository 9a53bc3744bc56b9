"""The settings of ``sphcore render`` and its two kinds of error."""

from __future__ import annotations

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
