"""``sphcore.smoothing_lengths`` against plain NumPy.

Every check is made on the returned numbers by brute force, with the plain-NumPy kernels of
``sphcore.reference`` and every pair of particles (no neighbour search), never by trusting the
solver:

* self-consistent ``h``: the equation ``h_j = eta (m_j / rho_j)^(1/D)`` holds to ``tol`` for
  every particle, with ``rho_j`` the brute-force gather sum at the returned ``h_j``, and the
  returned densities equal that sum to 1e-12 (they are also bit-identical to ``sphcore.density``
  in gather mode at the returned ``h``);
* on a periodic lattice every particle is alike, so every ``h`` is the same, and ``h = eta s``
  up to the kernel's lattice sum: with ``rho(h) = (m / s^D)(1 + eps(h))`` the equation reads
  ``h = eta s (1 + eps(h))^(-1/D)``, so ``|h / (eta s) - 1|`` is about ``|eps| / D``, with
  ``eps`` summed here by brute force;
* ``n_neighbours``: ``h R`` is exactly the brute-force distance to the k-th nearest other
  particle (the same floating-point sum), and equals scipy's ``cKDTree`` to rounding.

Particle sets: uniform, and a Plummer-like cluster in a uniform background (h over two decades in
3-D), in 1, 2 and 3 dimensions, open and periodic; fixed seeds, and hypothesis (derandomized) for
small random problems.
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
from sphcore import reference

TOL = 1e-8
RTOL = 1e-12
UNIT_BALL = {1: 2.0, 2: math.pi, 3: 4.0 * math.pi / 3.0}
#: Kernels continuous at their support edge (the ones the equation always has a root for).
CONTINUOUS = [
    "m4",
    "m5",
    "m6",
    "wendland_c2",
    "wendland_c4",
    "wendland_c6",
    "cubic_spline_liu",
    "quartic_spline_efg",
]


# -- particle sets ---------------------------------------------------------------------------------


def uniform(n, dim, seed):
    return np.random.default_rng(seed).random((n, dim))


def plummer_like(n, dim, seed, a=0.02, truncation=0.45, background=0.15):
    """A cluster whose enclosed mass goes as r^D / (r^2 + a^2)^(D/2) (Plummer's in 3-D), truncated
    at `truncation` and centred in the unit cube, plus a uniform background (a fraction
    `background` of the particles); radii by the inverse of the truncated mass profile."""
    rng = np.random.default_rng(seed)
    n_background = round(background * n)
    n_cluster = n - n_background
    s = truncation / a
    inside = s**dim / (1.0 + s * s) ** (dim / 2)
    u = np.maximum(rng.random(n_cluster) * inside, np.finfo(float).tiny)
    r = a / np.sqrt(u ** (-2.0 / dim) - 1.0)
    direction = rng.normal(size=(n_cluster, dim))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    x = np.concatenate([0.5 + r[:, None] * direction, rng.random((n_background, dim))])
    return np.clip(x, 0.0, np.nextafter(1.0, 0.0))


LAYOUTS = {"uniform": uniform, "clustered": plummer_like}
SIZES = {1: 1200, 2: 1500, 3: 2000}


# -- brute force -----------------------------------------------------------------------------------


def box_list(box, dim):
    if box is None:
        return None
    return list(box) if isinstance(box, (list, tuple)) else [box] * dim


def squared_distances(x, at, box):
    """|at_i - x_j|^2 at the minimum image, summed over the axes in order, shape (M, N)."""
    dx = ref.separations(x, at, box_list(box, x.shape[1]))
    squared = dx[..., 0] * dx[..., 0]
    for axis in range(1, x.shape[1]):
        squared += dx[..., axis] * dx[..., axis]
    return squared


def brute_density(x, m, h, kernel="m4", box=None, params=None, which=None, rows=400):
    """rho_j = sum_k m_k W(x_j - x_k, h_j) over every pair (gather), with the reference kernels,
    for the particles `which` (default all; `h` one per particle of `which`)."""
    dim = x.shape[1]
    m = np.broadcast_to(np.asarray(m, dtype=float), (len(x),))
    queries = x if which is None else x[which]
    rho = np.empty(len(queries))
    for start in range(0, len(queries), rows):
        part = slice(start, start + rows)
        r = np.sqrt(squared_distances(x, queries[part], box))
        w = reference.W(kernel, r, h[part, None], dim, **(params or {}))
        rho[part] = w @ m
    return rho


def brute_kth(x, k, box=None, rows=400):
    """The distance to the k-th nearest other particle, by sorting every distance."""
    d = np.empty(len(x))
    for start in range(0, len(x), rows):
        part = slice(start, start + rows)
        d[part] = np.sqrt(np.sort(squared_distances(x, x[part], box), axis=1)[:, k])
    return d


def residual(h, m, rho, eta, dim):
    return np.abs(h - eta * (np.broadcast_to(m, h.shape) / rho) ** (1.0 / dim)) / h


def assert_self_consistent(x, m, h, rho, *, eta=1.2, kernel="m4", box=None, tol=TOL, params=None):
    """The returned densities are the brute-force sums at the returned h, and h solves its
    equation with them to tol."""
    dim = x.shape[1]
    expected = brute_density(x, m, h, kernel, box, params)
    np.testing.assert_allclose(rho, expected, rtol=RTOL, atol=0.0)
    worst = float(np.max(residual(h, m, expected, eta, dim)))
    assert worst <= tol * (1 + 1e-6), f"the equation misses by {worst:.3g} > tol {tol:g}"


# -- the self-consistent definition ----------------------------------------------------------------


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("layout", ["uniform", "clustered"])
@pytest.mark.parametrize("box", [None, 1.0])
def test_the_equation_holds_for_every_particle(dim, layout, box):
    n = SIZES[dim]
    x = LAYOUTS[layout](n, dim, seed=10 + dim)
    m = np.full(n, 1.0 / n)
    h, rho = sphcore.smoothing_lengths(x, m, box=box)
    assert h.shape == rho.shape == (n,)
    assert_self_consistent(x, m, h, rho, box=box)
    if layout == "clustered":
        assert h.max() / h.min() > {1: 20, 2: 30, 3: 50}[dim]  # the data really spans decades
    # The densities are those sphcore.density gives at the returned h, to the bit.
    np.testing.assert_array_equal(rho, sphcore.density(x, m, h, h_mode="gather", box=box))


def test_unequal_masses_and_a_partly_periodic_box():
    # (A sparse background near the open faces would leave some particles short of mass within
    # half the box, which is refused: see test_inputs_without_a_solution_are_refused.)
    rng = np.random.default_rng(3)
    x = uniform(1500, 3, seed=4)
    m = rng.uniform(0.5, 2.0, len(x)) / len(x)
    box = [1.0, None, 1.0]
    h, rho = sphcore.smoothing_lengths(x, m, box=box, eta=1.4)
    assert_self_consistent(x, m, h, rho, eta=1.4, box=box)


@pytest.mark.parametrize("guess", ["mean density", "100 times too large", "100 times too small", "each"])
def test_any_first_guess_brackets_and_finds_the_one_root_on_clustered_data(guess):
    # The root is unique for a kernel decreasing outwards, so every guess gives it: to within the
    # tolerance (the step to the root from either side is below tol h).
    x = plummer_like(1500, 3, seed=5)
    n = len(x)
    m = np.full(n, 1.0 / n)
    mean = 1.2 * (1.0 / n) ** (1 / 3)  # eta (V / N)^(1/D) of the unit cube
    first = {
        "mean density": mean,
        "100 times too large": 100 * mean,
        "100 times too small": mean / 100,
        "each": np.random.default_rng(6).uniform(0.01, 10.0, n) * mean,
    }[guess]
    h, rho = sphcore.smoothing_lengths(x, m, h_guess=first)
    assert_self_consistent(x, m, h, rho)
    assert h.max() / h.min() > 50
    h_default, _ = sphcore.smoothing_lengths(x, m)
    np.testing.assert_allclose(h, h_default, rtol=4 * TOL, atol=0.0)


@pytest.mark.parametrize("tol", [1e-4, 1e-12])
def test_tol_is_what_the_equation_holds_to(tol):
    x = uniform(800, 2, seed=7)
    m = np.full(len(x), 1.0 / len(x))
    h, rho = sphcore.smoothing_lengths(x, m, box=1.0, tol=tol)
    assert_self_consistent(x, m, h, rho, box=1.0, tol=tol)


@pytest.mark.parametrize("kernel", CONTINUOUS)
def test_kernels_continuous_at_their_edge(kernel):
    x = plummer_like(1000, 2, seed=8)
    m = np.full(len(x), 1.0 / len(x))
    h, rho = sphcore.smoothing_lengths(x, m, kernel=kernel, box=1.0)
    assert_self_consistent(x, m, h, rho, kernel=kernel, box=1.0)


def test_the_smooth_lorentzian_needs_a_larger_eta():
    # Its centre value is high: sigma_3 f(0) = 2.13 > 1.2^3, so a particle's own term alone is
    # above the target at every h; from eta = 2.13^(1/3) = 1.287 on there is a root.
    x = uniform(600, 3, seed=9)
    m = np.full(len(x), 1.0 / len(x))
    k = sphcore.kernel("lorentzian_smooth")
    floor = (k.sigma(3) * k.f(0.0, 3)) ** (1 / 3)
    with pytest.raises(ValueError, match=rf"`eta` must exceed .*{floor:.6g}.*'lorentzian_smooth'.*got 1\.2"):
        sphcore.smoothing_lengths(x, m, kernel=k, box=1.0)
    h, rho = sphcore.smoothing_lengths(x, m, kernel=k, box=1.0, eta=1.6)
    assert_self_consistent(x, m, h, rho, kernel="lorentzian_smooth", box=1.0, eta=1.6, params={"eps": 0.1})


@pytest.mark.parametrize("kernel", ["lorentzian", "exponential", "gaussian"])
def test_kernels_with_an_edge_jump_are_reported_not_returned(kernel):
    # The density jumps as a neighbour enters the support; where a jump crosses the target, no h
    # satisfies the equation to 1e-8, and the error says so instead of returning such an h.
    x = uniform(1500, 3, seed=11)
    m = np.full(len(x), 1.0 / len(x))
    pattern = r"did not converge for \d+ of 1500 particles.*worst residual.*discontinuous at its support edge"
    with pytest.raises(RuntimeError, match=pattern):
        sphcore.smoothing_lengths(x, m, kernel=kernel, box=1.0)


def test_an_edge_jump_kernel_converges_to_a_tolerance_above_its_jumps():
    x = uniform(1000, 3, seed=12)
    m = np.full(len(x), 1.0 / len(x))
    h, rho = sphcore.smoothing_lengths(x, m, kernel="lorentzian", box=1.0, tol=1e-2)
    assert_self_consistent(x, m, h, rho, kernel="lorentzian", box=1.0, tol=1e-2, params={"eps": 0.1})


# -- periodic lattices -----------------------------------------------------------------------------


def lattice(dim, n):
    side = (np.arange(n) + 0.5) / n
    return np.stack(np.meshgrid(*([side] * dim), indexing="ij"), axis=-1).reshape(-1, dim)


@pytest.mark.parametrize("dim, n", [(1, 50), (2, 20), (3, 10)])
@pytest.mark.parametrize("kernel", ["m4", "m6", "wendland_c2", "wendland_c4", "quartic_spline_efg"])
def test_a_periodic_lattice_gives_eta_spacings_up_to_the_lattice_sum(dim, n, kernel):
    x = lattice(dim, n)
    spacing = 1.0 / n
    m = spacing**dim  # density 1
    eta = 1.2
    h, rho = sphcore.smoothing_lengths(x, m, kernel=kernel, box=1.0)
    assert_self_consistent(x, m, h, rho, kernel=kernel, box=1.0)
    # Every particle is alike: one h (to the rounding of the lattice's coordinates).
    assert np.ptp(h) <= 4 * TOL * h.mean()
    # rho(h) = (m / s^D)(1 + eps(h)) on the lattice, eps the lattice sum's error; the equation is
    # h = eta s (1 + eps(h))^(-1/D). eps by brute force at the result and at eta s:
    eps_at_h = brute_density(x, m, h[:1], kernel, 1.0, which=[0])[0] - 1.0
    eps_at_eta = brute_density(x, m, np.array([eta * spacing]), kernel, 1.0, which=[0])[0] - 1.0
    np.testing.assert_allclose(h[0], eta * spacing * (1.0 + eps_at_h) ** (-1.0 / dim), rtol=2 * TOL)
    # ... so h is eta s to about |eps| / D (eps changes little between h and eta s).
    bound = 1.05 * max(abs(eps_at_h), abs(eps_at_eta)) / dim + 2 * TOL
    assert abs(h[0] / (eta * spacing) - 1.0) <= bound
    assert abs(eps_at_eta) < 0.02  # these kernels sample a lattice of 1.2 spacings well


# -- from the k-th neighbour -----------------------------------------------------------------------


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("layout", ["uniform", "clustered"])
@pytest.mark.parametrize("box", [None, 1.0, "first axis"])
def test_n_neighbours_is_the_exact_kth_distance(dim, layout, box):
    n = SIZES[dim]
    x = LAYOUTS[layout](n, dim, seed=20 + dim)
    m = np.full(n, 1.0 / n)
    periodic = [1.0] + [None] * (dim - 1) if box == "first axis" else box
    k = 32
    h, rho = sphcore.smoothing_lengths(x, m, n_neighbours=k, box=periodic)
    radius = sphcore.kernel("m4").radius
    np.testing.assert_array_equal(h, brute_kth(x, k, periodic) / radius)
    np.testing.assert_allclose(rho, brute_density(x, m, h, "m4", periodic), rtol=RTOL, atol=0.0)
    # The convention: the particle itself is not counted, and the k-th other sits on the edge
    # (to the rounding of d_k / R): k others within the support, fewer than k strictly inside.
    edge = [(radius * h[i : i + 400, None]) ** 2 for i in range(0, n, 400)]
    squared = [squared_distances(x, x[i : i + 400], periodic) for i in range(0, n, 400)]
    within = np.concatenate([np.sum(d2 <= e * (1 + 1e-12), axis=1) for d2, e in zip(squared, edge)])
    inside = np.concatenate([np.sum(d2 < e * (1 - 1e-12), axis=1) for d2, e in zip(squared, edge)])
    assert np.all(within - 1 >= k)
    assert np.all(inside - 1 < k)


@pytest.mark.parametrize("box", [None, 1.0])
def test_n_neighbours_agrees_with_scipy(box):
    spatial = pytest.importorskip("scipy.spatial")
    x = plummer_like(3000, 3, seed=30)
    h, _ = sphcore.smoothing_lengths(x, 1.0, n_neighbours=57, kernel="wendland_c4", box=box)
    tree = spatial.cKDTree(x, boxsize=box)
    distance = tree.query(x, k=58)[0][:, 57]  # the particle itself is the 0th
    np.testing.assert_allclose(h * 2.0, distance, rtol=1e-14, atol=0.0)


def test_a_clump_a_million_times_denser_and_an_outlier():
    # h over seven decades: the neighbour search's levels and the solver's bracketing both cope.
    rng = np.random.default_rng(32)
    x = np.concatenate([0.5 + 1e-6 * rng.random((300, 3)), rng.random((300, 3)), [[40.0, -3.0, 7.0]]])
    h, _ = sphcore.smoothing_lengths(x, 1.0, n_neighbours=20)
    np.testing.assert_array_equal(h, brute_kth(x, 20) / 2.0)
    h, rho = sphcore.smoothing_lengths(x, 1.0)
    assert_self_consistent(x, 1.0, h, rho)
    assert h.max() / h.min() > 1e6


def test_n_neighbours_with_duplicates_and_ties():
    rng = np.random.default_rng(31)
    base = rng.random((200, 2))
    x = base[rng.integers(0, 200, 400)]  # most positions twice or more
    h, _ = sphcore.smoothing_lengths(x, 1.0, n_neighbours=12, box=1.0)
    np.testing.assert_array_equal(h, brute_kth(x, 12, 1.0) / 2.0)


# -- threads, copies, sizes ------------------------------------------------------------------------


def test_results_are_identical_for_any_number_of_workers():
    x = plummer_like(1500, 3, seed=40)
    m = np.full(len(x), 1.0 / len(x))
    one = sphcore.smoothing_lengths(x, m, workers=1)
    two = sphcore.smoothing_lengths(x, m, workers=2)
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a, b)
    one = sphcore.smoothing_lengths(x, m, n_neighbours=40, workers=1)
    two = sphcore.smoothing_lengths(x, m, n_neighbours=40, workers=2)
    for a, b in zip(one, two):
        np.testing.assert_array_equal(a, b)


def test_inputs_are_left_alone_and_results_are_new_arrays():
    x = uniform(300, 2, seed=41)
    m = np.full(len(x), 1.0 / len(x))
    guess = np.full(len(x), 0.05)
    copies = x.copy(), m.copy(), guess.copy()
    h, rho = sphcore.smoothing_lengths(x, m, box=1.0, h_guess=guess)
    for passed, copy in zip((x, m, guess), copies):
        np.testing.assert_array_equal(passed, copy)
    assert not np.shares_memory(h, guess) and not np.shares_memory(rho, m)
    h[:] = 0.0
    again, _ = sphcore.smoothing_lengths(x, m, box=1.0, h_guess=guess)
    assert np.all(again > 0)


def test_no_particles_and_one_scalar_mass():
    h, rho = sphcore.smoothing_lengths(np.zeros((0, 3)), 1.0)
    assert h.shape == rho.shape == (0,)
    x = uniform(500, 3, seed=42)
    h, rho = sphcore.smoothing_lengths(x, 2.0, box=1.0)
    assert_self_consistent(x, 2.0, h, rho, box=1.0)


def test_max_iterations_reached_is_an_error_naming_the_particles():
    x = plummer_like(800, 3, seed=43)
    with pytest.raises(RuntimeError, match=r"did not converge for \d+ of 800 particles \(indices [\d, .]+\)"):
        sphcore.smoothing_lengths(x, 1.0, max_iterations=2)
    with pytest.raises(
        RuntimeError,
        match=r"worst residual .* is \S+ \(particle \d+; tol=1e-08\); \d+ ran out of max_iterations=2",
    ):
        sphcore.smoothing_lengths(x, 1.0, max_iterations=2)


# -- small random problems (hypothesis, derandomized: the same draws every run) --------------------


def fixed(examples):
    return settings(
        max_examples=examples,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )


@st.composite
def problems(draw):
    dim = draw(st.sampled_from([1, 2, 3]))
    n = draw(st.integers(2, 100))
    seed = draw(st.integers(0, 2**32 - 1))
    layout = draw(st.sampled_from(["uniform", "clustered", "duplicates"]))
    rng = np.random.default_rng(seed)
    if layout == "uniform":
        x = rng.random((n, dim))
    elif layout == "clustered":
        centres = rng.random((2, dim))
        x = np.clip(centres[rng.integers(0, 2, n)] + 0.02 * rng.standard_normal((n, dim)), 0.0, 0.999)
    else:
        base = rng.random((max(1, 3 * n // 4), dim))
        x = base[rng.integers(0, len(base), n)]
    periodic = draw(st.booleans())
    m = rng.uniform(0.5, 2.0, n) if draw(st.booleans()) else np.ones(n)
    kernel = draw(st.sampled_from(CONTINUOUS))
    return x, m, (1.0 if periodic else None), kernel


@fixed(150)
@given(problem=problems(), eta=st.floats(1.0, 1.8))
def test_random_small_problems_self_consistent(problem, eta):
    x, m, box, kernel = problem
    dim = x.shape[1]
    try:
        h, rho = sphcore.smoothing_lengths(x, m, eta=eta, kernel=kernel, box=box)
    except ValueError as error:
        # Refused only where no h can solve it, which is checked here independently.
        k = sphcore.kernel(kernel)
        centre = k.sigma(dim) * k.f(0.0, dim)
        message = str(error)
        if "`eta` must exceed" in message:
            assert centre >= eta**dim
        elif "one point" in message:
            same = (x[:, None, :] == x[None, :, :]).all(axis=2)
            assert np.any(centre * (same @ m) >= eta**dim * m)
        elif "too large for these masses" in message:
            assert box is None and centre * m.sum() <= eta**dim * m.max()
        else:
            assert "too small" in message and box is not None, message
            cap = 1.0 / (2 * k.radius * (1 + 1e-4)) * (1 - 1e-12)
            rho_cap = brute_density(x, m, np.full(len(x), cap), kernel, box)
            assert np.any(rho_cap < m * (eta / cap) ** dim * (1 + 1e-9))
        return
    assert_self_consistent(x, m, h, rho, eta=eta, kernel=kernel, box=box)


@fixed(150)
@given(problem=problems(), data=st.data())
def test_random_small_problems_from_neighbours(problem, data):
    x, m, box, kernel = problem
    k = data.draw(st.integers(1, len(x) - 1))
    expected = brute_kth(x, k, box)
    radius = sphcore.kernel(kernel).radius
    try:
        h, rho = sphcore.smoothing_lengths(x, m, n_neighbours=k, kernel=kernel, box=box)
    except ValueError as error:
        if "at its own position" in str(error):
            assert np.any(expected == 0)
        else:
            assert "half the shortest period" in str(error) and np.any(expected > 0.5)
        return
    np.testing.assert_array_equal(h, expected / radius)
    np.testing.assert_allclose(rho, brute_density(x, m, h, kernel, box), rtol=RTOL, atol=0.0)


# -- bad inputs ------------------------------------------------------------------------------------

X = uniform(40, 3, seed=50)
M = np.full(40, 1 / 40)


@pytest.mark.parametrize(
    "options, error, pattern",
    [
        ({"masses": -M}, ValueError, r"`masses` must be finite and > 0, got -0\.025 at index 0"),
        ({"masses": np.where(np.arange(40) == 7, 0.0, M)}, ValueError, r"`masses` .* got 0\.0 at index 7"),
        ({"masses": np.where(np.arange(40) == 3, np.nan, M)}, ValueError, r"`masses` .* got nan at index 3"),
        ({"masses": M[:5]}, ValueError, r"`masses` must be a scalar or shape \(40,\)"),
        ({"masses": "heavy"}, TypeError, r"`masses`"),
        ({"positions": np.where(X > 0.9, np.nan, X)}, ValueError, r"`positions` must be finite, got nan"),
        ({"positions": np.zeros((40, 4))}, ValueError, r"`positions` must have shape \(N, D\)"),
        ({"positions": X[:, 0]}, ValueError, r"`positions` must have shape \(N, D\)"),
        ({"eta": 0.0}, ValueError, r"`eta` must be finite and > 0, got 0\.0"),
        ({"eta": -1.2}, ValueError, r"`eta` must be finite and > 0, got -1\.2"),
        ({"eta": np.nan}, ValueError, r"`eta` must be finite and > 0, got nan"),
        ({"eta": np.inf}, ValueError, r"`eta` must be finite and > 0, got inf"),
        ({"eta": True}, TypeError, r"`eta` must be a real number, got bool True"),
        ({"eta": "1.2"}, TypeError, r"`eta` must be a real number, got str '1\.2'"),
        ({"eta": 0.5}, ValueError, r"`eta` must exceed \(sigma_D f\(0\)\)\^\(1/D\) = 0\.682784 .* got 0\.5"),
        ({"n_neighbours": 0}, ValueError, r"`n_neighbours` must be an integer >= 1, got 0"),
        ({"n_neighbours": -3}, ValueError, r"`n_neighbours` must be an integer >= 1, got -3"),
        (
            {"n_neighbours": 40},
            ValueError,
            r"`n_neighbours` must be less than the number of particles \(40\).*got 40",
        ),
        ({"n_neighbours": 8.0}, TypeError, r"`n_neighbours` must be an integer >= 1, got float 8\.0"),
        ({"n_neighbours": True}, TypeError, r"`n_neighbours` must be an integer >= 1, got bool True"),
        (
            {"n_neighbours": 8, "eta": 1.2},
            ValueError,
            r"give `eta` or `n_neighbours`, not both: got eta=1\.2",
        ),
        (
            {"n_neighbours": 8, "h_guess": 0.1},
            ValueError,
            r"`h_guess` is only used .* not with `n_neighbours`",
        ),
        ({"tol": 0.0}, ValueError, r"`tol` must be in \(0, 0\.1\], got 0\.0"),
        ({"tol": 0.5}, ValueError, r"`tol` must be in \(0, 0\.1\], got 0\.5"),
        ({"tol": np.nan}, ValueError, r"`tol` must be in \(0, 0\.1\], got nan"),
        ({"tol": "tight"}, TypeError, r"`tol` must be a real number"),
        ({"max_iterations": 0}, ValueError, r"`max_iterations` must be an integer >= 1, got 0"),
        ({"max_iterations": 2.5}, TypeError, r"`max_iterations` must be an integer"),
        ({"h_guess": -0.1}, ValueError, r"`h_guess` must be finite and > 0, got -0\.1"),
        ({"h_guess": np.full(39, 0.1)}, ValueError, r"`h_guess` must be a scalar or have shape \(40,\)"),
        ({"box": 0.5}, ValueError, r"`positions` must lie in \[0, 0\.5\) on periodic axis"),
        ({"box": [1.0, 1.0]}, ValueError, r"`box` must have 3 entries"),
        ({"box": -1.0}, ValueError, r"`box` lengths must be finite and > 0"),
        ({"kernel": "no_such_kernel"}, ValueError, r"no_such_kernel"),
        ({"workers": 0}, ValueError, r"`workers` must be >= 1, or -1 for all cores, got 0"),
        ({"workers": 1.5}, TypeError, r"`workers` must be an integer"),
    ],
)
def test_bad_inputs_are_refused_naming_the_argument(options, error, pattern):
    arguments = {"positions": X, "masses": M, **options}
    with pytest.raises(error, match=pattern):
        sphcore.smoothing_lengths(arguments.pop("positions"), arguments.pop("masses"), **arguments)


def test_inputs_without_a_solution_are_refused():
    # Seven particles at one point: their own terms alone (7 sigma_3 f(0) = 2.23) exceed eta^3.
    x = np.concatenate([np.full((7, 3), 0.5), uniform(30, 3, seed=51)])
    with pytest.raises(ValueError, match=r"`positions` hold particles at one point .* 6 others"):
        sphcore.smoothing_lengths(x, 1.0)
    # One particle in open space: nothing but itself to sum.
    with pytest.raises(ValueError, match=r"`eta` 1\.2 is too large for these masses"):
        sphcore.smoothing_lengths(np.array([[0.3, 0.4]]), 1.0)
    # A small periodic box holding few particles: half the box does not reach enough mass.
    with pytest.raises(ValueError, match=r"`box` .* is too small for these particles"):
        sphcore.smoothing_lengths(uniform(3, 3, seed=52), 1.0, box=1.0)
    # Thirteen particles at one point have twelve neighbours at distance 0.
    with pytest.raises(ValueError, match=r"`n_neighbours`=12 gives h = 0 for 13 particles"):
        sphcore.smoothing_lengths(
            np.concatenate([np.full((13, 2), 0.5), uniform(30, 2, seed=53)]), 1.0, n_neighbours=12
        )
    # The k-th neighbour beyond half the box: no kernel support that long fits it.
    with pytest.raises(
        ValueError, match=r"`n_neighbours`=39 reaches beyond half the shortest period \(0\.5\)"
    ):
        sphcore.smoothing_lengths(X, M, n_neighbours=39, box=1.0)


def test_the_error_for_an_edge_jump_names_the_kernel_and_the_way_out():
    x = uniform(600, 3, seed=54)
    with pytest.raises(RuntimeError) as caught:
        sphcore.smoothing_lengths(x, 1.0, kernel="W_eps", box=1.0)
    message = str(caught.value)
    assert "'lorentzian' is discontinuous at its support edge (W(R h) / W(0) = 0.0099)" in message
    assert re.search(r"a larger tol, `n_neighbours`, or a kernel continuous at its edge", message)
