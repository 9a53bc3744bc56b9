"""``sphcore.distributed`` on particles that do not fit one worker: a bounded-memory run.

A clustered particle set (a Plummer sphere in a uniform background, h from the density, eight
fields: 104 bytes a particle) three times the size of one worker's memory limit, and half as
large again as the two workers' together, is generated chunk by chunk into a zarr store by the
cluster itself (no process ever holds it whole), read back with ``dask.array.from_zarr`` and
projected by :func:`sphcore.distributed.project` on a ``LocalCluster`` of two single-threaded
workers with that limit. The particles are stored in spatial order, as snapshot writers store
them (SWIFT's cells, Gadget's Peano-Hilbert order): the cells of an octree refined until each
holds at most ``LEAF`` particles, in Morton order, so that each chunk is compact and reaches
few blocks.

The test holds each worker's peak resident memory (the kernel's own high-water mark,
``VmHWM``, reset after the store is written) under the limit, requires that no worker was
restarted on the way, and compares the image with a reference summed in this process from
single-machine :func:`sphcore.project` images of the store's chunks, one chunk at a time. It
prints each worker's peak memory and what it spilled to disk (run pytest with ``-s``), and
records them as properties of the test suite (``record_testsuite_property``: a JUnit XML report,
``pytest --junitxml``, has them).
"""

from __future__ import annotations

import logging
import math
import os
import sys

import numpy as np
import pytest

import sphcore

pytest.importorskip("dask")
pytest.importorskip("distributed")
pytest.importorskip("zarr")

import cloudpickle
import dask
import dask.array as da
import zarr
from distributed import Client, LocalCluster

import sphcore.distributed as sd

# The functions below run on the workers, which cannot import this file: pickle them by value.
cloudpickle.register_pickle_by_value(sys.modules[__name__])

MIB = 2**20
#: Each worker's memory limit; the particle set: particles, fields per particle, the store's
#: chunks (particles), and float64 bytes per particle (positions, h, density and the fields).
LIMIT = 384 * MIB
N, FIELDS, CHUNK = 45 * 2**18, 8, 2**18
BYTES_PER_PARTICLE = 8 * (3 + 1 + 1 + FIELDS)
#: The image: pixels per side, and blocks. A block's call holds about five times its halo's bytes:
#: with 128 blocks the largest halo (214,000 particles, in the sphere's core) makes about 110 MiB.
#: More blocks give each chunk more pieces, and Dask reads a chunk's spilled pieces back whole for
#: each piece taken from them.
PIXELS, BLOCKS = 256, 128
BOUNDS = [(0.0, 1.0), (0.0, 1.0)]
#: The workers' memory thresholds, as fractions of LIMIT. A block's call allocates up to ~110 MiB
#: (29 % of the limit) while it runs, on top of what the worker keeps: with Dask's defaults (spill
#: at 70 %, pause at 80 %) a worker could reach its nanny's 95 % and be restarted, as it was on a
#: machine of this kind. Spilling and pausing earlier leave room for one call; the nanny does not
#: restart, so the test itself holds the peak under the limit and requires that no worker died.
MEMORY = {
    "distributed.worker.memory.target": 0.45,
    "distributed.worker.memory.spill": 0.55,
    "distributed.worker.memory.pause": 0.65,
    "distributed.worker.memory.terminate": False,
}

# The clustered set: a Plummer sphere of scale length A truncated at TRUNCATION, centred in the
# unit cube, holding 85 % of the particles, and a uniform background (15 %); h from the number
# density so that NEIGHBOURS particles lie within 2h (M4's support).
A, TRUNCATION, BACKGROUND, NEIGHBOURS, SEED = 0.025, 0.5, 0.15, 57, 20251218
#: The octree's cells hold at most this many particles (expected), and are at most this deep.
LEAF, DEPTH = 2**15, 12


def plummer_fraction(r):
    """M(<r) / M of the untruncated Plummer sphere."""
    s = r / A
    return s**3 / (1.0 + s * s) ** 1.5


def density_shape(x):
    """The set's number density at x, per particle: (1 - BACKGROUND) times the truncated
    Plummer sphere's (normalised in the cube) plus BACKGROUND."""
    r = np.linalg.norm(x - 0.5, axis=-1)
    sphere = 3.0 / (4.0 * math.pi * A**3) * (1.0 + (r / A) ** 2) ** -2.5 / plummer_fraction(TRUNCATION)
    return (1.0 - BACKGROUND) * np.where(r < TRUNCATION, sphere, 0.0) + BACKGROUND


_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(8)


def expected_fraction(lo, side):
    """The set's fraction in the cube [lo, lo + side]: Gauss-Legendre on 8^3 points."""
    t = [lo[axis] + side * (_NODES + 1.0) / 2.0 for axis in range(3)]
    points = np.stack(np.meshgrid(*t, indexing="ij"), axis=-1)
    weights = np.einsum("i,j,k->ijk", _WEIGHTS, _WEIGHTS, _WEIGHTS)
    return float(np.sum(weights * density_shape(points)) * (side / 2.0) ** 3)


def octree_cells(n):
    """The leaves of the octree over the unit cube refined while a cell's expected count is
    above LEAF, in Morton order (children in x, y, z bit order, depth first): their lower
    corners, sides and particle counts (the expected counts, rounded to sum to n)."""
    corners, sides, expected = [], [], []

    def visit(lo, side, depth):
        share = n * expected_fraction(lo, side)
        if share <= LEAF or depth == DEPTH:
            corners.append(lo)
            sides.append(side)
            expected.append(share)
            return
        half = side / 2.0
        for child in range(8):
            offset = np.array([(child >> axis) & 1 for axis in range(3)], dtype=np.float64)
            visit(lo + half * offset, half, depth + 1)

    visit(np.zeros(3), 1.0, 0)
    share = np.asarray(expected) * (n / np.sum(expected))
    counts = np.floor(share).astype(np.int64)
    rest = np.argsort(counts - share)[: n - int(counts.sum())]  # largest remainders
    counts[rest] += 1
    return np.asarray(corners), np.asarray(sides), counts


def cell_positions(index, lo, side, count):
    """`count` positions in the cube [lo, lo + side] drawn from the set's density by rejection,
    from the cell's own seed."""
    rng = np.random.default_rng([SEED, index])
    if count == 0:
        return np.zeros((0, 3))
    nearest = np.clip(np.full(3, 0.5), lo, lo + side)  # the density falls off from the centre
    peak = float(density_shape(nearest))
    out, have = [], 0
    while have < count:
        x = lo + side * rng.random((2 * (count - have) + 16, 3))
        x = x[rng.random(len(x)) * peak < density_shape(x)]
        out.append(x)
        have += len(x)
    return np.clip(np.concatenate(out)[:count], 0.0, np.nextafter(1.0, 0.0))


def columns(x, n, count):
    """The stored columns of particles at x: h, the density (masses 1 / n) and `count` fields
    (the density, the benchmarks' smooth field, then its powers)."""
    rho = density_shape(x)
    f = np.sin(2.0 * np.pi * x[:, 0]) * np.cos(2.0 * np.pi * x[:, 1]) + x[:, 2]
    return {
        "positions": x,
        "smoothing_length": 0.5 * (3.0 * NEIGHBOURS / (4.0 * math.pi * n * rho)) ** (1.0 / 3.0),
        "density": rho,
        "fields": np.stack([rho] + [f**k for k in range(1, count)], axis=1),
    }


def write_chunk(path, index, cells, n, chunk, count):
    """Chunk `index` of every column (rows index * chunk onwards, in the cells' order), made
    from the cells that overlap it, written into the store."""
    corners, sides, counts = cells
    ends = np.cumsum(counts)
    start, stop = index * chunk, min(n, (index + 1) * chunk)
    first, last = np.searchsorted(ends, start, side="right"), np.searchsorted(ends, stop - 1, side="right")
    x = np.concatenate([cell_positions(c, corners[c], sides[c], counts[c]) for c in range(first, last + 1)])
    begin = int(ends[first] - counts[first])
    group = zarr.open_group(path, mode="r+")
    for name, column in columns(x[start - begin : stop - begin], n, count).items():
        group[name][start:stop] = column
    return stop - start


def write_store(path, n=N, chunk=CHUNK, count=FIELDS):
    """The particle set as a zarr group of float64 arrays (positions, smoothing_length, density,
    fields) in chunks of `chunk` particles, each chunk generated and written by one task of the
    active scheduler. Returns the number of octree cells."""
    cells = octree_cells(n)
    group = zarr.open_group(path, mode="w")
    for name, width in {"positions": 3, "smoothing_length": 0, "density": 0, "fields": count}.items():
        shape, chunks = ((n, width), (chunk, width)) if width else ((n,), (chunk,))
        if hasattr(group, "create_array"):  # zarr 3
            group.create_array(name, shape=shape, chunks=chunks, dtype=np.float64, compressors=None)
        else:  # zarr 2
            group.create_dataset(name, shape=shape, chunks=chunks, dtype=np.float64, compressor=None)
    tasks = [dask.delayed(write_chunk)(path, i, cells, n, chunk, count) for i in range(-(-n // chunk))]
    assert sum(dask.compute(*tasks)) == n
    return len(cells[2])


def project_store(path, n, shape, blocks):
    """The store's projection by sphcore.distributed (lazy): the column of every field, by the
    pencil method (the pixel edges are binary fractions)."""
    x, h, rho, values = (
        da.from_zarr(path, component=name) for name in ("positions", "smoothing_length", "density", "fields")
    )
    return sd.project(
        x, values, h, BOUNDS, shape, masses=1.0 / n, densities=rho, method="pencil", blocks=blocks
    )


def reference_image(path, n, chunk, shape):
    """The same projection summed here from single-machine images of the store's chunks, one
    chunk at a time (the image is linear in the particles, and each chunk projects onto the
    whole image)."""
    group = zarr.open_group(path, mode="r")
    image = 0.0
    for start in range(0, n, chunk):
        rows = slice(start, start + chunk)
        image = image + sphcore.project(
            group["positions"][rows],
            group["fields"][rows],
            group["smoothing_length"][rows],
            BOUNDS,
            shape,
            masses=1.0 / n,
            densities=group["density"][rows],
            method="pencil",
            workers=-1,
        )
    return image


# -- what the workers report ------------------------------------------------------------------------


def reset_peak():
    """Resets this process's peak resident memory (Linux: writing 5 to clear_refs); its pid."""
    with open("/proc/self/clear_refs", "w") as refs:
        refs.write("5")
    return os.getpid()


def peak_memory():
    """This process's peak resident memory since the last reset, in bytes (VmHWM)."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmHWM in /proc/self/status")


def thresholds(dask_worker):
    """This worker's memory thresholds (target, spill, pause) as fractions of its limit."""
    manager = dask_worker.memory_manager
    return (manager.memory_target_fraction, manager.memory_spill_fraction, manager.memory_pause_fraction)


def spilled(dask_worker):
    """Bytes this worker wrote to its spill directory, and read back, so far."""
    metrics = getattr(dask_worker.data, "cumulative_metrics", {})
    return tuple(int(metrics.get((what, "bytes"), 0)) for what in ("disk-write", "disk-read"))


@pytest.mark.skipif(not os.path.exists("/proc/self/clear_refs"), reason="needs Linux's peak-memory reset")
def test_a_set_three_times_a_workers_memory_is_projected_within_its_limit(
    tmp_path, record_testsuite_property
):
    store = str(tmp_path / "particles.zarr")
    size = N * BYTES_PER_PARTICLE
    assert size > 3 * LIMIT  # three workers' worth: more than the two workers hold together
    shape = (PIXELS, PIXELS)
    with dask.config.set(MEMORY):  # the nannies pass it on to their workers
        cluster = LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            memory_limit=LIMIT,
            local_directory=str(tmp_path / "workers"),  # where the workers spill
            dashboard_address=":0",
            silence_logs=logging.ERROR,
        )
    with cluster, Client(cluster) as client:
        wanted = tuple(MEMORY[f"distributed.worker.memory.{name}"] for name in ("target", "spill", "pause"))
        assert set(client.run(thresholds).values()) == {wanted}
        write_store(store)
        pids = client.run(reset_peak)
        # A bounded wait: a worker that cannot get under its pause threshold waits for ever.
        got = client.compute(project_store(store, N, shape, BLOCKS)).result(timeout=300)
        peaks = client.run(peak_memory)
        spills = client.run(spilled)
        assert client.run(os.getpid) == pids, "a worker was restarted"
    record = record_testsuite_property
    record("memory_particle_set_mib", round(size / MIB))
    record("memory_limit_mib", round(LIMIT / MIB))
    record("memory_peak_per_worker_mib", " ".join(f"{p / MIB:.1f}" for p in peaks.values()))
    record("memory_spilled_per_worker_mib", " ".join(f"{s[0] / MIB:.0f}" for s in spills.values()))
    print(
        f"\nparticle set {size / MIB:.0f} MiB ({size / LIMIT:.2f} times a worker's limit of "
        f"{LIMIT / MIB:.0f} MiB); peak memory per worker "
        + ", ".join(f"{p / MIB:.0f}" for p in peaks.values())
        + " MiB; written to and read from disk per worker "
        + ", ".join(f"{w / MIB:.0f} / {r / MIB:.0f}" for w, r in spills.values())
        + " MiB"
    )
    assert max(peaks.values()) < LIMIT

    want = reference_image(store, N, CHUNK, shape)
    # The same terms (each pixel edge is a binary fraction, so each particle's share of a pixel
    # is the same double in its block and in its chunk) summed in another order: a pixel of n
    # terms then differs by about sqrt(n) units in the last place of its size, n up to ~1e5 in the
    # core (3e-14); 1e-12 of each field's largest value is that with room to spare.
    assert got.shape == want.shape
    errors = [
        float(np.max(np.abs(got[..., k] - want[..., k])) / np.max(np.abs(want[..., k])))
        for k in range(FIELDS)
    ]
    record("memory_largest_difference", f"{max(errors):.2e}")
    print(f"the image against the chunks' sum: {max(errors):.1e} of the largest value at most")
    for k, error in enumerate(errors):
        assert error <= 1e-12, f"field {k}: {error:.1e} of the largest value"
