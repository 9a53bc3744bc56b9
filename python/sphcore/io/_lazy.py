"""The optional modules (h5py, dask), and a dataset read lazily, block by block, by any worker."""

from __future__ import annotations

import dataclasses
import importlib
import os
from typing import Any

import numpy as np
from numpy.typing import NDArray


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
