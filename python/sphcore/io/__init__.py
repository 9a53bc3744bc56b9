"""Reading particle snapshots: :func:`read_hdf5` reads one particle type of a GADGET, AREPO,
SWIFT or GIZMO HDF5 snapshot, from one file or from every file of a multi-file snapshot, as lazy
dask arrays that plug into sphcore's functions.

The layout read is GADGET's, which the other codes keep: a ``Header`` group whose attributes
count the particles (``NumPart_ThisFile``, ``NumPart_Total``, ``NumPart_Total_HighWord``,
``NumFilesPerSnapshot``) and hold ``BoxSize`` and ``MassTable``, and one group ``PartType{N}``
per particle type (0 gas, 1 dark matter, 4 stars, 5 black holes) holding one dataset per field,
one row per particle. The datasets read are ``Coordinates``, ``Masses``, the smoothing length
(SWIFT's ``SmoothingLengths``, GADGET's and GIZMO's ``SmoothingLength``, or ``Hsml``) and the
density (SWIFT's ``Densities``, GADGET's and AREPO's ``Density``). Nothing is converted: values,
units and smoothing-length conventions are those of the file (see :func:`read_hdf5`'s Notes for
what ``h`` means in each code).

Nothing of the particle data is read by :func:`read_hdf5` itself. Each dataset becomes a
``dask.array`` over a small picklable stand-in that knows the file, the dataset, its shape and
dtype, and opens the file with h5py for each block it is asked for, closing it again: h5py's
open datasets cannot be pickled (so could not be sent to ``dask.distributed`` workers), and no
file stays open between reads. Blocks split the particles only, never a row.

The result is a :class:`Snapshot`: a frozen dataclass that is also a read-only mapping. As a
dataclass its fields are typed (a type checker and completion know that ``snap.positions`` is a
dask array and ``snap.box`` an array or None, and a misspelt field is an error rather than a
``KeyError`` at run time); as a mapping, ``snap["positions"]``, ``dict(snap)`` and ``**snap``
serve code written for a dict. It is frozen because it describes the files as they were read;
``dataclasses.replace(snap, h=snap.h / 2)`` derives another.

h5py and dask are optional dependencies (``pip install "sphcore[dask]"``). They are imported
when :func:`read_hdf5` is called, not with this module, so ``import sphcore`` stays NumPy-only.
"""

from __future__ import annotations

from ._lazy import _Rows as _Rows  # the lazy dataset, for tests that watch its reads
from ._read import read_dataset, read_hdf5
from ._settings import DEFAULT_CHUNK_ROWS
from ._snapshot import Snapshot

__all__ = ["DEFAULT_CHUNK_ROWS", "Snapshot", "read_dataset", "read_hdf5"]
