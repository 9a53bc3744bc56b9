"""The two value loops agree: one smoothing length for every query takes the line loop (the
candidates of a line of cells copied once and shared), a smoothing length per query the point
loop. Giving every query the same h_query forces the point loop on the same sums."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import sphcore

RTOL = 1e-12


def _close(a, b, rtol=RTOL):
    a, b = np.asarray(a), np.asarray(b)
    finite = np.isfinite(b)
    scale = float(np.max(np.abs(b[finite]), initial=0.0))
    np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol / 100 * max(scale, 1e-300))  # non-finite: equal


# The corrected forms solve a small system per point whose condition number reaches ~1e4-1e5
# near the free boundary; the two loops sum in different orders, so there they agree to about
# 1e-16 times that.
CORRECTED_RTOL = 1e-10


def _problem(dim, n, m, box, seed, outside):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 1.0, (n, dim))
    f = np.stack([np.sin(2 * np.pi * x[:, 0]) + x[:, -1], x[:, 0] ** 2, np.ones(n)], axis=1)
    lo, hi = (-0.3, 1.3) if outside else (0.0, 1.0)
    at = rng.uniform(lo, hi, (m, dim))
    if box is not None:  # queries inside the period on the periodic axes
        for a, length in enumerate(box):
            if length is not None:
                at[:, a] = rng.uniform(0.0, length, m)
    return x, f, at, np.full(n, 1.0 / n)


BOXES = {
    1: [None, [1.0]],
    2: [None, [1.0, 1.0], [None, 1.0]],
    3: [None, [1.0, 1.0, 1.0], [1.0, None, None]],
}
CASES = [(dim, box) for dim, boxes in BOXES.items() for box in boxes]


@pytest.mark.parametrize("dim,box", CASES, ids=[f"{d}d-{b}" for d, b in CASES])
@pytest.mark.parametrize("kernel", ["m4", "wendland_c2", "gaussian"])
@pytest.mark.parametrize("h", [0.03, 0.12])
def test_line_loop_matches_point_loop(dim, box, kernel, h):
    n = {1: 400, 2: 1500, 3: 3000}[dim]
    x, f, at, v = _problem(dim, n, 700, box, seed=7, outside=box is None)
    common = dict(kernel=kernel, volumes=v, box=box, diagnostics=True)
    line, line_diag = sphcore.interpolate(x, f, h, at, **common)
    point, point_diag = sphcore.interpolate(
        x, f, h, at, h_mode="gather", h_query=np.full(len(at), h), **common
    )
    _close(line, point)
    np.testing.assert_array_equal(line_diag.neighbours, point_diag.neighbours)
    _close(line_diag.kernel_sum, point_diag.kernel_sum)
    # One field at a time, and Shepard-normalised, take the same loop.
    _close(sphcore.interpolate(x, f[:, 0], h, at, kernel=kernel, volumes=v, box=box), point[:, 0])
    shepard = sphcore.interpolate(x, f, h, at, kernel=kernel, volumes=v, box=box, normalize=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        expected = point / point_diag.kernel_sum[:, None]
    np.testing.assert_array_equal(np.isnan(shepard), np.isnan(expected))
    _close(np.nan_to_num(shepard), np.nan_to_num(expected))


@pytest.mark.parametrize("dim,box", CASES, ids=[f"{d}d-{b}" for d, b in CASES])
@pytest.mark.parametrize("correction", [None, "bonet_lok", "linear"])
def test_line_loop_gradients_match_point_loop(dim, box, correction):
    n = {1: 400, 2: 1500, 3: 3000}[dim]
    x, f, at, v = _problem(dim, n, 500, box, seed=9, outside=box is None)
    h = {1: 0.02, 2: 0.05, 3: 0.09}[dim]
    for kernel in ("m4", "wendland_c4"):
        common = dict(kernel=kernel, volumes=v, box=box, correction=correction)
        point = dict(h_mode="gather", h_query=np.full(len(at), h))
        rtol = RTOL if correction is None else CORRECTED_RTOL
        _close(
            sphcore.gradient(x, f, h, at, **common), sphcore.gradient(x, f, h, at, **point, **common), rtol
        )
        _close(
            sphcore.gradient(x, f[:, 0], h, at, **common),
            sphcore.gradient(x, f[:, 0], h, at, **point, **common),
            rtol,
        )
        if correction is None:
            got = sphcore.gradient(x, f, h, at, normalize=True, kernel=kernel, volumes=v, box=box)
            want = sphcore.gradient(x, f, h, at, normalize=True, kernel=kernel, volumes=v, box=box, **point)
            np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
            _close(np.nan_to_num(got), np.nan_to_num(want))
        elif correction == "linear":  # the corrected values and the condition numbers too
            got, diag = sphcore.interpolate(x, f, h, at, diagnostics=True, **common)
            want, pdiag = sphcore.interpolate(x, f, h, at, diagnostics=True, **point, **common)
            _close(got, want, rtol)
            np.testing.assert_array_equal(diag.neighbours, pdiag.neighbours)
            _close(diag.condition, pdiag.condition, rtol)


def test_line_loop_with_queries_far_outside_and_without_neighbours():
    x, f, at, v = _problem(3, 2000, 500, None, seed=3, outside=True)
    at[:50] += 10.0  # far beyond the particles: nothing in reach
    values, diag = sphcore.interpolate(x, f, 0.01, at, volumes=v, diagnostics=True)
    assert np.all(values[:50] == 0) and np.all(diag.neighbours[:50] == 0)
    shepard = sphcore.interpolate(x, f, 0.01, at, volumes=v, normalize=True)
    assert np.all(np.isnan(shepard[diag.neighbours == 0]))
    point = sphcore.interpolate(x, f, 0.01, at, volumes=v, h_mode="gather", h_query=np.full(len(at), 0.01))
    _close(values, point)


def test_line_loop_support_of_a_whole_number_of_cells():
    # Particles on a lattice with h equal to the spacing: many pairs sit at exactly 2h, the edge
    # of M4's support, and cells are one support radius / 2 wide.
    g = (np.arange(12) + 0.5) / 12
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    h = 1.0 / 12
    at = x[::7] + 1e-3
    f = x[:, 0] + 2 * x[:, 1]
    v = np.full(len(x), 1.0 / len(x))
    line, diag = sphcore.interpolate(x, f, h, at, volumes=v, box=1.0, diagnostics=True)
    point, pdiag = sphcore.interpolate(
        x, f, h, at, volumes=v, box=1.0, h_mode="gather", h_query=np.full(len(at), h), diagnostics=True
    )
    _close(line, point)
    np.testing.assert_array_equal(diag.neighbours, pdiag.neighbours)


@pytest.mark.parametrize(
    "options", [{}, dict(normalize=True), dict(box=1.0)], ids=["plain", "shepard", "periodic"]
)
def test_line_loop_identical_for_any_workers(options):
    # 20000 queries: several chunks, so lines of cells straddle chunk boundaries.
    x, f, at, v = _problem(3, 4000, 20000, None, seed=11, outside=False)
    results = [sphcore.interpolate(x, f, 0.05, at, volumes=v, workers=w, **options) for w in (1, 2, -1)]
    for other in results[1:]:
        np.testing.assert_array_equal(other, results[0])


_SIMD_SETS = ("portable", "avx2", "avx512")


def _simd_results(data):
    # The calls compared across instruction sets, run the same way in this process and in the
    # fresh one (which gets this function's source): every lanes path, two kernels, open and
    # periodic.
    import sphcore

    out = {}
    for name in ("m4", "wendland_c4"):
        for box in (None, 1.0):
            common = dict(kernel=name, volumes=data["v"], box=box)
            one_h = (data["x"], data["f"], 0.07, data["at"])
            own_h = (data["x"], data["f"], data["h"], data["at"])
            key = f"{name}-{box}"
            out[key] = sphcore.interpolate(*one_h, **common)
            out[key + "-shepard"] = sphcore.interpolate(*one_h, normalize=True, **common)
            out[key + "-gather"] = sphcore.interpolate(*own_h, h_mode="gather", h_query=data["hq"], **common)
            out[key + "-scatter"] = sphcore.interpolate(*own_h, **common)
            out[key + "-symmetric"] = sphcore.interpolate(
                *own_h, h_mode="symmetric", h_query=data["hq"], **common
            )
    return out


_CAPPED_SCRIPT = (
    "import sys\n"
    "import numpy as np\n"
    "import sphcore\n"
    "assert sphcore.vector_loops == sys.argv[3], (sphcore.vector_loops, sys.argv[3])\n"
    + inspect.getsource(_simd_results)
    + "np.savez(sys.argv[2], **_simd_results(np.load(sys.argv[1])))\n"
)


@pytest.mark.parametrize("simd", _SIMD_SETS)
def test_every_instruction_set_agrees_with_this_process(tmp_path, simd):
    # Each instruction set the CPU has, selected in a fresh process by SPHCORE_SIMD, against this
    # process's (the best the CPU has): equal to a few units in the last place.
    import os
    import subprocess
    import sys

    from sphcore import _core

    if _SIMD_SETS.index(simd) > _SIMD_SETS.index(_core.simd_available):
        pytest.skip(f"this CPU has {_core.simd_available} at most")

    rng = np.random.default_rng(5)
    x = rng.uniform(0.0, 1.0, (3000, 3))
    data = dict(
        x=x,
        f=np.stack([np.sin(6 * x[:, 0]), x[:, 1] * x[:, 2]], axis=1),
        at=rng.uniform(0.0, 1.0, (4000, 3)),
        v=np.full(3000, 1 / 3000),
        h=rng.uniform(0.05, 0.08, 3000),
        hq=rng.uniform(0.05, 0.08, 4000),
    )
    np.savez(tmp_path / "in.npz", **data)
    env = dict(os.environ, SPHCORE_SIMD=simd)
    subprocess.run(
        [sys.executable, "-c", _CAPPED_SCRIPT, str(tmp_path / "in.npz"), str(tmp_path / "out.npz"), simd],
        check=True,
        env=env,
    )
    capped = np.load(tmp_path / "out.npz")
    here = _simd_results(data)
    assert sorted(here) == sorted(capped.files)
    for key, value in here.items():
        np.testing.assert_allclose(value, capped[key], rtol=1e-13, atol=1e-15, err_msg=key)


def test_an_unknown_instruction_set_fails_the_import_naming_it():
    import os
    import subprocess
    import sys

    env = dict(os.environ, SPHCORE_SIMD="sse9")
    run = subprocess.run(
        [sys.executable, "-c", "import sphcore"], check=False, env=env, capture_output=True, text=True
    )
    assert run.returncode != 0
    assert "SPHCORE_SIMD must be portable, avx2 or avx512 (or unset), got 'sse9'" in run.stderr
