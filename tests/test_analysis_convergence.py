"""The convergence study's arithmetic: local slopes, the asymptotic range, and the orders pooled
over realisations, on made-up errors whose answers are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sphcore.analysis import convergence as conv


def _case(h: list[float], rows: list[list[float]]) -> conv.ConvergenceCase:
    case = conv.ConvergenceCase(1, "m4", {}, None, 0.0, "plain", "value")
    case.resolutions = [round(1 / x) for x in h]
    case.h = h
    case.l2_realisations = rows
    case.linf = [3 * x for x in rows[0]]
    case.finish()
    return case


def test_local_slopes_of_a_power_law() -> None:
    h = [0.1, 0.05, 0.025]
    assert conv.local_slopes(h, [2 * x**2 for x in h]) == pytest.approx([2.0, 2.0], abs=1e-12)


def test_asymptotic_start() -> None:
    assert conv.asymptotic_start([2.0, 2.05, 1.95, 2.0]) == 0
    # the coarse pairs are pre-asymptotic: the run starts where the slopes settle
    assert conv.asymptotic_start([1.2, 1.7, 1.95, 2.0]) == 2
    # an error that levels off: the finest slopes disagree
    assert conv.asymptotic_start([1.9, 1.2, 0.24, 0.03]) is None
    assert conv.asymptotic_start([0.1, 0.0 + conv.ASYMPTOTIC_TOLERANCE + 0.1]) is None
    assert conv.asymptotic_start([1.0]) is None  # one pair is no evidence
    assert conv.asymptotic_start([2.0, float("nan"), 2.0, 2.0]) == 2


def test_realisations_are_pooled_and_their_orders_spread() -> None:
    h = [0.1, 0.05, 0.025, 0.0125]
    rows = [[c * x**p for x in h] for c, p in ((1.0, 1.9), (2.0, 2.0), (0.5, 2.1))]
    case = _case(h, rows)
    np.testing.assert_allclose(case.l2, np.sqrt(np.mean(np.square(rows), axis=0)), rtol=1e-14)
    assert case.asymptotic and case.fit_from == 0 and case.realisations == 3
    assert case.order_l2_mean == pytest.approx(2.0, abs=1e-12)
    assert case.order_l2_std == pytest.approx(0.1, abs=1e-12)
    assert (case.order_l2_min, case.order_l2_max) == pytest.approx((1.9, 2.1), abs=1e-12)
    assert case.quoted_order() == "2.00 ± 0.10"
    assert case.describe_order() == "2.00 ± 0.10 (3 seeds, 10-80 particles per axis)"
    assert case.as_dict()["asymptotic"] is True


def test_a_series_that_levels_off_has_no_order() -> None:
    h = [0.1, 0.05, 0.025, 0.0125]
    floor = [math.hypot(x**2, 1e-3) for x in h]
    case = _case(h, [floor, [1.01 * e for e in floor]])
    assert not case.asymptotic
    assert math.isnan(case.order_l2) and math.isnan(case.order_l2_mean)
    assert case.quoted_order() == f"{case.local_slopes[-1]:.2f} †"
    assert case.describe_order().startswith("not asymptotic (local slopes ")


def test_resolved_reach_in_three_dimensions() -> None:
    settings = conv.ConvergenceSettings.full()
    reach = conv.resolved_reach(settings, 3)
    k = 2 * math.pi * math.sqrt(3)
    assert reach["k_h_finest"] == pytest.approx(k * 5.0 / max(settings.resolved_resolutions[3]))
    assert reach["per_axis_needed"] == math.ceil(k * 5.0 / 0.3)
    assert reach["neighbours"] == pytest.approx(4 / 3 * math.pi * 1000)
    assert 3 not in settings.resolved_dims


def test_the_h_axes_span_a_decade() -> None:
    # In the full study every series spans a decade of h; the quick one too, but in 3D, where a
    # decade from 8 per axis is half a million particles per realisation.
    full, quick = conv.ConvergenceSettings.full(), conv.ConvergenceSettings.quick()
    for settings, dims in ((full, (1, 2, 3)), (quick, (1, 2))):
        for dim in dims:
            assert max(settings.resolutions[dim]) >= 10 * min(settings.resolutions[dim]), dim
        for dim in settings.resolved_dims:
            assert max(settings.resolved_resolutions[dim]) >= 10 * min(settings.resolved_resolutions[dim]), (
                dim
            )
