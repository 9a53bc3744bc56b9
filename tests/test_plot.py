"""Quick plots: ``sphcore.plot.image`` draws the pixels it is given over exactly its bounds, the
right way round, with its colour scale, colour bar and labels, and ``sphcore.plot.profile`` draws
the values of ``sphcore.line`` at the distances of ``line_points`` from the start.

The orientation is checked by reading the drawn image back where a pixel's centre is (matplotlib's
own cursor lookup, through the Axes' transforms), on images whose pixels all differ and whose
axes have different lengths, so that a transposed or flipped image cannot pass. matplotlib runs
on the Agg backend; every figure is closed after each test.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import sphcore

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.backend_bases import MouseEvent  # noqa: E402
from matplotlib.colors import LogNorm, Normalize, SymLogNorm  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

#: An image in image order, (ny, nx) = (3, 5), every pixel different: 10 row + column + 1.
PIXELS = 10.0 * np.arange(3)[:, None] + np.arange(5)[None, :] + 1.0
BOUNDS = [(-1.0, 4.0), (0.5, 2.0)]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def value_at(shown, x, y):
    """The pixel value drawn at data point (x, y), as the cursor reads it."""
    figure = shown.axes.figure
    figure.canvas.draw()
    event = MouseEvent("motion_notify_event", figure.canvas, *shown.axes.transData.transform((x, y)))
    return shown.get_cursor_data(event)


def centres(lo, hi, count):
    return [lo + (i + 0.5) * (hi - lo) / count for i in range(count)]


# -- the package ------------------------------------------------------------------------------------


def test_import_sphcore_does_not_import_matplotlib():
    code = (
        "import sys, sphcore\n"
        "assert 'matplotlib' not in sys.modules, 'import sphcore'\n"
        "import sphcore.plot\n"
        "assert sphcore.plot is sys.modules['sphcore.plot'] and callable(sphcore.plot.image)\n"
        "assert 'matplotlib' not in sys.modules, 'import sphcore.plot'\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr


def test_plot_is_an_attribute_after_import_sphcore():
    assert sphcore.plot.image is not None and sphcore.plot.profile is not None
    assert sorted(sphcore.plot.__all__) == ["image", "profile"]
    assert "plot" not in sphcore.__all__  # a module, not a function


@pytest.mark.parametrize(
    "call",
    [
        lambda: sphcore.plot.image(PIXELS, BOUNDS),
        lambda: sphcore.plot.image("not even an image", "nor bounds"),  # reported before the inputs
        lambda: sphcore.plot.profile(np.ones(4), start=[0.0], end=[1.0]),
    ],
)
def test_without_matplotlib_an_import_error_says_what_to_install(monkeypatch, call):
    for name in [name for name in sys.modules if name == "matplotlib" or name.startswith("matplotlib.")]:
        monkeypatch.setitem(sys.modules, name, None)  # `import matplotlib...` now raises ImportError
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(ImportError) as caught:
        call()
    message = str(caught.value)
    assert "sphcore.plot needs matplotlib" in message, message
    assert "sphcore[report]" in message and "pip install matplotlib" in message, message
    assert caught.value.name == "matplotlib"


# -- image ------------------------------------------------------------------------------------------


def test_the_extent_is_the_bounds_and_the_origin_is_lower():
    shown = sphcore.plot.image(PIXELS, BOUNDS)
    assert shown.get_extent() == [-1.0, 4.0, 0.5, 2.0]
    assert shown.origin == "lower"
    assert shown.axes.get_xlim() == (-1.0, 4.0)
    assert shown.axes.get_ylim() == (0.5, 2.0)


def test_each_pixel_is_drawn_at_its_centre_in_image_order():
    # image[j, i] at (x_i, y_j): x to the right along the columns, y up along the rows.
    shown = sphcore.plot.image(PIXELS, BOUNDS, log=False)
    for j, y in enumerate(centres(0.5, 2.0, 3)):
        for i, x in enumerate(centres(-1.0, 4.0, 5)):
            assert value_at(shown, x, y) == PIXELS[j, i], (i, j)


def test_indexing_ij_draws_a_grid_in_axis_order_without_a_transpose():
    grid = PIXELS.T.copy()  # grid[ix, iy], shape (nx, ny) = (5, 3)
    shown = sphcore.plot.image(grid, BOUNDS, indexing="ij", log=False)
    np.testing.assert_array_equal(shown.get_array(), PIXELS)
    for iy, y in enumerate(centres(0.5, 2.0, 3)):
        for ix, x in enumerate(centres(-1.0, 4.0, 5)):
            assert value_at(shown, x, y) == grid[ix, iy], (ix, iy)


def test_a_slice_and_a_grid_of_the_same_field_draw_alike():
    # A = x + 10 y on a lattice: the slice (image order) and the layer of to_grid (axis order)
    # are the same picture when each is drawn with its own indexing.
    side = (np.arange(12) + 0.5) / 12
    x = np.stack(np.meshgrid(side, side, side, indexing="ij"), axis=-1).reshape(-1, 3)
    A = x[:, 0] + 10.0 * x[:, 1]
    options = dict(volumes=np.full(len(x), 1 / len(x)), correction="linear")
    extent = [(0.0, 1.0), (0.0, 0.5)]
    image = sphcore.slice(x, A, 0.12, [0, 0, 0.5], [1, 0, 0], [0, 1, 0], extent, (6, 3), **options)
    x2 = x[np.isclose(x[:, 2], side[6])][:, :2]
    grid = sphcore.to_grid(
        x2, x2[:, 0] + 10.0 * x2[:, 1], 0.12, extent, (6, 3), **{**options, "volumes": 1 / 144}
    )
    from_slice = sphcore.plot.image(image, extent, log=False)
    from_grid = sphcore.plot.image(grid, extent, indexing="ij", log=False)
    for y in centres(0.0, 0.5, 3):
        for x_ in centres(0.0, 1.0, 6):
            assert value_at(from_slice, x_, y) == pytest.approx(x_ + 10 * y, abs=1e-9)
            assert value_at(from_grid, x_, y) == pytest.approx(x_ + 10 * y, abs=1e-9)


def test_the_data_drawn_is_the_input():
    shown = sphcore.plot.image(PIXELS - 7.0, BOUNDS, log=False)  # negative pixels too
    drawn = shown.get_array()
    np.testing.assert_array_equal(np.ma.getdata(drawn), PIXELS - 7.0)
    assert not np.ma.getmaskarray(drawn).any()


def test_under_log_pixels_not_above_zero_or_not_finite_are_masked():
    pixels = PIXELS.copy()
    pixels[0, 0], pixels[1, 2], pixels[2, 4], pixels[2, 1] = 0.0, -3.0, np.nan, np.inf
    shown = sphcore.plot.image(pixels, BOUNDS)
    drawn = shown.get_array()
    expected = np.zeros(pixels.shape, dtype=bool)
    expected[0, 0] = expected[1, 2] = expected[2, 4] = expected[2, 1] = True
    np.testing.assert_array_equal(np.ma.getmaskarray(drawn), expected)
    np.testing.assert_array_equal(np.ma.getdata(drawn)[~expected], pixels[~expected])
    assert value_at(shown, 0.5, 1.75) is np.ma.masked  # (i, j) = (1, 2): the inf, masked
    # Linear: only the non-finite pixels are masked, zero and negative ones are drawn.
    linear = sphcore.plot.image(pixels, BOUNDS, log=False).get_array()
    np.testing.assert_array_equal(np.ma.getmaskarray(linear), ~np.isfinite(pixels))


def test_a_masked_array_keeps_its_mask():
    pixels = np.ma.masked_greater(PIXELS, 20.0)
    shown = sphcore.plot.image(pixels, BOUNDS)
    np.testing.assert_array_equal(np.ma.getmaskarray(shown.get_array()), PIXELS > 20.0)
    assert shown.norm.vmax == 15.0


def test_the_log_scale_spans_the_positive_pixels():
    pixels = PIXELS.copy()
    pixels[0, 0] = 0.0
    norm = sphcore.plot.image(pixels, BOUNDS).norm
    assert isinstance(norm, LogNorm)
    assert (norm.vmin, norm.vmax) == (2.0, 25.0)  # the 1 replaced by 0, hidden from the scale


def test_the_linear_scale_spans_all_pixels():
    norm = sphcore.plot.image(PIXELS - 7.0, BOUNDS, log=False).norm
    assert type(norm) is Normalize
    assert (norm.vmin, norm.vmax) == (-6.0, 18.0)


def test_given_limits_are_the_scale():
    norm = sphcore.plot.image(PIXELS, BOUNDS, vmin=3.0, vmax=100.0).norm
    assert isinstance(norm, LogNorm) and (norm.vmin, norm.vmax) == (3.0, 100.0)
    norm = sphcore.plot.image(PIXELS, BOUNDS, log=False, vmin=-1, vmax=np.float32(2.5)).norm
    assert (norm.vmin, norm.vmax) == (-1.0, 2.5)
    norm = sphcore.plot.image(PIXELS, BOUNDS, vmax=10.0).norm  # one given, the other from the data
    assert (norm.vmin, norm.vmax) == (1.0, 10.0)


def test_a_constant_image_is_drawn():
    # One value: the scale starts at it and the colour bar widens it around the value.
    shown = sphcore.plot.image(np.full((2, 3), 4.0), BOUNDS)
    assert shown.norm.vmin < 4.0 < shown.norm.vmax
    shown.axes.figure.canvas.draw()
    assert value_at(shown, 0.0, 1.0) == 4.0


def test_a_norm_replaces_log_vmin_and_vmax():
    norm = SymLogNorm(linthresh=1.0)
    shown = sphcore.plot.image(PIXELS - 7.0, BOUNDS, norm=norm)
    assert shown.norm is norm
    assert not np.ma.getmaskarray(shown.get_array()).any()  # negative pixels drawn, not masked


def test_the_colour_bar_exists_and_carries_the_label():
    shown = sphcore.plot.image(PIXELS, BOUNDS, label="density")
    assert shown.colorbar is not None
    assert shown.colorbar.mappable is shown
    assert shown.colorbar.ax.get_ylabel() == "density"
    assert shown.get_label() == "density"
    assert shown.colorbar.ax in shown.axes.child_axes  # an inset of the Axes drawn into
    assert sphcore.plot.image(PIXELS, BOUNDS).colorbar.ax.get_ylabel() == ""


def test_colorbar_false_draws_none():
    shown = sphcore.plot.image(PIXELS, BOUNDS, colorbar=False, label="density")
    assert shown.colorbar is None
    assert shown.axes.figure.axes == [shown.axes] and shown.axes.child_axes == []


def test_the_colour_bar_stands_beside_the_image():
    # In a figure of its own (constrained layout) the bar has the image's height and its left
    # edge is just right of the image, whatever the image's shape.
    for bounds in ([(0, 1), (0, 1)], [(0, 4), (0, 1)], [(0, 1), (0, 3)]):
        shown = sphcore.plot.image(PIXELS, bounds)
        figure = shown.axes.figure
        figure.canvas.draw()
        image_box = shown.axes.get_position()
        bar_box = shown.colorbar.ax.get_position()
        assert bar_box.y0 == pytest.approx(image_box.y0) and bar_box.y1 == pytest.approx(image_box.y1)
        assert 0 < bar_box.x0 - image_box.x1 < 0.1 * image_box.width + 1e-9
        assert bar_box.x1 <= 1.0
    # In a figure without a layout engine the bar takes its room from the Axes.
    figure, ax = plt.subplots()
    wide = ax.get_position().width
    shown = sphcore.plot.image(PIXELS, BOUNDS, ax=ax)
    assert ax.get_position().width < wide
    assert shown.colorbar.ax.get_position().x0 > ax.get_position().x0


def test_the_axes_are_labelled_and_of_equal_aspect():
    shown = sphcore.plot.image(PIXELS, BOUNDS)
    assert (shown.axes.get_xlabel(), shown.axes.get_ylabel()) == ("x", "y")
    assert shown.axes.get_aspect() == 1.0
    shown = sphcore.plot.image(PIXELS, BOUNDS, xlabel="u (along e1)", ylabel=None, aspect="auto")
    assert (shown.axes.get_xlabel(), shown.axes.get_ylabel()) == ("u (along e1)", "")
    assert shown.axes.get_aspect() == "auto"


def test_imshow_keywords_pass_through():
    shown = sphcore.plot.image(PIXELS, BOUNDS, cmap="magma", interpolation="nearest", alpha=0.5)
    assert shown.get_cmap().name == "magma"
    assert shown.get_interpolation() == "nearest"
    assert shown.get_alpha() == 0.5
    assert sphcore.plot.image(PIXELS, BOUNDS).get_cmap().name == "viridis"
    # A colour map with its own colour for the pixels not drawn (the docstring's recipe).
    black = matplotlib.colormaps["viridis"].with_extremes(bad="k")
    shown = sphcore.plot.image(np.where(PIXELS > 5, PIXELS, 0.0), BOUNDS, cmap=black)
    assert tuple(shown.get_cmap().get_bad()) == (0.0, 0.0, 0.0, 1.0)
    rgba = shown.to_rgba(shown.get_array())
    assert (rgba[0, 0] == (0.0, 0.0, 0.0, 1.0)).all() and not (rgba[2, 4] == (0.0, 0.0, 0.0, 1.0)).all()


def test_an_axes_given_is_drawn_into_and_no_figure_is_made():
    figure = Figure(layout="constrained")  # no pyplot: a figure of its own, as the report's are
    ax = figure.subplots()
    shown = sphcore.plot.image(PIXELS, BOUNDS, ax=ax)
    assert shown.axes is ax and shown in ax.get_images()
    assert plt.get_fignums() == []
    assert shown.colorbar.ax in ax.child_axes


def test_without_an_axes_each_call_makes_a_figure():
    first = sphcore.plot.image(PIXELS, BOUNDS)
    second = sphcore.plot.image(PIXELS, BOUNDS)
    assert first.axes.figure is not second.axes.figure
    assert len(plt.get_fignums()) == 2
    assert isinstance(first.axes, Axes)


IMAGE_BAD = [
    ("image", np.ones(4), ValueError, "2-D array of pixel values, got shape (4,)"),
    ("image", np.ones((2, 3, 2)), ValueError, "got shape (2, 3, 2) (an image of F fields"),
    ("image", np.ones((0, 3)), ValueError, "at least one pixel, got shape (0, 3)"),
    ("image", "density", TypeError, "'density'"),
    ("image", np.ones((2, 2), dtype=bool), TypeError, "bool"),
    ("image", np.zeros((2, 3)), ValueError, "from 0.0 to 0.0: pass log=False"),
    ("image", -np.ones((2, 3)), ValueError, "no pixel > 0"),
    ("image", np.full((2, 3), np.nan), ValueError, "all 6 are masked or not finite"),
    ("image", np.ma.masked_all((2, 2)), ValueError, "all 4 are masked or not finite"),
    ("bounds", [(0, 1), (0, 1), (0, 1)], ValueError, "shape (2, 2), got shape (3, 2)"),
    ("bounds", [0, 1, 0, 1], ValueError, "matplotlib's extent (x0, x1, y0, y1)"),
    ("bounds", [0, 1], ValueError, "got shape (2,): [0.0, 1.0]"),
    ("bounds", [(0, np.nan), (0, 1)], ValueError, "[[0.0, nan], [0.0, 1.0]]"),
    ("bounds", [(0, 1), (0, np.inf)], ValueError, "finite"),
    ("bounds", [(1, 0), (0, 1)], ValueError, "x0 < x1 and y0 < y1, got [[1.0, 0.0], [0.0, 1.0]]"),
    ("bounds", [(0, 1), (2, 2)], ValueError, "[[0.0, 1.0], [2.0, 2.0]]"),
    ("bounds", "unit square", TypeError, "'unit square'"),
    ("indexing", "yx", ValueError, "'yx'"),
    ("indexing", None, TypeError, "None"),
    ("ax", "left", TypeError, "str 'left'"),
    ("log", "yes", TypeError, "str 'yes'"),
    ("log", 1, TypeError, "int 1"),
    ("colorbar", None, TypeError, "None"),
    ("vmin", np.nan, ValueError, "finite, got nan"),
    ("vmin", "low", TypeError, "str 'low'"),
    ("vmin", True, TypeError, "bool True"),
    ("vmax", np.array([1.0]), TypeError, "shape (1,)"),
    ("vmin", 0.0, ValueError, "> 0 with log=True"),
    ("vmin", -1.0, ValueError, "got -1.0"),
    ("vmin", 30.0, ValueError, "vmin=30.0 and vmax=25.0 (the largest pixel drawn)"),
    ("vmax", 0.5, ValueError, "vmin=1.0 (the smallest pixel drawn) and vmax=0.5"),
    ("extent", (0, 1, 0, 1), TypeError, "extent=(0, 1, 0, 1)"),
    ("origin", "upper", TypeError, "origin='upper'"),
    ("norm", LogNorm(), TypeError, "replaces `vmin` and `vmax`"),
]


@pytest.mark.parametrize("argument, value, error, echo", IMAGE_BAD)
def test_image_bad_input(argument, value, error, echo):
    arguments = {"image": PIXELS, "bounds": BOUNDS, argument: value}
    if argument == "norm":
        arguments["vmin"] = 1.0
    with pytest.raises(error) as caught:
        sphcore.plot.image(**arguments)
    message = str(caught.value)
    assert f"`{argument}`" in message, message
    assert echo in message, message
    assert plt.get_fignums() == []  # refused before a figure is made


def test_image_vmin_not_below_vmax():
    with pytest.raises(ValueError, match=r"`vmin` must be < `vmax`, got vmin=2.0 and vmax=2.0$"):
        sphcore.plot.image(PIXELS, BOUNDS, vmin=2.0, vmax=2.0)


def test_image_unknown_colour_map_is_named():
    with pytest.raises(ValueError, match="cmap"):
        sphcore.plot.image(PIXELS, BOUNDS, cmap="not-a-colour-map")


# -- profile ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def particles():
    rng = np.random.default_rng(5)
    x = rng.random((3000, 3))
    A = np.stack([np.sin(2 * np.pi * x[:, 0]) + 2.0, x[:, 1] + x[:, 2]], axis=1)
    return x, A, np.full(len(x), 1 / len(x))


def test_a_line_is_drawn_at_the_distances_of_its_points(particles):
    x, A, V = particles
    start, end = [0.1, 0.2, 0.3], [0.9, 0.4, 0.7]
    values = sphcore.line(x, A[:, 0], 0.1, start, end, 37, volumes=V, box=1.0)
    (curve,) = sphcore.plot.profile(values, start=start, end=end)
    expected = np.linalg.norm(sphcore.line_points(start, end, 37) - start, axis=1)
    np.testing.assert_allclose(curve.get_xdata(), expected, rtol=1e-14)
    # the documented formula, in other operations: (k + 1/2) |end - start| / n
    length = sum((b - a) ** 2 for a, b in zip(start, end)) ** 0.5
    np.testing.assert_allclose(curve.get_xdata(), [(k + 0.5) * length / 37 for k in range(37)], rtol=1e-14)
    np.testing.assert_array_equal(curve.get_ydata(), values)
    assert curve.get_xdata()[0] > 0 and curve.get_xdata()[-1] < length  # neither end is a point


@pytest.mark.parametrize("start, end", [([0.7], [0.2]), ([0.0, 1.0], [3.0, -3.0])])
def test_lines_in_one_and_two_dimensions(start, end):
    values = np.arange(6.0)
    (curve,) = sphcore.plot.profile(values, start=start, end=end)
    length = float(np.linalg.norm(np.subtract(end, start)))
    np.testing.assert_allclose(curve.get_xdata(), (np.arange(6) + 0.5) * length / 6, rtol=1e-14)


def test_a_distance_given_is_the_abscissa():
    distance = np.array([3.0, 1.0, 2.0, -4.0])
    (curve,) = sphcore.plot.profile([1.0, 2.0, 3.0, 4.0], distance=distance, xlabel="x")
    np.testing.assert_array_equal(curve.get_xdata(), distance)
    np.testing.assert_array_equal(curve.get_ydata(), [1.0, 2.0, 3.0, 4.0])
    assert curve.axes.get_xlabel() == "x"


def test_one_curve_per_column_with_its_label(particles):
    x, A, V = particles
    start, end = [0.0, 0.5, 0.5], [1.0, 0.5, 0.5]
    values = sphcore.line(x, A, 0.1, start, end, 20, volumes=V, box=1.0)
    curves = sphcore.plot.profile(values, start=start, end=end, label=["A", "B"], ylabel="fields")
    assert len(curves) == 2
    for column, curve in enumerate(curves):
        np.testing.assert_array_equal(curve.get_ydata(), values[:, column])
        np.testing.assert_allclose(curve.get_xdata(), (np.arange(20) + 0.5) / 20, rtol=1e-14)
    assert [curve.get_label() for curve in curves] == ["A", "B"]
    legend = curves[0].axes.get_legend()
    assert [text.get_text() for text in legend.get_texts()] == ["A", "B"]
    assert curves[0].axes.get_ylabel() == "fields"


def test_the_axes_labels_of_a_profile():
    (curve,) = sphcore.plot.profile(np.ones(3), start=[0], end=[1])
    assert (curve.axes.get_xlabel(), curve.axes.get_ylabel()) == ("distance along the line", "")
    assert curve.axes.get_legend() is None  # no label, no legend
    (curve,) = sphcore.plot.profile(np.ones(3), start=[0], end=[1], xlabel=None, ylabel="rho")
    assert (curve.axes.get_xlabel(), curve.axes.get_ylabel()) == ("", "rho")


def test_log_masks_values_not_above_zero():
    values = np.array([1.0, 0.0, 10.0, -1.0, 100.0])
    (curve,) = sphcore.plot.profile(values, start=[0], end=[1], log=True)
    assert curve.axes.get_yscale() == "log"
    drawn = curve.get_ydata()
    np.testing.assert_array_equal(np.ma.getmaskarray(drawn), [False, True, False, True, False])
    np.testing.assert_array_equal(np.ma.getdata(drawn), values)
    (curve,) = sphcore.plot.profile(values, start=[0], end=[1])
    assert curve.axes.get_yscale() == "linear"
    assert not np.ma.getmaskarray(curve.get_ydata()).any()


def test_values_not_finite_leave_gaps():
    (curve,) = sphcore.plot.profile([1.0, np.nan, np.inf, 2.0], start=[0], end=[1])
    np.testing.assert_array_equal(np.ma.getmaskarray(curve.get_ydata()), [False, True, True, False])


def test_a_profile_is_drawn_into_the_axes_given():
    figure, ax = plt.subplots()
    ax.plot([0, 1], [0, 1], label="exact")
    curves = sphcore.plot.profile([1.0, 2.0], start=[0], end=[1], ax=ax, label="line", color="r", lw=3)
    assert curves[0].axes is ax and len(ax.get_lines()) == 2
    assert plt.get_fignums() == [figure.number]
    assert curves[0].get_color() == "r" and curves[0].get_linewidth() == 3
    assert [text.get_text() for text in ax.get_legend().get_texts()] == ["exact", "line"]


PROFILE_BAD = [
    ("values", np.ones((2, 2, 2)), ValueError, "(n,) or (n, F) (one row per point), got (2, 2, 2)"),
    ("values", np.ones(0), ValueError, "at least one point and one column, got shape (0,)"),
    ("values", np.ones((3, 0)), ValueError, "got shape (3, 0)"),
    ("values", "flat", TypeError, "'flat'"),
    ("values", [np.nan, np.nan, np.nan], ValueError, "no point to draw (none is finite)"),
    ("start", [0.0, 0.0, 0.0, 0.0], ValueError, "1, 2 or 3 coordinates, got shape (4,)"),
    ("start", [np.nan], ValueError, "finite, got nan"),
    ("start", [1.0], ValueError, "must differ (a line needs a direction), got both [1.0]"),
    ("start", "origin", TypeError, "'origin'"),
    ("end", [1.0, 2.0], ValueError, "must have 1 coordinates like `start`, got shape (2,)"),
    ("end", None, TypeError, "`end` is missing"),
    ("start", None, TypeError, "`start` is missing"),
    ("distance", [0.0, 1.0], TypeError, "either `distance` or `start` and `end`, not both"),
    ("log", "no", TypeError, "str 'no'"),
    ("label", ["a", "b"], ValueError, "1 labels (one per column of `values`), got 2: ['a', 'b']"),
    ("label", [3], TypeError, "int 3"),
    ("label", 3, TypeError, "int 3"),
    ("ax", plt, TypeError, "module"),
]


@pytest.mark.parametrize("argument, value, error, echo", PROFILE_BAD)
def test_profile_bad_input(argument, value, error, echo):
    arguments = {"values": [1.0, 2.0, 3.0], "start": [0.0], "end": [1.0], argument: value}
    with pytest.raises(error) as caught:
        sphcore.plot.profile(**arguments)
    message = str(caught.value)
    assert f"`{argument}`" in message, message
    assert echo in message, message
    assert plt.get_fignums() == []  # refused before a figure is made


@pytest.mark.parametrize(
    "arguments, error, echo",
    [
        (
            {},
            TypeError,
            "needs the line's `start` and `end` (as given to sphcore.line) or the points' `distance`",
        ),
        ({"distance": [0.0, 1.0]}, ValueError, "`distance` must have shape (3,) (one per row of `values`)"),
        ({"distance": [0.0, np.inf, 1.0]}, ValueError, "`distance` must be finite, got inf at index 1"),
        ({"distance": "along"}, TypeError, "`distance` must be a number"),
        ({"start": [-1e308, 0.0], "end": [1e308, 0.0]}, ValueError, "the line's length overflows: `start`"),
    ],
)
def test_profile_needs_its_abscissae(arguments, error, echo):
    with pytest.raises(error) as caught:
        sphcore.plot.profile([1.0, 2.0, 3.0], **arguments)
    assert echo in str(caught.value), str(caught.value)


def test_profile_labels_must_match_the_columns():
    values = np.ones((4, 3))
    with pytest.raises(ValueError, match=r"`label` must be a sequence of 3 labels .* got 'rho'"):
        sphcore.plot.profile(values, start=[0], end=[1], label="rho")
    with pytest.raises(ValueError, match=r"`label` must have 3 labels .* got 2: \['a', 'b'\]"):
        sphcore.plot.profile(values, start=[0], end=[1], label=["a", "b"])


def test_a_column_with_nothing_to_draw_is_named():
    values = np.array([[1.0, 0.0], [2.0, -1.0]])
    with pytest.raises(
        ValueError, match=r"column 1 of `values` has no point to draw \(none is > 0.*log=False"
    ):
        sphcore.plot.profile(values, start=[0], end=[1], log=True)
    sphcore.plot.profile(values, start=[0], end=[1])  # linear: drawn
