"""Fuzzing against the brute-force NumPy reference: over 10,000 random small problems per run.

Each problem (hypothesis, derandomized, so every run draws the same ones) has D in 1..3, N in
0..60 particles laid out uniformly, in clusters, as duplicates or on a lattice, a random kernel
with random parameters, random periodic axes, one h or h per particle in every h mode, random
volume and field scales, and queries on particles, inside and outside the cloud. Every compiled
result must equal the reference to rounding, or be the documented NaN where no particle is in
reach after normalisation; nothing else is accepted.

Tolerances: the reference and the compiled code sum the same terms in other orders, so a result
may differ by a few ulps of the sum of its terms' magnitudes (``sum_j V_j |A_j| W_j``, and the
same with |grad W| for gradients, each with the kernel's sensitivity to the rounding of the
separations, which is large in steep tails): 1e-12 of that. Corrected results are solutions of
small systems, whose rounding grows with the condition number and with the cancellation of the
field's mean: 1e-10 times the condition number of the natural scale. A query whose correction
matrix has a condition number near ``max_condition`` (or that one side finds singular and the
other nearly so) may take either branch; there both answers are accepted, each checked finite.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import interp_reference as ref
import sphcore
from conftest import CANONICAL_NAMES

TOL = 1e-12


def fuzz(examples: int) -> settings:
    """Fixed draws (derandomized), no example database, no deadline: the same problems every run."""
    return settings(
        max_examples=examples,
        derandomize=True,
        deadline=None,
        database=None,
        report_multiple_bugs=False,
        suppress_health_check=list(HealthCheck),
    )


@st.composite
def kernels(draw):
    name = draw(st.sampled_from(CANONICAL_NAMES))
    if name == "exponential":
        params = {"alpha": draw(st.floats(0.05, 3.0)), "squared": draw(st.booleans())}
    elif name in ("lorentzian", "lorentzian_smooth"):
        params = {"eps": draw(st.floats(0.01, 3.0))}
    else:
        params = {}
    return name, params


@st.composite
def problems(draw, *, queries=True):
    dim = draw(st.integers(1, 3))
    n = draw(st.integers(0, 60))
    name, params = draw(kernels())
    radius = ref.reference.radius(name, **params)
    periodic = draw(st.lists(st.booleans(), min_size=dim, max_size=dim))
    layout = draw(st.sampled_from(["uniform", "clustered", "duplicates", "lattice"]))
    h_kind = draw(st.sampled_from(["constant", "scatter", "gather", "symmetric"]))
    query_kind = draw(st.sampled_from(["random", "particles", "outside", "mixed"]))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)

    if layout == "uniform":
        x = rng.random((n, dim))
    elif layout == "clustered":
        centres = rng.random((3, dim))
        x = centres[rng.integers(0, 3, n)] + 0.03 * rng.standard_normal((n, dim))
    elif layout == "duplicates":
        base = rng.random((max(1, n // 3), dim))
        x = base[rng.integers(0, len(base), n)]
    else:
        side = max(1, round(max(n, 1) ** (1 / dim)))
        grid = np.stack(np.meshgrid(*[np.arange(side)] * dim, indexing="ij"), -1).reshape(-1, dim)
        x = (grid[:n] + 0.5) / side
        n = len(x)
    x = np.mod(x, 1.0)  # periodic axes take [0, 1); open ones too, for simplicity
    x[x >= 1.0] = 0.0
    box = [1.0 if p else None for p in periodic]

    # Support radius R h <= 0.45 of the box, so the box always fits twice the support.
    h_max = 0.45 / radius
    h_base = h_max * float(np.exp(rng.uniform(np.log(0.05), 0.0)))
    h_query = None
    if h_kind == "constant":
        h, h_mode = h_base, "scatter"
    else:
        h = h_base * np.exp(rng.uniform(-1.5, 0.0, n))
        h_mode = h_kind
    volumes = rng.uniform(0.5, 1.5, n) / max(n, 1) * 10.0 ** rng.uniform(-20, 20)
    nf = int(rng.integers(1, 3))
    values = rng.standard_normal((n, nf)) * 10.0 ** rng.uniform(-10, 10) + rng.standard_normal(nf)

    if not queries:
        return dict(
            dim=dim,
            x=x,
            h=h,
            h_mode=h_mode,
            box=box,
            kernel=name,
            params=params,
            volumes=volumes,
            values=values,
            rng=rng,
        )
    m = int(rng.integers(0, 12))
    if query_kind == "particles" and n:
        at = x[rng.integers(0, n, m)]
    elif query_kind == "outside":
        at = rng.uniform(-3.0, 4.0, (m, dim))
    elif query_kind == "mixed" and n:
        at = np.concatenate([x[rng.integers(0, n, m // 2)], rng.uniform(-0.5, 1.5, (m - m // 2, dim))])
    else:
        at = rng.random((m, dim))
    if h_mode in ("gather", "symmetric"):
        h_query = h_base * np.exp(rng.uniform(-1.5, 0.0, len(at)))
    return dict(
        dim=dim,
        x=x,
        h=h,
        h_mode=h_mode,
        h_query=h_query,
        box=box,
        kernel=name,
        params=params,
        volumes=volumes,
        values=values,
        at=at,
        rng=rng,
    )


def magnitudes(p, at, values, h_query):
    """Per query, the scales of the sums: sum_j V_j |A_j| (W_j + r_j |dW/dr|_j) and
    sum_j V_j |A_j| (|dW/dr|_j + r_j |d2W/dr2|_j), and the same without |A_j|. The terms in r_j
    are the kernel's sensitivity to the rounding of the separations (large in steep tails)."""
    box = [b if b else 0.0 for b in p["box"]]
    dx = ref.separations(p["x"], at, box)
    hij = ref.pair_h(p["h"], h_query, p["h_mode"], len(at), len(p["x"]))
    w, _, support = ref.pair_kernel(p["kernel"], p["params"], dx, hij)
    r = np.sqrt(np.sum(dx * dx, axis=-1))
    dim = p["dim"]
    slope = np.abs(ref.reference.dWdr(p["kernel"], r, hij, dim, **p["params"]))
    curvature = np.abs(ref.reference.d2Wdr2(p["kernel"], r, hij, dim, **p["params"]))
    vw = p["volumes"][None, :] * np.where(support, w + r * slope, 0.0)
    vg = p["volumes"][None, :] * np.where(support, slope + r * curvature, 0.0)
    absolute = np.abs(values)
    return vw @ absolute, vg @ absolute, vw.sum(axis=1), vg.sum(axis=1)


def check(got, expected, scale):
    """got == expected to TOL * scale (broadcast per query), NaN exactly where expected is."""
    got, expected = np.asarray(got), np.asarray(expected)
    assert got.shape == expected.shape
    np.testing.assert_array_equal(np.isnan(got), np.isnan(expected))
    finite = ~np.isnan(expected)
    assert np.all(np.isfinite(got[finite]))
    scale = np.broadcast_to(scale, expected.shape)
    np.testing.assert_array_less(np.abs(got - expected)[finite], TOL * scale[finite] + 1e-300)


def reference(p, at, h_query, **options):
    return ref.summation(
        p["x"],
        p["values"],
        p["h"],
        at,
        volumes=p["volumes"],
        kernel=p["kernel"],
        params=p["params"],
        box=[b if b else 0.0 for b in p["box"]],
        h_mode=p["h_mode"],
        h_query=h_query,
        **options,
    )


def common(p):
    return dict(kernel=sphcore.kernel(p["kernel"], **p["params"]), box=p["box"], h_mode=p["h_mode"])


@fuzz(3000)
@given(problems())
def test_interpolate(p):
    at, hq = p["at"], p["h_query"]
    vw_a, _, vw, _ = magnitudes(p, at, p["values"], hq)
    for options in ({}, {"normalize": True}):
        got, diag = sphcore.interpolate(
            p["x"],
            p["values"],
            p["h"],
            at,
            volumes=p["volumes"],
            h_query=hq,
            diagnostics=True,
            **common(p),
            **options,
        )
        values, _, count, s0, _ = reference(p, at, hq, **options)
        if options:
            with np.errstate(divide="ignore", invalid="ignore"):
                scale = np.where(vw[:, None] > 0, vw_a / vw[:, None], 0.0)
            check(got, values, scale)
        else:
            check(got, values, vw_a)
        np.testing.assert_array_equal(diag.neighbours, count)
        check(diag.kernel_sum, s0, vw)


def corrected_check(got_v, got_g, cond, exp_v, exp_g, exp_cond, natural_v, natural_g, max_condition=1e10):
    """Corrected values and gradients: either branch accepted near the fallback threshold."""
    for i in range(len(exp_cond)):
        near = not (exp_cond[i] < max_condition / 1e3 or exp_cond[i] > max_condition * 1e3)
        near = near or (np.isinf(cond[i]) != np.isinf(exp_cond[i]) and min(cond[i], exp_cond[i]) > 1e8)
        if near:
            for array in (got_v, got_g):
                if array is not None:
                    assert np.all(np.isfinite(array[i])) or np.all(np.isnan(array[i]))
            continue
        if np.isfinite(exp_cond[i]):
            np.testing.assert_allclose(cond[i], exp_cond[i], rtol=1e-6)
        else:
            assert np.isinf(cond[i]) or np.isnan(cond[i]) == np.isnan(exp_cond[i])
        amplification = max(1.0, exp_cond[i]) if np.isfinite(exp_cond[i]) else 1.0
        # The corrected sums cancel the field's mean (and G's sum cancels), a hundredfold more
        # rounding than the plain sums' at most.
        amplification *= 100
        if got_v is not None:
            check(got_v[i], exp_v[i], amplification * max(natural_v[i], np.max(np.abs(exp_v[i]))))
        if got_g is not None:
            check(got_g[i], exp_g[i], amplification * max(natural_g[i], np.max(np.abs(exp_g[i]))))


@fuzz(3000)
@given(problems())
def test_gradient(p):
    at, hq = p["at"], p["h_query"]
    _, vg_a, vw, vg = magnitudes(p, at, p["values"], hq)
    amax = np.max(np.abs(p["values"]), initial=0.0)
    h_min = float(
        np.min(np.concatenate([np.ravel(p["h"]), np.ravel(hq if hq is not None else [])]), initial=1.0)
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        shepard_scale = np.where(vw[:, None] > 0, (vg_a + amax * vg[:, None]) / vw[:, None], 0.0)  # (M, F)
    for options in ({}, {"normalize": True}, {"correction": "bonet_lok"}, {"correction": "linear"}):
        got, diag = sphcore.gradient(
            p["x"],
            p["values"],
            p["h"],
            at,
            volumes=p["volumes"],
            h_query=hq,
            diagnostics=True,
            **common(p),
            **options,
        )
        _, grads, count, _, cond = reference(p, at, hq, **options)
        np.testing.assert_array_equal(diag.neighbours, count)
        if "correction" not in options:
            check(got, grads, (shepard_scale if options else vg_a)[:, :, None])
            continue
        # The natural scale of a corrected gradient: the field's size over the smallest length.
        natural = np.maximum(np.max(shepard_scale, axis=1, initial=0.0), amax / h_min)
        corrected_check(None, got, diag.condition, None, grads, cond, None, natural)
    got_v, diag = sphcore.interpolate(
        p["x"],
        p["values"],
        p["h"],
        at,
        volumes=p["volumes"],
        h_query=hq,
        diagnostics=True,
        correction="linear",
        **common(p),
    )
    values, _, _, _, cond = reference(p, at, hq, correction="linear")
    corrected_check(got_v, None, diag.condition, values, None, cond, np.full(len(at), amax), None)


@fuzz(2000)
@given(problems())
def test_density(p):
    masses = p["volumes"]
    # At the particles (each in its own sum; a query's h is then the particle's), and at points.
    for at, hq in ((None, None), (p["at"], p["h_query"])):
        got = sphcore.density(p["x"], masses, p["h"], at=at, h_query=hq, **common(p))
        points = p["x"] if at is None else at
        expected = ref.density(
            p["x"],
            masses,
            p["h"],
            points,
            kernel=p["kernel"],
            params=p["params"],
            box=[b if b else 0.0 for b in p["box"]],
            h_mode=p["h_mode"],
            h_query=hq,
        )
        _, _, vw, _ = magnitudes(p, points, np.ones((len(p["x"]), 1)), hq)
        check(got, expected, vw)


@fuzz(2000)
@given(problems(queries=False), st.integers(1, 5), st.sampled_from(["scatter", "gather"]), st.booleans())
def test_to_grid(p, side, method, normalize):
    dim = p["dim"]
    rng = p["rng"]
    if np.ndim(p["h"]) and p["h_mode"] != "scatter":
        p["h_mode"] = "scatter"  # to_grid takes no h_query; scatter is the grid's convention
    lo = rng.uniform(-0.5, 0.8, dim)
    bounds = np.stack([lo, lo + rng.uniform(0.05, 1.5, dim)], axis=1)
    shape = tuple(int(s) for s in rng.integers(1, side + 1, dim))
    got = sphcore.to_grid(
        p["x"],
        p["values"],
        p["h"],
        bounds,
        shape,
        volumes=p["volumes"],
        method=method,
        normalize=normalize,
        **common(p),
    )
    points = sphcore.grid_points(bounds, shape)
    values, _, _, _, _ = reference(p, points, None, normalize=normalize)
    vw_a, _, vw, _ = magnitudes(p, points, p["values"], None)
    if normalize:
        with np.errstate(divide="ignore", invalid="ignore"):
            vw_a = np.where(vw[:, None] > 0, vw_a / vw[:, None], 0.0)
    check(got.reshape(values.shape), values, vw_a)


@pytest.mark.parametrize("name", CANONICAL_NAMES)
def test_every_kernel_is_drawn(name):
    """The fuzzing covers every kernel of the registry (a new kernel must be added to
    CANONICAL_NAMES in conftest.py)."""
    assert name in sphcore.kernel_names()
    assert sorted(CANONICAL_NAMES) == sorted(sphcore.kernel_names())
