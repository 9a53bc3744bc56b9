"""Every validation branch of the interpolation API: the right exception, a message naming the
argument and echoing what it got, and nothing computed."""

from __future__ import annotations

import numpy as np
import pytest

import sphcore

N = 20
RNG = np.random.default_rng(0)
X = RNG.uniform(0.0, 1.0, (N, 3))
F = RNG.normal(size=N)
AT = RNG.uniform(0.0, 1.0, (4, 3))
V = np.full(N, 1.0 / N)


def call(**changes):
    args = dict(positions=X, values=F, h=0.1, at=AT, volumes=V)
    args.update(changes)
    return sphcore.interpolate(
        args.pop("positions"), args.pop("values"), args.pop("h"), args.pop("at"), **args
    )


@pytest.mark.parametrize(
    "positions, match",
    [
        (np.zeros((N, 4)), r"`positions` must have shape \(N, D\) with D in 1..3, got \(20, 4\)"),
        (np.zeros(N), r"`positions` must have shape \(N, D\) with D in 1..3, got \(20,\)"),
        (
            np.where(np.arange(3 * N).reshape(N, 3) == 7, np.nan, X),
            r"`positions` must be finite, got nan at index \(2, 1\)",
        ),
        (np.where(np.arange(3 * N).reshape(N, 3) == 4, np.inf, X), r"`positions` must be finite, got inf"),
    ],
)
def test_positions(positions, match):
    with pytest.raises(ValueError, match=match):
        call(positions=positions)


def test_positions_of_wrong_kind():
    with pytest.raises(TypeError, match="`positions` must be real numbers"):
        call(positions=np.array([["a", "b", "c"]] * N))


@pytest.mark.parametrize(
    "values, match",
    [
        (
            np.ones(N - 1),
            r"`values` must have shape \(20,\) or \(20, F\) \(one row per particle\), got \(19,\)",
        ),
        (np.ones((N, 2, 2)), r"`values` must have shape \(20,\) or \(20, F\).*got \(20, 2, 2\)"),
        (np.where(np.arange(N) == 3, np.nan, F), r"`values` must be finite, got nan at index 3"),
    ],
)
def test_values(values, match):
    with pytest.raises(ValueError, match=match):
        call(values=values)


@pytest.mark.parametrize(
    "h, match",
    [
        (0.0, r"`h` must be finite and > 0, got 0.0"),
        (-0.1, r"`h` must be finite and > 0, got -0.1"),
        (np.nan, r"`h` must be finite and > 0, got nan"),
        (np.where(np.arange(N) == 7, -0.1, 0.1), r"`h` must be finite and > 0, got -0.1 at index 7"),
        (
            np.full(N + 1, 0.1),
            r"`h` must be a scalar or have shape \(20,\) \(one per particle\), got \(21,\)",
        ),
    ],
)
def test_h(h, match):
    with pytest.raises(ValueError, match=match):
        call(h=h)


@pytest.mark.parametrize(
    "at, match",
    [
        (np.zeros((4, 2)), r"`at` must have shape \(M, 3\) like `positions`, got \(4, 2\)"),
        (np.zeros(3), r"`at` must have shape \(M, 3\) like `positions`, got \(3,\)"),
        (np.full((2, 3), np.nan), r"`at` must be finite, got nan"),
    ],
)
def test_at(at, match):
    with pytest.raises(ValueError, match=match):
        call(at=at)


@pytest.mark.parametrize(
    "changes, match",
    [
        (dict(volumes=np.zeros(N)), r"`volumes` must be finite and > 0, got 0.0 at index 0"),
        (dict(volumes=-1.0), r"`volumes` must be finite and > 0, got -1.0"),
        (
            dict(volumes=np.ones(N - 2)),
            r"`volumes` must be a scalar or shape \(20,\) \(one value per particle\), got shape \(18,\)",
        ),
        (dict(volumes=None), r"`volumes` missing: particle volumes are needed"),
        (dict(volumes=None, masses=V), r"`densities` missing"),
        (dict(volumes=None, densities=V), r"`masses` missing"),
        (dict(masses=V, densities=V), r"give either `volumes`, or `masses` with `densities`, not both"),
        (
            dict(volumes=None, masses=V, densities=np.where(np.arange(N) == 5, 0.0, 1.0)),
            r"`densities` must be finite and > 0, got 0.0 at index 5",
        ),
        (
            dict(volumes=None, masses=-V, densities=1.0),
            r"`masses` must be finite and > 0, got -0.05 at index 0",
        ),
    ],
)
def test_volumes_masses_densities(changes, match):
    with pytest.raises(ValueError, match=match):
        call(**changes)


def test_density_masses():
    with pytest.raises(ValueError, match=r"`masses` must be finite and > 0, got 0.0"):
        sphcore.density(X, 0.0, 0.1)
    with pytest.raises(ValueError, match=r"`masses` must be a scalar or shape \(20,\)"):
        sphcore.density(X, np.ones(3), 0.1)


@pytest.mark.parametrize(
    "changes, match",
    [
        (dict(correction="bonet_lok"), r"`correction` must be one of None, 'linear', got 'bonet_lok'"),
        (dict(correction="quadratic"), r"`correction` must be one of None, 'linear', got 'quadratic'"),
        (dict(h_mode="average"), r"`h_mode` must be one of 'scatter', 'gather', 'symmetric', got 'average'"),
        (
            dict(normalize=True, correction="linear"),
            r"`normalize=True` cannot be combined with correction='linear'",
        ),
        (dict(max_condition=0.5), r"`max_condition` must be >= 1, got 0.5"),
        (dict(max_condition=float("nan")), r"`max_condition` must be >= 1, got nan"),
        (dict(kernel="m7"), r"`kernel` 'm7' is unknown"),
    ],
)
def test_option_values(changes, match):
    with pytest.raises(ValueError, match=match):
        call(**changes)


def test_gradient_correction_names():
    with pytest.raises(
        ValueError, match=r"`correction` must be one of None, 'bonet_lok', 'linear', got 'shepard'"
    ):
        sphcore.gradient(X, F, 0.1, AT, volumes=V, correction="shepard")


@pytest.mark.parametrize(
    "changes, match",
    [
        (dict(normalize=1), r"`normalize` must be a bool, got int 1"),
        (dict(diagnostics="yes"), r"`diagnostics` must be a bool, got str 'yes'"),
        (dict(workers=1.5), r"`workers` must be an integer \(>= 1, or -1 for all cores\), got float 1.5"),
        (dict(max_condition="big"), r"`max_condition` must be a real number, got str 'big'"),
        (
            dict(box="periodic"),
            r"`box` must be None, a number or a sequence of 3 lengths, got str 'periodic'",
        ),
        (dict(box=[1.0, "a", None]), r"`box` entries must be lengths or None, got str 'a' for axis 1"),
    ],
)
def test_option_types(changes, match):
    with pytest.raises(TypeError, match=match):
        call(**changes)


# -- options that take one of a few names ---------------------------------------------------------
# A string that names none of them is a ValueError; a value of another type is a TypeError. Both
# name the argument and echo the value.

GRID = ([(0, 1)] * 3, (4, 4, 4))
CHOICE_CALLS = {
    "interpolate": lambda **o: sphcore.interpolate(X, F, 0.1, AT, volumes=V, **o),
    "gradient": lambda **o: sphcore.gradient(X, F, 0.1, AT, volumes=V, **o),
    "density": lambda **o: sphcore.density(X, V, 0.1, **o),
    "divergence": lambda **o: sphcore.divergence(X, X, 0.1, AT, volumes=V, **o),
    "curl": lambda **o: sphcore.curl(X, X, 0.1, AT, volumes=V, **o),
    "to_grid": lambda **o: sphcore.to_grid(X, F, 0.1, *GRID, volumes=V, **o),
    # h per particle: to_grid scatters unless an option needs the gather path.
    "to_grid-h_per_particle": lambda **o: sphcore.to_grid(X, F, np.full(N, 0.1), *GRID, volumes=V, **o),
    "Interpolator": lambda **o: sphcore.Interpolator(X, 0.1, **o),
    "Interpolator.interpolate": lambda **o: sphcore.Interpolator(X, 0.1).interpolate(F, AT, volumes=V, **o),
    "Interpolator.gradient": lambda **o: sphcore.Interpolator(X, 0.1).gradient(F, AT, volumes=V, **o),
    "Interpolator.to_grid": lambda **o: sphcore.Interpolator(X, np.full(N, 0.1)).to_grid(
        F, *GRID, volumes=V, **o
    ),
}
CONSTRUCTING = ["interpolate", "gradient", "density", "divergence", "curl", "to_grid", "Interpolator"]
CORRECTED = [
    "interpolate",
    "gradient",
    "divergence",
    "curl",
    "to_grid",
    "to_grid-h_per_particle",
    "Interpolator.interpolate",
    "Interpolator.gradient",
    "Interpolator.to_grid",
]
# (argument, one of its names, whether None is one of its choices, the calls that take it)
CHOICE_ARGUMENTS = [
    ("kernel", "m4", False, CONSTRUCTING),
    ("h_mode", "gather", False, CONSTRUCTING),
    ("correction", "linear", True, CORRECTED),
    ("method", "gather", False, ["to_grid", "to_grid-h_per_particle", "Interpolator.to_grid"]),
]


def _wrong_types(name, none_is_a_choice):
    values = [3, 1.5, False, [name], (name,), name.encode()]
    return values if none_is_a_choice else [*values, None]


@pytest.mark.parametrize(
    "call, argument, value",
    [
        pytest.param(call, argument, value, id=f"{call}-{argument}-{value!r}")
        for argument, name, none_ok, calls in CHOICE_ARGUMENTS
        for call in calls
        for value in _wrong_types(name, none_ok)
    ],
)
def test_choice_of_the_wrong_type_is_a_type_error(call, argument, value):
    with pytest.raises(TypeError) as caught:
        CHOICE_CALLS[call](**{argument: value})
    message = str(caught.value)
    assert f"`{argument}`" in message, message
    assert f"got {type(value).__name__} {value!r}" in message, message
    if argument != "kernel":  # kernel() says "a kernel name (str) or a Kernel"
        assert "must be one of" in message, message


@pytest.mark.parametrize(
    "call, argument",
    [
        pytest.param(call, argument, id=f"{call}-{argument}")
        for argument, _, _, calls in CHOICE_ARGUMENTS
        for call in calls
    ],
)
def test_choice_of_an_unknown_name_is_a_value_error(call, argument):
    with pytest.raises(ValueError) as caught:
        CHOICE_CALLS[call](**{argument: "no_such_choice"})
    message = str(caught.value)
    assert f"`{argument}`" in message, message
    assert "'no_such_choice'" in message, message


@pytest.mark.parametrize("workers", [0, -2])
def test_workers_values(workers):
    with pytest.raises(ValueError, match=rf"`workers` must be >= 1, or -1 for all cores, got {workers}"):
        call(workers=workers)


@pytest.mark.parametrize(
    "changes, match",
    [
        (
            dict(h_mode="gather", h=np.full(N, 0.1)),
            r"`h_query` is required for h_mode='gather' when `h` is per particle",
        ),
        (dict(h_mode="symmetric", h=np.full(N, 0.1)), r"`h_query` is required for h_mode='symmetric'"),
        (
            dict(h_query=0.1),
            r"`h_query` is only used with h_mode='gather' or 'symmetric', got h_mode='scatter'",
        ),
        (
            dict(h_mode="gather", h_query=np.full(5, 0.1)),
            r"`h_query` must be a scalar or have shape \(4,\) \(one per query point\), got \(5,\)",
        ),
        (
            dict(h_mode="gather", h_query=np.array([0.1, 0.1, -1.0, 0.1])),
            r"`h_query` must be finite and > 0, got -1.0 at index 2",
        ),
    ],
)
def test_h_query(changes, match):
    with pytest.raises(ValueError, match=match):
        call(**changes)


@pytest.mark.parametrize(
    "changes, match",
    [
        (dict(box=[1.0, 1.0]), r"`box` must have 3 entries \(one per axis\), got 2"),
        (dict(box=[1.0, -1.0, None]), r"`box` lengths must be finite and > 0, got -1.0 for axis 1"),
        (dict(box=[np.inf, None, None]), r"`box` lengths must be finite and > 0, got inf for axis 0"),
        (
            dict(box=0.3),
            r"`box` length 0.3 on axis 0 is shorter than twice the kernel support 0.2 \(radius \* max\(h\)\)",
        ),
        (
            dict(box=[None, 0.9, None], h=0.3),
            r"`box` length 0.9 on axis 1 is shorter than twice the kernel support 0.6",
        ),
        (
            dict(box=1.0, h_mode="gather", h_query=0.3),
            r"shorter than twice the kernel support 0.6 \(radius \* max\(h_query\)\)",
        ),
        (
            dict(box=1.0, h_mode="symmetric", h=np.full(N, 0.1), h_query=0.6),
            r"support 0.7 \(radius \* \(max\(h_query\) \+ max\(h\)\) / 2\)",
        ),
        (dict(box=[0.5, None, None]), r"`positions` must lie in \[0, 0.5\) on periodic axis 0, got"),
    ],
)
def test_box(changes, match):
    with pytest.raises(ValueError, match=match):
        call(**changes)


def test_particles_outside_periodic_axis():
    x = X.copy()
    x[3, 2] = -0.01
    with pytest.raises(
        ValueError, match=r"`positions` must lie in \[0, 1\) on periodic axis 2, got -0.01 at index 3"
    ):
        call(positions=x, box=[None, None, 1.0])
    x[3, 2] = 1.0
    with pytest.raises(
        ValueError, match=r"`positions` must lie in \[0, 1\) on periodic axis 2, got 1.0 at index 3"
    ):
        call(positions=x, box=1.0)


def test_vector_fields():
    with pytest.raises(
        ValueError, match=r"`vectors` must have shape \(20, 3\) \(one 3-vector per particle\), got \(20,\)"
    ):
        sphcore.divergence(X, F, 0.1, AT, volumes=V)
    with pytest.raises(ValueError, match=r"`curl` needs 2 or 3 dimensions, got positions of shape \(20, 1\)"):
        sphcore.curl(X[:, :1], F[:, None], 0.1, AT[:, :1], volumes=V)


@pytest.mark.parametrize(
    "bounds, shape, match",
    [
        (
            [(0, 1), (0, 1)],
            (4, 4, 4),
            r"`bounds` must have shape \(3, 2\) \(one \(lo, hi\) per axis of `shape`\), got \(2, 2\)",
        ),
        ([(0, 1), (1, 0), (0, 1)], (4, 4, 4), r"`bounds` must be finite with lo < hi on every axis"),
        ([(0, 1)] * 3, (4, 0, 4), r"`shape` entries must be integers >= 1, got 0 for axis 1"),
        ([(0, 1)] * 3, (4, 4), r"`shape` must have 3 entries like `positions`, got \(4, 4\)"),
    ],
)
def test_to_grid(bounds, shape, match):
    with pytest.raises(ValueError, match=match):
        sphcore.to_grid(X, F, 0.1, bounds, shape, volumes=V)


def test_kernel_parameters_pass_through_kernel_objects():
    with pytest.raises(TypeError, match="parameters cannot be given together with a Kernel object"):
        sphcore.kernel(sphcore.kernel("m4"), eps=0.1)
    # A Kernel object is accepted wherever a name is.
    k = sphcore.kernel("lorentzian", eps=0.2)
    np.testing.assert_array_equal(call(kernel=k), call(kernel=k))


# -- one vocabulary: the engine's enums carry the names users write ------------------------------


def test_enum_names_round_trip():
    from sphcore import _core
    from sphcore._validation import CORRECTIONS, H_MODES, require_correction, require_h_mode

    assert H_MODES == ("scatter", "gather", "symmetric")
    assert CORRECTIONS == (None, "bonet_lok", "linear")
    for name in H_MODES:
        member = require_h_mode(name)
        assert isinstance(member, _core.SmoothingMode) and member.name == name
        assert sphcore.Interpolator(X, 0.1, h_mode=name).h_mode == name
        assert f"h_mode={name!r}" in repr(sphcore.Interpolator(X, 0.1, h_mode=name))
    for name in CORRECTIONS:
        member = require_correction(name)
        assert isinstance(member, _core.Correction) and member.name == (name or "none")
    # A str subclass such as numpy's is accepted; the member is the same.
    assert require_h_mode(np.str_("gather")) == _core.SmoothingMode.gather


def test_engine_enum_values_mean_what_their_names_say():
    # scatter uses the particle's h_j, gather the query point's and symmetric their mean: at 0.5,
    # only a support of more than 0.5 reaches the particle at 0 (h_j = 0.8), and none reaches 1.
    x = np.array([[0.0], [1.0]])
    h = np.array([0.8, 0.01])
    at = np.array([[0.5]])
    values = np.ones(2)
    kw = dict(volumes=np.ones(2))
    assert sphcore.interpolate(x, values, h, at, h_mode="scatter", **kw)[0] > 0
    assert sphcore.interpolate(x, values, h, at, h_mode="gather", h_query=0.01, **kw)[0] == 0
    assert sphcore.interpolate(x, values, h, at, h_mode="symmetric", h_query=0.01, **kw)[0] > 0


def test_options_are_validated_once_in_python():
    # The facade's check is the only one: the message comes from _validation, and the compiled
    # module takes only enum members (a string is a TypeError there, not a second check).
    with pytest.raises(ValueError, match="`h_mode` must be one of") as info:
        sphcore.Interpolator(X, 0.1, h_mode="average")
    assert info.traceback[-1].path.name == "_validation.py"
    with pytest.raises(ValueError, match="`correction` must be one of") as info:
        sphcore.gradient(X, F, 0.1, AT, volumes=V, correction="shepard")
    assert info.traceback[-1].path.name == "_validation.py"

    from sphcore import _core

    engine = _core.NeighbourSum(X, np.array([0.1]), sphcore.kernel("m4")._engine_kernel(), np.zeros(3))
    args = (np.ones((N, 1)), V, AT, np.array([0.1]))
    flags = (False, True, False, False, 1e12, 1)
    with pytest.raises(TypeError):
        engine.evaluate(*args, "scatter", _core.Correction.none, *flags)
    with pytest.raises(TypeError):
        engine.evaluate(*args, _core.SmoothingMode.scatter, "none", *flags)
    values = engine.evaluate(*args, _core.SmoothingMode.scatter, _core.Correction.none, *flags)[0]
    np.testing.assert_allclose(values[:, 0], call(values=np.ones(N)), rtol=1e-13)
