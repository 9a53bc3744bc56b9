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

import dataclasses
import importlib
import numbers
import os
import re
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from ._validation import _describe

if TYPE_CHECKING:
    from dask.array import Array as DaskArray  # type: ignore[import-not-found, unused-ignore]

__all__ = ["DEFAULT_CHUNK_ROWS", "Snapshot", "read_dataset", "read_hdf5"]

#: Particles per block of the returned arrays, unless ``chunks`` says otherwise: 2**20 rows,
#: 24 MiB of float64 coordinates.
DEFAULT_CHUNK_ROWS = 2**20

#: The particle types of the GADGET layout: groups PartType0 to PartType5.
PART_TYPES = range(6)

#: Dataset names tried for each optional field, in this order (the first present is read).
SMOOTHING_LENGTH_NAMES = ("SmoothingLengths", "SmoothingLength", "Hsml")
DENSITY_NAMES = ("Densities", "Density")

#: Attributes that say whether the run had periodic boundaries, where a file says so:
#: (group, attribute). SWIFT writes its parameters to ``Parameters`` (as strings), SWIFT's
#: initial-condition files and some GADGET-format writers the GADGET parameter.
PERIODIC_FLAGS = (
    ("Parameters", "InitialConditions:periodic"),
    ("Parameters", "PeriodicBoundariesOn"),
    ("RuntimePars", "PeriodicBoundariesOn"),
    ("Header", "PeriodicBoundariesOn"),
)

#: A file of a multi-file snapshot: ``<stem>.<index>.hdf5`` (or ``.h5``).
_NUMBERED = re.compile(r"(?P<stem>.+)\.(?P<index>[0-9]+)(?P<suffix>\.hdf5|\.h5)")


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


# -- the result ------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class Snapshot(Mapping[str, Any]):
    """One particle type of a snapshot, as :func:`read_hdf5` returns it.

    A frozen dataclass and a read-only mapping: ``snap.positions`` and ``snap["positions"]`` are
    the same array, and iterating gives the field names below, in this order. Two snapshots are
    equal only if they are the same object (comparing the fields would read the arrays).

    Parameters
    ----------
    positions : dask.array.Array
        ``Coordinates``, shape (N, 3), in the file's dtype and units.
    masses : dask.array.Array
        ``Masses``, shape (N,); where the file has no ``Masses`` dataset, ``MassTable[part_type]``
        of the ``Header`` for every particle (float64).
    h : dask.array.Array or None
        The smoothing length as stored, shape (N,), or None when the file has none. Its meaning
        depends on the code that wrote it (:func:`read_hdf5`'s Notes): ``sources["h"]`` says
        which dataset it is.
    densities : dask.array.Array or None
        ``Densities`` (SWIFT) or ``Density`` (GADGET, AREPO), shape (N,), or None.
    box : numpy.ndarray or None
        ``Header`` ``BoxSize`` as three float64 lengths (a scalar BoxSize on every axis), or None
        when the file has none or it is 0 (some lengths 0 and others not come back as stored:
        sphcore's ``box=`` takes None for an open axis). Files of non-periodic runs write it too:
        see ``periodic``.
    periodic : bool or None
        Whether the run had periodic boundaries, where the file says so (SWIFT's
        ``Parameters`` ``InitialConditions:periodic``, or a ``PeriodicBoundariesOn`` attribute of
        ``Parameters``, ``RuntimePars`` or ``Header``); None when it does not.
    units : dict
        For each field read (``positions``, ``masses``, ``h``, ``densities``; not those that are
        None) the attributes of its dataset as stored: SWIFT's ``"U_L exponent"``, ``"a-scale
        exponent"``, ``"h-scale exponent"``, ``"Conversion factor to CGS (not including
        cosmological corrections)"``, ``"Expression for physical CGS units"`` and the rest;
        AREPO's and GADGET-4's ``to_cgs``, ``a_scaling``, ``length_scaling``, ... Empty for
        datasets without attributes and for masses from the ``MassTable``.
    unit_system : dict
        The snapshot's units: the attributes of SWIFT's ``Units`` group (``"Unit length in cgs
        (U_L)"``, ...), or else those whose name starts with ``Unit`` in ``Header`` and
        ``Parameters`` (GADGET's and AREPO's ``UnitLength_in_cm``, ``UnitMass_in_g``,
        ``UnitVelocity_in_cm_per_s``, GIZMO's ``UnitLength_In_CGS``, ...). Empty when the file has
        none.
    header : dict
        Every ``Header`` attribute of the first file, as stored.
    sources : dict
        Where each field came from: ``{"positions": "PartType0/Coordinates", "masses":
        "Header/MassTable[0]", "h": "PartType0/SmoothingLength", ...}``.
    files : tuple of str
        The files read, in the order their particles are concatenated.
    part_type : int
        The particle type read, 0 to 5.

    Notes
    -----
    Attribute values are plain: bytes are decoded to str, NumPy scalars and one-element arrays
    (SWIFT writes its scalar attributes as such) become Python scalars, other arrays stay NumPy
    arrays (arrays of strings become lists of str).
    """

    positions: DaskArray
    masses: DaskArray
    h: DaskArray | None
    densities: DaskArray | None
    box: NDArray[np.float64] | None
    periodic: bool | None
    units: dict[str, dict[str, Any]]
    unit_system: dict[str, Any]
    header: dict[str, Any]
    sources: dict[str, str]
    files: tuple[str, ...]
    part_type: int

    def __getitem__(self, key: str) -> Any:
        if not isinstance(key, str) or key not in _FIELDS:
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(_FIELDS)

    def __len__(self) -> int:
        return len(_FIELDS)

    def __eq__(self, other: object) -> bool:
        return self is other

    def __repr__(self) -> str:
        def shown(array: Any) -> str:
            return "None" if array is None else f"{array.dtype} {tuple(array.shape)}"

        where = self.files[0] if len(self.files) == 1 else f"{self.files[0]} and {len(self.files) - 1} more"
        box = None if self.box is None else self.box.tolist()
        return (
            f"Snapshot(PartType{self.part_type} of {where!r}: positions {shown(self.positions)}, masses "
            f"{shown(self.masses)}, h {shown(self.h)}, densities {shown(self.densities)}, box {box}, "
            f"periodic {self.periodic})"
        )


_FIELDS = tuple(field.name for field in dataclasses.fields(Snapshot))


# -- attributes ------------------------------------------------------------------------------------


def _plain(value: Any) -> Any:
    """An HDF5 attribute as plain Python: str for bytes, Python scalars for NumPy scalars and
    one-element arrays, lists of str for arrays of strings, other arrays as they are."""
    if isinstance(value, (bytes, np.bytes_)):
        return bytes(value).decode("utf-8", errors="replace")
    if isinstance(value, np.ndarray):
        if value.shape == (1,) or value.ndim == 0:
            return _plain(value.reshape(()).item() if value.dtype.kind != "O" else value.flat[0])
        if value.dtype.kind in "SUO":
            return [_plain(entry) for entry in value.tolist()]
        return value
    if isinstance(value, np.generic):
        return value.item()
    return value


def _attributes(node: Any) -> dict[str, Any]:
    """The attributes of an h5py group or dataset, converted by _plain."""
    result: dict[str, Any] = {}
    for name in node.attrs:
        try:
            result[str(name)] = _plain(node.attrs[name])
        except (OSError, TypeError):  # an attribute type h5py cannot read (none in these layouts)
            continue
    return result


def _flag(value: Any) -> bool | None:
    """A boolean parameter as written: a number, or its text ("1", "0", b"1")."""
    if isinstance(value, (bool, numbers.Real)):
        return bool(value)
    if isinstance(value, str):
        try:
            return bool(float(value.strip()))
        except ValueError:
            return None
    return None


# -- argument checks -------------------------------------------------------------------------------


def _require_path(value: Any) -> str:
    if isinstance(value, (str, os.PathLike)):
        path = os.fspath(value)
        if isinstance(path, str):
            return path
    raise TypeError(f"`path` must be a str or a path-like object, got {_describe(value)}")


def _require_part_type(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(
            f"`part_type` must be an integer 0 to 5 (the group PartType<n>), got {_describe(value)}"
        )
    if int(value) not in PART_TYPES:
        raise ValueError(f"`part_type` must be 0 to 5 (the group PartType<n>), got {value!r}")
    return int(value)


def _require_chunks(value: Any) -> int | Literal["auto"]:
    if isinstance(value, str):
        if value == "auto":
            return "auto"
        raise ValueError(f'`chunks` must be a number of particles >= 1 or "auto", got {value!r}')
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f'`chunks` must be a number of particles >= 1 or "auto", got {_describe(value)}')
    if int(value) < 1:
        raise ValueError(f'`chunks` must be a number of particles >= 1 or "auto", got {value!r}')
    return int(value)


# -- files -----------------------------------------------------------------------------------------


def _open(h5py: Any, path: str) -> Any:
    """The file, open for reading; a file that is not HDF5 is a ValueError naming it."""
    try:
        return h5py.File(path, "r")
    except (FileNotFoundError, PermissionError, IsADirectoryError):
        raise
    except OSError as error:
        raise ValueError(f"{path!r} is not an HDF5 file that h5py can read ({error})") from error


def _header(h5py: Any, handle: Any, path: str) -> dict[str, Any]:
    group = handle.get("Header")
    if not isinstance(group, h5py.Group):
        raise ValueError(  # noqa: TRY004  (the file's content is wrong, not an argument's type)
            f"{path!r} has no `Header` group, so it is not a GADGET/AREPO/SWIFT/GIZMO snapshot (its "
            f"top-level names: {sorted(handle)!r})"
        )
    return _attributes(group)


def _integer(header: dict[str, Any], name: str, path: str, default: int) -> int:
    value = header.get(name, default)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(  # noqa: TRY004  (the file's content is wrong, not an argument's type)
            f"`Header` attribute `{name}` of {path!r} must be an integer, got {value!r}"
        )
    return int(value)


def _per_type(header: dict[str, Any], name: str, path: str) -> NDArray[Any] | None:
    """A six-entry Header attribute (NumPart_ThisFile, MassTable, ...) as an array, or None."""
    if name not in header:
        return None
    array = np.atleast_1d(np.asarray(header[name]))
    if array.ndim != 1 or len(array) != len(PART_TYPES) or array.dtype.kind not in "iuf":
        raise ValueError(
            f"`Header` attribute `{name}` of {path!r} must hold {len(PART_TYPES)} numbers (one per "
            f"particle type), got {header[name]!r}"
        )
    return array


def _count(header: dict[str, Any], name: str, part: int, path: str) -> int | None:
    """A particle count of the Header for type `part`, with its high word for NumPart_Total."""
    counts = _per_type(header, name, path)
    if counts is None:
        return None
    if counts.dtype.kind not in "iu" or counts[part] < 0:
        raise ValueError(
            f"`Header` attribute `{name}` of {path!r} must be counts >= 0, got {counts.tolist()!r}"
        )
    count = int(counts[part])
    high = _per_type(header, f"{name}_HighWord", path)
    if high is not None and count < 2**32:  # a 64-bit count needs no high word
        count += int(high[part]) << 32
    return count


def _snapshot_files(h5py: Any, given: str) -> tuple[list[str], dict[str, Any]]:
    """The files of the snapshot `given` names, and the first one's Header.

    A file of a multi-file snapshot (``<stem>.<i>.hdf5``, with NumFilesPerSnapshot > 1) stands for
    every file of it; a name that is no file is taken as a stem: ``<name>.0.hdf5``, then
    ``<name>.hdf5``.
    """
    path = given
    if not os.path.exists(path):
        tried = [f"{given}.0.hdf5", f"{given}.hdf5"]
        found = [candidate for candidate in tried if os.path.isfile(candidate)]
        if not found:
            raise FileNotFoundError(f"no snapshot file {given!r} (nor {tried[0]!r} or {tried[1]!r})")
        path = found[0]
    if os.path.isdir(path):
        raise ValueError(f"`path` {given!r} is a folder, not a snapshot file: pass one of its files")
    with _open(h5py, path) as handle:
        header = _header(h5py, handle, path)
    count = _integer(header, "NumFilesPerSnapshot", path, 1)
    if count < 1:
        raise ValueError(f"`Header` attribute `NumFilesPerSnapshot` of {path!r} must be >= 1, got {count}")
    if count == 1:
        return [path], header
    match = _NUMBERED.fullmatch(path)
    if match is None:
        raise ValueError(
            f"{path!r} is one of {count} files of a snapshot (`NumFilesPerSnapshot`), but its name does "
            "not end in .<number>.hdf5, so the others cannot be found: name the files "
            "<stem>.0.hdf5 to <stem>.<n-1>.hdf5"
        )
    digits = match["index"]
    if int(digits) >= count:
        raise ValueError(
            f"{path!r} is numbered {int(digits)}, but its Header says the snapshot has {count} files "
            f"(`NumFilesPerSnapshot`), numbered 0 to {count - 1}"
        )
    width = len(digits) if digits.startswith("0") and len(digits) > 1 else 0  # zero-padded numbers
    files = [f"{match['stem']}.{str(i).zfill(width)}{match['suffix']}" for i in range(count)]
    for file in files:
        if not os.path.isfile(file):
            raise FileNotFoundError(
                f"the snapshot of {path!r} has {count} files (`NumFilesPerSnapshot`), but {file!r} is missing"
            )
    if files[0] != path:
        with _open(h5py, files[0]) as handle:
            header = _header(h5py, handle, files[0])
    return files, header


@dataclasses.dataclass
class _Part:
    """What one file holds of one particle type: its row count and the datasets there."""

    path: str
    rows: int
    datasets: dict[str, tuple[tuple[int, ...], np.dtype[Any]]]
    attributes: dict[str, dict[str, Any]]
    groups: list[str]


def _inventory(h5py: Any, path: str, part: int, wanted: tuple[str, ...]) -> tuple[_Part, Any]:
    """The particle type `part` of one file (without reading any of its data), and the file's
    Header and the groups its units and periodicity are read from, as attribute dicts."""
    group_name = f"PartType{part}"
    with _open(h5py, path) as handle:
        header = _header(h5py, handle, path)
        groups = sorted(str(name) for name in handle)
        extra = {
            name: _attributes(handle[name])
            for name in ("Units", "Parameters", "RuntimePars")
            if isinstance(handle.get(name), h5py.Group)
        }
        datasets: dict[str, tuple[tuple[int, ...], np.dtype[Any]]] = {}
        attributes: dict[str, dict[str, Any]] = {}
        group = handle.get(group_name)
        if isinstance(group, h5py.Group):
            for name in group:
                node = group.get(name)
                if isinstance(node, h5py.Dataset):
                    datasets[str(name)] = (tuple(int(n) for n in node.shape), node.dtype)
                    if name in wanted:
                        attributes[str(name)] = _attributes(node)
        elif group is not None:
            raise ValueError(f"`{group_name}` of {path!r} is not a group")
    listed = _count(header, "NumPart_ThisFile", part, path)
    if "Coordinates" in datasets:
        shape = datasets["Coordinates"][0]
        if len(shape) != 2 or shape[1] != 3:
            raise ValueError(
                f"`{group_name}/Coordinates` of {path!r} must have shape (N, 3), got shape {shape}"
            )
        rows = shape[0]
        if listed is not None and listed != rows:
            raise ValueError(
                f"`{group_name}/Coordinates` of {path!r} has {rows} rows, but the Header's "
                f"NumPart_ThisFile[{part}] is {listed}"
            )
    elif group_name in groups and datasets:
        raise ValueError(
            f"`{group_name}` of {path!r} has no `Coordinates` dataset (its datasets: {sorted(datasets)!r})"
        )
    elif listed:
        where = "is empty" if group_name in groups else "is absent"
        raise ValueError(
            f"`{group_name}` of {path!r} {where}, but the Header's NumPart_ThisFile[{part}] is {listed} "
            f"(the file's groups: {groups!r})"
        )
    else:
        rows = 0
    return _Part(path, rows, datasets, attributes, groups), (header, extra)


def _numeric(part: _Part, name: str, group: str, expected: tuple[int, ...]) -> None:
    """A dataset of numbers with one row per particle (and the given trailing shape)."""
    shape, dtype = part.datasets[name]
    if dtype.kind not in "iuf":
        raise ValueError(f"`{group}/{name}` of {part.path!r} must hold numbers, got dtype {dtype}")
    if shape[1:] != expected:
        want = "(N,)" if not expected else f"(N, {', '.join(map(str, expected))})"
        raise ValueError(f"`{group}/{name}` of {part.path!r} must have shape {want}, got shape {shape}")
    if shape[0] != part.rows:
        raise ValueError(
            f"`{group}/{name}` of {part.path!r} has {shape[0]} rows, but `{group}/Coordinates` has "
            f"{part.rows}: the datasets of one particle type must have the same length"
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
    with_particles = [found for found in parts if found.rows > 0]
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

    # The datasets of the first file with particles decide the names; every other such file must
    # have them too.
    reference = (with_particles or present)[0]
    names: dict[str, str | None] = {
        "positions": "Coordinates",
        "masses": "Masses" if "Masses" in reference.datasets else None,
        "h": next((n for n in SMOOTHING_LENGTH_NAMES if n in reference.datasets), None),
        "densities": next((n for n in DENSITY_NAMES if n in reference.datasets), None),
    }
    for found in with_particles or [reference]:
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
        blocks: list[DaskArray] = []
        for found in with_particles or [reference]:
            shape, dtype = found.datasets[name]
            source = _Rows(found.path, f"{group}/{name}", shape, dtype, _stamp(found.path))
            if rows_per_block == "auto" and shape[0] > 0:
                layout: Any = ("auto",) + (-1,) * (len(shape) - 1)
            else:
                step = shape[0] if rows_per_block == "auto" else rows_per_block
                starts = range(0, shape[0], max(step, 1))
                layout = (tuple(min(step, shape[0] - s) for s in starts) or (0,),) + tuple(
                    (n,) for n in shape[1:]
                )
            meta = np.empty((0,) * len(shape), dtype=dtype)
            blocks.append(dask_array.from_array(source, chunks=layout, meta=meta, fancy=False))
        joined: DaskArray = blocks[0] if len(blocks) == 1 else dask_array.concatenate(blocks, axis=0)
        return joined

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
    # The files as read_hdf5 concatenates them: those with particles of the type (or, with none
    # at all, the first holding the group), each in the blocks of the positions over its rows.
    used = [entry for entry in listed if entry[1] > 0] or listed[:1]
    if not used:
        raise ValueError(
            f"no file of the snapshot of {snapshot.files[0]!r} has `{group}/Coordinates` now: read it again"
        )
    chunks = [int(c) for c in snapshot.positions.chunks[0]]
    blocks: list[DaskArray] = []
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
        source = _Rows(path, f"{group}/{name}", shape, dtype, _stamp(path))
        meta = np.empty((0,) * len(shape), dtype=dtype)
        trailing = tuple((n,) for n in shape[1:])
        blocks.append(
            dask_array.from_array(source, chunks=(tuple(layout) or (0,), *trailing), meta=meta, fancy=False)
        )
    joined: DaskArray = blocks[0] if len(blocks) == 1 else dask_array.concatenate(blocks, axis=0)
    return joined


def _box(header: dict[str, Any], path: str) -> NDArray[np.float64] | None:
    """BoxSize as three lengths (a scalar on every axis), or None when absent or all 0."""
    if "BoxSize" not in header:
        return None
    value = header["BoxSize"]
    try:
        lengths = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        lengths = np.empty(0)
    if lengths.size == 1:
        lengths = np.full(3, lengths[0])
    if lengths.shape != (3,) or not (np.all(np.isfinite(lengths)) and np.all(lengths >= 0)):
        raise ValueError(
            f"`Header` attribute `BoxSize` of {path!r} must be one length or three, finite and >= 0, "
            f"got {value!r}"
        )
    if not np.any(lengths > 0):
        return None
    return lengths


def _periodic(header: dict[str, Any], extra: dict[str, dict[str, Any]]) -> bool | None:
    groups = {"Header": header, **extra}
    for group, name in PERIODIC_FLAGS:
        if name in groups.get(group, {}):
            flag = _flag(groups[group][name])
            if flag is not None:
                return flag
    return None


def _unit_system(header: dict[str, Any], extra: dict[str, dict[str, Any]]) -> dict[str, Any]:
    if "Units" in extra:
        return dict(extra["Units"])
    system: dict[str, Any] = {}
    for attributes in (header, extra.get("Parameters", {})):
        for name, value in attributes.items():
            if name.startswith("Unit"):
                system.setdefault(name, value)
    return system
