"""The paper's Figs. 1-4 and the kernel-images figure: written, PNG, a sensible size, not blank,
deterministic, captioned; the images behind the last keep the mass and differ by kernel."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import sphcore
from sphcore import kernel, kernel_names
from sphcore.analysis import (
    KERNEL_COLOURS,
    ImageSize,
    KernelImages,
    clustered_particles,
    derivative_figure,
    edge_jump,
    heaviside_figure,
    kernel_colour,
    kernel_image_figure,
    kernel_images,
    paper_figures,
    weight_function_figure,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def figures(tmp_path_factory: pytest.TempPathFactory) -> list:
    return paper_figures(tmp_path_factory.mktemp("figures"))


def _pixels(path: str) -> np.ndarray:
    from matplotlib import image

    rgb = image.imread(path)[..., :3]
    return np.asarray(rgb, dtype=float)


def _check_image(path: str, min_width: int, min_height: int) -> None:
    data = Path(path).read_bytes()
    assert data[:8] == PNG_SIGNATURE
    pixels = _pixels(path)
    height, width, _ = pixels.shape
    assert width >= min_width and height >= min_height, (width, height)
    assert width <= 4000 and height <= 4000
    # Not blank: ink covers a few per cent of the image (curves, text, axes) but not all of it,
    # and the image uses colour (the kernels' lines), not only greys.
    non_white = np.mean(np.any(pixels < 0.95, axis=-1))
    assert 0.02 < non_white < 0.6, non_white
    assert float(pixels.var()) > 1e-3
    saturation = pixels.max(axis=-1) - pixels.min(axis=-1)
    assert np.mean(saturation > 0.3) > 0.002


def test_four_figures_are_written(figures: list) -> None:
    assert [f.key for f in figures] == [
        "fig1_heaviside",
        "fig2_weight_functions",
        "fig3_first_derivatives",
        "fig4_second_derivatives",
    ]
    for number, figure in enumerate(figures, start=1):
        assert Path(figure.path).is_file() and figure.path.endswith(".png")
        assert figure.title.startswith(f"Fig. {number}. ")
        assert figure.as_dict() == {"key": figure.key, "path": figure.path, "title": figure.title}


def test_figures_are_non_trivial_images(figures: list) -> None:
    _check_image(figures[0].path, 800, 300)
    for figure in figures[1:]:
        _check_image(figure.path, 1000, 800)  # 2 x 2 panels


def test_captions_say_what_is_drawn(figures: list) -> None:
    assert "ε = 0.01" in figures[0].title and "ε = 0.1" in figures[0].title
    for figure in figures[1:]:
        assert "normalised in 1D" in figure.title
        for label in (
            "W1",
            "W2",
            "W3",
            "W_ε, ε = 0.1",
            "W_ε, ε = 0.01",
            "lorentzian_smooth",
            "m4",
            "m5",
            "m6",
            "wendland_c2",
            "wendland_c4",
            "wendland_c6",
            "gaussian",
        ):
            assert label in figure.title, label
        assert "support edge" in figure.title


def test_figures_are_deterministic(tmp_path: Path, figures: list) -> None:
    again = [heaviside_figure(tmp_path), weight_function_figure(tmp_path), derivative_figure(tmp_path, 2)]
    for first, second in zip([figures[0], figures[1], figures[3]], again):
        assert Path(first.path).read_bytes() == Path(second.path).read_bytes(), first.key
        assert first.title == second.title


def test_narrowed_kernels_and_other_dimension(tmp_path: Path) -> None:
    figure = derivative_figure(tmp_path, 1, dim=3, kernels=["m4", "wendland_c2"])
    assert "normalised in 3D" in figure.title and "m4; wendland_c2" in figure.title
    assert "edge panel" not in figure.title  # neither kernel jumps at its edge
    pixels = _pixels(figure.path)
    assert pixels.shape[1] < 1000  # one panel
    _check_image(figure.path, 600, 400)


def test_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="`kernels` must name at least one kernel"):
        weight_function_figure(tmp_path, kernels=[])
    with pytest.raises(ValueError, match="`dim` must be 1, 2 or 3, got 4"):
        weight_function_figure(tmp_path, dim=4)
    with pytest.raises(ValueError, match="`order` must be 1 or 2, got 3"):
        derivative_figure(tmp_path, 3)
    with pytest.raises(ValueError, match="`eps_values` must be finite and > 0"):
        heaviside_figure(tmp_path, eps_values=[0.0])


def test_importing_the_analysis_does_not_import_matplotlib() -> None:
    code = "import sys, sphcore, sphcore.analysis; sys.exit('matplotlib' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_each_kernel_has_its_own_colour() -> None:
    kernels = [kernel(name) for name in kernel_names()] + [kernel("lorentzian", eps=0.01)]
    colours = [kernel_colour(k) for k in kernels]
    assert len(set(colours)) == len(colours)
    assert kernel_colour("m6") == KERNEL_COLOURS["m6"] == kernel_colour(kernel("m6"))
    assert kernel_colour(kernel("lorentzian", eps=0.1)) == kernel_colour("lorentzian")  # eps = 0.1 by default
    assert kernel_colour(kernel("lorentzian", eps=0.05)) not in KERNEL_COLOURS.values()


def _drawn(monkeypatch: pytest.MonkeyPatch, draw: object) -> list:
    from matplotlib.figure import Figure

    drawn: list = []
    save = Figure.savefig

    def keep(self: Figure, *args: object, **kwargs: object) -> None:
        drawn.append(self)
        save(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    draw()  # type: ignore[operator]
    return drawn


def test_notes_and_legends_stay_off_the_curves(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (figure,) = _drawn(monkeypatch, lambda: derivative_figure(tmp_path, 2))
    renderer = figure.canvas.get_renderer()
    panels = [ax for ax in figure.axes if ax.get_visible()]
    assert len(panels) == 4
    for ax in panels:
        assert not ax.texts  # no notes drawn inside the axes
        legend = ax.get_legend().get_window_extent(renderer)
        for other in panels:
            assert not legend.overlaps(other.get_window_extent(renderer))
    notes = [t.get_text() for t in panels[0].get_legend().get_texts() if "off scale" in t.get_text()]
    assert len(notes) == 2 and "peak" in notes[0]  # both W_eps peaks leave the linear panel


def test_mathtext_names(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (figure,) = _drawn(monkeypatch, lambda: weight_function_figure(tmp_path))
    legends = [ax.get_legend() for ax in figure.axes if ax.get_legend()]
    text = " ".join(t.get_text() for legend in legends for t in legend.get_texts())
    text += " ".join(ax.get_title() for ax in figure.axes)
    assert r"$W_\varepsilon$" in text and r"$C^\infty$" in text
    assert "W_ε" not in text and "C^∞" not in text


def test_heaviside_ticks_are_few_and_short(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (figure,) = _drawn(monkeypatch, lambda: heaviside_figure(tmp_path))
    for ax in figure.axes:
        labels = [t.get_text() for t in ax.get_xticklabels()]
        assert labels == ["\u22121", "\u22120.5", "0", "0.5", "1"], labels


# -- the four kernels' images ---------------------------------------------------------------------
SMALL_IMAGES = ImageSize(2000, 32, 48)
IMAGE_NAMES = ["lorentzian", "lorentzian_smooth", "m4", "wendland_c4"]


@pytest.fixture(scope="module")
def small_images() -> KernelImages:
    return kernel_images(SMALL_IMAGES, seed=1)


def test_the_four_kernels_reach_the_same_neighbours(small_images: KernelImages) -> None:
    assert [k.name for k in small_images.kernels] == IMAGE_NAMES
    # All four have M4's support radius, so the one h from the 57th neighbour is used unscaled.
    assert {k.radius for k in small_images.kernels} == {kernel("m4").radius} == {2.0}
    assert small_images.h_factor == dict.fromkeys(IMAGE_NAMES, 1.0)
    x = clustered_particles(SMALL_IMAGES.n, seed=1)
    h, _ = sphcore.smoothing_lengths(x, np.full(len(x), 1 / len(x)), n_neighbours=57, box=1.0)
    assert small_images.h_range == (float(h.min()), float(h.max()))


def test_kernel_images_keep_the_mass_and_differ(small_images: KernelImages) -> None:
    n, p, q = SMALL_IMAGES.n, SMALL_IMAGES.pixels, SMALL_IMAGES.slice_pixels
    for name in IMAGE_NAMES:
        column = small_images.columns[name]
        assert column.shape == (p, p) and small_images.slices[name].shape == (q, q)
        # The pixel method integrates every column exactly, and the periodic box wraps every
        # support into the image: each image times the pixel area is the total mass, 1.
        assert small_images.total_mass == pytest.approx(1.0, rel=1e-15)
        assert abs(float(column.sum()) / p**2 - 1.0) < 1e-12, name
        assert abs(small_images.image_mass(name) - 1.0) < 1e-12
        assert np.all(column > 0) and np.all(small_images.slices[name] > 0)
    for i, a in enumerate(IMAGE_NAMES):
        for b in IMAGE_NAMES[i + 1 :]:
            for images in (small_images.columns, small_images.slices):
                difference = np.max(np.abs(images[a] / images[b] - 1))
                assert difference > 1e-2, (a, b, difference)
    summary = small_images.summary()
    assert summary["particles"] == n and summary["neighbours"] == 57
    for name in ("lorentzian", "lorentzian_smooth", "wendland_c4"):
        rms = float(np.sqrt(np.mean(small_images.relative_difference(name) ** 2)))
        assert summary["kernels"][name]["relative_difference_from_m4_rms"] == rms
    assert "relative_difference_from_m4_rms" not in summary["kernels"]["m4"]


def test_kernel_images_are_deterministic(small_images: KernelImages) -> None:
    again = kernel_images(SMALL_IMAGES, seed=1)
    for name in IMAGE_NAMES:
        assert np.array_equal(again.columns[name], small_images.columns[name])
        assert np.array_equal(again.slices[name], small_images.slices[name])
    other = clustered_particles(SMALL_IMAGES.n, seed=2)
    assert not np.array_equal(other, clustered_particles(SMALL_IMAGES.n, seed=1))


def test_clustered_particles_are_a_sphere_in_a_background() -> None:
    x = clustered_particles(10_000, seed=4)
    assert x.shape == (10_000, 3) and np.all((x >= 0.0) & (x < 1.0))
    r = np.linalg.norm(x[:8500] - 0.5, axis=1)  # the sphere first, then the 15 % background
    assert float(r.max()) <= 0.5
    # Half of the untruncated Plummer mass lies within 1.305 a (a = 0.05): here 0.5 / M(<0.5) of
    # the sphere's particles.
    s = 0.5 / 0.05
    assert abs(float(np.mean(r < 1.3048 * 0.05)) - 0.5 / (s**3 / (1 + s * s) ** 1.5)) < 0.02
    with pytest.raises(ValueError, match="`n` must be an integer >= 2"):
        clustered_particles(1)


def test_only_w_eps_jumps_at_its_edge() -> None:
    w = kernel("lorentzian", eps=0.1)
    # m W(R h) over the density of 58 particles in the support: W(2, h = 1) 4/3 pi 2^3 / 58.
    assert edge_jump(w) == pytest.approx(float(w.W(2.0, 1.0, 3)) * 32 * np.pi / 3 / 58, rel=1e-14)
    assert 0.005 < edge_jump(w) < 0.01
    for name in ("lorentzian_smooth", "m4", "wendland_c4"):
        assert edge_jump(kernel(name)) == 0.0


def test_kernel_image_figure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, small_images: KernelImages
) -> None:
    (drawn,) = _drawn(monkeypatch, lambda: kernel_image_figure(tmp_path, small_images))
    figure = kernel_image_figure(tmp_path / "again", small_images)
    assert figure.key == "kernel_images" and Path(figure.path).name == "kernel_images.png"
    assert Path(figure.path).read_bytes() == (tmp_path / "kernel_images.png").read_bytes()
    _check_image(figure.path, 1400, 1200)
    for text in ("W_ε (ε = 0.1)", "lorentzian_smooth", "M4", "Wendland C4", "2,000 particles"):
        assert text in figure.title, text
    assert "sphcore.project(method='pixel')" in figure.title and "total mass" in figure.title
    assert len([ax for ax in drawn.axes if ax.get_images()]) == 4 + 3 + 4
    bars = [ax.get_ylabel() for ax in drawn.axes if not ax.get_images() and not ax.get_lines()]
    assert bars == ["column density Σ", r"Σ / Σ$_\mathrm{M4}$ − 1", "|∇ρ| / ρ in the slice z = 0.5"]
    # The profile under M4: one curve per kernel, in the kernel's colour of every figure.
    (profile,) = [ax for ax in drawn.axes if ax.get_lines()]
    colours = {line.get_gid(): line.get_color() for line in profile.get_lines()}
    assert colours == {
        "lorentzian(eps=0.1)": kernel_colour("lorentzian"),
        "lorentzian_smooth(eps=0.1)": kernel_colour("lorentzian_smooth"),
        "m4": kernel_colour("m4"),
        "wendland_c4": kernel_colour("wendland_c4"),
    }
