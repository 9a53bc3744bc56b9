"""Consistency properties of the interpolator, and its API behaviours (shapes, dtypes, empty
inputs, Interpolator reuse, to_grid)."""

from __future__ import annotations

import numpy as np
import pytest

import interp_reference as ref
import sphcore


def disordered(dim, n, seed):
    """Strongly disordered particles: a jittered lattice with holes and clumps, volumes from a
    summation density (so they are not uniform)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 1.0, (n, dim)) ** rng.uniform(1.0, 2.0, dim)  # clumped towards 0
    h = 1.3 * (1.0 / n) ** (1.0 / dim) * (2.0 if dim == 1 else 1.5)
    rho = sphcore.density(x, 1.0 / n, h)
    return rng, x, h, (1.0 / n) / rho


def linear_field(x, seed=0):
    rng = np.random.default_rng(seed)
    a = rng.normal()
    b = rng.normal(size=x.shape[1])
    return a + x @ b, a, b


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_linear_correction_reproduces_linear_fields(dim):
    rng, x, h, volumes = disordered(dim, {1: 60, 2: 500, 3: 2000}[dim], seed=dim)
    f, a, b = linear_field(x, seed=dim)
    # Interior points, points near the free boundary, and the corners.
    at = np.concatenate(
        [rng.uniform(0.0, 1.0, (200, dim)), rng.uniform(-0.02, 0.02, (20, dim)), np.ones((1, dim))]
    )
    values, diag = sphcore.interpolate(x, f, h, at, volumes=volumes, correction="linear", diagnostics=True)
    grads = sphcore.gradient(x, f, h, at, volumes=volumes, correction="linear")
    ok = diag.condition <= 1e10
    assert ok.mean() > 0.9
    exact = a + at @ b
    scale = np.abs(exact).max() + np.abs(b).max()
    np.testing.assert_allclose(
        values[ok], exact[ok], rtol=0, atol=1e-12 * scale * np.maximum(1.0, diag.condition[ok].max() / 1e3)
    )
    np.testing.assert_allclose(grads[ok], np.broadcast_to(b, grads[ok].shape), rtol=0, atol=1e-10 * scale)
    # Far from any particle: no neighbour, a defined result (NaN) and an infinite condition number.
    far, far_diag = sphcore.interpolate(
        x, f, h, np.full((1, dim), 5.0), volumes=volumes, correction="linear", diagnostics=True
    )
    assert np.isnan(far).all() and far_diag.neighbours[0] == 0 and np.isinf(far_diag.condition[0])


@pytest.mark.parametrize("dim", [2, 3])
def test_bonet_lok_gives_exact_gradients_of_linear_fields(dim):
    rng, x, h, volumes = disordered(dim, {2: 500, 3: 2000}[dim], seed=10 + dim)
    f, _, b = linear_field(x, seed=dim)
    at = np.concatenate([rng.uniform(0.0, 1.0, (200, dim)), rng.uniform(-0.02, 0.02, (20, dim))])
    grads, diag = sphcore.gradient(x, f, h, at, volumes=volumes, correction="bonet_lok", diagnostics=True)
    ok = diag.condition <= 1e10
    assert ok.mean() > 0.9
    np.testing.assert_allclose(
        grads[ok], np.broadcast_to(b, grads[ok].shape), rtol=0, atol=1e-10 * np.abs(b).max()
    )
    # The uncorrected gradient is visibly wrong on such particles (the test can fail).
    plain = sphcore.gradient(x, f, h, at, volumes=volumes)
    assert np.abs(plain - b).max() > 1e-2


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_shepard_reproduces_constants(dim):
    rng, x, h, volumes = disordered(dim, {1: 60, 2: 400, 3: 1500}[dim], seed=20 + dim)
    at = rng.uniform(-0.05, 1.05, (100, dim))
    c = 3.25
    values = sphcore.interpolate(x, np.full(x.shape[0], c), h, at, volumes=volumes, normalize=True)
    grads = sphcore.gradient(x, np.full(x.shape[0], c), h, at, volumes=volumes, normalize=True)
    np.testing.assert_allclose(values, c, rtol=1e-14)
    np.testing.assert_allclose(grads, 0.0, atol=1e-12 * c / h)


def test_ill_conditioned_correction_falls_back_to_shepard():
    # Particles on a line in 2D: the moment matrix is singular for every point.
    t = np.linspace(0.0, 1.0, 50)
    x = np.stack([t, np.full_like(t, 0.5)], axis=1)
    f = 1.0 + 2.0 * x[:, 0]
    at = np.array([[0.5, 0.5], [0.3, 0.52]])
    got, diag = sphcore.interpolate(x, f, 0.05, at, volumes=0.02, correction="linear", diagnostics=True)
    shepard = sphcore.interpolate(x, f, 0.05, at, volumes=0.02, normalize=True)
    assert np.all(diag.condition > 1e10)
    np.testing.assert_allclose(got, shepard, rtol=1e-14)
    g = sphcore.gradient(x, f, 0.05, at, volumes=0.02, correction="bonet_lok", max_condition=1e6)
    np.testing.assert_allclose(g, sphcore.gradient(x, f, 0.05, at, volumes=0.02, normalize=True), rtol=1e-14)


def test_no_neighbours_defined_results():
    x = np.zeros((3, 2))
    at = np.array([[10.0, 10.0]])
    f = np.ones(3)
    assert sphcore.interpolate(x, f, 0.1, at, volumes=1.0)[0] == 0.0
    assert np.isnan(sphcore.interpolate(x, f, 0.1, at, volumes=1.0, normalize=True)[0])
    assert np.all(np.isnan(sphcore.gradient(x, f, 0.1, at, volumes=1.0, correction="bonet_lok")))
    assert sphcore.density(x, 1.0, 0.1, at=at)[0] == 0.0


def test_density_includes_self_and_matches_kernel():
    x = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    rho = sphcore.density(x, [2.0, 3.0], 0.5)
    k = sphcore.kernel("m4")
    np.testing.assert_allclose(rho, [2.0 * k.W(0.0, 0.5, 3), 3.0 * k.W(0.0, 0.5, 3)], rtol=1e-15)


def test_density_of_uniform_lattice_is_one():
    n = 20
    g = (np.arange(n) + 0.5) / n
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    rho = sphcore.density(x, 1.0 / n**3, 1.2 / n, box=1.0)
    np.testing.assert_allclose(rho, 1.0, rtol=2e-3)
    assert np.ptp(rho) < 1e-12  # every particle sees the same periodic lattice


@pytest.mark.parametrize("dim", [2, 3])
def test_divergence_and_curl_of_linear_vector_fields(dim):
    rng, x, h, volumes = disordered(dim, {2: 500, 3: 2000}[dim], seed=30 + dim)
    B = rng.normal(size=(dim, dim))
    c = rng.normal(size=dim)
    v = x @ B.T + c  # v_k = B_kl x_l + c_k, so dv_k/dx_l = B_kl
    at = rng.uniform(0.2, 0.8, (50, dim))
    div = sphcore.divergence(x, v, h, at, volumes=volumes, correction="linear")
    np.testing.assert_allclose(div, np.trace(B), atol=1e-10)
    rot = sphcore.curl(x, v, h, at, volumes=volumes, correction="linear")
    if dim == 2:
        np.testing.assert_allclose(rot, B[1, 0] - B[0, 1], atol=1e-10)
    else:
        expected = [B[2, 1] - B[1, 2], B[0, 2] - B[2, 0], B[1, 0] - B[0, 1]]
        np.testing.assert_allclose(rot, np.broadcast_to(expected, rot.shape), atol=1e-10)
    # The uncorrected divergence is the trace of the uncorrected gradient.
    plain = sphcore.gradient(x, v, h, at, volumes=volumes)
    np.testing.assert_array_equal(
        sphcore.divergence(x, v, h, at, volumes=volumes), np.trace(plain, axis1=1, axis2=2)
    )


def test_grid_points_layout():
    bounds = [(0.0, 1.0), (0.1, 0.9), (0.0, 0.5)]
    points = sphcore.grid_points(bounds, (6, 5, 4))
    assert points.shape == (120, 3)
    # Cell (i, j, k) = (2, 3, 1) is row (2 * 5 + 3) * 4 + 1 (C order, the last axis fastest).
    np.testing.assert_allclose(
        points[(2 * 5 + 3) * 4 + 1], [2.5 / 6, 0.1 + 3.5 * 0.8 / 5, 1.5 * 0.5 / 4], rtol=1e-15
    )


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("fields", [1, 2])
@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("normalize", [False, True])
def test_to_grid_scatter_and_gather_agree_with_interpolate(dim, fields, periodic, normalize):
    rng = np.random.default_rng(5 + dim)
    n = {1: 60, 2: 400, 3: 800}[dim]
    x = rng.uniform(0.0, 1.0, (n, dim))
    f = np.stack([np.sin(2 * np.pi * x[:, 0]), x[:, -1] + 1.0], axis=1)[:, :fields]
    f = f[:, 0] if fields == 1 else f
    h = {1: 0.03, 2: 0.06, 3: 0.1}[dim] * rng.uniform(0.8, 1.2, n)
    # The grid reaches beyond the particles (and, periodic, beyond the box).
    bounds = [(-0.2, 1.1), (0.1, 0.9), (0.0, 0.5)][:dim]
    shape = (13, 7, 5)[:dim]
    box = 1.0 if periodic else None
    options = dict(volumes=1.0 / n, normalize=normalize, box=box)
    expected = sphcore.interpolate(x, f, h, sphcore.grid_points(bounds, shape), **options)
    expected = expected.reshape(shape + expected.shape[1:])
    for method in ("scatter", "gather", "auto"):
        grid = sphcore.to_grid(x, f, h, bounds, shape, method=method, **options)
        assert grid.shape == shape + ((fields,) if fields > 1 else ())
        finite = np.isfinite(expected)
        np.testing.assert_array_equal(np.isfinite(grid), finite)
        np.testing.assert_allclose(
            grid[finite], expected[finite], rtol=1e-12, atol=1e-13 * np.abs(expected[finite]).max()
        )
    # Brute force, to be sure both are right.
    ref_values = ref.summation(
        x,
        f,
        h,
        sphcore.grid_points(bounds, shape),
        volumes=1.0 / n,
        box=[1.0] * dim if periodic else None,
        normalize=normalize,
    )[0]
    ref_values = ref_values[:, 0] if fields == 1 else ref_values
    finite = np.isfinite(ref_values)
    np.testing.assert_allclose(
        grid.reshape(ref_values.shape)[finite],
        ref_values[finite],
        rtol=1e-12,
        atol=1e-13 * np.abs(ref_values[finite]).max(),
    )


def test_to_grid_method_choice():
    x = np.random.default_rng(3).uniform(0.0, 1.0, (100, 2))
    grid = sphcore.to_grid(x, np.ones(100), 0.1, [(0, 1), (0, 1)], (4, 4), volumes=0.01, correction="linear")
    assert grid.shape == (4, 4)  # a correction is only available by gathering; auto does that
    with pytest.raises(ValueError, match="method='scatter' needs h_mode='scatter' and no `correction`"):
        sphcore.to_grid(
            x,
            np.ones(100),
            0.1,
            [(0, 1), (0, 1)],
            (4, 4),
            volumes=0.01,
            correction="linear",
            method="scatter",
        )
    with pytest.raises(ValueError, match="`method` must be one of 'auto', 'scatter', 'gather', got 'splat'"):
        sphcore.to_grid(x, np.ones(100), 0.1, [(0, 1), (0, 1)], (4, 4), volumes=0.01, method="splat")


def clustered(dim, n, seed):
    """A Gaussian clump (h ~ density^(-1/D), a spread of about 10) in a uniform background."""
    rng = np.random.default_rng(seed)
    core = n * 3 // 4
    x = np.concatenate([0.5 + 0.06 * rng.standard_normal((core, dim)), rng.uniform(0, 1, (n - core, dim))])
    x = np.mod(x, 1.0)
    r2 = np.sum((x - 0.5) ** 2, axis=1)
    h = 2.0 * n ** (-1 / dim) * np.clip(np.exp(r2 / (2 * dim * 0.06**2)), 0.1, 1.0)
    return x, h


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("kernel", ["m4", "lorentzian", "wendland_c4", "gaussian"])
@pytest.mark.parametrize("normalize", [False, True])
def test_to_grid_float32_is_within_1e_5_of_float64(dim, kernel, normalize):
    n = {1: 200, 2: 1500, 3: 4000}[dim]
    x, h = clustered(dim, n, seed=40 + dim)
    # Positive fields, away from zero: the sums are well conditioned (see to_grid's Notes).
    f = np.stack([1.0 + x[:, 0] ** 2, 3.0 - x[:, -1]], axis=1)
    bounds = [(0.0, 1.0)] * dim
    shape = (96, 40, 24)[:dim]
    options = dict(kernel=kernel, volumes=1.0 / n, normalize=normalize, box=1.0)
    wide = sphcore.to_grid(x, f, h, bounds, shape, **options)
    single = sphcore.to_grid(x, f, h, bounds, shape, dtype=np.float32, **options)
    assert single.dtype == np.float32 and single.shape == wide.shape
    np.testing.assert_array_equal(np.isnan(single), np.isnan(wide))
    big = np.abs(wide) > 1e-3 * np.nanmax(np.abs(wide))
    assert big.sum() > wide.size // 10
    np.testing.assert_allclose(single[big], wide[big], rtol=1e-5, atol=0)
    # Threads do not change a float32 grid either.
    again = sphcore.to_grid(x, f, h, bounds, shape, dtype="float32", workers=2, **options)
    np.testing.assert_array_equal(again, single)


def test_to_grid_float32_far_from_the_origin_and_with_one_h():
    # Distances are taken in float64, so a grid far from the origin keeps single precision
    # relative to h; one h for all particles scatters too (gathering is float64 only).
    x, h = clustered(2, 1500, seed=7)
    f = 1.0 + x[:, 0]
    for offset, hh in ((1.0e4, h), (0.0, 0.03)):
        bounds = [(offset - 0.1, offset + 1.1), (offset, offset + 1.0)]
        wide = sphcore.to_grid(x + offset, f, hh, bounds, (60, 50), volumes=1 / 1500)
        single = sphcore.to_grid(x + offset, f, hh, bounds, (60, 50), volumes=1 / 1500, dtype=np.float32)
        big = wide > 1e-3 * wide.max()
        assert big.sum() > 500
        np.testing.assert_allclose(single[big], wide[big], rtol=1e-5, atol=0)


def test_to_grid_float32_bad_requests():
    x = np.random.default_rng(3).uniform(0.0, 1.0, (100, 2))
    args = (x, np.ones(100), 0.1, [(0, 1), (0, 1)], (4, 4))
    with pytest.raises(ValueError, match="`dtype` must be float64 or float32, got float16"):
        sphcore.to_grid(*args, volumes=0.01, dtype=np.float16)
    with pytest.raises(TypeError, match="`dtype` must be float64 or float32, got str 'banana'"):
        sphcore.to_grid(*args, volumes=0.01, dtype="banana")
    for options in (dict(method="gather"), dict(correction="linear"), dict(h_mode="gather")):
        with pytest.raises(ValueError, match="dtype=float32 is computed by scattering"):
            sphcore.to_grid(*args, volumes=0.01, dtype=np.float32, **options)
    with pytest.raises(ValueError, match="exceed float32's range"):
        sphcore.to_grid(x, np.full(100, 1e300), 0.1, [(0, 1), (0, 1)], (4, 4), volumes=0.01, dtype=np.float32)


def test_interpolator_reuse_matches_functions():
    rng = np.random.default_rng(6)
    x = rng.uniform(0.0, 1.0, (500, 2))
    h = 0.05 * rng.uniform(0.8, 1.2, 500)
    f = np.sin(3 * x[:, 0])
    at = rng.uniform(0.0, 1.0, (70, 2))
    interp = sphcore.Interpolator(x, h, kernel="wendland_c4", box=[1.0, None])
    assert (interp.n, interp.dim) == (500, 2)
    m = np.full(500, 1 / 500)
    rho = interp.density(m)
    np.testing.assert_array_equal(rho, sphcore.density(x, m, h, kernel="wendland_c4", box=[1.0, None]))
    for _ in range(2):  # repeated calls on the same structure give the same answers
        np.testing.assert_array_equal(
            interp.interpolate(f, at, masses=m, densities=rho),
            sphcore.interpolate(x, f, h, at, kernel="wendland_c4", box=[1.0, None], masses=m, densities=rho),
        )
        np.testing.assert_array_equal(
            interp.gradient(f, at, masses=m, densities=rho, correction="linear"),
            sphcore.gradient(
                x,
                f,
                h,
                at,
                kernel="wendland_c4",
                box=[1.0, None],
                masses=m,
                densities=rho,
                correction="linear",
            ),
        )
    # at=None means at the particles.
    np.testing.assert_array_equal(
        interp.interpolate(f, volumes=m / rho), interp.interpolate(f, x, volumes=m / rho)
    )


def test_shapes_of_results():
    rng = np.random.default_rng(7)
    x = rng.uniform(0.0, 1.0, (100, 3))
    at = rng.uniform(0.0, 1.0, (7, 3))
    assert sphcore.interpolate(x, np.ones(100), 0.2, at, volumes=0.01).shape == (7,)
    assert sphcore.interpolate(x, np.ones((100, 4)), 0.2, at, volumes=0.01).shape == (7, 4)
    assert sphcore.gradient(x, np.ones(100), 0.2, at, volumes=0.01).shape == (7, 3)
    assert sphcore.gradient(x, np.ones((100, 4)), 0.2, at, volumes=0.01).shape == (7, 4, 3)
    assert sphcore.density(x, 0.01, 0.2).shape == (100,)
    # Several fields at once equal the fields one by one.
    F = rng.normal(size=(100, 3))
    together = sphcore.gradient(x, F, 0.2, at, volumes=0.01, correction="linear")
    for k in range(3):
        np.testing.assert_array_equal(
            together[:, k], sphcore.gradient(x, F[:, k], 0.2, at, volumes=0.01, correction="linear")
        )


def test_empty_queries_and_empty_particles():
    x = np.random.default_rng(8).uniform(0.0, 1.0, (50, 2))
    assert sphcore.interpolate(x, np.ones(50), 0.1, np.empty((0, 2)), volumes=0.02).shape == (0,)
    assert sphcore.gradient(x, np.ones((50, 2)), 0.1, np.empty((0, 2)), volumes=0.02).shape == (0, 2, 2)
    none = np.empty((0, 2))
    at = np.array([[0.5, 0.5], [0.1, 0.2]])
    np.testing.assert_array_equal(
        sphcore.interpolate(none, np.empty(0), 0.1, at, volumes=np.empty(0)), [0.0, 0.0]
    )
    assert np.isnan(
        sphcore.interpolate(none, np.empty(0), 0.1, at, volumes=np.empty(0), normalize=True)
    ).all()
    np.testing.assert_array_equal(
        sphcore.gradient(none, np.empty(0), 0.1, at, volumes=np.empty(0)), np.zeros((2, 2))
    )
    assert sphcore.density(none, np.empty(0), 0.1).shape == (0,)


def test_float32_noncontiguous_and_big_endian_inputs():
    rng = np.random.default_rng(9)
    x = rng.uniform(0.0, 1.0, (300, 3)).astype(np.float32).astype(np.float64)
    f = rng.normal(size=300).astype(np.float32).astype(np.float64)
    at = rng.uniform(0.0, 1.0, (20, 3)).astype(np.float32).astype(np.float64)
    expected = sphcore.interpolate(x, f, 0.15, at, volumes=1 / 300)
    variants = [
        (x.astype(np.float32), f.astype(np.float32), at.astype(np.float32)),
        (np.asfortranarray(x), np.repeat(f, 2)[::2], np.asfortranarray(at)),
        (x.astype(">f8"), f.astype(">f8"), at.astype(">f8")),
        (np.repeat(x, 2, axis=1)[:, ::2], f, at[::-1][::-1]),
    ]
    for xv, fv, av in variants:
        got = sphcore.interpolate(xv, fv, 0.15, av, volumes=1 / 300)
        assert got.dtype == np.float64
        np.testing.assert_array_equal(got, expected)


def test_periodic_images_and_translation_invariance():
    rng = np.random.default_rng(10)
    x = rng.uniform(0.0, 1.0, (400, 2))
    f = np.cos(2 * np.pi * x[:, 0]) * np.sin(2 * np.pi * x[:, 1])
    at = rng.uniform(0.0, 1.0, (30, 2))
    base = sphcore.interpolate(x, f, 0.08, at, volumes=1 / 400, box=1.0)
    # A query point and its periodic images give the same sum; so does shifting everything.
    for shift in ([1.0, 0.0], [-2.0, 3.0]):
        np.testing.assert_allclose(
            sphcore.interpolate(x, f, 0.08, at + shift, volumes=1 / 400, box=1.0),
            base,
            rtol=1e-12,
            atol=1e-13,
        )
    shifted = (x + [0.3, 0.55]) % 1.0
    np.testing.assert_allclose(
        sphcore.interpolate(shifted, f, 0.08, (at + [0.3, 0.55]) % 1.0, volumes=1 / 400, box=1.0),
        base,
        rtol=1e-11,
        atol=1e-12,
    )
    # Near the edge the open box loses the neighbours the periodic one wraps in.
    edge = np.array([[0.01, 0.5]])
    assert (
        sphcore.interpolate(x, np.ones(400), 0.08, edge, volumes=1 / 400)[0]
        < 0.8 * sphcore.interpolate(x, np.ones(400), 0.08, edge, volumes=1 / 400, box=1.0)[0]
    )


def test_box_exactly_twice_the_support_is_allowed():
    x = (np.arange(8)[:, None] + 0.5) / 8.0
    f = np.sin(2 * np.pi * x[:, 0])
    at = np.array([[0.1], [0.77]])
    got = sphcore.interpolate(x, f, 0.25, at, volumes=1 / 8, box=1.0)  # support 0.5 = L / 2
    expected = ref.summation(x, f, 0.25, at, volumes=1 / 8, box=[1.0])[0][:, 0]
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("kernel", ["m4", "lorentzian", "wendland_c4", "gaussian"])
@pytest.mark.parametrize("periodic", [False, True])
def test_gradients_with_h_per_particle_on_a_clustered_set_match_the_reference(dim, kernel, periodic):
    # Gradients with each particle's own h are scattered into the queries' grid, like the values:
    # plain and Shepard, one field and several, against the brute-force sums.
    n = {1: 300, 2: 1200, 3: 2500}[dim]
    box = [1.0] * dim if periodic else None
    x, h = clustered(dim, n, seed=60 + dim)
    rng = np.random.default_rng(70 + dim)
    at = rng.uniform(0.0, 1.0, (400, dim)) if periodic else rng.uniform(-0.1, 1.1, (400, dim))
    f = np.stack([np.sin(2 * np.pi * x[:, 0]) + x[:, -1], 1.0 + x[:, 0] ** 2, np.ones(n)], axis=1)
    volumes = rng.uniform(0.5, 1.5, n) / n
    s1 = None  # sum V grad W, the plain gradient of the field of ones
    for normalize in (False, True):
        options = dict(volumes=volumes, kernel=kernel, box=box, normalize=normalize)
        expected = ref.summation(x, f, h, at, **options)
        grads, diag = sphcore.gradient(x, f, h, at, diagnostics=True, **options)
        np.testing.assert_array_equal(diag.neighbours, expected[2])
        finite = np.isfinite(expected[1])
        np.testing.assert_array_equal(np.isfinite(grads), finite)
        scale = np.abs(expected[1][finite]).max()
        if s1 is None:
            s1 = expected[1][:, 2, :]
            tol = 1e-11 * np.abs(expected[1]) + 1e-12 * scale
        else:
            # Shepard's (ag - (a0 / s0) s1) / s0 cancels to about eps |A| |s1| / s0, which is large
            # where a few neighbours sit at the edge of their support (W small, grad W not).
            with np.errstate(invalid="ignore", divide="ignore"):
                cancel = np.abs(f).max() * np.linalg.norm(s1, axis=1) / expected[3]
            tol = 1e-11 * np.abs(expected[1]) + 1e-12 * scale + 1e-13 * cancel[:, None, None]
        err = np.abs(grads - expected[1])
        assert np.all(err[finite] <= tol[finite]), (err[finite] / tol[finite]).max()
        one = sphcore.gradient(x, f[:, 0], h, at, **options)
        first = finite[:, 0]
        np.testing.assert_array_equal(np.isfinite(one), first)
        np.testing.assert_allclose(one[first], grads[:, 0][first], rtol=1e-13, atol=1e-14 * scale)
