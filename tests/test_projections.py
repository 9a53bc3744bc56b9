"""Projections: ``sphcore.project``, the line-of-sight integral of a field through every pixel.

The references are independent of the compiled tables and of the pixel integration:

* the column of each particle from ``Kernel.column`` (itself checked against QUADPACK of the
  plain-NumPy kernel in test_kernels_column.py) summed in NumPy at the pixel centres: the pencil
  image to 1e-12 of its largest pixel;
* scipy's ``quad`` of ``interpolate`` along the line of sight, split where the line crosses the
  knots: the pencil image to 1e-9;
* a nested ``quad`` of the column over a pixel, split at every circle and tangent: the pixel image
  to 1e-10 of the particle's whole contribution (the quadrature's own accuracy);
* the sum of a particle's pixels, which is its whole ``V A`` (to 1e-12 of it) at any h;
* linearity, rotations, periodic images and weights, against sums formed here.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import integrate

import sphcore
from conftest import CASES, case_id

pytestmark = pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")

BOUNDS = [(0.0, 1.0), (0.0, 0.75)]
SHAPE = (20, 15)  # nx != ny: a transposed image cannot pass


def clustered(n, seed):
    """A dense clump (a third of the particles) in a uniform background, in [0, 1)^3, with h
    growing away from the clump as adaptive smoothing lengths do."""
    rng = np.random.default_rng(seed)
    clump = np.clip(0.4 + 0.05 * rng.standard_normal((n // 3, 3)), 0.0, 1.0 - 1e-9)
    x = np.concatenate([clump, rng.uniform(0.0, 1.0, (n - n // 3, 3))])
    h = 0.03 * (0.3 + 2.0 * np.linalg.norm(x - 0.4, axis=1))
    return x, h


def uniform(n, seed):
    x = np.random.default_rng(seed).uniform(0.0, 1.0, (n, 3))
    return x, 0.08


def centres(bounds, shape):
    (x0, x1), (y0, y1) = bounds
    xs = x0 + (np.arange(shape[0]) + 0.5) * (x1 - x0) / shape[0]
    ys = y0 + (np.arange(shape[1]) + 0.5) * (y1 - y0) / shape[1]
    return xs, ys


def brute_pencil(xy, h, coefficients, kernel, bounds, shape, weights=None):
    """sum_j c_j F_j(pixel centre) in NumPy, the column from Kernel.column; (ny, nx)."""
    xs, ys = centres(bounds, shape)
    k = sphcore.kernel(kernel) if isinstance(kernel, str) else kernel
    h = np.broadcast_to(np.asarray(h, dtype=float), (xy.shape[0],))
    gx, gy = np.meshgrid(xs, ys)  # (ny, nx)
    image = np.zeros(gx.shape)
    sums = np.zeros(gx.shape)
    for j in range(xy.shape[0]):
        s = np.hypot(gx - xy[j, 0], gy - xy[j, 1])
        column = k.column(s, np.full(s.shape, h[j]))
        image += coefficients[j] * column
        if weights is not None:
            sums += weights[j] * column
    if weights is not None:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(sums != 0, image / np.where(sums != 0, sums, 1.0), np.nan)
    return image


_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(40)
_TAU = 0.5 * (1.0 + _NODES)  # on [0, 1]


def _towards_both_ends(a, b):
    """Nodes and weights on [a, b]: each half by Gauss-Legendre in tau with y = end -+ L tau^2,
    which makes a one-sided power sqrt-like at either end smooth."""
    mid, half = 0.5 * (a + b), 0.5 * (b - a)
    y = np.concatenate([a + half * _TAU**2, b - half * _TAU**2])
    w = np.concatenate([_WEIGHTS * half * _TAU, _WEIGHTS * half * _TAU])  # 2 L tau dtau, dtau = dx / 2
    del mid
    return y, w


def pixel_reference(kernel, x0, x1, y0, y1, h):
    """The column of a particle at the origin integrated over [x0, x1] x [y0, y1]: adaptive quad
    along x of the integral along y, which is 40-point Gauss-Legendre on each piece between the
    points where the line crosses the kernel's circles (substituted towards both ends of each),
    in one vectorised call of Kernel.column; quad's pieces split where the outer integrand has
    kinks (the circles' tangents and where the pixel's top and bottom cross them)."""
    radius = kernel.radius * h
    circles = sorted({q * h for q in kernel._engine_kernel().knots if q > 0} | {radius})

    def inner(x):
        lo, hi = max(y0, -radius), min(y1, radius)
        if lo >= hi:
            return 0.0
        cuts = {lo, hi}
        for q in circles:
            if q > abs(x):
                t = math.sqrt(q * q - x * x)
                cuts |= {c for c in (-t, t) if lo < c < hi}
        # Graded towards y = 0, where the line passes closest to the centre (a peaked kernel's
        # width there is its own, far below the support's).
        for k in range(14):
            cuts |= {c for c in (-radius * 0.5**k, radius * 0.5**k) if lo < c < hi}
        if lo < 0.0 < hi:
            cuts.add(0.0)
        edges = sorted(cuts)
        parts = [_towards_both_ends(a, b) for a, b in zip(edges[:-1], edges[1:])]
        y = np.concatenate([p[0] for p in parts])
        w = np.concatenate([p[1] for p in parts])
        s = np.hypot(x, y)
        return float(np.dot(w, kernel.column(s, np.full(s.shape, h))))

    cuts = {x0, x1, 0.0}
    for q in circles:
        cuts |= {-q, q}
        for y in (y0, y1):
            if q > abs(y):
                t = math.sqrt(q * q - y * y)
                cuts |= {-t, t}
    edges = sorted(c for c in cuts if x0 <= c <= x1)
    return sum(
        integrate.quad(inner, a, b, epsabs=1e-15, epsrel=1e-12, limit=200)[0]
        for a, b in zip(edges[:-1], edges[1:])
    )


# -- one particle -----------------------------------------------------------------------------------


@pytest.mark.parametrize("h_over_pixel", (0.01, 0.1, 0.7, 3.0, 30.0))
@pytest.mark.parametrize("case", CASES, ids=[case_id(c) for c in CASES])
def test_pixel_image_of_one_particle_sums_to_its_mass(case, h_over_pixel):
    """At any h beside the pixel, the pixel image times the pixel area is the particle's V A."""
    name, params = case
    k = sphcore.kernel(name, **params)
    pixel = 0.01
    h = h_over_pixel * pixel
    reach = k.radius * h
    count = math.ceil(2 * reach / pixel) + 3
    rng = np.random.default_rng(len(name) + int(h_over_pixel * 10))
    centre = rng.uniform(0.3, 0.7, 3) * pixel + np.array([reach + pixel, reach + pixel, 0.0])
    bounds = [(0.0, count * pixel), (0.0, count * pixel)]
    volume, value = 0.37, 2.5
    image = sphcore.project(centre[None, :], [value], h, bounds, (count, count), volumes=volume, kernel=k)
    total = image.sum() * pixel * pixel
    assert total == pytest.approx(volume * value, rel=1e-12, abs=0)
    # At the rim of the support a pixel's share is a difference of edge fluxes, each accurate to
    # ~1e-12 of the particle: it may fall below 0 by that much, never more.
    assert np.all(image >= -1e-11 * volume * value / pixel**2)


# The parameter-free kernels and the paper's at their default widths: the narrowest widths make
# the reference quadrature itself slow (their pixels are checked by the sums above).
NESTED = [
    c for c in CASES if not c[1] or c[1] in ({"eps": 0.1}, {"eps": 0.3}, {"alpha": 0.3, "squared": False})
]


@pytest.mark.parametrize("case", NESTED, ids=[case_id(c) for c in NESTED])
def test_pixel_image_matches_nested_quadrature(case):
    """Pixels cut by the support, the knots' circles and the centre, against nested quadrature."""
    name, params = case
    k = sphcore.kernel(name, **params)
    rng = np.random.default_rng(7)
    worst = 0.0
    for h in (0.31, 1.3):
        px, py = rng.uniform(0.0, 1.0, 2)
        image = sphcore.project([[px, py, 0.4]], [1.0], h, [(0, 4), (0, 3)], (4, 3), volumes=1.0, kernel=k)
        for i, j in ((0, 0), (1, 0), (1, 1)):
            expected = pixel_reference(k, i - px, i + 1 - px, j - py, j + 1 - py, h)
            worst = max(worst, abs(image[j, i] - expected))
    assert worst <= 1e-10  # of the particle's whole contribution, 1


@pytest.mark.parametrize("case", CASES[::3], ids=[case_id(c) for c in CASES[::3]])
def test_pencil_image_is_interpolate_integrated_along_the_line_of_sight(case):
    name, params = case
    k = sphcore.kernel(name, **params)
    h = 0.35
    particle = np.array([[0.43, 0.38, 0.51]])
    interp = sphcore.Interpolator(particle, h, kernel=k)
    bounds, shape = [(0.0, 1.0), (0.0, 1.0)], (5, 4)
    image = sphcore.project(particle, [1.7], h, bounds, shape, volumes=0.8, kernel=k, method="pencil")
    xs, ys = centres(bounds, shape)
    radius = k.radius * h
    circles = sorted({q * h for q in k._engine_kernel().knots if q > 0} | {radius})
    for j in (0, 1, 3):
        for i in (1, 2, 4):
            s2 = (xs[i] - 0.43) ** 2 + (ys[j] - 0.38) ** 2
            cuts = sorted(
                {0.51}
                | {0.51 + sign * math.sqrt(q * q - s2) for q in circles if q * q > s2 for sign in (-1, 1)}
            )
            if len(cuts) == 1:
                assert image[j, i] == 0.0
                continue

            def along(z, x=xs[i], y=ys[j]):
                return float(interp.interpolate([1.7], [[x, y, z]], volumes=0.8)[0])

            expected = sum(
                integrate.quad(along, a, b, epsabs=1e-15, epsrel=1e-12, limit=200)[0]
                for a, b in zip(cuts[:-1], cuts[1:])
            )
            assert image[j, i] == pytest.approx(expected, rel=1e-9, abs=1e-12 * image.max())


# -- particle sets ----------------------------------------------------------------------------------


SETS = {"uniform": uniform, "clustered": clustered}


@pytest.mark.parametrize("kernel", ("m4", "wendland_c4", "lorentzian"))
@pytest.mark.parametrize("kind", sorted(SETS))
def test_pencil_image_of_a_set_matches_the_brute_force_sum(kind, kernel):
    x, h = SETS[kind](300, 11)
    values = 1.0 + np.sin(3 * x[:, 0])
    volumes = np.random.default_rng(2).uniform(0.5, 1.5, 300) / 300
    image = sphcore.project(
        x, values, h, BOUNDS, SHAPE, volumes=volumes, kernel=kernel, method="pencil", workers=2
    )
    expected = brute_pencil(x[:, :2], h, volumes * values, kernel, BOUNDS, SHAPE)
    assert image.shape == (SHAPE[1], SHAPE[0])
    np.testing.assert_allclose(image, expected, rtol=0, atol=1e-12 * np.abs(expected).max())


@pytest.mark.parametrize("method", ("pixel", "pencil"))
@pytest.mark.parametrize("kind", sorted(SETS))
def test_image_of_a_set_is_the_sum_of_its_particles_images(kind, method):
    """The rows, runs and lists of particles add each particle where its own image puts it."""
    x, h = SETS[kind](40, 5)
    h = np.broadcast_to(h, (40,))
    values = np.random.default_rng(1).uniform(0.5, 2.0, 40)
    image = sphcore.project(x, values, h, BOUNDS, SHAPE, volumes=0.02, method=method)
    parts = sum(
        sphcore.project(x[j : j + 1], values[j : j + 1], h[j], BOUNDS, SHAPE, volumes=0.02, method=method)
        for j in range(40)
    )
    np.testing.assert_allclose(image, parts, rtol=1e-13, atol=1e-14 * np.abs(parts).max())


@pytest.mark.parametrize("kind", sorted(SETS))
def test_pixel_image_is_the_limit_of_supersampled_pencils(kind):
    """The pixel average against the mean of 8 x 8 pencils per pixel: they differ by the midpoint
    rule's O((pixel / 8h)^2)."""
    x, h = SETS[kind](200, 3)
    h = 3.0 * np.asarray(h)  # particles wider than a pixel, where 8 x 8 pencils converge
    image = sphcore.project(x, np.ones(200), h, BOUNDS, SHAPE, volumes=1 / 200)
    fine = sphcore.project(
        x, np.ones(200), h, BOUNDS, (SHAPE[0] * 8, SHAPE[1] * 8), volumes=1 / 200, method="pencil"
    )
    mean = fine.reshape(SHAPE[1], 8, SHAPE[0], 8).mean(axis=(1, 3))
    np.testing.assert_allclose(image, mean, rtol=0, atol=2e-3 * mean.max())


def test_pixel_image_keeps_every_particle_however_small():
    """Particles far smaller than a pixel: the pixel image holds all their mass, the pencil image
    (sampling the centres) holds some of it, by chance."""
    x = np.random.default_rng(4).uniform(0.1, 0.9, (500, 3))
    pixel = sphcore.project(x, np.ones(500), 1e-4, [(0, 1), (0, 1)], (64, 64), volumes=1.0)
    pencil = sphcore.project(x, np.ones(500), 1e-4, [(0, 1), (0, 1)], (64, 64), volumes=1.0, method="pencil")
    area = (1 / 64) ** 2
    assert pixel.sum() * area == pytest.approx(500.0, rel=1e-12)
    assert pencil.sum() * area < 1.0


def test_rotation_by_a_permutation_is_the_projection_along_that_axis():
    x, h = clustered(200, 8)
    values = x[:, 0] + 2 * x[:, 1] - x[:, 2]
    for axis, (ix, iy) in sphcore._projections.IMAGE_AXES.items():
        matrix = np.zeros((3, 3))
        matrix[0, ix] = matrix[1, iy] = matrix[2, axis] = 1.0
        along = sphcore.project(x, values, h, BOUNDS, SHAPE, volumes=0.01, axis=axis)
        rotated = sphcore.project(x, values, h, BOUNDS, SHAPE, volumes=0.01, rotation=matrix)
        np.testing.assert_array_equal(rotated, along)
        expected = brute_pencil(x[:, [ix, iy]], h, 0.01 * values, "m4", BOUNDS, SHAPE)
        pencil = sphcore.project(x, values, h, BOUNDS, SHAPE, volumes=0.01, axis=axis, method="pencil")
        np.testing.assert_allclose(pencil, expected, rtol=0, atol=1e-12 * np.abs(expected).max())


def test_a_random_rotation_projects_the_rotated_positions():
    q, r = np.linalg.qr(np.random.default_rng(9).standard_normal((3, 3)))
    rotation = q * np.sign(np.diag(r))
    if np.linalg.det(rotation) < 0:
        rotation[:, 0] *= -1
    x, h = clustered(150, 2)
    seen = x @ rotation.T
    bounds = [(-1.0, 1.5), (-1.0, 1.2)]
    image = sphcore.project(
        x, np.ones(150), h, bounds, SHAPE, volumes=0.01, rotation=rotation, method="pencil"
    )
    expected = brute_pencil(seen[:, :2], h, np.full(150, 0.01), "m4", bounds, SHAPE)
    np.testing.assert_allclose(image, expected, rtol=0, atol=1e-12 * expected.max())


@pytest.mark.parametrize("method", ("pixel", "pencil"))
def test_periodic_box_repeats_the_particles_across_the_image(method):
    x = np.array([[0.02, 0.97, 0.5], [0.5, 0.01, 0.2], [0.99, 0.5, 0.7]])
    h = 0.05
    bounds = [(-0.5, 1.5), (0.0, 1.0)]  # wider than the box along x: two periods of images
    periodic = sphcore.project(x, [1.0, 2.0, 3.0], h, bounds, (40, 20), volumes=0.1, box=1.0, method=method)
    copies = np.concatenate([x + [dx, dy, 0.0] for dx in (-2, -1, 0, 1, 2) for dy in (-1, 0, 1)])
    open_ = sphcore.project(
        copies, np.tile([1.0, 2.0, 3.0], 15), h, bounds, (40, 20), volumes=0.1, method=method
    )
    np.testing.assert_allclose(periodic, open_, rtol=1e-13, atol=1e-13 * open_.max())


def test_weighted_projection_is_the_weighted_mean_along_the_line_of_sight():
    x, h = clustered(200, 6)
    temperature = 1.0 + x[:, 2]
    rho = np.random.default_rng(3).uniform(1.0, 3.0, 200)
    m = rho * 0.005
    image = sphcore.project(
        x, temperature, h, BOUNDS, SHAPE, masses=m, densities=rho, weights=rho, method="pencil"
    )
    volumes = m / rho
    numerator = brute_pencil(x[:, :2], h, volumes * rho * temperature, "m4", BOUNDS, SHAPE)
    denominator = brute_pencil(x[:, :2], h, volumes * rho, "m4", BOUNDS, SHAPE)
    np.testing.assert_array_equal(np.isnan(image), denominator == 0)
    ok = denominator > 0
    # The mean times its weight is the weighted sum, to the sums' accuracy (1e-12 of the
    # largest); where the weights are large the mean itself is that accurate relatively.
    np.testing.assert_allclose(
        image[ok] * denominator[ok], numerator[ok], rtol=0, atol=1e-12 * numerator.max()
    )
    strong = denominator > 1e-3 * denominator.max()
    np.testing.assert_allclose(image[strong], numerator[strong] / denominator[strong], rtol=1e-12)
    # A constant field's weighted mean is that constant wherever a particle reaches.
    flat = sphcore.project(x, np.full(200, 4.0), h, BOUNDS, SHAPE, masses=m, densities=rho, weights=rho)
    assert np.allclose(flat[~np.isnan(flat)], 4.0, rtol=1e-13)


def test_weighted_pixels_that_no_particle_reaches_are_nan():
    image = sphcore.project(
        [[0.1, 0.1, 0.0]], [1.0], 0.02, [(0, 1), (0, 1)], (5, 5), volumes=1.0, weights=1.0
    )
    assert np.isnan(image[4, 4]) and image[0, 0] == pytest.approx(1.0)


@pytest.mark.parametrize("method", ("pixel", "pencil"))
@pytest.mark.parametrize("h", (0.1, np.zeros(0)))
def test_no_particles_make_an_empty_image(method, h):
    empty = np.zeros(0)
    image = sphcore.project(np.zeros((0, 3)), empty, h, BOUNDS, (6, 4), volumes=empty, method=method)
    assert image.shape == (4, 6) and not image.any()


def test_several_fields_are_projected_together():
    x, h = clustered(120, 4)
    fields = np.stack([np.ones(120), x[:, 0], x[:, 1] ** 2], axis=1)
    both = sphcore.project(x, fields, h, BOUNDS, SHAPE, volumes=0.01)
    assert both.shape == (SHAPE[1], SHAPE[0], 3)
    for f in range(3):
        one = sphcore.project(x, fields[:, f], h, BOUNDS, SHAPE, volumes=0.01)
        np.testing.assert_allclose(both[..., f], one, rtol=1e-15, atol=0)


@pytest.mark.parametrize("method", ("pixel", "pencil"))
def test_images_are_identical_on_any_number_of_workers(method):
    x, h = clustered(3000, 12)
    one = sphcore.project(x, x[:, 0], h, BOUNDS, (64, 48), volumes=1e-3, method=method, workers=1)
    for workers in (2, -1):
        np.testing.assert_array_equal(
            sphcore.project(x, x[:, 0], h, BOUNDS, (64, 48), volumes=1e-3, method=method, workers=workers),
            one,
        )


def test_units_do_not_matter():
    """Lengths in other units scale the image by the length unit (values times length)."""
    x, h = clustered(100, 1)
    image = sphcore.project(x, np.ones(100), h, BOUNDS, SHAPE, volumes=1e-2)
    scale = 2.0**-40
    tiny = sphcore.project(
        x * scale, np.ones(100), h * scale, np.array(BOUNDS) * scale, SHAPE, volumes=1e-2 * scale**3
    )
    np.testing.assert_allclose(tiny, image * scale, rtol=1e-13, atol=1e-13 * image.max() * scale)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(1, 6),
    seed=st.integers(0, 2**32 - 1),
    nx=st.integers(1, 9),
    ny=st.integers(1, 9),
    h=st.floats(0.01, 0.6),
)
def test_random_small_problems_match_the_brute_force_sum(n, seed, nx, ny, h):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-0.2, 1.2, (n, 3))
    values = rng.uniform(-1.0, 1.0, n)
    hs = h * rng.uniform(0.5, 2.0, n)
    bounds = [(0.0, 1.0), (-0.1, 0.8)]
    pencil = sphcore.project(x, values, hs, bounds, (nx, ny), volumes=0.1, method="pencil")
    expected = brute_pencil(x[:, :2], hs, 0.1 * values, "m4", bounds, (nx, ny))
    # The column is tabulated to 1e-14 of its central value: the scale is each particle's peak.
    peak = float(np.sum(0.1 * np.abs(values) * sphcore.kernel("m4").column(np.zeros(n), hs)))
    np.testing.assert_allclose(pencil, expected, rtol=0, atol=1e-12 * peak)
    pixel = sphcore.project(x, values, hs, bounds, (nx, ny), volumes=0.1)
    inside = (
        (x[:, 0] - 2 * hs >= 0)
        & (x[:, 0] + 2 * hs <= 1)
        & (x[:, 1] - 2 * hs >= -0.1)
        & (x[:, 1] + 2 * hs <= 0.8)
    )
    if inside.all():
        area = (1.0 / nx) * (0.9 / ny)
        assert pixel.sum() * area == pytest.approx(0.1 * values.sum(), abs=1e-12 * 0.1 * np.abs(values).sum())


# -- bad input --------------------------------------------------------------------------------------


X = np.random.default_rng(0).uniform(0, 1, (10, 3))


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"bounds": [(1.0, 0.0), (0.0, 1.0)]}, ValueError, "bounds"),
        ({"bounds": [(0.0, 0.0), (0.0, 1.0)]}, ValueError, "bounds"),
        ({"bounds": [(0.0, 1.0)]}, ValueError, "bounds"),
        ({"shape": (0, 4)}, ValueError, "shape"),
        ({"shape": (4,)}, ValueError, "shape"),
        ({"shape": (4.0, 4)}, TypeError, "shape"),
        ({"shape": (10**7, 10**7)}, ValueError, "memory"),
        ({"rotation": [[1, 0, 0], [0, 1, 0], [0, 0.5, 1]]}, ValueError, "orthonormal"),
        ({"rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}, ValueError, "reflection"),
        ({"rotation": np.eye(2)}, ValueError, "3 x 3"),
        ({"rotation": np.eye(3), "axis": 0}, ValueError, "not both"),
        ({"axis": 3}, ValueError, "axis"),
        ({"axis": "z"}, TypeError, "axis"),
        ({"method": "exact"}, ValueError, "method"),
        ({"volumes": -1.0}, ValueError, "volumes"),
        ({"volumes": None, "masses": 0.0, "densities": 1.0}, ValueError, "masses"),
        ({"volumes": None, "masses": 1.0}, ValueError, "densities"),
        ({"volumes": 1.0, "masses": 1.0, "densities": 1.0}, ValueError, "not both"),
        ({"weights": -1.0}, ValueError, "weights"),
        ({"weights": np.ones(3)}, ValueError, "weights"),
        ({"h": 0.0}, ValueError, "h"),
        ({"h": np.ones(3)}, ValueError, "h"),
        ({"values": np.ones(9)}, ValueError, "values"),
        ({"values": np.full(10, np.nan)}, ValueError, "values"),
        ({"positions": X[:, :2]}, ValueError, "3-D"),
        ({"positions": np.where(X > 0.5, np.inf, X)}, ValueError, "positions"),
        (
            {"box": 1.0, "rotation": np.array([[0.6, -0.8, 0], [0.8, 0.6, 0], [0, 0, 1.0]])},
            ValueError,
            "permutation",
        ),
        ({"box": 0.5}, ValueError, "positions"),
        ({"workers": 0}, ValueError, "workers"),
        ({"kernel": "no_such_kernel"}, ValueError, "no_such_kernel"),
    ],
)
def test_bad_input_is_refused_naming_the_argument(kwargs, error, match):
    arguments = {"positions": X, "values": np.ones(10), "h": 0.1, "bounds": [(0, 1), (0, 1)], "shape": (8, 8)}
    options = {"volumes": 0.1}
    for key, value in kwargs.items():
        (arguments if key in arguments else options)[key] = value
    with pytest.raises(error, match=re.escape(match) if match != "3 x 3" else "3 x 3"):
        sphcore.project(
            arguments["positions"],
            arguments["values"],
            arguments["h"],
            arguments["bounds"],
            arguments["shape"],
            **options,
        )


def test_inputs_are_not_changed():
    x = X.copy()
    values = np.ones(10)
    sphcore.project(x, values, 0.1, [(0, 1), (0, 1)], (8, 8), volumes=0.1, rotation=np.eye(3))
    np.testing.assert_array_equal(x, X)
    np.testing.assert_array_equal(values, np.ones(10))
