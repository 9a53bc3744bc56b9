"""The optional modules (h5py, dask), a dataset read lazily, block by block, by any worker, and
the layout of a snapshot's dask arrays: the files they read and the blocks of each file's rows."""

from __future__ import annotations

import dataclasses
import importlib
import os
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Literal, TypeVar

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from dask.array import Array as DaskArray  # type: ignore[import-not-found, unused-ignore]


def _missing_modules(error: ImportError) -> ImportError:
    missing = error.name or "h5py or dask"
    return ImportError(
        f"sphcore.io.read_hdf5 needs h5py and dask, and {missing} could not be imported: install "
        'the `dask` extra (pip install "sphcore[dask]", or ".[dask]" in the source tree) or the '
        'packages themselves (pip install h5py "dask[array]")',
        name=error.name,
    )


def _modules() -> tuple[Any, Any]:
    """h5py and dask.array, imported now (as untyped modules: neither is fully annotated)."""
    try:
        h5py = importlib.import_module("h5py")
        dask_array = importlib.import_module("dask.array")
    except ImportError as error:
        raise _missing_modules(error) from error
    return h5py, dask_array


# -- the lazy dataset ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Rows:
    """One dataset of one file, read on demand: what ``dask.array.from_array`` needs (``shape``,
    ``dtype``, ``ndim`` and ``__getitem__``) and nothing that cannot be pickled.

    Each read opens the file, reads the rows asked for and closes it. ``stamp`` (the file's
    modification time and size when the snapshot was opened) names the dask array with the
    file's version, and a dataset whose shape has changed since is refused rather than read.
    """

    path: str
    dataset: str
    shape: tuple[int, ...]
    dtype: np.dtype[Any]
    stamp: tuple[int, int]

    @property
    def ndim(self) -> int:
        return len(self.shape)

    def __getitem__(self, index: Any) -> NDArray[Any]:
        try:
            h5py = importlib.import_module("h5py")
        except ImportError as error:  # a dask worker without h5py
            raise _missing_modules(error) from error
        with h5py.File(self.path, "r") as handle:
            dataset = handle[self.dataset]
            if tuple(dataset.shape) != self.shape:
                raise ValueError(
                    f"`{self.dataset}` of {self.path!r} has shape {tuple(dataset.shape)} now, but had "
                    f"shape {self.shape} when the snapshot was opened: read it again"
                )
            return np.asarray(dataset[index])

    def __dask_tokenize__(self) -> tuple[Any, ...]:
        return ("sphcore.io", self.path, self.dataset, self.shape, self.dtype.str, self.stamp)


def _stamp(path: str) -> tuple[int, int]:
    status = os.stat(path)
    return (status.st_mtime_ns, status.st_size)


# -- the layout ------------------------------------------------------------------------------------

_File = TypeVar("_File")


def _files_read(files: Sequence[_File], rows: Callable[[_File], int]) -> list[_File]:
    """The files a snapshot's arrays are read from, of `files` (those whose group of the type has
    ``Coordinates``), in order: the ones with particles of the type or, when none has any, the
    first, which gives the empty arrays their shapes and dtypes."""
    return [file for file in files if rows(file) > 0] or list(files[:1])


def _row_blocks(rows: int, rows_per_block: int | Literal["auto"]) -> tuple[int, ...] | Literal["auto"]:
    """The lengths of the blocks of one file's `rows`: `rows_per_block` each and the rest in the
    last, or "auto" for dask's choice; (0,) for a file with no rows."""
    if rows_per_block == "auto":
        return "auto" if rows > 0 else (0,)
    return tuple(min(rows_per_block, rows - start) for start in range(0, rows, rows_per_block)) or (0,)


@dataclasses.dataclass(frozen=True)
class _Piece:
    """One file's rows of a dataset: the file, the dataset's shape and dtype there, and the
    lengths of the blocks its rows are split into ("auto": dask's choice)."""

    path: str
    shape: tuple[int, ...]
    dtype: np.dtype[Any]
    blocks: tuple[int, ...] | Literal["auto"]


def _lazy_dataset(dask_array: Any, dataset: str, pieces: Sequence[_Piece]) -> DaskArray:
    """The dataset `dataset` (``PartType<n>/<name>``) of each piece's file as one dask array, one
    file's rows after the other's, in the pieces' blocks: a block never spans two files and never
    splits a row."""
    arrays: list[DaskArray] = []
    for piece in pieces:
        source = _Rows(piece.path, dataset, piece.shape, piece.dtype, _stamp(piece.path))
        if piece.blocks == "auto":
            chunks: tuple[Any, ...] = ("auto",) + (-1,) * (len(piece.shape) - 1)
        else:
            chunks = (piece.blocks, *((n,) for n in piece.shape[1:]))
        meta = np.empty((0,) * len(piece.shape), dtype=piece.dtype)
        arrays.append(dask_array.from_array(source, chunks=chunks, meta=meta, fancy=False))
    joined: DaskArray = arrays[0] if len(arrays) == 1 else dask_array.concatenate(arrays, axis=0)
    return joined
