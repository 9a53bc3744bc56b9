"""Shared fixtures for the kernel tests.

``case`` runs a test for every (kernel, parameters) combination below. ``kernel`` gives the
kernel of that case from each implementation in turn -- the compiled ``sphcore.kernel`` and the
plain-NumPy ``sphcore.reference.kernel`` -- so the same test body checks both. Tests of the
compiled module are skipped when the extension is not built; the reference is then loaded from
the source tree so it can still be tested on its own.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

try:
    import sphcore
    from sphcore import reference
except ImportError:  # the compiled extension is not built (or not installed)
    sphcore = None
    _source = Path(__file__).resolve().parents[1] / "python" / "sphcore" / "reference.py"
    _spec = importlib.util.spec_from_file_location("sphcore_reference", _source)
    reference = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(reference)

DIMS = (1, 2, 3)
SPHERE_AREA = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}

CANONICAL_NAMES = (
    "cubic_spline_liu",
    "quartic_spline_efg",
    "exponential",
    "lorentzian",
    "lorentzian_smooth",
    "m4",
    "m5",
    "m6",
    "wendland_c2",
    "wendland_c4",
    "wendland_c6",
    "gaussian",
)
PARAMETER_FREE = [
    name for name in CANONICAL_NAMES if name not in ("exponential", "lorentzian", "lorentzian_smooth")
]
EPS_VALUES = (0.01, 0.03, 0.1, 0.3, 1.0)
ALPHA_VALUES = (0.1, 0.3, 1.0)

CASES = (
    [(name, {}) for name in PARAMETER_FREE]
    + [("exponential", {"alpha": a, "squared": s}) for s in (False, True) for a in ALPHA_VALUES]
    + [(name, {"eps": e}) for name in ("lorentzian", "lorentzian_smooth") for e in EPS_VALUES]
)


def case_id(case):
    name, params = case
    return name + "".join(f"-{k}={v}" for k, v in params.items())


def length_scale(name, params):
    """Width in q of the kernel's finest feature, which sets finite-difference steps.

    The Lorentzian peak has width ~eps and the exponential decays on ~alpha, in d = q/2; the
    smooth taper's derivatives grow steeply towards the edge, so its steps are also capped at R/8.
    """
    support = reference.radius(name, **params)
    if name == "exponential":
        return min(support, 2.0 * params["alpha"])
    if name == "lorentzian":
        return min(support, 2.0 * params["eps"])
    if name == "lorentzian_smooth":
        return min(support / 8.0, 2.0 * params["eps"])
    return support


def q_samples(name, params, n=400, seed=20240607):
    """Random q over [0, 1.1 R], plus every knot exactly, q = 0 and q = R."""
    support = reference.radius(name, **params)
    rng = np.random.default_rng(seed)
    return np.concatenate(
        [rng.uniform(0.0, 1.1 * support, n), reference.knots(name, **params), [0.0, support]]
    )


def support_max(values):
    """max |values| ignoring non-finite entries (the absolute scale of a tolerance)."""
    values = np.asarray(values)
    return float(np.max(np.abs(values[np.isfinite(values)])))


def assert_close(actual, expected, rtol, atol, where=None):
    """|actual - expected| <= atol + rtol |expected| elementwise (atol may be an array).

    Infinities must match exactly. On failure, reports the worst points (and ``where``, e.g. q).
    """
    actual, expected = np.broadcast_arrays(np.asarray(actual, float), np.asarray(expected, float))
    atol = np.broadcast_to(atol, expected.shape)
    same_inf = np.isinf(expected) & (actual == expected)
    with np.errstate(invalid="ignore"):
        error = np.where(same_inf, 0.0, np.abs(actual - expected))
    bound = atol + rtol * np.where(np.isinf(expected), 0.0, np.abs(expected))
    bad = ~(error <= bound)
    if np.any(bad):
        ratio = np.where(bad, np.nan_to_num(error / np.where(bound > 0, bound, np.inf), nan=np.inf), 0.0)
        worst = np.argsort(ratio, axis=None)[::-1][: min(5, int(bad.sum()))]
        lines = []
        for flat in worst:
            index = np.unravel_index(flat, expected.shape)
            at = "" if where is None else f" at {np.broadcast_to(where, expected.shape[:1])[index[0]]!r}"
            lines.append(
                f"  index {index}{at}: actual {actual[index]!r}, expected {expected[index]!r}, "
                f"error {error[index]:.3g}, allowed {bound[index]:.3g}"
            )
        raise AssertionError(f"{int(bad.sum())} of {expected.size} values differ:\n" + "\n".join(lines))


def dense_q(name, params, n=4001):
    """A dense grid over the closed support, including every knot."""
    support = reference.radius(name, **params)
    return np.union1d(np.linspace(0.0, support, n), reference.knots(name, **params))


@pytest.fixture(params=CASES, ids=[case_id(c) for c in CASES])
def case(request):
    return request.param


@pytest.fixture
def compiled():
    """The compiled ``sphcore`` module (the test is skipped when it is not built)."""
    if sphcore is None:
        pytest.skip("sphcore is not built")
    return sphcore


@pytest.fixture
def compiled_kernel(case, compiled):
    name, params = case
    return compiled.kernel(name, **params)


@pytest.fixture
def reference_kernel(case):
    name, params = case
    return reference.kernel(name, **params)


@pytest.fixture(params=["compiled", "reference"])
def kernel(request, case):
    """The case's kernel from the implementation under test."""
    name, params = case
    if request.param == "compiled":
        if sphcore is None:
            pytest.skip("sphcore is not built")
        return sphcore.kernel(name, **params)
    return reference.kernel(name, **params)
