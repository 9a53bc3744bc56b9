"""Column integrals: ``Kernel.column(s, h, dim)``, W integrated along a line at distance s.

The reference is independent of the compiled quadrature: scipy's adaptive QUADPACK integrating
the plain-NumPy reference kernel's W along the line, split where the line crosses each knot (and,
for the peaked Lorentzians and exponentials, at points on their own length scale) so that each
piece is smooth. quad is asked for epsrel = 2e-14 and reaches a few ulp of each piece; the
assertions allow 1e-12 of the central column F(0, h), far below any use and far above both
quadratures' rounding. Near the support's edge, where F falls to zero, that is the scale that
matters: there the kernel itself is known only to the rounding of q = r / h.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from conftest import CASES, case_id, reference

pytestmark = pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")


def _line_breaks(name, params, s, h):
    """Where the line at distance s crosses the spheres q = const of each smooth piece, in t."""
    support = reference.radius(name, **params)
    radii = {support, *reference.knots(name, **params)}
    width = {"lorentzian": params.get("eps"), "lorentzian_smooth": params.get("eps")}.get(name)
    if name == "exponential":
        width = params["alpha"]
    if width is not None:
        radii |= {2.0 * width * 2.0**k for k in range(-3, 10) if 2.0 * width * 2.0**k < support}
    edges = {0.0}
    for q in radii:
        r = q * h
        if r > s:
            edges.add(math.sqrt((r - s) * (r + s)))
    # Towards t = 0 the line's q = sqrt(s^2 + t^2) turns sharply when s is small.
    top = min(e for e in edges if e > 0.0)
    t = max(s, 1e-9 * top)
    while s > 0 and t < top:
        edges.add(t)
        t *= 2.0
    return sorted(edges)


def _quad_column(name, params, s, h, dim):
    k = reference.kernel(name, **params)
    support = k.radius * h
    if s >= support:
        return 0.0
    edges = _line_breaks(name, params, s, h)
    total = 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        value, _ = integrate.quad(
            lambda t: float(k.W(math.sqrt(s * s + t * t), h, dim)), a, b, epsabs=0.0, epsrel=2e-14, limit=200
        )
        total += value
    return 2.0 * total


def _distances(support):
    """Distances from the centre to beyond the edge: 0, tiny, the knots' neighbourhoods, the edge."""
    return [
        0.0,
        1e-12,
        1e-6,
        0.01,
        0.3,
        0.5,
        0.999999,
        1.0,
        1.000001,
        1.5,
        0.99 * support,
        support * (1 - 1e-9),
    ]


@pytest.mark.parametrize("dim", (2, 3))
@pytest.mark.parametrize("case", CASES, ids=[case_id(c) for c in CASES])
def test_column_matches_adaptive_quadrature_of_the_reference_kernel(compiled, case, dim):
    name, params = case
    k = compiled.kernel(name, **params)
    h = 0.7
    distances = np.array([d * h for d in _distances(k.radius)])
    got = k.column(distances, h, dim)
    expected = np.array([_quad_column(name, params, float(s), h, dim) for s in distances])
    scale = expected[0]  # the central column F(0, h)
    assert scale > 0
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * scale)
    assert np.all(got >= 0)


@pytest.mark.parametrize("dim", (2, 3))
@pytest.mark.parametrize("case", CASES, ids=[case_id(c) for c in CASES])
def test_column_integrates_to_one_over_the_image(compiled, case, dim):
    """A projected particle's image holds all of it: the column integrated over the (dim - 1)-D
    plane of the image is 1 (2 pi int F s ds in 3 D, 2 int F ds in 2 D)."""
    name, params = case
    k = compiled.kernel(name, **params)
    # Graded towards the centre (a cusp there) and the edge (an edge jump: F ~ sqrt(R - s)).
    radius = k.radius
    edges = sorted(
        {0.0, radius, *reference.knots(name, **params)}
        | set(np.geomspace(1e-6, 0.5, 30) * radius)
        | set(radius * (1.0 - np.geomspace(1e-12, 0.5, 30)))
    )
    total = 0.0
    for a, b in zip(edges[:-1], edges[1:]):
        value, _ = integrate.quad(
            lambda s: float(k.column(s, 1.0, dim)) * (2 * math.pi * s if dim == 3 else 2.0),
            a,
            b,
            epsabs=0.0,
            epsrel=1e-13,
            limit=200,
        )
        total += value
    assert abs(total - 1.0) <= 1e-10


def test_column_closed_form_for_m4():
    """M4's central column in 3 D: 2 int_0^2 f(t) dt = 3/2, sigma_3 = 1/pi; and the column at the
    knot s = h, 2 int_0^sqrt(3) (2 - q)^3 / 4 dt, integrated by hand below (q = sqrt(1 + t^2))."""
    import sphcore

    k = sphcore.kernel("m4")
    assert k.column(0.0, 1.0) == pytest.approx(1.5 / math.pi, rel=1e-15, abs=0)
    # (2 - q)^3 / 4 = (8 - 12 q + 6 q^2 - q^3) / 4, with int q dt and int q^3 dt in closed form.
    t = math.sqrt(3.0)
    int_q = 0.5 * (t * 2.0 + math.asinh(t))  # int_0^t sqrt(1 + x^2) dx
    int_q2 = t + t**3 / 3.0
    int_q3 = t * (2.0 * t * t + 5.0) * 2.0 / 8.0 + 3.0 / 8.0 * math.asinh(t)  # int_0^t (1 + x^2)^(3/2) dx
    expected = 2.0 * (8.0 * t - 12.0 * int_q + 6.0 * int_q2 - int_q3) / 4.0 / math.pi
    assert k.column(1.0, 1.0) == pytest.approx(expected, rel=1e-13, abs=0)


@pytest.mark.parametrize("name", ["m4", "wendland_c4", "lorentzian"])
def test_column_scales_with_h_and_broadcasts(compiled, name):
    k = compiled.kernel(name)
    s = np.linspace(0.0, 2.2, 23)
    for dim in (2, 3):
        base = k.column(s, 1.0, dim)
        for h in (1e-3, 0.37, 250.0):
            # (s h) / h is s to an ulp, which the column's slope near the edge turns into a few
            # ulp of the central column.
            expected = base / h ** (dim - 1)
            np.testing.assert_allclose(k.column(s * h, h, dim), expected, rtol=0, atol=1e-14 * expected[0])
    grid = k.column(s[:, None], np.array([0.5, 1.0, 2.0]), 3)
    assert grid.shape == (23, 3)
    np.testing.assert_array_equal(grid[:, 1], k.column(s, 1.0, 3))
    assert isinstance(k.column(0.5, 1.0), float)
    assert k.column(k.radius * 1.0000001, 1.0) == 0.0


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda k: k.column(-0.1, 1.0), "`s`"),
        (lambda k: k.column(np.nan, 1.0), "`s`"),
        (lambda k: k.column([0.5, np.inf], 1.0), "`s` must be finite"),
        (lambda k: k.column(0.5, 0.0), "`h`"),
        (lambda k: k.column(0.5, np.inf), "`h`"),
        (lambda k: k.column(0.5, 1.0, 1), "`dim` must be 2 or 3"),
        (lambda k: k.column(0.5, 1.0, 4), "dim"),
        (lambda k: k.column([0.1, 0.2], [1.0, 1.0, 1.0]), "broadcast"),
    ],
)
def test_column_rejects_bad_input(compiled, call, match):
    with pytest.raises(ValueError, match=match):
        call(compiled.kernel("m4"))
    with pytest.raises(TypeError):
        compiled.kernel("m4").column("near", 1.0)
