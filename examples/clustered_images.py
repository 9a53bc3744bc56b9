"""Column density and a density slice of a clustered 3-D particle set: the README's picture.

The particles: a Plummer sphere (scale length a = 0.05, truncated at r = 0.5) at the centre of the
periodic unit cube, holding 85 % of them, in a uniform background of the other 15 %, all of mass
1 / N (50,000 particles by default, ``--n`` to change). The radii are drawn by inverting the
Plummer mass profile ``M(<r) / M = r^3 / (r^2 + a^2)^(3/2)``, truncated; the directions are
uniform on the sphere.

Smoothing lengths and densities are self-consistent, ``sphcore.smoothing_lengths(x, m, box=1.0)``
(``h = 1.2 (m / rho)^(1/3)`` solved per particle with M4, about 58 neighbours in each support):
about 10 seconds for 50,000 particles on one thread, the whole script about half a minute.

The figure has two panels, both drawn by ``sphcore.plot.image`` on logarithmic colour scales:

* the column density along z, ``sphcore.project(..., method="pixel")``: each pixel the exact
  average of the particles' columns over its area, so the image times the pixel area sums to the
  total mass, 1 (the periodic box wraps every particle's support into the image);
* the density in the plane z = 0.5 through the centre of the sphere, ``sphcore.slice``.

Run from the repository root::

    python examples/clustered_images.py                       # writes docs/images/clustered_images.png
    python examples/clustered_images.py --n 200000 --pixels 512 --workers -1 --out big.png

It needs sphcore and matplotlib (``pip install ".[report]"``).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

import sphcore

#: Where the README's picture lives, relative to the repository root.
DEFAULT_OUT = Path(__file__).resolve().parents[1] / "docs" / "images" / "clustered_images.png"
PLUMMER_A = 0.05
TRUNCATION = 0.5
BACKGROUND = 0.15
BOUNDS = [(0.0, 1.0), (0.0, 1.0)]


def clustered_particles(n: int, seed: int = 7) -> np.ndarray:
    """N positions in the unit cube: a truncated Plummer sphere at the centre, then a uniform
    background of ``BACKGROUND * n`` particles."""
    rng = np.random.default_rng(seed)
    n_background = round(BACKGROUND * n)
    n_cluster = n - n_background
    s = TRUNCATION / PLUMMER_A
    inside = s**3 / (1.0 + s * s) ** 1.5  # M(<r_t) / M
    u = np.maximum(rng.random(n_cluster) * inside, np.finfo(float).tiny)
    r = PLUMMER_A / np.sqrt(u ** (-2.0 / 3.0) - 1.0)
    direction = rng.normal(size=(n_cluster, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    x = np.concatenate([0.5 + r[:, None] * direction, rng.random((n_background, 3))])
    return np.clip(x, 0.0, np.nextafter(1.0, 0.0))


def _arguments(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=50_000, help="number of particles (default 50000)")
    parser.add_argument("--pixels", type=int, default=320, help="pixels per side of each image (default 320)")
    parser.add_argument("--workers", type=int, default=1, help="threads, -1 for every core (default 1)")
    parser.add_argument("--seed", type=int, default=7, help="seed of the particle positions (default 7)")
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"the PNG to write (default {DEFAULT_OUT})"
    )
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> Path:
    """Builds the particles, draws the two panels and writes the PNG; returns its path."""
    from matplotlib.figure import Figure

    args = _arguments(argv)
    start = time.perf_counter()
    x = clustered_particles(args.n, args.seed)
    m = np.full(args.n, 1.0 / args.n)
    h, rho = sphcore.smoothing_lengths(x, m, box=1.0, workers=args.workers)
    shape = (args.pixels, args.pixels)
    sigma = sphcore.project(
        x, rho, h, BOUNDS, shape, masses=m, densities=rho, method="pixel", box=1.0, workers=args.workers
    )
    centre_plane = ([0.0, 0.0, 0.5], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])  # origin, e1 = x, e2 = y
    plane = sphcore.slice(
        x, rho, h, *centre_plane, BOUNDS, shape, masses=m, densities=rho, box=1.0, workers=args.workers
    )
    pixel_area = 1.0 / (args.pixels * args.pixels)
    print(
        f"{args.n} particles, h from {h.min():.3g} to {h.max():.3g}; image mass "
        f"{sigma.sum() * pixel_area:.12f} (total 1); {time.perf_counter() - start:.1f} s"
    )

    figure = Figure(figsize=(9.0, 4.0), dpi=100, layout="constrained")
    left, right = figure.subplots(1, 2)
    sphcore.plot.image(sigma, BOUNDS, ax=left, label="column density Σ (mass / area)")
    left.set_title(f"column density along z, {args.n:,} particles", fontsize=10)
    sphcore.plot.image(plane, BOUNDS, ax=right, label="density ρ (mass / volume)")
    right.set_title("density in the plane z = 0.5", fontsize=10)
    suptitle = (
        f"Plummer sphere (a = {PLUMMER_A:g}) in a {BACKGROUND:.0%} uniform background, periodic "
        f"unit cube; M4, h = 1.2 (m/ρ)^(1/3) from {h.min():.2g} to {h.max():.2g}"
    )
    figure.suptitle(suptitle, fontsize=10)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(args.out, metadata={"Software": None})
    print(f"wrote {args.out} ({args.out.stat().st_size / 1024:.0f} KiB)")
    return args.out


if __name__ == "__main__":
    main()
