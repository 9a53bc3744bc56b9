"""The graph's common parts: the scheduler's threads, tasks, chunks, the settings, and the
checks of the values that the tasks make on their chunks."""

from __future__ import annotations

import contextvars
import itertools
import operator
import sys
import uuid
from typing import Any, Union

import dask
import dask.array as da
import numpy as np
from dask.core import flatten
from dask.delayed import Delayed
from dask.highlevelgraph import HighLevelGraph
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
_flatten: Any = flatten
_Delayed: Any = Delayed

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


class _Ref:
    """A task's result, or an input array's chunk, in the graph being built: its key."""

    __slots__ = ("key",)

    def __init__(self, key: Any) -> None:
        self.key = key


class _Graph:
    """The graph of one call, built as one layer of tasks over the input arrays' layers.

    Each ``dask.delayed`` call merges the graphs of its arguments, and here most tasks take the
    results of many others (a block's pieces of every chunk, a chunk's targets of every block):
    built that way, the graph of a few thousand tasks took minutes. Here a task is a tuple
    ``(function, *arguments)`` in one dict, its arguments naming the keys of other tasks (in
    lists, which Dask's executor traverses); the dict becomes one layer of a HighLevelGraph,
    beside the layers of the input arrays, once, when the first output is made."""

    def __init__(self, name: str) -> None:
        self.name = f"sphcore-{name}-{uuid.uuid4().hex}"
        self.tasks: dict[Any, Any] = {}
        self.inputs: list[Any] = []
        self.count = itertools.count()
        self.graph: HighLevelGraph | None = None

    def _argument(self, value: Any) -> Any:
        if isinstance(value, _Ref):
            return value.key
        if isinstance(value, list):
            return [self._argument(v) for v in value]
        if isinstance(value, da.Array):  # a whole array (a mass sum, a block's query lengths)
            whole: Any = value
            array: Any = whole if whole.npartitions == 1 else whole.rechunk(whole.shape)
            self.inputs.append(array)
            return next(iter(_flatten(array.__dask_keys__())))
        if type(value) is tuple and any(isinstance(v, (_Ref, list)) for v in value):
            raise TypeError("tasks' results go in lists, not tuples")  # pragma: no cover
        return value

    def task(self, function: Any, *args: Any, nout: int | None = None) -> Any:
        """One task: a reference to its result, or with `nout`, a list of references to the
        items of the tuple it returns."""
        if self.graph is not None:
            raise RuntimeError("the graph is complete: no task can be added")  # pragma: no cover
        key = (self.name, next(self.count))
        self.tasks[key] = (function, *(self._argument(a) for a in args))
        if nout is None:
            return _Ref(key)
        items = []
        for i in range(nout):
            item = (self.name, next(self.count))
            self.tasks[item] = (operator.getitem, key, i)
            items.append(_Ref(item))
        return items

    def chunks(self, array: da.Array) -> list[_Ref]:
        """The chunks of an input array chunked along axis 0 only, in order."""
        collection: Any = array
        self.inputs.append(collection)
        keys = collection.__dask_keys__()
        return [_Ref(k if array.ndim == 1 else k[0]) for k in keys]

    def delayed(self, ref: _Ref) -> Delayed:
        """A task's result as a Delayed over the whole graph, which is then complete."""
        if self.graph is None:
            self.graph = HighLevelGraph.from_collections(self.name, self.tasks, dependencies=self.inputs)
        made: Delayed = _Delayed(ref.key, self.graph, layer=self.name)
        return made


_building: contextvars.ContextVar[_Graph | None] = contextvars.ContextVar("sphcore_graph", default=None)


def _start_graph(name: str) -> None:
    """A new graph, which `_task` and `_chunk_tasks` add to until the first `_delayed`."""
    _building.set(_Graph(name))


def _current() -> _Graph:
    graph = _building.get()
    if graph is None:
        raise RuntimeError("no graph is being built")  # pragma: no cover
    return graph


def _task(function: Any, *args: Any, nout: int | None = None) -> Any:
    """One task of the graph being built (a reference to its result, or with `nout` a list of
    references to the items of the tuple it returns)."""
    return _current().task(function, *args, nout=nout)


def _chunk_tasks(array: da.Array) -> list[_Ref]:
    """The chunks of an array chunked along axis 0 only, in order, in the graph being built."""
    return _current().chunks(array)


def _delayed(ref: _Ref) -> Delayed:
    """A result of the graph being built as a Delayed: the graph is complete from then on."""
    return _current().delayed(ref)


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
