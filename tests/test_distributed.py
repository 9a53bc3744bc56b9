"""``sphcore.distributed`` on a Dask cluster: the same numbers as the single-machine functions.

One LocalCluster of two worker processes with one thread each runs every test. Each result is
compared with its namesake in ``sphcore`` on the same (NumPy) inputs: bit for bit where the
module claims it (projections with pixel edges exact in doubles; a result computed from NumPy
inputs and from dask inputs in other chunks), otherwise to 1e-13 relative with an absolute
tolerance of 1e-13 of the field's largest value (the sums may run in another order).

Particle sets: uniform, and a Plummer-like sphere off the centre of a uniform background, with
h per particle growing away from the sphere over a decade and more; in 2-D and 3-D, periodic
and open boxes. The decomposition's corner cases are built on purpose: blocks whose halo is
empty, blocks with no particle of their own, particles exactly on the blocks' faces.
"""

from __future__ import annotations

import doctest
import logging
import re
import subprocess
import sys

import numpy as np
import pytest

import sphcore

pytest.importorskip("dask")
pytest.importorskip("distributed")

import dask
import dask.array as da
from distributed import Client, LocalCluster

import sphcore.distributed as sd
from sphcore.distributed import _blocks as decomposition


@pytest.fixture(scope="module", autouse=True)
def client():
    """Two single-threaded worker processes for the whole module, the default scheduler of every
    compute here; closed (client first) at the end."""
    cluster = LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=logging.ERROR
    )
    with cluster, Client(cluster) as c:
        yield c


# -- particle sets ----------------------------------------------------------------------------------


def clustered(n, dim, seed, centre=0.45, a=0.04):
    """A Plummer-like sphere (half the particles, radius cut at 0.4) off the centre of a uniform
    background in [0, 1)^dim; h from the sphere's density, h ~ rho^(-1/dim), capped at the
    background's, so that it spans more than a decade."""
    rng = np.random.default_rng(seed)
    m = n // 2
    r = np.minimum(a / np.sqrt(rng.random(m) ** (-2.0 / 3.0) - 1.0), 0.4)
    direction = rng.standard_normal((m, dim))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    x = np.concatenate([centre + r[:, None] * direction, rng.random((n - m, dim))])
    d = np.linalg.norm(x - centre, axis=1)
    background = 1.6 * n ** (-1.0 / dim)
    h = np.minimum(0.05 * background * (1.0 + (d / a) ** 2) ** (5.0 / (2.0 * dim)), background)
    return x, h


def uniform(n, dim, seed):
    return np.random.default_rng(seed).random((n, dim))


def field(x):
    """A smooth field with a sign change, (N,) ..."""
    return np.sin(2.0 * np.pi * x[:, 0]) + x[:, -1] - 0.3


def fields(x):
    """... and two fields, (N, 2)."""
    return np.stack([field(x), np.cos(2.0 * np.pi * x[:, 1])], axis=1)


def chunked(array, chunks):
    return da.from_array(array, chunks=(chunks,) + array.shape[1:])


def assert_close(got, want):
    """Equal to 1e-13 relative, or to 1e-13 of the largest value (NaN where `want` is NaN)."""
    got = np.asarray(got)
    assert got.shape == want.shape and got.dtype == want.dtype
    scale = float(np.nanmax(np.abs(want))) if np.isfinite(want).any() else 0.0
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13 * scale, equal_nan=True)


# -- grids --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("normalize", [False, True])
def test_to_grid_scatters_a_clustered_set_in_a_periodic_box(normalize: bool) -> None:
    x, h = clustered(20_000, 3, seed=1)
    A, V = field(x), np.full(len(x), 1.0 / len(x))
    bounds, shape = [(0.0, 1.0)] * 3, (24, 20, 16)
    got = sd.to_grid(
        chunked(x, 5000),
        chunked(A, 5000),
        chunked(h, 5000),
        bounds,
        shape,
        volumes=V,
        box=1.0,
        normalize=normalize,
    )
    assert isinstance(got, da.Array) and got.shape == shape
    want = sphcore.to_grid(x, A, h, bounds, shape, volumes=V, box=1.0, normalize=normalize)
    assert_close(got.compute(), want)


def test_to_grid_gathers_with_one_h_in_an_open_box_in_2d() -> None:
    # Bounds wider than the particles (blocks beyond them), cell counts that are not powers of two.
    x = uniform(6000, 2, seed=2)
    A, m = field(x), np.full(len(x), 1.0 / len(x))
    rho = sphcore.density(x, m, 0.03)
    bounds, shape = [(-0.2, 1.1), (0.05, 1.3)], (37, 29)
    got = sd.to_grid(x, A, 0.03, bounds, shape, masses=m, densities=rho, normalize=True)
    want = sphcore.to_grid(x, A, 0.03, bounds, shape, masses=m, densities=rho, normalize=True)
    assert np.isnan(want).any()  # cells that no particle reaches: NaN on both sides
    assert_close(got.compute(), want)


def test_to_grid_linear_correction_with_query_lengths() -> None:
    # Gathered: h_mode="gather" with h_query per cell, the linear correction, several fields.
    x, h = clustered(8000, 3, seed=3)
    V = np.full(len(x), 1.0 / len(x))
    bounds, shape = [(0.1, 0.9), (0.0, 1.0), (0.2, 0.7)], (12, 15, 9)
    hq = np.random.default_rng(4).uniform(0.03, 0.09, np.prod(shape))
    options = dict(volumes=V, box=1.0, h_mode="gather", h_query=hq, correction="linear")
    got = sd.to_grid(chunked(x, 3000), chunked(fields(x), 3000), chunked(h, 3000), bounds, shape, **options)
    want = sphcore.to_grid(x, fields(x), h, bounds, shape, **options)
    assert got.shape == shape + (2,)
    assert_close(got.compute(), want)


def test_to_grid_in_single_precision_agrees_to_its_rounding() -> None:
    # float32 sums round each term: another order moves them by float32's rounding, not 1e-13.
    x, h = clustered(6000, 2, seed=5)
    V = np.full(len(x), 1.0 / len(x))
    bounds, shape = [(0.0, 1.0)] * 2, (40, 40)
    got = sd.to_grid(chunked(x, 2000), field(x), h, bounds, shape, volumes=V, box=1.0, dtype=np.float32)
    want = sphcore.to_grid(x, field(x), h, bounds, shape, volumes=V, box=1.0, dtype=np.float32)
    assert got.dtype == np.float32
    np.testing.assert_allclose(got.compute(), want, rtol=0, atol=1e-5 * float(np.abs(want).max()))


def test_the_result_does_not_depend_on_the_chunks() -> None:
    # The same particles as NumPy arrays and as dask arrays in uneven chunks: the same blocks, the
    # same halos in the same order, so the same bits.
    x, h = clustered(10_000, 3, seed=6)
    A, V = field(x), np.full(len(x), 1.0 / len(x))
    bounds, shape = [(0.0, 1.0)] * 3, (16, 16, 16)
    cuts = (1234, 4000, 9, 3000, 1757)
    from_numpy = sd.to_grid(x, A, h, bounds, shape, volumes=V, box=1.0).compute()
    from_dask = sd.to_grid(
        chunked(x, cuts), chunked(A, cuts), chunked(h, cuts), bounds, shape, volumes=chunked(V, cuts), box=1.0
    ).compute()
    np.testing.assert_array_equal(from_dask, from_numpy)
    assert_close(from_numpy, sphcore.to_grid(x, A, h, bounds, shape, volumes=V, box=1.0))


def test_blocks_with_an_empty_halo_and_without_particles() -> None:
    # Five small particles in one corner of a wide open grid cut into 16 blocks: the split of
    # five points leaves blocks without a particle of their own, some reached by a neighbour's
    # support and some by none.
    x = np.array([[0.05, 0.05], [0.1, 0.08], [0.12, 0.2], [0.3, 0.1], [0.22, 0.3]])
    h = np.array([0.05, 0.04, 0.06, 0.08, 0.05])
    A, V = field(x), np.full(5, 0.01)
    bounds, shape = [(0.0, 1.0), (0.0, 1.0)], (32, 32)
    spec = np.array(bounds)
    cells = decomposition._in_cells(x, 2.0 * h, spec, shape, np.zeros(2))
    leaves = decomposition._kd_cells(cells, shape, [1 / 32, 1 / 32], 16)
    owns, reached = [], []
    for start, stop in leaves:
        lo, hi = np.array(start) / 32, np.array(stop) / 32
        owns.append(bool(np.all((x >= lo) & (x < hi), axis=1).any()))
        gap = np.maximum(np.maximum(lo + 1 / 64 - x, x - (hi - 1 / 64)), 0.0)  # to the cell centres
        reached.append(bool((np.linalg.norm(gap, axis=1) < 2.0 * h).any()))
    assert len(leaves) == 16
    assert any(r and not o for o, r in zip(owns, reached))  # no particle, a halo
    assert any(not r for r in reached)  # an empty halo
    for normalize in (False, True):
        got = sd.to_grid(x, A, h, bounds, shape, volumes=V, normalize=normalize, blocks=16)
        assert_close(got.compute(), sphcore.to_grid(x, A, h, bounds, shape, volumes=V, normalize=normalize))


def test_particles_on_block_faces() -> None:
    # A lattice whose particles sit on cell edges (i / 32), where the blocks of grids and images
    # are cut, with h per particle: the grid and a projection; and the densities at the
    # particles, whose blocks are cut through sample points, here rows of the lattice.
    side = np.arange(32) / 32
    x = np.stack(np.meshgrid(side, side, indexing="ij"), axis=-1).reshape(-1, 2)
    h = 0.04 + 0.02 * np.sin(7.0 * x[:, 0]) ** 2
    A, m = field(x), np.full(len(x), 1.0 / len(x))
    bounds, shape = [(0.0, 1.0)] * 2, (32, 32)
    got = sd.to_grid(chunked(x, 300), A, h, bounds, shape, volumes=m, box=1.0, blocks=8)
    assert any(len(c) > 1 for c in got.chunks)
    assert_close(got.compute(), sphcore.to_grid(x, A, h, bounds, shape, volumes=m, box=1.0))
    faces = {
        float(v) for leaf in decomposition._kd_space(x, 8) for v in np.concatenate(leaf) if np.isfinite(v)
    }
    assert faces and faces <= set(side.tolist())  # the densities' blocks: faces through particles
    rho = sd.density(chunked(x, 300), m, chunked(h, 300), box=1.0, blocks=8)
    assert_close(rho.compute(), sphcore.density(x, m, h, box=1.0))
    x3 = np.concatenate([x, (np.arange(len(x)) % 8)[:, None] / 8], axis=1)
    image = sd.project(x3, A, h, bounds, shape, volumes=m, box=1.0, blocks=8)
    np.testing.assert_array_equal(
        image.compute(), sphcore.project(x3, A, h, bounds, shape, volumes=m, box=1.0)
    )


def morton_order(x, bits=6):
    """The particles in Morton (Z) order of a 2**bits grid: chunks of a snapshot written in
    spatial order, as SWIFT's cells or a Peano-Hilbert order are."""
    q = np.minimum((x * 2**bits).astype(np.int64), 2**bits - 1)
    key = np.zeros(len(x), dtype=np.int64)
    for b in range(bits):
        for a in range(x.shape[1]):
            key |= ((q[:, a] >> b) & 1) << (x.shape[1] * b + a)
    return np.argsort(key, kind="stable")


def test_chunks_give_pieces_only_to_the_blocks_they_reach(monkeypatch) -> None:
    # 64 chunks, each a cube of an eighth of the box's side, and 27 blocks: each chunk reaches
    # some of the blocks, and the graph holds only those pieces (the results are the same). In
    # this process: thousands of small tasks, which two local workers take long to exchange.
    from sphcore.distributed import _halos

    monkeypatch.setitem(dask.config.config, "scheduler", "synchronous")

    x = uniform(32_000, 3, seed=21)
    x = x[morton_order(x)]
    h = np.full(len(x), 1.2 * len(x) ** (-1 / 3)) * np.random.default_rng(21).uniform(0.8, 1.2, len(x))
    A, V = field(x), np.full(len(x), 1.0 / len(x))
    calls = []
    meets = _halos._meets
    monkeypatch.setattr(_halos, "_meets", lambda *args: calls.append(meets(*args)) or calls[-1])
    bounds, shape = [(0.0, 1.0)] * 3, (18, 18, 18)
    got = sd.to_grid(chunked(x, 500), A, chunked(h, 500), bounds, shape, volumes=V, box=1.0, blocks=27)
    assert len(calls) == 64 * 27 and sum(calls) <= 0.7 * len(calls)
    assert_close(got.compute(), sphcore.to_grid(x, A, h, bounds, shape, volumes=V, box=1.0))
    calls.clear()
    image = sd.project(
        chunked(x, 500), A, chunked(h, 500), bounds[:2], (32, 32), volumes=V, box=1.0, blocks=27
    )
    assert sum(calls) <= 0.7 * len(calls)
    np.testing.assert_array_equal(
        image.compute(), sphcore.project(x, A, h, bounds[:2], (32, 32), volumes=V, box=1.0)
    )
    calls.clear()
    rho = sd.density(chunked(x, 500), V, chunked(h, 500), box=1.0, blocks=27)
    assert sum(calls) < len(calls)
    assert_close(rho.compute(), sphcore.density(x, V, h, box=1.0))


# -- points -------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("h_mode", "options"),
    [("scatter", {}), ("gather", dict(normalize=True)), ("symmetric", dict(correction="linear"))],
)
def test_interpolate_at_dask_points(h_mode: str, options: dict) -> None:
    x, h = clustered(16_000, 3, seed=7)
    V = np.full(len(x), 1.0 / len(x))
    rng = np.random.default_rng(8)
    # Points inside and beyond the box (wrapped into it on its periodic axes, as the engine does,
    # and beyond the particles on the open axis).
    at = np.concatenate([rng.uniform(-0.2, 1.2, (1500, 3)), 0.45 + 0.03 * rng.standard_normal((500, 3))])
    hq = rng.uniform(0.01, 0.06, len(at)) if h_mode != "scatter" else None
    box = [1.0, None, 1.0]
    got = sd.interpolate(
        chunked(x, 4000),
        chunked(fields(x), 4000),
        chunked(h, 4000),
        chunked(at, 700),
        volumes=V,
        box=box,
        h_mode=h_mode,
        h_query=None if hq is None else chunked(hq, 700),
        **options,
    )
    assert got.shape == (2000, 2) and got.chunks[0] == (700, 700, 600)
    want, diag = sphcore.interpolate(
        x, fields(x), h, at, volumes=V, box=box, h_mode=h_mode, h_query=hq, diagnostics=True, **options
    )
    if "correction" not in options:
        assert_close(got.compute(), want)
        return
    # The correction solves a moment matrix: the sums' rounding grows by up to its condition
    # number (thousands beyond the particles on the open axis), the same on both sides.
    condition = np.where(np.isfinite(diag.condition), diag.condition, 1.0)[:, None]
    scale = float(np.nanmax(np.abs(want)))
    error = np.abs(got.compute() - want)
    assert np.array_equal(np.isnan(error), np.isnan(want))
    assert np.all(np.nan_to_num(error) <= 1e-13 * scale * np.maximum(1.0, condition / 100.0))


@pytest.mark.parametrize("h_mode", ["scatter", "gather", "symmetric"])
def test_density_at_the_particles(h_mode: str) -> None:
    x, h = clustered(12_000, 2, seed=9)
    m = np.random.default_rng(10).uniform(0.5, 1.5, len(x)) / len(x)
    got = sd.density(chunked(x, 2500), chunked(m, 2500), chunked(h, 2500), box=1.0, h_mode=h_mode)
    assert got.chunks == ((2500,) * 4 + (2000,),)
    assert_close(got.compute(), sphcore.density(x, m, h, box=1.0, h_mode=h_mode))


def test_density_at_points_with_one_h_in_an_open_box() -> None:
    x = uniform(8000, 3, seed=11)
    at = np.random.default_rng(12).uniform(-0.1, 1.1, (3000, 3))
    got = sd.density(x, 1.0 / len(x), 0.08, at=at)
    assert_close(got.compute(), sphcore.density(x, 1.0 / len(x), 0.08, at=at))


def test_query_points_far_from_every_particle() -> None:
    # Blocks of queries that no support reaches: empty halos, 0 for the density, NaN normalised.
    x = uniform(3000, 2, seed=13) * 0.3
    at = np.concatenate([np.random.default_rng(14).uniform(0.0, 3.0, (600, 2)), x[:50]])
    V = np.full(len(x), 1.0 / len(x))
    got = sd.interpolate(x, field(x), 0.02, at, volumes=V, normalize=True, blocks=12)
    want = sphcore.interpolate(x, field(x), 0.02, at, volumes=V, normalize=True)
    assert np.isnan(want).sum() > 300
    assert_close(got.compute(), want)
    assert_close(sd.density(x, V, 0.02, at=at, blocks=12).compute(), sphcore.density(x, V, 0.02, at=at))


# -- projections --------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["pixel", "pencil"])
def test_project_is_bit_identical_on_dyadic_pixels(method: str) -> None:
    x, h = clustered(20_000, 3, seed=15)
    rho = np.full(len(x), 1.0)
    V = np.full(len(x), 1.0 / len(x))
    bounds, shape = [(0.0, 1.0), (0.25, 0.75)], (64, 32)
    got = sd.project(
        chunked(x, 6000), rho, chunked(h, 6000), bounds, shape, volumes=V, box=1.0, method=method
    )
    want = sphcore.project(x, rho, h, bounds, shape, volumes=V, box=1.0, method=method)
    assert got.shape == (32, 64)
    np.testing.assert_array_equal(got.compute(), want)


def test_project_weighted_along_an_axis_on_other_pixels() -> None:
    x, h = clustered(12_000, 3, seed=16)
    V = np.full(len(x), 1.0 / len(x))
    w = np.random.default_rng(17).uniform(0.0, 2.0, len(x))
    bounds, shape = [(0.05, 0.95), (0.1, 0.8)], (45, 31)
    options = dict(volumes=V, weights=w, axis=0, box=[1.0, 1.0, 1.0])
    got = sd.project(x, fields(x), h, bounds, shape, **options)
    assert_close(got.compute(), sphcore.project(x, fields(x), h, bounds, shape, **options))


def test_project_rotated_in_an_open_box() -> None:
    x, h = clustered(8000, 3, seed=18)
    c, s = np.cos(0.4), np.sin(0.4)
    rotation = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]) @ np.array(
        [[1, 0, 0], [0, c, -s], [0, s, c]]
    )
    bounds, shape = [(-0.6, 0.6), (-0.5, 0.7)], (40, 36)
    got = sd.project(x - 0.5, field(x), h, bounds, shape, volumes=1.0 / len(x), rotation=rotation, blocks=6)
    want = sphcore.project(x - 0.5, field(x), h, bounds, shape, volumes=1.0 / len(x), rotation=rotation)
    assert_close(got.compute(), want)


# -- bad input ------------------------------------------------------------------------------------------


def _particles(n=2000):
    x = uniform(n, 3, seed=19)
    return x, field(x), np.full(n, 0.06), np.full(n, 1.0 / n)


def test_chunks_across_the_coordinates_or_fields_are_refused() -> None:
    x, A, h, V = _particles()
    bounds, shape = [(0, 1)] * 3, (8, 8, 8)
    with pytest.raises(ValueError, match=r"`positions` must be chunked along its rows only .*\(2, 1\)"):
        sd.to_grid(da.from_array(x, chunks=(500, 2)), A, h, bounds, shape, volumes=V)
    with pytest.raises(ValueError, match=r"`values` must be chunked along its rows only .*the fields"):
        sd.to_grid(chunked(x, 500), da.from_array(fields(x), chunks=(500, 1)), h, bounds, shape, volumes=V)
    with pytest.raises(ValueError, match=r"`at` must be chunked along its rows only"):
        sd.interpolate(x, A, h, da.from_array(x[:100], chunks=(50, 1)), volumes=V)


def test_mismatched_chunks_are_refused() -> None:
    x, A, h, V = _particles()
    bounds, shape = [(0, 1)] * 3, (8, 8, 8)
    with pytest.raises(
        ValueError,
        match=r"`h` must be chunked like `positions` along the particles \(axis 0\), got chunks "
        r"\(1000, 1000\) for `h` and \(500, 500, 500, 500\) for `positions`",
    ):
        sd.to_grid(chunked(x, 500), A, chunked(h, 1000), bounds, shape, volumes=V)
    with pytest.raises(ValueError, match=r"`volumes` must be chunked like `values`"):
        sd.to_grid(x, chunked(A, 700), h, bounds, shape, volumes=chunked(V, 500))
    with pytest.raises(ValueError, match=r"`masses` must be chunked like `positions`"):
        sd.density(chunked(x, 500), chunked(V, 400), h)
    with pytest.raises(ValueError, match=r"`h_query` must be chunked like `at` along the query points"):
        sd.interpolate(x, A, h, chunked(x[:90], 30), volumes=V, h_mode="gather", h_query=chunked(h[:90], 45))


def test_bad_values_are_named_by_their_index_in_the_whole_array() -> None:
    x, A, h, V = _particles()
    bounds, shape = [(0, 1)] * 3, (8, 8, 8)
    bad = A.copy()
    bad[1234] = np.nan
    with pytest.raises(ValueError, match=r"`values` must be finite, got nan at index 1234$"):
        sd.to_grid(chunked(x, 500), chunked(bad, 500), h, bounds, shape, volumes=V).compute()
    bad = h.copy()
    bad[1777] = -1.0
    with pytest.raises(ValueError, match=r"`h` must be finite and > 0, got -1.0 at index 1777$"):
        sd.interpolate(chunked(x, 500), A, chunked(bad, 500), x[:10], volumes=V).compute()
    outside = x.copy()
    outside[1999, 2] = 1.0
    with pytest.raises(
        ValueError, match=r"`positions` must lie in \[0, 1\) on periodic axis 2, got 1.0 at index"
    ):
        sd.density(chunked(outside, 500), V, h, box=1.0).compute()
    with pytest.raises(ValueError, match=r"`masses` must be finite and > 0, got -2.0$"):
        sd.density(x, -2.0, h)
    at = x[:40].copy()
    at[33, 1] = np.inf
    with pytest.raises(ValueError, match=r"`at` must be finite, got inf at index \(33, 1\)$"):
        sd.interpolate(x, A, h, chunked(at, 10), volumes=V).compute()
    with pytest.raises(
        ValueError, match=r"`box` length 1 on axis 0 is shorter than twice the kernel support 0.6"
    ):
        sd.density(x, V, 0.3, box=1.0)
    wide = h.copy()
    wide[1500] = 0.3
    with pytest.raises(ValueError, match=r"shorter than twice the kernel support 0.6 \(radius \* max\(h\)\)"):
        sd.to_grid(chunked(x, 500), A, chunked(wide, 500), bounds, shape, volumes=V, box=1.0).compute()


def test_other_bad_arguments() -> None:
    x, A, h, V = _particles()
    bounds, shape = [(0, 1)] * 3, (8, 8, 8)
    with pytest.raises(TypeError, match=r"`h` must be real numbers \(not bools\), got a dask array"):
        sd.to_grid(x, A, chunked(h > 0, 500), bounds, shape, volumes=V)
    with pytest.raises(ValueError, match=r"`values` must have shape \(2000,\) or \(2000, F\)"):
        sd.to_grid(x, A[:-1], h, bounds, shape, volumes=V)
    with pytest.raises(ValueError, match=r"`shape` must have 3 entries"):
        sd.to_grid(x, A, h, bounds, (8, 8), volumes=V)
    with pytest.raises(ValueError, match=r"`blocks` must be an integer >= 1, got 0"):
        sd.to_grid(x, A, h, bounds, shape, volumes=V, blocks=0)
    with pytest.raises(ValueError, match=r"`h_query` is only used with h_mode='gather' or 'symmetric'"):
        sd.interpolate(x, A, h, x[:5], volumes=V, h_query=0.1)
    with pytest.raises(ValueError, match=r"`h_query` is required for h_mode='gather'"):
        sd.interpolate(x, A, h, x[:5], volumes=V, h_mode="gather")
    with pytest.raises(ValueError, match=r"`volumes` missing"):
        sd.interpolate(x, A, h, x[:5])
    with pytest.raises(ValueError, match=r"project\(\) needs 3-D `positions`"):
        sd.project(x[:, :2], A, h, [(0, 1)] * 2, (4, 4), volumes=V)
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'diagnostics'"):
        sd.interpolate(x, A, h, x[:5], volumes=V, diagnostics=True)


# -- smoothing lengths ---------------------------------------------------------------------------------


def assert_lengths(got, want, rtol=1e-13):
    """h and densities equal to `rtol`: the same iterations on the same neighbours, the sums in
    another order."""
    for g, w in zip(got, want):
        g = np.asarray(g)
        assert g.shape == w.shape
        np.testing.assert_allclose(g, w, rtol=rtol, atol=0)


def test_smoothing_lengths_of_a_clustered_set_in_a_periodic_box() -> None:
    x, _ = clustered(12_000, 3, seed=11)
    m = np.random.default_rng(11).uniform(0.5, 1.5, len(x)) / len(x)
    h, rho = sd.smoothing_lengths(chunked(x, 3000), chunked(m, 3000), box=1.0, blocks=6)
    assert h.chunks == ((3000,) * 4,) and rho.chunks == h.chunks
    got = dask.compute(h, rho)
    assert_lengths(got, sphcore.smoothing_lengths(x, m, box=1.0))


@pytest.mark.parametrize("dim", [2, 3])
def test_smoothing_lengths_in_an_open_box(dim: int) -> None:
    # Open space: the halos of the outer blocks reach far, the background's h is 10-30 times the
    # cluster's.
    x, _ = clustered(8000, dim, seed=12)
    got = dask.compute(*sd.smoothing_lengths(chunked(x, 2000), 1.0 / len(x), eta=1.3, blocks=5))
    assert_lengths(got, sphcore.smoothing_lengths(x, 1.0 / len(x), eta=1.3))


def test_smoothing_lengths_from_neighbours_and_from_guesses() -> None:
    x = uniform(6000, 3, seed=13)
    m = np.full(len(x), 1.0 / len(x))
    got = dask.compute(*sd.smoothing_lengths(chunked(x, 1500), m, n_neighbours=40, box=1.0, blocks=4))
    want = sphcore.smoothing_lengths(x, m, n_neighbours=40, box=1.0)
    assert_lengths(got, want)
    assert np.array_equal(got[0], want[0])  # the same distances: h bit for bit
    guess = np.full(len(x), 0.05)
    got = dask.compute(*sd.smoothing_lengths(chunked(x, 1500), m, h_guess=chunked(guess, 1500), box=1.0))
    assert_lengths(got, sphcore.smoothing_lengths(x, m, h_guess=guess, box=1.0))


def test_smoothing_lengths_solved_again_on_a_longer_halo(monkeypatch) -> None:
    # First halos a tenth as long as the sample suggests: every block is solved a second time, on
    # the reach the first solve reported, and ends where the single machine does.
    from sphcore.distributed import _lengths

    monkeypatch.setattr(_lengths, "FIRST_REACH", 0.15)
    calls = []
    solve = _lengths._solve_block

    def counted(*args):
        result = solve(*args)
        calls.append((args[-1], result.used, args[-2]))
        return result

    monkeypatch.setattr(_lengths, "_solve_block", counted)
    x, _ = clustered(6000, 3, seed=14)
    with dask.config.set(scheduler="synchronous"):  # in this process, where the patches are
        got = dask.compute(*sd.smoothing_lengths(chunked(x, 2000), 1.0 / len(x), box=1.0, blocks=4))
    assert_lengths(got, sphcore.smoothing_lengths(x, 1.0 / len(x), box=1.0))
    firsts = [used > reach for final, used, reach in calls if not final]
    assert len(firsts) == 4 and all(firsts) and sum(final for final, _, _ in calls) == 4


def test_smoothing_lengths_of_few_particles_and_of_none() -> None:
    x = uniform(60, 3, seed=15)
    got = dask.compute(*sd.smoothing_lengths(chunked(x, 25), 1.0, n_neighbours=8, blocks=3))
    assert_lengths(got, sphcore.smoothing_lengths(x, 1.0, n_neighbours=8))
    h, rho = sd.smoothing_lengths(np.zeros((0, 3)), 1.0)
    assert h.shape == rho.shape == (0,)


@pytest.mark.parametrize(("n", "box"), [(2, None), (3, None), (3, 1.0), (1, 1.0)])
def test_smoothing_lengths_of_too_few_particles_fail_as_on_one_machine(n: int, box: float | None) -> None:
    """A set too small to solve has one halo, the whole set: its error is the single machine's
    (naming the first particle of the block that raised it)."""
    x = uniform(n, 3, seed=17)
    with pytest.raises(ValueError) as expected:
        sphcore.smoothing_lengths(x, 1.0, box=box)
    with pytest.raises(ValueError) as got:
        dask.compute(*sd.smoothing_lengths(chunked(x, 2), chunked(np.ones(n), 2), box=box))
    unnamed = [re.sub(r"particle \d+", "particle", str(e.value)) for e in (got, expected)]
    assert unnamed[0] == unnamed[1]


def test_smoothing_lengths_bad_input() -> None:
    x = uniform(3000, 3, seed=16)
    m = np.full(len(x), 1.0 / len(x))
    with pytest.raises(ValueError, match=r"`masses` must be chunked like `positions`"):
        sd.smoothing_lengths(chunked(x, 1000), chunked(m, 700))
    with pytest.raises(ValueError, match=r"give `eta` or `n_neighbours`, not both"):
        sd.smoothing_lengths(chunked(x, 1000), m, eta=1.2, n_neighbours=10)
    with pytest.raises(ValueError, match=r"`eta` must exceed"):
        sd.smoothing_lengths(chunked(x, 1000), m, eta=0.1)
    with pytest.raises(ValueError, match=r"`tol` must be"):
        sd.smoothing_lengths(chunked(x, 1000), m, tol=0.0)
    bad = m.copy()
    bad[2345] = -1.0
    with pytest.raises(ValueError, match=r"`masses` must be finite and > 0, got -1.0 at index 2345"):
        dask.compute(*sd.smoothing_lengths(chunked(x, 1000), chunked(bad, 1000)))
    # Particles no h can solve for, named by their index in the whole array: 200 at one point,
    # whose own terms alone outweigh the target.
    crowded = x.copy()
    crowded[2500:2700] = 0.5
    with pytest.raises(ValueError, match=r"particle 2500 at \[0.5, 0.5, 0.5\] shares its position"):
        dask.compute(*sd.smoothing_lengths(chunked(crowded, 1000), m, box=1.0, blocks=4))


# -- the package ----------------------------------------------------------------------------------------


def test_import_sphcore_does_not_import_dask() -> None:
    code = "import sys, sphcore; sys.exit('dask' in sys.modules or 'distributed' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_examples_in_the_docstrings() -> None:
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    failures: list[str] = []
    modules = [
        sd,
        *(
            sys.modules[f"sphcore.distributed.{name}"]
            for name in ("_grids", "_images", "_lengths", "_points")
        ),
    ]
    tests = [
        test
        for module in modules
        for test in finder.find(module, module.__name__, globs={"np": np, "sphcore": sphcore})
    ]
    assert sum(len(t.examples) for t in tests) > 10
    for test in tests:
        runner.run(test, out=failures.append)
    assert runner.summarize(verbose=False).failed == 0, "".join(failures)
