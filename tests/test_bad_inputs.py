"""A table of bad inputs to every public entry point: each raises ValueError or TypeError, before
any work, with a message that names the argument in backticks.

The table is built from a list of bad values per argument, applied to each function that takes
the argument; ``test_the_table_is_large`` keeps it at 200 rows or more.
"""

from __future__ import annotations

import numpy as np
import pytest

import sphcore

N, D = 12, 3
RNG = np.random.default_rng(5)
X = RNG.uniform(0.1, 0.9, (N, D))
A = RNG.normal(size=N)
AT = RNG.uniform(0.0, 1.0, (4, D))
V = np.full(N, 1.0 / N)
NAN_AT = lambda shape, index: np.where(np.arange(np.prod(shape)).reshape(shape) == index, np.nan, 1.0)  # noqa: E731

BASE = dict(positions=X, values=A, h=0.2, at=AT, volumes=V)


def interpolate(**c):
    a = {**BASE, **c}
    return sphcore.interpolate(a.pop("positions"), a.pop("values"), a.pop("h"), a.pop("at"), **a)


def gradient(**c):
    a = {**BASE, **c}
    return sphcore.gradient(a.pop("positions"), a.pop("values"), a.pop("h"), a.pop("at"), **a)


def density(**c):
    a = {**BASE, **c}
    a.pop("values"), a.pop("volumes")
    a.setdefault("masses", V)
    return sphcore.density(a.pop("positions"), a.pop("masses"), a.pop("h"), **a)


def to_grid(**c):
    a = {**BASE, "bounds": [(0, 1)] * D, "shape": (4, 4, 4), **c}
    a.pop("at")
    return sphcore.to_grid(
        a.pop("positions"), a.pop("values"), a.pop("h"), a.pop("bounds"), a.pop("shape"), **a
    )


def divergence(**c):
    a = {**BASE, "values": X, **c}
    return sphcore.divergence(a.pop("positions"), a.pop("values"), a.pop("h"), a.pop("at"), **a)


def interpolator(**c):
    a = {**BASE, **c}
    return sphcore.Interpolator(
        a["positions"], a["h"], **{k: a[k] for k in ("kernel", "box", "h_mode", "workers") if k in a}
    )


def grid_points(**c):
    a = {"bounds": [(0, 1)] * D, "shape": (4, 4, 4), **c}
    return sphcore.grid_points(a["bounds"], a["shape"])


def kernel_W(**c):
    a = {"r": np.linspace(0, 2, 5), "h": 1.0, "dim": 3, **c}
    return sphcore.kernel("m4").W(a["r"], a["h"], a["dim"])


def kernel_make(**c):
    a = {"kernel": "lorentzian", **c}
    name = a.pop("kernel")
    return sphcore.kernel(name, **a)


def smoothing_lengths(**c):
    a = {**BASE, **c}
    a.pop("values"), a.pop("volumes"), a.pop("at"), a.pop("h")
    a.setdefault("masses", V)
    return sphcore.smoothing_lengths(a.pop("positions"), a.pop("masses"), **a)


POINT_FUNCTIONS = [interpolate, gradient, density, divergence]
ALL_SUMS = POINT_FUNCTIONS + [to_grid]
#: The functions that take positions, a kernel and a box like the sums (without `h`).
PARTICLE_FUNCTIONS = ALL_SUMS + [interpolator, smoothing_lengths]

# (argument, bad value, exception, functions)
BAD = [
    ("positions", np.zeros((N, 4)), ValueError, PARTICLE_FUNCTIONS),
    ("positions", np.zeros(N), ValueError, PARTICLE_FUNCTIONS),
    ("positions", NAN_AT((N, D), 7) * X, ValueError, PARTICLE_FUNCTIONS),
    ("positions", np.where(X > 0.5, np.inf, X), ValueError, PARTICLE_FUNCTIONS),
    ("positions", np.full((N, D), "a"), TypeError, PARTICLE_FUNCTIONS),
    ("positions", X > 0.5, TypeError, PARTICLE_FUNCTIONS),
    ("positions", X + 0j, TypeError, PARTICLE_FUNCTIONS),
    ("positions", "x", TypeError, PARTICLE_FUNCTIONS),
    ("values", np.ones(N - 1), ValueError, [interpolate, gradient, to_grid]),
    ("values", np.ones((N, 2, 2)), ValueError, [interpolate, gradient, to_grid]),
    ("values", NAN_AT((N,), 3) * A, ValueError, [interpolate, gradient, to_grid]),
    ("values", A > 0, TypeError, [interpolate, gradient, to_grid]),
    ("values", A.astype(complex), TypeError, [interpolate, gradient, to_grid]),
    ("values", "abc", TypeError, [interpolate, gradient, to_grid]),
    ("h", 0.0, ValueError, ALL_SUMS + [interpolator]),
    ("h", -0.1, ValueError, ALL_SUMS + [interpolator]),
    ("h", np.nan, ValueError, ALL_SUMS + [interpolator]),
    ("h", np.inf, ValueError, ALL_SUMS + [interpolator]),
    ("h", 1e-101, ValueError, ALL_SUMS + [interpolator]),
    ("h", 1e101, ValueError, ALL_SUMS + [interpolator]),
    ("h", np.full(N - 1, 0.2), ValueError, ALL_SUMS + [interpolator]),
    ("h", np.full((N, 1), 0.2), ValueError, ALL_SUMS + [interpolator]),
    ("h", True, TypeError, ALL_SUMS + [interpolator]),
    ("h", "0.2", TypeError, ALL_SUMS + [interpolator]),
    ("h", 0.2 + 0j, TypeError, ALL_SUMS + [interpolator]),
    ("h", None, TypeError, ALL_SUMS + [interpolator]),
    ("at", AT[:, :2], ValueError, POINT_FUNCTIONS),
    ("at", AT[0], ValueError, POINT_FUNCTIONS),
    ("at", NAN_AT((4, D), 2) * AT, ValueError, POINT_FUNCTIONS),
    ("at", AT > 0.5, TypeError, POINT_FUNCTIONS),
    ("at", "here", TypeError, POINT_FUNCTIONS),
    ("volumes", -V, ValueError, [interpolate, gradient, to_grid]),
    ("volumes", 0 * V, ValueError, [interpolate, gradient, to_grid]),
    ("volumes", NAN_AT((N,), 0) * V, ValueError, [interpolate, gradient, to_grid]),
    ("volumes", V[:-1], ValueError, [interpolate, gradient, to_grid]),
    ("volumes", V > 0, TypeError, [interpolate, gradient, to_grid]),
    ("volumes", "V", TypeError, [interpolate, gradient, to_grid]),
    ("masses", -V, ValueError, [density, smoothing_lengths]),
    ("masses", V[:3], ValueError, [density, smoothing_lengths]),
    ("masses", V > 0, TypeError, [density, smoothing_lengths]),
    ("masses", np.inf * V, ValueError, [density, smoothing_lengths]),
    ("kernel", "no_such_kernel", ValueError, PARTICLE_FUNCTIONS + [kernel_make]),
    ("kernel", 3, TypeError, PARTICLE_FUNCTIONS + [kernel_make]),
    ("box", -1.0, ValueError, PARTICLE_FUNCTIONS),
    ("box", 0.0, ValueError, PARTICLE_FUNCTIONS),
    ("box", np.nan, ValueError, PARTICLE_FUNCTIONS),
    ("box", [1.0, 1.0], ValueError, PARTICLE_FUNCTIONS),
    ("box", "cube", TypeError, PARTICLE_FUNCTIONS),
    ("box", [1.0, True, 1.0], TypeError, PARTICLE_FUNCTIONS),
    ("box", 0.3, ValueError, ALL_SUMS + [interpolator]),  # shorter than twice the support
    ("box", 0.5, ValueError, ALL_SUMS + [interpolator]),  # particles outside [0, L)
    ("h_mode", "nearest", ValueError, ALL_SUMS + [interpolator]),
    ("h_mode", 1, TypeError, ALL_SUMS + [interpolator]),
    ("h_query", np.full(4, 0.2), ValueError, [interpolate, gradient, density]),  # with h_mode='scatter'
    ("normalize", "yes", TypeError, [interpolate, gradient, to_grid]),
    ("normalize", 1, TypeError, [interpolate, gradient, to_grid]),
    ("normalize", None, TypeError, [interpolate, gradient, to_grid]),
    ("correction", "quadratic", ValueError, [interpolate, gradient]),
    ("correction", 1, TypeError, [interpolate, gradient]),
    ("diagnostics", "no", TypeError, [interpolate, gradient, density]),
    ("diagnostics", 0, TypeError, [interpolate, gradient, density]),
    ("max_condition", 0.5, ValueError, [interpolate, gradient]),
    ("max_condition", np.nan, ValueError, [interpolate, gradient]),
    ("max_condition", "big", TypeError, [interpolate, gradient]),
    ("max_condition", True, TypeError, [interpolate, gradient]),
    ("workers", 0, ValueError, PARTICLE_FUNCTIONS),
    ("workers", -2, ValueError, PARTICLE_FUNCTIONS),
    ("workers", 1.5, TypeError, PARTICLE_FUNCTIONS),
    ("workers", "2", TypeError, PARTICLE_FUNCTIONS),
    ("workers", True, TypeError, PARTICLE_FUNCTIONS),
    ("workers", None, TypeError, [interpolator, smoothing_lengths]),
    ("bounds", [(1, 0)] * D, ValueError, [to_grid, grid_points]),
    ("bounds", [(0, 0)] * D, ValueError, [to_grid, grid_points]),
    ("bounds", [(0, np.nan)] * D, ValueError, [to_grid, grid_points]),
    ("bounds", [(0, np.inf)] * D, ValueError, [to_grid, grid_points]),
    ("bounds", [(0, 1)] * 2, ValueError, [to_grid, grid_points]),
    ("bounds", [(0, 1, 2)] * D, ValueError, [to_grid, grid_points]),
    ("bounds", "unit cube", TypeError, [to_grid, grid_points]),
    ("bounds", [(False, True)] * D, TypeError, [to_grid, grid_points]),
    ("shape", (4, 0, 4), ValueError, [to_grid, grid_points]),
    ("shape", (4, -1, 4), ValueError, [to_grid, grid_points]),
    ("shape", (4, 4.0, 4), TypeError, [to_grid, grid_points]),
    ("shape", (4, True, 4), TypeError, [to_grid, grid_points]),
    ("shape", (4, 4), ValueError, [to_grid]),
    ("shape", (4, 4, 4, 4), ValueError, [to_grid, grid_points]),
    ("shape", (2**30,) * 3, ValueError, [to_grid, grid_points]),
    ("shape", 64, TypeError, [to_grid, grid_points]),
    ("method", "splat", ValueError, [to_grid]),
    ("r", -np.ones(3), ValueError, [kernel_W]),
    ("r", np.array([np.nan]), ValueError, [kernel_W]),
    ("r", np.array([True]), TypeError, [kernel_W]),
    ("r", "far", TypeError, [kernel_W]),
    ("h", 0.0, ValueError, [kernel_W]),
    ("h", -1.0, ValueError, [kernel_W]),
    ("h", np.nan, ValueError, [kernel_W]),
    ("h", True, TypeError, [kernel_W]),
    ("dim", 4, ValueError, [kernel_W]),
    ("dim", 0, ValueError, [kernel_W]),
    ("dim", 1.5, TypeError, [kernel_W]),
    ("dim", True, TypeError, [kernel_W]),
    ("dim", "3", TypeError, [kernel_W]),
    ("eta", 0.0, ValueError, [smoothing_lengths]),
    ("eta", -1.0, ValueError, [smoothing_lengths]),
    ("eta", np.nan, ValueError, [smoothing_lengths]),
    ("eta", 0.2, ValueError, [smoothing_lengths]),  # below (sigma_D f(0))^(1/D)
    ("eta", "1.2", TypeError, [smoothing_lengths]),
    ("eta", True, TypeError, [smoothing_lengths]),
    ("n_neighbours", 0, ValueError, [smoothing_lengths]),
    ("n_neighbours", N, ValueError, [smoothing_lengths]),
    ("n_neighbours", 2.0, TypeError, [smoothing_lengths]),
    ("n_neighbours", True, TypeError, [smoothing_lengths]),
    ("tol", 0.0, ValueError, [smoothing_lengths]),
    ("tol", 1.0, ValueError, [smoothing_lengths]),
    ("tol", np.nan, ValueError, [smoothing_lengths]),
    ("tol", "1e-8", TypeError, [smoothing_lengths]),
    ("max_iterations", 0, ValueError, [smoothing_lengths]),
    ("max_iterations", 10.0, TypeError, [smoothing_lengths]),
    ("h_guess", -0.1, ValueError, [smoothing_lengths]),
    ("h_guess", np.full(N - 1, 0.1), ValueError, [smoothing_lengths]),
    ("h_guess", "small", TypeError, [smoothing_lengths]),
    ("eps", -0.1, ValueError, [kernel_make]),
    ("eps", 0.0, ValueError, [kernel_make]),
    ("eps", np.nan, ValueError, [kernel_make]),
    ("eps", np.inf, ValueError, [kernel_make]),
    ("eps", "small", TypeError, [kernel_make]),
    ("eps", True, TypeError, [kernel_make]),
    ("eps", [0.1], TypeError, [kernel_make]),
]

ROWS = [
    pytest.param(function, argument, value, error, id=f"{function.__name__}-{argument}-{k}")
    for k, (argument, value, error, functions) in enumerate(BAD)
    for function in functions
]


@pytest.mark.parametrize("function, argument, value, error", ROWS)
def test_bad_input(function, argument, value, error):
    with pytest.raises(error) as caught:
        function(**{argument: value})
    message = str(caught.value)
    assert f"`{argument}`" in message, message


def test_the_table_is_large():
    assert len(ROWS) >= 200
