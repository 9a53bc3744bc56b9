"""Results are bit-identical for any number of workers (each output has a single writer)."""

from __future__ import annotations

import numpy as np
import pytest

import sphcore


@pytest.fixture(scope="module")
def problem():
    rng = np.random.default_rng(42)
    n, m = 4000, 20000  # several chunks of queries, so the work is really shared out
    x = rng.uniform(0.0, 1.0, (n, 3))
    h = 0.06 * rng.uniform(0.8, 1.2, n)
    f = np.stack([np.sin(2 * np.pi * x[:, 0]) * np.cos(2 * np.pi * x[:, 1]) + x[:, 2], x[:, 0] ** 2], axis=1)
    at = rng.uniform(0.0, 1.0, (m, 3))
    return x, h, f, at, np.full(n, 1.0 / n)


@pytest.mark.parametrize(
    "options",
    [
        {},
        dict(normalize=True),
        dict(correction="linear"),
        dict(box=1.0, h_mode="symmetric", h_query=0.06),
    ],
    ids=["plain", "shepard", "linear", "periodic-symmetric"],
)
def test_values_identical_for_any_workers(problem, options):
    x, h, f, at, v = problem
    results = [sphcore.interpolate(x, f, h, at, volumes=v, workers=w, **options) for w in (1, 2, -1)]
    for other in results[1:]:
        np.testing.assert_array_equal(other, results[0])


@pytest.mark.parametrize("correction", [None, "bonet_lok", "linear"])
def test_gradients_and_diagnostics_identical_for_any_workers(problem, correction):
    x, h, f, at, v = problem
    out = [
        sphcore.gradient(x, f, h, at, volumes=v, correction=correction, diagnostics=True, workers=w)
        for w in (1, 2, -1)
    ]
    for grads, diag in out[1:]:
        np.testing.assert_array_equal(grads, out[0][0])
        for a, b in zip(diag, out[0][1]):
            np.testing.assert_array_equal(a, b)


def test_interpolator_default_workers_and_density(problem):
    x, h, _, at, v = problem
    serial = sphcore.Interpolator(x, h)
    parallel = sphcore.Interpolator(x, h, workers=-1)
    np.testing.assert_array_equal(serial.density(v), parallel.density(v))
    np.testing.assert_array_equal(serial.density(v, at), parallel.density(v, at, workers=2))


def test_to_grid_scatter_identical_for_any_workers(problem):
    x, h, f, _, v = problem
    bounds = [(0.0, 1.0)] * 3
    grids = [
        sphcore.to_grid(
            x, f, h, bounds, (24, 20, 16), volumes=v, normalize=True, box=1.0, method="scatter", workers=w
        )
        for w in (1, 2, -1)
    ]
    for other in grids[1:]:
        np.testing.assert_array_equal(other, grids[0])


@pytest.fixture(scope="module")
def clustered():
    """A dense core in a uniform background, h from the local spacing: several levels of h."""
    rng = np.random.default_rng(7)
    core = np.clip(rng.normal(0.5, 0.06, (5000, 3)), 0.0, 0.999)
    x = np.concatenate([core, rng.uniform(0.0, 1.0, (1500, 3))])
    r = np.linalg.norm(x - 0.5, axis=1)
    h = 0.01 + 0.08 * r  # 0.01 .. 0.08: four levels
    f = np.sin(2 * np.pi * x[:, 0]) + x[:, 1] * x[:, 2]
    return x, h, f, np.full(len(x), 1.0 / len(x))


@pytest.mark.parametrize("box", [None, 1.0])
def test_neighbour_structure_built_on_any_workers_gives_identical_results(clustered, box):
    x, h, f, v = clustered
    at = np.random.default_rng(3).uniform(0.0, 1.0, (3000, 3))
    built = [sphcore.Interpolator(x, h, box=box, workers=w) for w in (1, 2, -1)]
    assert built[0]._engine is not built[1]._engine
    for call in (
        lambda ip: ip.interpolate(f, at, volumes=v, workers=1),
        lambda ip: ip.gradient(f, at, volumes=v, correction="linear", workers=1),
        lambda ip: ip.to_grid(f, [(0.0, 1.0)] * 3, (12, 10, 8), volumes=v, workers=1),
        lambda ip: ip.density(v, workers=2),
    ):
        first = call(built[0])
        for other in built[1:]:
            np.testing.assert_array_equal(call(other), first)


def test_one_call_functions_identical_for_any_workers(clustered):
    """The one-call functions build their neighbour grid on the call's workers too."""
    x, h, f, v = clustered
    at = np.random.default_rng(5).uniform(0.0, 1.0, (2000, 3))
    vectors = np.stack([f, x[:, 0], x[:, 1] * x[:, 2]], axis=1)
    plane = dict(origin=[0.5, 0.5, 0.5], e1=[1.0, 0.0, 0.0], e2=[0.0, 0.6, 0.8], extent=[(-0.4, 0.4)] * 2)
    for call in (
        lambda w: sphcore.interpolate(x, f, h, at, volumes=v, workers=w),
        lambda w: sphcore.gradient(x, f, h, at, volumes=v, workers=w),
        lambda w: sphcore.density(x, v, h, workers=w),
        lambda w: sphcore.divergence(x, vectors, h, at, volumes=v, workers=w),
        lambda w: sphcore.curl(x, vectors, h, at, volumes=v, workers=w),
        lambda w: sphcore.to_grid(x, f, h, [(0.0, 1.0)] * 3, (12, 10, 8), volumes=v, workers=w),
        lambda w: sphcore.slice(x, f, h, **plane, shape=(20, 16), volumes=v, workers=w),
        lambda w: sphcore.line(x, f, h, [0.1, 0.2, 0.3], [0.9, 0.7, 0.5], 50, volumes=v, workers=w),
    ):
        first = call(1)
        for workers in (2, -1, None):
            np.testing.assert_array_equal(call(workers), first)
