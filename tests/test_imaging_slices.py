"""Slices and lines: ``sphcore.slice`` and ``sphcore.line`` (and the Interpolator's methods) are
``interpolate`` at the points ``slice_points`` and ``line_points`` make, and those points are
where the docstrings put them.

Three kinds of check, so that none passes by construction:

* equality with ``interpolate`` at the functions' own points: the same computation, so exact
  (``assert_array_equal``);
* the points against the documented formula, formed here coordinate by coordinate with Python
  floats in another order of operations: equal to a few units of rounding of the largest term;
* the values against the brute-force sums of ``interp_reference`` at points formed here, and
  against fields whose values are known (linear fields under the linear correction): to the
  1e-12 of the reference tests, far above what moving a point by a few ulps changes.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import interp_reference as ref
import sphcore

RTOL = 1e-12
EPS = np.finfo(float).eps


# -- particle sets ----------------------------------------------------------------------------------


def uniform(n, dim, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(0.0, 1.0, (n, dim))


def clustered(n, dim, seed):
    """A dense clump (a third of the particles, spread ~0.05) in a uniform background, inside [0, 1)."""
    rng = np.random.default_rng(seed)
    clump = np.clip(0.4 + 0.05 * rng.standard_normal((n // 3, dim)), 0.0, 1.0 - 1e-9)
    return np.concatenate([clump, rng.uniform(0.0, 1.0, (n - n // 3, dim))])


PARTICLES = {"uniform": uniform, "clustered": clustered}
H0 = {1: 0.02, 2: 0.06, 3: 0.12}


def smoothing(kind, x):
    """One h for all, or h per particle growing with the distance to the clump's centre (so the
    clump's particles have the smaller h, as adaptive smoothing lengths give)."""
    h0 = H0[x.shape[1]]
    if kind == "one":
        return h0
    return h0 * (0.5 + 2.0 * np.linalg.norm(x - 0.4, axis=1) / math.sqrt(x.shape[1]))


def fields(x):
    """Two smooth fields, shape (N, 2), periodic on the unit box so that periodic sums stay smooth."""
    return np.stack(
        [np.sin(2 * np.pi * x[:, 0]) + np.cos(2 * np.pi * x[:, -1]), 1.0 + np.cos(2 * np.pi * x.sum(axis=1))],
        axis=1,
    )


def random_rotation(seed):
    """A random proper rotation (QR of a Gaussian matrix with the signs fixed)."""
    q, r = np.linalg.qr(np.random.default_rng(seed).standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


PLANES = {
    # origin, e1, e2, extent, shape (nu, nv): nu != nv, so a transposed layout cannot pass
    "axis": ([0.0, 0.0, 0.55], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [(0.0, 1.0), (0.0, 1.0)], (11, 7)),
    "rotated": (
        [0.5, 0.45, 0.5],
        random_rotation(3)[:, 0],
        random_rotation(3)[:, 1],
        [(-0.6, 0.6), (-0.5, 0.7)],
        (9, 6),
    ),
}


def plane(kind):
    origin, e1, e2, extent, shape = PLANES[kind]
    return dict(origin=origin, e1=e1, e2=e2, extent=extent, shape=shape)


def documented_pixel_centres(origin, e1, e2, extent, shape):
    """origin + u_i e1 + v_j e2 at [j, i], u_i = u0 + (i + 1/2) (u1 - u0) / nu, one by one."""
    (u0, u1), (v0, v1) = extent
    nu, nv = shape
    out = np.empty((nv, nu, 3))
    for j in range(nv):
        v = v0 + (j + 0.5) * (v1 - v0) / nv
        for i in range(nu):
            u = u0 + (i + 0.5) * (u1 - u0) / nu
            out[j, i] = [float(origin[d]) + u * float(e1[d]) + v * float(e2[d]) for d in range(3)]
    return out


def rounding_scale(origin, extent):
    """The largest term of a coordinate: |origin| + |u| + |v| at most."""
    return float(np.max(np.abs(origin)) + np.max(np.abs(extent[0])) + np.max(np.abs(extent[1])))


# -- slices equal interpolate at their points --------------------------------------------------------


@pytest.mark.parametrize("plane_kind", ["axis", "rotated"])
@pytest.mark.parametrize("particles", ["uniform", "clustered"])
@pytest.mark.parametrize("h_kind", ["one", "per_particle"])
@pytest.mark.parametrize("box", [None, 1.0])
def test_slice_equals_interpolate_at_its_points(plane_kind, particles, h_kind, box):
    x = PARTICLES[particles](1500, 3, seed=11)
    h = smoothing(h_kind, x)
    values = fields(x)
    volumes = np.full(len(x), 1.0 / len(x))
    spec = plane(plane_kind)
    nu, nv = spec["shape"]
    points = sphcore.slice_points(**spec)
    assert points.shape == (nv * nu, 3)
    for column in (values[:, 0], values):
        image = sphcore.slice(x, column, h, **spec, volumes=volumes, box=box)
        expected = sphcore.interpolate(x, column, h, points, volumes=volumes, box=box)
        assert image.shape == (nv, nu) + column.shape[1:]
        np.testing.assert_array_equal(image, expected.reshape(image.shape))
        # Not an image of zeros that would pass any comparison: the plane crosses the particles.
        assert np.count_nonzero(image) > image.size // 2


@pytest.mark.parametrize("plane_kind", ["axis", "rotated"])
@pytest.mark.parametrize("particles", ["uniform", "clustered"])
@pytest.mark.parametrize("h_kind", ["one", "per_particle"])
@pytest.mark.parametrize("box", [None, 1.0])
def test_slice_equals_brute_force_sums_at_the_documented_pixels(plane_kind, particles, h_kind, box):
    x = PARTICLES[particles](600, 3, seed=5)
    h = smoothing(h_kind, x)
    values = fields(x)
    volumes = np.random.default_rng(1).uniform(0.5, 1.5, len(x)) / len(x)
    spec = plane(plane_kind)
    at = documented_pixel_centres(**spec).reshape(-1, 3)
    boxes = None if box is None else [box] * 3
    for normalize in (False, True):
        image = sphcore.slice(x, values, h, **spec, volumes=volumes, box=box, normalize=normalize)
        expected = ref.summation(x, values, h, at, volumes=volumes, box=boxes, normalize=normalize)[0]
        expected = expected.reshape(image.shape)
        finite = np.isfinite(expected)
        np.testing.assert_array_equal(np.isfinite(image), finite)
        scale = np.max(np.abs(expected[finite]))
        np.testing.assert_allclose(image[finite], expected[finite], rtol=RTOL, atol=RTOL * scale)


def test_slice_with_gather_and_symmetric_smoothing_and_h_query_per_pixel():
    x = clustered(1200, 3, seed=2)
    h = smoothing("per_particle", x)
    values = fields(x)[:, 0]
    volumes = np.full(len(x), 1.0 / len(x))
    spec = plane("rotated")
    nu, nv = spec["shape"]
    points = sphcore.slice_points(**spec)
    hq = 0.1 + 0.05 * np.random.default_rng(4).uniform(size=nv * nu)
    for mode in ("gather", "symmetric"):
        expected = sphcore.interpolate(x, values, h, points, volumes=volumes, h_mode=mode, h_query=hq)
        flat = sphcore.slice(x, values, h, **spec, volumes=volumes, h_mode=mode, h_query=hq)
        shaped = sphcore.slice(x, values, h, **spec, volumes=volumes, h_mode=mode, h_query=hq.reshape(nv, nu))
        np.testing.assert_array_equal(flat, expected.reshape(nv, nu))
        np.testing.assert_array_equal(shaped, flat)
        reference = ref.summation(x, values, h, points, volumes=volumes, h_mode=mode, h_query=hq)[0][:, 0]
        np.testing.assert_allclose(
            flat.reshape(-1), reference, rtol=RTOL, atol=RTOL * np.max(np.abs(reference))
        )


def test_slice_options_pass_through_corrections_and_diagnostics():
    x = uniform(1500, 3, seed=8)
    values = fields(x)
    masses = np.full(len(x), 1.0 / len(x))
    rho = sphcore.density(x, masses, 0.12, box=1.0)
    spec = plane("rotated")
    nu, nv = spec["shape"]
    points = sphcore.slice_points(**spec)
    common = dict(masses=masses, densities=rho, box=1.0, kernel="wendland_c4", workers=2)
    image, diag = sphcore.slice(x, values, 0.12, **spec, correction="linear", diagnostics=True, **common)
    expected, expected_diag = sphcore.interpolate(
        x, values, 0.12, points, correction="linear", diagnostics=True, **common
    )
    np.testing.assert_array_equal(image, expected.reshape(nv, nu, 2))
    # The diagnostics stay over the flattened image, in its row-major order (as to_grid's).
    for name in ("neighbours", "kernel_sum", "condition"):
        np.testing.assert_array_equal(getattr(diag, name), getattr(expected_diag, name))
        assert getattr(diag, name).shape == (nv * nu,)
    assert np.all(np.isfinite(diag.condition))
    # Each column of a multi-column image is that field's own image.
    for f in range(2):
        alone = sphcore.slice(x, values[:, f], 0.12, **spec, correction="linear", **common)
        np.testing.assert_allclose(image[..., f], alone, rtol=1e-13, atol=1e-13 * np.max(np.abs(alone)))


# -- where the pixels are -----------------------------------------------------------------------------


@pytest.mark.parametrize("plane_kind", ["axis", "rotated"])
def test_slice_points_are_the_documented_pixel_centres(plane_kind):
    spec = plane(plane_kind)
    nu, nv = spec["shape"]
    got = sphcore.slice_points(**spec).reshape(nv, nu, 3)
    expected = documented_pixel_centres(**spec)
    # Formed in another order of operations ((i + 1/2) (u1 - u0) / nu against (i + 1/2) times the
    # rounded step, and then the three terms summed): each term differs by an ulp or two of
    # itself, so the sums differ by a few ulps of the largest term.
    scale = rounding_scale(spec["origin"], spec["extent"])
    np.testing.assert_allclose(got, expected, rtol=0.0, atol=8 * EPS * scale)


def test_axis_aligned_pixels_are_grid_points_exactly():
    # On e1 = x, e2 = y through the plane z = z0 the pixel centres are grid_points' cell centres,
    # bit for bit (u * 1 + v * 0 is exact): a slice is a grid's layer, transposed into image order.
    extent, shape, z0 = [(0.1, 0.9), (-0.2, 1.3)], (5, 3), 0.37
    points = sphcore.slice_points([0.0, 0.0, z0], [1, 0, 0], [0, 1, 0], extent, shape)
    grid = sphcore.grid_points(extent, shape).reshape(5, 3, 2)  # [i, j] in axis order
    image = points.reshape(3, 5, 3)  # [j, i] in image order
    np.testing.assert_array_equal(image[..., 0], grid[..., 0].T)
    np.testing.assert_array_equal(image[..., 1], grid[..., 1].T)
    np.testing.assert_array_equal(image[..., 2], np.full((3, 5), z0))


def test_slice_agrees_with_the_gathered_grid_layer():
    # to_grid (gathering, with one h) at the grid layer z = z_k is the same sums at the same points.
    x = uniform(2000, 3, seed=21)
    values = fields(x)[:, 0]
    volumes = np.full(len(x), 1.0 / len(x))
    bounds, shape = [(0, 1)] * 3, (8, 6, 5)
    grid = sphcore.to_grid(x, values, 0.12, bounds, shape, volumes=volumes, box=1.0, method="gather")
    z2 = (2 + 0.5) / 5
    image = sphcore.slice(
        x, values, 0.12, [0, 0, z2], [1, 0, 0], [0, 1, 0], bounds[:2], (8, 6), volumes=volumes, box=1.0
    )
    np.testing.assert_allclose(image, grid[:, :, 2].T, rtol=RTOL, atol=RTOL * np.max(np.abs(grid)))


def test_image_layout_shows_e1_to_the_right_and_e2_up():
    # A linear field under the linear correction is exact, so the image *is* the coordinates:
    # columns (axis 1) run along e1 and rows (axis 0) along e2, as imshow(origin="lower") draws.
    side = (np.arange(12) + 0.5) / 12
    x = np.stack(np.meshgrid(side, side, side, indexing="ij"), axis=-1).reshape(-1, 3)
    volumes = np.full(len(x), 1.0 / len(x))
    e1, e2 = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])  # u along z, v along x
    extent, shape = [(0.2, 0.8), (0.3, 0.7)], (6, 4)
    (u0, u1), (v0, v1) = extent
    u = u0 + (np.arange(6) + 0.5) * (u1 - u0) / 6
    v = v0 + (np.arange(4) + 0.5) * (v1 - v0) / 4
    values = np.stack([x[:, 2], x[:, 0], x[:, 1]], axis=1)  # z (= u), x (= v), y (= the origin's)
    image = sphcore.slice(
        x, values, 0.15, [0.0, 0.45, 0.0], e1, e2, extent, shape, volumes=volumes, correction="linear"
    )
    assert image.shape == (4, 6, 3)
    np.testing.assert_allclose(image[..., 0], np.broadcast_to(u[None, :], (4, 6)), atol=1e-12)
    np.testing.assert_allclose(image[..., 1], np.broadcast_to(v[:, None], (4, 6)), atol=1e-12)
    np.testing.assert_allclose(image[..., 2], 0.45, atol=1e-12)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31),
    nu=st.integers(1, 7),
    nv=st.integers(1, 7),
    lo=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    width=st.tuples(st.floats(1e-3, 3), st.floats(1e-3, 3)),
)
def test_random_planes_pixels_and_values(seed, nu, nv, lo, width):
    rng = np.random.default_rng(seed)
    rotation = random_rotation(seed)
    origin = rng.uniform(-1.0, 2.0, 3)
    extent = [(lo[0], lo[0] + width[0]), (lo[1], lo[1] + width[1])]
    spec = dict(origin=origin, e1=rotation[:, 0], e2=rotation[:, 1], extent=extent, shape=(nu, nv))
    points = sphcore.slice_points(**spec)
    expected_points = documented_pixel_centres(**spec)
    scale = rounding_scale(origin, extent)
    np.testing.assert_allclose(points.reshape(nv, nu, 3), expected_points, rtol=0.0, atol=8 * EPS * scale)
    x = rng.uniform(0.0, 1.0, (200, 3))
    values = rng.normal(size=200)
    volumes = rng.uniform(0.5, 1.5, 200) / 200
    box = [1.0] * 3 if rng.random() < 0.5 else None
    image = sphcore.slice(x, values, 0.2, **spec, volumes=volumes, box=box)
    assert image.shape == (nv, nu)
    expected = ref.summation(x, values, 0.2, expected_points.reshape(-1, 3), volumes=volumes, box=box)[0]
    np.testing.assert_allclose(
        image.reshape(-1), expected[:, 0], rtol=RTOL, atol=RTOL * max(np.max(np.abs(expected)), 1e-300)
    )


# -- lines ----------------------------------------------------------------------------------------------

SEGMENTS = {
    1: ([0.05], [0.9]),
    2: ([0.1, 0.85], [0.95, 0.2]),
    3: ([0.05, 0.1, 0.2], [0.9, 0.8, 0.75]),
}


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("particles", ["uniform", "clustered"])
@pytest.mark.parametrize("h_kind", ["one", "per_particle"])
@pytest.mark.parametrize("box", [None, 1.0])
def test_line_equals_interpolate_and_brute_force_on_the_segment(dim, particles, h_kind, box):
    x = PARTICLES[particles](500, dim, seed=dim)
    h = smoothing(h_kind, x)
    values = fields(x)
    volumes = np.full(len(x), 1.0 / len(x))
    start, end = SEGMENTS[dim]
    n = 37
    points = sphcore.line_points(start, end, n)
    assert points.shape == (n, dim)
    for column in (values[:, 0], values):
        profile = sphcore.line(x, column, h, start, end, n, volumes=volumes, box=box)
        assert profile.shape == (n,) + column.shape[1:]
        np.testing.assert_array_equal(
            profile, sphcore.interpolate(x, column, h, points, volumes=volumes, box=box)
        )
        assert np.count_nonzero(profile) > n // 2
    # Against the sums by brute force at the documented points, formed here one by one.
    at = np.array([[start[d] + (k + 0.5) * (end[d] - start[d]) / n for d in range(dim)] for k in range(n)])
    boxes = None if box is None else [box] * dim
    expected = ref.summation(x, values, h, at, volumes=volumes, box=boxes)[0]
    np.testing.assert_allclose(profile, expected, rtol=RTOL, atol=RTOL * np.max(np.abs(expected)))


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_line_points_are_the_centres_of_equal_pieces(dim):
    start, end = SEGMENTS[dim]
    for n in (1, 2, 7, 100):
        got = sphcore.line_points(start, end, n)
        expected = np.array(
            [[start[d] + (k + 0.5) / n * (end[d] - start[d]) for d in range(dim)] for k in range(n)]
        )
        np.testing.assert_allclose(got, expected, rtol=0.0, atol=4 * EPS)  # coordinates of size ~1
        # Equal pieces: every step is (end - start) / n, and the ends are half a step outside.
        step = (np.asarray(end) - np.asarray(start)) / n
        np.testing.assert_allclose(np.diff(got, axis=0), np.broadcast_to(step, (n - 1, dim)), atol=4 * EPS)
        np.testing.assert_allclose(got[0] - start, step / 2, atol=4 * EPS)
        np.testing.assert_allclose(end - got[-1], step / 2, atol=4 * EPS)
    np.testing.assert_allclose(sphcore.line_points(start, end, 1)[0], (np.add(start, end)) / 2, atol=4 * EPS)


def test_a_line_along_a_grid_axis_meets_the_grid_points_exactly():
    bounds, shape = [(0.0, 1.0), (0.0, 2.0), (-1.0, 1.0)], (16, 4, 6)
    grid = sphcore.grid_points(bounds, shape).reshape(16, 4, 6, 3)
    # The row of cells at iy = 1, iz = 4, across the grid's x bounds:
    y, z = grid[0, 1, 4, 1], grid[0, 1, 4, 2]
    points = sphcore.line_points([0.0, y, z], [1.0, y, z], 16)
    np.testing.assert_array_equal(points, grid[:, 1, 4, :])


def test_a_linear_field_gives_the_exact_profile_with_the_linear_correction():
    rng = np.random.default_rng(9)
    x = rng.uniform(0.0, 1.0, (3000, 2))
    volumes = np.full(len(x), 1.0 / len(x))
    A = 2.0 * x[:, 0] - 3.0 * x[:, 1] + 0.5
    start, end, n = np.array([0.1, 0.9]), np.array([0.8, 0.15]), 25
    profile = sphcore.line(x, A, 0.05, start, end, n, volumes=volumes, correction="linear")
    t = (np.arange(n) + 0.5) / n
    exact = 2.0 * (start[0] + t * (end[0] - start[0])) - 3.0 * (start[1] + t * (end[1] - start[1])) + 0.5
    np.testing.assert_allclose(profile, exact, atol=1e-10)
    # Reversed ends give the profile reversed (the points are the same up to rounding).
    back = sphcore.line(x, A, 0.05, end, start, n, volumes=volumes, correction="linear")
    np.testing.assert_allclose(back, profile[::-1], atol=1e-10)


def test_a_line_longer_than_the_period_repeats():
    x = uniform(400, 1, seed=3)
    values = np.sin(2 * np.pi * x[:, 0]) + 2
    volumes = np.full(len(x), 1.0 / len(x))
    profile = sphcore.line(x, values, 0.02, [0.0], [2.0], 16, volumes=volumes, box=1.0)
    # Points k and k + 8 are one period apart; wrapped into the box they differ by rounding only.
    np.testing.assert_allclose(profile[8:], profile[:8], rtol=1e-12)
    assert np.ptp(profile) > 0.5  # a real profile, not a constant


def test_line_options_pass_through():
    x = clustered(800, 3, seed=6)
    h = smoothing("per_particle", x)
    values = fields(x)
    masses = np.full(len(x), 1.0 / len(x))
    rho = sphcore.density(x, masses, h)
    start, end, n = SEGMENTS[3][0], SEGMENTS[3][1], 20
    points = sphcore.line_points(start, end, n)
    hq = np.full(n, 0.1)
    common = dict(masses=masses, densities=rho, h_mode="symmetric", h_query=hq, kernel="m5")
    got, diag = sphcore.line(x, values, h, start, end, n, normalize=True, diagnostics=True, **common)
    expected, expected_diag = sphcore.interpolate(
        x, values, h, points, normalize=True, diagnostics=True, **common
    )
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(diag.neighbours, expected_diag.neighbours)
    np.testing.assert_array_equal(diag.kernel_sum, expected_diag.kernel_sum)


# -- the Interpolator's methods ----------------------------------------------------------------------


@pytest.mark.parametrize("h_kind", ["one", "per_particle"])
def test_interpolator_methods_equal_the_functions(h_kind):
    x = clustered(1500, 3, seed=12)
    h = smoothing(h_kind, x)
    values = fields(x)
    volumes = np.full(len(x), 1.0 / len(x))
    interp = sphcore.Interpolator(x, h, kernel="wendland_c2", box=1.0, workers=2)
    common = dict(kernel="wendland_c2", box=1.0)
    for kind in ("axis", "rotated"):  # two images on one binning
        spec = plane(kind)
        np.testing.assert_array_equal(
            interp.slice(values, *spec.values(), volumes=volumes),
            sphcore.slice(x, values, h, **spec, volumes=volumes, **common),
        )
    start, end = SEGMENTS[3]
    np.testing.assert_array_equal(
        interp.line(values[:, 1], start, end, 50, volumes=volumes, normalize=True),
        sphcore.line(x, values[:, 1], h, start, end, 50, volumes=volumes, normalize=True, **common),
    )
    for dim in (1, 2):
        low = sphcore.Interpolator(x[:, :dim], H0[dim], box=1.0)
        start, end = SEGMENTS[dim]
        np.testing.assert_array_equal(
            low.line(values[:, 0], start, end, 9, volumes=volumes),
            sphcore.line(x[:, :dim], values[:, 0], H0[dim], start, end, 9, volumes=volumes, box=1.0),
        )


def test_exported():
    for name in ("slice", "line", "slice_points", "line_points"):
        assert name in sphcore.__all__
        assert callable(getattr(sphcore, name))
    assert callable(sphcore.Interpolator.slice) and callable(sphcore.Interpolator.line)


# -- bad input -----------------------------------------------------------------------------------------

N = 30
X3 = uniform(N, 3, seed=0)
A3 = np.ones(N)
V3 = np.full(N, 1.0 / N)
GOOD_SLICE = dict(
    origin=[0.5, 0.5, 0.5], e1=[1.0, 0.0, 0.0], e2=[0.0, 1.0, 0.0], extent=[(0, 1), (0, 1)], shape=(4, 3)
)
GOOD_LINE = dict(start=[0.1, 0.2, 0.3], end=[0.9, 0.8, 0.7], n=5)
TILTED = [math.cos(0.3), math.sin(0.3), 0.0]
HUGE = 2**40  # (HUGE, HUGE) is 2**80 pixels: no machine holds them


SLICE_ARGUMENTS = ("origin", "e1", "e2", "extent", "shape")
LINE_ARGUMENTS = ("start", "end", "n")


def positional(a, names):
    """The arguments `names` taken out of the dict `a`, in order; the rest stay as keywords."""
    return [a.pop(name) for name in names]


def call_slice(**changes):
    a = {"positions": X3, "values": A3, "h": 0.3, **GOOD_SLICE, "volumes": V3, **changes}
    return sphcore.slice(*positional(a, ("positions", "values", "h", *SLICE_ARGUMENTS)), **a)


def method_slice(**changes):
    a = {"values": A3, **GOOD_SLICE, "volumes": V3, **changes}
    return sphcore.Interpolator(X3, 0.3).slice(*positional(a, ("values", *SLICE_ARGUMENTS)), **a)


def call_slice_points(**changes):
    return sphcore.slice_points(**{**GOOD_SLICE, **changes})


def call_line(**changes):
    a = {"positions": X3, "values": A3, "h": 0.3, **GOOD_LINE, "volumes": V3, **changes}
    return sphcore.line(*positional(a, ("positions", "values", "h", *LINE_ARGUMENTS)), **a)


def method_line(**changes):
    a = {"values": A3, **GOOD_LINE, "volumes": V3, **changes}
    return sphcore.Interpolator(X3, 0.3).line(*positional(a, ("values", *LINE_ARGUMENTS)), **a)


def call_line_points(**changes):
    return sphcore.line_points(**{**GOOD_LINE, **changes})


SLICES = [call_slice, method_slice, call_slice_points]
LINES = [call_line, method_line, call_line_points]

# (argument, bad value, exception, functions, text the message must also echo)
BAD = [
    ("origin", [0.5, 0.5], ValueError, SLICES, "got shape (2,): [0.5, 0.5]"),
    ("origin", [0.5, 0.5, 0.5, 0.5], ValueError, SLICES, "got shape (4,)"),
    ("origin", [[0.5, 0.5, 0.5]], ValueError, SLICES, "got shape (1, 3)"),
    ("origin", 0.5, ValueError, SLICES, "got shape ()"),
    ("origin", [0.5, np.nan, 0.5], ValueError, SLICES, "nan at index 1"),
    ("origin", [0.5, 0.5, np.inf], ValueError, SLICES, "inf at index 2"),
    ("origin", "centre", TypeError, SLICES, "'centre'"),
    ("origin", [True, False, True], TypeError, SLICES, "bool"),
    ("e1", [2.0, 0.0, 0.0], ValueError, SLICES, "[2.0, 0.0, 0.0] of length 2.0"),
    ("e1", [1.0 + 1e-9, 0.0, 0.0], ValueError, SLICES, "unit vector"),
    ("e1", [0.0, 0.0, 0.0], ValueError, SLICES, "of length 0.0"),
    ("e1", [1e200, 0.0, 0.0], ValueError, SLICES, "of length 1e+200"),
    ("e1", [np.nan, 0.0, 0.0], ValueError, SLICES, "nan at index 0"),
    ("e1", [1.0, 0.0], ValueError, SLICES, "got shape (2,)"),
    ("e1", TILTED, ValueError, SLICES, "must be orthogonal"),  # e1 . e2 = sin 0.3
    ("e1", [0.0, -1.0, 0.0], ValueError, SLICES, "parallel"),  # e1 = -e2
    ("e2", [0.0, 0.5, 0.0], ValueError, SLICES, "[0.0, 0.5, 0.0] of length 0.5"),
    ("e2", [1e-9, 1.0, 0.0], ValueError, SLICES, "e1 . e2 = 1e-09"),  # unit to 5e-19, not orthogonal
    ("e2", [1.0, 0.0, 0.0], ValueError, SLICES, "parallel vectors [1.0, 0.0, 0.0] and [1.0, 0.0, 0.0]"),
    ("e2", [-3.0, 0.0, 0.0], ValueError, SLICES, "parallel"),  # parallel is named before the length
    ("e2", [0.0, 1.0, 0.0, 0.0], ValueError, SLICES, "got shape (4,)"),
    ("e2", "up", TypeError, SLICES, "'up'"),
    ("extent", [(1, 0), (0, 1)], ValueError, SLICES, "[[1.0, 0.0], [0.0, 1.0]]"),
    ("extent", [(0, 1), (0.5, 0.5)], ValueError, SLICES, "lo < hi"),
    ("extent", [(0, np.nan), (0, 1)], ValueError, SLICES, "finite"),
    ("extent", [(0, 1), (-np.inf, 1)], ValueError, SLICES, "finite"),
    ("extent", [(0, 1)], ValueError, SLICES, "got (1, 2)"),
    ("extent", [(0, 1)] * 3, ValueError, SLICES, "got (3, 2)"),
    ("extent", [(0, 1, 2), (0, 1, 2)], ValueError, SLICES, "got (2, 3)"),
    ("extent", "square", TypeError, SLICES, "'square'"),
    ("shape", (0, 3), ValueError, SLICES, "got 0 for axis 0"),
    ("shape", (4, -2), ValueError, SLICES, "got -2 for axis 1"),
    ("shape", (4.0, 3), TypeError, SLICES, "got 4.0 for axis 0"),
    ("shape", (4, True), TypeError, SLICES, "got True for axis 1"),
    ("shape", (4,), ValueError, SLICES, "got (4,)"),
    ("shape", (4, 3, 2), ValueError, SLICES, "got (4, 3, 2)"),
    ("shape", 16, TypeError, SLICES, "int 16"),
    ("shape", (HUGE, HUGE), ValueError, SLICES, "would need"),
    (
        "values",
        np.ones(N - 1),
        ValueError,
        [call_slice, method_slice, call_line, method_line],
        f"got ({N - 1},)",
    ),
    (
        "values",
        np.ones((N, 2, 2)),
        ValueError,
        [call_slice, method_slice, call_line, method_line],
        "(30, 2, 2)",
    ),
    ("values", np.where(np.arange(N) == 4, np.nan, 1.0), ValueError, [call_slice, call_line], "at index 4"),
    ("positions", X3[:, :2], ValueError, [call_slice], "D = 2"),
    ("positions", X3[:, :1], ValueError, [call_slice], "D = 1"),
    ("h_query", np.full(5, 0.1), ValueError, [call_slice, call_line], "h_mode='scatter'"),
    ("normalize", "yes", TypeError, [call_slice, call_line], "'yes'"),
    ("correction", "quadratic", ValueError, [call_slice, call_line], "'quadratic'"),
    ("workers", 0, ValueError, [call_slice, call_line], "got 0"),
    ("start", [0.1, 0.2], ValueError, [call_line, method_line], "got shape (2,): [0.1, 0.2]"),
    ("start", [0.1, 0.2, 0.3, 0.4], ValueError, LINES, "got shape (4,)"),
    ("start", [[0.1, 0.2, 0.3]], ValueError, LINES, "(1, 3)"),
    ("start", [0.1, np.nan, 0.3], ValueError, LINES, "nan at index 1"),
    ("start", [0.1, 0.2, -np.inf], ValueError, LINES, "-inf at index 2"),
    ("start", "here", TypeError, LINES, "'here'"),
    ("start", [0.9, 0.8, 0.7], ValueError, LINES, "got both [0.9, 0.8, 0.7]"),  # = end
    ("end", [0.9, 0.8], ValueError, LINES, "got shape (2,): [0.9, 0.8]"),
    ("end", [0.9, 0.8, np.inf], ValueError, LINES, "inf at index 2"),
    ("end", [0.1, 0.2, 0.3], ValueError, LINES, "must differ"),  # = start
    ("end", None, TypeError, LINES, "dtype object"),
    ("n", 0, ValueError, LINES, "got 0"),
    ("n", -3, ValueError, LINES, "got -3"),
    ("n", 5.0, TypeError, LINES, "float 5.0"),
    ("n", True, TypeError, LINES, "bool True"),
    ("n", "5", TypeError, LINES, "str '5'"),
    ("n", None, TypeError, LINES, "NoneType"),
    ("n", 2**62, ValueError, LINES, f"`n` {2**62} has"),
]
ROWS = [
    pytest.param(function, argument, value, error, echo, id=f"{function.__name__}-{argument}-{k}")
    for k, (argument, value, error, functions, echo) in enumerate(BAD)
    for function in functions
]


@pytest.mark.parametrize("function, argument, value, error, echo", ROWS)
def test_bad_input(function, argument, value, error, echo):
    with pytest.raises(error) as caught:
        function(**{argument: value})
    message = str(caught.value)
    assert f"`{argument}`" in message, message
    assert echo in message, message


def test_the_tolerance_of_orthonormality_is_1e_10():
    # Within 1e-10 passes (vectors typed to ten digits, or made by rotations), beyond it fails.
    inside = [1.0 + 5e-11, 0.0, 0.0]
    assert call_slice_points(e1=inside).shape == (12, 3)
    with pytest.raises(ValueError, match="`e1` must be a unit vector"):
        call_slice_points(e1=[1.0 + 2e-10, 0.0, 0.0])
    tilt = 5e-11
    assert call_slice_points(e1=[math.cos(tilt), math.sin(tilt), 0.0]).shape == (12, 3)
    with pytest.raises(ValueError, match="`e1` and `e2` must be orthogonal"):
        call_slice_points(e1=[math.cos(2e-10), math.sin(2e-10), 0.0])
    # A rotation built in floating point is orthonormal to rounding, and passes.
    rotation = random_rotation(17)
    assert call_slice_points(e1=rotation[:, 0], e2=rotation[:, 1]).shape == (12, 3)


def test_unknown_keywords_are_refused():
    with pytest.raises(TypeError, match="normalise"):
        call_slice(normalise=True)
    with pytest.raises(TypeError, match="normalise"):
        call_line(normalise=True)


def test_absurd_sizes_are_refused_before_allocating():
    # A MemoryError (or a long wait) would mean the arrays were attempted; the size check comes
    # first and names the argument.
    with pytest.raises(ValueError, match=re.escape(f"`shape` ({HUGE}, 3) has")):
        call_slice(shape=(HUGE, 3))
    with pytest.raises(ValueError, match=re.escape(f"`n` {2**45} has")):
        call_line(n=2**45)
    with pytest.raises(ValueError, match=re.escape(f"`n` {2**45} has")):
        call_line_points(n=2**45)


def test_overflowing_points_are_refused():
    with pytest.raises(ValueError, match="`origin`.*`extent`"):
        call_slice_points(origin=[1.7e308, 0, 0], extent=[(0, 1.7e308), (0, 1)], shape=(2, 2))
    with pytest.raises(ValueError, match="`start`.*`end`"):
        call_line_points(start=[-1.7e308, 0, 0], end=[1.7e308, 0, 0])


def test_the_table_covers_every_function():
    for function in SLICES + LINES:
        assert sum(row.values[0] is function for row in ROWS) >= 15, function.__name__
