"""The kernel property table, the printed-prefactor table and the Fourier transforms, against
closed forms and independent (scipy) quadrature."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import integrate, optimize

import sphcore
from sphcore.analysis import (
    fourier_sign,
    fourier_transform,
    kernel_properties,
    prefactor_table,
    prefactor_table_markdown,
    property_table_markdown,
)

EPS_VALUES = (0.01, 0.03, 0.1, 0.3, 1.0)
SURFACE = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}


@pytest.fixture(scope="module")
def table() -> list:
    return kernel_properties()


def _row(rows: list, name: str, dim: int):
    return next(r for r in rows if r.kernel == name and r.dim == dim)


# -- the printed prefactor and sigma_D of W_eps -------------------------------------------------
def _printed_integral(eps: float, dim: int) -> float:
    """The integral of the printed W_eps = delta_eps(|x|/d_W) / (S_D d_W^D) over R^D, in closed form."""
    if dim == 1:
        return math.atan(1 / eps) / math.pi
    if dim == 2:
        return eps * math.log(1 + 1 / eps**2) / (2 * math.pi)
    return eps / math.pi * (1 - eps * math.atan(1 / eps))


@pytest.mark.parametrize("eps", EPS_VALUES)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_prefactor_integrals_match_the_closed_forms(eps: float, dim: int) -> None:
    (row,) = prefactor_table([eps], [dim])
    assert row.integral == pytest.approx(_printed_integral(eps, dim), rel=1e-12)
    assert row.miss_factor * row.integral == pytest.approx(1.0, rel=1e-15)
    # sphcore's exact sigma_D is the printed one times the factor it misses by (d_W = 2h).
    assert row.sigma_printed == pytest.approx(1 / (SURFACE[dim] * 2.0**dim), rel=1e-15)
    assert row.sigma_exact == pytest.approx(row.sigma_printed * row.miss_factor, rel=1e-12)
    assert row.sigma_exact == sphcore.kernel("W_eps", eps=eps).sigma(dim)


def test_printed_prefactor_in_3d_at_eps_0_1_is_0_027() -> None:
    (row,) = prefactor_table([0.1], [3])
    assert row.integral == pytest.approx(0.0271482, rel=1e-5)
    assert row.miss_factor == pytest.approx(36.835, rel=1e-4)


@pytest.mark.parametrize("eps", EPS_VALUES)
def test_sigma_of_w_eps_against_the_closed_forms(eps: float) -> None:
    rows = kernel_properties([sphcore.kernel("lorentzian", eps=eps)])
    # With f(q) = delta_eps(q/2): sigma_D = 1 / (S_D int_0^2 f q^(D-1) dq).
    closed = {
        1: math.pi / (4 * math.atan(1 / eps)),
        2: 1 / (4 * eps * math.log(1 + 1 / eps**2)),
        3: 1 / (32 * eps * (1 - eps * math.atan(1 / eps))),
    }
    for row in rows:
        assert row.sigma == pytest.approx(closed[row.dim], rel=1e-12)


def test_sigma_3_of_w_eps_at_eps_0_1(table: list) -> None:
    assert _row(table, "lorentzian", 3).sigma == pytest.approx(
        1 / (3.2 * (1 - 0.1 * math.atan(10))), rel=1e-13
    )


def test_prefactor_markdown_has_a_row_per_eps_and_dim() -> None:
    rows = prefactor_table()
    text = prefactor_table_markdown(rows)
    assert len(rows) == len(EPS_VALUES) * 3
    assert sum(line.startswith("| ") for line in text.splitlines()) == len(rows) + 1  # header + rows
    assert "0.0271482" in text and "S_1 = 2" in text


# -- edge ratio, jumps, smoothness --------------------------------------------------------------
@pytest.mark.parametrize("eps", EPS_VALUES)
def test_edge_ratio_of_w_eps(eps: float) -> None:
    for row in kernel_properties([sphcore.kernel("lorentzian", eps=eps)], dims=[1, 3]):
        assert row.edge_ratio == pytest.approx(eps**2 / (1 + eps**2), rel=1e-13)


@pytest.mark.parametrize("eps", [0.03, 0.1, 1.0])
def test_edge_jumps_of_w_eps_in_closed_form(eps: float) -> None:
    # f(q) = delta_eps(d), d = q/2: f(R), f'(R) = delta'(1)/2 and f''(R) = delta''(1)/4; the jump
    # at the edge is 0 minus the inside value.
    f0 = eps / (math.pi * (eps**2 + 1))
    f1 = -eps / (math.pi * (eps**2 + 1) ** 2)
    f2 = eps * (6 - 2 * eps**2) / (math.pi * (1 + eps**2) ** 3) / 4
    for row in kernel_properties([sphcore.kernel("lorentzian", eps=eps)], dims=[1, 2, 3]):
        expected = [-row.sigma * f for f in (f0, f1, f2)]
        assert row.jump_edge == pytest.approx(expected, rel=1e-6)
        assert row.jump_origin == (0.0, 0.0, 0.0)
        assert row.smoothness_order == -1 and row.first_jump_q == 2.0


def test_jumps_of_the_printed_exponential() -> None:
    alpha = 0.3
    k = sphcore.kernel("exponential", alpha=alpha)
    (row,) = kernel_properties([k], dims=[3])
    # f = exp(-q/(2 alpha)): a cusp at 0, [W'] = 2 sigma f'(0+) = -sigma/alpha; at the edge the
    # inside values of W, W', W'' are sigma e^(-1/alpha) (1, -1/(2 alpha), 1/(4 alpha^2)).
    assert row.jump_origin[1] == pytest.approx(-row.sigma / alpha, rel=1e-6)
    edge = row.sigma * math.exp(-1 / alpha)
    assert row.jump_edge == pytest.approx([-edge, edge / (2 * alpha), -edge / (4 * alpha**2)], rel=1e-6)
    assert row.edge_ratio == pytest.approx(math.exp(-1 / alpha), rel=1e-13)


def test_smooth_kernels_show_no_low_order_jumps(table: list) -> None:
    for name in ("m4", "m5", "m6", "wendland_c2", "wendland_c4", "wendland_c6", "lorentzian_smooth"):
        for dim in (1, 2, 3):
            row = _row(table, name, dim)
            assert row.jump_edge == (0.0, 0.0, 0.0), (name, dim)
            assert row.jump_origin == (0.0, 0.0, 0.0), (name, dim)
            assert row.edge_ratio == pytest.approx(0.0, abs=1e-15)
    assert _row(table, "lorentzian_smooth", 3).smoothness_order is None
    assert _row(table, "m4", 3).smoothness_order == 2
    assert _row(table, "m6", 1).smoothness_order == 4


def test_gaussian_truncation_step(table: list) -> None:
    row = _row(table, "gaussian", 3)
    assert row.edge_ratio == pytest.approx(math.exp(-9), rel=1e-12)
    assert row.jump_edge[0] == pytest.approx(-row.sigma * math.exp(-9), rel=1e-6)


# -- moments and resolution ---------------------------------------------------------------------
def _scipy_moment(k: sphcore.Kernel, order: int, dim: int) -> float:
    total = 0.0
    for a, b in zip(k.knots[:-1], k.knots[1:]):
        value, _ = integrate.quad(
            lambda q: float(k.f(q, dim)) * q ** (order + dim - 1),
            a,
            b,
            epsabs=0,
            epsrel=1e-13,
            limit=400,
            points=[p for p in (0.01, 0.02, 0.05, 0.1, 0.2) if a < p < b] or None,
        )
        total += value
    return SURFACE[dim] * k.sigma(dim) * total


@pytest.mark.parametrize(
    "name", ["m4", "wendland_c4", "gaussian", "lorentzian", "exponential", "lorentzian_smooth"]
)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_moments_against_scipy(table: list, name: str, dim: int) -> None:
    row = _row(table, name, dim)
    k = sphcore.kernel(name)
    assert row.moment2 == pytest.approx(_scipy_moment(k, 2, dim), rel=1e-11)
    assert row.moment4 == pytest.approx(_scipy_moment(k, 4, dim), rel=1e-11)
    assert row.resolution_ratio == pytest.approx(k.radius / (2 * math.sqrt(row.moment2 / dim)), rel=1e-15)


def test_moments_and_resolution_of_m4_in_closed_form(table: list) -> None:
    # M4 in 3D: int |x|^2 W = 9/10 (so H/h = sqrt(10/3), Dehnen & Aly 2012). In 1D, M4 is the
    # density of a sum of four independent U(-1/2, 1/2), so its variance is 4/12.
    assert _row(table, "m4", 3).moment2 == pytest.approx(0.9, rel=1e-14)
    assert _row(table, "m4", 3).resolution_ratio == pytest.approx(math.sqrt(10 / 3), rel=1e-13)
    assert _row(table, "m4", 1).moment2 == pytest.approx(1 / 3, rel=1e-14)
    # Its fourth moment: 4 E[X^4] + 6 * 6 E[X^2]^2 = 4/80 + 36/144 = 3/10.
    assert _row(table, "m4", 1).moment4 == pytest.approx(0.3, rel=1e-14)


def test_no_positive_kernel_has_a_zero_second_moment(table: list) -> None:
    for row in table:
        assert row.moment2 > 0.05, row.label


# -- Fourier transforms -------------------------------------------------------------------------
def _bspline_3d(n: int, k: np.ndarray) -> np.ndarray:
    """3D transform of the radial profile of M_n (n unit boxes convolved): in 1D it is
    sinc(k/2)^n, and W^_3(k) = -(1/k) d/dk W^_1 up to the factor fixed by W^_3(0) = 1."""
    x = k / 2
    sinc = np.sin(x) / x
    dsinc = (x * np.cos(x) - np.sin(x)) / x**2 / 2
    return -(12.0 / n) / k * n * sinc ** (n - 1) * dsinc


@pytest.mark.parametrize(("name", "n"), [("m4", 4), ("m5", 5), ("m6", 6)])
def test_bspline_fourier_transforms_in_closed_form(name: str, n: int) -> None:
    k = np.linspace(0.1, 40.0, 800)
    assert fourier_transform(name, k, 3) == pytest.approx(_bspline_3d(n, k), abs=1e-12)
    # In 1D the B-spline's transform is sinc(k/2)^n.
    assert fourier_transform(name, k, 1) == pytest.approx(np.sinc(k / (2 * np.pi)) ** n, abs=1e-12)


def _scipy_transform(k: sphcore.Kernel, wave: float) -> float:
    """(4 pi sigma_3 / k) int_0^R f(r) r sin(k r) dr with scipy's QAWO (weight='sin')."""
    total = 0.0
    for a, b in zip(k.knots[:-1], k.knots[1:]):
        value, _ = integrate.quad(lambda r: float(k.f(r, 3)) * r, a, b, weight="sin", wvar=wave, limit=400)
        total += value
    return 4 * math.pi * k.sigma(3) * total / wave


@pytest.mark.parametrize(
    ("name", "params"),
    [
        ("m4", {}),
        ("gaussian", {}),
        ("lorentzian", {"eps": 0.1}),
        ("lorentzian_smooth", {"eps": 0.3}),
        ("exponential", {}),
        ("wendland_c2", {}),
    ],
)
@pytest.mark.parametrize("wave", [0.5, 3.0, 7.5, 20.0, 37.0])
def test_fourier_transform_against_scipy(name: str, params: dict, wave: float) -> None:
    k = sphcore.kernel(name, **params)
    assert float(fourier_transform(k, [wave], 3)[0]) == pytest.approx(_scipy_transform(k, wave), abs=1e-10)


def test_fourier_transform_of_the_gaussian_is_gaussian() -> None:
    # exp(-q^2) normalised has transform exp(-k^2/4); the truncation at q = 3 changes it by O(e^-9).
    k = np.linspace(0.0, 4.0, 41)
    assert fourier_transform("gaussian", k, 3) == pytest.approx(np.exp(-(k**2) / 4), abs=2e-3)
    assert fourier_transform("gaussian", [0.0], 3)[0] == pytest.approx(1.0, abs=1e-14)


def test_m4_transform_first_goes_negative_at_two_pi() -> None:
    # Verified, not assumed: sinc(k/2)^4 has a fourth-order zero at k = 2 pi and rises after it, so
    # W^_3 = -(3/k) d/dk sinc^4 turns negative there (Dehnen & Aly 2012: the B-splines admit the
    # pairing instability).
    sign = fourier_sign("m4")
    assert sign.negative
    assert sign.first_negative_k == pytest.approx(
        2 * math.pi, abs=max(10 * sign.first_negative_uncertainty, 1e-9)
    )
    assert sign.min_ratio == pytest.approx(
        float(np.min(_bspline_3d(4, np.linspace(6.3, 12.5, 20001)))), abs=1e-7
    )
    assert float(fourier_transform("m4", [sign.k_at_min], 3)[0]) < -5e-4


def test_m5_transform_first_goes_negative_at_the_minimum_of_sinc() -> None:
    # sinc(k/2)^5 changes sign at 2 pi (W^_3 >= 0 there); W^_3 < 0 starts where sinc(k/2) has its
    # first minimum, tan(k/2) = k/2.
    root = 2 * optimize.brentq(lambda x: math.tan(x) - x, math.pi + 0.1, 1.5 * math.pi - 1e-9)
    sign = fourier_sign("m5")
    assert sign.first_negative_k == pytest.approx(root, rel=1e-10)
    assert sign.first_negative_uncertainty < 1e-9


def test_m6_crossing_is_bracketed_honestly() -> None:
    sign = fourier_sign("m6")
    assert sign.negative
    assert abs(sign.first_negative_k - 2 * math.pi) <= sign.first_negative_uncertainty
    assert sign.first_negative_uncertainty < 0.02


@pytest.mark.parametrize("name", ["wendland_c2", "wendland_c4", "wendland_c6"])
def test_wendland_transforms_stay_non_negative(name: str) -> None:
    sign = fourier_sign(name)
    assert not sign.negative
    assert sign.min_ratio > 0 and sign.first_negative_k is None
    assert sign.noise < 1e-13


def test_w_eps_transform_goes_negative_and_scipy_agrees() -> None:
    k = sphcore.kernel("lorentzian", eps=0.1)
    sign = fourier_sign(k)
    assert sign.negative
    assert _scipy_transform(k, sign.k_at_min) < 0
    before = sign.first_negative_k - 0.05
    after = sign.first_negative_k + 0.05
    assert _scipy_transform(k, before) > 0 > _scipy_transform(k, after)


def test_fourier_rejects_other_dimensions() -> None:
    with pytest.raises(ValueError, match="`dim` must be 1 or 3 for the Fourier transform, got 2"):
        fourier_transform("m4", [1.0], 2)
    with pytest.raises(ValueError, match="`k_max` must be finite and > 0"):
        fourier_sign("m4", k_max=-1.0)


# -- the table as a whole -----------------------------------------------------------------------
def test_table_covers_every_kernel_and_dimension(table: list) -> None:
    assert len(table) == 3 * len(sphcore.kernel_names())
    assert {r.kernel for r in table} == set(sphcore.kernel_names())
    for row in table:
        assert (row.fourier is not None) == (row.dim == 3)
        assert row.sigma == sphcore.kernel(row.kernel).sigma(row.dim)


def test_table_serialises_to_json(table: list) -> None:
    data = json.loads(json.dumps([r.as_dict() for r in table]))
    m4 = next(d for d in data if d["kernel"] == "m4" and d["dim"] == 3)
    assert m4["fourier"]["negative"] is True
    assert m4["jump_edge"] == [0.0, 0.0, 0.0]
    assert json.loads(json.dumps([r.as_dict() for r in prefactor_table()]))[0]["eps"] == 0.01


def test_markdown_lists_every_row(table: list) -> None:
    text = property_table_markdown(table)
    assert sum(line.startswith("| ") for line in text.splitlines()) == len(table) + 1
    for name in sphcore.kernel_names():
        assert f"| {name}" in text
    assert "never (k ≤ 40)" in text  # the Wendland kernels


def test_narrowing_by_kernel_and_dimension() -> None:
    rows = kernel_properties(["m4", sphcore.kernel("W_eps", eps=0.01)], dims=[1])
    assert [(r.label, r.dim) for r in rows] == [("m4", 1), ("lorentzian(eps=0.01)", 1)]
    assert all(r.fourier is None for r in rows)
    with pytest.raises(ValueError, match="`dims` must hold 1, 2 or 3, got 4"):
        kernel_properties(["m4"], dims=[4])
