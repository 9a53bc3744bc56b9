"""The files of a snapshot: attributes, argument checks, headers, the files of a multi-file
snapshot and the datasets of a particle type in each."""

from __future__ import annotations

import dataclasses
import numbers
import os
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._validation import _describe, require_count
from ._settings import (
    _NUMBERED,
    PART_TYPES,
)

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
    """Particles per block: "auto", or a count as require_count takes it (the messages name
    "auto" too)."""
    expected = '`chunks` must be a number of particles >= 1 or "auto"'
    if isinstance(value, str):
        if value == "auto":
            return "auto"
        raise ValueError(f"{expected}, got {value!r}")
    try:
        return require_count("chunks", value)
    except TypeError:
        raise TypeError(f"{expected}, got {_describe(value)}") from None
    except ValueError:
        raise ValueError(f"{expected}, got {value!r}") from None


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
