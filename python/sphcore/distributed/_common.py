"""The graph's common parts: the scheduler's threads, tasks, chunks, the settings, and the
checks of the values that the tasks make on their chunks."""

from __future__ import annotations

import sys
from typing import Any, Union

import dask
import dask.array as da
import numpy as np
from dask.delayed import Delayed
from numpy.typing import ArrayLike, NDArray

from .._particles import _available_threads
from .._validation import (
    H_MAX,
    H_MIN,
    FloatArray,
    require_count,
)

# Dask's functions are not annotated: they are called through these (as Any), their results
# annotated where they are kept.
_dask: Any = dask
_da: Any = da

#: An input array: NumPy (or anything NumPy reads) or a ``dask.array.Array``.
Chunked = Union[ArrayLike, da.Array]

#: Blocks per worker thread, when ``blocks`` is not given.
BLOCKS_PER_THREAD = 4
#: The seed of the sample the blocks are cut from (the same inputs give the same blocks).
SAMPLE_SEED = 20240612
#: Sample points per block, and at most in all.
SAMPLE_PER_BLOCK, SAMPLE_MAX = 1000, 100_000
#: The halo test's margin: a particle within (1 + HALO_MARGIN) times its reach of a block is taken.
HALO_MARGIN = 1e-6
#: NumPy arrays are cut into one chunk per worker thread, of at least this many rows.
NUMPY_CHUNK_ROWS = 1 << 14

#: What each per-particle (or per-query) argument must hold, checked chunk by chunk in the tasks.
CHECKS = {
    "positions": "finite",
    "at": "finite",
    "values": "finite",
    "h": "h",
    "h_query": "h",
    "volumes": "positive",
    "masses": "positive",
    "densities": "positive",
    "weights": "nonnegative",
    "h_guess": "h",
    "rows": "finite",
}


# -- the scheduler --------------------------------------------------------------------------------


def _threads() -> int:
    """Worker threads of the active scheduler: a ``distributed.Client``'s, else Dask's default
    (its ``num_workers`` setting, or this machine's cores)."""
    distributed = sys.modules.get("distributed")
    if distributed is not None:
        try:
            client = distributed.default_client()
        except ValueError:  # no client
            pass
        else:
            return max(1, sum(int(n) for n in client.nthreads().values()))
    configured = dask.config.get("num_workers", None)
    return max(1, int(configured) if configured else _available_threads())


def _block_count(blocks: Any) -> int:
    return BLOCKS_PER_THREAD * _threads() if blocks is None else require_count("blocks", blocks)


def _task(function: Any, *args: Any, nout: int | None = None) -> Any:
    """``dask.delayed(function, nout=nout)(*args)``: one task of the graph (a Delayed, or with
    `nout` a tuple of them)."""
    return dask.delayed(function, nout=nout)(*args)  # type: ignore[attr-defined]


def _chunk_tasks(array: da.Array) -> list[Delayed]:
    """The chunks of an array chunked along axis 0 only, one Delayed each, in order."""
    chunks: Any = array
    return list(chunks.to_delayed().reshape(-1))


# -- checks of the values, in the tasks -----------------------------------------------------------


def _check(
    name: str,
    rows: FloatArray,
    kind: str,
    start: int | NDArray[np.int64],
    box: FloatArray | None = None,
    *,
    scalar: bool = False,
) -> None:
    """The single-machine functions' checks on one chunk, whose first row is row `start` of the
    whole array (or on rows `start` of it): the message gives the index in the whole array (none
    for a scalar)."""

    def fail(message: str, bad: NDArray[np.bool_]) -> None:
        if scalar:
            raise ValueError(message)
        at = np.unravel_index(int(np.argmax(bad)), bad.shape)
        row = int(at[0]) + start if isinstance(start, int) else int(start[int(at[0])])
        index = (row, *(int(i) for i in at[1:]))
        raise ValueError(f"{message} at index {index[0] if len(index) == 1 else index}")

    finite = np.isfinite(rows)
    if kind in ("positive", "h"):
        bad = ~(finite & (rows > 0))
        if bad.any():
            fail(f"`{name}` must be finite and > 0, got {rows[bad].flat[0]}", bad)
    elif not finite.all():
        fail(f"`{name}` must be finite, got {rows[~finite].flat[0]}", ~finite)
    if kind == "h":
        bad = ~((rows >= H_MIN) & (rows <= H_MAX))
        if bad.any():
            fail(f"`{name}` must be in [{H_MIN:g}, {H_MAX:g}], got {float(rows[bad].flat[0])!r}", bad)
    if kind == "nonnegative":
        bad = rows < 0
        if bad.any():
            fail(f"`{name}` must be >= 0, got {rows[bad].flat[0]}", bad)
    lengths = np.zeros(0) if box is None else box
    for axis in np.flatnonzero(lengths > 0):
        column = rows[:, axis]
        bad = (column < 0) | (column >= lengths[axis])
        if bad.any():
            fail(
                f"`{name}` must lie in [0, {lengths[axis]:g}) on periodic axis {axis}, got "
                f"{float(column[int(np.argmax(bad))])!r}",
                bad,
            )
