"""The measured smoothness class against what each kernel's mathematics says it is."""

from __future__ import annotations

import pytest

import sphcore
from sphcore.analysis import jumps, smoothness

# (kernel, params, dim) -> (class, where the first jump is). From the formulas: B-spline M_n is
# C^(n-2) with jumps at its knots (M4, M6 have a knot at the origin, M5 at q = 1/2); Wendland C^k
# (1D and 3D forms alike) first jumps at order k+1 at the origin through its t^(k+1) term; the
# paper's W1 = M4/1.5 and W2 = 1D Wendland C2; W_eps, W3 and the truncated Gaussian do not vanish
# at their edge; the bump-tapered Lorentzian has no jump at any order.
EXPECTED = [
    ("cubic_spline_liu", {}, 3, 2, 0.0),
    ("quartic_spline_efg", {}, 3, 2, 0.0),
    ("m4", {}, 1, 2, 0.0),
    ("m4", {}, 3, 2, 0.0),
    ("m5", {}, 3, 3, 0.5),
    ("m6", {}, 3, 4, 0.0),
    ("wendland_c2", {}, 3, 2, 0.0),
    ("wendland_c4", {}, 3, 4, 0.0),
    ("wendland_c6", {}, 3, 6, 0.0),
    ("wendland_c2", {}, 1, 2, 0.0),
    ("wendland_c4", {}, 1, 4, 0.0),
    ("wendland_c6", {}, 1, 6, 0.0),
    ("lorentzian", {"eps": 0.1}, 3, -1, 2.0),
    ("lorentzian", {"eps": 0.01}, 2, -1, 2.0),
    ("exponential", {}, 3, -1, 2.0),
    ("exponential", {"squared": True}, 3, -1, 2.0),
    ("gaussian", {}, 3, -1, 3.0),
]


@pytest.mark.parametrize(("name", "params", "dim", "order", "where"), EXPECTED)
def test_class_and_place_of_first_jump(name: str, params: dict, dim: int, order: int, where: float) -> None:
    result = smoothness(name, dim, **params)
    assert result.order == order, str(result)
    assert result.first_jump is not None and result.first_jump.q == pytest.approx(where)


@pytest.mark.parametrize("eps", [0.01, 0.1, 0.3, 1.0])
@pytest.mark.parametrize("dim", [1, 3])
def test_bump_tapered_lorentzian_has_no_jump(eps: float, dim: int) -> None:
    result = smoothness("lorentzian_smooth", dim, eps=eps)
    assert result.order is None, str(result)
    assert str(result).startswith("C^inf")


def test_measured_jumps_match_the_formulas() -> None:
    # M4: f''' = 4.5 on (0, 1) and -1.5 on (1, 2) ... so the jumps are 2*4.5 at 0 (mirrored),
    # -1.5 - 4.5 = -6 at q = 1 and +1.5 at the edge.
    found = {(j.q, j.order): j.jump for j in jumps("m4", 3)}
    assert found[(0.0, 3)] == pytest.approx(9.0, rel=1e-8)
    assert found[(1.0, 3)] == pytest.approx(-6.0, rel=1e-8)
    assert found[(2.0, 3)] == pytest.approx(1.5, rel=1e-8)
    # W_eps jumps by -f(R) at its edge: eps/(pi(eps^2 + 1)).
    eps = 0.1
    edge = {(j.q, j.order): j.jump for j in jumps("lorentzian", 3, eps=eps)}
    assert edge[(2.0, 0)] == pytest.approx(-eps / (3.141592653589793 * (eps**2 + 1)), rel=1e-10)
    # The printed W3 has a cusp at the origin: f'(0+) = -1/(2 alpha), mirrored to a jump of -1/alpha.
    cusp = {(j.q, j.order): j.jump for j in jumps("exponential", 3, alpha=0.3)}
    assert cusp[(0.0, 1)] == pytest.approx(-1 / 0.3, rel=1e-8)


def test_kernel_table_lists_every_kernel() -> None:
    table = sphcore.analysis.kernel_table()
    for name in sphcore.kernel_names():
        assert name in table
    assert "C^inf" in table and "0.0099" in table  # lorentzian_smooth; eps^2/(1+eps^2) at eps = 0.1


def test_cli_prints_the_table(capsys: pytest.CaptureFixture[str]) -> None:
    from sphcore.cli import main

    assert main(["kernels"]) == 0
    out = capsys.readouterr().out
    assert "0.318309886183791" in out  # sigma_3 of M4 = 1/pi to 15 digits
