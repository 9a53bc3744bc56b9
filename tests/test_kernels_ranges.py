"""Kernels at the ends of their parameter and smoothing-length ranges.

Closed-form normalisations that cancel or overflow, quadrature panels that do not resolve a narrow
kernel, and dimensional values that turn 0 * inf into NaN only show at extreme parameters; these
tests sweep the accepted ranges end to end. The reference values come from quadratures written
here (scipy's Gauss-Legendre nodes on panels graded to the kernel's own width), independent of
both implementations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import DIMS, reference
from scipy import integrate

import sphcore

IMPLEMENTATIONS = ("compiled", "reference")


def _make(impl, name, **params):
    return sphcore.kernel(name, **params) if impl == "compiled" else reference.kernel(name, **params)


# -- W_eps in 3D at large eps ---------------------------------------------------------------------


def _lorentzian_sigma3(eps):
    """sigma_3 = 1 / (4 pi 2^3 int_0^1 eps d^2 / (pi (eps^2 + d^2)) dd), the integral taken as
    int_0^1 d^2 / (1 + (d/eps)^2) dd / eps, which has no cancellation at any eps >= 1."""
    integral, _ = integrate.quad(lambda d: d * d / (1.0 + (d / eps) ** 2), 0.0, 1.0, epsabs=0.0, epsrel=2e-14)
    return 1.0 / (4.0 * math.pi * 8.0 * integral / (math.pi * eps))


@pytest.mark.parametrize("impl", IMPLEMENTATIONS)
@pytest.mark.parametrize("eps", [2.0, 10.0, 1e3, 1e6, 1e8, 1e20])
def test_lorentzian_sigma3_does_not_cancel_at_large_eps(impl, eps):
    k = _make(impl, "lorentzian", eps=eps)
    assert k.sigma(3) == pytest.approx(_lorentzian_sigma3(eps), rel=1e-13)


@pytest.mark.parametrize("impl", IMPLEMENTATIONS)
def test_lorentzian_tends_to_the_uniform_ball_at_large_eps(impl):
    # f -> 1 / (pi eps) on d = q/2 <= 1, so W -> 1 / (volume of the ball of radius 2h) = 3 / (32 pi h^3)
    # in 3D, 1 / (4 pi h^2) in 2D and 1 / (4 h) in 1D; the corrections are O(1/eps^2).
    k = _make(impl, "lorentzian", eps=1e8)
    assert k.W(0.5, 1.0, 3) == pytest.approx(3.0 / (32.0 * math.pi), rel=1e-14)
    assert k.W(1.5, 1.0, 2) == pytest.approx(1.0 / (4.0 * math.pi), rel=1e-14)
    assert k.W(0.0, 1.0, 1) == pytest.approx(0.25, rel=1e-14)
    for dim in DIMS:
        assert k.W(0.0, 2.0, dim) == pytest.approx(k.W(3.9, 2.0, dim), rel=1e-14)
