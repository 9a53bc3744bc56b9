"""``sphcore.io.read_hdf5`` on small snapshots written here with h5py, in the published layouts:

* SWIFT: one file, plural dataset names (``SmoothingLengths``, ``Densities``), ``Masses``, a
  3-vector ``BoxSize``, the ``Units`` group, per-dataset unit attributes, scalar attributes as
  one-element arrays, ``Parameters`` as strings;
* GADGET: singular names (``SmoothingLength``, ``Density``), a scalar ``BoxSize``, the masses in
  the ``Header``'s ``MassTable`` instead of a ``Masses`` dataset, the unit system in
  ``Parameters``; in one file, and split over two and three files (``snap_000.<i>.hdf5``, one of
  them without gas and so without the group).

What is checked: the values read back exactly (dtype included), the mapping and its metadata,
that nothing is read before it is computed and a slice reads only its blocks, that no file stays
open, that the arrays pickle and compute afterwards, every bad input, and ``sphcore.density`` on
the read arrays against the same call on the arrays written.
"""

from __future__ import annotations

import dataclasses
import os
import pickle
import re
import subprocess
import sys

import numpy as np
import pytest

h5py = pytest.importorskip("h5py")
da = pytest.importorskip("dask.array")

import sphcore  # noqa: E402  (after the importorskips that guard the module)
from sphcore import io  # noqa: E402

N = 500
FIELDS = [
    "positions",
    "masses",
    "h",
    "densities",
    "box",
    "periodic",
    "units",
    "unit_system",
    "header",
    "sources",
    "files",
    "part_type",
]
SWIFT_UNITS = {
    "Unit length in cgs (U_L)": 3.08567758e24,
    "Unit mass in cgs (U_M)": 1.98841e43,
    "Unit time in cgs (U_t)": 3.08567758e19,
    "Unit current in cgs (U_I)": 1.0,
    "Unit temperature in cgs (U_T)": 1.0,
}
#: SWIFT's per-dataset unit attributes (as SWIFT writes them: one-element arrays and bytes).
SWIFT_LENGTH = {
    "U_L exponent": 1.0,
    "U_M exponent": 0.0,
    "U_t exponent": 0.0,
    "h-scale exponent": 0.0,
    "a-scale exponent": 1.0,
    "Conversion factor to CGS (not including cosmological corrections)": 3.08567758e24,
    "Expression for physical CGS units": "a U_L  [ cm ]",
    "Description": "Co-moving positions of the particles",
}
GADGET_UNITS = {"UnitLength_in_cm": 3.085678e21, "UnitMass_in_g": 1.989e43, "UnitVelocity_in_cm_per_s": 1e5}


def particles(n=N, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.random((n, 3))
    m = rng.uniform(0.5, 1.5, n) / n
    h = rng.uniform(0.08, 0.12, n)
    rho = rng.uniform(0.9, 1.1, n).astype(np.float32)
    return x, m, h, rho


def counts(n, part_type=0):
    c = np.zeros(6, dtype=np.uint32)
    c[part_type] = n
    return c


def swift_attributes(values):
    """Attributes as SWIFT writes them: numbers as one-element arrays, strings as bytes."""
    return {k: (v.encode() if isinstance(v, str) else np.array([v])) for k, v in values.items()}


def write_swift(path, x, m, h, rho, box=(1.0, 1.0, 1.0), periodic=b"1"):
    with h5py.File(path, "w") as f:
        header = f.create_group("Header")
        header.attrs.update(
            {
                "BoxSize": np.asarray(box, dtype=np.float64),
                "NumPart_ThisFile": counts(len(x)).astype(np.int64),
                "NumPart_Total": counts(len(x)),
                "NumPart_Total_HighWord": counts(0),
                "MassTable": np.zeros(6),
                "NumFilesPerSnapshot": np.array([1], dtype=np.int32),
                "Time": np.array([0.25]),
                "Code": b"SWIFT",
                "Dimension": np.array([3], dtype=np.int32),
            }
        )
        f.create_group("Units").attrs.update(swift_attributes(SWIFT_UNITS))
        if periodic is not None:
            f.create_group("Parameters").attrs["InitialConditions:periodic"] = periodic
        f.create_group("HydroScheme").attrs["Kernel function"] = b"Cubic spline (M4)"
        gas = f.create_group("PartType0")
        gas.create_dataset("Coordinates", data=x).attrs.update(swift_attributes(SWIFT_LENGTH))
        gas.create_dataset("Masses", data=m).attrs["U_M exponent"] = np.array([1.0])
        gas.create_dataset("SmoothingLengths", data=h).attrs["U_L exponent"] = np.array([1.0])
        gas.create_dataset("Densities", data=rho).attrs.update(
            {"U_L exponent": np.array([-3.0]), "U_M exponent": np.array([1.0])}
        )
        gas.create_dataset("ParticleIDs", data=np.arange(len(x), dtype=np.uint64))


def write_gadget(
    path, x, support, rho, mass, box=1.0, *, files=1, total=None, this_file=None, table=None, extra=None
):
    """A GADGET file: singular names, masses in the MassTable, a scalar BoxSize. `x` may be empty
    (a file of a multi-file snapshot without gas: no PartType0 group, as GADGET writes it)."""
    with h5py.File(path, "w") as f:
        header = f.create_group("Header")
        mass_table = np.zeros(6)
        mass_table[0] = mass
        header.attrs.update(
            {
                "BoxSize": box,
                "NumPart_ThisFile": counts(len(x)) if this_file is None else this_file,
                "NumPart_Total": counts(len(x) if total is None else total),
                "NumPart_Total_HighWord": counts(0),
                "MassTable": mass_table if table is None else table,
                "NumFilesPerSnapshot": files,
                "Time": 0.0,
                "Redshift": 0.0,
            }
        )
        header.attrs.update(extra or {})
        f.create_group("Parameters").attrs.update(GADGET_UNITS)
        if len(x):
            gas = f.create_group("PartType0")
            gas.create_dataset("Coordinates", data=x.astype(np.float32))
            gas.create_dataset("SmoothingLength", data=support.astype(np.float32))
            gas.create_dataset("Density", data=rho)
            gas.create_dataset("ParticleIDs", data=np.arange(len(x), dtype=np.uint32))


@pytest.fixture
def swift(tmp_path):
    x, m, h, rho = particles()
    path = tmp_path / "snap_0000.hdf5"
    write_swift(path, x, m, h, rho)
    return path, (x, m, h, rho)


@pytest.fixture
def gadget_set(tmp_path):
    """A two-file GADGET snapshot, 300 + 200 particles, one mass."""
    x, _, h, rho = particles()
    mass = 2e-3
    stem = tmp_path / "snap_000"
    for i, part in enumerate((slice(0, 300), slice(300, N))):
        write_gadget(f"{stem}.{i}.hdf5", x[part], 2 * h[part], rho[part], mass, files=2, total=N)
    return stem, (x, mass, h, rho)


def computed(array):
    return np.asarray(array)


# -- SWIFT -----------------------------------------------------------------------------------------


def test_swift_values_read_back_exactly(swift):
    path, (x, m, h, rho) = swift
    snap = io.read_hdf5(path)
    for field, written in [("positions", x), ("masses", m), ("h", h), ("densities", rho)]:
        array = snap[field]
        assert isinstance(array, da.Array), field
        read = computed(array)
        assert read.dtype == written.dtype and read.shape == written.shape, field
        np.testing.assert_array_equal(read, written, err_msg=field)
    assert snap.box.dtype == np.float64
    np.testing.assert_array_equal(snap.box, [1.0, 1.0, 1.0])
    assert snap.periodic is True
    assert snap.part_type == 0
    assert snap.files == (str(path),)
    assert snap.sources == {
        "positions": "PartType0/Coordinates",
        "masses": "PartType0/Masses",
        "h": "PartType0/SmoothingLengths",
        "densities": "PartType0/Densities",
    }


def test_swift_units_and_header_as_stored_in_plain_types(swift):
    path, _ = swift
    snap = io.read_hdf5(path)
    assert snap.unit_system == SWIFT_UNITS
    assert all(type(v) is float for v in snap.unit_system.values())
    assert snap.units["positions"] == SWIFT_LENGTH
    assert type(snap.units["positions"]["Expression for physical CGS units"]) is str
    assert snap.units["masses"] == {"U_M exponent": 1.0}
    assert snap.units["h"] == {"U_L exponent": 1.0}
    assert snap.units["densities"] == {"U_L exponent": -3.0, "U_M exponent": 1.0}
    header = snap.header
    assert header["Code"] == "SWIFT" and header["Time"] == 0.25 and header["Dimension"] == 3
    assert type(header["Time"]) is float and type(header["NumFilesPerSnapshot"]) is int
    np.testing.assert_array_equal(header["BoxSize"], [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(header["NumPart_ThisFile"], [N, 0, 0, 0, 0, 0])


def test_the_snapshot_is_a_frozen_typed_mapping(swift):
    path, _ = swift
    snap = io.read_hdf5(path)
    assert list(snap) == FIELDS and len(snap) == len(FIELDS)
    assert [f.name for f in dataclasses.fields(snap)] == FIELDS
    for name in FIELDS:
        assert snap[name] is getattr(snap, name)
    assert set(dict(snap)) == set(FIELDS) and "positions" in snap and "x" not in snap
    assert snap.get("velocities") is None
    with pytest.raises(KeyError, match="velocities"):
        snap["velocities"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        snap.h = None
    same = snap
    assert snap == same and snap != io.read_hdf5(path)  # identity: comparing would read the arrays
    half = dataclasses.replace(snap, h=snap.h / 2)
    np.testing.assert_array_equal(computed(half.h), computed(snap.h) / 2)
    shown = repr(snap)
    assert "PartType0" in shown and "float64 (500, 3)" in shown and "box [1.0, 1.0, 1.0]" in shown


def test_other_names_and_unit_places(tmp_path):
    # GIZMO and GADGET-format files: Hsml, the unit system in the Header, no density.
    x, m, h, _ = particles(50)
    path = tmp_path / "gizmo.hdf5"
    with h5py.File(path, "w") as f:
        f.create_group("Header").attrs.update(
            {
                "BoxSize": 2.0,
                "NumPart_ThisFile": counts(50),
                "NumPart_Total": counts(50),
                "UnitLength_In_CGS": 3.085678e21,
                "UnitMass_In_CGS": 1.989e43,
                "Flag_Sfr": 0,
                "Names": np.array([b"gas", b"halo"]),
            }
        )
        gas = f.create_group("PartType0")
        gas["Coordinates"] = x
        gas["Masses"] = m
        gas["Hsml"] = h
    snap = io.read_hdf5(path)
    np.testing.assert_array_equal(computed(snap.h), h)
    assert snap.sources["h"] == "PartType0/Hsml" and snap.densities is None
    assert "densities" not in snap.units and "densities" not in snap.sources
    assert snap.unit_system == {"UnitLength_In_CGS": 3.085678e21, "UnitMass_In_CGS": 1.989e43}
    assert snap.header["Names"] == ["gas", "halo"]
    np.testing.assert_array_equal(snap.box, [2.0, 2.0, 2.0])
    assert snap.periodic is None


def test_no_smoothing_length_gives_none_and_no_box_or_a_zero_box_gives_none(tmp_path):
    x, m, _, _ = particles(20)
    for box in (None, 0.0, [0.0, 0.0, 0.0]):
        path = tmp_path / f"snap_{box!r}.hdf5"
        with h5py.File(path, "w") as f:
            header = f.create_group("Header")
            if box is not None:
                header.attrs["BoxSize"] = box
            f["PartType0/Coordinates"] = x
            f["PartType0/Masses"] = m
        snap = io.read_hdf5(path)
        assert snap.box is None and snap.h is None and snap.densities is None, box
        assert snap.unit_system == {} and snap.units == {"positions": {}, "masses": {}}


def test_a_box_with_some_lengths_zero_comes_back_as_stored(tmp_path):
    x, m, h, rho = particles(20)
    path = tmp_path / "snap.hdf5"
    write_swift(path, x, m, h, rho, box=(1.0, 1.0, 0.0))
    np.testing.assert_array_equal(io.read_hdf5(path).box, [1.0, 1.0, 0.0])


def test_periodic_flags(tmp_path):
    x, m, h, rho = particles(20)
    for flag, expected in [(b"0", False), ("1", True), (None, None)]:
        path = tmp_path / f"snap_{expected}.hdf5"
        write_swift(path, x, m, h, rho, periodic=flag)
        assert io.read_hdf5(path).periodic is expected, flag
    path = tmp_path / "ics.hdf5"
    write_swift(path, x, m, h, rho, periodic=None)
    with h5py.File(path, "a") as f:
        f.create_group("RuntimePars").attrs["PeriodicBoundariesOn"] = 0
    assert io.read_hdf5(path).periodic is False


# -- GADGET, one file and several ------------------------------------------------------------------


def test_gadget_masses_from_the_mass_table_and_a_scalar_box(tmp_path):
    x, _, h, rho = particles()
    path = tmp_path / "snapshot_005.hdf5"
    write_gadget(path, x, 2 * h, rho, 2e-3, box=1.0)
    snap = io.read_hdf5(path)
    np.testing.assert_array_equal(computed(snap.positions), x.astype(np.float32))
    np.testing.assert_array_equal(computed(snap.h), (2 * h).astype(np.float32))
    np.testing.assert_array_equal(computed(snap.densities), rho)
    masses = computed(snap.masses)
    assert masses.dtype == np.float64 and masses.shape == (N,) and np.all(masses == 2e-3)
    assert snap.sources["masses"] == "Header/MassTable[0]" and snap.units["masses"] == {}
    assert snap.sources["h"] == "PartType0/SmoothingLength"
    assert snap.sources["densities"] == "PartType0/Density"
    assert snap.masses.chunks == snap.positions.chunks[:1]
    np.testing.assert_array_equal(snap.box, [1.0, 1.0, 1.0])
    assert snap.unit_system == GADGET_UNITS and snap.units["positions"] == {}
    assert snap.periodic is None and snap.header["BoxSize"] == 1.0


def test_a_masses_dataset_wins_over_the_mass_table(tmp_path):
    x, m, h, rho = particles(30)
    path = tmp_path / "snap.hdf5"
    write_gadget(path, x, 2 * h, rho, 5.0)
    with h5py.File(path, "a") as f:
        f["PartType0/Masses"] = m
    snap = io.read_hdf5(path)
    np.testing.assert_array_equal(computed(snap.masses), m)
    assert snap.sources["masses"] == "PartType0/Masses"


@pytest.mark.parametrize("name", ["snap_000.0.hdf5", "snap_000.1.hdf5", "snap_000"])
def test_a_multi_file_snapshot_is_read_whole_from_any_of_its_files_or_its_stem(gadget_set, name):
    stem, (x, mass, h, rho) = gadget_set
    snap = io.read_hdf5(stem.parent / name)
    assert snap.files == (f"{stem}.0.hdf5", f"{stem}.1.hdf5")
    np.testing.assert_array_equal(computed(snap.positions), x.astype(np.float32))
    np.testing.assert_array_equal(computed(snap.h), (2 * h).astype(np.float32))
    np.testing.assert_array_equal(computed(snap.densities), rho)
    np.testing.assert_array_equal(computed(snap.masses), np.full(N, mass))
    assert snap.positions.chunks == ((300, 200), (3,))  # a block per file
    assert snap.header["NumPart_ThisFile"][0] == 300  # the first file's header


def test_blocks_split_particles_never_files_or_columns(gadget_set):
    stem, (x, _, _, _) = gadget_set
    snap = io.read_hdf5(f"{stem}.0.hdf5", chunks=128)
    assert snap.positions.chunks == ((128, 128, 44, 128, 72), (3,))
    assert snap.masses.chunks == snap.h.chunks == snap.densities.chunks == snap.positions.chunks[:1]
    np.testing.assert_array_equal(computed(snap.positions), x.astype(np.float32))
    auto = io.read_hdf5(f"{stem}.0.hdf5", chunks="auto")
    assert auto.positions.chunks == ((300, 200), (3,))
    assert io.read_hdf5(f"{stem}.0.hdf5").positions.chunksize == (300, 3)
    assert io.DEFAULT_CHUNK_ROWS == 2**20


def test_files_without_particles_of_the_type_add_none(tmp_path):
    x, _, h, rho = particles()
    stem = tmp_path / "snap_007"
    parts = [slice(0, 200), slice(200, 200), slice(200, N)]
    for i, part in enumerate(parts):
        write_gadget(f"{stem}.{i}.hdf5", x[part], 2 * h[part], rho[part], 1e-3, files=3, total=N)
    with h5py.File(f"{stem}.1.hdf5") as f:
        assert "PartType0" not in f
    snap = io.read_hdf5(f"{stem}.1.hdf5")
    assert len(snap.files) == 3 and snap.positions.chunks[0] == (200, 300)
    np.testing.assert_array_equal(computed(snap.positions), x.astype(np.float32))


def test_zero_padded_file_numbers(tmp_path):
    x, _, h, rho = particles(40)
    for i, part in enumerate((slice(0, 25), slice(25, 40))):
        write_gadget(tmp_path / f"snap.0{i}.hdf5", x[part], h[part], rho[part], 1.0, files=2, total=40)
    snap = io.read_hdf5(tmp_path / "snap.01.hdf5")
    assert [os.path.basename(f) for f in snap.files] == ["snap.00.hdf5", "snap.01.hdf5"]


def test_other_particle_types(tmp_path):
    x, m, _, _ = particles(30)
    path = tmp_path / "snap.hdf5"
    with h5py.File(path, "w") as f:
        f.create_group("Header").attrs.update(
            {"NumPart_ThisFile": counts(30, 4), "NumPart_Total": counts(30, 4)}
        )
        f["PartType4/Coordinates"] = x
        f["PartType4/Masses"] = m
    snap = io.read_hdf5(path, part_type=np.int64(4))
    assert snap.part_type == 4 and snap.sources["positions"] == "PartType4/Coordinates"
    np.testing.assert_array_equal(computed(snap.masses), m)


# -- laziness, open files and pickling -------------------------------------------------------------


@pytest.fixture
def reads(monkeypatch):
    """Every block read: (file name, dataset, index)."""
    seen = []
    original = io._Rows.__getitem__

    def recorded(self, index):
        seen.append((os.path.basename(self.path), self.dataset, index))
        return original(self, index)

    monkeypatch.setattr(io._Rows, "__getitem__", recorded)
    return seen


def rows_read(index):
    first = index[0] if isinstance(index, tuple) else index
    if isinstance(first, slice):
        return range(*first.indices(10**9))
    return range(int(first), int(first) + 1)


def test_nothing_is_read_until_computed(swift, reads):
    path, (x, _, _, _) = swift
    snap = io.read_hdf5(path, chunks=100)
    assert reads == []
    part = snap.positions[:7]
    assert reads == []
    np.testing.assert_array_equal(part.compute(), x[:7])
    assert reads and all(dataset == "PartType0/Coordinates" for _, dataset, _ in reads)
    assert all(set(rows_read(index)) <= set(range(100)) for _, _, index in reads), reads


def test_a_slice_of_one_file_reads_only_that_file(gadget_set, reads):
    stem, (x, _, _, _) = gadget_set
    snap = io.read_hdf5(f"{stem}.0.hdf5", chunks=64)
    np.testing.assert_array_equal(snap.positions[370:380].compute(), x[370:380].astype(np.float32))
    assert {name for name, _, _ in reads} == {"snap_000.1.hdf5"}
    # rows 70 to 80 of the second file: its second block
    assert all(set(rows_read(index)) <= set(range(64, 128)) for _, _, index in reads), reads


def test_no_file_stays_open(swift):
    path, _ = swift
    snap = io.read_hdf5(path)
    computed(snap.positions)
    with h5py.File(path, "a") as f:  # refused while this process has the file open for reading
        f["PartType0"].attrs["touched"] = 1


def test_the_arrays_pickle_and_compute_afterwards(swift, gadget_set):
    path, (x, m, _, _) = swift
    snap = io.read_hdf5(path, chunks=128)
    stem, (xg, mass, _, _) = gadget_set
    several = io.read_hdf5(f"{stem}.0.hdf5", chunks=100)
    cases = [
        (snap.positions, x),
        (snap.masses, m),
        (several.positions, xg.astype(np.float32)),
        (several.masses, np.full(N, mass)),
        (snap.positions[10:20, 1] * 2, x[10:20, 1] * 2),
    ]
    for array, expected in cases:
        back = pickle.loads(pickle.dumps(array))
        assert isinstance(back, da.Array)
        np.testing.assert_array_equal(back.compute(scheduler="sync"), expected)
    copy = pickle.loads(pickle.dumps(snap))
    assert copy.files == snap.files and copy.header.keys() == snap.header.keys()
    np.testing.assert_array_equal(computed(copy.h), computed(snap.h))


def test_the_same_file_gives_the_same_dask_names_and_a_rewritten_one_new_names(tmp_path):
    x, m, h, rho = particles(40)
    path = tmp_path / "snap.hdf5"
    write_swift(path, x, m, h, rho)
    first = io.read_hdf5(path)
    assert io.read_hdf5(path).positions.name == first.positions.name
    write_swift(path, x[:30], m[:30], h[:30], rho[:30])
    assert io.read_hdf5(path).positions.name != first.positions.name
    with pytest.raises(ValueError, match=r"has shape \(30, 3\) now, but had shape \(40, 3\)"):
        first.positions.compute()


def test_import_sphcore_imports_neither_h5py_nor_dask():
    code = (
        "import sys, sphcore, sphcore.io\n"
        "assert callable(sphcore.io.read_hdf5)\n"
        "assert not {'h5py', 'dask'} & set(sys.modules), sorted({'h5py', 'dask'} & set(sys.modules))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr


# -- into sphcore ----------------------------------------------------------------------------------


def test_density_of_the_read_arrays_equals_density_of_the_written_ones(swift):
    path, (x, m, h, _) = swift
    snap = io.read_hdf5(path, chunks=128)
    rho = sphcore.density(
        np.asarray(snap["positions"]), np.asarray(snap["masses"]), np.asarray(snap["h"]), box=snap["box"]
    )
    np.testing.assert_array_equal(rho, sphcore.density(x, m, h, box=1.0))


def test_density_from_gadget_support_radii_and_the_mass_table(gadget_set):
    stem, (x, mass, h, _) = gadget_set
    snap = io.read_hdf5(stem)
    kernel = sphcore.kernel("m4")
    h_sphcore = np.asarray(snap.h / kernel.radius)  # GADGET's SmoothingLength is the support
    rho = sphcore.density(np.asarray(snap.positions), np.asarray(snap.masses), h_sphcore, box=snap.box)
    x32, h32 = x.astype(np.float32).astype(float), (2 * h).astype(np.float32).astype(float) / 2
    np.testing.assert_array_equal(rho, sphcore.density(x32, np.full(N, mass), h32, box=1.0))


# -- bad input -------------------------------------------------------------------------------------


def test_a_missing_file_is_named(tmp_path):
    missing = tmp_path / "nothing_here.hdf5"
    with pytest.raises(FileNotFoundError, match=re.escape(repr(str(missing)))):
        io.read_hdf5(missing)


def test_a_missing_file_of_a_multi_file_snapshot_is_named(gadget_set):
    stem, _ = gadget_set
    os.remove(f"{stem}.1.hdf5")
    with pytest.raises(FileNotFoundError, match=r"has 2 files .*snap_000\.1\.hdf5' is missing"):
        io.read_hdf5(f"{stem}.0.hdf5")


def test_a_multi_file_snapshot_needs_numbered_names(tmp_path):
    x, _, h, rho = particles(20)
    path = tmp_path / "snapshot.hdf5"
    write_gadget(path, x, h, rho, 1.0, files=2, total=40)
    with pytest.raises(ValueError, match=r"one of 2 files .*does not end in \.<number>\.hdf5"):
        io.read_hdf5(path)
    numbered = tmp_path / "snap.5.hdf5"
    write_gadget(numbered, x, h, rho, 1.0, files=2, total=40)
    with pytest.raises(ValueError, match="numbered 5, but its Header says the snapshot has 2 files"):
        io.read_hdf5(numbered)


def test_a_file_that_is_not_hdf5_is_named(tmp_path):
    path = tmp_path / "snap.hdf5"
    path.write_text("not HDF5\n")
    with pytest.raises(ValueError, match=re.escape(f"{str(path)!r} is not an HDF5 file")):
        io.read_hdf5(path)


def test_an_hdf5_file_without_a_header_is_named(tmp_path):
    path = tmp_path / "grid.hdf5"
    with h5py.File(path, "w") as f:
        f["density"] = np.ones((4, 4))
    message = f"{str(path)!r} has no `Header` group, so it is not a GADGET/AREPO/SWIFT/GIZMO snapshot"
    with pytest.raises(ValueError, match=re.escape(message) + r".*\['density'\]"):
        io.read_hdf5(path)


def test_a_folder_is_refused(tmp_path):
    with pytest.raises(ValueError, match="is a folder, not a snapshot file"):
        io.read_hdf5(tmp_path)


@pytest.mark.parametrize(
    ("part_type", "error", "shown"),
    [
        ("0", TypeError, "str '0'"),
        (True, TypeError, "got bool True"),
        (0.0, TypeError, "float 0.0"),
        (None, TypeError, "NoneType None"),
        (6, ValueError, "got 6"),
        (-1, ValueError, "got -1"),
    ],
)
def test_part_type_must_be_an_integer_0_to_5(swift, part_type, error, shown):
    path, _ = swift
    with pytest.raises(error, match=re.escape("`part_type` must be ") + ".*" + re.escape(shown)):
        io.read_hdf5(path, part_type)


@pytest.mark.parametrize(
    ("chunks", "error", "shown"),
    [
        (0, ValueError, "got 0"),
        ("big", ValueError, "got 'big'"),
        (2.5, TypeError, "got float 2.5"),
        (True, TypeError, "got bool True"),
    ],
)
def test_chunks_must_be_a_row_count_or_auto(swift, chunks, error, shown):
    path, _ = swift
    with pytest.raises(
        error, match=r'`chunks` must be a number of particles >= 1 or "auto", ' + re.escape(shown)
    ):
        io.read_hdf5(path, chunks=chunks)


def test_path_must_be_a_path(swift):
    with pytest.raises(TypeError, match="`path` must be a str or a path-like object, got int 5"):
        io.read_hdf5(5)


def test_an_absent_particle_type_lists_the_groups_there(swift, gadget_set):
    path, _ = swift
    groups = "['Header', 'HydroScheme', 'Parameters', 'PartType0', 'Units']"
    with pytest.raises(
        ValueError, match=r"no particles of type 1: `PartType1` is not in .*" + re.escape(groups)
    ):
        io.read_hdf5(path, part_type=1)
    stem, _ = gadget_set
    with pytest.raises(ValueError, match=r"`PartType5` is not in any of the 2 files of"):
        io.read_hdf5(stem, part_type=5)


def edit(path, change):
    with h5py.File(path, "a") as f:
        change(f)


def removed(name):
    def change(f):
        del f[name]

    return change


def replaced(name, data):
    def change(f):
        del f[name]
        f[name] = data

    return change


def header_set(name, value):
    def change(f):
        f["Header"].attrs[name] = value

    return change


#: (what is changed in the SWIFT file, the message that must name it).
BAD_FILES = {
    "no coordinates": (
        removed("PartType0/Coordinates"),
        r"`PartType0` of .* has no `Coordinates` dataset \(its datasets: \['Densities', 'Masses',",
    ),
    "coordinates (N, 2)": (
        replaced("PartType0/Coordinates", np.ones((N, 2))),
        r"`PartType0/Coordinates` of .* must have shape \(N, 3\), got shape \(500, 2\)",
    ),
    "masses shorter": (
        replaced("PartType0/Masses", np.ones(N - 1)),
        r"`PartType0/Masses` of .* has 499 rows, but `PartType0/Coordinates` has 500: the datasets of one",
    ),
    "densities (N, 1)": (
        replaced("PartType0/Densities", np.ones((N, 1))),
        r"`PartType0/Densities` of .* must have shape \(N,\), got shape \(500, 1\)",
    ),
    "h not numbers": (
        replaced("PartType0/SmoothingLengths", np.array([b"a"] * N)),
        r"`PartType0/SmoothingLengths` of .* must hold numbers, got dtype \|S1",
    ),
    "NumPart_ThisFile": (
        header_set("NumPart_ThisFile", counts(N + 1)),
        r"`PartType0/Coordinates` of .* has 500 rows, but the Header's NumPart_ThisFile\[0\] is 501",
    ),
    "NumPart_Total": (
        header_set("NumPart_Total", counts(N + 1)),
        r"has 500 particles of type 0 in its 1 file\(s\), but the Header's NumPart_Total\[0\] .* is 501",
    ),
    "NumPart_Total_HighWord": (
        header_set("NumPart_Total_HighWord", counts(1)),
        r"NumPart_Total\[0\] \(with its high word\) is 4294967796",  # 2**32 + 500
    ),
    "NumPart_Total not 6 entries": (
        header_set("NumPart_Total", np.ones(5)),
        r"`Header` attribute `NumPart_Total` of .* must hold 6 numbers \(one per particle type\)",
    ),
    "negative BoxSize": (
        header_set("BoxSize", [-1.0, 1.0, 1.0]),
        r"`Header` attribute `BoxSize` of .* must be one length or three, finite and >= 0, got array",
    ),
    "BoxSize of 2": (header_set("BoxSize", [1.0, 1.0]), r"`BoxSize` .* must be one length or three"),
    "NumFilesPerSnapshot 0": (
        header_set("NumFilesPerSnapshot", 0),
        r"`NumFilesPerSnapshot` of .* must be >= 1, got 0",
    ),
    "NumFilesPerSnapshot 1.5": (
        header_set("NumFilesPerSnapshot", 1.5),
        r"`NumFilesPerSnapshot` of .* must be an integer, got 1.5",
    ),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_datasets_and_headers_are_named(swift, case):
    path, _ = swift
    change, message = BAD_FILES[case]
    edit(path, change)
    with pytest.raises(ValueError, match=message) as caught:
        io.read_hdf5(path)
    assert repr(str(path)) in str(caught.value)


def test_no_masses_and_no_mass_table_entry(tmp_path):
    x, _, h, rho = particles(20)
    path = tmp_path / "snap.hdf5"
    write_gadget(path, x, h, rho, 0.0)
    with pytest.raises(
        ValueError, match=r"has no `Masses` dataset, and the Header's MassTable.* is \[0.0, 0.0"
    ):
        io.read_hdf5(path)
    edit(path, lambda f: f["Header"].attrs.__delitem__("MassTable"))
    with pytest.raises(ValueError, match=r"has no `Masses` dataset, and the Header's MassTable.* is absent"):
        io.read_hdf5(path)


def test_a_particle_type_missing_from_a_file_that_counts_some(gadget_set):
    stem, _ = gadget_set
    edit(f"{stem}.1.hdf5", lambda f: f.__delitem__("PartType0"))
    with pytest.raises(
        ValueError,
        match=r"`PartType0` of .*snap_000\.1\.hdf5' is absent, but the Header's NumPart_ThisFile\[0\] is 200",
    ):
        io.read_hdf5(stem)


def test_files_of_one_snapshot_must_hold_the_same_datasets(gadget_set):
    stem, _ = gadget_set
    edit(f"{stem}.1.hdf5", lambda f: f.__delitem__("PartType0/Density"))
    with pytest.raises(ValueError, match=r"`PartType0/Density` is in .*\.0\.hdf5' but not in .*\.1\.hdf5'"):
        io.read_hdf5(stem)


@pytest.mark.parametrize("blocked", ["h5py", "dask.array"])
def test_without_h5py_or_dask_an_import_error_says_what_to_install(swift, monkeypatch, blocked):
    path, _ = swift
    monkeypatch.setitem(sys.modules, blocked, None)  # `import <blocked>` now raises ImportError
    with pytest.raises(ImportError, match=re.escape('pip install "sphcore[dask]"')) as caught:
        io.read_hdf5(path)
    assert blocked in str(caught.value) and caught.value.name == blocked
