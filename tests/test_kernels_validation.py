"""Every error a user can cause: the exception type, the argument's name and the value echoed.

The patterns are deliberately loose about wording but insist on the argument's name and the
offending value, the two things a user needs to fix the call.
"""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def m4(compiled):
    return compiled.kernel("m4")


# -- smoothing length -----------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["W", "dWdr", "d2Wdr2", "dWdh", "laplacianW"])
@pytest.mark.parametrize(
    ("h", "pattern"),
    [
        (-0.1, r"\bh\b.*finite and > 0.*-0\.1"),
        (0.0, r"\bh\b.*> 0.*got 0"),
        (np.nan, r"(?i)\bh\b.*finite.*nan"),
        (np.inf, r"(?i)\bh\b.*finite.*inf"),
    ],
)
def test_bad_scalar_h(m4, method, h, pattern):
    with pytest.raises(ValueError, match=pattern):
        getattr(m4, method)(0.5, h, 3)


def test_bad_h_in_an_array(m4):
    with pytest.raises(ValueError, match=r"\bh\b.*-0\.2"):
        m4.W(np.ones(3), np.array([0.1, -0.2, 0.3]), 3)
    with pytest.raises(ValueError, match=r"\bh\b.*-0\.2"):
        m4.gradW(np.ones((3, 2)), np.array([0.1, -0.2, 0.3]))
    with pytest.raises(ValueError, match=r"(?i)\bh\b.*nan"):
        m4.gradW(np.ones((3, 2)), np.array([0.1, np.nan, 0.3]))


def test_h_not_broadcastable(m4):
    with pytest.raises(ValueError, match=r"\bh\b"):
        m4.W(np.ones(3), np.ones(4), 3)
    with pytest.raises(ValueError, match=r"\bh\b"):
        m4.gradW(np.ones((5, 3)), np.ones(4))
    with pytest.raises(ValueError, match=r"\bh\b"):
        m4.gradW(np.ones((5, 3)), np.ones((5, 1)))


# -- positions and separations --------------------------------------------------------------------


@pytest.mark.parametrize("method", ["W", "dWdr", "d2Wdr2", "dWdh", "laplacianW"])
def test_bad_r(m4, method):
    function = getattr(m4, method)
    with pytest.raises(ValueError, match=r"(?i)\br\b.*finite.*nan"):
        function(np.array([0.1, np.nan]), 1.0, 3)
    with pytest.raises(ValueError, match=r"(?i)\br\b.*finite.*inf"):
        function(np.inf, 1.0, 3)
    with pytest.raises(ValueError, match=r"\br\b.*-0\.5"):
        function(-0.5, 1.0, 3)


@pytest.mark.parametrize("method", ["f", "df", "d2f"])
def test_bad_q(m4, method):
    function = getattr(m4, method)
    with pytest.raises(ValueError, match=r"(?i)\bq\b.*finite.*nan"):
        function(np.nan)
    with pytest.raises(ValueError, match=r"(?i)\bq\b.*finite.*inf"):
        function(np.array([0.0, np.inf]))
    with pytest.raises(ValueError, match=r"\bq\b.*-0\.25"):
        function(-0.25)


def test_bad_dx_values(m4):
    dx = np.zeros((4, 3))
    dx[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"(?i)\bdx\b.*finite.*nan"):
        m4.gradW(dx, 1.0)
    dx[2, 1] = -np.inf
    with pytest.raises(ValueError, match=r"(?i)\bdx\b.*finite.*inf"):
        m4.gradW(dx, 1.0)


@pytest.mark.parametrize(
    ("shape", "echo"),
    [((5, 4), r"\(5, 4\)"), ((5,), r"\(5,\)"), ((2, 3, 3), r"\(2, 3, 3\)"), ((5, 0), r"\(5, 0\)")],
)
def test_bad_dx_shape(m4, shape, echo):
    with pytest.raises(ValueError, match=r"\bdx\b.*\(N, D\).*" + echo):
        m4.gradW(np.ones(shape), 1.0)


# -- names, parameters and dimension --------------------------------------------------------------


@pytest.mark.parametrize("name", ["foo", "M4", "Lorentzian", ""])
def test_unknown_kernel(compiled, name):
    with pytest.raises(ValueError, match=rf"(?s)`kernel` '{name}' is unknown.*known.*m4"):
        compiled.kernel(name)


@pytest.mark.parametrize(
    ("name", "params", "pattern"),
    [
        ("lorentzian", {"eps": 0.0}, r"\beps\b.*finite and > 0.*got 0"),
        ("lorentzian", {"eps": -1.0}, r"\beps\b.*> 0.*-1"),
        ("lorentzian", {"eps": np.nan}, r"(?i)\beps\b.*finite.*nan"),
        ("lorentzian_smooth", {"eps": -0.5}, r"\beps\b.*-0\.5"),
        ("lorentzian_smooth", {"eps": np.inf}, r"(?i)\beps\b.*finite.*inf"),
        ("exponential", {"alpha": 0.0}, r"\balpha\b.*finite and > 0.*got 0"),
        ("exponential", {"alpha": -0.3, "squared": True}, r"\balpha\b.*-0\.3"),
    ],
)
def test_bad_parameter_value(compiled, name, params, pattern):
    with pytest.raises(ValueError, match=pattern):
        compiled.kernel(name, **params)


@pytest.mark.parametrize(
    ("name", "params"),
    [("m4", {"eps": 0.1}), ("lorentzian", {"alpha": 0.3}), ("exponential", {"eps": 0.1}), ("W1", {"h": 1.0})],
)
def test_unknown_parameter(compiled, name, params):
    (key,) = params
    canonical = {"W1": "cubic_spline_liu"}.get(name, name)
    with pytest.raises(TypeError, match=rf"kernel '({name}|{canonical})' takes no parameter '{key}'"):
        compiled.kernel(name, **params)


@pytest.mark.parametrize("dim", [0, 4, -1])
def test_bad_dim(compiled, dim):
    for name in ("m4", "wendland_c4"):
        k = compiled.kernel(name)
        pattern = rf"\bdim\b.*1, 2 or 3.*got {dim}"
        with pytest.raises(ValueError, match=pattern):
            k.sigma(dim)
        with pytest.raises(ValueError, match=pattern):
            k.f(0.5, dim=dim)
        with pytest.raises(ValueError, match=pattern):
            k.W(0.5, 1.0, dim)
        with pytest.raises(ValueError, match=pattern):
            k.laplacianW(0.5, 1.0, dim)


# -- kinds of input -------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", ["0.5", None, [0.5, "x"], {"q": 1}, np.array(["a", "b"])])
def test_non_numeric_q(m4, bad):
    with pytest.raises(TypeError, match=r"\bq\b"):
        m4.f(bad)


def test_non_numeric_r_h_dx(m4):
    with pytest.raises(TypeError, match=r"\br\b"):
        m4.W("0.5", 1.0, 3)
    with pytest.raises(TypeError, match=r"\bh\b"):
        m4.W(0.5, "1", 3)
    with pytest.raises(TypeError, match=r"\bh\b"):
        m4.W(0.5, None, 3)
    with pytest.raises(TypeError, match=r"\bdx\b"):
        m4.gradW([["a", "b"]], 1.0)
    with pytest.raises(TypeError, match=r"\bdim\b"):
        m4.W(0.5, 1.0, "3")


def test_non_numeric_parameters_and_names(compiled):
    with pytest.raises(TypeError, match=r"\beps\b"):
        compiled.kernel("lorentzian", eps="0.1")
    with pytest.raises(TypeError, match=r"\balpha\b"):
        compiled.kernel("exponential", alpha=None)
    with pytest.raises(TypeError):
        compiled.kernel(3)


# -- edge cases that are not errors ---------------------------------------------------------------


def test_empty_arrays(compiled):
    for name in ("m4", "lorentzian", "wendland_c6"):
        k = compiled.kernel(name)
        for quantity in ("f", "df", "d2f"):
            out = getattr(k, quantity)(np.array([]))
            assert isinstance(out, np.ndarray) and out.shape == (0,)
        for quantity in ("W", "dWdr", "d2Wdr2", "dWdh", "laplacianW"):
            out = getattr(k, quantity)(np.array([]), 1.0, 2)
            assert isinstance(out, np.ndarray) and out.shape == (0,)
            assert getattr(k, quantity)(np.empty((0, 3)), np.empty((0, 3)), 2).shape == (0, 3)
        for dim in (1, 2, 3):
            assert k.gradW(np.empty((0, dim)), 1.0).shape == (0, dim)
            assert k.gradW(np.empty((0, dim)), np.empty(0)).shape == (0, dim)


def test_inputs_are_not_modified(compiled):
    k = compiled.kernel("m4")
    r, h = np.linspace(0.0, 2.0, 5), np.full(5, 1.0)
    dx = np.ones((5, 3))
    copies = r.copy(), h.copy(), dx.copy()
    k.W(r, h, 3)
    k.gradW(dx, h)
    assert np.array_equal(r, copies[0]) and np.array_equal(h, copies[1]) and np.array_equal(dx, copies[2])


def test_other_dtypes_and_layouts(compiled):
    """float32, integer, big-endian and strided inputs give the float64 results."""
    k = compiled.kernel("wendland_c2")
    q = np.linspace(0.0, 2.2, 23)
    expected = k.f(q)
    assert np.array_equal(k.f(q.astype(">f8")), expected)
    assert np.array_equal(k.f(np.repeat(q, 2)[::2]), expected)
    assert np.allclose(k.f(q.astype(np.float32)), k.f(q.astype(np.float32).astype(float)), rtol=0, atol=0)
    assert np.array_equal(k.f(np.arange(3)), k.f(np.arange(3.0)))
    dx = np.random.default_rng(0).normal(size=(6, 3))
    expected = k.gradW(dx, 0.9)
    assert np.array_equal(k.gradW(np.asfortranarray(dx), 0.9), expected)
    assert np.array_equal(k.gradW(dx.astype(">f8"), 0.9), expected)
