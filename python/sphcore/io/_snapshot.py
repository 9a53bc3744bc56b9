"""What :func:`read_hdf5` returns: :class:`Snapshot`."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from dask.array import Array as DaskArray  # type: ignore[import-not-found, unused-ignore]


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
