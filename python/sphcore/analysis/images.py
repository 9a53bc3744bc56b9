"""One clustered particle set imaged with four kernels: what W_eps's edge jump does to a picture.

The particles are a Plummer sphere in a uniform background in the periodic unit cube
(:func:`clustered_particles`). Their smoothing lengths are taken once, from the 57th nearest
neighbour with M4's support radius, and used for every kernel (scaled by M4's radius over the
kernel's, so that each particle reaches the same neighbours; all four have radius 2, so the
factor is 1). :func:`kernel_images` renders, for W_eps, its C-infinity variant, M4 and Wendland
C4, the column density along z (:func:`sphcore.project`, ``method="pixel"``) and the density in
the plane z = 1/2 through the sphere's centre (:func:`sphcore.slice`); :func:`kernel_image_figure`
draws them.

The periodic box wraps every particle's support into the image, so each column-density image
times the pixel area sums to the total mass, to rounding, whatever the kernel: the images differ
only in where the kernel puts the mass.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._projections import project
from .._slices import slice as slice_image
from .._smoothing_lengths import smoothing_lengths
from ..kernels import Kernel, kernel
from .figures import FigureFile

__all__ = [
    "FULL_IMAGES",
    "IMAGE_KERNELS",
    "QUICK_IMAGES",
    "ImageSize",
    "KernelImages",
    "clustered_particles",
    "edge_jump",
    "kernel_image_figure",
    "kernel_images",
]

FloatArray = NDArray[np.float64]

#: The kernels compared, in the order drawn; M4 is the reference of the differences.
IMAGE_KERNELS: tuple[tuple[str, dict[str, float]], ...] = (
    ("lorentzian", {"eps": 0.1}),
    ("lorentzian_smooth", {"eps": 0.1}),
    ("m4", {}),
    ("wendland_c4", {}),
)
REFERENCE = "m4"
#: Neighbours inside M4's support that set every particle's h.
NEIGHBOURS = 57
#: The Plummer sphere: scale length and truncation radius (unit cube), and the share of the
#: particles in the uniform background.
PLUMMER_A = 0.05
TRUNCATION = 0.5
BACKGROUND = 0.15
#: The plane of the slices: z = 1/2, through the sphere's centre.
SLICE_Z = 0.5
_BOUNDS = ((0.0, 1.0), (0.0, 1.0))
_TITLES = {
    "lorentzian": r"$W_\varepsilon$ ($\varepsilon$ = {eps:g})",
    "lorentzian_smooth": r"$C^\infty$ $W_\varepsilon$ ($\varepsilon$ = {eps:g})",
    "m4": "M4",
    "wendland_c4": "Wendland C4",
}
_NAMES = {
    "lorentzian": "W_ε (ε = {eps:g})",
    "lorentzian_smooth": "its C-infinity variant lorentzian_smooth (ε = {eps:g})",
    "m4": "M4",
    "wendland_c4": "Wendland C4",
}


@dataclass(frozen=True)
class ImageSize:
    """The particles and pixels of the figure: ``n`` particles, ``pixels`` per side of each
    projection and ``slice_pixels`` per side of each slice (slices cost far less per pixel)."""

    n: int
    pixels: int
    slice_pixels: int


#: The full report's images and the quick one's. The pixel-averaged projections set the cost, which
#: grows as the pixels times the discs over each (about 170 and 290 here): on one thread about 5 s to
#: compute and 3 s to draw at the quick size, 20 s and 4 s at the full one.
FULL_IMAGES = ImageSize(20_000, 160, 320)
QUICK_IMAGES = ImageSize(5_000, 96, 192)


def clustered_particles(n: int, seed: int = 0) -> FloatArray:
    """Positions in the unit cube: a Plummer sphere at the centre, then a uniform background.

    Parameters
    ----------
    n : int
        The number of particles, >= 2: ``n - round(BACKGROUND n)`` in the sphere, the rest in
        the background.
    seed : int, optional
        The seed of the positions (default 0); the same seed gives the same positions.

    Returns
    -------
    ndarray
        Shape (n, 3), in ``[0, 1)``: the sphere's particles first. The sphere has scale length
        :data:`PLUMMER_A` and is truncated at :data:`TRUNCATION`; its radii are drawn by inverting
        the mass profile ``M(<r) / M = r^3 / (r^2 + a^2)^(3/2)`` on ``(0, M(<r_t))``, its
        directions uniform on the sphere. The background is uniform in the cube.

    Raises
    ------
    ValueError
        For ``n`` that is not an integer >= 2.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"`n` must be an integer >= 2, got {n!r}")
    n = int(n)
    rng = np.random.default_rng(seed)
    n_background = round(BACKGROUND * n)
    n_sphere = n - n_background
    s = TRUNCATION / PLUMMER_A
    inside = s**3 / (1.0 + s * s) ** 1.5
    u = np.maximum(rng.random(n_sphere) * inside, np.finfo(np.float64).tiny)
    r = PLUMMER_A / np.sqrt(u ** (-2.0 / 3.0) - 1.0)
    direction = rng.normal(size=(n_sphere, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    x = np.concatenate([0.5 + r[:, None] * direction, rng.random((n_background, 3))])
    return np.asarray(np.clip(x, 0.0, np.nextafter(1.0, 0.0)), dtype=np.float64)


@dataclass(frozen=True)
class KernelImages:
    """The images of :func:`kernel_images`, keyed by kernel name (in the order of ``kernels``)."""

    size: ImageSize
    seed: int
    kernels: tuple[Kernel, ...]
    #: The factor on the shared h for each kernel: M4's radius over the kernel's.
    h_factor: dict[str, float]
    h_range: tuple[float, float]
    #: The mean number of particles whose discs (radius R h) cover a point of the image.
    discs_per_point: float
    total_mass: float
    #: Column density along z, shape (pixels, pixels), rows along y.
    columns: dict[str, FloatArray] = field(repr=False)
    #: Density in the plane z = SLICE_Z, shape (slice_pixels, slice_pixels), rows along y.
    slices: dict[str, FloatArray] = field(repr=False)

    def image_mass(self, name: str) -> float:
        """The column density of kernel ``name`` summed over the image times the pixel area."""
        return float(np.sum(self.columns[name])) / self.size.pixels**2

    def relative_difference(self, name: str) -> FloatArray:
        """``Sigma_name / Sigma_M4 - 1`` per pixel."""
        return np.asarray(self.columns[name] / self.columns[REFERENCE] - 1.0, dtype=np.float64)

    def slice_gradient(self, name: str) -> FloatArray:
        """``|grad rho| / rho`` in the slice of kernel ``name``, by central differences between
        neighbouring pixels (periodic), per unit length: a jump of the density shows as a line
        one or two pixels wide, where the kernels' own gradients would not show it at all."""
        rho = self.slices[name]
        spacing = 1.0 / self.size.slice_pixels
        dy = (np.roll(rho, -1, axis=0) - np.roll(rho, 1, axis=0)) / (2.0 * spacing)
        dx = (np.roll(rho, -1, axis=1) - np.roll(rho, 1, axis=1)) / (2.0 * spacing)
        return np.asarray(np.hypot(dx, dy) / rho, dtype=np.float64)

    def summary(self) -> dict[str, Any]:
        """The numbers behind the figure, for results.json."""
        total = self.total_mass
        per_kernel: dict[str, Any] = {}
        for k in self.kernels:
            entry: dict[str, Any] = {
                "radius": k.radius,
                "params": dict(k.params),
                "h_factor": self.h_factor[k.name],
                "image_mass_relative_error": abs(self.image_mass(k.name) / total - 1.0),
                "peak_column_density": float(np.max(self.columns[k.name])),
                "edge_jump_over_density": edge_jump(k),
            }
            if k.name != REFERENCE:
                difference = np.abs(self.relative_difference(k.name))
                entry["relative_difference_from_m4_rms"] = float(np.sqrt(np.mean(difference**2)))
                entry["relative_difference_from_m4_max"] = float(np.max(difference))
            per_kernel[k.name] = entry
        return {
            "particles": self.size.n,
            "pixels": self.size.pixels,
            "slice_pixels": self.size.slice_pixels,
            "seed": self.seed,
            "neighbours": NEIGHBOURS,
            "plummer_a": PLUMMER_A,
            "background": BACKGROUND,
            "h_min": self.h_range[0],
            "h_max": self.h_range[1],
            "discs_per_point": self.discs_per_point,
            "kernels": per_kernel,
        }


def edge_jump(k: Kernel) -> float:
    """The step of a slice's density where it cuts one particle's support sphere, relative.

    Parameters
    ----------
    k : Kernel
        The kernel.

    Returns
    -------
    float
        ``m W(R h, h)``, the particle's density at its support edge (from inside), over the
        density of :data:`NEIGHBOURS` + 1 such particles in a support,
        ``(NEIGHBOURS + 1) m / (4/3 pi (R h)^3)``; independent of ``m`` and ``h``. 0 for a
        kernel that vanishes at its edge.
    """
    volume = 4.0 / 3.0 * np.pi * k.radius**3
    return float(k.W(k.radius, 1.0, 3)) * volume / (NEIGHBOURS + 1)


def kernel_images(size: ImageSize = FULL_IMAGES, seed: int = 0, workers: int = 1) -> KernelImages:
    """Column densities and slices of :func:`clustered_particles` with each of
    :data:`IMAGE_KERNELS`, all from the same smoothing lengths.

    Parameters
    ----------
    size : ImageSize, optional
        The particles and pixels; default :data:`FULL_IMAGES`.
    seed : int, optional
        The seed of the positions (default 0).
    workers : int, optional
        Threads for the sums (default 1); the images are the same for any number.

    Returns
    -------
    KernelImages
        The images, keyed by kernel name.

    Notes
    -----
    The masses are ``1 / n`` (total 1). ``h`` and the densities come once from
    ``smoothing_lengths(x, m, n_neighbours=57, kernel="m4", box=1.0)``; each kernel uses
    ``h R_M4 / R_kernel``, so that every particle reaches the same neighbours with every kernel.
    The column density is ``project(x, rho, h, ..., masses=m, densities=rho, method="pixel",
    box=1.0)`` over the unit square along z, the density in the plane z = :data:`SLICE_Z`
    ``slice(x, rho, h, ...)`` likewise: both are ``sum_j m_j`` times the kernel's column or
    value, whichever kernel ``rho`` came from.
    """
    x = clustered_particles(size.n, seed)
    m = np.full(size.n, 1.0 / size.n)
    reference = kernel(REFERENCE)
    h, rho = smoothing_lengths(x, m, n_neighbours=NEIGHBOURS, kernel=reference, box=1.0, workers=workers)
    kernels = tuple(kernel(name, **params) for name, params in IMAGE_KERNELS)
    factors = {k.name: reference.radius / k.radius for k in kernels}
    columns: dict[str, FloatArray] = {}
    slices: dict[str, FloatArray] = {}
    plane = ([0.0, 0.0, SLICE_Z], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])  # origin, e1 = x, e2 = y
    for k in kernels:
        h_k = h * factors[k.name]
        columns[k.name] = project(
            x,
            rho,
            h_k,
            _BOUNDS,
            (size.pixels, size.pixels),
            masses=m,
            densities=rho,
            kernel=k,
            method="pixel",
            box=1.0,
            workers=workers,
        )
        slices[k.name] = np.asarray(
            slice_image(
                x,
                rho,
                h_k,
                *plane,
                _BOUNDS,
                (size.slice_pixels, size.slice_pixels),
                kernel=k,
                masses=m,
                densities=rho,
                box=1.0,
                workers=workers,
            ),
            dtype=np.float64,
        )
    return KernelImages(
        size,
        seed,
        kernels,
        factors,
        (float(np.min(h)), float(np.max(h))),
        float(np.sum(np.pi * (reference.radius * h) ** 2)),  # over the unit area
        float(np.sum(m)),
        columns,
        slices,
    )


def _title(k: Kernel, names: dict[str, str]) -> str:
    return names[k.name].format(**k.params) if k.name in names else k.name


def _nice_ceiling(value: float) -> float:
    """The smallest of 1, 2, 5 times a power of ten that is >= value (> 0)."""
    exponent = np.floor(np.log10(value))
    for mantissa in (1.0, 2.0, 5.0, 10.0):
        if mantissa * 10.0**exponent >= value * (1.0 - 1e-12):
            return float(mantissa * 10.0**exponent)
    return float(10.0 ** (exponent + 1))  # pragma: no cover - the loop ends at 10


def _panel(draw: Any, ax: Any, pixels: FloatArray, norm: Any, cmap: str, first: bool) -> Any:
    """One image panel on a shared colour scale (the row's colour bar is drawn once): pixels as
    squares of one colour, not resampled, as the report's PNG keeps them."""
    return draw(
        pixels, _BOUNDS, ax=ax, norm=norm, cmap=cmap, colorbar=False, ylabel="y" if first else None,
        interpolation="nearest",
    )  # fmt: skip


#: The line of the slice drawn in the profile, y = PROFILE_Y across the image: through the
#: background beside the sphere, where the particles are largest.
PROFILE_Y = 0.15


def _slice_profile(ax: Any, images: KernelImages, label: str) -> None:
    """The density of each kernel's slice along the row of pixels nearest y = :data:`PROFILE_Y`,
    on a linear axis: a jump in the density is a step in the curve."""
    from ..plot import profile as draw_profile
    from .figures import colour_key, kernel_colour

    p = images.size.slice_pixels
    row = min(int(PROFILE_Y * p), p - 1)
    centres = (np.arange(p) + 0.5) / p
    for k in images.kernels:
        draw_profile(
            images.slices[k.name][row],
            distance=centres,
            ax=ax,
            xlabel="x",
            color=kernel_colour(k),
            lw=1.0,
            gid=colour_key(k),
            label=_title(k, _TITLES),
        )
    ax.set_xlim(0.0, 1.0)
    ax.legend(fontsize=7, loc="best", frameon=False)
    ax.set_ylabel("ρ", fontsize=9)
    ax.grid(alpha=0.3)
    ax.set_title(f"{label} ρ in the slice, y = {centres[row]:.3f}", fontsize=10)


def kernel_image_figure(
    folder: str | Path,
    images: KernelImages | None = None,
    quick: bool = False,
    seed: int = 0,
) -> FigureFile:
    """Draws the four kernels' images into ``folder/kernel_images.png``.

    Row (a): the column density of each kernel on one logarithmic colour scale. Row (b): the
    relative difference of each from M4 on one linear scale, under its kernel, and under M4 the
    density of every kernel's slice along the line y = :data:`PROFILE_Y`. Row (c):
    ``|grad rho| / rho`` of each slice between neighbouring pixels, on one logarithmic scale.

    Parameters
    ----------
    folder : str or Path
        Where the PNG is written (made if missing).
    images : KernelImages, optional
        The images to draw; by default computed here by :func:`kernel_images`, at
        :data:`QUICK_IMAGES` with ``quick`` and :data:`FULL_IMAGES` otherwise.
    quick : bool, optional
        The smaller size, when ``images`` is not given.
    seed : int, optional
        The particles' seed, when ``images`` is not given.

    Returns
    -------
    FigureFile
        The PNG's path and its caption.
    """
    from matplotlib.colors import LogNorm, Normalize

    from ..plot import image as draw_image
    from .figures import _new_figure, _save

    if images is None:
        images = kernel_images(QUICK_IMAGES if quick else FULL_IMAGES, seed)
    kernels = images.kernels
    size = images.size
    figure = _new_figure(11.0, 9.4)
    axes = figure.subplots(3, len(kernels))
    bar = {"shrink": 0.85, "pad": 0.01}

    # (a) column densities, one colour scale
    low = min(float(np.min(c)) for c in images.columns.values())
    high = max(float(np.max(c)) for c in images.columns.values())
    norm = LogNorm(vmin=low, vmax=high)
    for j, (ax, k) in enumerate(zip(axes[0], kernels)):
        drawn = _panel(draw_image, ax, images.columns[k.name], norm, "viridis", j == 0)
        ax.set_title(f"(a{j + 1}) {_title(k, _TITLES)}", fontsize=10)
    figure.colorbar(drawn, ax=list(axes[0]), label="column density Σ", **bar)

    # (b) relative differences from M4, each under its kernel; under M4, the slices along a line
    differences = {k.name: images.relative_difference(k.name) for k in kernels if k.name != REFERENCE}
    spread = _nice_ceiling(max(float(np.percentile(np.abs(d), 99.5)) for d in differences.values()))
    symmetric = Normalize(vmin=-spread, vmax=spread)
    for j, (ax, k) in enumerate(zip(axes[1], kernels)):
        if k.name == REFERENCE:
            _slice_profile(ax, images, f"(b{j + 1})")
            continue
        drawn = _panel(draw_image, ax, differences[k.name], symmetric, "RdBu_r", j == 0)
        ax.set_title(f"(b{j + 1}) {_title(k, _TITLES)} / M4 − 1", fontsize=10)
    figure.colorbar(drawn, ax=list(axes[1]), label=r"Σ / Σ$_\mathrm{M4}$ − 1", **bar)

    # (c) |grad rho| / rho in the slice, one colour scale
    gradients = [images.slice_gradient(k.name) for k in kernels]
    everything = np.concatenate([g.ravel() for g in gradients])
    g_norm = LogNorm(vmin=float(np.percentile(everything, 1.0)), vmax=float(np.percentile(everything, 99.0)))
    for j, (ax, k, g) in enumerate(zip(axes[2], kernels, gradients)):
        drawn = _panel(draw_image, ax, g, g_norm, "magma", j == 0)
        ax.set_title(f"(c{j + 1}) {_title(k, _TITLES)}", fontsize=10)
    figure.colorbar(drawn, ax=list(axes[2]), label=f"|∇ρ| / ρ in the slice z = {SLICE_Z:g}", **bar)
    for ax in axes.ravel():
        ax.tick_params(labelsize=8)
    path = _save(figure, folder, "kernel_images.png")
    summary = images.summary()
    worst = max(entry["image_mass_relative_error"] for entry in summary["kernels"].values())
    names = "; ".join(_title(k, _NAMES) for k in kernels)
    radii = sorted({k.radius for k in kernels})
    same_h = (
        f"the same h for every kernel (all have support radius {radii[0]:g}h)"
        if len(radii) == 1
        else "the same h for every kernel, times M4's support radius over the kernel's"
    )
    title = (
        "Four kernels, one clustered particle set: column densities, their differences from M4, and "
        f"slices. Kernels: {names}. {size.n:,} particles, a Plummer sphere (a = {PLUMMER_A:g}) in a "
        f"{BACKGROUND:.0%} uniform background in the periodic unit cube; h from the {NEIGHBOURS}th "
        f"neighbour with M4's support radius ({images.h_range[0]:.2g} to {images.h_range[1]:.2g}), "
        f"{same_h}. (a) Column density along z, sphcore.project(method='pixel'), {size.pixels}² "
        "pixels, one logarithmic colour scale; each image times the pixel area is the total mass to "
        f"{worst:.1g} (relative). (b) The relative difference of each from M4; under M4, the density "
        f"of each kernel's slice z = {SLICE_Z:g} along the line y = {PROFILE_Y:g}. (c) The relative "
        f"change of the density between neighbouring pixels, |∇ρ|/ρ by central differences, in the "
        f"plane z = {SLICE_Z:g} through the sphere's centre (sphcore.slice, {size.slice_pixels}² "
        "pixels)."
    )
    return FigureFile("kernel_images", str(path), title)
