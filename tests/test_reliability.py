"""Regression tests of defects found by fuzzing: crashes, silent wrong answers, NaN for accepted
input, memory blow-ups and slow interrupts. Each test is named after its defect."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import sphcore
from interp_reference import summation

RNG = np.random.default_rng(20261215)


# -- 1. grids whose point count overflows ---------------------------------------------------------
@pytest.mark.parametrize("side", [2**22, 2**12])
def test_oversized_grid_is_rejected_before_allocation(side):
    x = RNG.random((50, 3))
    with pytest.raises(ValueError, match=r"`shape` \(\d+, \d+, \d+\) has .* points and would need .* bytes"):
        sphcore.to_grid(x, np.ones(50), np.full(50, 1e-7), [(0, 1)] * 3, (side,) * 3, volumes=np.ones(50))
    with pytest.raises(ValueError, match=r"`shape` .* would need .* bytes"):
        sphcore.grid_points([(0, 1)] * 3, (side,) * 3)


def test_oversized_grid_is_rejected_on_both_methods():
    x = RNG.random((10, 2))
    for method in ("scatter", "gather"):
        with pytest.raises(ValueError, match="`shape`"):
            sphcore.to_grid(
                x, np.ones(10), 0.2, [(0, 1)] * 2, (2**40, 2**40), volumes=np.ones(10), method=method
            )


# -- 2. unbounded worker counts -------------------------------------------------------------------
@pytest.mark.parametrize("workers", [2**31 - 1, 100_000, 2**40])
def test_huge_worker_counts_use_the_cores_available(workers):
    x = RNG.random((200, 3))
    args = (x, x[:, 0], 0.2, x[:50])
    expected = sphcore.interpolate(*args, volumes=np.full(200, 1 / 200))
    got = sphcore.interpolate(*args, volumes=np.full(200, 1 / 200), workers=workers)
    np.testing.assert_array_equal(got, expected)


# -- 3. Bonet-Lok with a singular correction matrix -----------------------------------------------
def test_bonet_lok_single_neighbour_falls_back_to_shepard():
    g, diag = sphcore.gradient(
        [[0.5]],
        [0.10490011715303971],
        0.3,
        [[0.6601056626108205]],
        volumes=[0.02],
        correction="bonet_lok",
        diagnostics=True,
    )
    assert diag.condition[0] == np.inf
    assert abs(g[0, 0]) < 1e-12  # the Shepard gradient of one particle is 0


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("correction", ["bonet_lok", "linear"])
def test_fewer_than_d_plus_1_neighbours_are_singular(dim, correction):
    rng = np.random.default_rng(dim)
    for trial in range(200):
        n = int(rng.integers(1, dim + 1))  # 1 .. D neighbours
        x = 0.5 + 0.05 * rng.standard_normal((n, dim))
        at = 0.5 + 0.05 * rng.standard_normal((1, dim))
        values = rng.standard_normal(n)
        g, diag = sphcore.gradient(
            x, values, 0.3, at, volumes=np.full(n, 0.02), correction=correction, diagnostics=True
        )
        shepard = sphcore.gradient(x, values, 0.3, at, volumes=np.full(n, 0.02), normalize=True)
        assert diag.condition[0] == np.inf, trial
        np.testing.assert_array_equal(g, shepard)


def test_bonet_lok_with_one_heavy_neighbour_among_faint_ones_falls_back():
    """Two neighbours whose weights differ by 1e-22 (a steep kernel): G, the Jacobian of their
    weighted centroid, is ~1e-22 and the corrected gradient would be rounding noise over it (it
    came out 1.4e5 where the field varies by 1e-6)."""
    x = np.array([[0.63696169], [0.26978671], [0.04097352], [0.01652764]])
    values = np.array([-0.54425897, -0.54425974, -0.54425905, -0.54425939])
    volumes = np.array([8.93108023e16, 6.99586896e16, 7.77256349e16, 6.59753087e16])
    steep = sphcore.kernel("exponential", alpha=0.125, squared=True)
    g, diag = sphcore.gradient(
        x,
        values,
        0.1286001568329577,
        [[0.38367755]],
        volumes=volumes,
        kernel=steep,
        correction="bonet_lok",
        diagnostics=True,
    )
    assert diag.neighbours[0] == 2
    assert diag.condition[0] > 1e10
    assert abs(g[0, 0]) < 1e-3


@pytest.mark.parametrize("correction", ["bonet_lok", "linear"])
@pytest.mark.parametrize("h", [0.3, np.linspace(0.25, 0.35, 6)], ids=["one h", "h per particle"])
def test_neighbours_at_one_point_are_singular(correction, h):
    x = np.full((6, 2), 0.4)
    g, diag = sphcore.gradient(
        x,
        np.arange(6.0),
        h,
        [[0.5, 0.45]],
        volumes=np.full(6, 0.1),
        correction=correction,
        diagnostics=True,
    )
    assert diag.condition[0] == np.inf
    assert np.all(np.isfinite(g))


# -- 4. the corrections must not depend on the scale of the volumes -------------------------------
@pytest.mark.parametrize("correction", ["bonet_lok", "linear"])
@pytest.mark.parametrize("scale", [1e-200, 1e-100, 1.0, 1e100, 1e200])
def test_correction_does_not_depend_on_the_volume_scale(correction, scale):
    rng = np.random.default_rng(4)
    x = rng.random((300, 3))
    values = x @ [1.0, -2.0, 0.5] + 3.0
    at = rng.random((40, 3))
    base = sphcore.gradient(
        x, values, 0.15, at, volumes=np.full(300, 1 / 300), correction=correction, diagnostics=True
    )
    got = sphcore.gradient(
        x, values, 0.15, at, volumes=np.full(300, scale / 300), correction=correction, diagnostics=True
    )
    np.testing.assert_allclose(got[0], base[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got[1].condition, base[1].condition, rtol=1e-10)


def test_linear_two_particles_is_singular_at_any_volume_scale():
    x = [[0.45, 0.5, 0.5], [0.55, 0.5, 0.5]]
    for volumes in ([1e-200] * 2, [1.0, 1.0]):
        _, diag = sphcore.gradient(
            x, [1, 3], 0.1, [[0.55, 0.47, 0.52]], volumes=volumes, correction="linear", diagnostics=True
        )
        assert diag.condition[0] == np.inf


# -- 5 and 12. inputs are copied before the work starts -------------------------------------------
def test_interpolator_keeps_its_own_copy_of_the_positions():
    x = RNG.random((300, 3))
    m = np.full(300, 1 / 300)
    interp = sphcore.Interpolator(x, 0.1)
    before = interp.density(m)
    x += 0.3
    np.testing.assert_array_equal(interp.density(m), before)


def test_interpolator_keeps_its_own_copy_of_the_smoothing_lengths():
    x = RNG.random((300, 3))
    h = np.full(300, 0.1)
    interp = sphcore.Interpolator(x, h, h_mode="symmetric")  # at the particles, their h is the query's
    before = interp.density(np.ones(300))
    h[:] = 0.0
    after = interp.density(np.ones(300))
    assert np.all(np.isfinite(after))
    np.testing.assert_array_equal(after, before)


def test_h_query_changed_by_another_thread_during_a_call_is_not_read():
    rng = np.random.default_rng(12)
    x = rng.random((20_000, 3))
    at = rng.random((100_000, 3))
    h_query = np.full(len(at), 0.08)
    kwargs = dict(h_mode="gather", volumes=np.full(len(x), 1 / len(x)))
    expected = sphcore.interpolate(
        x, x[:, 0], np.full(len(x), 0.05), at[:2000], h_query=h_query[:2000], **kwargs
    )
    result = {}

    def work():
        result["value"] = sphcore.interpolate(
            x, x[:, 0], np.full(len(x), 0.05), at, h_query=h_query, **kwargs
        )

    worker = threading.Thread(target=work)
    worker.start()
    time.sleep(0.05)
    h_query[:] = 1e300
    worker.join(timeout=120)
    assert not worker.is_alive()
    np.testing.assert_array_equal(result["value"][:2000], expected)


# -- 6. memory follows the grid, not the bounds ---------------------------------------------------
def test_periodic_scatter_with_bounds_much_wider_than_the_box():
    rng = np.random.default_rng(6)
    x = rng.random((20, 3))
    v = np.full(20, 0.05)
    for hi in (1e6, 1e7, 1e12):
        bounds = [(0.0, hi)] * 3
        started = time.perf_counter()
        scattered = sphcore.to_grid(
            x, x[:, 0], 0.1, bounds, (10, 10, 10), volumes=v, box=1.0, method="scatter"
        )
        assert time.perf_counter() - started < 5.0
        assert np.all(np.isfinite(scattered))
        if hi > 1e7:
            continue  # coordinates of 1e11 carry errors of 1e-5 of the box: nothing to compare to
        gathered = sphcore.to_grid(x, x[:, 0], 0.1, bounds, (10, 10, 10), volumes=v, box=1.0, method="gather")
        # Images of the particles near 1e7 are rounded to ~1e-9, a relative 1e-8 of h = 0.1.
        np.testing.assert_allclose(scattered, gathered, rtol=1e-7)


# -- 8. far periodic queries ----------------------------------------------------------------------
def test_far_periodic_queries_are_wrapped_into_the_box():
    rng = np.random.default_rng(8)
    x = rng.random((400, 1))
    values = np.sin(2 * np.pi * x[:, 0])
    v = np.full(400, 1 / 400)
    near = sphcore.interpolate(x, values, 0.1, [[0.25]], volumes=v, box=1.0)
    for offset in (5e14, -5e14, 1e6 + 0.0, -3.0):
        far = sphcore.interpolate(x, values, 0.1, [[0.25 + offset]], volumes=v, box=1.0)
        np.testing.assert_allclose(far, near, rtol=1e-12)
    assert abs(near[0]) > 0.5


# -- 9. NaN for accepted inputs -------------------------------------------------------------------
@pytest.mark.parametrize("h", [1e-300, 1e-120, 1e300, 1e101])
def test_smoothing_lengths_outside_the_accepted_range_are_rejected(h):
    x = RNG.random((10, 3))
    with pytest.raises(ValueError, match=r"`h` must be in \[1e-100, 1e\+100\]"):
        sphcore.interpolate(x, np.ones(10), h, x[:2], volumes=np.ones(10), normalize=True)


@pytest.mark.parametrize("scale", [6e-100, 1e-60, 1.0, 1e60, 4e100])  # h = 0.2 scale at both ends
@pytest.mark.parametrize("dim", [1, 3])
def test_results_scale_with_the_units_over_the_accepted_range(scale, dim):
    """Lengths times L: values stay, gradients go as 1/L, plain sums of volumes L^D as before."""
    rng = np.random.default_rng(9)
    x = rng.random((200, dim))
    values = x[:, 0] ** 2
    at = np.concatenate([x[:5], rng.random((20, dim)) + 3.0])  # some on particles, some far away
    ref = {
        key: sphcore.gradient(x, values, 0.2, at, volumes=np.full(200, 1 / 200), **opts)
        for key, opts in {
            "plain": {},
            "shepard": {"normalize": True},
            "linear": {"correction": "linear"},
        }.items()
    }
    for key, opts in {
        "plain": {},
        "shepard": {"normalize": True},
        "linear": {"correction": "linear"},
    }.items():
        got = sphcore.gradient(
            x * scale, values, 0.2 * scale, at * scale, volumes=np.full(200, scale**dim / 200), **opts
        )
        finite = np.isfinite(ref[key])
        np.testing.assert_array_equal(np.isfinite(got), finite)
        # x * scale rounds the positions (scale is no power of two): the sums then differ by a few
        # ulps of their largest terms, O(1) here.
        np.testing.assert_allclose(got[finite] * scale, ref[key][finite], rtol=1e-10, atol=1e-11)
    value = sphcore.interpolate(
        x * scale, values, 0.2 * scale, at * scale, volumes=np.full(200, 1 / 200), normalize=True
    )
    assert np.all(np.isfinite(value[:5]))
    assert np.all(np.isnan(value[5:]))  # the documented NaN: no particle in reach


def test_tiny_h_far_from_every_particle_gives_zero():
    x = RNG.random((30, 3))
    got = sphcore.interpolate(x, np.ones(30), 1e-100, x[:3] + 0.5, volumes=np.ones(30))
    np.testing.assert_array_equal(got, 0.0)


def test_smoothing_lengths_spanning_too_many_decades_are_rejected():
    x = RNG.random((3, 2))
    with pytest.raises(ValueError, match="within a factor 1e\\+50"):
        sphcore.Interpolator(x, [1e-60, 1.0, 1e-3])


# -- 10. bools are not numbers --------------------------------------------------------------------
@pytest.mark.parametrize("argument", ["positions", "values", "h", "volumes", "at"])
def test_bool_arrays_are_rejected(argument):
    x = RNG.random((10, 2))
    args = {"positions": x, "values": np.ones(10), "h": 0.3, "at": x[:2], "volumes": np.ones(10)}
    args[argument] = np.ones_like(args[argument], dtype=bool) if argument != "h" else True
    with pytest.raises(TypeError, match=rf"`{argument}` must be real numbers \(not bools\)"):
        sphcore.interpolate(args["positions"], args["values"], args["h"], args["at"], volumes=args["volumes"])


# -- 11. interrupts wait for slow chunks ----------------------------------------------------------
SLOW_CALL = textwrap.dedent(
    """
    import signal, sys, numpy as np, sphcore
    # A shell starts background jobs with SIGINT ignored, and Python keeps that: restore it.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    rng = np.random.default_rng(11)
    x = rng.random((200_000, 3))
    h = np.full(len(x), 0.1)  # ~6,700 neighbours per point: seconds for values, minutes for linear
    h[0] = 0.5  # and one particle whose support covers the box
    at = rng.random((200_000, 3))
    print("started", flush=True)
    try:
        sphcore.interpolate(x, x[:, 0], h, at, volumes=np.full(len(x), 1 / len(x)), {options})
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        sys.exit(3)
    print("finished", flush=True)
    """
)


@pytest.mark.skipif(os.name != "posix", reason="SIGINT delivery to a subprocess")
@pytest.mark.parametrize("options", ["", "correction='linear'"], ids=["values", "linear"])
def test_ctrl_c_stops_a_call_with_one_slow_particle_promptly(options):
    process = subprocess.Popen(
        [sys.executable, "-c", SLOW_CALL.format(options=options)], stdout=subprocess.PIPE, text=True
    )
    assert process.stdout is not None
    assert process.stdout.readline().strip() == "started"
    time.sleep(1.0)  # well inside the call, which takes minutes
    sent = time.perf_counter()
    process.send_signal(signal.SIGINT)
    try:
        output, _ = process.communicate(timeout=60)
    finally:
        process.kill()  # never left running after a failure
        process.wait()
    stopped = time.perf_counter() - sent
    assert "interrupted" in output and process.returncode == 3
    assert stopped < 1.5, f"took {stopped:.2f} s to stop"


# -- the reference agrees on the reproducers above -------------------------------------------------
def test_reference_agrees_on_the_bonet_lok_reproducer():
    x, values, at = np.array([[0.5]]), np.array([0.10490011715303971]), np.array([[0.6601056626108205]])
    _, grads, _, _, condition = summation(
        x, values, 0.3, at, volumes=np.array([0.02]), correction="bonet_lok"
    )
    assert condition[0] == np.inf and abs(grads[0, 0, 0]) < 1e-12
