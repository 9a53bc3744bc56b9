"""Quick plots of images and profiles with matplotlib: :func:`image` draws a 2-D array (a
:func:`~sphcore.slice`, or a layer of :func:`~sphcore.to_grid`) with its colour bar, and
:func:`profile` a :func:`~sphcore.line` against the distance along the line.

Both draw into the ``ax`` they are given, or into a new figure (``matplotlib.pyplot.subplots``)
without one; neither calls ``plt.show()`` nor saves anything, and both return what matplotlib's
own call returns (the ``AxesImage`` of ``imshow``, the ``Line2D`` list of ``plot``), whose
``.axes`` is the Axes drawn into.

matplotlib is an optional dependency (the ``report`` extra): it is imported when a function is
called, not with this module, so ``import sphcore`` stays NumPy-only; without it the functions
raise an ImportError that says what to install. pyplot itself is imported only to make a new
figure, so drawing into an Axes of a ``matplotlib.figure.Figure`` selects no backend.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._grids import _cell_centres
from ._slices import _segment
from ._validation import (
    FloatArray,
    _describe,
    as_float_array,
    require_choice,
    require_finite,
    require_flag,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.colorbar import Colorbar
    from matplotlib.colors import Colormap
    from matplotlib.image import AxesImage
    from matplotlib.lines import Line2D

__all__ = ["image", "profile"]

#: The default x-axis label of :func:`profile`.
ALONG_THE_LINE = "distance along the line"

# Set by image() itself: `extent` from `bounds`, `origin` so that the extent is the right way up.
_IMSHOW_OWN = ("extent", "origin")


def _missing_matplotlib() -> ImportError:
    return ImportError(
        "sphcore.plot needs matplotlib, which could not be imported: install the `report` extra "
        '(pip install "sphcore[report]", or ".[report]" in the source tree) or matplotlib itself '
        "(pip install matplotlib)",
        name="matplotlib",
    )


def _require_axes(ax: Any) -> Axes | None:
    """`ax` if it is a matplotlib Axes, or None; first in every function, so that a missing
    matplotlib is reported whatever the other arguments are."""
    try:
        from matplotlib.axes import Axes
    except ImportError as error:
        raise _missing_matplotlib() from error
    if ax is not None and not isinstance(ax, Axes):
        raise TypeError(f"`ax` must be a matplotlib Axes or None, got {_describe(ax)}")
    return ax


def _new_axes() -> Axes:
    """The Axes of a new pyplot figure, made once the arguments are checked (a refused call
    leaves no empty figure behind)."""
    try:
        import matplotlib.pyplot as plt
    except ImportError as error:
        raise _missing_matplotlib() from error
    # A figure per call, as a quick look stands on its own; constrained layout keeps the colour
    # bar and the labels inside it.
    _, axes = plt.subplots(layout="constrained")
    return axes


def _shown(array: FloatArray) -> str:
    """The entries of a small array, for a message."""
    return f": {array.tolist()!r}" if 0 < array.size <= 9 else ""


def _require_pixels(value: Any) -> tuple[FloatArray, NDArray[np.bool_]]:
    """The image as float64, shape (rows, columns), and the mask of a masked array (all False for
    a plain one): the mask is kept, as a user who masks pixels means them not to be drawn."""
    given = np.ma.getmaskarray(value) if isinstance(value, np.ma.MaskedArray) else None
    pixels = as_float_array("image", np.ma.getdata(value) if given is not None else value)
    if pixels.ndim != 2:
        hint = ""
        if pixels.ndim == 3:
            hint = (
                " (an image of F fields is (rows, columns, F): pass one, image[..., k]; a 3-D grid "
                "one layer, grid[:, :, k])"
            )
        raise ValueError(f"`image` must be a 2-D array of pixel values, got shape {pixels.shape}{hint}")
    if pixels.size == 0:
        raise ValueError(f"`image` must have at least one pixel, got shape {pixels.shape}")
    mask = np.zeros(pixels.shape, dtype=bool) if given is None else np.array(given, dtype=bool)
    return pixels, mask


def _require_bounds(value: Any) -> FloatArray:
    """``((x0, x1), (y0, y1))``, finite, with x0 < x1 and y0 < y1."""
    box = as_float_array("bounds", value)
    if box.shape != (2, 2):
        # matplotlib's own `extent` is flat, (x0, x1, y0, y1): the likeliest mix-up.
        flat = box.shape == (4,)
        hint = "; matplotlib's extent (x0, x1, y0, y1) is bounds ((x0, x1), (y0, y1))" if flat else ""
        raise ValueError(
            f"`bounds` must be ((x0, x1), (y0, y1)), shape (2, 2), got shape {box.shape}{_shown(box)}{hint}"
        )
    if not np.all(np.isfinite(box)) or np.any(box[:, 1] <= box[:, 0]):
        raise ValueError(f"`bounds` must be finite with x0 < x1 and y0 < y1, got {box.tolist()}")
    return box


def _require_limit(name: str, value: Any) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"`{name}` must be a real number or None, got {_describe(value)}")
    if not math.isfinite(float(value)):
        raise ValueError(f"`{name}` must be finite, got {value!r}")
    return float(value)


def _colour_range(
    pixels: FloatArray, drawn: NDArray[np.bool_], vmin: float | None, vmax: float | None, log: bool
) -> tuple[float, float]:
    """The colour scale's limits: those given, the drawn pixels' smallest and largest otherwise."""
    low = float(pixels[drawn].min()) if vmin is None else vmin
    high = float(pixels[drawn].max()) if vmax is None else vmax
    if log and low <= 0:
        raise ValueError(f"`vmin` must be > 0 with log=True (a logarithmic colour scale), got {vmin!r}")
    # Equal limits only from the data (a constant image, drawn in one colour); given ones must span
    # a range, and one given beyond the other's data limit is named with it.
    if low >= high and not (vmin is None and vmax is None):
        lowest = " (the smallest pixel drawn)" if vmin is None else ""
        highest = " (the largest pixel drawn)" if vmax is None else ""
        raise ValueError(f"`vmin` must be < `vmax`, got vmin={low!r}{lowest} and vmax={high!r}{highest}")
    return low, high


def _colour_bar(axes: Axes, drawn: AxesImage) -> Colorbar:
    """The colour bar of `drawn`, beside `axes`.

    Under constrained layout (every figure made here) the bar is an inset just right of the Axes,
    so it follows the image: an equal-aspect image seldom fills its Axes' box, and a bar made
    with ``ax=`` runs the height of the box and stands at its edge, away from a narrow image.
    The layout makes room for the inset. Other figures do not, so there the bar takes its room
    from the Axes, as ``fig.colorbar(image, ax=ax)`` does.
    """
    figure = axes.figure
    # Layout engines are matplotlib 3.6's; with 3.5 every figure has the plain bar.
    engine = figure.get_layout_engine() if hasattr(figure, "get_layout_engine") else None
    if engine is not None:
        from matplotlib.layout_engine import ConstrainedLayoutEngine

        if isinstance(engine, ConstrainedLayoutEngine):
            return figure.colorbar(drawn, cax=axes.inset_axes((1.03, 0.0, 0.04, 1.0)))
    return figure.colorbar(drawn, ax=axes)


def image(
    image: ArrayLike,
    bounds: ArrayLike,
    *,
    indexing: Literal["xy", "ij"] = "xy",
    ax: Axes | None = None,
    log: bool = True,
    cmap: str | Colormap = "viridis",
    vmin: float | None = None,
    vmax: float | None = None,
    label: str | None = None,
    xlabel: str | None = "x",
    ylabel: str | None = "y",
    colorbar: bool = True,
    **imshow_kwargs: Any,
) -> AxesImage:
    """Draws a 2-D image over its bounds, with a colour bar: ``imshow`` with the extent set.

    Parameters
    ----------
    image : array_like
        The pixel values, 2-D. With ``indexing="xy"`` (default) in image order, shape
        ``(ny, nx)``, rows along y: as :func:`sphcore.slice` returns its image (rows along
        ``e2``) and as SPLASH and sarracen index theirs. With ``indexing="ij"`` in axis order,
        shape ``(nx, ny)``: as :func:`sphcore.to_grid` returns a 2-D grid (``grid[ix, iy]``),
        which is then drawn without a transpose. A masked array's masked pixels are not drawn.
    bounds : array_like
        ``((x0, x1), (y0, y1))``: the range of the horizontal and the vertical axis, finite
        with ``x0 < x1`` and ``y0 < y1``. The ``extent`` of a slice, or the ``bounds`` of a
        2-D grid, as passed to those functions; the pixels fill it exactly (the image's
        ``extent`` is ``(x0, x1, y0, y1)``), so pixel centres are at ``x0 + (i + 1/2) (x1 -
        x0) / nx`` as :func:`sphcore.grid_points` places them.
    indexing : {"xy", "ij"}, optional
        The order of ``image``'s axes, in the words of ``numpy.meshgrid``: ``"xy"`` rows along
        y (a slice), ``"ij"`` the first axis along x (a 2-D ``to_grid``).
    ax : matplotlib.axes.Axes, optional
        The Axes to draw into; by default a new figure's (``matplotlib.pyplot.subplots``).
    log : bool, optional
        A logarithmic colour scale (``matplotlib.colors.LogNorm``), default True; False for a
        linear one (``Normalize``), for a field that changes sign.
    cmap : str or matplotlib.colors.Colormap, optional
        The colour map, default ``"viridis"``.
    vmin, vmax : float, optional
        The limits of the colour scale, finite, ``vmin < vmax`` (and ``vmin > 0`` with
        ``log``); by default the smallest and the largest pixel drawn.
    label : str, optional
        The quantity's name, on the colour bar (and the image's label).
    xlabel, ylabel : str or None, optional
        The axis labels, default ``"x"`` and ``"y"``; None leaves an axis unlabelled. A slice's
        axes are ``u`` and ``v``, along ``e1`` and ``e2``.
    colorbar : bool, optional
        Draw a colour bar beside the Axes (default True); it is the result's ``.colorbar``.
    **imshow_kwargs
        Passed on to ``Axes.imshow`` (``interpolation``, ``alpha``, ``aspect``: ``"equal"``
        unless given, ...). ``norm``, a ``matplotlib.colors.Normalize`` (``SymLogNorm`` for a
        signed field, say), replaces ``log``, ``vmin`` and ``vmax``. ``extent`` and ``origin``
        are set from ``bounds`` and cannot be given.

    Returns
    -------
    matplotlib.image.AxesImage
        The image drawn (``.axes`` is the Axes, ``.colorbar`` the colour bar, ``.get_array()``
        the pixels drawn, masked where not drawn, in image order).

    Raises
    ------
    ValueError
        For an image that is not 2-D or has no pixel, bounds not of shape (2, 2), not finite
        or with ``x1 <= x0`` or ``y1 <= y0``, no pixel to draw (all masked or not finite, or,
        with ``log``, none > 0), limits that are not finite, ``vmin >= vmax``, ``vmin <= 0``
        with ``log``, or an ``indexing`` other than ``"xy"`` and ``"ij"``.
    TypeError
        For an ``image`` or ``bounds`` that are not numbers, an ``ax`` that is not an Axes,
        limits that are not real numbers, ``log`` or ``colorbar`` not a bool, an ``indexing``
        that is not a str, ``norm`` with ``vmin`` or ``vmax``, and ``extent`` or ``origin``.
    ImportError
        Without matplotlib (install ``sphcore[report]``).

    Notes
    -----
    Pixels that cannot be drawn are masked and shown in the colour map's "bad" colour
    (transparent in matplotlib's maps, so the Axes' background shows through): pixels that
    are not finite, masked ones, and with ``log`` those <= 0 (the empty space around the
    particles in an image of density, say);
    ``cmap=matplotlib.colormaps["viridis"].with_extremes(bad="k")`` shows them in black. An
    image with no pixel to draw is refused rather than drawn blank.

    The bounds alone place the image: its pixels need not be square, and nothing can tell the
    order of its axes from them, so a 2-D ``to_grid`` passed with ``indexing="xy"`` comes out
    transposed (mirrored in its diagonal); pass ``indexing="ij"``.

    Examples
    --------
    >>> side = (np.arange(10) + 0.5) / 10
    >>> x = np.stack(np.meshgrid(side, side, side, indexing="ij"), axis=-1).reshape(-1, 3)
    >>> m = np.full(1000, 1e-3)
    >>> rho = sphcore.density(x, m, 0.15, box=1.0)
    >>> extent = [(0, 1), (0, 0.5)]
    >>> img = sphcore.slice(x, rho, 0.15, [0, 0, 0.5], [1, 0, 0], [0, 1, 0], extent, (40, 20),
    ...                     masses=m, densities=rho, box=1.0)
    >>> shown = sphcore.plot.image(img, extent, label="density", xlabel="u", ylabel="v")
    >>> shown.get_extent()
    [0.0, 1.0, 0.0, 0.5]
    >>> shown.colorbar.ax.get_ylabel(), shown.axes.get_xlabel()
    ('density', 'u')

    A 2-D grid, in axis order, and a linear colour scale:

    >>> y = np.stack(np.meshgrid(side, side, indexing="ij"), axis=-1).reshape(-1, 2)
    >>> grid = sphcore.to_grid(y, y[:, 0], 0.15, [(0, 1), (0, 1)], (8, 4), volumes=np.full(100, 0.01),
    ...                        correction="linear", box=1.0)
    >>> shown = sphcore.plot.image(grid, [(0, 1), (0, 1)], indexing="ij", log=False)
    >>> shown.get_array().shape              # (ny, nx): drawn with x to the right
    (4, 8)
    """
    chosen = _require_axes(ax)
    pixels, mask = _require_pixels(image)
    box = _require_bounds(bounds)
    order = require_choice("indexing", indexing, ("xy", "ij"))
    log = require_flag("log", log)
    colorbar = require_flag("colorbar", colorbar)
    low, high = _require_limit("vmin", vmin), _require_limit("vmax", vmax)
    for key in _IMSHOW_OWN:
        if key in imshow_kwargs:
            raise TypeError(
                f"`{key}` is set by image() from `bounds`, got {key}={imshow_kwargs[key]!r}; give "
                "((x0, x1), (y0, y1)) as `bounds` (and `indexing` for the order of the axes)"
            )
    norm = imshow_kwargs.pop("norm", None)
    if norm is not None and (low is not None or high is not None):
        raise TypeError(
            f"`norm` replaces `vmin` and `vmax`: give one or the other, got vmin={vmin!r} and vmax={vmax!r}"
        )
    if order == "ij":
        pixels, mask = pixels.T, mask.T
    hidden = mask | ~np.isfinite(pixels)
    if norm is None and log:
        with np.errstate(invalid="ignore"):  # NaN is hidden already
            hidden |= pixels <= 0
    if hidden.all():
        usable = ~mask & np.isfinite(pixels)
        if usable.any():  # hidden by the log scale alone
            raise ValueError(
                "`image` has no pixel > 0 to draw on a logarithmic colour scale (log=True), got values "
                f"from {float(pixels[usable].min())!r} to {float(pixels[usable].max())!r}: pass log=False "
                "for a linear one"
            )
        raise ValueError(f"`image` has no pixel to draw: all {pixels.size} are masked or not finite")
    if norm is None:
        from matplotlib.colors import LogNorm, Normalize

        low, high = _colour_range(pixels, ~hidden, low, high, log)
        norm = LogNorm(vmin=low, vmax=high) if log else Normalize(vmin=low, vmax=high)
    axes = _new_axes() if chosen is None else chosen
    x0, x1 = (float(v) for v in box[0])
    y0, y1 = (float(v) for v in box[1])
    imshow_kwargs.setdefault("aspect", "equal")
    drawn = axes.imshow(
        np.ma.MaskedArray(pixels, mask=hidden),
        origin="lower",
        extent=(x0, x1, y0, y1),
        cmap=cmap,
        norm=norm,
        **imshow_kwargs,
    )
    if label is not None:
        drawn.set_label(label)
    if xlabel is not None:
        axes.set_xlabel(xlabel)
    if ylabel is not None:
        axes.set_ylabel(ylabel)
    if colorbar:
        bar = _colour_bar(axes, drawn)
        if label is not None:
            bar.set_label(label)
    return drawn


def _require_profile(value: Any) -> FloatArray:
    """The profile's values, shape (n,) or (n, F), n >= 1 and F >= 1 (not necessarily finite)."""
    values = as_float_array("values", value)
    if values.ndim not in (1, 2):
        raise ValueError(f"`values` must have shape (n,) or (n, F) (one row per point), got {values.shape}")
    if values.size == 0:
        raise ValueError(f"`values` must have at least one point and one column, got shape {values.shape}")
    return values


def _distances(values: FloatArray, start: Any, end: Any, distance: Any) -> FloatArray:
    """The abscissae: `distance` as given, or the distances of sphcore.line's points from
    `start`, the centres of n equal pieces of the segment to `end`."""
    n = values.shape[0]
    if distance is not None:
        if start is not None or end is not None:
            raise TypeError("give either `distance` or `start` and `end`, not both")
        x = as_float_array("distance", distance)
        if x.shape != (n,):
            raise ValueError(
                f"`distance` must have shape ({n},) (one per row of `values`), got shape {x.shape}"
            )
        return require_finite("distance", x)
    if start is None or end is None:
        if start is None and end is None:
            raise TypeError(
                "profile() needs the line's `start` and `end` (as given to sphcore.line) or the "
                "points' `distance`"
            )
        missing = "end" if end is None else "start"
        raise TypeError(f"`{missing}` is missing: give both `start` and `end` of the line (or `distance`)")
    a, b, _ = _segment(start, end, n, None)
    with np.errstate(over="ignore"):  # refused just below, by name
        length = math.hypot(*(b - a))
    if not math.isfinite(length):
        raise ValueError(
            f"the line's length overflows: `start` {a.tolist()!r} and `end` {b.tolist()!r} are too far "
            "apart for doubles"
        )
    return _cell_centres(0.0, length, n)


def _require_labels(label: Any, columns: int) -> list[str] | None:
    """One label per column of the values, or None."""
    if label is None:
        return None
    if isinstance(label, str):
        if columns != 1:
            raise ValueError(
                f"`label` must be a sequence of {columns} labels (one per column of `values`), got {label!r}"
            )
        return [label]
    try:
        labels = list(label)
    except TypeError:
        raise TypeError(f"`label` must be a str, a sequence of str or None, got {_describe(label)}") from None
    if len(labels) != columns:
        raise ValueError(
            f"`label` must have {columns} labels (one per column of `values`), got {len(labels)}: {label!r}"
        )
    for each in labels:
        if not isinstance(each, str):
            raise TypeError(f"`label` entries must be str, got {_describe(each)} in {label!r}")
    return labels


def profile(
    values: ArrayLike,
    *,
    start: ArrayLike | None = None,
    end: ArrayLike | None = None,
    distance: ArrayLike | None = None,
    ax: Axes | None = None,
    log: bool = False,
    label: str | Sequence[str] | None = None,
    xlabel: str | None = ALONG_THE_LINE,
    ylabel: str | None = None,
    **plot_kwargs: Any,
) -> list[Line2D]:
    """Draws a profile against the distance along its line: ``plot`` with the abscissae made.

    Parameters
    ----------
    values : array_like
        The profile, shape (n,), or (n, F) for F fields (one curve per column): as
        :func:`sphcore.line` returns it. Values that are not finite leave a gap in the curve.
    start, end : array_like, optional
        The line's ends as given to :func:`sphcore.line` (D = 1, 2 or 3 coordinates each,
        finite and distinct): the values are drawn at the distances of its points from
        ``start``, ``(k + 1/2) |end - start| / n`` for ``k = 0, ..., n - 1`` (the points of
        :func:`sphcore.line_points`).
    distance : array_like, optional
        Instead of ``start`` and ``end``: the abscissae themselves, shape (n,), finite (a
        coordinate along the line, say, or the distances of other points).
    ax : matplotlib.axes.Axes, optional
        The Axes to draw into; by default a new figure's (``matplotlib.pyplot.subplots``).
    log : bool, optional
        A logarithmic y axis, default False; values <= 0 then leave a gap in the curve.
    label : str or sequence of str, optional
        The curve's name in a legend, or one per column of ``values``; given, the Axes'
        legend is drawn (with the labelled curves already there).
    xlabel, ylabel : str or None, optional
        The axis labels, by default ``"distance along the line"`` and none; None leaves an
        axis unlabelled.
    **plot_kwargs
        Passed on to ``Axes.plot`` (``color``, ``lw``, ``ls``, ``marker``, ...).

    Returns
    -------
    list of matplotlib.lines.Line2D
        The curves drawn, one per column of ``values`` (``.axes`` is the Axes).

    Raises
    ------
    ValueError
        For values not of shape (n,) or (n, F) or with no point, a column with nothing to draw
        (no finite value, or, with ``log``, none > 0), ends without 1, 2 or 3 finite
        coordinates, of different lengths or equal, a ``distance`` not of shape (n,) or not
        finite, and labels that do not match the columns.
    TypeError
        For values or ends that are not numbers, neither ``start`` and ``end`` nor ``distance``
        (or both, or one end alone), an ``ax`` that is not an Axes, and ``log`` not a bool.
    ImportError
        Without matplotlib (install ``sphcore[report]``).

    Examples
    --------
    >>> x = (np.arange(100)[:, None] + 0.5) / 100
    >>> A = np.sin(2 * np.pi * x[:, 0])
    >>> values = sphcore.line(x, A, 0.012, [0.0], [1.0], 50, volumes=np.full(100, 0.01), box=1.0)
    >>> curves = sphcore.plot.profile(values, start=[0.0], end=[1.0], ylabel="A")
    >>> np.round(curves[0].get_xdata()[:3], 6)      # the centres of 50 equal pieces
    array([0.01, 0.03, 0.05])
    >>> bool(np.array_equal(curves[0].get_ydata(), values))
    True

    Two fields, one curve each, and a legend:

    >>> both = sphcore.line(x, np.stack([A, A**2], axis=1), 0.012, [0.0], [1.0], 50,
    ...                     volumes=np.full(100, 0.01), box=1.0)
    >>> curves = sphcore.plot.profile(both, start=[0.0], end=[1.0], label=["A", "A^2"])
    >>> [curve.get_label() for curve in curves]
    ['A', 'A^2']
    """
    # The values come first and the abscissae by keyword, unlike plot(x, y): what sphcore.line
    # returns is passed as it is, and its own `start` and `end` say where its points are, so
    # nobody recomputes the centres of the pieces (and gets n points from end to end instead).
    chosen = _require_axes(ax)
    data = _require_profile(values)
    x = _distances(data, start, end, distance)
    log = require_flag("log", log)
    columns = data.reshape(data.shape[0], -1)
    labels = _require_labels(label, columns.shape[1])
    hidden = ~np.isfinite(columns)
    if log:
        with np.errstate(invalid="ignore"):  # NaN is hidden already
            hidden |= columns <= 0
    empty = np.flatnonzero(hidden.all(axis=0))
    if empty.size:
        need = "> 0, as log=True needs: pass log=False for a linear axis" if log else "finite"
        which = f"column {int(empty[0])} of " if columns.shape[1] > 1 else ""
        raise ValueError(f"{which}`values` has no point to draw (none is {need})")
    axes = _new_axes() if chosen is None else chosen
    if log:
        # Masked, not clipped to a tiny value: a gap, where a clipped curve would dive to the axis.
        axes.set_yscale("log", nonpositive="mask")
    shown = np.ma.MaskedArray(data, mask=hidden.reshape(data.shape))
    curves = axes.plot(x, shown, **plot_kwargs)
    if labels is not None:
        for curve, text in zip(curves, labels):
            curve.set_label(text)
        axes.legend()
    if xlabel is not None:
        axes.set_xlabel(xlabel)
    if ylabel is not None:
        axes.set_ylabel(ylabel)
    return curves
