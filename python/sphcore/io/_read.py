"""Reading: :func:`read_hdf5` and :func:`read_dataset`."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import _describe

if TYPE_CHECKING:
    from dask.array import Array as DaskArray  # type: ignore[import-not-found, unused-ignore]

from ._files import (
    _count,
    _inventory,
    _numeric,
    _open,
    _Part,
    _per_type,
    _require_chunks,
    _require_part_type,
    _require_path,
    _snapshot_files,
)
from ._header import (
    _box,
    _periodic,
    _unit_system,
)
from ._lazy import (
    _files_read,
    _lazy_dataset,
    _modules,
    _Piece,
    _row_blocks,
)
from ._settings import (
    DEFAULT_CHUNK_ROWS,
    DENSITY_NAMES,
    SMOOTHING_LENGTH_NAMES,
)
from ._snapshot import (
    Snapshot,
)

# -- reading ---------------------------------------------------------------------------------------


def read_hdf5(
    path: str | os.PathLike[str], part_type: int = 0, *, chunks: int | str = DEFAULT_CHUNK_ROWS
) -> Snapshot:
    """Read one particle type of a GADGET, AREPO, SWIFT or GIZMO HDF5 snapshot, lazily.

    Parameters
    ----------
    path : str or os.PathLike
        A snapshot file. A file of a multi-file snapshot (``snap_000.3.hdf5``, whose ``Header``
        says ``NumFilesPerSnapshot`` > 1) stands for the whole snapshot: every file
        ``snap_000.0.hdf5`` to ``snap_000.<n-1>.hdf5`` is read, whichever of them is named.
        A name that is not a file is taken as the snapshot's stem: ``snap_000`` reads
        ``snap_000.0.hdf5`` (and the files after it), or else ``snap_000.hdf5``.
    part_type : int, optional
        The particle type, 0 to 5: the group ``PartType{part_type}`` (0, the default, is the gas;
        1 dark matter, 4 stars, 5 black holes).
    chunks : int or "auto", optional
        Particles per block of the returned arrays, default :data:`DEFAULT_CHUNK_ROWS` (2**20),
        or ``"auto"`` for dask's choice (its ``array.chunk-size``, 128 MiB by default). Blocks
        never span two files and never split the columns of ``positions``. With a number, every
        array has the same blocks, so element-wise sums of them need no rechunking.

    Returns
    -------
    Snapshot
        ``positions`` (N, 3), ``masses`` (N,), ``h`` and ``densities`` (N,) or None, as dask
        arrays in the files' dtypes, and ``box``, ``periodic``, ``units``, ``unit_system``,
        ``header``, ``sources``, ``files`` and ``part_type`` (see :class:`Snapshot`). It is also
        a mapping: ``snap["positions"]`` is ``snap.positions``. No particle data has been read
        yet: ``np.asarray(snap.positions)`` or ``snap.positions.compute()`` reads it, and
        ``snap.positions[:1000]`` reads only its first block.

    Raises
    ------
    FileNotFoundError
        For a path that is no file (nor a stem with ``.0.hdf5`` or ``.hdf5`` files), and for a
        file of a multi-file snapshot that is missing, each naming the path.
    ValueError
        For a file that is not HDF5 or has no ``Header`` group; a particle type that no file has
        (naming the groups there are), or that a file lacks although its ``NumPart_ThisFile`` counts
        some; ``Coordinates`` missing or not of shape (N, 3); datasets of one type with different
        lengths, or not of numbers; particle counts that differ from ``NumPart_ThisFile`` or from
        ``NumPart_Total`` (with ``NumPart_Total_HighWord``); no ``Masses`` and no positive
        ``MassTable`` entry for the type; a ``BoxSize`` that is not one or three finite lengths
        >= 0; a multi-file snapshot whose names do not end in ``.<number>.hdf5``; a folder as
        ``path``; ``part_type`` not in 0..5; ``chunks`` < 1 or a string other than ``"auto"``.
    TypeError
        For ``path`` not a str or path-like, ``part_type`` not an integer (a bool, a float, a
        string) or ``chunks`` neither an integer nor a string.
    ImportError
        Without h5py or dask (``pip install "sphcore[dask]"``).

    Notes
    -----
    **Smoothing lengths.** ``h`` is returned as stored, and the codes store different things.
    sphcore's convention is :math:`W = \\sigma_D h^{-D} f(r/h)` with support
    ``kernel.radius * h`` (2 h for M4). GADGET's and GIZMO's ``SmoothingLength`` is the support
    radius itself, :math:`H`: the same support in sphcore is ``h = H / kernel.radius``
    (``H / 2`` for M4). SWIFT's ``SmoothingLengths`` is SWIFT's :math:`h`, whose support is
    :math:`\\gamma h` with :math:`\\gamma` from Dehnen & Aly (2012) for the kernel SWIFT was
    built with (``HydroScheme`` ``Kernel function``) and its dimension, 1.825742 for the cubic
    spline in 3-D: the same support in sphcore is ``h = gamma * h_swift / kernel.radius``. Older
    SWIFT versions wrote the singular names (``SmoothingLength``, ``Density``) too, so the name
    alone does not tell the codes apart; SWIFT's ``Header`` has ``Code`` = ``"SWIFT"``
    (``snap.header.get("Code")``). ``Hsml`` is the support radius in the GADGET-format files
    that use the name; check the writer. Nothing is converted here, so that the numbers are the
    file's; the conversion is one lazy multiplication, ``snap.h / 2``.

    **Boxes.** ``box`` is the ``BoxSize`` whether or not the run was periodic (GADGET writes it
    for open runs too); ``periodic`` says what the file says about it, None when it says
    nothing, and the caller decides: ``box=snap.box if snap.periodic is not False else None``.
    Periodic boxes in sphcore need every coordinate in ``[0, L)``.

    **Units.** Values are in the file's units, unconverted; ``units`` and ``unit_system``
    hold the attributes that describe them, as stored.

    **Files.** Each file's particles follow those of the file before. The ``header`` is the
    first file's. Files with no particles of the type (which may lack the group) add none.
    The files are opened here to read their layout and closed again; each block of an array
    opens its file when it is computed.

    Examples
    --------
    A small snapshot in SWIFT's layout, written with h5py into a temporary folder:

    >>> import tempfile, h5py
    >>> folder = tempfile.TemporaryDirectory()
    >>> path = f"{folder.name}/snap_0000.hdf5"
    >>> rng = np.random.default_rng(0)
    >>> x = rng.random((1000, 3))
    >>> with h5py.File(path, "w") as f:
    ...     f.create_group("Header").attrs.update(
    ...         BoxSize=[1.0, 1.0, 1.0], NumFilesPerSnapshot=1, MassTable=[0.0] * 6,
    ...         NumPart_ThisFile=[1000, 0, 0, 0, 0, 0], NumPart_Total=[1000, 0, 0, 0, 0, 0])
    ...     gas = f.create_group("PartType0")
    ...     _ = gas.create_dataset("Coordinates", data=x)
    ...     _ = gas.create_dataset("Masses", data=np.full(1000, 1e-3))
    ...     _ = gas.create_dataset("SmoothingLengths", data=np.full(1000, 0.1))
    >>> snap = sphcore.io.read_hdf5(path)
    >>> snap.positions
    dask.array<..., shape=(1000, 3), dtype=float64, chunksize=(1000, 3), chunktype=numpy.ndarray>
    >>> snap["box"], snap.densities, snap.sources["h"]
    (array([1., 1., 1.]), None, 'PartType0/SmoothingLengths')
    >>> rho = sphcore.density(np.asarray(snap["positions"]), np.asarray(snap["masses"]),
    ...                       np.asarray(snap["h"]), box=snap["box"])
    >>> bool(np.allclose(rho, sphcore.density(x, 1e-3, 0.1, box=1.0)))
    True
    >>> folder.cleanup()

    The same support as SWIFT's cubic spline in 3-D, with sphcore's M4:

    >>> h = 1.825742 * snap.h / sphcore.kernel("m4").radius      # still lazy
    """
    h5py, dask_array = _modules()
    given = _require_path(path)
    part = _require_part_type(part_type)
    rows_per_block = _require_chunks(chunks)
    files, header = _snapshot_files(h5py, given)
    group = f"PartType{part}"
    wanted = ("Coordinates", "Masses", *SMOOTHING_LENGTH_NAMES, *DENSITY_NAMES)

    parts: list[_Part] = []
    first_extra: dict[str, dict[str, Any]] = {}
    for index, file in enumerate(files):
        found, (_, extra) = _inventory(h5py, file, part, wanted)
        parts.append(found)
        if index == 0:
            first_extra = extra
    present = [found for found in parts if "Coordinates" in found.datasets]
    if not present:
        holding = [found.path for found in parts if group in found.groups]
        if holding:
            raise ValueError(
                f"`{group}` of {holding[0]!r} has no `Coordinates` dataset (it holds no datasets)"
            )
        groups = sorted({name for found in parts for name in found.groups})
        where = repr(files[0]) if len(files) == 1 else f"any of the {len(files)} files of {files[0]!r}"
        raise ValueError(
            f"no particles of type {part}: `{group}` is not in {where} (the groups there: {groups!r})"
        )
    total = sum(found.rows for found in parts)
    expected_total = _count(header, "NumPart_Total", part, files[0])
    if expected_total is not None and expected_total != total:
        raise ValueError(
            f"the snapshot of {files[0]!r} has {total} particles of type {part} in its "
            f"{len(files)} file(s), but the Header's NumPart_Total[{part}] (with its high word) is "
            f"{expected_total}"
        )

    # The datasets of the first file read decide the names; every other one must have them too.
    used = _files_read(present, lambda found: found.rows)
    reference = used[0]
    names: dict[str, str | None] = {
        "positions": "Coordinates",
        "masses": "Masses" if "Masses" in reference.datasets else None,
        "h": next((n for n in SMOOTHING_LENGTH_NAMES if n in reference.datasets), None),
        "densities": next((n for n in DENSITY_NAMES if n in reference.datasets), None),
    }
    for found in used:
        for field, name in names.items():
            if name is None:
                continue
            if name not in found.datasets:
                raise ValueError(
                    f"`{group}/{name}` is in {reference.path!r} but not in {found.path!r}: the files "
                    "of a snapshot must hold the same datasets"
                )
            _numeric(found, name, group, (3,) if field == "positions" else ())

    def lazy(name: str) -> DaskArray:
        pieces = [
            _Piece(found.path, *found.datasets[name], _row_blocks(found.rows, rows_per_block))
            for found in used
        ]
        return _lazy_dataset(dask_array, f"{group}/{name}", pieces)

    positions = lazy("Coordinates")
    sources = {"positions": f"{group}/Coordinates"}
    units = {"positions": reference.attributes.get("Coordinates", {})}
    if names["masses"] is not None:
        masses = lazy("Masses")
        sources["masses"] = f"{group}/Masses"
        units["masses"] = reference.attributes.get("Masses", {})
    else:
        table = _per_type(header, "MassTable", files[0])
        mass = float(table[part]) if table is not None else 0.0
        if not (np.isfinite(mass) and mass > 0):
            shown = "absent" if table is None else f"{table.tolist()!r}"
            raise ValueError(
                f"`{group}` of {reference.path!r} has no `Masses` dataset, and the Header's MassTable, "
                f"which would give every particle of type {part} its mass, is {shown}: no masses"
            )
        masses = dask_array.full((total,), mass, dtype=np.float64, chunks=(positions.chunks[0],))
        sources["masses"] = f"Header/MassTable[{part}]"
        units["masses"] = {}
    optional: dict[str, DaskArray | None] = {}
    for field in ("h", "densities"):
        name = names[field]
        optional[field] = None if name is None else lazy(name)
        if name is not None:
            sources[field] = f"{group}/{name}"
            units[field] = reference.attributes.get(name, {})

    return Snapshot(
        positions=positions,
        masses=masses,
        h=optional["h"],
        densities=optional["densities"],
        box=_box(header, files[0]),
        periodic=_periodic(header, first_extra),
        units=units,
        unit_system=_unit_system(header, first_extra),
        header=header,
        sources=sources,
        files=tuple(files),
        part_type=part,
    )


def read_dataset(snapshot: Snapshot, name: str) -> DaskArray:
    """Another dataset of a snapshot's particle type, lazily, in the blocks of its positions.

    Parameters
    ----------
    snapshot : Snapshot
        What :func:`read_hdf5` returned: its ``files`` and ``part_type`` say where to read.
    name : str
        A dataset of the group ``PartType{part_type}``, as the files name it
        (``"InternalEnergy"``, ``"Velocities"``, ``"ParticleIDs"``, ...).

    Returns
    -------
    dask.array.Array
        Shape (N,) or (N, ...) with one row per particle, in the files' dtype and in the same
        blocks as ``snapshot.positions``, so that it combines with the snapshot's arrays without
        rechunking. Nothing is read until it is computed.

    Raises
    ------
    ValueError
        For a dataset that a file with particles of the type lacks (naming the datasets there),
        one that does not hold numbers, or one whose rows differ from the particles'.
    TypeError
        For a ``snapshot`` that is not a :class:`Snapshot`, or a ``name`` that is not a str.
    ImportError
        Without h5py or dask (``pip install "sphcore[dask]"``).

    Examples
    --------
    >>> import tempfile, h5py
    >>> folder = tempfile.TemporaryDirectory()
    >>> path = f"{folder.name}/snap.hdf5"
    >>> with h5py.File(path, "w") as f:
    ...     f.create_group("Header").attrs.update(NumPart_ThisFile=[3, 0, 0, 0, 0, 0], MassTable=[0.0] * 6)
    ...     gas = f.create_group("PartType0")
    ...     _ = gas.create_dataset("Coordinates", data=np.zeros((3, 3)))
    ...     _ = gas.create_dataset("Masses", data=np.ones(3))
    ...     _ = gas.create_dataset("InternalEnergy", data=[1.0, 2.0, 3.0])
    >>> u = sphcore.io.read_dataset(sphcore.io.read_hdf5(path), "InternalEnergy")
    >>> u.compute()
    array([1., 2., 3.])
    >>> folder.cleanup()
    """
    h5py, dask_array = _modules()
    if not isinstance(snapshot, Snapshot):
        raise TypeError(f"`snapshot` must be a Snapshot (what read_hdf5 returns), got {_describe(snapshot)}")
    if not isinstance(name, str):
        raise TypeError(f"`name` must be a str (a dataset of the particle type), got {_describe(name)}")
    group = f"PartType{snapshot.part_type}"
    listed: list[tuple[str, int, Any]] = []  # (file, particles, (shape, dtype) or the datasets there)
    for path in snapshot.files:
        with _open(h5py, path) as handle:
            part = handle.get(group)
            coordinates = part.get("Coordinates") if isinstance(part, h5py.Group) else None
            if not isinstance(coordinates, h5py.Dataset):
                continue
            node = part.get(name)
            if isinstance(node, h5py.Dataset):
                found: Any = (tuple(int(n) for n in node.shape), node.dtype)
            else:
                found = sorted(str(n) for n in part if isinstance(part.get(n), h5py.Dataset))
            listed.append((path, int(coordinates.shape[0]), found))
    # The files read_hdf5 reads, each in the blocks of the positions over its rows.
    used = _files_read(listed, lambda entry: entry[1])
    if not used:
        raise ValueError(
            f"no file of the snapshot of {snapshot.files[0]!r} has `{group}/Coordinates` now: read it again"
        )
    chunks = [int(c) for c in snapshot.positions.chunks[0]]
    pieces: list[_Piece] = []
    for path, rows, found in used:
        if isinstance(found, list):
            raise ValueError(  # noqa: TRY004  (the files lack it: not an argument's type)
                f"`{group}/{name}` is not a dataset of {path!r} (its datasets: {found!r})"
            )
        shape, dtype = found
        if dtype.kind not in "iuf":
            raise ValueError(f"`{group}/{name}` of {path!r} must hold numbers, got dtype {dtype}")
        if not shape or shape[0] != rows:
            raise ValueError(
                f"`{group}/{name}` of {path!r} must have one row per particle ({rows}), got shape {shape}"
            )
        layout: list[int] = []
        while chunks and sum(layout) < rows:
            layout.append(chunks.pop(0))
        if sum(layout) != rows:
            raise ValueError(
                f"{path!r} has {rows} particles of type {snapshot.part_type} now, other than when the "
                "snapshot was read: read it again"
            )
        pieces.append(_Piece(path, shape, dtype, tuple(layout) or (0,)))
    return _lazy_dataset(dask_array, f"{group}/{name}", pieces)
